/*
 * test_bvh.c — the BVH against the reference scan on random scenes.
 *
 * Scenes: triangle soups (uniform, clustered with duplicated triangles and
 * a duplicated mesh for equal-t ties, long thin slivers), connected grid
 * surfaces (shared edges), spheres (uniform, nested shells), user spheres
 * and user boxes through callbacks, and mixes of all kinds; 1 to 100 000
 * primitives.  Each is built with the scan and with the BVH at every
 * quality, several leaf sizes and 1 or 2 build threads; every tree passes
 * the validator, and for random rays (zero direction components, finite
 * tmax, tmin > 0, tmin < 0, tmin = tmax) and camera rays the closest hit is
 * byte-identical to the scan's (geom_id, prim_id, t, u, v, ng) and any-hit
 * agrees.  Sizes shrink with ISECT_TEST_SCALE.
 */
#define _POSIX_C_SOURCE 200809L
#include "test_bvh_common.h"

typedef struct variant {
    isect_build_quality q;
    unsigned leaf, threads;
    bool binary; /* traverse the binary tree itself (else the wide tree made from it) */
} variant;

static const variant variants[] = {
    {ISECT_BUILD_DEFAULT, 0, 0, true}, {ISECT_BUILD_FAST, 1, 1, true}, {ISECT_BUILD_HIGH, 8, 2, true},
    {ISECT_BUILD_DEFAULT, 0, 2, false}, {ISECT_BUILD_DEFAULT, 2, 1, true}, {ISECT_BUILD_FAST, 16, 2, false},
    {ISECT_BUILD_HIGH, 64, 0, true},
};

static size_t total_rays = 0;

/* build t with the scan and with every variant (all of them for small
 * scenes, three for big ones), compare on random and camera rays */
static void run(const tscene *t, const char *name, tu_rng *rng)
{
    isect_build_options so = scan_opts();
    isect_scene *ref = ts_build(t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(ref, &st));
    size_t valid = st.primitive_count - st.invalid_primitive_count;
    /* keep (rays x primitives) for the scan bounded */
    size_t nrays = valid ? (size_t)(2.0e7 / (double)valid) : 1000;
    if (nrays > 3000)
        nrays = 3000;
    if (nrays < 64)
        nrays = 64;
    nrays = tu_scaled(nrays);
    size_t ncam = nrays / 2 + 1;
    isect_ray *rays = malloc((nrays + ncam) * sizeof *rays);
    gen_random_rays(rng, &st, rays, nrays);
    gen_camera_rays(rng, &st, rays + nrays, ncam);
    answers ref_a = answers_of(ref, rays, nrays + ncam);
    size_t nv = sizeof variants / sizeof variants[0];
    if (valid > 20000)
        nv = 4;
    for (size_t vi = 0; vi < nv; vi++) {
        const variant *v = &variants[vi];
        isect_build_options o = bvh_opts(v->q, v->leaf, v->threads);
        use_binary_traversal(v->binary);
        isect_scene *s = ts_build(t, &o);
        use_binary_traversal(false);
        char what[160];
        snprintf(what, sizeof what, "%s (%zu prims) q%d leaf%u thr%u %s", name, valid, (int)v->q, v->leaf,
                 v->threads, v->binary ? "binary" : "wide");
        check_valid(s, what);
        CHECK(!v->binary || s->wide == NULL); /* the binary traversal really runs */
        isect_scene_stats bs;
        CHECK_OK(isect_scene_get_stats(s, &bs));
        CHECK(bs.accel == ISECT_ACCEL_BVH);
        CHECK(bs.max_leaf_primitives <= (v->leaf ? v->leaf : ISECT_BVH_DEFAULT_LEAF));
        CHECK(bs.max_depth <= ISECT_BVH_MAX_DEPTH);
        CHECK(valid == 0 || (bs.sah_cost > 0.0 && bs.leaf_count >= 1 && bs.accel_bytes > 0));
        CHECK(bs.node_count == 0 || bs.node_count == 2 * bs.leaf_count - 1);
        diff_answers(&ref_a, s, rays, what);
        if (getenv("ISECT_TEST_VERBOSE"))
            printf("%-60s nodes %zu leaves %zu depth %zu sah %.2f bytes/prim %.1f hits %zu/%zu\n", what,
                   bs.node_count, bs.leaf_count, bs.max_depth, bs.sah_cost,
                   valid ? (double)bs.accel_bytes / (double)valid : 0.0, answers_hits(&ref_a),
                   nrays + ncam);
        isect_scene_release(s);
    }
    total_rays += nrays + ncam;
    answers_free(&ref_a);
    free(rays);
    isect_scene_release(ref);
}

