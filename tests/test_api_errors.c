/*
 * test_api_errors.c — every misuse of the API returns its documented status
 * with a message in isect_last_error(); allocation failures at every point
 * return ISECT_ERROR_OUT_OF_MEMORY and leak nothing; rays that can never
 * hit are a miss with ISECT_OK; the version macros and functions agree.
 */
#include "internal.h"
#include "testutil.h"

#include <stdatomic.h>

/* the call returns `expected` and leaves a message */
#define EXPECT_ERR(call, expected)                                                                \
    do {                                                                                          \
        isect__fail(ISECT_OK, "%s", ""); /* clear the message first */                           \
        CHECK_STATUS(call, expected);                                                             \
        CHECK_MSG(isect_last_error() != NULL && isect_last_error()[0] != '\0',                    \
                  "%s: no message in isect_last_error()", #call);                                 \
    } while (0)

static const float tri_v[] = {-1, -1, 5, 1, -1, 5, 0, 1, 5};
static const uint32_t tri_i[] = {0, 1, 2};
static const float sph[4] = {0, 0, 10, 1};

static void user_bounds(void *u, uint32_t prim, float lo[3], float hi[3])
{
    (void)u, (void)prim;
    lo[0] = lo[1] = lo[2] = -1;
    hi[0] = hi[1] = hi[2] = 1;
}
static bool user_intersect(void *u, uint32_t prim, const isect_ray *r, isect_hit *h)
{
    (void)u, (void)prim, (void)r, (void)h;
    return false;
}

static bool is_miss(const isect_hit *h)
{
    return h->t == INFINITY && h->u == 0 && h->v == 0 && h->ng[0] == 0 && h->ng[1] == 0 &&
           h->ng[2] == 0 && h->geom_id == ISECT_INVALID_ID && h->prim_id == ISECT_INVALID_ID &&
           h->inst_id == ISECT_INVALID_ID;
}

static void poison(isect_hit *h)
{
    memset(h, 0x5A, sizeof *h);
}

static void test_version(void)
{
    CHECK(isect_version() == ISECT_VERSION);
    CHECK(ISECT_VERSION == ISECT_VERSION_MAJOR * 10000 + ISECT_VERSION_MINOR * 100 + ISECT_VERSION_PATCH);
    CHECK(strcmp(isect_version_string(), ISECT_VERSION_STRING) == 0);
    char buf[64];
    snprintf(buf, sizeof buf, "%d.%d.%d", ISECT_VERSION_MAJOR, ISECT_VERSION_MINOR, ISECT_VERSION_PATCH);
    CHECK(strcmp(buf, ISECT_VERSION_STRING) == 0);
    /* status names */
    CHECK(strcmp(isect_status_string(ISECT_OK), "ISECT_OK") == 0);
    CHECK(strcmp(isect_status_string(ISECT_ERROR_INVALID_ARGUMENT), "ISECT_ERROR_INVALID_ARGUMENT") == 0);
    CHECK(strcmp(isect_status_string(ISECT_ERROR_OUT_OF_MEMORY), "ISECT_ERROR_OUT_OF_MEMORY") == 0);
    CHECK(strcmp(isect_status_string(ISECT_ERROR_OUT_OF_RANGE), "ISECT_ERROR_OUT_OF_RANGE") == 0);
    CHECK(strcmp(isect_status_string(ISECT_ERROR_OVERFLOW), "ISECT_ERROR_OVERFLOW") == 0);
    CHECK(strcmp(isect_status_string(ISECT_ERROR_INVALID_OPERATION), "ISECT_ERROR_INVALID_OPERATION") == 0);
    CHECK(strcmp(isect_status_string(ISECT_ERROR_UNSUPPORTED), "ISECT_ERROR_UNSUPPORTED") == 0);
    CHECK(isect_status_string((isect_status)77) != NULL);
    /* options */
    isect_build_options o;
    memset(&o, 0x7F, sizeof o);
    isect_build_options_init(&o);
    CHECK(o.accel == ISECT_ACCEL_BVH && o.quality == ISECT_BUILD_DEFAULT && o.max_leaf_size == 0 &&
          o.threads == 0);
    isect_build_options_init(NULL); /* harmless */
}

static void test_create_release(void)
{
    EXPECT_ERR(isect_scene_create(NULL), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_create_with_allocator(NULL, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    isect_scene *s = (isect_scene *)(uintptr_t)1;
    isect_allocator a = {NULL, NULL, NULL};
    EXPECT_ERR(isect_scene_create_with_allocator(&a, &s), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(s == NULL);
    isect_allocator b = isect__default_allocator;
    b.release = NULL;
    EXPECT_ERR(isect_scene_create_with_allocator(&b, &s), ISECT_ERROR_INVALID_ARGUMENT);
    b = isect__default_allocator;
    b.aligned_alloc = NULL;
    EXPECT_ERR(isect_scene_create_with_allocator(&b, &s), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK_OK(isect_scene_create_with_allocator(NULL, &s)); /* NULL: malloc/free */
    CHECK(s != NULL);
    isect_scene_release(s);
    isect_scene_release(NULL);
}

static void test_add_errors(void)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    uint32_t id = 4242;
    const float *V = tri_v;
    const uint32_t *I = tri_i;

    /* triangles */
    EXPECT_ERR(isect_scene_add_triangles(NULL, V, 3, 0, I, 1, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, NULL, 3, 0, I, 1, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, NULL, 1, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 0, 0, I, 1, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, 0, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    const size_t bad_vstrides[] = {4, 8, 11, 13, 14, 15, 18};
    for (size_t i = 0; i < sizeof bad_vstrides / sizeof bad_vstrides[0]; i++)
        EXPECT_ERR(isect_scene_add_triangles(s, V, 3, bad_vstrides[i], I, 1, 0, &id),
                   ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, 1, 2u, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, 1, 0x80000000u, &id),
               ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, 1, ISECT_BUFFER_SHARED | 4u, &id),
               ISECT_ERROR_INVALID_ARGUMENT);
    const uint32_t oob[3] = {0, 1, 3};
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, oob, 1, ISECT_BUFFER_COPY, &id),
               ISECT_ERROR_OUT_OF_RANGE);
    const uint32_t oob2[6] = {0, 1, 2, 0xFFFFFFFFu, 0, 1};
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, oob2, 2, ISECT_BUFFER_COPY, &id),
               ISECT_ERROR_OUT_OF_RANGE);
    /* sizes whose byte counts overflow, or beyond the limits: rejected
     * before a byte of the (small) buffers is read */
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, SIZE_MAX / 4, 0, &id), ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, SIZE_MAX / 4, ISECT_BUFFER_SHARED, &id),
               ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_triangles(s, V, (size_t)UINT32_MAX + 2, 0, I, 1, 0, &id),
               ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_triangles(s, V, SIZE_MAX / 8, 0, I, 1, ISECT_BUFFER_SHARED, &id),
               ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, (size_t)ISECT_MAX_PRIMITIVES + 1,
                                         ISECT_BUFFER_COPY, &id),
               ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, (size_t)ISECT_MAX_PRIMITIVES + 1,
                                         ISECT_BUFFER_SHARED, &id),
               ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_triangles(s, V, 3, 0, I, SIZE_MAX / 12 + 1, 0, &id),
               ISECT_ERROR_OVERFLOW);
    CHECK(id == 4242); /* untouched on failure */

    /* spheres */
    EXPECT_ERR(isect_scene_add_spheres(NULL, sph, 1, 0, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_spheres(s, NULL, 1, 0, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_spheres(s, sph, 0, 0, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    const size_t bad_sstrides[] = {4, 12, 15, 17, 18, 22};
    for (size_t i = 0; i < sizeof bad_sstrides / sizeof bad_sstrides[0]; i++)
        EXPECT_ERR(isect_scene_add_spheres(s, sph, 1, bad_sstrides[i], 0, &id),
                   ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_spheres(s, sph, 1, 0, 8u, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_spheres(s, sph, SIZE_MAX / 8, 0, 0, &id), ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_spheres(s, sph, SIZE_MAX / 8, 0, ISECT_BUFFER_SHARED, &id),
               ISECT_ERROR_OVERFLOW);
    EXPECT_ERR(isect_scene_add_spheres(s, sph, (size_t)ISECT_MAX_PRIMITIVES + 1, 0, 0, &id),
               ISECT_ERROR_OVERFLOW);
    CHECK(id == 4242);

    /* user */
    isect_user_geometry ug = {user_bounds, user_intersect, NULL, NULL};
    EXPECT_ERR(isect_scene_add_user(NULL, &ug, 1, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_user(s, NULL, 1, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_user(s, &ug, 0, &id), ISECT_ERROR_INVALID_ARGUMENT);
    isect_user_geometry nb = {NULL, user_intersect, NULL, NULL};
    isect_user_geometry ni = {user_bounds, NULL, NULL, NULL};
    EXPECT_ERR(isect_scene_add_user(s, &nb, 1, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_user(s, &ni, 1, &id), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_add_user(s, &ug, (size_t)ISECT_MAX_PRIMITIVES + 1, &id),
               ISECT_ERROR_OVERFLOW);
    CHECK(id == 4242);

    /* none of the failures added a geometry: the next id is 0 */
    CHECK_OK(isect_scene_add_spheres(s, sph, 1, 0, 0, &id));
    CHECK(id == 0);
    /* the primitive limit counts the whole scene */
    EXPECT_ERR(isect_scene_add_user(s, &ug, ISECT_MAX_PRIMITIVES, &id), ISECT_ERROR_OVERFLOW);
    CHECK_OK(isect_scene_add_user(s, &ug, ISECT_MAX_PRIMITIVES - 1, NULL)); /* exactly the limit */
    EXPECT_ERR(isect_scene_add_user(s, &ug, 1, NULL), ISECT_ERROR_OVERFLOW);
    isect_scene_release(s);
}

static void test_commit_errors(void)
{
    isect_scene *s;
    isect_hit h;
    bool occ;
    isect_ray ray = {{0, 0, 0}, 0, {0, 0, 1}, INFINITY};
    isect_scene_stats st;
    isect_build_options o;

    EXPECT_ERR(isect_scene_commit(NULL, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, NULL));

    /* queries and stats before commit */
    poison(&h);
    EXPECT_ERR(isect_intersect1(s, &ray, &h), ISECT_ERROR_INVALID_OPERATION);
    CHECK(is_miss(&h));
    occ = true;
    EXPECT_ERR(isect_occluded1(s, &ray, &occ), ISECT_ERROR_INVALID_OPERATION);
    CHECK(!occ);
    EXPECT_ERR(isect_intersect(s, &ray, &h, 1, 1), ISECT_ERROR_INVALID_OPERATION);
    EXPECT_ERR(isect_occluded(s, &ray, &occ, 1, 1), ISECT_ERROR_INVALID_OPERATION);
    EXPECT_ERR(isect_scene_get_stats(s, &st), ISECT_ERROR_INVALID_OPERATION);

    /* unknown enums: rejected, the scene stays uncommitted */
    isect_build_options_init(&o);
    o.accel = (isect_accel)2;
    EXPECT_ERR(isect_scene_commit(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
    o.accel = (isect_accel)-1;
    EXPECT_ERR(isect_scene_commit(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
    isect_build_options_init(&o);
    o.quality = (isect_build_quality)3;
    EXPECT_ERR(isect_scene_commit(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
    o.quality = (isect_build_quality)-7;
    EXPECT_ERR(isect_scene_commit(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_intersect1(s, &ray, &h), ISECT_ERROR_INVALID_OPERATION);
    CHECK_OK(isect_scene_add_spheres(s, sph, 1, 0, 0, NULL)); /* still open */

    /* commit, then everything that changes the scene is refused */
    CHECK_OK(isect_scene_commit(s, NULL));
    EXPECT_ERR(isect_scene_commit(s, NULL), ISECT_ERROR_INVALID_OPERATION);
    uint32_t id = 4242;
    EXPECT_ERR(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, &id), ISECT_ERROR_INVALID_OPERATION);
    EXPECT_ERR(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, ISECT_BUFFER_SHARED, &id),
               ISECT_ERROR_INVALID_OPERATION);
    const uint32_t oob[3] = {0, 1, 7};
    EXPECT_ERR(isect_scene_add_triangles(s, tri_v, 3, 0, oob, 1, 0, &id), ISECT_ERROR_INVALID_OPERATION);
    EXPECT_ERR(isect_scene_add_spheres(s, sph, 1, 0, 0, &id), ISECT_ERROR_INVALID_OPERATION);
    isect_user_geometry ug = {user_bounds, user_intersect, NULL, NULL};
    EXPECT_ERR(isect_scene_add_user(s, &ug, 1, &id), ISECT_ERROR_INVALID_OPERATION);
    CHECK(id == 4242);

    /* NULL arguments of the queries */
    poison(&h);
    EXPECT_ERR(isect_intersect1(NULL, &ray, &h), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(is_miss(&h));
    poison(&h);
    EXPECT_ERR(isect_intersect1(s, NULL, &h), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(is_miss(&h));
    EXPECT_ERR(isect_intersect1(s, &ray, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    occ = true;
    EXPECT_ERR(isect_occluded1(NULL, &ray, &occ), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(!occ);
    occ = true;
    EXPECT_ERR(isect_occluded1(s, NULL, &occ), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK(!occ);
    EXPECT_ERR(isect_occluded1(s, &ray, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_intersect(NULL, &ray, &h, 1, 0), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_intersect(s, NULL, &h, 1, 0), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_intersect(s, &ray, NULL, 1, 0), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_occluded(NULL, &ray, &occ, 1, 0), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_occluded(s, NULL, &occ, 1, 0), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_occluded(s, &ray, NULL, 1, 0), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK_OK(isect_intersect(s, NULL, NULL, 0, 0)); /* count 0: nothing to do */
    CHECK_OK(isect_occluded(s, NULL, NULL, 0, 3));
    EXPECT_ERR(isect_scene_get_stats(NULL, &st), ISECT_ERROR_INVALID_ARGUMENT);
    EXPECT_ERR(isect_scene_get_stats(s, NULL), ISECT_ERROR_INVALID_ARGUMENT);
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.geometry_count == 2 && st.primitive_count == 2 && st.accel == ISECT_ACCEL_BVH);
    /* and it works */
    CHECK_OK(isect_intersect1(s, &ray, &h));
    CHECK(h.geom_id == 0 && h.t == 5.0f);
    isect_scene_release(s);

    /* shared indices are checked at commit; fixed, the commit succeeds */
    uint32_t shared_ix[3] = {0, 1, 3};
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, shared_ix, 1, ISECT_BUFFER_SHARED, NULL));
    for (int a = 0; a < 2; a++) {
        isect_build_options_init(&o);
        o.accel = a ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
        EXPECT_ERR(isect_scene_commit(s, &o), ISECT_ERROR_OUT_OF_RANGE);
    }
    EXPECT_ERR(isect_intersect1(s, &ray, &h), ISECT_ERROR_INVALID_OPERATION);
    shared_ix[2] = 0xFFFFFFFFu;
    EXPECT_ERR(isect_scene_commit(s, NULL), ISECT_ERROR_OUT_OF_RANGE);
    shared_ix[2] = 2;
    CHECK_OK(isect_scene_commit(s, NULL));
    CHECK_OK(isect_intersect1(s, &ray, &h));
    CHECK(h.geom_id == 0 && h.t == 5.0f);
    isect_scene_release(s);
}

/* Rays that can never hit: a miss, not occluded, ISECT_OK. */
static void test_bad_rays(void)
{
    for (int a = 0; a < 2; a++) {
        isect_scene *s;
        CHECK_OK(isect_scene_create(&s));
        CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, NULL));
        CHECK_OK(isect_scene_add_spheres(s, sph, 1, 0, 0, NULL));
        isect_build_options o;
        isect_build_options_init(&o);
        o.accel = a ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
        CHECK_OK(isect_scene_commit(s, &o));
        const isect_ray good = {{0, 0, 0}, 0, {0, 0, 1}, INFINITY};
        isect_ray bad[32];
        int n = 0;
        for (int k = 0; k < 8; k++) { /* NaN in each field */
            isect_ray r = good;
            float *f = (float *)&r;
            f[k] = NAN;
            bad[n++] = r;
        }
        for (int k = 0; k < 3; k++) { /* infinite origin / direction components */
            isect_ray r = good;
            r.org[k] = k == 1 ? -INFINITY : INFINITY;
            bad[n++] = r;
            r = good;
            r.dir[k] = INFINITY;
            bad[n++] = r;
        }
        {
            isect_ray r = good;
            r.dir[2] = 0; /* zero direction */
            bad[n++] = r;
            r.dir[2] = -0.0f;
            bad[n++] = r;
            r = good;
            r.tmin = 6, r.tmax = 4; /* tmin > tmax */
            bad[n++] = r;
            r.tmin = INFINITY, r.tmax = 5;
            bad[n++] = r;
            r.tmin = 0, r.tmax = -INFINITY;
            bad[n++] = r;
        }
        for (int i = 0; i < n; i++) {
            isect_hit h;
            poison(&h);
            bool occ = true;
            CHECK_OK(isect_intersect1(s, &bad[i], &h));
            CHECK_MSG(is_miss(&h), "bad ray %d: not a miss (t %g)", i, h.t);
            CHECK_OK(isect_occluded1(s, &bad[i], &occ));
            CHECK_MSG(!occ, "bad ray %d occluded", i);
        }
        isect_hit hits[32];
        bool occs[32];
        CHECK_OK(isect_intersect(s, bad, hits, (size_t)n, 2));
        CHECK_OK(isect_occluded(s, bad, occs, (size_t)n, 2));
        for (int i = 0; i < n; i++)
            CHECK(is_miss(&hits[i]) && !occs[i]);
        /* a tiny direction is fine */
        isect_ray r = good;
        r.dir[2] = 1e-30f;
        isect_hit h;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 0 && h.t == 5e30f);
        /* tmin == tmax hitting exactly at t: a hit (triangle at 5, sphere at 9) */
        r = good;
        r.tmin = r.tmax = 5;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 0 && h.t == 5.0f);
        bool occ = false;
        CHECK_OK(isect_occluded1(s, &r, &occ));
        CHECK(occ);
        r.tmin = r.tmax = 9;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 1 && h.t == 9.0f);
        r.tmin = r.tmax = 7;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(is_miss(&h));
        /* negative tmin with a ray starting past the triangle */
        r = good;
        r.org[2] = 6;
        r.tmin = -1;
        r.tmax = 0;
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK(h.geom_id == 0 && h.t == -1.0f);
        isect_scene_release(s);
    }
}

/* ---------------------------------------------------- allocator faults */

typedef struct counting_alloc {
    atomic_long calls;   /* allocations attempted */
    atomic_long live;    /* allocated and not released */
    atomic_long bad_alignment;
    long fail_at;        /* fail the fail_at-th attempt (1-based); 0 = never; -1 = always */
} counting_alloc;

static void *ca_alloc(void *user, size_t alignment, size_t size)
{
    counting_alloc *c = user;
    long k = atomic_fetch_add(&c->calls, 1) + 1;
    if (alignment == 0 || (alignment & (alignment - 1)) != 0 || alignment > 64)
        atomic_fetch_add(&c->bad_alignment, 1);
    if (c->fail_at == -1 || k == c->fail_at)
        return NULL;
    size_t al = alignment < sizeof(void *) ? sizeof(void *) : alignment;
    void *p = aligned_alloc(al, (size + al) / al * al); /* a multiple of al, never 0 */
    if (!p)
        return NULL;
    atomic_fetch_add(&c->live, 1);
    return p;
}

static void ca_release(void *user, void *p)
{
    counting_alloc *c = user;
    if (p)
        atomic_fetch_sub(&c->live, 1);
    free(p);
}

static void ca_init(counting_alloc *c, long fail_at)
{
    atomic_init(&c->calls, 0);
    atomic_init(&c->live, 0);
    atomic_init(&c->bad_alignment, 0);
    c->fail_at = fail_at;
}

/* The scene of the fault-injection runs: every kind, copied and shared,
 * enough geometries to grow the geometry array, and a BVH or scan commit.
 * Returns the status of the first failing step (ISECT_OK if none) and the
 * scene in *out (or NULL). */
static isect_status build_faulty(isect_allocator *a, isect_accel accel, unsigned threads,
                                 isect_scene **out, int *failed_step)
{
    static float verts[3 * 400];
    static uint32_t idx[3 * 300];
    static float spheres[4 * 50];
    static bool init;
    if (!init) {
        tu_rng rng;
        tu_seed(&rng, 1, 1);
        for (int i = 0; i < 3 * 400; i++)
            verts[i] = tu_range(&rng, -10, 10);
        for (int i = 0; i < 3 * 300; i++)
            idx[i] = tu_next(&rng) % 400;
        for (int i = 0; i < 50; i++) {
            for (int k = 0; k < 3; k++)
                spheres[4 * i + k] = tu_range(&rng, -10, 10);
            spheres[4 * i + 3] = 0.5f;
        }
        init = true;
    }
    *out = NULL;
    isect_scene *s;
    isect_status st = isect_scene_create_with_allocator(a, &s);
    *failed_step = 0;
    if (st != ISECT_OK)
        return st;
    *out = s;
    isect_user_geometry ug = {user_bounds, user_intersect, NULL, NULL};
    for (int g = 0; g < 10; g++) { /* 30 geometries: the array grows twice */
        *failed_step = 1 + 4 * g;
        st = isect_scene_add_triangles(s, verts, 400, 0, idx, 300, g % 2 ? ISECT_BUFFER_SHARED : 0, NULL);
        if (st != ISECT_OK)
            return st;
        *failed_step = 2 + 4 * g;
        st = isect_scene_add_spheres(s, spheres, 50, 0, g % 3 ? 0 : ISECT_BUFFER_SHARED, NULL);
        if (st != ISECT_OK)
            return st;
        *failed_step = 3 + 4 * g;
        st = isect_scene_add_user(s, &ug, 5, NULL);
        if (st != ISECT_OK)
            return st;
    }
    *failed_step = 100;
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    o.threads = threads;
    return isect_scene_commit(s, &o);
}

static void test_allocator_faults(void)
{
    /* failing every allocation: create fails cleanly */
    counting_alloc c;
    ca_init(&c, -1);
    isect_allocator a = {ca_alloc, ca_release, &c};
    isect_scene *s = (isect_scene *)(uintptr_t)1;
    EXPECT_ERR(isect_scene_create_with_allocator(&a, &s), ISECT_ERROR_OUT_OF_MEMORY);
    CHECK(s == NULL);
    CHECK(atomic_load(&c.calls) >= 1 && atomic_load(&c.live) == 0);

    const isect_ray ray = {{0, 0, -20}, 0, {0.01f, 0.02f, 1}, INFINITY};
    for (int mode = 0; mode < 3; mode++) {
        isect_accel accel = mode == 1 ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
        unsigned threads = mode == 2 ? 2 : 1;
        /* a clean run: how many allocations, nothing left after release */
        ca_init(&c, 0);
        int step;
        CHECK_OK(build_faulty(&a, accel, threads, &s, &step));
        long total = atomic_load(&c.calls);
        isect_hit ref;
        CHECK_OK(isect_intersect1(s, &ray, &ref));
        CHECK(ref.geom_id != ISECT_INVALID_ID);
        isect_scene_release(s);
        CHECK(atomic_load(&c.live) == 0);
        CHECK(atomic_load(&c.bad_alignment) == 0);
        CHECK(total > 10);
        /* fail the k-th allocation, for every k */
        long bad_status = 0, leaks = 0, recommit_fail = 0;
        for (long k = 1; k <= total + 2; k++) {
            ca_init(&c, k);
            isect_status st = build_faulty(&a, accel, threads, &s, &step);
            if (k <= total && st != ISECT_ERROR_OUT_OF_MEMORY) {
                /* a multi-threaded build may allocate in a different order,
                 * but some allocation must have failed */
                if (!(threads > 1 && st == ISECT_OK && atomic_load(&c.calls) < k)) {
                    if (bad_status++ < 5)
                        fprintf(stderr, "fail at %ld of %ld (step %d): %s\n", k, total, step,
                                isect_status_string(st));
                }
            }
            if (st != ISECT_OK)
                CHECK_MSG(isect_last_error()[0] != '\0', "fail at %ld: no message", k);
            if (k > total)
                CHECK(st == ISECT_OK);
            if (st != ISECT_OK && step == 100) {
                /* a failed commit leaves the scene uncommitted and usable */
                isect_hit h;
                CHECK_STATUS(isect_intersect1(s, &ray, &h), ISECT_ERROR_INVALID_OPERATION);
                isect_build_options o;
                isect_build_options_init(&o);
                o.accel = accel;
                o.threads = threads;
                if (isect_scene_commit(s, &o) != ISECT_OK) {
                    recommit_fail++;
                } else {
                    CHECK_OK(isect_intersect1(s, &ray, &h));
                    CHECK(memcmp(&h, &ref, sizeof h) == 0);
                }
            }
            isect_scene_release(s);
            if (atomic_load(&c.live) != 0) {
                if (leaks++ < 5)
                    fprintf(stderr, "fail at %ld of %ld (step %d): %ld blocks leaked\n", k, total,
                            step, atomic_load(&c.live));
            }
        }
        printf("%s, %u thread(s): %ld allocations, each failed in turn\n",
               accel == ISECT_ACCEL_SCAN ? "scan" : "default accelerator", threads, total);
        CHECK_MSG(bad_status == 0, "mode %d: %ld injected failures did not return OUT_OF_MEMORY", mode,
                  bad_status);
        CHECK_MSG(leaks == 0, "mode %d: %ld injected failures leaked", mode, leaks);
        CHECK_MSG(recommit_fail == 0, "mode %d: %ld failed commits could not be redone", mode,
                  recommit_fail);
        CHECK(atomic_load(&c.bad_alignment) == 0);
    }
}

int main(void)
{
    test_version();
    test_create_release();
    test_add_errors();
    test_commit_errors();
    test_bad_rays();
    test_allocator_faults();
    return tu_finish("test_api_errors");
}
