/*
 * bvh_clip.c — the conservative clipping of a triangle reference at a
 * spatial split plane, shared by the spatial-split builders (bvh_sbvh.c for
 * HIGH, bvh_spatial.c for the top of DEFAULT's binned builder).
 *
 * Why the clipped boxes are conservative.  The traversal finds a triangle
 * hit when the ray passes through a leaf box holding the triangle near the
 * hit point; for unsplit references scene.c pads every triangle's box by
 * pad = 2^-21 * m (m the largest |coordinate| of its corners), because the
 * watertight test can report a hit point p up to a few ulps of m off the
 * exact triangle T.  Call B0 that padded box.  Each reference r of T stands
 * for the part of T in a region R(r), an intersection of closed half-spaces
 * (the whole space at the root); a spatial split at x_a = s replaces r by
 * r_left with R(r) ∩ {x_a <= s} and r_right with R(r) ∩ {x_a >= s}, which
 * together still cover T ∩ R(r); a reference moved whole to one side
 * (object split, unsplitting, or a side with nothing of T) keeps its region
 * and box.  So the regions of T's references always cover T.  Invariant:
 *     box(r) ⊇ (bounds(T ∩ R(r)) ⊕ pad) ∩ B0,
 * where ⊕ pad grows a box by pad on every side.  At the root box(r) = B0.
 * At a cut, the child's box is computed as
 *     round_out(bounds(T ∩ H) ⊕ pad) ∩ box(r),  H the child's half-space,
 * where bounds(T ∩ H) is the box of the clipped polygon's vertices (the
 * corners of T inside H and the points where T's edges cross the plane),
 * computed in double.  The corners are exact; a crossing point carries an
 * error of a few double ulps of m, far below pad (2^-21 m), so the padded
 * double box contains the exact bounds(T ∩ H) ⊕ (pad - that error), and
 * rounding each bound outward to float (nextafterf when the conversion went
 * inward) only enlarges it.  With the invariant for r, box(r) ⊇
 * (bounds(T ∩ R(r) ∩ H) ⊕ pad) ∩ B0, and the intersection of the two is
 * what the invariant asks of the child.  The child's box never exceeds its
 * parent reference's box, hence never B0.  Consequence: any point p within
 * pad of a point q of T (per axis) and inside B0 — every hit point the
 * unsplit tree is built to contain — lies in box(r) for the reference r
 * whose region holds q, so the ray meets a leaf holding T where the unsplit
 * tree's leaf would have been met.  A triangle lying in the split plane is
 * inside both closed half-spaces, so both sides get a (non-empty)
 * reference: it is never lost.  An empty computed side means the exact
 * T ∩ R(r) ∩ H is empty too (the computed box contains it), so the other
 * side alone covers the part.  Which references go where is decided from
 * binned (approximate) quantities, but that only affects quality: every
 * placement keeps the invariant.
 */
#include "bvh_build.h"

static inline double cmin(double a, double b) { return a < b ? a : b; }
static inline double cmax(double a, double b) { return a > b ? a : b; }

void isect__ref_corners(const isect_scene *s, const isect_prim_ref *r, double v[3][3])
{
    const isect_geometry *g = &s->geoms[r->geom_id];
    const uint32_t *ix = isect__triangle(g, r->prim_id);
    for (int k = 0; k < 3; k++) {
        const float *p = isect__vertex(g, ix[k]);
        for (int a = 0; a < 3; a++)
            v[k][a] = p[a];
    }
}


/* The box of triangle v clipped to the slab lo_s <= x_axis <= hi_s (either
 * end may be infinite), grown by the padding and rounded outward to float,
 * then intersected with `within` (the reference's box).  The clipped
 * polygon's vertices are the corners inside the slab and the points where
 * an edge crosses one of the slab's planes (what Sutherland-Hodgman
 * clipping against the two planes produces); their box is the clipped
 * polygon's box.  false when the result is empty.  See the file comment for
 * why the box is conservative. */
bool isect__clip_box(const double v[3][3], int axis, double lo_s, double hi_s, const bbox *within, bbox *out)
{
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    bool any = false;
    double m = 0.0;
    for (int k = 0; k < 3; k++) {
        for (int a = 0; a < 3; a++)
            m = cmax(m, fabs(v[k][a]));
        double x = v[k][axis];
        if (x >= lo_s && x <= hi_s) {
            any = true;
            for (int a = 0; a < 3; a++) {
                lo[a] = cmin(lo[a], v[k][a]);
                hi[a] = cmax(hi[a], v[k][a]);
            }
        }
    }
    const double planes[2] = {lo_s, hi_s};
    for (int e = 0; e < 3; e++) {
        const double *p = v[e], *q = v[(e + 1) % 3];
        for (int j = 0; j < 2; j++) {
            double s = planes[j];
            if (!isfinite(s))
                continue;
            if (!((p[axis] < s && q[axis] > s) || (p[axis] > s && q[axis] < s)))
                continue; /* corners on the plane are counted above */
            double t = (s - p[axis]) / (q[axis] - p[axis]);
            any = true;
            for (int a = 0; a < 3; a++) {
                double x = a == axis ? s : p[a] + t * (q[a] - p[a]);
                lo[a] = cmin(lo[a], x);
                hi[a] = cmax(hi[a], x);
            }
        }
    }
    if (!any)
        return false;
    const double pad = m * 0x1p-21;
    for (int a = 0; a < 3; a++) {
        float l = isect__float_down(lo[a] - pad), h = isect__float_up(hi[a] + pad);
        out->lo[a] = l > within->lo[a] ? l : within->lo[a];
        out->hi[a] = h < within->hi[a] ? h : within->hi[a];
        if (!(out->lo[a] <= out->hi[a]))
            return false;
    }
    return true;
}


int isect__cut_reference(const isect_scene *s, const isect_prim_ref *x, const isect_cut_plane *p, bbox *cl, bbox *cr)
{
    double v[3][3];
    bbox xb;
    isect__ref_corners(s, x, v);
    memcpy(xb.lo, x->lo, sizeof xb.lo);
    memcpy(xb.hi, x->hi, sizeof xb.hi);
    const bool hl = isect__clip_box(v, p->axis, -INFINITY, p->s, &xb, cl);
    const bool hr = isect__clip_box(v, p->axis, p->s, INFINITY, &xb, cr);
    if (!hl && !hr)
        return -1; /* cannot happen (the box holds the triangle); keep it whole */
    if (!hr)
        return -2;
    if (!hl)
        return 2;
    /* unsplitting: whole to one side if that costs less */
    bbox ul = p->lb, ur = p->rb;
    box_union(&ul, &xb);
    box_union(&ur, &xb);
    const double c_split = p->al * p->nl + p->ar * p->nr;
    const double c_left = box_area(&ul) * p->nl + p->ar * (p->nr - 1.0);
    const double c_right = p->al * (p->nl - 1.0) + box_area(&ur) * p->nr;
    if (c_left < c_split && c_left <= c_right)
        return -1;
    if (c_right < c_split)
        return 1;
    return 0;
}
