/*
 * test_edge_cases.c — numeric edge cases, each traced through the reference
 * scan and through the BVH at every build quality (and leaf sizes 1 and the
 * default), asserting that all of them return the same bits and the result
 * isect.h documents:
 *   rays with NaN or infinite components, zero and denormal directions,
 *   tmin > tmax and tmin = tmax, axis-parallel rays (the slab test's 0 * inf),
 *   origins exactly on a surface, coordinates at 1e+-30, grazing rays at
 *   shared edges of closed meshes (no leak), spheres of radius 0 and 1e30,
 *   and a million coincident triangles (bounded build time).
 */
#define _POSIX_C_SOURCE 200809L
#include "internal.h"
#include "testutil.h"

#include <float.h>
#include <time.h>

/* ------------------------------------------------------------ scene sets */

#define NSETS 5
typedef struct scene_set {
    isect_scene *s[NSETS]; /* [0] is the scan */
} scene_set;

typedef void (*fill_fn)(isect_scene *s, void *ctx);

static const char *set_name[NSETS] = {"scan", "bvh-default", "bvh-fast", "bvh-high", "bvh-leaf1"};

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void build_set(scene_set *ss, fill_fn fill, void *ctx)
{
    for (int i = 0; i < NSETS; i++) {
        ss->s[i] = NULL;
        CHECK_OK(isect_scene_create(&ss->s[i]));
        if (!ss->s[i])
            continue;
        fill(ss->s[i], ctx);
        isect_build_options o;
        isect_build_options_init(&o);
        o.accel = i == 0 ? ISECT_ACCEL_SCAN : ISECT_ACCEL_BVH;
        o.quality = i == 2 ? ISECT_BUILD_FAST : i == 3 ? ISECT_BUILD_HIGH : ISECT_BUILD_DEFAULT;
        o.max_leaf_size = i == 4 ? 1 : 0;
        CHECK_OK(isect_scene_commit(ss->s[i], &o));
    }
}

static void release_set(scene_set *ss)
{
    for (int i = 0; i < NSETS; i++)
        isect_scene_release(ss->s[i]);
}

static bool same_hit(const isect_hit *a, const isect_hit *b) { return memcmp(a, b, sizeof *a) == 0; }

/* Trace one ray through every scene of the set (single and batch calls),
 * check they all agree bit for bit, return the scan's answer. */
static void trace(const scene_set *ss, const isect_ray *ray, isect_hit *hit, bool *occ, int line)
{
    isect_hit h0;
    bool o0 = false;
    for (int i = 0; i < NSETS; i++) {
        isect_hit h, hb;
        bool o, ob;
        CHECK_OK(isect_intersect1(ss->s[i], ray, &h));
        CHECK_OK(isect_occluded1(ss->s[i], ray, &o));
        CHECK_OK(isect_intersect(ss->s[i], ray, &hb, 1, 1));
        CHECK_OK(isect_occluded(ss->s[i], ray, &ob, 1, 1));
        CHECK_MSG(same_hit(&h, &hb) && o == ob, "line %d: %s: batch differs from single", line,
                  set_name[i]);
        /* a hit is reported by both queries or by neither */
        CHECK_MSG(o == (h.geom_id != ISECT_INVALID_ID), "line %d: %s: occluded %d, hit geom %u t %g",
                  line, set_name[i], o, h.geom_id, h.t);
        CHECK_MSG(h.geom_id == ISECT_INVALID_ID ? h.t == INFINITY : isfinite(h.t),
                  "line %d: %s: hit geom %u with t %g", line, set_name[i], h.geom_id, h.t);
        if (i == 0) {
            h0 = h;
            o0 = o;
        } else {
            CHECK_MSG(same_hit(&h, &h0) && o == o0,
                      "line %d: %s disagrees with the scan: geom %u prim %u t %a occ %d vs geom %u "
                      "prim %u t %a occ %d",
                      line, set_name[i], h.geom_id, h.prim_id, h.t, o, h0.geom_id, h0.prim_id, h0.t, o0);
        }
    }
    if (hit)
        *hit = h0;
    if (occ)
        *occ = o0;
}
#define TRACE(ss, ray, hit, occ) trace(ss, ray, hit, occ, __LINE__)

