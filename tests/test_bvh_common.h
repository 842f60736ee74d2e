/*
 * test_bvh_common.h — helpers shared by the BVH tests (test_bvh*.c): scene
 * generators, user-geometry callbacks (spheres and boxes), ray generators,
 * and the differential check of a BVH scene against the reference scan.
 * Header-only (static functions) so every test program stays one file.
 */
#ifndef ISECT_TEST_BVH_COMMON_H
#define ISECT_TEST_BVH_COMMON_H

#include "bvh.h"
#include "internal.h"
#include "testutil.h"

#include <float.h>

/* ------------------------------------------------------ user geometry */

/* user spheres: x, y, z, r records; the test is the library's own sphere
 * test, so the answers are monotone in tmax as the contract requires */
static inline void ut_sphere_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const float *s = (const float *)user + 4 * (size_t)prim;
    for (int k = 0; k < 3; k++) {
        lo[k] = nextafterf(s[k] - s[3], -INFINITY);
        hi[k] = nextafterf(s[k] + s[3], INFINITY);
    }
}

static inline bool ut_sphere_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    const float *s = (const float *)user + 4 * (size_t)prim;
    float t;
    if (!isect__sphere_intersect(ray, s, ray->tmin, ray->tmax, &t))
        return false;
    hit->t = t;
    hit->u = 0.25f;
    hit->v = 0.75f;
    hit->ng[0] = 1.0f;
    hit->ng[1] = 2.0f;
    hit->ng[2] = 3.0f;
    return true;
}

/* user boxes: lo[3], hi[3] records, hit at the entry (or the exit from
 * inside), computed in double; the box given as bounds is the same box */
static inline void ut_box_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const float *b = (const float *)user + 6 * (size_t)prim;
    memcpy(lo, b, 3 * sizeof(float));
    memcpy(hi, b + 3, 3 * sizeof(float));
}

static inline bool ut_box_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    const float *b = (const float *)user + 6 * (size_t)prim;
    double t0 = -INFINITY, t1 = INFINITY;
    for (int k = 0; k < 3; k++) {
        double o = ray->org[k], d = ray->dir[k];
        if (d == 0.0) {
            if (o < b[k] || o > b[3 + k])
                return false;
            continue;
        }
        double a = (b[k] - o) / d, c = (b[3 + k] - o) / d;
        if (a > c) {
            double x = a;
            a = c;
            c = x;
        }
        t0 = a > t0 ? a : t0;
        t1 = c < t1 ? c : t1;
    }
    if (!(t0 <= t1))
        return false;
    float f0 = (float)t0, f1 = (float)t1, t;
    if (f0 >= ray->tmin && f0 <= ray->tmax)
        t = f0;
    else if (f1 >= ray->tmin && f1 <= ray->tmax)
        t = f1;
    else
        return false;
    hit->t = t;
    hit->u = hit->v = 0.5f;
    hit->ng[0] = 0.0f;
    hit->ng[1] = 0.0f;
    hit->ng[2] = 1.0f;
    return true;
}

static inline bool ut_box_occluded(void *user, uint32_t prim, const isect_ray *ray)
{
    isect_hit h;
    return ut_box_intersect(user, prim, ray, &h);
}

/* ------------------------------------------------------------ scenes */

/* A scene description the tests can add to any number of isect scenes. */
typedef struct tscene {
    /* triangle meshes */
    int mesh_count;
    float *verts[8];
    size_t vcount[8];
    uint32_t *idx[8];
    size_t tcount[8];
    /* spheres */
    int sphere_sets;
    float *spheres[4];
    size_t scount[4];
    /* user spheres / boxes */
    int usph_sets, ubox_sets;
    float *usph[4], *ubox[4];
    size_t uscount[4], ubcount[4];
    /* order of the add calls: 't','s','u','b' per geometry */
    char order[32];
    int ngeoms;
} tscene;

static inline void ts_free(tscene *t)
{
    for (int i = 0; i < t->mesh_count; i++) {
        free(t->verts[i]);
        free(t->idx[i]);
    }
    for (int i = 0; i < t->sphere_sets; i++)
        free(t->spheres[i]);
    for (int i = 0; i < t->usph_sets; i++)
        free(t->usph[i]);
    for (int i = 0; i < t->ubox_sets; i++)
        free(t->ubox[i]);
    memset(t, 0, sizeof *t);
}

