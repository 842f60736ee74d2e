/*
 * offset.c — small helpers on hits: the hit position, and the
 * self-intersection offset of Wächter & Binder, "A Fast and Robust Method for
 * Avoiding Self-Intersection", Ray Tracing Gems (2019), ch. 6.
 *
 * The offset moves each coordinate of p by a number of ulps proportional to
 * the normal's component (so it scales with the coordinate's magnitude),
 * except near the origin, where ulps are tiny and a fixed float offset is
 * added instead.  The constants are the paper's published ones.
 */
#include "internal.h"

#include <float.h>

void isect_hit_position(const isect_ray *ray, const isect_hit *hit, float out[3])
{
    for (int i = 0; i < 3; i++)
        out[i] = ray->org[i] + hit->t * ray->dir[i];
}

static float add_ulps(float x, int32_t ulps)
{
    int32_t bits;
    memcpy(&bits, &x, sizeof bits);
    bits += x < 0.0f ? -ulps : ulps;
    float y;
    memcpy(&y, &bits, sizeof y);
    /* past the largest float the bits would spell infinity or NaN: stay
     * at the largest finite value instead */
    return isfinite(y) ? y : copysignf(FLT_MAX, x);
}

void isect_offset_ray_origin(const float p[3], const float n_in[3], float out[3])
{
    const float origin = 1.0f / 32.0f, float_scale = 1.0f / 65536.0f, int_scale = 256.0f;
    float len = sqrtf(n_in[0] * n_in[0] + n_in[1] * n_in[1] + n_in[2] * n_in[2]);
    float n[3] = {0.0f, 0.0f, 0.0f};
    if (len > 0.0f && isfinite(len))
        for (int i = 0; i < 3; i++)
            n[i] = n_in[i] / len;
    /* The paper scales each coordinate's move by that coordinate's own ulps.
     * The error of the intersection test that may re-hit the surface scales
     * with the largest coordinates involved, though: on Crytek Sponza's
     * floor (y = -0.25, x and z up to 140) a move of 256 ulps of 0.25 in y
     * (8e-6) was within the test's error and 1 secondary ray in ~27000
     * re-hit its triangle.  So each coordinate also moves at least
     * 256 ulps of the point's largest coordinate along n, whichever is
     * farther; never against n, always finite. */
    float m = fmaxf(fabsf(p[0]), fmaxf(fabsf(p[1]), fabsf(p[2])));
    for (int i = 0; i < 3; i++) {
        int32_t of = (int32_t)(int_scale * n[i]);
        float o = fabsf(p[i]) < origin ? p[i] + float_scale * n[i] : add_ulps(p[i], of);
        if (m >= origin) {
            float a = p[i] + n[i] * (m * 0x1p-15f);
            if (isfinite(a) && (n[i] > 0.0f ? a > o : a < o))
                o = a;
        }
        out[i] = o;
    }
}
