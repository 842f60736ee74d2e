/*
 * cmd_info.c — `isect info SCENE`: load a mesh, describe it (counts, bounds
 * of the used vertices, degenerate triangles, load time), then build an
 * isect scene from it and print the acceleration structure's statistics.
 */
#include "commands.h"
#include "isect.h"
#include "mesh.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *info_usage =
    "usage: isect info [options] SCENE\n"
    "\n"
    "Load SCENE (Wavefront OBJ, plain or gzip; PLY ascii or binary, plain or\n"
    "gzip), print its vertex and triangle counts, the bounds of the vertices the\n"
    "triangles use, its degenerate triangles and the load time; then build an\n"
    "isect scene from it and print the build statistics.\n"
    "\n"
    "options:\n"
    "  --accel bvh|scan        acceleration structure (default bvh)\n"
    "  --quality default|fast|high\n"
    "                          BVH build quality (default: default)\n"
    "  --split-budget F        spatial splits' extra references per primitive (0: the\n"
    "                          quality's default, negative: none)\n"
    "  --leaf N                maximum primitives per leaf (default: library's)\n"
    "  --threads N             build threads (default 0: every core)\n"
    "  --no-build              only load and describe the mesh\n"
    "  -h, --help              this help\n";

typedef struct mesh_summary {
    size_t used_vertices;
    size_t repeated, zero_area, non_finite;
    float lo[3], hi[3];
} mesh_summary;

static bool summarize(const tool_mesh *m, mesh_summary *s)
{
    memset(s, 0, sizeof *s);
    for (int k = 0; k < 3; k++) {
        s->lo[k] = INFINITY;
        s->hi[k] = -INFINITY;
    }
    unsigned char *used = calloc(m->vertex_count ? m->vertex_count : 1, 1);
    if (!used)
        return false;
    for (size_t t = 0; t < m->triangle_count; t++) {
        const uint32_t *i = m->indices + 3 * t;
        const float *v[3];
        bool finite = true;
        for (int c = 0; c < 3; c++) {
            v[c] = m->vertices + 3 * (size_t)i[c];
            if (!used[i[c]]) {
                used[i[c]] = 1;
                s->used_vertices++;
                for (int k = 0; k < 3; k++) {
                    if (v[c][k] < s->lo[k])
                        s->lo[k] = v[c][k];
                    if (v[c][k] > s->hi[k])
                        s->hi[k] = v[c][k];
                }
            }
            for (int k = 0; k < 3; k++)
                finite = finite && isfinite(v[c][k]);
        }
        if (!finite) {
            s->non_finite++;
            continue;
        }
        if (i[0] == i[1] || i[1] == i[2] || i[0] == i[2])
            s->repeated++;
        float e1[3], e2[3];
        for (int k = 0; k < 3; k++) {
            e1[k] = v[1][k] - v[0][k];
            e2[k] = v[2][k] - v[0][k];
        }
        float nx = e1[1] * e2[2] - e1[2] * e2[1];
        float ny = e1[2] * e2[0] - e1[0] * e2[2];
        float nz = e1[0] * e2[1] - e1[1] * e2[0];
        if (nx == 0.0f && ny == 0.0f && nz == 0.0f)
            s->zero_area++;
    }
    free(used);
    return true;
}

