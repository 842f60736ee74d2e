/*
 * wide_build.c — collapse a binary BVH into the 8-wide layout of wide.h.
 *
 * Wide BVHs from binary ones as in Dammertz et al. 2008 and Wald, Benthin,
 * Boulos 2008 ("Getting Rid of Packets"); which binary nodes become wide
 * nodes, which are skipped and which subtrees become leaves is decided by
 * the SAH-optimal dynamic programme of Ylitie, Karras, Laine 2017 (below)
 * instead of the greedy "open the largest child" rule: on Crytek Sponza it
 * has 42% fewer wide nodes and ~12% fewer instructions per ray.  A subtree
 * of up to 16 primitives may become one leaf (one or two blocks of eight).
 * Triangle corners are copied into the blocks in structure-of-arrays form,
 * bit for bit, so the SIMD leaf test sees exactly the scan's vertex values;
 * the lanes of a block are shared between leaves (packer, below).
 */
#include "wide.h"
#include "bvh.h"
#include "bvh_build.h"

#include <float.h>
#include <stdio.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <stdlib.h>

/* The SAH-optimal collapse plan of one binary node n (Ylitie, Karras,
 * Laine 2017, "Efficient Incoherent Ray Traversal on GPUs Through
 * Compressed Wide BVHs", section 3): cost[i - 1] is the least SAH cost of
 * representing n's subtree by at most i children of a wide node; how[0]
 * says how n is represented as one child (0: a leaf of its blocks; k > 0:
 * a wide node whose first k slots go to n's left subtree, the others to its
 * right), how[i - 1] for i > 1 whether i slots are better spent splitting n
 * (k slots left, i - k right) than on n alone (0).  Only how is kept per
 * node, 3 bits per i (every value is below ISECT_WIDE), next to the node's
 * primitive count; a node's costs live on the recursion's stack until its
 * parent has used them.  So the plan is 8 bytes per binary node (a dragon:
 * 7.6 MB; fresh memory is slow to touch). */
typedef struct node_plan {
    uint32_t count; /* primitives below the node */
    uint32_t how;   /* how[i - 1] in bits 3 (i - 1) .. 3 (i - 1) + 2 */
} node_plan;

#define HOW_BITS 3
_Static_assert(ISECT_WIDE <= (1 << HOW_BITS) && ISECT_WIDE * HOW_BITS <= 32, "how fits 32 bits");

static inline unsigned how_of(const node_plan *p, int slots)
{
    return (p->how >> (HOW_BITS * (slots - 1))) & ((1u << HOW_BITS) - 1);
}

typedef struct dp_cost {
    float cost[ISECT_WIDE];
} dp_cost;

/*
 * Leaf blocks are shared: the triangles of a leaf occupy a run of lanes
 * [lane, lane + n) that spans the fewest blocks possible (one for n <= 8),
 * and the free lanes at the end of a block take a later small leaf
 * (best fit: the block with the fewest free lanes that suffice; the most
 * recent such block, for locality).  A ray that tests a shared block also
 * tests the other leaf's triangles there: real triangles of the scene, so
 * the closest hit and the any-hit answer cannot change, and the SIMD step
 * costs the same.  Without sharing a block averaged ~6 of 8 lanes used.
 * Leaves with spheres or user primitives take fresh blocks only.
 */
#define PACK_NONE 0xFFFFFFFFu

typedef struct packer {
    uint32_t *next;               /* per block: the next one in its free list */
    uint32_t head[ISECT_WIDE];    /* head[k]: a block with k free lanes (1..7) */
    size_t count;                 /* blocks used */
} packer;

static void pack_reset(packer *pk)
{
    for (int k = 0; k < ISECT_WIDE; k++)
        pk->head[k] = PACK_NONE;
    pk->count = 0;
}

static void pack_push(packer *pk, uint32_t block, uint32_t free_lanes)
{
    pk->next[block] = pk->head[free_lanes];
    pk->head[free_lanes] = block;
}

/* Place n > 0 triangle lanes; returns the first block, *lane the first
 * lane in it; *fresh the number of newly started blocks (from the end). */
static uint32_t pack_place(packer *pk, uint32_t n, uint32_t *lane, uint32_t *fresh)
{
    if (n < ISECT_WIDE)
        for (uint32_t k = n; k < ISECT_WIDE; k++) {
            uint32_t b = pk->head[k];
            if (b == PACK_NONE)
                continue;
            pk->head[k] = pk->next[b];
            if (k > n)
                pack_push(pk, b, k - n);
            *lane = ISECT_WIDE - k;
            *fresh = 0;
            return b;
        }
    uint32_t q = (n + ISECT_WIDE - 1) / ISECT_WIDE, rem = n % ISECT_WIDE;
    uint32_t b = (uint32_t)pk->count;
    pk->count += q;
    if (rem)
        pack_push(pk, b + q - 1, ISECT_WIDE - rem);
    *lane = 0;
    *fresh = q;
    return b;
}

typedef struct collapse {
    const isect_scene *s;
    const isect_bvh2_view *v;
    /* bvh_build.c's tree, read directly instead of through v when the
     * collapse is given it (isect__wide_from_bvh): nodes, and the leaf
     * primitives' ids in ids or prims */
    const isect_bvh_node *bn;
    const uint32_t *bids;
    const isect_bvh_prim *bprims;
    isect_wide_bvh *w;
    node_plan *plan;         /* the collapse plan and primitive count, per binary node */
    uint32_t *subtree_tris;  /* triangles below each binary node; NULL: all primitives are */
    packer pk;
    double root_area;        /* the plan weighs areas relative to the root's */
    /* the top of the tree stops at task subtrees (see isect__wide_build):
     * the plan's tasks are the maximal subtrees of at most task_max
     * primitives, which the top's recursion meets in the order they were
     * found; task_cost holds the costs of their roots in that order (NULL
     * in a task's own context) */
    const dp_cost *task_cost;
    size_t plan_next;         /* the next plan task the top meets */
    uint32_t task_max;        /* subtrees of at most this many primitives are tasks */
    struct wtask *tasks;      /* the emission tasks, in DFS order */
    size_t task_count, task_next;
    size_t node_next;         /* the next wide node this context writes */
    size_t block_base;        /* this context's blocks start here (pk counts from it) */
    int max_depth;
    bool too_deep;
    bool too_big_leaf; /* a leaf of more than LEAF_PRIMS_MAX primitives */
    float tri_max_abs; /* largest |coordinate| of the triangle corners this context wrote */
} collapse;

