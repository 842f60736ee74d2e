/*
 * bvh_traverse.c — single-ray traversal of the binary BVH: closest hit
 * (front to back: the nearer child first, the farther one on a small stack
 * with its entry distance, culled when it is entered beyond the current best
 * hit) and any hit (stops at the first primitive hit).
 *
 * Exactness.  The leaves call exactly the primitive tests of the reference
 * scan (isect__triangle_watertight on bit-identical vertex copies,
 * isect__sphere_intersect, the user callbacks) with the same [tmin, best.t]
 * interval, and the tie rule isect__closer makes the closest hit independent
 * of the visiting order.  So the BVH returns what the scan returns provided
 * the box test never rejects a box holding a primitive the leaf test would
 * report.  The slab test is therefore conservative in floating point:
 *
 *  - Ize, "Robust BVH Ray Traversal", JCGT 2(2), 2013: each computed slab
 *    distance (p - o) * (1/d) carries three roundings; scaling the far
 *    distances by 1 + 2*gamma(3) makes the computed near <= far whenever the
 *    exact ones are.  We fold a slightly larger factor, 1 + 2^-20 (it also
 *    covers the rounding of inv * factor, four roundings in all), into the
 *    reciprocal used for the far planes.
 *  - The comparison with the ray interval uses [tmin * (1 - 2^-10),
 *    best.t * (1 + 2^-10)]: a margin that absorbs the error of the primitive
 *    tests' own t (a hit reported at t whose true point lies beyond the box:
 *    the watertight t = T/det cancels on large triangles spanning the
 *    origin's depth, 3e-4 relative error was seen on Crytek Sponza), so
 *    equal-t ties across leaves are seen too.  A box entered exactly at
 *    best.t is visited (the comparison is <=).  This is a bound in practice,
 *    not a proof: the watertight t error has no relative bound for a nearly
 *    edge-on triangle (small det).
 *  - A zero direction component gives 1/d = +-inf; (p - o) * inf is then
 *    +-inf (slab fully on one side: correct) or NaN when the origin lies in
 *    the slab plane.  Every min/max is written `x < acc ? x : acc`, so a NaN
 *    never replaces the running value: that slab does not constrain the
 *    interval (conservative).  A subnormal non-zero component, whose
 *    reciprocal overflows, is given a NaN reciprocal on purpose: its slab is
 *    ignored (conservative) rather than computed wrongly.
 *  - Rays with tmin < 0 can meet boxes at negative t, where scaling by a
 *    factor > 1 would shrink the interval; they take a variant that widens
 *    by |t| * 2^-20 instead (same tree, same leaves).
 *
 * Stack: the builder bounds the depth to ISECT_BVH_MAX_DEPTH levels (bvh.h),
 * and at most one entry is pushed per level descended, so
 * ISECT_BVH_MAX_DEPTH - 1 entries suffice.
 */
#include "bvh.h"

#include <float.h>
#include <stddef.h>

#define FAR_WIDEN (1.0f + 0x1p-20f)
#define ROBUST_K 0x1p-20f
#define T_MARGIN 0x1p-10f

typedef struct trav_ray {
    float o[3];
    float inv_n[3]; /* reciprocal for the near planes */
    float inv_f[3]; /* for the far planes (widened in the fast variant) */
    unsigned near_off[3], far_off[3]; /* byte offsets of the planes in a node */
} trav_ray;

typedef struct stack_entry {
    uint32_t node;
    float tn;
} stack_entry;

static inline void trav_setup(const isect_ray_prep *r, trav_ray *t, bool robust)
{
    for (int a = 0; a < 3; a++) {
        const float d = r->ray.dir[a];
        float inv = (d != 0.0f && fabsf(d) < FLT_MIN) ? NAN : 1.0f / d;
        const bool neg = signbit(d);
        t->o[a] = r->ray.org[a];
        t->inv_n[a] = inv;
        t->inv_f[a] = robust ? inv : inv * FAR_WIDEN;
        const unsigned lo = (unsigned)(offsetof(isect_bvh_node, lo) + sizeof(float) * (unsigned)a);
        const unsigned hi = (unsigned)(offsetof(isect_bvh_node, hi) + sizeof(float) * (unsigned)a);
        t->near_off[a] = neg ? hi : lo;
        t->far_off[a] = neg ? lo : hi;
    }
}

static inline float plane(const isect_bvh_node *n, unsigned off)
{
    return *(const float *)(const void *)((const char *)n + off);
}

