/*
 * bvh_sah.c — the binary BVH builder for the DEFAULT and HIGH qualities:
 * top-down binned SAH after Wald, "On fast construction of SAH-based
 * bounding volume hierarchies" (IEEE Symposium on Interactive Ray Tracing
 * 2007): at each node the primitive centroids are binned along each axis,
 * the SAH cost of every bin boundary is evaluated from prefix/suffix sweeps
 * over the bins, and the references are partitioned in place so that every
 * leaf is a contiguous run.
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
 * Quality: DEFAULT bins with 32 bins per axis, HIGH with 128.
 */
#include "bvh_build.h"

#include <stdlib.h>

#define MAX_BINS 128
/* nodes at least this big bin on several threads */
#define PAR_BIN_MIN ((size_t)1 << 15)
/* at most this many chunks of parallel binning */
#define PAR_BIN_CHUNKS 64
/* subtrees at most this big (and every subtree when single-threaded) are
 * built as one task */
#define TASK_MIN ((size_t)4096)

typedef struct bin {
    bbox b; /* primitive bounds */
    bbox c; /* centroid bounds */
    uint32_t n;
} bin;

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

static void free_ctx(build_ctx *ctx)
{
    for (size_t i = 0; i < ctx->task_count; i++)
        isect__free(ctx->alloc, ctx->tasks[i].ar.nodes);
    isect__free(ctx->alloc, ctx->tasks);
    isect__free(ctx->alloc, ctx->par_bins);
}

isect_status isect__bvh_build_sah(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                  size_t count, const isect_build_options *options, bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    const unsigned max_leaf = bvh->max_leaf;
    build_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.alloc = alloc;
    ctx.refs = refs;
    ctx.max_leaf = max_leaf;
    ctx.threads = isect__resolve_threads(options->threads);
    ctx.bins = options->quality == ISECT_BUILD_HIGH ? 128 : 32;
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
    isect__bvh_finish(s, bvh, refs, count, nodes, total, prims, isect__resolve_threads(options->threads));
    return ISECT_OK;
}
