/*
 * test_threads.c — batch queries equal single-ray queries for every thread
 * count, concurrent single-ray queries from several threads on one committed
 * scene equal the single-threaded answers, and the build thread count does
 * not change any answer.  Both accelerators.
 */
#define _POSIX_C_SOURCE 200809L
#include "internal.h"
#include "testutil.h"

#include <pthread.h>
#include <stdatomic.h>

static const isect_accel accels[2] = {ISECT_ACCEL_SCAN, ISECT_ACCEL_BVH};

/* thread-safe user geometry: axis-aligned boxes, no state but a counter */
typedef struct boxes {
    float (*b)[6];
    uint32_t n;
    atomic_long calls;
} boxes;

static void box_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const boxes *g = user;
    memcpy(lo, g->b[prim], 12);
    memcpy(hi, g->b[prim] + 3, 12);
}

static bool box_slab(const float *b, const isect_ray *r, float *t_out)
{
    float t0 = r->tmin, t1 = r->tmax;
    for (int k = 0; k < 3; k++) {
        float inv = 1.0f / r->dir[k];
        float n = (b[k] - r->org[k]) * inv, f = (b[3 + k] - r->org[k]) * inv;
        if (n > f) {
            float x = n;
            n = f;
            f = x;
        }
        if (n != n || f != f) /* dir 0 with the origin on a slab plane */
            return false;
        t0 = n > t0 ? n : t0;
        t1 = f < t1 ? f : t1;
    }
    if (t0 > t1)
        return false;
    *t_out = t0;
    return true;
}

static bool box_intersect(void *user, uint32_t prim, const isect_ray *r, isect_hit *hit)
{
    boxes *g = user;
    atomic_fetch_add_explicit(&g->calls, 1, memory_order_relaxed);
    float t;
    if (!box_slab(g->b[prim], r, &t))
        return false;
    hit->t = t;
    hit->u = 0.5f;
    hit->v = (float)prim;
    hit->ng[0] = 1, hit->ng[1] = 2, hit->ng[2] = 3;
    return true;
}

static bool box_occluded(void *user, uint32_t prim, const isect_ray *r)
{
    float t;
    return box_slab(((boxes *)user)->b[prim], r, &t);
}

enum { NV = 1500, NT = 2000, NS = 200, NB = 60, NRAYS = 40000, NSCAN = 1500 };

typedef struct world {
    float v[3 * NV];
    uint32_t ix[3 * NT];
    float sp[4 * NS];
    float bx[NB][6];
    boxes ub;
    isect_ray rays[NRAYS];
} world;

static void make_world(world *w)
{
    tu_rng rng;
    tu_seed(&rng, 5150, 2);
    /* clustered triangles (small, so the BVH has structure) */
    for (int i = 0; i < NV / 3; i++) {
        float c[3];
        for (int k = 0; k < 3; k++)
            c[k] = tu_range(&rng, -20, 20);
        for (int j = 0; j < 3; j++)
            for (int k = 0; k < 3; k++)
                w->v[9 * i + 3 * j + k] = c[k] + tu_range(&rng, -1.5f, 1.5f);
    }
    for (int i = 0; i < NT; i++) {
        uint32_t base = (uint32_t)(i % (NV / 3)) * 3;
        if (i < NV / 3) {
            w->ix[3 * i] = base, w->ix[3 * i + 1] = base + 1, w->ix[3 * i + 2] = base + 2;
        } else {
            for (int j = 0; j < 3; j++)
                w->ix[3 * i + j] = tu_next(&rng) % NV;
        }
    }
    for (int i = 0; i < NS; i++) {
        for (int k = 0; k < 3; k++)
            w->sp[4 * i + k] = tu_range(&rng, -20, 20);
        w->sp[4 * i + 3] = i % 50 == 0 ? -1.0f : tu_range(&rng, 0.1f, 1.5f); /* a few invalid */
    }
    for (int i = 0; i < NB; i++)
        for (int k = 0; k < 3; k++) {
            float c = tu_range(&rng, -20, 20), e = tu_range(&rng, 0.1f, 1);
            w->bx[i][k] = c - e;
            w->bx[i][3 + k] = c + e;
        }
    w->ub.b = w->bx;
    w->ub.n = NB;
    atomic_init(&w->ub.calls, 0);
    for (int i = 0; i < NRAYS; i++) {
        isect_ray *r = &w->rays[i];
        float d[3];
        tu_unit_vector(&rng, d);
        for (int k = 0; k < 3; k++) {
            r->org[k] = tu_range(&rng, -25, 25);
            r->dir[k] = d[k] * (i % 7 == 0 ? 3.0f : 1.0f);
        }
        r->tmin = i % 5 == 0 ? tu_range(&rng, 0, 3) : 0;
        r->tmax = i % 4 == 0 ? tu_range(&rng, 1, 30) : INFINITY;
        if (i % 997 == 0)
            r->dir[0] = NAN; /* some invalid rays too */
        if (i % 1009 == 0)
            r->tmin = 50, r->tmax = 1;
    }
}

