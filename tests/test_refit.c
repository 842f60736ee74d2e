/*
 * test_refit.c — isect_scene_refit: a committed scene refitted after its
 * shared vertices and spheres moved answers exactly what the reference scan
 * of the moved scene answers, with every kernel, every build quality
 * (spatial splits' clipped references included) and 1-2 threads, frame
 * after frame, for small motions and for a scramble that leaves the tree
 * grouped for nothing; the refitted tree passes the validator; a
 * primitive becoming valid or invalid makes it a rebuild; the state
 * errors; a bad shared index leaves the scene uncommitted; and a refit
 * allocates nothing but its threads' team (and succeeds without it).
 */
#define _POSIX_C_SOURCE 200809L /* setenv */
#include "isect.h"
#include "testutil.h"
#include "frame_scene.h"
#include "bvh.h"
#include "wide.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the diagonal strips of every scene here (frame_scene.h) */
#define STRIPS 12

/* a frame's small motion: every vertex and sphere moves */
static void move(frame_scene *f, int frame)
{
    for (size_t i = 0; i < f->nv; i++) {
        f->v[3 * i + 0] += 0.1f * cosf(0.11f * (float)i + (float)frame);
        f->v[3 * i + 2] += 0.5f * sinf(0.37f * (float)i + (float)frame);
    }
    for (int i = 0; i < 16; i++)
        f->sp[4 * i + 2] += 0.25f * (float)(frame % 3 - 1);
}

/* a large motion: the grid's vertices swapped at random (every triangle
 * lands somewhere else, far from where the tree put it) */
static void scramble(frame_scene *f, tu_rng *rng)
{
    const size_t grid_v = f->nv - 3 * (size_t)f->strips;
    for (size_t i = grid_v - 1; i > 0; i--) {
        const size_t j = (size_t)tu_range(rng, 0, (float)(i + 1)) % (i + 1);
        for (int a = 0; a < 3; a++) {
            const float x = f->v[3 * i + a];
            f->v[3 * i + a] = f->v[3 * j + a];
            f->v[3 * j + a] = x;
        }
    }
}

/* the grid flattened onto z = 0 (boxes flat in z) */
static void flatten(frame_scene *f)
{
    for (size_t i = 0; i < f->nv - 3 * (size_t)f->strips; i++)
        f->v[3 * i + 2] = 0.0f;
}

/* A scene on f's shared buffers (made through al, when not NULL), committed
 * with o (NULL: the defaults). */
static isect_scene *shared_scene(frame_scene *f, const isect_allocator *al, const isect_build_options *o)
{
    isect_scene *s;
    CHECK_OK(al ? isect_scene_create_with_allocator(al, &s) : isect_scene_create(&s));
    CHECK_OK(frame_scene_add(s, f, ISECT_BUFFER_SHARED));
    CHECK_OK(isect_scene_commit(s, o));
    return s;
}

static void check_valid(const isect_scene *s, const char *what)
{
    char msg[256];
    const isect_status st = s->wide ? isect__wide_validate(s, msg, sizeof msg) : isect__bvh_validate(s, msg, sizeof msg);
    CHECK_MSG(st == ISECT_OK, "%s: %s", what, msg);
}

/* An allocator that counts its calls, and fails them when armed. */
typedef struct counting {
    long calls;
    bool fail;
} counting;

static void *counting_alloc(void *user, size_t alignment, size_t size)
{
    counting *x = user;
    x->calls++;
    if (x->fail)
        return NULL;
    if (alignment < sizeof(void *))
        alignment = sizeof(void *);
    return aligned_alloc(alignment, (size + alignment) & ~(alignment - 1)); /* a multiple, nonzero */
}

static void counting_release(void *user, void *p)
{
    (void)user;
    free(p);
}

/* Every kernel (and the binary traversal, whose refit is a rebuild), every
 * quality, 1-2 threads: frames of motion, a scramble, more frames. */
