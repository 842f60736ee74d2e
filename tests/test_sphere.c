/*
 * test_sphere.c — ray/sphere intersection: exact t in axis-aligned cases,
 * rays from inside, tangent rays, segments cut by tmin/tmax, direction
 * scaling, far and tiny spheres against a long-double reference, and the
 * documented hit record (ng, u, v, poles, seam).  Every scene-level check runs
 * with both accelerators.
 */
#include "internal.h"
#include "testutil.h"

static const isect_accel accels[2] = {ISECT_ACCEL_SCAN, ISECT_ACCEL_BVH};

#define TEST_PI 3.14159265358979323846

static isect_ray mkray(float ox, float oy, float oz, float dx, float dy, float dz, float tmin,
                       float tmax)
{
    isect_ray r = {{ox, oy, oz}, tmin, {dx, dy, dz}, tmax};
    return r;
}

static isect_scene *sphere_scene(const float *spheres, size_t count, isect_accel accel)
{
    isect_scene *s = NULL;
    CHECK_OK(isect_scene_create(&s));
    uint32_t id = 99;
    CHECK_OK(isect_scene_add_spheres(s, spheres, count, 0, ISECT_BUFFER_COPY, &id));
    CHECK(id == 0);
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    CHECK_OK(isect_scene_commit(s, &o));
    return s;
}

/* closest hit of one ray against one sphere through the scene API; also
 * checks that the occlusion query and the oracle agree */
static isect_hit trace(const float sphere[4], isect_ray ray, isect_accel accel)
{
    isect_scene *s = sphere_scene(sphere, 1, accel);
    isect_hit h;
    CHECK_OK(isect_intersect1(s, &ray, &h));
    bool occ = !h.t; /* poison */
    CHECK_OK(isect_occluded1(s, &ray, &occ));
    CHECK(occ == (h.geom_id != ISECT_INVALID_ID));
    float t = -1.0f;
    bool oracle = isect__sphere_intersect(&ray, sphere, ray.tmin, ray.tmax, &t);
    CHECK(oracle == (h.geom_id != ISECT_INVALID_ID));
    if (oracle)
        CHECK_FEQ(t, h.t);
    isect_scene_release(s);
    return h;
}

static void check_miss(const isect_hit *h)
{
    CHECK(h->t == INFINITY);
    CHECK(h->u == 0.0f && h->v == 0.0f);
    CHECK(h->ng[0] == 0.0f && h->ng[1] == 0.0f && h->ng[2] == 0.0f);
    CHECK(h->geom_id == ISECT_INVALID_ID && h->prim_id == ISECT_INVALID_ID &&
          h->inst_id == ISECT_INVALID_ID);
}

static void check_hit(const isect_hit *h, float t)
{
    CHECK_FEQ(h->t, t);
    CHECK(h->geom_id == 0 && h->prim_id == 0 && h->inst_id == ISECT_INVALID_ID);
}

