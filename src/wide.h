/*
 * wide.h — the 8-wide BVH that traversal runs on: its node and leaf-block
 * layout, and the traversal kernels (scalar reference, AVX2, AVX-512),
 * one of which is chosen at run time from the CPU.
 *
 * The binary SAH tree of bvh_build.c is collapsed into 8-wide nodes
 * (Dammertz et al. 2008, "Shallow Bounding Volume Hierarchies for Fast SIMD
 * Ray Tracing of Incoherent Rays"; Wald, Benthin, Boulos 2008, "Getting Rid
 * of Packets"): each node keeps its children's boxes in structure-of-arrays
 * form so that one ray is tested against all eight at once.  Leaves are
 * runs of blocks of eight primitives; a triangle block stores the three
 * corners of its triangles, also as structure of arrays, for the watertight
 * test vectorised across the block (Woop et al. 2013), which performs per
 * lane exactly the float operations of isect__triangle_watertight.
 */
#ifndef ISECT_WIDE_H
#define ISECT_WIDE_H

#include "internal.h"

#define ISECT_WIDE 8
/* The tree may be at most this deep; the kernels' stacks rely on it. */
#define ISECT_WIDE_MAX_DEPTH 64

/* Child reference: ISECT_CHILD_EMPTY, an inner node index, or
 * ISECT_CHILD_LEAF | first block index. */
#define ISECT_CHILD_EMPTY 0xFFFFFFFFu
#define ISECT_CHILD_LEAF 0x80000000u

/* 256 bytes, 64-byte aligned.  Empty slots have lo = +inf, hi = -inf, which
 * no slab test accepts.  For a leaf child, aux holds the numbers of its
 * triangle blocks (bits 0-7) and generic blocks (bits 8-15) that follow
 * each other from the first block, and its lane run (ISECT_AUX_*). */
/* Leaf aux fields beyond the block counts: the first lane of the leaf's
 * triangles in its first block, and their number (blocks are shared between
 * leaves, see wide_build.c; the kernels test whole blocks and ignore these,
 * the validator reads them). */
#define ISECT_AUX_LANE_SHIFT 16
#define ISECT_AUX_NTRI_SHIFT 19
#define ISECT_AUX_LANE(aux) (((aux) >> ISECT_AUX_LANE_SHIFT) & 7u)
#define ISECT_AUX_NTRI(aux) ((aux) >> ISECT_AUX_NTRI_SHIFT)

typedef struct isect_node8 {
    float lo_x[8], hi_x[8], lo_y[8], hi_y[8], lo_z[8], hi_z[8];
    uint32_t child[8];
    uint32_t aux[8];
} isect_node8;

/* 352 bytes: eight primitives.  A triangle block holds corners
 * v[corner][axis][lane]; a generic block (spheres, user geometry) uses only
 * the ids and goes through isect__prim_intersect.  Unused lanes have NaN
 * corners (no test accepts them) and geom_id = ISECT_INVALID_ID. */
typedef struct isect_block8 {
    float v[3][3][8];
    uint32_t geom_id[8];
    uint32_t prim_id[8];
} isect_block8;

typedef struct isect_wide_bvh {
    isect_node8 *nodes;  /* nodes[0] is the root */
    size_t node_count;
    isect_block8 *blocks;
    size_t block_count;
    uint32_t root;       /* a child reference: the root may be a leaf */
    uint32_t root_aux;
    float root_lo[3], root_hi[3];
    float max_abs;       /* largest |coordinate| of the root box */
    float tri_max_abs;   /* largest |coordinate| of a triangle corner in the blocks */
    /* a ray with every |org| <= ISECT_LEAF_SAFE_ORIGIN and |Sz| <= this
     * cannot overflow the float leaf test (wide_simd.inc) */
    float leaf_sz_limit;

    size_t max_depth;
    /* isect__wide_sah of the tree as the collapse made it: negative until
     * the first refit measures it, before changing any box (refits compare
     * their trees' cost with it) */
    double sah_built;
    /* per block, the box of its triangle lanes' corner displacements at the
     * last refit (lo x y z, hi x y z), for the leaves' boxes of a tree with
     * spatial splits (refit.c); allocated by such a tree's first refit */
    float *block_moves;
} isect_wide_bvh;

/* What the collapse needs to know of a binary BVH (bvh_build.c's tree,
 * seen through callbacks so the two layouts stay independent).  A leaf
 * holds the primitives first .. first + count - 1 of the tree's primitive
 * order; prim() tells which geometry primitive one of them is. */