/* A subtree collapsed on its own (possibly on another thread) into its own
 * ranges of the node and block arrays; its root reference goes to slot
 * `slot` of top node `parent` (or is the tree's root: parent = NONE). */
typedef struct wtask {
    uint32_t node;     /* binary node */
    int depth;
    uint32_t parent, slot;
    size_t nodes, bound, blocks; /* its wide nodes, block bound, blocks */
    size_t node_base, block_base, next_base;
    uint32_t ref, aux;
    int max_depth;
    bool too_deep, too_big_leaf;
    float tri_max_abs;
} wtask;

/* Half the surface area of a box, in double on coordinates clamped to
 * +-FLT_MAX (finite even for huge or infinite user boxes). */
static double half_area(const float lo[3], const float hi[3])
{
    double d[3];
    for (int i = 0; i < 3; i++) {
        double l = lo[i] < -FLT_MAX ? -FLT_MAX : lo[i], h = hi[i] > FLT_MAX ? FLT_MAX : hi[i];
        d[i] = h > l ? h - l : 0.0;
    }
    return d[0] * d[1] + d[1] * d[2] + d[2] * d[0];
}

static bool is_triangle_geom(const collapse *c, uint32_t geom)
{
    return c->s->geoms[geom].kind == ISECT_GEOM_TRIANGLES;
}

/* The binary tree: direct reads of bvh_build.c's nodes, or the view. */
static inline bool bin_is_leaf(const collapse *c, uint32_t node)
{
    return c->bn ? c->bn[node].count != 0 : c->v->is_leaf(c->v->ctx, node);
}

static inline void bin_children(const collapse *c, uint32_t node, uint32_t *l, uint32_t *r)
{
    if (c->bn) {
        *l = c->bn[node].index;
        *r = *l + 1;
    } else {
        c->v->children(c->v->ctx, node, l, r);
    }
}

static inline void bin_bounds(const collapse *c, uint32_t node, float lo[3], float hi[3])
{
    if (c->bn) {
        memcpy(lo, c->bn[node].lo, 3 * sizeof(float));
        memcpy(hi, c->bn[node].hi, 3 * sizeof(float));
    } else {
        c->v->bounds(c->v->ctx, node, lo, hi);
    }
}

static inline void bin_leaf_prims(const collapse *c, uint32_t node, uint32_t *first, uint32_t *n)
{
    if (c->bn) {
        *first = c->bn[node].index;
        *n = c->bn[node].count;
    } else {
        c->v->leaf_prims(c->v->ctx, node, first, n);
    }
}

/* hint: see isect__prim_of_index */
static inline void bin_prim(const collapse *c, uint32_t index, uint32_t *hint, uint32_t *geom, uint32_t *prim)
{
    if (c->bids) {
        isect__prim_of_index(c->s, c->bids[index], hint, geom, prim);
    } else if (c->bprims) {
        *geom = c->bprims[index].geom_id;
        *prim = c->bprims[index].prim_id;
    } else {
        c->v->prim(c->v->ctx, index, geom, prim);
    }
}

/* triangles below a binary node */
static inline uint32_t tris_of(const collapse *c, uint32_t node)
{
    return c->subtree_tris ? c->subtree_tris[node] : c->plan[node].count;
}

static uint32_t blocks_for(uint32_t tris, uint32_t gens);

/*
 * The cost model of the plan: a wide node costs C_NODE8 and a leaf C_BLOCK8
 * per block of eight, each weighted by the surface area of its box (the
 * probability that a ray through the root visits it); the two are about
 * equally expensive to test (one eight-lane step each).  A subtree of at
 * most LEAF_MERGE_MAX primitives may become one leaf.
 */
#define C_NODE8 1.0f
#define C_BLOCK8 1.0f
#define LEAF_MERGE_MAX (2 * ISECT_WIDE)
/* subtrees of at most max(n / 32, this) primitives are collapsed as tasks */
#define COLLAPSE_TASK_MIN 4096u

/* The cheapest division of i slots between a node's children l and r, for
 * every i at once: best[i - 1] = min over 1 <= k < i of el[k - 1] +
 * er[i - k - 1], k[i - 1] the first k that attains it (+inf and 0 for
 * i = 1).  The same sums and strict comparisons, in the same k order, as
 * a loop over k for each i (so the same plan), written lane-parallel for
 * SIMD: the copy of er behind ISECT_WIDE infinities makes each shifted
 * row an unaligned load.  Against the branchy loops: plan_subtree 21.2M ->
 * 18.8M instructions on bunny (callgrind). */
