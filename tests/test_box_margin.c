/*
 * test_box_margin.c — the kernels' box tests are conservative where it is
 * tightest: at the faces, edges and corners of a leaf's box.
 *
 * A scene of one triangle whose corners are corners of its bounding box
 * (so its edges lie in the box's faces; mostly flat boxes), moved to
 * awkward coordinates and scaled, with far copies of it so that it has a
 * leaf of its own; rays from origins at distances 1 to 1e5 (large |o/d|:
 * large rounding errors in the slab distances) aimed exactly at its
 * corners and at float points of its edges, a third of them from beyond
 * the triangle pointing away, the triangle at t near -1 with tmin = -2.
 * About two thirds of them hit (the direction is rounded), within rounding
 * of the box's boundary, where a
 * box test without its margins culls some (checked: with the fast test's
 * margin set to zero, this test fails).  Every kernel, every build quality,
 * the batch and the single-ray calls must return the scan's records bit
 * for bit.
 */
#define _POSIX_C_SOURCE 200809L /* setenv */
#include "internal.h"
#include "testutil.h"
#include "wide.h"

#include <stdlib.h>
#include <string.h>

/* Corner patterns of the unit box: three corners whose pairwise edges lie
 * in faces of the box (each pair shares a coordinate).  The first three are
 * flat (their box has no depth in one axis, so its near and far distances
 * of that axis are the same plane's and the box is entered where it is
 * left), with two edges on the box's boundary: the tightest case. */
static const float shapes[][3][3] = {
    {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}},
    {{0, 0, 0}, {0, 1, 0}, {0, 0, 1}},
    {{1, 0, 1}, {0, 0, 1}, {1, 0, 0}},
    {{0, 0, 0}, {1, 1, 0}, {1, 0, 1}},
};
static const float offsets[] = {0.0f, 1000.1f, -31415.9f, 2.5e6f};
static const float scales[] = {1.0f, 1e-3f, 37.0f};
static const float distances[] = {1.0f, 10.0f, 1e3f, 1e5f};

/* The triangle and DISTRACTORS copies of it far away (so that the tree has
 * inner nodes and the triangle a leaf of its own, whose box is its
 * bounds: a scene of one leaf has no box test). */
#define DISTRACTORS 24

static isect_scene *one_triangle(const float v[9], float scale, isect_accel accel, isect_build_quality q)
{
    float verts[9 * (DISTRACTORS + 1)];
    uint32_t tris[3 * (DISTRACTORS + 1)];
    for (int c = 0; c <= DISTRACTORS; c++) {
        const float shift = c == 0 ? 0.0f : 40.0f * scale * (float)(1 + c / 3) * (c % 2 ? 1.0f : -1.0f);
        for (int k = 0; k < 9; k++)
            verts[9 * c + k] = v[k] + (k % 3 == c % 3 ? shift : 0.0f);
        for (int k = 0; k < 3; k++)
            tris[3 * c + k] = (uint32_t)(3 * c + k);
    }
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, verts, 3 * (DISTRACTORS + 1), 0, tris, DISTRACTORS + 1, 0, NULL));
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    o.quality = q;
    o.threads = 1;
    CHECK_OK(isect_scene_commit(s, &o));
    return s;
}

/* Rays at the triangle's corners and at float points of its edges. */
static size_t make_rays(const float v[9], tu_rng *rng, isect_ray *rays, size_t cap)
{
    size_t n = 0;
    while (n < cap) {
        float target[3];
        const int c = (int)(tu_next(rng) % 3);
        if (tu_next(rng) % 2) {
            memcpy(target, &v[3 * c], sizeof target);
        } else {
            const float *a = &v[3 * c], *b = &v[3 * ((c + 1) % 3)];
            const float f = tu_uniform(rng);
            for (int k = 0; k < 3; k++)
                target[k] = a[k] + f * (b[k] - a[k]); /* on the edge's line, in the box's face */
        }
        const float dist = distances[tu_next(rng) % (sizeof distances / sizeof distances[0])];
        float dir[3];
        tu_unit_vector(rng, dir);
        isect_ray *r = &rays[n];
        if (n++ % 3 == 2) {
            /* behind the origin: the target near t = -1, tmin < 0 */
            for (int k = 0; k < 3; k++) {
                r->org[k] = target[k] + dist * dir[k];
                r->dir[k] = r->org[k] - target[k];
            }
            r->tmin = -2.0f;
        } else {
            for (int k = 0; k < 3; k++) {
                r->org[k] = target[k] - dist * dir[k];
                r->dir[k] = target[k] - r->org[k];
            }
            r->tmin = 0.0f;
        }
        r->tmax = INFINITY;
    }
    return n;
}

