/*
 * wide_simd.inc — the 8-lane (256-bit) traversal and leaf kernels, included
 * by wide_avx2.c (compiled with -mavx2) and wide_avx512.c (compiled for
 * AVX-512VL, where the compiler uses mask registers and compress).  Define
 * WIDE_KERNEL_NAME and WIDE_KERNEL_SYMBOL before including.
 */
#include <float.h>
#include <immintrin.h>
#include <string.h>

typedef struct stack_entry {
    uint32_t ref, aux;
    float tnear;
} stack_entry;

#define STACK_SIZE (7 * 64 + 8)

/* Per-ray broadcast constants. */
typedef struct simd_ray {
    __m256 org[3];     /* exact box test: origin */
    __m256d inv_d[3];  /* and 1/dir in double (finite for a denormal dir) */
    /* byte offsets in a node of the near plane arrays of x, y, z, then of
     * the far ones (long: the addressing needs no widening) */
    long plane_off[6]; /* a copy of a row of plane_offsets (see simd_ray_box_init) */
    /* the fast box test (see node_test_fast): near t = b * inv - oi_near,
     * far t = b * inv - oi_far */
    __m256 inv[3], oi_near[3], oi_far[3];
    bool fast;
    /* leaf test, in the ray's permuted axes */
    __m256 okx, oky, okz, Sx, Sy, neg_Sz; /* -Sz: see isect__triangle_watertight */
    /* byte offsets of the kx, ky, kz coordinate rows within a block corner:
     * corner c's row is at c * 96 + off, so the nine loads of a block need
     * three registers, not nine (fewer spills in the traversal loop) */
    long offx, offy, offz;
} simd_ray;

/* plane_off by the direction's sign bits (bit a: axis a negative): the lo
 * row of axis a is at byte 64 a, the hi row at 64 a + 32. */
#define PLANE_OFFSETS(m) \
    {64 * 0 + 32 * ((m) & 1), 64 * 1 + 32 * ((m) >> 1 & 1), 64 * 2 + 32 * ((m) >> 2 & 1), \
     64 * 0 + 32 - 32 * ((m) & 1), 64 * 1 + 32 - 32 * ((m) >> 1 & 1), 64 * 2 + 32 - 32 * ((m) >> 2 & 1)}
static const long plane_offsets[8][6] = {PLANE_OFFSETS(0), PLANE_OFFSETS(1), PLANE_OFFSETS(2), PLANE_OFFSETS(3),
                                        PLANE_OFFSETS(4), PLANE_OFFSETS(5), PLANE_OFFSETS(6), PLANE_OFFSETS(7)};
#undef PLANE_OFFSETS

/* Lane a of v in all eight lanes. */
static inline __m256 lane(__m128 v, int a)
{
    return _mm256_permutevar8x32_ps(_mm256_castps128_ps256(v), _mm256_set1_epi32(a));
}

/* The box test's per-ray constants from the prepared ray's origin o and
 * direction d (lanes 0-2; lane 3 of o is 0, of d 1), in registers. */
static inline __attribute__((always_inline)) void simd_ray_box_init(__m128 o, __m128 d, const isect_wide_bvh *w,
                                                                      simd_ray *q)
{
    /*
     * The fast box test computes a slab distance with one FMA,
     * t = fma(b, inv, -c) with inv = fl(1/d) and c = fl(fl(o * inv) + E)
     * for near distances, fl(fl(o * inv) - E) for far ones.  Against the
     * exact t* = (b - o)/d the four roundings (u = 2^-24) cost at most
     * 2u|t*| + 2u|o/d| + E u to first order, and |t*| <= (M + |o|)/|d| for
     * every plane b of the tree (M = w->max_abs: the boxes nest in the
     * root's).  So the absolute margin E = 8u (M + 2|o|) |inv|, over twice
     * that bound, moves every near distance below t* and every far one
     * above it, whatever their sign: the test is conservative (Ize 2013).
     * One inv serves both sides, so the traversal keeps nine constants in
     * registers, not twelve (the AVX2 kernel has sixteen; with twelve, four
     * were reloaded at every node).  E is 8u of (M + 2|o|)/|d|, a bound on
     * |t*| + |o/d| for every plane of the tree, so it keeps only boxes
     * that close (in t) to meeting the ray.  Magnitudes are kept small
     * enough (< 1e18) that no product overflows or meets 0 * inf, and the
     * bound holds only above the denormal range: a reciprocal 1/d below
     * FLT_MIN (|d| > 2^126) carries fewer bits, so such rays take the exact test
     * (found by fuzz_scene: a ray along -0x1.fffffep+127 from a user box's
     * face missed its hit at t = 0), and E gets an absolute 2^-140 for the
     * roundings that land in the denormal range (each at most 2^-150).
     * Any tmin: the former relative margins needed tmin >= 0 (a negative
     * near distance moved toward 0); these do not, and
     * tests/test_box_margin.c has rays whose hits are at negative t.
     * Other rays take the exact sub-then-multiply test (node_test).
     */
    const float k = 0x1p-21f;
    /* The three axes at once, lane by lane the same float operations as
     * the scalar expressions in the comments (lane 3 is unused). */
    const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), d);              /* 1 / dir */
    const __m128 oi = _mm_mul_ps(o, inv);                              /* org * inv */
    const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 abs_o = _mm_and_ps(o, abs_mask);
    const __m128 inv_abs = _mm_and_ps(inv, abs_mask);
    /* E = k (M + 2|o|) |inv| + 2^-140 */
    const __m128 E = _mm_add_ps(
        _mm_mul_ps(_mm_set1_ps(k), _mm_mul_ps(_mm_add_ps(_mm_set1_ps(w->max_abs), _mm_add_ps(abs_o, abs_o)), inv_abs)),
        _mm_set1_ps((float)ISECT_SLAB_ABS));
    const __m128 c[4] = {
        o,
        inv,
        _mm_add_ps(oi, E), /* near: oi + E */
        _mm_sub_ps(oi, E), /* far: oi - E */
    };
    const __m128 big = _mm_set1_ps(1e18f), normal = _mm_set1_ps(FLT_MIN);
    /* the fast test's conditions, per axis (lane 3: inv 1, o 0, true) */
    const int fast_ok = _mm_movemask_ps(
        _mm_and_ps(_mm_and_ps(_mm_cmplt_ps(inv_abs, big), _mm_cmpge_ps(inv_abs, normal)), _mm_cmplt_ps(abs_o, big)));
    const int neg = _mm_movemask_ps(inv); /* signbit(inv) per axis */
    q->fast = (fast_ok == 15) & (w->max_abs < 1e18f);
    /* the near and far plane arrays of each axis: hi first where the
     * direction is negative; a table by the three sign bits, not a choice
     * (gcc made a branch of the choice for x, mispredicted on incoherent
     * rays) nor the arithmetic (about 25 instructions a ray) */
    memcpy(q->plane_off, plane_offsets[neg & 7], sizeof q->plane_off);
    for (int a = 0; a < 3; a++) {
        q->org[a] = lane(c[0], a);
        q->inv[a] = lane(c[1], a);
        q->oi_near[a] = lane(c[2], a);
        q->oi_far[a] = lane(c[3], a);
    }
    if (!q->fast) {
        /* the exact test's 1/dir in double (the fast test's rays need not
         * pay for the division): finite for a denormal dir, whose float
         * reciprocal overflows (lane 3 of d is 1) */
        const __m256d inv_d = _mm256_div_pd(_mm256_set1_pd(1.0), _mm256_cvtps_pd(d));
        q->inv_d[0] = _mm256_permute4x64_pd(inv_d, 0x00);
        q->inv_d[1] = _mm256_permute4x64_pd(inv_d, 0x55);
        q->inv_d[2] = _mm256_permute4x64_pd(inv_d, 0xAA);
    }
}

