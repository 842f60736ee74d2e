/*
 * test_scene.c — scenes of several geometries of mixed kinds: ids, the
 * closest hit across kinds, ties, occlusion against closest hit, the user
 * geometry callback contract, shared and copied buffers, strides, both
 * accelerators giving the same bits, isect_hit_position and
 * isect_offset_ray_origin.
 */
#include "internal.h"
#include "testutil.h"

#include <stdatomic.h>

static const isect_accel accels[2] = {ISECT_ACCEL_SCAN, ISECT_ACCEL_BVH};

static isect_ray mkray(float ox, float oy, float oz, float dx, float dy, float dz, float tmin,
                       float tmax)
{
    isect_ray r = {{ox, oy, oz}, tmin, {dx, dy, dz}, tmax};
    return r;
}

static void commit(isect_scene *s, isect_accel accel)
{
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    CHECK_OK(isect_scene_commit(s, &o));
}

/* ------------------------------------------------ user geometry: boxes */

enum box_mode {
    BOX_HONEST = 0,
    BOX_PAST_TMAX,   /* returns t = tmax * 2 + 1 */
    BOX_BEFORE_TMIN, /* returns t = tmin - 1 */
    BOX_NAN,         /* returns NaN */
    BOX_INF,         /* returns +INFINITY (tmax is finite in the test) */
};

typedef struct box_geom {
    const float (*box)[6]; /* lo xyz, hi xyz */
    uint32_t n;
    enum box_mode mode;
    atomic_int bounds_calls[64];
    atomic_long intersect_calls, occluded_calls;
    /* the ray of the latest intersect call (single-threaded tests) */
    isect_ray last_ray;
    float max_tmax_seen;
} box_geom;

static void box_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    box_geom *g = user;
    atomic_fetch_add(&g->bounds_calls[prim], 1);
    memcpy(lo, g->box[prim], 3 * sizeof(float));
    memcpy(hi, g->box[prim] + 3, 3 * sizeof(float));
}

/* slab test: the entry t, or the exit t from inside, within [tmin, tmax];
 * ng is the normal of the face crossed, u = prim/100, v = 0.5 */
static bool slab(const float b[6], const isect_ray *r, float *t_out, float ng[3])
{
    float t0 = -INFINITY, t1 = INFINITY;
    int a0 = -1, a1 = -1;
    for (int k = 0; k < 3; k++) {
        if (r->dir[k] == 0) {
            if (r->org[k] < b[k] || r->org[k] > b[3 + k])
                return false;
            continue;
        }
        float n = (b[k] - r->org[k]) / r->dir[k], f = (b[3 + k] - r->org[k]) / r->dir[k];
        if (n > f) {
            float x = n;
            n = f;
            f = x;
        }
        if (n > t0)
            t0 = n, a0 = k;
        if (f < t1)
            t1 = f, a1 = k;
    }
    if (t0 > t1)
        return false;
    float t;
    int axis;
    if (t0 >= r->tmin)
        t = t0, axis = a0;
    else if (t1 >= r->tmin)
        t = t1, axis = a1;
    else
        return false;
    if (t > r->tmax || axis < 0)
        return false;
    ng[0] = ng[1] = ng[2] = 0;
    ng[axis] = r->dir[axis] > 0 ? -1.0f : 1.0f;
    if (t == t1 && t != t0)
        ng[axis] = -ng[axis];
    *t_out = t;
    return true;
}

static bool box_intersect(void *user, uint32_t prim, const isect_ray *r, isect_hit *hit)
{
    box_geom *g = user;
    atomic_fetch_add(&g->intersect_calls, 1);
    g->last_ray = *r;
    if (r->tmax > g->max_tmax_seen || g->max_tmax_seen != g->max_tmax_seen)
        g->max_tmax_seen = r->tmax;
    float t, ng[3];
    switch (g->mode) {
    case BOX_HONEST:
        if (!slab(g->box[prim], r, &t, ng))
            return false;
        break;
    case BOX_PAST_TMAX: t = r->tmax * 2 + 1, ng[0] = ng[1] = 0, ng[2] = 1; break;
    case BOX_BEFORE_TMIN: t = r->tmin - 1, ng[0] = ng[1] = 0, ng[2] = 1; break;
    case BOX_NAN: t = NAN, ng[0] = ng[1] = 0, ng[2] = 1; break;
    case BOX_INF: t = INFINITY, ng[0] = ng[1] = 0, ng[2] = 1; break;
    default: return false;
    }
    hit->t = t;
    hit->u = (float)prim / 100.0f;
    hit->v = 0.5f;
    memcpy(hit->ng, ng, sizeof ng);
    /* the library fills the ids: scribble on them */
    hit->geom_id = 777;
    hit->prim_id = 888;
    hit->inst_id = 999;
    return true;
}

static bool box_occluded(void *user, uint32_t prim, const isect_ray *r)
{
    box_geom *g = user;
    atomic_fetch_add(&g->occluded_calls, 1);
    float t, ng[3];
    return slab(g->box[prim], r, &t, ng);
}

