/*
 * bvh_build.c — the binary BVH builder: top-down binned SAH after Wald,
 * "On fast construction of SAH-based bounding volume hierarchies" (IEEE
 * Symposium on Interactive Ray Tracing 2007): at each node the primitive
 * centroids are binned along each axis, the SAH cost of every bin boundary
 * is evaluated from prefix/suffix sweeps over the bins, and the references
 * are partitioned in place so that every leaf is a contiguous run.
 *
 * Parallelism: nodes above a size threshold are built by the calling thread
 * with their binning spread over the threads; below it, subtrees become
 * independent tasks, each built by one thread into its own node arena; the
 * arenas are then concatenated behind the top nodes.
 *
 * Degenerate input: when the centroids of a node coincide (zero extent on
 * every axis) the node is split in the middle of its list; below level
 * ISECT_BVH_SAH_LEVELS every split is an object median.  Both halve the
 * primitive count, which bounds the depth (see bvh.h) and the build time.
 *
 * Quality: FAST bins with 8 bins per axis, DEFAULT with 32, HIGH with 128.
 * Spatial splits (Stich et al. 2009) are a later issue; HIGH does not do
 * them yet.
 *
 * SAH constants (termination and the reported cost): C_trav = 1 per
 * interior node, C_isect = 1 per primitive.  The reported cost is
 *   sum_interior A(n)/A(root) * C_trav + sum_leaves A(l)/A(root) * |l| * C_isect
 * with surface areas computed in double on boxes clamped to +-FLT_MAX (so
 * infinite user boxes give large finite areas); when the root has zero area
 * every ratio is taken as 1.
 */
#include "bvh.h"
#include "wide.h"

#include <float.h>
#include <stdio.h>
#include <stdlib.h>

#define SAH_TRAV 1.0
#define SAH_ISECT 1.0

#define MAX_BINS 128
/* nodes at least this big bin on several threads */
#define PAR_BIN_MIN ((size_t)1 << 15)
/* at most this many chunks of parallel binning */
#define PAR_BIN_CHUNKS 64
/* subtrees at most this big (and every subtree when single-threaded) are
 * built as one task */
#define TASK_MIN ((size_t)4096)

typedef struct bbox {
    float lo[3], hi[3];
} bbox;

typedef struct bin {
    bbox b; /* primitive bounds */
    bbox c; /* centroid bounds */
    uint32_t n;
} bin;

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

static double box_area(const bbox *b)
{
    double d[3];
    for (int k = 0; k < 3; k++) {
        d[k] = clamp_max(b->hi[k]) - clamp_max(b->lo[k]);
        if (!(d[k] >= 0.0))
            return 0.0; /* empty */
    }
    return 2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0]);
}

/* ------------------------------------------------------------- arenas */

typedef struct arena {
    const isect_allocator *alloc;
    isect_bvh_node *nodes;
    size_t used, cap;
    bool oom;
} arena;

static bool arena_init(arena *a, const isect_allocator *alloc, size_t cap)
{
    a->alloc = alloc;
    a->used = 2; /* slot 0: the (sub)tree root, slot 1: padding */
    a->cap = cap < 2 ? 2 : cap;
    a->oom = false;
    a->nodes = isect__alloc_array(alloc, a->cap, sizeof *a->nodes);
    if (!a->nodes)
        return false;
    memset(&a->nodes[1], 0, sizeof a->nodes[1]);
    return true;
}

/* index of a new child pair (even), or 0 when out of memory */
static uint32_t arena_pair(arena *a)
{
    if (a->oom)
        return 0;
    if (a->used + 2 > a->cap) {
        size_t cap = a->cap + a->cap / 2 + 64;
        isect_bvh_node *n = isect__alloc_array(a->alloc, cap, sizeof *n);
        if (!n) {
            a->oom = true;
            return 0;
        }
        memcpy(n, a->nodes, a->used * sizeof *n);
        isect__free(a->alloc, a->nodes);
        a->nodes = n;
        a->cap = cap;
    }
    uint32_t i = (uint32_t)a->used;
    a->used += 2;
    return i;
}

/* ------------------------------------------------------------ context */

typedef struct task {
    uint32_t slot; /* the subtree root's slot in the top arena */
    size_t begin, end;
    bbox nb, cb;
    unsigned level;
    arena ar; /* the subtree, root in ar.nodes[0] */
} task;

typedef struct build_ctx {
    const isect_allocator *alloc;
    isect_prim_ref *refs;
    unsigned bins;
    unsigned max_leaf;
    unsigned threads;
    size_t task_max; /* subtrees of at most this many prims become tasks */
    bin *par_bins;   /* PAR_BIN_CHUNKS * 3 * MAX_BINS scratch, or NULL */
    task *tasks;
    size_t task_count, task_cap;
    bool oom;
} build_ctx;

typedef struct split {
    bool leaf;
    size_t mid;
    bbox lb, lc, rb, rc;
} split;

/* bin of centroid coordinate c on an axis with origin lo and scale; NaN- and
 * overflow-safe (no float-to-int conversion of an out-of-range value) */
static inline unsigned bin_of(float c, float lo, float scale, unsigned nb)
{
    float f = (c - lo) * scale;
    if (!(f > 0.0f))
        return 0;
    if (!(f < (float)(nb - 1)))
        return nb - 1;
    return (unsigned)f;
}

typedef struct bin_setup {
    unsigned nb;
    float lo[3], scale[3];
    bool active[3];
} bin_setup;

static void bin_clear(bin *bins, unsigned nb)
{
    for (unsigned i = 0; i < 3 * nb; i++) {
        box_empty(&bins[i].b);
        box_empty(&bins[i].c);
        bins[i].n = 0;
    }
}

