/*
 * test_tsan_stress.c — thread-safety under load, meant to run under
 * ThreadSanitizer (CI: -DISECT_SANITIZE=thread) but valid in any build.
 *
 * One committed scene (triangles, spheres, user geometry; BVH) is queried
 * by several threads at once — closest and any hit, single-ray and batch
 * calls (the batches themselves multi-threaded) — while other threads keep
 * creating, filling, committing (multi-threaded builds), querying and
 * releasing scenes of their own, and provoking errors (the last-error
 * message is per thread).  Every answer must be bit-identical to a
 * single-threaded run made before the threads start.
 */
#define _POSIX_C_SOURCE 200809L
#include "internal.h"
#include "testutil.h"

#include <pthread.h>
#include <stdatomic.h>

#define NRAYS 2048

static float *mesh_v;
static uint32_t *mesh_i;
static size_t mesh_nv, mesh_nt;
static float spheres[4 * 100];
static isect_ray rays[NRAYS];
static isect_hit ref_hits[NRAYS];
static bool ref_occ[NRAYS];
static isect_scene *shared_scene;
static atomic_long mismatches, errors, user_calls, builds;
static atomic_int stop;

static void user_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const float *c = (const float *)user + 3 * prim;
    for (int i = 0; i < 3; i++)
        lo[i] = c[i] - 0.05f, hi[i] = c[i] + 0.05f;
}

/* a disc of radius 0.05 facing z */
static bool user_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    atomic_fetch_add_explicit(&user_calls, 1, memory_order_relaxed);
    const float *c = (const float *)user + 3 * prim;
    if (ray->dir[2] == 0.0f)
        return false;
    float t = (c[2] - ray->org[2]) / ray->dir[2];
    float x = ray->org[0] + t * ray->dir[0] - c[0], y = ray->org[1] + t * ray->dir[1] - c[1];
    if (!(t >= ray->tmin && t <= ray->tmax) || x * x + y * y > 0.0025f)
        return false;
    hit->t = t;
    hit->u = x, hit->v = y;
    hit->ng[0] = 0.0f, hit->ng[1] = 0.0f, hit->ng[2] = 1.0f;
    return true;
}

static float user_centres[3 * 50];

static void make_data(void)
{
    size_t g = 64;
    mesh_nv = (g + 1) * (g + 1);
    mesh_nt = 2 * g * g;
    mesh_v = malloc(mesh_nv * 3 * sizeof(float));
    mesh_i = malloc(mesh_nt * 3 * sizeof(uint32_t));
    for (size_t y = 0; y <= g; y++)
        for (size_t x = 0; x <= g; x++) {
            float *p = &mesh_v[3 * (y * (g + 1) + x)];
            p[0] = (float)x / (float)g * 2.0f - 1.0f;
            p[1] = (float)y / (float)g * 2.0f - 1.0f;
            p[2] = 0.2f * sinf(5.0f * p[0] + 3.0f * p[1]);
        }
    size_t t = 0;
    for (size_t y = 0; y < g; y++)
        for (size_t x = 0; x < g; x++) {
            uint32_t a = (uint32_t)(y * (g + 1) + x), b = a + 1, c = a + (uint32_t)(g + 1), d = c + 1;
            uint32_t q[6] = {a, b, d, a, d, c};
            memcpy(&mesh_i[3 * t], q, sizeof q);
            t += 2;
        }
    tu_rng r;
    tu_seed(&r, 3, 4);
    for (int i = 0; i < 100; i++) {
        spheres[4 * i] = tu_range(&r, -1, 1), spheres[4 * i + 1] = tu_range(&r, -1, 1);
        spheres[4 * i + 2] = tu_range(&r, -0.5f, 0.8f), spheres[4 * i + 3] = tu_range(&r, 0.02f, 0.15f);
    }
    for (int i = 0; i < 50; i++) {
        user_centres[3 * i] = tu_range(&r, -1, 1), user_centres[3 * i + 1] = tu_range(&r, -1, 1);
        user_centres[3 * i + 2] = tu_range(&r, 0.3f, 0.9f);
    }
    for (int i = 0; i < NRAYS; i++) {
        isect_ray *q = &rays[i];
        q->org[0] = tu_range(&r, -1.2f, 1.2f), q->org[1] = tu_range(&r, -1.2f, 1.2f), q->org[2] = 2.0f;
        float d[3];
        tu_unit_vector(&r, d);
        q->dir[0] = 0.4f * d[0], q->dir[1] = 0.4f * d[1], q->dir[2] = -1.0f;
        q->tmin = 0.0f;
        q->tmax = (i % 5 == 0) ? 2.0f : INFINITY;
    }
}

