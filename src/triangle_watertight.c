/*
 * triangle_watertight.c — the production ray/triangle test: Woop, Benthin,
 * Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013.
 *
 * The ray is made the +z axis by a permutation and a shear (isect_ray_prep);
 * the triangle's corners are transformed the same way and the three 2-D edge
 * functions U, V, W are evaluated at the origin.  The corners are taken
 * relative to the origin negated, origin - corner (the paper has corner -
 * origin), and the depths scaled by -Sz: the edge functions, products of
 * two such coordinates, and the depths are the paper's (up to the sign of
 * a zero), and the SIMD kernels subtract each corner row from a register
 * as a memory operand, one instruction instead of a load and a
 * subtraction (wide_simd.inc).  Edges shared by two
 * triangles give exactly the same edge-function value (with opposite sign) in
 * both, so a ray through a shared edge or vertex can never slip between them.
 * When an edge function is exactly 0 it is recomputed in double (products of
 * floats are exact there), as the paper prescribes.  When a float step
 * underflows (T or det below FLT_MIN) or overflows (an edge function, det
 * or T infinite or NaN: coordinates
 * relative to the origin beyond about 1e12, since T is cubic in them, or a
 * direction so short that 1/d[kz] is huge), the whole test is redone in
 * double (watertight_double); in float the ray missed such triangles.
 *
 * Every traversal kernel (scalar and SIMD) must perform these float
 * operations in this order, without FMA contraction (the build uses
 * -ffp-contract=off), to return the same bits.
 */
#include "internal.h"

#include <float.h>

bool isect__prepare_ray(const isect_ray *ray, isect_ray_prep *p)
{
    const float *o = ray->org, *d = ray->dir;
    for (int i = 0; i < 3; i++)
        if (!isfinite(o[i]) || !isfinite(d[i]))
            return false;
    if (isnan(ray->tmin) || isnan(ray->tmax) || !(ray->tmin <= ray->tmax))
        return false;
    int kx, ky, kz;
    isect__ray_axes(fabsf(d[0]), fabsf(d[1]), fabsf(d[2]), &kx, &ky, &kz);
    if (d[kz] == 0.0f)
        return false; /* zero direction */
    /* A hit always has a finite t.  Clamping the interval to the finite
     * floats makes every test (triangle, sphere, user, any kernel) reject a
     * t that overflowed to infinity (a denormal direction, a far hit); an
     * interval holding no finite float can never hit. */
    if (ray->tmin == INFINITY || ray->tmax == -INFINITY)
        return false;
    p->ray = *ray;
    p->ray.tmin = isect__maxf(ray->tmin, -FLT_MAX);
    p->ray.tmax = isect__minf(ray->tmax, FLT_MAX);
    p->kz = kz;
    p->kx = kx;
    p->ky = ky;
    p->Sx = d[p->kx] / d[kz];
    p->Sy = d[p->ky] / d[kz];
    p->Sz = 1.0f / d[kz];
    return true;
}

/*
 * The test in double, for the triangles whose float test overflowed: the
 * same steps from the float corners and origin, with the float shear Sx, Sy
 * (so the edge functions are those of the float test, exactly computed)
 * and 1/d[kz] in double (finite where the float one overflows).  Double
 * does not overflow here: |coordinates| <= 2 FLT_MAX, |1/d| <= 2^149.
 */
static bool watertight_double(const isect_ray_prep *r, const float a[3], const float b[3], const float c[3],
                              float tmin, float tmax, float *t_out, float *u_out, float *v_out)
{
    const float *o = r->ray.org;
    const int kx = r->kx, ky = r->ky, kz = r->kz;
    double A[3], B[3], C[3];
    for (int i = 0; i < 3; i++) {
        A[i] = (double)o[i] - (double)a[i];
        B[i] = (double)o[i] - (double)b[i];
        C[i] = (double)o[i] - (double)c[i];
    }
    /* the depth scale negated, as in the float test */
    const double Sx = r->Sx, Sy = r->Sy, Sz = -1.0 / (double)r->ray.dir[kz];
    const double Ax = A[kx] - Sx * A[kz], Ay = A[ky] - Sy * A[kz];
    const double Bx = B[kx] - Sx * B[kz], By = B[ky] - Sy * B[kz];
    const double Cx = C[kx] - Sx * C[kz], Cy = C[ky] - Sy * C[kz];
    const double U = Cx * By - Cy * Bx, V = Ax * Cy - Ay * Cx, W = Bx * Ay - By * Ax;
    if ((U < 0.0 || V < 0.0 || W < 0.0) && (U > 0.0 || V > 0.0 || W > 0.0))
        return false;
    const double det = U + V + W;
    if (!(det != 0.0) || !isfinite(det))
        return false; /* degenerate, or NaN corners */
    const double T = U * (Sz * A[kz]) + V * (Sz * B[kz]) + W * (Sz * C[kz]);
    const float t = (float)(T / det); /* beyond FLT_MAX: inf, which tmax (finite) rejects */
    if (!(t >= tmin && t <= tmax))
        return false;
    *t_out = t;
    *u_out = (float)(V / det);
    *v_out = (float)(W / det);
    return true;
}

