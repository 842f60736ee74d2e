/*
 * triangles.c — indexed triangle meshes: adding one to a scene (shared or
 * copied buffers), per-triangle bounds and validity (and the BVH's
 * references), and the hit's normal.
 */
#include "internal.h"

#include <float.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

isect_status isect_scene_add_triangles(isect_scene *s, const float *vertices, size_t vertex_count,
                                       size_t vertex_stride, const uint32_t *indices,
                                       size_t triangle_count, unsigned flags, uint32_t *geom_id)
{
    static const char *fn = "isect_scene_add_triangles";
    if (!s || !vertices || !indices)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn,
                           !s ? "scene" : !vertices ? "vertices" : "indices");
    if (flags & ~(unsigned)ISECT_BUFFER_SHARED)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: unknown flags 0x%x", fn, flags);
    if (vertex_stride == 0)
        vertex_stride = 3 * sizeof(float);
    if (vertex_stride < 3 * sizeof(float) || vertex_stride % sizeof(float) != 0)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT,
                           "%s: vertex stride %zu bytes (must be >= 12 and a multiple of 4)", fn,
                           vertex_stride);
    if (vertex_count == 0 || triangle_count == 0)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: zero %s count", fn,
                           vertex_count == 0 ? "vertex" : "triangle");
    if (vertex_count > UINT32_MAX)
        return isect__fail(ISECT_ERROR_OVERFLOW, "%s: %zu vertices (uint32 indices address at most 2^32)",
                           fn, vertex_count);
    size_t vbytes, ibytes, tmp;
    if (!isect__mul_size(vertex_count - 1, vertex_stride, &tmp) ||
        __builtin_add_overflow(tmp, 3 * sizeof(float), &vbytes) ||
        !isect__mul_size(triangle_count, 3 * sizeof(uint32_t), &ibytes))
        return isect__fail(ISECT_ERROR_OVERFLOW, "%s: buffer size overflows size_t", fn);
    /* the per-scene limit is checked again when appending; checking it here
     * first keeps a huge count from reading (copy mode) past the buffer */
    if (triangle_count > ISECT_MAX_PRIMITIVES)
        return isect__fail(ISECT_ERROR_OVERFLOW, "%s: %zu triangles exceed the limit of %u per scene",
                           fn, triangle_count, ISECT_MAX_PRIMITIVES);
    /* the scene's own checks come before the index scan: adding to a
     * committed scene is INVALID_OPERATION whatever the indices hold */
    if (s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION,
                           "%s: the scene is committed and can no longer change", fn);
    bool shared = flags & ISECT_BUFFER_SHARED;
    if (!shared) {
        /* copied data can be checked now, which names the culprit early */
        for (size_t i = 0; i < 3 * triangle_count; i++)
            if (indices[i] >= vertex_count)
                return isect__fail(ISECT_ERROR_OUT_OF_RANGE,
                                   "%s: triangle %zu uses vertex %u, but there are %zu vertices", fn,
                                   i / 3, indices[i], vertex_count);
    }
    isect_geometry *g;
    isect_status st = isect__scene_append(s, ISECT_GEOM_TRIANGLES, triangle_count, fn, &g);
    if (st != ISECT_OK)
        return st;
    g->vertex_count = vertex_count;
    g->vertex_stride = vertex_stride;
    if (shared) {
        g->vertices = vertices;
        g->indices = indices;
    } else {
        /* copy the vertices packed (stride 12) */
        size_t packed;
        if (!isect__mul_size(vertex_count, 3 * sizeof(float), &packed))
            return isect__fail(ISECT_ERROR_OVERFLOW, "%s: buffer size overflows size_t", fn);
        float *v = isect__alloc(&s->alloc, packed);
        uint32_t *ix = v ? isect__scene_copy(s, indices, ibytes) : NULL;
        if (!v || !ix) {
            isect__free(&s->alloc, v);
            s->geom_count--;
            s->prim_count -= triangle_count;
            return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory copying %zu bytes", fn,
                               packed + ibytes);
        }
        for (size_t i = 0; i < vertex_count; i++)
            memcpy(v + 3 * i, (const char *)vertices + i * vertex_stride, 3 * sizeof(float));
        g->vertices = v;
        g->vertex_stride = 3 * sizeof(float);
        g->indices = ix;
        g->owned_a = v;
        g->owned_b = ix;
    }
    (void)vbytes;
    if (geom_id)
        *geom_id = g->id;
    return ISECT_OK;
}

