/*
 * default_scene.c — the built-in scene, generated procedurally.
 */
#include "default_scene.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define FLOOR_HALF 3.0f
#define FLOOR_CELLS 24     /* per side; 2 triangles per cell */
#define TORUS_U 96         /* segments around the ring */
#define TORUS_V 32         /* segments around the tube */
#define ICO_LEVELS 3       /* 20 * 4^3 = 1280 triangles per sphere */

static bool mesh_alloc(tool_mesh *m, size_t nv, size_t nt)
{
    m->vertices = malloc(nv * 3 * sizeof(float));
    m->indices = malloc(nt * 3 * sizeof(uint32_t));
    m->vertex_count = nv;
    m->triangle_count = nt;
    if (!m->vertices || !m->indices) {
        free(m->vertices);
        free(m->indices);
        memset(m, 0, sizeof *m);
        return false;
    }
    return true;
}

static bool make_floor(tool_mesh *m)
{
    const int n = FLOOR_CELLS, nv = (n + 1) * (n + 1);
    if (!mesh_alloc(m, (size_t)nv, 2 * (size_t)n * n))
        return false;
    for (int j = 0; j <= n; j++)
        for (int i = 0; i <= n; i++) {
            float *p = &m->vertices[3 * (size_t)(j * (n + 1) + i)];
            p[0] = -FLOOR_HALF + 2 * FLOOR_HALF * (float)i / n;
            p[1] = 0.0f;
            p[2] = -FLOOR_HALF + 2 * FLOOR_HALF * (float)j / n;
        }
    uint32_t *t = m->indices;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            uint32_t a = (uint32_t)(j * (n + 1) + i), b = a + 1, c = a + (uint32_t)(n + 1), d = c + 1;
            *t++ = a, *t++ = c, *t++ = b;
            *t++ = b, *t++ = c, *t++ = d;
        }
    return true;
}

/* A torus lying on the floor whose tube has a six-lobed cross-section that
 * rotates twice around the ring. */
static bool make_torus(tool_mesh *m, float cx, float cz)
{
    const float R = 0.85f, r = 0.32f;
    if (!mesh_alloc(m, (size_t)TORUS_U * TORUS_V, 2 * (size_t)TORUS_U * TORUS_V))
        return false;
    const float lift = r * 1.12f; /* the lobes reach 1.12 r */
    for (int i = 0; i < TORUS_U; i++) {
        const float th = 2.0f * (float)M_PI * (float)i / TORUS_U;
        for (int j = 0; j < TORUS_V; j++) {
            const float ph = 2.0f * (float)M_PI * (float)j / TORUS_V;
            const float rr = r * (1.0f + 0.12f * cosf(6.0f * ph + 2.0f * th));
            float *p = &m->vertices[3 * (size_t)(i * TORUS_V + j)];
            p[0] = cx + (R + rr * cosf(ph)) * cosf(th);
            p[1] = lift + rr * sinf(ph);
            p[2] = cz + (R + rr * cosf(ph)) * sinf(th);
        }
    }
    uint32_t *t = m->indices;
    for (int i = 0; i < TORUS_U; i++)
        for (int j = 0; j < TORUS_V; j++) {
            const int i1 = (i + 1) % TORUS_U, j1 = (j + 1) % TORUS_V;
            uint32_t a = (uint32_t)(i * TORUS_V + j), b = (uint32_t)(i1 * TORUS_V + j);
            uint32_t c = (uint32_t)(i * TORUS_V + j1), d = (uint32_t)(i1 * TORUS_V + j1);
            *t++ = a, *t++ = b, *t++ = c;
            *t++ = c, *t++ = b, *t++ = d;
        }
    return true;
}

static const float sphere_def[DEFAULT_SCENE_SPHERES][7] = {
    /* x, z, radius, colour */
    {-1.9f, -0.6f, 0.75f, 0.80f, 0.20f, 0.15f},
    {1.8f, -1.0f, 0.90f, 0.20f, 0.45f, 0.85f},
    {0.3f, -2.0f, 0.60f, 0.90f, 0.90f, 0.90f},
    {-0.9f, 1.4f, 0.40f, 0.25f, 0.75f, 0.30f},
    {1.4f, 1.3f, 0.50f, 0.95f, 0.75f, 0.20f},
    {0.0f, 0.0f, 0.30f, 0.70f, 0.30f, 0.80f},
    {-2.3f, 1.8f, 0.30f, 0.95f, 0.55f, 0.65f},
};

bool default_scene_build(default_scene *s)
{
    memset(s, 0, sizeof *s);
    if (!make_floor(&s->floor) || !make_torus(&s->object, 0.0f, 0.0f)) {
        default_scene_free(s);
        return false;
    }
    for (int i = 0; i < DEFAULT_SCENE_SPHERES; i++) {
        const float *d = sphere_def[i];
        s->spheres[4 * i + 0] = d[0];
        s->spheres[4 * i + 1] = d[2];
        s->spheres[4 * i + 2] = d[1];
        s->spheres[4 * i + 3] = d[2];
        memcpy(&s->sphere_color[3 * i], &d[3], 3 * sizeof(float));
    }
    return true;
}

void default_scene_free(default_scene *s)
{
    free(s->floor.vertices);
    free(s->floor.indices);
    free(s->object.vertices);
    free(s->object.indices);
    memset(s, 0, sizeof *s);
}