static void test_axis_aligned(isect_accel accel)
{
    const float sp[4] = {0, 0, 5, 1};
    isect_hit h;

    /* from outside along +z: t = 4 exactly, at the -z pole */
    h = trace(sp, mkray(0, 0, 0, 0, 0, 1, 0, INFINITY), accel);
    check_hit(&h, 4.0f);
    CHECK_FEQ(h.ng[0], 0.0f);
    CHECK_FEQ(h.ng[1], 0.0f);
    CHECK_FEQ(h.ng[2], -1.0f);
    CHECK_FEQ(h.u, 0.0f);
    CHECK_FEQ(h.v, 1.0f);

    /* from outside along -z from above: the +z pole, v = 0 */
    h = trace(sp, mkray(0, 0, 10, 0, 0, -1, 0, INFINITY), accel);
    check_hit(&h, 4.0f);
    CHECK_FEQ(h.ng[2], 1.0f);
    CHECK_FEQ(h.v, 0.0f);
    CHECK_FEQ(h.u, 0.0f);

    /* along the axes onto the equator: u of the four quadrants */
    h = trace(sp, mkray(10, 0, 5, -1, 0, 0, 0, INFINITY), accel); /* n = +x */
    check_hit(&h, 9.0f);
    CHECK_FEQ(h.ng[0], 1.0f);
    CHECK_FEQ(h.u, 0.0f);
    CHECK_FEQ(h.v, 0.5f);
    h = trace(sp, mkray(0, 10, 5, 0, -1, 0, 0, INFINITY), accel); /* n = +y */
    check_hit(&h, 9.0f);
    CHECK_FEQ(h.ng[1], 1.0f);
    CHECK_FEQ(h.u, 0.25f);
    CHECK_FEQ(h.v, 0.5f);
    h = trace(sp, mkray(-10, 0, 5, 1, 0, 0, 0, INFINITY), accel); /* n = -x */
    check_hit(&h, 9.0f);
    CHECK_FEQ(h.ng[0], -1.0f);
    CHECK_FEQ(h.u, 0.5f);
    h = trace(sp, mkray(0, -10, 5, 0, 1, 0, 0, INFINITY), accel); /* n = -y */
    check_hit(&h, 9.0f);
    CHECK_FEQ(h.ng[1], -1.0f);
    CHECK_FEQ(h.u, 0.75f);

    /* from inside: the far root */
    h = trace(sp, mkray(0, 0, 5, 0, 0, 1, 0, INFINITY), accel);
    check_hit(&h, 1.0f);
    CHECK_FEQ(h.ng[2], 1.0f);
    CHECK_FEQ(h.v, 0.0f);
    h = trace(sp, mkray(0, 0, 5.5f, 0, 0, -1, 0, INFINITY), accel);
    check_hit(&h, 1.5f);
    CHECK_FEQ(h.ng[2], -1.0f);

    /* the origin on the surface, pointing in: t = 0 (inclusive tmin), and
     * with tmin just above 0 the far side */
    h = trace(sp, mkray(0, 0, 4, 0, 0, 1, 0, INFINITY), accel);
    check_hit(&h, 0.0f);
    h = trace(sp, mkray(0, 0, 4, 0, 0, 1, 1e-6f, INFINITY), accel);
    check_hit(&h, 2.0f);

    /* tangent: along x at y = r touches at exactly one point */
    h = trace(sp, mkray(-5, 1, 5, 1, 0, 0, 0, INFINITY), accel);
    check_hit(&h, 5.0f);
    CHECK_FEQ(h.ng[0], 0.0f);
    CHECK_FEQ(h.ng[1], 1.0f);
    CHECK_FEQ(h.ng[2], 0.0f);
    CHECK_FEQ(h.u, 0.25f);
    CHECK_FEQ(h.v, 0.5f);
    h = trace(sp, mkray(-5, 0, 6, 1, 0, 0, 0, INFINITY), accel); /* over the +z pole */
    check_hit(&h, 5.0f);
    CHECK_FEQ(h.ng[2], 1.0f);
    CHECK_FEQ(h.v, 0.0f);
    /* one float ulp further out: miss */
    h = trace(sp, mkray(-5, nextafterf(1.0f, 2.0f), 5, 1, 0, 0, 0, INFINITY), accel);
    check_miss(&h);
    /* one ulp further in: hit near t = 5 */
    h = trace(sp, mkray(-5, nextafterf(1.0f, 0.0f), 5, 1, 0, 0, 0, INFINITY), accel);
    CHECK(h.geom_id == 0);
    CHECK_NEAR(h.t, 5.0, 1e-3);

    /* behind the origin: miss, both roots negative */
    h = trace(sp, mkray(0, 0, 10, 0, 0, 1, 0, INFINITY), accel);
    check_miss(&h);
    h = trace(sp, mkray(0, 0, 0, 0, 0, -1, 0, INFINITY), accel);
    check_miss(&h);
    /* ...unless tmin is negative: then the smallest root in [tmin, tmax] */
    h = trace(sp, mkray(0, 0, 10, 0, 0, 1, -100, INFINITY), accel);
    check_hit(&h, -6.0f);
    h = trace(sp, mkray(0, 0, 10, 0, 0, 1, -5, INFINITY), accel);
    check_hit(&h, -4.0f);

    /* off the sphere entirely */
    h = trace(sp, mkray(0, 0, 0, 1, 0, 0, 0, INFINITY), accel);
    check_miss(&h);
    h = trace(sp, mkray(3, 0, 0, 0, 0, 1, 0, INFINITY), accel);
    check_miss(&h);
}