/* Which traversal the BVH scenes committed from now on use: the binary
 * tree's own (bvh_traverse.c, ISECT_KERNEL=binary, read at commit) or the
 * default (the wide tree collapsed from it).  The caller's ISECT_KERNEL is
 * restored for the default. */
static inline void use_binary_traversal(bool binary)
{
    static bool saved = false;
    static char orig[64];
    static bool had = false;
    if (!saved) {
        const char *e = getenv("ISECT_KERNEL");
        had = e != NULL;
        if (had)
            snprintf(orig, sizeof orig, "%s", e);
        saved = true;
    }
    if (binary)
        setenv("ISECT_KERNEL", "binary", 1);
    else if (had)
        setenv("ISECT_KERNEL", orig, 1);
    else
        unsetenv("ISECT_KERNEL");
}

/* add every geometry of t to s (shared buffers) and commit with the options */
static inline isect_scene *ts_build(const tscene *t, const isect_build_options *o)
{
    isect_scene *s = NULL;
    CHECK_OK(isect_scene_create(&s));
    int mi = 0, si = 0, ui = 0, bi = 0;
    for (int g = 0; g < t->ngeoms; g++) {
        switch (t->order[g]) {
        case 't':
            CHECK_OK(isect_scene_add_triangles(s, t->verts[mi], t->vcount[mi], 0, t->idx[mi], t->tcount[mi],
                                               ISECT_BUFFER_SHARED, NULL));
            mi++;
            break;
        case 's':
            CHECK_OK(isect_scene_add_spheres(s, t->spheres[si], t->scount[si], 0, ISECT_BUFFER_SHARED, NULL));
            si++;
            break;
        case 'u': {
            isect_user_geometry ug = {ut_sphere_bounds, ut_sphere_intersect, NULL, t->usph[ui]};
            CHECK_OK(isect_scene_add_user(s, &ug, t->uscount[ui], NULL));
            ui++;
            break;
        }
        case 'b': {
            isect_user_geometry ug = {ut_box_bounds, ut_box_intersect, ut_box_occluded, t->ubox[bi]};
            CHECK_OK(isect_scene_add_user(s, &ug, t->ubcount[bi], NULL));
            bi++;
            break;
        }
        }
    }
    CHECK_OK(isect_scene_commit(s, o));
    return s;
}

static inline float *ts_add_mesh(tscene *t, size_t vcount, size_t tcount, float **verts, uint32_t **idx)
{
    int i = t->mesh_count++;
    t->verts[i] = calloc(3 * vcount, sizeof(float));
    t->idx[i] = calloc(3 * tcount, sizeof(uint32_t));
    t->vcount[i] = vcount;
    t->tcount[i] = tcount;
    t->order[t->ngeoms++] = 't';
    *verts = t->verts[i];
    *idx = t->idx[i];
    return t->verts[i];
}

/* a mesh copied from literal arrays: vcount vertices (3 floats each) and
 * tcount triangles (3 indices each) */
static inline void ts_mesh_from_arrays(tscene *t, const float *verts, size_t vcount, const uint32_t *idx,
                                       size_t tcount)
{
    float *v;
    uint32_t *ix;
    ts_add_mesh(t, vcount, tcount, &v, &ix);
    memcpy(v, verts, 3 * vcount * sizeof *v);
    memcpy(ix, idx, 3 * tcount * sizeof *ix);
}

/* triangle soup: each triangle its own 3 vertices, corners at centre c +
 * size * random offsets */
