/*
 * test_bvh_degenerate.c — the BVH on degenerate input, always against the
 * scan: empty scene, a single primitive of each kind, a million coincident
 * triangles (bounded build time, leaves within the bound, depth within the
 * limit), spheres all at one point, zero-area and invalid triangles mixed
 * in, coordinates at 1e-20 and 1e20, a scene spanning 1e-20..1e20 on a log
 * scale (depth stress), infinite user bounds, the max_leaf_size bound, and
 * the hard rays for the slab test: zero direction components with origins
 * exactly on box planes (0 * inf = NaN), tmin = tmax at an exact hit, rays
 * in a triangle's plane, subnormal direction components, negative tmin;
 * spheres reaching past FLT_MAX; user boxes reaching to infinity, where a
 * plane minus the ray origin exceeds FLT_MAX; user hits at t = -0 from just
 * outside a box face; rays with only denormal direction components;
 * triangles far from the ray origins and very short directions, where the
 * float triangle test overflows; huge directions, where its depths
 * underflow.
 */
#define _POSIX_C_SOURCE 200809L
#include "test_bvh_common.h"
#include "wide.h"

#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The scan's answers to rays on t. */
/* scan + BVH (default and a second variant), validator, compare */
static void compare_all(const tscene *t, const isect_ray *rays, size_t n, const char *name)
{
    answers a = scan_answers(t, rays, n);
    const isect_build_options opts[3] = {bvh_opts(ISECT_BUILD_DEFAULT, 0, 0), bvh_opts(ISECT_BUILD_FAST, 1, 1),
                                         bvh_opts(ISECT_BUILD_HIGH, 7, 2)};
    for (int i = 0; i < 4; i++) {
        /* variants 0-2 traverse the binary tree itself, 3 the wide tree */
        use_binary_traversal(i < 3);
        isect_scene *s = ts_build(t, &opts[i < 3 ? i : 0]);
        use_binary_traversal(false);
        char what[128];
        snprintf(what, sizeof what, "%s [variant %d]", name, i);
        check_valid(s, what);
        diff_answers(&a, s, rays, what);
        isect_scene_release(s);
    }
    answers_free(&a);
}

static void random_and_camera(tu_rng *rng, const tscene *t, size_t n, const char *name)
{
    isect_build_options so = scan_opts();
    isect_scene *ref = ts_build(t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(ref, &st));
    isect_scene_release(ref);
    isect_ray *rays = malloc(2 * n * sizeof *rays);
    gen_random_rays(rng, &st, rays, n);
    gen_camera_rays(rng, &st, rays + n, n);
    compare_all(t, rays, 2 * n, name);
    free(rays);
}

static void test_empty(void)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_commit(s, NULL));
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.accel == ISECT_ACCEL_BVH && st.node_count == 0 && st.leaf_count == 0 && st.sah_cost == 0.0);
    check_valid(s, "empty");
    isect_ray r = {{0, 0, 0}, 0.0f, {0, 0, 1}, INFINITY};
    isect_hit h;
    bool oc = true;
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK_OK(isect_occluded1(s, &r, &oc));
    CHECK(h.geom_id == ISECT_INVALID_ID && h.t == INFINITY && !oc);
    isect_scene_release(s);

    /* only invalid primitives: also an empty tree */
    float v[9] = {0, 0, 0, 0, 0, 0, 1, 1, 1}; /* two equal corners */
    uint32_t ix[3] = {0, 1, 2};
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, v, 3, 0, ix, 1, 0, NULL));
    CHECK_OK(isect_scene_commit(s, NULL));
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count == 1 && st.node_count == 0);
    check_valid(s, "all invalid");
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == ISECT_INVALID_ID);
    isect_scene_release(s);
}

static void test_single(tu_rng *rng)
{
    const char kinds[4] = {'t', 's', 'u', 'b'};
    for (int k = 0; k < 4; k++) {
        tscene t = {0};
        if (kinds[k] == 't')
            ts_soup(&t, rng, 1, 0, 1.0f);
        else if (kinds[k] == 'b')
            ts_boxes(&t, rng, 1, 1.0f);
        else
            ts_spheres(&t, kinds[k], rng, 1, 0, 1.0f);
        isect_build_options o = bvh_opts(ISECT_BUILD_DEFAULT, 0, 0);
        isect_scene *s = ts_build(&t, &o);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.node_count == 1 && st.leaf_count == 1 && st.max_depth == 1 && st.max_leaf_primitives == 1);
        CHECK(fabs(st.sah_cost - 1.0) < 1e-12);
        isect_scene_release(s);
        char name[32];
        snprintf(name, sizeof name, "single %c", kinds[k]);
        random_and_camera(rng, &t, 500, name);
        ts_free(&t);
    }
}

/* n copies of the same (non-degenerate) triangle, as one mesh */
static void test_coincident_triangles(tu_rng *rng)
{
    size_t n = tu_scaled(1000000);
    tscene t = {0};
    float *v;
    uint32_t *ix;
    ts_add_mesh(&t, 3, n, &v, &ix);
    const float tri[9] = {0.1f, 0.2f, 0.3f, 0.9f, 0.25f, 0.3f, 0.4f, 0.8f, 0.35f};
    memcpy(v, tri, sizeof tri);
    for (size_t i = 0; i < n; i++)
        ix[3 * i] = 0, ix[3 * i + 1] = 1, ix[3 * i + 2] = 2;
    for (unsigned threads = 1; threads <= 2; threads++) {
        isect_build_options o = bvh_opts(ISECT_BUILD_DEFAULT, 0, threads);
        double t0 = now();
        isect_scene *s = ts_build(&t, &o);
        double dt = now() - t0;
        check_valid(s, "coincident triangles");
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.max_leaf_primitives <= ISECT_BVH_DEFAULT_LEAF);
        CHECK(st.max_depth <= ISECT_BVH_MAX_DEPTH);
        CHECK_MSG(dt < 20.0, "%zu coincident triangles took %.1f s to build", n, dt);
        printf("coincident: %zu triangles, %u threads: build %.3f s, depth %zu, leaves %zu\n", n, threads, dt,
               st.max_depth, st.leaf_count);
        isect_scene_release(s);
    }
    /* a few rays against the scan (every leaf is visited: O(n) per ray) */
    isect_ray rays[24];
    for (int i = 0; i < 24; i++) {
        isect_ray r = {{tu_range(rng, 0.3f, 0.6f), tu_range(rng, 0.3f, 0.5f), 2.0f}, 0.0f, {0, 0, -1}, INFINITY};
        if (i % 3 == 1)
            r.dir[0] = tu_range(rng, -0.1f, 0.1f);
        if (i % 4 == 3)
            r.org[2] = -2.0f, r.dir[2] = 1.0f;
        rays[i] = r;
    }
    compare_all(&t, rays, 24, "coincident triangles");
    ts_free(&t);
}

