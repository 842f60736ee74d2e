/*
 * isect.h — the whole public API of isect, a ray intersection library.
 *
 * A ray is the segment org + t*dir for t in [tmin, tmax] (both ends
 * included).  The direction is never normalised by the library: t is
 * measured in units of dir.  A scene holds geometries (triangle meshes,
 * spheres, user-defined primitives); once committed it is immutable and may
 * be queried from any number of threads at once.
 *
 * Lifecycle (the same as Embree's):
 *     isect_scene *s;  isect_scene_create(&s);
 *     isect_scene_add_triangles(s, ...);  isect_scene_add_spheres(s, ...);
 *     isect_scene_commit(s, NULL);          // builds the BVH
 *     isect_intersect1(s, &ray, &hit);      // closest hit
 *     isect_occluded1(s, &ray, &occluded);  // any hit
 *     isect_scene_release(s);
 *
 * Errors: every call that can fail returns an isect_status; isect_last_error()
 * returns a message describing the most recent failure on the calling thread.
 * The library never prints and never aborts.
 */
#ifndef ISECT_H
#define ISECT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32) && defined(ISECT_SHARED_BUILD)
#define ISECT_API __declspec(dllexport)
#elif defined(__GNUC__)
#define ISECT_API __attribute__((visibility("default")))
#else
#define ISECT_API
#endif

/* ---------------------------------------------------------------- version */

#define ISECT_VERSION_MAJOR 0
#define ISECT_VERSION_MINOR 1
#define ISECT_VERSION_PATCH 0
#define ISECT_VERSION_STRING "0.1.0"
/* MAJOR*10000 + MINOR*100 + PATCH, for compile-time comparisons. */
#define ISECT_VERSION (ISECT_VERSION_MAJOR * 10000 + ISECT_VERSION_MINOR * 100 + ISECT_VERSION_PATCH)

/* The version of the library actually linked (ISECT_VERSION form). */
ISECT_API int isect_version(void);
ISECT_API const char *isect_version_string(void);

/* ---------------------------------------------------------------- errors */

typedef enum isect_status {
    ISECT_OK = 0,
    ISECT_ERROR_INVALID_ARGUMENT = 1,  /* NULL pointer, zero count, bad stride, ... */
    ISECT_ERROR_OUT_OF_MEMORY = 2,     /* an allocation failed; nothing leaked */
    ISECT_ERROR_OUT_OF_RANGE = 3,      /* an index refers past the end of a buffer */
    ISECT_ERROR_OVERFLOW = 4,          /* a count or byte size exceeds the limits below */
    ISECT_ERROR_INVALID_OPERATION = 5, /* e.g. query before commit, add after commit */
    ISECT_ERROR_UNSUPPORTED = 6        /* e.g. a kernel this CPU cannot run */
} isect_status;

/* A static English name for a status ("ISECT_ERROR_OUT_OF_RANGE"). */
ISECT_API const char *isect_status_string(isect_status status);

/* The message of the most recent failed call on this thread ("" if none).
 * The pointer stays valid until the next isect call on this thread. */
ISECT_API const char *isect_last_error(void);

/* --------------------------------------------------------------- limits */

#define ISECT_INVALID_ID 0xFFFFFFFFu
/* Primitives in one scene, summed over its geometries. */
#define ISECT_MAX_PRIMITIVES 0x7FFFFFFFu
/* Geometries in one scene. */
#define ISECT_MAX_GEOMETRIES 0x00FFFFFFu

/* ---------------------------------------------------------- rays and hits */

/* 32 bytes, the layout of a `.rays` record of the benchmark protocol, so an
 * array of rays read from a file can be traced in place. */
typedef struct isect_ray {
    float org[3];
    float tmin;
    float dir[3]; /* any non-zero length; t is in units of dir */
    float tmax;   /* may be +INFINITY */
} isect_ray;

/*
 * The result of a closest-hit query.  On a miss t = +INFINITY, u = v = 0,
 * ng = 0 and every id is ISECT_INVALID_ID.
 *
 *   triangles: hit point = (1-u-v)*v0 + u*v1 + v*v2 (Embree's convention);
 *              ng = (v1-v0) x (v2-v0), not normalised (|ng| = 2*area).
 *   spheres:   with n = (hit - centre)/radius, the outward unit normal,
 *              u = atan2(n.y, n.x)/(2*pi) in [0, 1) (longitude about +z),
 *              v = acos(n.z)/pi in [0, 1] (0 at the +z pole); ng = n.
 *   user:      whatever the intersect callback stored.
 */