/*
 * The kernels' entry from the caller's ray (intersect_ray, occluded_ray):
 * isect__prepare_ray's validity tests and clamped interval, and the box
 * test's constants (simd_ray_box_init), each value loaded once and the
 * checks done on vectors; the same decisions and the same bits in *r.  The
 * rest of the prepared ray (the axes and shear) and the leaf test's
 * constants are simd_ray_leaf_setup's: a closest-hit search makes them at
 * the ray's first leaf (q->offx is -1 until then), an any-hit search at
 * once.  A ray's fixed cost was about 200 instructions of the
 * ~750 a bunny primary ray took (callgrind), most rays there missing the
 * mesh.  False when the ray can never hit (then *r and *q are unusable),
 * exactly when isect__prepare_ray is false.
 */
static inline __attribute__((always_inline)) bool simd_ray_setup(const isect_ray *ray, const isect_wide_bvh *w,
                                                                 isect_ray_prep *r, simd_ray *q)
{
    /* (gcc reads these as two 16-byte loads: a ray the caller has just
     * written field by field then waits for its stores to reach the cache,
     * there being no store-to-load forwarding across them) */
    const float tmin = ray->tmin, tmax = ray->tmax;
    const __m128 ot = _mm_setr_ps(ray->org[0], ray->org[1], ray->org[2], tmin);
    const __m128 dt = _mm_setr_ps(ray->dir[0], ray->dir[1], ray->dir[2], tmax);
    const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff)), flt_max = _mm_set1_ps(FLT_MAX);
    const __m128 ad = _mm_and_ps(dt, abs_mask);
    /* isect__prepare_ray's tests on two vectors: lanes 0-2 org and dir
     * finite (|x| <= FLT_MAX fails for inf and NaN), lane 3 tmin <= tmax
     * (false for a NaN), tmin < inf and tmax > -inf; and not a zero
     * direction (isect__prepare_ray: its largest component is zero) */
    const __m128 finite = _mm_and_ps(_mm_cmple_ps(_mm_and_ps(ot, abs_mask), flt_max), _mm_cmple_ps(ad, flt_max));
    const __m128 interval = _mm_and_ps(_mm_and_ps(_mm_cmple_ps(ot, dt), _mm_cmplt_ps(ot, _mm_set1_ps(INFINITY))),
                                       _mm_cmpgt_ps(dt, _mm_set1_ps(-INFINITY)));
    const int valid = _mm_movemask_ps(_mm_blend_ps(finite, interval, 8));
    const int nonzero = _mm_movemask_ps(_mm_cmpneq_ps(ad, _mm_setzero_ps())) & 7;
    if ((valid != 15) | (nonzero == 0))
        return false;
    /* the prepared ray: the interval clamped to the finite floats (maxps and
     * minps are isect__maxf and isect__minf; lanes 0-2 pass unchanged) */
    _mm_storeu_ps(r->ray.org, _mm_max_ps(ot, _mm_setr_ps(-INFINITY, -INFINITY, -INFINITY, -FLT_MAX)));
    _mm_storeu_ps(r->ray.dir, _mm_min_ps(dt, _mm_setr_ps(INFINITY, INFINITY, INFINITY, FLT_MAX)));
    const __m128 o = _mm_blend_ps(ot, _mm_setzero_ps(), 8), d = _mm_blend_ps(dt, _mm_set1_ps(1.0f), 8);
    simd_ray_box_init(o, d, w, q);
    q->offx = -1; /* no leaf constants yet (simd_ray_leaf_setup) */
    return true;
}