static void test_coincident_spheres(tu_rng *rng)
{
    size_t n = tu_scaled(100000);
    tscene t = {0};
    float *sp = ts_spheres(&t, 's', rng, n, 0, 1.0f);
    for (size_t i = 0; i < n; i++)
        sp[4 * i] = 0.5f, sp[4 * i + 1] = -0.25f, sp[4 * i + 2] = 1.0f, sp[4 * i + 3] = 0.125f;
    random_and_camera(rng, &t, 40, "coincident spheres");
    /* user point-like boxes at one point too */
    tscene b = {0};
    ts_boxes(&b, rng, n / 10 + 1, 1.0f);
    for (size_t i = 0; i < b.ubcount[0]; i++)
        for (int k = 0; k < 6; k++)
            b.ubox[0][6 * i + k] = 0.25f;
    isect_ray rays[8];
    for (int i = 0; i < 8; i++) {
        isect_ray r = {{0.25f, 0.25f, -1.0f}, 0.0f, {0, 0, 1}, INFINITY};
        if (i & 1)
            r.org[0] = 0.0f, r.dir[0] = 0.25f; /* through the point, oblique */
        if (i & 2)
            r.org[1] = 0.3f;                   /* misses */
        rays[i] = r;
    }
    compare_all(&b, rays, 8, "coincident point boxes");
    ts_free(&t);
    ts_free(&b);
}

/* zero-area (collinear, distinct corners) and non-finite triangles mixed
 * with ordinary ones */
static void test_zero_area(tu_rng *rng)
{
    size_t n = tu_scaled(20000);
    tscene t = {0};
    ts_soup(&t, rng, n, 0, 1.0f);
    float *v = t.verts[0];
    for (size_t i = 0; i < n; i += 3) {
        float *p = &v[9 * i];
        if (i % 2) {
            for (int k = 0; k < 3; k++)
                p[6 + k] = 0.5f * p[k] + 0.5f * p[3 + k]; /* collinear */
        } else if (i % 9 == 0) {
            p[4] = NAN;
        } else if (i % 15 == 0) {
            p[0] = INFINITY;
        } else {
            memcpy(p + 3, p, 3 * sizeof(float)); /* two equal corners */
        }
    }
    random_and_camera(rng, &t, 1500, "zero-area triangles");
    ts_free(&t);
}

static void test_scales(tu_rng *rng)
{
    const float scales[4] = {1e-20f, 1e-10f, 1e10f, 1e20f};
    for (int i = 0; i < 4; i++) {
        tscene t = {0};
        ts_soup(&t, rng, tu_scaled(5000), 1, scales[i]);
        ts_spheres(&t, 's', rng, tu_scaled(500), 0, scales[i]);
        ts_boxes(&t, rng, 50, scales[i]);
        char name[48];
        snprintf(name, sizeof name, "scale %g", (double)scales[i]);
        random_and_camera(rng, &t, 1500, name);
        ts_free(&t);
    }
}

/* spheres at x = +-2^k spanning 1e-20..1e20: a badly skewed distribution */
static void test_log_scale(tu_rng *rng)
{
    tscene t = {0};
    size_t n = 2000;
    float *sp = ts_spheres(&t, 's', rng, n, 0, 1.0f);
    for (size_t i = 0; i < n; i++) {
        float x = ldexpf(1.0f, -66 + (int)(i * 132 / n)) * (1.0f + (float)(i % 7) / 8.0f);
        sp[4 * i] = (i % 2) ? x : -x;
        sp[4 * i + 1] = (i % 3 == 0) ? x : 0.0f;
        sp[4 * i + 2] = 0.0f;
        sp[4 * i + 3] = 0.25f * x;
    }
    isect_build_options o = bvh_opts(ISECT_BUILD_HIGH, 1, 0);
    isect_scene *s = ts_build(&t, &o);
    check_valid(s, "log scale");
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.max_depth <= ISECT_BVH_MAX_DEPTH);
    isect_scene_release(s);
    /* rays from near the origin in every direction, and along the x axis */
    size_t nr = 3000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    for (size_t i = 0; i < nr; i++) {
        isect_ray *r = &rays[i];
        float sc = ldexpf(1.0f, -66 + (int)(tu_next(rng) % 132));
        for (int k = 0; k < 3; k++)
            r->org[k] = (k == 2) ? 0.0f : tu_range(rng, -sc, sc);
        tu_unit_vector(rng, r->dir);
        if (i % 3 == 0)
            r->dir[1] = r->dir[2] = 0.0f, r->org[1] = r->org[2] = 0.0f;
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "log scale");
    free(rays);
    ts_free(&t);
}

/* a user plane with infinite bounds plus ordinary geometry */
static void plane_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    (void)user;
    lo[0] = lo[1] = -INFINITY;
    hi[0] = hi[1] = INFINITY;
    lo[2] = hi[2] = (float)prim * 0.5f - 0.25f;
}