static void box_init(box_geom *g, const float (*box)[6], uint32_t n, enum box_mode mode)
{
    memset(g, 0, sizeof *g);
    g->box = box;
    g->n = n;
    g->mode = mode;
    for (int i = 0; i < 64; i++)
        atomic_init(&g->bounds_calls[i], 0);
    atomic_init(&g->intersect_calls, 0);
    atomic_init(&g->occluded_calls, 0);
    g->max_tmax_seen = -INFINITY;
}

static uint32_t add_boxes(isect_scene *s, box_geom *g, bool with_occluded)
{
    isect_user_geometry ug = {box_bounds, box_intersect, with_occluded ? box_occluded : NULL, g};
    uint32_t id = 12345;
    CHECK_OK(isect_scene_add_user(s, &ug, g->n, &id));
    return id;
}

/* ----------------------------------------------------------- the tests */

/* z = 5 plane: a triangle, a box face, a sphere's near pole */
static const float tri_v[] = {-1, -1, 5, 1, -1, 5, 0, 1, 5};
static const uint32_t tri_i[] = {0, 1, 2};
static const float tie_sphere[4] = {0, 0, 6, 1};
static const float tie_box[1][6] = {{-1, -1, 5, 1, 1, 6}};

/* Three geometries that are all hit at t = 5 exactly, added in every
 * order: the smallest geom_id wins, and each kind reports its own record. */
static void test_ties_across_kinds(isect_accel accel)
{
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (int p = 0; p < 6; p++) {
        isect_scene *s;
        CHECK_OK(isect_scene_create(&s));
        box_geom bg;
        box_init(&bg, tie_box, 1, BOX_HONEST);
        uint32_t ids[3];
        for (int k = 0; k < 3; k++) {
            int kind = perms[p][k];
            uint32_t id = 99;
            if (kind == 0)
                CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, &id));
            else if (kind == 1)
                CHECK_OK(isect_scene_add_spheres(s, tie_sphere, 1, 0, 0, &id));
            else
                id = add_boxes(s, &bg, true);
            CHECK(id == (uint32_t)k); /* add order */
            ids[kind] = id;
        }
        commit(s, accel);
        isect_hit h;
        isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK_FEQ(h.t, 5.0f);
        CHECK(h.geom_id == 0 && h.prim_id == 0 && h.inst_id == ISECT_INVALID_ID);
        int first = perms[p][0];
        if (first == 0) { /* triangle: ng = (v1-v0)x(v2-v0) = (0,0,8)... */
            CHECK(h.ng[0] == 0 && h.ng[1] == 0 && h.ng[2] == 4.0f);
            CHECK_FEQ(h.u, 0.25f);
            CHECK_FEQ(h.v, 0.5f);
        } else if (first == 1) { /* sphere: the -z pole */
            CHECK(h.ng[0] == 0 && h.ng[1] == 0 && h.ng[2] == -1.0f);
            CHECK_FEQ(h.v, 1.0f);
        } else { /* user: what the callback stored */
            CHECK(h.ng[0] == 0 && h.ng[1] == 0 && h.ng[2] == -1.0f);
            CHECK_FEQ(h.u, 0.0f);
            CHECK_FEQ(h.v, 0.5f);
        }
        /* slightly off-centre, the sphere is hit later: triangle or box win */
        r = mkray(0.5f, 0, 0, 0, 0, 1, 0, INFINITY);
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK_FEQ(h.t, 5.0f);
        CHECK(h.geom_id == (ids[0] < ids[2] ? ids[0] : ids[2]));
        isect_scene_release(s);
    }

    /* distinct distances along +z in every add order: the triangle at 5,
     * the box over z 8..9, the sphere over 11..13; tmin walks past them */
    static const float far_box[1][6] = {{-1, -1, 8, 1, 1, 9}};
    const float far_sphere[4] = {0, 0, 12, 1};
    for (int p = 0; p < 6; p++) {
        isect_scene *s;
        CHECK_OK(isect_scene_create(&s));
        box_geom bg;
        box_init(&bg, far_box, 1, BOX_HONEST);
        uint32_t ids[3];
        for (int k = 0; k < 3; k++) {
            int kind = perms[p][k];
            if (kind == 0)
                CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, &ids[0]));
            else if (kind == 1)
                CHECK_OK(isect_scene_add_spheres(s, far_sphere, 1, 0, 0, &ids[1]));
            else
                ids[2] = add_boxes(s, &bg, p % 2 == 0);
        }
        commit(s, accel);
        const struct {
            float tmin;
            int kind; /* -1: miss */
            float t;
        } walk[] = {{0, 0, 5},   {5, 0, 5},     {5.5f, 2, 8},  {8.5f, 2, 9}, {9.5f, 1, 11},
                    {12, 1, 13}, {13.5f, -1, 0}, {-100, 0, 5}};
        for (size_t k = 0; k < sizeof walk / sizeof walk[0]; k++) {
            isect_ray r = mkray(0, 0, 0, 0, 0, 1, walk[k].tmin, INFINITY);
            isect_hit h;
            bool occ = false;
            CHECK_OK(isect_intersect1(s, &r, &h));
            CHECK_OK(isect_occluded1(s, &r, &occ));
            if (walk[k].kind < 0) {
                CHECK(h.geom_id == ISECT_INVALID_ID && !occ);
            } else {
                CHECK_MSG(h.geom_id == ids[walk[k].kind] && h.prim_id == 0 && h.t == walk[k].t && occ,
                          "order %d, tmin %g: geom %u t %g, expected geom %u t %g", p, walk[k].tmin,
                          h.geom_id, h.t, ids[walk[k].kind], walk[k].t);
            }
            /* the same with tmax cut just before the expected hit: the next
             * one is not reported */
            if (walk[k].kind >= 0 && walk[k].t > walk[k].tmin) {
                r.tmax = nextafterf(walk[k].t, 0);
                CHECK_OK(isect_intersect1(s, &r, &h));
                CHECK(h.geom_id == ISECT_INVALID_ID || h.t < walk[k].t);
            }
        }
        isect_scene_release(s);
    }

    /* within one geometry: duplicates, the smallest prim_id */
    /* small integers: exact arithmetic, every corner order gives t = 3 */
    const float v[] = {-1, -1, 3, 3, -1, 3, -1, 3, 3, 5, 5, 5};
    const uint32_t ix[] = {1, 2, 3, 2, 0, 1, 1, 2, 0, 0, 1, 2};
    const float sp[] = {9, 9, 9, 1, 0, 0, 6, 1, 0, 0, 6, 1};
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_spheres(s, sp, 3, 0, 0, NULL));
    CHECK_OK(isect_scene_add_triangles(s, v, 4, 0, ix, 4, 0, NULL));
    commit(s, accel);
    isect_hit h;
    isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK_MSG(h.geom_id == 1 && h.prim_id == 1 && h.t == 3.0f, "duplicates: geom %u prim %u t %.9g", h.geom_id, h.prim_id, h.t);
    r.tmin = 3.5f; /* past the triangles: spheres 1 and 2 tie at t = 5 */
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.prim_id == 1 && h.t == 5.0f);
    r.tmin = 5.5f; /* and on their far side at t = 7 */
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.prim_id == 1 && h.t == 7.0f);
    isect_scene_release(s);
}

