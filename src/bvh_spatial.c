/*
 * bvh_spatial.c — spatial splits for the top levels of the binned builder
 * (bvh_sah.c, DEFAULT quality): the binning, the sweep and the split itself
 * (see bvh_spatial.h).  The idea is Stich, Friedrich, Dietrich, "Spatial
 * Splits in Bounding Volume Hierarchies" (HPG 2009); bvh_sbvh.c evaluates it
 * at every node in double for HIGH.  This one is for a build that must
 * stay as fast as Embree's default one: it bins in float, 4-wide, and
 * chops a triangle only on the axes where its box crosses a slab boundary,
 * each piece bounded the way Embree's spatial binning does it: the
 * triangle is cut at each boundary in turn, the part below it closing the
 * slab and the part above it (intersected with the reference's box)
 * carried on.  These boxes only estimate the split; the split itself clips
 * conservatively in double (isect__clip_box).
 */
#include "bvh_spatial.h"

#include <stddef.h>

/* an axis is cut only when the node is at least this fraction of its
 * longest extent along it (as bvh_sbvh.c) */
#define SPATIAL_MIN_EXTENT 0.25f

bool isect__spatial_setup(const isect_scene *s, bool all_triangles, const bbox *nb, isect_spatial_setup *ss)
{
    memset(ss, 0, sizeof *ss);
    ss->s = s;
    ss->all_triangles = all_triangles;
    float longest = 0.0f;
    for (int a = 0; a < 3; a++) {
        const float e = nb->hi[a] - nb->lo[a];
        longest = e > longest ? e : longest;
    }
    bool any = false;
    for (int a = 0; a < 3; a++) {
        const float e = nb->hi[a] - nb->lo[a];
        ss->lo[a] = nb->lo[a];
        ss->w[a] = e / (float)ISECT_SPATIAL_BINS;
        ss->inv[a] = (float)ISECT_SPATIAL_BINS / e;
        ss->active[a] = e > 0.0f && e >= SPATIAL_MIN_EXTENT * longest && isfinite(e) && ss->w[a] > 0.0f &&
                        isfinite(ss->inv[a]);
        if (!ss->active[a])
            ss->w[a] = ss->inv[a] = 0.0f;
        any |= ss->active[a];
    }
    return any;
}

void isect__spatial_bins_clear(isect_spatial_bins *b)
{
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    for (int a = 0; a < 3; a++)
        for (unsigned k = 0; k < ISECT_SPATIAL_BINS; k++) {
            b->bin[a][k].lo = pinf;
            b->bin[a][k].hi = ninf;
            b->bin[a][k].enter = b->bin[a][k].exit = 0;
        }
}

void isect__spatial_bins_merge(isect_spatial_bins *dst, const isect_spatial_bins *src)
{
    for (int a = 0; a < 3; a++)
        for (unsigned k = 0; k < ISECT_SPATIAL_BINS; k++) {
            isect_spatial_bin *d = &dst->bin[a][k];
            const isect_spatial_bin *q = &src->bin[a][k];
            d->lo = v4_min(d->lo, q->lo);
            d->hi = v4_max(d->hi, q->hi);
            d->enter += q->enter;
            d->exit += q->exit;
        }
}

static inline bool is_triangle(const isect_spatial_setup *ss, const isect_prim_ref *r)
{
    return ss->all_triangles || ss->s->geoms[r->geom_id].kind == ISECT_GEOM_TRIANGLES;
}

/* the slabs of lo and hi on every axis (the same computation for binning
 * and splitting, so their counts agree) */
static ALWAYS_INLINE void slabs_of(const isect_spatial_setup *ss, v4 lo, v4 hi, int32_t k0[4], int32_t k1[4])
{
    const v4 origin = v4_set3(ss->lo[0], ss->lo[1], ss->lo[2]);
    const v4 scale = v4_set3(ss->inv[0], ss->inv[1], ss->inv[2]);
    const v4 top = v4_set1((float)(ISECT_SPATIAL_BINS - 1));
    v4_trunc(bin_coord(lo, origin, scale, top), k0);
    v4_trunc(bin_coord(hi, origin, scale, top), k1);
}