static void divide_slots(const dp_cost *el, const dp_cost *er, float best[ISECT_WIDE], uint32_t k_out[ISECT_WIDE])
{
    float pad[2 * ISECT_WIDE];
    for (int j = 0; j < ISECT_WIDE; j++) {
        pad[j] = INFINITY;
        pad[ISECT_WIDE + j] = er->cost[j];
    }
#if defined(__SSE2__)
    _Static_assert(ISECT_WIDE == 8, "two four-lane halves");
    __m128 b0 = _mm_set1_ps(INFINITY), b1 = b0;
    __m128i k0 = _mm_setzero_si128(), k1 = k0;
    for (int k = 1; k < ISECT_WIDE; k++) {
        const __m128 a = _mm_set1_ps(el->cost[k - 1]);
        const __m128 x0 = _mm_add_ps(a, _mm_loadu_ps(pad + ISECT_WIDE - k));
        const __m128 x1 = _mm_add_ps(a, _mm_loadu_ps(pad + ISECT_WIDE + 4 - k));
        const __m128i m0 = _mm_castps_si128(_mm_cmplt_ps(x0, b0)), m1 = _mm_castps_si128(_mm_cmplt_ps(x1, b1));
        b0 = _mm_min_ps(x0, b0); /* x0 < b0 ? x0 : b0 */
        b1 = _mm_min_ps(x1, b1);
        const __m128i kk = _mm_set1_epi32(k);
        k0 = _mm_or_si128(_mm_and_si128(m0, kk), _mm_andnot_si128(m0, k0));
        k1 = _mm_or_si128(_mm_and_si128(m1, kk), _mm_andnot_si128(m1, k1));
    }
    _mm_storeu_ps(best, b0);
    _mm_storeu_ps(best + 4, b1);
    _mm_storeu_si128((__m128i *)k_out, k0);
    _mm_storeu_si128((__m128i *)(k_out + 4), k1);
#else
    for (int j = 0; j < ISECT_WIDE; j++) {
        best[j] = INFINITY;
        k_out[j] = 0;
    }
    for (uint32_t k = 1; k < ISECT_WIDE; k++) {
        const float a = el->cost[k - 1];
        const float *row = pad + ISECT_WIDE - k; /* row[j] = er[j - k]; +inf for j < k */
        for (int j = 0; j < ISECT_WIDE; j++) {
            const float x = a + row[j];
            const bool lt = x < best[j];
            best[j] = lt ? x : best[j];
            k_out[j] = lt ? k : k_out[j];
        }
    }
#endif
}

/* Fill the counts and the plan of node's subtree (postorder) and return
 * the node's costs. */
static dp_cost plan_subtree(collapse *c, uint32_t node)
{
    node_plan *e = &c->plan[node];
    if (c->task_cost && e->count <= c->task_max)
        return c->task_cost[c->plan_next++]; /* planned by its task */
    dp_cost out;
    float lo[3], hi[3];
    bin_bounds(c, node, lo, hi);
    /* the area relative to the root's, in [0, 1]: finite float costs */
    const float area = c->root_area > 0.0 ? (float)(half_area(lo, hi) / c->root_area) : 1.0f;
    if (bin_is_leaf(c, node)) {
        uint32_t first, n, t = 0;
        bin_leaf_prims(c, node, &first, &n);
        if (c->subtree_tris) {
            uint32_t hint = 0;
            for (uint32_t i = 0; i < n; i++) {
                uint32_t g, p;
                bin_prim(c, first + i, &hint, &g, &p);
                t += is_triangle_geom(c, g);
            }
            c->subtree_tris[node] = t;
        } else {
            t = n;
        }
        e->count = n;
        e->how = 0;
        const float leaf = area * C_BLOCK8 * (float)blocks_for(t, n - t);
        for (int i = 0; i < ISECT_WIDE; i++)
            out.cost[i] = leaf;
        return out;
    }
    uint32_t l, r;
    bin_children(c, node, &l, &r);
    const dp_cost cl = plan_subtree(c, l), cr = plan_subtree(c, r);
    const dp_cost *el = &cl, *er = &cr;
    const uint32_t n = c->plan[l].count + c->plan[r].count;
    const uint32_t t = c->subtree_tris ? c->subtree_tris[l] + c->subtree_tris[r] : n;
    e->count = n;
    if (c->subtree_tris)
        c->subtree_tris[node] = t;
    /* as one wide node: the best division of its slots between l and r */
    float div[ISECT_WIDE];
    uint32_t div_k[ISECT_WIDE];
    divide_slots(el, er, div, div_k);
    float inner = div[ISECT_WIDE - 1] + area * C_NODE8;
    const uint32_t inner_k = div_k[ISECT_WIDE - 1] ? div_k[ISECT_WIDE - 1] : 1; /* 0: costs not finite */
    const bool may_merge = n <= LEAF_MERGE_MAX;
    const float leaf = may_merge ? area * C_BLOCK8 * (float)blocks_for(t, n - t) : 0.0f;
    uint32_t how;
    if (may_merge && leaf <= inner) {
        out.cost[0] = leaf;
        how = 0;
    } else {
        out.cost[0] = inner;
        how = (uint32_t)inner_k;
    }
    /* i slots: split between l and r when that is cheaper than one child */
    for (int i = 2; i <= ISECT_WIDE; i++) {
        const bool split = div[i - 1] < out.cost[0];
        out.cost[i - 1] = split ? div[i - 1] : out.cost[0];
        how |= (split ? div_k[i - 1] : 0) << (HOW_BITS * (i - 1));
    }
    e->how = how;
    return out;
}

/* Append the primitives of a subtree to out[*n]. */
static void gather(collapse *c, uint32_t node, isect_leaf_id *out, uint32_t *n)
{
    if (bin_is_leaf(c, node)) {
        uint32_t first, count;
        bin_leaf_prims(c, node, &first, &count);
        uint32_t hint = 0;
        for (uint32_t i = 0; i < count; i++, (*n)++)
            bin_prim(c, first + i, &hint, &out[*n].geom_id, &out[*n].prim_id);
        return;
    }
    uint32_t l, r;
    bin_children(c, node, &l, &r);
    gather(c, l, out, n);
    gather(c, r, out, n);
}

static uint32_t blocks_for(uint32_t tris, uint32_t gens)
{
    return (tris + ISECT_WIDE - 1) / ISECT_WIDE + (gens + ISECT_WIDE - 1) / ISECT_WIDE;
}

/* Append to kids the subtrees that fill `slots` slots for node (plan). */
static void expand_slots(collapse *c, uint32_t node, int slots, uint32_t kids[ISECT_WIDE], int *n)
{
    const int k = (int)how_of(&c->plan[node], slots);
    if (slots == 1 || k == 0) {
        kids[(*n)++] = node;
        return;
    }
    uint32_t l, r;
    bin_children(c, node, &l, &r);
    expand_slots(c, l, k, kids, n);
    expand_slots(c, r, slots - k, kids, n);
}

