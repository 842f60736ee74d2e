/*
 * test_triangle.c — ray/triangle intersection: exact t, u, v in simple
 * cases, edges and vertices (inclusive), outside, parallel, back faces,
 * degenerate triangles (never hit, counted by the stats), ng, the u/v
 * convention, and the production watertight test against the independent
 * Cramer oracle on random rays.  Scene-level checks run with both
 * accelerators.
 */
#include "internal.h"
#include "testutil.h"
#include <float.h>

static const isect_accel accels[2] = {ISECT_ACCEL_SCAN, ISECT_ACCEL_BVH};

static isect_ray mkray(float ox, float oy, float oz, float dx, float dy, float dz, float tmin,
                       float tmax)
{
    isect_ray r = {{ox, oy, oz}, tmin, {dx, dy, dz}, tmax};
    return r;
}

static isect_scene *mesh_scene(const float *v, size_t nv, const uint32_t *ix, size_t nt,
                               isect_accel accel)
{
    isect_scene *s = NULL;
    CHECK_OK(isect_scene_create(&s));
    uint32_t id = 99;
    CHECK_OK(isect_scene_add_triangles(s, v, nv, 0, ix, nt, ISECT_BUFFER_COPY, &id));
    CHECK(id == 0);
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    CHECK_OK(isect_scene_commit(s, &o));
    return s;
}

/* One triangle, one ray, through the scene API (closest and any hit) and
 * through the production test directly; they must agree bit for bit. */
static isect_hit trace_tri(const float a[3], const float b[3], const float c[3], isect_ray ray,
                           isect_accel accel)
{
    float v[9];
    memcpy(v, a, 12);
    memcpy(v + 3, b, 12);
    memcpy(v + 6, c, 12);
    const uint32_t ix[3] = {0, 1, 2};
    isect_scene *s = mesh_scene(v, 3, ix, 1, accel);
    isect_hit h;
    CHECK_OK(isect_intersect1(s, &ray, &h));
    bool occ = h.t == 12345.0f; /* anything */
    CHECK_OK(isect_occluded1(s, &ray, &occ));
    CHECK(occ == (h.geom_id != ISECT_INVALID_ID));
    isect_ray_prep p;
    float t = 0, u = 0, w = 0;
    bool direct = isect__prepare_ray(&ray, &p) &&
                  isect__triangle_watertight(&p, a, b, c, ray.tmin, ray.tmax, &t, &u, &w);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    if (st.invalid_primitive_count == 0) {
        CHECK(direct == (h.geom_id == 0));
        if (direct && h.geom_id == 0)
            CHECK(t == h.t && u == h.u && w == h.v);
    }
    isect_scene_release(s);
    return h;
}

static void expect_hit(const isect_hit *h, float t, float u, float v, int line)
{
    CHECK_MSG(h->geom_id == 0 && h->prim_id == 0 && h->inst_id == ISECT_INVALID_ID,
              "line %d: expected a hit, got geom %u", line, h->geom_id);
    CHECK_MSG(h->t == t && h->u == u && h->v == v,
              "line %d: t,u,v = %.9g %.9g %.9g, expected %.9g %.9g %.9g", line, h->t, h->u, h->v, t,
              u, v);
}

static void expect_miss(const isect_hit *h, int line)
{
    CHECK_MSG(h->geom_id == ISECT_INVALID_ID && h->prim_id == ISECT_INVALID_ID && h->t == INFINITY &&
                  h->u == 0 && h->v == 0 && h->ng[0] == 0 && h->ng[1] == 0 && h->ng[2] == 0,
              "line %d: expected a miss, got t = %.9g", line, h->t);
}

#define HIT(h, t, u, v) expect_hit(&(h), t, u, v, __LINE__)
#define MISS(h) expect_miss(&(h), __LINE__)

