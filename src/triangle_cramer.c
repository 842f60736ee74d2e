/*
 * triangle_cramer.c — the textbook ray/triangle test, kept as an
 * independent second implementation for the tests: solve
 *     o + t d = a + beta (b - a) + gamma (c - a)
 * i.e. the 3x3 system [b-a | c-a | -d] (beta, gamma, t)^T = o - a by
 * Cramer's rule (Shirley & Marschner, "Fundamentals of Computer Graphics",
 * section 4.4.2), in double precision.  It is not watertight: on a shared
 * edge rounding can reject both neighbours.
 */
#include "internal.h"

static double det3(const double c0[3], const double c1[3], const double c2[3])
{
    return c0[0] * (c1[1] * c2[2] - c2[1] * c1[2]) - c1[0] * (c0[1] * c2[2] - c2[1] * c0[2]) +
           c2[0] * (c0[1] * c1[2] - c1[1] * c0[2]);
}

bool isect__triangle_cramer(const isect_ray *ray, const float a[3], const float b[3],
                            const float c[3], float tmin, float tmax, float *t_out, float *u_out,
                            float *v_out)
{
    double e1[3], e2[3], nd[3], rhs[3];
    for (int i = 0; i < 3; i++) {
        e1[i] = (double)b[i] - a[i];
        e2[i] = (double)c[i] - a[i];
        nd[i] = -(double)ray->dir[i];
        rhs[i] = (double)ray->org[i] - a[i];
    }
    double m = det3(e1, e2, nd);
    if (m == 0.0 || !isfinite(m))
        return false;
    double beta = det3(rhs, e2, nd) / m;
    double gamma = det3(e1, rhs, nd) / m;
    double t = det3(e1, e2, rhs) / m;
    if (!(beta >= 0.0 && gamma >= 0.0 && beta + gamma <= 1.0))
        return false;
    if (!(t >= tmin && t <= tmax))
        return false;
    *t_out = (float)t;
    *u_out = (float)beta;
    *v_out = (float)gamma;
    return true;
}