/*
 * Whether this ray's float leaf test could overflow on some triangle of the
 * tree: isect__triangle_watertight then redoes the test in double, which
 * the SIMD leaf test does not, so such rays take the scalar kernel, which
 * gives the scan's answers.  With every corner's coordinates relative to
 * the origin at most M (the tree's largest triangle coordinate plus the
 * origin's), |sheared x, y| <= 2M (|Sx|, |Sy| <= 1), the edge functions are
 * at most 8M^2, det 24M^2 and T 24|Sz|M^3, each up to a few roundings.  The
 * test asks for 48|Sz|M^3 <= FLT_MAX / 2 with M <= 1.5e12 (so that M^3 and
 * 48 M^2 are far inside the float range): a factor 4 over the bound, for
 * those roundings and for the roundings of the test itself.  Rays that fail
 * it have an origin or triangles beyond about 1e12, or a direction whose
 * largest component is very short for the scene's size.
 * simd_ray_leaf_setup first tries a quicker sufficient form (origin within
 * ISECT_LEAF_SAFE_ORIGIN, |Sz| within the tree's leaf_sz_limit).
 */
static inline bool leaf_test_may_overflow(const isect_ray_prep *r, const isect_wide_bvh *w)
{
    if (w->tri_max_abs == 0.0f)
        return false; /* no triangles (a valid one has a nonzero coordinate) */
    const float *o = r->ray.org;
    const float x = fabsf(o[0]), y = fabsf(o[1]), z = fabsf(o[2]); /* finite (isect__prepare_ray) */
    const float xy = x > y ? x : y, m = w->tri_max_abs + (xy > z ? xy : z);
    return !(m <= 1.5e12f && 48.0f * fabsf(r->Sz) * (m * m * m) <= 0.5f * FLT_MAX);
}

/*
 * The leaf test's per-ray constants: the watertight test's axes and shear
 * into *r, as isect__prepare_ray makes them (the same bits), and their
 * broadcasts into *q.  The kernels make them when a ray reaches its first
 * leaf: most rays of a primary set reach none (bunny and dragon: 63% of
 * them, callgrind), and for those these ~50 instructions were a tenth of
 * the ray.
 * True when the ray's float leaf test could overflow on some triangle of
 * the tree (then the scalar kernel takes the ray).
 */
static inline __attribute__((always_inline)) bool simd_ray_leaf_setup(isect_ray_prep *r, const isect_wide_bvh *w,
                                                                      simd_ray *q)
{
    const float *org = r->ray.org, *dir = r->ray.dir; /* the caller's, in lanes 0-2 */
    const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 ad = _mm_and_ps(_mm_loadu_ps(dir), abs_mask);
    /* the axes (isect__axes_from_bits): (ax, ax, ay) > (ay, az, az) in one compare */
    int kx, ky, kz;
    isect__axes_from_bits(_mm_movemask_ps(_mm_cmpgt_ps(_mm_shuffle_ps(ad, ad, _MM_SHUFFLE(3, 1, 0, 0)),
                                                       _mm_shuffle_ps(ad, ad, _MM_SHUFFLE(3, 2, 2, 1)))),
                          &kx, &ky, &kz);
    /* Sx = d[kx] / d[kz], Sy = d[ky] / d[kz], Sz = 1 / d[kz]: one division */
    const __m128 S = _mm_div_ps(_mm_setr_ps(dir[kx], dir[ky], 1.0f, 1.0f), _mm_set1_ps(dir[kz]));
    r->kx = kx;
    r->ky = ky;
    r->kz = kz;
    r->Sx = _mm_cvtss_f32(S);
    r->Sy = _mm_cvtss_f32(_mm_movehdup_ps(S));
    r->Sz = _mm_cvtss_f32(_mm_movehl_ps(S, S));
    q->offx = 32L * kx;
    q->offy = 32L * ky;
    q->offz = 32L * kz;
    q->okx = _mm256_set1_ps(org[kx]);
    q->oky = _mm256_set1_ps(org[ky]);
    q->okz = _mm256_set1_ps(org[kz]);
    q->Sx = _mm256_set1_ps(r->Sx);
    q->Sy = _mm256_set1_ps(r->Sy);
    q->neg_Sz = _mm256_set1_ps(-r->Sz);
    /* the quick form of leaf_test_may_overflow's bound: lanes 0-2
     * |org| <= ISECT_LEAF_SAFE_ORIGIN, lane 3 |Sz| <= leaf_sz_limit (lane 3
     * of S is Sz too; false for a NaN) */
    const __m128 bound = _mm_blend_ps(_mm_set1_ps(ISECT_LEAF_SAFE_ORIGIN), _mm_set1_ps(w->leaf_sz_limit), 8);
    const __m128 abs_o = _mm_and_ps(_mm_loadu_ps(org), abs_mask);
    const bool check = _mm_movemask_ps(_mm_cmple_ps(_mm_blend_ps(abs_o, _mm_and_ps(S, abs_mask), 8), bound)) != 15;
    return __builtin_expect(check, 0) && leaf_test_may_overflow(r, w);
}

/* Bit i set when child box i meets [tmin, tmax]; tnear receives the
 * conservative entry distances.  The rays that take this test (see
 * simd_ray_box_init) may have huge origins or meet huge boxes, where a plane
 * minus the origin can exceed FLT_MAX: in float it would overflow to inf,
 * move the slab to infinity and cull a box a double-precision primitive
 * test (spheres, user geometry) hits, so the slab distances are computed in
 * double, four lanes at a time. */
static inline __m256d lo4(__m256 v) { return _mm256_cvtps_pd(_mm256_castps256_ps128(v)); }
static inline __m256d hi4(__m256 v) { return _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1)); }

