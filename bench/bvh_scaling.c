/*
 * bvh_scaling.c — BVH build time and per-ray cost against scene size
 * (issue 3).  Not a test.
 *
 * Scene: a tessellated closed surface, a bumpy sphere (radius 1 +- 0.1,
 * a (m x 2m) latitude/longitude grid of quads, 4 m^2 triangles), for
 * n = 1 000 ... 4 000 000 triangles.  Rays: random incoherent rays, origins
 * uniform in [-1.2, 1.2]^3, directions uniform on the sphere, tmin = 0,
 * tmax = inf (most start inside the surface and hit it once).
 *
 * For each n: build time (commit, best of 1 build; threads as asked),
 * Mprims/s, SAH cost, nodes, bytes per primitive (binary tree only: nodes +
 * leaf copies), and ns per closest-hit ray (single-ray calls on one thread)
 * for the binary BVH's own traversal (ISECT_KERNEL=binary), for the default
 * path (the wide tree collapsed from it), and for the scan up to
 * --scan-max triangles.
 *
 *   bvh_scaling [--max N] [--rays R] [--threads T] [--quality fast|default|high]
 *               [--leaf L] [--scan-max N] [--mesh FILE.obj.gz ...]
 *
 * --mesh adds real meshes (gzipped or plain OBJ, v/f lines only).
 */
#include "isect.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <zlib.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static uint64_t rng_state = 0x853c49e6748fea9bULL;
static uint32_t rnd(void)
{
    uint64_t old = rng_state;
    rng_state = old * 6364136223846793005ULL + 1442695040888963407ULL;
    uint32_t x = (uint32_t)(((old >> 18u) ^ old) >> 27u);
    uint32_t r = (uint32_t)(old >> 59u);
    return (x >> r) | (x << ((-r) & 31));
}
static float frand(void) { return (float)(rnd() >> 8) * (1.0f / 16777216.0f); }

typedef struct mesh {
    float *v;
    size_t nv;
    uint32_t *ix;
    size_t nt;
} mesh;

static mesh bumpy_sphere(size_t n)
{
    size_t m = (size_t)ceil(sqrt((double)n / 4.0));
    if (m < 2)
        m = 2;
    size_t w = 2 * m; /* longitude steps */
    mesh s;
    s.nv = (m + 1) * w;
    s.nt = 2 * m * w;
    s.v = malloc(3 * s.nv * sizeof(float));
    s.ix = malloc(3 * s.nt * sizeof(uint32_t));
    for (size_t i = 0; i <= m; i++) {
        double th = M_PI * (double)i / (double)m;
        for (size_t j = 0; j < w; j++) {
            double ph = 2.0 * M_PI * (double)j / (double)w;
            double r = 1.0 + 0.1 * sin(7.0 * th) * cos(5.0 * ph);
            float *p = &s.v[3 * (i * w + j)];
            p[0] = (float)(r * sin(th) * cos(ph));
            p[1] = (float)(r * sin(th) * sin(ph));
            p[2] = (float)(r * cos(th));
        }
    }
    size_t t = 0;
    for (size_t i = 0; i < m; i++)
        for (size_t j = 0; j < w; j++) {
            uint32_t a = (uint32_t)(i * w + j), b = (uint32_t)(i * w + (j + 1) % w);
            uint32_t c = a + (uint32_t)w, d = b + (uint32_t)w;
            uint32_t *q = &s.ix[3 * t];
            q[0] = a, q[1] = c, q[2] = d, q[3] = a, q[4] = d, q[5] = b;
            t += 2;
        }
    return s;
}

