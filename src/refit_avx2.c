/*
 * refit_avx2.c — the refit's two passes over the leaf blocks (refit.c) a
 * whole block of eight lanes at a time, compiled with -mavx2 (no FMA: the
 * same roundings as the SSE2 and scalar passes) and called only when the
 * scene's traversal kernel is the AVX2 or AVX-512 one, so the CPU has
 * AVX2.  The operations per lane are those of refit.c's SSE2 half-block
 * pass: the same corners, validity, boxes and largest coordinate.
 */
#include "wide.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>

static inline __m256 select8(__m256 mask, __m256 a, __m256 b) { return _mm256_blendv_ps(b, a, mask); }

/* the lanes of the 8-bit set `bits` */
static inline __m256 lane_mask8(int bits)
{
    const __m256i bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    return _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(bits), bit), bit));
}

/* (of finite values or infinities: no NaN) */
static inline float hmin8(__m256 x)
{
    __m128 y = _mm_min_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    y = _mm_min_ps(y, _mm_movehl_ps(y, y));
    return _mm_cvtss_f32(_mm_min_ss(y, _mm_shuffle_ps(y, y, 1)));
}

static inline float hmax8(__m256 x)
{
    __m128 y = _mm_max_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    y = _mm_max_ps(y, _mm_movehl_ps(y, y));
    return _mm_cvtss_f32(_mm_max_ss(y, _mm_shuffle_ps(y, y, 1)));
}

/* refit.c's area_nonzero_ps, eight lanes (the bound of
 * isect__cross_component_nonzero_ps, internal.h, where it is derived) */
static inline int area_nonzero8(const __m256 a[3], const __m256 b[3], const __m256 c[3])
{
    const __m256 sign = _mm256_set1_ps(-0.0f), k = _mm256_set1_ps(0x1p-22f), tiny = _mm256_set1_ps(0x1p-140f);
    __m256 e[3], f[3];
    for (int i = 0; i < 3; i++) {
        e[i] = _mm256_sub_ps(b[i], a[i]);
        f[i] = _mm256_sub_ps(c[i], a[i]);
    }
    __m256 nz = _mm256_setzero_ps();
    for (int i = 0; i < 3; i++) {
        const int j = (i + 1) % 3, l = (i + 2) % 3;
        const __m256 p = _mm256_mul_ps(e[j], f[l]), q = _mm256_mul_ps(e[l], f[j]);
        const __m256 x = _mm256_andnot_ps(sign, _mm256_sub_ps(p, q));
        const __m256 bound = _mm256_add_ps(
            _mm256_mul_ps(k, _mm256_add_ps(_mm256_andnot_ps(sign, p), _mm256_andnot_ps(sign, q))), tiny);
        nz = _mm256_or_ps(nz, _mm256_cmp_ps(x, bound, _CMP_GT_OQ));
    }
    return _mm256_movemask_ps(nz);
}

static const float refit_nan[3] = {NAN, NAN, NAN};

