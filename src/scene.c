/*
 * scene.c — the scene object: creation and release, the geometry list, and
 * commit (validate every geometry, compute primitive bounds, build the
 * acceleration structure), and its statistics.
 */
#include "internal.h"
#include "wide.h"
#include "bvh_build.h"

#include <stdlib.h>

#include <float.h>
#include <time.h>

isect_status isect_scene_create(isect_scene **out) { return isect_scene_create_with_allocator(NULL, out); }

isect_status isect_scene_create_with_allocator(const isect_allocator *allocator, isect_scene **out)
{
    if (!out)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "isect_scene_create: NULL output pointer");
    *out = NULL;
    if (allocator && (!allocator->aligned_alloc || !allocator->release))
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT,
                           "isect_scene_create_with_allocator: allocator without both functions");
    const isect_allocator *a = allocator ? allocator : &isect__default_allocator;
    isect_scene *s = isect__alloc(a, sizeof *s);
    if (!s)
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "isect_scene_create: out of memory");
    memset(s, 0, sizeof *s);
    s->alloc = *a;
    isect_build_options_init(&s->options);
    *out = s;
    return ISECT_OK;
}

static void release_geometry(isect_scene *s, isect_geometry *g)
{
    isect__free(&s->alloc, g->owned_a);
    isect__free(&s->alloc, g->owned_b);
    isect__free(&s->alloc, g->valid);
}

static void release_wide(isect_scene *s)
{
    if (s->wide) {
        isect__wide_release(s, s->wide);
        isect__free(&s->alloc, s->wide);
        s->wide = NULL;
    }
}

/* ISECT_KERNEL=binary: keep the binary tree and traverse it (for
 * comparisons), instead of collapsing it into the 8-wide one. */
static bool keep_binary_tree(void)
{
    const char *force = getenv("ISECT_KERNEL");
    return force && strcmp(force, "binary") == 0;
}

/* Collapse the binary BVH into the 8-wide one the SIMD kernels traverse. */
static isect_status build_wide(isect_scene *s)
{
    s->wide = isect__alloc(&s->alloc, sizeof *s->wide);
    if (!s->wide)
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "isect_scene_commit: out of memory (wide BVH)");
    isect_status st = isect__wide_from_bvh_stats(s, s->bvh, s->wide, &s->stats);
    if (st != ISECT_OK) {
        isect__free(&s->alloc, s->wide);
        s->wide = NULL;
        return st;
    }
    s->kernel = isect__wide_select_kernel();
    /* queries use only the wide tree: free the binary one (the statistics
     * other than the byte count still describe the binary SAH tree) */
    isect__bvh_release(s);
    s->stats.accel_bytes = sizeof *s->wide + s->wide->node_count * sizeof(isect_node8) +
                           s->wide->block_count * sizeof(isect_block8);
    return ISECT_OK;
}

void isect_scene_release(isect_scene *s)
{
    if (!s)
        return;
    release_wide(s);
    isect__bvh_release(s);
    for (uint32_t i = 0; i < s->geom_count; i++)
        release_geometry(s, &s->geoms[i]);
    isect__free(&s->alloc, s->geoms);
    isect__reuse_free(s); /* what the last rebuild kept for the next */
    isect_allocator a = s->alloc;
    isect__free(&a, s);
}

isect_status isect__scene_append(isect_scene *s, isect_geom_kind kind, size_t prim_count,
                                 const char *caller, isect_geometry **out)
{
    if (s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION,
                           "%s: the scene is committed and can no longer change", caller);
    if (s->geom_count >= ISECT_MAX_GEOMETRIES)
        return isect__fail(ISECT_ERROR_OVERFLOW, "%s: a scene holds at most %u geometries", caller,
                           ISECT_MAX_GEOMETRIES);
    if (prim_count > ISECT_MAX_PRIMITIVES || s->prim_count + prim_count > ISECT_MAX_PRIMITIVES)
        return isect__fail(ISECT_ERROR_OVERFLOW,
                           "%s: %zu more primitives would exceed the limit of %u per scene", caller,
                           prim_count, ISECT_MAX_PRIMITIVES);
    if (!isect__grow_array(&s->alloc, (void **)&s->geoms, &s->geom_capacity, s->geom_count, s->geom_count + 1,
                           sizeof *s->geoms))
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory", caller);
    isect_geometry *g = &s->geoms[s->geom_count];
    memset(g, 0, sizeof *g);
    g->kind = kind;
    g->id = s->geom_count++;
    g->prim_count = (uint32_t)prim_count;
    g->prim_offset = (uint32_t)s->prim_count;
    s->prim_count += prim_count;
    *out = g;
    return ISECT_OK;
}