/* The children of the wide node that represents node (not a leaf). */
static int open_children(collapse *c, uint32_t node, uint32_t kids[ISECT_WIDE])
{
    const int k = (int)how_of(&c->plan[node], 1);
    uint32_t l, r;
    bin_children(c, node, &l, &r);
    int n = 0;
    expand_slots(c, l, k, kids, &n);
    expand_slots(c, r, ISECT_WIDE - k, kids, &n);
    return n;
}

static bool becomes_leaf(collapse *c, uint32_t node)
{
    return bin_is_leaf(c, node) || how_of(&c->plan[node], 1) == 0;
}

/* Primitives of a subtree that becomes one leaf: at most a binary leaf's
 * size, or ISECT_WIDE for a merged subtree. */
#define LEAF_PRIMS_MAX 256

static uint32_t collect(collapse *c, uint32_t node, isect_leaf_id out[LEAF_PRIMS_MAX])
{
    if (c->plan[node].count > LEAF_PRIMS_MAX) {
        c->too_big_leaf = true;
        return 0;
    }
    uint32_t n = 0;
    gather(c, node, out, &n);
    return n;
}

/* Count the wide nodes of the plan and an upper bound of its blocks (no
 * sharing). */
static void plan(collapse *c, uint32_t node, size_t *nodes, size_t *blocks)
{
    if (becomes_leaf(c, node)) {
        uint32_t t = tris_of(c, node);
        *blocks += blocks_for(t, c->plan[node].count - t);
        return;
    }
    uint32_t kids[ISECT_WIDE];
    int n = open_children(c, node, kids);
    ++*nodes;
    for (int i = 0; i < n; i++)
        plan(c, kids[i], nodes, blocks);
}

/* Where a leaf's blocks go: packed triangle lanes, or fresh blocks for a
 * leaf with generic primitives.  Returns the first block. */
static uint32_t leaf_place(collapse *c, uint32_t nt, uint32_t ng, uint32_t *lane, uint32_t *fresh)
{
    if (ng == 0 && nt > 0)
        return pack_place(&c->pk, nt, lane, fresh);
    uint32_t b = (uint32_t)c->pk.count;
    *fresh = blocks_for(nt, ng);
    c->pk.count += *fresh;
    *lane = 0;
    return b;
}

/* The exact block count of the plan: its leaves placed in emission order. */
static void plan_blocks(collapse *c, uint32_t node)
{
    if (becomes_leaf(c, node)) {
        uint32_t t = tris_of(c, node), lane, fresh;
        leaf_place(c, t, c->plan[node].count - t, &lane, &fresh);
        return;
    }
    uint32_t kids[ISECT_WIDE];
    int n = open_children(c, node, kids);
    for (int i = 0; i < n; i++)
        plan_blocks(c, kids[i]);
}

static void clear_block(isect_block8 *b)
{
    for (int l = 0; l < ISECT_WIDE; l++) {
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++)
                b->v[k][a][l] = NAN;
        b->geom_id[l] = ISECT_INVALID_ID;
        b->prim_id[l] = ISECT_INVALID_ID;
    }
}

/* Write primitive p into lane l of block b. */
static void fill_lane(collapse *c, isect_block8 *b, int l, const isect_leaf_id *p)
{
    const isect_geometry *g = &c->s->geoms[p->geom_id];
    b->geom_id[l] = p->geom_id;
    b->prim_id[l] = p->prim_id;
    if (g->kind != ISECT_GEOM_TRIANGLES)
        return;
    const uint32_t *ix = isect__triangle(g, p->prim_id);
    float m = c->tri_max_abs;
    for (int k = 0; k < 3; k++) {
        const float *v = isect__vertex(g, ix[k]);
        for (int a = 0; a < 3; a++) {
            b->v[k][a][l] = v[a];
            m = fabsf(v[a]) > m ? fabsf(v[a]) : m;
        }
    }
    c->tri_max_abs = m;
}

/* Emit the leaf for a subtree: its triangle blocks, then its generic
 * blocks.  Returns the child reference; *aux receives the block counts and
 * where the leaf's triangles start in its first block (ISECT_AUX_*). */
static uint32_t emit_leaf(collapse *c, uint32_t node, uint32_t *aux)
{
    isect_leaf_id p[LEAF_PRIMS_MAX], tri[LEAF_PRIMS_MAX], gen[LEAF_PRIMS_MAX];
    uint32_t n = collect(c, node, p), nt = 0, ng = 0;
    for (uint32_t i = 0; i < n; i++) {
        if (is_triangle_geom(c, p[i].geom_id))
            tri[nt++] = p[i];
        else
            gen[ng++] = p[i];
    }
    uint32_t lane, fresh;
    const uint32_t first = leaf_place(c, nt, ng, &lane, &fresh);
    const uint32_t tb = (lane + nt + ISECT_WIDE - 1) / ISECT_WIDE, gb = (ng + ISECT_WIDE - 1) / ISECT_WIDE;
    isect_block8 *bl = &c->w->blocks[c->block_base + first];
    for (uint32_t i = tb + gb - fresh; i < tb + gb; i++)
        clear_block(&bl[i]);
    for (uint32_t i = 0; i < nt; i++)
        fill_lane(c, &bl[(lane + i) / ISECT_WIDE], (int)((lane + i) % ISECT_WIDE), &tri[i]);
    for (uint32_t i = 0; i < ng; i++)
        fill_lane(c, &bl[tb + i / ISECT_WIDE], (int)(i % ISECT_WIDE), &gen[i]);
    *aux = tb | (gb << 8) | (lane << ISECT_AUX_LANE_SHIFT) | (nt << ISECT_AUX_NTRI_SHIFT);
    return ISECT_CHILD_LEAF | (uint32_t)(c->block_base + first);
}

