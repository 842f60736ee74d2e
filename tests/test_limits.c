/*
 * test_limits.c — the documented limits (ISECT_MAX_PRIMITIVES,
 * ISECT_MAX_GEOMETRIES, 2^32 - 1 vertices per mesh) and byte sizes that do
 * not fit in size_t are reported as ISECT_ERROR_OVERFLOW, never wrapped.
 *
 * Nothing big is ever allocated: the huge counts go with shared buffers (which
 * the add call does not read) or with user geometry (which has no buffers),
 * and the one commit of a huge scene runs on an allocator that refuses any
 * block over 64 MiB, so it must fail cleanly with OUT_OF_MEMORY.
 */
#define _POSIX_C_SOURCE 200809L /* posix_memalign */
#include "internal.h"
#include "testutil.h"

#include <stdatomic.h>

static void user_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    (void)user;
    for (int i = 0; i < 3; i++) {
        lo[i] = (float)(prim % 1024);
        hi[i] = lo[i] + 0.5f;
    }
}

static bool user_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    (void)user, (void)prim, (void)ray, (void)hit;
    return false;
}

static const isect_user_geometry user_geom = {user_bounds, user_intersect, NULL, NULL};

/* an allocator that refuses anything over 64 MiB and counts what is live */
static atomic_long live_blocks;
static void *capped_alloc(void *user, size_t alignment, size_t size)
{
    (void)user;
    if (size > ((size_t)64 << 20))
        return NULL;
    void *p = NULL;
    if (posix_memalign(&p, alignment < sizeof(void *) ? sizeof(void *) : alignment, size) != 0)
        return NULL;
    atomic_fetch_add(&live_blocks, 1);
    return p;
}
static void capped_release(void *user, void *p)
{
    (void)user;
    atomic_fetch_sub(&live_blocks, 1);
    free(p);
}

/* the next successful add must get this id: failed adds leave no trace */
static void check_next_id(isect_scene *s, uint32_t expected)
{
    uint32_t id = 12345;
    CHECK_OK(isect_scene_add_user(s, &user_geom, 1, &id));
    CHECK(id == expected);
}

static void test_triangle_counts(void)
{
    static const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    static const uint32_t ix[3] = {0, 1, 2};
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    const unsigned sh = ISECT_BUFFER_SHARED;
    uint32_t id = 7;

    /* vertex counts: at most 2^32 - 1 (uint32 indices, ISECT_INVALID_ID) */
    CHECK_STATUS(isect_scene_add_triangles(s, v, (size_t)UINT32_MAX + 1, 0, ix, 1, sh, &id),
                 ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_triangles(s, v, SIZE_MAX, 0, ix, 1, sh, &id), ISECT_ERROR_OVERFLOW);
    CHECK(id == 7); /* untouched on failure */

    /* triangle counts near 2^32 must not wrap to a small uint32 */
    const size_t tri_counts[] = {(size_t)ISECT_MAX_PRIMITIVES + 1, (size_t)UINT32_MAX,
                                 (size_t)UINT32_MAX + 1, (size_t)UINT32_MAX + 2,
                                 ((size_t)1 << 40) + 1, SIZE_MAX / 12, SIZE_MAX / 12 + 1,
                                 SIZE_MAX / 3 + 1, SIZE_MAX};
    for (size_t i = 0; i < sizeof tri_counts / sizeof *tri_counts; i++) {
        CHECK_STATUS(isect_scene_add_triangles(s, v, 3, 0, ix, tri_counts[i], sh, &id),
                     ISECT_ERROR_OVERFLOW);
        /* copied buffers: the count is checked before the buffer is read */
        CHECK_STATUS(isect_scene_add_triangles(s, v, 3, 0, ix, tri_counts[i], 0, &id),
                     ISECT_ERROR_OVERFLOW);
    }

    /* (vertex_count - 1) * stride overflows size_t */
    CHECK_STATUS(isect_scene_add_triangles(s, v, (size_t)1 << 31, (size_t)1 << 34, ix, 1, sh, &id),
                 ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_triangles(s, v, 3, SIZE_MAX - 3, ix, 1, sh, &id),
                 ISECT_ERROR_OVERFLOW);
    /* the stride itself is not a multiple of 4: documented INVALID_ARGUMENT */
    CHECK_STATUS(isect_scene_add_triangles(s, v, 3, SIZE_MAX, ix, 1, sh, &id),
                 ISECT_ERROR_INVALID_ARGUMENT);
    /* zero counts: documented INVALID_ARGUMENT */
    CHECK_STATUS(isect_scene_add_triangles(s, v, 0, 0, ix, 1, sh, &id), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK_STATUS(isect_scene_add_triangles(s, v, 3, 0, ix, 0, sh, &id), ISECT_ERROR_INVALID_ARGUMENT);

    /* the largest legal vertex count is accepted (shared: nothing is read) */
    CHECK_OK(isect_scene_add_triangles(s, v, UINT32_MAX, 0, ix, 1, sh, &id));
    CHECK(id == 0);
    check_next_id(s, 1);
    isect_scene_release(s);
}

static void test_sphere_counts(void)
{
    static const float sp[4] = {0, 0, 0, 1};
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    const unsigned sh = ISECT_BUFFER_SHARED;
    const size_t counts[] = {(size_t)ISECT_MAX_PRIMITIVES + 1, (size_t)UINT32_MAX,
                             (size_t)UINT32_MAX + 1, SIZE_MAX / 16 + 1, SIZE_MAX};
    for (size_t i = 0; i < sizeof counts / sizeof *counts; i++) {
        CHECK_STATUS(isect_scene_add_spheres(s, sp, counts[i], 0, sh, NULL), ISECT_ERROR_OVERFLOW);
        CHECK_STATUS(isect_scene_add_spheres(s, sp, counts[i], 0, 0, NULL), ISECT_ERROR_OVERFLOW);
    }
    /* (count - 1) * stride overflows */
    CHECK_STATUS(isect_scene_add_spheres(s, sp, (size_t)1 << 20, (size_t)1 << 60, sh, NULL),
                 ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_spheres(s, sp, 2, SIZE_MAX - 3, sh, NULL), ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_spheres(s, sp, 0, 0, sh, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    check_next_id(s, 0);
    isect_scene_release(s);
}

static void test_primitive_limit(void)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, (size_t)ISECT_MAX_PRIMITIVES + 1, NULL),
                 ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, (size_t)UINT32_MAX + 1, NULL), ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, SIZE_MAX, NULL), ISECT_ERROR_OVERFLOW);

    /* fill the scene to the limit with several adds, then one more */
    const size_t half = ISECT_MAX_PRIMITIVES / 2;
    uint32_t id;
    CHECK_OK(isect_scene_add_user(s, &user_geom, half, &id));
    CHECK(id == 0);
    CHECK_OK(isect_scene_add_user(s, &user_geom, half, &id));
    CHECK(id == 1);
    size_t left = ISECT_MAX_PRIMITIVES - 2 * half; /* 1 */
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, left + 1, NULL), ISECT_ERROR_OVERFLOW);
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, SIZE_MAX - half, NULL), ISECT_ERROR_OVERFLOW);
    static const float sp[4] = {0, 0, 0, 1};
    CHECK_STATUS(isect_scene_add_spheres(s, sp, left + 1, 0, ISECT_BUFFER_SHARED, NULL),
                 ISECT_ERROR_OVERFLOW);
    static const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    static const uint32_t ix[6] = {0, 1, 2, 0, 1, 2};
    CHECK_STATUS(isect_scene_add_triangles(s, v, 3, 0, ix, left + 1, 0, NULL), ISECT_ERROR_OVERFLOW);
    CHECK_OK(isect_scene_add_user(s, &user_geom, left, &id)); /* exactly at the limit */
    CHECK(id == 2);
    CHECK(s->prim_count == ISECT_MAX_PRIMITIVES);
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, 1, NULL), ISECT_ERROR_OVERFLOW);
    isect_scene_release(s);
}

