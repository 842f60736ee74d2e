/*
 * fuzz_rays.c — a `.rays` buffer (PROTOCOL.md §2: 32-byte records, no
 * header) of any size and any bit patterns, traced in place.
 *
 * A size that is not a multiple of 32 is rejected, as the protocol and
 * `isect trace` require.  Otherwise the records are cast to isect_ray and
 * traced, single and batch, closest and any hit, against a small fixed
 * scene (a closed box of triangles, a sphere, a tiny and a huge triangle)
 * through the BVH and the scan.  Every answer must agree bit for bit and
 * obey the documented contract: a miss is the exact miss record, a hit has
 * a finite t in [tmin, tmax], and occluded is true exactly when there is a
 * hit.  NaN, inf, denormal and zero components all come up.
 */
#include "fuzz_common.h"

#include <isect.h>

#include <stdalign.h>
#include <stdbool.h>

static isect_scene *scene_bvh, *scene_scan;

static const float box_v[] = {-1, -1, -1, 1, -1, -1, 1, 1, -1, -1, 1, -1,
                              -1, -1, 1,  1, -1, 1,  1, 1, 1,  -1, 1, 1,
                              /* a tiny and a huge triangle */
                              2, 2, 2, 2.000001f, 2, 2, 2, 2.000001f, 2,
                              -1e30f, -1e30f, 50, 1e30f, -1e30f, 50, 0, 1e30f, 50};
static const uint32_t box_i[] = {0, 1, 2, 0, 2, 3, 4, 6, 5, 4, 7, 6, 0, 4, 5, 0, 5, 1,
                                 1, 5, 6, 1, 6, 2, 2, 6, 7, 2, 7, 3, 3, 7, 4, 3, 4, 0,
                                 8, 9, 10, 11, 12, 13};
static const float sphere[] = {0.25f, 0.5f, 0, 0.5f, 5, 5, 5, 1e-20f};

static isect_scene *make(isect_accel accel)
{
    isect_scene *s;
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    o.threads = 1;
    if (isect_scene_create(&s) != ISECT_OK ||
        isect_scene_add_triangles(s, box_v, sizeof box_v / 12, 0, box_i, sizeof box_i / 12, 0, NULL) != ISECT_OK ||
        isect_scene_add_spheres(s, sphere, 2, 0, 0, NULL) != ISECT_OK || isect_scene_commit(s, &o) != ISECT_OK)
        abort();
    return s;
}

static void check_one(const isect_ray *ray, const isect_hit *h, bool o, const char *what)
{
    bool hit = h->geom_id != ISECT_INVALID_ID;
    bool ok;
    if (hit) {
        ok = o && isfinite(h->t) && h->t >= ray->tmin && h->t <= ray->tmax && h->inst_id == ISECT_INVALID_ID &&
             (h->geom_id == 0 ? h->prim_id < sizeof box_i / 12 : h->prim_id < 2);
    } else {
        ok = !o && h->t == INFINITY && h->u == 0.0f && h->v == 0.0f && h->prim_id == ISECT_INVALID_ID &&
             h->inst_id == ISECT_INVALID_ID && h->ng[0] == 0.0f && h->ng[1] == 0.0f && h->ng[2] == 0.0f;
    }
    if (!ok) {
        fprintf(stderr, "%s: contract broken: org (%a %a %a) dir (%a %a %a) tmin %a tmax %a -> geom %u prim %u t %a occ %d\n",
                what, ray->org[0], ray->org[1], ray->org[2], ray->dir[0], ray->dir[1], ray->dir[2], ray->tmin,
                ray->tmax, h->geom_id, h->prim_id, h->t, o);
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!scene_bvh) {
        scene_bvh = make(ISECT_ACCEL_BVH);
        scene_scan = make(ISECT_ACCEL_SCAN);
    }
    /* the reader: a size that is not a whole number of records is an error */
    if (size % sizeof(isect_ray) != 0)
        return -1; /* rejected: not added to the corpus */
    size_t n = size / sizeof(isect_ray);
    if (n == 0)
        return 0;
    /* in place when aligned (libFuzzer's buffers are), else a copy */
    const isect_ray *rays = (const isect_ray *)(const void *)data;
    isect_ray *copy = NULL;
    if ((uintptr_t)data % alignof(isect_ray) != 0) {
        copy = malloc(size);
        memcpy(copy, data, size);
        rays = copy;
    }
    isect_hit *hb = malloc(n * sizeof *hb), *hs = malloc(n * sizeof *hs);
    bool *ob = malloc(n * sizeof *ob), *os = malloc(n * sizeof *os);
    if (isect_intersect(scene_bvh, rays, hb, n, 2) != ISECT_OK || isect_intersect(scene_scan, rays, hs, n, 1) != ISECT_OK ||
        isect_occluded(scene_bvh, rays, ob, n, 2) != ISECT_OK || isect_occluded(scene_scan, rays, os, n, 1) != ISECT_OK)
        abort();
    for (size_t i = 0; i < n; i++) {
        isect_hit h1;
        bool o1;
        if (isect_intersect1(scene_bvh, &rays[i], &h1) != ISECT_OK || isect_occluded1(scene_bvh, &rays[i], &o1) != ISECT_OK)
            abort();
        check_one(&rays[i], &hs[i], os[i], "scan");
        check_one(&rays[i], &hb[i], ob[i], "bvh");
        if (memcmp(&hb[i], &hs[i], sizeof h1) != 0 || ob[i] != os[i] || memcmp(&h1, &hb[i], sizeof h1) != 0 ||
            o1 != ob[i]) {
            fprintf(stderr, "DISAGREEMENT ray %zu: bvh geom %u prim %u t %a occ %d, scan geom %u prim %u t %a occ %d\n",
                    i, hb[i].geom_id, hb[i].prim_id, hb[i].t, ob[i], hs[i].geom_id, hs[i].prim_id, hs[i].t, os[i]);
            check_one(&rays[i], &hs[i], os[i], "dump");
            abort();
        }
    }
    free(hb), free(hs), free(ob), free(os), free(copy);
    return 0;
}
