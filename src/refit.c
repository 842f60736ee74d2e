/*
 * refit.c — isect__wide_refit: a committed scene's 8-wide tree made to
 * bound its geometries' current data without building it again (the
 * refitting of Embree's RTC_BUILD_QUALITY_REFIT, or the per-frame BVH
 * refits of Wald, Boulos and Shirley 2007, "Ray tracing deformable scenes
 * using dynamic bounding volume hierarchies").  The nodes, their order and
 * the leaves' lanes stay; every triangle lane's corner copies are written
 * from the current vertices, and every box is recomputed bottom up:
 *
 *   1. the blocks (parallel): each triangle lane's indices and validity
 *      checked (the commit's tests) and its corners copied from the
 *      vertices; the scene's exact bounds and largest coordinate; with
 *      spatial splits, each block's box of corner displacements (new - old,
 *      block_moves);
 *   2. the primitives the tree does not hold (invalid at the commit): still
 *      invalid?  A primitive that became valid or invalid cannot be put in
 *      or taken out of a kept tree, so the caller rebuilds (as it does for
 *      a shared index out of range, which the rebuild reports);
 *   3. the nodes' leaf children (parallel): the union of the leaf's
 *      triangles' padded boxes (the boxes a build starts from, triangles.c),
 *      from the corners phase 1 wrote (with spatial splits: intersected with
 *      its old box moved with its blocks' displacements, moved_box, for the
 *      pieces of its cut triangles), and of its spheres' and user
 *      primitives' bounds;
 *   4. the nodes' inner children, from the last node to the first: the
 *      collapse numbers a node before its children (wide_build.c, emit), so
 *      a child's boxes are final when its parent reads them.
 *
 * Phases 1 and 3 are separate because blocks are shared between leaves: a
 * block at a time, all eight lanes are in use (a leaf at a time, 1.8 of
 * four on Crytek Sponza), and no two threads write one block.
 *
 * The answers stay exactly the scan's (docs/architecture.md, "Why the BVH
 * answers exactly what the scan answers"): every leaf box holds the padded
 * box of each of its triangles whole or, with spatial splits, the padded
 * pieces of them it stands for, every child box is the union of its
 * children's, and the per-scene constants the kernels' margins use
 * (max_abs, leaf_sz_limit) are computed again.  What degrades
 * is the tree's quality: boxes grow with the motion, and the tree's
 * grouping, made for the old positions, may no longer fit.
 */
#include "internal.h"
#include "wide.h"

#include <math.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

/* chunks of blocks or nodes for the parallel phases */
#define REFIT_CHUNKS 64

typedef struct refit_job {
    isect_scene *s;
    isect_wide_bvh *w;
    bool all_triangles; /* no geometry of another kind: a lane in use is a triangle */
    bool avx2;          /* the block passes of refit_avx2.c */
    bool pieces;        /* spatial splits cut some triangles: block_moves */
    size_t chunk;
    /* per chunk: exact bounds of its valid primitives, largest triangle
     * coordinate, and whether a primitive's validity changed */
    float lo[REFIT_CHUNKS][3], hi[REFIT_CHUNKS][3];
    float tri_max_abs[REFIT_CHUNKS];
    bool changed[REFIT_CHUNKS];
} refit_job;

static void merge_box(float lo[3], float hi[3], const float plo[3], const float phi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = isect__minf(lo[k], plo[k]);
        hi[k] = isect__maxf(hi[k], phi[k]);
    }
}

static void empty_box(float lo[3], float hi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = INFINITY;
        hi[k] = -INFINITY;
    }
}

static size_t chunk_count(size_t count, size_t *chunk)
{
    *chunk = count / REFIT_CHUNKS + 1;
    if (*chunk < 16)
        *chunk = 16;
    return (count + *chunk - 1) / *chunk;
}

static bool is_triangle_lane(const isect_scene *s, const isect_block8 *b, int l)
{
    return b->geom_id[l] != ISECT_INVALID_ID && s->geoms[b->geom_id[l]].kind == ISECT_GEOM_TRIANGLES;
}