/* Is x*y == z*w exactly?  fma gives the rounding error of each product, and
 * a product is the unique pair (rounded, error) of a round-to-nearest
 * expansion, so equal pairs mean equal products. */
static bool exact_products_equal(double x, double y, double z, double w)
{
    double p = x * y, q = z * w;
    if (p != q)
        return false;
    return fma(x, y, -p) == fma(z, w, -q);
}

/* (b - a) x (c - a) == 0 exactly: the corners are collinear.  The
 * differences of floats are exact in double (short of exponent gaps beyond
 * 29 bits, where this degrades to a near-zero test); the cross product is
 * first evaluated plainly and only the candidates that could be zero go to
 * the exact comparison. */
static bool zero_area(const float *a, const float *b, const float *c)
{
    double e1[3], e2[3];
    for (int i = 0; i < 3; i++) {
        e1[i] = (double)b[i] - a[i];
        e2[i] = (double)c[i] - a[i];
    }
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        double x = e1[j] * e2[k], y = e1[k] * e2[j];
        /* |fl(x - y) - (exact)| <= 3 ulps of max(|x|, |y|): a bigger
         * difference proves a nonzero component */
        if (fabs(x - y) > 0x1p-50 * fmax(fabs(x), fabs(y)))
            return false;
    }
    for (int i = 0; i < 3; i++) {
        int j = (i + 1) % 3, k = (i + 2) % 3;
        if (!exact_products_equal(e1[j], e2[k], e1[k], e2[j]))
            return false;
    }
    return true;
}

bool isect__triangle_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3])
{
    const uint32_t *ix = isect__triangle(g, prim);
    const float *p[3] = {isect__vertex(g, ix[0]), isect__vertex(g, ix[1]), isect__vertex(g, ix[2])};
    for (int k = 0; k < 3; k++) {
        for (int i = 0; i < 3; i++)
            if (!isfinite(p[k][i]))
                return false;
    }
    /* two equal corners: U + V + W is exactly 0 in the watertight test, so
     * the triangle can never hit; leave it out of the acceleration structure */
    for (int k = 0; k < 3; k++) {
        const float *x = p[k], *y = p[(k + 1) % 3];
        if (x[0] == y[0] && x[1] == y[1] && x[2] == y[2])
            return false;
    }
    /* three distinct collinear corners: zero area too, but the rounding of
     * the ray-space shear makes U + V + W nonzero for most rays, so the
     * watertight test would hit it; it is excluded here instead */
    if (zero_area(p[0], p[1], p[2]))
        return false;
    for (int i = 0; i < 3; i++) {
        lo[i] = isect__minf(p[0][i], isect__minf(p[1][i], p[2][i]));
        hi[i] = isect__maxf(p[0][i], isect__maxf(p[1][i], p[2][i]));
    }
    return true;
}

/*
 * The watertight test works on the corners relative to the ray origin, in
 * float, so the point it hits may lie a few ulps of the largest coordinate
 * off the exact plane: a hit it reports can sit just outside the triangle's
 * exact box (t = 0 on the plane y = 0 for an origin at y = 2^-24 beside
 * corners at 8), and a box test that is exact there (a box flat in y) culls
 * it — the BVH would miss what the scan hits (found by tests/fuzz).  The
 * boxes the BVH is built on are padded by 8 ulps of each triangle's largest
 * coordinate; the BVH's relative slab margin covers the ray origin's share
 * of the error.  The scene's reported bounds stay exact.  A padded bound
 * past +-FLT_MAX is +-inf, not clamped to +-FLT_MAX: a triangle with a
 * corner at FLT_MAX can be hit at a point whose exact coordinate is a hair
 * beyond it, and a box ending at FLT_MAX cut that hit off (found by
 * fuzz_scene: the box's entry came out as -0 on that axis, and a hit at
 * t = -1e-38 culled the box holding the one at t = -0.65).  The builders
 * take infinite boxes as they take infinite user boxes.
 */
