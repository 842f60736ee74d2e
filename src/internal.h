/*
 * internal.h — the library's private data structures and the interfaces
 * between its layers (geometry, acceleration, scene, queries).  Nothing here
 * is installed; the tests include it to reach the oracles and validators.
 */
#ifndef ISECT_INTERNAL_H
#define ISECT_INTERNAL_H

#include "isect.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------ errors */

/* Record a message for isect_last_error() and return `status`. */
isect_status isect__fail(isect_status status, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

/* For the tree validators: format a message into msg (when not NULL) and
 * return ISECT_ERROR_INVALID_OPERATION. */
isect_status isect__validate_fail(char *msg, size_t size, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Is the box [ilo, ihi] inside [olo, ohi]? (false for NaN) */
static inline bool isect__box_inside(const float ilo[3], const float ihi[3], const float olo[3],
                                     const float ohi[3])
{
    for (int k = 0; k < 3; k++)
        if (!(ilo[k] >= olo[k] && ihi[k] <= ohi[k]))
            return false;
    return true;
}

/* min / max of two floats that are not NaN.  fminf/fmaxf are library calls
 * here (their NaN rules keep the compiler from using minss/maxss), and
 * some of these run per ray or per primitive. */
static inline float isect__minf(float a, float b) { return a < b ? a : b; }
static inline float isect__maxf(float a, float b) { return a > b ? a : b; }

#if defined(__SSE2__)
#include <emmintrin.h>

/*
 * The float filter for a nonzero cross product (b - a) x (c - a): given,
 * lane by lane, the two products p = fl(e_j f_k), q = fl(e_k f_j) of one
 * component (e = fl(b - a), f = fl(c - a)), the lanes where that
 * component is provably nonzero.  Each of the three roundings to x =
 * fl(p - q) is a relative error of at most u = 2^-24 or, for a subnormal
 * product, an absolute one of at most 2^-150 (a subnormal difference is
 * exact), so if the exact component were 0, |x| <= (3u + O(u^2)) (|p| +
 * |q|) + 2^-148.  A component with |x| > 4u (|p| + |q|) + 2^-140 (that
 * bound computed in float, which can only round it down by a relative u)
 * is therefore nonzero.  An overflow makes the bound inf or x NaN, and the
 * lane is not cleared.  Triangles not cleared (nearly or exactly
 * collinear) go to the exact test in double (triangles.c, zero_area).
 * The commit (triangles.c) asks it a component a lane, the refit
 * (refit.c) a triangle a lane; refit_avx2.c has its eight-lane twin.
 */
static inline __m128 isect__cross_component_nonzero_ps(__m128 p, __m128 q)
{
    const __m128 sign = _mm_set1_ps(-0.0f);
    const __m128 x = _mm_andnot_ps(sign, _mm_sub_ps(p, q));
    const __m128 bound = _mm_add_ps(
        _mm_mul_ps(_mm_set1_ps(0x1p-22f), _mm_add_ps(_mm_andnot_ps(sign, p), _mm_andnot_ps(sign, q))),
        _mm_set1_ps(0x1p-140f));
    return _mm_cmpgt_ps(x, bound);
}
#endif

/* The largest float not above x and the smallest not below it (x a double,
 * not NaN; beyond the float range the infinity or +-FLT_MAX), as
 * nextafterf after the conversion would give them, without its library
 * call: the neighbour of a nonzero float is its bits' neighbour. */
static inline float isect__float_down(double x)
{
    float f = (float)x;
    if ((double)f > x) { /* f > -inf */
        uint32_t u;
        memcpy(&u, &f, sizeof u);
        u = f == 0.0f ? 0x80000001u : (u >> 31) ? u + 1 : u - 1;
        memcpy(&f, &u, sizeof f);
    }
    return f;
}

static inline float isect__float_up(double x)
{
    float f = (float)x;
    if ((double)f < x) { /* f < inf */
        uint32_t u;
        memcpy(&u, &f, sizeof u);
        u = f == 0.0f ? 1u : (u >> 31) ? u - 1 : u + 1;
        memcpy(&f, &u, sizeof f);
    }
    return f;
}

/* Every box test (binary and wide traversals) also moves its near and far
 * distances out by an absolute 2^-140: no relative margin moves a distance
 * across 0, yet a primitive test that rounds a double t to float can
 * report t = -0 (or a denormal) at or above tmin where the exact slab
 * distance lies just below it: fuzz_scene found a user box whose t of
 * -3e-60 rounds to -0 >= tmin = 0 while its BVH box's far distance is
 * -6e-61, so the BVH culled a hit the scan returns.  2^-140 is far above
 * any such rounding (at most 2^-150) and far below any distance that
 * matters. */
#define ISECT_SLAB_ABS 0x1p-140

/* ------------------------------------------------------------ memory */

/* a*b into *out; false if it does not fit in size_t. */
static inline bool isect__mul_size(size_t a, size_t b, size_t *out)
{
    return !__builtin_mul_overflow(a, b, out);
}

/* 64-byte aligned allocation through the scene's allocator; NULL on
 * failure (size 0 is treated as 1). */
void *isect__alloc(const isect_allocator *alloc, size_t size);
/* Same, for count elements of elem bytes; NULL on overflow too. */
void *isect__alloc_array(const isect_allocator *alloc, size_t count, size_t elem);
void isect__free(const isect_allocator *alloc, void *ptr);
/* Make the array *p (capacity *cap elements of elem bytes, the first used
 * of them in use) hold at least need elements: a new array of
 * max(need, 2 * *cap + 64) with the used ones copied, the old one freed.
 * false (and *p, *cap unchanged) when out of memory. */
bool isect__grow_array(const isect_allocator *alloc, void **p, size_t *cap, size_t used, size_t need,
                       size_t elem);
/* Touch the pages of p[0, bytes), just allocated and about to be written
 * by `threads` threads, each thread its own huge pages (see alloc.c);
 * nothing on one thread or below 1 MiB.  The contents are undefined. */
void isect__prefault(void *p, size_t bytes, unsigned threads);
/* The default allocator (posix_memalign / free). */
extern const isect_allocator isect__default_allocator;

/* ----------------------------------------------------------- threads */

/* Number of online cores (at least 1). */
unsigned isect__core_count(void);
/* 0 -> every core; otherwise min(requested, a sane cap). */
unsigned isect__resolve_threads(unsigned requested);

/* fn(ctx, begin, end) over [0, count) in chunks of `chunk`, on up to
 * `threads` threads (the caller is one of them).  Chunks are handed out
 * dynamically.  If threads cannot be started the caller does all the work,
 * so this always completes. */
typedef void (*isect_range_fn)(void *ctx, size_t begin, size_t end);
void isect__parallel_for(size_t count, size_t chunk, unsigned threads, isect_range_fn fn, void *ctx);
/* *team: a team of threads - 1 workers for the calling thread's
 * parallel-fors of exactly `threads` threads until isect__team_end (the
 * workers wait between them instead of being started for each); NULL (and
 * the calls start their own threads) on one thread, when the thread has
 * one already, or when no worker starts.  false when out of memory. */
typedef struct isect_team isect_team;
bool isect__team_begin(const isect_allocator *alloc, unsigned threads, isect_team **team);
void isect__team_end(isect_team *t);

/* -------------------------------------------------------- geometries */

typedef enum isect_geom_kind {
    ISECT_GEOM_TRIANGLES = 0,
    ISECT_GEOM_SPHERES = 1,
    ISECT_GEOM_USER = 2
} isect_geom_kind;

typedef struct isect_geometry {
    isect_geom_kind kind;
    uint32_t id;
    uint32_t prim_count;
    uint32_t prim_offset;  /* index of prim 0 among the scene's primitives */
    uint8_t *valid;        /* per primitive: 1 if it can hit (set at commit) */

    /* triangles */
    const float *vertices;
    size_t vertex_count;
    size_t vertex_stride;  /* bytes */
    const uint32_t *indices;

    /* spheres: x, y, z, r records */
    const float *spheres;
    size_t sphere_stride;  /* bytes */

    /* user */
    isect_user_geometry user;

    /* buffers copied at the add call (NULL for shared buffers) */
    void *owned_a;
    void *owned_b;
} isect_geometry;

static inline const float *isect__vertex(const isect_geometry *g, uint32_t i)
{
    return (const float *)((const char *)g->vertices + (size_t)i * g->vertex_stride);
}

static inline const float *isect__sphere(const isect_geometry *g, uint32_t i)
{
    return (const float *)((const char *)g->spheres + (size_t)i * g->sphere_stride);
}

static inline const uint32_t *isect__triangle(const isect_geometry *g, uint32_t i)
{
    return g->indices + 3 * (size_t)i;
}

/* Bounds of one primitive; false (and the primitive is invalid, never hit)
 * when its data are not finite or it is degenerate in a way that can never
 * be hit (a triangle whose float cross product is exactly zero: equal or
 * collinear corners; a sphere radius <= 0; a user box with NaN or
 * lower > upper). */
bool isect__triangle_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3]);
bool isect__sphere_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3]);
bool isect__user_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3]);
bool isect__prim_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3]);
/* A valid triangle's exact box widened to the box the BVH holds it in (8
 * ulps of its largest coordinate, triangles.c explains why). */