static inline float lo_of(float t, bool robust)
{
    return robust ? t - fabsf(t) * T_MARGIN : t * (1.0f - T_MARGIN);
}

static inline float hi_of(float t, bool robust)
{
    return robust ? t + fabsf(t) * T_MARGIN : t * (1.0f + T_MARGIN);
}

/* Does the ray meet box n within [tlo, thi]?  *tn: the entry distance.
 * The slab distances are computed in double: a plane minus the origin may
 * exceed FLT_MAX (a box reaching past FLT_MAX, an origin near -FLT_MAX),
 * and in float that difference would overflow to inf, move the slab to
 * infinity and cull a box a double-precision primitive test hits. */
static inline __attribute__((always_inline)) bool box_test(const isect_bvh_node *n, const trav_ray *t,
                                                           float tlo, float thi, float *tn_out,
                                                           bool robust)
{
    const double nx = ((double)plane(n, t->near_off[0]) - t->o[0]) * t->inv_n[0];
    const double ny = ((double)plane(n, t->near_off[1]) - t->o[1]) * t->inv_n[1];
    const double nz = ((double)plane(n, t->near_off[2]) - t->o[2]) * t->inv_n[2];
    const double fx = ((double)plane(n, t->far_off[0]) - t->o[0]) * t->inv_f[0];
    const double fy = ((double)plane(n, t->far_off[1]) - t->o[1]) * t->inv_f[1];
    const double fz = ((double)plane(n, t->far_off[2]) - t->o[2]) * t->inv_f[2];
    double tn, tf;
    if (robust) {
        tn = -INFINITY;
        tn = nx > tn ? nx : tn;
        tn = ny > tn ? ny : tn;
        tn = nz > tn ? nz : tn;
        tf = INFINITY;
        tf = fx < tf ? fx : tf;
        tf = fy < tf ? fy : tf;
        tf = fz < tf ? fz : tf;
        tn = tn - fabs(tn) * ROBUST_K;
        tf = tf + fabs(tf) * ROBUST_K;
        tn = tlo > tn ? tlo : tn;
        tf = thi < tf ? thi : tf;
    } else {
        tn = tlo;
        tn = nx > tn ? nx : tn;
        tn = ny > tn ? ny : tn;
        tn = nz > tn ? nz : tn;
        tf = thi;
        tf = fx < tf ? fx : tf;
        tf = fy < tf ? fy : tf;
        tf = fz < tf ? fz : tf;
    }
    tn -= ISECT_SLAB_ABS; /* see internal.h */
    tf += ISECT_SLAB_ABS;
    *tn_out = (float)tn;
    return tn <= tf;
}

/* Closest hit among the leaf's primitives; whether *best changed. */
static inline bool leaf_intersect(const isect_scene *s, const isect_bvh_prim *p, uint32_t count,
                                  const isect_ray_prep *r, isect_hit *best)
{
    bool changed = false;
    for (uint32_t i = 0; i < count; i++, p++) {
        float t, u = 0.0f, v = 0.0f;
        if (p->kind == ISECT_GEOM_TRIANGLES) {
            if (!isect__triangle_watertight(r, p->v, p->v + 3, p->v + 6, r->ray.tmin, best->t, &t, &u, &v))
                continue;
        } else if (p->kind == ISECT_GEOM_SPHERES) {
            if (!isect__sphere_intersect(&r->ray, p->v, r->ray.tmin, best->t, &t))
                continue;
        } else {
            changed |= isect__user_prim_intersect(&s->geoms[p->geom_id], p->prim_id, r, best);
            continue;
        }
        if (!isect__closer(t, p->geom_id, p->prim_id, best))
            continue;
        best->t = t;
        best->u = u;
        best->v = v;
        best->geom_id = p->geom_id;
        best->prim_id = p->prim_id;
        changed = true;
    }
    return changed;
}

static inline bool leaf_occluded(const isect_scene *s, const isect_bvh_prim *p, uint32_t count,
                                 const isect_ray_prep *r)
{
    for (uint32_t i = 0; i < count; i++, p++) {
        float t, u, v;
        if (p->kind == ISECT_GEOM_TRIANGLES) {
            if (isect__triangle_watertight(r, p->v, p->v + 3, p->v + 6, r->ray.tmin, r->ray.tmax, &t, &u, &v))
                return true;
        } else if (p->kind == ISECT_GEOM_SPHERES) {
            if (isect__sphere_intersect(&r->ray, p->v, r->ray.tmin, r->ray.tmax, &t))
                return true;
        } else if (isect__user_prim_occluded(&s->geoms[p->geom_id], p->prim_id, r)) {
            return true;
        }
    }
    return false;
}

