/*
 * bvh_morton.c — the binary BVH builder for the FAST quality.
 */
#include "bvh_build.h"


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

isect_status isect__bvh_build_morton(isect_scene *s, struct isect_bvh *bvh, isect_prim_ref *refs,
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
    isect__bvh_finish(s, bvh, refs, count, nodes, m.used, prims, threads);
    return ISECT_OK;
}