void isect__pad_triangle_box(float lo[3], float hi[3]);
/* What a refit gathers over triangles (isect__triangle_refit): their exact
 * box, their padded boxes' union, their largest |coordinate|. */
typedef struct isect_refit_acc {
    float lo[3], hi[3];
    float plo[3], phi[3];
    float max_abs;
} isect_refit_acc;
/* (acc NULL: only the validity, c unused) */
bool isect__triangle_refit(const isect_geometry *g, uint32_t prim, float c[3][3], isect_refit_acc *acc);

/* ------------------------------------------------------- prepared rays */

/*
 * Per-ray constants shared by every primitive and box test: the ray itself,
 * the shear constants of the watertight triangle test (Woop, Benthin, Wald,
 * "Watertight Ray/Triangle Intersection", JCGT 2013): kz is the axis of the
 * largest |dir| component, kx, ky the other two, and Sx = dir[kx]/dir[kz],
 * Sy = dir[ky]/dir[kz], Sz = 1/dir[kz].
 */
typedef struct isect_ray_prep {
    isect_ray ray;
    int kx, ky, kz;
    float Sx, Sy, Sz;
} isect_ray_prep;

/* False if the ray can never hit (NaN, infinite org/dir, zero dir,
 * tmin > tmax); then *prep is unusable. */