static inline void ts_soup(tscene *t, tu_rng *rng, size_t n, int dist, float scale)
{
    float *v;
    uint32_t *ix;
    ts_add_mesh(t, 3 * n, n, &v, &ix);
    float cc[3] = {0, 0, 0};
    for (size_t i = 0; i < n; i++) {
        float c[3], size;
        switch (dist) {
        case 1: /* clustered: 8 tight clusters */
            if (i % 64 == 0) {
                for (int k = 0; k < 3; k++)
                    cc[k] = tu_range(rng, -1.0f, 1.0f);
            }
            for (int k = 0; k < 3; k++)
                c[k] = cc[k] + tu_range(rng, -0.02f, 0.02f);
            size = 0.01f;
            break;
        case 2: /* long thin: slivers spanning the scene */
            for (int k = 0; k < 3; k++)
                c[k] = tu_range(rng, -1.0f, 1.0f);
            size = 0.0f;
            break;
        default: /* uniform */
            for (int k = 0; k < 3; k++)
                c[k] = tu_range(rng, -1.0f, 1.0f);
            size = 2.0f / cbrtf((float)n + 1.0f);
            break;
        }
        for (int j = 0; j < 3; j++) {
            float *p = &v[9 * i + 3 * j];
            if (dist == 2) {
                /* two corners far apart along a random axis, one close */
                int ax = (int)(tu_next(rng) % 3);
                for (int k = 0; k < 3; k++)
                    p[k] = c[k] + tu_range(rng, -0.003f, 0.003f);
                if (j == 1)
                    p[ax] += tu_range(rng, -1.5f, 1.5f);
            } else {
                for (int k = 0; k < 3; k++)
                    p[k] = c[k] + size * tu_range(rng, -0.5f, 0.5f);
            }
            for (int k = 0; k < 3; k++)
                p[k] *= scale;
        }
        ix[3 * i] = (uint32_t)(3 * i);
        ix[3 * i + 1] = (uint32_t)(3 * i + 1);
        ix[3 * i + 2] = (uint32_t)(3 * i + 2);
    }
}

/* a connected grid surface (shared edges and vertices: watertight cases),
 * a height field z = f(x, y) on [-1,1]^2 with n x n quads */
static inline void ts_grid(tscene *t, size_t n, float scale, bool flat)
{
    float *v;
    uint32_t *ix;
    ts_add_mesh(t, (n + 1) * (n + 1), 2 * n * n, &v, &ix);
    for (size_t j = 0; j <= n; j++)
        for (size_t i = 0; i <= n; i++) {
            float x = -1.0f + 2.0f * (float)i / (float)n, y = -1.0f + 2.0f * (float)j / (float)n;
            float *p = &v[3 * (j * (n + 1) + i)];
            p[0] = x * scale;
            p[1] = y * scale;
            p[2] = flat ? 0.0f : 0.3f * sinf(3.0f * x) * cosf(2.0f * y) * scale;
        }
    for (size_t j = 0; j < n; j++)
        for (size_t i = 0; i < n; i++) {
            uint32_t a = (uint32_t)(j * (n + 1) + i), b = a + 1, c = a + (uint32_t)(n + 1), d = c + 1;
            uint32_t *q = &ix[6 * (j * n + i)];
            q[0] = a, q[1] = b, q[2] = d;
            q[3] = a, q[4] = d, q[5] = c;
        }
}

static inline float *ts_spheres(tscene *t, char kind, tu_rng *rng, size_t n, int dist, float scale)
{
    float *sp = calloc(4 * n, sizeof(float));
    for (size_t i = 0; i < n; i++) {
        float *s = &sp[4 * i];
        if (dist == 1) { /* nested: concentric shells around a few centres */
            int c = (int)(i % 3);
            s[0] = 0.5f * (float)(c - 1);
            s[1] = 0.1f * (float)c;
            s[2] = 0.0f;
            s[3] = 0.05f + 0.9f * (float)(i / 3 + 1) / (float)(n / 3 + 1);
        } else {
            for (int k = 0; k < 3; k++)
                s[k] = tu_range(rng, -1.0f, 1.0f);
            s[3] = 0.5f / cbrtf((float)n + 1.0f) * tu_range(rng, 0.2f, 1.0f);
        }
        for (int k = 0; k < 4; k++)
            s[k] *= scale;
    }
    if (kind == 's') {
        t->spheres[t->sphere_sets] = sp;
        t->scount[t->sphere_sets++] = n;
    } else {
        t->usph[t->usph_sets] = sp;
        t->uscount[t->usph_sets++] = n;
    }
    t->order[t->ngeoms++] = kind;
    return sp;
}

