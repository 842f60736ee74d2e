/*
 * bvh_sah.c — the binary BVH builder for the DEFAULT quality (and HIGH
 * without spatial splits): top-down binned SAH after Wald, "On fast
 * construction of SAH-based bounding volume hierarchies" (IEEE Symposium
 * on Interactive Ray Tracing 2007): at each node the primitive centroids
 * are binned along each axis, the SAH cost of every bin boundary is
 * evaluated from prefix/suffix sweeps over the bins, and the references are
 * partitioned in place so that every leaf is a contiguous run.
 *
 * Per node: one binning pass (each reference's box grows the bin of its
 * centroid on all three axes, 4-wide SIMD), a sweep over the bins (SIMD box
 * unions, surface areas in float when the node's extents are moderate, in
 * double otherwise), and one partition pass that also computes both
 * children's boxes and centroid boxes, so the children need no pass of
 * their own (as in Wald 2007 and Embree's builders).
 *
 * Parallelism: the nodes above a size threshold are split in rounds, one
 * tree level at a time: a round of fewer nodes than threads bins each of
 * them on all threads, a larger round splits its nodes in parallel (each by
 * one thread).  The subtrees below the threshold are independent tasks,
 * largest first, each writing into its own reserved range of the one node
 * array, which is then compacted (on one thread: one after another, each
 * right after the last).  Workers never allocate.  The tree is the
 * same for every thread count: a split depends only on the node's
 * references (bin merges are min/max and sums).
 *
 * Spatial splits (DEFAULT, with a split budget; Stich et al. 2009, the code
 * in bvh_spatial.c): the top rounds go on down to nodes of spatial_min
 * references (32 768, or primitives / 8 in smaller scenes), on one thread
 * too, and each of those nodes may be cut spatially when the object split's
 * children overlap by a quarter of its surface area or more.  A sample of
 * about 4096 of its references (every 8th at least) estimates the gain
 * first; only past it are all of them binned, on every axis (all counted,
 * the pieces of every fourth binned in nodes of 8192 or more); a node whose
 * spatial split gains less than 3% tries none below it.  So scenes of small, evenly sized triangles (bunny, dragon)
 * bin no spatial split at all, and Crytek Sponza, whose floors and walls
 * cross every object split, gets them in its top five levels (1.8% more
 * references).  A round's spatial splits are made after its object splits,
 * in place (bvh_spatial_apply.c), growing the reference array (which the scene allocated with
 * room for the budget); each subtree's share of the budget is fixed when
 * it is made, so the tree is the same for any thread count.
 *
 * Degenerate input: when the centroids of a node coincide (zero extent on
 * every axis) the node is split in the middle of its list; below level
 * ISECT_BVH_SAH_LEVELS every split is an object median.  Both halve the
 * primitive count, which bounds the depth (see bvh.h) and the build time.
 *
 * Quality: DEFAULT bins with 32 bins per axis, HIGH with 128.
 */
#include "bvh_sah.h"

#include <stdatomic.h>
#include <stdlib.h>

#define MAX_BINS 128
/* centroid bins per axis: DEFAULT (and any subtree built for another
 * builder), HIGH */
#define DEFAULT_BINS 32
#define HIGH_BINS MAX_BINS
/* nodes at least this big bin on several threads */
#define PAR_BIN_MIN ((size_t)1 << 15)
/* at most this many chunks of parallel binning */
#define PAR_BIN_CHUNKS 64
/* subtrees at most this big (and every subtree when single-threaded) are
 * built as one task */
#define TASK_MIN ((size_t)4096)
/* spatial splits (DEFAULT with a split budget): tried in nodes of at least
 * min(SPATIAL_TOP_MIN, primitives / 8) references, but not fewer than
 * SPATIAL_FLOOR, when the object split's children overlap by at least
 * SPATIAL_GATE of the node's surface area (see the file comment) */
#define SPATIAL_TOP_MIN ((size_t)32768)
#define SPATIAL_FLOOR ((size_t)256)
#define SPATIAL_GATE 0.25
/* a node whose spatial split gains less than this over the object split
 * tries none in its subtree */
#define SPATIAL_POOR_GAIN 1.03
/* nodes of at least SPATIAL_SAMPLE_MIN references first estimate that gain
 * from SPATIAL_SAMPLE_SIZE references, every step-th one (step at least
 * SPATIAL_SAMPLE_STEP), and bin them all only when
 * the estimate passes */
#define SPATIAL_SAMPLE_MIN ((size_t)8192)
#define SPATIAL_SAMPLE_STEP 8
#define SPATIAL_SAMPLE_SIZE ((size_t)4096)
/* past the estimate, nodes of at least SPATIAL_SAMPLE_MIN references bin
 * the pieces of every SPATIAL_BOX_STEP-th reference (and count them all) */
#define SPATIAL_BOX_STEP ((size_t)4)
/* surface areas are computed in float when every extent of the node is at
 * most this (areas * counts stay far from FLT_MAX), otherwise in double */
#define FLOAT_AREA_MAX 1e12f

/* ------------------------------------------------------------- binning */

/* the bins of a node: per axis and bin, the bounds of the boxes whose
 * centroid falls in it (lane 3 zero) and their count (n[a][k][0]; 16 bytes
 * a bin, so that one byte offset finds a bin's lo, hi and count) */
typedef struct binset {
    v4 lo[3][MAX_BINS], hi[3][MAX_BINS];
    uint32_t n[3][MAX_BINS][4];
} binset;

static void bins_clear(binset *b, unsigned nb)
{
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    for (int a = 0; a < 3; a++)
        for (unsigned i = 0; i < nb; i++) {
            b->lo[a][i] = pinf;
            b->hi[a][i] = ninf;
            b->n[a][i][0] = 0;
        }
}

static void bins_merge(binset *dst, const binset *src, unsigned nb)
{
    for (int a = 0; a < 3; a++)
        for (unsigned i = 0; i < nb; i++) {
            dst->lo[a][i] = v4_min(dst->lo[a][i], src->lo[a][i]);
            dst->hi[a][i] = v4_max(dst->hi[a][i], src->hi[a][i]);
            dst->n[a][i][0] += src->n[a][i][0];
        }
}

/* The bins of one reference's centroid on each axis, as byte offsets
 * into a binset's lo array (and, at the same offsets, into hi and n):
 * 16 k[a] + 16 MAX_BINS a.  Addressing a bin then takes no index
 * arithmetic (callgrind, Crytek Sponza's build: 52 -> 47 instructions a
 * reference). */
static ALWAYS_INLINE void bin_offsets(v4 lo, v4 hi, bool clamp, v4 origin, v4 scale, v4 top, uint32_t off[4])
{
    v4_offsets(bin_coord(centroid_of(lo, hi, clamp), origin, scale, top), 4, 16 * MAX_BINS, off);
}

/* grow the bin at off[a] of each axis a of b by the box (lo, hi) */
static ALWAYS_INLINE void bin_add(binset *b, v4 lo, v4 hi, const uint32_t off[4])
{
    char *lo_base = (char *)b->lo, *hi_base = (char *)b->hi, *n_base = (char *)b->n;
    for (int a = 0; a < 3; a++) {
        v4 *l = (v4 *)(lo_base + off[a]), *h = (v4 *)(hi_base + off[a]);
        uint32_t *n = (uint32_t *)(n_base + off[a]);
        *l = v4_min(*l, lo);
        *h = v4_max(*h, hi);
        ++*n;
    }
}

/* grow b by refs[begin, end) (an inactive axis collects everything in bin 0) */
static ALWAYS_INLINE void bin_refs_impl(const isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs,
                                        binset *b, bool clamp)
{
    const v4 origin = v4_set3(bs->lo[0], bs->lo[1], bs->lo[2]);
    const v4 scale = v4_set3(bs->scale[0], bs->scale[1], bs->scale[2]);
    const v4 top = v4_set1((float)(bs->nb - 1));
    size_t i = begin;
    /* two references at a time: independent bin updates overlap */
    for (; i + 1 < end; i += 2) {
        const v4 lo0 = v4_load3(refs[i].lo), hi0 = v4_load3(refs[i].hi);
        const v4 lo1 = v4_load3(refs[i + 1].lo), hi1 = v4_load3(refs[i + 1].hi);
        uint32_t k0[4], k1[4];
        bin_offsets(lo0, hi0, clamp, origin, scale, top, k0);
        bin_offsets(lo1, hi1, clamp, origin, scale, top, k1);
        bin_add(b, lo0, hi0, k0);
        bin_add(b, lo1, hi1, k1);
    }
    for (; i < end; i++) {
        const v4 lo = v4_load3(refs[i].lo), hi = v4_load3(refs[i].hi);
        uint32_t k[4];
        bin_offsets(lo, hi, clamp, origin, scale, top, k);
        bin_add(b, lo, hi, k);
    }
}

/* as bin_refs_impl, the first half of the references into b and the second
 * half into b2, one of each at a time: two references landing in the same
 * bin (common: neighbouring references are spatially coherent) update
 * different memory, so the second update need not wait for the first
 * one's store.  Merging b2 into b afterwards gives the bins of one pass in
 * order, ties between equal values (+-0) included: the later reference's
 * value, as for the chunks of the parallel binning. */
