/*
 * frame_scene.h — the moving scene of test_refit.c and test_rebuild.c: a
 * jittered grid of triangles (with, optionally, long diagonal strips) and
 * a row of spheres on shared buffers, and the comparison of a scene's
 * answers with the reference scan of copies of the current data.
 */
#ifndef ISECT_TEST_FRAME_SCENE_H
#define ISECT_TEST_FRAME_SCENE_H

#include "isect.h"
#include "testutil.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* A jittered n x n grid of triangles, `strips` long diagonal strips
 * across it (which spatial splits cut; their vertices after the grid's),
 * and a row of 16 spheres. */
typedef struct frame_scene {
    float *v;
    size_t nv;
    uint32_t *idx;
    size_t nt;
    float sp[4 * 16];
    int n, strips;
} frame_scene;

static inline void frame_scene_make(frame_scene *f, int n, int strips, tu_rng *rng)
{
    f->n = n;
    f->strips = strips;
    const size_t grid_v = (size_t)(n + 1) * (size_t)(n + 1);
    f->nv = grid_v + 3 * (size_t)strips;
    f->nt = 2 * (size_t)n * (size_t)n + (size_t)strips;
    f->v = malloc(f->nv * 3 * sizeof *f->v);
    f->idx = malloc(f->nt * 3 * sizeof *f->idx);
    CHECK(f->v && f->idx);
    for (int y = 0; y <= n; y++)
        for (int x = 0; x <= n; x++) {
            float *p = &f->v[3 * ((size_t)y * (n + 1) + x)];
            p[0] = (float)x + tu_range(rng, -0.3f, 0.3f);
            p[1] = (float)y + tu_range(rng, -0.3f, 0.3f);
            p[2] = tu_range(rng, -2.0f, 2.0f);
        }
    size_t t = 0;
    for (int y = 0; y < n; y++)
        for (int x = 0; x < n; x++) {
            const uint32_t a = (uint32_t)(y * (n + 1) + x), b = a + 1, c = a + (uint32_t)(n + 1), d = c + 1;
            const uint32_t q[6] = {a, b, d, a, d, c};
            memcpy(&f->idx[3 * t], q, sizeof q);
            t += 2;
        }
    for (int i = 0; i < strips; i++) {
        float *p = &f->v[3 * (grid_v + 3 * (size_t)i)];
        const float o = (float)n * (float)i / (float)strips;
        const float q[9] = {0, o, 3, (float)n, o + 0.5f * (float)n, 3.5f, (float)n, o + 0.5f * (float)n + 0.3f, 3.2f};
        memcpy(p, q, sizeof q);
        const uint32_t base = (uint32_t)(grid_v + 3 * (size_t)i);
        const uint32_t tri[3] = {base, base + 1, base + 2};
        memcpy(&f->idx[3 * t++], tri, sizeof tri);
    }
    for (int i = 0; i < 16; i++) {
        f->sp[4 * i + 0] = tu_range(rng, 0, (float)n);
        f->sp[4 * i + 1] = tu_range(rng, 0, (float)n);
        f->sp[4 * i + 2] = tu_range(rng, -3, 3);
        f->sp[4 * i + 3] = tu_range(rng, 0.2f, 1.5f);
    }
}

/* f's triangles and spheres added to s with the buffer flags */
static inline isect_status frame_scene_add(isect_scene *s, frame_scene *f, unsigned flags)
{
    isect_status st = isect_scene_add_triangles(s, f->v, f->nv, 0, f->idx, f->nt, flags, NULL);
    if (st == ISECT_OK)
        st = isect_scene_add_spheres(s, f->sp, 16, 0, flags, NULL);
    return st;
}

/* The scene's answers against the scan of copies of the current data: hits
 * bit for bit, occlusion equal, and the same bounds statistics.  Returns
 * the rays that differ. */
static inline long frame_scene_compare(const isect_scene *s, frame_scene *f, tu_rng *rng, long rays)
{
    const int n = f->n;
    isect_scene *scan;
    CHECK_OK(isect_scene_create(&scan));
    CHECK_OK(frame_scene_add(scan, f, ISECT_BUFFER_COPY));
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_SCAN;
    CHECK_OK(isect_scene_commit(scan, &o));
    isect_scene_stats a_st, b_st;
    CHECK_OK(isect_scene_get_stats(s, &a_st));
    CHECK_OK(isect_scene_get_stats(scan, &b_st));
    CHECK(memcmp(a_st.bounds_lower, b_st.bounds_lower, sizeof a_st.bounds_lower) == 0);
    CHECK(memcmp(a_st.bounds_upper, b_st.bounds_upper, sizeof a_st.bounds_upper) == 0);
    CHECK(a_st.invalid_primitive_count == b_st.invalid_primitive_count);
    long differ = 0;
    for (long i = 0; i < rays; i++) {
        isect_ray r;
        r.org[0] = tu_range(rng, -1, (float)n + 1);
        r.org[1] = tu_range(rng, -1, (float)n + 1);
        r.org[2] = i % 2 ? 6.0f : tu_range(rng, -4, 4);
        if (i % 2) {
            r.dir[0] = tu_range(rng, -0.2f, 0.2f);
            r.dir[1] = tu_range(rng, -0.2f, 0.2f);
            r.dir[2] = -1.0f;
        } else {
            tu_unit_vector(rng, r.dir);
        }
        r.tmin = 0.0f;
        r.tmax = i % 5 == 0 ? tu_range(rng, 0, 8) : INFINITY;
        if (i % 3 == 2) {
            /* grazing the plane z = 0 from a hair above or below it (a flattened
             * frame puts the grid there): the watertight test's hit may lie a few
             * ulps outside a triangle's exact box, which the padded boxes
             * must still hold (triangles.c) */
            r.org[2] = (float)((int)(i % 7) - 3) * 0x1p-22f;
            /* half of them so nearly parallel that the SIMD kernels take
             * their exact box test (|1/d| >= 1e18), whose relative margins
             * do not cover the hair: only the padding does */
            r.dir[2] = i % 2 ? tu_range(rng, -1e-3f, 1e-3f) : (i % 4 ? 1e-20f : -1e-20f);
            r.tmin = i % 4 ? 0.0f : -1.0f;
        }
        isect_hit a, b;
        bool oa = false, ob = false;
        CHECK_OK(isect_intersect1(s, &r, &a));
        CHECK_OK(isect_intersect1(scan, &r, &b));
        CHECK_OK(isect_occluded1(s, &r, &oa));
        CHECK_OK(isect_occluded1(scan, &r, &ob));
        if (memcmp(&a, &b, sizeof a) != 0 || oa != ob)
            differ++;
    }
    isect_scene_release(scan);
    return differ;
}

#endif