#if defined(__SSE2__)
/*
 * Binning with SSE: one reference's box and centroid as 4-lane vectors, its
 * bin on all three axes at once, and the bins' boxes grown with min/max
 * (lane 3 is padding).  The centroid and bin arithmetic are the float
 * operations of ref_centroid and bin_of, so every reference lands in the
 * bin the partition step will compute for it.
 */
#include <emmintrin.h>

static void bin_refs(const isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs, bin *bins)
{
    const unsigned nb = bs->nb;
    __m128 blo[3][MAX_BINS], bhi[3][MAX_BINS], clo[3][MAX_BINS], chi[3][MAX_BINS];
    uint32_t cnt[3][MAX_BINS];
    const __m128 pinf = _mm_set1_ps(INFINITY), ninf = _mm_set1_ps(-INFINITY);
    for (int a = 0; a < 3; a++)
        for (unsigned i = 0; i < nb; i++) {
            blo[a][i] = clo[a][i] = pinf;
            bhi[a][i] = chi[a][i] = ninf;
            cnt[a][i] = 0;
        }
    const __m128 half = _mm_set1_ps(0.5f), lim = _mm_set1_ps(FLT_MAX / 2);
    const __m128 nlim = _mm_set1_ps(-FLT_MAX / 2), zero = _mm_setzero_ps();
    const __m128 top = _mm_set1_ps((float)(nb - 1));
    const __m128 lo0 = _mm_setr_ps(bs->lo[0], bs->lo[1], bs->lo[2], 0.0f);
    const __m128 sc = _mm_setr_ps(bs->scale[0], bs->scale[1], bs->scale[2], 0.0f);
    for (size_t i = begin; i < end; i++) {
        const isect_prim_ref *r = &refs[i];
        __m128 lo = _mm_loadu_ps(r->lo), hi = _mm_loadu_ps(r->hi); /* lane 3: an id, unused */
        __m128 cl = _mm_min_ps(_mm_max_ps(lo, nlim), lim), ch = _mm_min_ps(_mm_max_ps(hi, nlim), lim);
        __m128 c = _mm_add_ps(_mm_mul_ps(half, cl), _mm_mul_ps(half, ch));
        __m128 f = _mm_mul_ps(_mm_sub_ps(c, lo0), sc);
        f = _mm_min_ps(_mm_max_ps(f, zero), top); /* NaN -> 0, as in bin_of */
        int idx[4];
        _mm_storeu_si128((__m128i *)idx, _mm_cvttps_epi32(f));
        for (int a = 0; a < 3; a++) {
            unsigned k = (unsigned)idx[a];
            blo[a][k] = _mm_min_ps(blo[a][k], lo);
            bhi[a][k] = _mm_max_ps(bhi[a][k], hi);
            clo[a][k] = _mm_min_ps(clo[a][k], c);
            chi[a][k] = _mm_max_ps(chi[a][k], c);
            cnt[a][k]++;
        }
    }
    for (int a = 0; a < 3; a++) {
        if (!bs->active[a])
            continue;
        for (unsigned k = 0; k < nb; k++) {
            bin *b = &bins[a * nb + k];
            float t[4];
            b->n += cnt[a][k];
            _mm_storeu_ps(t, blo[a][k]);
            for (int j = 0; j < 3; j++)
                b->b.lo[j] = t[j] < b->b.lo[j] ? t[j] : b->b.lo[j];
            _mm_storeu_ps(t, bhi[a][k]);
            for (int j = 0; j < 3; j++)
                b->b.hi[j] = t[j] > b->b.hi[j] ? t[j] : b->b.hi[j];
            _mm_storeu_ps(t, clo[a][k]);
            for (int j = 0; j < 3; j++)
                b->c.lo[j] = t[j] < b->c.lo[j] ? t[j] : b->c.lo[j];
            _mm_storeu_ps(t, chi[a][k]);
            for (int j = 0; j < 3; j++)
                b->c.hi[j] = t[j] > b->c.hi[j] ? t[j] : b->c.hi[j];
        }
    }
}
#else
static void bin_refs(const isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs, bin *bins)
{
    const unsigned nb = bs->nb;
    for (size_t i = begin; i < end; i++) {
        const isect_prim_ref *r = &refs[i];
        float c[3];
        ref_centroid(r, c);
        for (int a = 0; a < 3; a++) {
            if (!bs->active[a])
                continue;
            bin *b = &bins[a * nb + bin_of(c[a], bs->lo[a], bs->scale[a], nb)];
            b->n++;
            box_grow(&b->b, r->lo, r->hi);
            box_grow(&b->c, c, c);
        }
    }
}
#endif

typedef struct par_bin_job {
    const isect_prim_ref *refs;
    size_t begin, chunk;
    const bin_setup *bs;
    bin *scratch;
} par_bin_job;

static void par_bin_range(void *ctx, size_t b, size_t e)
{
    par_bin_job *job = ctx;
    bin *bins = job->scratch + (b / job->chunk) * 3 * MAX_BINS;
    bin_clear(bins, job->bs->nb);
    bin_refs(job->refs, job->begin + b, job->begin + e, job->bs, bins);
}

static void bounds_of(const isect_prim_ref *refs, size_t begin, size_t end, bbox *b, bbox *c)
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

static inline float centroid_axis(const isect_prim_ref *r, int a)
{
    return 0.5f * clamp_half(r->lo[a]) + 0.5f * clamp_half(r->hi[a]);
}

static inline void swap_ref(isect_prim_ref *a, isect_prim_ref *b)
{
    isect_prim_ref t = *a;
    *a = *b;
    *b = t;
}

/* Reorder refs[begin, end) so that refs[k] has the k-th smallest centroid on
 * `axis`, smaller ones before, larger after (Hoare's selection with a
 * three-way partition, so equal keys and every range size make progress:
 * the pivot is an element of the range, so its "equal" part is never empty). */