static ALWAYS_INLINE void bin_refs2_impl(const isect_prim_ref *refs, size_t begin, size_t end,
                                         const bin_setup *bs, binset *b, binset *b2, bool clamp)
{
    const v4 origin = v4_set3(bs->lo[0], bs->lo[1], bs->lo[2]);
    const v4 scale = v4_set3(bs->scale[0], bs->scale[1], bs->scale[2]);
    const v4 top = v4_set1((float)(bs->nb - 1));
    const size_t h = (end - begin) / 2;
    for (size_t i = begin; i < begin + h; i++) {
        const isect_prim_ref *r0 = &refs[i], *r1 = &refs[i + h];
        const v4 lo0 = v4_load3(r0->lo), hi0 = v4_load3(r0->hi);
        const v4 lo1 = v4_load3(r1->lo), hi1 = v4_load3(r1->hi);
        uint32_t k0[4], k1[4];
        bin_offsets(lo0, hi0, clamp, origin, scale, top, k0);
        bin_offsets(lo1, hi1, clamp, origin, scale, top, k1);
        bin_add(b, lo0, hi0, k0);
        bin_add(b2, lo1, hi1, k1);
    }
    if (begin + 2 * h < end) /* the last reference of an odd count, in the second half */
        bin_refs_impl(refs, end - 1, end, bs, b2, clamp);
}

/* nodes of at least this many references are binned into two binsets */
#define BIN2_MIN 256

/* clamp: the centroids need clamping to +-FLT_MAX/2 (the node's box is not within) */
static void bin_refs(const isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs, binset *b,
                     bool clamp)
{
    if (end - begin >= BIN2_MIN) {
        /* min, max and sums: the merged bins are those of one binset */
        binset b2;
        bins_clear(&b2, bs->nb);
        if (clamp)
            bin_refs2_impl(refs, begin, end, bs, b, &b2, true);
        else
            bin_refs2_impl(refs, begin, end, bs, b, &b2, false);
        bins_merge(b, &b2, bs->nb);
    } else if (clamp) {
        bin_refs_impl(refs, begin, end, bs, b, true);
    } else {
        bin_refs_impl(refs, begin, end, bs, b, false);
    }
}

typedef struct par_bin_job {
    const isect_prim_ref *refs;
    size_t begin, chunk;
    const bin_setup *bs;
    binset *scratch;
    bool clamp;
} par_bin_job;

/* the references per chunk of a node of n binned on `threads` threads:
 * about four chunks a thread, none below PAR_BIN_MIN / 4 references, at
 * most PAR_BIN_CHUNKS of them */
static size_t par_bin_chunk(size_t n, unsigned threads)
{
    size_t chunk = n / (4 * (size_t)threads);
    if (chunk < PAR_BIN_MIN / 4)
        chunk = PAR_BIN_MIN / 4;
    if ((n + chunk - 1) / chunk > PAR_BIN_CHUNKS)
        chunk = (n + PAR_BIN_CHUNKS - 1) / PAR_BIN_CHUNKS;
    return chunk;
}

/* The most chunks par_bin_chunk makes on `threads` threads: 4 threads + 1
 * (a chunk is at least n / (4 threads) and 8192 > 4 threads), at most
 * PAR_BIN_CHUNKS.  The binsets are allocated for these only: 64 of them
 * (18 KB each, for 128 bins) were one 2 MiB huge page, which the kernel
 * cleared whole for the few a node uses (about 5 ms on this VM). */
static size_t par_bin_max_chunks(unsigned threads)
{
    const size_t m = 4 * (size_t)threads + 1;
    return m < PAR_BIN_CHUNKS ? m : PAR_BIN_CHUNKS;
}

static void par_bin_range(void *ctx, size_t b, size_t e)
{
    par_bin_job *job = ctx;
    binset *bins = job->scratch + b / job->chunk;
    bins_clear(bins, job->bs->nb);
    bin_refs(job->refs, job->begin + b, job->begin + e, job->bs, bins, job->clamp);
}

/* ------------------------------------------------------------ context */

/*
 * The subtree tasks' child pairs when they run on several threads.  Each
 * task used to reserve room for its worst case (2 m - 2 slots for m
 * references) and write the prefix it used, about a third of it; on 2 MiB
 * pages every page of the array was then touched (dragon: 56 MB for 18 MB
 * of nodes), and a page's first touch on this VM took 0.1 ms when the
 * host had the memory at hand and 2-4 ms when it had not.  Now the tasks
 * take chunks of NODE_CHUNK slots from one counter as they go, so only the
 * chunks taken are touched, and the compaction closes the gap at the end
 * of each task's last chunk.  Enough chunks: a task of m references needs
 * at most ceil((2 m - 2) / NODE_CHUNK) of them.  The chunks' order is the
 * order the tasks took them in, so the binary nodes' order in memory
 * depends on timing; the tree does not (nor the wide tree collapsed from
 * it, byte for byte: test_wide_kernels).
 */
#define NODE_CHUNK ((size_t)512)

typedef struct node_pool {
    isect_bvh_node *nodes; /* the whole array: chunk c is at first + c NODE_CHUNK */
    size_t first, count;
    atomic_size_t next; /* chunks taken */
    size_t *fill;       /* per chunk: slots used (NODE_CHUNK but for a task's last one) */
} node_pool;

/* Slot i (a child pair's, on the pool) after the compaction: its chunk's
 * shift is the room left unused in the chunks before it. */
static inline uint32_t pool_remap(const size_t *shift, size_t first, uint32_t i)
{
    return i - (uint32_t)shift[(i - first) / NODE_CHUNK];
}

/* A child pair for a node of task t: false only when out of room (cannot
 * happen).  *slot: the pair's global index, *pair: its two nodes. */
static bool task_pair(const build_ctx *ctx, job *t, uint32_t *slot, isect_bvh_node **pair)
{
    if (t->used + 2 > t->cap) {
        node_pool *pool = ctx->pool;
        if (!pool)
            return false;
        const size_t c = atomic_fetch_add_explicit(&pool->next, 1, memory_order_relaxed);
        if (c >= pool->count)
            return false;
        t->chunk = c;
        t->base = pool->first + c * NODE_CHUNK;
        t->out = pool->nodes + t->base;
        t->used = 0;
        t->cap = NODE_CHUNK;
    }
    *slot = (uint32_t)(t->base + t->used);
    *pair = t->out + t->used;
    t->used += 2;
    return true;
}

static bool list_push(const isect_allocator *alloc, job_list *l, const job *j)
{
    if (!isect__grow_array(alloc, (void **)&l->v, &l->cap, l->n, l->n + 1, sizeof *l->v))
        return false;
    l->v[l->n++] = *j;
    return true;
}

/* ------------------------------------------------------ median splits */