void *isect__scene_copy(isect_scene *s, const void *src, size_t bytes)
{
    void *p = isect__alloc(&s->alloc, bytes);
    if (p)
        memcpy(p, src, bytes);
    return p;
}

void isect_build_options_init(isect_build_options *o)
{
    if (!o)
        return;
    memset(o, 0, sizeof *o);
    o->accel = ISECT_ACCEL_BVH;
    o->quality = ISECT_BUILD_DEFAULT;
    o->max_leaf_size = 0;
    o->threads = 0;
}

/* ----------------------------------------------------------- commit */

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void free_valid(isect_scene *s)
{
    for (uint32_t i = 0; i < s->geom_count; i++) {
        isect__free(&s->alloc, s->geoms[i].valid);
        s->geoms[i].valid = NULL;
    }
}

/* The references of one geometry, in chunks on the threads: each
 * primitive's bounds and validity, the exact bounds and the invalid count
 * of each chunk (for the scene statistics), and the BVH padding of the
 * triangles' boxes (pad: building a BVH; isect__triangle_refs). */
#define BOUNDS_CHUNKS 64

typedef struct bounds_job {
    const isect_geometry *g;
    isect_prim_ref *refs; /* indexed by the scene-wide primitive index */
    size_t chunk;
    bool pad;
    bool check; /* a shared index buffer: check its indices first */
    float lo[BOUNDS_CHUNKS][3], hi[BOUNDS_CHUNKS][3];
    size_t invalid[BOUNDS_CHUNKS];
    size_t bad[BOUNDS_CHUNKS]; /* check: the chunk's first index >= vertex_count (its position), or SIZE_MAX */
} bounds_job;

static void end_chunk(bounds_job *job, size_t c, const float lo[3], const float hi[3], size_t invalid, size_t bad)
{
    memcpy(job->lo[c], lo, 3 * sizeof *lo);
    memcpy(job->hi[c], hi, 3 * sizeof *hi);
    job->invalid[c] = invalid;
    job->bad[c] = bad;
}

static void bounds_range(void *ctx, size_t first, size_t last)
{
    bounds_job *job = ctx;
    const isect_geometry *g = job->g;
    for (size_t c = first; c < last; c++) {
        const size_t begin = c * job->chunk;
        const size_t end = g->prim_count - begin < job->chunk ? g->prim_count : begin + job->chunk;
        float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        size_t invalid = 0, bad = SIZE_MAX;
        if (g->kind == ISECT_GEOM_TRIANGLES) {
            invalid = isect__triangle_refs(g, begin, end, job->check, job->pad, job->refs, lo, hi, &bad);
            end_chunk(job, c, lo, hi, invalid, bad);
            continue;
        }
        for (size_t i = begin; i < end; i++) {
            isect_prim_ref *r = &job->refs[g->prim_offset + i];
            bool ok = isect__prim_bounds(g, (uint32_t)i, r->lo, r->hi);
            g->valid[i] = ok;
            r->geom_id = ok ? g->id : ISECT_INVALID_ID;
            r->prim_id = (uint32_t)i;
            if (!ok) {
                invalid++;
                continue;
            }
            for (int k = 0; k < 3; k++) {
                lo[k] = isect__minf(lo[k], r->lo[k]);
                hi[k] = isect__maxf(hi[k], r->hi[k]);
            }
        }
        end_chunk(job, c, lo, hi, invalid, bad);
    }
}

static isect_status commit_build(isect_scene *s, isect_build_options o, unsigned threads, const char *fn);