static inline unsigned node_test(const isect_node8 *n, const simd_ray *q, __m256 tmin, __m256 tmax,
                                 __m256 *tnear_out)
{
    const char *base = (const char *)n;
    __m256d tnear[2] = {lo4(tmin), hi4(tmin)}, tfar[2] = {lo4(tmax), hi4(tmax)};
    for (int a = 0; a < 3; a++) {
        const __m256d o = lo4(q->org[a]), inv = q->inv_d[a]; /* broadcasts */
        const __m256 nb = _mm256_load_ps((const float *)(base + q->plane_off[a]));
        const __m256 fb = _mm256_load_ps((const float *)(base + q->plane_off[3 + a]));
        const __m256d tn[2] = {_mm256_mul_pd(_mm256_sub_pd(lo4(nb), o), inv), _mm256_mul_pd(_mm256_sub_pd(hi4(nb), o), inv)};
        const __m256d tf[2] = {_mm256_mul_pd(_mm256_sub_pd(lo4(fb), o), inv), _mm256_mul_pd(_mm256_sub_pd(hi4(fb), o), inv)};
        for (int h = 0; h < 2; h++) {
            /* maxpd/minpd return the second operand when either is NaN */
            tnear[h] = _mm256_max_pd(tn[h], tnear[h]);
            tfar[h] = _mm256_min_pd(tf[h], tfar[h]);
        }
    }
    const __m256d up = _mm256_set1_pd(1.0 + ISECT_SLAB_MARGIN), down = _mm256_set1_pd(1.0 - ISECT_SLAB_MARGIN);
    const __m256d abs_margin = _mm256_set1_pd(ISECT_SLAB_ABS);
    unsigned mask = 0;
    __m128 tn_f[2];
    for (int h = 0; h < 2; h++) {
        tnear[h] = _mm256_sub_pd(_mm256_mul_pd(tnear[h], _mm256_blendv_pd(down, up, tnear[h])), abs_margin);
        tfar[h] = _mm256_add_pd(_mm256_mul_pd(tfar[h], _mm256_blendv_pd(up, down, tfar[h])), abs_margin);
        tn_f[h] = _mm256_cvtpd_ps(tnear[h]);
        mask |= (unsigned)_mm256_movemask_pd(_mm256_cmp_pd(tnear[h], tfar[h], _CMP_LE_OQ)) << (4 * h);
    }
    *tnear_out = _mm256_insertf128_ps(_mm256_castps128_ps256(tn_f[0]), tn_f[1], 1);
    return mask;
}

/* The same with one FMA per slab (valid when q->fast; see simd_ray_box_init). */
static inline unsigned node_test_fast(const isect_node8 *n, const simd_ray *q, __m256 tmin, __m256 tmax,
                                      __m256 *tnear_out)
{
    const char *base = (const char *)n;
    __m256 tn[3], tf[3];
    for (int a = 0; a < 3; a++) {
        tn[a] = _mm256_fmsub_ps(_mm256_load_ps((const float *)(base + q->plane_off[a])), q->inv[a], q->oi_near[a]);
        tf[a] = _mm256_fmsub_ps(_mm256_load_ps((const float *)(base + q->plane_off[3 + a])), q->inv[a], q->oi_far[a]);
    }
    __m256 tnear = _mm256_max_ps(_mm256_max_ps(tn[0], tn[1]), _mm256_max_ps(tn[2], tmin));
    __m256 tfar = _mm256_min_ps(_mm256_min_ps(tf[0], tf[1]), _mm256_min_ps(tf[2], tmax));
    *tnear_out = tnear;
    return (unsigned)_mm256_movemask_ps(_mm256_cmp_ps(tnear, tfar, _CMP_LE_OQ));
}

/* The eight lanes of a triangle block: returns the mask of lanes hit with t
 * in [tmin, tmax] and their t, u, v. */