static void select_nth(isect_prim_ref *refs, size_t begin, size_t end, size_t k, int axis)
{
    while (end - begin > 1) {
        size_t m = begin + (end - begin) / 2;
        float a = centroid_axis(&refs[begin], axis), b = centroid_axis(&refs[m], axis),
              c = centroid_axis(&refs[end - 1], axis);
        float p = a < b ? (b < c ? b : (a < c ? c : a)) : (a < c ? a : (b < c ? c : b));
        /* [begin, lt) < p, [lt, i) == p, [gt, end) > p */
        size_t lt = begin, i = begin, gt = end;
        while (i < gt) {
            float x = centroid_axis(&refs[i], axis);
            if (x < p)
                swap_ref(&refs[lt++], &refs[i++]);
            else if (x > p)
                swap_ref(&refs[i], &refs[--gt]);
            else
                i++;
        }
        if (k < lt)
            end = lt;
        else if (k >= gt)
            begin = gt;
        else
            return;
    }
}

/* Median split (by index, after selecting on the widest centroid axis when
 * there is one). */
static void median_split(build_ctx *ctx, size_t begin, size_t end, const bbox *cb, split *sp)
{
    int axis = -1;
    double best = 0.0;
    for (int a = 0; a < 3; a++) {
        double e = (double)cb->hi[a] - (double)cb->lo[a];
        if (e > best) {
            best = e;
            axis = a;
        }
    }
    sp->leaf = false;
    sp->mid = begin + (end - begin) / 2;
    if (axis >= 0)
        select_nth(ctx->refs, begin, end, sp->mid, axis);
    bounds_of(ctx->refs, begin, sp->mid, &sp->lb, &sp->lc);
    bounds_of(ctx->refs, sp->mid, end, &sp->rb, &sp->rc);
}

/* Decide how to split node [begin, end) with bounds nb, centroid bounds cb
 * at `level` (the root is level 1), and partition the references
 * accordingly.  `parallel`: bin on several threads when the node is big. */
static split do_split(build_ctx *ctx, bin *bins, size_t begin, size_t end, const bbox *nb,
                      const bbox *cb, unsigned level, bool parallel)
{
    split sp;
    memset(&sp, 0, sizeof sp);
    const size_t n = end - begin;
    if (n <= 1) {
        sp.leaf = true;
        return sp;
    }
    bin_setup bs;
    bool any = false;
    for (int a = 0; a < 3; a++) {
        bs.active[a] = cb->hi[a] > cb->lo[a];
        any |= bs.active[a];
    }
    if (!any || level >= ISECT_BVH_SAH_LEVELS) {
        /* coincident centroids, or too deep for SAH: halve the list */
        if (n <= ctx->max_leaf) {
            sp.leaf = true;
            return sp;
        }
        median_split(ctx, begin, end, cb, &sp);
        return sp;
    }

    unsigned nbins = ctx->bins;
    if (n < nbins)
        nbins = n < 4 ? 4 : (unsigned)n;
    bs.nb = nbins;
    for (int a = 0; a < 3; a++) {
        bs.lo[a] = cb->lo[a];
        float ext = cb->hi[a] - cb->lo[a]; /* <= FLT_MAX: centroids are clamped to +-FLT_MAX/2 */
        /* slightly less than nbins/ext so the largest centroid lands in the last bin */
        bs.scale[a] = bs.active[a] ? (float)((double)nbins * (1.0 - 1e-6) / (double)ext) : 0.0f;
    }

    if (parallel && ctx->par_bins && n >= PAR_BIN_MIN && ctx->threads > 1) {
        size_t chunk = n / (4 * (size_t)ctx->threads);
        if (chunk < PAR_BIN_MIN / 4)
            chunk = PAR_BIN_MIN / 4;
        if ((n + chunk - 1) / chunk > PAR_BIN_CHUNKS)
            chunk = (n + PAR_BIN_CHUNKS - 1) / PAR_BIN_CHUNKS;
        size_t chunks = (n + chunk - 1) / chunk;
        par_bin_job job = {ctx->refs, begin, chunk, &bs, ctx->par_bins};
        isect__parallel_for(n, chunk, ctx->threads, par_bin_range, &job);
        bin_clear(bins, nbins);
        for (size_t c = 0; c < chunks; c++) {
            const bin *src = ctx->par_bins + c * 3 * MAX_BINS;
            for (unsigned i = 0; i < 3 * nbins; i++) {
                bins[i].n += src[i].n;
                box_union(&bins[i].b, &src[i].b);
                box_union(&bins[i].c, &src[i].c);
            }
        }
    } else {
        bin_clear(bins, nbins);
        bin_refs(ctx->refs, begin, end, &bs, bins);
    }

    /* SAH sweep per axis: cost of splitting before bin p, p in 1..nbins-1 */
    const double area = box_area(nb);
    double best_cost = INFINITY;
    int best_axis = -1;
    unsigned best_plane = 0;
    size_t best_imb = SIZE_MAX;
    double right_cost[MAX_BINS];
    for (int a = 0; a < 3; a++) {
        if (!bs.active[a])
            continue;
        const bin *ab = bins + a * nbins;
        bbox acc;
        box_empty(&acc);
        size_t cnt = 0;
        for (unsigned p = nbins - 1; p >= 1; p--) {
            box_union(&acc, &ab[p].b);
            cnt += ab[p].n;
            right_cost[p] = cnt ? box_area(&acc) * (double)cnt : -1.0;
        }
        box_empty(&acc);
        cnt = 0;
        for (unsigned p = 1; p < nbins; p++) {
            box_union(&acc, &ab[p - 1].b);
            cnt += ab[p - 1].n;
            if (cnt == 0 || right_cost[p] < 0.0)
                continue;
            double c = box_area(&acc) * (double)cnt + right_cost[p];
            /* equal costs (e.g. zero-area primitives): prefer the more balanced split */
            size_t imb = cnt > n - cnt ? 2 * cnt - n : n - 2 * cnt;
            if (c < best_cost || (c == best_cost && imb < best_imb)) {
                best_imb = imb;
                best_cost = c;
                best_axis = a;
                best_plane = p;
            }
        }
    }
    if (best_axis < 0) {
        /* cannot happen with a non-zero extent; split anyway */
        if (n <= ctx->max_leaf) {
            sp.leaf = true;
            return sp;
        }
        median_split(ctx, begin, end, cb, &sp);
        return sp;
    }
    if (n <= ctx->max_leaf) {
        /* leaf if it is no more expensive than the best split */
        double leaf_cost = SAH_ISECT * (double)n;
        double split_cost = area > 0.0 ? SAH_TRAV + SAH_ISECT * best_cost / area : SAH_TRAV + leaf_cost;
        if (leaf_cost <= split_cost) {
            sp.leaf = true;
            return sp;
        }
    }

    /* partition by the chosen plane */
    const int a = best_axis;
    const float blo = bs.lo[a], bsc = bs.scale[a];
    isect_prim_ref *refs = ctx->refs;
    size_t i = begin, j = end;
    while (i < j) {
        if (bin_of(centroid_axis(&refs[i], a), blo, bsc, nbins) < best_plane) {
            i++;
        } else {
            j--;
            swap_ref(&refs[i], &refs[j]);
        }
    }
    sp.leaf = false;
    sp.mid = i;
    const bin *ab = bins + a * nbins;
    box_empty(&sp.lb);
    box_empty(&sp.lc);
    box_empty(&sp.rb);
    box_empty(&sp.rc);
    for (unsigned p = 0; p < nbins; p++) {
        if (p < best_plane) {
            box_union(&sp.lb, &ab[p].b);
            box_union(&sp.lc, &ab[p].c);
        } else {
            box_union(&sp.rb, &ab[p].b);
            box_union(&sp.rc, &ab[p].c);
        }
    }
    if (sp.mid == begin || sp.mid == end) {
        /* defensive: never recurse on an unchanged range */
        median_split(ctx, begin, end, cb, &sp);
    }
    return sp;
}

