/*
 * user.c — user geometry: primitives known only through the caller's
 * bounds / intersect / occluded callbacks (the C form of a Surface with an
 * intersect(ray, hit) method).
 */
#include "internal.h"

isect_status isect_scene_add_user(isect_scene *s, const isect_user_geometry *desc, size_t prim_count,
                                  uint32_t *geom_id)
{
    static const char *fn = "isect_scene_add_user";
    if (!s || !desc)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn, !s ? "scene" : "geometry");
    if (!desc->bounds || !desc->intersect)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: the %s callback is required", fn,
                           !desc->bounds ? "bounds" : "intersect");
    if (prim_count == 0)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: zero primitive count", fn);
    isect_geometry *g;
    isect_status st = isect__scene_append(s, ISECT_GEOM_USER, prim_count, fn, &g);
    if (st != ISECT_OK)
        return st;
    g->user = *desc;
    if (geom_id)
        *geom_id = g->id;
    return ISECT_OK;
}

bool isect__user_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3])
{
    lo[0] = lo[1] = lo[2] = NAN;
    hi[0] = hi[1] = hi[2] = NAN;
    g->user.bounds(g->user.user, prim, lo, hi);
    for (int i = 0; i < 3; i++)
        if (!(lo[i] <= hi[i]) || isnan(lo[i]) || isnan(hi[i]))
            return false;
    /* infinite extents are allowed (an infinite plane, say) */
    return true;
}

/* Calls intersect with the ray cut to [tmin, best->t] and keeps the answer
 * only if it is a valid, closer hit. */
bool isect__user_prim_intersect(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r,
                           isect_hit *best)
{
    isect_ray ray = r->ray;
    ray.tmax = best->t;
    isect_hit h = *best;
    if (!g->user.intersect(g->user.user, prim, &ray, &h))
        return false;
    if (!(h.t >= ray.tmin && h.t <= ray.tmax) || !isect__closer(h.t, g->id, prim, best))
        return false;
    best->t = h.t;
    best->u = h.u;
    best->v = h.v;
    memcpy(best->ng, h.ng, sizeof h.ng);
    best->geom_id = g->id;
    best->prim_id = prim;
    best->inst_id = ISECT_INVALID_ID;
    return true;
}

bool isect__user_prim_occluded(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r)
{
    if (g->user.occluded)
        return g->user.occluded(g->user.user, prim, &r->ray);
    isect_hit h;
    isect__set_miss(&h);
    h.t = r->ray.tmax;
    return isect__user_prim_intersect(g, prim, r, &h);
}
