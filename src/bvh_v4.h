/*
 * bvh_v4.h — the 4-lane float vectors the binned builders share (internal
 * to bvh_sah.c and bvh_spatial.c): SSE2 where the compiler has it, plain
 * arrays with the same operations, lane by lane, otherwise.  Lane 3 is
 * zero in every box corner and centroid (three coordinates per vector).
 */
#ifndef ISECT_BVH_V4_H
#define ISECT_BVH_V4_H

#include "bvh_build.h"

#if defined(__GNUC__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#define NOINLINE __attribute__((noinline))
#else
#define ALWAYS_INLINE inline
#define NOINLINE
#endif

/* ------------------------------------------------- 4-lane float vectors */

#if defined(__SSE2__)
#include <emmintrin.h>

typedef __m128 v4;

/* lanes 0..2 from p[0..2], lane 3 zero (p[3] is readable: an id) */
static inline v4 v4_load3(const float *p)
{
    return _mm_and_ps(_mm_loadu_ps(p), _mm_castsi128_ps(_mm_setr_epi32(-1, -1, -1, 0)));
}
static inline v4 v4_set1(float x) { return _mm_set1_ps(x); }
static inline v4 v4_set3(float x, float y, float z) { return _mm_setr_ps(x, y, z, 0.0f); }
static inline v4 v4_min(v4 a, v4 b) { return _mm_min_ps(a, b); }
static inline v4 v4_max(v4 a, v4 b) { return _mm_max_ps(a, b); }
static inline v4 v4_add(v4 a, v4 b) { return _mm_add_ps(a, b); }
static inline v4 v4_sub(v4 a, v4 b) { return _mm_sub_ps(a, b); }
static inline v4 v4_mul(v4 a, v4 b) { return _mm_mul_ps(a, b); }
static inline void v4_store(float *p, v4 a) { _mm_storeu_ps(p, a); }
/* truncation of lanes already clamped to [0, nb - 1] */
static inline void v4_trunc(v4 a, int32_t out[4]) { _mm_storeu_si128((__m128i *)out, _mm_cvttps_epi32(a)); }
/* The truncations k of lanes already clamped to [0, nb - 1] as the byte
 * offsets (k << shift) + a * stride of a bin of axis a in an array of
 * per-axis bins (lane 3: k << shift); the binned builders address their
 * bins with these, no index arithmetic per axis. */
static inline __m128i v4_offsets_si(v4 c, int shift, uint32_t stride)
{
    const __m128i axis = _mm_setr_epi32(0, (int)stride, (int)(2 * stride), 0);
    return _mm_add_epi32(_mm_sll_epi32(_mm_cvttps_epi32(c), _mm_cvtsi32_si128(shift)), axis);
}
static inline void v4_offsets(v4 c, int shift, uint32_t stride, uint32_t off[4])
{
    _mm_storeu_si128((__m128i *)off, v4_offsets_si(c, shift, stride));
}
/* the half areas (e0 e1 + e2 e0) + e1 e2 of the four boxes of extents
 * e[0..3], one per lane (the SSE2 sweeps' four planes at a time) */
static inline __m128 v4_half_areas4(const v4 e[4])
{
    __m128 x0 = e[0], x1 = e[1], x2 = e[2], x3 = e[3];
    _MM_TRANSPOSE4_PS(x0, x1, x2, x3);
    return _mm_add_ps(_mm_add_ps(_mm_mul_ps(x0, x1), _mm_mul_ps(x2, x0)), _mm_mul_ps(x1, x2));
}
/* lo <= hi in lanes 0..2 (a box that is not empty; false for NaN) */
static inline bool v4_le3(v4 lo, v4 hi) { return (_mm_movemask_ps(_mm_cmple_ps(lo, hi)) & 7) == 7; }
#else
typedef struct v4 {
    float f[4];
} v4;

static inline v4 v4_load3(const float *p) { return (v4){{p[0], p[1], p[2], 0.0f}}; }
static inline v4 v4_set1(float x) { return (v4){{x, x, x, x}}; }
static inline v4 v4_set3(float x, float y, float z) { return (v4){{x, y, z, 0.0f}}; }
#define V4_LANES(expr)                                                                             \
    v4 r;                                                                                          \
    for (int k = 0; k < 4; k++)                                                                    \
        r.f[k] = (expr);                                                                           \
    return r
static inline v4 v4_min(v4 a, v4 b) { V4_LANES(a.f[k] < b.f[k] ? a.f[k] : b.f[k]); }
static inline v4 v4_max(v4 a, v4 b) { V4_LANES(a.f[k] > b.f[k] ? a.f[k] : b.f[k]); }
static inline v4 v4_add(v4 a, v4 b) { V4_LANES(a.f[k] + b.f[k]); }
static inline v4 v4_sub(v4 a, v4 b) { V4_LANES(a.f[k] - b.f[k]); }
static inline v4 v4_mul(v4 a, v4 b) { V4_LANES(a.f[k] * b.f[k]); }
#undef V4_LANES
static inline void v4_store(float *p, v4 a) { memcpy(p, a.f, sizeof a.f); }
static inline void v4_trunc(v4 a, int32_t out[4])
{
    for (int k = 0; k < 4; k++)
        out[k] = (int32_t)a.f[k];
}
static inline void v4_offsets(v4 c, int shift, uint32_t stride, uint32_t off[4])
{
    int32_t k[4];
    v4_trunc(c, k);
    for (int a = 0; a < 4; a++)
        off[a] = ((uint32_t)k[a] << shift) + (a < 3 ? stride * (uint32_t)a : 0u);
}
/* (e0 e1 + e2 e0) + e1 e2, half the area of a box of extents e; the SSE2
 * sweeps compute it four boxes at a time, lane-wise, with the same operations */