bool isect__prepare_ray(const isect_ray *ray, isect_ray_prep *prep);

/* The watertight test's axes from the comparisons of |dir|'s components,
 * as the three bits of gt: bit 0 ax > ay, bit 1 ax > az, bit 2 ay > az.
 * kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2): x where bits 0 and
 * 1 are set, else y where bit 0 is clear and bit 2 set, else z; kx, ky the
 * next axes round.  By table: for incoherent rays the branches a compiler
 * makes of the nested choices were mispredicted about once a ray
 * (callgrind --branch-sim), and gcc compiled even the arithmetic form into
 * ~25 instructions with a branch on kz == 2.  The SIMD kernels make gt
 * with one vector compare (wide_simd.inc). */
static inline void isect__axes_from_bits(int gt, int *kx, int *ky, int *kz)
{
    static const uint8_t kx_of[8] = {0, 0, 0, 1, 2, 0, 2, 1}, ky_of[8] = {1, 1, 1, 2, 0, 1, 0, 2},
                         kz_of[8] = {2, 2, 2, 0, 1, 2, 1, 0};
    *kx = kx_of[gt & 7];
    *ky = ky_of[gt & 7];
    *kz = kz_of[gt & 7];
}

static inline void isect__ray_axes(float ax, float ay, float az, int *kx, int *ky, int *kz)
{
    isect__axes_from_bits((ax > ay) | (ax > az) << 1 | (ay > az) << 2, kx, ky, kz);
}

/* ---------------------------------------------------- primitive tests */

/*
 * The production ray/triangle test (Woop et al. 2013).  Returns true when the
 * ray hits the triangle (a, b, c) at t with tmin <= t <= tmax; u, v are the
 * barycentrics of b and c.  Exactly the same float operations in the same
 * order are used by every traversal kernel, so each gets the same bits.
 */
bool isect__triangle_watertight(const isect_ray_prep *r, const float a[3], const float b[3],
                                const float c[3], float tmin, float tmax, float *t, float *u,
                                float *v);

/* The textbook test: solve o + t*d = a + beta*(b-a) + gamma*(c-a) by Cramer's
 * rule, in double precision.  Not watertight; used by the tests to
 * cross-check the production test. */
bool isect__triangle_cramer(const isect_ray *ray, const float a[3], const float b[3],
                            const float c[3], float tmin, float tmax, float *t, float *u,
                            float *v);

/* Ray/sphere by the numerically stable quadratic (Haines et al.,
 * "Precision Improvements for Ray/Sphere Intersection", Ray Tracing Gems
 * 2019, ch. 7), in double.  The smallest root in [tmin, tmax]. */
bool isect__sphere_intersect(const isect_ray *ray, const float sphere[4], float tmin, float tmax,
                             float *t);

/* Is (t, geom, prim) a better closest-hit candidate than *best?  Smaller t
 * wins; equal t falls back to the smaller (geom_id, prim_id), so the answer
 * does not depend on the order in which primitives are visited. */