static inline float centroid_axis(const isect_prim_ref *r, int a)
{
    return 0.5f * clamp_half(r->lo[a]) + 0.5f * clamp_half(r->hi[a]);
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
                swap_refs(&refs[lt++], &refs[i++]);
            else if (x > p)
                swap_refs(&refs[i], &refs[--gt]);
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
static void median_split(const build_ctx *ctx, size_t begin, size_t end, const bbox *cb, split *sp)
{
    const int axis = widest_axis(cb);
    sp->leaf = false;
    sp->mid = begin + (end - begin) / 2;
    if (axis >= 0)
        select_nth(ctx->refs, begin, end, sp->mid, axis);
    bounds_of(ctx->refs, begin, sp->mid, &sp->lb, &sp->lc);
    bounds_of(ctx->refs, sp->mid, end, &sp->rb, &sp->rc);
}


/* half the surface area of [lo, hi] in double, on the box clamped to
 * +-FLT_MAX (box_area), for nodes too large for the float sweep */
static double half_area_double(v4 lo, v4 hi)
{
    bbox b;
    v4_to_box(lo, hi, &b);
    return 0.5 * box_area(&b);
}

typedef struct best_split {
    int axis; /* -1: none */
    unsigned plane;
    double cost; /* sum over both sides of half area * count */
} best_split;

/* The SAH sweep: the cost of splitting before bin p, p in 1..nb-1, on each
 * active axis; equal costs (e.g. zero-area primitives) prefer the more
 * balanced split, then the lower axis and plane.  This one computes the
 * areas in double (nodes with huge extents), sweep_float below in float. */
static best_split sweep_double(const binset *b, const bin_setup *bs, size_t n)
{
    const unsigned nb = bs->nb;
    best_split best = {-1, 0, INFINITY};
    size_t best_imb = SIZE_MAX;
    double right_cost[MAX_BINS];
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    for (int a = 0; a < 3; a++) {
        if (!bs->active[a])
            continue;
        v4 lo = pinf, hi = ninf;
        size_t cnt = 0;
        for (unsigned p = nb - 1; p >= 1; p--) {
            lo = v4_min(lo, b->lo[a][p]);
            hi = v4_max(hi, b->hi[a][p]);
            cnt += b->n[a][p][0];
            double ha = cnt ? half_area_double(lo, hi) : 0.0;
            right_cost[p] = cnt ? ha * (double)cnt : -1.0;
        }
        lo = pinf;
        hi = ninf;
        cnt = 0;
        for (unsigned p = 1; p < nb; p++) {
            lo = v4_min(lo, b->lo[a][p - 1]);
            hi = v4_max(hi, b->hi[a][p - 1]);
            cnt += b->n[a][p - 1][0];
            if (cnt == 0 || right_cost[p] < 0.0)
                continue;
            double ha = half_area_double(lo, hi);
            double c = ha * (double)cnt + right_cost[p];
            size_t imb = cnt > n - cnt ? 2 * cnt - n : n - 2 * cnt;
            if (c < best.cost || (c == best.cost && imb < best_imb)) {
                best_imb = imb;
                best.cost = c;
                best.axis = a;
                best.plane = p;
            }
        }
    }
    return best;
}

/* The float sweep: the bounds of the bins before and after each plane
 * are grown one bin at a time, their half areas (e0 e1 + e2 e0) + e1 e2
 * computed four planes at a time (the same bits as one at a time).  The
 * costs are non-negative finite floats (their bits order like their
 * values), so the choice is the least key of cost and imbalance; the
 * first least key wins (the lower axis and plane).  With SSE2 the least
 * cost is found four planes at a time, a plane without references on a
 * side costing +inf, and only the planes of exactly that cost are then
 * compared by imbalance (on Crytek Sponza's build the key per plane had
 * been over a third of the sweep's instructions). */
static best_split sweep_float(const binset *b, const bin_setup *bs, size_t n)
{
    const unsigned nb = bs->nb;
    best_split best = {-1, 0, INFINITY};
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    const unsigned m = nb - 1;
#if defined(__SSE2__)
    const unsigned m4 = (m + 3) & ~3u;
    float cost[3][MAX_BINS];
    __m128 least = pinf;
#else
    uint64_t best_key = UINT64_MAX;
#endif
    for (int a = 0; a < 3; a++) {
        if (!bs->active[a])
            continue;
        /* index p - 1 for plane p: extents and counts left and right of it */
        v4 el[MAX_BINS], er[MAX_BINS];
        uint32_t cl[MAX_BINS], cr[MAX_BINS];
        v4 lo = pinf, hi = ninf;
        uint32_t cnt = 0;
        for (unsigned p = nb - 1; p >= 1; p--) {
            lo = v4_min(lo, b->lo[a][p]);
            hi = v4_max(hi, b->hi[a][p]);
            cnt += b->n[a][p][0];
            er[p - 1] = v4_sub(hi, lo);
            cr[p - 1] = cnt;
        }
        lo = pinf;
        hi = ninf;
        cnt = 0;
        for (unsigned p = 1; p < nb; p++) {
            lo = v4_min(lo, b->lo[a][p - 1]);
            hi = v4_max(hi, b->hi[a][p - 1]);
            cnt += b->n[a][p - 1][0];
            el[p - 1] = v4_sub(hi, lo);
            cl[p - 1] = cnt;
        }
#if defined(__SSE2__)
        for (unsigned i = m; i < m4; i++) {
            el[i] = er[i] = _mm_setzero_ps();
            cl[i] = cr[i] = 0;
        }
        const __m128i zero = _mm_setzero_si128();
        for (unsigned i = 0; i < m4; i += 4) {
            const __m128 hl = v4_half_areas4(el + i), hr = v4_half_areas4(er + i);
            const __m128i il = _mm_loadu_si128((const __m128i *)(cl + i));
            const __m128i ir = _mm_loadu_si128((const __m128i *)(cr + i));
            /* counts < 2^31: the signed conversion is (float)cnt */
            const __m128 c = _mm_add_ps(_mm_mul_ps(hl, _mm_cvtepi32_ps(il)), _mm_mul_ps(hr, _mm_cvtepi32_ps(ir)));
            const __m128 empty = _mm_castsi128_ps(_mm_or_si128(_mm_cmpeq_epi32(il, zero), _mm_cmpeq_epi32(ir, zero)));
            const __m128 v = _mm_or_ps(_mm_andnot_ps(empty, c), _mm_and_ps(empty, pinf));
            _mm_storeu_ps(cost[a] + i, v);
            least = _mm_min_ps(v, least); /* (a NaN v would keep least) */
        }
#else
        for (unsigned i = 0; i < m; i++) {
            if (cl[i] == 0 || cr[i] == 0)
                continue;
            const float c = v4_half_area(el[i]) * (float)cl[i] + v4_half_area(er[i]) * (float)cr[i];
            uint32_t bits;
            memcpy(&bits, &c, sizeof bits);
            const size_t k = cl[i];
            const uint64_t imb = k > n - k ? 2 * k - n : n - 2 * k;
            const uint64_t key = (uint64_t)bits << 32 | imb;
            if (key < best_key) {
                best_key = key;
                best.axis = a;
                best.plane = i + 1;
            }
        }
#endif
    }
#if defined(__SSE2__)
    least = _mm_min_ps(least, _mm_shuffle_ps(least, least, _MM_SHUFFLE(1, 0, 3, 2)));
    least = _mm_min_ps(least, _mm_shuffle_ps(least, least, _MM_SHUFFLE(2, 3, 0, 1)));
    const float c = _mm_cvtss_f32(least);
    if (!(c < INFINITY))
        return best;
    /* the planes of the least cost: the least imbalance, the first on ties */
    uint64_t best_imb = UINT64_MAX;
    for (int a = 0; a < 3; a++) {
        if (!bs->active[a])
            continue;
        for (unsigned i = 0; i < m4; i += 4) {
            const unsigned eq = (unsigned)_mm_movemask_ps(_mm_cmpeq_ps(_mm_loadu_ps(cost[a] + i), least));
            for (unsigned j = i; eq >> (j - i); j++) {
                if (!(eq >> (j - i) & 1))
                    continue;
                /* the left count of plane j + 1: the prefix of the bins before it */
                size_t k = 0;
                for (unsigned q = 0; q <= j; q++)
                    k += b->n[a][q][0];
                const uint64_t imb = k > n - k ? 2 * k - n : n - 2 * k;
                if (imb < best_imb) {
                    best_imb = imb;
                    best.axis = a;
                    best.plane = j + 1;
                }
            }
        }
    }
    best.cost = c;
#else
    if (best.axis >= 0) {
        const uint32_t bits = (uint32_t)(best_key >> 32);
        float best_cost;
        memcpy(&best_cost, &bits, sizeof best_cost);
        best.cost = best_cost;
    }
#endif
    return best;
}

/* whether a reference goes left: its bin on axis a (as bin_refs computes
 * it) is below plane, i.e. its bin coordinate is not >= plane (NaN: bin 0) */
static ALWAYS_INLINE bool goes_left(const isect_prim_ref *r, int a, float origin, float scale, float plane,
                                    bool clamp)
{
    float lo = r->lo[a], hi = r->hi[a];
    if (clamp) {
        lo = clamp_half(lo);
        hi = clamp_half(hi);
    }
    return !((0.5f * lo + 0.5f * hi - origin) * scale >= plane);
}

/* Partition refs[begin, end) by bin < plane on axis a (the bins of bs),
 * computing both sides' boxes and centroid boxes (into sp); returns the
 * first index of the right side.
 *
 * The permutation is Hoare's: the k-th reference from the left that goes
 * right swaps with the k-th from the right that goes left.  The sides are
 * found 64 references at a time as bit masks (no branch per reference, so
 * no mispredicted side), the swaps taken from the masks' lowest bits; what
 * is left when fewer than two blocks remain (all of a node of fewer than
 * 128) takes one pair of masks of up to 127 bits, the swaps from the
 * right-goers' lowest and the left-goers' highest bits.  The
 * boxes are folded afterwards in the order the one-at-a-time scan would
 * fold them (the left side forwards, the right backwards: a min of -0 and
 * +0 keeps the later one, so the order shows in the bits). */
#define PART_BLOCK 64

/* the index of the lowest set bit of x != 0 */
static inline unsigned ctz64(uint64_t x)
{
#if defined(__GNUC__)
    return (unsigned)__builtin_ctzll(x);
#else
    unsigned n = 0;
    while (!(x & 1)) {
        x >>= 1;
        n++;
    }
    return n;
#endif
}

/* the index of the highest set bit of x != 0 */
static inline unsigned hibit64(uint64_t x)
{
#if defined(__GNUC__)
    return 63u - (unsigned)__builtin_clzll(x);
#else
    unsigned n = 0;
    while (x >>= 1)
        n++;
    return n;
#endif
}

static inline unsigned popcount64(uint64_t x)
{
#if defined(__GNUC__)
    return (unsigned)__builtin_popcountll(x);
#else
    unsigned n = 0;
    for (; x; x &= x - 1)
        n++;
    return n;
#endif
}

/* Bit b of the result: refs[first + step * b] goes right (goes_left false),
 * for b < count <= 64; step is 1 or -1.  With SSE2 and no clamping, four
 * references at a time (the last count % 4 one at a time), the same float
 * operations lane by lane as goes_left, so the same sides (callgrind,
 * Crytek Sponza's build: 1033 -> 1002M instructions). */
static ALWAYS_INLINE uint64_t right_mask(const isect_prim_ref *refs, size_t first, ptrdiff_t step, unsigned count,
                                         int a, float origin, float scale, float pl, bool clamp)
{
    uint64_t m = 0;
    unsigned b = 0;
#if defined(__SSE2__)
    if (!clamp) {
        const __m128 half = _mm_set1_ps(0.5f), o = _mm_set1_ps(origin), sc = _mm_set1_ps(scale), p = _mm_set1_ps(pl);
        for (; b + 4 <= count; b += 4) {
            const isect_prim_ref *r0 = &refs[(ptrdiff_t)first + step * (ptrdiff_t)b], *r1 = r0 + step,
                                 *r2 = r1 + step, *r3 = r2 + step;
            const __m128 lo = _mm_setr_ps(r0->lo[a], r1->lo[a], r2->lo[a], r3->lo[a]);
            const __m128 hi = _mm_setr_ps(r0->hi[a], r1->hi[a], r2->hi[a], r3->hi[a]);
            const __m128 x =
                _mm_mul_ps(_mm_sub_ps(_mm_add_ps(_mm_mul_ps(half, lo), _mm_mul_ps(half, hi)), o), sc);
            m |= (uint64_t)_mm_movemask_ps(_mm_cmpge_ps(x, p)) << b;
        }
    }
#endif
    for (; b < count; b++)
        m |= (uint64_t)!goes_left(&refs[(ptrdiff_t)first + step * (ptrdiff_t)b], a, origin, scale, pl, clamp) << b;
    return m;
}

static ALWAYS_INLINE size_t partition_impl(isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs,
                                           int a, unsigned plane, split *sp, bool clamp)
{
    const float origin = bs->lo[a], scale = bs->scale[a], pl = (float)plane;
    size_t i = begin, j = end;
    uint64_t lm = 0, rm = 0; /* lm: refs[i + b] goes right; rm: refs[j - 1 - b] goes left */
    bool have_l = false, have_r = false;
    for (;;) {
        if (!have_l) {
            if (j - i < 2 * PART_BLOCK)
                break;
            lm = right_mask(refs, i, 1, PART_BLOCK, a, origin, scale, pl, clamp);
            have_l = true;
        }
        if (!have_r) {
            if (j - i < 2 * PART_BLOCK)
                break;
            rm = ~right_mask(refs, j - 1, -1, PART_BLOCK, a, origin, scale, pl, clamp);
            have_r = true;
        }
        while (lm && rm) {
            swap_refs(&refs[i + (size_t)ctz64(lm)], &refs[j - 1 - (size_t)ctz64(rm)]);
            lm &= lm - 1;
            rm &= rm - 1;
        }
        if (!lm) {
            i += PART_BLOCK;
            have_l = false;
        }
        if (!rm) {
            j -= PART_BLOCK;
            have_r = false;
        }
    }
    /* the rest: refs before i + (first pending bit) go left, from j - (first pending bit) right */
    if (have_l)
        i += (size_t)ctz64(lm);
    if (have_r)
        j -= (size_t)ctz64(rm);
    /* fewer than 2 PART_BLOCK references are left: the sides of all of
     * them as two masks (r: goes right, l: goes left), and the swaps the
     * one-at-a-time scan makes: the k-th right-goer from the front with the
     * k-th left-goer from the back, while the first is before the second */
    {
        const size_t n = j - i;
        uint64_t r[2];
        r[0] = right_mask(refs, i, 1, n < 64 ? (unsigned)n : 64u, a, origin, scale, pl, clamp);
        r[1] = n > 64 ? right_mask(refs, i + 64, 1, (unsigned)(n - 64), a, origin, scale, pl, clamp) : 0;
        uint64_t l[2];
        l[0] = ~r[0] & (n >= 64 ? ~(uint64_t)0 : (((uint64_t)1 << n) - 1));
        l[1] = n > 64 ? ~r[1] & (((uint64_t)1 << (n - 64)) - 1) : 0;
        const size_t left = popcount64(l[0]) + popcount64(l[1]);
        while ((r[0] | r[1]) && (l[0] | l[1])) {
            const size_t p = r[0] ? ctz64(r[0]) : 64 + ctz64(r[1]);
            const size_t q = l[1] ? 64 + hibit64(l[1]) : hibit64(l[0]);
            if (p > q)
                break;
            swap_refs(&refs[i + p], &refs[i + q]);
            r[p >> 6] &= ~((uint64_t)1 << (p & 63));
            l[q >> 6] &= ~((uint64_t)1 << (q & 63));
        }
        i += left;
    }
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    v4 llo = pinf, lhi = ninf, lclo = pinf, lchi = ninf;
    v4 rlo = pinf, rhi = ninf, rclo = pinf, rchi = ninf;
    for (size_t k = begin; k < i; k++) {
        const v4 lo = v4_load3(refs[k].lo), hi = v4_load3(refs[k].hi), c = centroid_of(lo, hi, clamp);
        llo = v4_min(llo, lo);
        lhi = v4_max(lhi, hi);
        lclo = v4_min(lclo, c);
        lchi = v4_max(lchi, c);
    }
    for (size_t k = end; k > i; k--) {
        const v4 lo = v4_load3(refs[k - 1].lo), hi = v4_load3(refs[k - 1].hi), c = centroid_of(lo, hi, clamp);
        rlo = v4_min(rlo, lo);
        rhi = v4_max(rhi, hi);
        rclo = v4_min(rclo, c);
        rchi = v4_max(rchi, c);
    }
    v4_to_box(llo, lhi, &sp->lb);
    v4_to_box(lclo, lchi, &sp->lc);
    v4_to_box(rlo, rhi, &sp->rb);
    v4_to_box(rclo, rchi, &sp->rc);
    return i;
}

static size_t partition(isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs, int a,
                        unsigned plane, split *sp, bool clamp)
{
    if (clamp)
        return partition_impl(refs, begin, end, bs, a, plane, sp, true);
    return partition_impl(refs, begin, end, bs, a, plane, sp, false);
}

size_t isect__sah_partition(isect_prim_ref *refs, size_t begin, size_t end, const bin_setup *bs, int a,
                            unsigned plane, split *sp, bool clamp)
{
    return partition(refs, begin, end, bs, a, plane, sp, clamp);
}

void isect__sah_median_split(const build_ctx *ctx, size_t begin, size_t end, const bbox *cb, split *sp)
{
    median_split(ctx, begin, end, cb, sp);
}

typedef struct par_sbin_job {
    const isect_prim_ref *refs;
    size_t begin, chunk;
    const isect_spatial_setup *ss;
    isect_spatial_bins *scratch;
    size_t box_step;
} par_sbin_job;

static void par_sbin_range(void *ctx, size_t b, size_t e)
{
    par_sbin_job *job = ctx;
    isect_spatial_bins *bins = job->scratch + b / job->chunk;
    isect__spatial_bins_clear(bins);
    isect__spatial_bin_sampled(job->ss, job->refs, job->begin + b, job->begin + e, job->begin, job->box_step, bins);
}

/* Whether node [begin, end) (box nb, at most cap references in its
 * subtree) is better split spatially than by the object split `best` of
 * its bins: only when that split's children overlap by SPATIAL_GATE of the
 * node's area (where they barely overlap, a spatial split cannot gain
 * much, and binning it is the cost), and only within the budget.  On true
 * *sp describes the split for apply_spatial. */
static bool try_spatial(const build_ctx *ctx, const binset *bins, const bin_setup *bs, const best_split *best,
                        size_t begin, size_t end, const bbox *nb, size_t cap, bool parallel, split *sp)
{
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    v4 llo = pinf, lhi = ninf, rlo = pinf, rhi = ninf;
    for (unsigned k = 0; k < bs->nb; k++) {
        if (k < best->plane) {
            llo = v4_min(llo, bins->lo[best->axis][k]);
            lhi = v4_max(lhi, bins->hi[best->axis][k]);
        } else {
            rlo = v4_min(rlo, bins->lo[best->axis][k]);
            rhi = v4_max(rhi, bins->hi[best->axis][k]);
        }
    }
    bbox olb, orb;
    v4_to_box(llo, lhi, &olb);
    v4_to_box(rlo, rhi, &orb);
    const double area = box_area(nb);
    if (!(area > 0.0) || !(overlap_area(&olb, &orb) >= SPATIAL_GATE * area))
        return false;
    isect_spatial_setup ss;
    if (!isect__spatial_setup(ctx->s, ctx->all_triangles, nb, &ss))
        return false;
    const size_t n = end - begin;
    isect_spatial_bins sb;
    if (n >= SPATIAL_SAMPLE_MIN) {
        /* the estimate: the sample's spatial split, its counts scaled up,
         * against the node's object split (optimistic: the sample's pieces
         * bound less than all of them would) */
        isect__spatial_bins_clear(&sb);
        const size_t step = n / SPATIAL_SAMPLE_SIZE > SPATIAL_SAMPLE_STEP ? n / SPATIAL_SAMPLE_SIZE : SPATIAL_SAMPLE_STEP;
        isect__spatial_bin(&ss, ctx->refs, begin, end, step, &sb);
        const isect_spatial_split es = isect__spatial_sweep(&ss, &sb);
        if (es.axis < 0 || !(es.cost * (double)step * SPATIAL_POOR_GAIN <= best->cost)) {
            sp->spatial_poor = true;
            return false;
        }
        /* the sample only gates: it ranks the axes unreliably (on Crytek
         * Sponza it underrates the vertical one by up to 40%; binning only
         * its best axis, or its best two, in full lost the better split at
         * 2 of the top 6 nodes) */
    }
    /* every reference counted, the pieces of a quarter of them binned in
     * the big nodes (isect__spatial_bin_sampled) */
    const size_t box_step = n >= SPATIAL_SAMPLE_MIN ? SPATIAL_BOX_STEP : 1;
    if (parallel && ctx->par_sbins && n >= PAR_BIN_MIN && ctx->threads > 1) {
        const size_t chunk = par_bin_chunk(n, ctx->threads), chunks = (n + chunk - 1) / chunk;
        par_sbin_job pj = {ctx->refs, begin, chunk, &ss, ctx->par_sbins, box_step};
        isect__parallel_for(n, chunk, ctx->threads, par_sbin_range, &pj);
        isect__spatial_bins_clear(&sb);
        for (size_t c = 0; c < chunks; c++)
            isect__spatial_bins_merge(&sb, &ctx->par_sbins[c]);
    } else {
        isect__spatial_bins_clear(&sb);
        isect__spatial_bin_sampled(&ss, ctx->refs, begin, end, begin, box_step, &sb);
    }
    const isect_spatial_split ssp = isect__spatial_sweep(&ss, &sb);
    sp->spatial_poor = !(ssp.cost * SPATIAL_POOR_GAIN <= best->cost);
    if (ssp.axis < 0 || !(ssp.cost < best->cost) || ssp.nl + ssp.nr > cap)
        return false;
    sp->leaf = false;
    sp->spatial = true;
    sp->ss = ss;
    sp->ssp = ssp;
    sp->obs = *bs;
    sp->oaxis = best->axis;
    sp->oplane = best->plane;
    return true;
}

/* Decide how to split node [begin, end) with bounds nb, centroid bounds cb
 * at `level` (the root is level 1), and partition the references
 * accordingly.  `parallel`: bin on several threads when the node is big.
 * cap > end - begin: the subtree may grow to cap references by spatial
 * splits (the top rounds); such a split is only described in the result,
 * for apply_spatial to make. */
static split do_split(const build_ctx *ctx, binset *bins, size_t begin, size_t end, const bbox *nb,
                      const bbox *cb, unsigned level, bool parallel, size_t cap)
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

    /* the centroids need no clamping when the node's box is within +-FLT_MAX/2 */
    bool clamp = false, in_float = true;
    for (int k = 0; k < 3; k++) {
        clamp |= !(nb->lo[k] >= -0.5f * FLT_MAX && nb->hi[k] <= 0.5f * FLT_MAX);
        in_float &= nb->hi[k] - nb->lo[k] <= FLOAT_AREA_MAX; /* false for NaN and infinities too */
    }

    /* DEFAULT: about four references a bin in the smaller nodes (at least
     * 4 bins).  Against one a bin (n bins below 32), Crytek Sponza, bunny
     * and dragon built in 6-8% fewer instructions and traced in the same
     * or (Sponza primary and diffuse, 1.5%) fewer; HIGH keeps one a bin
     * (Sponza primary +3% with four; callgrind, BENCHMARKS.md) */
    unsigned nbins = ctx->bins;
    const size_t per_bin = n / ctx->refs_per_bin;
    if (per_bin < nbins)
        nbins = per_bin < 4 ? 4 : (unsigned)per_bin;
    bs.nb = nbins;
    for (int a = 0; a < 3; a++) {
        bs.lo[a] = cb->lo[a];
        float ext = cb->hi[a] - cb->lo[a]; /* <= FLT_MAX: centroids are clamped to +-FLT_MAX/2 */
        /* slightly less than nbins/ext so the largest centroid lands in the last bin */
        bs.scale[a] = bs.active[a] ? (float)((double)nbins * (1.0 - 1e-6) / (double)ext) : 0.0f;
    }

    if (parallel && ctx->par_bins && n >= PAR_BIN_MIN && ctx->threads > 1) {
        const size_t chunk = par_bin_chunk(n, ctx->threads), chunks = (n + chunk - 1) / chunk;
        par_bin_job pj = {ctx->refs, begin, chunk, &bs, ctx->par_bins, clamp};
        isect__parallel_for(n, chunk, ctx->threads, par_bin_range, &pj);
        bins_clear(bins, nbins);
        for (size_t c = 0; c < chunks; c++)
            bins_merge(bins, &ctx->par_bins[c], nbins);
    } else {
        bins_clear(bins, nbins);
        bin_refs(ctx->refs, begin, end, &bs, bins, clamp);
    }

    const best_split best = in_float ? sweep_float(bins, &bs, n) : sweep_double(bins, &bs, n);
    if (best.axis < 0) {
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
        const double area = box_area(nb);
        double leaf_cost = SAH_ISECT * (double)n;
        double split_cost = area > 0.0 ? SAH_TRAV + SAH_ISECT * 2.0 * best.cost / area : SAH_TRAV + leaf_cost;
        if (leaf_cost <= split_cost) {
            sp.leaf = true;
            return sp;
        }
    }

    if (cap > n && ctx->spatial_min && n >= ctx->spatial_min && in_float && !clamp &&
        try_spatial(ctx, bins, &bs, &best, begin, end, nb, cap, parallel, &sp))
        return sp;
    sp.leaf = false;
    sp.mid = partition(ctx->refs, begin, end, &bs, best.axis, best.plane, &sp, clamp);
    if (sp.mid == begin || sp.mid == end) {
        /* defensive: never recurse on an unchanged range */
        median_split(ctx, begin, end, cb, &sp);
    }
    return sp;
}