/* a tiny OBJ reader: v and f lines (polygons fanned, negative indices) */
static bool load_obj(const char *path, mesh *out)
{
    gzFile f = gzopen(path, "rb");
    if (!f)
        return false;
    size_t cv = 1024, ct = 1024;
    mesh m = {malloc(3 * cv * sizeof(float)), 0, malloc(3 * ct * sizeof(uint32_t)), 0};
    char line[4096];
    while (gzgets(f, line, sizeof line)) {
        if (line[0] == 'v' && line[1] == ' ') {
            if (m.nv == cv)
                m.v = realloc(m.v, 3 * (cv *= 2) * sizeof(float));
            float *p = &m.v[3 * m.nv++];
            if (sscanf(line + 2, "%f %f %f", &p[0], &p[1], &p[2]) != 3)
                m.nv--;
        } else if (line[0] == 'f' && line[1] == ' ') {
            long idx[64];
            int k = 0;
            char *s = line + 2;
            while (k < 64) {
                char *e;
                long x = strtol(s, &e, 10);
                if (e == s)
                    break;
                idx[k++] = x < 0 ? (long)m.nv + x : x - 1;
                s = e;
                while (*s && *s != ' ' && *s != '\t')
                    s++;
            }
            for (int i = 2; i < k; i++) {
                if (m.nt == ct)
                    m.ix = realloc(m.ix, 3 * (ct *= 2) * sizeof(uint32_t));
                uint32_t *q = &m.ix[3 * m.nt++];
                q[0] = (uint32_t)idx[0], q[1] = (uint32_t)idx[i - 1], q[2] = (uint32_t)idx[i];
            }
        }
    }
    gzclose(f);
    for (size_t i = 0; i < 3 * m.nt; i++)
        if (m.ix[i] >= m.nv)
            m.ix[i] = 0;
    *out = m;
    return m.nt > 0;
}

static isect_scene *build(const mesh *m, isect_accel accel, const isect_build_options *base, bool binary,
                          double *ms)
{
    if (binary)
        setenv("ISECT_KERNEL", "binary", 1);
    isect_scene *s;
    isect_scene_create(&s);
    isect_scene_add_triangles(s, m->v, m->nv, 0, m->ix, m->nt, ISECT_BUFFER_SHARED, NULL);
    isect_build_options o = *base;
    o.accel = accel;
    double t0 = now();
    if (isect_scene_commit(s, &o) != ISECT_OK) {
        fprintf(stderr, "commit failed: %s\n", isect_last_error());
        exit(1);
    }
    *ms = 1e3 * (now() - t0);
    if (binary)
        unsetenv("ISECT_KERNEL");
    return s;
}

/* ns per ray, single-ray calls on this thread, best of `reps` passes */
static double ns_per_ray(const isect_scene *s, const isect_ray *rays, size_t n, int reps, size_t *hits)
{
    double best = INFINITY;
    for (int r = 0; r < reps; r++) {
        size_t h = 0;
        double t0 = now();
        for (size_t i = 0; i < n; i++) {
            isect_hit hit;
            isect_intersect1(s, &rays[i], &hit);
            h += hit.geom_id != ISECT_INVALID_ID;
        }
        double dt = now() - t0;
        if (dt < best)
            best = dt;
        *hits = h;
    }
    return 1e9 * best / (double)n;
}

static void gen_rays(isect_ray *rays, size_t n, const float lo[3], const float hi[3])
{
    for (size_t i = 0; i < n; i++) {
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++)
            r->org[k] = lo[k] + (hi[k] - lo[k]) * frand();
        float z = 2.0f * frand() - 1.0f, a = 6.2831853f * frand(), q = sqrtf(fmaxf(0.0f, 1.0f - z * z));
        r->dir[0] = q * cosf(a);
        r->dir[1] = q * sinf(a);
        r->dir[2] = z;
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
}

