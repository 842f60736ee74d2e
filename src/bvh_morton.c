/*
 * bvh_morton.c — the binary BVH builder for the FAST quality.
 */
#include "bvh_build.h"

#include <stdlib.h>

/*
 * The FAST quality: a linear BVH (Lauterbach et al. 2009, "Fast BVH
 * Construction on GPUs"; Karras 2012 for the radix-tree view).  The
 * centroids are quantised to a 1024^3 grid of the centroid bounds and
 * ordered along the Morton curve (30-bit codes); a node of the sorted range
 * [begin, end) splits where the highest bit in which its first and last
 * codes differ changes (a binary search), or in the middle when the codes
 * are equal.  No SAH: the tree is a little worse to traverse, and much
 * quicker to build, for per-frame rebuilds.  Depth is at most 30 bit splits
 * plus log2(n) middle splits, within the 64 levels of ISECT_BVH_MAX_DEPTH.
 *
 * Every step runs on the threads, and the result does not depend on how
 * many there are:
 *   - the centroid bounds, then the codes with a histogram of their top 10
 *     bits, per chunk of references (a fixed chunking, whatever the thread
 *     count);
 *   - a stable scatter by those top bits (per-chunk offsets) into scratch
 *     arrays, then each of the 1024 buckets sorted on its own by the low 20
 *     bits back into the references' array (three stable LSD passes of 7,
 *     7 and 6 bits, or insertion sort for a short bucket): the order of a
 *     stable sort of the whole array by code;
 *   - the top of the tree split by the calling thread down to ranges of at
 *     most task_max references, which are independent tasks, each writing
 *     into its own reserved range of the node array (compacted after), as
 *     in bvh_sah.c; the top nodes' boxes are then unions of their children's.
 */

#define TOP_BITS 10
#define BUCKETS (1u << TOP_BITS)
#define LOW_BITS 20
/* references per chunk of the parallel passes (at most MAX_CHUNKS chunks) */
#define CHUNK_MIN ((size_t)16384)
#define MAX_CHUNKS 64
/* buckets this short are insertion-sorted */
#define SHORT_BUCKET 64
/* subtrees at most this big (and the whole tree when single-threaded) are one task */
#define TASK_MIN ((size_t)4096)
/* top[slot].count of a subtree task's root, until the tasks have run */
#define TASK_MARK UINT32_MAX

static uint32_t spread_bits10(uint32_t x)
{
    x &= 0x3FF;
    x = (x | (x << 16)) & 0x030000FF;
    x = (x | (x << 8)) & 0x0300F00F;
    x = (x | (x << 4)) & 0x030C30C3;
    x = (x | (x << 2)) & 0x09249249;
    return x;
}

/* ------------------------------------------------------------- sorting */

typedef struct sort_ctx {
    isect_prim_ref *refs, *tmp_refs; /* tmp_refs: one block with codes, tmp_codes and hist */
    uint32_t *codes, *tmp_codes;
    size_t n, chunk, chunks;
    bbox *cbox;          /* per chunk: centroid bounds */
    float lo[3], scale[3];
    size_t *hist;        /* per chunk: BUCKETS counts, then offsets */
    size_t bucket_start[BUCKETS + 1];
} sort_ctx;

static void chunk_range(const sort_ctx *c, size_t k, size_t *b, size_t *e)
{
    *b = k * c->chunk;
    *e = c->n - *b < c->chunk ? c->n : *b + c->chunk;
}

static void centroid_bounds_range(void *p, size_t first, size_t last)
{
    sort_ctx *c = p;
    for (size_t k = first; k < last; k++) {
        size_t b, e;
        chunk_range(c, k, &b, &e);
        bbox cb;
        box_empty(&cb);
        for (size_t i = b; i < e; i++) {
            float ce[3];
            ref_centroid(&c->refs[i], ce);
            box_grow(&cb, ce, ce);
        }
        c->cbox[k] = cb;
    }
}