static void test_segments(isect_accel accel)
{
    /* roots at t = 4 and t = 6 */
    const float sp[4] = {0, 0, 5, 1};
    struct {
        float tmin, tmax, t; /* t = INFINITY: miss */
    } cases[] = {
        {0, INFINITY, 4},       {4, INFINITY, 4},        {nextafterf(4, 5), INFINITY, 6},
        {5, INFINITY, 6},       {6, INFINITY, 6},        {nextafterf(6, 7), INFINITY, INFINITY},
        {0, 4, 4},              {0, nextafterf(4, 0), INFINITY}, {0, 3.999f, INFINITY},
        {0, 5, 4},              {4, 4, 4},               {6, 6, 6},
        {4.5f, 5.5f, INFINITY}, {5, 6, 6},               {5, nextafterf(6, 0), INFINITY},
        {-1, 0, INFINITY},      {-INFINITY, INFINITY, 4}, {0, 1e30f, 4},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        isect_hit h = trace(sp, mkray(0, 0, 0, 0, 0, 1, cases[i].tmin, cases[i].tmax), accel);
        if (cases[i].t == INFINITY)
            CHECK_MSG(h.t == INFINITY && h.geom_id == ISECT_INVALID_ID,
                      "segment [%g, %g]: expected a miss, got t = %.9g", cases[i].tmin,
                      cases[i].tmax, h.t);
        else
            CHECK_MSG(h.t == cases[i].t && h.geom_id == 0, "segment [%g, %g]: t = %.9g, expected %g",
                      cases[i].tmin, cases[i].tmax, h.t, cases[i].t);
    }
}

/* Random rays at random spheres: scaling dir by alpha divides t by alpha
 * (exactly for powers of two) and leaves the hit point where it was. */
static void test_direction_scaling(isect_accel accel)
{
    tu_rng rng;
    tu_seed(&rng, 42, 1);
    const float alphas[] = {2.0f, 0.5f, 1024.0f, 0x1p-10f, 0x1p20f, 3.0f, 0.1f, 7.3f, 1e-3f, 1e4f};
    int hits = 0;
    for (int it = 0; it < 300; it++) {
        float sp[4] = {tu_range(&rng, -10, 10), tu_range(&rng, -10, 10), tu_range(&rng, -10, 10),
                       tu_range(&rng, 0.1f, 3)};
        float o[3], d[3], target[3], aim[3];
        tu_unit_vector(&rng, o);
        tu_unit_vector(&rng, aim);
        float dist = tu_range(&rng, 5, 50), dscale = tu_range(&rng, 0.5f, 2.0f);
        for (int k = 0; k < 3; k++) {
            o[k] = sp[k] + dist * o[k];
            target[k] = sp[k] + 0.95f * aim[k] * sp[3];
            d[k] = (target[k] - o[k]) * dscale / dist;
        }
        if (it % 5 == 0) /* some from inside */
            for (int k = 0; k < 3; k++)
                o[k] = sp[k] + 0.3f * sp[3] * d[k];
        isect_scene *s = sphere_scene(sp, 1, accel);
        isect_ray r = mkray(o[0], o[1], o[2], d[0], d[1], d[2], 0, INFINITY);
        isect_hit h0;
        CHECK_OK(isect_intersect1(s, &r, &h0));
        if (h0.geom_id != 0) {
            isect_scene_release(s);
            continue;
        }
        hits++;
        float p0[3];
        isect_hit_position(&r, &h0, p0);
        for (size_t a = 0; a < sizeof alphas / sizeof alphas[0]; a++) {
            const float al = alphas[a];
            isect_ray ra = mkray(o[0], o[1], o[2], d[0] * al, d[1] * al, d[2] * al, 0, INFINITY);
            isect_hit ha;
            CHECK_OK(isect_intersect1(s, &ra, &ha));
            CHECK(ha.geom_id == 0);
            if (ha.geom_id != 0)
                continue;
            int e;
            if (frexpf(al, &e) == 0.5f) /* power of two: exact */
                CHECK_MSG(ha.t == h0.t / al, "alpha %g: t %.9g, expected %.9g", al, ha.t, h0.t / al);
            else
                CHECK_MSG(fabs((double)ha.t * al - h0.t) <= 4e-7 * fabs(h0.t) + 1e-30,
                          "alpha %g: t*alpha %.9g vs %.9g", al, ha.t * al, h0.t);
            float pa[3];
            isect_hit_position(&ra, &ha, pa);
            double scale = fabs(sp[0]) + fabs(sp[1]) + fabs(sp[2]) + sp[3];
            for (int k = 0; k < 3; k++)
                CHECK_MSG(fabs(pa[k] - p0[k]) <= 1e-6 * scale, "alpha %g: point %d %.9g vs %.9g",
                          al, k, pa[k], p0[k]);
            /* the normal does not depend on the scale of dir: bit for bit
             * when the scaled direction is exact, else up to the rounding
             * of d*alpha (which moves the point by ~ulp*dist) */
            if (frexpf(al, &e) == 0.5f) {
                CHECK(ha.ng[0] == h0.ng[0] && ha.ng[1] == h0.ng[1] && ha.ng[2] == h0.ng[2]);
                CHECK(ha.u == h0.u && ha.v == h0.v);
            } else {
                double tol = 1e-6 + 4 * 0x1p-24 * (scale + dist) / sp[3];
                for (int k = 0; k < 3; k++)
                    CHECK_NEAR(ha.ng[k], h0.ng[k], tol);
            }
        }
        isect_scene_release(s);
    }
    CHECK_MSG(hits > 280, "%d hits", hits);
}

