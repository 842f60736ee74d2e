/*
 * test_commit_indices.c — shared index buffers are checked at commit, in
 * the parallel bounds pass (scene.c): the first out-of-range index in
 * buffer order is reported (geometry, triangle, vertex) whichever chunk or
 * thread finds it, nothing leaks, and the scene commits once the indices
 * are fixed.
 */
#define _POSIX_C_SOURCE 200809L /* posix_memalign */
#include "testutil.h"

#include <stdatomic.h>
#include <stdio.h>

#define NT 200000 /* triangles: many chunks of the bounds pass */

static atomic_long live;

static void *c_alloc(void *user, size_t alignment, size_t size)
{
    (void)user;
    void *p = NULL;
    if (alignment < sizeof(void *))
        alignment = sizeof(void *);
    if (posix_memalign(&p, alignment, size) != 0)
        return NULL;
    atomic_fetch_add(&live, 1);
    return p;
}

static void c_release(void *user, void *p)
{
    (void)user;
    if (p)
        atomic_fetch_sub(&live, 1);
    free(p);
}

int main(void)
{
    const size_t nv = NT + 2;
    float *v = malloc(nv * 3 * sizeof(float));
    uint32_t *ix = malloc((size_t)NT * 3 * sizeof(uint32_t));
    for (size_t i = 0; i < nv; i++) {
        v[3 * i] = (float)(i / 2);
        v[3 * i + 1] = (float)(i % 2);
        v[3 * i + 2] = 0.001f * (float)(i % 7);
    }
    for (uint32_t t = 0; t < NT; t++)
        ix[3 * t] = t, ix[3 * t + 1] = t + 1, ix[3 * t + 2] = t + 2;
    isect_allocator al = {c_alloc, c_release, NULL};
    static const struct {
        size_t pos[2]; /* positions made out of range (the first is reported) */
    } cases[] = {{{3 * 150000 + 2, 3 * 190000 + 1}}, {{3 * 70001 + 1, 3 * 150000}}, {{0, 3 * (NT - 1) + 2}},
                 {{3 * (NT - 1) + 2, 3 * (NT - 1) + 2}}};
    for (unsigned threads = 1; threads <= 3; threads++)
        for (size_t ci = 0; ci < sizeof cases / sizeof cases[0]; ci++) {
            isect_scene *s = NULL;
            CHECK_OK(isect_scene_create_with_allocator(&al, &s));
            CHECK_OK(isect_scene_add_spheres(s, (const float[]){0, 0, 5, 1}, 1, 0, 0, NULL));
            CHECK_OK(isect_scene_add_triangles(s, v, nv, 0, ix, NT, ISECT_BUFFER_SHARED, NULL));
            const size_t p0 = cases[ci].pos[0], p1 = cases[ci].pos[1];
            const uint32_t k0 = ix[p0], k1 = ix[p1];
            ix[p1] = (uint32_t)nv + 5;
            ix[p0] = (uint32_t)nv + 1; /* after the add call: only the commit can see it */
            isect_build_options o;
            isect_build_options_init(&o);
            o.threads = threads;
            for (int accel = 0; accel < 2; accel++) {
                o.accel = accel ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
                CHECK_STATUS(isect_scene_commit(s, &o), ISECT_ERROR_OUT_OF_RANGE);
                char want[160];
                snprintf(want, sizeof want, "geometry 1, triangle %zu uses vertex %u, but there are %zu vertices",
                         p0 / 3, (unsigned)nv + 1, nv);
                CHECK_MSG(strstr(isect_last_error(), want) != NULL, "threads %u case %zu: '%s', expected '%s'",
                          threads, ci, isect_last_error(), want);
            }
            ix[p0] = k0;
            ix[p1] = k1;
            o.accel = ISECT_ACCEL_BVH;
            CHECK_OK(isect_scene_commit(s, &o)); /* the failed commits left the scene as it was */
            isect_ray r = {{10.25f, 0.75f, 1.0f}, 0.0f, {0.0f, 0.0f, -1.0f}, INFINITY};
            isect_hit h;
            CHECK_OK(isect_intersect1(s, &r, &h));
            CHECK(h.geom_id == 1 && h.prim_id != ISECT_INVALID_ID);
            isect_scene_release(s);
            CHECK_MSG(atomic_load(&live) == 0, "%ld allocations leaked", (long)atomic_load(&live));
        }
    free(v);
    free(ix);
    return tu_finish("test_commit_indices");
}
