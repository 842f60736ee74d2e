/*
 * cmd_render.c — `isect render [SCENE] [options]`: load a mesh (or build
 * the built-in scene), commit it, render it with tools/render.c and write a
 * PNG.
 */
#include "commands.h"
#include "default_scene.h"
#include "mesh.h"
#include "png_write.h"
#include "raygen.h"
#include "render.h"

#include <isect.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *render_usage =
    "usage: isect render [SCENE] [options]\n"
    "  SCENE                 an OBJ (plain or .gz) or PLY mesh; none = the built-in scene\n"
    "  -o, --out FILE        output PNG (default isect.png)\n"
    "  --size WxH            image size (default 800x600)\n"
    "  --camera ex,ey,ez,tx,ty,tz,ux,uy,uz,fovy\n"
    "                        eye, target, up and vertical field of view in degrees\n"
    "  --camera-file FILE    a cameras.txt-style file; uses the line naming SCENE's file\n"
    "                        (default camera: PROTOCOL.md's rule, framing the bounds)\n"
    "  --shade MODE          normals | eyelight | diffuse (default: sun + shadows + sky)\n"
    "                        | ao (ambient occlusion) | path (diffuse path tracer, sun)\n"
    "  --spp N               samples per pixel (default 4; ao 16; path 64)\n"
    "  --threads N           render threads (default: every core)\n"
    "  --sun x,y,z           direction towards the sun (default: above, behind-left)\n"
    "  --accel bvh|scan      acceleration structure (default bvh)\n";

typedef struct albedo_ctx {
    const default_scene *ds;
} albedo_ctx;

static void default_albedo(void *user, const isect_hit *hit, const float p[3], float out[3])
{
    const albedo_ctx *a = user;
    if (hit->geom_id == 0) { /* checkered floor, 0.5-unit squares */
        int k = (int)floorf(2.0f * p[0]) + (int)floorf(2.0f * p[2]);
        float g = (k & 1) ? 0.80f : 0.45f;
        out[0] = g, out[1] = g, out[2] = g * 0.95f;
    } else if (hit->geom_id == 1) {
        out[0] = 0.90f, out[1] = 0.45f, out[2] = 0.12f;
    } else {
        memcpy(out, &a->ds->sphere_color[3 * (hit->prim_id % DEFAULT_SCENE_SPHERES)],
               3 * sizeof(float));
    }
}