static inline float v4_half_area(v4 e) { return (e.f[0] * e.f[1] + e.f[2] * e.f[0]) + e.f[1] * e.f[2]; }
static inline bool v4_le3(v4 lo, v4 hi) { return lo.f[0] <= hi.f[0] && lo.f[1] <= hi.f[1] && lo.f[2] <= hi.f[2]; }
#endif

/* the centroid of box [lo, hi] with the operations of ref_centroid */
static inline v4 v4_centroid(v4 lo, v4 hi)
{
    const v4 m = v4_set1(0.5f * FLT_MAX), nm = v4_set1(-0.5f * FLT_MAX), half = v4_set1(0.5f);
    return v4_add(v4_mul(half, v4_min(v4_max(lo, nm), m)), v4_mul(half, v4_min(v4_max(hi, nm), m)));
}

/* the centroid as v4_centroid computes it, without the clamping to
 * +-FLT_MAX/2 (no-clamp: the node's box is within those bounds) */
static ALWAYS_INLINE v4 centroid_of(v4 lo, v4 hi, bool clamp)
{
    if (clamp)
        return v4_centroid(lo, hi);
    const v4 half = v4_set1(0.5f);
    return v4_add(v4_mul(half, lo), v4_mul(half, hi));
}

static inline void v4_to_box(v4 lo, v4 hi, bbox *b)
{
    float t[4];
    v4_store(t, lo);
    memcpy(b->lo, t, sizeof b->lo);
    v4_store(t, hi);
    memcpy(b->hi, t, sizeof b->hi);
}

/* exchange *a and *b (possibly the same): two 16-byte moves each way */
static ALWAYS_INLINE void swap_refs(isect_prim_ref *a, isect_prim_ref *b)
{
#if defined(__SSE2__)
    _Static_assert(sizeof(isect_prim_ref) == 32, "two 16-byte halves");
    const __m128i a0 = _mm_loadu_si128((const __m128i *)a), a1 = _mm_loadu_si128((const __m128i *)a + 1);
    const __m128i b0 = _mm_loadu_si128((const __m128i *)b), b1 = _mm_loadu_si128((const __m128i *)b + 1);
    _mm_storeu_si128((__m128i *)a, b0);
    _mm_storeu_si128((__m128i *)a + 1, b1);
    _mm_storeu_si128((__m128i *)b, a0);
    _mm_storeu_si128((__m128i *)b + 1, a1);
#else
    const isect_prim_ref t = *a;
    *a = *b;
    *b = t;
#endif
}

/* A box and centroid box being folded, 4-wide (bounds_of's order). */
typedef struct fold {
    v4 lo, hi, clo, chi;
} fold;

static inline void fold_init(fold *f)
{
    f->lo = f->clo = v4_set1(INFINITY);
    f->hi = f->chi = v4_set1(-INFINITY);
}

/* fold refs[0, n) into f, in order */
static inline void fold_refs(fold *f, const isect_prim_ref *refs, size_t n)
{
    v4 lo = f->lo, hi = f->hi, clo = f->clo, chi = f->chi;
    for (size_t i = 0; i < n; i++) {
        const v4 l = v4_load3(refs[i].lo), h = v4_load3(refs[i].hi), ce = v4_centroid(l, h);
        lo = v4_min(lo, l);
        hi = v4_max(hi, h);
        clo = v4_min(clo, ce);
        chi = v4_max(chi, ce);
    }
    f->lo = lo, f->hi = hi, f->clo = clo, f->chi = chi;
}

/* fold g into f (g's values taken on ties, as if folded after f's) */
static inline void fold_merge(fold *f, const fold *g)
{
    f->lo = v4_min(f->lo, g->lo);
    f->hi = v4_max(f->hi, g->hi);
    f->clo = v4_min(f->clo, g->clo);
    f->chi = v4_max(f->chi, g->chi);
}

static inline void fold_out(const fold *f, bbox *b, bbox *c)
{
    v4_to_box(f->lo, f->hi, b);
    v4_to_box(f->clo, f->chi, c);
}

/* the bin coordinate of centroid c on every axis, clamped to [0, nb - 1]
 * (NaN -> 0); its truncation is the bin */
static inline v4 bin_coord(v4 c, v4 origin, v4 scale, v4 top)
{
    return v4_min(v4_max(v4_mul(v4_sub(c, origin), scale), v4_set1(0.0f)), top);
}
/* one lane of bin_coord, the same float operations (max and min in the
 * operand order of maxps and minps) */
static inline float bin_coord1(float c, float origin, float scale, float top)
{
    const float x = (c - origin) * scale, y = x > 0.0f ? x : 0.0f;
    return y < top ? y : top;
}

#endif /* ISECT_BVH_V4_H */