static bool plane_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    (void)user;
    float z = (float)prim * 0.5f - 0.25f;
    if (ray->dir[2] == 0.0f)
        return false;
    float t = (float)(((double)z - ray->org[2]) / ray->dir[2]);
    if (!(t >= ray->tmin && t <= ray->tmax))
        return false;
    hit->t = t;
    hit->u = hit->v = 0.0f;
    hit->ng[0] = hit->ng[1] = 0.0f;
    hit->ng[2] = 1.0f;
    return true;
}

static void test_infinite_bounds(tu_rng *rng)
{
    tscene t = {0};
    ts_soup(&t, rng, 3000, 0, 1.0f);
    ts_spheres(&t, 's', rng, 300, 0, 1.0f);
    isect_build_options so = scan_opts();
    size_t nr = 3000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    isect_scene *tmp = ts_build(&t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(tmp, &st));
    isect_scene_release(tmp);
    gen_random_rays(rng, &st, rays, nr);
    const isect_build_options opts[4] = {so, bvh_opts(ISECT_BUILD_DEFAULT, 0, 0), bvh_opts(ISECT_BUILD_FAST, 1, 1),
                                         bvh_opts(ISECT_BUILD_HIGH, 3, 2)};
    answers ref = {0};
    for (int i = 0; i < 5; i++) {
        use_binary_traversal(i < 4);
        isect_scene *s = NULL;
        CHECK_OK(isect_scene_create(&s));
        isect_user_geometry ug = {plane_bounds, plane_intersect, NULL, NULL};
        CHECK_OK(isect_scene_add_user(s, &ug, 3, NULL));
        CHECK_OK(isect_scene_add_triangles(s, t.verts[0], t.vcount[0], 0, t.idx[0], t.tcount[0], 0, NULL));
        CHECK_OK(isect_scene_add_spheres(s, t.spheres[0], t.scount[0], 0, 0, NULL));
        CHECK_OK(isect_scene_commit(s, &opts[i < 4 ? i : 1]));
        use_binary_traversal(false);
        if (i == 0) {
            ref = answers_of(s, rays, nr);
            CHECK(answers_hits(&ref) > nr / 2);
        } else {
            check_valid(s, "infinite bounds");
            diff_answers(&ref, s, rays, "infinite bounds");
        }
        isect_scene_release(s);
    }
    answers_free(&ref);
    free(rays);
    ts_free(&t);
}

static void test_leaf_bound(void)
{
    float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    uint32_t ix[3] = {0, 1, 2};
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, v, 3, 0, ix, 1, 0, NULL));
    isect_build_options o = bvh_opts(ISECT_BUILD_DEFAULT, ISECT_BVH_MAX_LEAF + 1, 0);
    CHECK_STATUS(isect_scene_commit(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(strstr(isect_last_error(), "max_leaf_size") != NULL);
    isect_hit h;
    isect_ray r = {{0.2f, 0.2f, 1}, 0, {0, 0, -1}, INFINITY};
    CHECK_STATUS(isect_intersect1(s, &r, &h), ISECT_ERROR_INVALID_OPERATION);
    o.max_leaf_size = ISECT_BVH_MAX_LEAF;
    CHECK_OK(isect_scene_commit(s, &o));
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.prim_id == 0);
    check_valid(s, "leaf bound");
    isect_scene_release(s);
}

/* Axis-aligned geometry and rays whose origins lie exactly on box planes
 * with zero direction components: (plane - o) * inf = 0 * inf = NaN. */
static void test_slab_edge_cases(tu_rng *rng)
{
    tscene t = {0};
    ts_grid(&t, 16, 1.0f, true); /* flat grid z = 0, vertices at multiples of 1/8 */
    ts_boxes(&t, rng, 64, 1.0f);
    for (size_t i = 0; i < 64; i++) {
        /* unit-aligned boxes on a lattice of 1/8 */
        float *b = &t.ubox[0][6 * i];
        for (int k = 0; k < 3; k++) {
            b[k] = (float)((int)(i >> (2 * k)) % 4 - 2) * 0.125f;
            b[3 + k] = b[k] + 0.125f;
        }
    }
    size_t nr = 6000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    for (size_t i = 0; i < nr; i++) {
        isect_ray *r = &rays[i];
        /* origins on the lattice (on planes of many boxes) */
        for (int k = 0; k < 3; k++)
            r->org[k] = (float)((int)(tu_next(rng) % 33) - 16) * 0.125f;
        if (i % 4 == 0)
            r->org[tu_next(rng) % 3] += tu_range(rng, -0.1f, 0.1f);
        memset(r->dir, 0, sizeof r->dir);
        int ax = (int)(tu_next(rng) % 3);
        r->dir[ax] = (tu_next(rng) & 1) ? 1.0f : -1.0f;
        if (i % 3 == 1) /* two non-zero components */
            r->dir[(ax + 1) % 3] = (tu_next(rng) & 1) ? 0.5f : -0.5f;
        if (i % 5 == 2) /* signed zeros */
            r->dir[(ax + 2) % 3] = -0.0f;
        if (i % 17 == 3) /* subnormal component: its slab is ignored */
            r->dir[(ax + 1) % 3] = ((tu_next(rng) & 1) ? 1.0f : -1.0f) * 1e-40f;
        r->tmin = 0.0f;
        r->tmax = INFINITY;
        switch (i % 9) {
        case 1: r->tmin = -1.0f; break;
        case 2: r->tmax = 1.0f; break;
        case 3: r->tmin = r->tmax = fabsf(r->org[2]); break; /* exact hit of z = 0 when dir = -+z */
        case 4: r->org[2] = 0.0f; r->dir[2] = 0.0f; break;   /* in the plane of the grid */
        default: break;
        }
    }
    compare_all(&t, rays, nr, "slab edge cases");
    free(rays);

    /* tmin = tmax exactly at the hit, and hits exactly at t = 0 */
    isect_ray exact[6] = {
        {{0.3f, 0.3f, 1.0f}, 1.0f, {0, 0, -1}, 1.0f},
        {{0.3f, 0.3f, 0.0f}, 0.0f, {0, 0, -1}, 0.0f},
        {{0.3f, 0.3f, 0.0f}, 0.0f, {0, 0, 1}, INFINITY},
        {{0.25f, 0.25f, 2.0f}, 1.0f, {0, 0, -0.5f}, 4.0f},
        {{0.25f, 0.25f, 2.0f}, 4.0f, {0, 0, -0.5f}, 4.0f},
        {{0.25f, 0.25f, -3.0f}, -8.0f, {0, 0, -1}, -3.0f},
    };
    compare_all(&t, exact, 6, "exact t");
    isect_build_options o = bvh_opts(ISECT_BUILD_DEFAULT, 0, 0);
    use_binary_traversal(true);
    isect_scene *s = ts_build(&t, &o);
    use_binary_traversal(false);
    isect_hit h;
    CHECK_OK(isect_intersect1(s, &exact[0], &h));
    CHECK(h.geom_id == 0 && h.t == 1.0f);
    CHECK_OK(isect_intersect1(s, &exact[1], &h));
    CHECK(h.geom_id == 0 && h.t == 0.0f);
    isect_scene_release(s);
    ts_free(&t);
}