static void set_box(isect_bvh_node *node, const bbox *b)
{
    memcpy(node->lo, b->lo, sizeof node->lo);
    memcpy(node->hi, b->hi, sizeof node->hi);
}

/* Serial subtree build into arena `ar`, the node at `slot` getting box nb. */
static void build_rec(build_ctx *ctx, arena *ar, bin *bins, uint32_t slot, size_t begin, size_t end,
                      const bbox *nb, const bbox *cb, unsigned level)
{
    set_box(&ar->nodes[slot], nb);
    split sp = do_split(ctx, bins, begin, end, nb, cb, level, false);
    if (sp.leaf) {
        ar->nodes[slot].index = (uint32_t)begin;
        ar->nodes[slot].count = (uint32_t)(end - begin);
        return;
    }
    uint32_t pair = arena_pair(ar);
    if (!pair) {
        ar->nodes[slot].index = 0;
        ar->nodes[slot].count = 1; /* a placeholder; the build fails */
        return;
    }
    ar->nodes[slot].index = pair;
    ar->nodes[slot].count = 0;
    build_rec(ctx, ar, bins, pair, begin, sp.mid, &sp.lb, &sp.lc, level + 1);
    build_rec(ctx, ar, bins, pair + 1, sp.mid, end, &sp.rb, &sp.rc, level + 1);
}

static bool push_task(build_ctx *ctx, uint32_t slot, size_t begin, size_t end, const bbox *nb,
                      const bbox *cb, unsigned level)
{
    if (ctx->task_count == ctx->task_cap) {
        size_t cap = ctx->task_cap ? 2 * ctx->task_cap : 64;
        task *t = isect__alloc_array(ctx->alloc, cap, sizeof *t);
        if (!t)
            return false;
        if (ctx->task_count)
            memcpy(t, ctx->tasks, ctx->task_count * sizeof *t);
        isect__free(ctx->alloc, ctx->tasks);
        ctx->tasks = t;
        ctx->task_cap = cap;
    }
    task *t = &ctx->tasks[ctx->task_count++];
    memset(t, 0, sizeof *t);
    t->slot = slot;
    t->begin = begin;
    t->end = end;
    t->nb = *nb;
    t->cb = *cb;
    t->level = level;
    return true;
}

/* The top of the tree, built by the calling thread with parallel binning;
 * subtrees of at most ctx->task_max primitives become tasks. */
static void build_top(build_ctx *ctx, arena *ar, bin *bins, uint32_t slot, size_t begin, size_t end,
                      const bbox *nb, const bbox *cb, unsigned level)
{
    set_box(&ar->nodes[slot], nb);
    if (end - begin <= ctx->task_max) {
        ar->nodes[slot].index = 0;
        ar->nodes[slot].count = 0;
        if (!push_task(ctx, slot, begin, end, nb, cb, level))
            ctx->oom = true;
        return;
    }
    split sp = do_split(ctx, bins, begin, end, nb, cb, level, true);
    if (sp.leaf) {
        ar->nodes[slot].index = (uint32_t)begin;
        ar->nodes[slot].count = (uint32_t)(end - begin);
        return;
    }
    uint32_t pair = arena_pair(ar);
    if (!pair) {
        ctx->oom = true;
        ar->nodes[slot].index = 0;
        ar->nodes[slot].count = 1;
        return;
    }
    ar->nodes[slot].index = pair;
    ar->nodes[slot].count = 0;
    build_top(ctx, ar, bins, pair, begin, sp.mid, &sp.lb, &sp.lc, level + 1);
    build_top(ctx, ar, bins, pair + 1, sp.mid, end, &sp.rb, &sp.rc, level + 1);
}