/* Long-double reference: the foot point of the centre on the line, its
 * squared distance l^2 from the centre, and the half chord, with the 64-bit
 * mantissa (the plain b^2 - ac would cancel away the answer at these
 * distances even in long double).  Returns the number of real roots (0 or
 * 2); *l2_over_r2 = l^2 / r^2. */
static int ref_roots(const isect_ray *ray, const float sp[4], long double *t0, long double *t1,
                     long double *l2_over_r2)
{
    long double f[3], d[3];
    for (int i = 0; i < 3; i++) {
        f[i] = (long double)ray->org[i] - sp[i];
        d[i] = ray->dir[i];
    }
    long double a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    long double b = d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
    long double tc = -b / a, l2 = 0, r2 = (long double)sp[3] * sp[3];
    for (int i = 0; i < 3; i++) {
        long double x = f[i] + tc * d[i];
        l2 += x * x;
    }
    *l2_over_r2 = l2 / r2;
    if (l2 > r2)
        return 0;
    long double h = sqrtl((r2 - l2) / a);
    *t0 = tc - h;
    *t1 = tc + h;
    return 2;
}

static double ulpf(double x)
{
    float f = (float)fabs(x);
    return (double)nextafterf(f, INFINITY) - f;
}

/* Spheres of radius 1 at 1e6..1e8 and of radius 1e-6 at 1e3: hit or miss
 * right away from grazing, t within an ulp of the reference, and the normal
 * (and so u, v) accurate although a float t cannot place the hit point to
 * within the radius. */