/* huge coordinates: geometry at 1e20 seen from far away and from inside */
static void test_huge_rays(tu_rng *rng)
{
    tscene t = {0};
    ts_soup(&t, rng, 4000, 0, 1e20f);
    ts_spheres(&t, 's', rng, 400, 0, 1e20f);
    size_t nr = 2000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    for (size_t i = 0; i < nr; i++) {
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++)
            r->org[k] = tu_range(rng, -3e20f, 3e20f);
        tu_unit_vector(rng, r->dir);
        float len = ldexpf(1.0f, (int)(tu_next(rng) % 120) - 60);
        for (int k = 0; k < 3; k++)
            r->dir[k] *= len;
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "huge coordinates");
    free(rays);
    ts_free(&t);
}

/* Spheres at the edge of the float range: centres at +-FLT_MAX (and 1e38),
 * radii from 1 to 1e38.  Part of each sphere lies beyond FLT_MAX, where the
 * double ray/sphere test still hits it (from an origin at FLT_MAX with a
 * negative tmin, say); the BVH's boxes must reach past FLT_MAX (to inf) or
 * they cull those hits.  Found by fuzz_scene (the ray and sphere of the
 * first case below). */
static void test_spheres_at_float_limit(tu_rng *rng)
{
    const float M = FLT_MAX;
    const float centre[] = {M, -M, 1e38f, -2.5f, 0.0f};
    const float radius[] = {1.0f, 3.5f, 1e30f, 1e38f};
    tscene t = {0};
    enum { NS = 120 };
    float *sp = ts_spheres(&t, 's', rng, NS, 0, 1.0f); /* values replaced below */
    sp[0] = M, sp[1] = M, sp[2] = -2.5f, sp[3] = 3.5f;
    for (size_t i = 1; i < NS; i++)
        for (int k = 0; k < 4; k++)
            sp[4 * i + k] = k < 3 ? centre[tu_next(rng) % 5] : radius[tu_next(rng) % 4];
    size_t nr = 3000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    rays[0] = (isect_ray){{M, M, -6.25f}, -8.0f, {-4.5f, -5.25f, -7.5f}, INFINITY};
    for (size_t i = 1; i < nr; i++) {
        isect_ray *r = &rays[i];
        const float *c = &sp[4 * (tu_next(rng) % NS)];
        for (int k = 0; k < 3; k++)
            r->org[k] = (tu_next(rng) % 2) ? c[k] + tu_range(rng, -8.0f, 8.0f) * c[3] : centre[tu_next(rng) % 5];
        tu_unit_vector(rng, r->dir);
        r->tmin = (tu_next(rng) % 2) ? -INFINITY : 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "spheres at the float limit");
    answers a = scan_answers(&t, rays, nr);
    CHECK(a.hits[0].geom_id == 0 && a.hits[0].prim_id == 0); /* the fuzzer's ray hits its sphere */
    CHECK(answers_hits(&a) > nr / 10);
    answers_free(&a);
    free(rays);
    ts_free(&t);
}

/* Every wide kernel this CPU runs (forced through ISECT_KERNEL, which a
 * commit reads), on t built at each of the nq qualities qs: the answers to
 * rays must be ref's (the scan's), byte for byte.  The caller's
 * ISECT_KERNEL is restored. */
static void diff_every_kernel(const tscene *t, const answers *ref, const isect_ray *rays,
                              const isect_build_quality *qs, int nq, const char *label)
{
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    const char *saved = getenv("ISECT_KERNEL");
    char keep[64] = "";
    if (saved)
        snprintf(keep, sizeof keep, "%s", saved);
    for (int k = 0; kernels[k]; k++)
        for (int qi = 0; qi < nq; qi++) {
            setenv("ISECT_KERNEL", kernels[k]->name, 1);
            isect_build_options o = bvh_opts(qs[qi], 0, 0);
            isect_scene *s = ts_build(t, &o);
            char what[128];
            snprintf(what, sizeof what, "%s, %s kernel, quality %d", label, kernels[k]->name, (int)qs[qi]);
            diff_answers(ref, s, rays, what);
            isect_scene_release(s);
        }
    if (saved)
        setenv("ISECT_KERNEL", keep, 1);
    else
        unsetenv("ISECT_KERNEL");
}

/* Triangles with corners at FLT_MAX (fuzz_scene's input, robustness fix
 * 14): a hit on one of them can lie a hair beyond FLT_MAX, so the padded
 * triangle boxes must reach +-inf there rather than stop at +-FLT_MAX.
 * The fuzzer's scene (18 vertices, 91 triangles) and ray, and rays from
 * and towards the float limit; binary traversal, every wide kernel and
 * quality, against the scan. */
