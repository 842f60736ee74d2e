/*
 * geometry.c — per-primitive operations dispatched on the geometry kind:
 * bounds, closest-hit and any-hit tests, and completing a hit record.  The
 * reference scan and the BVH leaves both come through here (or through the
 * same primitive tests), so they agree bit for bit.
 */
#include "internal.h"

bool isect__prim_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3])
{
    switch (g->kind) {
    case ISECT_GEOM_TRIANGLES: return isect__triangle_bounds(g, prim, lo, hi);
    case ISECT_GEOM_SPHERES: return isect__sphere_bounds(g, prim, lo, hi);
    case ISECT_GEOM_USER: return isect__user_bounds(g, prim, lo, hi);
    }
    return false;
}

bool isect__prim_intersect(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r,
                           isect_hit *best)
{
    float t, u = 0.0f, v = 0.0f;
    switch (g->kind) {
    case ISECT_GEOM_TRIANGLES: {
        const uint32_t *ix = isect__triangle(g, prim);
        if (!isect__triangle_watertight(r, isect__vertex(g, ix[0]), isect__vertex(g, ix[1]),
                                        isect__vertex(g, ix[2]), r->ray.tmin, best->t, &t, &u, &v))
            return false;
        break;
    }
    case ISECT_GEOM_SPHERES:
        if (!isect__sphere_intersect(&r->ray, isect__sphere(g, prim), r->ray.tmin, best->t, &t))
            return false;
        break;
    case ISECT_GEOM_USER:
        return isect__user_prim_intersect(g, prim, r, best);
    default:
        return false;
    }
    if (!isect__closer(t, g->id, prim, best))
        return false;
    best->t = t;
    best->u = u;
    best->v = v;
    best->geom_id = g->id;
    best->prim_id = prim;
    return true;
}

bool isect__prim_occluded(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r)
{
    float t, u, v;
    switch (g->kind) {
    case ISECT_GEOM_TRIANGLES: {
        const uint32_t *ix = isect__triangle(g, prim);
        return isect__triangle_watertight(r, isect__vertex(g, ix[0]), isect__vertex(g, ix[1]),
                                          isect__vertex(g, ix[2]), r->ray.tmin, r->ray.tmax, &t,
                                          &u, &v);
    }
    case ISECT_GEOM_SPHERES:
        return isect__sphere_intersect(&r->ray, isect__sphere(g, prim), r->ray.tmin, r->ray.tmax, &t);
    case ISECT_GEOM_USER:
        return isect__user_prim_occluded(g, prim, r);
    }
    return false;
}

void isect__finish_hit(const isect_geometry *g, const isect_ray *ray, isect_hit *hit)
{
    hit->inst_id = ISECT_INVALID_ID;
    switch (g->kind) {
    case ISECT_GEOM_TRIANGLES: isect__triangle_finish(g, ray, hit); break;
    case ISECT_GEOM_SPHERES: isect__sphere_finish(g, ray, hit); break;
    case ISECT_GEOM_USER: break; /* the callback stored u, v, ng */
    }
}