static void test_frames(void)
{
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    int variants = 1;
    while (kernels[variants - 1])
        variants++;
    const long rays = (long)tu_scaled(1500);
    int spatial = 0;
    for (int v = 0; v < variants; v++) {
        const bool binary = kernels[v] == NULL;
        setenv("ISECT_KERNEL", binary ? "binary" : kernels[v]->name, 1);
        for (int q = 0; q < 3; q++) {
            tu_rng rng;
            tu_seed(&rng, 11, (uint64_t)(10 * v + q));
            frame_scene f;
            frame_scene_make(&f, 30, STRIPS, &rng);
            counting x = {0, false};
            const isect_allocator al = {counting_alloc, counting_release, &x};
            isect_build_options o;
            isect_build_options_init(&o);
            o.quality = (isect_build_quality)q;
            o.threads = 1 + (unsigned)((v + q) % 2);
            isect_scene *s = shared_scene(&f, &al, &o);
            isect_scene_stats st0;
            CHECK_OK(isect_scene_get_stats(s, &st0));
            /* a tree with spatial splits: its first refit allocates the
             * blocks' displacement boxes (refit.c, block_moves) */
            const bool split = st0.reference_count > st0.primitive_count - st0.invalid_primitive_count;
            spatial += split;
            size_t moves_bytes = 0;
            CHECK(st0.sah_growth == 1.0);
            char what[128];
            for (int frame = 0; frame < 7; frame++) {
                snprintf(what, sizeof what, "%s quality %d, %u threads, frame %d",
                         binary ? "binary" : kernels[v]->name, q, o.threads, frame);
                if (frame == 3)
                    scramble(&f, &rng);
                else if (frame == 5)
                    flatten(&f);
                else
                    move(&f, frame);
                const long before = x.calls;
                CHECK_OK(isect_scene_refit(s));
                /* at most the team of threads (and the displacement boxes
                 * once); a rebuild (binary) more */
                CHECK_MSG(binary || x.calls - before <= (o.threads > 1) + (split && frame == 0), "%s: %ld allocations",
                          what, x.calls - before);
                check_valid(s, what);
                isect_scene_stats st;
                CHECK_OK(isect_scene_get_stats(s, &st));
                CHECK(st.primitive_count == f.nt + 16 && st.accel == ISECT_ACCEL_BVH);
                if (split && frame == 0 && !binary)
                    moves_bytes = st.accel_bytes - st0.accel_bytes;
                CHECK_MSG(binary || (st.accel_bytes == st0.accel_bytes + moves_bytes && st.node_count == st0.node_count &&
                                     st.reference_count == st0.reference_count),
                          "%s: the structure changed", what);
                CHECK_MSG(binary || (split ? moves_bytes > 0 : moves_bytes == 0), "%s: %zu bytes of displacement boxes",
                          what, moves_bytes);
                const long d = frame_scene_compare(s, &f, &rng, rays);
                CHECK_MSG(d == 0, "%s: %ld of %ld rays differ from the scan", what, d, rays);
                /* the scramble leaves the tree grouped for nothing: its
                 * SAH cost grows many times (a rebuild's is 1) */
                if (frame == 3)
                    CHECK_MSG(binary ? st.sah_growth == 1.0 : st.sah_growth > 3.0, "%s: sah_growth %g", what,
                              st.sah_growth);
                else
                    CHECK_MSG(st.sah_growth >= 0.5 && st.sah_growth < 1e6, "%s: sah_growth %g", what, st.sah_growth);
            }
            isect_scene_release(s);
            free(f.v);
            free(f.idx);
        }
    }
    unsetenv("ISECT_KERNEL");
    CHECK_MSG(spatial > 0, "no tree had spatial splits' references to refit");
}

