/*
 * bvh_build.h — what the binary-BVH builders share (internal to bvh_*.c):
 * boxes, reference centroids, the SAH constants, and the finishing step
 * that hands a built node array to the scene.  The builders:
 *   bvh_sah.c     binned SAH (DEFAULT quality, and HIGH without spatial
 *                 splits; Wald 2007)
 *   bvh_sbvh.c    binned SAH with spatial splits (HIGH; Stich et al. 2009)
 *   bvh_morton.c  Morton-code LBVH (FAST quality)
 * with bvh_clip.c (the conservative clipping both spatial-split builders
 * use) and bvh_v4.h (the binned builders' 4-lane vectors).
 * bvh_build.c holds the entry point that checks the options and picks one,
 * bvh_validate.c the validator.
 */
#ifndef ISECT_BVH_BUILD_H
#define ISECT_BVH_BUILD_H

#include "bvh.h"

#include <float.h>
#include <stdlib.h>

/* SAH constants (termination and the reported cost): C_trav = 1 per
 * interior node, C_isect = 1 per primitive. */
#define SAH_TRAV 1.0
#define SAH_ISECT 1.0

typedef struct bbox {
    float lo[3], hi[3];
} bbox;

static inline void box_empty(bbox *b)
{
    for (int k = 0; k < 3; k++) {
        b->lo[k] = INFINITY;
        b->hi[k] = -INFINITY;
    }
}

static inline void box_grow(bbox *b, const float lo[3], const float hi[3])
{
    for (int k = 0; k < 3; k++) {
        b->lo[k] = lo[k] < b->lo[k] ? lo[k] : b->lo[k];
        b->hi[k] = hi[k] > b->hi[k] ? hi[k] : b->hi[k];
    }
}

static inline void box_union(bbox *b, const bbox *o) { box_grow(b, o->lo, o->hi); }

/* centroid of a reference, on the box clamped to +-FLT_MAX/2 so that it is
 * finite (infinite user boxes) and centroid differences cannot overflow */
static inline float clamp_half(float x)
{
    const float m = 0.5f * FLT_MAX;
    return x < -m ? -m : (x > m ? m : x);
}

static inline void ref_centroid(const isect_prim_ref *r, float c[3])
{
    for (int k = 0; k < 3; k++)
        c[k] = 0.5f * clamp_half(r->lo[k]) + 0.5f * clamp_half(r->hi[k]);
}

static inline double clamp_max(double x) { return x < -FLT_MAX ? -FLT_MAX : (x > FLT_MAX ? FLT_MAX : x); }

static inline double box_area(const bbox *b)
{
    double d[3];
    for (int k = 0; k < 3; k++) {
        d[k] = clamp_max(b->hi[k]) - clamp_max(b->lo[k]);
        if (!(d[k] >= 0.0))
            return 0.0; /* empty */
    }
    return 2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0]);
}


/* the surface area of the intersection of boxes a and b (0 when they do
 * not overlap) */
static inline double overlap_area(const bbox *a, const bbox *b)
{
    bbox i;
    for (int k = 0; k < 3; k++) {
        i.lo[k] = a->lo[k] > b->lo[k] ? a->lo[k] : b->lo[k];
        i.hi[k] = a->hi[k] < b->hi[k] ? a->hi[k] : b->hi[k];
        if (!(i.lo[k] <= i.hi[k]))
            return 0.0;
    }
    return box_area(&i);
}

/* The axis of a box's largest extent (the first on ties), or -1 when it has
 * none (a point or an empty box). */
static inline int widest_axis(const bbox *b)
{
    int axis = -1;
    double best = 0.0;
    for (int a = 0; a < 3; a++) {
        double e = (double)b->hi[a] - (double)b->lo[a];
        if (e > best) {
            best = e;
            axis = a;
        }
    }
    return axis;
}

static inline void bounds_of(const isect_prim_ref *refs, size_t begin, size_t end, bbox *b, bbox *c)
{
    box_empty(b);
    box_empty(c);
    for (size_t i = begin; i < end; i++) {
        float ce[3];
        ref_centroid(&refs[i], ce);
        box_grow(b, refs[i].lo, refs[i].hi);
        box_grow(c, ce, ce);
    }
}

/* a reference's box, replaced by b (a clipped piece) */
static inline void set_ref_box(isect_prim_ref *r, const bbox *b)
{
    memcpy(r->lo, b->lo, sizeof r->lo);
    memcpy(r->hi, b->hi, sizeof r->hi);
}

static inline void set_box(isect_bvh_node *node, const bbox *b)
{
    memcpy(node->lo, b->lo, sizeof node->lo);
    memcpy(node->hi, b->hi, sizeof node->hi);
}