static void test_basic(isect_accel accel)
{
    const float a[3] = {0, 0, 5}, b[3] = {1, 0, 5}, c[3] = {0, 1, 5};
    isect_hit h;

    /* interior, along +z and -z (both sides count) */
    h = trace_tri(a, b, c, mkray(0.25f, 0.5f, 0, 0, 0, 1, 0, INFINITY), accel);
    HIT(h, 5.0f, 0.25f, 0.5f);
    CHECK(h.ng[0] == 0 && h.ng[1] == 0 && h.ng[2] == 1.0f);
    h = trace_tri(a, b, c, mkray(0.25f, 0.5f, 10, 0, 0, -1, 0, INFINITY), accel);
    HIT(h, 5.0f, 0.25f, 0.5f);
    CHECK(h.ng[0] == 0 && h.ng[1] == 0 && h.ng[2] == 1.0f); /* ng does not flip */
    /* reversed winding: ng flips, u/v follow the corners */
    h = trace_tri(a, c, b, mkray(0.25f, 0.5f, 0, 0, 0, 1, 0, INFINITY), accel);
    HIT(h, 5.0f, 0.5f, 0.25f);
    CHECK(h.ng[2] == -1.0f);
    /* dir not unit: t in units of dir */
    h = trace_tri(a, b, c, mkray(0.25f, 0.5f, 0, 0, 0, 2, 0, INFINITY), accel);
    HIT(h, 2.5f, 0.25f, 0.5f);
    h = trace_tri(a, b, c, mkray(0.25f, 0.5f, 0, 0, 0, 0.125f, 0, INFINITY), accel);
    HIT(h, 40.0f, 0.25f, 0.5f);
    /* along the other axes: a triangle in the x = 3 plane */
    {
        const float p[3] = {3, 0, 0}, q[3] = {3, 2, 0}, r[3] = {3, 0, 4};
        h = trace_tri(p, q, r, mkray(0, 0.5f, 1, 1, 0, 0, 0, INFINITY), accel);
        HIT(h, 3.0f, 0.25f, 0.25f);
        CHECK(h.ng[0] == 8.0f && h.ng[1] == 0 && h.ng[2] == 0);
        h = trace_tri(p, q, r, mkray(10, 0.5f, 1, -2, 0, 0, 0, INFINITY), accel);
        HIT(h, 3.5f, 0.25f, 0.25f);
    }
    /* an oblique ray to an interior point: t ~ 1 */
    h = trace_tri(a, b, c, mkray(0, 0, 0, 0.25f, 0.5f, 5, 0, INFINITY), accel);
    CHECK(h.geom_id == 0);
    CHECK_NEAR(h.t, 1.0, 2e-7);
    CHECK_NEAR(h.u, 0.25, 1e-6);
    CHECK_NEAR(h.v, 0.5, 1e-6);

    /* edges and vertices count */
    h = trace_tri(a, b, c, mkray(0, 0.5f, 0, 0, 0, 1, 0, INFINITY), accel); /* edge a-c */
    HIT(h, 5.0f, 0.0f, 0.5f);
    h = trace_tri(a, b, c, mkray(0.5f, 0, 0, 0, 0, 1, 0, INFINITY), accel); /* edge a-b */
    HIT(h, 5.0f, 0.5f, 0.0f);
    h = trace_tri(a, b, c, mkray(0.5f, 0.5f, 0, 0, 0, 1, 0, INFINITY), accel); /* edge b-c */
    HIT(h, 5.0f, 0.5f, 0.5f);
    h = trace_tri(a, b, c, mkray(0.75f, 0.25f, 10, 0, 0, -1, 0, INFINITY), accel);
    HIT(h, 5.0f, 0.75f, 0.25f);
    h = trace_tri(a, b, c, mkray(0, 0, 0, 0, 0, 1, 0, INFINITY), accel); /* vertex a */
    HIT(h, 5.0f, 0.0f, 0.0f);
    h = trace_tri(a, b, c, mkray(1, 0, 0, 0, 0, 1, 0, INFINITY), accel); /* vertex b */
    HIT(h, 5.0f, 1.0f, 0.0f);
    h = trace_tri(a, b, c, mkray(0, 1, 0, 0, 0, 1, 0, INFINITY), accel); /* vertex c */
    HIT(h, 5.0f, 0.0f, 1.0f);
    /* oblique rays aimed at the vertices */
    h = trace_tri(a, b, c, mkray(-3, 2, 1, 4, -2, 4, 0, INFINITY), accel); /* to b */
    CHECK(h.geom_id == 0);
    CHECK_NEAR(h.t, 1.0, 2e-7);
    h = trace_tri(a, b, c, mkray(7, -3, -1, -7, 4, 6, 0, INFINITY), accel); /* to c */
    CHECK(h.geom_id == 0);
    CHECK_NEAR(h.t, 1.0, 2e-7);

    /* just outside, by one ulp */
    const float eps = 0x1p-24f;
    h = trace_tri(a, b, c, mkray(-0x1p-30f, 0.5f, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(0.5f, -0x1p-30f, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(0.5f, 0.5f + 2 * eps, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(1 + 2 * eps, 0, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(-1e-30f, -1e-30f, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    /* well outside */
    h = trace_tri(a, b, c, mkray(0.6f, 0.6f, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(-1, -1, 0, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    /* behind, and cut by the segment (inclusive ends) */
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 6, 0, 0, 1, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 0, 0, 0, 1, 0, 5), accel);
    HIT(h, 5.0f, 0.25f, 0.25f);
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 0, 0, 0, 1, 5, 5), accel);
    HIT(h, 5.0f, 0.25f, 0.25f);
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 0, 0, 0, 1, 0, nextafterf(5, 0)), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 0, 0, 0, 1, nextafterf(5, 6), INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 6, 0, 0, 1, -1, 0), accel);
    HIT(h, -1.0f, 0.25f, 0.25f);

    /* parallel: in the plane, and above it */
    h = trace_tri(a, b, c, mkray(-1, 0.25f, 5, 1, 0, 0, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(-1, -1, 5, 1, 1, 0, 0, INFINITY), accel); /* through a, in plane */
    MISS(h);
    h = trace_tri(a, b, c, mkray(-1, 0.25f, 5.5f, 1, 0, 0, 0, INFINITY), accel);
    MISS(h);
    h = trace_tri(a, b, c, mkray(0.25f, 0.25f, 4, 1, 1, 0, 0, INFINITY), accel);
    MISS(h);
}

/* Degenerate triangles never hit, whatever the ray; the stats count the
 * ones with repeated corners, non-finite corners and zero area. */
static void test_degenerate(isect_accel accel)
{
    const float P[][3] = {
        {0, 0, 5}, {1, 0, 5}, {0, 1, 5},         /* 0..2: a good triangle */
        {2, 0, 5}, {3, 0, 5},                    /* 3, 4: collinear with 0, 1 */
        {1, 2, 3}, {3, 5, 7}, {7, 11, 15},       /* 5..7: collinear, skew line */
        {NAN, 0, 5}, {INFINITY, 0, 5}, {0, -INFINITY, 5},
    };
    struct {
        uint32_t ix[3];
        bool counted; /* by invalid_primitive_count */
    } bad[] = {
        {{0, 0, 1}, true},  {{0, 1, 1}, true},   {{1, 0, 1}, true},  {{2, 2, 2}, true},
        {{0, 8, 1}, true},  {{0, 1, 9}, true},   {{10, 1, 2}, true}, {{8, 9, 10}, true},
        {{0, 1, 3}, true},  {{1, 4, 3}, true},   {{5, 6, 7}, true},  {{7, 5, 6}, true},
    };
    tu_rng rng;
    tu_seed(&rng, 3, 9);
    size_t nbad = sizeof bad / sizeof bad[0];
    for (size_t i = 0; i < nbad; i++) {
        const uint32_t *ix = bad[i].ix;
        isect_scene *s = mesh_scene(&P[0][0], sizeof P / sizeof P[0], ix, 1, accel);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.primitive_count == 1);
        CHECK_MSG(st.invalid_primitive_count == (bad[i].counted ? 1u : 0u),
                  "degenerate %zu: invalid count %zu", i, st.invalid_primitive_count);
        /* rays at the corners, the edge midpoints, the centroid and random
         * points of the triangle's box, from random origins */
        int hits = 0;
        for (int it = 0; it < 2000; it++) {
            float target[3], o[3];
            int k = it % 8;
            for (int d = 0; d < 3; d++) {
                float p0 = P[ix[0]][d], p1 = P[ix[1]][d], p2 = P[ix[2]][d];
                if (!isfinite(p0) || !isfinite(p1) || !isfinite(p2)) {
                    p0 = isfinite(p0) ? p0 : 0.5f, p1 = isfinite(p1) ? p1 : 0.5f;
                    p2 = isfinite(p2) ? p2 : 0.5f;
                }
                target[d] = k == 0 ? p0 : k == 1 ? p1 : k == 2 ? p2
                          : k == 3 ? 0.5f * (p0 + p1) : k == 4 ? 0.5f * (p1 + p2)
                          : k == 5 ? (p0 + p1 + p2) / 3
                          : tu_range(&rng, fminf(p0, fminf(p1, p2)) - 0.01f,
                                     fmaxf(p0, fmaxf(p1, p2)) + 0.01f);
            }
            tu_unit_vector(&rng, o);
            for (int d = 0; d < 3; d++)
                o[d] = target[d] + tu_range(&rng, 1, 20) * o[d];
            isect_ray r = mkray(o[0], o[1], o[2], target[0] - o[0], target[1] - o[1],
                                target[2] - o[2], 0, INFINITY);
            isect_hit h;
            bool occ = true;
            CHECK_OK(isect_intersect1(s, &r, &h));
            CHECK_OK(isect_occluded1(s, &r, &occ));
            hits += h.geom_id != ISECT_INVALID_ID || occ;
        }
        CHECK_MSG(hits == 0, "degenerate triangle %zu (%u %u %u): %d of 2000 rays hit it", i, ix[0],
                  ix[1], ix[2], hits);
        isect_scene_release(s);
    }
    /* a sliver that is not collinear is a triangle like any other */
    {
        const float sv[] = {0, 0, 5, 1, 0, 5, 2, 0x1p-20f, 5};
        const uint32_t six[] = {0, 1, 2};
        isect_scene *s = mesh_scene(sv, 3, six, 1, accel);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.invalid_primitive_count == 0);
        isect_hit h;
        isect_ray r = mkray(1.5f, 0.625f * 0x1p-20f, 0, 0, 0, 1, 0, INFINITY);
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 0 && h.t == 5.0f);
        r.org[1] = 0.45f * 0x1p-20f; /* below the edge (1,0)-(2,h) */
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == ISECT_INVALID_ID);
        isect_scene_release(s);
    }
    /* all of them in one mesh with good triangles around: the count adds
     * up, the good ones keep their prim_ids */
    uint32_t ix[3 * 16];
    size_t nt = 0;
    for (size_t i = 0; i < nbad; i++) {
        if (i % 3 == 0) { /* a good one */
            ix[3 * nt] = 0, ix[3 * nt + 1] = 1, ix[3 * nt + 2] = 2;
            nt++;
        }
        memcpy(&ix[3 * nt], bad[i].ix, sizeof bad[i].ix);
        nt++;
    }
    isect_scene *s = mesh_scene(&P[0][0], sizeof P / sizeof P[0], ix, nt, accel);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.primitive_count == nt);
    CHECK(st.invalid_primitive_count == nbad);
    CHECK(st.geometry_count == 1);
    CHECK(st.bounds_lower[0] == 0 && st.bounds_lower[1] == 0 && st.bounds_lower[2] == 5);
    CHECK(st.bounds_upper[0] == 1 && st.bounds_upper[1] == 1 && st.bounds_upper[2] == 5);
    isect_hit h;
    isect_ray r = mkray(0.25f, 0.25f, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.prim_id == 0 && h.t == 5.0f); /* equal t: the smallest prim_id */
    isect_scene_release(s);
}