/* (the SSE2 triangle_ref below pads three axes at a time, the same float
 * operations) */
void isect__pad_triangle_box(float lo[3], float hi[3])
{
    float m = 0.0f;
    for (int k = 0; k < 3; k++)
        m = isect__maxf(m, isect__maxf(fabsf(lo[k]), fabsf(hi[k])));
    const float pad = m * 0x1p-21f;
    for (int k = 0; k < 3; k++) {
        lo[k] = lo[k] - pad;
        hi[k] = hi[k] + pad;
    }
}

/* Checks triangle i's indices (check: a shared index buffer, read for the
 * first time); false, with *bad set to the first bad index position if it
 * is the chunk's first, when one is out of range. */
static inline bool indices_ok(const isect_geometry *g, size_t i, size_t *bad)
{
    const uint32_t *ix = isect__triangle(g, (uint32_t)i);
    if (ix[0] < g->vertex_count && ix[1] < g->vertex_count && ix[2] < g->vertex_count)
        return true;
    if (*bad == SIZE_MAX)
        *bad = 3 * i + (ix[0] >= g->vertex_count ? 0 : ix[1] >= g->vertex_count ? 1 : 2);
    return false;
}

/*
 * One triangle's reference: its validity (the tests of
 * isect__triangle_bounds), its box merged into the chunk's exact bounds
 * acc, and the box written to r (padded when pad; r's ids are written by
 * the caller, after this).  With SSE2 the same float operations and tie
 * rules three axes at once, so the same boxes: the bounds pass was ~7% of a
 * dragon's commit one scalar coordinate at a time.
 */
#if defined(__SSE2__)
typedef struct box_acc {
    __m128 lo, hi;
} box_acc;

static inline void acc_init(box_acc *acc)
{
    acc->lo = _mm_set1_ps(INFINITY);
    acc->hi = _mm_set1_ps(-INFINITY);
}

static inline void acc_merge_into(const box_acc *acc, float lo[3], float hi[3])
{
    float t[4];
    _mm_storeu_ps(t, acc->lo);
    for (int k = 0; k < 3; k++)
        lo[k] = isect__minf(lo[k], t[k]);
    _mm_storeu_ps(t, acc->hi);
    for (int k = 0; k < 3; k++)
        hi[k] = isect__maxf(hi[k], t[k]);
}

/* p[0..2] in lanes 0..2, lane 3 zero, without reading past p[2] */
static inline __m128 load_corner(const float *p)
{
    return _mm_movelh_ps(_mm_loadl_pi(_mm_setzero_ps(), (const __m64 *)p), _mm_load_ss(p + 2));
}

static inline bool same_corner(__m128 x, __m128 y)
{
    return _mm_movemask_ps(_mm_cmpeq_ps(x, y)) == 0xF;
}

/* Whether the cross product (b - a) x (c - a) of three finite corners
 * (lane 3 zero) is provably nonzero in float, a component a lane
 * (isect__cross_component_nonzero_ps, internal.h).  False sends the
 * triangle to the exact test (zero_area): on Crytek Sponza's commit that
 * test, in double with three fmax calls, was most of a triangle's
 * reference. */
static inline bool area_clearly_nonzero(__m128 a, __m128 b, __m128 c)
{
    const __m128 e = _mm_sub_ps(b, a), f = _mm_sub_ps(c, a);
#define YZX(x) _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 0, 2, 1))
#define ZXY(x) _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 1, 0, 2))
    const __m128 p = _mm_mul_ps(YZX(e), ZXY(f)), q = _mm_mul_ps(ZXY(e), YZX(f));
#undef YZX
#undef ZXY
    return (_mm_movemask_ps(isect__cross_component_nonzero_ps(p, q)) & 7) != 0;
}

