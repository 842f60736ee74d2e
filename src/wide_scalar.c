/*
 * wide_scalar.c — the portable traversal kernel of the 8-wide BVH: the
 * readable reference for the SIMD kernels, and the fallback on CPUs without
 * AVX2.  Lane by lane it does what the SIMD kernels do eight lanes at a
 * time: the conservative slab test (wide.h) and, in the leaves, the scalar
 * watertight test on the block's copies of the corners.
 */
#include "wide.h"

typedef struct stack_entry {
    uint32_t ref, aux;
    float tnear;
} stack_entry;

/* Slab test of lane i of node n against [tmin, tmax]; on a hit *tnear is
 * the conservative entry distance.  NaN slab distances (0 * inf, a ray in a
 * box face plane) are ignored, which keeps the test conservative.  In
 * double, like the SIMD kernels' exact test: a plane minus the origin may
 * exceed FLT_MAX (a box reaching past FLT_MAX, an origin near -FLT_MAX),
 * and that difference overflowing to inf in float would move the slab to
 * infinity and cull a box a double-precision primitive test hits. */
static bool box_lane(const isect_node8 *n, int i, const isect_box_prep *b, float tmin, float tmax,
                     float *tnear_out)
{
    const float *lo[3] = {n->lo_x, n->lo_y, n->lo_z};
    const float *hi[3] = {n->hi_x, n->hi_y, n->hi_z};
    double tnear = tmin, tfar = tmax;
    for (int a = 0; a < 3; a++) {
        const double nb = b->near_is_hi[a] ? hi[a][i] : lo[a][i];
        const double fb = b->near_is_hi[a] ? lo[a][i] : hi[a][i];
        const double tn = (nb - b->org[a]) * b->inv[a];
        const double tf = (fb - b->org[a]) * b->inv[a];
        tnear = tn > tnear ? tn : tnear; /* NaN tn keeps tnear */
        tfar = tf < tfar ? tf : tfar;
    }
    tnear = tnear * (signbit(tnear) ? 1.0 + ISECT_SLAB_MARGIN : 1.0 - ISECT_SLAB_MARGIN) - ISECT_SLAB_ABS;
    tfar = tfar * (signbit(tfar) ? 1.0 - ISECT_SLAB_MARGIN : 1.0 + ISECT_SLAB_MARGIN) + ISECT_SLAB_ABS;
    *tnear_out = (float)tnear;
    return tnear <= tfar;
}

/* Where the best hit so far came from: a triangle block lane (completed by
 * the kernel) or NULL (a generic primitive, completed by the caller). */
typedef struct best_source {
    const isect_block8 *block;
    int lane;
} best_source;

static void leaf_intersect(const isect_scene *s, const isect_wide_bvh *w, uint32_t first,
                           uint32_t aux, const isect_ray_prep *r, isect_hit *best, best_source *src)
{
    uint32_t ntri = aux & 0xFF, ngen = (aux >> 8) & 0xFF;
    for (uint32_t k = 0; k < ntri + ngen; k++) {
        const isect_block8 *bl = &w->blocks[first + k];
        for (int l = 0; l < ISECT_WIDE; l++) {
            if (bl->geom_id[l] == ISECT_INVALID_ID)
                continue;
            if (k < ntri) {
                float a[3], b[3], c[3], t, u, v;
                isect__block_corners(bl, l, a, b, c);
                if (isect__triangle_watertight(r, a, b, c, r->ray.tmin, best->t, &t, &u, &v) &&
                    isect__take_if_closer(best, t, u, v, bl->geom_id[l], bl->prim_id[l]))
                    *src = (best_source){bl, l};
            } else if (isect__prim_intersect(&s->geoms[bl->geom_id[l]], bl->prim_id[l], r, best)) {
                *src = (best_source){NULL, 0};
            }
        }
    }
}