#if defined(__SSE2__)
/*
 * Four lanes at a time (half a block), the same float operations per lane
 * as isect__triangle_refit and triangle_ref (min and max of finite values,
 * the padding's max, product and sums), so the same boxes.  The
 * nonzero-area test is a float filter four lanes at a time; a lane it
 * cannot clear (maybe collinear) is decided by isect__triangle_refit.
 */
static inline __m128 select_ps(__m128 mask, __m128 a, __m128 b)
{
    return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b));
}

/* the lanes of the 4-bit set i */
static _Alignas(16) const uint32_t lane_masks[16][4] = {
#define M(i) {(i) & 1 ? ~0u : 0, (i) & 2 ? ~0u : 0, (i) & 4 ? ~0u : 0, (i) & 8 ? ~0u : 0}
    M(0), M(1), M(2), M(3), M(4), M(5), M(6), M(7), M(8), M(9), M(10), M(11), M(12), M(13), M(14), M(15),
#undef M
};

static inline __m128 lane_mask(int bits) { return _mm_load_ps((const float *)lane_masks[bits]); }

/* (of finite values or infinities: no NaN) */
static inline float hmin(__m128 x)
{
    x = _mm_min_ps(x, _mm_movehl_ps(x, x));
    return _mm_cvtss_f32(_mm_min_ss(x, _mm_shuffle_ps(x, x, 1)));
}

static inline float hmax(__m128 x)
{
    x = _mm_max_ps(x, _mm_movehl_ps(x, x));
    return _mm_cvtss_f32(_mm_max_ss(x, _mm_shuffle_ps(x, x, 1)));
}

/* Lanes whose cross product (b - a) x (c - a) is provably nonzero, in
 * float (isect__cross_component_nonzero_ps, internal.h, a component at a
 * time); lanes not cleared go to the exact test. */
static inline int area_nonzero_ps(const __m128 a[3], const __m128 b[3], const __m128 c[3])
{
    __m128 e[3], f[3];
    for (int i = 0; i < 3; i++) {
        e[i] = _mm_sub_ps(b[i], a[i]);
        f[i] = _mm_sub_ps(c[i], a[i]);
    }
    __m128 nz = _mm_setzero_ps();
    for (int i = 0; i < 3; i++) {
        const int j = (i + 1) % 3, l = (i + 2) % 3;
        nz = _mm_or_ps(nz, isect__cross_component_nonzero_ps(_mm_mul_ps(e[j], f[l]), _mm_mul_ps(e[l], f[j])));
    }
    return _mm_movemask_ps(nz);
}

/* an empty or generic lane's corners, as clear_block writes them */
static const float refit_nan[3] = {NAN, NAN, NAN};

/* Half h of block b: its triangle lanes' corners written, their validity
 * (false: one is no longer valid), exact bounds and largest coordinate
 * merged into lo, hi, m. */