/* isect_scene_commit and isect_scene_rebuild on a scene in the right state */
static isect_status commit_or_rebuild(isect_scene *s, const isect_build_options *options, const char *fn,
                                      bool rebuild)
{
    isect_build_options o;
    if (options)
        o = *options;
    else
        isect_build_options_init(&o);
    if (o.accel != ISECT_ACCEL_BVH && o.accel != ISECT_ACCEL_SCAN)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: unknown accel %d", fn, (int)o.accel);
    if (o.quality != ISECT_BUILD_DEFAULT && o.quality != ISECT_BUILD_FAST && o.quality != ISECT_BUILD_HIGH)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: unknown build quality %d", fn,
                           (int)o.quality);
    /* the build's large blocks reused (reuse.c); a rebuild takes the
     * previous structure's and keeps its own for the next */
    isect__reuse_begin(s, rebuild);
    if (rebuild) {
        release_wide(s);
        isect__bvh_release(s);
        free_valid(s);
        s->committed = false;
    }
    /* the build's parallel-fors on one team of threads (parallel.c) */
    const unsigned threads = isect__resolve_threads(o.threads);
    isect_team *team = NULL;
    isect_status st;
    if (o.accel == ISECT_ACCEL_BVH && !isect__team_begin(&s->alloc, threads, &team)) {
        st = isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory for the build threads", fn);
    } else {
        st = commit_build(s, o, threads, fn);
        isect__team_end(team);
    }
    isect__reuse_end(s);
    return st;
}

isect_status isect_scene_commit(isect_scene *s, const isect_build_options *options)
{
    static const char *fn = "isect_scene_commit";
    if (!s)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL scene", fn);
    if (s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION,
                           "%s: the scene is already committed (isect_scene_rebuild builds it again)", fn);
    return commit_or_rebuild(s, options, fn, false);
}

isect_status isect_scene_rebuild(isect_scene *s, const isect_build_options *options)
{
    static const char *fn = "isect_scene_rebuild";
    if (!s)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL scene", fn);
    if (!s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION, "%s: the scene is not committed (commit it first)", fn);
    return commit_or_rebuild(s, options, fn, true);
}

isect_status isect_scene_refit(isect_scene *s)
{
    static const char *fn = "isect_scene_refit";
    if (!s)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL scene", fn);
    if (!s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION, "%s: the scene is not committed (commit it first)", fn);
    /* the scan and the binary tree kept for comparisons (ISECT_KERNEL=binary)
     * are built again */
    if (!s->wide)
        return commit_or_rebuild(s, &s->options, fn, true);
    const double t0 = now_seconds();
    unsigned threads = isect__resolve_threads(s->options.threads);
    isect_team *team = NULL;
    if (!isect__team_begin(&s->alloc, threads, &team))
        threads = 1; /* nothing is allocated but the team: refit on the caller's thread */
    bool changed;
    isect__wide_refit(s, threads, &changed);
    isect__team_end(team);
    /* a primitive became valid or invalid, or a shared index is out of
     * range: built again (the rebuild reports the index and leaves the
     * scene uncommitted) */
    if (changed)
        return commit_or_rebuild(s, &s->options, fn, true);
    s->stats.build_seconds = now_seconds() - t0;
    return ISECT_OK;
}

/* isect_scene_commit or isect_scene_rebuild (fn, for the messages) on its
 * checked options (threads: o.threads resolved) */