static const size_t sizes[] = {1, 2, 7, 100, 1000, 10000, 100000};

int main(void)
{
    tu_rng rng;
    tu_seed(&rng, 0xB1B, 3);
    for (size_t si = 0; si < sizeof sizes / sizeof sizes[0]; si++) {
        size_t n = sizes[si];
        size_t big = n >= 100000;
        char name[64];
        /* triangle soups */
        for (int dist = 0; dist < 3; dist++) {
            if (big && dist == 2)
                continue;
            tscene t = {0};
            ts_soup(&t, &rng, n, dist, 1.0f);
            if (dist == 1 && n > 1) {
                /* duplicated triangles inside the mesh (ties by prim_id) and a
                 * duplicated mesh (ties by geom_id) */
                float *v;
                uint32_t *ix;
                ts_add_mesh(&t, t.vcount[0], t.tcount[0], &v, &ix);
                memcpy(v, t.verts[0], 3 * t.vcount[0] * sizeof(float));
                memcpy(ix, t.idx[0], 3 * t.tcount[0] * sizeof(uint32_t));
                for (size_t i = 0; i + 1 < t.tcount[0]; i += 5)
                    memcpy(&t.idx[0][3 * (i + 1)], &t.idx[0][3 * i], 3 * sizeof(uint32_t));
            }
            snprintf(name, sizeof name, "soup dist %d", dist);
            run(&t, name, &rng);
            ts_free(&t);
        }
        /* connected surfaces */
        if (n >= 2) {
            tscene t = {0};
            size_t q = (size_t)sqrt((double)n / 2.0);
            ts_grid(&t, q ? q : 1, 1.0f, n % 2 == 0);
            run(&t, "grid surface", &rng);
            ts_free(&t);
        }
        /* spheres, user spheres, user boxes */
        for (int dist = 0; dist < 2; dist++) {
            tscene t = {0};
            ts_spheres(&t, 's', &rng, n, dist, 1.0f);
            run(&t, dist ? "nested spheres" : "spheres", &rng);
            ts_free(&t);
        }
        if (!big) {
            tscene t = {0};
            ts_spheres(&t, 'u', &rng, n, 0, 1.0f);
            run(&t, "user spheres", &rng);
            ts_free(&t);
            tscene b = {0};
            ts_boxes(&b, &rng, n, 1.0f);
            run(&b, "user boxes", &rng);
            ts_free(&b);
        }
        /* a mix of every kind */
        {
            tscene t = {0};
            size_t k = n / 4 + 1;
            ts_soup(&t, &rng, k, 0, 1.0f);
            ts_spheres(&t, 's', &rng, k, 0, 1.0f);
            ts_spheres(&t, 'u', &rng, k / 4 + 1, 0, 1.0f);
            ts_boxes(&t, &rng, k / 4 + 1, 1.0f);
            ts_grid(&t, (size_t)sqrt((double)k / 2.0) + 1, 0.8f, false);
            ts_spheres(&t, 's', &rng, k / 8 + 1, 1, 0.5f);
            run(&t, "mix", &rng);
            ts_free(&t);
        }
    }
    printf("test_bvh: %zu rays compared\n", total_rays);
    return tu_finish("test_bvh");
}