static void test_triangles_at_float_limit(tu_rng *rng)
{
    const float M = FLT_MAX;
    static const float verts[] = {
        M, -0x1.8p+2f, 0x1.8p+1f,
        M, -0x1.ep+1f, -0x1p+3f,
        -0x1.fp+2f, -0x1p+3f, -0x1p+3f,
        -0x1.9p+2f, M, M,
        M, M, M,
        M, M, M,
        M, M, 0x1.16c2p-133f,
        0x1p-126f, 0x1.3p+2f, M,
        M, M, 0x1.ep+2f,
        M, M, -0x1.3p+2f,
        M, M, M,
        M, -0x1p+0f, M,
        M, M, 0x1p-126f,
        0x1.3p+2f, M, M,
        M, -0x1p+3f, -0x1.ap+2f,
        M, M, M,
        M, M, M,
        0x1.8p-1f, -0x1.cp+2f, 0x1.8p+1f,
    };
    static const uint32_t idx[] = {
        1, 9, 9, 9, 9, 10, 4, 8, 1, 8, 0, 14, 14, 6, 8, 8, 11, 13, 16, 10, 9, 0, 5, 0,
        5, 3, 14, 1, 11, 11, 11, 4, 5, 12, 2, 5, 13, 7, 0, 11, 5, 0, 7, 0, 11, 5, 0, 8,
        8, 11, 16, 7, 3, 0, 1, 15, 4, 3, 0, 13, 10, 8, 14, 10, 17, 5, 15, 3, 1, 17, 5, 16,
        3, 3, 7, 7, 5, 6, 7, 12, 8, 7, 12, 2, 16, 8, 1, 0, 13, 12, 10, 6, 1, 13, 16, 10,
        5, 15, 1, 0, 5, 13, 6, 1, 9, 13, 10, 9, 7, 5, 15, 6, 4, 4, 4, 4, 9, 4, 4, 4,
        4, 0, 4, 2, 1, 1, 4, 14, 14, 14, 0, 14, 14, 0, 0, 14, 14, 0, 14, 0, 1, 2, 0, 2,
        3, 11, 16, 4, 9, 11, 17, 12, 4, 4, 10, 4, 4, 9, 13, 6, 7, 0, 2, 16, 0, 14, 3, 4,
        3, 7, 4, 4, 4, 9, 8, 13, 0, 11, 2, 6, 16, 4, 1, 2, 17, 4, 8, 15, 14, 8, 13, 0,
        11, 2, 1, 4, 3, 2, 16, 6, 9, 17, 1, 11, 3, 7, 5, 14, 10, 4, 1, 5, 14, 8, 13, 7,
        1, 2, 6, 1, 13, 1, 10, 4, 1, 16, 4, 7, 15, 4, 12, 12, 4, 16, 9, 14, 1, 3, 3, 3,
        14, 2, 14, 3, 16, 3, 8, 13, 0, 11, 2, 6, 16, 4, 1, 2, 17, 4, 8, 15, 15, 8, 13, 0,
        11, 2, 1, 4, 3, 7, 2, 16, 6,
    };
    tscene t = {0};
    _Static_assert(sizeof verts == 18 * 3 * sizeof(float) && sizeof idx == 91 * 3 * sizeof(uint32_t), "sizes");
    ts_mesh_from_arrays(&t, verts, 18, idx, 91);
    const size_t nr = 2000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    rays[0] = (isect_ray){{M, 0x1.ep+2f, M}, -0x1.2p+2f, {M, 0x1.dp+2f, -0x1.0000fep-53f}, INFINITY};
    const float pick[] = {M, -M, 0x1.ep+2f, -1.0f, 1e38f, 0.0f};
    for (size_t i = 1; i < nr; i++) {
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++) {
            r->org[k] = pick[tu_next(rng) % 6];
            r->dir[k] = (tu_next(rng) % 2) ? pick[tu_next(rng) % 6] : tu_range(rng, -1.0f, 1.0f);
        }
        r->tmin = (tu_next(rng) % 2) ? -0x1.2p+2f : 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "triangles at the float limit");
    answers a = scan_answers(&t, rays, nr);
    CHECK(a.hits[0].geom_id == 0 && a.hits[0].prim_id == 14); /* the fuzzer's ray hits its triangle */
    const isect_build_quality qs[] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    diff_every_kernel(&t, &a, rays, qs, 3, "triangles at the float limit");
    answers_free(&a);
    free(rays);
    ts_free(&t);
}

/* User boxes from +-FLT_MAX (or 1e38) to +-inf, and rays whose origin and
 * direction components are about 1e37: a box plane minus the origin then
 * exceeds FLT_MAX, which in a float slab test overflows to inf and culls
 * boxes the user's double test hits (fuzz_scene found the first ray below
 * and the box [FLT_MAX, inf]^3, hit at t = -32.4).  Binary traversal and
 * every wide kernel this CPU runs, against the scan. */
static void test_boxes_past_float_limit(tu_rng *rng)
{
    const float M = FLT_MAX, D = 0x1.f9f9f8p+122f;
    const float lo_v[] = {M, -INFINITY, 1e38f, -M, -2.0f};
    tscene t = {0};
    enum { NB = 40 };
    ts_boxes(&t, rng, NB, 1.0f); /* values replaced below */
    float *b = t.ubox[0];
    for (int k = 0; k < 3; k++)
        b[k] = M, b[3 + k] = INFINITY;
    for (size_t i = 1; i < NB; i++)
        for (int k = 0; k < 3; k++) {
            const float lo = lo_v[tu_next(rng) % 5];
            b[6 * i + k] = lo;
            b[6 * i + 3 + k] = lo == -INFINITY ? -M : (tu_next(rng) % 2 ? INFINITY : lo + 4.0f);
        }
    size_t nr = 2000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    rays[0] = (isect_ray){{6.0f, 1.75f, -D}, -D, {-D, -D, -D}, INFINITY};
    for (size_t i = 1; i < nr; i++) {
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++) {
            r->org[k] = (tu_next(rng) % 2) ? tu_range(rng, -8.0f, 8.0f) : (tu_next(rng) % 2 ? D : -D);
            r->dir[k] = (tu_next(rng) % 2 ? D : -D) * tu_range(rng, 0.5f, 1.0f);
        }
        r->tmin = (tu_next(rng) % 2) ? -D : 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "boxes past the float limit"); /* binary traversal, default kernel */
    answers a = scan_answers(&t, rays, nr);
    CHECK(a.hits[0].prim_id == 0); /* the fuzzer's ray hits its box */
    CHECK(answers_hits(&a) > nr / 20);
    static const isect_build_quality default_only[] = {ISECT_BUILD_DEFAULT};
    diff_every_kernel(&t, &a, rays, default_only, 1, "boxes past the float limit");
    answers_free(&a);
    free(rays);
    ts_free(&t);
}