static void run(const char *name, const mesh *m, const isect_build_options *o, size_t nrays, size_t scan_max)
{
    double bms, wms, sms;
    isect_scene *sb = build(m, ISECT_ACCEL_BVH, o, true, &bms);
    isect_scene *sw = build(m, ISECT_ACCEL_BVH, o, false, &wms);
    isect_scene_stats st;
    isect_scene_get_stats(sb, &st);
    size_t valid = st.primitive_count - st.invalid_primitive_count;
    float lo[3], hi[3];
    for (int k = 0; k < 3; k++) {
        float c = 0.5f * (st.bounds_lower[k] + st.bounds_upper[k]), e = st.bounds_upper[k] - st.bounds_lower[k];
        lo[k] = c - 0.6f * e;
        hi[k] = c + 0.6f * e;
    }
    isect_ray *rays = malloc(nrays * sizeof *rays);
    gen_rays(rays, nrays, lo, hi);
    size_t hb, hw, hs = 0;
    double nb = ns_per_ray(sb, rays, nrays, 3, &hb);
    double nw = ns_per_ray(sw, rays, nrays, 3, &hw);
    double ns = NAN;
    if (m->nt <= scan_max) {
        isect_scene *ss = build(m, ISECT_ACCEL_SCAN, o, false, &sms);
        size_t sr = nrays < 2000 ? nrays : 2000;
        ns = ns_per_ray(ss, rays, sr, 1, &hs);
        isect_scene_release(ss);
    }
    printf("%-14s %9zu %9.1f %8.2f %8.2f %9zu %6zu %7.1f %9.1f %9.1f %11.0f %s\n", name, valid, bms,
           valid / (1e3 * bms), st.sah_cost, st.node_count, st.max_depth, (double)st.accel_bytes / (double)valid,
           nb, nw, ns, hb == hw ? "" : "HIT COUNT DIFFERS");
    fflush(stdout);
    free(rays);
    isect_scene_release(sb);
    isect_scene_release(sw);
}

int main(int argc, char **argv)
{
    size_t max_n = 4000000, nrays = 200000, scan_max = 31000;
    isect_build_options o;
    isect_build_options_init(&o);
    const char *meshes[16];
    int nmesh = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--max") && i + 1 < argc)
            max_n = strtoull(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--rays") && i + 1 < argc)
            nrays = strtoull(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--threads") && i + 1 < argc)
            o.threads = (unsigned)atoi(argv[++i]);
        else if (!strcmp(argv[i], "--leaf") && i + 1 < argc)
            o.max_leaf_size = (unsigned)atoi(argv[++i]);
        else if (!strcmp(argv[i], "--scan-max") && i + 1 < argc)
            scan_max = strtoull(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--quality") && i + 1 < argc) {
            const char *q = argv[++i];
            o.quality = !strcmp(q, "fast") ? ISECT_BUILD_FAST : !strcmp(q, "high") ? ISECT_BUILD_HIGH : ISECT_BUILD_DEFAULT;
        } else if (!strcmp(argv[i], "--mesh") && i + 1 < argc && nmesh < 16)
            meshes[nmesh++] = argv[++i];
        else {
            fprintf(stderr, "usage: %s [--max N] [--rays R] [--threads T] [--quality q] [--leaf L] "
                            "[--scan-max N] [--mesh FILE]...\n", argv[0]);
            return 2;
        }
    }
    printf("bumpy sphere surface; %zu random rays (origins in the box enlarged 1.2x, uniform directions); "
           "build threads %u (0 = all), quality %d, leaf %u (0 = default)\n",
           nrays, o.threads, (int)o.quality, o.max_leaf_size);
    printf("%-14s %9s %9s %8s %8s %9s %6s %7s %9s %9s %11s\n", "scene", "tris", "build_ms", "Mprim/s", "SAH",
           "nodes", "depth", "B/prim", "ns/ray", "ns/ray", "ns/ray");
    printf("%-14s %9s %9s %8s %8s %9s %6s %7s %9s %9s %11s\n", "", "", "", "", "", "", "", "", "binary", "wide",
           "scan");
    static const size_t sizes[] = {1000, 3000, 10000, 30000, 100000, 300000, 1000000, 4000000};
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0] && sizes[i] <= max_n; i++) {
        mesh m = bumpy_sphere(sizes[i]);
        char name[32];
        snprintf(name, sizeof name, "sphere %zu", sizes[i]);
        run(name, &m, &o, nrays, scan_max);
        free(m.v);
        free(m.ix);
    }
    for (int i = 0; i < nmesh; i++) {
        mesh m;
        if (!load_obj(meshes[i], &m)) {
            fprintf(stderr, "cannot read %s\n", meshes[i]);
            continue;
        }
        const char *b = strrchr(meshes[i], '/');
        run(b ? b + 1 : meshes[i], &m, &o, nrays, scan_max);
        free(m.v);
        free(m.ix);
    }
    return 0;
}