static void test_far_and_tiny(isect_accel accel)
{
    tu_rng rng;
    tu_seed(&rng, 7, 3);
    const struct {
        float dist, r;
    } cfg[] = {{1e6f, 1}, {1e7f, 1}, {1e8f, 1}, {1e3f, 1e-6f}, {1e4f, 1e-5f}, {1e5f, 1e-3f}};
    for (size_t ci = 0; ci < sizeof cfg / sizeof cfg[0]; ci++) {
        /* on-axis: exactly representable geometry */
        {
            float sp[4] = {0, 0, cfg[ci].dist, cfg[ci].r};
            isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
            long double t0, t1, q;
            CHECK(ref_roots(&r, sp, &t0, &t1, &q) == 2);
            isect_hit h = trace(sp, r, accel);
            CHECK(h.geom_id == 0);
            CHECK_MSG(h.t == (float)t0, "on-axis dist %g r %g: t %.9g, reference %.12Lg",
                      cfg[ci].dist, cfg[ci].r, h.t, t0);
            CHECK_NEAR(h.ng[2], -1.0, 1e-6);
            CHECK_NEAR(h.v, 1.0, 1e-6);
            /* from the far side */
            r = mkray(0, 0, 2 * cfg[ci].dist, 0, 0, -1, 0, INFINITY);
            CHECK(ref_roots(&r, sp, &t0, &t1, &q) == 2);
            h = trace(sp, r, accel);
            CHECK_MSG(h.t == (float)t0, "on-axis back: t %.9g, reference %.12Lg", h.t, t0);
            CHECK_NEAR(h.ng[2], 1.0, 1e-6);
        }
        int hits = 0, misses = 0;
        for (int it = 0; it < 200; it++) {
            float sp[4], o[3] = {0, 0, 0};
            float dirv[3];
            tu_unit_vector(&rng, dirv);
            for (int k = 0; k < 3; k++)
                sp[k] = cfg[ci].dist * dirv[k];
            sp[3] = cfg[ci].r;
            if (it % 4 == 0) /* an origin that is not at 0 */
                for (int k = 0; k < 3; k++)
                    o[k] = tu_range(&rng, -100, 100);
            /* aim at a point of the sphere's bounding cube */
            float d[3];
            for (int k = 0; k < 3; k++)
                d[k] = (sp[k] + tu_range(&rng, -1.2f, 1.2f) * sp[3]) - o[k];
            isect_ray r = mkray(o[0], o[1], o[2], d[0], d[1], d[2], 0, INFINITY);
            long double t0, t1, q2;
            int nroots = ref_roots(&r, sp, &t0, &t1, &q2);
            isect_hit h = trace(sp, r, accel);
            if (q2 > 1.02L) {
                CHECK_MSG(h.geom_id == ISECT_INVALID_ID, "far %g/%g: l/r %.4Lg should miss", cfg[ci].dist,
                          cfg[ci].r, sqrtl(q2));
                misses++;
                continue;
            }
            if (q2 > 0.98L)
                continue; /* too close to grazing for the reference */
            CHECK(nroots == 2);
            CHECK_MSG(h.geom_id == 0, "far %g/%g: l/r %.4Lg should hit", cfg[ci].dist, cfg[ci].r,
                      sqrtl(q2));
            if (h.geom_id != 0)
                continue;
            hits++;
            CHECK_MSG(fabsl(h.t - t0) <= ulpf((double)t0), "far %g/%g: t %.9g, reference %.12Lg",
                      cfg[ci].dist, cfg[ci].r, h.t, t0);
            /* reference normal at the exact near root */
            long double n[3], len = 0;
            for (int k = 0; k < 3; k++) {
                n[k] = ((long double)o[k] - sp[k]) + t0 * d[k];
                len += n[k] * n[k];
            }
            len = sqrtl(len);
            for (int k = 0; k < 3; k++)
                CHECK_MSG(fabsl(h.ng[k] - n[k] / len) <= 1e-4L,
                          "far %g/%g: ng[%d] %.7g, reference %.7Lg", cfg[ci].dist, cfg[ci].r, k,
                          h.ng[k], n[k] / len);
        }
        CHECK(hits > 50);
        CHECK(misses > 10);
    }
}

/* Random hits: ng is the outward unit normal at the hit point, u in [0, 1),
 * v in [0, 1], and (u, v) map back to ng. */
static void test_uv_random(isect_accel accel)
{
    tu_rng rng;
    tu_seed(&rng, 11, 5);
    const float sp[4] = {1.5f, -2.0f, 0.25f, 2.0f};
    isect_scene *s = sphere_scene(sp, 1, accel);
    int hits = 0;
    for (int it = 0; it < 5000; it++) {
        float o[3], n[3];
        tu_unit_vector(&rng, o);
        tu_unit_vector(&rng, n);
        isect_ray r;
        for (int k = 0; k < 3; k++) {
            r.org[k] = sp[k] + 10 * o[k];
            r.dir[k] = (sp[k] + 1.9f * n[k]) - r.org[k];
        }
        r.tmin = 0;
        r.tmax = INFINITY;
        isect_hit h;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 0);
        if (h.geom_id != 0)
            continue;
        hits++;
        float p[3];
        isect_hit_position(&r, &h, p);
        double len = sqrt((double)h.ng[0] * h.ng[0] + (double)h.ng[1] * h.ng[1] +
                          (double)h.ng[2] * h.ng[2]);
        CHECK_NEAR(len, 1.0, 1e-6);
        for (int k = 0; k < 3; k++)
            CHECK_NEAR(h.ng[k], (p[k] - sp[k]) / sp[3], 1e-5);
        /* outward: against the incoming direction */
        CHECK(h.ng[0] * r.dir[0] + h.ng[1] * r.dir[1] + h.ng[2] * r.dir[2] < 0);
        CHECK(h.u >= 0.0f && h.u < 1.0f);
        CHECK(h.v >= 0.0f && h.v <= 1.0f);
        double phi = 2 * TEST_PI * h.u, th = TEST_PI * h.v;
        CHECK_NEAR(cos(phi) * sin(th), h.ng[0], 2e-5);
        CHECK_NEAR(sin(phi) * sin(th), h.ng[1], 2e-5);
        CHECK_NEAR(cos(th), h.ng[2], 2e-5);
    }
    CHECK(hits == 5000);
    isect_scene_release(s);
}