/* User boxes with faces at 0 and rays that start just outside a face and
 * move away from it along a huge direction component: the user's double
 * test finds the box's far distance at t = -(offset / d), so small that
 * it rounds to -0 (or to a denormal that still passes tmin), and reports a
 * hit at t = -0 >= tmin = 0.  The exact slab distance of the BVH's box is
 * below 0 there, and no relative margin moves it across 0: without the
 * absolute margin (internal.h, ISECT_SLAB_ABS) the BVH culled these hits
 * (fuzz_scene found the first ray and box below).  Binary traversal and
 * every wide kernel this CPU runs, against the scan. */
static void test_minus_zero_hits(tu_rng *rng)
{
    const float M = FLT_MAX;
    tscene t = {0};
    enum { NB = 24 };
    ts_boxes(&t, rng, NB, 1.0f); /* values replaced below */
    float *b = t.ubox[0];
    const float box0[6] = {-M, -M, 2.75f, 0.0f, 0.0f, M};
    memcpy(b, box0, sizeof box0);
    for (size_t i = 1; i < NB; i++)
        for (int k = 0; k < 3; k++) {
            const bool below = tu_next(rng) % 2; /* the box on the negative or the positive side of 0 */
            b[6 * i + k] = below ? -tu_range(rng, 1.0f, 8.0f) : 0.0f;
            b[6 * i + 3 + k] = below ? 0.0f : tu_range(rng, 1.0f, 8.0f);
        }
    const float offs[] = {0x1.4484cp-100f, 1e-38f, 1e-40f, 0x1p-149f, 1e-20f};
    size_t nr = 3000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    rays[0] = (isect_ray){{-7.5f, 0x1.4484cp-100f, 7.5f}, 0.0f, {-0x1.fffffep+127f, 0x1.93e594p+99f, 0.25f}, INFINITY};
    for (size_t i = 1; i < nr; i++) {
        isect_ray *r = &rays[i];
        const float *bx = &b[6 * (tu_next(rng) % NB)];
        const int a = (int)(tu_next(rng) % 3); /* the face's axis */
        for (int k = 0; k < 3; k++) {
            r->org[k] = tu_range(rng, bx[k], bx[3 + k]); /* inside the box on the other axes */
            r->dir[k] = tu_range(rng, -1.0f, 1.0f);
        }
        /* just outside the face at 0, moving away fast */
        const bool above = bx[3 + a] == 0.0f;
        const float off = offs[tu_next(rng) % 5];
        r->org[a] = above ? off : -off;
        r->dir[a] = (above ? 1.0f : -1.0f) * (tu_next(rng) % 2 ? 0x1.93e594p+99f : 0x1p+120f);
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "minus-zero hits"); /* binary traversal, default kernel */
    answers a = scan_answers(&t, rays, nr);
    CHECK(a.hits[0].prim_id == 0 && signbit(a.hits[0].t)); /* the fuzzer's ray: its box at t = -0 */
    CHECK(answers_hits(&a) > nr / 4);
    static const isect_build_quality default_only[] = {ISECT_BUILD_DEFAULT};
    diff_every_kernel(&t, &a, rays, default_only, 1, "minus-zero hits");
    answers_free(&a);
    free(rays);
    ts_free(&t);
}

/* Rays whose direction components are all denormal (2^-149 .. 2^-127): in
 * float 1/d overflows to inf, and the wide kernels' exact box test, which
 * multiplied (plane - o) by that float reciprocal, put a box the ray meets
 * at t = 1.5e14 at infinity; an any-hit query (its interval ends at
 * FLT_MAX) then culled it, while the scan finds the hit (fuzz_scene: the
 * first ray below and the user box [2^-149, 2^-148]^3).  The reciprocal is
 * now taken in double.  User boxes and spheres near the origin, closest
 * and any hit, binary traversal and every wide kernel, against the scan. */
static void test_denormal_directions(tu_rng *rng)
{
    tscene t = {0};
    enum { NB = 16 };
    ts_boxes(&t, rng, NB, 1.0f); /* values replaced below */
    float *b = t.ubox[0];
    const float d0 = 0x1p-149f;
    const float box0[6] = {d0, d0, d0, 2 * d0, 2 * d0, 2 * d0};
    memcpy(b, box0, sizeof box0);
    for (size_t i = 1; i < NB; i++)
        for (int k = 0; k < 3; k++) {
            const float lo = tu_range(rng, -4.0f, 4.0f) * 1e-30f;
            b[6 * i + k] = lo;
            b[6 * i + 3 + k] = lo + tu_range(rng, 0.1f, 2.0f) * 1e-30f;
        }
    float *sp = ts_spheres(&t, 's', rng, 8, 0, 1.0f);
    for (size_t i = 0; i < 8; i++) {
        for (int k = 0; k < 3; k++)
            sp[4 * i + k] = tu_range(rng, -4.0f, 4.0f) * 1e-30f;
        sp[4 * i + 3] = tu_range(rng, 0.5f, 2.0f) * 1e-30f;
    }
    size_t nr = 3000;
    isect_ray *rays = malloc(nr * sizeof *rays);
    const float o0 = -0x1.4484cp-100f;
    rays[0] = (isect_ray){{o0, o0, o0}, 0.0f, {d0, d0, d0}, INFINITY};
    for (size_t i = 1; i < nr; i++) {
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++) {
            r->org[k] = tu_range(rng, -6.0f, 6.0f) * 1e-30f;
            const float m = ldexpf(1.0f, -149 + (int)(tu_next(rng) % 23)); /* 2^-149 .. 2^-127 */
            r->dir[k] = (tu_next(rng) % 2 ? m : -m) * (1.0f + (float)(tu_next(rng) % 8));
        }
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
    compare_all(&t, rays, nr, "denormal directions"); /* binary traversal, default kernel */
    answers a = scan_answers(&t, rays, nr);
    CHECK_MSG(a.hits[0].geom_id != ISECT_INVALID_ID && a.occ[0], "the fuzzer's ray: geom %u prim %u, occluded %d",
              a.hits[0].geom_id, a.hits[0].prim_id, (int)a.occ[0]);
    CHECK(answers_hits(&a) > nr / 20);
    static const isect_build_quality qs[] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_HIGH};
    diff_every_kernel(&t, &a, rays, qs, 2, "denormal directions");
    answers_free(&a);
    free(rays);
    ts_free(&t);
}