static bool refit_half(const isect_scene *s, bool all_triangles, isect_block8 *b, int h, __m128 lo[3], __m128 hi[3],
                       __m128 *m, __m128 *dlo, __m128 *dhi)
{
    const float *p[3][4];
    int used = 0;
    const isect_geometry *g = NULL;
    for (int j = 0; j < 4; j++) {
        const int l = 4 * h + j;
        if (all_triangles ? b->geom_id[l] == ISECT_INVALID_ID : !is_triangle_lane(s, b, l)) {
            p[0][j] = p[1][j] = p[2][j] = refit_nan;
            continue;
        }
        used |= 1 << j;
        if (!g || g->id != b->geom_id[l])
            g = &s->geoms[b->geom_id[l]];
        const uint32_t *ix = isect__triangle(g, b->prim_id[l]);
        if (ix[0] >= g->vertex_count || ix[1] >= g->vertex_count || ix[2] >= g->vertex_count)
            return false; /* a bad shared index: the rebuild reports it */
        for (int k = 0; k < 3; k++)
            p[k][j] = isect__vertex(g, ix[k]);
    }
    if (!used)
        return true;
    __m128 v[3][3];
    const __m128 mask = lane_mask(used);
    for (int k = 0; k < 3; k++)
        for (int a = 0; a < 3; a++) {
            v[k][a] = _mm_set_ps(p[k][3][a], p[k][2][a], p[k][1][a], p[k][0][a]);
            if (dlo) { /* (the old corners, before they are overwritten) */
                const __m128 d = _mm_sub_ps(v[k][a], _mm_loadu_ps(&b->v[k][a][4 * h]));
                dlo[a] = _mm_min_ps(dlo[a], select_ps(mask, d, _mm_set1_ps(INFINITY)));
                dhi[a] = _mm_max_ps(dhi[a], select_ps(mask, d, _mm_set1_ps(-INFINITY)));
            }
            _mm_storeu_ps(&b->v[k][a][4 * h], v[k][a]);
        }
    /* finite (x - x is 0 exactly for finite x), no two corners equal */
    __m128 z = _mm_setzero_ps();
    for (int k = 0; k < 3; k++)
        for (int a = 0; a < 3; a++)
            z = _mm_add_ps(z, _mm_sub_ps(v[k][a], v[k][a]));
    __m128 bad = _mm_cmpneq_ps(z, _mm_setzero_ps());
    for (int k = 0; k < 3; k++) {
        const int n = (k + 1) % 3;
        bad = _mm_or_ps(bad, _mm_and_ps(_mm_and_ps(_mm_cmpeq_ps(v[k][0], v[n][0]), _mm_cmpeq_ps(v[k][1], v[n][1])),
                                        _mm_cmpeq_ps(v[k][2], v[n][2])));
    }
    if (_mm_movemask_ps(_mm_and_ps(bad, mask)))
        return false;
    /* a nonzero area */
    const int clear = area_nonzero_ps(v[0], v[1], v[2]);
    for (int j = 0; j < 4; j++)
        if ((used >> j & 1) && !(clear >> j & 1)) {
            const int l = 4 * h + j;
            if (!isect__triangle_refit(&s->geoms[b->geom_id[l]], b->prim_id[l], NULL, NULL))
                return false;
        }
    const __m128 inf = _mm_set1_ps(INFINITY), sign = _mm_set1_ps(-0.0f);
    for (int a = 0; a < 3; a++) {
        const __m128 l3 = _mm_min_ps(v[0][a], _mm_min_ps(v[1][a], v[2][a]));
        const __m128 h3 = _mm_max_ps(v[0][a], _mm_max_ps(v[1][a], v[2][a]));
        lo[a] = _mm_min_ps(lo[a], select_ps(mask, l3, inf));
        hi[a] = _mm_max_ps(hi[a], select_ps(mask, h3, _mm_sub_ps(_mm_setzero_ps(), inf)));
        *m = _mm_max_ps(*m, _mm_and_ps(mask, _mm_max_ps(_mm_andnot_ps(sign, l3), _mm_andnot_ps(sign, h3))));
    }
    return true;
}

/* Phase 1 on blocks [b0, b1), two halves each: false when a lane is no
 * longer valid or has a bad shared index (the signature of refit_avx2.c's
 * pass). */
static bool blocks_pass(const isect_scene *s, bool all_triangles, isect_block8 *blocks, size_t b0, size_t b1,
                        float out_lo[3], float out_hi[3], float *out_max_abs, float *moves)
{
    const __m128 inf = _mm_set1_ps(INFINITY), ninf = _mm_set1_ps(-INFINITY);
    __m128 lo[3], hi[3], m = _mm_setzero_ps();
    for (int a = 0; a < 3; a++) {
        lo[a] = inf;
        hi[a] = ninf;
    }
    bool ok = true;
    for (size_t b = b0; b < b1 && ok; b++) {
        __m128 dlo[3] = {inf, inf, inf}, dhi[3] = {ninf, ninf, ninf};
        ok = refit_half(s, all_triangles, &blocks[b], 0, lo, hi, &m, moves ? dlo : NULL, dhi) &&
             refit_half(s, all_triangles, &blocks[b], 1, lo, hi, &m, moves ? dlo : NULL, dhi);
        if (moves)
            for (int a = 0; a < 3; a++) {
                moves[6 * b + a] = hmin(dlo[a]);
                moves[6 * b + 3 + a] = hmax(dhi[a]);
            }
    }
    for (int a = 0; a < 3; a++) {
        out_lo[a] = hmin(lo[a]);
        out_hi[a] = hmax(hi[a]);
    }
    *out_max_abs = hmax(m);
    return ok;
}