static void conditioning(const isect_ray *r, const float a[3], const float b[3], const float c[3],
                         double *cosv, double *quality);

/* ng = (v1 - v0) x (v2 - v0) and the hit point is (1-u-v) v0 + u v1 + v v2. */
static void test_ng_and_uv(isect_accel accel)
{
    tu_rng rng;
    tu_seed(&rng, 5, 2);
    int hits = 0;
    for (int it = 0; it < 500; it++) {
        float v[9];
        for (int k = 0; k < 9; k++)
            v[k] = tu_range(&rng, -10, 10);
        const uint32_t ix[3] = {0, 1, 2};
        isect_scene *s = mesh_scene(v, 3, ix, 1, accel);
        float e1[3], e2[3];
        for (int k = 0; k < 3; k++) {
            e1[k] = v[3 + k] - v[k];
            e2[k] = v[6 + k] - v[k];
        }
        const float ng[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                             e1[0] * e2[1] - e1[1] * e2[0]};
        for (int j = 0; j < 4; j++) {
            float bu = tu_uniform(&rng), bv = tu_uniform(&rng);
            if (bu + bv > 1)
                bu = 1 - bu, bv = 1 - bv;
            float target[3], o[3];
            tu_unit_vector(&rng, o);
            for (int k = 0; k < 3; k++) {
                target[k] = (1 - bu - bv) * v[k] + bu * v[3 + k] + bv * v[6 + k];
                o[k] = target[k] + 30 * o[k];
            }
            isect_ray r = mkray(o[0], o[1], o[2], target[0] - o[0], target[1] - o[1],
                                target[2] - o[2], 0, INFINITY);
            isect_hit h;
            CHECK_OK(isect_intersect1(s, &r, &h));
            if (h.geom_id != 0)
                continue; /* grazing rays near an edge may miss */
            hits++;
            CHECK(h.ng[0] == ng[0] && h.ng[1] == ng[1] && h.ng[2] == ng[2]);
            float p[3];
            isect_hit_position(&r, &h, p);
            /* the float t of a grazing ray is off by ~ulp(30)/cos along the ray */
            double cosv, quality;
            conditioning(&r, v, v + 3, v + 6, &cosv, &quality);
            double tol = 1e-4 + 60 * 0x1p-24 / cosv;
            for (int k = 0; k < 3; k++) {
                double q = (1.0 - h.u - h.v) * v[k] + (double)h.u * v[3 + k] + (double)h.v * v[6 + k];
                CHECK_NEAR(p[k], q, tol);
                CHECK_NEAR(p[k], target[k], tol);
            }
            CHECK(h.u >= 0 && h.v >= 0 && h.u + h.v <= 1.0f + 1e-6f);
        }
        isect_scene_release(s);
    }
    CHECK_MSG(hits > 1900, "%d of 2000 hits", hits);
}

