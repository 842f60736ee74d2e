/*
 * wide_build.c — collapse a binary BVH into the 8-wide layout of wide.h.
 *
 * Top-down, as in Wald, Benthin, Boulos 2008 ("Getting Rid of Packets") and
 * Dammertz et al. 2008: a wide node starts with the two children of a binary
 * node; while it has fewer than eight, the inner child with the largest
 * surface area is replaced by its two children.  Any binary subtree with at
 * most ISECT_WIDE primitives becomes one leaf: one block of eight for its
 * triangles (tested in one SIMD step), which costs about one node test.
 * Triangle corners are copied into the blocks in structure-of-arrays form,
 * bit for bit, so the SIMD leaf test sees exactly the scan's vertex values.
 */
#include "wide.h"
#include "bvh.h"

#include <stdio.h>
#include <stdlib.h>

typedef struct collapse {
    const isect_scene *s;
    const isect_bvh2_view *v;
    isect_wide_bvh *w;
    uint32_t *subtree_count; /* primitives below each binary node */
    int max_depth;
    bool too_deep;
    bool too_big_leaf; /* a leaf of more than LEAF_PRIMS_MAX primitives */
} collapse;

static float half_area(const float lo[3], const float hi[3])
{
    float d[3];
    for (int i = 0; i < 3; i++)
        d[i] = hi[i] > lo[i] ? hi[i] - lo[i] : 0.0f;
    return d[0] * d[1] + d[1] * d[2] + d[2] * d[0];
}

static uint32_t count_subtree(collapse *c, uint32_t node)
{
    uint32_t n;
    if (c->v->is_leaf(c->v->ctx, node)) {
        uint32_t first;
        c->v->leaf_prims(c->v->ctx, node, &first, &n);
    } else {
        uint32_t l, r;
        c->v->children(c->v->ctx, node, &l, &r);
        n = count_subtree(c, l) + count_subtree(c, r);
    }
    c->subtree_count[node] = n;
    return n;
}

typedef struct prim_id_pair {
    uint32_t geom, prim;
} prim_id_pair;

/* Append the primitives of a subtree to out[*n]. */
static void gather(collapse *c, uint32_t node, prim_id_pair *out, uint32_t *n)
{
    if (c->v->is_leaf(c->v->ctx, node)) {
        uint32_t first, count;
        c->v->leaf_prims(c->v->ctx, node, &first, &count);
        for (uint32_t i = 0; i < count; i++, (*n)++)
            c->v->prim(c->v->ctx, first + i, &out[*n].geom, &out[*n].prim);
        return;
    }
    uint32_t l, r;
    c->v->children(c->v->ctx, node, &l, &r);
    gather(c, l, out, n);
    gather(c, r, out, n);
}

static uint32_t blocks_for(uint32_t tris, uint32_t gens)
{
    return (tris + ISECT_WIDE - 1) / ISECT_WIDE + (gens + ISECT_WIDE - 1) / ISECT_WIDE;
}

static int open_children(collapse *c, uint32_t node, uint32_t kids[ISECT_WIDE])
{
    const isect_bvh2_view *v = c->v;
    int n = 2;
    v->children(v->ctx, node, &kids[0], &kids[1]);
    while (n < ISECT_WIDE) {
        int best = -1;
        float best_area = -1.0f;
        for (int i = 0; i < n; i++) {
            if (v->is_leaf(v->ctx, kids[i]) || c->subtree_count[kids[i]] <= ISECT_WIDE)
                continue; /* stays a leaf */
            float lo[3], hi[3];
            v->bounds(v->ctx, kids[i], lo, hi);
            float a = half_area(lo, hi);
            if (a > best_area) {
                best_area = a;
                best = i;
            }
        }
        if (best < 0)
            break;
        uint32_t l, r;
        v->children(v->ctx, kids[best], &l, &r);
        kids[best] = l;
        kids[n++] = r;
    }
    return n;
}

static bool becomes_leaf(collapse *c, uint32_t node)
{
    return c->v->is_leaf(c->v->ctx, node) || c->subtree_count[node] <= ISECT_WIDE;
}

/* Primitives of a subtree that becomes one leaf: at most a binary leaf's
 * size, or ISECT_WIDE for a merged subtree. */