/* The union of the padded boxes of the triangle lanes [lane, lane + nt)
 * of the leaf whose first block is bl, from their corners. */
static void tri_lanes_box(const isect_block8 *bl, uint32_t lane, uint32_t nt, float lo[3], float hi[3],
                          float *max_abs)
{
    const __m128 inf = _mm_set1_ps(INFINITY), ninf = _mm_set1_ps(-INFINITY), sign = _mm_set1_ps(-0.0f);
    __m128 plo[3] = {inf, inf, inf}, phi[3] = {ninf, ninf, ninf}, mabs = _mm_setzero_ps();
    for (uint32_t first = lane, end = lane + nt; first < end;) {
        /* the leaf's lanes [first, stop) in half block h */
        const uint32_t h = first / 4, stop = end < 4 * h + 4 ? end : 4 * h + 4;
        const isect_block8 *b = &bl[h / 2];
        const int base = (int)(h % 2) * 4;
        const __m128 mask = lane_mask(((1 << (stop - 4 * h)) - 1) & ~((1 << (first - 4 * h)) - 1));
        __m128 l3[3], h3[3], m = _mm_setzero_ps();
        for (int a = 0; a < 3; a++) {
            const __m128 x = _mm_loadu_ps(&b->v[0][a][base]), y = _mm_loadu_ps(&b->v[1][a][base]),
                         z = _mm_loadu_ps(&b->v[2][a][base]);
            l3[a] = _mm_min_ps(x, _mm_min_ps(y, z));
            h3[a] = _mm_max_ps(x, _mm_max_ps(y, z));
            m = _mm_max_ps(m, _mm_max_ps(_mm_andnot_ps(sign, l3[a]), _mm_andnot_ps(sign, h3[a])));
        }
        const __m128 e = _mm_mul_ps(m, _mm_set1_ps(0x1p-21f));
        for (int a = 0; a < 3; a++) {
            plo[a] = _mm_min_ps(plo[a], select_ps(mask, _mm_sub_ps(l3[a], e), inf));
            phi[a] = _mm_max_ps(phi[a], select_ps(mask, _mm_add_ps(h3[a], e), ninf));
        }
        mabs = _mm_max_ps(mabs, _mm_and_ps(mask, m));
        first = stop;
    }
    for (int a = 0; a < 3; a++) {
        lo[a] = hmin(plo[a]);
        hi[a] = hmax(phi[a]);
    }
    if (max_abs)
        *max_abs = hmax(mabs);
}
#else
/* Phase 1 on blocks [b0, b1), one lane at a time (isect__triangle_refit). */
static bool blocks_pass(const isect_scene *s, bool all_triangles, isect_block8 *blocks, size_t b0, size_t b1,
                        float out_lo[3], float out_hi[3], float *out_max_abs, float *moves)
{
    (void)all_triangles;
    isect_refit_acc acc;
    for (int k = 0; k < 3; k++) {
        acc.lo[k] = acc.plo[k] = INFINITY;
        acc.hi[k] = acc.phi[k] = -INFINITY;
    }
    acc.max_abs = 0.0f;
    bool ok = true;
    for (size_t b = b0; b < b1 && ok; b++) {
        isect_block8 *bl = &blocks[b];
        float dlo[3] = {INFINITY, INFINITY, INFINITY}, dhi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (int l = 0; l < ISECT_WIDE && ok; l++) {
            if (!is_triangle_lane(s, bl, l))
                continue;
            const isect_geometry *g = &s->geoms[bl->geom_id[l]];
            const uint32_t *ix = isect__triangle(g, bl->prim_id[l]);
            float c3[3][3];
            /* (a bad shared index: the rebuild reports it) */
            ok = ix[0] < g->vertex_count && ix[1] < g->vertex_count && ix[2] < g->vertex_count &&
                 isect__triangle_refit(g, bl->prim_id[l], c3, &acc);
            if (!ok)
                break;
            for (int k = 0; k < 3; k++)
                for (int a = 0; a < 3; a++) {
                    const float d = c3[k][a] - bl->v[k][a][l]; /* (the old corner) */
                    dlo[a] = isect__minf(dlo[a], d);
                    dhi[a] = isect__maxf(dhi[a], d);
                    bl->v[k][a][l] = c3[k][a];
                }
        }
        if (moves)
            for (int a = 0; a < 3; a++) {
                moves[6 * b + a] = dlo[a];
                moves[6 * b + 3 + a] = dhi[a];
            }
    }
    memcpy(out_lo, acc.lo, sizeof acc.lo);
    memcpy(out_hi, acc.hi, sizeof acc.hi);
    *out_max_abs = acc.max_abs;
    return ok;
}