/* the slab of a reference kept whole (not a triangle): its centroid's */
static ALWAYS_INLINE void centroid_slabs(const isect_spatial_setup *ss, v4 lo, v4 hi, int32_t k[4])
{
    const v4 origin = v4_set3(ss->lo[0], ss->lo[1], ss->lo[2]);
    const v4 scale = v4_set3(ss->inv[0], ss->inv[1], ss->inv[2]);
    const v4 top = v4_set1((float)(ISECT_SPATIAL_BINS - 1));
    v4_trunc(bin_coord(v4_centroid(lo, hi), origin, scale, top), k);
}

static ALWAYS_INLINE void grow_bin(isect_spatial_bin *b, v4 lo, v4 hi)
{
    b->lo = v4_min(b->lo, lo);
    b->hi = v4_max(b->hi, hi);
}

static ALWAYS_INLINE void grow(isect_spatial_bins *b, int a, int32_t k, v4 lo, v4 hi)
{
    grow_bin(&b->bin[a][k], lo, hi);
}

/* the bin at byte offset off (64 (16 a + k)) */
static ALWAYS_INLINE isect_spatial_bin *bin_at(isect_spatial_bins *b, uint32_t off)
{
    return (isect_spatial_bin *)((char *)b->bin + off);
}

/* The slabs of bin coordinates cl and ch (lanes already clamped) as byte
 * offsets of their bins, o[a] = 64 (16 a + k[a]); whether lanes 0-2 of the
 * two are equal. */
static ALWAYS_INLINE bool slab_offsets2(v4 cl, v4 ch, uint32_t ol[4], uint32_t oh[4])
{
    _Static_assert(sizeof(isect_spatial_bin) == 64 && ISECT_SPATIAL_BINS == 16, "offsets 64 (16 a + k)");
#if defined(__SSE2__)
    const __m128i il = v4_offsets_si(cl, 6, 1024), ih = v4_offsets_si(ch, 6, 1024);
    _mm_storeu_si128((__m128i *)ol, il);
    _mm_storeu_si128((__m128i *)oh, ih);
    return (_mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(il, ih))) & 7) == 7;
#else
    v4_offsets(cl, 6, 1024, ol);
    v4_offsets(ch, 6, 1024, oh);
    return ol[0] == oh[0] && ol[1] == oh[1] && ol[2] == oh[2];
#endif
}

/* The pieces of triangle v (corners; lane 3 zero) in slabs k0..k1 of axis
 * a, the reference's box [rlo, rhi] bounding them all. */
static void chop(const isect_spatial_setup *ss, int a, int32_t k0, int32_t k1, v4 rlo, v4 rhi, const v4 v[3],
                 const float x[3], isect_spatial_bins *b)
{
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    for (int32_t k = k0; k < k1; k++) {
        const float pos = ss->lo[a] + (float)(k + 1) * ss->w[a];
        v4 llo = pinf, lhi = ninf, ulo = pinf, uhi = ninf; /* below and above pos */
        for (int i = 0; i < 3; i++) {
            if (x[i] <= pos) {
                llo = v4_min(llo, v[i]);
                lhi = v4_max(lhi, v[i]);
            }
            if (x[i] >= pos) {
                ulo = v4_min(ulo, v[i]);
                uhi = v4_max(uhi, v[i]);
            }
        }
        for (int i = 0; i < 3; i++) {
            const int j = i == 2 ? 0 : i + 1;
            if ((x[i] < pos && x[j] > pos) || (x[i] > pos && x[j] < pos)) {
                const v4 t = v4_set1((pos - x[i]) / (x[j] - x[i]));
                const v4 c = v4_add(v[i], v4_mul(t, v4_sub(v[j], v[i])));
                llo = v4_min(llo, c);
                lhi = v4_max(lhi, c);
                ulo = v4_min(ulo, c);
                uhi = v4_max(uhi, c);
            }
        }
        llo = v4_max(llo, rlo);
        lhi = v4_min(lhi, rhi);
        if (v4_le3(llo, lhi))
            grow(b, a, k, llo, lhi);
        rlo = v4_max(ulo, rlo);
        rhi = v4_min(uhi, rhi);
        if (!v4_le3(rlo, rhi))
            return; /* nothing of the triangle is left above */
    }
    grow(b, a, k1, rlo, rhi);
}

/* Fetch triangle r's corners: v[c] (lane 3 zero) and x[a][c]. */
static ALWAYS_INLINE void fetch_corners(const isect_spatial_setup *ss, const isect_prim_ref *r, v4 v[3],
                                        float x[3][3])
{
    const isect_geometry *g = &ss->s->geoms[r->geom_id];
    const uint32_t *ix = isect__triangle(g, r->prim_id);
    for (int c = 0; c < 3; c++) {
        const float *p = isect__vertex(g, ix[c]);
        v[c] = v4_set3(p[0], p[1], p[2]);
        for (int d = 0; d < 3; d++)
            x[d][c] = p[d];
    }
}