typedef struct task_job {
    build_ctx *ctx;
} task_job;

/* Tasks allocate nothing (the scene's allocator need not be thread-safe):
 * each arena was sized in the calling thread to the bound of a subtree of m
 * primitives, 2 + 2 (m - 1) slots (at most m leaves, m - 1 interior nodes),
 * and the bins live on the worker's stack (~21 KB). */
static void task_range(void *p, size_t begin, size_t end)
{
    build_ctx *ctx = ((task_job *)p)->ctx;
    bin bins[3 * MAX_BINS];
    for (size_t i = begin; i < end; i++) {
        task *t = &ctx->tasks[i];
        build_rec(ctx, &t->ar, bins, 0, t->begin, t->end, &t->nb, &t->cb, t->level);
    }
}

/* sort tasks by size, largest first, for the dynamic schedule (insertion
 * sort on a short list is fine; there are at most a few thousand) */
static void sort_tasks(task *t, size_t n)
{
    for (size_t i = 1; i < n; i++) {
        task x = t[i];
        size_t j = i;
        while (j > 0 && t[j - 1].end - t[j - 1].begin < x.end - x.begin) {
            t[j] = t[j - 1];
            j--;
        }
        t[j] = x;
    }
}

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

/* --------------------------------------------------------------- stats */

static double node_area(const isect_bvh_node *n)
{
    bbox b;
    memcpy(b.lo, n->lo, sizeof b.lo);
    memcpy(b.hi, n->hi, sizeof b.hi);
    return box_area(&b);
}

static void compute_stats(const struct isect_bvh *bvh, isect_scene_stats *st)
{
    st->sah_cost = 0.0;
    st->node_count = bvh->node_count ? bvh->node_count - 1 : 0; /* not the padding slot */
    st->leaf_count = 0;
    st->max_depth = 0;
    st->max_leaf_primitives = 0;
    st->accel_bytes = sizeof *bvh + bvh->node_count * sizeof(isect_bvh_node) +
                      bvh->prim_count * sizeof(isect_bvh_prim);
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
            stack[sp] = n->index;
            depth_of[sp++] = d + 1;
            stack[sp] = n->index + 1;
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
    isect__free(&s->alloc, bvh->refs);
    isect__free(&s->alloc, bvh);
    s->bvh = NULL;
}

static void free_ctx(build_ctx *ctx)
{
    for (size_t i = 0; i < ctx->task_count; i++)
        isect__free(ctx->alloc, ctx->tasks[i].ar.nodes);
    isect__free(ctx->alloc, ctx->tasks);
    isect__free(ctx->alloc, ctx->par_bins);
}

/* Hand the finished node array to s->bvh with its leaf primitives: the
 * 48-byte copies the binary traversal reads (leaf_copies), or else the
 * references themselves, in leaf order, for the collapse into the wide tree
 * (which copies the corners itself; this saves 48 bytes a primitive). */
static void finish_tree(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs, size_t count,
                        isect_bvh_node *nodes, size_t node_count, isect_bvh_prim *prims,
                        unsigned threads)
{
    if (prims) {
        prims_job pj = {s, refs, prims};
        isect__parallel_for(count, 16384, threads, prims_range, &pj);
        isect__free(&s->alloc, refs);
        refs = NULL;
    }
    bvh->nodes = nodes;
    bvh->node_count = node_count;
    bvh->prims = prims;
    bvh->refs = refs;
    bvh->prim_count = count;
    compute_stats(bvh, &s->stats);
    bvh->depth = (unsigned)s->stats.max_depth;
    s->bvh = bvh;
}

/* --------------------------------------------------- FAST: Morton LBVH */

/*
 * The FAST quality: a linear BVH (Lauterbach et al. 2009, "Fast BVH
 * Construction on GPUs"; Karras 2012 for the radix-tree view).  The
 * centroids are quantised to a 1024^3 grid of the centroid bounds and
 * ordered along the Morton curve (30-bit codes, LSD radix sort); a node of
 * the sorted range [begin, end) splits where the highest bit in which its
 * first and last codes differ changes (a binary search), or in the middle
 * when the codes are equal.  No SAH: the tree is a little worse to
 * traverse, and much quicker to build, for per-frame rebuilds.  Depth is
 * at most 30 bit splits plus log2(n) middle splits, within the 64 levels
 * of ISECT_BVH_MAX_DEPTH.
 */
typedef struct morton_ctx {
    const isect_prim_ref *refs; /* sorted by code */
    const uint32_t *codes;
    isect_bvh_node *nodes;
    size_t used;
    unsigned max_leaf;
} morton_ctx;

static uint32_t spread_bits10(uint32_t x)
{
    x &= 0x3FF;
    x = (x | (x << 16)) & 0x030000FF;
    x = (x | (x << 8)) & 0x0300F00F;
    x = (x | (x << 4)) & 0x030C30C3;
    x = (x | (x << 2)) & 0x09249249;
    return x;
}

