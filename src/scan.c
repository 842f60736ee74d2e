/*
 * scan.c — the reference path: the textbook linear scan over every valid
 * primitive of every geometry, shortening tmax at each closer hit.  Exact,
 * O(n) per ray, and the oracle every accelerated path is tested against.
 */
#include "internal.h"

void isect__scan_intersect(const isect_scene *s, const isect_ray_prep *r, isect_hit *best)
{
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        for (uint32_t p = 0; p < g->prim_count; p++)
            if (g->valid[p])
                isect__prim_intersect(g, p, r, best);
    }
}

bool isect__scan_occluded(const isect_scene *s, const isect_ray_prep *r)
{
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        for (uint32_t p = 0; p < g->prim_count; p++)
            if (g->valid[p] && isect__prim_occluded(g, p, r))
                return true;
    }
    return false;
}