/* A reference of a triangles-only scene that crosses a slab boundary on
 * some axis (o0, o1: slab_offsets2 of its box's ends); out of line, so
 * that the loop over the others (about four in five on Crytek Sponza's
 * top nodes) keeps its values in registers. */
static NOINLINE void bin_crossing(const isect_spatial_setup *ss, const isect_prim_ref *r, v4 lo, v4 hi,
                                  const uint32_t o0[4], const uint32_t o1[4], isect_spatial_bins *b)
{
    for (int a = 0; a < 3; a++) {
        bin_at(b, o0[a])->enter++;
        bin_at(b, o1[a])->exit++;
    }
    v4 v[3];
    float x[3][3];
    fetch_corners(ss, r, v, x);
    for (int a = 0; a < 3; a++) {
        if (o0[a] == o1[a])
            grow_bin(bin_at(b, o0[a]), lo, hi);
        else
            chop(ss, a, (int32_t)((o0[a] >> 6) & 15), (int32_t)((o1[a] >> 6) & 15), lo, hi, v, x[a], b);
    }
}

/* A scene of triangles only (the common case): every axis is binned
 * without asking whether it is active, an inactive one (inv = 0) always
 * landing in its slab 0, whose counts and box no sweep reads; so a
 * reference in one slab on every axis (most of them) takes no branch per
 * axis.  The same counts and boxes for the active axes as the general
 * loop below, which took about 200 instructions a reference on Crytek
 * Sponza's top nodes (callgrind), this one about 140.  The references
 * binned are refs[begin], refs[begin + step], ... before refs[end]; those
 * at first + k box_step grow the boxes too, the others are only counted
 * (box_step = step, first = begin: every one binned whole). */
static void spatial_bin_triangles(const isect_spatial_setup *ss, const isect_prim_ref *refs, size_t begin,
                                  size_t end, size_t step, size_t first, size_t box_step, isect_spatial_bins *b)
{
    const v4 origin = v4_set3(ss->lo[0], ss->lo[1], ss->lo[2]);
    const v4 scale = v4_set3(ss->inv[0], ss->inv[1], ss->inv[2]);
    const v4 top = v4_set1((float)(ISECT_SPATIAL_BINS - 1));
    /* the next reference whose box is binned: first + k box_step >= begin */
    size_t next = begin <= first ? first : first + (begin - first + box_step - 1) / box_step * box_step;
    for (size_t i = begin; i < end; i += step) {
        const isect_prim_ref *r = &refs[i];
        const v4 lo = v4_load3(r->lo), hi = v4_load3(r->hi);
        uint32_t o0[4], o1[4];
        const bool one_slab =
            slab_offsets2(bin_coord(lo, origin, scale, top), bin_coord(hi, origin, scale, top), o0, o1);
        if (i != next) { /* counted only */
            for (int a = 0; a < 3; a++) {
                bin_at(b, o0[a])->enter++;
                bin_at(b, o1[a])->exit++;
            }
            continue;
        }
        next += box_step;
        if (one_slab) {
            for (int a = 0; a < 3; a++) {
                isect_spatial_bin *q = bin_at(b, o0[a]);
                q->enter++;
                q->exit++;
                grow_bin(q, lo, hi);
            }
            continue;
        }
        bin_crossing(ss, r, lo, hi, o0, o1, b);
    }
}

/*
 * isect__spatial_bin_sampled: every reference counted, but only every
 * box_step-th (those at first + k box_step) growing the slabs' boxes: the
 * pieces, most of the binning's cost, from a quarter of a big node's
 * references, the counts (the children's sizes, which bound the split's
 * references) exact.  On Crytek Sponza's top nodes a quarter chose every
 * spatial split the full binning chose (an eighth missed one of 13, 4096
 * references up to 4 of 13).
 */
void isect__spatial_bin_sampled(const isect_spatial_setup *ss, const isect_prim_ref *refs, size_t begin, size_t end,
                                size_t first, size_t box_step, isect_spatial_bins *b)
{
    if (ss->all_triangles)
        spatial_bin_triangles(ss, refs, begin, end, 1, first, box_step, b);
    else
        isect__spatial_bin(ss, refs, begin, end, 1, b);
}