/* A primitive that becomes invalid, or valid again: the refit rebuilds. */
static void test_validity_changes(void)
{
    tu_rng rng;
    tu_seed(&rng, 12, 1);
    frame_scene f;
    frame_scene_make(&f, 16, STRIPS, &rng);
    isect_scene *s = shared_scene(&f, NULL, NULL);
    const long rays = (long)tu_scaled(1500);
    float keep[3], keep_sp = f.sp[4 * 3 + 3];
    memcpy(keep, &f.v[3 * 20], sizeof keep);
    /* vertex 20 onto vertex 21: the triangles using both have zero area */
    memcpy(&f.v[3 * 20], &f.v[3 * 21], sizeof keep);
    CHECK_OK(isect_scene_refit(s));
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count == 2);
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
    check_valid(s, "a degenerate triangle");
    /* valid again */
    memcpy(&f.v[3 * 20], keep, sizeof keep);
    move(&f, 1);
    CHECK_OK(isect_scene_refit(s));
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count == 0);
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
    /* a NaN vertex, a sphere of radius 0 */
    f.v[3 * 7 + 1] = NAN;
    f.sp[4 * 3 + 3] = 0.0f;
    CHECK_OK(isect_scene_refit(s));
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count > 1);
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
    f.v[3 * 7 + 1] = 7.0f;
    f.sp[4 * 3 + 3] = keep_sp;
    CHECK_OK(isect_scene_refit(s));
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count == 0);
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
    check_valid(s, "valid again");
    /* triangle 0 (vertices 0, 1, 18) with three distinct collinear corners
     * (invalid: the refit's area filter must not clear it), then nearly
     * collinear (valid: the exact test decides), then as it was */
    float keep3[3][3];
    const int tv[3] = {0, 1, 18};
    for (int k = 0; k < 3; k++)
        memcpy(keep3[k], &f.v[3 * tv[k]], sizeof keep3[k]);
    for (int k = 0; k < 3; k++)
        for (int a = 0; a < 3; a++)
            f.v[3 * tv[k] + a] = (float)k * (a == 2 ? 0.75f : 1.0f);
    CHECK_OK(isect_scene_refit(s));
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count == 1);
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
    for (int e = 10; e <= 22; e += 12) {
        f.v[3 * 18 + 2] = 1.5f + ldexpf(1.0f, -e);
        CHECK_OK(isect_scene_refit(s));
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.invalid_primitive_count == 0);
        CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
        check_valid(s, "nearly collinear");
    }
    for (int k = 0; k < 3; k++)
        memcpy(&f.v[3 * tv[k]], keep3[k], sizeof keep3[k]);
    CHECK_OK(isect_scene_refit(s));
    CHECK(frame_scene_compare(s, &f, &rng, rays) == 0);
    isect_scene_release(s);
    free(f.v);
    free(f.idx);
}

/* The refit's float filter for a nonzero area (refit.c), and the commit's
 * (triangles.c), against the exact test, at every magnitude: corners 2^e (1, 3, 5), 2^e (2, 4, 7),
 * 2^e (3, 5, 9) are exactly collinear (invalid) for any e down to the
 * subnormals, and with the last z raised by 2^(e-20) they are not (valid).
 * Each case is the only triangle of its scene that changes, so a lane
 * wrongly cleared would keep the scene's tree (no rebuild) and count it
 * valid. */
