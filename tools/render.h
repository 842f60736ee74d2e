/*
 * render.h — shading for `isect render`: normals, eye light, sun-lit
 * diffuse (the default), ambient occlusion and a diffuse path tracer with a
 * sun.  Pixels are independent and each seeds its own PCG32 stream, so the
 * image is the same for any thread count.
 */
#ifndef ISECT_TOOL_RENDER_H
#define ISECT_TOOL_RENDER_H

#include "camera.h"

#include <isect.h>

#include <stdint.h>

typedef enum render_shade {
    RENDER_NORMALS,
    RENDER_EYELIGHT,
    RENDER_DIFFUSE,
    RENDER_AO,
    RENDER_PATH
} render_shade;

/* "normals", "eyelight", "diffuse", "ao", "path"; false if unknown. */
bool render_parse_shade(const char *s, render_shade *out);
const char *render_shade_name(render_shade s);
/* Samples per pixel when --spp is not given. */
int render_default_spp(render_shade s);

/* Surface colour (linear, in [0, 1]) of a hit at point p. */
typedef void (*render_albedo_fn)(void *user, const isect_hit *hit, const float p[3], float out[3]);

typedef struct render_job {
    const isect_scene *scene;
    render_albedo_fn albedo; /* NULL: light grey */
    void *albedo_user;
    camera cam;
    int width, height;
    int spp;            /* >= 1 */
    render_shade shade;
    double sun[3];      /* direction towards the sun (any length); 0,0,0: from the camera */
    double scene_diag;  /* the scene's size: the AO radius is 0.2 of it */
    unsigned threads;   /* >= 1 */
    bool progress;      /* draw a progress bar on stderr */
} render_job;

typedef struct render_result {
    double seconds;
    uint64_t rays; /* every ray traced (primary + secondary) */
} render_result;

/* Render into rgb (width*height*3 bytes, sRGB-encoded, rows top down).
 * false when the camera is degenerate (err says so). */
bool render_image(const render_job *job, uint8_t *rgb, render_result *res, char *err,
                  size_t err_size);

#endif
