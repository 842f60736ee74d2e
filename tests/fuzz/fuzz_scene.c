/*
 * fuzz_scene.c — differential fuzzer: BVH against the reference scan.
 *
 * The input chooses a scene (up to 48 vertices and 96 triangles, copied or
 * shared, up to 16 spheres, up to 8 user boxes), a BVH leaf size, and up to
 * 64 rays; every float goes through fz_float, so grid values (shared edges,
 * coincident and axis-aligned geometry), signed zeros, denormals, 1e+-30,
 * inf and NaN are common.  The scene is committed with the scan and with the
 * BVH at every build quality (the chosen leaf size, and leaf size 1), and for
 * every ray the closest hit (every field, t bits included), the any-hit
 * answer and the batch answers must equal the scan's; any disagreement
 * aborts with the ray and both answers printed.  One more BVH is committed
 * on shared copies of the scene in another pose (the same, halved, its
 * vertices shifted by one, or fuzzed afresh), then given the scene's data
 * and refitted (isect_scene_refit), and must answer the same.
 */
#include "fuzz_common.h"

#include <isect.h>

#include <stdbool.h>

#define MAX_V 48
#define MAX_T 96
#define MAX_S 16
#define MAX_U 8
#define MAX_R 64

typedef struct fz_scene {
    float v[3 * MAX_V];
    uint32_t ix[3 * MAX_T];
    float sph[4 * MAX_S];
    float box[6 * MAX_U]; /* the box a user primitive is hit on */
    size_t nv, nt, ns, nu;
    bool shared_tris, shared_sph;
    unsigned order; /* the order of the adds */
} fz_scene;

/* user primitive: an axis-aligned box, hit in double on its surface;
 * the bounds it reports are padded, so float rounding in the BVH's box
 * test can never cut off a hit the callback reports */
static void box_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const float *b = (const float *)user + 6 * prim;
    for (int k = 0; k < 3; k++) {
        float pad_lo = fabsf(b[k]) * 0x1p-10f + 0x1p-100f;
        float pad_hi = fabsf(b[k + 3]) * 0x1p-10f + 0x1p-100f;
        lo[k] = b[k] - pad_lo;
        hi[k] = b[k + 3] + pad_hi;
    }
}

static bool box_hit(const float *b, const isect_ray *ray, float *t_out)
{
    double t0 = -INFINITY, t1 = INFINITY;
    for (int k = 0; k < 3; k++) {
        if (!(b[k] <= b[k + 3]))
            return false;
        if (ray->dir[k] == 0.0f) {
            if (ray->org[k] < b[k] || ray->org[k] > b[k + 3])
                return false;
            continue;
        }
        double a = ((double)b[k] - ray->org[k]) / ray->dir[k];
        double c = ((double)b[k + 3] - ray->org[k]) / ray->dir[k];
        if (a > c) {
            double tmp = a;
            a = c;
            c = tmp;
        }
        if (a > t0)
            t0 = a;
        if (c < t1)
            t1 = c;
    }
    if (!(t0 <= t1))
        return false;
    float f0 = (float)t0, f1 = (float)t1;
    if (f0 >= ray->tmin && f0 <= ray->tmax && isfinite(f0)) {
        *t_out = f0;
        return true;
    }
    if (f1 >= ray->tmin && f1 <= ray->tmax && isfinite(f1)) {
        *t_out = f1;
        return true;
    }
    return false;
}

static bool box_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    float t;
    if (!box_hit((const float *)user + 6 * prim, ray, &t))
        return false;
    hit->t = t;
    hit->u = (float)prim;
    hit->v = 0.5f;
    hit->ng[0] = 1.0f, hit->ng[1] = 2.0f, hit->ng[2] = 3.0f;
    return true;
}

static bool box_occluded(void *user, uint32_t prim, const isect_ray *ray)
{
    float t;
    return box_hit((const float *)user + 6 * prim, ray, &t);
}