static void test_area_filter(void)
{
    /* every kernel: the refit's block passes follow it (SSE2 four lanes at
     * a time with the scalar kernel, AVX2 eight with the SIMD ones) */
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    for (int kv = 0; kernels[kv]; kv++) {
    setenv("ISECT_KERNEL", kernels[kv]->name, 1);
    for (int e = -149; e <= 100; e += 7) {
        for (int nearly = 0; nearly < 2; nearly++) {
            if (nearly && e - 20 < -149)
                continue;
            const float u = ldexpf(1.0f, e);
            float v[18] = {0, 0, 0, 1, 0, 0, 0, 1, 0, /* the case, valid at the commit */
                           5, 5, 5, 6, 5, 5, 5, 6, 5}; /* a bystander */
            const uint32_t ix[6] = {0, 1, 2, 3, 4, 5};
            isect_scene *s;
            CHECK_OK(isect_scene_create(&s));
            CHECK_OK(isect_scene_add_triangles(s, v, 6, 0, ix, 2, ISECT_BUFFER_SHARED, NULL));
            CHECK_OK(isect_scene_commit(s, NULL));
            const float q[9] = {u * 1, u * 3, u * 5, u * 2, u * 4, u * 7, u * 3, u * 5, u * 9};
            memcpy(v, q, sizeof q);
            if (nearly)
                v[8] = u * 9 + ldexpf(1.0f, e - 20);
            CHECK_OK(isect_scene_refit(s));
            isect_scene_stats st;
            CHECK_OK(isect_scene_get_stats(s, &st));
            CHECK_MSG(st.invalid_primitive_count == (nearly ? 0u : 1u), "%s, 2^%d, %s: %zu invalid",
                      kernels[kv]->name, e, nearly ? "nearly collinear" : "collinear", st.invalid_primitive_count);
            check_valid(s, "area filter");
            /* the commit's own filter (triangles.c) on the same corners */
            CHECK_OK(isect_scene_rebuild(s, NULL));
            CHECK_OK(isect_scene_get_stats(s, &st));
            CHECK_MSG(st.invalid_primitive_count == (nearly ? 0u : 1u), "commit, 2^%d, %s: %zu invalid", e,
                      nearly ? "nearly collinear" : "collinear", st.invalid_primitive_count);
            isect_scene_release(s);
        }
    }
    }
    unsetenv("ISECT_KERNEL");
    /* exactly collinear corners whose float edge differences round: the
     * filters' cross product has a component of about 2u (|p| + |q|), not
     * 0, which only a bound of more than that keeps from clearing (a
     * random search over multiples of small integer directions) */
    const float a = 0x1.a68p-14f;
    const float line[9] = {a, 9 * a, 3 * a, 45, 405, 135, 162, 1458, 486};
    float v[9] = {0, 0, 0, 45, 405, 135, 162, 1458, 487}; /* valid */
    const uint32_t ix[3] = {0, 1, 2};
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, v, 3, 0, ix, 1, ISECT_BUFFER_SHARED, NULL));
    CHECK_OK(isect_scene_commit(s, NULL));
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.invalid_primitive_count == 0);
    memcpy(v, line, sizeof v);
    CHECK_OK(isect_scene_refit(s)); /* the block pass's filter, then a rebuild's */
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK_MSG(st.invalid_primitive_count == 1, "rounded collinear corners: %zu invalid", st.invalid_primitive_count);
    isect_scene_release(s);
}