static void tri_lanes_box(const isect_block8 *bl, uint32_t lane, uint32_t nt, float lo[3], float hi[3],
                          float *max_abs)
{
    empty_box(lo, hi);
    float m = 0.0f;
    for (uint32_t i = 0; i < nt; i++) {
        const isect_block8 *b = &bl[(lane + i) / ISECT_WIDE];
        const int l = (int)((lane + i) % ISECT_WIDE);
        float plo[3], phi[3];
        for (int a = 0; a < 3; a++) {
            const float x = b->v[0][a][l], y = b->v[1][a][l], z = b->v[2][a][l];
            plo[a] = isect__minf(x, isect__minf(y, z));
            phi[a] = isect__maxf(x, isect__maxf(y, z));
        }
        for (int a = 0; a < 3; a++)
            m = isect__maxf(m, isect__maxf(fabsf(plo[a]), fabsf(phi[a])));
        isect__pad_triangle_box(plo, phi);
        merge_box(lo, hi, plo, phi);
    }
    if (max_abs)
        *max_abs = m;
}
#endif

/* Phase 1 on the blocks of chunks [begin, end): AVX2 whole blocks, or
 * blocks_pass. */
static void refit_blocks(void *p, size_t begin, size_t end)
{
    refit_job *job = p;
    isect_wide_bvh *w = job->w;
    bool (*pass)(const isect_scene *, bool, isect_block8 *, size_t, size_t, float *, float *, float *, float *) =
        blocks_pass;
#if defined(__x86_64__) || defined(__i386__)
    if (job->avx2)
        pass = isect__refit_blocks_avx2;
#endif
    for (size_t c = begin; c < end; c++) {
        const size_t b0 = c * job->chunk;
        const size_t b1 = w->block_count - b0 < job->chunk ? w->block_count : b0 + job->chunk;
        job->changed[c] = !pass(job->s, job->all_triangles, w->blocks, b0, b1, job->lo[c], job->hi[c],
                                &job->tri_max_abs[c], job->pieces ? w->block_moves : NULL);
    }
}