bool isect__triangle_watertight(const isect_ray_prep *r, const float a[3], const float b[3],
                                const float c[3], float tmin, float tmax, float *t_out,
                                float *u_out, float *v_out)
{
    const float *o = r->ray.org;
    const int kx = r->kx, ky = r->ky, kz = r->kz;
    /* corners relative to the ray origin, negated (see the file comment) */
    const float A[3] = {o[0] - a[0], o[1] - a[1], o[2] - a[2]};
    const float B[3] = {o[0] - b[0], o[1] - b[1], o[2] - b[2]};
    const float C[3] = {o[0] - c[0], o[1] - c[1], o[2] - c[2]};
    /* shear and scale into the ray's space */
    const float Ax = A[kx] - r->Sx * A[kz], Ay = A[ky] - r->Sy * A[kz];
    const float Bx = B[kx] - r->Sx * B[kz], By = B[ky] - r->Sy * B[kz];
    const float Cx = C[kx] - r->Sx * C[kz], Cy = C[ky] - r->Sy * C[kz];
    /* scaled barycentrics: the 2-D edge functions */
    float U = Cx * By - Cy * Bx;
    float V = Ax * Cy - Ay * Cx;
    float W = Bx * Ay - By * Ax;
    if (!isfinite(U) || !isfinite(V) || !isfinite(W))
        return watertight_double(r, a, b, c, tmin, tmax, t_out, u_out, v_out);
    if (U == 0.0f || V == 0.0f || W == 0.0f) {
        U = (float)((double)Cx * (double)By - (double)Cy * (double)Bx);
        V = (float)((double)Ax * (double)Cy - (double)Ay * (double)Cx);
        W = (float)((double)Bx * (double)Ay - (double)By * (double)Ax);
    }
    /* both sides count: the signs must agree (zeros allowed: edges hit) */
    if ((U < 0.0f || V < 0.0f || W < 0.0f) && (U > 0.0f || V > 0.0f || W > 0.0f))
        return false;
    const float det = U + V + W;
    if (det == 0.0f)
        return false; /* degenerate in the ray's view (zero area, edge-on) */
    const float neg_Sz = -r->Sz; /* the depths of the negated corners: Sz * (corner - origin) */
    const float Az = neg_Sz * A[kz], Bz = neg_Sz * B[kz], Cz = neg_Sz * C[kz];
    const float T = U * Az + V * Bz + W * Cz;
    /* and when T or det is below the normal floats: T = U Az + V Bz + W Cz
     * underflows with a tiny shear Sz (a direction of 1e35) or a ray
     * through a vertex (fuzz_rays: T = -1.4e-48 became 0, a hit at t = 0
     * where the true t was 2.5e-35, so the scan kept that triangle over a
     * sphere at 5.6e-37 that the BVH found first), and 1 / det overflows
     * for a subnormal det (the comparisons are ordered: NaN goes on, as
     * before, to fail the t test) */
    if (!isfinite(T) || !isfinite(det) || fabsf(T) < FLT_MIN || fabsf(det) < FLT_MIN)
        return watertight_double(r, a, b, c, tmin, tmax, t_out, u_out, v_out);
    const float rcp = 1.0f / det;
    const float t = T * rcp;
    if (!(t >= tmin && t <= tmax))
        return false;
    *t_out = t;
    *u_out = V * rcp;
    *v_out = W * rcp;
    return true;
}
