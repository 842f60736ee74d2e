/*
 * test_fault_injection.c — systematic allocation-failure injection.
 *
 * A counting allocator fails exactly the k-th allocation (once: later ones
 * succeed again).  A fixed scenario — create a scene, add every kind of
 * geometry (triangles copied and shared, spheres copied and shared, user
 * geometry, enough geometries to grow the geometry array; big triangles
 * that DEFAULT's spatial splits cut), commit, query —
 * is run for every k from 1 to the number of allocations the scenario makes,
 * once with the BVH at each quality and once with the scan.  Each run must:
 *   - see ISECT_ERROR_OUT_OF_MEMORY from exactly the call that hit the
 *     failure (never a crash, never another status);
 *   - leave the scene usable: the failed call is retried (the allocator no
 *     longer fails) and the scenario completes with the same query results
 *     as a run without failure;
 *   - leak nothing: every block is released by isect_scene_release, and the
 *     allocator checks each release is of a live block it handed out.
 * A second pass releases the scene right at the failure instead of retrying.
 * The commits run single-threaded so that the k-th allocation is the same
 * every run; a last pass fails allocations of a multi-threaded commit.
 *
 * Every k is tested up to ISECT_FAULT_MAX_K (default 3000) allocations per
 * scenario; past it, an even sample of 3000 k (ISECT_FAULT_ALL=1: all).
 */
#define _POSIX_C_SOURCE 200809L
#include "internal.h"
#include "testutil.h"

#include <pthread.h>
#include <stdatomic.h>

/* ------------------------------------------------ the counting allocator */

#define MAGIC_LIVE 0x15EC7A11u
#define MAGIC_DEAD 0xDEADBEEFu
#define HEADER 64

typedef struct fault_alloc {
    atomic_long calls;     /* allocations attempted */
    atomic_long live;      /* outstanding blocks */
    atomic_long fail_at;   /* the call number to fail (1-based), 0 = none */
    atomic_long failed;    /* failures injected */
    atomic_long bad;       /* bad releases / alignments seen */
    atomic_long fail_from; /* fail every call from this one on (0 = off) */
} fault_alloc;

static void *fa_alloc(void *user, size_t alignment, size_t size)
{
    fault_alloc *fa = user;
    long n = atomic_fetch_add(&fa->calls, 1) + 1;
    if (alignment == 0 || (alignment & (alignment - 1)) || alignment > 64)
        atomic_fetch_add(&fa->bad, 1);
    long ff = atomic_load(&fa->fail_from);
    if (n == atomic_load(&fa->fail_at) || (ff && n >= ff)) {
        atomic_fetch_add(&fa->failed, 1);
        return NULL;
    }
    if (size > SIZE_MAX - HEADER)
        return NULL;
    unsigned char *p = NULL;
    if (posix_memalign((void **)&p, HEADER, size + HEADER) != 0)
        return NULL;
    uint32_t m = MAGIC_LIVE;
    memcpy(p, &m, sizeof m);
    memcpy(p + 8, &size, sizeof size);
    memset(p + HEADER, 0xA5, size); /* no reliance on zeroed memory */
    atomic_fetch_add(&fa->live, 1);
    return p + HEADER;
}

static void fa_release(void *user, void *ptr)
{
    fault_alloc *fa = user;
    if (!ptr) {
        atomic_fetch_add(&fa->bad, 1); /* the library never frees NULL through us */
        return;
    }
    unsigned char *p = (unsigned char *)ptr - HEADER;
    uint32_t m;
    memcpy(&m, p, sizeof m);
    if (m != MAGIC_LIVE) {
        atomic_fetch_add(&fa->bad, 1); /* double free or foreign block */
        return;
    }
    m = MAGIC_DEAD;
    memcpy(p, &m, sizeof m);
    atomic_fetch_sub(&fa->live, 1);
    free(p);
}

static void fa_reset(fault_alloc *fa, long fail_at)
{
    atomic_store(&fa->calls, 0);
    atomic_store(&fa->live, 0);
    atomic_store(&fa->fail_at, fail_at);
    atomic_store(&fa->failed, 0);
    atomic_store(&fa->bad, 0);
    atomic_store(&fa->fail_from, 0);
}

/* --------------------------------------------------------- the scenario */

static float *mesh_v;
static uint32_t *mesh_i;
static size_t mesh_nv, mesh_nt;
static float sph[4 * 64];
/* big triangles over all of the grid (four ramps z = 0.4 x + c): every
 * object split's children hold them all, so DEFAULT's top levels cut them
 * with spatial splits, whose allocations are then tested */