/* The user-geometry contract. */
static void test_user_callbacks(isect_accel accel)
{
    static const float boxes[4][6] = {{-1, -1, 8, 1, 1, 9},
                                      {-1, -1, 20, 1, 1, 21},
                                      {5, 5, 5, 6, 6, 6},
                                      {-1, -1, 30, 1, 1, 31}};
    /* bounds: once per primitive, at commit, not before */
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, NULL)); /* t = 5 */
    box_geom bg;
    box_init(&bg, boxes, 4, BOX_HONEST);
    uint32_t gid = add_boxes(s, &bg, false);
    CHECK(gid == 1);
    for (int i = 0; i < 4; i++)
        CHECK(atomic_load(&bg.bounds_calls[i]) == 0);
    commit(s, accel);
    for (int i = 0; i < 4; i++)
        CHECK_MSG(atomic_load(&bg.bounds_calls[i]) == 1, "bounds of prim %d called %d times", i,
                  atomic_load(&bg.bounds_calls[i]));
    CHECK(atomic_load(&bg.intersect_calls) == 0);

    /* the triangle at t = 5 is closer than box 0 at 8: when the box is
     * tested at all, its ray's tmax is already 5 with the scan (geometries in
     * order) and at most the original tmax otherwise */
    isect_hit h;
    isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, 100);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.t == 5.0f);
    if (accel == ISECT_ACCEL_SCAN) {
        CHECK(atomic_load(&bg.intersect_calls) > 0);
        CHECK_FEQ(bg.last_ray.tmax, 5.0f);
        CHECK_FEQ(bg.max_tmax_seen, 5.0f);
    } else if (atomic_load(&bg.intersect_calls) > 0) {
        CHECK(bg.max_tmax_seen == 5.0f || bg.max_tmax_seen == 100.0f);
    }
    if (atomic_load(&bg.intersect_calls) > 0) { /* the rest of the ray as given */
        CHECK(bg.last_ray.tmin == 0 && bg.last_ray.org[0] == 0 && bg.last_ray.dir[2] == 1);
    }
    /* behind the triangle's plane: the boxes in order */
    r = mkray(0, 0, 6, 0, 0, 1, 0, 100);
    bg.max_tmax_seen = -INFINITY;
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 1 && h.prim_id == 0 && h.t == 2.0f && h.inst_id == ISECT_INVALID_ID);
    CHECK(h.u == 0.0f && h.v == 0.5f && h.ng[2] == -1.0f);
    CHECK(bg.max_tmax_seen <= 100.0f);
    /* a later box after the first: the second box's call sees tmax <= 2
     * with the scan (box 0 came first) */
    if (accel == ISECT_ACCEL_SCAN)
        CHECK(bg.last_ray.tmax == 2.0f);
    r.tmin = 3.5f; /* past box 0 (z 8..9 is t 2..3) */
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 1 && h.prim_id == 1 && h.t == 14.0f);
    r.tmax = 14.0f; /* inclusive */
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 1 && h.prim_id == 1 && h.t == 14.0f);
    r.tmax = 13.9f;
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == ISECT_INVALID_ID);
    /* from inside box 3: its exit */
    r = mkray(0, 0, 30.5f, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 1 && h.prim_id == 3 && h.t == 0.5f && h.u == 0.03f);

    /* occluded callback NULL: intersect is used */
    long before = atomic_load(&bg.intersect_calls);
    bool occ = false;
    r = mkray(0, 0, 6, 0, 0, 1, 0, 100);
    CHECK_OK(isect_occluded1(s, &r, &occ));
    CHECK(occ);
    CHECK(atomic_load(&bg.intersect_calls) > before);
    CHECK(atomic_load(&bg.occluded_calls) == 0);
    r.tmax = 1.5f; /* before box 0 */
    CHECK_OK(isect_occluded1(s, &r, &occ));
    CHECK(!occ);
    isect_scene_release(s);
    for (int i = 0; i < 4; i++)
        CHECK(atomic_load(&bg.bounds_calls[i]) == 1); /* not again at release */

    /* with an occluded callback: it is called (and intersect is not) */
    CHECK_OK(isect_scene_create(&s));
    box_init(&bg, boxes, 4, BOX_HONEST);
    add_boxes(s, &bg, true);
    commit(s, accel);
    r = mkray(0, 0, 0, 0, 0, 1, 0, 100);
    CHECK_OK(isect_occluded1(s, &r, &occ));
    CHECK(occ);
    CHECK(atomic_load(&bg.occluded_calls) > 0);
    CHECK(atomic_load(&bg.intersect_calls) == 0);
    r.tmax = 7.5f;
    CHECK_OK(isect_occluded1(s, &r, &occ));
    CHECK(!occ);
    isect_scene_release(s);

    /* a callback that returns t outside [tmin, tmax], NaN or infinity: the
     * hit is ignored, the triangle behind it still found */
    const enum box_mode liars[] = {BOX_PAST_TMAX, BOX_BEFORE_TMIN, BOX_NAN, BOX_INF};
    for (size_t m = 0; m < sizeof liars / sizeof liars[0]; m++) {
        CHECK_OK(isect_scene_create(&s));
        box_init(&bg, boxes, 4, liars[m]);
        add_boxes(s, &bg, false);
        CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, NULL));
        commit(s, accel);
        r = mkray(0, 0, 0, 0, 0, 1, 1, 50);
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK_MSG(h.geom_id == 1 && h.t == 5.0f, "liar mode %d: geom %u t %g", (int)liars[m],
                  h.geom_id, h.t);
        r = mkray(0, 0, 6, 0, 0, 1, 1, 50); /* only the liars on this ray */
        CHECK_OK(isect_intersect1(s, &r, &h));
        CHECK_MSG(h.geom_id == ISECT_INVALID_ID && h.t == INFINITY, "liar mode %d: geom %u t %g",
                  (int)liars[m], h.geom_id, h.t);
        occ = true;
        CHECK_OK(isect_occluded1(s, &r, &occ)); /* occluded NULL: intersect, same rule */
        CHECK_MSG(!occ, "liar mode %d occludes", (int)liars[m]);
        isect_scene_release(s);
    }

    /* boxes the bounds callback declares empty or NaN never hit */
    static const float badboxes[3][6] = {{-1, -1, 8, 1, 1, 7}, /* lower > upper */
                                         {-1, -1, NAN, 1, 1, 9},
                                         {-1, -1, 8, 1, 1, 9}};
    CHECK_OK(isect_scene_create(&s));
    box_init(&bg, badboxes, 3, BOX_HONEST);
    add_boxes(s, &bg, true);
    commit(s, accel);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.primitive_count == 3 && st.invalid_primitive_count == 2);
    r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.prim_id == 2 && h.t == 8.0f);
    isect_scene_release(s);
}

