/*
 * bvh.h — the binary BVH: node and leaf layout, limits, and the internal
 * validator.  Built by bvh_build.c (binned SAH, Wald 2007), traversed by
 * bvh_traverse.c (ordered, conservative slab test after Ize 2013).
 *
 * Layout (see docs/architecture.md, "BVH"):
 *   nodes:  32 bytes each.  The two children of an interior node are
 *           adjacent (index, index + 1) and the pair starts at an even
 *           index, so with the 64-byte aligned array both child boxes tested
 *           at one step share one cache line.  Node 0 is the root, node 1 is
 *           padding.
 *   prims:  48 bytes per primitive reference, in leaf order, each leaf a
 *           contiguous run (with spatial splits one triangle may have
 *           references in several leaves): a copy of the triangle's three corners (or the
 *           sphere's x, y, z, r) plus geom_id, prim_id and kind, so leaf tests
 *           never chase index buffers.
 *
 * The tree is a plain binary tree whose leaves are contiguous runs of
 * primitives; a later wide-BVH pass can collapse it into 4/8-wide nodes.
 */
#ifndef ISECT_BVH_H
#define ISECT_BVH_H

#include "internal.h"

/* Levels of the deepest tree the builder makes (the root is level 1).  The
 * builder uses SAH splits only up to level ISECT_BVH_SAH_LEVELS; deeper
 * nodes are split at the object median, which halves the primitive count,
 * so a node at level 33 with at most 2^31 primitives has leaves at level
 * <= 33 + 31 = 64.  The traversal stack needs at most MAX_DEPTH - 1 slots. */
#define ISECT_BVH_MAX_DEPTH 64
#define ISECT_BVH_SAH_LEVELS 32

/* max_leaf_size: 0 picks the default; above the cap is an invalid argument. */
#define ISECT_BVH_DEFAULT_LEAF 4
#define ISECT_BVH_MAX_LEAF 64

typedef struct isect_bvh_node {
    float lo[3];
    uint32_t index; /* interior: first child (the other is index + 1); leaf: first prim */
    float hi[3];
    uint32_t count; /* 0: interior; otherwise the leaf's primitive count */
} isect_bvh_node;

typedef struct isect_bvh_prim {
    float v[9];       /* triangle: v0, v1, v2; sphere: x, y, z, r; user: unused */
    uint32_t geom_id;
    uint32_t prim_id;
    uint32_t kind;    /* isect_geom_kind */
} isect_bvh_prim;

_Static_assert(sizeof(isect_bvh_node) == 32, "BVH node must be 32 bytes");
_Static_assert(sizeof(isect_bvh_prim) == 48, "BVH leaf primitive must be 48 bytes");

/* Which primitive a leaf entry is, all the collapse into the wide tree
 * needs of it (it copies the corners itself). */
typedef struct isect_leaf_id {
    uint32_t geom_id;
    uint32_t prim_id;
} isect_leaf_id;

struct isect_bvh {
    isect_bvh_node *nodes; /* node_count entries (0 for an empty scene) */
    size_t node_count;
    isect_bvh_prim *prims; /* prim_count entries, leaf order (NULL: see ids) */
    uint32_t *ids;         /* instead of prims when the tree is built only to be
                            * collapsed into the wide one: the same order,
                            * scene-wide primitive indices (geometry
                            * prim_offset + prim_id, isect__prim_of_index) */
    size_t prim_count;
    unsigned max_leaf;     /* the leaf size bound the tree was built with */
    unsigned depth;        /* levels (1 = the root is a leaf; 0 = empty) */
};

/* Spatial splits (bvh_sbvh.c, ISECT_BUILD_HIGH): the split budget when the
 * options leave it 0, and the cap on references whatever the budget (leaf
 * indices and node counts stay within 32 bits). */
#define ISECT_BVH_DEFAULT_SPLIT_BUDGET 0.5f
/* larger budgets are clamped to this (the builder reserves their room) */
/* DEFAULT's budget for the spatial splits of its top levels (bvh_sah.c) */
#define ISECT_BVH_DEFAULT_TOP_SPLIT_BUDGET 0.25f
#define ISECT_BVH_MAX_SPLIT_BUDGET 3.0f
#define ISECT_BVH_MAX_REFERENCES ((size_t)0x7FFFFFFF)

/* Check the tree of a committed BVH scene: every valid primitive referenced
 * (and no invalid one), leaf copies equal to the geometry's data, every
 * child box inside its parent's, leaf sizes and depth within their bounds,
 * and the counts in the stats.  When the tree holds as many references as
 * valid primitives (no spatial splits), each primitive exactly once with
 * its whole bounds inside its leaf's box; when it holds more
 * (stats.reference_count, spatial splits), each at least once, a primitive
 * referenced once (and every sphere or user primitive) with its whole
 * bounds inside the leaf box, and a triangle referenced several times
 * covered: its corners, points along its edges and a grid of interior
 * points (computed in double) each inside the box of at least one leaf that
 * holds it (up to the float rounding of the point).  ISECT_OK, or
 * ISECT_ERROR_INVALID_OPERATION with the first problem described in msg
 * (msg may be NULL). */
isect_status isect__bvh_validate(const isect_scene *s, char *msg, size_t msg_size);

/* The primitive-side checks both validators (binary and wide) share: the
 * tree's n leaf references, ref_prim[i] the scene-wide primitive index
 * (geometry prim_offset + prim_id) of reference i and ref_box[i] (lo[3],
 * hi[3]) the box of the leaf holding it, against the rules above (exactly
 * once when n equals the valid primitive count, else at least once with
 * coverage).  The references' records themselves are checked by the
 * caller. */
isect_status isect__validate_references(const isect_scene *s, const uint32_t *ref_prim,
                                        const float (*ref_box)[6], size_t n, char *msg, size_t msg_size);

#endif /* ISECT_BVH_H */