static const float shell_v[] = {-1, -1, -0.7f, 1, -1, 0.1f, -1, 1, -0.7f, 1, 1, 0.1f,
                                -1, -1, -0.4f, 1, -1, 0.4f, -1, 1, -0.4f, 1, 1, 0.4f,
                                -1, -1, -0.1f, 1, -1, 0.7f, -1, 1, -0.1f, 1, 1, 0.7f,
                                -1, -1, 0.2f,  1, -1, 1.0f, -1, 1, 0.2f,  1, 1, 1.0f};
static const uint32_t shell_i[] = {0, 1, 3, 0, 3, 2, 4, 5, 7, 4, 7, 6, 8, 9, 11, 8, 11, 10, 12, 13, 15, 12, 15, 14};

static void make_data(size_t grid)
{
    /* a wavy grid: enough triangles that the BVH builder has real work */
    mesh_nv = (grid + 1) * (grid + 1);
    mesh_nt = 2 * grid * grid;
    mesh_v = malloc(mesh_nv * 3 * sizeof(float));
    mesh_i = malloc(mesh_nt * 3 * sizeof(uint32_t));
    for (size_t y = 0; y <= grid; y++)
        for (size_t x = 0; x <= grid; x++) {
            float *p = &mesh_v[3 * (y * (grid + 1) + x)];
            p[0] = (float)x / (float)grid * 2.0f - 1.0f;
            p[1] = (float)y / (float)grid * 2.0f - 1.0f;
            p[2] = 0.1f * sinf(7.0f * p[0]) * cosf(5.0f * p[1]);
        }
    size_t t = 0;
    for (size_t y = 0; y < grid; y++)
        for (size_t x = 0; x < grid; x++) {
            uint32_t a = (uint32_t)(y * (grid + 1) + x), b = a + 1, c = a + (uint32_t)(grid + 1), d = c + 1;
            uint32_t q[6] = {a, b, d, a, d, c};
            memcpy(&mesh_i[3 * t], q, sizeof q);
            t += 2;
        }
    tu_rng r;
    tu_seed(&r, 5, 6);
    for (int i = 0; i < 64; i++) {
        sph[4 * i] = tu_range(&r, -1, 1);
        sph[4 * i + 1] = tu_range(&r, -1, 1);
        sph[4 * i + 2] = tu_range(&r, 0.2f, 1);
        sph[4 * i + 3] = tu_range(&r, 0.01f, 0.1f);
    }
}

static void ub_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    (void)user;
    float c = -0.9f + 0.1f * (float)prim;
    lo[0] = c, lo[1] = -1.0f, lo[2] = -0.5f;
    hi[0] = c + 0.05f, hi[1] = 1.0f, hi[2] = -0.4f;
}

static bool ub_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    (void)user;
    /* the plane z = -0.45 within the box's x range */
    if (ray->dir[2] == 0.0f)
        return false;
    float t = (-0.45f - ray->org[2]) / ray->dir[2];
    float x = ray->org[0] + t * ray->dir[0], c = -0.9f + 0.1f * (float)prim;
    if (!(t >= ray->tmin && t <= ray->tmax) || x < c || x > c + 0.05f)
        return false;
    hit->t = t;
    hit->u = hit->v = 0.0f;
    hit->ng[0] = hit->ng[1] = 0.0f;
    hit->ng[2] = 1.0f;
    return true;
}

#define NRAYS 256
static isect_ray rays[NRAYS];
static isect_hit ref_hits[4][NRAYS];
static bool ref_occ[4][NRAYS];

static void make_rays(void)
{
    tu_rng r;
    tu_seed(&r, 11, 12);
    for (int i = 0; i < NRAYS; i++) {
        isect_ray *q = &rays[i];
        q->org[0] = tu_range(&r, -1, 1), q->org[1] = tu_range(&r, -1, 1), q->org[2] = 2.0f;
        q->dir[0] = tu_range(&r, -0.3f, 0.3f), q->dir[1] = tu_range(&r, -0.3f, 0.3f), q->dir[2] = -1.0f;
        q->tmin = 0.0f, q->tmax = INFINITY;
    }
}

typedef struct scenario_result {
    long oom_calls;  /* calls that returned OUT_OF_MEMORY */
    long bad_status; /* calls that returned something unexpected */
    bool completed;  /* the scene was committed and queried */
    bool results_ok; /* ... with the reference answers */
} scenario_result;

/* one step: retry while OUT_OF_MEMORY (the allocator fails once per k, so
 * at most one retry); when release_on_oom, give up at the first failure */