static inline bool isect__closer(float t, uint32_t geom, uint32_t prim, const isect_hit *best)
{
    if (t != best->t)
        return t < best->t;
    return geom < best->geom_id || (geom == best->geom_id && prim < best->prim_id);
}

/* Test primitive `prim` of g and, when it is closer than *best (per
 * isect__closer, with best->t as the current tmax), store t, u, v, ids in
 * *best (and ng for user geometry).  Returns whether *best changed. */
bool isect__prim_intersect(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r,
                           isect_hit *best);
/* Any hit of primitive `prim` with t in [tmin, tmax]. */
bool isect__prim_occluded(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r);

/* User-geometry parts of isect__prim_intersect / isect__prim_occluded. */
bool isect__user_prim_intersect(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r,
                                isect_hit *best);
bool isect__user_prim_occluded(const isect_geometry *g, uint32_t prim, const isect_ray_prep *r);

/* Per-kind parts of isect__finish_hit. */
void isect__triangle_finish(const isect_geometry *g, const isect_ray *ray, isect_hit *hit);
/* The same from the triangle's corners (ng and the refined t). */
void isect__triangle_complete(const float a[3], const float b[3], const float c[3],
                              const isect_ray *ray, isect_hit *hit);
void isect__sphere_finish(const isect_geometry *g, const isect_ray *ray, isect_hit *hit);

/* After the search: compute ng (and a sphere's u, v) of the hit in *hit.
 * Traversal kernels store only t, u, v and ids. */
void isect__finish_hit(const isect_geometry *g, const isect_ray *ray, isect_hit *hit);

/* A miss record (inline: every query starts with one). */
static inline void isect__set_miss(isect_hit *hit)
{
    hit->t = INFINITY;
    hit->u = hit->v = 0.0f;
    hit->ng[0] = hit->ng[1] = hit->ng[2] = 0.0f;
    hit->geom_id = hit->prim_id = hit->inst_id = ISECT_INVALID_ID;
}

/* ------------------------------------------------------------ scene */

/* One valid primitive as the acceleration builders see it: 32 bytes. */
typedef struct isect_prim_ref {
    float lo[3];
    uint32_t geom_id;
    float hi[3];
    uint32_t prim_id;
} isect_prim_ref;

/* The references of triangles [begin, end) of g, at refs[g->prim_offset + i]
 * (geom_id ISECT_INVALID_ID for one that can never be hit), and g->valid;
 * the exact bounds of the valid ones are merged into lo, hi; pad: the BVH's
 * padded boxes; check: the indices are checked first (*bad: the position of
 * the first out-of-range one, if SIZE_MAX before).  Returns the number of
 * invalid triangles (those with bad indices not counted). */
size_t isect__triangle_refs(const isect_geometry *g, size_t begin, size_t end, bool check, bool pad,
                            isect_prim_ref *refs, float lo[3], float hi[3], size_t *bad);

struct isect_bvh;        /* binary BVH, owned by bvh*.c */
struct isect_wide_bvh;   /* 8-wide BVH collapsed from it, owned by wide*.c */
struct isect_wide_kernel;

/* A size from the environment variable name (decimal digits only, clamped
 * to SIZE_MAX): the builders' overrides for tests and benchmarks.  False
 * when it is unset or not such a number. */
static inline bool isect__env_size(const char *name, size_t *out)
{
    const char *e = getenv(name);
    if (!e || *e < '0' || *e > '9')
        return false;
    char *end;
    unsigned long long v = strtoull(e, &end, 10);
    if (*end != '\0')
        return false;
    *out = v > SIZE_MAX ? SIZE_MAX : (size_t)v;
    return true;
}

/* The large blocks of a scene's commits (reuse.c). */
#define ISECT_REUSE_MIN ((size_t)1 << 20)
#define ISECT_REUSE_SLOTS 32
typedef struct isect_reuse_block {
    void *p;
    size_t bytes; /* as requested */
} isect_reuse_block;
typedef struct isect_reuse {
    isect_allocator user;                       /* the caller's, while a commit runs */
    isect_reuse_block owned[ISECT_REUSE_SLOTS]; /* large blocks in use, allocated by a commit */
    unsigned owned_n;
    isect_reuse_block spare[ISECT_REUSE_SLOTS]; /* large blocks freed, for the taking */
    unsigned spare_n;
    bool keep;  /* keep the spare blocks after this commit (a rebuild) */
    size_t min; /* blocks of at least this many bytes are kept (ISECT_REUSE_MIN) */
} isect_reuse;

