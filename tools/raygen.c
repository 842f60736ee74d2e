/*
 * raygen.c — PROTOCOL.md §4 ray sets.  Every step is written in the order
 * the protocol states it, in double precision, rounding to float only when
 * a value is stored: the bits must equal `embree-peer gen`'s.
 */
#include "raygen.h"

#include <math.h>

uint32_t pcg32_next(pcg32 *r)
{
    uint64_t old = r->state;
    r->state = old * 6364136223846793005ULL + r->inc;
    uint32_t x = (uint32_t)(((old >> 18) ^ old) >> 27);
    uint32_t rot = (uint32_t)(old >> 59);
    return (x >> rot) | (x << ((0u - rot) & 31u));
}

void pcg32_seed(pcg32 *r, uint64_t initstate, uint64_t initseq)
{
    r->state = 0;
    r->inc = (initseq << 1) | 1u;
    pcg32_next(r);
    r->state += initstate;
    pcg32_next(r);
}

double pcg32_unit(pcg32 *r) { return (double)(pcg32_next(r) >> 8) * 0x1p-24; }

bool raygen_bounds_of(const tool_mesh *m, raygen_bounds *b)
{
    for (int k = 0; k < 3; k++) {
        b->lo[k] = INFINITY;
        b->hi[k] = -INFINITY;
    }
    for (size_t i = 0; i < 3 * m->triangle_count; i++) {
        const float *p = &m->vertices[3 * (size_t)m->indices[i]];
        for (int k = 0; k < 3; k++) {
            if (p[k] < b->lo[k])
                b->lo[k] = p[k];
            if (p[k] > b->hi[k])
                b->hi[k] = p[k];
        }
    }
    if (m->triangle_count == 0)
        return false;
    const dvec3 lo = dv3(b->lo[0], b->lo[1], b->lo[2]), hi = dv3(b->hi[0], b->hi[1], b->hi[2]);
    b->diag = dv_len(dv_sub(hi, lo));
    b->maxabs = 0;
    for (int k = 0; k < 3; k++)
        b->maxabs = fmax(b->maxabs, fmax(fabs(b->lo[k]), fabs(b->hi[k])));
    b->eps = 1e-4 * fmax(b->diag, b->maxabs);
    return b->diag > 0;
}

static isect_ray make_ray(dvec3 o, dvec3 d, float tmin, float tmax)
{
    isect_ray r = {{(float)o.x, (float)o.y, (float)o.z}, tmin,
                   {(float)d.x, (float)d.y, (float)d.z}, tmax};
    return r;
}

void raygen_primary(const camera_frame *f, isect_ray *rays)
{
    const size_t w = (size_t)f->width, n = w * (size_t)f->height;
    for (size_t i = 0; i < n; i++) {
        const dvec3 d = camera_dir(f, (int)(i % w), (int)(i / w), 0.5, 0.5);
        rays[i] = make_ray(f->eye, d, 0.0f, INFINITY);
    }
}

static dvec3 vertex(const tool_mesh *m, uint32_t prim, int corner)
{
    const float *p = &m->vertices[3 * (size_t)m->indices[3 * (size_t)prim + corner]];
    return dv3(p[0], p[1], p[2]);
}

/* Cosine-weighted direction around the unit normal n (Duff et al. basis). */
static dvec3 cosine_dir(dvec3 n, uint64_t seed, uint64_t i)
{
    pcg32 rng;
    pcg32_seed(&rng, seed, i);
    const double u1 = pcg32_unit(&rng);
    const double u2 = pcg32_unit(&rng);
    const double r = sqrt(u1), phi = 2.0 * M_PI * u2, z = sqrt(fmax(0.0, 1.0 - u1));
    const double s = copysign(1.0, n.z), a = -1.0 / (s + n.z), b = n.x * n.y * a;
    const dvec3 b1 = dv3(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    const dvec3 b2 = dv3(b, s + n.y * n.y * a, -n.y);
    return dv_norm(
        dv_add(dv_scale(b1, r * cos(phi)), dv_add(dv_scale(b2, r * sin(phi)), dv_scale(n, z))));
}

size_t raygen_secondary(const tool_mesh *m, const raygen_bounds *b, const camera_frame *f,
                        const isect_ray *primary, const tool_hit16 *hits, size_t n,
                        uint64_t seed, isect_ray *shadow, isect_ray *diffuse)
{
    const dvec3 light = dv_add(f->eye, dv_scale(f->U, 0.5 * b->diag));
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        const tool_hit16 h = hits[i];
        if (h.t == INFINITY)
            continue;
        const dvec3 v0 = vertex(m, h.prim, 0), v1 = vertex(m, h.prim, 1), v2 = vertex(m, h.prim, 2);
        const dvec3 d = dv3(primary[i].dir[0], primary[i].dir[1], primary[i].dir[2]);
        const dvec3 p = dv_add(dv_scale(v0, 1.0 - h.u - h.v),
                               dv_add(dv_scale(v1, h.u), dv_scale(v2, h.v)));
        dvec3 nn = dv_norm(dv_cross(dv_sub(v1, v0), dv_sub(v2, v0)));
        if (dv_dot(nn, d) > 0)
            nn = dv_scale(nn, -1.0);
        const dvec3 o = dv_to_float(dv_add(p, dv_scale(nn, b->eps)));
        if (shadow)
            shadow[k] = make_ray(o, dv_sub(light, o), 0.0f, 0.999f);
        if (diffuse)
            diffuse[k] = make_ray(o, cosine_dir(nn, seed, i), 0.0f, INFINITY);
        k++;
    }
    return k;
}