static isect_status fill_scene(isect_scene *s, size_t tris)
{
    isect_status st = isect_scene_add_triangles(s, mesh_v, mesh_nv, 0, mesh_i, tris, 0, NULL);
    if (st == ISECT_OK)
        st = isect_scene_add_spheres(s, spheres, 100, 0, ISECT_BUFFER_SHARED, NULL);
    isect_user_geometry ug = {user_bounds, user_intersect, NULL, user_centres};
    if (st == ISECT_OK)
        st = isect_scene_add_user(s, &ug, 50, NULL);
    return st;
}

static void compare(const isect_hit *h, const bool *o, size_t begin, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (h && memcmp(&h[i], &ref_hits[begin + i], sizeof *h) != 0)
            atomic_fetch_add(&mismatches, 1);
        if (o && o[i] != ref_occ[begin + i])
            atomic_fetch_add(&mismatches, 1);
    }
}

typedef struct worker_arg {
    int id;
    int iterations;
} worker_arg;

static void *query_worker(void *p)
{
    worker_arg *w = p;
    tu_rng r;
    tu_seed(&r, 100 + (uint64_t)w->id, 1);
    static _Thread_local isect_hit hits[NRAYS];
    static _Thread_local bool occ[NRAYS];
    for (int it = 0; it < w->iterations; it++) {
        int mode = (int)(tu_next(&r) % 4);
        size_t begin = tu_next(&r) % NRAYS, n = 1 + tu_next(&r) % 256;
        if (begin + n > NRAYS)
            n = NRAYS - begin;
        switch (mode) {
        case 0:
            for (size_t i = 0; i < n; i++)
                if (isect_intersect1(shared_scene, &rays[begin + i], &hits[i]) != ISECT_OK)
                    atomic_fetch_add(&errors, 1);
            compare(hits, NULL, begin, n);
            break;
        case 1:
            for (size_t i = 0; i < n; i++)
                if (isect_occluded1(shared_scene, &rays[begin + i], &occ[i]) != ISECT_OK)
                    atomic_fetch_add(&errors, 1);
            compare(NULL, occ, begin, n);
            break;
        case 2:
            if (isect_intersect(shared_scene, &rays[begin], hits, n, 1 + tu_next(&r) % 3) != ISECT_OK)
                atomic_fetch_add(&errors, 1);
            compare(hits, NULL, begin, n);
            break;
        default:
            if (isect_occluded(shared_scene, &rays[begin], occ, n, 1 + tu_next(&r) % 3) != ISECT_OK)
                atomic_fetch_add(&errors, 1);
            compare(NULL, occ, begin, n);
            break;
        }
        /* a per-thread error message, never another thread's */
        char want[64];
        snprintf(want, sizeof want, "isect_intersect1: NULL ray");
        isect_hit h;
        if (isect_intersect1(shared_scene, NULL, &h) != ISECT_ERROR_INVALID_ARGUMENT ||
            strcmp(isect_last_error(), want) != 0)
            atomic_fetch_add(&errors, 1);
    }
    return NULL;
}

