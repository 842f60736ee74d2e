/*
 * test_rebuild.c — isect_scene_rebuild: a committed scene built again from
 * its shared buffers after the vertices moved answers exactly what the
 * reference scan of the moved scene answers, for every quality and thread
 * count, frame after frame (the rebuilds reuse and keep large blocks,
 * reuse.c); the state errors; a rebuild failing at any allocation leaves
 * the scene uncommitted, leaks nothing (ASan) and commits again.
 */
#define _POSIX_C_SOURCE 200809L /* setenv */
#include "isect.h"
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A jittered grid of triangles (its vertices shared with the scene) and a
 * row of spheres. */
typedef struct frame_scene {
    float *v;
    size_t nv;
    uint32_t *idx;
    size_t nt;
    float sp[4 * 16];
} frame_scene;

static void make_grid(frame_scene *f, int n, tu_rng *rng)
{
    f->nv = (size_t)(n + 1) * (size_t)(n + 1);
    f->nt = 2 * (size_t)n * (size_t)n;
    f->v = malloc(f->nv * 3 * sizeof *f->v);
    f->idx = malloc(f->nt * 3 * sizeof *f->idx);
    CHECK(f->v && f->idx);
    for (int y = 0; y <= n; y++)
        for (int x = 0; x <= n; x++) {
            float *p = &f->v[3 * ((size_t)y * (n + 1) + x)];
            p[0] = (float)x + tu_range(rng, -0.3f, 0.3f);
            p[1] = (float)y + tu_range(rng, -0.3f, 0.3f);
            p[2] = tu_range(rng, -2.0f, 2.0f);
        }
    size_t t = 0;
    for (int y = 0; y < n; y++)
        for (int x = 0; x < n; x++) {
            const uint32_t a = (uint32_t)(y * (n + 1) + x), b = a + 1, c = a + (uint32_t)(n + 1), d = c + 1;
            const uint32_t q[6] = {a, b, d, a, d, c};
            memcpy(&f->idx[3 * t], q, sizeof q);
            t += 2;
        }
    for (int i = 0; i < 16; i++) {
        f->sp[4 * i + 0] = tu_range(rng, 0, (float)n);
        f->sp[4 * i + 1] = tu_range(rng, 0, (float)n);
        f->sp[4 * i + 2] = tu_range(rng, -3, 3);
        f->sp[4 * i + 3] = tu_range(rng, 0.2f, 1.5f);
    }
}

/* the frame's motion: every vertex and sphere moves */
static void move(frame_scene *f, int frame)
{
    for (size_t i = 0; i < f->nv; i++)
        f->v[3 * i + 2] += 0.5f * sinf(0.37f * (float)i + (float)frame);
    for (int i = 0; i < 16; i++)
        f->sp[4 * i + 2] += 0.25f * (float)(frame % 3 - 1);
}

static isect_status add_all(isect_scene *s, frame_scene *f, unsigned flags)
{
    isect_status st = isect_scene_add_triangles(s, f->v, f->nv, 0, f->idx, f->nt, flags, NULL);
    if (st == ISECT_OK)
        st = isect_scene_add_spheres(s, f->sp, 16, 0, flags, NULL);
    return st;
}

/* The scene's answers against the scan of copies of the current data: hits
 * bit for bit, occlusion equal.  Returns the rays that differ. */