static void check_miss_record(const isect_hit *h, int line)
{
    isect_hit m;
    isect__set_miss(&m);
    CHECK_MSG(same_hit(h, &m), "line %d: not the exact miss record (t %g geom %u)", line, h->t,
              h->geom_id);
}

static isect_ray mkray(float ox, float oy, float oz, float dx, float dy, float dz, float tmin, float tmax)
{
    isect_ray r = {{ox, oy, oz}, tmin, {dx, dy, dz}, tmax};
    return r;
}

/* ------------------------------------------------------- the basic scene */

/* a quad (two triangles) on z = 5, x, y in [-1, 1]; spheres at z = -10 and
 * x = 10; a user box primitive at y = 10 */
static const float quad_v[12] = {-1, -1, 5, 1, -1, 5, 1, 1, 5, -1, 1, 5};
static const uint32_t quad_i[6] = {0, 1, 2, 0, 2, 3};
static const float basic_spheres[8] = {0, 0, -10, 1, 10, 0, 0, 2};

static void box_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const float *b = (const float *)user + 6 * prim;
    memcpy(lo, b, 3 * sizeof(float));
    memcpy(hi, b + 3, 3 * sizeof(float));
}

/* slab test against an axis-aligned box, in double; the entry t (or the
 * exit t when the origin is inside) */
static bool box_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    const float *b = (const float *)user + 6 * prim;
    double t0 = -INFINITY, t1 = INFINITY;
    for (int k = 0; k < 3; k++) {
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
        t0 = a > t0 ? a : t0;
        t1 = c < t1 ? c : t1;
    }
    if (t0 > t1)
        return false;
    float t = (float)t0 >= ray->tmin ? (float)t0 : (float)t1;
    if (!(t >= ray->tmin && t <= ray->tmax))
        return false;
    hit->t = t;
    hit->u = hit->v = 0.0f;
    hit->ng[0] = 0.0f, hit->ng[1] = 0.0f, hit->ng[2] = 1.0f;
    return true;
}

static float user_boxes[6] = {-1, 9, -1, 1, 11, 1};

static void fill_basic(isect_scene *s, void *ctx)
{
    (void)ctx;
    CHECK_OK(isect_scene_add_triangles(s, quad_v, 4, 0, quad_i, 2, 0, NULL));
    CHECK_OK(isect_scene_add_spheres(s, basic_spheres, 2, 0, 0, NULL));
    isect_user_geometry ug = {box_bounds, box_intersect, NULL, user_boxes};
    CHECK_OK(isect_scene_add_user(s, &ug, 1, NULL));
}

