/*
 * query.c — the query entry points: check the arguments, prepare the ray,
 * route it to the scene's acceleration structure (BVH or reference scan),
 * complete the hit record; and the batch calls, which split an array of rays
 * over threads.
 *
 * A ray flows: isect_intersect1 -> isect__prepare_ray (validity, shear
 * constants) -> isect__bvh_intersect or isect__scan_intersect (finds t, u, v,
 * ids) -> isect__finish_hit (ng, sphere u, v).
 */
#include "internal.h"
#include "wide.h"

static isect_status check_scene(const isect_scene *s, const char *fn)
{
    if (!s)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL scene", fn);
    if (!s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION, "%s: the scene is not committed", fn);
    return ISECT_OK;
}

static void intersect_one(const isect_scene *s, const isect_ray *ray, isect_hit *hit)
{
    isect_ray_prep r;
    isect__set_miss(hit);
    bool completed = false;
    if (s->wide && s->kernel->intersect_ray) {
        completed = s->kernel->intersect_ray(s, s->wide, ray, hit);
    } else {
        if (!isect__prepare_ray(ray, &r))
            return;
        hit->t = r.ray.tmax; /* the prepared (finite) end of the segment */
        if (s->wide)
            completed = s->kernel->intersect(s, s->wide, &r, hit);
        else if (s->options.accel == ISECT_ACCEL_SCAN)
            isect__scan_intersect(s, &r, hit);
        else
            isect__bvh_intersect(s, &r, hit);
    }
    isect__end_query(s, ray, hit, completed);
}

static bool occluded_one(const isect_scene *s, const isect_ray *ray)
{
    if (s->wide && s->kernel->occluded_ray)
        return s->kernel->occluded_ray(s, s->wide, ray);
    isect_ray_prep r;
    if (!isect__prepare_ray(ray, &r))
        return false;
    if (s->wide)
        return s->kernel->occluded(s, s->wide, &r);
    if (s->options.accel == ISECT_ACCEL_SCAN)
        return isect__scan_occluded(s, &r);
    return isect__bvh_occluded(s, &r);
}

isect_status isect_intersect1(const isect_scene *s, const isect_ray *ray, isect_hit *hit)
{
    static const char *fn = "isect_intersect1";
    if (hit)
        isect__set_miss(hit);
    isect_status st = check_scene(s, fn);
    if (st != ISECT_OK)
        return st;
    if (!ray || !hit)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn, !ray ? "ray" : "hit");
    intersect_one(s, ray, hit);
    return ISECT_OK;
}

isect_status isect_occluded1(const isect_scene *s, const isect_ray *ray, bool *occluded)
{
    static const char *fn = "isect_occluded1";
    if (occluded)
        *occluded = false;
    isect_status st = check_scene(s, fn);
    if (st != ISECT_OK)
        return st;
    if (!ray || !occluded)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn,
                           !ray ? "ray" : "occluded");
    *occluded = occluded_one(s, ray);
    return ISECT_OK;
}

/* ------------------------------------------------------------ batches */

/* Rays per work item: big enough to amortise the atomic, small enough to
 * balance incoherent batches. */
#define BATCH_CHUNK 256

typedef struct batch_job {
    const isect_scene *s;
    const isect_ray *rays;
    isect_hit *hits;
    bool *occluded;
} batch_job;

static void intersect_range(void *ctx, size_t begin, size_t end)
{
    const batch_job *job = ctx;
    const isect_scene *s = job->s;
    if (s->wide && s->kernel->intersect_batch) {
        s->kernel->intersect_batch(s, s->wide, job->rays + begin, job->hits + begin, end - begin);
        return;
    }
    for (size_t i = begin; i < end; i++)
        intersect_one(s, &job->rays[i], &job->hits[i]);
}

static void occluded_range(void *ctx, size_t begin, size_t end)
{
    const batch_job *job = ctx;
    const isect_scene *s = job->s;
    if (s->wide && s->kernel->occluded_batch) {
        s->kernel->occluded_batch(s, s->wide, job->rays + begin, job->occluded + begin, end - begin);
        return;
    }
    for (size_t i = begin; i < end; i++)
        job->occluded[i] = occluded_one(s, &job->rays[i]);
}

isect_status isect_intersect(const isect_scene *s, const isect_ray *rays, isect_hit *hits,
                             size_t count, unsigned threads)
{
    static const char *fn = "isect_intersect";
    isect_status st = check_scene(s, fn);
    if (st != ISECT_OK)
        return st;
    if (count == 0)
        return ISECT_OK;
    if (!rays || !hits)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn, !rays ? "rays" : "hits");
    batch_job job = {s, rays, hits, NULL};
    isect__parallel_for(count, BATCH_CHUNK, isect__resolve_threads(threads), intersect_range, &job);
    return ISECT_OK;
}

isect_status isect_occluded(const isect_scene *s, const isect_ray *rays, bool *occluded,
                            size_t count, unsigned threads)
{
    static const char *fn = "isect_occluded";
    isect_status st = check_scene(s, fn);
    if (st != ISECT_OK)
        return st;
    if (count == 0)
        return ISECT_OK;
    if (!rays || !occluded)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn,
                           !rays ? "rays" : "occluded");
    batch_job job = {s, rays, NULL, occluded};
    isect__parallel_for(count, BATCH_CHUNK, isect__resolve_threads(threads), occluded_range, &job);
    return ISECT_OK;
}
