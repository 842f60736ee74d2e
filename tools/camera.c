/*
 * camera.c — camera parsing, the default framing rule and primary ray
 * directions of PROTOCOL.md §4, in double precision.
 */
#include "camera.h"

#include "commands.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

bool camera_parse(const char *s, camera *cam)
{
    double c[10];
    if (!tool_parse_floats(s, 10, c) || !(c[9] > 0 && c[9] < 180))
        return false;
    cam->eye = dv3(c[0], c[1], c[2]);
    cam->target = dv3(c[3], c[4], c[5]);
    cam->up = dv3(c[6], c[7], c[8]);
    cam->fovy = c[9];
    return true;
}

static const char *base_name(const char *path)
{
    const char *s = strrchr(path, '/');
    return s ? s + 1 : path;
}

bool camera_from_file(const char *file, const char *scene_path, camera *cam, char *err,
                      size_t err_size)
{
    FILE *f = fopen(file, "r");
    if (!f) {
        snprintf(err, err_size, "cannot open camera file '%s': %s", file, strerror(errno));
        return false;
    }
    const char *want = base_name(scene_path);
    char line[1024];
    size_t lineno = 0;
    bool found = false, bad = false;
    while (!found && fgets(line, sizeof line, f)) {
        lineno++;
        char name[512], spec[512];
        if (line[0] == '#' || sscanf(line, "%511s %511s", name, spec) != 2)
            continue;
        if (strcmp(name, want) != 0)
            continue;
        if (!camera_parse(spec, cam)) {
            snprintf(err, err_size, "%s:%zu: malformed camera '%s'", file, lineno, spec);
            bad = true;
            break;
        }
        found = true;
    }
    fclose(f);
    if (!found && !bad)
        snprintf(err, err_size, "camera file '%s' has no line for '%s'", file, want);
    return found;
}

camera camera_default(const double lo[3], const double hi[3])
{
    const dvec3 l = dv3(lo[0], lo[1], lo[2]), h = dv3(hi[0], hi[1], hi[2]);
    const dvec3 c = dv_scale(dv_add(l, h), 0.5);
    const double diag = dv_len(dv_sub(h, l));
    camera cam = {dv_add(c, dv3(0, 0, 1.5 * diag)), c, dv3(0, 1, 0), 40.0};
    return cam;
}

bool camera_make_frame(const camera *cam, int width, int height, camera_frame *f)
{
    const dvec3 fwd = dv_sub(cam->target, cam->eye);
    const dvec3 side = dv_cross(fwd, cam->up);
    if (!(dv_len(fwd) > 0) || !(dv_len(side) > 1e-12 * dv_len(fwd) * dv_len(cam->up)))
        return false;
    f->eye = cam->eye;
    f->F = dv_norm(fwd);
    f->R = dv_norm(side);
    f->U = dv_cross(f->R, f->F);
    f->h = tan(0.5 * cam->fovy * M_PI / 180.0);
    f->aspect = (double)width / (double)height;
    f->width = width;
    f->height = height;
    return true;
}

dvec3 camera_dir(const camera_frame *f, int x, int y, double jx, double jy)
{
    const double sx = (2.0 * ((double)x + jx) / (double)f->width - 1.0) * f->h * f->aspect;
    const double sy = (1.0 - 2.0 * ((double)y + jy) / (double)f->height) * f->h;
    return dv_norm(dv_add(f->F, dv_add(dv_scale(f->R, sx), dv_scale(f->U, sy))));
}
