/*
 * sphere.c — spheres: bounds, the ray/sphere test, and the hit's normal and
 * (u, v) parametrisation.
 *
 * With f = o - c, a = d.d, b = d.f, c' = f.f - r^2 the hit parameters solve
 * a t^2 + 2 b t + c' = 0.  The discriminant b^2 - a c' cancels badly when the
 * sphere is small or far away; it equals a (r^2 - |f - (b/a) d|^2), which does
 * not (Haines, Günther, Akenine-Möller, "Precision Improvements for
 * Ray/Sphere Intersection", Ray Tracing Gems 2019, ch. 7).  The roots come
 * from q = -(b + sign(b) sqrt(disc)): t0 = c'/q, t1 = q/a, which avoids the
 * cancellation of -b + sqrt(disc) (Press et al., Numerical Recipes 5.6).
 * Everything is in double; the direction need not be unit length.
 */
#include "internal.h"

bool isect__sphere_bounds(const isect_geometry *g, uint32_t prim, float lo[3], float hi[3])
{
    const float *s = isect__sphere(g, prim);
    float r = s[3];
    if (!isfinite(s[0]) || !isfinite(s[1]) || !isfinite(s[2]) || !isfinite(r) || !(r > 0.0f))
        return false;
    for (int i = 0; i < 3; i++) {
        /* The ray/sphere test (double) accepts a ray passing within its
         * rounding error of the sphere, about 1e-16 of |org - c| + r.  An
         * ulp of s - r is no bound for that when s - r cancels to ~0 (a
         * ray grazing the sphere at 1e-20 outside the box of (0.25, 0.5, 0)
         * r 0.5 was hit by the scan and culled by the BVH), so pad by 2^-20
         * of the sphere's magnitude; the BVH's relative slab margin covers
         * far-away origins.  The pad also exceeds the rounding of s -+ r, so
         * a box side beyond +-FLT_MAX overflows to +-inf rather than
         * rounding to +-FLT_MAX: the double test hits a sphere centred at
         * FLT_MAX beyond FLT_MAX, and a box clamped there would cull those
         * hits (the BVH takes infinite boxes, as for user geometry). */
        float pad = (fabsf(s[i]) + r) * 0x1p-20f;
        lo[i] = (s[i] - r) - pad;
        hi[i] = (s[i] + r) + pad;
    }
    return true;
}

/* Both roots t0 <= t1 of the ray's quadratic, in double; false when the
 * line misses the sphere (or the radius is not > 0). */
static bool sphere_roots(const isect_ray *ray, const float s[4], double *t0_out, double *t1_out)
{
    const double r = s[3];
    if (!(r > 0.0) || !isfinite(r))
        return false;
    double f[3], d[3];
    for (int i = 0; i < 3; i++) {
        f[i] = (double)ray->org[i] - s[i];
        d[i] = ray->dir[i];
    }
    const double a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    const double b = d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
    const double c = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) - r * r;
    const double k = b / a;
    double l[3], l2 = 0.0;
    for (int i = 0; i < 3; i++) {
        l[i] = f[i] - k * d[i];
        l2 += l[i] * l[i];
    }
    const double disc = a * ((r - sqrt(l2)) * (r + sqrt(l2)));
    if (!(disc >= 0.0))
        return false;
    const double q = -(b + copysign(sqrt(disc), b));
    double t0, t1;
    if (q == 0.0) {
        /* b = 0 and disc = 0: the ray grazes the sphere at the foot point of
         * its origin, t = 0 (c = 0 too). */
        t0 = t1 = 0.0;
    } else {
        t0 = c / q;
        t1 = q / a;
    }
    if (t0 > t1) {
        double tmp = t0;
        t0 = t1;
        t1 = tmp;
    }
    *t0_out = t0;
    *t1_out = t1;
    return true;
}

bool isect__sphere_intersect(const isect_ray *ray, const float s[4], float tmin, float tmax,
                             float *t_out)
{
    double t0, t1;
    if (!sphere_roots(ray, s, &t0, &t1))
        return false;
    /* round to float first, then test the interval, so the answer is
     * consistent with the t reported */
    float f0 = (float)t0, f1 = (float)t1;
    if (f0 >= tmin && f0 <= tmax) {
        *t_out = f0;
        return true;
    }
    if (f1 >= tmin && f1 <= tmax) {
        *t_out = f1;
        return true;
    }
    return false;
}