static inline __attribute__((always_inline)) unsigned tri_block_test(const isect_block8 *bl, const simd_ray *q,
                                                                      const isect_ray_prep *r, __m256 tmin,
                                      __m256 tmax, __m256 *t_out, __m256 *u_out, __m256 *v_out)
{
    _Static_assert(sizeof(bl->v[0][0]) == 32 && sizeof(bl->v[0]) == 96, "block corner layout");
    const char *base = (const char *)bl->v;
#define CORNER_ROW(c, off) _mm256_load_ps((const float *)(base + (off) + 96 * (c)))
    /* the corners relative to the origin, in the ray's axes, negated as in
     * isect__triangle_watertight (origin - corner): each corner row is the
     * subtraction's memory operand, where corner - origin took a load and
     * a subtraction */
    const __m256 Akx = _mm256_sub_ps(q->okx, CORNER_ROW(0, q->offx));
    const __m256 Aky = _mm256_sub_ps(q->oky, CORNER_ROW(0, q->offy));
    const __m256 Akz = _mm256_sub_ps(q->okz, CORNER_ROW(0, q->offz));
    const __m256 Bkx = _mm256_sub_ps(q->okx, CORNER_ROW(1, q->offx));
    const __m256 Bky = _mm256_sub_ps(q->oky, CORNER_ROW(1, q->offy));
    const __m256 Bkz = _mm256_sub_ps(q->okz, CORNER_ROW(1, q->offz));
    const __m256 Ckx = _mm256_sub_ps(q->okx, CORNER_ROW(2, q->offx));
    const __m256 Cky = _mm256_sub_ps(q->oky, CORNER_ROW(2, q->offy));
    const __m256 Ckz = _mm256_sub_ps(q->okz, CORNER_ROW(2, q->offz));
#undef CORNER_ROW
    /* shear */
    const __m256 Ax = _mm256_sub_ps(Akx, _mm256_mul_ps(q->Sx, Akz));
    const __m256 Ay = _mm256_sub_ps(Aky, _mm256_mul_ps(q->Sy, Akz));
    const __m256 Bx = _mm256_sub_ps(Bkx, _mm256_mul_ps(q->Sx, Bkz));
    const __m256 By = _mm256_sub_ps(Bky, _mm256_mul_ps(q->Sy, Bkz));
    const __m256 Cx = _mm256_sub_ps(Ckx, _mm256_mul_ps(q->Sx, Ckz));
    const __m256 Cy = _mm256_sub_ps(Cky, _mm256_mul_ps(q->Sy, Ckz));
    /* edge functions */
    __m256 U = _mm256_sub_ps(_mm256_mul_ps(Cx, By), _mm256_mul_ps(Cy, Bx));
    __m256 V = _mm256_sub_ps(_mm256_mul_ps(Ax, Cy), _mm256_mul_ps(Ay, Cx));
    __m256 W = _mm256_sub_ps(_mm256_mul_ps(Bx, Ay), _mm256_mul_ps(By, Ax));
    /*
     * Lanes the float vector test cannot decide take the scalar test itself
     * (isect__triangle_watertight, from the block's exact corner copies, so
     * the same answer as the scan): those with a zero edge function, which
     * it recomputes in double (the paper's fallback), and below those whose
     * T or det is below the normal floats, which it redoes in double.  A
     * lane with a zero edge function has U V W == 0, unless another of them
     * is NaN (see below); so has a lane whose product underflows, so the
     * exact zeros are found only then (one product and compare for the
     * three compares, whose results gcc spilled).
     */
    const __m256 zero = _mm256_setzero_ps();
    unsigned scalar = 0;
    if (__builtin_expect(_mm256_movemask_ps(_mm256_cmp_ps(_mm256_mul_ps(_mm256_mul_ps(U, V), W), zero, _CMP_EQ_OQ)) != 0,
                         0))
        scalar = (unsigned)_mm256_movemask_ps(_mm256_or_ps(
            _mm256_or_ps(_mm256_cmp_ps(U, zero, _CMP_EQ_OQ), _mm256_cmp_ps(V, zero, _CMP_EQ_OQ)),
            _mm256_cmp_ps(W, zero, _CMP_EQ_OQ)));
    /*
     * In the other lanes no edge function is zero, but where another is
     * NaN.  The scalar test's "the signs agree and det != 0" is then "the
     * three sign bits are equal" (det, a sum of nonzero terms of one sign,
     * cannot be zero): the lanes whose (U ^ V) | (U ^ W) has its sign bit
     * clear.  A NaN lane (an empty lane's NaN corners, or an overflow) is
     * taken out here when U is NaN, and otherwise by the t test (det, T and
     * t NaN); the scalar test lets it through to the t test, which rejects
     * it, so the hits are the same, and a block whose only passing lanes
     * are empty ones is left before the division.
     */
    const __m256 differ = _mm256_or_ps(_mm256_xor_ps(U, V), _mm256_xor_ps(U, W));
    const unsigned ok =
        ~scalar & ~(unsigned)_mm256_movemask_ps(differ) & (unsigned)_mm256_movemask_ps(_mm256_cmp_ps(U, U, _CMP_ORD_Q));
    if ((ok | scalar) == 0)
        return 0;
    const __m256 det = _mm256_add_ps(_mm256_add_ps(U, V), W);
    const __m256 Az = _mm256_mul_ps(q->neg_Sz, Akz);
    const __m256 Bz = _mm256_mul_ps(q->neg_Sz, Bkz);
    const __m256 Cz = _mm256_mul_ps(q->neg_Sz, Ckz);
    const __m256 T = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(U, Az), _mm256_mul_ps(V, Bz)), _mm256_mul_ps(W, Cz));
    const __m256 rcp = _mm256_div_ps(_mm256_set1_ps(1.0f), det);
    const __m256 t = _mm256_mul_ps(T, rcp);
    unsigned mask =
        ok & (unsigned)_mm256_movemask_ps(_mm256_and_ps(_mm256_cmp_ps(t, tmin, _CMP_GE_OQ), _mm256_cmp_ps(t, tmax, _CMP_LE_OQ)));
    /* the lanes whose T or det is below the normal floats (minps returns
     * its second operand, |det|, when |T| is NaN, so such a lane with a
     * tiny det goes too: the scalar test's answer is right for any lane) */
    const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff)), fmin = _mm256_set1_ps(FLT_MIN);
    scalar |= ok & (unsigned)_mm256_movemask_ps(_mm256_cmp_ps(
                       _mm256_min_ps(_mm256_and_ps(T, abs_mask), _mm256_and_ps(det, abs_mask)), fmin, _CMP_LT_OQ));
    if (__builtin_expect(scalar != 0, 0)) {
        float ts[8], us[8], vs[8];
        _mm256_storeu_ps(ts, t);
        _mm256_storeu_ps(us, _mm256_mul_ps(V, rcp));
        _mm256_storeu_ps(vs, _mm256_mul_ps(W, rcp));
        const float lo = _mm256_cvtss_f32(tmin), hi = _mm256_cvtss_f32(tmax);
        for (unsigned m = scalar; m; m &= m - 1) {
            const int l = __builtin_ctz(m);
            float a[3], b[3], c[3];
            isect__block_corners(bl, l, a, b, c);
            if (isect__triangle_watertight(r, a, b, c, lo, hi, &ts[l], &us[l], &vs[l]))
                mask |= 1u << l;
            else
                mask &= ~(1u << l);
        }
        *t_out = _mm256_loadu_ps(ts);
        *u_out = _mm256_loadu_ps(us);
        *v_out = _mm256_loadu_ps(vs);
        return mask;
    }
    if (mask) {
        *t_out = t;
        *u_out = _mm256_mul_ps(V, rcp);
        *v_out = _mm256_mul_ps(W, rcp);
    }
    return mask;
}

/* Where the best hit so far came from: a triangle block lane (completed by
 * the kernel) or NULL (a generic primitive, completed by the caller). */
typedef struct best_source {
    const isect_block8 *block;
    int lane;
} best_source;