static void test_invalid_rays(void)
{
    scene_set ss;
    build_set(&ss, fill_basic, NULL);
    const float bad[] = {NAN, -NAN, INFINITY, -INFINITY};
    const isect_ray good = mkray(0.25f, 0.5f, 0, 0, 0, 1, 0, INFINITY); /* hits the quad */
    isect_hit h;
    bool o;
    TRACE(&ss, &good, &h, &o);
    CHECK(h.geom_id == 0 && o);
    CHECK_FEQ(h.t, 5.0f);
    for (int c = 0; c < 8; c++) {
        for (int b = 0; b < 4; b++) {
            isect_ray r = good;
            float *f = (float *)&r;
            f[c] = bad[b];
            TRACE(&ss, &r, &h, &o);
            /* infinite tmax and -inf tmin are legal; everything else misses */
            bool legal = (c == 7 && bad[b] == INFINITY) || (c == 3 && bad[b] == -INFINITY);
            if (legal) {
                CHECK(h.geom_id != ISECT_INVALID_ID && o);
            } else {
                check_miss_record(&h, __LINE__);
                CHECK(!o);
            }
        }
    }
    /* zero directions, signed zeros included */
    const float z[2] = {0.0f, -0.0f};
    for (int m = 0; m < 8; m++) {
        isect_ray r = mkray(0.25f, 0.5f, 0, z[m & 1], z[(m >> 1) & 1], z[(m >> 2) & 1], 0, INFINITY);
        TRACE(&ss, &r, &h, &o);
        check_miss_record(&h, __LINE__);
        CHECK(!o);
    }
    /* tmin > tmax, and intervals holding no finite float */
    const float iv[][2] = {{1, 0},         {6, 5},       {INFINITY, INFINITY}, {-INFINITY, -INFINITY},
                           {INFINITY, 0},  {0, -1e-30f}, {FLT_MAX, -FLT_MAX}};
    for (size_t i = 0; i < sizeof iv / sizeof *iv; i++) {
        isect_ray r = good;
        r.tmin = iv[i][0], r.tmax = iv[i][1];
        TRACE(&ss, &r, &h, &o);
        check_miss_record(&h, __LINE__);
        CHECK(!o);
    }
    /* tmin = -inf: the whole line; the closest hit is the most negative t
     * (the far side of the sphere at z = -10 behind the origin: t = -11) */
    isect_ray r = good;
    r.org[0] = 0.0f, r.org[1] = 0.0f;
    r.tmin = -INFINITY;
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 1 && h.prim_id == 0 && o);
    CHECK_FEQ(h.t, -11.0f);

    /* tmin = tmax: both ends are included */
    r = good;
    TRACE(&ss, &r, &h, NULL);
    float t = h.t;
    for (int kind = 0; kind < 3; kind++) {
        isect_ray q = kind == 0 ? good : kind == 1 ? mkray(0, 0, 0, 0, 0, -1, 0, INFINITY)
                                                   : mkray(0, 10, 0, 0, 1, 0, 0, INFINITY);
        TRACE(&ss, &q, &h, NULL);
        CHECK(h.geom_id == (uint32_t)kind);
        t = h.t;
        q.tmin = q.tmax = t;
        isect_hit h2;
        TRACE(&ss, &q, &h2, &o);
        CHECK(same_hit(&h, &h2) && o);
        q.tmin = q.tmax = nextafterf(t, INFINITY);
        TRACE(&ss, &q, &h2, &o);
        CHECK(h2.geom_id == ISECT_INVALID_ID || h2.t > t);
        q.tmin = q.tmax = nextafterf(t, -INFINITY);
        TRACE(&ss, &q, &h2, &o);
        CHECK(h2.geom_id == ISECT_INVALID_ID || h2.t < t);
    }
    release_set(&ss);
}

/* Denormal and tiny directions.  t is in units of dir, so t = distance/|dir|
 * overflows float for a denormal dir: documented as no hit.  A small normal
 * direction still hits, at a huge t. */
static void test_denormal_directions(void)
{
    scene_set ss;
    build_set(&ss, fill_basic, NULL);
    isect_hit h;
    bool o;
    const float den[] = {FLT_TRUE_MIN, 1e-40f, 1e-39f, FLT_MIN * 0.5f};
    for (size_t i = 0; i < sizeof den / sizeof *den; i++) {
        isect_ray r = mkray(0.25f, 0.5f, 0, 0, 0, den[i], 0, INFINITY);
        TRACE(&ss, &r, &h, &o);
        check_miss_record(&h, __LINE__);
        /* every component denormal */
        r = mkray(0.25f, 0.5f, 0, den[i] * 0.0f, FLT_TRUE_MIN, den[i], 0, INFINITY);
        TRACE(&ss, &r, &h, &o);
        check_miss_record(&h, __LINE__);
        /* a denormal component beside a normal one is just a direction */
        r = mkray(0.25f, 0.5f, 0, den[i], -den[i], 1, 0, INFINITY);
        TRACE(&ss, &r, &h, &o);
        CHECK(h.geom_id == 0 && o);
        CHECK_NEAR(h.t, 5.0, 1e-6);
    }
    /* small but normal: t = 5e30 is a finite float */
    isect_ray r = mkray(0.25f, 0.5f, 0, 0, 0, 1e-30f, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 0 && o);
    CHECK_NEAR(h.t, 5e30, 5e30 * 1e-6);
    /* the same ray towards the sphere at z = -10 (double math there) */
    r.dir[2] = -1e-30f;
    r.org[0] = r.org[1] = 0.0f;
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 1 && o);
    CHECK_NEAR(h.t, 9e30, 9e30 * 1e-6);
    r.dir[2] = -1e-40f;
    TRACE(&ss, &r, &h, &o);
    check_miss_record(&h, __LINE__);
    release_set(&ss);
}