typedef struct isect_bvh2_view {
    const void *ctx;
    size_t node_count; /* node ids are < node_count; 0 = empty tree */
    uint32_t root;
    bool (*is_leaf)(const void *ctx, uint32_t node);
    void (*children)(const void *ctx, uint32_t node, uint32_t *left, uint32_t *right);
    void (*bounds)(const void *ctx, uint32_t node, float lo[3], float hi[3]);
    void (*leaf_prims)(const void *ctx, uint32_t node, uint32_t *first, uint32_t *count);
    void (*prim)(const void *ctx, uint32_t index, uint32_t *geom_id, uint32_t *prim_id);
} isect_bvh2_view;

/* Collapse the binary tree seen through v into *w (allocated with the
 * scene's allocator).  On failure *w is empty and the status says why. */
isect_status isect__wide_build(const isect_scene *s, const isect_bvh2_view *v, isect_wide_bvh *w);
void isect__wide_release(const isect_scene *s, isect_wide_bvh *w);
/* max_abs from the root box and leaf_sz_limit from tri_max_abs, which the
 * caller has set (the collapse, and the refit). */
void isect__wide_set_limits(isect_wide_bvh *w);
/* The tree's SAH cost as the collapse's programme counts it (a node 1, a
 * leaf 1 a block, each weighted by its box's surface area relative to the
 * root's), from the boxes the nodes hold; 0 for an empty or flat root. */
double isect__wide_sah(const isect_wide_bvh *w);
/* Refit (refit.c): the tree's corner copies and boxes from the geometries'
 * current data, the structure kept.  *changed: some primitive became valid
 * or invalid (the tree cannot say so: the caller rebuilds instead; the
 * copies are then partly written).  The scene's bounds statistics are
 * updated on success. */
void isect__wide_refit(isect_scene *s, unsigned threads, bool *changed);
/* refit_avx2.c (compiled for AVX2): the refit's block pass on blocks
 * [b0, b1) (false: a lane no longer valid, or a bad shared index; moves,
 * unless NULL: each block's box of corner displacements, as block_moves)
 * and its leaf box of triangle lanes [lane, lane + nt) from block bl (and,
 * unless max_abs is NULL, their largest |coordinate|), a block at a time;
 * refit.c calls them when the scene's kernel is avx2 or avx512. */
bool isect__refit_blocks_avx2(const isect_scene *s, bool all_triangles, isect_block8 *blocks, size_t b0,
                              size_t b1, float lo[3], float hi[3], float *max_abs, float *moves);
void isect__refit_tri_box_avx2(const isect_block8 *bl, uint32_t lane, uint32_t nt, float lo[3], float hi[3],
                               float *max_abs);
/* Check the wide tree of a committed scene (the counterpart of
 * isect__bvh_validate): every block lane either empty (no id, NaN corners)
 * or in exactly one leaf's lane run, every valid primitive referenced once
 * (or, with spatial splits, at least once and covered by its leaves' boxes),
 * exact corner copies, every primitive inside its leaf's box, every child
 * box inside its parent's, depth bounded. */
isect_status isect__wide_validate(const isect_scene *s, char *msg, size_t msg_size);
/* The same for the binary tree of bvh_build.c. */
struct isect_bvh;
isect_status isect__wide_from_bvh(const isect_scene *s, const struct isect_bvh *b, isect_wide_bvh *w);

/* The kernels.  Each finds the same hit as the scan (same t bits, ids).
 * intersect returns true when it also completed the hit (a triangle: ng and
 * the refined t, from the leaf block's corners, which saves the caller a
 * trip to the index and vertex buffers); otherwise the caller finishes it.
 * A kernel has either the entries from a prepared ray (the scalar one,
 * which the SIMD kernels also call for rays they cannot take) or those
 * from the caller's ray (the SIMD ones); the others are NULL. */
typedef struct isect_wide_kernel {
    const char *name;
    bool (*intersect)(const isect_scene *s, const isect_wide_bvh *w, const isect_ray_prep *r,
                      isect_hit *best);
    bool (*occluded)(const isect_scene *s, const isect_wide_bvh *w, const isect_ray_prep *r);
    /* The same from the caller's ray, prepared by the kernel itself (NULL:
     * the caller prepares it with isect__prepare_ray and calls the above).
     * *hit is a miss on entry; a ray isect__prepare_ray rejects leaves it
     * one (and is not occluded).  Available kernels are those with one of
     * the two pairs. */
    bool (*intersect_ray)(const isect_scene *s, const isect_wide_bvh *w, const isect_ray *ray, isect_hit *hit);
    bool (*occluded_ray)(const isect_scene *s, const isect_wide_bvh *w, const isect_ray *ray);
    /* The batch calls' work for rays[0, n): per ray the same as
     * intersect_ray followed by isect__end_query (a miss record first), or
     * as occluded_ray (NULL: the caller does that ray by ray); the SIMD
     * kernels' is one loop over the rays (wide_simd.inc). */
    void (*intersect_batch)(const isect_scene *s, const isect_wide_bvh *w, const isect_ray *rays, isect_hit *hits,
                            size_t n);
    void (*occluded_batch)(const isect_scene *s, const isect_wide_bvh *w, const isect_ray *rays, bool *occluded,
                           size_t n);
} isect_wide_kernel;