/* Normal and (u, v) of a sphere hit from its t (see isect_hit in isect.h).
 * The float t alone cannot place the hit point on a sphere that is small
 * compared with its distance (at 1e6 an ulp of t is 0.06, more than a tenth
 * of a unit radius), so the normal comes from the double root that rounded
 * to hit->t. */
void isect__sphere_finish(const isect_geometry *g, const isect_ray *ray, isect_hit *hit)
{
    const float *s = isect__sphere(g, hit->prim_id);
    double t = hit->t, t0, t1;
    if (sphere_roots(ray, s, &t0, &t1))
        t = (float)t0 == hit->t ? t0 : (float)t1 == hit->t ? t1
            : fabs(t0 - hit->t) <= fabs(t1 - hit->t) ? t0 : t1;
    double n[3], len = 0.0;
    for (int i = 0; i < 3; i++) {
        n[i] = ((double)ray->org[i] - s[i]) + t * ray->dir[i];
        len += n[i] * n[i];
    }
    len = sqrt(len);
    if (len > 0.0)
        for (int i = 0; i < 3; i++)
            n[i] /= len;
    else
        n[0] = 0.0, n[1] = 0.0, n[2] = 1.0;
    double phi = atan2(n[1], n[0]);
    if (phi < 0.0)
        phi += 2.0 * M_PI;
    float u = (float)(phi / (2.0 * M_PI));
    hit->u = u < 1.0f ? u : 0.0f;
    hit->v = (float)(acos(n[2] < -1.0 ? -1.0 : n[2] > 1.0 ? 1.0 : n[2]) / M_PI);
    for (int i = 0; i < 3; i++)
        hit->ng[i] = (float)n[i];
}

isect_status isect_scene_add_spheres(isect_scene *s, const float *spheres, size_t count,
                                     size_t stride, unsigned flags, uint32_t *geom_id)
{
    static const char *fn = "isect_scene_add_spheres";
    if (!s || !spheres)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: NULL %s", fn, !s ? "scene" : "spheres");
    if (flags & ~(unsigned)ISECT_BUFFER_SHARED)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: unknown flags 0x%x", fn, flags);
    if (stride == 0)
        stride = 4 * sizeof(float);
    if (stride < 4 * sizeof(float) || stride % sizeof(float) != 0)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT,
                           "%s: stride %zu bytes (must be >= 16 and a multiple of 4)", fn, stride);
    if (count == 0)
        return isect__fail(ISECT_ERROR_INVALID_ARGUMENT, "%s: zero sphere count", fn);
    size_t packed, last;
    /* the byte after the last record, (count - 1) * stride + 16, must fit */
    if (!isect__mul_size(count, 4 * sizeof(float), &packed) ||
        !isect__mul_size(count - 1, stride, &last) ||
        __builtin_add_overflow(last, 4 * sizeof(float), &last))
        return isect__fail(ISECT_ERROR_OVERFLOW, "%s: buffer size overflows size_t", fn);
    isect_geometry *g;
    isect_status st = isect__scene_append(s, ISECT_GEOM_SPHERES, count, fn, &g);
    if (st != ISECT_OK)
        return st;
    if (flags & ISECT_BUFFER_SHARED) {
        g->spheres = spheres;
        g->sphere_stride = stride;
    } else {
        float *copy = isect__alloc(&s->alloc, packed);
        if (!copy) {
            s->geom_count--;
            s->prim_count -= count;
            return isect__fail(ISECT_ERROR_OUT_OF_MEMORY, "%s: out of memory copying %zu bytes", fn,
                               packed);
        }
        for (size_t i = 0; i < count; i++)
            memcpy(copy + 4 * i, (const char *)spheres + i * stride, 4 * sizeof(float));
        g->spheres = copy;
        g->sphere_stride = 4 * sizeof(float);
        g->owned_a = copy;
    }
    if (geom_id)
        *geom_id = g->id;
    return ISECT_OK;
}