static isect_scene *world_scene(world *w, isect_accel accel, unsigned build_threads)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, w->v, NV, 0, w->ix, NT, ISECT_BUFFER_SHARED, NULL));
    CHECK_OK(isect_scene_add_spheres(s, w->sp, NS, 0, 0, NULL));
    isect_user_geometry ug = {box_bounds, box_intersect, box_occluded, &w->ub};
    CHECK_OK(isect_scene_add_user(s, &ug, NB, NULL));
    isect_user_geometry ug2 = {box_bounds, box_intersect, NULL, &w->ub}; /* occluded via intersect */
    CHECK_OK(isect_scene_add_user(s, &ug2, NB / 2, NULL));
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    o.threads = build_threads;
    CHECK_OK(isect_scene_commit(s, &o));
    return s;
}

typedef struct job {
    const isect_scene *s;
    const isect_ray *rays;
    isect_hit *hits;
    bool *occ;
    size_t begin, count, stride; /* rays begin, begin+stride, ... */
    int fails;
} job;

static void *worker(void *arg)
{
    job *j = arg;
    /* each thread walks the whole array from its own starting point */
    for (size_t k = 0; k < j->count; k++) {
        size_t i = (j->begin + k * j->stride) % j->count;
        if (isect_intersect1(j->s, &j->rays[i], &j->hits[i]) != ISECT_OK)
            j->fails++;
        if (isect_occluded1(j->s, &j->rays[i], &j->occ[i]) != ISECT_OK)
            j->fails++;
    }
    return NULL;
}

static long count_diff_hits(const isect_hit *a, const isect_hit *b, size_t n)
{
    long d = 0;
    for (size_t i = 0; i < n; i++)
        d += memcmp(&a[i], &b[i], sizeof a[i]) != 0;
    return d;
}

static long count_diff_occ(const bool *a, const bool *b, size_t n)
{
    long d = 0;
    for (size_t i = 0; i < n; i++)
        d += a[i] != b[i];
    return d;
}