/* Long-double barycentrics of the line through the ray: how far inside (>0)
 * or outside (<0) the triangle the ray passes, as min(beta, gamma, alpha). */
static long double edge_margin(const isect_ray *r, const float a[3], const float b[3],
                               const float c[3])
{
    long double e1[3], e2[3], s[3], d[3];
    for (int i = 0; i < 3; i++) {
        e1[i] = (long double)b[i] - a[i];
        e2[i] = (long double)c[i] - a[i];
        s[i] = (long double)r->org[i] - a[i];
        d[i] = r->dir[i];
    }
    /* p = d x e2, q = s x e1 */
    long double p[3] = {d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2],
                        d[0] * e2[1] - d[1] * e2[0]};
    long double q[3] = {s[1] * e1[2] - s[2] * e1[1], s[2] * e1[0] - s[0] * e1[2],
                        s[0] * e1[1] - s[1] * e1[0]};
    long double det = p[0] * e1[0] + p[1] * e1[1] + p[2] * e1[2];
    long double beta = (p[0] * s[0] + p[1] * s[1] + p[2] * s[2]) / det;
    long double gamma = (q[0] * d[0] + q[1] * d[1] + q[2] * d[2]) / det;
    long double alpha = 1 - beta - gamma;
    long double m = beta < gamma ? beta : gamma;
    return m < alpha ? m : alpha;
}