/* Triangle soups whose coordinates (relative to the ray origins) reach
 * 2^44 (1.8e13) to 2^123 (1e37), and rays with directions shortened by
 * 2^-100 and 2^-123: the float watertight test's T or edge functions
 * overflow there, and the scan, the binary BVH and every kernel missed
 * every triangle.  The scalar test now redoes such a test in double, and
 * the SIMD kernels hand such rays to the scalar kernel.  Each case is a
 * unit-scale soup and rays scaled by a power of two, which is exact in
 * float: the far scene must be hit about as often as its unit-scale twin
 * (the double test may round differently at edges), and every path must
 * return the scan's answers. */
static void test_far_triangles(tu_rng *rng)
{
    const int coord_exp[] = {44, 66, 100, 123, 0, 0};
    const int dir_exp[] = {0, 0, 0, 0, -100, -123};
    static const isect_build_quality qs[] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST};
    for (int ci = 0; ci < 6; ci++) {
        tscene t = {0};
        ts_soup(&t, rng, tu_scaled(3000), 0, 1.0f);
        isect_build_options so = scan_opts();
        isect_scene *unit = ts_build(&t, &so);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(unit, &st));
        size_t n = 1500;
        isect_ray *rays = malloc(2 * n * sizeof *rays);
        gen_random_rays(rng, &st, rays, n);
        gen_camera_rays(rng, &st, rays + n, n);
        answers au = answers_of(unit, rays, 2 * n);
        isect_scene_release(unit);
        /* the same scene and rays, scaled */
        for (size_t i = 0; i < 3 * t.tcount[0]; i++)
            for (int k = 0; k < 3; k++)
                t.verts[0][3 * i + k] = ldexpf(t.verts[0][3 * i + k], coord_exp[ci]);
        for (size_t i = 0; i < 2 * n; i++) {
            for (int k = 0; k < 3; k++) {
                rays[i].org[k] = ldexpf(rays[i].org[k], coord_exp[ci]);
                rays[i].dir[k] = ldexpf(rays[i].dir[k], dir_exp[ci]);
            }
            rays[i].tmin = ldexpf(rays[i].tmin, coord_exp[ci] - dir_exp[ci]);
            rays[i].tmax = ldexpf(rays[i].tmax, coord_exp[ci] - dir_exp[ci]);
        }
        answers a = scan_answers(&t, rays, 2 * n);
        char name[64];
        snprintf(name, sizeof name, "far triangles, coordinates x 2^%d, directions x 2^%d", coord_exp[ci],
                 dir_exp[ci]);
        const size_t hu = answers_hits(&au), hf = answers_hits(&a);
        CHECK_MSG(hu > n / 10 && hf + hu / 100 >= hu && hf <= hu + hu / 100,
                  "%s: %zu hits, %zu at unit scale, of %zu rays", name, hf, hu, 2 * n);
        compare_all(&t, rays, 2 * n, name); /* binary traversal, default kernel */
        diff_every_kernel(&t, &a, rays, qs, 2, name);
        answers_free(&a);
        answers_free(&au);
        free(rays);
        ts_free(&t);
    }
}

/*
 * Depths that underflow (fuzz_rays): a ray of direction 8e34 (so Sz =
 * 1.2e-35) through the corner of a 1e-6 triangle at (2, 2, 2), whose float
 * T = U Az (-1.4e-48) became 0.  The scan kept that triangle as a hit at
 * t = 0 over a sphere nearer the origin, which the BVH found first, culling
 * the triangle's box.  The watertight test now takes T or det below FLT_MIN
 * in double (every kernel the same way).  The fuzzer's scene and ray, and
 * rays like it: origins near 0, huge directions through the scene's
 * vertices; every kernel and quality, and the binary traversal, against the
 * scan.
 */
