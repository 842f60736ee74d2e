/*
 * test_watertight.c — no ray slips through a closed mesh with shared
 * vertices.
 *
 * Meshes: an icosphere (subdivided icosahedron, shared vertices) and a cube
 * of 12 triangles, each also scaled, rotated and moved to awkward float
 * coordinates (offsets like 1000.1).  Rays: from outside aimed exactly at
 * points of shared edges (float midpoints, random float points of the edge)
 * and at exact vertex positions; from inside points outwards, in random
 * directions and aimed at edge points and vertices.  Every one must hit.
 *
 * The bulk (at least a million rays) calls the production triangle test
 * isect__triangle_watertight directly over every triangle of the mesh (a
 * conservative bounding-sphere filter skips far triangles; it can only
 * reject hits, never invent them, so it cannot hide a leak).  Tens of
 * thousands more go through the scene API with the default accelerator and
 * a subset through the scan; their closest hits must also equal the brute
 * force over the triangles bit for bit.
 *
 * ISECT_TEST_SCALE (a factor, e.g. 0.05) scales the ray counts down for slow
 * builds (sanitizers); the default is the full count.
 */
#include "internal.h"
#include "testutil.h"

typedef struct mesh {
    float *v;     /* 3 floats per vertex */
    size_t nv;
    uint32_t *ix; /* 3 per triangle */
    size_t nt;
    uint32_t *edges; /* 2 per unique edge */
    size_t ne;
    double centre[3]; /* the mesh is convex around it */
    double inner;     /* radius of a ball around centre inside the mesh */
    double outer;     /* radius of a ball around centre containing it */
    double *bc;       /* per triangle: bounding sphere centre (3) and radius (1) */
    const char *name;
} mesh;

static double test_scale(void)
{
    const char *s = getenv("ISECT_TEST_SCALE");
    double x = s ? atof(s) : 1.0;
    return x > 0 && x <= 1 ? x : 1.0;
}

/* ------------------------------------------------------------- meshes */

typedef struct vbuf {
    double *p;
    size_t n, cap;
} vbuf;

static uint32_t vpush(vbuf *b, double x, double y, double z)
{
    if (b->n == b->cap) {
        b->cap = b->cap ? 2 * b->cap : 64;
        b->p = realloc(b->p, 3 * b->cap * sizeof(double));
    }
    b->p[3 * b->n] = x, b->p[3 * b->n + 1] = y, b->p[3 * b->n + 2] = z;
    return (uint32_t)b->n++;
}

/* midpoint cache: open addressing on the (min, max) vertex pair */
typedef struct edge_map {
    uint64_t *key;
    uint32_t *val;
    size_t cap;
} edge_map;

static uint32_t midpoint(edge_map *m, vbuf *b, uint32_t i, uint32_t j)
{
    uint64_t k = i < j ? ((uint64_t)i << 32 | j) : ((uint64_t)j << 32 | i);
    size_t h = (size_t)((k * 0x9E3779B97F4A7C15ull) >> 20) & (m->cap - 1);
    while (m->key[h] != UINT64_MAX) {
        if (m->key[h] == k)
            return m->val[h];
        h = (h + 1) & (m->cap - 1);
    }
    double x = b->p[3 * i] + b->p[3 * j], y = b->p[3 * i + 1] + b->p[3 * j + 1],
           z = b->p[3 * i + 2] + b->p[3 * j + 2];
    double l = sqrt(x * x + y * y + z * z);
    m->key[h] = k;
    m->val[h] = vpush(b, x / l, y / l, z / l);
    return m->val[h];
}

