/*
 * fuzz_common.h — helpers shared by the libFuzzer harnesses: a byte reader
 * that never runs past the input, a float decoder biased towards the values
 * that break geometry code (grid values that make shared edges and
 * coincident vertices, signed zeros, denormals, 1e+-30, FLT_MAX, inf, NaN,
 * raw bit patterns), and a memfd holding the current input as a file.
 */
#ifndef ISECT_FUZZ_COMMON_H
#define ISECT_FUZZ_COMMON_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct fz_reader {
    const uint8_t *p;
    size_t n, pos;
} fz_reader;

static inline uint8_t fz_byte(fz_reader *r) { return r->pos < r->n ? r->p[r->pos++] : 0; }

static inline uint32_t fz_u32(fz_reader *r)
{
    uint32_t v = 0;
    for (int i = 0; i < 4; i++)
        v |= (uint32_t)fz_byte(r) << (8 * i);
    return v;
}

static inline float fz_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline uint32_t fz_floatbits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* one float: mostly from a coarse grid (k/4 in [-8, 8)), else a special
 * value, else raw bits */
static inline float fz_float(fz_reader *r)
{
    static const float special[] = {0.0f, -0.0f, 1.0f, -1.0f, 0.5f, 1e30f, -1e30f, 1e-30f,
                                    -1e-30f, FLT_MAX, -FLT_MAX, FLT_MIN, FLT_TRUE_MIN,
                                    -FLT_TRUE_MIN, 1e-40f, INFINITY, -INFINITY, NAN, 1e15f,
                                    1e-15f, 3.0f, 1024.0f, 0x1p-24f, 1.0f + 0x1p-23f};
    uint8_t sel = fz_byte(r);
    if (sel < 192)
        return (float)((int)(sel % 64) - 32) * 0.25f;
    if (sel < 192 + 48)
        return special[(sel - 192) % (sizeof special / sizeof *special)];
    if (sel < 252) /* a grid value nudged by a few ulps */
        return nextafterf((float)((int)(fz_byte(r) % 64) - 32) * 0.25f,
                          (sel & 1) ? INFINITY : -INFINITY);
    return fz_bits(fz_u32(r));
}

#endif