/* ------------------------------------------------- axis-parallel rays */

/* a 4x4 grid of unit quads on each of the planes z = 3, x = 3, y = 3 (and
 * the opposite ones at -3), cell corners on integer coordinates */
static void fill_grid_box(isect_scene *s, void *ctx)
{
    (void)ctx;
    static float v[6 * 25 * 3];
    static uint32_t ix[6 * 32 * 3];
    size_t nv = 0, nt = 0;
    for (int face = 0; face < 6; face++) {
        int axis = face % 3;
        float c = face < 3 ? 3.0f : -3.0f;
        size_t base = nv;
        for (int a = 0; a <= 4; a++)
            for (int b = 0; b <= 4; b++) {
                float p[3];
                p[axis] = c;
                p[(axis + 1) % 3] = (float)(a - 2);
                p[(axis + 2) % 3] = (float)(b - 2);
                memcpy(&v[3 * nv++], p, sizeof p);
            }
        for (int a = 0; a < 4; a++)
            for (int b = 0; b < 4; b++) {
                uint32_t i00 = (uint32_t)(base + a * 5 + b), i10 = i00 + 5, i01 = i00 + 1, i11 = i00 + 6;
                uint32_t t[6] = {i00, i10, i11, i00, i11, i01};
                memcpy(&ix[3 * nt], t, sizeof t);
                nt += 2;
            }
    }
    CHECK_OK(isect_scene_add_triangles(s, v, nv, 0, ix, nt, 0, NULL));
}

static void test_axis_parallel(void)
{
    scene_set ss;
    build_set(&ss, fill_grid_box, NULL);
    const float zs[2] = {0.0f, -0.0f};
    /* origins on grid lines (cell edges and box planes of the BVH nodes):
     * x, y in {-2, -1.5, ..., 2}; directions along each axis, both ways,
     * with +0 and -0 in the other components */
    long hits = 0, rays = 0;
    for (int axis = 0; axis < 3; axis++)
        for (int sgn = 0; sgn < 2; sgn++)
            for (int zi = 0; zi < 2; zi++)
                for (int a = 0; a <= 8; a++)
                    for (int b = 0; b <= 8; b++) {
                        isect_ray r;
                        r.org[axis] = 0.0f;
                        r.org[(axis + 1) % 3] = -2.0f + 0.5f * (float)a;
                        r.org[(axis + 2) % 3] = -2.0f + 0.5f * (float)b;
                        r.dir[0] = r.dir[1] = r.dir[2] = zs[zi];
                        r.dir[axis] = sgn ? -1.0f : 1.0f;
                        r.tmin = 0.0f;
                        r.tmax = INFINITY;
                        isect_hit h;
                        bool o;
                        TRACE(&ss, &r, &h, &o);
                        rays++;
                        /* the face at +-3 along the axis covers [-2, 2]^2, edges included */
                        CHECK_MSG(h.geom_id == 0 && h.t == 3.0f, "axis %d sign %d org (%g %g %g): t %g",
                                  axis, sgn, r.org[0], r.org[1], r.org[2], h.t);
                        hits += h.geom_id == 0;
                        /* the same ray from a box plane of the scene itself:
                         * the origin on the far face, going outwards */
                        r.org[axis] = sgn ? -3.0f : 3.0f;
                        TRACE(&ss, &r, &h, &o);
                        CHECK(h.geom_id == 0 && h.t == 0.0f);
                        /* and running inside a face's plane (edge-on): U+V+W = 0 */
                        r.org[axis] = 0.0f;
                        r.org[(axis + 1) % 3] = 3.0f;
                        TRACE(&ss, &r, &h, &o);
                    }
    printf("axis-parallel: %ld of %ld rays hit the box at t = 3\n", hits, rays);
    release_set(&ss);
}