/*
 * For trees with spatial splits.  A cut triangle's reference stands for a
 * piece of it, a fixed region R of its barycentric coordinates, and the
 * leaf's box B holds that piece (padded); a point x(b) = sum b_i v_i of the
 * piece moves to x(b) + sum b_i d_i, d_i its corners' displacements, which
 * lies in the box of the d_i.  So the piece, moved, is inside B grown by
 * [min d, max d] over the leaf's corners (here over its blocks' corners:
 * phase 1's block_moves, the union over a block's triangle lanes, which
 * may be other leaves' too), and padded for the new corners
 * (isect__pad_triangle_box's 2^-21 of their largest coordinate m; the old
 * padding stays inside B, so the padding adds up over refits, by a
 * relative 2^-21 each).  Phase 3 intersects that box with the union of the
 * whole triangles' padded boxes.  Without this, every piece's box would
 * become its whole triangle's (Crytek Sponza's default tree traced at 0.36x
 * after a refit with nothing moved).  old: B (lo, then hi); out: the grown
 * box, in float rounded outwards.  The displacements are float differences
 * fl(new - old), within a relative 2^-24 of the exact ones (exact when
 * subnormal), so min fl(d) - |min fl(d)| 2^-22 is below every exact d and
 * max fl(d) + |max fl(d)| 2^-22 above; the sums are in double, with a
 * relative 2^-50 for their roundings.
 */
static void moved_box(const isect_wide_bvh *w, uint32_t ref, uint32_t aux, float m, const float old[6],
                      float out[6])
{
    const size_t b0 = ref & ~ISECT_CHILD_LEAF;
    const uint32_t lane = ISECT_AUX_LANE(aux), nt = ISECT_AUX_NTRI(aux);
    float flo[3] = {INFINITY, INFINITY, INFINITY}, fhi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t b = b0 + lane / ISECT_WIDE; b <= b0 + (lane + nt - 1) / ISECT_WIDE; b++)
        for (int a = 0; a < 3; a++) {
            flo[a] = isect__minf(flo[a], w->block_moves[6 * b + a]);
            fhi[a] = isect__maxf(fhi[a], w->block_moves[6 * b + 3 + a]);
        }
    const double pad = (double)(m * 0x1p-21f);
    for (int a = 0; a < 3; a++) {
        const double dl = (double)flo[a] - fabs((double)flo[a]) * 0x1p-22;
        const double dh = (double)fhi[a] + fabs((double)fhi[a]) * 0x1p-22;
        const double lo = old[a], hi = old[3 + a];
        double x = lo + dl - pad;
        x -= (fabs(lo) + fabs(dl) + pad) * 0x1p-50;
        out[a] = isect__float_down(x);
        x = hi + dh + pad;
        x += (fabs(hi) + fabs(dh) + pad) * 0x1p-50;
        out[3 + a] = isect__float_up(x);
    }
}

/* Leaf child `ref` (aux its node's aux entry): its box into lo, hi, and
 * its spheres' and user primitives' exact bounds into slo, shi.  old (a
 * tree with spatial splits: the leaf's box before the refit, lo then hi),
 * moved with the corners (moved_box), bounds its triangles' pieces.  False
 * when one of those is no longer valid. */
static bool leaf_box(const isect_scene *s, const isect_wide_bvh *w, bool avx2, uint32_t ref, uint32_t aux,
                     const float *old, float slo[3], float shi[3], float lo[3], float hi[3])
{
    const isect_block8 *bl = &w->blocks[ref & ~ISECT_CHILD_LEAF];
    const uint32_t tb = aux & 0xFFu, gb = (aux >> 8) & 0xFFu;
    float m = 0.0f;
#if defined(__x86_64__) || defined(__i386__)
    if (avx2)
        isect__refit_tri_box_avx2(bl, ISECT_AUX_LANE(aux), ISECT_AUX_NTRI(aux), lo, hi, old ? &m : NULL);
    else
#endif
        tri_lanes_box(bl, ISECT_AUX_LANE(aux), ISECT_AUX_NTRI(aux), lo, hi, old ? &m : NULL);
    (void)avx2;
    if (old && ISECT_AUX_NTRI(aux)) {
        float clip[6];
        moved_box(w, ref, aux, m, old, clip);
        for (int a = 0; a < 3; a++) {
            lo[a] = isect__maxf(lo[a], clip[a]);
            hi[a] = isect__minf(hi[a], clip[3 + a]);
        }
    }
    for (uint32_t j = 0; j < gb * ISECT_WIDE; j++) {
        const isect_block8 *b = &bl[tb + j / ISECT_WIDE];
        const int l = (int)(j % ISECT_WIDE);
        const uint32_t gid = b->geom_id[l];
        if (gid == ISECT_INVALID_ID)
            continue;
        float plo[3], phi[3];
        if (!isect__prim_bounds(&s->geoms[gid], b->prim_id[l], plo, phi))
            return false;
        merge_box(lo, hi, plo, phi);
        merge_box(slo, shi, plo, phi);
    }
    return true;
}