static long compare_with_scan(const isect_scene *s, frame_scene *f, int n, tu_rng *rng, long rays)
{
    isect_scene *scan;
    CHECK_OK(isect_scene_create(&scan));
    CHECK_OK(add_all(scan, f, ISECT_BUFFER_COPY));
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_SCAN;
    CHECK_OK(isect_scene_commit(scan, &o));
    long differ = 0;
    for (long i = 0; i < rays; i++) {
        isect_ray r;
        r.org[0] = tu_range(rng, -1, (float)n + 1);
        r.org[1] = tu_range(rng, -1, (float)n + 1);
        r.org[2] = i % 2 ? 6.0f : tu_range(rng, -4, 4);
        if (i % 2) {
            r.dir[0] = tu_range(rng, -0.2f, 0.2f);
            r.dir[1] = tu_range(rng, -0.2f, 0.2f);
            r.dir[2] = -1.0f;
        } else {
            tu_unit_vector(rng, r.dir);
        }
        r.tmin = 0.0f;
        r.tmax = i % 5 == 0 ? tu_range(rng, 0, 8) : INFINITY;
        isect_hit a, b;
        bool oa = false, ob = false;
        CHECK_OK(isect_intersect1(s, &r, &a));
        CHECK_OK(isect_intersect1(scan, &r, &b));
        CHECK_OK(isect_occluded1(s, &r, &oa));
        CHECK_OK(isect_occluded1(scan, &r, &ob));
        if (memcmp(&a, &b, sizeof a) != 0 || oa != ob)
            differ++;
    }
    isect_scene_release(scan);
    return differ;
}

/* A scene left uncommitted (by a failed rebuild) refuses queries. */
static void check_uncommitted(const isect_scene *s)
{
    const isect_ray r = {{1, 1, 5}, 0, {0, 0, -1}, INFINITY};
    isect_hit h;
    bool occluded;
    CHECK_STATUS(isect_intersect1(s, &r, &h), ISECT_ERROR_INVALID_OPERATION);
    CHECK_STATUS(isect_occluded1(s, &r, &occluded), ISECT_ERROR_INVALID_OPERATION);
}

/* Frame after frame, each rebuild with other options. */
static void test_frames(void)
{
    tu_rng rng;
    tu_seed(&rng, 7, 1);
    const int n = 40; /* 3200 triangles */
    frame_scene f;
    make_grid(&f, n, &rng);
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(add_all(s, &f, ISECT_BUFFER_SHARED));
    CHECK_OK(isect_scene_commit(s, NULL));
    const long rays = (long)tu_scaled(2000);
    CHECK_MSG(compare_with_scan(s, &f, n, &rng, rays) == 0, "committed scene differs from the scan");
    for (int frame = 0; frame < 9; frame++) {
        move(&f, frame);
        isect_build_options o;
        isect_build_options_init(&o);
        o.quality = (isect_build_quality)(frame % 3);
        o.threads = 1 + (unsigned)(frame / 3 % 2);
        CHECK_OK(isect_scene_rebuild(s, &o));
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.primitive_count == f.nt + 16 && st.accel == ISECT_ACCEL_BVH && st.accel_bytes > 0);
        const long d = compare_with_scan(s, &f, n, &rng, rays);
        CHECK_MSG(d == 0, "frame %d (quality %d, %u threads): %ld of %ld rays differ from the scan", frame,
                  (int)o.quality, o.threads, d, rays);
    }
    /* and to the scan, then back */
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_SCAN;
    CHECK_OK(isect_scene_rebuild(s, &o));
    CHECK(compare_with_scan(s, &f, n, &rng, rays / 4) == 0);
    CHECK_OK(isect_scene_rebuild(s, NULL));
    CHECK(compare_with_scan(s, &f, n, &rng, rays) == 0);
    isect_scene_release(s);
    free(f.v);
    free(f.idx);
}

