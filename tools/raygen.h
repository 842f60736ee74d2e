/*
 * raygen.h — the standard ray sets of ../shared/bench/PROTOCOL.md §4
 * (primary, shadow, diffuse), computed in double precision so they match
 * `embree-peer gen` bit for bit, PCG32, and the 16-byte hit records of §3.
 */
#ifndef ISECT_TOOL_RAYGEN_H
#define ISECT_TOOL_RAYGEN_H

#include "camera.h"
#include "mesh.h"

#include <isect.h>

#include <stdint.h>

/* A `.hits` record (PROTOCOL.md §3). */
typedef struct tool_hit16 {
    float t, u, v;
    uint32_t prim;
} tool_hit16;
_Static_assert(sizeof(tool_hit16) == 16, "a .hits record is 16 bytes");
_Static_assert(sizeof(isect_ray) == 32, "a .rays record is 32 bytes");

#define TOOL_MISS_PRIM 0xFFFFFFFFu

/* PCG32 (O'Neill's pcg32_srandom_r / pcg32_random_r). */
typedef struct pcg32 { uint64_t state, inc; } pcg32;
void pcg32_seed(pcg32 *r, uint64_t initstate, uint64_t initseq);
uint32_t pcg32_next(pcg32 *r);
/* (next() >> 8) * 2^-24, in [0, 1). */
double pcg32_unit(pcg32 *r);

/* What §4 derives from the mesh: bbox of the used vertices, D, M, eps. */
typedef struct raygen_bounds {
    double lo[3], hi[3];
    double diag, maxabs, eps;
} raygen_bounds;

/* false when no triangle uses a vertex or the box is degenerate (D = 0). */
bool raygen_bounds_of(const tool_mesh *m, raygen_bounds *b);

/* W*H primary rays, pixel i = y*W + x, into rays[0 .. W*H). */
void raygen_primary(const camera_frame *f, isect_ray *rays);

/* The shadow and diffuse rays of every primary hit, in pixel order, into
 * shadow[0..k) and diffuse[0..k); returns k (the number of hits).  The
 * light is E + 0.5 D U.  Either output may be NULL. */
size_t raygen_secondary(const tool_mesh *m, const raygen_bounds *b, const camera_frame *f,
                        const isect_ray *primary, const tool_hit16 *hits, size_t n,
                        uint64_t seed, isect_ray *shadow, isect_ray *diffuse);

#endif
