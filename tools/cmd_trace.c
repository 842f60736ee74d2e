/*
 * cmd_trace.c — `isect trace SCENE --rays FILE.rays --out FILE.hits`: the
 * library under the timing rules of PROTOCOL.md §6 (build = the commit;
 * one untimed warm-up pass, then K timed passes; the median counts; a pass
 * reads the in-memory rays, queries and writes the in-memory hit records).
 * The .rays file is mapped read-only and traced in place: isect_ray has the
 * record's layout.
 */
#include "commands.h"
#include "mesh.h"
#include "raygen.h"

#include <isect.h>

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#define TRACE_CHUNK 256

typedef struct trace_ctx {
    const isect_scene *scene;
    const isect_ray *rays;
    tool_hit16 *hits;
    bool occluded;
} trace_ctx;

static void trace_chunk(void *ctx, size_t b, size_t e, unsigned worker)
{
    (void)worker;
    const trace_ctx *c = ctx;
    const size_t m = e - b;
    tool_hit16 *out = c->hits + b;
    if (c->occluded) {
        bool occ[TRACE_CHUNK];
        isect_occluded(c->scene, c->rays + b, occ, m, 1);
        for (size_t k = 0; k < m; k++)
            out[k] = occ[k] ? (tool_hit16){0.0f, 0.0f, 0.0f, 0u}
                            : (tool_hit16){INFINITY, 0.0f, 0.0f, TOOL_MISS_PRIM};
    } else {
        isect_hit h[TRACE_CHUNK];
        isect_intersect(c->scene, c->rays + b, h, m, 1);
        for (size_t k = 0; k < m; k++)
            out[k] = h[k].t == INFINITY ? (tool_hit16){INFINITY, 0.0f, 0.0f, TOOL_MISS_PRIM}
                                        : (tool_hit16){h[k].t, h[k].u, h[k].v, h[k].prim_id};
    }
}

double tool_trace_pass(const isect_scene *scene, const isect_ray *rays, tool_hit16 *hits,
                       size_t n, bool occluded, unsigned threads)
{
    trace_ctx c = {scene, rays, hits, occluded};
    double t0 = tool_now();
    tool_parallel_for(n, TRACE_CHUNK, threads, trace_chunk, &c);
    return tool_now() - t0;
}

static const char *trace_usage =
    "usage: isect trace SCENE --rays FILE.rays [--out FILE.hits] [options]\n"
    "  SCENE                 the mesh the rays were made for (OBJ/.obj.gz/PLY); primID =\n"
    "                        triangle index in file order (PROTOCOL.md §1)\n"
    "  --rays FILE           32-byte ray records (PROTOCOL.md §2), traced in place\n"
    "  --out FILE            16-byte hit records (PROTOCOL.md §3)\n"
    "  --occluded            occlusion queries (hit = t 0, u v 0, prim 0; else the miss record)\n"
    "  --threads N           threads for the build and the passes (default 1)\n"
    "  --repeat K            timed passes after one untimed warm-up (default 5)\n"
    "  --accel bvh|scan      acceleration structure (default bvh)\n"
    "  --quality fast|default|high   BVH build quality (default: default)\n"
    "  --split-budget F      spatial splits' extra references per primitive (0: the\n"
    "                        quality's default, negative: none)\n"
    "The last line is machine-readable: isect mode=single threads=... rays=... build_ms=...\n"
    "mrays_per_s=... occluded=... (the fields of embree-peer trace's last line).\n";

static const char *quality_name(isect_build_quality q)
{
    return q == ISECT_BUILD_FAST ? "fast" : q == ISECT_BUILD_HIGH ? "high" : "default";
}