static void set_slot(isect_node8 *n, int i, const float lo[3], const float hi[3])
{
    n->lo_x[i] = lo[0], n->lo_y[i] = lo[1], n->lo_z[i] = lo[2];
    n->hi_x[i] = hi[0], n->hi_y[i] = hi[1], n->hi_z[i] = hi[2];
}

/* Phase 3 on the nodes of chunks [begin, end). */
static void refit_leaf_children(void *p, size_t begin, size_t end)
{
    refit_job *job = p;
    isect_wide_bvh *w = job->w;
    for (size_t c = begin; c < end; c++) {
        const size_t n0 = c * job->chunk;
        const size_t n1 = w->node_count - n0 < job->chunk ? w->node_count : n0 + job->chunk;
        float slo[3], shi[3];
        empty_box(slo, shi);
        bool changed = false;
        for (size_t n = n0; n < n1 && !changed; n++) {
            isect_node8 *node = &w->nodes[n];
            for (int i = 0; i < ISECT_WIDE; i++) {
                const uint32_t ref = node->child[i];
                if (ref == ISECT_CHILD_EMPTY || !(ref & ISECT_CHILD_LEAF))
                    continue;
                float lo[3], hi[3];
                const float old[6] = {node->lo_x[i], node->lo_y[i], node->lo_z[i],
                                      node->hi_x[i], node->hi_y[i], node->hi_z[i]};
                if (!leaf_box(job->s, w, job->avx2, ref, node->aux[i], job->pieces ? old : NULL, slo, shi, lo,
                              hi)) {
                    changed = true;
                    break;
                }
                set_slot(node, i, lo, hi);
            }
        }
        memcpy(job->lo[c], slo, sizeof slo);
        memcpy(job->hi[c], shi, sizeof shi);
        job->changed[c] = changed;
    }
}

/* Phase 2: a primitive the commit found invalid that is valid now (or
 * whose shared indices went out of range). */
static bool became_valid(const isect_scene *s)
{
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        const uint8_t *v = g->valid, *end = g->valid + g->prim_count;
        while ((v = memchr(v, 0, (size_t)(end - v))) != NULL) {
            const uint32_t i = (uint32_t)(v - g->valid);
            float lo[3], hi[3];
            if (g->kind == ISECT_GEOM_TRIANGLES) {
                const uint32_t *ix = isect__triangle(g, i);
                if (ix[0] >= g->vertex_count || ix[1] >= g->vertex_count || ix[2] >= g->vertex_count)
                    return true; /* a bad shared index: the rebuild reports it */
            }
            if (isect__prim_bounds(g, i, lo, hi))
                return true;
            v++;
        }
    }
    return false;
}

/* The union of node n's eight child boxes (empty slots add nothing). */
static void node_box(const isect_node8 *n, float lo[3], float hi[3])
{
    empty_box(lo, hi);
    for (int i = 0; i < ISECT_WIDE; i++) {
        lo[0] = isect__minf(lo[0], n->lo_x[i]), hi[0] = isect__maxf(hi[0], n->hi_x[i]);
        lo[1] = isect__minf(lo[1], n->lo_y[i]), hi[1] = isect__maxf(hi[1], n->hi_y[i]);
        lo[2] = isect__minf(lo[2], n->lo_z[i]), hi[2] = isect__maxf(hi[2], n->hi_z[i]);
    }
}