static uint32_t emit(collapse *c, uint32_t node, int depth, uint32_t *aux)
{
    if (depth > c->max_depth)
        c->max_depth = depth;
    if (depth >= ISECT_WIDE_MAX_DEPTH)
        c->too_deep = true;
    if (becomes_leaf(c, node))
        return emit_leaf(c, node, aux);
    uint32_t kids[ISECT_WIDE];
    int n = open_children(c, node, kids);
    uint32_t index = (uint32_t)c->node_next++;
    isect_node8 *out = &c->w->nodes[index];
    for (int i = 0; i < ISECT_WIDE; i++) {
        out->lo_x[i] = out->lo_y[i] = out->lo_z[i] = INFINITY;
        out->hi_x[i] = out->hi_y[i] = out->hi_z[i] = -INFINITY;
        out->child[i] = ISECT_CHILD_EMPTY;
        out->aux[i] = 0;
    }
    for (int i = 0; i < n; i++) {
        float lo[3], hi[3];
        bin_bounds(c, kids[i], lo, hi);
        uint32_t a = 0, ref = ISECT_CHILD_EMPTY;
        if (c->tasks && c->plan[kids[i]].count <= c->task_max) {
            /* a task's subtree: its reference is filled in later */
            wtask *t = &c->tasks[c->task_next++];
            t->parent = index;
            t->slot = (uint32_t)i;
        } else {
            ref = emit(c, kids[i], depth + 1, &a);
        }
        out = &c->w->nodes[index];
        out->lo_x[i] = lo[0], out->lo_y[i] = lo[1], out->lo_z[i] = lo[2];
        out->hi_x[i] = hi[0], out->hi_y[i] = hi[1], out->hi_z[i] = hi[2];
        out->child[i] = ref;
        out->aux[i] = a;
    }
    *aux = 0;
    return index;
}

/* Primitives below each binary node (and, for task discovery, nothing
 * else: the plan fills the triangle counts). */
static uint32_t count_subtree(collapse *c, uint32_t node)
{
    uint32_t n;
    if (bin_is_leaf(c, node)) {
        uint32_t first;
        bin_leaf_prims(c, node, &first, &n);
    } else {
        uint32_t l, r;
        bin_children(c, node, &l, &r);
        n = count_subtree(c, l) + count_subtree(c, r);
    }
    c->plan[node].count = n;
    return n;
}

/* The tree statistics of bvh_build.c's compute_stats (the same terms),
 * gathered by count_stats. */
typedef struct tree_stats {
    isect_scene_stats *st;
    double root_area;
} tree_stats;

static double bvh_node_area(const isect_bvh_node *n)
{
    bbox b;
    memcpy(b.lo, n->lo, sizeof b.lo);
    memcpy(b.hi, n->hi, sizeof b.hi);
    return box_area(&b);
}

/*
 * count_subtree for bvh_build.c's tree (c->bn), with the statistics, on the
 * threads: the subtrees below depth STATS_SPLIT_DEPTH (at most 64) each
 * with its own sums, then the nodes above them and the subtrees' sums in
 * preorder.  The split depends on the tree only, so the sums (and the SAH
 * cost's last bits) are the same for every thread count.  It was the
 * collapse's longest serial step (7.5 ms of a dragon's 2-thread commit).
 */
#define STATS_SPLIT_DEPTH 7u
#define STATS_SUBTREES_MAX (1u << (STATS_SPLIT_DEPTH - 1))

typedef struct stats_job {
    collapse *c;
    double root_area;
    uint32_t root[STATS_SUBTREES_MAX];
    isect_scene_stats part[STATS_SUBTREES_MAX];
    uint32_t count[STATS_SUBTREES_MAX];
    size_t n;
} stats_job;

/* Counts and statistics of node's subtree (node at `depth`).  With a job
 * (the top pass), a node at the split depth is not walked: its subtree's
 * sums, job->part[*next], are merged in. */
static uint32_t count_stats(collapse *c, tree_stats *ts, uint32_t node, unsigned depth, stats_job *job,
                            size_t *next)
{
    isect_scene_stats *st = ts->st;
    if (job && depth == STATS_SPLIT_DEPTH) {
        const isect_scene_stats *q = &job->part[*next];
        st->sah_cost += q->sah_cost;
        st->leaf_count += q->leaf_count;
        st->max_depth = q->max_depth > st->max_depth ? q->max_depth : st->max_depth;
        st->max_leaf_primitives =
            q->max_leaf_primitives > st->max_leaf_primitives ? q->max_leaf_primitives : st->max_leaf_primitives;
        return job->count[(*next)++];
    }
    const isect_bvh_node *nd = &c->bn[node];
    const double ratio = ts->root_area > 0.0 ? bvh_node_area(nd) / ts->root_area : 1.0;
    if (depth > st->max_depth)
        st->max_depth = depth;
    uint32_t n;
    if (nd->count) {
        n = nd->count;
        st->leaf_count++;
        st->sah_cost += ratio * SAH_ISECT * n;
        if (n > st->max_leaf_primitives)
            st->max_leaf_primitives = n;
    } else {
        st->sah_cost += ratio * SAH_TRAV;
        const uint32_t l = nd->index;
        n = count_stats(c, ts, l, depth + 1, job, next);
        n += count_stats(c, ts, l + 1, depth + 1, job, next);
    }
    c->plan[node].count = n;
    return n;
}

/* the roots of the subtrees at depth STATS_SPLIT_DEPTH, in preorder */
static void stats_roots(stats_job *j, uint32_t node, unsigned depth)
{
    const isect_bvh_node *nd = &j->c->bn[node];
    if (depth == STATS_SPLIT_DEPTH) {
        j->root[j->n++] = node;
        return;
    }
    if (!nd->count) {
        stats_roots(j, nd->index, depth + 1);
        stats_roots(j, nd->index + 1, depth + 1);
    }
}

static void stats_range(void *p, size_t begin, size_t end)
{
    stats_job *j = p;
    for (size_t i = begin; i < end; i++) {
        memset(&j->part[i], 0, sizeof j->part[i]);
        tree_stats ts = {&j->part[i], j->root_area};
        j->count[i] = count_stats(j->c, &ts, j->root[i], STATS_SPLIT_DEPTH, NULL, NULL);
    }
}

