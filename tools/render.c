/*
 * render.c — a small renderer on top of isect_intersect1 / isect_occluded1.
 * Work is split by rows (dynamic schedule); every pixel's random numbers
 * come from PCG32 seeded with the pixel index, so images do not depend on
 * the thread count.  Radiance is linear; the output is sRGB-encoded.
 */
#include "render.h"

#include "commands.h"
#include "raygen.h"

#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PATH_DEPTH 4

bool render_parse_shade(const char *s, render_shade *out)
{
    static const char *names[] = {"normals", "eyelight", "diffuse", "ao", "path"};
    for (int i = 0; i < 5; i++)
        if (!strcmp(s, names[i])) {
            *out = (render_shade)i;
            return true;
        }
    return false;
}

const char *render_shade_name(render_shade s)
{
    static const char *names[] = {"normals", "eyelight", "diffuse", "ao", "path"};
    return names[s];
}

int render_default_spp(render_shade s)
{
    switch (s) {
    case RENDER_AO: return 16;
    case RENDER_PATH: return 64;
    default: return 4;
    }
}

/* ---- small float vectors ---------------------------------------------- */

typedef struct vec3 { float x, y, z; } vec3;
static inline vec3 v3f(float x, float y, float z) { return (vec3){x, y, z}; }
static inline vec3 vadd(vec3 a, vec3 b) { return v3f(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline vec3 vmul(vec3 a, vec3 b) { return v3f(a.x * b.x, a.y * b.y, a.z * b.z); }
static inline vec3 vscale(vec3 a, float s) { return v3f(a.x * s, a.y * s, a.z * s); }
static inline float vdot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline vec3 vnorm(vec3 a)
{
    float l = sqrtf(vdot(a, a));
    return l > 0 ? vscale(a, 1.0f / l) : a;
}
static inline vec3 from_d(dvec3 d) { return v3f((float)d.x, (float)d.y, (float)d.z); }

/* ---- render state ------------------------------------------------------ */

typedef struct render_ctx {
    const render_job *job;
    camera_frame frame;
    vec3 sun, up, sun_color;
    float *radiance; /* width * height * 3 */
    atomic_uint_fast64_t rays;
    atomic_int rows_done;
    double t0, last_print;
} render_ctx;

static vec3 sky(const render_ctx *c, vec3 d)
{
    /* a soft gradient: light blue overhead, pale at the horizon */
    float k = vdot(d, c->up);
    k = k < 0 ? 0 : k;
    return vadd(vscale(v3f(0.85f, 0.90f, 1.00f), 1.0f - k), vscale(v3f(0.35f, 0.55f, 0.95f), k));
}

typedef struct surface {
    vec3 p;      /* hit point */
    vec3 n;      /* unit geometric normal facing the incoming ray */
    vec3 albedo;
    float org[3]; /* offset origin for rays leaving on the n side */
} surface;

static bool trace(render_ctx *c, const isect_ray *ray, isect_hit *hit, uint64_t *nrays)
{
    ++*nrays;
    isect_intersect1(c->job->scene, ray, hit);
    return hit->t != INFINITY;
}

static bool occluded(render_ctx *c, const float org[3], vec3 dir, float tmax, uint64_t *nrays)
{
    isect_ray r = {{org[0], org[1], org[2]}, 0.0f, {dir.x, dir.y, dir.z}, tmax};
    bool occ = false;
    ++*nrays;
    isect_occluded1(c->job->scene, &r, &occ);
    return occ;
}

static void surface_of(render_ctx *c, const isect_ray *ray, const isect_hit *hit, surface *s)
{
    float p[3];
    isect_hit_position(ray, hit, p);
    s->p = v3f(p[0], p[1], p[2]);
    vec3 n = vnorm(v3f(hit->ng[0], hit->ng[1], hit->ng[2]));
    if (vdot(n, v3f(ray->dir[0], ray->dir[1], ray->dir[2])) > 0)
        n = vscale(n, -1.0f);
    s->n = n;
    float a[3] = {0.7f, 0.7f, 0.7f};
    if (c->job->albedo)
        c->job->albedo(c->job->albedo_user, hit, p, a);
    s->albedo = v3f(a[0], a[1], a[2]);
    const float nn[3] = {n.x, n.y, n.z};
    isect_offset_ray_origin(p, nn, s->org);
}

/* A cosine-weighted direction around n. */
static vec3 cosine_sample(vec3 n, pcg32 *rng)
{
    const float u1 = (float)pcg32_unit(rng), u2 = (float)pcg32_unit(rng);
    const float r = sqrtf(u1), phi = 2.0f * (float)M_PI * u2, z = sqrtf(fmaxf(0.0f, 1.0f - u1));
    const float s = copysignf(1.0f, n.z), a = -1.0f / (s + n.z), b = n.x * n.y * a;
    const vec3 b1 = v3f(1.0f + s * n.x * n.x * a, s * b, -s * n.x);
    const vec3 b2 = v3f(b, s + n.y * n.y * a, -n.y);
    return vnorm(vadd(vadd(vscale(b1, r * cosf(phi)), vscale(b2, r * sinf(phi))), vscale(n, z)));
}

static vec3 direct_sun(render_ctx *c, const surface *s, uint64_t *nrays)
{
    const float cosl = vdot(s->n, c->sun);
    if (cosl <= 0 || occluded(c, s->org, c->sun, INFINITY, nrays))
        return v3f(0, 0, 0);
    return vscale(c->sun_color, cosl);
}

static vec3 shade_sample(render_ctx *c, isect_ray *ray, pcg32 *rng, uint64_t *nrays)
{
    const render_job *j = c->job;
    isect_hit hit;
    const vec3 d0 = v3f(ray->dir[0], ray->dir[1], ray->dir[2]);
    if (!trace(c, ray, &hit, nrays))
        return j->shade == RENDER_NORMALS ? v3f(0.1f, 0.1f, 0.1f)
               : j->shade == RENDER_EYELIGHT || j->shade == RENDER_AO ? v3f(0.05f, 0.05f, 0.08f)
                                                                      : sky(c, d0);
    surface s;
    surface_of(c, ray, &hit, &s);
    switch (j->shade) {
    case RENDER_NORMALS:
        return vadd(vscale(s.n, 0.5f), v3f(0.5f, 0.5f, 0.5f));
    case RENDER_EYELIGHT:
        return vscale(s.albedo, 0.05f + 0.95f * fabsf(vdot(s.n, d0)));
    case RENDER_AO: {
        vec3 dir = cosine_sample(s.n, rng);
        bool occ = occluded(c, s.org, dir, (float)(0.2 * j->scene_diag), nrays);
        return occ ? v3f(0, 0, 0) : v3f(1, 1, 1);
    }
    case RENDER_DIFFUSE: {
        /* sun with hard shadows + a sky term (no ambient rays: noise free) */
        const float skyw = 0.5f + 0.5f * vdot(s.n, c->up);
        vec3 l = vadd(direct_sun(c, &s, nrays), vscale(v3f(0.30f, 0.34f, 0.42f), 0.3f + 0.7f * skyw));
        return vmul(s.albedo, l);
    }
    case RENDER_PATH:
    default: {
        vec3 sum = v3f(0, 0, 0), beta = v3f(1, 1, 1);
        for (int depth = 0;; depth++) {
            beta = vmul(beta, s.albedo);
            sum = vadd(sum, vmul(beta, direct_sun(c, &s, nrays)));
            if (depth + 1 >= PATH_DEPTH)
                break;
            vec3 dir = cosine_sample(s.n, rng);
            isect_ray r = {{s.org[0], s.org[1], s.org[2]}, 0.0f, {dir.x, dir.y, dir.z}, INFINITY};
            if (!trace(c, &r, &hit, nrays)) {
                sum = vadd(sum, vmul(beta, sky(c, dir)));
                break;
            }
            surface_of(c, &r, &hit, &s);
        }
        return sum;
    }
    }
}

static void draw_progress(render_ctx *c, bool final)
{
    const int done = atomic_load(&c->rows_done), total = c->job->height;
    const int width = 40, fill = total ? done * width / total : width;
    char bar[64];
    for (int i = 0; i < width; i++)
        bar[i] = i < fill ? '#' : '.';
    bar[width] = '\0';
    fprintf(stderr, "\rrender [%s] %3d%% %.1fs", bar, total ? 100 * done / total : 100,
            tool_now() - c->t0);
    if (final)
        fputc('\n', stderr);
    fflush(stderr);
}

static void render_rows(void *ctx, size_t begin, size_t end, unsigned worker)
{
    render_ctx *c = ctx;
    const render_job *j = c->job;
    uint64_t nrays = 0;
    for (size_t y = begin; y < end; y++) {
        for (int x = 0; x < j->width; x++) {
            const uint64_t pixel = (uint64_t)y * (uint64_t)j->width + (uint64_t)x;
            pcg32 rng;
            pcg32_seed(&rng, pixel, 0x1a2b3c4du);
            vec3 sum = v3f(0, 0, 0);
            for (int s = 0; s < j->spp; s++) {
                double jx = 0.5, jy = 0.5;
                if (j->spp > 1) {
                    jx = pcg32_unit(&rng);
                    jy = pcg32_unit(&rng);
                }
                const vec3 d = from_d(camera_dir(&c->frame, x, (int)y, jx, jy));
                isect_ray ray = {{(float)c->frame.eye.x, (float)c->frame.eye.y,
                                  (float)c->frame.eye.z},
                                 0.0f,
                                 {d.x, d.y, d.z},
                                 INFINITY};
                sum = vadd(sum, shade_sample(c, &ray, &rng, &nrays));
            }
            float *out = &c->radiance[3 * pixel];
            out[0] = sum.x / (float)j->spp;
            out[1] = sum.y / (float)j->spp;
            out[2] = sum.z / (float)j->spp;
        }
        atomic_fetch_add(&c->rows_done, 1);
        if (worker == 0 && j->progress) {
            double now = tool_now();
            if (now - c->last_print > 0.1) {
                c->last_print = now;
                draw_progress(c, false);
            }
        }
    }
    atomic_fetch_add(&c->rays, nrays);
}

static uint8_t encode(float v, bool srgb)
{
    if (!(v > 0))
        v = 0;
    if (v > 1)
        v = 1;
    if (srgb)
        v = v <= 0.0031308f ? 12.92f * v : 1.055f * powf(v, 1.0f / 2.4f) - 0.055f;
    return (uint8_t)lrintf(255.0f * v);
}

bool render_image(const render_job *j, uint8_t *rgb, render_result *res, char *err,
                  size_t err_size)
{
    render_ctx c;
    memset(&c, 0, sizeof c);
    c.job = j;
    if (!camera_make_frame(&j->cam, j->width, j->height, &c.frame)) {
        snprintf(err, err_size, "degenerate camera (eye == target, or up parallel to the view)");
        return false;
    }
    const size_t npix = (size_t)j->width * (size_t)j->height;
    c.radiance = malloc(npix * 3 * sizeof(float));
    if (!c.radiance) {
        snprintf(err, err_size, "out of memory for a %dx%d image", j->width, j->height);
        return false;
    }
    c.up = vnorm(from_d(j->cam.up));
    if (j->sun[0] == 0 && j->sun[1] == 0 && j->sun[2] == 0) {
        /* default: high above, to the left of and behind the camera */
        const vec3 r = from_d(c.frame.R), f = from_d(c.frame.F);
        c.sun = vnorm(vadd(vadd(vscale(c.up, 1.0f), vscale(r, -0.7f)), vscale(f, -0.3f)));
    } else {
        c.sun = vnorm(v3f((float)j->sun[0], (float)j->sun[1], (float)j->sun[2]));
    }
    c.sun_color = v3f(1.15f, 1.08f, 0.98f);
    atomic_init(&c.rays, 0);
    atomic_init(&c.rows_done, 0);
    c.t0 = c.last_print = tool_now();
    tool_parallel_for((size_t)j->height, 1, j->threads, render_rows, &c);
    res->seconds = tool_now() - c.t0;
    res->rays = atomic_load(&c.rays);
    if (j->progress)
        draw_progress(&c, true);
    const bool srgb = j->shade != RENDER_NORMALS;
    for (size_t i = 0; i < 3 * npix; i++)
        rgb[i] = encode(c.radiance[i], srgb);
    free(c.radiance);
    return true;
}