static inline bool triangle_ref(const isect_geometry *g, size_t i, bool pad, isect_prim_ref *r, box_acc *acc)
{
    const uint32_t *ix = isect__triangle(g, (uint32_t)i);
    const float *p0 = isect__vertex(g, ix[0]), *p1 = isect__vertex(g, ix[1]), *p2 = isect__vertex(g, ix[2]);
    const __m128 a = load_corner(p0), b = load_corner(p1), c = load_corner(p2);
    /* finite: x - x is +0 for every finite x, NaN for inf and NaN */
    const __m128 d = _mm_add_ps(_mm_add_ps(_mm_sub_ps(a, a), _mm_sub_ps(b, b)), _mm_sub_ps(c, c));
    if (_mm_movemask_ps(_mm_cmpeq_ps(d, _mm_setzero_ps())) != 0xF || same_corner(a, b) || same_corner(b, c) ||
        same_corner(c, a) || (!area_clearly_nonzero(a, b, c) && zero_area(p0, p1, p2)))
        return false;
    __m128 l = _mm_min_ps(a, _mm_min_ps(b, c)), h = _mm_max_ps(a, _mm_max_ps(b, c));
    acc->lo = _mm_min_ps(acc->lo, l);
    acc->hi = _mm_max_ps(acc->hi, h);
    if (pad) { /* isect__pad_triangle_box */
        const __m128 sign = _mm_set1_ps(-0.0f);
        __m128 m = _mm_max_ps(_mm_andnot_ps(sign, l), _mm_andnot_ps(sign, h)); /* lane 3: 0 */
        m = _mm_max_ps(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(1, 0, 3, 2)));
        m = _mm_max_ps(m, _mm_shuffle_ps(m, m, _MM_SHUFFLE(2, 3, 0, 1)));
        const __m128 e = _mm_mul_ps(m, _mm_set1_ps(0x1p-21f));
        l = _mm_sub_ps(l, e);
        h = _mm_add_ps(h, e);
    }
    /* each 16-byte store's lane 3 lands on an id, which the caller writes next */
    _mm_storeu_ps(r->lo, l);
    _mm_storeu_ps(r->hi, h);
    return true;
}
#else
typedef struct box_acc {
    float lo[3], hi[3];
} box_acc;

static inline void acc_init(box_acc *acc)
{
    for (int k = 0; k < 3; k++) {
        acc->lo[k] = INFINITY;
        acc->hi[k] = -INFINITY;
    }
}

static inline void acc_merge_into(const box_acc *acc, float lo[3], float hi[3])
{
    for (int k = 0; k < 3; k++) {
        lo[k] = isect__minf(lo[k], acc->lo[k]);
        hi[k] = isect__maxf(hi[k], acc->hi[k]);
    }
}

static inline bool triangle_ref(const isect_geometry *g, size_t i, bool pad, isect_prim_ref *r, box_acc *acc)
{
    if (!isect__triangle_bounds(g, (uint32_t)i, r->lo, r->hi))
        return false;
    for (int k = 0; k < 3; k++) {
        acc->lo[k] = isect__minf(acc->lo[k], r->lo[k]);
        acc->hi[k] = isect__maxf(acc->hi[k], r->hi[k]);
    }
    if (pad)
        isect__pad_triangle_box(r->lo, r->hi);
    return true;
}
#endif

/* A refit's view of triangle prim (refit.c): its validity by the tests of
 * the bounds pass above, and when valid its corners into c, its exact box
 * and its padded box merged into acc, and its largest |coordinate| into
 * acc->max_abs: triangle_ref's tests and boxes.  acc NULL: only the
 * validity (refit.c's SIMD passes do the rest several lanes at a time and
 * ask this for the validity of a lane their area filter cannot clear;
 * without SSE2 the refit calls this for every lane, with acc). */
bool isect__triangle_refit(const isect_geometry *g, uint32_t prim, float c[3][3], isect_refit_acc *acc)
{
    isect_prim_ref r;
    box_acc exact;
    acc_init(&exact);
    if (!triangle_ref(g, prim, true, &r, &exact))
        return false;
    if (!acc)
        return true; /* only the validity */
    const uint32_t *ix = isect__triangle(g, prim);
    for (int k = 0; k < 3; k++)
        memcpy(c[k], isect__vertex(g, ix[k]), 3 * sizeof(float));
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    acc_merge_into(&exact, lo, hi);
    for (int k = 0; k < 3; k++) {
        acc->lo[k] = isect__minf(acc->lo[k], lo[k]);
        acc->hi[k] = isect__maxf(acc->hi[k], hi[k]);
        acc->max_abs = isect__maxf(acc->max_abs, isect__maxf(fabsf(lo[k]), fabsf(hi[k])));
        acc->plo[k] = isect__minf(acc->plo[k], r.lo[k]);
        acc->phi[k] = isect__maxf(acc->phi[k], r.hi[k]);
    }
    return true;
}