/* The spheres and user primitives of a leaf (its generic blocks, after the
 * triangle blocks): out of line, so that the traversal loop keeps its
 * broadcast ray constants in registers across the common, triangle-only
 * leaves (a call would spill and reload all of them). */
static __attribute__((noinline)) bool leaf_generic_intersect(const isect_scene *s, const isect_block8 *bl,
                                                           uint32_t nblocks, const isect_ray_prep *r,
                                                           isect_hit *best)
{
    bool took = false;
    for (uint32_t k = 0; k < nblocks; k++, bl++)
        for (int l = 0; l < ISECT_WIDE && bl->geom_id[l] != ISECT_INVALID_ID; l++)
            took |= isect__prim_intersect(&s->geoms[bl->geom_id[l]], bl->prim_id[l], r, best);
    return took;
}

static __attribute__((noinline)) bool leaf_generic_occluded(const isect_scene *s, const isect_block8 *bl,
                                                          uint32_t nblocks, const isect_ray_prep *r)
{
    for (uint32_t k = 0; k < nblocks; k++, bl++)
        for (int l = 0; l < ISECT_WIDE && bl->geom_id[l] != ISECT_INVALID_ID; l++)
            if (isect__prim_occluded(&s->geoms[bl->geom_id[l]], bl->prim_id[l], r))
                return true;
    return false;
}

/* The triangle blocks of a leaf, merged into *best (inlined into the
 * traversal loop). */
static inline __attribute__((always_inline)) void
leaf_triangles_intersect(const isect_block8 *bl, uint32_t ntri, const simd_ray *q, const isect_ray_prep *r, __m256 tmin,
                         isect_hit *best, best_source *src)
{
    for (uint32_t k = 0; k < ntri; k++, bl++) {
        __m256 t, u, v;
        unsigned mask = tri_block_test(bl, q, r, tmin, _mm256_set1_ps(best->t), &t, &u, &v);
        if (!mask)
            continue;
        float ts[8], us[8], vs[8];
        _mm256_storeu_ps(ts, t);
        _mm256_storeu_ps(us, u);
        _mm256_storeu_ps(vs, v);
        for (; mask; mask &= mask - 1) {
            int l = __builtin_ctz(mask);
            if (isect__take_if_closer(best, ts[l], us[l], vs[l], bl->geom_id[l], bl->prim_id[l]))
                *src = (best_source){bl, l};
        }
    }
}

static inline __attribute__((always_inline)) bool
leaf_triangles_occluded(const isect_block8 *bl, uint32_t ntri, const simd_ray *q, const isect_ray_prep *r, __m256 tmin,
                        __m256 tmax)
{
    for (uint32_t k = 0; k < ntri; k++, bl++) {
        __m256 t, u, v;
        if (tri_block_test(bl, q, r, tmin, tmax, &t, &u, &v))
            return true;
    }
    return false;
}

/* A node with several hit children (the first is lane i, the others in
 * mask): returns the one to visit next, the nearest (nearest = true) or
 * the farthest, kept in registers (pushing it and popping it straight back
 * would put a store-to-load forward on the path to the next node's load),
 * and pushes the others sorted so that the next best is on top. */
static inline __attribute__((always_inline)) stack_entry
push_hit_children(const isect_node8 *n, int i, unsigned mask, __m256 tn, stack_entry *stack, int *sp,
                  const bool nearest)
{
    float tns[8];
    _mm256_storeu_ps(tns, tn);
    const int base = *sp;
    int top = base;
    stack_entry cur = {n->child[i], n->aux[i], tns[i]};
    for (; mask; mask &= mask - 1) {
        i = __builtin_ctz(mask);
        stack_entry c = {n->child[i], n->aux[i], tns[i]};
        if (nearest ? c.tnear < cur.tnear : c.tnear > cur.tnear) {
            const stack_entry t = cur;
            cur = c;
            c = t;
        }
        int j = top++;
        while (j > base && (nearest ? stack[j - 1].tnear < c.tnear : stack[j - 1].tnear > c.tnear)) {
            stack[j] = stack[j - 1];
            j--;
        }
        stack[j] = c;
    }
    *sp = top;
    return cur;
}

/*
 * The hit's completion from lane l of its block: isect__triangle_complete
 * (triangles.c) in vector form, with the same operations in the same order
 * (float normal, then the ray/plane distance in double, accumulated from
 * 0.0 lane by lane, clamped to the prepared interval), so the same bits;
 * 122 scalar instructions per hit there (callgrind), about a fifth of a
 * primary ray's.  ray is the prepared ray (isect__prepare_ray), whose
 * interval is already within +-FLT_MAX.
 */
