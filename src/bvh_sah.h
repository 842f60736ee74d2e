/*
 * bvh_sah.h — the binned SAH builder's private types (bvh_sah.c), shared
 * with the code that makes a top round's spatial splits in place
 * (bvh_spatial_apply.c).  Not part of any other file's interface.
 */
#ifndef ISECT_BVH_SAH_H
#define ISECT_BVH_SAH_H

#include "bvh_spatial.h"

/* a node's centroid bins: nb per axis, a centroid c in bin (c - lo) scale
 * of an active axis (an inactive one collects everything in bin 0) */
typedef struct bin_setup {
    unsigned nb;
    float lo[3], scale[3];
    bool active[3];
} bin_setup;

/* a node's split, as do_split chose it */
typedef struct split {
    bool leaf;
    /* a spatial split, made after the round (mid and the boxes unset until
     * then), with the object split to fall back on */
    bool spatial;
    /* a spatial split was evaluated and gained less than SPATIAL_POOR_GAIN
     * (bvh_sah.c) */
    bool spatial_poor;
    size_t mid;
    bbox lb, lc, rb, rc;
    isect_spatial_setup ss;
    isect_spatial_split ssp;
    bin_setup obs;
    int oaxis;
    unsigned oplane;
    /* apply_spatial's bookkeeping: the crossing range's end, the node's
     * slots in the work array, and its pieces waiting there */
    size_t cross_end, work, extra, tail;
    /* and the boxes of its references below the plane and above it */
    fold below, above;
} split;

/* A node of the top rounds, or a subtree task. */
typedef struct job {
    uint32_t slot; /* its node's slot in the top nodes */
    size_t begin, end;
    bbox nb, cb;
    unsigned level;
    size_t max_refs;    /* top rounds: the references its subtree may hold (spatial splits) */
    bool no_spatial;    /* top rounds: an ancestor's spatial split gained too little */
    split sp;           /* top rounds: the split */
    isect_bvh_node root; /* task: the subtree root */
    /* task: where its next child pairs go: out[0 .. cap) are the slots of
     * global index base .., used of them taken; on the build threads a
     * chunk of the node pool (see node_pool), else a contiguous range */
    isect_bvh_node *out;
    size_t base, used, cap;
    size_t chunk;       /* task on the pool: its current chunk */
    bool overflow;      /* task: more nodes than reserved (cannot happen) */
} job;

typedef struct job_list {
    job *v;
    size_t n, cap;
} job_list;

typedef struct build_ctx {
    const isect_allocator *alloc;
    isect_prim_ref *refs;
    unsigned bins;
    /* a node of n references gets at most max(4, n / refs_per_bin) bins:
     * 4 for DEFAULT, 1 for HIGH (see do_split) */
    unsigned refs_per_bin;
    unsigned max_leaf;
    /* DEFAULT, built only to be collapsed into the wide tree: a node of
     * at most max_leaf references is a leaf, no split evaluated (see
     * build_rec) */
    bool leaf_at_max;
    unsigned threads;
    size_t task_max; /* subtrees of at most this many prims become tasks */
    struct binset *par_bins; /* PAR_BIN_CHUNKS binsets, or NULL */
    /* spatial splits in the top rounds: in nodes of at least spatial_min
     * references (0: none) */
    const isect_scene *s;
    size_t spatial_min;
    bool all_triangles;
    isect_spatial_bins *par_sbins; /* PAR_BIN_CHUNKS, or NULL */
    struct node_pool *pool; /* the tasks' node chunks on several threads, or NULL */
} build_ctx;

/* the old end of a spatially split node and the growth of the array up to
 * and including it (array order) */
typedef struct grown {
    size_t end, growth;
} grown;

/* the memory the round's spatial splits reuse from round to round */
typedef struct spatial_mem {
    isect_prim_ref *work; /* the round's crossing references and their pieces */
    size_t work_cap;
    size_t refs_cap; /* of ctx->refs */
    size_t max_refs; /* the budget: never more references than this */
    grown *g;
    size_t g_cap;
    /* the reorder's blocks, nodes and merge items (reorder_pass), and its
     * block and merge item sizes (REORDER_BLOCK, MERGE_CHUNK) */
    size_t block, merge;
    struct reorder_block *blocks;
    size_t blocks_cap;
    struct reorder_node *nodes;
    size_t nodes_cap;
    struct merge_item *items;
    size_t items_cap;
} spatial_mem;

/* The object split's partition and the median split (bvh_sah.c), for a
 * spatial split that falls back on them. */
size_t isect__sah_partition(isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs, int a,
                            unsigned plane, split *sp, bool clamp);
void isect__sah_median_split(const build_ctx *ctx, size_t begin, size_t end, const bbox *cb, split *sp);

/* bvh_spatial_apply.c: *mem empty, for an array of refs_cap references
 * that may grow to max_refs; and its release. */
void isect__spatial_mem_init(spatial_mem *mem, size_t refs_cap, size_t max_refs);
void isect__spatial_mem_free(const isect_allocator *alloc, spatial_mem *mem);
/* Make the spatial splits the round v[0, m) chose, in place, moving the
 * round's other nodes, the tasks and the top nodes' leaves with them; *used
 * is the count of references in ctx->refs.  False when out of memory. */
bool isect__apply_spatial(build_ctx *ctx, job *v, size_t m, job_list *tasks, isect_bvh_node *top,
                          size_t top_used, size_t *used, spatial_mem *mem);

#endif /* ISECT_BVH_SAH_H */