static void codes_range(void *p, size_t first, size_t last)
{
    sort_ctx *c = p;
    for (size_t k = first; k < last; k++) {
        size_t b, e;
        chunk_range(c, k, &b, &e);
        size_t *h = c->hist + k * BUCKETS;
        memset(h, 0, BUCKETS * sizeof *h);
        for (size_t i = b; i < e; i++) {
            float ce[3];
            ref_centroid(&c->refs[i], ce);
            uint32_t q[3];
            for (int a = 0; a < 3; a++) {
                float f = (ce[a] - c->lo[a]) * c->scale[a];
                q[a] = f > 0.0f ? (f < 1023.0f ? (uint32_t)f : 1023u) : 0u; /* NaN -> 0 */
            }
            uint32_t code = (spread_bits10(q[0]) << 2) | (spread_bits10(q[1]) << 1) | spread_bits10(q[2]);
            c->codes[i] = code;
            h[code >> LOW_BITS]++;
        }
    }
}

static void scatter_range(void *p, size_t first, size_t last)
{
    sort_ctx *c = p;
    for (size_t k = first; k < last; k++) {
        size_t b, e;
        chunk_range(c, k, &b, &e);
        size_t *off = c->hist + k * BUCKETS;
        for (size_t i = b; i < e; i++) {
            size_t at = off[c->codes[i] >> LOW_BITS]++;
            c->tmp_codes[at] = c->codes[i];
            c->tmp_refs[at] = c->refs[i];
        }
    }
}

/* one stable counting pass on the `bits` bits at `shift` (<= 10), [b, e)
 * of src into dst */
static void lsd_pass(const uint32_t *src_c, const isect_prim_ref *src_r, uint32_t *dst_c, isect_prim_ref *dst_r,
                     size_t b, size_t e, int shift, int bits)
{
    const uint32_t mask = (1u << bits) - 1;
    uint32_t count[1024];
    memset(count, 0, ((size_t)1 << bits) * sizeof *count);
    for (size_t i = b; i < e; i++)
        count[(src_c[i] >> shift) & mask]++;
    uint32_t sum = 0;
    for (uint32_t k = 0; k <= mask; k++) {
        uint32_t t = count[k];
        count[k] = sum;
        sum += t;
    }
    for (size_t i = b; i < e; i++) {
        size_t at = b + count[(src_c[i] >> shift) & mask]++;
        dst_c[at] = src_c[i];
        dst_r[at] = src_r[i];
    }
}

/* sort each bucket (in tmp_*) by its low bits, stably, into the main arrays */
static void bucket_range(void *p, size_t first, size_t last)
{
    sort_ctx *c = p;
    for (size_t k = first; k < last; k++) {
        const size_t b = c->bucket_start[k], e = c->bucket_start[k + 1];
        if (e - b <= SHORT_BUCKET) {
            for (size_t i = b + 1; i < e; i++) {
                uint32_t code = c->tmp_codes[i];
                isect_prim_ref r = c->tmp_refs[i];
                size_t j = i;
                while (j > b && c->tmp_codes[j - 1] > code) {
                    c->tmp_codes[j] = c->tmp_codes[j - 1];
                    c->tmp_refs[j] = c->tmp_refs[j - 1];
                    j--;
                }
                c->tmp_codes[j] = code;
                c->tmp_refs[j] = r;
            }
            memcpy(&c->codes[b], &c->tmp_codes[b], (e - b) * sizeof *c->codes);
            memcpy(&c->refs[b], &c->tmp_refs[b], (e - b) * sizeof *c->refs);
            continue;
        }
        /* bits 0-6 into the main arrays' range, 7-13 back, 14-19 into the main arrays */
        lsd_pass(c->tmp_codes, c->tmp_refs, c->codes, c->refs, b, e, 0, 7);
        lsd_pass(c->codes, c->refs, c->tmp_codes, c->tmp_refs, b, e, 7, 7);
        lsd_pass(c->tmp_codes, c->tmp_refs, c->codes, c->refs, b, e, 14, 6);
    }
}