/* A scene of 2^31 - 1 user primitives on an allocator that refuses big
 * blocks: the commit fails with OUT_OF_MEMORY (its bounds array alone would
 * be 64 GiB), leaves nothing allocated but the scene, and the scene is still
 * releasable. */
static void test_huge_commit(void)
{
    isect_allocator a = {capped_alloc, capped_release, NULL};
    isect_scene *s;
    CHECK_OK(isect_scene_create_with_allocator(&a, &s));
    CHECK_OK(isect_scene_add_user(s, &user_geom, ISECT_MAX_PRIMITIVES, NULL));
    long before = atomic_load(&live_blocks);
    for (int accel = 0; accel < 2; accel++) {
        isect_build_options o;
        isect_build_options_init(&o);
        o.accel = accel ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
        CHECK_STATUS(isect_scene_commit(s, &o), ISECT_ERROR_OUT_OF_MEMORY);
        CHECK(atomic_load(&live_blocks) == before);
    }
    isect_ray r = {{0, 0, 0}, 0, {1, 0, 0}, INFINITY};
    isect_hit h;
    CHECK_STATUS(isect_intersect1(s, &r, &h), ISECT_ERROR_INVALID_OPERATION);
    isect_scene_release(s);
    CHECK(atomic_load(&live_blocks) == 0);
}

/* ISECT_MAX_GEOMETRIES: reaching it for real would need ~2 GiB of geometry
 * records, so the count is faked in the scene (white box) for the check and
 * put back before the release. */
static void test_geometry_limit(void)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    for (uint32_t i = 0; i < 20; i++) /* past the first growth of the array */
        check_next_id(s, i);
    uint32_t real = s->geom_count;
    s->geom_count = ISECT_MAX_GEOMETRIES;
    CHECK_STATUS(isect_scene_add_user(s, &user_geom, 1, NULL), ISECT_ERROR_OVERFLOW);
    static const float sp[4] = {0, 0, 0, 1};
    CHECK_STATUS(isect_scene_add_spheres(s, sp, 1, 0, 0, NULL), ISECT_ERROR_OVERFLOW);
    static const float v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    static const uint32_t ix[3] = {0, 1, 2};
    CHECK_STATUS(isect_scene_add_triangles(s, v, 3, 0, ix, 1, 0, NULL), ISECT_ERROR_OVERFLOW);
    CHECK(s->geom_count == ISECT_MAX_GEOMETRIES);
    s->geom_count = real;
    check_next_id(s, real);
    isect_scene_release(s);
}

int main(void)
{
    if (sizeof(size_t) < 8) {
        printf("test_limits: needs a 64-bit size_t, skipped\n");
        return TU_SKIP;
    }
    test_triangle_counts();
    test_sphere_counts();
    test_primitive_limit();
    test_huge_commit();
    test_geometry_limit();
    return tu_finish("test_limits");
}