/* ------------------------------------------------------------ subtrees */

/* Subtrees of at most this many references are built exactly: at each
 * node every object split of the centroid order on each axis is evaluated
 * (no bins).  With few references that is cheaper than clearing and
 * sweeping one bin per reference, and never a worse split.  The subtree's
 * references are loaded and sorted on each axis once; a child's orders are
 * its parent's, filtered (so equal centroid coordinates keep the order
 * they had at the subtree's root). */
#define SMALL_EXACT 16

typedef struct small_tree {
    v4 lo[SMALL_EXACT], hi[SMALL_EXACT], c[SMALL_EXACT];
    float cen[3][SMALL_EXACT];
    isect_prim_ref ref[SMALL_EXACT];
} small_tree;

static void build_rec(const build_ctx *ctx, job *t, binset *bins, isect_bvh_node *node, size_t begin,
                      size_t end, const bbox *nb, const bbox *cb, unsigned level);

static void small_write(const build_ctx *ctx, const small_tree *st, const uint8_t *mem, size_t n, size_t pos)
{
    for (size_t i = 0; i < n; i++)
        ctx->refs[pos + i] = st->ref[mem[i]];
}

/* cost[k - 1], k in 1..n-1: the SAH cost (half areas times counts, in
 * float) of splitting the order o of n references before its k-th: the
 * bounds of the prefixes and suffixes are grown one reference at a time,
 * their half areas (e0 e1 + e2 e0) + e1 e2 computed four at a time. */