/* Sort the references by Morton code: afterwards c->refs and c->codes
 * hold them in order (c->tmp_refs, c->tmp_codes are scratch). */
static void morton_sort(sort_ctx *c, unsigned threads)
{
    isect__parallel_for(c->chunks, 1, threads, centroid_bounds_range, c);
    bbox cb;
    box_empty(&cb);
    for (size_t k = 0; k < c->chunks; k++)
        box_union(&cb, &c->cbox[k]);
    for (int a = 0; a < 3; a++) {
        float ext = cb.hi[a] - cb.lo[a];
        c->lo[a] = cb.lo[a];
        c->scale[a] = ext > 0.0f ? (float)(1023.0 / (double)ext) : 0.0f;
    }
    isect__parallel_for(c->chunks, 1, threads, codes_range, c);
    /* per chunk offsets of each bucket: bucket-major, chunk order within */
    size_t sum = 0;
    for (unsigned bk = 0; bk < BUCKETS; bk++) {
        c->bucket_start[bk] = sum;
        for (size_t k = 0; k < c->chunks; k++) {
            size_t *h = &c->hist[k * BUCKETS + bk];
            size_t t = *h;
            *h = sum;
            sum += t;
        }
    }
    c->bucket_start[BUCKETS] = sum;
    isect__parallel_for(c->chunks, 1, threads, scatter_range, c);
    isect__parallel_for(BUCKETS, 1, threads, bucket_range, c);
}

/* ---------------------------------------------------------------- tree */

/* the split of the sorted range [begin, end), end - begin >= 2 */
static size_t morton_mid(const uint32_t *codes, size_t begin, size_t end)
{
    uint32_t first = codes[begin], last = codes[end - 1];
    if (first == last)
        return begin + (end - begin) / 2;
    /* the first index whose code has the highest differing bit set */
    uint32_t bit = 1u << (31 - __builtin_clz(first ^ last));
    size_t lo = begin, hi = end - 1; /* codes[lo] lacks the bit, codes[hi] has it */
    while (hi - lo > 1) {
        size_t md = lo + (hi - lo) / 2;
        if (codes[md] & bit)
            hi = md;
        else
            lo = md;
    }
    return hi;
}

typedef struct mtask {
    uint32_t slot; /* its root's slot in the top nodes */
    size_t begin, end;
    isect_bvh_node root;
    isect_bvh_node *out; /* its child pairs, out[l - 2] for local slot l */
    size_t base;         /* global index of out[0] */
    size_t used;         /* local slots used (from 2) */
} mtask;

typedef struct tree_ctx {
    const isect_prim_ref *refs;
    const uint32_t *codes;
    unsigned max_leaf;
    size_t task_max;
    mtask *tasks;
    size_t task_count, task_cap;
    isect_bvh_node *top;
    size_t top_used, top_cap;
    const isect_allocator *alloc;
    bool oom;
} tree_ctx;

/* Build the subtree of [begin, end) of task t into *node; returns its box. */
static bbox morton_node(const tree_ctx *m, mtask *t, isect_bvh_node *node, size_t begin, size_t end)
{
    bbox b;
    if (end - begin <= m->max_leaf) {
        box_empty(&b);
        for (size_t i = begin; i < end; i++)
            box_grow(&b, m->refs[i].lo, m->refs[i].hi);
        set_box(node, &b);
        node->index = (uint32_t)begin;
        node->count = (uint32_t)(end - begin);
        return b;
    }
    size_t mid = morton_mid(m->codes, begin, end);
    /* both sides non-empty: at most end - begin - 1 interior nodes, within the reservation */
    const size_t l = t->used;
    t->used += 2;
    node->index = (uint32_t)(t->base + l - 2); /* global, compacted later */
    node->count = 0;
    b = morton_node(m, t, &t->out[l - 2], begin, mid);
    bbox r = morton_node(m, t, &t->out[l - 1], mid, end);
    box_union(&b, &r);
    set_box(node, &b);
    return b;
}