/* How well the ray/triangle pair is conditioned: |cos| of the angle between
 * the ray and the normal, and the triangle's shape quality 2*area / (longest
 * edge)^2 (sin 60 deg for an equilateral, 0 for a sliver).  The float
 * watertight test loses precision as either goes to 0. */
static void conditioning(const isect_ray *r, const float a[3], const float b[3], const float c[3],
                         double *cosv, double *quality)
{
    double e1[3], e2[3], e3[3], n[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)b[k] - a[k];
        e2[k] = (double)c[k] - a[k];
        e3[k] = (double)c[k] - b[k];
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double nl = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double dl = sqrt((double)r->dir[0] * r->dir[0] + (double)r->dir[1] * r->dir[1] +
                     (double)r->dir[2] * r->dir[2]);
    *cosv = fabs(n[0] * r->dir[0] + n[1] * r->dir[1] + n[2] * r->dir[2]) / (nl * dl);
    double l1 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2];
    double l2 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
    double l3 = e3[0] * e3[0] + e3[1] * e3[1] + e3[2] * e3[2];
    double mx = l1 > l2 ? l1 : l2;
    mx = mx > l3 ? mx : l3;
    *quality = nl / mx;
}

/* The production (watertight) and the textbook (Cramer) tests agree on
 * random rays, except within a tiny band around the edges.  Triangles of
 * every shape (slivers included) at scales 0.01, 1, 100, some offset by
 * 1000; rays from 0.5 to 10 triangle sizes away, at any angle.  On the
 * well-conditioned pairs (|cos| >= 0.2, quality >= 0.2: the float test's
 * error is small there) the bounds of the brief hold strictly: hit/miss
 * differs only within 1e-5 (barycentric) of an edge or of a segment end, t
 * agrees to 1e-5 relative and u, v to 1e-5.  On all pairs the same holds
 * with 3e-6 / (cos * quality) for 1e-5 (measured worst: 3e-7), and
 * disagreements are counted. */