static void small_costs(const small_tree *st, const uint8_t *o, size_t n, float cost[SMALL_EXACT])
{
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
#if defined(__SSE2__)
    /* extents of the prefix [0, k) and suffix [k, n) at index k - 1; the
     * lanes past n - 1 are zero (their costs are never read) */
    v4 el[SMALL_EXACT], er[SMALL_EXACT];
    v4 l = pinf, h = ninf;
    for (size_t k = n - 1; k >= 1; k--) {
        l = v4_min(l, st->lo[o[k]]);
        h = v4_max(h, st->hi[o[k]]);
        er[k - 1] = v4_sub(h, l);
    }
    l = pinf;
    h = ninf;
    for (size_t k = 1; k < n; k++) {
        l = v4_min(l, st->lo[o[k - 1]]);
        h = v4_max(h, st->hi[o[k - 1]]);
        el[k - 1] = v4_sub(h, l);
    }
    const size_t m = n - 1, m4 = (m + 3) & ~(size_t)3;
    for (size_t i = m; i < m4; i++)
        el[i] = er[i] = _mm_setzero_ps();
    __m128 kf = _mm_setr_ps(1.0f, 2.0f, 3.0f, 4.0f), rf = _mm_sub_ps(_mm_set1_ps((float)n), kf);
    const __m128 four = _mm_set1_ps(4.0f);
    for (size_t i = 0; i < m4; i += 4) {
        const __m128 hl = v4_half_areas4(el + i), hr = v4_half_areas4(er + i);
        _mm_storeu_ps(cost + i, _mm_add_ps(_mm_mul_ps(hl, kf), _mm_mul_ps(hr, rf)));
        kf = _mm_add_ps(kf, four);
        rf = _mm_sub_ps(rf, four);
    }
#else
    float right_cost[SMALL_EXACT];
    v4 l = pinf, h = ninf;
    for (size_t k = n - 1; k >= 1; k--) {
        l = v4_min(l, st->lo[o[k]]);
        h = v4_max(h, st->hi[o[k]]);
        right_cost[k] = v4_half_area(v4_sub(h, l)) * (float)(n - k);
    }
    l = pinf;
    h = ninf;
    for (size_t k = 1; k < n; k++) {
        l = v4_min(l, st->lo[o[k - 1]]);
        h = v4_max(h, st->hi[o[k - 1]]);
        cost[k - 1] = v4_half_area(v4_sub(h, l)) * (float)k + right_cost[k];
    }
#endif
}