static inline void simd_complete(const isect_block8 *bl, int l, const isect_ray *ray, isect_hit *hit)
{
    const float *v = &bl->v[0][0][l]; /* corner c, axis k at v[8 (3 c + k)] */
    const __m128 a = _mm_setr_ps(v[0], v[8], v[16], 0.0f);
    const __m128 b = _mm_setr_ps(v[24], v[32], v[40], 0.0f);
    const __m128 c = _mm_setr_ps(v[48], v[56], v[64], 0.0f);
#define YZX(x) _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 0, 2, 1))
#define ZXY(x) _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 1, 0, 2))
    const __m128 e1 = _mm_sub_ps(b, a), e2 = _mm_sub_ps(c, a);
    const __m128 ng = _mm_sub_ps(_mm_mul_ps(YZX(e1), ZXY(e2)), _mm_mul_ps(ZXY(e1), YZX(e2)));
#undef YZX
#undef ZXY
    _mm_storel_pi((__m64 *)hit->ng, ng);
    _mm_store_ss(&hit->ng[2], _mm_movehl_ps(ng, ng));
    const __m256d A = _mm256_cvtps_pd(a), B = _mm256_cvtps_pd(b), C = _mm256_cvtps_pd(c);
    const __m256d d1 = _mm256_sub_pd(B, A), d2 = _mm256_sub_pd(C, A);
#define YZX(x) _mm256_permute4x64_pd(x, _MM_SHUFFLE(3, 0, 2, 1))
#define ZXY(x) _mm256_permute4x64_pd(x, _MM_SHUFFLE(3, 1, 0, 2))
    const __m256d n = _mm256_sub_pd(_mm256_mul_pd(YZX(d1), ZXY(d2)), _mm256_mul_pd(ZXY(d1), YZX(d2)));
#undef YZX
#undef ZXY
    const __m256d O = _mm256_cvtps_pd(_mm_setr_ps(ray->org[0], ray->org[1], ray->org[2], 0.0f));
    const __m256d D = _mm256_cvtps_pd(_mm_setr_ps(ray->dir[0], ray->dir[1], ray->dir[2], 0.0f));
    const __m256d pn = _mm256_mul_pd(_mm256_sub_pd(A, O), n), pd = _mm256_mul_pd(D, n);
    /* the scalar loop's sums: ((0.0 + x0) + x1) + x2 (the 0.0 turns a -0 first term into +0) */
    const __m128d pn01 = _mm256_castpd256_pd128(pn), pn23 = _mm256_extractf128_pd(pn, 1);
    const __m128d pd01 = _mm256_castpd256_pd128(pd), pd23 = _mm256_extractf128_pd(pd, 1);
    const double num = ((0.0 + _mm_cvtsd_f64(pn01)) + _mm_cvtsd_f64(_mm_unpackhi_pd(pn01, pn01))) + _mm_cvtsd_f64(pn23);
    const double den = ((0.0 + _mm_cvtsd_f64(pd01)) + _mm_cvtsd_f64(_mm_unpackhi_pd(pd01, pd01))) + _mm_cvtsd_f64(pd23);
    if (den == 0.0)
        return; /* the ray lies in the plane: keep the watertight t */
    double t = num / den;
    const double lo = ray->tmin, hi = ray->tmax;
    if (!(t >= lo))
        t = lo;
    if (!(t <= hi))
        t = hi;
    hit->t = (float)t;
}

static inline __attribute__((always_inline)) bool
intersect_impl(const isect_scene *s, const isect_wide_bvh *w, isect_ray_prep *r, simd_ray *q, isect_hit *best,
               const bool fast)
{
    best_source src = {NULL, 0};
    const __m256 tmin = _mm256_set1_ps(r->ray.tmin);
    stack_entry stack[STACK_SIZE];
    int sp = 0;
    /* the cull limit of best->t, kept up to date by the leaf test */
    float limit = isect__cull_limit(best->t);
    __m256 tmax = _mm256_set1_ps(limit);
    /* the root first, not through the stack (its store and reload were on
     * the path to the first node's load) */
    stack_entry e = {w->root, w->root_aux, -INFINITY};
    for (;;) {
        /* descend through inner nodes, nearest child first */
        while (!(e.ref & ISECT_CHILD_LEAF)) {
            const isect_node8 *n = &w->nodes[e.ref];
            __m256 tn;
            unsigned mask = fast ? node_test_fast(n, q, tmin, tmax, &tn) : node_test(n, q, tmin, tmax, &tn);
            if (mask == 0)
                goto next;
            int i = __builtin_ctz(mask);
            mask &= mask - 1;
            if (mask == 0) { /* one child: no stack traffic */
                e = (stack_entry){n->child[i], n->aux[i],
                                  _mm256_cvtss_f32(_mm256_permutevar8x32_ps(tn, _mm256_set1_epi32(i)))};
                continue;
            }
            /* several: the nearest is visited next, the others pushed */
            e = push_hit_children(n, i, mask, tn, stack, &sp, true);
        }
        {
            const isect_block8 *bl = &w->blocks[e.ref & ~ISECT_CHILD_LEAF];
            const uint32_t ntri = e.aux & 0xFF, ngen = (e.aux >> 8) & 0xFF;
            if (__builtin_expect(q->offx < 0, 0)) {
                /* the first leaf: *best is still the miss it came in as */
                if (simd_ray_leaf_setup(r, w, q))
                    return isect__wide_kernel_scalar.intersect(s, w, r, best);
            }
            leaf_triangles_intersect(bl, ntri, q, r, tmin, best, &src);
            if (__builtin_expect(ngen != 0, 0) && leaf_generic_intersect(s, bl + ntri, ngen, r, best))
                src = (best_source){NULL, 0};
            limit = isect__cull_limit(best->t);
            tmax = _mm256_set1_ps(limit);
        }
    next:
        /* the next entry not entered beyond the limit */
        do {
            if (sp == 0)
                goto done;
            e = stack[--sp];
        } while (e.tnear > limit);
    }
done:
    if (!src.block)
        return false;
    simd_complete(src.block, src.lane, &r->ray, best);
    return true;
}

/* A prepared ray's search in a nonempty tree (*hit a miss on entry). */
static inline __attribute__((always_inline)) bool trace_prepared(const isect_scene *s, const isect_wide_bvh *w,
                                                                 isect_ray_prep *r, simd_ray *q, isect_hit *hit)
{
    hit->t = r->ray.tmax; /* the prepared (finite) end of the segment */
    return q->fast ? intersect_impl(s, w, r, q, hit, true) : intersect_impl(s, w, r, q, hit, false);
}

/* From the caller's ray (see isect_wide_kernel.intersect_ray): *hit is a
 * miss on entry and stays one for a ray that can never hit. */
static bool simd_intersect_ray(const isect_scene *s, const isect_wide_bvh *w, const isect_ray *ray, isect_hit *hit)
{
    isect_ray_prep r;
    simd_ray q;
    return simd_ray_setup(ray, w, &r, &q) && w->root != ISECT_CHILD_EMPTY && trace_prepared(s, w, &r, &q, hit);
}

