/*
 * bvh_spatial_apply.c — the spatial splits a top round of the binned
 * builder (bvh_sah.c) chose, made in place: each split node's references
 * reordered around the plane in fixed blocks on the threads, the crossing
 * ones cut (isect__spatial_cut, bvh_spatial.c), and the reference array
 * opened up from the back for the pieces, every later position moved by
 * the growth before it.
 */
#include "bvh_sah.h"

#include <string.h>

/* where position q (not inside a split node) moves: by the growth of the
 * split nodes that end at or before it */
static size_t moved(const grown *g, size_t m, size_t q)
{
    size_t lo = 0, hi = m; /* the first node ending after q */
    while (lo < hi) {
        const size_t mid = lo + (hi - lo) / 2;
        if (g[mid].end <= q)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo ? q + g[lo - 1].growth : q;
}


/*
 * The reorder of the round's spatially split nodes (isect__spatial_split_block
 * in bvh_spatial.h), on the threads even for one node: each of its two
 * passes partitions the nodes in blocks of REORDER_BLOCK references, each
 * block on its own, and then merges each node's blocks, the i-th reference
 * of the first side found after the node's boundary exchanged with the
 * i-th of the second side before it.  The order the passes leave depends
 * on REORDER_BLOCK, never on the thread count.  The blocks fold the
 * references that will not move again (pass one: those above the plane,
 * pass two: those below it) while they are in the cache, for the
 * children's boxes.  ISECT_REORDER_BLOCK and ISECT_MERGE_CHUNK in the
 * environment (decimal counts) replace the two sizes, for tests that take
 * every path on small scenes.
 */
#define REORDER_BLOCK ((size_t)4096)
/* the exchanges a merge item makes at most; with fewer in all, one thread */
#define MERGE_CHUNK ((size_t)16384)

typedef struct reorder_block {
    job *node;
    size_t begin, n; /* its references, ctx->refs[begin, begin + n) */
    size_t first;    /* after its pass: its references taken first */
    fold f;          /* the boxes of those the pass folds */
} reorder_block;

typedef struct reorder_node {
    job *j;
    size_t kb, ke;        /* its blocks */
    size_t first, swaps;  /* the pass's first side, and the exchanges the merge makes */
} reorder_node;

typedef struct merge_item {
    const reorder_node *node;
    size_t i0, i1; /* the exchanges it makes */
} merge_item;

typedef struct reorder_job {
    const build_ctx *ctx;
    bool enters; /* the first pass */
    reorder_block *blocks;
    const merge_item *items;
} reorder_job;

static void reorder_blocks_range(void *p, size_t begin, size_t end)
{
    const reorder_job *rj = p;
    for (size_t i = begin; i < end; i++) {
        reorder_block *b = &rj->blocks[i];
        const split *sp = &b->node->sp;
        isect_prim_ref *refs = rj->ctx->refs + b->begin;
        b->first = isect__spatial_split_block(&sp->ss, &sp->ssp, rj->enters, refs, b->n);
        fold_init(&b->f);
        if (rj->enters)
            fold_refs(&b->f, refs + b->first, b->n - b->first);
        else
            fold_refs(&b->f, refs, b->first);
    }
}

/* Block b's references on the wrong side of its node's boundary m (all
 * relative to the node's start): [*s0, *s1) of the second side, before m,
 * and [*f0, *f1) of the first side, at or after it. */
static inline void out_of_place(const reorder_block *b, size_t base, size_t m, size_t *s0, size_t *s1, size_t *f0,
                                size_t *f1)
{
    const size_t start = b->begin - base, cut = start + b->first, end = start + b->n;
    *s0 = cut;
    *s1 = cut < m ? (end < m ? end : m) : cut;
    *f0 = start > m ? start : m;
    *f1 = cut > *f0 ? cut : *f0;
}

/* a position in one side's out-of-place runs: in block k, at..end */
typedef struct run_cursor {
    size_t k, at, end;
} run_cursor;

/* the cursor on the i-th out-of-place reference of the second side
 * (second) or of the first, from block k on */
static void run_seek(const reorder_job *rj, const reorder_node *nd, bool second, size_t k, size_t i, run_cursor *c)
{
    const size_t base = nd->j->begin;
    for (; k < nd->ke; k++) {
        size_t s0, s1, f0, f1;
        out_of_place(&rj->blocks[k], base, nd->first, &s0, &s1, &f0, &f1);
        const size_t a = second ? s0 : f0, e = second ? s1 : f1;
        if (i < e - a) {
            c->k = k;
            c->at = base + a + i;
            c->end = base + e;
            return;
        }
        i -= e - a;
    }
    c->k = nd->ke; /* (not reached: i is below the node's exchanges) */
    c->at = c->end = 0;
}

static void merge_range(void *p, size_t begin, size_t end)
{
    const reorder_job *rj = p;
    isect_prim_ref *refs = rj->ctx->refs;
    for (size_t it = begin; it < end; it++) {
        const merge_item *mi = &rj->items[it];
        run_cursor s, f;
        run_seek(rj, mi->node, true, mi->node->kb, mi->i0, &s);
        run_seek(rj, mi->node, false, mi->node->kb, mi->i0, &f);
        for (size_t i = mi->i0; i < mi->i1; i++) {
            swap_refs(&refs[s.at], &refs[f.at]);
            if (++s.at == s.end && i + 1 < mi->i1)
                run_seek(rj, mi->node, true, s.k + 1, 0, &s);
            if (++f.at == f.end && i + 1 < mi->i1)
                run_seek(rj, mi->node, false, f.k + 1, 0, &f);
        }
    }
}

/* make *a (*cap elements of size; its contents are not kept) hold at least
 * n; false when out of memory (then *a is NULL and *cap 0) */
static bool reserve(const isect_allocator *alloc, void **a, size_t *cap, size_t n, size_t size)
{
    if (n <= *cap)
        return true;
    isect__free(alloc, *a);
    *a = isect__alloc_array(alloc, n, size);
    *cap = *a ? n : 0;
    return *a != NULL;
}

/* One pass of the reorder of the round's spatial nodes v[0, m): the first
 * (enters) over each node's references, sp.cross_end becoming the count of
 * those entering below the plane and sp.above their boxes; the second
 * over those, sp.mid becoming the count of those also leaving below it
 * and sp.below their boxes. */
static bool reorder_pass(const build_ctx *ctx, job *v, size_t m, bool enters, spatial_mem *mem)
{
    const isect_allocator *alloc = ctx->alloc;
    size_t nn = 0, nb = 0;
    for (size_t i = 0; i < m; i++)
        if (v[i].sp.spatial) {
            const size_t len = enters ? v[i].end - v[i].begin : v[i].sp.cross_end;
            nn++;
            nb += (len + mem->block - 1) / mem->block;
        }
    if (!reserve(alloc, (void **)&mem->nodes, &mem->nodes_cap, nn, sizeof *mem->nodes) ||
        !reserve(alloc, (void **)&mem->blocks, &mem->blocks_cap, nb ? nb : 1, sizeof *mem->blocks))
        return false;
    nn = nb = 0;
    for (size_t i = 0; i < m; i++) {
        job *j = &v[i];
        if (!j->sp.spatial)
            continue;
        const size_t len = enters ? j->end - j->begin : j->sp.cross_end;
        reorder_node *nd = &mem->nodes[nn++];
        nd->j = j;
        nd->kb = nb;
        for (size_t at = 0; at < len; at += mem->block) {
            reorder_block *b = &mem->blocks[nb++];
            b->node = j;
            b->begin = j->begin + at;
            b->n = len - at < mem->block ? len - at : mem->block;
        }
        nd->ke = nb;
    }
    reorder_job rj = {ctx, enters, mem->blocks, NULL};
    isect__parallel_for(nb, 1, ctx->threads, reorder_blocks_range, &rj);
    /* each node's side, boxes and exchanges */
    size_t swaps = 0, items = 0;
    for (size_t q = 0; q < nn; q++) {
        reorder_node *nd = &mem->nodes[q];
        fold f;
        fold_init(&f);
        nd->first = 0;
        for (size_t k = nd->kb; k < nd->ke; k++) {
            nd->first += mem->blocks[k].first;
            fold_merge(&f, &mem->blocks[k].f);
        }
        nd->swaps = 0;
        for (size_t k = nd->kb; k < nd->ke; k++) {
            size_t s0, s1, f0, f1;
            out_of_place(&mem->blocks[k], nd->j->begin, nd->first, &s0, &s1, &f0, &f1);
            nd->swaps += s1 - s0;
        }
        swaps += nd->swaps;
        items += (nd->swaps + mem->merge - 1) / mem->merge;
        if (enters) {
            nd->j->sp.cross_end = nd->first;
            nd->j->sp.above = f;
        } else {
            nd->j->sp.mid = nd->first;
            nd->j->sp.below = f;
        }
    }
    if (!items)
        return true;
    if (!reserve(alloc, (void **)&mem->items, &mem->items_cap, items, sizeof *mem->items))
        return false;
    items = 0;
    for (size_t q = 0; q < nn; q++)
        for (size_t i0 = 0; i0 < mem->nodes[q].swaps; i0 += mem->merge) {
            const size_t left = mem->nodes[q].swaps - i0;
            mem->items[items++] = (merge_item){&mem->nodes[q], i0, i0 + (left < mem->merge ? left : mem->merge)};
        }
    rj.items = mem->items;
    isect__parallel_for(items, 1, swaps < mem->merge ? 1 : ctx->threads, merge_range, &rj);
    return true;
}

typedef struct apply_job {
    const build_ctx *ctx;
    job *v;
    isect_prim_ref *work;
} apply_job;

/* a node's cut: sp.mid becomes its left count, sp.extra and sp.tail its
 * pieces waiting in the work array; or, with a side empty, its object
 * split (no longer spatial) */
static void cut_range(void *p, size_t begin, size_t end)
{
    const apply_job *aj = p;
    const build_ctx *ctx = aj->ctx;
    for (size_t i = begin; i < end; i++) {
        job *j = &aj->v[i];
        split *sp = &j->sp;
        if (!sp->spatial)
            continue;
        size_t nl, extra;
        const isect_prim_ref *tail;
        isect_prim_ref *refs = ctx->refs + j->begin;
        const size_t n = j->end - j->begin, mb = sp->mid, me = sp->cross_end;
        if (isect__spatial_cut(&sp->ss, &sp->ssp, refs, n, mb, me, aj->work + sp->work, &nl, &extra, &tail)) {
            sp->mid = nl;
            sp->extra = extra;
            sp->tail = (size_t)(tail - aj->work);
            /* the children's boxes: the left the references below the
             * plane and the left pieces, refs[mb, nl); the right the first
             * right pieces, refs[nl, me), those above the plane and the
             * pieces waiting at tail */
            fold f = sp->below;
            fold_refs(&f, refs + mb, nl - mb);
            fold_out(&f, &sp->lb, &sp->lc);
            f = sp->above;
            fold_refs(&f, refs + nl, me - nl);
            fold_refs(&f, tail, extra);
            fold_out(&f, &sp->rb, &sp->rc);
        } else {
            sp->spatial = false;
            sp->mid = isect__sah_partition(ctx->refs, j->begin, j->end, &sp->obs, sp->oaxis, sp->oplane, sp, false);
            if (sp->mid == j->begin || sp->mid == j->end)
                isect__sah_median_split(ctx, j->begin, j->end, &j->cb, sp);
        }
    }
}

/* Make the spatial splits the round v[0, m) chose, in place (in array
 * order: the round's nodes are, and so are the tasks and leaves around
 * them).  Each node is reordered and its crossing references cut
 * (bvh_spatial.h); the pieces that do not fit in the node's range wait in
 * mem->work while the reference array is opened up from the back, so that
 * each reference after the first split node moves once, and every
 * position after a split node (tasks, leaves, the round's other nodes)
 * shifts by the growth before it.  A spatial split with an empty side
 * becomes its object split.  *used: the references in the array. */
bool isect__apply_spatial(build_ctx *ctx, job *v, size_t m, job_list *tasks, isect_bvh_node *top,
                          size_t top_used, size_t *used, spatial_mem *mem)
{
    const isect_allocator *alloc = ctx->alloc;
    size_t count = 0;
    for (size_t i = 0; i < m; i++)
        count += v[i].sp.spatial;
    if (!count)
        return true;
    if (!reserve(alloc, (void **)&mem->g, &mem->g_cap, count, sizeof *mem->g))
        return false;
    /* reorder each node (sp.mid and sp.cross_end: its crossing range,
     * relative to begin), on the threads */
    if (!reorder_pass(ctx, v, m, true, mem) || !reorder_pass(ctx, v, m, false, mem))
        return false;
    apply_job aj = {ctx, v, NULL};
    /* each node's crossing references get 3 work slots each */
    size_t need = 0;
    for (size_t i = 0; i < m; i++)
        if (v[i].sp.spatial) {
            v[i].sp.work = need;
            need += 3 * (v[i].sp.cross_end - v[i].sp.mid);
        }
    if (!reserve(alloc, (void **)&mem->work, &mem->work_cap, need ? need : 1, sizeof *mem->work))
        return false;
    /* cut the crossing references, on the threads (each node in its own
     * work slots) */
    aj.work = mem->work;
    isect__parallel_for(m, 1, ctx->threads, cut_range, &aj);
    size_t growth = 0, k = 0;
    for (size_t i = 0; i < m; i++) {
        const job *j = &v[i];
        if (!j->sp.spatial)
            continue;
        growth += j->sp.extra;
        mem->g[k].end = j->end;
        mem->g[k++].growth = growth;
    }
    count = k;
    if (*used + growth > mem->refs_cap) {
        /* (the scene allocates room for the budget: not reached from a
         * commit) every subtree stays within its cap, so max_refs do */
        isect_prim_ref *r = isect__alloc_array(alloc, mem->max_refs, sizeof *r);
        if (!r)
            return false;
        memcpy(r, ctx->refs, *used * sizeof *r);
        isect__free(alloc, ctx->refs);
        ctx->refs = r;
        mem->refs_cap = mem->max_refs;
    }
    /* open the array up from the back */
    size_t seg_end = *used;
    k = count;
    for (size_t i = m; i-- > 0;) {
        job *j = &v[i];
        if (!j->sp.spatial)
            continue;
        k--;
        const size_t g_after = mem->g[k].growth, g_before = k ? mem->g[k - 1].growth : 0;
        const size_t n = j->end - j->begin, begin = j->begin + g_before;
        memmove(ctx->refs + j->end + g_after, ctx->refs + j->end, (seg_end - j->end) * sizeof *ctx->refs);
        if (g_before)
            memmove(ctx->refs + begin, ctx->refs + j->begin, n * sizeof *ctx->refs);
        memcpy(ctx->refs + begin + n, mem->work + j->sp.tail, j->sp.extra * sizeof *ctx->refs);
        seg_end = j->begin;
        j->begin = begin;
        j->end = begin + n + j->sp.extra;
        j->sp.mid = begin + j->sp.mid; /* (the children's boxes are cut_range's) */
    }
    *used += growth;
    /* everything else after a split node moves with it */
    for (size_t i = 0; i < m; i++) {
        job *j = &v[i];
        if (j->sp.spatial)
            continue;
        const size_t d = moved(mem->g, count, j->begin) - j->begin;
        j->begin += d;
        j->end += d;
        j->sp.mid += d;
    }
    for (size_t i = 0; i < tasks->n; i++) {
        job *t = &tasks->v[i];
        const size_t d = moved(mem->g, count, t->begin) - t->begin;
        t->begin += d;
        t->end += d;
    }
    for (size_t i = 0; i < top_used; i++)
        if (top[i].count)
            top[i].index = (uint32_t)moved(mem->g, count, top[i].index);
    return true;
}


void isect__spatial_mem_init(spatial_mem *mem, size_t refs_cap, size_t max_refs)
{
    memset(mem, 0, sizeof *mem);
    mem->refs_cap = refs_cap;
    mem->max_refs = max_refs;
    if (!isect__env_size("ISECT_REORDER_BLOCK", &mem->block) || !mem->block)
        mem->block = REORDER_BLOCK;
    if (!isect__env_size("ISECT_MERGE_CHUNK", &mem->merge) || !mem->merge)
        mem->merge = MERGE_CHUNK;
}

void isect__spatial_mem_free(const isect_allocator *alloc, spatial_mem *mem)
{
    isect__free(alloc, mem->work);
    isect__free(alloc, mem->g);
    isect__free(alloc, mem->blocks);
    isect__free(alloc, mem->nodes);
    isect__free(alloc, mem->items);
}