void isect__spatial_bin(const isect_spatial_setup *ss, const isect_prim_ref *refs, size_t begin, size_t end,
                        size_t step, isect_spatial_bins *b)
{
    if (ss->all_triangles) {
        spatial_bin_triangles(ss, refs, begin, end, step, begin, step, b); /* every box */
        return;
    }
    for (size_t i = begin; i < end; i += step) {
        const isect_prim_ref *r = &refs[i];
        const v4 lo = v4_load3(r->lo), hi = v4_load3(r->hi);
        if (!is_triangle(ss, r)) {
            int32_t k[4];
            centroid_slabs(ss, lo, hi, k);
            for (int a = 0; a < 3; a++)
                if (ss->active[a]) {
                    grow(b, a, k[a], lo, hi);
                    b->bin[a][k[a]].enter++;
                    b->bin[a][k[a]].exit++;
                }
            continue;
        }
        int32_t k0[4], k1[4];
        slabs_of(ss, lo, hi, k0, k1);
        bool fetched = false;
        v4 v[3];
        float x[3][3]; /* x[a][i]: corner i's coordinate a */
        for (int a = 0; a < 3; a++) {
            if (!ss->active[a])
                continue;
            b->bin[a][k0[a]].enter++;
            b->bin[a][k1[a]].exit++;
            if (k0[a] == k1[a]) {
                grow(b, a, k0[a], lo, hi);
                continue;
            }
            if (!fetched) {
                fetch_corners(ss, r, v, x);
                fetched = true;
            }
            chop(ss, a, k0[a], k1[a], lo, hi, v, x[a], b);
        }
    }
}

static double half_area(v4 lo, v4 hi)
{
    bbox b;
    v4_to_box(lo, hi, &b);
    return 0.5 * box_area(&b);
}

isect_spatial_split isect__spatial_sweep(const isect_spatial_setup *ss, const isect_spatial_bins *b)
{
    isect_spatial_split best;
    memset(&best, 0, sizeof best);
    best.axis = -1;
    best.cost = INFINITY;
    const v4 pinf = v4_set1(INFINITY), ninf = v4_set1(-INFINITY);
    for (int a = 0; a < 3; a++) {
        if (!ss->active[a])
            continue;
        v4 rlo[ISECT_SPATIAL_BINS], rhi[ISECT_SPATIAL_BINS];
        size_t rcnt[ISECT_SPATIAL_BINS];
        double rcost[ISECT_SPATIAL_BINS];
        v4 lo = pinf, hi = ninf;
        size_t cnt = 0;
        for (unsigned p = ISECT_SPATIAL_BINS - 1; p >= 1; p--) {
            lo = v4_min(lo, b->bin[a][p].lo);
            hi = v4_max(hi, b->bin[a][p].hi);
            cnt += b->bin[a][p].exit;
            rlo[p] = lo, rhi[p] = hi, rcnt[p] = cnt;
            /* (a side with references but no boxed one: not a plane to take) */
            rcost[p] = !cnt ? 0.0 : v4_le3(lo, hi) ? half_area(lo, hi) * (double)cnt : INFINITY;
        }
        lo = pinf, hi = ninf;
        cnt = 0;
        for (unsigned p = 1; p < ISECT_SPATIAL_BINS; p++) {
            lo = v4_min(lo, b->bin[a][p - 1].lo);
            hi = v4_max(hi, b->bin[a][p - 1].hi);
            cnt += b->bin[a][p - 1].enter;
            if (!cnt || !rcnt[p] || !v4_le3(lo, hi))
                continue;
            const double c = half_area(lo, hi) * (double)cnt + rcost[p];
            if (c < best.cost) {
                best.cost = c;
                best.axis = a;
                best.plane = p;
                v4_to_box(lo, hi, &best.lb);
                v4_to_box(rlo[p], rhi[p], &best.rb);
                best.nl = cnt;
                best.nr = rcnt[p];
            }
        }
    }
    return best;
}

/* the slab a reference enters (its box's low end; a primitive kept whole:
 * its centroid's) and the one it leaves from, on axis a */
static ALWAYS_INLINE void enter_leave(const isect_spatial_setup *ss, int a, const isect_prim_ref *x, int32_t *k0,
                                      int32_t *k1)
{
    const v4 lo = v4_load3(x->lo), hi = v4_load3(x->hi);
    int32_t e[4], l[4];
    if (is_triangle(ss, x)) {
        slabs_of(ss, lo, hi, e, l);
    } else {
        centroid_slabs(ss, lo, hi, e);
        l[a] = e[a];
    }
    *k0 = e[a];
    *k1 = l[a];
}