static void test_underflowing_depths(tu_rng *rng)
{
    static const float fz_v[] = {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1, -1, -1, 1, 1, -1, 1, 1, 1, 1,
                                 -1, 1, 1, 2, 2, 2, 2.000001f, 2, 2, 2, 2.000001f, 2,
                                 -1e30f, -1e30f, 50, 1e30f, -1e30f, 50, 0, 1e30f, 50};
    static const uint32_t fz_i[] = {0, 1, 2, 0, 2, 3, 4, 6, 5, 4, 7, 6, 0, 4, 5, 0, 5, 1, 1, 5, 6, 1, 6,
                                    2, 2, 6, 7, 2, 7, 3, 3, 7, 4, 3, 4, 0, 8, 9, 10, 11, 12, 13};
    static const float fz_s[] = {0.25f, 0.5f, 0, 0.5f, 5, 5, 5, 1e-20f};
    tscene t = {0};
    _Static_assert(sizeof fz_v == 14 * 3 * sizeof(float) && sizeof fz_i == 14 * 3 * sizeof(uint32_t), "sizes");
    ts_mesh_from_arrays(&t, fz_v, 14, fz_i, 14);
    memcpy(ts_spheres(&t, 's', rng, 2, 0, 1.0f), fz_s, sizeof fz_s);
    const size_t n = 3000;
    isect_ray *rays = malloc(n * sizeof *rays);
    rays[0] = (isect_ray){{0x1.7dp-126f, 0x1.7f8p-126f, 0x1.814p-126f}, 0.0f,
                          {0x1.f2f2f2p+115f, 0x1.f2f2f2p+115f, 0x1.f2f2f2p+115f}, 0x1.f2f2f2p+115f};
    for (size_t i = 1; i < n; i++) {
        isect_ray *r = &rays[i];
        const float *target = &fz_v[3 * (tu_next(rng) % 11)]; /* the box's and the tiny triangle's corners */
        const float scale = ldexpf(1.0f, 90 + (int)(tu_next(rng) % 30));
        for (int k = 0; k < 3; k++) {
            r->org[k] = tu_next(rng) % 4 ? ldexpf(tu_range(rng, -1.0f, 1.0f), -126) : 0.0f;
            r->dir[k] = (target[k] - r->org[k]) * scale;
        }
        r->tmin = tu_next(rng) % 2 ? 0.0f : -INFINITY;
        r->tmax = INFINITY;
    }
    answers ref = scan_answers(&t, rays, n);
    CHECK_MSG(ref.hits[0].geom_id == 1 && ref.hits[0].prim_id == 0,
              "the fuzzer's ray: scan geom %u prim %u t %a, not the sphere at 0x1.81a52ap-121", ref.hits[0].geom_id,
              ref.hits[0].prim_id, ref.hits[0].t);
    CHECK(answers_hits(&ref) > n / 2);
    static const isect_build_quality qs[3] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    diff_every_kernel(&t, &ref, rays, qs, 3, "underflowing depths");
    compare_all(&t, rays, n, "underflowing depths");
    answers_free(&ref);
    free(rays);
    ts_free(&t);
}

/* Rays of every kind isect__prepare_ray must sort: each of the eight
 * fields NaN, +-inf, +-0, denormal, huge or ordinary, intervals reversed,
 * empty, at +-inf or a single point, directions whose largest components
 * tie (the axis choice), zero directions.  The SIMD kernels prepare the
 * caller's ray themselves (simd_ray_setup): every kernel and quality must
 * answer exactly as the scan, which goes through isect__prepare_ray. */
static void test_ray_setup_cases(tu_rng *rng)
{
    tscene t = {0};
    ts_grid(&t, 24, 1.0f, false);
    ts_soup(&t, rng, 400, 0, 1.0f);
    const float M = FLT_MAX, D = 0x1p-149f;
    const float any[] = {NAN, INFINITY, -INFINITY, 0.0f, -0.0f, D, -D, M, -M, 1e30f, 0.5f, -0.25f, 1.0f, -1.0f};
    const int na = (int)(sizeof any / sizeof any[0]);
    size_t nr = tu_scaled(30000);
    isect_ray *rays = malloc(nr * sizeof *rays);
    for (size_t i = 0; i < nr; i++) {
        isect_ray *r = &rays[i];
        /* an ordinary ray at the mesh, then some fields replaced */
        for (int k = 0; k < 3; k++) {
            r->org[k] = tu_range(rng, -2.0f, 2.0f);
            r->dir[k] = tu_range(rng, -0.5f, 0.5f) * 0.5f - 0.25f * r->org[k];
        }
        r->tmin = 0.0f;
        r->tmax = INFINITY;
        const unsigned kind = (unsigned)(tu_next(rng) % 6);
        if (kind == 0) {
            /* one to three fields from the palette */
            for (int m = 1 + (int)(tu_next(rng) % 3); m > 0; m--) {
                float *f = (float *)r + tu_next(rng) % 8;
                *f = any[tu_next(rng) % na];
            }
        } else if (kind == 1) {
            /* the interval from the palette */
            r->tmin = any[tu_next(rng) % na];
            r->tmax = any[tu_next(rng) % na];
        } else if (kind == 2) {
            /* ties between the largest direction components (and signs) */
            const float m = tu_range(rng, 0.1f, 1.0f);
            for (int k = 0; k < 3; k++)
                r->dir[k] = (tu_next(rng) % 3 ? m : tu_range(rng, 0.0f, m)) * (tu_next(rng) % 2 ? 1.0f : -1.0f);
        } else if (kind == 3) {
            /* zero or denormal direction components */
            for (int k = 0; k < 3; k++)
                if (tu_next(rng) % 2)
                    r->dir[k] = tu_next(rng) % 2 ? 0.0f : (tu_next(rng) % 2 ? D : -0.0f);
        } else if (kind == 4) {
            r->tmin = tu_range(rng, -1.0f, 2.0f);
            r->tmax = tu_next(rng) % 2 ? r->tmin : tu_range(rng, -1.0f, 3.0f);
        }
    }
    answers ref = scan_answers(&t, rays, nr);
    static const isect_build_quality qs[3] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    diff_every_kernel(&t, &ref, rays, qs, 3, "ray setup cases");
    CHECK(answers_hits(&ref) > nr / 20);
    answers_free(&ref);
    free(rays);
    ts_free(&t);
}

int main(void)
{
    tu_rng rng;
    tu_seed(&rng, 0xDE6E, 7);
    test_empty();
    test_single(&rng);
    test_leaf_bound();
    test_coincident_triangles(&rng);
    test_coincident_spheres(&rng);
    test_zero_area(&rng);
    test_scales(&rng);
    test_log_scale(&rng);
    test_infinite_bounds(&rng);
    test_slab_edge_cases(&rng);
    test_huge_rays(&rng);
    test_spheres_at_float_limit(&rng);
    test_boxes_past_float_limit(&rng);
    test_triangles_at_float_limit(&rng);
    test_minus_zero_hits(&rng);
    test_denormal_directions(&rng);
    test_far_triangles(&rng);
    test_ray_setup_cases(&rng);
    test_underflowing_depths(&rng);
    return tu_finish("test_bvh_degenerate");
}