static void test_watertight_vs_cramer(void)
{
    tu_rng rng;
    tu_seed(&rng, 2024, 7);
    const int N = 400000;
    long both = 0, neither = 0, disagree = 0, good = 0;
    long bad_strict = 0, bad_loose = 0, t_strict = 0, t_loose = 0, uv_strict = 0, uv_loose = 0;
    long double worst_good = 0, worst_all = 0;
    for (int it = 0; it < N; it++) {
        float a[3], b[3], c[3];
        float scale = it % 3 == 0 ? 1.0f : it % 3 == 1 ? 100.0f : 0.01f;
        float off = it % 5 == 0 ? 1000.0f : 0.0f;
        for (int k = 0; k < 3; k++) {
            a[k] = off + scale * tu_range(&rng, -1, 1);
            b[k] = off + scale * tu_range(&rng, -1, 1);
            c[k] = off + scale * tu_range(&rng, -1, 1);
        }
        /* aim at a point of the triangle's plane, inside or a bit outside */
        float bu = tu_range(&rng, -0.2f, 1.2f), bv = tu_range(&rng, -0.2f, 1.2f);
        float target[3], o[3];
        tu_unit_vector(&rng, o);
        float dist = scale * tu_range(&rng, 0.5f, 10);
        for (int k = 0; k < 3; k++) {
            target[k] = a[k] + bu * (b[k] - a[k]) + bv * (c[k] - a[k]);
            o[k] = target[k] + dist * o[k];
        }
        isect_ray r = mkray(o[0], o[1], o[2], target[0] - o[0], target[1] - o[1], target[2] - o[2],
                            0, INFINITY);
        if (it % 7 == 0) { /* the segment ends near the hit */
            r.tmin = tu_range(&rng, 0, 0.5f);
            r.tmax = tu_range(&rng, 0.8f, 2.0f);
        }
        double cosv, q;
        conditioning(&r, a, b, c, &cosv, &q);
        bool well = cosv >= 0.2 && q >= 0.2;
        /* measured: error * cos * quality stays below 3e-7 */
        const double loose = 3e-6 / (cosv * q);
        good += well;
        isect_ray_prep p;
        CHECK(isect__prepare_ray(&r, &p));
        float tw = 0, uw = 0, vw = 0, tc = 0, uc = 0, vc = 0;
        bool w = isect__triangle_watertight(&p, a, b, c, r.tmin, r.tmax, &tw, &uw, &vw);
        bool cr = isect__triangle_cramer(&r, a, b, c, r.tmin, r.tmax, &tc, &uc, &vc);
        if (w && cr) {
            both++;
            double dt = fabs((double)tw - tc) / fabs(tc), duv = fmax(fabs(uw - uc), fabs(vw - vc));
            t_strict += well && !(dt <= 1e-5);
            uv_strict += well && !(duv <= 1e-5);
            t_loose += !(dt <= loose);
            uv_loose += !(duv <= loose);
        } else if (!w && !cr) {
            neither++;
        } else {
            disagree++;
            long double m = fabsl(edge_margin(&r, a, b, c));
            /* at a segment end instead: t within 1e-5 of tmin or tmax */
            float t = w ? tw : tc;
            double te = fmin(fabs((double)t - r.tmin), fabs((double)t - r.tmax)) / fabs(t);
            if (te <= 1e-5)
                continue;
            if (well && m > worst_good)
                worst_good = m;
            if (m * cosv * q > worst_all)
                worst_all = m * cosv * q;
            bad_strict += well && m > 1e-5L;
            bad_loose += m > loose;
        }
    }
    printf("watertight vs cramer: %d rays (%ld well conditioned): %ld both hit, %ld both miss, %ld "
           "disagree, at most %.3Lg from an edge on well-conditioned rays (%.3Lg * condition on all)\n",
           N, good, both, neither, disagree, worst_good, worst_all);
    CHECK(both > N / 5 && neither > N / 2 && good > N / 10);
    CHECK_MSG(bad_strict == 0, "%ld well-conditioned disagreements farther than 1e-5 from an edge",
              bad_strict);
    CHECK_MSG(bad_loose == 0, "%ld disagreements farther than 3e-6/(cos*quality) from an edge",
              bad_loose);
    CHECK_MSG(disagree <= N / 10000, "%ld disagreements", disagree);
    CHECK_MSG(t_strict == 0 && uv_strict == 0,
              "well conditioned: %ld t differ by > 1e-5 relative, %ld u/v by > 1e-5", t_strict,
              uv_strict);
    CHECK_MSG(t_loose == 0 && uv_loose == 0,
              "%ld t differ by > 3e-6/(cos*quality) relative, %ld u/v by more",
              t_loose, uv_loose);
}