/* Build the subtree of [begin, end) into node slot `slot`; returns its box. */
static bbox morton_node(morton_ctx *m, uint32_t slot, size_t begin, size_t end)
{
    isect_bvh_node *node = &m->nodes[slot];
    bbox b;
    if (end - begin <= m->max_leaf) {
        bbox c;
        bounds_of(m->refs, begin, end, &b, &c);
        node = &m->nodes[slot];
        set_box(node, &b);
        node->index = (uint32_t)begin;
        node->count = (uint32_t)(end - begin);
        return b;
    }
    uint32_t first = m->codes[begin], last = m->codes[end - 1];
    size_t mid;
    if (first == last) {
        mid = begin + (end - begin) / 2;
    } else {
        /* the first index whose code has the highest differing bit set */
        uint32_t bit = 1u << (31 - __builtin_clz(first ^ last));
        size_t lo = begin, hi = end - 1; /* codes[lo] lacks the bit, codes[hi] has it */
        while (hi - lo > 1) {
            size_t md = lo + (hi - lo) / 2;
            if (m->codes[md] & bit)
                hi = md;
            else
                lo = md;
        }
        mid = hi;
    }
    uint32_t kids = (uint32_t)m->used;
    m->used += 2;
    bbox l = morton_node(m, kids, begin, mid);
    bbox r = morton_node(m, kids + 1, mid, end);
    b = l;
    box_union(&b, &r);
    node = &m->nodes[slot];
    set_box(node, &b);
    node->index = kids;
    node->count = 0;
    return b;
}

/* Sort refs[0..n) by their Morton codes (stable LSD radix sort, 3 passes
 * of 10 bits); codes receives the sorted codes.  false on out of memory. */
static bool morton_sort(const isect_allocator *alloc, isect_prim_ref *refs, size_t n, uint32_t *codes)
{
    bbox nb, cb;
    bounds_of(refs, 0, n, &nb, &cb);
    float scale[3];
    for (int a = 0; a < 3; a++) {
        float ext = cb.hi[a] - cb.lo[a];
        scale[a] = ext > 0.0f ? (float)(1023.0 / (double)ext) : 0.0f;
    }
    uint32_t *tmp_codes = isect__alloc_array(alloc, n, sizeof *tmp_codes);
    isect_prim_ref *tmp_refs = isect__alloc_array(alloc, n, sizeof *tmp_refs);
    if (!tmp_codes || !tmp_refs) {
        isect__free(alloc, tmp_codes);
        isect__free(alloc, tmp_refs);
        return false;
    }
    for (size_t i = 0; i < n; i++) {
        float c[3];
        ref_centroid(&refs[i], c);
        uint32_t q[3];
        for (int a = 0; a < 3; a++) {
            float f = (c[a] - cb.lo[a]) * scale[a];
            q[a] = f > 0.0f ? (f < 1023.0f ? (uint32_t)f : 1023u) : 0u; /* NaN -> 0 */
        }
        codes[i] = (spread_bits10(q[0]) << 2) | (spread_bits10(q[1]) << 1) | spread_bits10(q[2]);
    }
    uint32_t *src_c = codes, *dst_c = tmp_codes;
    isect_prim_ref *src_r = refs, *dst_r = tmp_refs;
    for (int pass = 0; pass < 3; pass++) {
        const int shift = 10 * pass;
        size_t count[1025] = {0};
        for (size_t i = 0; i < n; i++)
            count[((src_c[i] >> shift) & 0x3FF) + 1]++;
        for (int k = 0; k < 1024; k++)
            count[k + 1] += count[k];
        for (size_t i = 0; i < n; i++) {
            size_t at = count[(src_c[i] >> shift) & 0x3FF]++;
            dst_c[at] = src_c[i];
            dst_r[at] = src_r[i];
        }
        uint32_t *tc = src_c;
        src_c = dst_c, dst_c = tc;
        isect_prim_ref *tr = src_r;
        src_r = dst_r, dst_r = tr;
    }
    /* three passes: the sorted data ended in the temporary arrays */
    memcpy(codes, src_c, n * sizeof *codes);
    memcpy(refs, src_r, n * sizeof *refs);
    isect__free(alloc, tmp_codes);
    isect__free(alloc, tmp_refs);
    return true;
}

static isect_status build_morton(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                 size_t count, unsigned threads, bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    uint32_t *codes = isect__alloc_array(alloc, count, sizeof *codes);
    /* a binary tree with at most one leaf per primitive: < 2 count nodes, plus root and padding */
    isect_bvh_node *nodes = isect__alloc_array(alloc, 2 * count + 2, sizeof *nodes);
    isect_bvh_prim *prims = leaf_copies ? isect__alloc_array(alloc, count, sizeof *prims) : NULL;
    if (!codes || !nodes || (leaf_copies && !prims) || !morton_sort(alloc, refs, count, codes)) {
        isect__free(alloc, codes);
        isect__free(alloc, nodes);
        isect__free(alloc, prims);
        isect__free(alloc, refs);
        isect__free(alloc, bvh);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }
    memset(&nodes[1], 0, sizeof nodes[1]);
    morton_ctx m = {refs, codes, nodes, 2, bvh->max_leaf};
    morton_node(&m, 0, 0, count);
    isect__free(alloc, codes);
    finish_tree(s, bvh, refs, count, nodes, m.used, prims, threads);
    return ISECT_OK;
}