int cmd_info(int argc, char **argv)
{
    const char *cmd = "info";
    const char *path = NULL;
    isect_build_options opt;
    isect_build_options_init(&opt);
    bool build = true;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (tool_is_help(a)) {
            fputs(info_usage, stdout);
            return TOOL_EXIT_OK;
        } else if (strcmp(a, "--accel") == 0) {
            const char *v = tool_opt_value(cmd, argc, argv, &i);
            if (!v || !tool_parse_accel(cmd, v, &opt.accel))
                return TOOL_EXIT_USAGE;
        } else if (strcmp(a, "--quality") == 0) {
            const char *v = tool_opt_value(cmd, argc, argv, &i);
            if (!v || !tool_parse_quality(cmd, v, &opt.quality))
                return TOOL_EXIT_USAGE;
        } else if (strcmp(a, "--split-budget") == 0) {
            const char *v = tool_opt_value(cmd, argc, argv, &i);
            if (!v || !tool_parse_split_budget(cmd, a, v, &opt.split_budget))
                return TOOL_EXIT_USAGE;
        } else if (strcmp(a, "--leaf") == 0 || strcmp(a, "--threads") == 0) {
            long n;
            if (!tool_opt_long(cmd, argc, argv, &i, 0, 1 << 20, &n))
                return TOOL_EXIT_USAGE;
            if (a[2] == 'l')
                opt.max_leaf_size = (unsigned)n;
            else
                opt.threads = (unsigned)n;
        } else if (strcmp(a, "--no-build") == 0) {
            build = false;
        } else if (a[0] == '-' && a[1] != '\0') {
            tool_error(cmd, "unknown option '%s' (see isect info --help)", a);
            return TOOL_EXIT_USAGE;
        } else if (path) {
            tool_error(cmd, "more than one scene given ('%s' and '%s')", path, a);
            return TOOL_EXIT_USAGE;
        } else {
            path = a;
        }
    }
    if (!path) {
        tool_error(cmd, "no scene given (see isect info --help)");
        return TOOL_EXIT_USAGE;
    }

    tool_mesh m;
    char err[1024];
    double t0 = tool_now();
    if (!mesh_load(path, &m, err, sizeof err)) {
        tool_error(cmd, "%s", err);
        return TOOL_EXIT_FAIL;
    }
    double load_s = tool_now() - t0;
    mesh_summary s;
    if (!summarize(&m, &s)) {
        tool_error(cmd, "out of memory");
        mesh_free(&m);
        return TOOL_EXIT_FAIL;
    }

    printf("file:                %s\n", path);
    printf("vertices:            %zu (%zu used by triangles)\n", m.vertex_count, s.used_vertices);
    printf("triangles:           %zu\n", m.triangle_count);
    if (s.used_vertices)
        printf("bounds:              (%.9g, %.9g, %.9g) .. (%.9g, %.9g, %.9g)\n", s.lo[0], s.lo[1],
               s.lo[2], s.hi[0], s.hi[1], s.hi[2]);
    else
        printf("bounds:              (empty)\n");
    printf("repeated corners:    %zu triangles\n", s.repeated);
    printf("zero area (float):   %zu triangles (including repeated corners)\n", s.zero_area);
    printf("non-finite vertex:   %zu triangles\n", s.non_finite);
    printf("load time:           %.3f s\n", load_s);
    fflush(stdout);
    if (!build) {
        mesh_free(&m);
        return TOOL_EXIT_OK;
    }

    isect_scene *scene = NULL;
    isect_status st = isect_scene_create(&scene);
    if (st == ISECT_OK && m.triangle_count)
        st = isect_scene_add_triangles(scene, m.vertices, m.vertex_count, 0, m.indices,
                                       m.triangle_count, ISECT_BUFFER_SHARED, NULL);
    if (st == ISECT_OK)
        st = isect_scene_commit(scene, &opt);
    isect_scene_stats stats;
    if (st == ISECT_OK)
        st = isect_scene_get_stats(scene, &stats);
    if (st != ISECT_OK) {
        tool_error(cmd, "%s: building the scene failed: %s (%s)", path, isect_status_string(st),
                   isect_last_error());
        isect_scene_release(scene);
        mesh_free(&m);
        return TOOL_EXIT_FAIL;
    }
    size_t prims = stats.primitive_count;
    printf("accel:               %s\n", stats.accel == ISECT_ACCEL_SCAN ? "scan" : "bvh");
    printf("build time:          %.3f s\n", stats.build_seconds);
    printf("primitives:          %zu (%zu invalid: never hit)\n", prims,
           stats.invalid_primitive_count);
    printf("accel bytes:         %zu (%.1f bytes per triangle)\n", stats.accel_bytes,
           prims ? (double)stats.accel_bytes / (double)prims : 0.0);
    printf("references:          %zu (%.3f per valid primitive; > 1: spatial splits)\n",
           stats.reference_count,
           prims > stats.invalid_primitive_count
               ? (double)stats.reference_count / (double)(prims - stats.invalid_primitive_count)
               : 0.0);
    printf("nodes:               %zu (%zu leaves)\n", stats.node_count, stats.leaf_count);
    printf("max depth:           %zu\n", stats.max_depth);
    printf("max leaf size:       %zu\n", stats.max_leaf_primitives);
    printf("SAH cost:            %.4g\n", stats.sah_cost);
    isect_scene_release(scene);
    mesh_free(&m);
    return TOOL_EXIT_OK;
}