struct isect_scene {
    isect_allocator alloc; /* the caller's; during a commit reuse.c's, which forwards to it */
    isect_reuse reuse;
    isect_geometry *geoms;
    uint32_t geom_count;
    size_t geom_capacity;
    size_t prim_count; /* sum over geometries */
    bool committed;
    isect_build_options options;
    isect_scene_stats stats;
    struct isect_bvh *bvh;
    struct isect_wide_bvh *wide;             /* NULL: traverse the binary tree */
    const struct isect_wide_kernel *kernel;  /* the wide tree's traversal kernel */
};

/* The geometry and primitive of scene-wide primitive index x
 * (g->prim_offset + prim_id, x < s->prim_count): a binary search over the
 * geometries' offsets, from geometry *hint (updated; the references of a
 * leaf mostly come from one geometry). */
static inline void isect__prim_of_index(const isect_scene *s, uint32_t x, uint32_t *hint, uint32_t *geom,
                                        uint32_t *prim)
{
    uint32_t g = *hint;
    if (g >= s->geom_count || x < s->geoms[g].prim_offset ||
        (g + 1 < s->geom_count && x >= s->geoms[g + 1].prim_offset)) {
        uint32_t lo = 0, hi = s->geom_count - 1; /* the last geometry whose offset is <= x */
        while (lo < hi) {
            const uint32_t mid = lo + (hi - lo + 1) / 2;
            if (s->geoms[mid].prim_offset <= x)
                lo = mid;
            else
                hi = mid - 1;
        }
        g = *hint = lo;
    }
    *geom = g;
    *prim = x - s->geoms[g].prim_offset;
}

/* Around a commit: s->alloc becomes the reuse allocator (reuse.c), which
 * keeps freed large blocks for later requests; at the end the caller's is
 * back, and the kept blocks are freed unless keep (a rebuild, whose next
 * rebuild takes them).  isect__reuse_free frees the kept blocks. */
void isect__reuse_begin(isect_scene *s, bool keep);
void isect__reuse_end(isect_scene *s);
void isect__reuse_free(isect_scene *s);

/* Append a zeroed geometry of `kind` with prim_count primitives to an
 * uncommitted scene (checks the scene, the limits, and grows the array);
 * *out points into s->geoms until the next append. */
isect_status isect__scene_append(isect_scene *s, isect_geom_kind kind, size_t prim_count,
                                 const char *caller, isect_geometry **out);
/* Copy `bytes` bytes into a new buffer of the scene (NULL on failure). */
void *isect__scene_copy(isect_scene *s, const void *src, size_t bytes);

/* The reference path: every valid primitive of every geometry, in order. */
void isect__scan_intersect(const isect_scene *s, const isect_ray_prep *r, isect_hit *best);
bool isect__scan_occluded(const isect_scene *s, const isect_ray_prep *r);

/* ------------------------------------------------------------- BVH */

/* Build s->bvh over refs[0..count) (count may be 0), an isect__alloc block
 * with room for refs_cap >= count references; ownership passes to the
 * builder, which frees it, on failure too.  Fills the BVH fields of s->stats (sah_cost,
 * node/leaf counts, depth, max_leaf_primitives, accel_bytes); the caller
 * times it.  leaf_copies: make the 48-byte leaf copies the binary traversal
 * needs (otherwise the tree keeps the references, for the collapse into the
 * wide tree). */
isect_status isect__bvh_build(isect_scene *s, isect_prim_ref *refs, size_t count, size_t refs_cap,
                              const isect_build_options *options, bool leaf_copies);
/* The refs_cap to allocate for prim_count primitives: room for the
 * references DEFAULT's spatial splits may add (pages never written are
 * never touched), prim_count otherwise. */
size_t isect__bvh_ref_capacity(const isect_build_options *options, size_t prim_count);
void isect__bvh_release(isect_scene *s);
void isect__bvh_intersect(const isect_scene *s, const isect_ray_prep *r, isect_hit *best);
bool isect__bvh_occluded(const isect_scene *s, const isect_ray_prep *r);

/* The end of a closest-hit query after the search: a miss gets t = inf;
 * a hit the search completed (a kernel's triangle hit, ng and t already
 * refined) gets no instance; any other its ng (and a sphere's u, v) from
 * isect__finish_hit. */
static inline void isect__end_query(const isect_scene *s, const isect_ray *ray, isect_hit *hit, bool completed)
{
    if (hit->geom_id == ISECT_INVALID_ID)
        hit->t = INFINITY;
    else if (completed)
        hit->inst_id = ISECT_INVALID_ID;
    else
        isect__finish_hit(&s->geoms[hit->geom_id], ray, hit);
}

#endif /* ISECT_INTERNAL_H */