/* The node of the references mem[0..n) (ord: the same, sorted on each
 * axis) that go to refs[pos, pos + n). */
static void small_rec(const build_ctx *ctx, job *t, binset *bins, const small_tree *st, isect_bvh_node *node,
                      uint8_t ord[3][SMALL_EXACT], const uint8_t *mem, size_t n, size_t pos, unsigned level)
{
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    v4 blo = pinf, bhi = ninf;
    for (size_t i = 0; i < n; i++) {
        blo = v4_min(blo, st->lo[mem[i]]);
        bhi = v4_max(bhi, st->hi[mem[i]]);
    }
    bbox nb;
    v4_to_box(blo, bhi, &nb);
    set_box(node, &nb);
    if (ctx->leaf_at_max && n <= ctx->max_leaf) { /* as in build_rec */
        small_write(ctx, st, mem, n, pos);
        node->index = (uint32_t)pos;
        node->count = (uint32_t)n;
        return;
    }
    bool active[3], any = false;
    for (int a = 0; a < 3; a++) {
        active[a] = st->cen[a][ord[a][0]] < st->cen[a][ord[a][n - 1]];
        any |= active[a];
    }
    if (n > 1 && (!any || level >= ISECT_BVH_SAH_LEVELS)) {
        /* coincident centroids, or too deep: the general path (median splits) */
        small_write(ctx, st, mem, n, pos);
        bbox cb;
        v4 clo = pinf, chi = ninf;
        for (size_t i = 0; i < n; i++) {
            clo = v4_min(clo, st->c[mem[i]]);
            chi = v4_max(chi, st->c[mem[i]]);
        }
        v4_to_box(clo, chi, &cb);
        build_rec(ctx, t, bins, node, pos, pos + n, &nb, &cb, level);
        return;
    }
    best_split best = {-1, 0, INFINITY};
    if (n > 1) {
        /* the best split is the least (cost, imbalance, axis, plane): the
         * more balanced split on equal costs, then the lower axis and
         * plane.  The costs are non-negative finite floats, so their bits
         * order like their values, and the whole comparison is one of
         * 64-bit keys (no branch per candidate) */
        uint64_t best_key = UINT64_MAX;
        for (int a = 0; a < 3; a++) {
            if (!active[a])
                continue;
            float cost[SMALL_EXACT];
            small_costs(st, ord[a], n, cost);
            for (size_t k = 1; k < n; k++) {
                uint32_t bits;
                memcpy(&bits, &cost[k - 1], sizeof bits);
                const uint64_t imb = 2 * k > n ? 2 * k - n : n - 2 * k;
                const uint64_t key = (uint64_t)bits << 32 | imb << 16 | (uint64_t)a << 8 | k;
                best_key = key < best_key ? key : best_key;
            }
        }
        if (best_key != UINT64_MAX) { /* always: some axis is active */
            const uint32_t bits = (uint32_t)(best_key >> 32);
            float best_cost;
            memcpy(&best_cost, &bits, sizeof best_cost);
            best.axis = (int)((best_key >> 8) & 0xFF);
            best.plane = (unsigned)(best_key & 0xFF);
            best.cost = best_cost;
        }
    }
    bool leaf = best.axis < 0;
    if (!leaf && n <= ctx->max_leaf) {
        /* leaf if it is no more expensive than the best split */
        const double area = box_area(&nb);
        double leaf_cost = SAH_ISECT * (double)n;
        double split_cost = area > 0.0 ? SAH_TRAV + SAH_ISECT * 2.0 * best.cost / area : SAH_TRAV + leaf_cost;
        leaf = leaf_cost <= split_cost;
    }
    uint32_t slot = 0;
    isect_bvh_node *pair = NULL;
    if (!leaf && !task_pair(ctx, t, &slot, &pair)) {
        t->overflow = true; /* cannot happen: a subtree of m prims has at most m - 1 interior nodes */
        leaf = true;
    }
    if (leaf) {
        /* n > max_leaf cannot get here: n > 1 has a split (an active axis) */
        small_write(ctx, st, mem, n, pos);
        node->index = (uint32_t)pos;
        node->count = (uint32_t)n;
        return;
    }
    /* the children: prefix and suffix of the order on the split axis, and
     * the other axes' orders filtered by side */
    const size_t k = best.plane;
    const uint8_t *split_ord = ord[best.axis];
    uint8_t right[SMALL_EXACT];
    for (size_t i = 0; i < n; i++)
        right[split_ord[i]] = i >= k;
    uint8_t lord[3][SMALL_EXACT], rord[3][SMALL_EXACT];
    uint8_t lmem[SMALL_EXACT], rmem[SMALL_EXACT];
    memcpy(lmem, split_ord, k);
    memcpy(rmem, split_ord + k, n - k);
    for (int a = 0; a < 3; a++) {
        /* without branches (the side is unpredictable): each id is written
         * to both lists, only its side's count advances (nl, nr < n) */
        size_t nl = 0, nr = 0;
        for (size_t i = 0; i < n; i++) {
            const uint8_t id = ord[a][i];
            const size_t r = right[id];
            lord[a][nl] = id;
            rord[a][nr] = id;
            nl += 1 - r;
            nr += r;
        }
    }
    node->index = slot; /* global, compacted later */
    node->count = 0;
    small_rec(ctx, t, bins, st, &pair[0], lord, lmem, k, pos, level + 1);
    small_rec(ctx, t, bins, st, &pair[1], rord, rmem, n - k, pos + k, level + 1);
}

/* The stable order of the finite keys c[0..n) (n <= SMALL_EXACT; c[n..]
 * is +inf): the rank of key i is the number of smaller keys plus the
 * number of equal ones before it.  Branch-free, unlike an insertion sort
 * on random keys, and the same order. */
static void small_sort(const float c[SMALL_EXACT], size_t n, uint8_t *o)
{
#if defined(__SSE2__)
    const __m128i step = _mm_set1_epi32(4);
    for (size_t i = 0; i < n; i++) {
        const __m128 ci = _mm_set1_ps(c[i]);
        const __m128i ii = _mm_set1_epi32((int)i);
        __m128i j = _mm_setr_epi32(0, 1, 2, 3), rank = _mm_setzero_si128();
        for (size_t q = 0; q < n; q += 4) {
            const __m128 cj = _mm_loadu_ps(c + q);
            const __m128 before = _mm_or_ps(_mm_cmplt_ps(cj, ci),
                                            _mm_and_ps(_mm_cmpeq_ps(cj, ci), _mm_castsi128_ps(_mm_cmplt_epi32(j, ii))));
            rank = _mm_sub_epi32(rank, _mm_castps_si128(before)); /* a true lane is -1 */
            j = _mm_add_epi32(j, step);
        }
        rank = _mm_add_epi32(rank, _mm_shuffle_epi32(rank, _MM_SHUFFLE(1, 0, 3, 2)));
        rank = _mm_add_epi32(rank, _mm_shuffle_epi32(rank, _MM_SHUFFLE(2, 3, 0, 1)));
        o[_mm_cvtsi128_si32(rank)] = (uint8_t)i;
    }
#else
    for (size_t i = 0; i < n; i++) {
        size_t rank = 0;
        for (size_t j = 0; j < n; j++)
            rank += c[j] < c[i] || (c[j] == c[i] && j < i);
        o[rank] = (uint8_t)i;
    }
#endif
}

/* Build the subtree of refs[begin, end) (2..SMALL_EXACT references) into *node. */
static void small_build(const build_ctx *ctx, job *t, binset *bins, isect_bvh_node *node, size_t begin,
                        size_t end, bool clamp, unsigned level)
{
    small_tree st;
    const size_t n = end - begin;
    memcpy(st.ref, &ctx->refs[begin], n * sizeof *st.ref);
    uint8_t ord[3][SMALL_EXACT], mem[SMALL_EXACT];
    for (size_t i = 0; i < n; i++) {
        st.lo[i] = v4_load3(st.ref[i].lo);
        st.hi[i] = v4_load3(st.ref[i].hi);
        st.c[i] = centroid_of(st.lo[i], st.hi[i], clamp);
        float c[4];
        v4_store(c, st.c[i]);
        for (int a = 0; a < 3; a++)
            st.cen[a][i] = c[a];
    }
    /* the whole array, n or not: with the bound n, gcc's loop copies made
     * -Wstringop-overflow warn about mem[16] in a build without SSE2 */
    for (size_t i = 0; i < SMALL_EXACT; i++)
        mem[i] = (uint8_t)i;
    for (int a = 0; a < 3; a++) {
        for (size_t i = n; i < SMALL_EXACT; i++)
            st.cen[a][i] = INFINITY; /* padding for small_sort (the centroids are finite) */
        small_sort(st.cen[a], n, ord[a]);
    }
    small_rec(ctx, t, bins, &st, node, ord, mem, n, begin, level);
}