/* Rays that hit exactly on the shared edge of two triangles that form a
 * quad: exactly one closest hit, reported by the smaller prim_id when t is
 * equal; never a miss. */
static void test_quad_edge(isect_accel accel)
{
    const float v[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    const uint32_t ix[] = {0, 1, 2, 0, 2, 3};
    isect_scene *s = mesh_scene(v, 4, ix, 2, accel);
    tu_rng rng;
    tu_seed(&rng, 77, 1);
    for (int it = 0; it < 2000; it++) {
        float x = tu_uniform(&rng); /* on the diagonal */
        float o[3];
        tu_unit_vector(&rng, o);
        if (o[2] < 0)
            o[2] = -o[2];
        if (o[2] < 0.05f)
            o[2] = 0.05f;
        isect_ray r = mkray(x + 5 * o[0], x + 5 * o[1], 5 * o[2], -5 * o[0], -5 * o[1], -5 * o[2], 0,
                            INFINITY);
        isect_hit h;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 0);
        bool occ = false;
        CHECK_OK(isect_occluded1(s, &r, &occ));
        CHECK(occ);
    }
    isect_hit h;
    isect_ray r = mkray(0.5f, 0.5f, 1, 0, 0, -1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.prim_id == 0 && h.t == 1.0f); /* tie: prim 0 */
    r = mkray(0.5f, 0.5f, -1, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.prim_id == 0 && h.t == 1.0f);
    isect_scene_release(s);
}

/* Triangles far from the origin (coordinates relative to it from 1e11 to
 * 3e37) and rays with very short directions (|d| down to 1e-38), where the
 * float test's T (cubic in the coordinates, times 1/d) or its edge
 * functions overflow: the float test missed every such triangle (from about
 * 7e12 on, and at t = 2e38 with |d| = 1e-38) and now redoes the test in
 * double.  Rays aimed well inside (barycentrics in [0.1, 0.8]) must hit,
 * with t within 1e-5 of the Cramer test's (double); rays aimed well
 * outside must miss. */
static void test_overflowing_float_steps(void)
{
    tu_rng rng;
    tu_seed(&rng, 77, 3);
    const float scales[] = {1e11f, 1e13f, 1e16f, 3e19f, 1e25f, 1e30f, 1e35f, 3e37f};
    const float dir_lens[] = {1.0f, 1e-20f, 1e-30f, 1e-36f, 1e-38f};
    long inside = 0, outside = 0;
    for (int si = 0; si < 8; si++)
        for (int di = 0; di < 5; di++)
            for (int it = 0; it < 400; it++) {
                /* short directions at small scales, so that t = distance / |d| stays
                 * below FLT_MAX (t about 2e-3 / |d|) */
                const float scale = di == 0 ? scales[si] : 1e-3f * (float)(si + 1);
                float a[3], b[3], c[3], o[3], dir[3];
                for (int k = 0; k < 3; k++) {
                    a[k] = scale * tu_range(&rng, -1, 1);
                    b[k] = scale * tu_range(&rng, -1, 1);
                    c[k] = scale * tu_range(&rng, -1, 1);
                }
                const bool in = it % 2 == 0;
                const float bu = in ? tu_range(&rng, 0.1f, 0.45f) : tu_range(&rng, 1.3f, 2.0f);
                const float bv = in ? tu_range(&rng, 0.1f, 0.35f) : tu_range(&rng, -1.0f, -0.3f);
                float target[3];
                tu_unit_vector(&rng, o);
                for (int k = 0; k < 3; k++) {
                    target[k] = a[k] + bu * (b[k] - a[k]) + bv * (c[k] - a[k]);
                    o[k] = target[k] + scale * 2.0f * o[k];
                    dir[k] = (target[k] - o[k]) / (2.0f * scale) * dir_lens[di];
                }
                isect_ray r = mkray(o[0], o[1], o[2], dir[0], dir[1], dir[2], 0, INFINITY);
                double cosv, q;
                conditioning(&r, a, b, c, &cosv, &q);
                if (!(cosv >= 0.2 && q >= 0.2))
                    continue; /* the float rounding of o and target can move a sliver's hit */
                isect_ray_prep p;
                CHECK(isect__prepare_ray(&r, &p));
                float tw = 0, uw = 0, vw = 0, tc = 0, uc = 0, vc = 0;
                /* the prepared interval, as the library passes it (tmax clamped to FLT_MAX) */
                const bool w = isect__triangle_watertight(&p, a, b, c, p.ray.tmin, p.ray.tmax, &tw, &uw, &vw);
                const bool cr = isect__triangle_cramer(&r, a, b, c, p.ray.tmin, p.ray.tmax, &tc, &uc, &vc);
                if (in) {
                    inside++;
                    CHECK_MSG(w && cr, "scale %g, |d| %g: watertight %d, cramer %d (aimed inside)",
                              (double)scale, (double)dir_lens[di], (int)w, (int)cr);
                    if (w && cr)
                        CHECK_MSG(fabs((double)tw - tc) <= 1e-5 * fabs(tc) && fabs(uw - uc) <= 1e-5 &&
                                      fabs(vw - vc) <= 1e-5,
                                  "scale %g, |d| %g: t %g against %g, u %g / %g, v %g / %g", (double)scale,
                                  (double)dir_lens[di], (double)tw, (double)tc, (double)uw, (double)uc,
                                  (double)vw, (double)vc);
                } else {
                    outside++;
                    CHECK_MSG(!w, "scale %g, |d| %g: a hit at t = %g aimed outside", (double)scale,
                              (double)dir_lens[di], (double)tw);
                }
            }
    printf("overflowing float steps: %ld rays aimed inside, %ld outside\n", inside, outside);
    CHECK(inside > 2000 && outside > 2000);
    /* fuzz_rays: a ray almost parallel to a 1e30 triangle's plane, whose
     * double test finds a hit (its t mostly rounding, as any test's is
     * there) and whose t refined from the plane is -3.8e44; the refined t
     * is clamped to the finite interval, [-FLT_MAX, tmax], not -inf */
    const float v[9] = {-1e30f, -1e30f, 50, 1e30f, -1e30f, 50, 0, 1e30f, 50};
    const uint32_t ix[3] = {0, 1, 2};
    const isect_ray r = {{0x1.0a3d7p-3f, -0x1.0a3d7p-3f, 1.0f}, -INFINITY,
                         {0x1.e0b7fep-126f, -0x1.08p-143f, -0x1.fcp-143f}, -0x1.f8p-144f};
    for (int a = 0; a < 2; a++) {
        isect_scene *sc = mesh_scene(v, 3, ix, 1, accels[a]);
        isect_hit h;
        CHECK_OK(isect_intersect1(sc, &r, &h));
        CHECK_MSG(h.geom_id == ISECT_INVALID_ID || (isfinite(h.t) && h.t >= -FLT_MAX && h.t <= r.tmax),
                  "a hit at t = %g", (double)h.t);
        isect_scene_release(sc);
    }
}