static inline void ts_boxes(tscene *t, tu_rng *rng, size_t n, float scale)
{
    float *b = calloc(6 * n, sizeof(float));
    for (size_t i = 0; i < n; i++) {
        for (int k = 0; k < 3; k++) {
            float c = tu_range(rng, -1.0f, 1.0f), h = tu_range(rng, 0.0f, 0.3f) / cbrtf((float)n + 1.0f);
            b[6 * i + k] = (c - h) * scale;
            b[6 * i + 3 + k] = (c + h) * scale;
        }
    }
    t->ubox[t->ubox_sets] = b;
    t->ubcount[t->ubox_sets++] = n;
    t->order[t->ngeoms++] = 'b';
}

/* ------------------------------------------------------------- rays */

/* random rays: origins in the scene box (enlarged), random directions of
 * random length; a fraction with zeroed components, finite tmax, tmin > 0,
 * tmin < 0, tmin = tmax */
static inline void gen_random_rays(tu_rng *rng, const isect_scene_stats *st, isect_ray *rays, size_t n)
{
    float lo[3], hi[3];
    for (int k = 0; k < 3; k++) {
        lo[k] = st->bounds_lower[k];
        hi[k] = st->bounds_upper[k];
        if (!(lo[k] <= hi[k]) || !isfinite(lo[k]) || !isfinite(hi[k])) {
            lo[k] = -1.0f;
            hi[k] = 1.0f;
        }
        float e = 0.2f * (hi[k] - lo[k]);
        lo[k] -= e;
        hi[k] += e;
    }
    for (size_t i = 0; i < n; i++) {
        isect_ray *r = &rays[i];
        for (int k = 0; k < 3; k++)
            r->org[k] = tu_range(rng, lo[k], hi[k]);
        tu_unit_vector(rng, r->dir);
        float len = (i % 5 == 0) ? tu_range(rng, 0.01f, 100.0f) : 1.0f;
        for (int k = 0; k < 3; k++)
            r->dir[k] *= len;
        if (i % 7 == 1)
            r->dir[tu_next(rng) % 3] = 0.0f;
        if (i % 11 == 2) {
            int keep = (int)(tu_next(rng) % 3);
            for (int k = 0; k < 3; k++)
                if (k != keep)
                    r->dir[k] = (i % 2) ? -0.0f : 0.0f;
        }
        r->tmin = 0.0f;
        r->tmax = INFINITY;
        switch (i % 13) {
        case 3: r->tmax = tu_range(rng, 0.0f, 2.0f); break;
        case 5: r->tmin = tu_range(rng, 0.0f, 0.5f); break;
        case 8: r->tmin = -tu_range(rng, 0.0f, 2.0f); break;
        case 9: r->tmin = r->tmax = tu_range(rng, 0.0f, 2.0f); break;
        default: break;
        }
    }
}

/* pinhole camera rays from outside the box towards its centre */
static inline void gen_camera_rays(tu_rng *rng, const isect_scene_stats *st, isect_ray *rays, size_t n)
{
    float c[3], ext = 0.0f;
    for (int k = 0; k < 3; k++) {
        float lo = st->bounds_lower[k], hi = st->bounds_upper[k];
        if (!(lo <= hi) || !isfinite(lo) || !isfinite(hi)) {
            lo = -1.0f;
            hi = 1.0f;
        }
        c[k] = 0.5f * lo + 0.5f * hi;
        ext = fmaxf(ext, hi - lo);
    }
    if (!(ext > 0.0f))
        ext = 1.0f;
    float eye_dir[3];
    tu_unit_vector(rng, eye_dir);
    float eye[3] = {c[0] + 1.5f * ext * eye_dir[0], c[1] + 1.5f * ext * eye_dir[1], c[2] + 1.5f * ext * eye_dir[2]};
    float f[3] = {-eye_dir[0], -eye_dir[1], -eye_dir[2]};
    float up[3] = {0, 0, 1};
    if (fabsf(f[2]) > 0.9f)
        up[0] = 1, up[2] = 0;
    float rt[3] = {f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]};
    float rl = sqrtf(rt[0] * rt[0] + rt[1] * rt[1] + rt[2] * rt[2]);
    for (int k = 0; k < 3; k++)
        rt[k] /= rl;
    float u[3] = {rt[1] * f[2] - rt[2] * f[1], rt[2] * f[0] - rt[0] * f[2], rt[0] * f[1] - rt[1] * f[0]};
    size_t side = (size_t)ceil(sqrt((double)n));
    for (size_t i = 0; i < n; i++) {
        float x = ((float)(i % side) + 0.5f) / (float)side * 2.0f - 1.0f;
        float y = ((float)(i / side) + 0.5f) / (float)side * 2.0f - 1.0f;
        isect_ray *r = &rays[i];
        memcpy(r->org, eye, sizeof eye);
        for (int k = 0; k < 3; k++)
            r->dir[k] = f[k] + 0.45f * x * rt[k] + 0.45f * y * u[k];
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
}