/* A random mixed scene: occlusion agrees with closest hit, the scan and the
 * default accelerator give the same bits.  Split: the triangles as eight
 * geometries of five (the BVH's leaf ids are scene-wide primitive indices,
 * which the collapse maps back to geometries). */
typedef struct mixed {
    float tv[3 * 60];
    uint32_t ti[3 * 40];
    float sp[4 * 30];
    float bx[20][6];
} mixed;

static isect_scene *mixed_scene(const mixed *m, box_geom *bg, isect_accel accel, bool split, uint32_t ids[3])
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    box_init(bg, (const float(*)[6])m->bx, 20, BOX_HONEST);
    CHECK_OK(isect_scene_add_spheres(s, m->sp, 30, 0, 0, &ids[0]));
    ids[1] = add_boxes(s, bg, true);
    if (split) {
        for (int k = 0; k < 8; k++)
            CHECK_OK(isect_scene_add_triangles(s, m->tv, 60, 0, m->ti + 15 * k, 5, 0, k == 0 ? &ids[2] : NULL));
    } else {
        CHECK_OK(isect_scene_add_triangles(s, m->tv, 60, 0, m->ti, 40, 0, &ids[2]));
    }
    commit(s, accel);
    return s;
}

static void test_mixed_random(bool split)
{
    static mixed m;
    tu_rng rng;
    tu_seed(&rng, 99, 4);
    for (int i = 0; i < 60 * 3; i++)
        m.tv[i] = tu_range(&rng, -10, 10);
    for (int i = 0; i < 40 * 3; i++)
        m.ti[i] = tu_next(&rng) % 60;
    for (int i = 0; i < 30; i++) {
        for (int k = 0; k < 3; k++)
            m.sp[4 * i + k] = tu_range(&rng, -10, 10);
        m.sp[4 * i + 3] = tu_range(&rng, 0.2f, 2);
    }
    for (int i = 0; i < 20; i++)
        for (int k = 0; k < 3; k++) {
            float c = tu_range(&rng, -10, 10), e = tu_range(&rng, 0.1f, 1.5f);
            m.bx[i][k] = c - e;
            m.bx[i][3 + k] = c + e;
        }
    uint32_t ids[3];
    static box_geom bg1, bg2;
    isect_scene *scan = mixed_scene(&m, &bg1, ISECT_ACCEL_SCAN, split, ids);
    CHECK(ids[0] == 0 && ids[1] == 1 && ids[2] == 2);
    isect_scene *bvh = mixed_scene(&m, &bg2, ISECT_ACCEL_BVH, split, ids);
    const size_t geoms = split ? 10 : 3;
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(scan, &st));
    CHECK(st.geometry_count == geoms && st.primitive_count == 90 && st.accel == ISECT_ACCEL_SCAN);
    CHECK_OK(isect_scene_get_stats(bvh, &st));
    CHECK(st.geometry_count == geoms && st.primitive_count == 90 && st.accel == ISECT_ACCEL_BVH);
    CHECK(st.node_count >= 1 && st.leaf_count >= 1 && st.accel_bytes > 0);
    long hits[3] = {0, 0, 0}, n = 20000, differ = 0;
    for (long i = 0; i < n; i++) {
        float o[3], d[3];
        for (int k = 0; k < 3; k++)
            o[k] = tu_range(&rng, -15, 15);
        tu_unit_vector(&rng, d);
        float tmax = i % 3 == 0 ? tu_range(&rng, 0, 20) : INFINITY;
        float tmin = i % 5 == 0 ? tu_range(&rng, 0, 5) : 0;
        isect_ray r = mkray(o[0], o[1], o[2], d[0], d[1], d[2], tmin, tmax);
        isect_hit h1, h2;
        bool o1 = false, o2 = false;
        CHECK_OK(isect_intersect1(scan, &r, &h1));
        CHECK_OK(isect_intersect1(bvh, &r, &h2));
        CHECK_OK(isect_occluded1(scan, &r, &o1));
        CHECK_OK(isect_occluded1(bvh, &r, &o2));
        bool hit = h1.geom_id != ISECT_INVALID_ID;
        CHECK(o1 == hit && o2 == hit);
        if (memcmp(&h1, &h2, sizeof h1) != 0) {
            if (differ++ < 5)
                fprintf(stderr, "ray %ld: scan geom %u prim %u t %.9g, bvh geom %u prim %u t %.9g\n",
                        i, h1.geom_id, h1.prim_id, h1.t, h2.geom_id, h2.prim_id, h2.t);
        }
        if (hit) {
            const int kind = h1.geom_id == ids[0] ? 0 : h1.geom_id == ids[1] ? 1 : 2;
            CHECK(h1.geom_id < geoms);
            hits[kind]++;
            CHECK(h1.t >= tmin && h1.t <= tmax && h1.inst_id == ISECT_INVALID_ID);
            uint32_t count = kind == 0 ? 30 : kind == 1 ? 20 : split ? 5 : 40;
            CHECK(h1.prim_id < count);
        } else {
            CHECK(h1.t == INFINITY && h1.prim_id == ISECT_INVALID_ID);
        }
    }
    CHECK_MSG(differ == 0, "%ld rays differ between the scan and the default accelerator", differ);
    CHECK_MSG(hits[0] > 400 && hits[1] > 200 && hits[2] > 1000, "hits %ld %ld %ld", hits[0], hits[1], hits[2]);
    isect_scene_release(scan);
    isect_scene_release(bvh);
}