int cmd_render(int argc, char **argv)
{
    const char *cmd = "render";
    const char *scene_path = NULL, *out = "isect.png", *camera_arg = NULL, *camera_file = NULL;
    int width = 800, height = 600;
    long spp = 0, threads = 0;
    render_shade shade = RENDER_DIFFUSE;
    double sun[3] = {0, 0, 0};
    isect_accel accel = ISECT_ACCEL_BVH;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v;
        if (tool_is_help(a)) {
            fputs(render_usage, stdout);
            return TOOL_EXIT_OK;
        } else if (!strcmp(a, "-o") || !strcmp(a, "--out")) {
            if (!(out = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--size")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!tool_parse_size(v, &width, &height)) {
                tool_error(cmd, "--size: expected WxH with 1 <= W,H <= 16384, got '%s'", v);
                return TOOL_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--camera")) {
            if (!(camera_arg = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--camera-file")) {
            if (!(camera_file = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--shade")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!render_parse_shade(v, &shade)) {
                tool_error(cmd, "--shade: expected normals, eyelight, diffuse, ao or path, got '%s'", v);
                return TOOL_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--spp")) {
            if (!tool_opt_long(cmd, argc, argv, &i, 1, 1 << 16, &spp))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--threads")) {
            if (!tool_opt_long(cmd, argc, argv, &i, 1, 1024, &threads))
                return TOOL_EXIT_USAGE;
        } else if (!strcmp(a, "--sun")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!tool_parse_floats(v, 3, sun) || (sun[0] == 0 && sun[1] == 0 && sun[2] == 0)) {
                tool_error(cmd, "--sun: expected a non-zero direction x,y,z, got '%s'", v);
                return TOOL_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--accel")) {
            if (!(v = tool_opt_value(cmd, argc, argv, &i)))
                return TOOL_EXIT_USAGE;
            if (!tool_parse_accel(cmd, v, &accel))
                return TOOL_EXIT_USAGE;
        } else if (a[0] == '-' && a[1]) {
            tool_error(cmd, "unknown option '%s' (see isect render --help)", a);
            return TOOL_EXIT_USAGE;
        } else if (!scene_path) {
            scene_path = a;
        } else {
            tool_error(cmd, "unexpected argument '%s'", a);
            return TOOL_EXIT_USAGE;
        }
    }
    if (camera_file && !scene_path) {
        tool_error(cmd, "--camera-file needs a SCENE (it picks the line naming the scene's file)");
        return TOOL_EXIT_USAGE;
    }
    camera cam;
    if (camera_arg && !camera_parse(camera_arg, &cam)) {
        tool_error(cmd, "--camera: expected ex,ey,ez,tx,ty,tz,ux,uy,uz,fovy (fovy in (0, 180)), "
                        "got '%s'", camera_arg);
        return TOOL_EXIT_USAGE;
    }
    char err[512];
    if (!camera_arg && camera_file && !camera_from_file(camera_file, scene_path, &cam, err, sizeof err)) {
        tool_error(cmd, "%s", err);
        return TOOL_EXIT_FAIL;
    }

    /* ---- the scene ---- */
    int rc = TOOL_EXIT_FAIL;
    tool_mesh mesh = {0};
    default_scene ds;
    memset(&ds, 0, sizeof ds);
    albedo_ctx actx = {&ds};
    isect_scene *scene = NULL;
    uint8_t *rgb = NULL;
    double lo[3], hi[3];
    isect_status st = isect_scene_create(&scene);
    if (st != ISECT_OK) {
        tool_error(cmd, "%s", isect_last_error());
        return TOOL_EXIT_FAIL;
    }
    if (scene_path) {
        if (!mesh_load(scene_path, &mesh, err, sizeof err)) {
            tool_error(cmd, "%s", err);
            goto done;
        }
        raygen_bounds b;
        if (!raygen_bounds_of(&mesh, &b)) {
            tool_error(cmd, "'%s': no triangles, or a degenerate bounding box", scene_path);
            goto done;
        }
        memcpy(lo, b.lo, sizeof lo);
        memcpy(hi, b.hi, sizeof hi);
        st = isect_scene_add_triangles(scene, mesh.vertices, mesh.vertex_count, 0, mesh.indices,
                                       mesh.triangle_count, ISECT_BUFFER_SHARED, NULL);
    } else {
        if (!default_scene_build(&ds)) {
            tool_error(cmd, "out of memory building the default scene");
            goto done;
        }
        st = default_scene_add(&ds, scene);
    }
    isect_build_options opt;
    isect_build_options_init(&opt);
    opt.accel = accel;
    if (st == ISECT_OK)
        st = isect_scene_commit(scene, &opt);
    if (st != ISECT_OK) {
        tool_error(cmd, "%s", isect_last_error());
        goto done;
    }
    isect_scene_stats stats;
    isect_scene_get_stats(scene, &stats);
    if (!scene_path)
        for (int k = 0; k < 3; k++)
            lo[k] = stats.bounds_lower[k], hi[k] = stats.bounds_upper[k];
    if (!camera_arg && !camera_file)
        cam = scene_path ? camera_default(lo, hi) : default_scene_camera(lo, hi);

    /* ---- render ---- */
    render_job job = {
        .scene = scene,
        .albedo = scene_path ? NULL : default_albedo,
        .albedo_user = &actx,
        .cam = cam,
        .width = width,
        .height = height,
        .spp = spp ? (int)spp : render_default_spp(shade),
        .shade = shade,
        .sun = {sun[0], sun[1], sun[2]},
        .scene_diag = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                           (hi[2] - lo[2]) * (hi[2] - lo[2])),
        .threads = threads ? (unsigned)threads : tool_cpu_count(),
        .progress = isatty(2) != 0,
    };
    rgb = malloc((size_t)width * (size_t)height * 3);
    if (!rgb) {
        tool_error(cmd, "out of memory for a %dx%d image", width, height);
        goto done;
    }
    render_result res;
    if (!render_image(&job, rgb, &res, err, sizeof err)) {
        tool_error(cmd, "%s", err);
        goto done;
    }
    if (!png_write_rgb8(out, rgb, width, height, err, sizeof err)) {
        tool_error(cmd, "%s", err);
        goto done;
    }
    printf("isect render: wrote %s (%dx%d, %s, %d spp, %u threads, %zu primitives)\n", out, width,
           height, render_shade_name(shade), job.spp, job.threads, stats.primitive_count);
    printf("render time=%.3fs rays=%llu mrays_per_s=%.2f build_ms=%.2f\n", res.seconds,
           (unsigned long long)res.rays, res.seconds > 0 ? (double)res.rays / res.seconds * 1e-6 : 0.0,
           stats.build_seconds * 1e3);
    rc = TOOL_EXIT_OK;
done:
    free(rgb);
    isect_scene_release(scene);
    mesh_free(&mesh);
    default_scene_free(&ds);
    return rc;
}