/* count_stats of the whole tree (root at depth 1) on the threads */
static uint32_t count_stats_parallel(collapse *c, tree_stats *ts, uint32_t root, unsigned threads)
{
    stats_job j;
    j.c = c;
    j.root_area = ts->root_area;
    j.n = 0;
    stats_roots(&j, root, 1);
    isect__parallel_for(j.n, 1, threads, stats_range, &j);
    size_t next = 0;
    return count_stats(c, ts, root, 1, &j, &next);
}

/* The plan's tasks: maximal binary subtrees of at most task_max
 * primitives, in DFS order (out may be NULL: count only). */
static void find_plan_tasks(collapse *c, uint32_t node, uint32_t *out, size_t *n)
{
    if (c->plan[node].count <= c->task_max) {
        if (out)
            out[*n] = node;
        ++*n;
        return;
    }
    uint32_t l, r;
    bin_children(c, node, &l, &r);
    find_plan_tasks(c, l, out, n);
    find_plan_tasks(c, r, out, n);
}

/* The emission tasks: the wide children (or the root) of at most task_max
 * primitives, in the order emit() meets them; *top counts the wide nodes
 * above them.  out may be NULL: count only. */
static void find_emit_tasks(collapse *c, uint32_t node, int depth, wtask *out, size_t *n, size_t *top)
{
    if (c->plan[node].count <= c->task_max) {
        if (out) {
            memset(&out[*n], 0, sizeof out[*n]);
            out[*n].node = node;
            out[*n].depth = depth;
            out[*n].parent = PACK_NONE;
        }
        ++*n;
        return;
    }
    uint32_t kids[ISECT_WIDE];
    int k = open_children(c, node, kids); /* above task_max: never a leaf (those hold <= 16) */
    ++*top;
    for (int i = 0; i < k; i++)
        find_emit_tasks(c, kids[i], depth + 1, out, n, top);
}

/* A task's own context: everything shared but its packer and its ranges. */
static collapse task_context(const collapse *c, const wtask *t)
{
    collapse x = *c;
    x.task_cost = NULL;
    x.tasks = NULL;
    x.pk.next = c->pk.next + t->next_base;
    pack_reset(&x.pk);
    x.node_next = t->node_base;
    x.block_base = t->block_base;
    x.max_depth = 0;
    x.too_deep = x.too_big_leaf = false;
    x.tri_max_abs = 0.0f;
    return x;
}

typedef struct collapse_job {
    collapse *c;
    const uint32_t *plan_roots;
    dp_cost *plan_costs;
    int phase; /* 0: plan, 1: count nodes and block bounds, 2: count blocks, 3: emit */
} collapse_job;

static void collapse_range(void *p, size_t begin, size_t end)
{
    collapse_job *job = p;
    for (size_t i = begin; i < end; i++) {
        if (job->phase == 0) {
            collapse x = *job->c;
            x.task_cost = NULL;
            job->plan_costs[i] = plan_subtree(&x, job->plan_roots[i]);
            continue;
        }
        wtask *t = &job->c->tasks[i];
        if (job->phase == 1) {
            plan(job->c, t->node, &t->nodes, &t->bound);
        } else if (job->phase == 2) {
            collapse x = task_context(job->c, t);
            plan_blocks(&x, t->node);
            t->blocks = x.pk.count;
        } else {
            collapse x = task_context(job->c, t);
            t->ref = emit(&x, t->node, t->depth, &t->aux);
            t->max_depth = x.max_depth;
            t->too_deep = x.too_deep;
            t->too_big_leaf = x.too_big_leaf;
            t->tri_max_abs = x.tri_max_abs;
        }
    }
}

static void free_plan(collapse *c)
{
    isect__free(&c->s->alloc, c->plan);
    isect__free(&c->s->alloc, c->subtree_tris);
    isect__free(&c->s->alloc, c->pk.next);
    isect__free(&c->s->alloc, (void *)c->task_cost);
    isect__free(&c->s->alloc, c->tasks);
}

/* The collapse of the binary tree seen through v, or of bvh_build.c's tree
 * b (read directly; v then describes the same tree). */