/* a unit icosphere of `levels` subdivisions, in double (vbuf) */
static void icosphere(int levels, vbuf *vb, uint32_t **ix_out, size_t *nt_out)
{
    const double g = (1.0 + sqrt(5.0)) / 2.0, l = sqrt(1 + g * g);
    const double base[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0},
                                {0, -1, g}, {0, 1, g}, {0, -1, -g}, {0, 1, -g},
                                {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
    const uint32_t faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                   {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                   {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                   {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (int i = 0; i < 12; i++)
        vpush(vb, base[i][0] / l, base[i][1] / l, base[i][2] / l);
    size_t nt = 20;
    uint32_t *ix = malloc(3 * nt * sizeof *ix);
    memcpy(ix, faces, sizeof faces);
    for (int lv = 0; lv < levels; lv++) {
        edge_map m;
        m.cap = 1;
        while (m.cap < 4 * nt)
            m.cap <<= 1;
        m.key = malloc(m.cap * sizeof *m.key);
        m.val = malloc(m.cap * sizeof *m.val);
        memset(m.key, 0xFF, m.cap * sizeof *m.key);
        uint32_t *nx = malloc(12 * nt * sizeof *nx);
        for (size_t t = 0; t < nt; t++) {
            uint32_t a = ix[3 * t], b = ix[3 * t + 1], c = ix[3 * t + 2];
            uint32_t ab = midpoint(&m, vb, a, b), bc = midpoint(&m, vb, b, c),
                     ca = midpoint(&m, vb, c, a);
            const uint32_t tri[4][3] = {{a, ab, ca}, {b, bc, ab}, {c, ca, bc}, {ab, bc, ca}};
            memcpy(nx + 12 * t, tri, sizeof tri);
        }
        free(ix);
        free(m.key);
        free(m.val);
        ix = nx;
        nt *= 4;
    }
    *ix_out = ix;
    *nt_out = nt;
}

static void cube(vbuf *vb, uint32_t **ix_out, size_t *nt_out)
{
    for (int i = 0; i < 8; i++)
        vpush(vb, i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
    /* outward-wound faces (winding does not matter: both sides count) */
    const uint32_t faces[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6},
                                   {0, 1, 5}, {0, 5, 4}, {2, 6, 7}, {2, 7, 3},
                                   {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
    uint32_t *ix = malloc(sizeof faces);
    memcpy(ix, faces, sizeof faces);
    *ix_out = ix;
    *nt_out = 12;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

/* Round the double mesh to floats after scale, rotation (about axis by
 * angle) and translation; collect the edges and per-triangle spheres. */
static mesh finish_mesh(const char *name, vbuf *vb, uint32_t *ix, size_t nt, double scale,
                        const double axis_in[3], double angle, const double off[3], double inner,
                        double outer)
{
    mesh m;
    memset(&m, 0, sizeof m);
    m.name = name;
    m.nv = vb->n;
    m.v = malloc(3 * m.nv * sizeof(float));
    m.ix = ix;
    m.nt = nt;
    double al = sqrt(axis_in[0] * axis_in[0] + axis_in[1] * axis_in[1] + axis_in[2] * axis_in[2]);
    double k[3] = {axis_in[0] / al, axis_in[1] / al, axis_in[2] / al};
    double cs = cos(angle), sn = sin(angle);
    for (size_t i = 0; i < m.nv; i++) {
        double *p = &vb->p[3 * i];
        /* Rodrigues */
        double kxp[3] = {k[1] * p[2] - k[2] * p[1], k[2] * p[0] - k[0] * p[2],
                         k[0] * p[1] - k[1] * p[0]};
        double kdp = k[0] * p[0] + k[1] * p[1] + k[2] * p[2];
        for (int d = 0; d < 3; d++) {
            double r = p[d] * cs + kxp[d] * sn + k[d] * kdp * (1 - cs);
            m.v[3 * i + d] = (float)(scale * r + off[d]);
        }
    }
    for (int d = 0; d < 3; d++)
        m.centre[d] = off[d];
    m.inner = inner * scale;
    m.outer = outer * scale;
    /* unique edges; every edge must be shared by exactly two triangles */
    uint64_t *keys = malloc(3 * nt * sizeof *keys);
    for (size_t t = 0; t < nt; t++)
        for (int e = 0; e < 3; e++) {
            uint32_t a = ix[3 * t + e], b = ix[3 * t + (e + 1) % 3];
            keys[3 * t + e] = a < b ? ((uint64_t)a << 32 | b) : ((uint64_t)b << 32 | a);
        }
    qsort(keys, 3 * nt, sizeof *keys, cmp_u64);
    m.edges = malloc(3 * nt * sizeof(uint32_t));
    bool closed = true;
    for (size_t i = 0; i < 3 * nt;) {
        size_t j = i;
        while (j < 3 * nt && keys[j] == keys[i])
            j++;
        closed &= j - i == 2;
        m.edges[2 * m.ne] = (uint32_t)(keys[i] >> 32);
        m.edges[2 * m.ne + 1] = (uint32_t)keys[i];
        m.ne++;
        i = j;
    }
    CHECK_MSG(closed, "%s: not every edge is shared by two triangles", name);
    CHECK(m.nv + nt == m.ne + 2); /* Euler: V - E + F = 2 */
    free(keys);
    m.bc = malloc(4 * nt * sizeof(double));
    for (size_t t = 0; t < nt; t++) {
        double c[3] = {0, 0, 0}, r = 0;
        for (int e = 0; e < 3; e++)
            for (int d = 0; d < 3; d++)
                c[d] += m.v[3 * ix[3 * t + e] + d] / 3.0;
        for (int e = 0; e < 3; e++) {
            double q = 0;
            for (int d = 0; d < 3; d++) {
                double x = m.v[3 * ix[3 * t + e] + d] - c[d];
                q += x * x;
            }
            r = fmax(r, sqrt(q));
        }
        double mag = fabs(c[0]) + fabs(c[1]) + fabs(c[2]);
        memcpy(&m.bc[4 * t], c, sizeof c);
        m.bc[4 * t + 3] = r * (1 + 1e-6) + 1e-6 * mag + 1e-30;
    }
    return m;
}

static void free_mesh(mesh *m)
{
    free(m->v);
    free(m->ix);
    free(m->edges);
    free(m->bc);
}

static mesh make_ico(int levels, double scale, const double axis[3], double angle, const double off[3],
                     const char *name)
{
    vbuf vb = {0};
    uint32_t *ix;
    size_t nt;
    icosphere(levels, &vb, &ix, &nt);
    /* the inscribed radius of a subdivided icosphere is above 0.79 */
    mesh m = finish_mesh(name, &vb, ix, nt, scale, axis, angle, off, 0.75, 1.0 + 1e-6);
    free(vb.p);
    return m;
}

static mesh make_cube(double scale, const double axis[3], double angle, const double off[3],
                      const char *name)
{
    vbuf vb = {0};
    uint32_t *ix;
    size_t nt;
    cube(&vb, &ix, &nt);
    mesh m = finish_mesh(name, &vb, ix, nt, scale, axis, angle, off, 0.98, sqrt(3.0) + 1e-6);
    free(vb.p);
    return m;
}

/* --------------------------------------------------------------- rays */

static const float *vtx(const mesh *m, uint32_t i) { return &m->v[3 * i]; }

/* A point of the surface that is hard for the test: a float midpoint of an
 * edge, a float point a + s (b - a) of an edge, or a vertex exactly. */
static void surface_target(const mesh *m, tu_rng *rng, int kind, float p[3])
{
    if (kind == 2) {
        memcpy(p, vtx(m, tu_next(rng) % (uint32_t)m->nv), 3 * sizeof(float));
        return;
    }
    size_t e = tu_next(rng) % m->ne;
    const float *a = vtx(m, m->edges[2 * e]), *b = vtx(m, m->edges[2 * e + 1]);
    float s = kind == 0 ? 0.5f : tu_uniform(rng);
    for (int d = 0; d < 3; d++)
        p[d] = kind == 0 ? 0.5f * (a[d] + b[d]) : a[d] + s * (b[d] - a[d]);
}

/* ray number i: outside-in at a surface point (i % 4 == 0, 1) or inside-out
 * (random direction: 2, at a surface point: 3) */
static isect_ray make_ray(const mesh *m, tu_rng *rng, long i)
{
    isect_ray r;
    r.tmin = 0;
    r.tmax = INFINITY;
    float p[3];
    int mode = (int)(i % 4);
    if (mode <= 1) {
        surface_target(m, rng, (int)(i / 4 % 3), p);
        /* origin outside, on p's side: along p - centre within a cone */
        double n[3], l = 0;
        for (int d = 0; d < 3; d++) {
            n[d] = p[d] - m->centre[d];
            l += n[d] * n[d];
        }
        l = sqrt(l);
        float u[3];
        tu_unit_vector(rng, u);
        double dist = m->outer * (mode == 0 ? 2.0 : 20.0);
        for (int d = 0; d < 3; d++) {
            double w = n[d] / l + 0.45 * u[d];
            r.org[d] = (float)(p[d] + dist * w);
            r.dir[d] = p[d] - r.org[d];
        }
        return r;
    }
    /* inside: a random point of the inner ball, strictly inside after
     * rounding to float (a point rounded onto a face would start on the
     * surface, where t = 0 comes out with either sign: not a leak) */
    float u[3];
    tu_unit_vector(rng, u);
    double rad = m->inner * cbrt(tu_uniform(rng));
    if (i % 64 == 3)
        rad = 0; /* the centre itself */
    double mag = fmax(fabs(m->centre[0]), fmax(fabs(m->centre[1]), fabs(m->centre[2])));
    const double margin = 8 * 0x1p-24 * mag;
    for (;;) {
        double q = 0;
        for (int d = 0; d < 3; d++) {
            r.org[d] = (float)(m->centre[d] + rad * u[d]);
            q += (r.org[d] - m->centre[d]) * (r.org[d] - m->centre[d]);
        }
        if (sqrt(q) <= m->inner - margin || rad == 0)
            break;
        rad *= 0.5;
    }
    if (mode == 2) {
        tu_unit_vector(rng, u);
        float len = i % 3 == 0 ? 1.0f : i % 3 == 1 ? 1e-3f : 1e3f;
        for (int d = 0; d < 3; d++)
            r.dir[d] = u[d] * len;
    } else {
        surface_target(m, rng, (int)(i / 4 % 3), p);
        for (int d = 0; d < 3; d++)
            r.dir[d] = p[d] - r.org[d];
    }
    return r;
}

/* Could triangle t be hit by the ray?  Conservative: the line's distance
 * from the triangle's bounding sphere, with a relative margin. */
static bool candidate(const mesh *m, size_t t, const double o[3], const double d[3], double dd)
{
    const double *c = &m->bc[4 * t];
    double w[3] = {c[0] - o[0], c[1] - o[1], c[2] - o[2]};
    double ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    double wd = w[0] * d[0] + w[1] * d[1] + w[2] * d[2];
    double r = c[3];
    if (wd < -r * sqrt(dd))
        return false; /* behind the origin */
    return ww - wd * wd / dd <= r * r + 1e-9 * ww;
}

/* Brute force over the triangles: the closest hit per the library's rule
 * (smallest t, then smallest prim_id), or false. */
static bool brute_closest(const mesh *m, const isect_ray *r, float *t_out, uint32_t *prim_out,
                          long *cramer_hit)
{
    isect_ray_prep p;
    if (!isect__prepare_ray(r, &p))
        return false;
    double o[3] = {r->org[0], r->org[1], r->org[2]}, d[3] = {r->dir[0], r->dir[1], r->dir[2]};
    double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    bool hit = false, chit = false;
    float best = r->tmax;
    uint32_t bp = UINT32_MAX;
    for (size_t t = 0; t < m->nt; t++) {
        if (!candidate(m, t, o, d, dd))
            continue;
        const uint32_t *ix = &m->ix[3 * t];
        float tt, u, v;
        if (isect__triangle_watertight(&p, vtx(m, ix[0]), vtx(m, ix[1]), vtx(m, ix[2]), r->tmin,
                                       best, &tt, &u, &v) &&
            (tt < best || bp == UINT32_MAX)) { /* equal t: the first (smallest) prim */
            best = tt;
            bp = (uint32_t)t;
            hit = true;
        }
        if (cramer_hit && !chit)
            chit = isect__triangle_cramer(r, vtx(m, ix[0]), vtx(m, ix[1]), vtx(m, ix[2]), r->tmin,
                                          r->tmax, &tt, &u, &v);
    }
    if (cramer_hit)
        *cramer_hit += chit;
    *t_out = best;
    *prim_out = bp;
    return hit;
}

/* ---------------------------------------------------------------- tests */

/* The million: the production test straight over the triangles. */
static long direct_rays(const mesh *m, long n, uint64_t seed)
{
    tu_rng rng;
    tu_seed(&rng, seed, 17);
    long leaks = 0, cramer = 0;
    for (long i = 0; i < n; i++) {
        isect_ray r = make_ray(m, &rng, i);
        float t;
        uint32_t prim;
        if (!brute_closest(m, &r, &t, &prim, &cramer)) {
            if (leaks < 5)
                fprintf(stderr,
                        "%s: leak, ray %ld: org %.9g %.9g %.9g dir %.9g %.9g %.9g\n", m->name, i,
                        r.org[0], r.org[1], r.org[2], r.dir[0], r.dir[1], r.dir[2]);
            leaks++;
        }
    }
    printf("%s (%zu triangles): %ld rays straight through the watertight test, %ld leaks "
           "(the Cramer test would leak %ld)\n",
           m->name, m->nt, n, leaks, n - cramer);
    CHECK_MSG(leaks == 0, "%s: %ld of %ld rays leaked", m->name, leaks, n);
    return n;
}

/* Through the scene API: every ray hits, and the closest hit is the brute
 * force's bit for bit (its t refined as the library refines it). */
static long api_rays(const mesh *m, long n, isect_accel accel, uint64_t seed)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    uint32_t id;
    CHECK_OK(isect_scene_add_triangles(s, m->v, m->nv, 0, m->ix, m->nt, ISECT_BUFFER_SHARED, &id));
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    CHECK_OK(isect_scene_commit(s, &o));
    isect_ray *rays = malloc((size_t)n * sizeof *rays);
    isect_hit *hits = malloc((size_t)n * sizeof *hits);
    bool *occ = malloc((size_t)n * sizeof *occ);
    tu_rng rng;
    tu_seed(&rng, seed, 23);
    for (long i = 0; i < n; i++)
        rays[i] = make_ray(m, &rng, i);
    CHECK_OK(isect_intersect(s, rays, hits, (size_t)n, 0));
    CHECK_OK(isect_occluded(s, rays, occ, (size_t)n, 0));
    long leaks = 0, occ_leaks = 0, differ = 0;
    for (long i = 0; i < n; i++) {
        leaks += hits[i].geom_id != 0;
        occ_leaks += !occ[i];
        float t;
        uint32_t prim;
        bool h = brute_closest(m, &rays[i], &t, &prim, NULL);
        if (h) {
            /* the reported t is the watertight hit's t refined in double
             * (isect__triangle_finish): refine the brute force's the same way */
            isect_geometry g = {0};
            g.kind = ISECT_GEOM_TRIANGLES;
            g.vertices = m->v;
            g.vertex_count = m->nv;
            g.vertex_stride = 12;
            g.indices = m->ix;
            isect_hit bh = {0};
            bh.t = t;
            bh.prim_id = prim;
            isect__triangle_finish(&g, &rays[i], &bh);
            t = bh.t;
        }
        if (h && (hits[i].t != t || hits[i].prim_id != prim)) {
            if (differ < 5)
                fprintf(stderr, "%s: ray %ld: scene t %.9g prim %u, brute force t %.9g prim %u\n",
                        m->name, i, hits[i].t, hits[i].prim_id, t, prim);
            differ++;
        }
    }
    printf("%s: %ld rays through the scene (%s): %ld leaks, %ld occlusion leaks, %ld differ\n",
           m->name, n, accel == ISECT_ACCEL_SCAN ? "scan" : "default accelerator", leaks, occ_leaks,
           differ);
    CHECK_MSG(leaks == 0 && occ_leaks == 0, "%s: %ld rays leaked, %ld occlusion rays leaked",
              m->name, leaks, occ_leaks);
    CHECK_MSG(differ == 0, "%s: %ld closest hits differ from the brute force", m->name, differ);
    free(rays);
    free(hits);
    free(occ);
    isect_scene_release(s);
    return n;
}

/* Hand-made worst cases on the cube: rays through its edges and corners
 * along exact diagonals, and along the face diagonals shared by the two
 * triangles of each face. */
static void cube_exact_cases(isect_accel accel)
{
    const double z[3] = {0, 0, 1}, o[3] = {0, 0, 0};
    mesh m = make_cube(1.0, z, 0.0, o, "unit cube");
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, m.v, m.nv, 0, m.ix, m.nt, ISECT_BUFFER_COPY, NULL));
    isect_build_options opt;
    isect_build_options_init(&opt);
    opt.accel = accel;
    CHECK_OK(isect_scene_commit(s, &opt));
    long n = 0, miss = 0;
    /* from the centre to every point of a lattice on the surface
     * (coordinates in {-1, -0.5, 0, 0.5, 1}: edges, face diagonals, corners) */
    for (int i = 0; i < 125; i++) {
        float p[3] = {(i % 5) * 0.5f - 1, (i / 5 % 5) * 0.5f - 1, (i / 25) * 0.5f - 1};
        if (fabsf(p[0]) != 1 && fabsf(p[1]) != 1 && fabsf(p[2]) != 1)
            continue; /* not on the surface */
        const float origins[][3] = {{0, 0, 0}, {0.25f, -0.5f, 0.125f}, {-0.75f, 0.75f, 0.75f}};
        for (int k = 0; k < 3; k++) {
            isect_ray r = {{origins[k][0], origins[k][1], origins[k][2]}, 0,
                           {p[0] - origins[k][0], p[1] - origins[k][1], p[2] - origins[k][2]}, INFINITY};
            isect_hit h;
            CHECK_OK(isect_intersect1(s, &r, &h));
            n++;
            miss += h.geom_id != 0;
            if (k == 0 && h.geom_id == 0)
                CHECK_MSG(h.t == 1.0f, "centre to (%g %g %g): t %.9g", p[0], p[1], p[2], h.t);
            /* and from outside, through the same point towards the centre */
            isect_ray q = {{3 * p[0], 3 * p[1], 3 * p[2]}, 0, {-p[0], -p[1], -p[2]}, INFINITY};
            CHECK_OK(isect_intersect1(s, &q, &h));
            n++;
            miss += h.geom_id != 0;
            if (h.geom_id == 0)
                CHECK_MSG(h.t == 2.0f, "outside through (%g %g %g): t %.9g", p[0], p[1], p[2], h.t);
        }
    }
    CHECK_MSG(miss == 0, "cube lattice: %ld of %ld rays missed", miss, n);
    isect_scene_release(s);
    free_mesh(&m);
}

int main(void)
{
    const double sc = test_scale();
    const double z[3] = {0, 0, 1}, tilt[3] = {0.3, -0.7, 0.45}, o0[3] = {0, 0, 0};
    const double far1[3] = {1000.1, -250.3, 77.7}, far2[3] = {1000.1, 1000.1, -1000.1};
    mesh meshes[5] = {
        make_ico(3, 1.0, z, 0.0, o0, "icosphere L3"),
        make_ico(4, 3.7, tilt, 0.9, far1, "icosphere L4 at 1000.1"),
        make_cube(1.0, z, 0.0, o0, "cube"),
        make_cube(0.37, tilt, 1.1, far2, "rotated cube at 1000.1"),
        make_cube(1e-3, z, 0.0, far1, "small cube at 1000.1"),
    };
    CHECK(meshes[0].nt == 1280 && meshes[1].nt == 5120 && meshes[2].nt == 12);
    CHECK(meshes[0].nv == 642 && meshes[1].nv == 2562);

    /* at least a million rays straight through the production test */
    const long per_mesh[5] = {300000, 150000, 250000, 200000, 150000};
    long total = 0;
    for (int i = 0; i < 5; i++)
        total += direct_rays(&meshes[i], (long)(per_mesh[i] * sc), 1000 + i);
    CHECK(sc < 1 || total >= 1000000);

    /* through the scene API, both accelerators */
    long api = 0;
    for (int i = 0; i < 5; i++) {
        api += api_rays(&meshes[i], (long)(20000 * sc) + 8, ISECT_ACCEL_BVH, 2000 + i);
        api += api_rays(&meshes[i], (long)((i == 1 ? 1000 : 4000) * sc) + 8, ISECT_ACCEL_SCAN,
                        3000 + i);
    }
    cube_exact_cases(ISECT_ACCEL_BVH);
    cube_exact_cases(ISECT_ACCEL_SCAN);
    printf("%ld rays in total (%ld through the scene API)\n", total + api, api);
    for (int i = 0; i < 5; i++)
        free_mesh(&meshes[i]);
    return tu_finish("test_watertight");
}