isect_status isect__bvh_build(isect_scene *s, isect_prim_ref *refs, size_t count,
                              const isect_build_options *options, bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    isect__bvh_release(s);
    unsigned max_leaf = options->max_leaf_size ? options->max_leaf_size : ISECT_BVH_DEFAULT_LEAF;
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
        return build_morton(s, bvh, refs, count, isect__resolve_threads(options->threads), leaf_copies);

    build_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.alloc = alloc;
    ctx.refs = refs;
    ctx.max_leaf = max_leaf;
    ctx.threads = isect__resolve_threads(options->threads);
    ctx.bins = options->quality == ISECT_BUILD_FAST ? 8 : options->quality == ISECT_BUILD_HIGH ? 128 : 32;
    if (ctx.threads > 1) {
        size_t per = count / (16 * (size_t)ctx.threads);
        ctx.task_max = per > TASK_MIN ? per : TASK_MIN;
        if (count >= PAR_BIN_MIN)
            ctx.par_bins = isect__alloc_array(alloc, (size_t)PAR_BIN_CHUNKS * 3 * MAX_BINS, sizeof(bin));
    } else {
        ctx.task_max = count;
    }

    bin *bins = isect__alloc_array(alloc, 3 * MAX_BINS, sizeof *bins);
    arena top;
    bool ok = bins && arena_init(&top, alloc, count > ctx.task_max ? 4 * (count / ctx.task_max) + 8 : 2);
    if (!ok) {
        isect__free(alloc, bins);
        isect__free(alloc, refs);
        isect__free(alloc, bvh);
        free_ctx(&ctx);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }
    bbox nb, cb;
    bounds_of(refs, 0, count, &nb, &cb);
    build_top(&ctx, &top, bins, 0, 0, count, &nb, &cb, 1);
    isect__free(alloc, bins);
    ok = !ctx.oom && !top.oom;

    if (ok) {
        sort_tasks(ctx.tasks, ctx.task_count);
        task_job job = {&ctx};
        for (size_t i = 0; ok && i < ctx.task_count; i++) {
            task *t = &ctx.tasks[i];
            ok = arena_init(&t->ar, alloc, 2 * (t->end - t->begin));
        }
        if (ok)
            isect__parallel_for(ctx.task_count, 1, ctx.threads, task_range, &job);
        for (size_t i = 0; ok && i < ctx.task_count; i++)
            ok = !ctx.tasks[i].ar.oom;
    }

    /* concatenate: the top nodes, then each task's nodes from its slot 2 on */
    size_t total = top.used;
    for (size_t i = 0; ok && i < ctx.task_count; i++)
        total += ctx.tasks[i].ar.used - 2;
    isect_bvh_node *nodes = ok ? isect__alloc_array(alloc, total, sizeof *nodes) : NULL;
    isect_bvh_prim *prims = ok && leaf_copies ? isect__alloc_array(alloc, count, sizeof *prims) : NULL;
    if (!nodes || (leaf_copies && !prims)) {
        isect__free(alloc, nodes);
        isect__free(alloc, prims);
        isect__free(alloc, top.nodes);
        isect__free(alloc, refs);
        isect__free(alloc, bvh);
        free_ctx(&ctx);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }
    memcpy(nodes, top.nodes, top.used * sizeof *nodes);
    size_t pos = top.used;
    for (size_t i = 0; i < ctx.task_count; i++) {
        const task *t = &ctx.tasks[i];
        /* local index l >= 2 goes to pos + l - 2 */
        const uint32_t shift = (uint32_t)(pos - 2);
        for (size_t l = 2; l < t->ar.used; l++) {
            isect_bvh_node n = t->ar.nodes[l];
            if (!n.count)
                n.index += shift;
            nodes[pos + l - 2] = n;
        }
        isect_bvh_node root = t->ar.nodes[0];
        if (!root.count)
            root.index += shift;
        nodes[t->slot] = root;
        pos += t->ar.used - 2;
    }
    isect__free(alloc, top.nodes);
    free_ctx(&ctx);
    finish_tree(s, bvh, refs, count, nodes, total, prims, isect__resolve_threads(options->threads));
    return ISECT_OK;
}

/* ------------------------------------------------------------ validator */