static isect_status wide_build(const isect_scene *s, const isect_bvh2_view *v, const struct isect_bvh *b,
                               isect_wide_bvh *w, isect_scene_stats *stats)
{
    memset(w, 0, sizeof *w);
    w->root = ISECT_CHILD_EMPTY;
    if (v->node_count == 0)
        return ISECT_OK;
    collapse c;
    memset(&c, 0, sizeof c);
    c.s = s, c.v = v, c.w = w;
    if (b) {
        c.bn = b->nodes;
        c.bids = b->ids;
        c.bprims = b->prims;
    }
    {
        float lo[3], hi[3];
        bin_bounds(&c, v->root, lo, hi);
        c.root_area = half_area(lo, hi);
    }
    const isect_allocator *al = &s->alloc;
    const char *oom = "isect_scene_commit: out of memory (wide BVH)";
    bool all_tris = true;
    for (uint32_t g = 0; g < s->geom_count; g++)
        all_tris &= s->geoms[g].kind == ISECT_GEOM_TRIANGLES;
    c.plan = isect__alloc_array(al, v->node_count, sizeof(node_plan));
    if (!all_tris)
        c.subtree_tris = isect__alloc_array(al, v->node_count, sizeof(uint32_t));
    if (!c.plan || (!all_tris && !c.subtree_tris)) {
        free_plan(&c);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s", oom);
    }
    const unsigned threads = isect__resolve_threads(s->options.threads);
    isect__prefault(c.plan, v->node_count * sizeof(node_plan), threads);
    /*
     * Parallel collapse: subtrees of at most task_max primitives are
     * planned, counted and emitted as independent tasks (each into its own
     * ranges of the arrays, with its own packer); the calling thread does
     * the top above them and links the tasks' roots in.  The tasks depend on
     * the tree only, never on the thread count, so the wide tree is the
     * same for any number of threads.
     */
    size_t total;
    if (stats && c.bn) {
        tree_stats ts = {stats, bvh_node_area(&c.bn[v->root])};
        total = count_stats_parallel(&c, &ts, v->root, threads);
    } else {
        total = count_subtree(&c, v->root);
    }
    c.task_max = (uint32_t)(total / 32 > COLLAPSE_TASK_MIN ? total / 32 : COLLAPSE_TASK_MIN);
    size_t np = 0;
    find_plan_tasks(&c, v->root, NULL, &np);
    uint32_t *plan_roots = isect__alloc_array(al, np, sizeof(uint32_t));
    dp_cost *plan_costs = isect__alloc_array(al, np, sizeof(dp_cost));
    if (!plan_roots || !plan_costs) {
        isect__free(al, plan_roots);
        isect__free(al, plan_costs);
        free_plan(&c);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s", oom);
    }
    np = 0;
    find_plan_tasks(&c, v->root, plan_roots, &np);
    collapse_job job = {&c, plan_roots, plan_costs, 0};
    isect__parallel_for(np, 1, threads, collapse_range, &job);
    c.task_cost = plan_costs;
    c.plan_next = 0;
    (void)plan_subtree(&c, v->root); /* the top, above the tasks (met in find_plan_tasks' order) */
    isect__free(al, plan_roots);

    size_t top = 0, nt = 0;
    find_emit_tasks(&c, v->root, 0, NULL, &nt, &top);
    c.tasks = isect__alloc_array(al, nt, sizeof(wtask));
    if (!c.tasks) {
        free_plan(&c);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s", oom);
    }
    c.task_count = nt;
    nt = top = 0;
    find_emit_tasks(&c, v->root, 0, c.tasks, &nt, &top);
    job.phase = 1;
    isect__parallel_for(c.task_count, 1, threads, collapse_range, &job);
    size_t bound = 0;
    for (size_t i = 0; i < c.task_count; i++) {
        c.tasks[i].next_base = bound;
        bound += c.tasks[i].bound;
    }
    c.pk.next = isect__alloc_array(al, bound ? bound : 1, sizeof(uint32_t));
    if (!c.pk.next) {
        free_plan(&c);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s", oom);
    }
    job.phase = 2;
    isect__parallel_for(c.task_count, 1, threads, collapse_range, &job);
    size_t nodes = top, blocks = 0;
    for (size_t i = 0; i < c.task_count; i++) {
        c.tasks[i].node_base = nodes;
        c.tasks[i].block_base = blocks;
        nodes += c.tasks[i].nodes;
        blocks += c.tasks[i].blocks;
    }
    w->nodes = isect__alloc_array(al, nodes ? nodes : 1, sizeof(isect_node8));
    /* (in a commit, the blocks take the freed reference array when it
     * fits, reuse.c: its pages are already faulted in, and every block is
     * written whole by its leaf, clear_block) */
    w->blocks = isect__alloc_array(al, blocks ? blocks : 1, sizeof(isect_block8));
    if (!w->nodes || !w->blocks) {
        free_plan(&c);
        isect__wide_release(s, w);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s", oom);
    }
    isect__prefault(w->nodes, nodes * sizeof(isect_node8), threads);
    isect__prefault(w->blocks, blocks * sizeof(isect_block8), threads);
    w->node_count = nodes;
    w->block_count = blocks;
    /* the top (task roots left empty), then the tasks, then the links */
    if (c.plan[v->root].count > c.task_max) {
        c.node_next = 0;
        c.task_next = 0;
        w->root = emit(&c, v->root, 0, &w->root_aux);
    }
    job.phase = 3;
    isect__parallel_for(c.task_count, 1, threads, collapse_range, &job);
    for (size_t i = 0; i < c.task_count; i++) {
        const wtask *t = &c.tasks[i];
        if (t->parent == PACK_NONE) {
            w->root = t->ref;
            w->root_aux = t->aux;
        } else {
            w->nodes[t->parent].child[t->slot] = t->ref;
            w->nodes[t->parent].aux[t->slot] = t->aux;
        }
        c.max_depth = t->max_depth > c.max_depth ? t->max_depth : c.max_depth;
        c.too_deep |= t->too_deep;
        c.too_big_leaf |= t->too_big_leaf;
        c.tri_max_abs = t->tri_max_abs > c.tri_max_abs ? t->tri_max_abs : c.tri_max_abs;
    }
    w->tri_max_abs = c.tri_max_abs;
    bin_bounds(&c, v->root, w->root_lo, w->root_hi);
    isect__wide_set_limits(w);
    w->sah_built = -1.0; /* measured by the first refit, off the build's path */
    free_plan(&c);
    if (c.too_deep || c.too_big_leaf) {
        isect__wide_release(s, w);
        return isect__fail(ISECT_ERROR_UNSUPPORTED,
                           c.too_deep ? "isect_scene_commit: the BVH is deeper than %d levels"
                                      : "isect_scene_commit: a BVH leaf holds more than %d primitives",
                           c.too_deep ? ISECT_WIDE_MAX_DEPTH : LEAF_PRIMS_MAX);
    }
    w->max_depth = (size_t)c.max_depth;
    return ISECT_OK;
}

void isect__wide_set_limits(isect_wide_bvh *w)
{
    {
        /* the bound of wide_simd.inc's leaf_test_may_overflow for every ray
         * whose origin is within ISECT_LEAF_SAFE_ORIGIN: 48 |Sz| M^3 <=
         * FLT_MAX / 2 with M <= 1.5e12 */
        const double m = (double)w->tri_max_abs + (double)ISECT_LEAF_SAFE_ORIGIN;
        w->leaf_sz_limit = m <= 1.5e12 ? (float)fmin(0.5 * FLT_MAX / (48.0 * m * m * m), FLT_MAX) : 0.0f;
    }
    w->max_abs = 0.0f;
    for (int i = 0; i < 3; i++)
        w->max_abs = isect__maxf(w->max_abs, isect__maxf(fabsf(w->root_lo[i]), fabsf(w->root_hi[i])));
}

/* A leaf child's weight: its blocks; an inner child's 1; an empty one's 0. */
static double slot_weight(uint32_t ref, uint32_t aux)
{
    if (ref == ISECT_CHILD_EMPTY)
        return 0.0;
    return (ref & ISECT_CHILD_LEAF) ? (double)((aux & 0xFFu) + ((aux >> 8) & 0xFFu)) : 1.0;
}