void isect__wide_refit(isect_scene *s, unsigned threads, bool *changed)
{
    isect_wide_bvh *w = s->wide;
    refit_job job_storage, *job = &job_storage; /* ~1.6 KB */
    job->s = s;
    job->w = w;
    job->avx2 = s->kernel == &isect__wide_kernel_avx2 || s->kernel == &isect__wide_kernel_avx512;
    job->pieces = s->stats.reference_count > s->prim_count - s->stats.invalid_primitive_count;
    job->all_triangles = true;
    for (uint32_t gi = 0; gi < s->geom_count; gi++)
        job->all_triangles &= s->geoms[gi].kind == ISECT_GEOM_TRIANGLES;
    *changed = false;
    float lo[3], hi[3], m = 0.0f;
    empty_box(lo, hi);

    if (w->sah_built < 0.0)
        w->sah_built = isect__wide_sah(w); /* the boxes as built */
    const float rold[6] = {w->root_lo[0], w->root_lo[1], w->root_lo[2], w->root_hi[0], w->root_hi[1], w->root_hi[2]};
    if (job->pieces && !w->block_moves) {
        /* the first refit of a tree with spatial splits (kept: the later
         * ones need it too); without the memory each leaf box holds its
         * triangles whole, which is right, only looser */
        w->block_moves = isect__alloc_array(&s->alloc, w->block_count ? w->block_count : 1, 6 * sizeof(float));
        if (w->block_moves)
            s->stats.accel_bytes += w->block_count * 6 * sizeof(float);
        else
            job->pieces = false;
    }
    /* 1: the blocks */
    size_t chunks = chunk_count(w->block_count, &job->chunk);
    isect__parallel_for(chunks, 1, threads, refit_blocks, job);
    for (size_t c = 0; c < chunks; c++) {
        merge_box(lo, hi, job->lo[c], job->hi[c]);
        m = isect__maxf(m, job->tri_max_abs[c]);
        *changed |= job->changed[c];
    }
    /* 2: what the tree does not hold */
    if (*changed || became_valid(s)) {
        *changed = true;
        return;
    }
    /* 3: the leaf children (and a root that is a leaf) */
    chunks = chunk_count(w->node_count, &job->chunk);
    isect__parallel_for(chunks, 1, threads, refit_leaf_children, job);
    for (size_t c = 0; c < chunks; c++) {
        merge_box(lo, hi, job->lo[c], job->hi[c]);
        *changed |= job->changed[c];
    }
    float rlo[3], rhi[3];
    empty_box(rlo, rhi);
    if (w->root != ISECT_CHILD_EMPTY && (w->root & ISECT_CHILD_LEAF))
        *changed |= !leaf_box(s, w, job->avx2, w->root, w->root_aux, job->pieces ? rold : NULL, lo, hi, rlo, rhi);
    if (*changed)
        return;
    /* 4: the inner children, children before parents */
    for (size_t n = w->node_count; n-- > 0;) {
        isect_node8 *node = &w->nodes[n];
        for (int i = 0; i < ISECT_WIDE; i++) {
            const uint32_t ref = node->child[i];
            if (ref == ISECT_CHILD_EMPTY || (ref & ISECT_CHILD_LEAF))
                continue;
            if (ref <= n) { /* not the collapse's order: build again instead */
                *changed = true;
                return;
            }
            float clo[3], chi[3];
            node_box(&w->nodes[ref], clo, chi);
            set_slot(node, i, clo, chi);
        }
    }
    if (w->root != ISECT_CHILD_EMPTY && !(w->root & ISECT_CHILD_LEAF))
        node_box(&w->nodes[w->root], rlo, rhi);
    if (w->root != ISECT_CHILD_EMPTY) { /* (an empty tree's stay as built) */
        memcpy(w->root_lo, rlo, sizeof rlo);
        memcpy(w->root_hi, rhi, sizeof rhi);
        w->tri_max_abs = m;
        isect__wide_set_limits(w);
        const double sah = isect__wide_sah(w);
        s->stats.sah_growth = w->sah_built > 0.0 && sah > 0.0 ? sah / w->sah_built : 1.0;
    }
    memcpy(s->stats.bounds_lower, lo, sizeof lo);
    memcpy(s->stats.bounds_upper, hi, sizeof hi);
}
