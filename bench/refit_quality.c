/*
 * refit_quality.c — what a refit costs the queries: a mesh committed at
 * rest, then bent by a wave of growing amplitude; for each amplitude the
 * refitted scene (isect_scene_refit, the rest pose's tree) against a scene
 * rebuilt for the bent mesh (isect_scene_rebuild), on the same rays.
 *
 *   refit_quality SCENE [QUALITY [THREADS [RAYS]]]
 *
 * QUALITY default, default-nosplit (split_budget -1: no spatial splits),
 * fast or high (the commit's and the rebuild's), THREADS for
 * the builds (the traces run on one), RAYS how many (default 200000).  The
 * wave moves every vertex along y by A * D * sin(2 pi x / (D / 4)), D the
 * rest box's diagonal, A = 0, 0.001, 0.003, 0.01, 0.03, 0.1.  The rays run
 * from points on a sphere around the box towards random points inside it
 * (incoherent, like diffuse bounces).  Each row: the refit's and the
 * rebuild's time, both scenes' Mrays/s (median of 5 passes, alternating),
 * their ratio, the refitted scene's 1 / sah_growth (isect_scene_stats: how
 * much its SAH cost grew, which should track the ratio), and the rays
 * whose hit records differ (must be 0: both
 * answer exactly what the scan answers).  A refit that takes about as long
 * as the rebuild was one: a primitive became valid or invalid
 * (isect_scene_refit).
 */
#include "isect.h"
#include "mesh.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1e3 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;

static float uniform(void) /* [0, 1) */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (float)(rng_state >> 40) * 0x1p-24f;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static bool ok(isect_status st)
{
    if (st != ISECT_OK)
        fprintf(stderr, "refit_quality: %s\n", isect_last_error());
    return st == ISECT_OK;
}

static isect_scene *make_scene(tool_mesh *m, const isect_build_options *o)
{
    isect_scene *s = NULL;
    if (!ok(isect_scene_create(&s)) ||
        !ok(isect_scene_add_triangles(s, m->vertices, m->vertex_count, 0, m->indices, m->triangle_count,
                                      ISECT_BUFFER_SHARED, NULL)) ||
        !ok(isect_scene_commit(s, o))) {
        isect_scene_release(s);
        return NULL;
    }
    return s;
}

/* one pass over the rays on one thread: ms */
static double trace_ms(const isect_scene *s, const isect_ray *rays, isect_hit *hits, size_t n)
{
    const double t0 = now_ms();
    if (!ok(isect_intersect(s, rays, hits, n, 1)))
        exit(1);
    return now_ms() - t0;
}