/* Reorder refs[0, n) so that those with (enters ? k0 : k1) < p come first
 * (a branch-free Lomuto pass: each element swapped with the first of the
 * others, which keeps [0, j) taken and [j, i) not); returns their count. */
static size_t split_by_slab(const isect_spatial_setup *ss, int a, int32_t p, isect_prim_ref *refs, size_t n,
                            bool enters)
{
    size_t j = 0;
    if (ss->all_triangles) {
        /* only axis a's slab, of the box's low or high end: slabs_of's lane
         * a (bin_coord1), about half the instructions (on Crytek Sponza the
         * two passes were most of the time of a round's spatial splits) */
        const float origin = ss->lo[a], scale = ss->inv[a], top = (float)(ISECT_SPATIAL_BINS - 1);
        const char *coord = (const char *)refs + (enters ? offsetof(isect_prim_ref, lo) : offsetof(isect_prim_ref, hi)) +
                            (size_t)a * sizeof(float);
        for (size_t i = 0; i < n; i++) {
            /* the coordinate read from the array, not from the copy (which
             * a run-time axis would keep on the stack) */
            const float c = bin_coord1(*(const float *)(coord + i * sizeof *refs), origin, scale, top);
            swap_refs(&refs[i], &refs[j]);
            j += (size_t)((int32_t)c < p);
        }
        return j;
    }
    for (size_t i = 0; i < n; i++) {
        const isect_prim_ref x = refs[i];
        int32_t k0, k1;
        enter_leave(ss, a, &x, &k0, &k1);
        refs[i] = refs[j];
        refs[j] = x;
        j += (size_t)((enters ? k0 : k1) < p);
    }
    return j;
}

size_t isect__spatial_split_block(const isect_spatial_setup *ss, const isect_spatial_split *sp, bool enters,
                                  isect_prim_ref *refs, size_t n)
{
    return split_by_slab(ss, sp->axis, (int32_t)sp->plane, refs, n, enters);
}

bool isect__spatial_cut(const isect_spatial_setup *ss, const isect_spatial_split *sp, isect_prim_ref *refs,
                        size_t n, size_t mb, size_t me, isect_prim_ref *work, size_t *nl, size_t *extra,
                        const isect_prim_ref **tail)
{
    const int a = sp->axis;
    /* the plane: where the slabs' float computation puts the boundary,
     * within rounding; any plane keeps the clipped boxes conservative */
    const double s = (double)ss->lo[a] + (double)sp->plane * (double)ss->w[a];
    /* unsplitting compares against the binned children (Stich et al. 2009, 4.3) */
    const isect_cut_plane cut = {a, s, sp->lb, sp->rb, box_area(&sp->lb), box_area(&sp->rb), (double)sp->nl,
                                 (double)sp->nr};
    const size_t k = me - mb;
    isect_prim_ref *in = work, *left = work + k, *right = work + 2 * k;
    size_t il = 0, ir = 0;
    memcpy(in, refs + mb, k * sizeof *in);
    for (size_t i = 0; i < k; i++) {
        const isect_prim_ref *x = &in[i];
        bbox cl, cr;
        /* -1 left, 1 right, 0 both (clipped), -2 / 2 one side, clipped */
        const int side = isect__cut_reference(ss->s, x, &cut, &cl, &cr);
        if (side <= 0) {
            left[il] = *x;
            if (side == 0 || side == -2)
                set_ref_box(&left[il], &cl);
            il++;
        }
        if (side >= 0) {
            right[ir] = *x;
            if (side == 0 || side == 2)
                set_ref_box(&right[ir], &cr);
            ir++;
        }
    }
    if (mb + il == 0 || ir + (n - me) == 0)
        return false; /* refs were only reordered */
    /* left: refs[0, mb) and the left pieces; right: the first right pieces
     * in the rest of the crossing range, then refs[me, n), then the others */
    memcpy(refs + mb, left, il * sizeof *refs);
    const size_t gap = k - il, in_gap = ir < gap ? ir : gap;
    memcpy(refs + mb + il, right, in_gap * sizeof *refs);
    *nl = mb + il;
    *extra = ir - in_gap;
    *tail = right + in_gap;
    return true;
}