/* ------------------------------------------------------ differential */

/* The reference answers of a ray set (from the scan). */
typedef struct answers {
    size_t n;
    isect_hit *hits;
    bool *occ;
} answers;

static inline answers answers_of(const isect_scene *s, const isect_ray *rays, size_t n)
{
    answers a = {n, malloc((n ? n : 1) * sizeof(isect_hit)), malloc((n ? n : 1) * sizeof(bool))};
    CHECK_OK(isect_intersect(s, rays, a.hits, n, 0));
    CHECK_OK(isect_occluded(s, rays, a.occ, n, 0));
    return a;
}

static inline void answers_free(answers *a)
{
    free(a->hits);
    free(a->occ);
}

static inline size_t answers_hits(const answers *a)
{
    size_t h = 0;
    for (size_t i = 0; i < a->n; i++)
        h += a->hits[i].geom_id != ISECT_INVALID_ID;
    return h;
}

/* Closest hit and any hit of every ray in `bvh` against the reference
 * answers: the hit records must be identical bytes (t, u, v, ng, ids), the
 * occlusion answers equal.  Also checks the single-ray calls on a sample. */
static inline void diff_answers(const answers *ref, const isect_scene *bvh, const isect_ray *rays, const char *what)
{
    const size_t n = ref->n;
    answers got = answers_of(bvh, rays, n);
    int reported = 0;
    for (size_t i = 0; i < n; i++) {
        const isect_hit *h0 = &ref->hits[i], *h1 = &got.hits[i];
        bool same = memcmp(h0, h1, sizeof *h0) == 0 && ref->occ[i] == got.occ[i];
        tu_checks++;
        if (!same && reported++ < 5) {
            const isect_ray *r = &rays[i];
            tu_fail(__FILE__, __LINE__,
                    "%s: ray %zu (o %a %a %a d %a %a %a [%a, %a]): scan g%u p%u t=%a u=%a v=%a occ=%d, "
                    "bvh g%u p%u t=%a u=%a v=%a occ=%d",
                    what, i, r->org[0], r->org[1], r->org[2], r->dir[0], r->dir[1], r->dir[2], r->tmin,
                    r->tmax, h0->geom_id, h0->prim_id, h0->t, h0->u, h0->v, ref->occ[i], h1->geom_id,
                    h1->prim_id, h1->t, h1->u, h1->v, got.occ[i]);
        } else if (!same) {
            tu_failures++;
        }
    }
    /* the single-ray calls route the same way as the batch */
    for (size_t i = 0; i < n; i += 97) {
        isect_hit h;
        bool oc;
        CHECK_OK(isect_intersect1(bvh, &rays[i], &h));
        CHECK_OK(isect_occluded1(bvh, &rays[i], &oc));
        CHECK(memcmp(&h, &got.hits[i], sizeof h) == 0 && oc == got.occ[i]);
    }
    answers_free(&got);
}

static inline void check_valid(const isect_scene *s, const char *what)
{
    char msg[256];
    isect_status st = isect__bvh_validate(s, msg, sizeof msg);
    CHECK_MSG(st == ISECT_OK, "%s: validator: %s", what, msg);
}

static inline isect_build_options bvh_opts(isect_build_quality q, unsigned leaf, unsigned threads)
{
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_BVH;
    o.quality = q;
    o.max_leaf_size = leaf;
    o.threads = threads;
    return o;
}

static inline isect_build_options scan_opts(void)
{
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = ISECT_ACCEL_SCAN;
    return o;
}

/* the reference scan's answers to rays on scene t */
static inline answers scan_answers(const tscene *t, const isect_ray *rays, size_t n)
{
    isect_build_options so = scan_opts();
    isect_scene *ref = ts_build(t, &so);
    answers a = answers_of(ref, rays, n);
    isect_scene_release(ref);
    return a;
}

#endif