typedef struct isect_hit {
    float t;
    float u, v;
    float ng[3];      /* geometric normal, not necessarily unit length */
    uint32_t geom_id; /* as returned by isect_scene_add_* */
    uint32_t prim_id; /* index of the primitive within its geometry */
    uint32_t inst_id; /* reserved for instancing; ISECT_INVALID_ID for now */
} isect_hit;

/* hit point org + t*dir (meaningless on a miss). */
ISECT_API void isect_hit_position(const isect_ray *ray, const isect_hit *hit, float out[3]);

/*
 * Offset a surface point p along its geometric normal n (any length, the
 * side the new ray leaves from) by a few float ulps, so that a secondary ray
 * starting at out with tmin = 0 does not hit the surface it left.  The method
 * of Wächter & Binder, "A Fast and Robust Method for Avoiding
 * Self-Intersection", Ray Tracing Gems (2019), ch. 6: an integer ulp offset
 * away from the origin, a fixed float offset near it.
 */
ISECT_API void isect_offset_ray_origin(const float p[3], const float n[3], float out[3]);

/* --------------------------------------------------------------- memory */

/* Optional per-scene allocator.  aligned_alloc must return memory aligned to
 * `alignment` (a power of two, at most 64) or NULL; release frees it. */
typedef struct isect_allocator {
    void *(*aligned_alloc)(void *user, size_t alignment, size_t size);
    void (*release)(void *user, void *ptr);
    void *user;
} isect_allocator;

/* ----------------------------------------------------------------- scene */

typedef struct isect_scene isect_scene;

/* A new empty scene, using malloc/free. */
ISECT_API isect_status isect_scene_create(isect_scene **out);
/* A new empty scene whose every allocation goes through `allocator`
 * (copied; NULL means malloc/free). */
ISECT_API isect_status isect_scene_create_with_allocator(const isect_allocator *allocator,
                                                         isect_scene **out);
/* Frees the scene and every copy it made.  NULL is allowed. */
ISECT_API void isect_scene_release(isect_scene *scene);

/* Flags for isect_scene_add_triangles / isect_scene_add_spheres. */
enum {
    /* Copy the caller's buffers (the default): they may be freed on return. */
    ISECT_BUFFER_COPY = 0,
    /* Reference the caller's buffers, which must stay alive until the scene
     * is released, and unchanged from a commit (or rebuild) until the next
     * rebuild.  They are read at commit, so they may still be filled
     * between the add call and the commit, and changed (moving vertices:
     * animation) between rebuilds. */
    ISECT_BUFFER_SHARED = 1u << 0
};

/*
 * An indexed triangle mesh.  `vertices` holds vertex_count points of three
 * floats (x, y, z), `vertex_stride` bytes apart (0 means 12; otherwise at
 * least 12 and a multiple of 4).  `indices` holds triangle_count triples of
 * vertex indices.  Indices are checked at commit (at the add call too when
 * copying): one >= vertex_count is ISECT_ERROR_OUT_OF_RANGE.
 * Triangles of zero area and triangles with a non-finite vertex are kept
 * (their prim_id stays) but never hit; isect_scene_stats counts them.
 * Both sides of a triangle count.  On success *geom_id (if not NULL) receives
 * the geometry's id: 0, 1, 2, ... in the order of the add calls.
 */
ISECT_API isect_status isect_scene_add_triangles(isect_scene *scene, const float *vertices,
                                                 size_t vertex_count, size_t vertex_stride,
                                                 const uint32_t *indices, size_t triangle_count,
                                                 unsigned flags, uint32_t *geom_id);

/*
 * Spheres: `spheres` holds count records of four floats (centre x, y, z,
 * radius), `stride` bytes apart (0 means 16; otherwise at least 16 and a
 * multiple of 4).  A sphere with a radius that is not > 0 or a non-finite
 * value never hits.  A ray starting inside a sphere hits its far side.
 */
ISECT_API isect_status isect_scene_add_spheres(isect_scene *scene, const float *spheres,
                                               size_t count, size_t stride, unsigned flags,
                                               uint32_t *geom_id);

/*
 * User geometry: primitives the library knows only through callbacks, the C
 * form of a Surface with an intersect(ray, hit) method.  All callbacks may be
 * called from several threads at once and must be thread-safe.
 *
 * bounds:    required.  Store the box of primitive prim_id.  Called at commit.
 *            A box with NaN or lower > upper excludes the primitive (never hit).
 * intersect: required.  Test primitive prim_id against `ray`, whose tmax is
 *            already shortened to the closest hit found so far.  On a hit with
 *            t in [ray->tmin, ray->tmax], store t, u, v and ng in *hit and
 *            return true; otherwise return false and leave *hit alone.  The
 *            library fills geom_id, prim_id and inst_id itself, and ignores a
 *            returned t outside [tmin, tmax] or NaN.
 * occluded:  optional.  Return true if the primitive has any hit with t in
 *            [tmin, tmax].  When NULL, intersect is used instead.
 */