bool isect__refit_blocks_avx2(const isect_scene *s, bool all_triangles, isect_block8 *blocks, size_t b0,
                              size_t b1, float out_lo[3], float out_hi[3], float *out_max_abs, float *moves)
{
    const __m256 inf = _mm256_set1_ps(INFINITY), ninf = _mm256_set1_ps(-INFINITY), sign = _mm256_set1_ps(-0.0f);
    __m256 lo[3] = {inf, inf, inf}, hi[3] = {ninf, ninf, ninf}, mabs = _mm256_setzero_ps();
    bool ok = true;
    for (size_t bi = b0; bi < b1 && ok; bi++) {
        isect_block8 *b = &blocks[bi];
        const float *p[3][8];
        int used = 0;
        const isect_geometry *g = NULL;
        for (int l = 0; l < ISECT_WIDE; l++) {
            const uint32_t gid = b->geom_id[l];
            if (gid == ISECT_INVALID_ID || (!all_triangles && s->geoms[gid].kind != ISECT_GEOM_TRIANGLES)) {
                p[0][l] = p[1][l] = p[2][l] = refit_nan;
                continue;
            }
            used |= 1 << l;
            if (!g || g->id != gid)
                g = &s->geoms[gid];
            const uint32_t *ix = isect__triangle(g, b->prim_id[l]);
            if (ix[0] >= g->vertex_count || ix[1] >= g->vertex_count || ix[2] >= g->vertex_count) {
                ok = false; /* a bad shared index: the rebuild reports it */
                break;
            }
            for (int k = 0; k < 3; k++)
                p[k][l] = isect__vertex(g, ix[k]);
        }
        if (!ok)
            continue;
        if (!used) {
            if (moves)
                for (int a = 0; a < 3; a++)
                    moves[6 * bi + a] = INFINITY, moves[6 * bi + 3 + a] = -INFINITY;
            continue;
        }
        __m256 v[3][3], dlo[3] = {inf, inf, inf}, dhi[3] = {ninf, ninf, ninf};
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++) {
                v[k][a] = _mm256_setr_ps(p[k][0][a], p[k][1][a], p[k][2][a], p[k][3][a], p[k][4][a], p[k][5][a],
                                         p[k][6][a], p[k][7][a]);
                if (moves) { /* (the old corners, before they are overwritten) */
                    const __m256 d = _mm256_sub_ps(v[k][a], _mm256_loadu_ps(b->v[k][a]));
                    dlo[a] = _mm256_min_ps(dlo[a], d);
                    dhi[a] = _mm256_max_ps(dhi[a], d);
                }
                _mm256_storeu_ps(b->v[k][a], v[k][a]);
            }
        const __m256 mask = lane_mask8(used);
        if (moves)
            for (int a = 0; a < 3; a++) {
                moves[6 * bi + a] = hmin8(select8(mask, dlo[a], inf));
                moves[6 * bi + 3 + a] = hmax8(select8(mask, dhi[a], ninf));
            }
        /* finite (x - x is 0 exactly for finite x), no two corners equal */
        __m256 z = _mm256_setzero_ps();
        for (int k = 0; k < 3; k++)
            for (int a = 0; a < 3; a++)
                z = _mm256_add_ps(z, _mm256_sub_ps(v[k][a], v[k][a]));
        __m256 bad = _mm256_cmp_ps(z, _mm256_setzero_ps(), _CMP_NEQ_UQ);
        for (int k = 0; k < 3; k++) {
            const int n = (k + 1) % 3;
            bad = _mm256_or_ps(bad, _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(v[k][0], v[n][0], _CMP_EQ_OQ),
                                                                _mm256_cmp_ps(v[k][1], v[n][1], _CMP_EQ_OQ)),
                                                  _mm256_cmp_ps(v[k][2], v[n][2], _CMP_EQ_OQ)));
        }
        if (_mm256_movemask_ps(_mm256_and_ps(bad, mask))) {
            ok = false;
            break;
        }
        const int clear = area_nonzero8(v[0], v[1], v[2]);
        for (int l = 0; l < ISECT_WIDE && ok; l++)
            if ((used >> l & 1) && !(clear >> l & 1)) {
                ok = isect__triangle_refit(&s->geoms[b->geom_id[l]], b->prim_id[l], NULL, NULL);
            }
        for (int a = 0; a < 3; a++) {
            const __m256 l3 = _mm256_min_ps(v[0][a], _mm256_min_ps(v[1][a], v[2][a]));
            const __m256 h3 = _mm256_max_ps(v[0][a], _mm256_max_ps(v[1][a], v[2][a]));
            lo[a] = _mm256_min_ps(lo[a], select8(mask, l3, inf));
            hi[a] = _mm256_max_ps(hi[a], select8(mask, h3, ninf));
            mabs = _mm256_max_ps(mabs, _mm256_and_ps(mask, _mm256_max_ps(_mm256_andnot_ps(sign, l3),
                                                                         _mm256_andnot_ps(sign, h3))));
        }
    }
    for (int a = 0; a < 3; a++) {
        out_lo[a] = hmin8(lo[a]);
        out_hi[a] = hmax8(hi[a]);
    }
    *out_max_abs = hmax8(mabs);
    return ok;
}

void isect__refit_tri_box_avx2(const isect_block8 *bl, uint32_t lane, uint32_t nt, float out_lo[3],
                               float out_hi[3], float *out_max_abs)
{
    const __m256 inf = _mm256_set1_ps(INFINITY), ninf = _mm256_set1_ps(-INFINITY), sign = _mm256_set1_ps(-0.0f);
    const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    __m256 plo[3] = {inf, inf, inf}, phi[3] = {ninf, ninf, ninf}, mabs = _mm256_setzero_ps();
    for (uint32_t first = lane, end = lane + nt; first < end;) {
        /* the leaf's lanes [first, stop) in block first / 8 */
        const uint32_t bi = first / ISECT_WIDE, stop = end < ISECT_WIDE * bi + ISECT_WIDE ? end : ISECT_WIDE * bi + ISECT_WIDE;
        const isect_block8 *b = &bl[bi];
        const __m256i f = _mm256_set1_epi32((int)(first - ISECT_WIDE * bi) - 1),
                      t = _mm256_set1_epi32((int)(stop - ISECT_WIDE * bi));
        const __m256 mask = _mm256_castsi256_ps(_mm256_and_si256(_mm256_cmpgt_epi32(iota, f), _mm256_cmpgt_epi32(t, iota)));
        __m256 l3[3], h3[3], m = _mm256_setzero_ps();
        for (int a = 0; a < 3; a++) {
            const __m256 x = _mm256_loadu_ps(b->v[0][a]), y = _mm256_loadu_ps(b->v[1][a]), z = _mm256_loadu_ps(b->v[2][a]);
            l3[a] = _mm256_min_ps(x, _mm256_min_ps(y, z));
            h3[a] = _mm256_max_ps(x, _mm256_max_ps(y, z));
            m = _mm256_max_ps(m, _mm256_max_ps(_mm256_andnot_ps(sign, l3[a]), _mm256_andnot_ps(sign, h3[a])));
        }
        const __m256 e = _mm256_mul_ps(m, _mm256_set1_ps(0x1p-21f));
        for (int a = 0; a < 3; a++) {
            plo[a] = _mm256_min_ps(plo[a], select8(mask, _mm256_sub_ps(l3[a], e), inf));
            phi[a] = _mm256_max_ps(phi[a], select8(mask, _mm256_add_ps(h3[a], e), ninf));
        }
        mabs = _mm256_max_ps(mabs, _mm256_and_ps(mask, m));
        first = stop;
    }
    for (int a = 0; a < 3; a++) {
        out_lo[a] = hmin8(plo[a]);
        out_hi[a] = hmax8(phi[a]);
    }
    if (out_max_abs)
        *out_max_abs = hmax8(mabs);
}
#endif