int main(void)
{
    const size_t per_scene = tu_scaled(3000);
    isect_ray *rays = malloc(per_scene * sizeof *rays);
    isect_hit *ref = malloc(per_scene * sizeof *ref), *got = malloc(per_scene * sizeof *got);
    bool *ref_occ = malloc(per_scene), *got_occ = malloc(per_scene);
    CHECK(rays && ref && got && ref_occ && got_occ);
    tu_rng rng;
    tu_seed(&rng, 2026, 12);
    static const isect_build_quality qualities[3] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    long hits = 0, rays_total = 0;
    for (size_t si = 0; si < sizeof shapes / sizeof shapes[0]; si++)
        for (size_t oi = 0; oi < sizeof offsets / sizeof offsets[0]; oi++)
            for (size_t ci = 0; ci < sizeof scales / sizeof scales[0]; ci++) {
                float v[9];
                for (int k = 0; k < 9; k++)
                    v[k] = offsets[oi] + scales[ci] * shapes[si][k / 3][k % 3];
                const size_t n = make_rays(v, &rng, rays, per_scene);
                isect_scene *scan = one_triangle(v, scales[ci], ISECT_ACCEL_SCAN, ISECT_BUILD_DEFAULT);
                CHECK_OK(isect_intersect(scan, rays, ref, n, 1));
                CHECK_OK(isect_occluded(scan, rays, ref_occ, n, 1));
                isect_scene_release(scan);
                for (size_t i = 0; i < n; i++)
                    hits += ref[i].geom_id != ISECT_INVALID_ID;
                rays_total += (long)n;
                for (int k = 0; kernels[k]; k++) {
                    setenv("ISECT_KERNEL", kernels[k]->name, 1);
                    for (int qi = 0; qi < 3; qi++) {
                        isect_scene *s = one_triangle(v, scales[ci], ISECT_ACCEL_BVH, qualities[qi]);
                        CHECK_OK(isect_intersect(s, rays, got, n, 1));
                        CHECK_OK(isect_occluded(s, rays, got_occ, n, 1));
                        long bad = 0;
                        for (size_t i = 0; i < n; i++) {
                            isect_hit one;
                            bool one_occ;
                            CHECK_OK(isect_intersect1(s, &rays[i], &one));
                            CHECK_OK(isect_occluded1(s, &rays[i], &one_occ));
                            const bool same = memcmp(&ref[i], &got[i], sizeof ref[i]) == 0 &&
                                              memcmp(&ref[i], &one, sizeof one) == 0 && ref_occ[i] == got_occ[i] &&
                                              ref_occ[i] == one_occ;
                            if (!same && bad++ < 2)
                                fprintf(stderr,
                                        "shape %zu offset %g scale %g kernel %s quality %d ray %zu: scan %s t=%.9g, "
                                        "batch %s, single %s, occluded %d/%d/%d\n",
                                        si, offsets[oi], scales[ci], kernels[k]->name, qi, i,
                                        ref[i].geom_id != ISECT_INVALID_ID ? "hit" : "miss", ref[i].t,
                                        got[i].geom_id != ISECT_INVALID_ID ? "hit" : "miss",
                                        one.geom_id != ISECT_INVALID_ID ? "hit" : "miss", ref_occ[i], got_occ[i],
                                        one_occ);
                        }
                        CHECK_MSG(bad == 0, "shape %zu offset %g scale %g kernel %s quality %d: %ld of %zu rays differ",
                                  si, offsets[oi], scales[ci], kernels[k]->name, qi, bad, n);
                        isect_scene_release(s);
                    }
                }
                unsetenv("ISECT_KERNEL");
            }
    printf("%ld rays at box corners and faces, %ld hits\n", rays_total, hits);
    CHECK_MSG(hits > rays_total / 5, "too few hits (%ld of %ld) to test the box margins", hits, rays_total);
    free(rays), free(ref), free(got), free(ref_occ), free(got_occ);
    return tu_finish("test_box_margin");
}