typedef struct isect_user_geometry {
    void (*bounds)(void *user, uint32_t prim_id, float lower[3], float upper[3]);
    bool (*intersect)(void *user, uint32_t prim_id, const isect_ray *ray, isect_hit *hit);
    bool (*occluded)(void *user, uint32_t prim_id, const isect_ray *ray);
    void *user;
} isect_user_geometry;

ISECT_API isect_status isect_scene_add_user(isect_scene *scene, const isect_user_geometry *geometry,
                                            size_t prim_count, uint32_t *geom_id);

/* -------------------------------------------------------------- building */

typedef enum isect_accel {
    ISECT_ACCEL_BVH = 0, /* bounding volume hierarchy (the default) */
    ISECT_ACCEL_SCAN = 1 /* test every primitive: the exact reference path */
} isect_accel;

typedef enum isect_build_quality {
    ISECT_BUILD_DEFAULT = 0, /* binned SAH, spatial splits near the root: what to use */
    ISECT_BUILD_FAST = 1,    /* coarser, quicker build for per-frame rebuilds */
    ISECT_BUILD_HIGH = 2     /* slower build, faster traversal */
} isect_build_quality;

typedef struct isect_build_options {
    isect_accel accel;
    isect_build_quality quality;
    unsigned max_leaf_size; /* primitives per leaf; 0 = the default */
    unsigned threads;       /* build threads; 0 = every core */
    /* DEFAULT and HIGH: the extra references spatial splits may add
     * (triangles cut at a split plane and referenced from both sides), as a
     * fraction of the primitive count: the tree holds at most
     * (1 + split_budget) * primitives references.  HIGH tries spatial
     * splits at every level, DEFAULT only in its top levels and only where
     * big triangles cross the object splits (architecture; a mesh of small,
     * even triangles gets none).  0 = the default (HIGH 0.5, DEFAULT 0.25);
     * negative = no spatial splits (the plain binned SAH tree); NaN is an
     * invalid argument; values above 3 (including +INFINITY) are taken
     * as 3, since the builder reserves room for every reference it may
     * make. */
    float split_budget;
} isect_build_options;

/* Fill *options with the defaults (the same as passing NULL to commit). */
ISECT_API void isect_build_options_init(isect_build_options *options);

/*
 * Validate every geometry and build the acceleration structure.  After a
 * successful commit the scene is immutable (adding is an error) and
 * queries are allowed from any thread.  A scene with no primitive commits
 * fine and misses every ray.  On failure the scene stays uncommitted and may
 * be committed again or released.
 */
ISECT_API isect_status isect_scene_commit(isect_scene *scene, const isect_build_options *options);

/*
 * Build a committed scene's acceleration structure again, from what its
 * geometries hold now: shared buffers are read again (a per-frame rebuild
 * of moving vertices; the index buffers are checked again too), copied ones
 * are the same.  The options may differ from the commit's.  No query may
 * run on the scene meanwhile.  The rebuild reuses the previous structure's
 * memory, and keeps the memory it frees for the next rebuild: a scene
 * rebuilt once holds its build's working memory until it is released
 * (on the benchmark meshes about 35-45 bytes a triangle more for
 * ISECT_BUILD_DEFAULT, 125-160 for ISECT_BUILD_FAST: bench/rebuild_times),
 * and its later rebuilds touch little fresh memory.  Invalid options are
 * refused with the scene unchanged; any other failure leaves it
 * uncommitted, as a failed commit does.
 */
ISECT_API isect_status isect_scene_rebuild(isect_scene *scene, const isect_build_options *options);