#define STEP(call)                                                                                \
    do {                                                                                          \
        isect_status st_;                                                                         \
        for (int try_ = 0;; try_++) {                                                             \
            st_ = (call);                                                                         \
            if (st_ != ISECT_ERROR_OUT_OF_MEMORY || try_ == 2)                                    \
                break;                                                                            \
            res->oom_calls++;                                                                     \
            if (release_on_oom)                                                                   \
                goto done;                                                                        \
        }                                                                                         \
        if (st_ != ISECT_OK) {                                                                    \
            res->bad_status++;                                                                    \
            fprintf(stderr, "line %d: %s -> %s (%s)\n", __LINE__, #call, isect_status_string(st_), \
                    isect_last_error());                                                          \
            goto done;                                                                            \
        }                                                                                         \
    } while (0)

/* config: 0..2 = BVH default/fast/high, 3 = scan */
static void run_scenario(fault_alloc *fa, int config, unsigned threads, bool release_on_oom,
                         scenario_result *res)
{
    memset(res, 0, sizeof *res);
    isect_allocator a = {fa_alloc, fa_release, fa};
    isect_scene *s = NULL;
    isect_user_geometry ug = {ub_bounds, ub_intersect, NULL, NULL};
    STEP(isect_scene_create_with_allocator(&a, &s));
    /* triangles: the mesh copied, then its two halves shared */
    STEP(isect_scene_add_triangles(s, mesh_v, mesh_nv, 0, mesh_i, mesh_nt, ISECT_BUFFER_COPY, NULL));
    STEP(isect_scene_add_triangles(s, mesh_v, mesh_nv, 12, mesh_i, mesh_nt / 2, ISECT_BUFFER_SHARED, NULL));
    STEP(isect_scene_add_triangles(s, mesh_v, mesh_nv, 0, mesh_i + 3 * (mesh_nt / 2),
                                   mesh_nt - mesh_nt / 2, ISECT_BUFFER_SHARED, NULL));
    STEP(isect_scene_add_triangles(s, shell_v, 16, 0, shell_i, 8, ISECT_BUFFER_COPY, NULL));
    STEP(isect_scene_add_spheres(s, sph, 32, 0, ISECT_BUFFER_COPY, NULL));
    STEP(isect_scene_add_spheres(s, sph + 4 * 32, 16, 32, ISECT_BUFFER_SHARED, NULL));
    STEP(isect_scene_add_user(s, &ug, 18, NULL));
    /* more geometries than the first geometry array holds */
    for (int i = 0; i < 12; i++)
        STEP(isect_scene_add_spheres(s, sph + 4 * i, 1, 0, i & 1 ? ISECT_BUFFER_SHARED : 0, NULL));
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = config == 3 ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
    o.quality = config == 1 ? ISECT_BUILD_FAST : config == 2 ? ISECT_BUILD_HIGH : ISECT_BUILD_DEFAULT;
    o.max_leaf_size = config == 1 ? 2 : 0;
    o.threads = threads;
    STEP(isect_scene_commit(s, &o));
    res->completed = true;
    res->results_ok = true;
    for (int i = 0; i < NRAYS; i++) {
        isect_hit h;
        bool oc;
        if (isect_intersect1(s, &rays[i], &h) != ISECT_OK || isect_occluded1(s, &rays[i], &oc) != ISECT_OK)
            res->results_ok = false;
        if (fa->fail_at == 0 && !fa->fail_from) {
            ref_hits[config][i] = h;
            ref_occ[config][i] = oc;
        } else if (memcmp(&h, &ref_hits[config][i], sizeof h) != 0 || oc != ref_occ[config][i]) {
            res->results_ok = false;
        }
    }
done:
    isect_scene_release(s);
}

static long env_long(const char *name, long def)
{
    const char *e = getenv(name);
    return e && *e ? atol(e) : def;
}