/* Shared buffers are read at commit; copied ones at the add call. */
static void test_buffers(isect_accel accel)
{
    /* shared, filled between the add call and the commit */
    float *v = calloc(9, sizeof(float));
    uint32_t *ix = calloc(3, sizeof(uint32_t));
    float *sp = calloc(8, sizeof(float));
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, v, 3, 0, ix, 1, ISECT_BUFFER_SHARED, NULL));
    CHECK_OK(isect_scene_add_spheres(s, sp, 2, 0, ISECT_BUFFER_SHARED, NULL));
    memcpy(v, tri_v, sizeof tri_v);
    memcpy(ix, tri_i, sizeof tri_i);
    const float sp_data[8] = {0, 0, 20, 1, 3, 0, 20, 1};
    memcpy(sp, sp_data, sizeof sp_data);
    commit(s, accel);
    isect_hit h;
    isect_ray r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.t == 5.0f);
    r = mkray(3, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 1 && h.prim_id == 1 && h.t == 19.0f);
    isect_scene_release(s);
    free(v);
    free(ix);
    free(sp);

    /* copied, overwritten and freed after the add call */
    v = malloc(sizeof tri_v);
    ix = malloc(sizeof tri_i);
    sp = malloc(sizeof sp_data);
    memcpy(v, tri_v, sizeof tri_v);
    memcpy(ix, tri_i, sizeof tri_i);
    memcpy(sp, sp_data, sizeof sp_data);
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, v, 3, 0, ix, 1, ISECT_BUFFER_COPY, NULL));
    CHECK_OK(isect_scene_add_spheres(s, sp, 2, 0, ISECT_BUFFER_COPY, NULL));
    for (int i = 0; i < 9; i++)
        v[i] = NAN;
    ix[0] = ix[1] = ix[2] = 0xFFFFFFFFu;
    for (int i = 0; i < 8; i++)
        sp[i] = NAN;
    free(v);
    free(ix);
    free(sp);
    commit(s, accel);
    r = mkray(0, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 0 && h.t == 5.0f);
    CHECK(h.ng[2] == 4.0f);
    r = mkray(3, 0, 0, 0, 0, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == 1 && h.prim_id == 1 && h.t == 19.0f);
    isect_scene_release(s);
}