/*
 * Refit a committed scene's BVH to what its geometries hold now, keeping the
 * tree's structure: the leaves' triangle copies are written again and every
 * box is recomputed bottom up (Embree's RTC_BUILD_QUALITY_REFIT).  For
 * deforming meshes whose vertices move in their shared buffers: much
 * faster than a rebuild, and the answers stay exactly the scan's whatever
 * the motion.  But the tree was grouped for the positions it was built
 * at, so queries slow down as the geometry moves away from them: rebuild
 * now and then (every few frames, or when the motion is large).  A tree
 * with spatial splits (ISECT_BUILD_HIGH, and ISECT_BUILD_DEFAULT on scenes
 * with big triangles) keeps the pieces its cut triangles were split into
 * tight as they move, from a box of corner displacements per leaf block
 * (24 bytes a block, allocated by its first refit and kept; without that
 * memory the refit still succeeds, looser), which makes its refit up to
 * 1.5x as slow as one without them (Crytek Sponza's default tree:
 * BENCHMARKS.md, "Refit"); other refits allocate nothing but their
 * threads.  Where a refit cannot keep
 * the tree it rebuilds the scene with its last options instead: when a
 * primitive has become valid or invalid (a triangle collapsed to a line,
 * or one that was degenerate no longer is; a NaN vertex), on the scan,
 * and with ISECT_KERNEL=binary.  Uses the last commit's thread count; no
 * query may run on the scene meanwhile.  A bad shared index leaves the
 * scene uncommitted, as a failed rebuild does.  The statistics keep
 * describing the tree as it was built, except the bounds, build_seconds
 * (the refit's time) and sah_growth (how much the refits have loosened the
 * tree: the measure to rebuild by).
 */
ISECT_API isect_status isect_scene_refit(isect_scene *scene);

typedef struct isect_scene_stats {
    size_t geometry_count;
    size_t primitive_count;         /* every primitive added */
    size_t invalid_primitive_count; /* those that can never hit */
    float bounds_lower[3];          /* box around the valid primitives */
    float bounds_upper[3];          /* (lower > upper when there are none) */
    isect_accel accel;
    double build_seconds;  /* wall time of the acceleration build */
    /* sah_cost .. max_leaf_primitives describe the binary SAH tree the BVH
     * is built as (before it is collapsed into the 8-wide tree queries use) */
    double sah_cost;       /* SAH cost of the tree (0 for the scan) */
    size_t node_count;     /* interior nodes + leaves */
    size_t leaf_count;
    size_t max_depth;
    size_t max_leaf_primitives;
    /* bytes of the acceleration structure queries use (and, once a tree
     * with spatial splits is refitted, the 24 bytes a leaf block that its
     * refits keep) */
    size_t accel_bytes;
    /* primitive references in the tree's leaves: the valid primitive count,
     * more when spatial splits (ISECT_BUILD_HIGH) referenced a triangle from
     * several leaves; 0 for the scan */
    size_t reference_count;
    /* after isect_scene_refit: the SAH cost of the 8-wide tree queries run
     * on (the expected node and leaf-block tests of a ray through the
     * scene's box) over its cost when it was built; 1 after a commit or
     * rebuild (and for the scan, an empty scene or a flat one).  It rises
     * as refits loosen the boxes, and queries slow down by a similar
     * factor, mostly a little less (BENCHMARKS.md, "Refit"): rebuild when
     * it passes what you accept */
    double sah_growth;
} isect_scene_stats;

ISECT_API isect_status isect_scene_get_stats(const isect_scene *scene, isect_scene_stats *stats);

/* --------------------------------------------------------------- queries */

/*
 * Rays that can never hit: any NaN component, an infinite origin or
 * direction, a zero direction, tmin > tmax, tmin = +inf or tmax = -inf.  For
 * those the queries report a miss (not occluded) and return ISECT_OK.  A hit
 * always has a finite t: one whose t is beyond the float range (e.g. along a
 * denormal direction, where t = distance / |dir| overflows) is not a hit.
 *
 * Closest hit: the hit with the smallest t in [tmin, tmax].  When several
 * primitives are hit at exactly the same t, the one with the smallest
 * geom_id, then prim_id, wins, so the answer never depends on traversal order
 * or on the acceleration structure.
 *
 * Errors (with a miss in *hit where hit is not NULL): NULL argument
 * (ISECT_ERROR_INVALID_ARGUMENT), scene not committed
 * (ISECT_ERROR_INVALID_OPERATION).
 */
ISECT_API isect_status isect_intersect1(const isect_scene *scene, const isect_ray *ray, isect_hit *hit);

/* Any hit: *occluded = whether some primitive is hit with t in [tmin, tmax].
 * Stops at the first hit found. */
ISECT_API isect_status isect_occluded1(const isect_scene *scene, const isect_ray *ray, bool *occluded);

/*
 * Batches: hits[i] / occluded[i] for rays[i], i < count, the same answers as
 * the single-ray calls.  threads: 0 = every core, 1 = the calling thread
 * only, n = at most n threads.  count = 0 is allowed and does nothing.
 */
ISECT_API isect_status isect_intersect(const isect_scene *scene, const isect_ray *rays,
                                       isect_hit *hits, size_t count, unsigned threads);
ISECT_API isect_status isect_occluded(const isect_scene *scene, const isect_ray *rays,
                                      bool *occluded, size_t count, unsigned threads);

#ifdef __cplusplus
}
#endif

#endif /* ISECT_H */