static void decode(fz_reader *r, fz_scene *s)
{
    s->nv = fz_byte(r) % (MAX_V + 1);
    s->nt = s->nv ? fz_byte(r) % (MAX_T + 1) : 0;
    s->ns = fz_byte(r) % (MAX_S + 1);
    s->nu = fz_byte(r) % (MAX_U + 1);
    uint8_t flags = fz_byte(r);
    s->shared_tris = flags & 1;
    s->shared_sph = flags & 2;
    s->order = (flags >> 2) % 6;
    for (size_t i = 0; i < 3 * s->nv; i++)
        s->v[i] = fz_float(r);
    for (size_t i = 0; i < 3 * s->nt; i++)
        s->ix[i] = fz_byte(r) % (uint32_t)s->nv;
    for (size_t i = 0; i < 4 * s->ns; i++)
        s->sph[i] = fz_float(r);
    for (size_t i = 0; i < s->nu; i++) {
        float *b = &s->box[6 * i];
        for (int k = 0; k < 3; k++) {
            b[k] = fz_float(r);
            float ext = fabsf(fz_float(r));
            b[k + 3] = b[k] + ext;
        }
    }
}

static isect_scene *build(const fz_scene *s, isect_accel accel, isect_build_quality q, unsigned leaf)
{
    isect_scene *sc;
    if (isect_scene_create(&sc) != ISECT_OK)
        abort();
    isect_user_geometry ug = {box_bounds, box_intersect, (s->order & 1) ? box_occluded : NULL,
                              (void *)s->box};
    /* three adds in an input-chosen order: geom ids change with it */
    static const int orders[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (int k = 0; k < 3; k++) {
        isect_status st = ISECT_OK;
        switch (orders[s->order][k]) {
        case 0:
            if (s->nt)
                st = isect_scene_add_triangles(sc, s->v, s->nv, 0, s->ix, s->nt,
                                               s->shared_tris ? ISECT_BUFFER_SHARED : 0, NULL);
            break;
        case 1:
            if (s->ns)
                st = isect_scene_add_spheres(sc, s->sph, s->ns, 0, s->shared_sph ? ISECT_BUFFER_SHARED : 0,
                                             NULL);
            break;
        default:
            if (s->nu)
                st = isect_scene_add_user(sc, &ug, s->nu, NULL);
            break;
        }
        if (st != ISECT_OK) {
            fprintf(stderr, "add failed: %s\n", isect_last_error());
            abort();
        }
    }
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    o.quality = q;
    o.max_leaf_size = leaf;
    o.threads = 1;
    if (isect_scene_commit(sc, &o) != ISECT_OK) {
        fprintf(stderr, "commit failed: %s\n", isect_last_error());
        abort();
    }
    return sc;
}

static void dump_hit(const char *what, const isect_hit *h, bool occ)
{
    fprintf(stderr, "  %s: geom %u prim %u t %a u %a v %a ng (%a %a %a) occluded %d\n", what, h->geom_id,
            h->prim_id, h->t, h->u, h->v, h->ng[0], h->ng[1], h->ng[2], occ);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader r = {data, size, 0};
    static fz_scene s;
    memset(&s, 0, sizeof s);
    uint8_t leaf_sel = fz_byte(&r);
    static const unsigned leaves[8] = {0, 1, 2, 3, 4, 7, 8, 16};
    unsigned leaf = leaves[leaf_sel % 8];
    decode(&r, &s);
    size_t nr = fz_byte(&r) % (MAX_R + 1);
    static isect_ray rays[MAX_R];
    for (size_t i = 0; i < nr; i++) {
        isect_ray *q = &rays[i];
        uint8_t kind = fz_byte(&r);
        for (int k = 0; k < 3; k++)
            q->org[k] = fz_float(&r);
        for (int k = 0; k < 3; k++)
            q->dir[k] = fz_float(&r);
        /* mostly the usual [0, inf) interval, sometimes fuzzed ends */
        q->tmin = (kind & 1) ? fz_float(&r) : 0.0f;
        q->tmax = (kind & 2) ? fz_float(&r) : INFINITY;
        if ((kind & 12) == 4 && s.nt) { /* aim at a vertex or an edge point of a triangle */
            const uint32_t *t = &s.ix[3 * (fz_byte(&r) % s.nt)];
            const float *a = &s.v[3 * t[0]], *b = &s.v[3 * t[1]];
            float w = (float)(fz_byte(&r) % 5) * 0.25f;
            for (int k = 0; k < 3; k++)
                q->dir[k] = (a[k] + w * (b[k] - a[k])) - q->org[k];
        }
    }

    /* the refitted scene: built on `pose`, then given s's data */
    static fz_scene pose;
    pose = s;
    pose.shared_tris = pose.shared_sph = true;
    const uint8_t pose_kind = fz_byte(&r) % 4;
    for (size_t i = 0; i < 3 * s.nv; i++)
        pose.v[i] = pose_kind == 1 ? 0.5f * s.v[i]
                    : pose_kind == 2 ? s.v[(i + 3) % (3 * s.nv)]
                    : pose_kind == 3 ? fz_float(&r)
                                     : s.v[i];
    for (size_t i = 0; i < 4 * s.ns; i++)
        pose.sph[i] = pose_kind == 1 ? 0.5f * s.sph[i] : s.sph[i];
    for (size_t i = 0; i < 6 * s.nu; i++)
        pose.box[i] = pose_kind == 1 ? 0.5f * s.box[i] : s.box[i];
    isect_scene *refit = build(&pose, ISECT_ACCEL_BVH, (isect_build_quality)(leaf_sel / 8 % 3), leaf);
    memcpy(pose.v, s.v, sizeof s.v);
    memcpy(pose.sph, s.sph, sizeof s.sph);
    memcpy(pose.box, s.box, sizeof s.box);
    if (isect_scene_refit(refit) != ISECT_OK) {
        fprintf(stderr, "refit failed: %s\n", isect_last_error());
        abort();
    }

    isect_scene *scan = build(&s, ISECT_ACCEL_SCAN, ISECT_BUILD_DEFAULT, 0);
    enum { NB = 5 };
    isect_scene *bvh[NB] = {build(&s, ISECT_ACCEL_BVH, ISECT_BUILD_DEFAULT, leaf),
                            build(&s, ISECT_ACCEL_BVH, ISECT_BUILD_FAST, leaf),
                            build(&s, ISECT_ACCEL_BVH, ISECT_BUILD_HIGH, leaf),
                            build(&s, ISECT_ACCEL_BVH, ISECT_BUILD_DEFAULT, 1), refit};
    static const char *names[NB] = {"bvh default", "bvh fast", "bvh high", "bvh leaf 1", "bvh refit"};
    for (size_t i = 0; i < nr; i++) {
        isect_hit h0;
        bool o0;
        if (isect_intersect1(scan, &rays[i], &h0) != ISECT_OK || isect_occluded1(scan, &rays[i], &o0) != ISECT_OK)
            abort();
        /* the scan's own invariants */
        bool hit = h0.geom_id != ISECT_INVALID_ID;
        if (hit != o0 || (hit && !(isfinite(h0.t) && h0.t >= rays[i].tmin && h0.t <= rays[i].tmax)) ||
            (!hit && !(h0.t == INFINITY && h0.prim_id == ISECT_INVALID_ID))) {
            fprintf(stderr, "scan invariant broken for ray %zu\n", i);
            dump_hit("scan", &h0, o0);
            abort();
        }
        for (int b = 0; b < NB; b++) {
            isect_hit h;
            bool o;
            if (isect_intersect1(bvh[b], &rays[i], &h) != ISECT_OK || isect_occluded1(bvh[b], &rays[i], &o) != ISECT_OK)
                abort();
            if (memcmp(&h, &h0, sizeof h) != 0 || o != o0) {
                const isect_ray *q = &rays[i];
                fprintf(stderr,
                        "DISAGREEMENT (%s, leaf %u) ray %zu: org (%a %a %a) dir (%a %a %a) tmin %a tmax %a\n",
                        names[b], b == 3 ? 1u : leaf, i, q->org[0], q->org[1], q->org[2], q->dir[0], q->dir[1],
                        q->dir[2], q->tmin, q->tmax);
                dump_hit("scan", &h0, o0);
                dump_hit(names[b], &h, o);
                abort();
            }
        }
    }
    /* batches equal the single calls */
    if (nr) {
        static isect_hit hs[MAX_R], hb[MAX_R];
        static bool os[MAX_R], ob[MAX_R];
        if (isect_intersect(scan, rays, hs, nr, 1) != ISECT_OK || isect_occluded(scan, rays, os, nr, 1) != ISECT_OK)
            abort();
        for (int b = 0; b < NB; b++) {
            if (isect_intersect(bvh[b], rays, hb, nr, 1) != ISECT_OK ||
                isect_occluded(bvh[b], rays, ob, nr, 1) != ISECT_OK)
                abort();
            if (memcmp(hb, hs, nr * sizeof *hb) != 0 || memcmp(ob, os, nr * sizeof *ob) != 0) {
                fprintf(stderr, "DISAGREEMENT in a batch (%s)\n", names[b]);
                abort();
            }
        }
    }
    isect_scene_release(scan);
    for (int b = 0; b < NB; b++)
        isect_scene_release(bvh[b]);
    return 0;
}