static inline __attribute__((always_inline)) bool
occluded_impl(const isect_scene *s, const isect_wide_bvh *w, isect_ray_prep *r, simd_ray *q, const bool fast)
{
    const __m256 tmin = _mm256_set1_ps(r->ray.tmin), tmax = _mm256_set1_ps(r->ray.tmax);
    stack_entry stack[STACK_SIZE];
    int sp = 0;
    stack[sp++] = (stack_entry){w->root, w->root_aux, -INFINITY};
    while (sp > 0) {
        stack_entry e = stack[--sp];
        while (!(e.ref & ISECT_CHILD_LEAF)) {
            const isect_node8 *n = &w->nodes[e.ref];
            __m256 tn;
            unsigned mask = fast ? node_test_fast(n, q, tmin, tmax, &tn) : node_test(n, q, tmin, tmax, &tn);
            if (mask == 0)
                goto next;
            int i = __builtin_ctz(mask);
            mask &= mask - 1;
            if (mask == 0) {
                e = (stack_entry){n->child[i], n->aux[i], 0.0f};
                continue;
            }
            /*
             * Several children: farthest first.  A shadow ray starts on a
             * surface, and the boxes it enters first mostly hold that surface
             * and its neighbours, which cannot block it; the far boxes, toward
             * the light, find a blocker sooner.  Measured: +24% on Crytek
             * Sponza's shadow rays against lane order, bunny and dragon
             * unchanged (BENCHMARKS.md); nearest first was 40% slower.
             */
            e = push_hit_children(n, i, mask, tn, stack, &sp, false);
        }
        {
            const isect_block8 *bl = &w->blocks[e.ref & ~ISECT_CHILD_LEAF];
            const uint32_t ntri = e.aux & 0xFF, ngen = (e.aux >> 8) & 0xFF;
            if (leaf_triangles_occluded(bl, ntri, q, r, tmin, tmax))
                return true;
            if (__builtin_expect(ngen != 0, 0) && leaf_generic_occluded(s, bl + ntri, ngen, r))
                return true;
        }
    next:;
    }
    return false;
}

/* A prepared ray's any-hit search in a nonempty tree. */
static inline __attribute__((always_inline)) bool occluded_prepared(const isect_scene *s, const isect_wide_bvh *w,
                                                                    isect_ray_prep *r, simd_ray *q)
{
    /* at once, not at the first leaf as for closest hits: an any-hit query
     * mostly starts on a surface, in a leaf, and the check at every leaf
     * cost more than it saved (callgrind, shadow sets: bunny 771 -> 759,
     * dragon 841 -> 829, Sponza 992 -> 982 instructions a ray made at once) */
    if (simd_ray_leaf_setup(r, w, q))
        return isect__wide_kernel_scalar.occluded(s, w, r);
    return q->fast ? occluded_impl(s, w, r, q, true) : occluded_impl(s, w, r, q, false);
}

static bool simd_occluded_ray(const isect_scene *s, const isect_wide_bvh *w, const isect_ray *ray)
{
    isect_ray_prep r;
    simd_ray q;
    return simd_ray_setup(ray, w, &r, &q) && w->root != ISECT_CHILD_EMPTY && occluded_prepared(s, w, &r, &q);
}

/*
 * Batches (query.c's isect_intersect and isect_occluded, a chunk of rays at
 * a time): per ray exactly simd_intersect_ray or simd_occluded_ray and the
 * query's own end (isect__end_query), in one loop, without intersect_one's
 * indirect call per ray and the calls' entries and exits (about 40 of a
 * bunny primary ray's 650 instructions, callgrind; 5-9% faster on primary
 * rays, BENCHMARKS.md).  Placing ray i + 1's setup before ray i's traversal
 * (two sets of constants used in turn, so that the setup's divisions run
 * while the previous ray traverses) was 1-7% slower: the constants are then
 * read from memory at every node.
 */
static void simd_intersect_batch(const isect_scene *s, const isect_wide_bvh *wp, const isect_ray *rays,
                                 isect_hit *hits, size_t n)
{
    /* a local copy: the hit records' float stores may alias the tree's
     * fields for the compiler, which then reloads them for every ray and
     * at every return to the node loop; the copy's cannot be */
    const isect_wide_bvh wc = *wp, *w = &wc;
    for (size_t i = 0; i < n; i++) {
        isect_hit *hit = &hits[i];
        isect__set_miss(hit);
        isect_ray_prep r;
        simd_ray q;
        const bool completed = simd_ray_setup(&rays[i], w, &r, &q) && w->root != ISECT_CHILD_EMPTY &&
                               trace_prepared(s, w, &r, &q, hit);
        isect__end_query(s, &rays[i], hit, completed);
    }
}

static void simd_occluded_batch(const isect_scene *s, const isect_wide_bvh *wp, const isect_ray *rays,
                                bool *occluded, size_t n)
{
    const isect_wide_bvh wc = *wp, *w = &wc; /* as in simd_intersect_batch */
    for (size_t i = 0; i < n; i++) {
        isect_ray_prep r;
        simd_ray q;
        occluded[i] = simd_ray_setup(&rays[i], w, &r, &q) && w->root != ISECT_CHILD_EMPTY &&
                      occluded_prepared(s, w, &r, &q);
    }
}

/* Only the entries from the caller's rays: query.c prepares a ray itself
 * for a kernel without them (the scalar one), never for these. */
const isect_wide_kernel WIDE_KERNEL_SYMBOL = {WIDE_KERNEL_NAME,       NULL, NULL, simd_intersect_ray, simd_occluded_ray,
                                              simd_intersect_batch, simd_occluded_batch};