#define LEAF_PRIMS_MAX 256

static uint32_t collect(collapse *c, uint32_t node, prim_id_pair out[LEAF_PRIMS_MAX])
{
    if (c->subtree_count[node] > LEAF_PRIMS_MAX) {
        c->too_big_leaf = true;
        return 0;
    }
    uint32_t n = 0;
    gather(c, node, out, &n);
    return n;
}

static bool is_triangle(const collapse *c, const prim_id_pair *p)
{
    return c->s->geoms[p->geom].kind == ISECT_GEOM_TRIANGLES;
}

static void plan(collapse *c, uint32_t node, size_t *nodes, size_t *blocks)
{
    if (becomes_leaf(c, node)) {
        prim_id_pair p[LEAF_PRIMS_MAX];
        uint32_t n = collect(c, node, p), t = 0;
        for (uint32_t i = 0; i < n; i++)
            t += is_triangle(c, &p[i]);
        *blocks += blocks_for(t, n - t);
        return;
    }
    uint32_t kids[ISECT_WIDE];
    int n = open_children(c, node, kids);
    ++*nodes;
    for (int i = 0; i < n; i++)
        plan(c, kids[i], nodes, blocks);
}

/* One block from up to ISECT_WIDE primitives of one kind class. */
static void fill_block(collapse *c, isect_block8 *b, const prim_id_pair *p, uint32_t n)
{
    for (int l = 0; l < ISECT_WIDE; l++) {
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++)
                b->v[k][a][l] = NAN;
        b->geom_id[l] = ISECT_INVALID_ID;
        b->prim_id[l] = ISECT_INVALID_ID;
    }
    for (uint32_t l = 0; l < n; l++) {
        const isect_geometry *g = &c->s->geoms[p[l].geom];
        b->geom_id[l] = p[l].geom;
        b->prim_id[l] = p[l].prim;
        if (g->kind != ISECT_GEOM_TRIANGLES)
            continue;
        const uint32_t *ix = isect__triangle(g, p[l].prim);
        for (int k = 0; k < 3; k++) {
            const float *v = isect__vertex(g, ix[k]);
            for (int a = 0; a < 3; a++)
                b->v[k][a][l] = v[a];
        }
    }
}

/* Emit the leaf for a subtree: its triangle blocks, then its generic
 * blocks.  Returns the child reference; *aux receives the block counts. */
static uint32_t emit_leaf(collapse *c, uint32_t node, uint32_t *aux)
{
    prim_id_pair p[LEAF_PRIMS_MAX], tri[LEAF_PRIMS_MAX], gen[LEAF_PRIMS_MAX];
    uint32_t n = collect(c, node, p), nt = 0, ng = 0;
    for (uint32_t i = 0; i < n; i++) {
        if (is_triangle(c, &p[i]))
            tri[nt++] = p[i];
        else
            gen[ng++] = p[i];
    }
    uint32_t first = (uint32_t)c->w->block_count, tb = 0, gb = 0;
    for (uint32_t i = 0; i < nt; i += ISECT_WIDE, tb++)
        fill_block(c, &c->w->blocks[first + tb], tri + i, nt - i < ISECT_WIDE ? nt - i : ISECT_WIDE);
    for (uint32_t i = 0; i < ng; i += ISECT_WIDE, gb++)
        fill_block(c, &c->w->blocks[first + tb + gb], gen + i, ng - i < ISECT_WIDE ? ng - i : ISECT_WIDE);
    c->w->block_count += tb + gb;
    *aux = tb | (gb << 8);
    return ISECT_CHILD_LEAF | first;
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
    uint32_t index = (uint32_t)c->w->node_count++;
    isect_node8 *out = &c->w->nodes[index];
    for (int i = 0; i < ISECT_WIDE; i++) {
        out->lo_x[i] = out->lo_y[i] = out->lo_z[i] = INFINITY;
        out->hi_x[i] = out->hi_y[i] = out->hi_z[i] = -INFINITY;
        out->child[i] = ISECT_CHILD_EMPTY;
        out->aux[i] = 0;
    }
    for (int i = 0; i < n; i++) {
        float lo[3], hi[3];
        c->v->bounds(c->v->ctx, kids[i], lo, hi);
        uint32_t a = 0;
        uint32_t ref = emit(c, kids[i], depth + 1, &a);
        out = &c->w->nodes[index];
        out->lo_x[i] = lo[0], out->lo_y[i] = lo[1], out->lo_z[i] = lo[2];
        out->hi_x[i] = hi[0], out->hi_y[i] = hi[1], out->hi_z[i] = hi[2];
        out->child[i] = ref;
        out->aux[i] = a;
    }
    *aux = 0;
    return index;
}