isect_status default_scene_add(const default_scene *s, isect_scene *scene)
{
    isect_status st = isect_scene_add_triangles(scene, s->floor.vertices, s->floor.vertex_count, 0,
                                                s->floor.indices, s->floor.triangle_count,
                                                ISECT_BUFFER_COPY, NULL);
    if (st == ISECT_OK)
        st = isect_scene_add_triangles(scene, s->object.vertices, s->object.vertex_count, 0,
                                       s->object.indices, s->object.triangle_count,
                                       ISECT_BUFFER_COPY, NULL);
    if (st == ISECT_OK)
        st = isect_scene_add_spheres(scene, s->spheres, DEFAULT_SCENE_SPHERES, 0,
                                     ISECT_BUFFER_COPY, NULL);
    return st;
}

/* ---- the all-triangle version ---------------------------------------- */

typedef struct builder {
    tool_mesh *m;
    size_t vcap, tcap;
    bool ok;
} builder;

static uint32_t add_vertex(builder *b, float x, float y, float z)
{
    tool_mesh *m = b->m;
    if (!mesh_grow((void **)&m->vertices, &b->vcap, 3 * (m->vertex_count + 1), sizeof(float))) {
        b->ok = false;
        return 0;
    }
    float *p = &m->vertices[3 * m->vertex_count];
    p[0] = x, p[1] = y, p[2] = z;
    return (uint32_t)m->vertex_count++;
}

static void add_tri(builder *b, uint32_t a, uint32_t c, uint32_t d)
{
    tool_mesh *m = b->m;
    if (!mesh_grow((void **)&m->indices, &b->tcap, 3 * (m->triangle_count + 1), sizeof(uint32_t))) {
        b->ok = false;
        return;
    }
    uint32_t *t = &m->indices[3 * m->triangle_count++];
    t[0] = a, t[1] = c, t[2] = d;
}

static void append_mesh(builder *b, const tool_mesh *src)
{
    const uint32_t base = (uint32_t)b->m->vertex_count;
    for (size_t i = 0; i < src->vertex_count && b->ok; i++)
        add_vertex(b, src->vertices[3 * i], src->vertices[3 * i + 1], src->vertices[3 * i + 2]);
    for (size_t i = 0; i < src->triangle_count && b->ok; i++)
        add_tri(b, base + src->indices[3 * i], base + src->indices[3 * i + 1],
                base + src->indices[3 * i + 2]);
}

/* Recursive subdivision of one icosahedron face, vertices projected onto
 * the sphere (shared edges are duplicated; the mesh is not indexed tight,
 * which the protocol allows). */
static void ico_face(builder *b, const float *c, float rad, const double a[3], const double d[3],
                     const double e[3], int level)
{
    if (level == 0) {
        const double *v[3] = {a, d, e};
        uint32_t id[3];
        for (int k = 0; k < 3; k++) {
            const double l = sqrt(v[k][0] * v[k][0] + v[k][1] * v[k][1] + v[k][2] * v[k][2]);
            id[k] = add_vertex(b, c[0] + (float)(rad * v[k][0] / l), c[1] + (float)(rad * v[k][1] / l),
                               c[2] + (float)(rad * v[k][2] / l));
        }
        add_tri(b, id[0], id[1], id[2]);
        return;
    }
    double ad[3], de[3], ea[3];
    for (int k = 0; k < 3; k++) {
        ad[k] = 0.5 * (a[k] + d[k]);
        de[k] = 0.5 * (d[k] + e[k]);
        ea[k] = 0.5 * (e[k] + a[k]);
    }
    ico_face(b, c, rad, a, ad, ea, level - 1);
    ico_face(b, c, rad, ad, d, de, level - 1);
    ico_face(b, c, rad, ea, de, e, level - 1);
    ico_face(b, c, rad, ad, de, ea, level - 1);
}

static void append_icosphere(builder *b, const float *sphere)
{
    const double t = (1.0 + sqrt(5.0)) / 2.0;
    const double v[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                             {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                             {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    static const int f[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (int i = 0; i < 20 && b->ok; i++)
        ico_face(b, sphere, sphere[3], v[f[i][0]], v[f[i][1]], v[f[i][2]], ICO_LEVELS);
}

bool default_scene_mesh(tool_mesh *out)
{
    default_scene s;
    memset(out, 0, sizeof *out);
    if (!default_scene_build(&s))
        return false;
    builder b = {out, 0, 0, true};
    append_mesh(&b, &s.floor);
    append_mesh(&b, &s.object);
    for (int i = 0; i < DEFAULT_SCENE_SPHERES && b.ok; i++)
        append_icosphere(&b, &s.spheres[4 * i]);
    default_scene_free(&s);
    if (!b.ok) {
        mesh_free(out);
        return false;
    }
    return true;
}

camera default_scene_camera(const double lo[3], const double hi[3])
{
    const dvec3 l = dv3(lo[0], lo[1], lo[2]), h = dv3(hi[0], hi[1], hi[2]);
    const dvec3 c = dv_scale(dv_add(l, h), 0.5);
    const double diag = dv_len(dv_sub(h, l));
    const dvec3 dir = dv_norm(dv3(0.3, 0.42, 1.0));
    camera cam = {dv_add(c, dv_scale(dir, 0.78 * diag)), c, dv3(0, 1, 0), 40.0};
    return cam;
}