/* Vertex strides 16, 20, 28 and sphere strides 20, 32: the same answers as
 * packed data, the padding never read (it holds NaN). */
static void test_strides(isect_accel accel)
{
    tu_rng rng;
    tu_seed(&rng, 8, 8);
    enum { NV = 30, NT = 20, NS = 10 };
    float pv[3 * NV], ps[4 * NS];
    uint32_t ix[3 * NT];
    for (int i = 0; i < 3 * NV; i++)
        pv[i] = tu_range(&rng, -5, 5);
    for (int i = 0; i < 3 * NT; i++)
        ix[i] = tu_next(&rng) % NV;
    for (int i = 0; i < NS; i++) {
        for (int k = 0; k < 3; k++)
            ps[4 * i + k] = tu_range(&rng, -5, 5);
        ps[4 * i + 3] = tu_range(&rng, 0.2f, 1);
    }
    isect_scene *ref;
    CHECK_OK(isect_scene_create(&ref));
    CHECK_OK(isect_scene_add_triangles(ref, pv, NV, 0, ix, NT, 0, NULL));
    CHECK_OK(isect_scene_add_spheres(ref, ps, NS, 16, 0, NULL));
    commit(ref, accel);
    isect_ray rays[500];
    for (int i = 0; i < 500; i++) {
        float d[3];
        tu_unit_vector(&rng, d);
        rays[i] = mkray(tu_range(&rng, -8, 8), tu_range(&rng, -8, 8), tu_range(&rng, -8, 8), d[0],
                        d[1], d[2], 0, INFINITY);
    }
    const size_t vstrides[] = {12, 16, 20, 28}, sstrides[] = {16, 20, 32, 48};
    for (int flags = 0; flags < 2; flags++)
        for (size_t k = 0; k < 4; k++) {
            size_t vs = vstrides[k] / 4, ss = sstrides[k] / 4;
            float *sv = malloc(NV * vs * sizeof(float)), *sss = malloc(NS * ss * sizeof(float));
            for (size_t i = 0; i < NV * vs; i++)
                sv[i] = NAN;
            for (size_t i = 0; i < NS * ss; i++)
                sss[i] = NAN;
            for (int i = 0; i < NV; i++)
                memcpy(sv + i * vs, pv + 3 * i, 12);
            for (int i = 0; i < NS; i++)
                memcpy(sss + i * ss, ps + 4 * i, 16);
            isect_scene *s;
            CHECK_OK(isect_scene_create(&s));
            CHECK_OK(isect_scene_add_triangles(s, sv, NV, vstrides[k], ix, NT,
                                               flags ? ISECT_BUFFER_SHARED : 0, NULL));
            CHECK_OK(isect_scene_add_spheres(s, sss, NS, sstrides[k], flags ? ISECT_BUFFER_SHARED : 0,
                                             NULL));
            commit(s, accel);
            isect_scene_stats st;
            CHECK_OK(isect_scene_get_stats(s, &st));
            CHECK(st.primitive_count == NT + NS);
            int differ = 0, hits = 0;
            for (int i = 0; i < 500; i++) {
                isect_hit a, b;
                CHECK_OK(isect_intersect1(ref, &rays[i], &a));
                CHECK_OK(isect_intersect1(s, &rays[i], &b));
                differ += memcmp(&a, &b, sizeof a) != 0;
                hits += a.geom_id != ISECT_INVALID_ID;
            }
            CHECK_MSG(differ == 0, "vertex stride %zu, sphere stride %zu, %s: %d of 500 differ",
                      vstrides[k], sstrides[k], flags ? "shared" : "copied", differ);
            CHECK(hits > 50);
            isect_scene_release(s);
            free(sv);
            free(sss);
        }
    isect_scene_release(ref);
}