/* --------------------------------------------- origins on a surface */

static void test_origin_on_surface(void)
{
    scene_set ss;
    build_set(&ss, fill_basic, NULL);
    isect_hit h;
    bool o;
    /* on the quad's plane z = 5 inside it, leaving either way: t = 0 */
    for (int sgn = -1; sgn <= 1; sgn += 2) {
        isect_ray r = mkray(0.3f, -0.2f, 5, 0.1f, 0.2f, (float)sgn, 0, INFINITY);
        TRACE(&ss, &r, &h, &o);
        CHECK(h.geom_id == 0 && h.t == 0.0f && o);
        r.tmin = FLT_TRUE_MIN; /* a strictly positive tmin excludes the origin */
        TRACE(&ss, &r, &h, &o);
        CHECK(h.geom_id == ISECT_INVALID_ID || h.t > 0.0f);
    }
    /* on the shared edge (diagonal) and on a shared vertex of the two triangles */
    const float on[2][3] = {{0.25f, 0.25f, 5}, {1, 1, 5}};
    for (int i = 0; i < 2; i++) {
        isect_ray r = mkray(on[i][0], on[i][1], on[i][2], 0, 0, 1, 0, INFINITY);
        TRACE(&ss, &r, &h, &o);
        CHECK(h.geom_id == 0 && h.t == 0.0f && o);
        CHECK(h.prim_id == 0); /* equal t: the smaller prim_id wins */
    }
    /* on a sphere (centre (0,0,-10), radius 1), leaving outwards and inwards */
    isect_ray r = mkray(0, 0, -9, 0, 0, 1, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 1 && h.t == 0.0f);
    r.dir[2] = -1.0f; /* inwards: t = 0 (the surface point itself) */
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 1 && h.t == 0.0f);
    r.tmin = 1e-3f; /* then the far side at t = 2 */
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 1);
    CHECK_FEQ(h.t, 2.0f);
    /* on the user box's face */
    r = mkray(0, 9, 0, 0, 1, 0, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 2 && h.t == 0.0f);
    release_set(&ss);
}

/* -------------------------------------------------- 1e+-30 coordinates */

typedef struct scaled_ctx {
    float scale;   /* size of the quad */
    float offset;  /* its distance along z */
    float v[12];
    float sph[8];
} scaled_ctx;

static void fill_scaled(isect_scene *s, void *ctx)
{
    scaled_ctx *c = ctx;
    for (int i = 0; i < 4; i++) {
        c->v[3 * i] = quad_v[3 * i] * c->scale;
        c->v[3 * i + 1] = quad_v[3 * i + 1] * c->scale;
        c->v[3 * i + 2] = c->offset;
    }
    /* a sphere of radius scale at z = -(offset + 2 scale), and one of radius
     * scale/2 at (4 scale, 0, 0) */
    float sp[8] = {0, 0, -(c->offset + 2 * c->scale), c->scale, 4 * c->scale, 0, 0, c->scale * 0.5f};
    memcpy(c->sph, sp, sizeof sp);
    CHECK_OK(isect_scene_add_triangles(s, c->v, 4, 0, quad_i, 2, 0, NULL));
    CHECK_OK(isect_scene_add_spheres(s, c->sph, 2, 0, 0, NULL));
}