isect_status isect__bvh_validate(const isect_scene *s, char *msg, size_t msg_size)
{
    if (msg && msg_size)
        msg[0] = '\0';
    if (s && s->committed && s->options.accel == ISECT_ACCEL_BVH && !s->bvh && s->wide)
        return isect__wide_validate(s, msg, msg_size); /* the binary tree was collapsed and freed */
    if (!s || !s->committed || s->options.accel != ISECT_ACCEL_BVH || !s->bvh)
        return isect__validate_fail(msg, msg_size, "not a committed BVH scene");
    const struct isect_bvh *bvh = s->bvh;
    const size_t valid_expected = s->prim_count - s->stats.invalid_primitive_count;
    if (bvh->prim_count != valid_expected)
        return isect__validate_fail(msg, msg_size, "%zu leaf primitives for %zu valid primitives", bvh->prim_count,
                     valid_expected);
    if (bvh->prim_count == 0)
        return bvh->node_count == 0 ? ISECT_OK : isect__validate_fail(msg, msg_size, "nodes in an empty tree");
    if (bvh->node_count < 2 || bvh->node_count % 2)
        return isect__validate_fail(msg, msg_size, "node count %zu (must be even, >= 2)", bvh->node_count);
    if (bvh->max_leaf < 1 || bvh->max_leaf > ISECT_BVH_MAX_LEAF)
        return isect__validate_fail(msg, msg_size, "leaf bound %u", bvh->max_leaf);

    uint8_t *seen = calloc(s->prim_count ? s->prim_count : 1, 1);
    uint8_t *covered = calloc(bvh->prim_count, 1);
    uint8_t *visited = calloc(bvh->node_count, 1);
    isect_status st = ISECT_OK;
    if (!seen || !covered || !visited) {
        st = isect__validate_fail(msg, msg_size, "out of memory");
        goto done;
    }
    /* leaf primitive records */
    for (size_t i = 0; i < bvh->prim_count; i++) {
        const isect_bvh_prim *p = &bvh->prims[i];
        if (p->geom_id >= s->geom_count) {
            st = isect__validate_fail(msg, msg_size, "prim %zu: geom_id %u out of range", i, p->geom_id);
            goto done;
        }
        const isect_geometry *g = &s->geoms[p->geom_id];
        if (p->prim_id >= g->prim_count || !g->valid[p->prim_id] || p->kind != (uint32_t)g->kind) {
            st = isect__validate_fail(msg, msg_size, "prim %zu: bad record (geom %u prim %u kind %u)", i, p->geom_id,
                       p->prim_id, p->kind);
            goto done;
        }
        size_t gi = (size_t)g->prim_offset + p->prim_id;
        if (seen[gi]++) {
            st = isect__validate_fail(msg, msg_size, "geom %u prim %u referenced twice", p->geom_id, p->prim_id);
            goto done;
        }
        if (g->kind == ISECT_GEOM_TRIANGLES) {
            const uint32_t *ix = isect__triangle(g, p->prim_id);
            for (int k = 0; k < 3; k++)
                if (memcmp(&p->v[3 * k], isect__vertex(g, ix[k]), 3 * sizeof(float)) != 0) {
                    st = isect__validate_fail(msg, msg_size, "prim %zu: vertex copy differs", i);
                    goto done;
                }
        } else if (g->kind == ISECT_GEOM_SPHERES) {
            if (memcmp(p->v, isect__sphere(g, p->prim_id), 4 * sizeof(float)) != 0) {
                st = isect__validate_fail(msg, msg_size, "prim %zu: sphere copy differs", i);
                goto done;
            }
        }
    }
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        for (uint32_t p = 0; p < g->prim_count; p++)
            if (g->valid[p] && !seen[(size_t)g->prim_offset + p]) {
                st = isect__validate_fail(msg, msg_size, "valid geom %u prim %u not in the tree", gi, p);
                goto done;
            }
    }

    /* the tree: depth-first with an explicit stack */
    struct {
        uint32_t node;
        unsigned level;
    } stack[2 * ISECT_BVH_MAX_DEPTH + 2];
    int sp = 0;
    stack[sp].node = 0;
    stack[sp++].level = 1;
    size_t leaves = 0, nodes_seen = 0;
    unsigned max_level = 0;
    while (sp > 0) {
        sp--;
        uint32_t ni = stack[sp].node;
        unsigned level = stack[sp].level;
        if (ni >= bvh->node_count || ni == 1) {
            st = isect__validate_fail(msg, msg_size, "node index %u out of range", ni);
            goto done;
        }
        if (visited[ni]++) {
            st = isect__validate_fail(msg, msg_size, "node %u reached twice", ni);
            goto done;
        }
        nodes_seen++;
        if (level > ISECT_BVH_MAX_DEPTH) {
            st = isect__validate_fail(msg, msg_size, "node %u at level %u (limit %d)", ni, level, ISECT_BVH_MAX_DEPTH);
            goto done;
        }
        if (level > max_level)
            max_level = level;
        const isect_bvh_node *n = &bvh->nodes[ni];
        for (int k = 0; k < 3; k++)
            if (!(n->lo[k] <= n->hi[k])) {
                st = isect__validate_fail(msg, msg_size, "node %u: empty or NaN box", ni);
                goto done;
            }
        if (n->count) {
            leaves++;
            if (n->count > bvh->max_leaf) {
                st = isect__validate_fail(msg, msg_size, "leaf %u holds %u primitives (bound %u)", ni, n->count,
                           bvh->max_leaf);
                goto done;
            }
            if ((size_t)n->index + n->count > bvh->prim_count) {
                st = isect__validate_fail(msg, msg_size, "leaf %u: primitives out of range", ni);
                goto done;
            }
            for (uint32_t i = n->index; i < n->index + n->count; i++) {
                if (covered[i]++) {
                    st = isect__validate_fail(msg, msg_size, "leaf primitive %u in two leaves", i);
                    goto done;
                }
                const isect_bvh_prim *p = &bvh->prims[i];
                float lo[3], hi[3];
                if (!isect__prim_bounds(&s->geoms[p->geom_id], p->prim_id, lo, hi) ||
                    !isect__box_inside(lo, hi, n->lo, n->hi)) {
                    st = isect__validate_fail(msg, msg_size, "leaf %u: geom %u prim %u outside the leaf box", ni,
                               p->geom_id, p->prim_id);
                    goto done;
                }
            }
        } else {
            if (n->index % 2 || n->index < 2 || (size_t)n->index + 1 >= bvh->node_count) {
                st = isect__validate_fail(msg, msg_size, "node %u: bad child index %u", ni, n->index);
                goto done;
            }
            for (int c = 0; c < 2; c++) {
                const isect_bvh_node *ch = &bvh->nodes[n->index + c];
                if (!isect__box_inside(ch->lo, ch->hi, n->lo, n->hi)) {
                    st = isect__validate_fail(msg, msg_size, "node %u: child %u outside its box", ni, n->index + c);
                    goto done;
                }
                stack[sp].node = n->index + (uint32_t)c;
                stack[sp++].level = level + 1;
            }
        }
    }
    if (nodes_seen != bvh->node_count - 1) {
        st = isect__validate_fail(msg, msg_size, "%zu nodes reachable of %zu", nodes_seen, bvh->node_count - 1);
        goto done;
    }
    for (size_t i = 0; i < bvh->prim_count; i++)
        if (!covered[i]) {
            st = isect__validate_fail(msg, msg_size, "leaf primitive %zu in no leaf", i);
            goto done;
        }
    if (leaves != s->stats.leaf_count || nodes_seen != s->stats.node_count ||
        max_level != s->stats.max_depth) {
        st = isect__validate_fail(msg, msg_size, "stats disagree: leaves %zu/%zu nodes %zu/%zu depth %u/%zu", leaves,
                   s->stats.leaf_count, nodes_seen, s->stats.node_count, max_level, s->stats.max_depth);
        goto done;
    }
done:
    free(seen);
    free(covered);
    free(visited);
    return st;
}
