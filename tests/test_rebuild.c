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
#include "frame_scene.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the frame's motion: every vertex and sphere moves */
static void move(frame_scene *f, int frame)
{
    for (size_t i = 0; i < f->nv; i++)
        f->v[3 * i + 2] += 0.5f * sinf(0.37f * (float)i + (float)frame);
    for (int i = 0; i < 16; i++)
        f->sp[4 * i + 2] += 0.25f * (float)(frame % 3 - 1);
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
    frame_scene_make(&f, n, 0, &rng);
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(frame_scene_add(s, &f, ISECT_BUFFER_SHARED));
    CHECK_OK(isect_scene_commit(s, NULL));
    const long rays = (long)tu_scaled(2000);
    CHECK_MSG(frame_scene_compare(s, &f, &rng, rays) == 0, "committed scene differs from the scan");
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
        const long d = frame_scene_compare(s, &f, &rng, rays);
        CHECK_MSG(d == 0, "frame %d (quality %d, %u threads): %ld of %ld rays differ from the scan", frame,
                  (int)o.quality, o.threads, d, rays);
    }
    /* and to the scan, then back */
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_SCAN;
    CHECK_OK(isect_scene_rebuild(s, &o));
    CHECK(frame_scene_compare(s, &f, &rng, rays / 4) == 0);
    CHECK_OK(isect_scene_rebuild(s, NULL));
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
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
    frame_scene_make(&f, n, 0, &rng);
    CHECK_STATUS(isect_scene_rebuild(NULL, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(frame_scene_add(s, &f, ISECT_BUFFER_SHARED));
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
    CHECK(frame_scene_compare(s, &f, &rng, 500) == 0);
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
    CHECK(frame_scene_compare(s, &f, &rng, 500) == 0);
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
    frame_scene_make(&f, n, 0, &rng);
    long k = 1, failed = 0;
    for (;; k++) {
        failing x = {0, 0};
        const isect_allocator a = {failing_alloc, failing_release, &x};
        isect_scene *s;
        CHECK_OK(isect_scene_create_with_allocator(&a, &s));
        CHECK_OK(frame_scene_add(s, &f, ISECT_BUFFER_SHARED));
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
            CHECK(frame_scene_compare(s, &f, &rng, 300) == 0);
            isect_scene_release(s);
            break;
        }
        failed++;
        CHECK_MSG(st == ISECT_ERROR_OUT_OF_MEMORY, "allocation %ld: %s", k, isect_status_string(st));
        check_uncommitted(s);
        CHECK_OK(isect_scene_commit(s, &o));
        CHECK(frame_scene_compare(s, &f, &rng, 200) == 0);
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