double isect__wide_sah(const isect_wide_bvh *w)
{
    const double root = half_area(w->root_lo, w->root_hi);
    if (w->root == ISECT_CHILD_EMPTY || !(root > 0.0))
        return 0.0;
    double cost = 0.0;
    for (size_t n = 0; n < w->node_count; n++) {
        const isect_node8 *node = &w->nodes[n];
#if defined(__SSE2__)
        /* half_area two slots at a time (a refit's statistic: the nodes'
         * areas were a twentieth of its time one slot at a time) */
        const __m128d big = _mm_set1_pd(FLT_MAX), nbig = _mm_set1_pd(-FLT_MAX), zero = _mm_setzero_pd();
        __m128d sum = zero;
        for (int i = 0; i < ISECT_WIDE; i += 2) {
            __m128d d[3];
            const float *lo[3] = {node->lo_x, node->lo_y, node->lo_z}, *hi[3] = {node->hi_x, node->hi_y, node->hi_z};
            for (int k = 0; k < 3; k++) {
                const __m128 l2 = _mm_loadl_pi(_mm_setzero_ps(), (const __m64 *)&lo[k][i]);
                const __m128 h2 = _mm_loadl_pi(_mm_setzero_ps(), (const __m64 *)&hi[k][i]);
                const __m128d l = _mm_max_pd(_mm_cvtps_pd(l2), nbig), h = _mm_min_pd(_mm_cvtps_pd(h2), big);
                d[k] = _mm_max_pd(_mm_sub_pd(h, l), zero);
            }
            const __m128d a = _mm_add_pd(_mm_add_pd(_mm_mul_pd(d[0], d[1]), _mm_mul_pd(d[1], d[2])), _mm_mul_pd(d[2], d[0]));
            const __m128d wt = _mm_set_pd(slot_weight(node->child[i + 1], node->aux[i + 1]),
                                          slot_weight(node->child[i], node->aux[i]));
            sum = _mm_add_pd(sum, _mm_mul_pd(a, wt));
        }
        cost += _mm_cvtsd_f64(_mm_add_sd(sum, _mm_unpackhi_pd(sum, sum)));
#else
        for (int i = 0; i < ISECT_WIDE; i++) {
            const float lo[3] = {node->lo_x[i], node->lo_y[i], node->lo_z[i]};
            const float hi[3] = {node->hi_x[i], node->hi_y[i], node->hi_z[i]};
            cost += half_area(lo, hi) * slot_weight(node->child[i], node->aux[i]);
        }
#endif
    }
    return (w->root & ISECT_CHILD_LEAF) ? slot_weight(w->root, w->root_aux) : 1.0 + cost / root;
}

isect_status isect__wide_build(const isect_scene *s, const isect_bvh2_view *v, isect_wide_bvh *w)
{
    return wide_build(s, v, NULL, w, NULL);
}

void isect__wide_release(const isect_scene *s, isect_wide_bvh *w)
{
    isect__free(&s->alloc, w->nodes);
    isect__free(&s->alloc, w->blocks);
    isect__free(&s->alloc, w->block_moves);
    w->nodes = NULL;
    w->blocks = NULL;
    w->block_moves = NULL;
    w->node_count = w->block_count = 0;
    w->root = ISECT_CHILD_EMPTY;
}

/* ------------------------------------------- the view of bvh_build.c's tree */

/* (the collapse reads such a tree directly, c->bn and c->bids or
 * c->bprims; the view is its common interface) */
typedef struct bvh2_ctx {
    const struct isect_bvh *b;
    const isect_scene *s; /* for the ids' geometries */
} bvh2_ctx;

static bool bvh2_is_leaf(const void *ctx, uint32_t node)
{
    return ((const bvh2_ctx *)ctx)->b->nodes[node].count != 0;
}

static void bvh2_children(const void *ctx, uint32_t node, uint32_t *l, uint32_t *r)
{
    const isect_bvh_node *n = &((const bvh2_ctx *)ctx)->b->nodes[node];
    *l = n->index;
    *r = n->index + 1;
}

static void bvh2_bounds(const void *ctx, uint32_t node, float lo[3], float hi[3])
{
    const isect_bvh_node *n = &((const bvh2_ctx *)ctx)->b->nodes[node];
    memcpy(lo, n->lo, sizeof n->lo);
    memcpy(hi, n->hi, sizeof n->hi);
}

static void bvh2_leaf_prims(const void *ctx, uint32_t node, uint32_t *first, uint32_t *count)
{
    const isect_bvh_node *n = &((const bvh2_ctx *)ctx)->b->nodes[node];
    *first = n->index;
    *count = n->count;
}

static void bvh2_prim(const void *ctx, uint32_t index, uint32_t *geom_id, uint32_t *prim_id)
{
    const bvh2_ctx *x = ctx;
    if (x->b->prims) {
        *geom_id = x->b->prims[index].geom_id;
        *prim_id = x->b->prims[index].prim_id;
    } else {
        uint32_t hint = 0;
        isect__prim_of_index(x->s, x->b->ids[index], &hint, geom_id, prim_id);
    }
}

isect_status isect__wide_from_bvh(const isect_scene *s, const struct isect_bvh *b, isect_wide_bvh *w)
{
    const bvh2_ctx x = {b, s};
    isect_bvh2_view v = {&x, b->node_count, 0, bvh2_is_leaf, bvh2_children, bvh2_bounds,
                         bvh2_leaf_prims, bvh2_prim};
    return wide_build(s, &v, b, w, NULL);
}

isect_status isect__wide_from_bvh_stats(const isect_scene *s, struct isect_bvh *b, isect_wide_bvh *w,
                                        isect_scene_stats *st)
{
    const bvh2_ctx x = {b, s};
    isect_bvh2_view v = {&x, b->node_count, 0, bvh2_is_leaf, bvh2_children, bvh2_bounds,
                         bvh2_leaf_prims, bvh2_prim};
    isect_status r = wide_build(s, &v, b, w, st);
    b->depth = (unsigned)st->max_depth;
    return r;
}