isect_status isect__wide_build(const isect_scene *s, const isect_bvh2_view *v, isect_wide_bvh *w)
{
    memset(w, 0, sizeof *w);
    w->root = ISECT_CHILD_EMPTY;
    if (v->node_count == 0)
        return ISECT_OK;
    collapse c = {s, v, w, NULL, 0, false, false};
    c.subtree_count = isect__alloc_array(&s->alloc, v->node_count, sizeof(uint32_t));
    if (!c.subtree_count)
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "isect_scene_commit: out of memory (wide BVH)");
    count_subtree(&c, v->root);
    size_t nodes = 0, blocks = 0;
    plan(&c, v->root, &nodes, &blocks);
    w->nodes = isect__alloc_array(&s->alloc, nodes ? nodes : 1, sizeof(isect_node8));
    w->blocks = isect__alloc_array(&s->alloc, blocks ? blocks : 1, sizeof(isect_block8));
    if (!w->nodes || !w->blocks) {
        isect__free(&s->alloc, c.subtree_count);
        isect__wide_release(s, w);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "isect_scene_commit: out of memory (wide BVH)");
    }
    w->root = emit(&c, v->root, 0, &w->root_aux);
    v->bounds(v->ctx, v->root, w->root_lo, w->root_hi);
    w->max_abs = 0.0f;
    for (int i = 0; i < 3; i++)
        w->max_abs = isect__maxf(w->max_abs, isect__maxf(fabsf(w->root_lo[i]), fabsf(w->root_hi[i])));
    isect__free(&s->alloc, c.subtree_count);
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

void isect__wide_release(const isect_scene *s, isect_wide_bvh *w)
{
    isect__free(&s->alloc, w->nodes);
    isect__free(&s->alloc, w->blocks);
    w->nodes = NULL;
    w->blocks = NULL;
    w->node_count = w->block_count = 0;
    w->root = ISECT_CHILD_EMPTY;
}

/* ------------------------------------------- the view of bvh_build.c's tree */

static bool bvh2_is_leaf(const void *ctx, uint32_t node)
{
    return ((const struct isect_bvh *)ctx)->nodes[node].count != 0;
}

static void bvh2_children(const void *ctx, uint32_t node, uint32_t *l, uint32_t *r)
{
    const isect_bvh_node *n = &((const struct isect_bvh *)ctx)->nodes[node];
    *l = n->index;
    *r = n->index + 1;
}

static void bvh2_bounds(const void *ctx, uint32_t node, float lo[3], float hi[3])
{
    const isect_bvh_node *n = &((const struct isect_bvh *)ctx)->nodes[node];
    memcpy(lo, n->lo, sizeof n->lo);
    memcpy(hi, n->hi, sizeof n->hi);
}

static void bvh2_leaf_prims(const void *ctx, uint32_t node, uint32_t *first, uint32_t *count)
{
    const isect_bvh_node *n = &((const struct isect_bvh *)ctx)->nodes[node];
    *first = n->index;
    *count = n->count;
}

static void bvh2_prim(const void *ctx, uint32_t index, uint32_t *geom_id, uint32_t *prim_id)
{
    const struct isect_bvh *b = ctx;
    if (b->prims) {
        *geom_id = b->prims[index].geom_id;
        *prim_id = b->prims[index].prim_id;
    } else {
        *geom_id = b->refs[index].geom_id;
        *prim_id = b->refs[index].prim_id;
    }
}

isect_status isect__wide_from_bvh(const isect_scene *s, const struct isect_bvh *b, isect_wide_bvh *w)
{
    isect_bvh2_view v = {b, b->node_count, 0, bvh2_is_leaf, bvh2_children, bvh2_bounds,
                         bvh2_leaf_prims, bvh2_prim};
    return isect__wide_build(s, &v, w);
}