extern const isect_wide_kernel isect__wide_kernel_scalar;
extern const isect_wide_kernel isect__wide_kernel_avx2;
extern const isect_wide_kernel isect__wide_kernel_avx512;

/* The kernel for this CPU, or the one named by the environment variable
 * ISECT_KERNEL (scalar, avx2, avx512) when it is set and the CPU runs it. */
const isect_wide_kernel *isect__wide_select_kernel(void);
/* Every kernel this CPU can run, for the tests (NULL-terminated). */
const isect_wide_kernel *const *isect__wide_kernels_available(void);

/* About the bytes of leaf blocks the collapse writes a primitive: 44 a
 * lane, 1.09-1.11 lanes a reference on the benchmark scenes (48-49 bytes),
 * and some room; the scene allocates its reference array this big, so that
 * the blocks can take it once the references are freed (reuse.c). */
#define ISECT_WIDE_BLOCK_BYTES_HINT ((size_t)52)

/* See isect_wide_bvh.leaf_sz_limit. */
#define ISECT_LEAF_SAFE_ORIGIN 1e10f

/* Conservative slab test margins (Ize, "Robust BVH Ray Traversal", JCGT
 * 2013): each slab distance (b - o) * (1/d) carries at most three roundings,
 * a relative error of gamma(3) = 3u/(1-3u), u = 2^-24.  Near distances are
 * moved down and far distances up by twice that (relative to |t|). */
#define ISECT_SLAB_MARGIN (2.0f * (3.0f * 0x1p-24f) / (1.0f - 3.0f * 0x1p-24f))
/* And by ISECT_SLAB_ABS (internal.h) as well. */

/* The end of the segment as the box tests see it: best.t moved out by
 * 2^-10 of |best.t|.  The watertight t = T/det cancels on large triangles
 * (3e-4 relative seen on Sponza), so a box entered a little after best.t
 * may still hold a candidate whose t is at or below best.t, or an equal-t
 * hit with a smaller id; culling at best.t itself could hide it and change
 * the answer from the scan's.  The binary traversal uses the same margin
 * (docs/architecture.md, "Why the BVH answers exactly what the scan
 * answers"). */
static inline float isect__cull_limit(float best_t) { return best_t + fabsf(best_t) * 0x1p-10f; }

/* Per-ray constants of the box test. */
typedef struct isect_box_prep {
    float org[3];
    /* 1/dir in double: +-inf for zero components, finite for denormal ones
     * (in float 1/2^-149 overflows to inf, and (plane - o) * inf put a box
     * the ray reaches at t = 1.5e14 at infinity: fuzz_scene) */
    double inv[3];
    int near_is_hi[3];
} isect_box_prep;

static inline void isect__box_prep(const isect_ray_prep *r, isect_box_prep *b)
{
    for (int i = 0; i < 3; i++) {
        b->org[i] = r->ray.org[i];
        b->inv[i] = 1.0 / (double)r->ray.dir[i];
        b->near_is_hi[i] = signbit(b->inv[i]) != 0;
    }
}

/* Lane-order-independent choice among candidate hits: the helper every
 * kernel uses to merge a candidate (t, u, v, geom, prim) into *best. */
static inline bool isect__take_if_closer(isect_hit *best, float t, float u, float v, uint32_t geom,
                                         uint32_t prim)
{
    if (!isect__closer(t, geom, prim, best))
        return false;
    best->t = t;
    best->u = u;
    best->v = v;
    best->geom_id = geom;
    best->prim_id = prim;
    return true;
}

/* The corners of the triangle in lane l of block bl. */
static inline void isect__block_corners(const isect_block8 *bl, int l, float a[3], float b[3], float c[3])
{
    for (int k = 0; k < 3; k++) {
        a[k] = bl->v[0][k][l];
        b[k] = bl->v[1][k][l];
        c[k] = bl->v[2][k][l];
    }
}

/* Complete a hit found in lane l of triangle block bl. */
static inline void isect__complete_from_block(const isect_block8 *bl, int l, const isect_ray *ray,
                                              isect_hit *hit)
{
    float a[3], b[3], c[3];
    isect__block_corners(bl, l, a, b, c);
    isect__triangle_complete(a, b, c, ray, hit);
}

#endif /* ISECT_WIDE_H */