/* isect__ray_axes (a table, shared by every kernel, so the differential
 * tests cannot see it wrong) against its definition: kz the largest |d|
 * component, ties to the later axis except that x beats y only strictly
 * (kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2)), kx, ky the next
 * axes round; every order and tie of three magnitudes, and the prepared
 * ray's axes and shear for each. */
static void test_ray_axes(void)
{
    const float m[3] = {0.5f, 1.0f, 2.0f};
    for (int i = 0; i < 27; i++) {
        const float ax = m[i % 3], ay = m[i / 3 % 3], az = m[i / 9];
        const int want_z = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
        int kx, ky, kz;
        isect__ray_axes(ax, ay, az, &kx, &ky, &kz);
        CHECK_MSG(kz == want_z && kx == (want_z + 1) % 3 && ky == (want_z + 2) % 3,
                  "axes of |d| = (%g, %g, %g): %d %d %d, want kz %d", ax, ay, az, kx, ky, kz, want_z);
        for (int sign = 0; sign < 8; sign++) {
            const isect_ray r = {{0.0f, 0.0f, 0.0f}, 0.0f,
                                 {sign & 1 ? -ax : ax, sign & 2 ? -ay : ay, sign & 4 ? -az : az}, INFINITY};
            isect_ray_prep p;
            CHECK(isect__prepare_ray(&r, &p));
            CHECK(p.kz == want_z && p.Sz == 1.0f / r.dir[want_z] &&
                  p.Sx == r.dir[(want_z + 1) % 3] / r.dir[want_z] && p.Sy == r.dir[(want_z + 2) % 3] / r.dir[want_z]);
        }
    }
}

int main(void)
{
    for (int a = 0; a < 2; a++) {
        test_basic(accels[a]);
        test_degenerate(accels[a]);
        test_ng_and_uv(accels[a]);
        test_quad_edge(accels[a]);
    }
    test_watertight_vs_cramer();
    test_overflowing_float_steps();
    test_ray_axes();
    return tu_finish("test_triangle");
}