size_t isect__triangle_refs(const isect_geometry *g, size_t begin, size_t end, bool check, bool pad,
                            isect_prim_ref *refs, float lo[3], float hi[3], size_t *bad)
{
    size_t invalid = 0;
    box_acc acc;
    acc_init(&acc);
    for (size_t i = begin; i < end; i++) {
        isect_prim_ref *r = &refs[g->prim_offset + i];
        if (check && !indices_ok(g, i, bad)) {
            g->valid[i] = 0;
            r->geom_id = ISECT_INVALID_ID;
            continue; /* the commit fails: nothing else is read */
        }
        const bool ok = triangle_ref(g, i, pad, r, &acc);
        g->valid[i] = ok;
        r->geom_id = ok ? g->id : ISECT_INVALID_ID;
        r->prim_id = (uint32_t)i;
        invalid += !ok;
    }
    acc_merge_into(&acc, lo, hi);
    return invalid;
}

/*
 * Complete a triangle hit: the geometric normal, and t refined.  The
 * watertight test decides *whether* and *which* triangle is hit, exactly and
 * without gaps, but its t = T/det is a float sum that cancels when the
 * triangle is large and spans the origin's depth (a ray leaving a big floor
 * polygon near another one: 3e-4 relative error seen on Crytek Sponza).  The
 * reported t is therefore recomputed as the ray/plane distance in double,
 * dot(a - o, n) / dot(d, n) with n = (b - a) x (c - a), and kept inside the
 * ray's interval.  Every accelerator finishes through here, so they still
 * agree bit for bit (the wide kernels complete from their copies of the
 * corners, which are the same floats).
 */
void isect__triangle_finish(const isect_geometry *g, const isect_ray *ray, isect_hit *hit)
{
    const uint32_t *ix = isect__triangle(g, hit->prim_id);
    isect__triangle_complete(isect__vertex(g, ix[0]), isect__vertex(g, ix[1]), isect__vertex(g, ix[2]),
                             ray, hit);
}

void isect__triangle_complete(const float a[3], const float b[3], const float c[3],
                              const isect_ray *ray, isect_hit *hit)
{
    float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    float e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    hit->ng[0] = e1[1] * e2[2] - e1[2] * e2[1];
    hit->ng[1] = e1[2] * e2[0] - e1[0] * e2[2];
    hit->ng[2] = e1[0] * e2[1] - e1[1] * e2[0];

    double d1[3], d2[3], n[3];
    for (int i = 0; i < 3; i++) {
        d1[i] = (double)b[i] - a[i];
        d2[i] = (double)c[i] - a[i];
    }
    n[0] = d1[1] * d2[2] - d1[2] * d2[1];
    n[1] = d1[2] * d2[0] - d1[0] * d2[2];
    n[2] = d1[0] * d2[1] - d1[1] * d2[0];
    double num = 0.0, den = 0.0;
    for (int i = 0; i < 3; i++) {
        num += ((double)a[i] - ray->org[i]) * n[i];
        den += (double)ray->dir[i] * n[i];
    }
    if (den == 0.0)
        return; /* the ray lies in the plane: keep the watertight t */
    double t = num / den;
    /* the prepared interval (isect__prepare_ray): finite, so that a t
     * refined past -FLT_MAX is not reported as -inf (fuzz_rays, with the
     * double fallback of robustness.md fix 12 finding such hits) */
    double lo = ray->tmin > -FLT_MAX ? ray->tmin : -FLT_MAX, hi = ray->tmax < FLT_MAX ? ray->tmax : FLT_MAX;
    if (!(t >= lo))
        t = lo;
    if (!(t <= hi))
        t = hi;
    hit->t = (float)t;
}
