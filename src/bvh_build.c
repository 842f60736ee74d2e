/*
 * bvh_build.c — the binary BVH: the build entry point (option checks, the
 * builder for the requested quality), the leaf copies and statistics of a
 * finished tree, and its release.  The builders live in bvh_sah.c
 * (DEFAULT, and HIGH with a negative split budget), bvh_sbvh.c (HIGH:
 * spatial splits) and bvh_morton.c (FAST), the validator in
 * bvh_validate.c.
 *
 * The reported SAH cost is
 *   sum_interior A(n)/A(root) * C_trav + sum_leaves A(l)/A(root) * |l| * C_isect
 * with surface areas computed in double on boxes clamped to +-FLT_MAX (so
 * infinite user boxes give large finite areas); when the root has zero area
 * every ratio is taken as 1.
 */
#include "bvh_build.h"

/* ----------------------------------------------------- leaf primitives */

typedef struct prims_job {
    const isect_scene *s;
    const isect_prim_ref *refs;
    isect_bvh_prim *prims;
} prims_job;

static void prims_range(void *p, size_t begin, size_t end)
{
    prims_job *job = p;
    for (size_t i = begin; i < end; i++) {
        const isect_prim_ref *r = &job->refs[i];
        const isect_geometry *g = &job->s->geoms[r->geom_id];
        isect_bvh_prim *o = &job->prims[i];
        memset(o, 0, sizeof *o);
        o->geom_id = r->geom_id;
        o->prim_id = r->prim_id;
        o->kind = (uint32_t)g->kind;
        if (g->kind == ISECT_GEOM_TRIANGLES) {
            const uint32_t *ix = isect__triangle(g, r->prim_id);
            for (int k = 0; k < 3; k++)
                memcpy(&o->v[3 * k], isect__vertex(g, ix[k]), 3 * sizeof(float));
        } else if (g->kind == ISECT_GEOM_SPHERES) {
            memcpy(o->v, isect__sphere(g, r->prim_id), 4 * sizeof(float));
        }
    }
}

typedef struct ids_job {
    const isect_scene *s;
    const isect_prim_ref *refs;
    uint32_t *ids;
} ids_job;

static void ids_range(void *p, size_t begin, size_t end)
{
    ids_job *job = p;
    const isect_geometry *g = job->s->geoms;
    for (size_t i = begin; i < end; i++)
        job->ids[i] = g[job->refs[i].geom_id].prim_offset + job->refs[i].prim_id;
}

/* --------------------------------------------------------------- stats */

static double node_area(const isect_bvh_node *n)
{
    bbox b;
    memcpy(b.lo, n->lo, sizeof b.lo);
    memcpy(b.hi, n->hi, sizeof b.hi);
    return box_area(&b);
}

/* the statistics that need no walk of the tree */
static void size_stats(const struct isect_bvh *bvh, isect_scene_stats *st)
{
    st->sah_cost = 0.0;
    st->node_count = bvh->node_count ? bvh->node_count - 1 : 0; /* not the padding slot */
    st->leaf_count = 0;
    st->max_depth = 0;
    st->max_leaf_primitives = 0;
    st->accel_bytes = sizeof *bvh + bvh->node_count * sizeof(isect_bvh_node) +
                      bvh->prim_count * sizeof(isect_bvh_prim);
    st->reference_count = bvh->prim_count; /* > the valid count only with spatial splits */
}

static void compute_stats(const struct isect_bvh *bvh, isect_scene_stats *st)
{
    size_stats(bvh, st);
    if (!bvh->node_count)
        return;
    const double root_area = node_area(&bvh->nodes[0]);
    uint32_t stack[ISECT_BVH_MAX_DEPTH + 1];
    unsigned depth_of[ISECT_BVH_MAX_DEPTH + 1];
    int sp = 0;
    stack[sp] = 0;
    depth_of[sp++] = 1;
    while (sp > 0) {
        sp--;
        const isect_bvh_node *n = &bvh->nodes[stack[sp]];
        unsigned d = depth_of[sp];
        double ratio = root_area > 0.0 ? node_area(n) / root_area : 1.0;
        if (d > st->max_depth)
            st->max_depth = d;
        if (n->count) {
            st->leaf_count++;
            st->sah_cost += ratio * SAH_ISECT * n->count;
            if (n->count > st->max_leaf_primitives)
                st->max_leaf_primitives = n->count;
        } else {
            st->sah_cost += ratio * SAH_TRAV;
            if (sp + 2 > ISECT_BVH_MAX_DEPTH + 1)
                continue; /* cannot happen (the validator reports depth) */
            /* the left child is visited first: the builders place a
             * node's left subtree right after its child pair, so this order
             * walks the array forwards (right first missed the cache on
             * about every other node: 28 ms of a dragon's commit) */
            stack[sp] = n->index + 1;
            depth_of[sp++] = d + 1;
            stack[sp] = n->index;
            depth_of[sp++] = d + 1;
        }
    }
}

/* ---------------------------------------------------------------- build */

void isect__bvh_release(isect_scene *s)
{
    struct isect_bvh *bvh = s->bvh;
    if (!bvh)
        return;
    isect__free(&s->alloc, bvh->nodes);
    isect__free(&s->alloc, bvh->prims);
    isect__free(&s->alloc, bvh->ids);
    isect__free(&s->alloc, bvh);
    s->bvh = NULL;
}