static void run(world *w, isect_accel accel)
{
    const char *name = accel == ISECT_ACCEL_SCAN ? "scan" : "default accelerator";
    isect_scene *s = world_scene(w, accel, 1);
    const size_t n = accel == ISECT_ACCEL_SCAN ? NSCAN : NRAYS; /* the scan is slow */
    isect_hit *ref = malloc(n * sizeof *ref), *hits = malloc(n * sizeof *hits);
    bool *oref = malloc(n), *occ = malloc(n);

    /* the reference: single rays on this thread */
    long nhit = 0;
    for (size_t i = 0; i < n; i++) {
        CHECK_OK(isect_intersect1(s, &w->rays[i], &ref[i]));
        CHECK_OK(isect_occluded1(s, &w->rays[i], &oref[i]));
        nhit += ref[i].geom_id != ISECT_INVALID_ID;
        CHECK(oref[i] == (ref[i].geom_id != ISECT_INVALID_ID));
    }
    CHECK_MSG(nhit > (long)n / 4 && nhit < (long)n, "%s: %ld of %zu rays hit", name, nhit, n);

    /* batches, every thread count, counts around the chunk size */
    const unsigned threads[] = {1, 2, 0, 3, 7, 1000};
    const size_t counts[] = {1, 2, 255, 256, 257, 1000, n};
    for (size_t ti = 0; ti < sizeof threads / sizeof threads[0]; ti++)
        for (size_t ci = 0; ci < sizeof counts / sizeof counts[0]; ci++) {
            size_t c = counts[ci], off = ci % 2 ? n - c : 0; /* the tail too */
            memset(hits, 0x33, c * sizeof *hits);
            memset(occ, 0x33, c);
            CHECK_OK(isect_intersect(s, w->rays + off, hits, c, threads[ti]));
            CHECK_OK(isect_occluded(s, w->rays + off, occ, c, threads[ti]));
            long dh = count_diff_hits(hits, ref + off, c), dof = count_diff_occ(occ, oref + off, c);
            CHECK_MSG(dh == 0 && dof == 0, "%s: batch of %zu on %u threads: %ld hits, %ld occlusions differ",
                      name, c, threads[ti], dh, dof);
        }

    /* 4 threads of single-ray queries at once on the same scene */
    enum { NTH = 4 };
    isect_hit *th_hits[NTH];
    bool *th_occ[NTH];
    pthread_t tid[NTH];
    job jobs[NTH];
    for (int t = 0; t < NTH; t++) {
        th_hits[t] = malloc(n * sizeof(isect_hit));
        th_occ[t] = malloc(n);
        jobs[t] = (job){s, w->rays, th_hits[t], th_occ[t], (size_t)t * n / NTH, n, 1, 0};
        CHECK(pthread_create(&tid[t], NULL, worker, &jobs[t]) == 0);
    }
    for (int t = 0; t < NTH; t++) {
        pthread_join(tid[t], NULL);
        CHECK(jobs[t].fails == 0);
        long dh = count_diff_hits(th_hits[t], ref, n), dof = count_diff_occ(th_occ[t], oref, n);
        CHECK_MSG(dh == 0 && dof == 0, "%s: thread %d: %ld hits, %ld occlusions differ", name, t, dh,
                  dof);
    }
    /* and batches running concurrently with those threads' single queries */
    for (int t = 0; t < NTH; t++)
        CHECK(pthread_create(&tid[t], NULL, worker, &jobs[t]) == 0);
    CHECK_OK(isect_intersect(s, w->rays, hits, n, 0));
    CHECK(count_diff_hits(hits, ref, n) == 0);
    for (int t = 0; t < NTH; t++) {
        pthread_join(tid[t], NULL);
        CHECK(count_diff_hits(th_hits[t], ref, n) == 0);
        free(th_hits[t]);
        free(th_occ[t]);
    }
    isect_scene_release(s);

    /* the build thread count changes nothing */
    const unsigned build_threads[] = {0, 2, 3};
    for (size_t b = 0; b < sizeof build_threads / sizeof build_threads[0]; b++) {
        s = world_scene(w, accel, build_threads[b]);
        CHECK_OK(isect_intersect(s, w->rays, hits, n, 0));
        CHECK_OK(isect_occluded(s, w->rays, occ, n, 0));
        long dh = count_diff_hits(hits, ref, n), dof = count_diff_occ(occ, oref, n);
        CHECK_MSG(dh == 0 && dof == 0, "%s built on %u threads: %ld hits, %ld occlusions differ", name,
                  build_threads[b], dh, dof);
        isect_scene_release(s);
    }
    printf("%s: %zu rays, %ld hits; batches and concurrent queries agree\n", name, n, nhit);
    free(ref);
    free(hits);
    free(oref);
    free(occ);
}

int main(void)
{
    static world w;
    make_world(&w);
    for (int a = 0; a < 2; a++)
        run(&w, accels[a]);
    /* the BVH and the scan agree bit for bit on a larger set */
    isect_scene *scan = world_scene(&w, ISECT_ACCEL_SCAN, 1), *bvh = world_scene(&w, ISECT_ACCEL_BVH, 0);
    static isect_hit a[4 * NSCAN], b[4 * NSCAN];
    CHECK_OK(isect_intersect(scan, w.rays, a, 4 * NSCAN, 0));
    CHECK_OK(isect_intersect(bvh, w.rays, b, 4 * NSCAN, 0));
    long d = count_diff_hits(a, b, 4 * NSCAN);
    CHECK_MSG(d == 0, "%ld of %d rays differ between the scan and the default accelerator", d,
              4 * NSCAN);
    isect_scene_release(scan);
    isect_scene_release(bvh);
    return tu_finish("test_threads");
}