/* An empty scene commits and misses everything. */
static void test_empty(isect_accel accel)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    commit(s, accel);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.geometry_count == 0 && st.primitive_count == 0 && st.invalid_primitive_count == 0);
    CHECK(st.bounds_lower[0] > st.bounds_upper[0]);
    isect_hit h;
    isect_ray r = mkray(0, 0, 0, 1, 1, 1, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == ISECT_INVALID_ID && h.t == INFINITY);
    bool occ = true;
    CHECK_OK(isect_occluded1(s, &r, &occ));
    CHECK(!occ);
    isect_scene_release(s);
    /* only invalid primitives: the same */
    const float bad[4] = {0, 0, 0, -1};
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_spheres(s, bad, 1, 0, 0, NULL));
    commit(s, accel);
    CHECK_OK(isect_scene_get_stats(s, &st));
    CHECK(st.primitive_count == 1 && st.invalid_primitive_count == 1);
    CHECK(st.bounds_lower[0] > st.bounds_upper[0]);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.geom_id == ISECT_INVALID_ID);
    isect_scene_release(s);
}

static void test_hit_position(void)
{
    isect_ray r = mkray(1, 2, 3, 0, 0, 2, 0, INFINITY);
    isect_hit h;
    memset(&h, 0, sizeof h);
    h.t = 2.5f;
    float p[3];
    isect_hit_position(&r, &h, p);
    CHECK(p[0] == 1 && p[1] == 2 && p[2] == 8);
    r = mkray(-1, 0.5f, 4, 0.25f, -1, 0.5f, 0, INFINITY);
    h.t = 4;
    isect_hit_position(&r, &h, p);
    CHECK(p[0] == 0 && p[1] == -3.5f && p[2] == 6);
    /* through a scene */
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, tri_v, 3, 0, tri_i, 1, 0, NULL));
    commit(s, ISECT_ACCEL_BVH);
    r = mkray(0.25f, 0.125f, -3, 0, 0, 0.5f, 0, INFINITY);
    CHECK_OK(isect_intersect1(s, &r, &h));
    CHECK(h.t == 16.0f);
    isect_hit_position(&r, &h, p);
    CHECK(p[0] == 0.25f && p[1] == 0.125f && p[2] == 5.0f);
    isect_scene_release(s);
}

/* isect_offset_ray_origin: the point moves to n's side, and a secondary ray
 * from it leaving the surface at a grazing angle does not hit the triangle
 * it left. */