static isect_status commit_build(isect_scene *s, isect_build_options o, unsigned threads, const char *fn)
{
    const size_t refs_cap = o.accel == ISECT_ACCEL_BVH ? isect__bvh_ref_capacity(&o, s->prim_count) : s->prim_count;
    const bool binary = keep_binary_tree();
    size_t refs_bytes = 0;
    const bool refs_fit = isect__mul_size(refs_cap, sizeof(isect_prim_ref), &refs_bytes);
    if (refs_fit && o.accel == ISECT_ACCEL_BVH && !binary) {
        /* room for the collapse's leaf blocks, which take this array once
         * the references are freed (reuse.c): pages the build has touched
         * are not touched fresh again; pages never written are never
         * touched */
        size_t blocks_bytes;
        if (isect__mul_size(s->prim_count, ISECT_WIDE_BLOCK_BYTES_HINT, &blocks_bytes) && blocks_bytes > refs_bytes)
            refs_bytes = blocks_bytes;
    }
    isect_prim_ref *refs = refs_fit ? isect__alloc(&s->alloc, refs_bytes) : NULL;
    if (!refs)
        return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory for %zu primitive bounds", fn,
                           s->prim_count);
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        isect_geometry *g = &s->geoms[gi];
        g->valid = isect__alloc(&s->alloc, g->prim_count);
        if (!g->valid) {
            free_valid(s);
            isect__free(&s->alloc, refs);
            return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory", fn);
        }
    }
    isect__prefault(refs, s->prim_count * sizeof *refs, threads);
    isect_scene_stats *st = &s->stats;
    memset(st, 0, sizeof *st);
    for (int i = 0; i < 3; i++) {
        st->bounds_lower[i] = INFINITY;
        st->bounds_upper[i] = -INFINITY;
    }
    size_t invalid = 0;
    bounds_job job_storage, *job = &job_storage; /* ~1.3 KB */
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        if (!g->prim_count)
            continue;
        job->g = g;
        job->refs = refs;
        job->pad = o.accel == ISECT_ACCEL_BVH;
        /* shared index buffers are checked now (they may have been filled
         * after the add call), in the bounds pass that reads them anyway */
        job->check = g->kind == ISECT_GEOM_TRIANGLES && !g->owned_b;
        job->chunk = g->prim_count / BOUNDS_CHUNKS + 1;
        if (job->chunk < 4096)
            job->chunk = 4096;
        const size_t chunks = (g->prim_count + job->chunk - 1) / job->chunk;
        isect__parallel_for(chunks, 1, threads, bounds_range, job);
        if (job->check) {
            size_t bad = SIZE_MAX;
            for (size_t c = 0; c < chunks; c++)
                bad = job->bad[c] < bad ? job->bad[c] : bad;
            if (bad != SIZE_MAX) {
                free_valid(s);
                isect__free(&s->alloc, refs);
                return isect__fail(ISECT_ERROR_OUT_OF_RANGE,
                                   "%s: geometry %u, triangle %zu uses vertex %u, but there are %zu vertices",
                                   fn, gi, bad / 3, g->indices[bad], g->vertex_count);
            }
        }
        for (size_t c = 0; c < chunks; c++) {
            for (int k = 0; k < 3; k++) {
                st->bounds_lower[k] = isect__minf(st->bounds_lower[k], job->lo[c][k]);
                st->bounds_upper[k] = isect__maxf(st->bounds_upper[k], job->hi[c][k]);
            }
            invalid += job->invalid[c];
        }
    }

    /* keep the valid primitives, in scene order (in place) */
    size_t n = s->prim_count;
    if (invalid) {
        n = 0;
        for (size_t i = 0; i < s->prim_count; i++)
            if (refs[i].geom_id != ISECT_INVALID_ID)
                refs[n++] = refs[i];
    }
    st->geometry_count = s->geom_count;
    st->sah_growth = 1.0;
    st->primitive_count = s->prim_count;
    st->invalid_primitive_count = s->prim_count - n;
    st->accel = o.accel;

    /* before the build: the collapse into the wide tree takes its thread
     * count from here (it ran on every core whatever o.threads said) */
    s->options = o;
    if (o.accel == ISECT_ACCEL_BVH) {
        double t0 = now_seconds();
        isect_status bs = isect__bvh_build(s, refs, n, refs_cap, &o, binary);
        if (bs == ISECT_OK && !binary) {
            bs = build_wide(s);
            if (bs != ISECT_OK)
                isect__bvh_release(s);
        }
        if (bs != ISECT_OK) {
            free_valid(s);
            return bs;
        }
        st->build_seconds = now_seconds() - t0;
    } else {
        isect__free(&s->alloc, refs);
        st->node_count = 0;
    }
    s->committed = true;
    return ISECT_OK;
}

isect_status isect_scene_get_stats(const isect_scene *s, isect_scene_stats *stats)
{
    if (!s || !stats)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "isect_scene_get_stats: NULL %s",
                           !s ? "scene" : "stats");
    if (!s->committed)
        return isect__fail(ISECT_ERROR_INVALID_OPERATION,
                           "isect_scene_get_stats: the scene is not committed");
    *stats = s->stats;
    return ISECT_OK;
}