int cmd_trace(int argc, char **argv)
{
    const char *cmd = "trace";
    const char *scene_path = NULL, *rays_path = NULL, *out_path = NULL, *v;
    bool occluded = false;
    long threads = 1, repeat = 5;
    isect_build_options opt;
    isect_build_options_init(&opt);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (tool_is_help(a)) {
            fputs(trace_usage, stdout);
            return TOOL_EXIT_OK;
        } else if (!strcmp(a, "--rays")) {
            if (!(rays_path = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--out")) {
            if (!(out_path = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--occluded")) {
            occluded = true;
        } else if (!strcmp(a, "--threads") || !strcmp(a, "--repeat")) {
            if (!tool_opt_long(cmd, argc, argv, &i, 1, 1000, a[2] == 't' ? &threads : &repeat))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--accel")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!tool_parse_accel(cmd, v, &opt.accel))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--quality")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!tool_parse_quality(cmd, v, &opt.quality))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--split-budget")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!tool_parse_split_budget(cmd, a, v, &opt.split_budget))
                return TOOL_EXIT_USAGE;
        } else if (a[0] == '-' && a[1]) {
            tool_error(cmd, "unknown option '%s' (see isect trace --help)", a);
            return TOOL_EXIT_USAGE;
        } else if (!scene_path) {
            scene_path = a;
        } else {
            tool_error(cmd, "unexpected argument '%s'", a);
            return TOOL_EXIT_USAGE;
        }
    }
    if (!scene_path || !rays_path) {
        tool_error(cmd, "%s", !scene_path ? "missing SCENE" : "missing --rays FILE");
        fputs(trace_usage, stderr);
        return TOOL_EXIT_USAGE;
    }
    opt.threads = (unsigned)threads;

    /* ---- the rays, mapped in place ---- */
    int fd = open(rays_path, O_RDONLY);
    if (fd < 0) {
        tool_error(cmd, "cannot open '%s': %s", rays_path, strerror(errno));
        return TOOL_EXIT_FAIL;
    }
    struct stat sb;
    if (fstat(fd, &sb) != 0) {
        tool_error(cmd, "cannot stat '%s': %s", rays_path, strerror(errno));
        close(fd);
        return TOOL_EXIT_FAIL;
    }
    if (sb.st_size % (off_t)sizeof(isect_ray) != 0) {
        tool_error(cmd, "'%s': size %lld bytes is not a multiple of 32 (the ray record size)",
                   rays_path, (long long)sb.st_size);
        close(fd);
        return TOOL_EXIT_FAIL;
    }
    const size_t n = (size_t)sb.st_size / sizeof(isect_ray);
    if (n == 0) {
        tool_error(cmd, "'%s' contains no rays", rays_path);
        close(fd);
        return TOOL_EXIT_FAIL;
    }
    void *map = mmap(NULL, (size_t)sb.st_size, PROT_READ, MAP_PRIVATE, fd, 0);
    close(fd);
    if (map == MAP_FAILED) {
        tool_error(cmd, "cannot map '%s': %s", rays_path, strerror(errno));
        return TOOL_EXIT_FAIL;
    }
    const isect_ray *rays = map;

    int rc = TOOL_EXIT_FAIL;
    char err[512];
    tool_mesh mesh = {0};
    isect_scene *scene = NULL;
    tool_hit16 *hits = NULL;
    double *tt = NULL;
    if (!mesh_load(scene_path, &mesh, err, sizeof err)) {
        tool_error(cmd, "%s", err);
        goto done;
    }
    isect_status st = isect_scene_create(&scene);
    if (st == ISECT_OK)
        st = isect_scene_add_triangles(scene, mesh.vertices, mesh.vertex_count, 0, mesh.indices,
                                       mesh.triangle_count, ISECT_BUFFER_SHARED, NULL);
    double b0 = tool_now();
    if (st == ISECT_OK)
        st = isect_scene_commit(scene, &opt);
    const double build_ms = (tool_now() - b0) * 1e3;
    if (st != ISECT_OK) {
        tool_error(cmd, "%s", isect_last_error());
        goto done;
    }
    isect_scene_stats stats;
    isect_scene_get_stats(scene, &stats);
    printf("scene %s: %zu triangles; build accel=%s quality=%s threads=%ld: %.2f ms, %.2f Mtris/s, "
           "%.1f bytes/triangle\n",
           scene_path, mesh.triangle_count, opt.accel == ISECT_ACCEL_SCAN ? "scan" : "bvh",
           quality_name(opt.quality), threads, build_ms, mesh.triangle_count / (build_ms * 1e3),
           mesh.triangle_count ? (double)stats.accel_bytes / (double)mesh.triangle_count : 0.0);

    hits = aligned_alloc(64, ((n * sizeof *hits) + 63) / 64 * 64);
    tt = malloc((size_t)repeat * sizeof *tt);
    if (!hits || !tt) {
        tool_error(cmd, "out of memory (%zu rays)", n);
        goto done;
    }
    tool_trace_pass(scene, rays, hits, n, occluded, (unsigned)threads); /* warm-up */
    for (long r = 0; r < repeat; r++) {
        tt[r] = tool_trace_pass(scene, rays, hits, n, occluded, (unsigned)threads) * 1e3;
        printf("  repeat %ld: %.3f ms, %.3f Mrays/s\n", r, tt[r], n / (tt[r] * 1e3));
    }
    const double tmed = tool_median(tt, (size_t)repeat); /* sorts tt */
    size_t nhit = 0;
    for (size_t i = 0; i < n; i++)
        nhit += hits[i].t != INFINITY;
    printf("%s %zu rays (%s): %zu %s, median %.3f ms = %.3f Mrays/s (min %.3f, max %.3f ms)\n",
           rays_path, n, occluded ? "occluded" : "closest hit", nhit, occluded ? "occluded" : "hits",
           tmed, n / (tmed * 1e3), tt[0], tt[repeat - 1]);
    if (out_path) {
        FILE *f = fopen(out_path, "wb");
        bool ok = f && fwrite(hits, sizeof *hits, n, f) == n;
        if (f && fclose(f) != 0)
            ok = false;
        if (!ok) {
            tool_error(cmd, "cannot write '%s': %s", out_path, strerror(errno));
            goto done;
        }
    }
    printf("isect mode=single threads=%ld rays=%zu build_ms=%.3f mrays_per_s=%.4f occluded=%d "
           "accel=%s quality=%s repeat=%ld median_ms=%.4f min_ms=%.4f max_ms=%.4f "
           "mtris_per_s=%.4f triangles=%zu hits=%zu accel_bytes=%zu\n",
           threads, n, build_ms, n / (tmed * 1e3), occluded ? 1 : 0,
           opt.accel == ISECT_ACCEL_SCAN ? "scan" : "bvh", quality_name(opt.quality), repeat, tmed,
           tt[0], tt[repeat - 1], mesh.triangle_count / (build_ms * 1e3), mesh.triangle_count,
           nhit, stats.accel_bytes);
    rc = TOOL_EXIT_OK;
done:
    free(tt);
    free(hits);
    isect_scene_release(scene);
    mesh_free(&mesh);
    munmap(map, (size_t)sb.st_size);
    return rc;
}