static void sweep(int config, bool release_on_oom)
{
    static const char *names[4] = {"bvh-default", "bvh-fast", "bvh-high", "scan"};
    fault_alloc fa;
    scenario_result res;
    fa_reset(&fa, 0);
    run_scenario(&fa, config, 1, false, &res);
    long total = atomic_load(&fa.calls);
    CHECK(res.completed && res.results_ok && res.bad_status == 0);
    CHECK(atomic_load(&fa.live) == 0 && atomic_load(&fa.bad) == 0);

    long max_k = env_long("ISECT_FAULT_MAX_K", 3000);
    bool all = env_long("ISECT_FAULT_ALL", 0) != 0 || total <= max_k;
    long step = all ? 1 : (total + max_k - 1) / max_k;
    long tested = 0, leaks = 0;
    for (long k = 1; k <= total; k += (k < 200 || k > total - 200) ? 1 : step) {
        fa_reset(&fa, k);
        run_scenario(&fa, config, 1, release_on_oom, &res);
        tested++;
        long failed = atomic_load(&fa.failed);
        CHECK_MSG(failed == 1, "%s k=%ld: %ld failures injected", names[config], k, failed);
        /* the failed allocation must surface as OUT_OF_MEMORY from exactly one call */
        CHECK_MSG(res.oom_calls == 1, "%s k=%ld: %ld OUT_OF_MEMORY returns", names[config], k,
                  res.oom_calls);
        CHECK_MSG(res.bad_status == 0, "%s k=%ld: unexpected status", names[config], k);
        if (!release_on_oom)
            CHECK_MSG(res.completed && res.results_ok, "%s k=%ld: retry did not give the same scene",
                      names[config], k);
        long live = atomic_load(&fa.live);
        CHECK_MSG(live == 0, "%s k=%ld: %ld blocks leaked", names[config], k, live);
        CHECK_MSG(atomic_load(&fa.bad) == 0, "%s k=%ld: bad release or alignment", names[config], k);
        leaks += live != 0;
    }
    printf("fault injection: %-11s %s: %ld allocations per run, %ld values of k tested, %ld leaking\n",
           names[config], release_on_oom ? "release at failure" : "retry after failure", total, tested,
           leaks);
}

/* Every allocation from the n-th on fails, with a multi-threaded commit (the
 * builder may allocate on several threads): still OUT_OF_MEMORY, no leak. */
static void failing_tail(void)
{
    fault_alloc fa;
    scenario_result res;
    fa_reset(&fa, 0);
    run_scenario(&fa, 0, 2, false, &res);
    long total = atomic_load(&fa.calls);
    for (long from = 1; from <= total; from += 1 + total / 200) {
        for (int config = 0; config < 4; config++) {
            fa_reset(&fa, 0);
            atomic_store(&fa.fail_from, from);
            run_scenario(&fa, config, 2, true, &res);
            CHECK_MSG(res.bad_status == 0, "fail from %ld: unexpected status", from);
            CHECK_MSG(atomic_load(&fa.live) == 0, "fail from %ld: %ld blocks leaked", from,
                      (long)atomic_load(&fa.live));
            CHECK(atomic_load(&fa.bad) == 0);
        }
    }
}

/* A commit that failed leaves the scene uncommitted: queries are refused
 * and a later commit succeeds. */
static void failed_commit_state(void)
{
    fault_alloc fa;
    fa_reset(&fa, 0);
    isect_allocator a = {fa_alloc, fa_release, &fa};
    isect_scene *s;
    CHECK_OK(isect_scene_create_with_allocator(&a, &s));
    CHECK_OK(isect_scene_add_triangles(s, mesh_v, mesh_nv, 0, mesh_i, mesh_nt, 0, NULL));
    atomic_store(&fa.fail_at, atomic_load(&fa.calls) + 1);
    CHECK_STATUS(isect_scene_commit(s, NULL), ISECT_ERROR_OUT_OF_MEMORY);
    isect_hit h;
    CHECK_STATUS(isect_intersect1(s, &rays[0], &h), ISECT_ERROR_INVALID_OPERATION);
    /* still open for more geometry, then commits */
    CHECK_OK(isect_scene_add_spheres(s, sph, 4, 0, 0, NULL));
    CHECK_OK(isect_scene_commit(s, NULL));
    CHECK_OK(isect_intersect1(s, &rays[0], &h));
    isect_scene_release(s);
    CHECK(atomic_load(&fa.live) == 0);
    /* create fails: *out is NULL, nothing allocated */
    fa_reset(&fa, 1);
    s = (isect_scene *)&fa;
    CHECK_STATUS(isect_scene_create_with_allocator(&a, &s), ISECT_ERROR_OUT_OF_MEMORY);
    CHECK(s == NULL && atomic_load(&fa.live) == 0);
}

int main(void)
{
    make_data(tu_scaled(48) < 8 ? 8 : tu_scaled(48));
    make_rays();
    failed_commit_state();
    for (int config = 0; config < 4; config++) {
        sweep(config, false);
        sweep(config, true);
    }
    failing_tail();
    free(mesh_v);
    free(mesh_i);
    return tu_finish("test_fault_injection");
}