/* Serial subtree build of task t; *node is the node of [begin, end)
 * (t->root or one of t->out), which gets box nb. */
static void build_rec(const build_ctx *ctx, job *t, binset *bins, isect_bvh_node *node, size_t begin,
                      size_t end, const bbox *nb, const bbox *cb, unsigned level)
{
    const size_t n = end - begin;
    if (ctx->leaf_at_max && n <= ctx->max_leaf) {
        /* The collapse merges subtrees of up to 16 primitives into the
         * 8-lane blocks of one wide leaf; opening a node this small into
         * separate wide children seldom pays.  Leaves here: 40% fewer
         * binary nodes on a dragon and a 6-22% faster build, for trace
         * speed within about 1% (BENCHMARKS.md, "Build time").  Not for
         * HIGH, whose point is trace speed (Sponza primary rays -5%). */
        set_box(node, nb);
        node->index = (uint32_t)begin;
        node->count = (uint32_t)n;
        return;
    }
    if (n >= 2 && n <= SMALL_EXACT && level < ISECT_BVH_SAH_LEVELS) {
        /* the exact small path: moderate extents (areas in float) and some centroid extent */
        bool in_float = true, clamp = false, any = false;
        for (int k = 0; k < 3; k++) {
            in_float &= nb->hi[k] - nb->lo[k] <= FLOAT_AREA_MAX;
            clamp |= !(nb->lo[k] >= -0.5f * FLT_MAX && nb->hi[k] <= 0.5f * FLT_MAX);
            any |= cb->hi[k] > cb->lo[k];
        }
        if (in_float && any) {
            small_build(ctx, t, bins, node, begin, end, clamp, level);
            return;
        }
    }
    set_box(node, nb);
    split sp = do_split(ctx, bins, begin, end, nb, cb, level, false, 0);
    uint32_t slot = 0;
    isect_bvh_node *pair = NULL;
    if (!sp.leaf && !task_pair(ctx, t, &slot, &pair)) {
        t->overflow = true; /* cannot happen: a subtree of m prims has at most m - 1 interior nodes */
        sp.leaf = true;
    }
    if (sp.leaf) {
        node->index = (uint32_t)begin;
        node->count = (uint32_t)(end - begin);
        return;
    }
    node->index = slot; /* global, compacted later */
    node->count = 0;
    build_rec(ctx, t, bins, &pair[0], begin, sp.mid, &sp.lb, &sp.lc, level + 1);
    build_rec(ctx, t, bins, &pair[1], sp.mid, end, &sp.rb, &sp.rc, level + 1);
}

typedef struct list_job {
    const build_ctx *ctx;
    job *jobs;
} list_job;

/* Tasks allocate nothing (the scene's allocator need not be thread-safe):
 * each writes into the node range reserved for it in the calling thread,
 * and its bins live on the worker's stack (~14 KB). */
static void task_range(void *p, size_t begin, size_t end)
{
    list_job *lj = p;
    binset bins;
    for (size_t i = begin; i < end; i++) {
        job *t = &lj->jobs[i];
        build_rec(lj->ctx, t, &bins, &t->root, t->begin, t->end, &t->nb, &t->cb, t->level);
        if (lj->ctx->pool && t->cap)
            lj->ctx->pool->fill[t->chunk] = t->used;
    }
}

/* a top round with at least as many nodes as threads: each node split by one thread */
static void round_range(void *p, size_t begin, size_t end)
{
    list_job *lj = p;
    binset bins;
    for (size_t i = begin; i < end; i++) {
        job *t = &lj->jobs[i];
        t->sp = do_split(lj->ctx, &bins, t->begin, t->end, &t->nb, &t->cb, t->level, false,
                         t->no_spatial ? 0 : t->max_refs);
    }
}

static int cmp_task_size(const void *pa, const void *pb)
{
    const job *a = pa, *b = pb;
    size_t na = a->end - a->begin, nb = b->end - b->begin;
    if (na != nb)
        return na > nb ? -1 : 1;
    return a->begin < b->begin ? -1 : (a->begin > b->begin);
}

/* One subtree on the calling thread, for another builder's use (see
 * bvh_build.h). */
size_t isect__bvh_sah_subtree(isect_prim_ref *refs, size_t n, const bbox *nb, const bbox *cb, unsigned max_leaf,
                              unsigned level, isect_bvh_node *root, isect_bvh_node *nodes, size_t node_base,
                              uint32_t ref_base)
{
    build_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.refs = refs;
    ctx.bins = DEFAULT_BINS;
    ctx.refs_per_bin = 1; /* HIGH's subtrees */
    ctx.max_leaf = max_leaf;
    ctx.threads = 1;
    ctx.task_max = n;
    job t;
    memset(&t, 0, sizeof t);
    t.out = nodes;
    t.base = node_base;
    t.cap = 2 * n; /* at most n - 1 interior nodes: 2 n - 2 children */
    binset bins;
    build_rec(&ctx, &t, &bins, root, 0, n, nb, cb, level);
    const size_t used = t.used;
    if (root->count)
        root->index += ref_base;
    for (size_t i = 0; i < used; i++)
        if (nodes[i].count)
            nodes[i].index += ref_base;
    return used;
}

/* ------------------------------------------------------------ root box */

typedef struct root_bounds_job {
    const isect_prim_ref *refs;
    size_t chunk;
    bbox *b, *c; /* per chunk */
} root_bounds_job;

static void root_bounds_range(void *p, size_t begin, size_t end)
{
    root_bounds_job *j = p;
    /* one chunk a call, except on one thread (the whole range at once) */
    for (size_t cb = begin; cb < end; cb += j->chunk) {
        const size_t ce = end - cb < j->chunk ? end : cb + j->chunk;
        fold f;
        fold_init(&f);
        fold_refs(&f, j->refs + cb, ce - cb);
        fold_out(&f, &j->b[cb / j->chunk], &j->c[cb / j->chunk]);
    }
}

/* the root's box and centroid box, on the threads (at most 64 chunks) */
static void root_bounds(const isect_prim_ref *refs, size_t count, unsigned threads, bbox *nb, bbox *cb)
{
    bbox b[64], c[64];
    size_t chunk = count / 64 + 1;
    if (chunk < 16384)
        chunk = 16384;
    root_bounds_job j = {refs, chunk, b, c};
    isect__parallel_for(count, chunk, threads, root_bounds_range, &j);
    box_empty(nb);
    box_empty(cb);
    for (size_t k = 0; k * chunk < count; k++) {
        box_union(nb, &b[k]);
        box_union(cb, &c[k]);
    }
}

/* ---------------------------------------------------------------- build */

/* The size of the nodes that try spatial splits (0: none): DEFAULT with a
 * budget, a scene with triangles; ISECT_SPATIAL_TOP_MIN in the environment
 * (a decimal count, 0 for none) replaces it for tests and benchmarks. */
static size_t spatial_min_of(const isect_scene *s, size_t count, size_t max_refs, bool *all_triangles)
{
    bool any = false, all = true;
    for (size_t g = 0; g < s->geom_count; g++) {
        const bool tri = s->geoms[g].kind == ISECT_GEOM_TRIANGLES;
        any |= tri;
        all &= tri;
    }
    *all_triangles = all;
    if (max_refs <= count || !any)
        return 0;
    size_t m;
    if (isect__env_size("ISECT_SPATIAL_TOP_MIN", &m))
        return m;
    m = count / 8 < SPATIAL_TOP_MIN ? count / 8 : SPATIAL_TOP_MIN;
    return m < SPATIAL_FLOOR ? SPATIAL_FLOOR : m;
}