static void test_states(void)
{
    tu_rng rng;
    tu_seed(&rng, 8, 1);
    const int n = 8;
    frame_scene f;
    make_grid(&f, n, &rng);
    CHECK_STATUS(isect_scene_rebuild(NULL, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(add_all(s, &f, ISECT_BUFFER_SHARED));
    CHECK_STATUS(isect_scene_rebuild(s, NULL), ISECT_ERROR_INVALID_OPERATION);
    CHECK(strstr(isect_last_error(), "not committed") != NULL);
    CHECK_OK(isect_scene_commit(s, NULL));
    CHECK_STATUS(isect_scene_commit(s, NULL), ISECT_ERROR_INVALID_OPERATION);
    CHECK(strstr(isect_last_error(), "isect_scene_rebuild") != NULL);
    /* invalid options: refused, the scene unchanged and still committed */
    isect_build_options o;
    isect_build_options_init(&o);
    o.quality = (isect_build_quality)7;
    CHECK_STATUS(isect_scene_rebuild(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(compare_with_scan(s, &f, n, &rng, 500) == 0);
    /* a bad shared index is found by the rebuild: the scene is left
     * uncommitted, then commits once the index is mended */
    const uint32_t keep = f.idx[5];
    f.idx[5] = (uint32_t)f.nv;
    CHECK_STATUS(isect_scene_rebuild(s, NULL), ISECT_ERROR_OUT_OF_RANGE);
    CHECK(strstr(isect_last_error(), "isect_scene_rebuild") != NULL);
    check_uncommitted(s);
    CHECK_STATUS(isect_scene_rebuild(s, NULL), ISECT_ERROR_INVALID_OPERATION);
    f.idx[5] = keep;
    CHECK_OK(isect_scene_commit(s, NULL));
    CHECK(compare_with_scan(s, &f, n, &rng, 500) == 0);
    isect_scene_release(s);
    free(f.v);
    free(f.idx);
}

/* An allocator that fails its calls from the armed one on. */
typedef struct failing {
    long calls, fail_at; /* fail_at 0: never */
} failing;

static void *failing_alloc(void *user, size_t alignment, size_t size)
{
    failing *x = user;
    if (x->fail_at && ++x->calls >= x->fail_at)
        return NULL;
    if (alignment < sizeof(void *))
        alignment = sizeof(void *);
    return aligned_alloc(alignment, (size + alignment) & ~(alignment - 1)); /* a multiple, nonzero */
}

static void failing_release(void *user, void *p)
{
    (void)user;
    free(p);
}

/* A second rebuild (the first's kept blocks in play) failing at its k-th
 * allocation, for every k until it succeeds. */
static void test_rebuild_failures(void)
{
    tu_rng rng;
    tu_seed(&rng, 9, 1);
    const int n = 24;
    frame_scene f;
    make_grid(&f, n, &rng);
    long k = 1, failed = 0;
    for (;; k++) {
        failing x = {0, 0};
        const isect_allocator a = {failing_alloc, failing_release, &x};
        isect_scene *s;
        CHECK_OK(isect_scene_create_with_allocator(&a, &s));
        CHECK_OK(add_all(s, &f, ISECT_BUFFER_SHARED));
        isect_build_options o;
        isect_build_options_init(&o);
        o.threads = 1;
        CHECK_OK(isect_scene_commit(s, &o));
        move(&f, (int)k);
        CHECK_OK(isect_scene_rebuild(s, &o));
        move(&f, (int)k + 1);
        x.calls = 0;
        x.fail_at = k;
        const isect_status st = isect_scene_rebuild(s, &o);
        x.fail_at = 0;
        if (st == ISECT_OK) {
            CHECK(compare_with_scan(s, &f, n, &rng, 300) == 0);
            isect_scene_release(s);
            break;
        }
        failed++;
        CHECK_MSG(st == ISECT_ERROR_OUT_OF_MEMORY, "allocation %ld: %s", k, isect_status_string(st));
        check_uncommitted(s);
        CHECK_OK(isect_scene_commit(s, &o));
        CHECK(compare_with_scan(s, &f, n, &rng, 200) == 0);
        isect_scene_release(s);
    }
    CHECK_MSG(failed >= 3, "the rebuild failed at only %ld allocations", failed);
    printf("test_rebuild: a second rebuild made %ld allocations\n", failed);
    free(f.v);
    free(f.idx);
}

int main(void)
{
    /* the scenes are small: keep blocks from 4 KiB (reuse.c), so that the
     * reuse is what these rebuilds exercise */
    setenv("ISECT_REUSE_MIN", "4096", 1);
    test_frames();
    test_states();
    test_rebuild_failures();
    return tu_finish("test_rebuild");
}