static void test_offset(isect_accel accel)
{
    tu_rng rng;
    tu_seed(&rng, 31, 3);
    /* the basic property, near and far from the origin */
    const float scales[] = {1e-3f, 0.01f, 1, 100, 1e4f, 1e6f};
    for (size_t si = 0; si < sizeof scales / sizeof scales[0]; si++)
        for (int it = 0; it < 1000; it++) {
            float p[3], n[3], out[3], back[3], nn[3];
            for (int k = 0; k < 3; k++)
                p[k] = scales[si] * tu_range(&rng, -1, 1);
            tu_unit_vector(&rng, n);
            float len = it % 3 == 0 ? 1.0f : it % 3 == 1 ? 1e-3f : 1e3f; /* any length */
            for (int k = 0; k < 3; k++) {
                nn[k] = n[k] * len;
            }
            isect_offset_ray_origin(p, nn, out);
            for (int k = 0; k < 3; k++)
                nn[k] = -nn[k];
            isect_offset_ray_origin(p, nn, back);
            double dot = 0, dotb = 0, moved = 0;
            for (int k = 0; k < 3; k++) {
                dot += ((double)out[k] - p[k]) * n[k];
                dotb += ((double)back[k] - p[k]) * n[k];
                moved += fabs((double)out[k] - p[k]);
                /* never moves a coordinate against n */
                CHECK(((double)out[k] - p[k]) * n[k] >= 0);
            }
            CHECK_MSG(dot > 0 && dotb < 0, "offset of (%g %g %g): dot %g / %g", p[0], p[1], p[2], dot,
                      dotb);
            /* a small move: at most ~1e-3 relative (or 1e-4 near the origin) */
            CHECK(moved <= 1e-3 * (fabs(p[0]) + fabs(p[1]) + fabs(p[2])) + 1e-4);
        }
    /* at the end of the float range: finite, never back across p */
    {
        const float big[3] = {3.4028235e38f, -3.4028235e38f, 3.4e38f}, n[3] = {1, -1, 1};
        float out[3];
        isect_offset_ray_origin(big, n, out);
        for (int k = 0; k < 3; k++) {
            CHECK_MSG(isfinite(out[k]), "offset of %g: %g", big[k], out[k]);
            CHECK(((double)out[k] - big[k]) * n[k] >= 0);
        }
        CHECK(out[2] > big[2]);
    }
    /* self-intersection: random triangles, hits on them, grazing secondary
     * rays away from the plane */
    long tried = 0, rehits = 0;
    for (int it = 0; it < 400; it++) {
        float sc = it % 4 == 0 ? 0.01f : it % 4 == 1 ? 1 : it % 4 == 2 ? 100 : 1;
        float off = it % 4 == 3 ? 1000.1f : 0;
        float v[9];
        for (int k = 0; k < 9; k++)
            v[k] = off + sc * tu_range(&rng, -1, 1);
        const uint32_t ix[3] = {0, 1, 2};
        isect_scene *s;
        CHECK_OK(isect_scene_create(&s));
        CHECK_OK(isect_scene_add_triangles(s, v, 3, 0, ix, 1, 0, NULL));
        commit(s, accel);
        for (int j = 0; j < 25; j++) {
            float bu = tu_uniform(&rng), bv = tu_uniform(&rng);
            if (bu + bv > 1)
                bu = 1 - bu, bv = 1 - bv;
            float target[3], o[3];
            tu_unit_vector(&rng, o);
            for (int k = 0; k < 3; k++) {
                target[k] = (1 - bu - bv) * v[k] + bu * v[3 + k] + bv * v[6 + k];
                o[k] = target[k] + 3 * sc * o[k];
            }
            isect_ray r = mkray(o[0], o[1], o[2], target[0] - o[0], target[1] - o[1],
                                target[2] - o[2], 0, INFINITY);
            isect_hit h;
            CHECK_OK(isect_intersect1(s, &r, &h));
            if (h.geom_id != 0)
                continue;
            float p[3];
            isect_hit_position(&r, &h, p);
            /* leave on the side the primary ray came from */
            double ng[3] = {h.ng[0], h.ng[1], h.ng[2]}, nl = 0;
            for (int k = 0; k < 3; k++)
                nl += ng[k] * ng[k];
            nl = sqrt(nl);
            double side = ng[0] * r.dir[0] + ng[1] * r.dir[1] + ng[2] * r.dir[2] < 0 ? 1 : -1;
            float n[3];
            for (int k = 0; k < 3; k++)
                n[k] = (float)(side * ng[k] / nl);
            float out[3];
            isect_offset_ray_origin(p, n, out);
            /* a direction about 1 degree above the plane */
            float t[3];
            tu_unit_vector(&rng, t);
            double tn = t[0] * n[0] + t[1] * n[1] + t[2] * n[2];
            double dir[3], dl = 0;
            for (int k = 0; k < 3; k++) {
                dir[k] = t[k] - tn * n[k];
                dl += dir[k] * dir[k];
            }
            dl = sqrt(dl);
            if (dl < 1e-3)
                continue;
            isect_ray q;
            for (int k = 0; k < 3; k++) {
                q.org[k] = out[k];
                q.dir[k] = (float)(dir[k] / dl + 0.0175 * n[k]);
            }
            q.tmin = 0;
            q.tmax = INFINITY;
            tried++;
            isect_hit h2;
            CHECK_OK(isect_intersect1(s, &q, &h2));
            if (h2.geom_id != ISECT_INVALID_ID) {
                if (rehits++ < 5)
                    fprintf(stderr, "offset: re-hit at t %.9g (scale %g, offset %g)\n", h2.t, sc, off);
            }
        }
        isect_scene_release(s);
    }
    CHECK(tried > 5000);
    CHECK_MSG(rehits == 0, "%ld of %ld offset rays hit the triangle they left", rehits, tried);
}

/* isect__prim_of_index against a walk over the geometries, from every hint
 * (the collapse's leaf ids are scene-wide primitive indices). */
static void test_prim_of_index(void)
{
    static const uint32_t sizes[] = {3, 1, 5, 2, 1};
    const int ng = (int)(sizeof sizes / sizeof sizes[0]);
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    static const float sp[4 * 5] = {0, 0, 0, 1, 3, 0, 0, 1, 6, 0, 0, 1, 9, 0, 0, 1, 12, 0, 0, 1};
    for (int g = 0; g < ng; g++)
        CHECK_OK(isect_scene_add_spheres(s, sp, sizes[g], 0, 0, NULL));
    uint32_t x = 0;
    for (int g = 0; g < ng; g++)
        for (uint32_t p = 0; p < sizes[g]; p++, x++)
            for (uint32_t h0 = 0; h0 <= (uint32_t)ng; h0++) {
                uint32_t hint = h0, geom = 99, prim = 99;
                isect__prim_of_index(s, x, &hint, &geom, &prim);
                CHECK_MSG(geom == (uint32_t)g && prim == p && hint == (uint32_t)g,
                          "index %u from hint %u: geometry %u prim %u, expected %d %u", x, h0, geom, prim, g, p);
            }
    isect_scene_release(s);
}

int main(void)
{
    for (int a = 0; a < 2; a++) {
        test_ties_across_kinds(accels[a]);
        test_user_callbacks(accels[a]);
        test_buffers(accels[a]);
        test_strides(accels[a]);
        test_empty(accels[a]);
        test_offset(accels[a]);
    }
    test_mixed_random(false);
    test_mixed_random(true);
    test_hit_position();
    test_prim_of_index();
    return tu_finish("test_scene");
}