static void *builder_worker(void *p)
{
    worker_arg *w = p;
    tu_rng r;
    tu_seed(&r, 200 + (uint64_t)w->id, 2);
    for (int it = 0; it < w->iterations && !atomic_load(&stop); it++) {
        isect_scene *s;
        if (isect_scene_create(&s) != ISECT_OK) {
            atomic_fetch_add(&errors, 1);
            continue;
        }
        size_t tris = 64 + tu_next(&r) % (mesh_nt - 64);
        isect_build_options o;
        isect_build_options_init(&o);
        o.accel = it % 4 == 3 ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
        o.quality = (isect_build_quality)(it % 3);
        o.threads = 1 + (unsigned)(it % 3);
        if (fill_scene(s, tris) != ISECT_OK || isect_scene_commit(s, &o) != ISECT_OK) {
            atomic_fetch_add(&errors, 1);
        } else {
            isect_hit h[64];
            if (isect_intersect(s, rays, h, 64, 2) != ISECT_OK)
                atomic_fetch_add(&errors, 1);
            /* the wrong-stage error, on this thread */
            if (isect_scene_add_user(s, &(isect_user_geometry){user_bounds, user_intersect, NULL, NULL}, 1,
                                     NULL) != ISECT_ERROR_INVALID_OPERATION ||
                strstr(isect_last_error(), "isect_scene_add_user") == NULL)
                atomic_fetch_add(&errors, 1);
            /* every other build rebuilt with other options (its blocks
             * reused, reuse.c), then queried again */
            if (it % 2 == 1) {
                o.quality = (isect_build_quality)((it + 1) % 3);
                o.threads = 1 + (unsigned)((it + 1) % 3);
                if (isect_scene_rebuild(s, &o) != ISECT_OK || isect_intersect(s, rays, h, 64, 2) != ISECT_OK)
                    atomic_fetch_add(&errors, 1);
            }
            /* and every fourth refitted (its phases on o.threads) */
            if (it % 4 == 1 && (isect_scene_refit(s) != ISECT_OK || isect_intersect(s, rays, h, 64, 2) != ISECT_OK))
                atomic_fetch_add(&errors, 1);
        }
        isect_scene_release(s);
        atomic_fetch_add(&builds, 1);
    }
    return NULL;
}

int main(void)
{
    make_data();
    CHECK_OK(isect_scene_create(&shared_scene));
    CHECK_OK(fill_scene(shared_scene, mesh_nt));
    isect_build_options o;
    isect_build_options_init(&o);
    o.threads = 2;
    CHECK_OK(isect_scene_commit(shared_scene, &o));
    /* the single-threaded reference */
    size_t nhit = 0;
    for (int i = 0; i < NRAYS; i++) {
        CHECK_OK(isect_intersect1(shared_scene, &rays[i], &ref_hits[i]));
        CHECK_OK(isect_occluded1(shared_scene, &rays[i], &ref_occ[i]));
        nhit += ref_hits[i].geom_id != ISECT_INVALID_ID;
    }
    /* the reference agrees with the scan */
    isect_scene *scan;
    CHECK_OK(isect_scene_create(&scan));
    CHECK_OK(fill_scene(scan, mesh_nt));
    o.accel = ISECT_ACCEL_SCAN;
    CHECK_OK(isect_scene_commit(scan, &o));
    for (int i = 0; i < NRAYS; i += 7) {
        isect_hit h;
        CHECK_OK(isect_intersect1(scan, &rays[i], &h));
        CHECK(memcmp(&h, &ref_hits[i], sizeof h) == 0);
    }
    isect_scene_release(scan);

    enum { NQ = 4, NB = 2 };
    pthread_t q[NQ], b[NB];
    worker_arg qa[NQ], ba[NB];
    int scale_it = (int)tu_scaled(1500);
    for (int i = 0; i < NQ; i++) {
        qa[i] = (worker_arg){i, scale_it};
        CHECK(pthread_create(&q[i], NULL, query_worker, &qa[i]) == 0);
    }
    for (int i = 0; i < NB; i++) {
        ba[i] = (worker_arg){i, (int)tu_scaled(20)};
        CHECK(pthread_create(&b[i], NULL, builder_worker, &ba[i]) == 0);
    }
    for (int i = 0; i < NQ; i++)
        pthread_join(q[i], NULL);
    atomic_store(&stop, 1);
    for (int i = 0; i < NB; i++)
        pthread_join(b[i], NULL);
    printf("tsan stress: %d query threads x %d iterations, %d builder threads, %zu of %d rays hit, "
           "%ld mismatches, %ld errors, %ld user callbacks, %ld scenes built and released meanwhile\n",
           NQ, scale_it, NB, nhit, NRAYS, (long)atomic_load(&mismatches), (long)atomic_load(&errors),
           (long)atomic_load(&user_calls), (long)atomic_load(&builds));
    CHECK(atomic_load(&mismatches) == 0);
    CHECK(atomic_load(&errors) == 0);
    CHECK(nhit > NRAYS / 4);
    isect_scene_release(shared_scene);
    free(mesh_v);
    free(mesh_i);
    return tu_finish("test_tsan_stress");
}