/* returns whether the quad was hit where expected */
static bool scaled_case(float scale, float offset, bool expect_quad_hit)
{
    scaled_ctx c = {scale, offset, {0}, {0}};
    scene_set ss;
    build_set(&ss, fill_scaled, &c);
    isect_hit h;
    bool o;
    /* from the origin toward an interior point of the quad, dir of length ~offset */
    isect_ray r = mkray(0, 0, 0, 0.25f * scale, 0.5f * scale, offset, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    bool quad = h.geom_id == 0;
    if (quad)
        CHECK_NEAR(h.t, 1.0, 1e-5);
    if (expect_quad_hit)
        CHECK_MSG(quad, "scale %g offset %g: quad not hit (geom %u t %g)", scale, offset, h.geom_id, h.t);
    /* unit direction toward the sphere behind the origin */
    r = mkray(0, 0, 0, 0, 0, -1, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK_MSG(h.geom_id == 1, "scale %g offset %g: sphere not hit", scale, offset);
    if (h.geom_id == 1)
        CHECK_NEAR(h.t, (double)offset + scale, ((double)offset + scale) * 1e-6);
    /* from far out along x toward the second sphere */
    r = mkray(8 * scale, 0, 0, -scale, 0, 0, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK_MSG(h.geom_id == 1 && h.prim_id == 1, "scale %g: sphere 2 not hit", scale);
    if (h.geom_id == 1)
        CHECK_NEAR(h.t, 3.5, 1e-5);
    release_set(&ss);
    return quad;
}

static void test_huge_and_tiny_coordinates(void)
{
    /* small quad far away along the ray: the products stay in range */
    CHECK(scaled_case(1.0f, 1e30f, true));
    CHECK(scaled_case(1e15f, 1e15f, true));
    CHECK(scaled_case(1e-15f, 1e-15f, true));
    /* Whole scene at 1e30 or 1e-30: the watertight test's 2-D edge
     * functions are products of two coordinates (1e60, 1e-60), out of float
     * range, so the quad is never hit; documented in docs/robustness.md.
     * All paths agree (checked in trace) and nothing non-finite leaks out. */
    bool big = scaled_case(1e30f, 1e30f, false);
    bool tiny = scaled_case(1e-30f, 1e-30f, false);
    printf("1e30 quad hit: %s, 1e-30 quad hit: %s (documented limitation when no)\n",
           big ? "yes" : "no", tiny ? "yes" : "no");
}

/* ------------------------------------------------ watertight, grazing */

/* A closed, very flat box (x, y in [-1, 1], z in [-h, h]) whose faces are
 * n x n grids of triangles with jittered interior vertices, so neighbours
 * meet at slightly different (grazing) angles.  Rays from inside at
 * grazing angles through grid vertices and edge points must always hit. */
typedef struct slab_ctx {
    float *v;
    uint32_t *ix;
    size_t nv, nt;
} slab_ctx;

static void fill_slab(isect_scene *s, void *ctx)
{
    slab_ctx *c = ctx;
    CHECK_OK(isect_scene_add_triangles(s, c->v, c->nv, 0, c->ix, c->nt, ISECT_BUFFER_SHARED, NULL));
}

/* the 8 corners of a cube [-1,1]x[-1,1]x[-h,h], faces split in an n x n grid */
static void make_slab(slab_ctx *c, int n, float h, tu_rng *rng)
{
    size_t per_face_v = (size_t)(n + 1) * (n + 1);
    c->v = malloc(6 * per_face_v * 3 * sizeof(float));
    c->ix = malloc(6 * (size_t)n * n * 6 * sizeof(uint32_t));
    c->nv = c->nt = 0;
    /* faces: axis, sign; the other two axes are parametrised in [-1, 1]
     * (scaled by h on z) so neighbouring faces share their border vertices
     * bit for bit */
    const float ext[3] = {1.0f, 1.0f, h};
    for (int face = 0; face < 6; face++) {
        int axis = face % 3, sgn = face < 3 ? 1 : -1;
        int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        size_t base = c->nv;
        for (int i = 0; i <= n; i++)
            for (int j = 0; j <= n; j++) {
                float p[3];
                float s = -1.0f + 2.0f * (float)i / (float)n, t = -1.0f + 2.0f * (float)j / (float)n;
                if (i > 0 && i < n && j > 0 && j < n) { /* jitter inside, in the face's plane */
                    s += tu_range(rng, -0.3f, 0.3f) / (float)n;
                    t += tu_range(rng, -0.3f, 0.3f) / (float)n;
                }
                p[axis] = (float)sgn * ext[axis];
                p[a1] = s * ext[a1];
                p[a2] = t * ext[a2];
                memcpy(&c->v[3 * c->nv++], p, sizeof p);
            }
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                uint32_t i00 = (uint32_t)(base + (size_t)i * (n + 1) + j), i10 = i00 + (uint32_t)(n + 1);
                uint32_t i01 = i00 + 1, i11 = i10 + 1;
                uint32_t t[6];
                if ((i + j) & 1) {
                    uint32_t q[6] = {i00, i10, i11, i00, i11, i01};
                    memcpy(t, q, sizeof t);
                } else {
                    uint32_t q[6] = {i00, i10, i01, i10, i11, i01};
                    memcpy(t, q, sizeof t);
                }
                memcpy(&c->ix[3 * c->nt], t, sizeof t);
                c->nt += 2;
            }
    }
}

static void test_watertight_grazing(void)
{
    tu_rng rng;
    tu_seed(&rng, 42, 7);
    slab_ctx c;
    /* the cube's faces meet only at their borders, which share vertices
     * exactly; the border vertices are not merged across faces, but they are
     * equal floats, which is what the watertight test needs */
    make_slab(&c, 8, 1e-3f, &rng);
    scene_set ss;
    build_set(&ss, fill_slab, &c);
    size_t n = tu_scaled(20000), leaks = 0;
    for (size_t k = 0; k < n; k++) {
        /* origin inside the thin slab, target a vertex or an edge midpoint of
         * the top or bottom face: a grazing angle of about h/|target - org| */
        float org[3] = {tu_range(&rng, -0.9f, 0.9f), tu_range(&rng, -0.9f, 0.9f),
                        tu_range(&rng, -0.5e-3f, 0.5e-3f)};
        size_t tri = tu_next(&rng) % c.nt;
        const uint32_t *ix = &c.ix[3 * tri];
        const float *a = &c.v[3 * ix[0]], *b = &c.v[3 * ix[1]];
        float tgt[3];
        int mode = (int)(k % 3);
        for (int i = 0; i < 3; i++)
            tgt[i] = mode == 0 ? a[i] : mode == 1 ? 0.5f * (a[i] + b[i]) : a[i] + 0.999f * (b[i] - a[i]);
        isect_ray r = mkray(org[0], org[1], org[2], tgt[0] - org[0], tgt[1] - org[1], tgt[2] - org[2],
                            0, INFINITY);
        isect_hit h;
        TRACE(&ss, &r, &h, NULL);
        if (h.geom_id == ISECT_INVALID_ID) {
            leaks++;
            if (leaks < 5)
                fprintf(stderr, "leak: org (%a %a %a) dir (%a %a %a)\n", r.org[0], r.org[1], r.org[2],
                        r.dir[0], r.dir[1], r.dir[2]);
        }
    }
    printf("watertight grazing: %zu rays from inside a 2 x 2 x 0.002 box, %zu leaked\n", n, leaks);
    CHECK(leaks == 0);
    release_set(&ss);
    free(c.v);
    free(c.ix);
}

/* --------------------------------------------------- sphere radii */

static void fill_radii(isect_scene *s, void *ctx)
{
    (void)ctx;
    static const float sp[] = {
        0, 0, 5, 0,                /* radius 0: never hit */
        0, 0, 6, -1,               /* negative */
        0, 0, 7, FLT_TRUE_MIN,     /* denormal radius: valid */
        0, 0, 8, NAN,              /* NaN */
        0, 0, 9, INFINITY,         /* infinite */
        100, 0, 0, 1e30f,          /* huge, the origin inside */
        0, 5e30f, 0, 1e30f,        /* huge, far away */
    };
    CHECK_OK(isect_scene_add_spheres(s, sp, sizeof sp / sizeof *sp / 4, 0, 0, NULL));
}

static void test_sphere_radii(void)
{
    scene_set ss;
    build_set(&ss, fill_radii, NULL);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(ss.s[0], &st));
    CHECK(st.invalid_primitive_count == 4);
    isect_hit h;
    bool o;
    /* along +z through the centres of the degenerate spheres: from the
     * inside of the huge sphere 5, whose far side is at t ~ 1e30 */
    isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 0 && h.prim_id != 0 && h.prim_id != 1 && h.prim_id != 3 && h.prim_id != 4);
    /* the radius-0 sphere's centre exactly: still never hit */
    r = mkray(0, 0, 5, 1, 0, 0, 0, 0);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == ISECT_INVALID_ID || h.prim_id != 0);
    /* huge sphere from inside: t = distance to the far side, ~1e30 */
    r = mkray(0, 0, 0, 1, 0, 0, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 0 && h.prim_id == 5);
    CHECK_NEAR(h.t, 1e30 + 100, 1e30 * 1e-6);
    /* huge sphere from outside, from 1e31 away */
    r = mkray(0, 2e31f, 0, 0, -1, 0, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 0 && h.prim_id == 6);
    CHECK_NEAR(h.t, 2e31 - 6e30, 2e31 * 1e-6);
    /* the normal of a huge-sphere hit is unit length */
    CHECK_NEAR(sqrt((double)h.ng[0] * h.ng[0] + (double)h.ng[1] * h.ng[1] + (double)h.ng[2] * h.ng[2]),
               1.0, 1e-5);
    release_set(&ss);
}