/* Hand the finished node array to s->bvh with its leaf primitives: the
 * 48-byte copies the binary traversal reads (prims non-NULL, filled here
 * from refs), or else only the references' (geometry, primitive) ids, in
 * leaf order, for the collapse into the wide tree (which copies the
 * corners itself; this saves 40 bytes a primitive).  Takes ownership of
 * refs (freed), nodes, prims and bvh, and sets the scene's tree
 * statistics; on failure (out of memory for the ids) frees them all. */
isect_status isect__bvh_finish(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs, size_t count,
                               isect_bvh_node *nodes, size_t node_count, isect_bvh_prim *prims,
                               unsigned threads);

/* isect__wide_from_bvh (wide.h) for a tree that isect__bvh_finish handed
 * over without leaf copies, whose statistics it left incomplete: the
 * collapse's first walk over the binary nodes also fills st's sah_cost,
 * leaf_count, max_depth and max_leaf_primitives (the same sums, in the same
 * order, as for a tree with leaf copies) and b->depth. */
isect_status isect__wide_from_bvh_stats(const isect_scene *s, struct isect_bvh *b, struct isect_wide_bvh *w,
                                        isect_scene_stats *st);

/* Index of a new child pair (even) at the end of a growable node array
 * (*used nodes of *cap), or 0 when out of memory. */
uint32_t isect__bvh_node_pair(const isect_allocator *alloc, isect_bvh_node **nodes, size_t *used, size_t *cap);

/* The builders.  Each takes ownership of refs (count > 0) and bvh (with
 * max_leaf set); on success s->bvh = bvh, on failure both are freed and the
 * status says why.  leaf_copies: make the 48-byte leaf copies (see
 * isect__bvh_finish). */
/* Binned SAH (DEFAULT, and HIGH without spatial splits); max_refs > count
 * lets the top levels make spatial splits (bvh_spatial.c) up to max_refs
 * references in all (refs has room for refs_cap; the builder reallocates
 * it if they need more). */
isect_status isect__bvh_build_sah(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                  size_t count, size_t refs_cap, size_t max_refs,
                                  const isect_build_options *options, bool leaf_copies);
/* Spatial-split SAH (ISECT_BUILD_HIGH with a split budget >= 0): refs may
 * be duplicated up to max_refs references in total (>= count). */
isect_status isect__bvh_build_sbvh(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                   size_t count, size_t max_refs, const isect_build_options *options,
                                   bool leaf_copies);
/* The DEFAULT quality's binned-SAH subtree of refs[0, n) (n > 0, box nb,
 * centroid box cb, its root at tree level `level`), built on the calling
 * thread: the root into *root, its other nodes into nodes[0, 2 n - 2),
 * refs reordered into leaf order.  Child indices come out relative to
 * node_base (the index nodes[0] will have), leaf indices to ref_base (the
 * index refs[0] will have).  Returns the number of nodes written to nodes.
 * Allocates nothing. */
size_t isect__bvh_sah_subtree(isect_prim_ref *refs, size_t n, const bbox *nb, const bbox *cb, unsigned max_leaf,
                              unsigned level, isect_bvh_node *root, isect_bvh_node *nodes, size_t node_base,
                              uint32_t ref_base);
/* Spatial splits (bvh_clip.c): the corners of triangle reference r, in
 * double; and the box of triangle v clipped to the slab lo_s <= x_axis <=
 * hi_s (either end may be infinite), padded, rounded outward to float and
 * intersected with `within` (the reference's box), false when empty.  The
 * box is conservative: see bvh_clip.c. */
void isect__ref_corners(const isect_scene *s, const isect_prim_ref *r, double v[3][3]);
bool isect__clip_box(const double v[3][3], int axis, double lo_s, double hi_s, const bbox *within, bbox *out);

/* A spatial split at x_axis = s, for isect__cut_reference: the binned
 * children's boxes lb, rb, their areas al, ar and counts nl, nr. */
typedef struct isect_cut_plane {
    int axis;
    double s;
    bbox lb, rb;
    double al, ar, nl, nr;
} isect_cut_plane;

/* Where triangle reference x, whose box crosses plane p, goes: both sides,
 * clipped (0: boxes *cl and *cr); one side, clipped, when nothing of the
 * triangle is on the other (-2 left in *cl, 2 right in *cr); or one side
 * whole (-1 left, 1 right) when that costs the binned children less (the
 * unsplitting of Stich et al. 2009). */
int isect__cut_reference(const isect_scene *s, const isect_prim_ref *x, const isect_cut_plane *p, bbox *cl,
                         bbox *cr);

isect_status isect__bvh_build_morton(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                     size_t count, unsigned threads, bool leaf_copies);

#endif /* ISECT_BVH_BUILD_H */