isect_status isect__bvh_build_sah(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                  size_t count, size_t refs_cap, size_t max_refs,
                                  const isect_build_options *options, bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    build_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    ctx.alloc = alloc;
    ctx.refs = refs;
    ctx.max_leaf = bvh->max_leaf;
    ctx.leaf_at_max = !leaf_copies && options->quality != ISECT_BUILD_HIGH;
    ctx.threads = isect__resolve_threads(options->threads);
    ctx.bins = options->quality == ISECT_BUILD_HIGH ? HIGH_BINS : DEFAULT_BINS;
    ctx.refs_per_bin = options->quality == ISECT_BUILD_HIGH ? 1 : 4;
    if (ctx.threads > 1) {
        size_t per = count / (16 * (size_t)ctx.threads);
        ctx.task_max = per > TASK_MIN ? per : TASK_MIN;
    } else {
        ctx.task_max = count;
    }
    ctx.s = s;
    ctx.spatial_min = spatial_min_of(s, count, max_refs, &ctx.all_triangles);
    spatial_mem smem;
    isect__spatial_mem_init(&smem, refs_cap, max_refs);
    size_t used = count; /* references in ctx.refs (spatial splits add some) */

    job_list frontier = {0}, next = {0}, tasks = {0};
    binset *bins = NULL;
    isect_bvh_node *top = NULL, *nodes = NULL;
    isect_bvh_prim *prims = NULL;
    size_t top_used = 2, top_cap = 64;
    bool ok = true;
    if (count > ctx.task_max || ctx.spatial_min) {
        bins = isect__alloc(alloc, sizeof *bins);
        ok = bins != NULL;
        if (ok && count >= PAR_BIN_MIN && ctx.threads > 1) {
            ctx.par_bins = isect__alloc_array(alloc, par_bin_max_chunks(ctx.threads), sizeof *ctx.par_bins);
            ok = ctx.par_bins != NULL;
            if (ok && ctx.spatial_min) {
                ctx.par_sbins = isect__alloc_array(alloc, par_bin_max_chunks(ctx.threads), sizeof *ctx.par_sbins);
                ok = ctx.par_sbins != NULL;
            }
        }
    }
    if (ok) {
        top = isect__alloc_array(alloc, top_cap, sizeof *top);
        ok = top != NULL;
    }
    if (ok) {
        memset(top, 0, 2 * sizeof *top);
        job root;
        memset(&root, 0, sizeof root);
        root.end = count;
        root.level = 1;
        root.max_refs = max_refs;
        root_bounds(refs, count, ctx.threads, &root.nb, &root.cb);
        ok = list_push(alloc, &frontier, &root);
    }

    /* the top, one level a round; subtrees of at most task_max prims become tasks */
    while (ok && frontier.n) {
        size_t big = 0;
        for (size_t i = 0; ok && i < frontier.n; i++) {
            job *j = &frontier.v[i];
            set_box(&top[j->slot], &j->nb);
            const size_t n = j->end - j->begin;
            if (n <= ctx.task_max && !(ctx.spatial_min && n >= ctx.spatial_min))
                ok = list_push(alloc, &tasks, j);
            else
                frontier.v[big++] = *j;
        }
        frontier.n = big;
        if (!ok || !big)
            break;
        if (big < ctx.threads) {
            for (size_t i = 0; i < big; i++) {
                job *j = &frontier.v[i];
                j->sp = do_split(&ctx, bins, j->begin, j->end, &j->nb, &j->cb, j->level, true,
                                 j->no_spatial ? 0 : j->max_refs);
            }
        } else {
            list_job lj = {&ctx, frontier.v};
            isect__parallel_for(big, 1, ctx.threads, round_range, &lj);
        }
        if (ctx.spatial_min)
            ok = isect__apply_spatial(&ctx, frontier.v, big, &tasks, top, top_used, &used, &smem);
        next.n = 0;
        for (size_t i = 0; ok && i < big; i++) {
            const job *j = &frontier.v[i];
            isect_bvh_node *node = &top[j->slot];
            if (j->sp.leaf) {
                node->index = (uint32_t)j->begin;
                node->count = (uint32_t)(j->end - j->begin);
                continue;
            }
            uint32_t pair = isect__bvh_node_pair(alloc, &top, &top_used, &top_cap);
            if (!pair) {
                ok = false;
                break;
            }
            memset(&top[pair], 0, 2 * sizeof *top);
            node = &top[j->slot];
            node->index = pair;
            node->count = 0;
            /* the budget's headroom shared in proportion to the children's sizes */
            const size_t nl = j->sp.mid - j->begin, nr = j->end - j->sp.mid, room = j->max_refs - (nl + nr);
            size_t cap_l = nl + (size_t)((double)room * (double)nl / (double)(nl + nr));
            if (cap_l > j->max_refs - nr)
                cap_l = j->max_refs - nr;
            job c;
            memset(&c, 0, sizeof c);
            c.level = j->level + 1;
            c.slot = pair;
            c.begin = j->begin;
            c.end = j->sp.mid;
            c.nb = j->sp.lb;
            c.cb = j->sp.lc;
            c.max_refs = cap_l;
            c.no_spatial = j->no_spatial || j->sp.spatial_poor;
            ok = list_push(alloc, &next, &c);
            c.slot = pair + 1;
            c.begin = j->sp.mid;
            c.end = j->end;
            c.nb = j->sp.rb;
            c.cb = j->sp.rc;
            c.max_refs = j->max_refs - cap_l;
            ok = ok && list_push(alloc, &next, &c);
        }
        job_list t = frontier;
        frontier = next;
        next = t;
    }
    isect__free(alloc, bins);
    isect__free(alloc, ctx.par_bins);
    isect__free(alloc, ctx.par_sbins);
    isect__spatial_mem_free(alloc, &smem);
    isect__free(alloc, frontier.v);
    isect__free(alloc, next.v);

    /* one node array: the top nodes, then the tasks' pairs (at most
     * 2 m - 2 slots for a task of m references: at most m - 1 interior
     * nodes), largest task first; on several threads in chunks (node_pool) */
    size_t total = top_used, chunks = 0;
    node_pool pool;
    memset(&pool, 0, sizeof pool);
    if (ok) {
        qsort(tasks.v, tasks.n, sizeof *tasks.v, cmp_task_size);
        for (size_t i = 0; i < tasks.n; i++) {
            const size_t slots = 2 * (tasks.v[i].end - tasks.v[i].begin) - 2;
            chunks += (slots + NODE_CHUNK - 1) / NODE_CHUNK;
        }
        total += chunks * NODE_CHUNK; /* >= the sum of the slots */
        nodes = isect__alloc_array(alloc, total, sizeof *nodes);
        prims = leaf_copies ? isect__alloc_array(alloc, used, sizeof *prims) : NULL;
        ok = nodes && (!leaf_copies || prims);
    }
    const bool chunked = ctx.threads > 1 && tasks.n > 1;
    size_t end = top_used; /* the end of the nodes, once compacted */
    if (ok && chunked) {
        pool.fill = isect__alloc_array(alloc, chunks + 1, sizeof *pool.fill);
        ok = pool.fill != NULL;
    }
    if (ok && !chunked) {
        /* one after the other: each task's nodes right after the last
         * one's, so the array is written as one prefix */
        list_job lj = {&ctx, tasks.v};
        size_t at = top_used;
        for (size_t i = 0; i < tasks.n; i++) {
            job *t = &tasks.v[i];
            t->base = at;
            t->out = nodes + at;
            t->used = 0;
            t->cap = total - at;
            task_range(&lj, i, i + 1);
            at += t->used;
            ok &= !t->overflow;
        }
        end = at;
    } else if (ok) {
        /* the pool's chunks are taken in order, and at least the first
         * 2 used / max_leaf slots (a lower bound on the nodes of a tree
         * with leaves of at most max_leaf) will be written */
        const size_t low = 2 * used / ctx.max_leaf;
        isect__prefault(nodes + top_used, (low < chunks * NODE_CHUNK ? low : chunks * NODE_CHUNK) * sizeof *nodes,
                        ctx.threads);
        pool.nodes = nodes;
        pool.first = top_used;
        pool.count = chunks;
        atomic_init(&pool.next, 0);
        for (size_t c = 0; c < chunks; c++)
            pool.fill[c] = NODE_CHUNK;
        for (size_t i = 0; i < tasks.n; i++)
            tasks.v[i].used = tasks.v[i].cap = 0; /* no chunk yet */
        ctx.pool = &pool;
        list_job lj = {&ctx, tasks.v};
        isect__parallel_for(tasks.n, 1, ctx.threads, task_range, &lj);
        ctx.pool = NULL;
        for (size_t i = 0; i < tasks.n; i++)
            ok &= !tasks.v[i].overflow;
    }
    if (!ok) {
        isect__free(alloc, pool.fill);
        isect__free(alloc, nodes);
        isect__free(alloc, prims);
        isect__free(alloc, top);
        isect__free(alloc, tasks.v);
        isect__free(alloc, ctx.refs);
        isect__free(alloc, bvh);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }

    memcpy(nodes, top, top_used * sizeof *nodes);
    isect__free(alloc, top);
    if (chunked) {
        /* compact: each chunk taken moves down behind the ones before it
         * (dst <= src, so an ascending copy is safe), its child indices
         * with them; pool.fill becomes each chunk's shift first (a child's
         * chunk comes after its parent's, so every shift is needed before
         * its chunk is reached) */
        size_t taken = atomic_load_explicit(&pool.next, memory_order_relaxed);
        taken = taken < chunks ? taken : chunks; /* (more only after an overflow) */
        size_t *shift = pool.fill, gap = 0;
        for (size_t c = 0; c < taken; c++) {
            const size_t f = shift[c];
            shift[c] = gap;
            gap += NODE_CHUNK - f;
        }
        shift[taken] = gap;
        for (size_t c = 0; c < taken; c++) {
            const size_t src = top_used + c * NODE_CHUNK, m = NODE_CHUNK - (shift[c + 1] - shift[c]);
            for (size_t l = 0; l < m; l++) {
                isect_bvh_node nd = nodes[src + l];
                if (!nd.count)
                    nd.index = pool_remap(shift, top_used, nd.index);
                nodes[end + l] = nd;
            }
            end += m;
        }
        for (size_t i = 0; i < tasks.n; i++) {
            isect_bvh_node root = tasks.v[i].root;
            if (!root.count)
                root.index = pool_remap(shift, top_used, root.index);
            nodes[tasks.v[i].slot] = root;
        }
        isect__free(alloc, pool.fill);
    } else {
        for (size_t i = 0; i < tasks.n; i++)
            nodes[tasks.v[i].slot] = tasks.v[i].root;
    }
    isect__free(alloc, tasks.v);
    return isect__bvh_finish(s, bvh, ctx.refs, used, nodes, end, prims, ctx.threads);
}