/* ---------------------------------------- a million coincident triangles */

typedef struct coincident_ctx {
    uint32_t *ix;
    size_t n;
} coincident_ctx;

static const float coin_v[9] = {-1, -1, 2, 1, -1, 2, 0, 1, 2};

static void fill_coincident(isect_scene *s, void *ctx)
{
    coincident_ctx *c = ctx;
    CHECK_OK(isect_scene_add_triangles(s, coin_v, 3, 0, c->ix, c->n, ISECT_BUFFER_SHARED, NULL));
}

static void test_coincident(void)
{
    coincident_ctx c;
    c.n = tu_scaled(1000000);
    c.ix = malloc(c.n * 3 * sizeof(uint32_t));
    for (size_t i = 0; i < c.n; i++)
        c.ix[3 * i] = 0, c.ix[3 * i + 1] = 1, c.ix[3 * i + 2] = 2;
    /* build each quality separately to time it; the scan's queries are
     * O(n) per ray, so only a few rays */
    scene_set ss;
    double t0 = now();
    build_set(&ss, fill_coincident, &c);
    double total = now() - t0;
    for (int i = 1; i < NSETS; i++) {
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(ss.s[i], &st));
        printf("coincident: %zu triangles, %s build %.3f s, %zu nodes, depth %zu, max leaf %zu\n", c.n,
               set_name[i], st.build_seconds, st.node_count, st.max_depth, st.max_leaf_primitives);
        /* bounded: a degenerate split must not recurse once per primitive */
        CHECK_MSG(st.build_seconds < 30.0, "%s build took %.1f s", set_name[i], st.build_seconds);
    }
    printf("coincident: all five commits %.3f s\n", total);
    isect_hit h;
    bool o;
    isect_ray r = mkray(0, -0.5f, 0, 0, 0, 1, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 0 && h.prim_id == 0 && o); /* equal t: the smallest prim_id */
    CHECK_FEQ(h.t, 2.0f);
    r = mkray(0, -0.5f, 4, 0, 0, -1, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == 0 && h.prim_id == 0);
    r = mkray(5, 5, 0, 0, 0, 1, 0, INFINITY);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == ISECT_INVALID_ID && !o);
    r = mkray(0, -0.5f, 0, 0, 0, 1, 0, 1.5f);
    TRACE(&ss, &r, &h, &o);
    CHECK(h.geom_id == ISECT_INVALID_ID && !o);
    release_set(&ss);
    free(c.ix);
}

int main(void)
{
    test_invalid_rays();
    test_denormal_directions();
    test_axis_parallel();
    test_origin_on_surface();
    test_huge_and_tiny_coordinates();
    test_watertight_grazing();
    test_sphere_radii();
    test_coincident();
    return tu_finish("test_edge_cases");
}