static bool leaf_occluded(const isect_scene *s, const isect_wide_bvh *w, uint32_t first,
                          uint32_t aux, const isect_ray_prep *r)
{
    uint32_t ntri = aux & 0xFF, ngen = (aux >> 8) & 0xFF;
    for (uint32_t k = 0; k < ntri + ngen; k++) {
        const isect_block8 *bl = &w->blocks[first + k];
        for (int l = 0; l < ISECT_WIDE; l++) {
            if (bl->geom_id[l] == ISECT_INVALID_ID)
                continue;
            if (k < ntri) {
                float a[3], b[3], c[3], t, u, v;
                isect__block_corners(bl, l, a, b, c);
                if (isect__triangle_watertight(r, a, b, c, r->ray.tmin, r->ray.tmax, &t, &u, &v))
                    return true;
            } else if (isect__prim_occluded(&s->geoms[bl->geom_id[l]], bl->prim_id[l], r)) {
                return true;
            }
        }
    }
    return false;
}

/* The stack holds at most 7 entries per level of the tree; the collapse
 * bounds the depth (ISECT_WIDE_MAX_DEPTH in wide_build.c). */
#define STACK_SIZE (7 * 64 + 8)

static bool scalar_intersect(const isect_scene *s, const isect_wide_bvh *w, const isect_ray_prep *r,
                             isect_hit *best)
{
    if (w->root == ISECT_CHILD_EMPTY)
        return false;
    best_source src = {NULL, 0};
    isect_box_prep b;
    isect__box_prep(r, &b);
    stack_entry stack[STACK_SIZE];
    int sp = 0;
    stack[sp++] = (stack_entry){w->root, w->root_aux, -INFINITY};
    while (sp > 0) {
        stack_entry e = stack[--sp];
        if (e.tnear > isect__cull_limit(best->t))
            continue;
        if (e.ref & ISECT_CHILD_LEAF) {
            leaf_intersect(s, w, e.ref & ~ISECT_CHILD_LEAF, e.aux, r, best, &src);
            continue;
        }
        const isect_node8 *n = &w->nodes[e.ref];
        stack_entry hits[ISECT_WIDE];
        int nh = 0;
        for (int i = 0; i < ISECT_WIDE; i++) {
            float tn;
            if (n->child[i] != ISECT_CHILD_EMPTY && box_lane(n, i, &b, r->ray.tmin, isect__cull_limit(best->t), &tn)) {
                /* insertion sort, farthest first, so the nearest is popped first */
                int j = nh++;
                while (j > 0 && hits[j - 1].tnear < tn) {
                    hits[j] = hits[j - 1];
                    j--;
                }
                hits[j] = (stack_entry){n->child[i], n->aux[i], tn};
            }
        }
        for (int i = 0; i < nh; i++)
            stack[sp++] = hits[i];
    }
    if (!src.block)
        return false;
    isect__complete_from_block(src.block, src.lane, &r->ray, best);
    return true;
}

static bool scalar_occluded(const isect_scene *s, const isect_wide_bvh *w, const isect_ray_prep *r)
{
    if (w->root == ISECT_CHILD_EMPTY)
        return false;
    isect_box_prep b;
    isect__box_prep(r, &b);
    stack_entry stack[STACK_SIZE];
    int sp = 0;
    stack[sp++] = (stack_entry){w->root, w->root_aux, -INFINITY};
    while (sp > 0) {
        stack_entry e = stack[--sp];
        if (e.ref & ISECT_CHILD_LEAF) {
            if (leaf_occluded(s, w, e.ref & ~ISECT_CHILD_LEAF, e.aux, r))
                return true;
            continue;
        }
        const isect_node8 *n = &w->nodes[e.ref];
        for (int i = 0; i < ISECT_WIDE; i++) {
            float tn;
            if (n->child[i] != ISECT_CHILD_EMPTY && box_lane(n, i, &b, r->ray.tmin, r->ray.tmax, &tn))
                stack[sp++] = (stack_entry){n->child[i], n->aux[i], tn};
        }
    }
    return false;
}

const isect_wide_kernel isect__wide_kernel_scalar = {"scalar", scalar_intersect, scalar_occluded, NULL, NULL, NULL, NULL};
