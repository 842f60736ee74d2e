/*
 * bvh_spatial.h — spatial splits for the top of the binned builder
 * (internal to bvh_sah.c and bvh_spatial_apply.c, which makes a round's
 * splits; the code is in bvh_spatial.c).
 *
 * A node's box is cut into ISECT_SPATIAL_BINS slabs along each axis that is
 * not thin; each triangle reference enters the slab of its box's low end and
 * leaves from the slab of its high end, and the pieces of the triangle in
 * the slabs between grow those slabs' boxes (Stich et al. 2009).  Other
 * primitives are never cut: they sit whole in the slab of their centroid.
 * The binning estimates (float pieces); applying a split clips the
 * references that cross the plane conservatively (bvh_clip.c).
 *
 * The binned counts bound the children: a split at plane p makes at most
 * nl references on the left (those entering before p) and nr on the right
 * (those leaving at or after p), because isect__spatial_partition classifies
 * each reference by the same float bin computation.
 */
#ifndef ISECT_BVH_SPATIAL_H
#define ISECT_BVH_SPATIAL_H

#include "bvh_v4.h"

#define ISECT_SPATIAL_BINS 16

/* One slab's bin: the bounds of the pieces in it (lane 3 zero) and the
 * references entering and leaving there; 64 bytes, so that the binning
 * finds all of it from one byte offset, 64 (16 a + k). */
typedef struct isect_spatial_bin {
    v4 lo, hi;
    uint32_t enter, exit;
    uint32_t pad[6];
} isect_spatial_bin;

typedef struct isect_spatial_bins {
    isect_spatial_bin bin[3][ISECT_SPATIAL_BINS];
} isect_spatial_bins;

/* The slabs of a node: bin k of axis a covers [lo + k w, lo + (k + 1) w);
 * a coordinate x is in bin trunc(clamp((x - lo) inv, 0, bins - 1)). */
typedef struct isect_spatial_setup {
    const isect_scene *s;
    bool all_triangles; /* no primitive to look up: every one is a triangle */
    bool active[3];
    float lo[3], inv[3], w[3];
} isect_spatial_setup;

typedef struct isect_spatial_split {
    int axis; /* -1: none */
    unsigned plane;
    double cost; /* half areas times counts, as the object sweeps compute it */
    bbox lb, rb; /* the binned children's boxes */
    size_t nl, nr; /* the binned counts: bounds on the children's sizes */
} isect_spatial_split;

/* The slabs of a node of box nb (finite); false when no axis is long
 * enough to cut. */
bool isect__spatial_setup(const isect_scene *s, bool all_triangles, const bbox *nb, isect_spatial_setup *ss);
void isect__spatial_bins_clear(isect_spatial_bins *b);
void isect__spatial_bins_merge(isect_spatial_bins *dst, const isect_spatial_bins *src);
/* grow b by refs[begin], refs[begin + step], ... before refs[end] */
void isect__spatial_bin(const isect_spatial_setup *ss, const isect_prim_ref *refs, size_t begin, size_t end,
                        size_t step, isect_spatial_bins *b);
/* grow b by refs[begin, end): the counts of every one, the boxes of those
 * at first + k box_step (triangles-only scenes; otherwise every box) */
void isect__spatial_bin_sampled(const isect_spatial_setup *ss, const isect_prim_ref *refs, size_t begin, size_t end,
                                size_t first, size_t box_step, isect_spatial_bins *b);
/* the cheapest plane over the active axes (the first on ties) */
isect_spatial_split isect__spatial_sweep(const isect_spatial_setup *ss, const isect_spatial_bins *b);
/* Splitting node refs[0, n) by sp, in place, in two steps.  First the
 * references are reordered: those below the plane (in slabs, as binned),
 * then those whose box crosses it, refs[mb, me), then those above.  The
 * caller does it in two passes, each a partition made block by block (so
 * that it can run on several threads) and then merged: the first by the
 * slab a reference enters (me: those entering below the plane), the second,
 * of refs[0, me), by the slab it leaves (mb).  One block of a pass:
 * refs[0, n) reordered so that those with (enters ? the slab it enters :
 * the slab it leaves) below sp's plane come first (a branch-free Lomuto
 * pass; a three-way partition's branches mispredicted, 10 ns a reference on
 * Crytek Sponza); returns their count. */
size_t isect__spatial_split_block(const isect_spatial_setup *ss, const isect_spatial_split *sp, bool enters,
                                  isect_prim_ref *refs, size_t n);
/* Then each crossing reference goes left or right, clipped to its side
 * (isect__clip_box), or whole when that is cheaper (the paper's
 * unsplitting), or both ways, clipped.  The left child becomes refs[0,
 * *nl), the right one refs[*nl, n) followed by the *extra references at
 * *tail (the pieces of the references that went both ways, which the
 * caller places at refs[n] once it has moved what follows).  work: room
 * for 3 (me - mb) references (*tail points into it).  false when a side
 * came out empty; refs[0, n) are then only reordered. */
bool isect__spatial_cut(const isect_spatial_setup *ss, const isect_spatial_split *sp, isect_prim_ref *refs,
                        size_t n, size_t mb, size_t me, isect_prim_ref *work, size_t *nl, size_t *extra,
                        const isect_prim_ref **tail);

#endif /* ISECT_BVH_SPATIAL_H */