static void test_states(void)
{
    tu_rng rng;
    tu_seed(&rng, 13, 1);
    frame_scene f;
    frame_scene_make(&f, 8, STRIPS, &rng);
    CHECK_STATUS(isect_scene_refit(NULL), ISECT_ERROR_INVALID_ARGUMENT);
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_STATUS(isect_scene_refit(s), ISECT_ERROR_INVALID_OPERATION);
    CHECK(strstr(isect_last_error(), "not committed") != NULL);
    CHECK_OK(frame_scene_add(s, &f, ISECT_BUFFER_SHARED));
    CHECK_OK(isect_scene_commit(s, NULL));
    /* a bad shared index: uncommitted, then commits once it is mended */
    const uint32_t keep = f.idx[5];
    f.idx[5] = (uint32_t)f.nv;
    CHECK_STATUS(isect_scene_refit(s), ISECT_ERROR_OUT_OF_RANGE);
    CHECK(strstr(isect_last_error(), "isect_scene_refit") != NULL);
    const isect_ray r = {{1, 1, 5}, 0, {0, 0, -1}, INFINITY};
    isect_hit h;
    CHECK_STATUS(isect_intersect1(s, &r, &h), ISECT_ERROR_INVALID_OPERATION);
    CHECK_STATUS(isect_scene_refit(s), ISECT_ERROR_INVALID_OPERATION);
    f.idx[5] = keep;
    CHECK_OK(isect_scene_commit(s, NULL));
    move(&f, 2);
    CHECK_OK(isect_scene_refit(s));
    CHECK(frame_scene_compare(s, &f, &rng, 500) == 0);
    isect_scene_release(s);
    /* the scan: a refit is its rebuild */
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_SCAN;
    s = shared_scene(&f, NULL, &o);
    move(&f, 3);
    CHECK_OK(isect_scene_refit(s));
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.accel == ISECT_ACCEL_SCAN);
    CHECK(frame_scene_compare(s, &f, &rng, 500) == 0);
    isect_scene_release(s);
    /* a scene whose root is a leaf: two triangles and a sphere, moved */
    {
        float v[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0.5f};
        const uint32_t ix[6] = {0, 1, 2, 1, 3, 2};
        float sp[4] = {0.5f, 0.5f, 2, 0.25f};
        CHECK_OK(isect_scene_create(&s));
        CHECK_OK(isect_scene_add_triangles(s, v, 4, 0, ix, 2, ISECT_BUFFER_SHARED, NULL));
        CHECK_OK(isect_scene_add_spheres(s, sp, 1, 0, ISECT_BUFFER_SHARED, NULL));
        CHECK_OK(isect_scene_commit(s, NULL));
        CHECK(s->wide && (s->wide->root & ISECT_CHILD_LEAF));
        for (int k = 0; k < 12; k++)
            v[k] = 3.0f * v[k] + 1.0f;
        sp[2] = -2.0f;
        CHECK_OK(isect_scene_refit(s));
        check_valid(s, "a leaf root");
        const isect_ray down = {{2, 2, 9}, 0, {0, 0, -1}, INFINITY}, up = {{0.5f, 0.5f, -9}, 0, {0, 0, 1}, INFINITY};
        CHECK_OK(isect_intersect1(s, &down, &h));
        CHECK(h.geom_id == 0 && h.prim_id == 0 && h.t == 8.0f);
        CHECK_OK(isect_intersect1(s, &up, &h));
        CHECK(h.geom_id == 1 && fabsf(h.t - 6.75f) < 1e-4f);
        isect_scene_release(s);
    }
    /* an empty scene refits */
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_commit(s, NULL));
    CHECK_OK(isect_scene_refit(s));
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == ISECT_INVALID_ID);
    isect_scene_release(s);
    free(f.v);
    free(f.idx);
}

/* Out of memory: a 2-thread refit runs on one thread without its team; a
 * refit that has to rebuild fails as a rebuild does (uncommitted). */
static void test_out_of_memory(void)
{
    tu_rng rng;
    tu_seed(&rng, 14, 1);
    frame_scene f;
    frame_scene_make(&f, 20, STRIPS, &rng);
    counting x = {0, false};
    const isect_allocator al = {counting_alloc, counting_release, &x};
    isect_build_options o;
    isect_build_options_init(&o);
    o.threads = 2;
    isect_scene *s = shared_scene(&f, &al, &o);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    /* spatial splits: without memory for the displacement boxes the leaves
     * hold their triangles whole (refit.c) */
    CHECK(st.reference_count > st.primitive_count - st.invalid_primitive_count);
    move(&f, 1);
    x.fail = true;
    CHECK_OK(isect_scene_refit(s));
    x.fail = false;
    check_valid(s, "a refit without memory");
    CHECK(frame_scene_compare(s, &f, &rng, 500) == 0);
    f.v[3 * 5] = NAN; /* a rebuild, which cannot allocate */
    x.fail = true;
    CHECK_STATUS(isect_scene_refit(s), ISECT_ERROR_OUT_OF_MEMORY);
    x.fail = false;
    const isect_ray r = {{1, 1, 5}, 0, {0, 0, -1}, INFINITY};
    isect_hit h;
    CHECK_STATUS(isect_intersect1(s, &r, &h), ISECT_ERROR_INVALID_OPERATION);
    CHECK_OK(isect_scene_commit(s, &o));
    CHECK(frame_scene_compare(s, &f, &rng, 500) == 0);
    isect_scene_release(s);
    free(f.v);
    free(f.idx);
}

int main(void)
{
    test_frames();
    test_validity_changes();
    test_area_filter();
    test_states();
    test_out_of_memory();
    return tu_finish("test_refit");
}