typedef struct task_job {
    const tree_ctx *m;
} task_job;

static void task_range(void *p, size_t first, size_t last)
{
    const tree_ctx *m = ((task_job *)p)->m;
    for (size_t i = first; i < last; i++) {
        mtask *t = &m->tasks[i];
        morton_node(m, t, &t->root, t->begin, t->end);
    }
}

/* index of a new child pair in the top nodes (even), or 0 when out of memory */
/* The top of the tree, split by the calling thread: ranges of at most
 * task_max references become tasks. */
static void morton_top(tree_ctx *m, uint32_t slot, size_t begin, size_t end)
{
    if (m->oom)
        return;
    if (end - begin <= m->task_max) {
        if (!isect__grow_array(m->alloc, (void **)&m->tasks, &m->task_cap, m->task_count, m->task_count + 1,
                               sizeof *m->tasks)) {
            m->oom = true;
            return;
        }
        mtask *t = &m->tasks[m->task_count++];
        memset(t, 0, sizeof *t);
        t->slot = slot;
        t->begin = begin;
        t->end = end;
        m->top[slot].count = TASK_MARK;
        return;
    }
    size_t mid = morton_mid(m->codes, begin, end);
    uint32_t pair = isect__bvh_node_pair(m->alloc, &m->top, &m->top_used, &m->top_cap);
    if (!pair) {
        m->oom = true;
        return;
    }
    m->top[slot].index = pair;
    m->top[slot].count = 0;
    morton_top(m, pair, begin, mid);
    morton_top(m, pair + 1, mid, end);
}

/* boxes of the top nodes from their children's (a task root: top[slot]
 * .index is its task's position) */
static bbox top_box(tree_ctx *m, uint32_t slot)
{
    isect_bvh_node *n = &m->top[slot];
    bbox b;
    if (n->count == TASK_MARK) {
        const isect_bvh_node *r = &m->tasks[n->index].root;
        memcpy(b.lo, r->lo, sizeof b.lo);
        memcpy(b.hi, r->hi, sizeof b.hi);
        return b;
    }
    const uint32_t l = n->index;
    b = top_box(m, l);
    bbox r = top_box(m, l + 1);
    box_union(&b, &r);
    set_box(&m->top[slot], &b);
    return b;
}

static int cmp_task_size(const void *pa, const void *pb)
{
    const mtask *a = pa, *b = pb;
    size_t na = a->end - a->begin, nb = b->end - b->begin;
    if (na != nb)
        return na > nb ? -1 : 1;
    return a->begin < b->begin ? -1 : (a->begin > b->begin);
}