static inline __attribute__((always_inline)) void intersect_impl(const isect_scene *s,
                                                                 const isect_ray_prep *r,
                                                                 isect_hit *best, bool robust)
{
    const struct isect_bvh *bvh = s->bvh;
    const isect_bvh_node *nodes = bvh->nodes;
    const isect_bvh_prim *prims = bvh->prims;
    trav_ray tr;
    trav_setup(r, &tr, robust);
    const float tlo = lo_of(r->ray.tmin, robust);
    float thi = hi_of(best->t, robust);
    stack_entry stack[ISECT_BVH_MAX_DEPTH];
    int sp = 0;
    float tn0, tn1;
    if (!box_test(&nodes[0], &tr, tlo, thi, &tn0, robust))
        return;
    uint32_t ni = 0;
    for (;;) {
        const isect_bvh_node *n = &nodes[ni];
        if (n->count == 0) {
            const uint32_t c = n->index;
            const bool h0 = box_test(&nodes[c], &tr, tlo, thi, &tn0, robust);
            const bool h1 = box_test(&nodes[c + 1], &tr, tlo, thi, &tn1, robust);
            if (h0 | h1) {
                /* branch-free choice: the nearer hit child next, the other
                 * one pushed (the push is undone unless both were hit) */
                const bool second = !h0 || (h1 && tn1 < tn0);
                ni = c + second;
                stack[sp].node = c + !second;
                stack[sp].tn = second ? tn0 : tn1;
                sp += h0 & h1;
                continue;
            }
        } else if (leaf_intersect(s, prims + n->index, n->count, r, best)) {
            thi = hi_of(best->t, robust);
        }
        /* pop the next subtree still entered within the (shrunk) interval */
        for (;;) {
            if (sp == 0)
                return;
            sp--;
            if (stack[sp].tn <= thi) {
                ni = stack[sp].node;
                break;
            }
        }
    }
}

static inline __attribute__((always_inline)) bool occluded_impl(const isect_scene *s,
                                                                const isect_ray_prep *r, bool robust)
{
    const struct isect_bvh *bvh = s->bvh;
    const isect_bvh_node *nodes = bvh->nodes;
    const isect_bvh_prim *prims = bvh->prims;
    trav_ray tr;
    trav_setup(r, &tr, robust);
    const float tlo = lo_of(r->ray.tmin, robust);
    const float thi = hi_of(r->ray.tmax, robust);
    uint32_t stack[ISECT_BVH_MAX_DEPTH];
    int sp = 0;
    float tn0, tn1;
    if (!box_test(&nodes[0], &tr, tlo, thi, &tn0, robust))
        return false;
    uint32_t ni = 0;
    for (;;) {
        const isect_bvh_node *n = &nodes[ni];
        if (n->count == 0) {
            const uint32_t c = n->index;
            const bool h0 = box_test(&nodes[c], &tr, tlo, thi, &tn0, robust);
            const bool h1 = box_test(&nodes[c + 1], &tr, tlo, thi, &tn1, robust);
            if (h0 | h1) {
                const bool second = !h0 || (h1 && tn1 < tn0);
                ni = c + second;
                stack[sp] = c + !second;
                sp += h0 & h1;
                continue;
            }
        } else if (leaf_occluded(s, prims + n->index, n->count, r)) {
            return true;
        }
        if (sp == 0)
            return false;
        ni = stack[--sp];
    }
}

static void intersect_fast(const isect_scene *s, const isect_ray_prep *r, isect_hit *best)
{
    intersect_impl(s, r, best, false);
}

static void intersect_robust(const isect_scene *s, const isect_ray_prep *r, isect_hit *best)
{
    intersect_impl(s, r, best, true);
}

void isect__bvh_intersect(const isect_scene *s, const isect_ray_prep *r, isect_hit *best)
{
    if (!s->bvh || !s->bvh->node_count)
        return;
    if (r->ray.tmin >= 0.0f)
        intersect_fast(s, r, best);
    else
        intersect_robust(s, r, best);
}

bool isect__bvh_occluded(const isect_scene *s, const isect_ray_prep *r)
{
    if (!s->bvh || !s->bvh->node_count)
        return false;
    if (r->ray.tmin >= 0.0f)
        return occluded_impl(s, r, false);
    return occluded_impl(s, r, true);
}