uint32_t isect__bvh_node_pair(const isect_allocator *alloc, isect_bvh_node **nodes, size_t *used, size_t *cap)
{
    if (!isect__grow_array(alloc, (void **)nodes, cap, *used, *used + 2, sizeof **nodes))
        return 0;
    uint32_t i = (uint32_t)*used;
    *used += 2;
    return i;
}

isect_status isect__bvh_finish(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs, size_t count,
                               isect_bvh_node *nodes, size_t node_count, isect_bvh_prim *prims,
                               unsigned threads)
{
    uint32_t *ids = NULL;
    if (prims) {
        prims_job pj = {s, refs, prims};
        isect__parallel_for(count, 16384, threads, prims_range, &pj);
    } else {
        /* the ids (4 bytes) instead of the references (32), whose array,
         * its pages already faulted in, the collapse's leaf blocks then
         * take (reuse.c; the scene allocates it big enough) */
        ids = isect__alloc_array(&s->alloc, count, sizeof *ids);
        if (!ids) {
            isect__free(&s->alloc, refs);
            isect__free(&s->alloc, nodes);
            isect__free(&s->alloc, bvh);
            return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "isect_scene_commit: out of memory for the BVH leaves");
        }
        isect__prefault(ids, count * sizeof *ids, threads);
        ids_job ij = {s, refs, ids};
        isect__parallel_for(count, 65536, threads, ids_range, &ij);
    }
    isect__free(&s->alloc, refs);
    bvh->nodes = nodes;
    bvh->node_count = node_count;
    bvh->prims = prims;
    bvh->ids = ids;
    bvh->prim_count = count;
    if (prims) {
        compute_stats(bvh, &s->stats);
        bvh->depth = (unsigned)s->stats.max_depth;
    } else {
        /* the tree is only built to be collapsed: the collapse walks every
         * node anyway and adds the rest (isect__wide_from_bvh_stats) */
        size_stats(bvh, &s->stats);
    }
    s->bvh = bvh;
    return ISECT_OK;
}

/* The references a tree over count primitives may hold: spatial splits
 * add up to budget * count (HIGH at every level, DEFAULT in its top
 * levels); none for a negative budget or FAST. */
static size_t max_refs_of(const isect_build_options *options, size_t count)
{
    if (options->quality == ISECT_BUILD_FAST || options->split_budget < 0.0f || isnan(options->split_budget))
        return count;
    double budget = options->split_budget > 0.0f                ? options->split_budget
                    : options->quality == ISECT_BUILD_HIGH ? ISECT_BVH_DEFAULT_SPLIT_BUDGET
                                                             : ISECT_BVH_DEFAULT_TOP_SPLIT_BUDGET;
    if (budget > ISECT_BVH_MAX_SPLIT_BUDGET)
        budget = ISECT_BVH_MAX_SPLIT_BUDGET;
    const double limit = (double)count * (1.0 + budget);
    const size_t m = limit >= (double)ISECT_BVH_MAX_REFERENCES ? ISECT_BVH_MAX_REFERENCES : (size_t)limit;
    return m < count ? count : m;
}

size_t isect__bvh_ref_capacity(const isect_build_options *options, size_t prim_count)
{
    /* HIGH's builder copies the references into its own pool */
    return options->quality == ISECT_BUILD_DEFAULT ? max_refs_of(options, prim_count) : prim_count;
}

isect_status isect__bvh_build(isect_scene *s, isect_prim_ref *refs, size_t count, size_t refs_cap,
                              const isect_build_options *options, bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    isect__bvh_release(s);
    unsigned max_leaf = options->max_leaf_size ? options->max_leaf_size : ISECT_BVH_DEFAULT_LEAF;
    if (isnan(options->split_budget)) {
        isect__free(alloc, refs);
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: split_budget is NaN", fn);
    }
    if (max_leaf > ISECT_BVH_MAX_LEAF) {
        isect__free(alloc, refs);
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT,
                           "%s: max_leaf_size %u exceeds the limit of %u primitives per leaf", fn,
                           options->max_leaf_size, (unsigned)ISECT_BVH_MAX_LEAF);
    }
    struct isect_bvh *bvh = isect__alloc(alloc, sizeof *bvh);
    if (!bvh) {
        isect__free(alloc, refs);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory for the BVH", fn);
    }
    memset(bvh, 0, sizeof *bvh);
    bvh->max_leaf = max_leaf;
    if (count == 0) {
        isect__free(alloc, refs);
        s->bvh = bvh;
        compute_stats(bvh, &s->stats);
        return ISECT_OK;
    }
    if (options->quality == ISECT_BUILD_FAST)
        return isect__bvh_build_morton(s, bvh, refs, count, isect__resolve_threads(options->threads), leaf_copies);
    const bool high = options->quality == ISECT_BUILD_HIGH;
    const size_t max_refs = max_refs_of(options, count);
    if (high && max_refs > count)
        return isect__bvh_build_sbvh(s, bvh, refs, count, max_refs, options, leaf_copies);
    return isect__bvh_build_sah(s, bvh, refs, count, refs_cap, max_refs, options, leaf_copies);
}