isect_status isect__bvh_build_morton(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
                                     size_t count, unsigned threads, bool leaf_copies)
{
    static const char *fn = "isect_scene_commit";
    const isect_allocator *alloc = &s->alloc;
    sort_ctx *c = isect__alloc(alloc, sizeof *c);
    tree_ctx m;
    memset(&m, 0, sizeof m);
    isect_bvh_node *nodes = NULL;
    isect_bvh_prim *prims = NULL;
    bool ok = c != NULL;
    if (ok) {
        memset(c, 0, sizeof *c);
        c->refs = refs;
        c->n = count;
        c->chunk = count / MAX_CHUNKS + 1;
        if (c->chunk < CHUNK_MIN)
            c->chunk = CHUNK_MIN;
        c->chunks = (count + c->chunk - 1) / c->chunk;
        /* one block for the scratch references, both code arrays and the
         * histograms: big blocks get huge pages (alloc.c), and a first
         * touch of small pages is slow */
        size_t hist_bytes = c->chunks * BUCKETS * sizeof *c->hist, bytes;
        if (isect__mul_size(count, sizeof *c->tmp_refs + 2 * sizeof *c->codes, &bytes) &&
            bytes <= SIZE_MAX - hist_bytes)
            c->tmp_refs = isect__alloc(alloc, bytes + hist_bytes);
        if (c->tmp_refs) {
            c->codes = (uint32_t *)(c->tmp_refs + count);
            c->tmp_codes = c->codes + count;
            c->hist = (size_t *)(void *)(c->tmp_codes + count); /* 8-byte aligned: 40 count bytes before */
        }
        c->cbox = isect__alloc_array(alloc, c->chunks, sizeof *c->cbox);
        ok = c->tmp_refs && c->cbox;
    }
    if (ok) {
        morton_sort(c, threads);
        m.refs = refs;
        m.codes = c->codes;
        m.max_leaf = bvh->max_leaf;
        m.alloc = alloc;
        if (threads > 1) {
            size_t per = count / (16 * (size_t)threads);
            m.task_max = per > TASK_MIN ? per : TASK_MIN;
        } else {
            m.task_max = count;
        }
        m.top_cap = 64;
        m.top_used = 2;
        m.top = isect__alloc_array(alloc, m.top_cap, sizeof *m.top);
        ok = m.top != NULL;
    }
    if (ok) {
        memset(m.top, 0, 2 * sizeof *m.top);
        morton_top(&m, 0, 0, count);
        ok = !m.oom;
    }
    size_t total = m.top_used;
    if (ok) {
        /* each task's reserved range: 2 m - 2 slots, its pairs */
        qsort(m.tasks, m.task_count, sizeof *m.tasks, cmp_task_size);
        for (size_t i = 0; i < m.task_count; i++) {
            mtask *t = &m.tasks[i];
            m.top[t->slot].index = (uint32_t)i;
            t->base = total;
            t->used = 2;
            total += 2 * (t->end - t->begin) - 2;
        }
        nodes = isect__alloc_array(alloc, total, sizeof *nodes);
        prims = leaf_copies ? isect__alloc_array(alloc, count, sizeof *prims) : NULL;
        ok = nodes && (!leaf_copies || prims);
    }
    if (!ok) {
        if (c) {
            isect__free(alloc, c->tmp_refs); /* the block */
            isect__free(alloc, c->cbox);
        }
        isect__free(alloc, c);
        isect__free(alloc, refs);
        isect__free(alloc, m.top);
        isect__free(alloc, m.tasks);
        isect__free(alloc, nodes);
        isect__free(alloc, prims);
        isect__free(alloc, bvh);
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory building the BVH", fn);
    }
    for (size_t i = 0; i < m.task_count; i++)
        m.tasks[i].out = nodes + m.tasks[i].base;
    task_job tj = {&m};
    isect__parallel_for(m.task_count, 1, threads, task_range, &tj);
    top_box(&m, 0);

    /* compact, as in bvh_sah.c: the top nodes, then each task's used slots
     * moved down behind the previous ones (dst <= src), indices with them */
    memcpy(nodes, m.top, m.top_used * sizeof *nodes);
    memset(&nodes[1], 0, sizeof nodes[1]);
    size_t pos = m.top_used;
    for (size_t i = 0; i < m.task_count; i++) {
        const mtask *t = &m.tasks[i];
        const size_t delta = t->base - pos, used = t->used - 2;
        isect_bvh_node root = t->root;
        if (!root.count)
            root.index -= (uint32_t)delta;
        nodes[t->slot] = root;
        if (delta) {
            for (size_t l = 0; l < used; l++) {
                isect_bvh_node nd = nodes[t->base + l];
                if (!nd.count)
                    nd.index -= (uint32_t)delta;
                nodes[pos + l] = nd;
            }
        }
        pos += used;
    }
    isect__free(alloc, c->tmp_refs); /* the block: codes, scratch, histograms */
    isect__free(alloc, c->cbox);
    isect__free(alloc, c);
    isect__free(alloc, m.top);
    isect__free(alloc, m.tasks);
    return isect__bvh_finish(s, bvh, refs, count, nodes, pos, prims, threads);
}