/* The seam: u is 0 on the +x half-plane and stays < 1 just below it. */
static void test_seam(isect_accel accel)
{
    const float sp[4] = {0, 0, 0, 1};
    /* hitting n = +x exactly */
    isect_hit h = trace(sp, mkray(5, 0, 0, -1, 0, 0, 0, INFINITY), accel);
    CHECK_FEQ(h.t, 4.0f);
    CHECK_FEQ(h.u, 0.0f);
    /* just below the x axis (y < 0): u just under 1, but never 1 */
    const float ys[] = {-1e-3f, -1e-5f, -1e-7f, -1e-9f, -1e-20f, -1e-38f};
    for (size_t i = 0; i < sizeof ys / sizeof ys[0]; i++) {
        h = trace(sp, mkray(5, ys[i], 0, -1, 0, 0, 0, INFINITY), accel);
        CHECK(h.geom_id == 0);
        CHECK_MSG(h.u >= 0.0f && h.u < 1.0f, "y = %g: u = %.9g", ys[i], h.u);
        CHECK(h.u > 0.99f || h.u == 0.0f);
        CHECK(h.ng[1] <= 0.0f);
    }
    /* just above: u just over 0 */
    h = trace(sp, mkray(5, 1e-3f, 0, -1, 0, 0, 0, INFINITY), accel);
    CHECK(h.u > 0.0f && h.u < 1e-3f);
    /* poles from oblique rays: v = 0 / 1, u in range */
    h = trace(sp, mkray(3, 0, 4, -3, 0, -3, 0, INFINITY), accel); /* aims at (0,0,1) */
    CHECK(h.geom_id == 0);
    CHECK_FEQ(h.t, 1.0f);
    CHECK_FEQ(h.v, 0.0f);
    CHECK(h.u >= 0.0f && h.u < 1.0f);
    h = trace(sp, mkray(0, 3, -4, 0, -3, 3, 0, INFINITY), accel); /* aims at (0,0,-1) */
    CHECK_FEQ(h.t, 1.0f);
    CHECK_FEQ(h.v, 1.0f);
    CHECK(h.u >= 0.0f && h.u < 1.0f);
}

/* Spheres that can never hit, and a few spheres at once. */
static void test_invalid_and_many(isect_accel accel)
{
    const float bad[][4] = {{0, 0, 5, 0},       {0, 0, 5, -1},        {0, 0, 5, NAN},
                            {NAN, 0, 5, 1},     {0, 0, INFINITY, 1},  {0, 0, 5, INFINITY},
                            {0, 0, 5, -0.0f}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        isect_hit h = trace(bad[i], mkray(0, 0, 0, 0, 0, 1, 0, INFINITY), accel);
        check_miss(&h);
        isect_scene *s = sphere_scene(bad[i], 1, accel);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.primitive_count == 1 && st.invalid_primitive_count == 1);
        isect_scene_release(s);
    }
    /* a row of spheres along +z, with invalid ones mixed in: prim ids kept */
    float row[6][4] = {{0, 0, 20, 1}, {0, 0, 10, 0}, {0, 0, 30, 1},
                       {0, 0, 8, 1},  {0, 0, 5, NAN}, {0, 0, 12, 1}};
    isect_scene *s = sphere_scene(&row[0][0], 6, accel);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.primitive_count == 6 && st.invalid_primitive_count == 2);
    CHECK(st.bounds_lower[2] <= 7.0f && st.bounds_lower[2] > 6.999f); /* around, maybe padded */
    CHECK(st.bounds_upper[2] >= 31.0f && st.bounds_upper[2] < 31.001f);
    isect_hit h;
    isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.prim_id == 3);
    CHECK_FEQ(h.t, 7.0f);
    r.tmin = 8.5f; /* inside sphere 3: its far side */
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.prim_id == 3);
    CHECK_FEQ(h.t, 9.0f);
    r.tmin = 9.5f; /* past sphere 3, in the gap where invalid sphere 1 would be */
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.prim_id == 5);
    CHECK_FEQ(h.t, 11.0f);
    isect_scene_release(s);
}

int main(void)
{
    for (int a = 0; a < 2; a++) {
        test_axis_aligned(accels[a]);
        test_segments(accels[a]);
        test_direction_scaling(accels[a]);
        test_far_and_tiny(accels[a]);
        test_uv_random(accels[a]);
        test_seam(accels[a]);
        test_invalid_and_many(accels[a]);
    }
    return tu_finish("test_sphere");
}