int main(int argc, char **argv)
{
    if (argc < 2 || argc > 5) {
        fprintf(stderr, "usage: refit_quality SCENE [default|default-nosplit|fast|high [THREADS [RAYS]]]\n");
        return 2;
    }
    isect_build_options o;
    isect_build_options_init(&o);
    if (argc > 2 && !strcmp(argv[2], "fast")) {
        o.quality = ISECT_BUILD_FAST;
    } else if (argc > 2 && !strcmp(argv[2], "high")) {
        o.quality = ISECT_BUILD_HIGH;
    } else if (argc > 2 && !strcmp(argv[2], "default-nosplit")) {
        o.split_budget = -1.0f;
    } else if (argc > 2 && strcmp(argv[2], "default")) {
        fprintf(stderr, "refit_quality: QUALITY is default, default-nosplit, fast or high\n");
        return 2;
    }
    o.threads = argc > 3 ? (unsigned)atoi(argv[3]) : 0;
    const size_t nrays = argc > 4 ? (size_t)atol(argv[4]) : 200000;
    if (nrays < 1 || nrays > 100000000) {
        fprintf(stderr, "refit_quality: RAYS in 1..1e8\n");
        return 2;
    }
    tool_mesh m;
    char err[512];
    if (!mesh_load(argv[1], &m, err, sizeof err)) {
        fprintf(stderr, "refit_quality: %s\n", err);
        return 1;
    }
    const size_t nv = m.vertex_count;
    float *rest = malloc(nv * 3 * sizeof *rest);
    isect_ray *rays = malloc(nrays * sizeof *rays);
    isect_hit *ha = malloc(nrays * sizeof *ha), *hb = malloc(nrays * sizeof *hb);
    if (!rest || !rays || !ha || !hb) {
        fprintf(stderr, "refit_quality: out of memory\n");
        return 1;
    }
    memcpy(rest, m.vertices, nv * 3 * sizeof *rest);
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (size_t i = 0; i < nv; i++)
        for (int k = 0; k < 3; k++) {
            lo[k] = fminf(lo[k], rest[3 * i + k]);
            hi[k] = fmaxf(hi[k], rest[3 * i + k]);
        }
    float c[3], diag = 0.0f;
    for (int k = 0; k < 3; k++) {
        c[k] = 0.5f * (lo[k] + hi[k]);
        diag += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    }
    diag = sqrtf(diag);
    for (size_t i = 0; i < nrays; i++) {
        float d[3], t[3], len = 0.0f;
        do { /* a direction in the unit ball, normalised */
            len = 0.0f;
            for (int k = 0; k < 3; k++) {
                d[k] = 2.0f * uniform() - 1.0f;
                len += d[k] * d[k];
            }
        } while (len > 1.0f || len < 1e-4f);
        len = sqrtf(len);
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++) {
            r->org[k] = c[k] + diag * d[k] / len;
            t[k] = lo[k] + (hi[k] - lo[k]) * uniform();
            r->dir[k] = t[k] - r->org[k];
        }
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
    isect_scene *refit = make_scene(&m, &o), *rebuilt = make_scene(&m, &o);
    if (!refit || !rebuilt)
        return 1;
    printf("# %s: %zu triangles, quality %s, build threads %u, %zu rays\n", argv[1], m.triangle_count,
           argc > 2 ? argv[2] : "default", o.threads, nrays);
    printf("| amplitude | refit ms | rebuild ms | refit Mrays/s | rebuild Mrays/s | refit / rebuild | 1 / sah_growth | rays differing |\n");
    printf("|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    static const float amps[] = {0.0f, 0.001f, 0.003f, 0.01f, 0.03f, 0.1f};
    for (size_t a = 0; a < sizeof amps / sizeof *amps; a++) {
        const float w = 2.0f * 3.14159265f / (0.25f * diag);
        for (size_t i = 0; i < nv; i++) {
            memcpy(&m.vertices[3 * i], &rest[3 * i], 3 * sizeof *rest);
            m.vertices[3 * i + 1] += amps[a] * diag * sinf(w * rest[3 * i]);
        }
        double t0 = now_ms();
        if (!ok(isect_scene_refit(refit)))
            return 1;
        const double refit_ms = now_ms() - t0;
        t0 = now_ms();
        if (!ok(isect_scene_rebuild(rebuilt, &o)))
            return 1;
        const double rebuild_ms = now_ms() - t0;
        isect_scene_stats st;
        if (!ok(isect_scene_get_stats(refit, &st)))
            return 1;
        double ta[5], tb[5];
        trace_ms(refit, rays, ha, nrays); /* warm-up */
        trace_ms(rebuilt, rays, hb, nrays);
        for (int p = 0; p < 5; p++) {
            ta[p] = trace_ms(refit, rays, ha, nrays);
            tb[p] = trace_ms(rebuilt, rays, hb, nrays);
        }
        qsort(ta, 5, sizeof *ta, cmp_double);
        qsort(tb, 5, sizeof *tb, cmp_double);
        size_t differ = 0;
        for (size_t i = 0; i < nrays; i++)
            differ += memcmp(&ha[i], &hb[i], sizeof *ha) != 0;
        const double ma = 1e-3 * (double)nrays / ta[2], mb = 1e-3 * (double)nrays / tb[2];
        printf("| %g | %.2f | %.2f | %.3f | %.3f | %.3f | %.3f | %zu |\n", amps[a], refit_ms, rebuild_ms, ma, mb,
               ma / mb, 1.0 / st.sah_growth, differ);
    }
    isect_scene_release(refit);
    isect_scene_release(rebuilt);
    mesh_free(&m);
    free(rest);
    free(rays);
    free(ha);
    free(hb);
    return 0;
}
