/*
 * width_compare.c — which BVH node width wins on this machine: 4-wide
 * nodes tested with 128-bit SSE against 8-wide nodes tested with 256-bit
 * AVX, everything else equal (issue 5: "measure which width wins").  Not a
 * test, and not the library's traversal: a controlled experiment.
 *
 * Both trees are collapsed from the same binary SAH tree (the library's
 * default build, kept with ISECT_KERNEL=binary) by the same greedy rule
 * (open the child of largest surface area until the node has W children;
 * Wald et al. 2008, "Getting rid of packets"), so they have the same leaves:
 * the binary leaves (at most 4 triangles), stored as one 4-lane block of
 * corners each, tested by the same 4-lane SSE Moller-Trumbore test.  The
 * traversal is the same loop for both widths: an exact slab test of the
 * node's children, the hit ones pushed far to near (a small insertion sort
 * by entry distance), popped entries culled against the closest hit.  Only
 * the node layout (128 bytes for 4 children, 256 for 8) and the width of
 * its slab test differ.
 *
 *   width_compare MESH.obj.gz RAYS.rays [RAYS.rays ...] [--repeat K]
 *
 * Prints, per ray file: nodes, bytes, node visits and leaf visits per ray
 * and the median Mrays/s (one thread, closest hit, the two widths' passes
 * alternated, one warm-up each), and how many rays the two widths hit at
 * different t (0 expected: the leaf test and the leaves are the same).
 */
#define _POSIX_C_SOURCE 200809L
#include "bvh.h"
#include "mesh.h"

#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---------------------------------------------------------- layouts */

#define LEAF_BIT 0x80000000u
#define EMPTY 0xFFFFFFFFu

typedef struct node4 {
    float b[6][4]; /* lo_x, hi_x, lo_y, hi_y, lo_z, hi_z */
    uint32_t child[4];
    uint32_t pad[4];
} node4; /* 128 bytes */

typedef struct node8 {
    float b[6][8];
    uint32_t child[8];
    uint32_t pad[8];
} node8; /* 256 bytes */

typedef struct leaf4 {
    float v[3][3][4]; /* corner, axis, lane; unused lanes NaN */
} leaf4;              /* 144 bytes */

typedef struct wide_tree {
    void *nodes;
    size_t node_count, node_cap, node_size;
    leaf4 *leaves;
    size_t leaf_count;
    int width;
} wide_tree;

static double half_area(const isect_bvh_node *n)
{
    double e[3];
    for (int k = 0; k < 3; k++)
        e[k] = (double)n->hi[k] - (double)n->lo[k];
    return e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
}

/* leaf block for binary leaf n; returns its index */
static uint32_t add_leaf(wide_tree *w, const struct isect_bvh *b, const isect_bvh_node *n)
{
    leaf4 *l = &w->leaves[w->leaf_count];
    for (int c = 0; c < 3; c++)
        for (int a = 0; a < 3; a++)
            for (int i = 0; i < 4; i++)
                l->v[c][a][i] = i < (int)n->count ? b->prims[n->index + i].v[3 * c + a] : NAN;
    return (uint32_t)w->leaf_count++;
}

static float *node_box(wide_tree *w, size_t i, int row, int lane)
{
    if (w->width == 4)
        return &((node4 *)w->nodes)[i].b[row][lane];
    return &((node8 *)w->nodes)[i].b[row][lane];
}

static uint32_t *node_child(wide_tree *w, size_t i, int lane)
{
    if (w->width == 4)
        return &((node4 *)w->nodes)[i].child[lane];
    return &((node8 *)w->nodes)[i].child[lane];
}

/* collapse binary node bn (interior) into wide node slot wi */
static void collapse(wide_tree *w, const struct isect_bvh *b, uint32_t bn, size_t wi)
{
    uint32_t kids[8];
    int nk = 2;
    kids[0] = b->nodes[bn].index;
    kids[1] = b->nodes[bn].index + 1;
    while (nk < w->width) {
        int best = -1;
        double ba = -1.0;
        for (int i = 0; i < nk; i++) {
            const isect_bvh_node *c = &b->nodes[kids[i]];
            if (c->count == 0 && half_area(c) > ba)
                ba = half_area(c), best = i;
        }
        if (best < 0)
            break;
        const uint32_t open = kids[best];
        kids[best] = b->nodes[open].index;
        kids[nk++] = b->nodes[open].index + 1;
    }
    for (int i = 0; i < w->width; i++) {
        for (int r = 0; r < 6; r++)
            *node_box(w, wi, r, i) = (r & 1) ? -INFINITY : INFINITY;
        *node_child(w, wi, i) = EMPTY;
    }
    for (int i = 0; i < nk; i++) {
        const isect_bvh_node *c = &b->nodes[kids[i]];
        for (int a = 0; a < 3; a++) {
            *node_box(w, wi, 2 * a, i) = c->lo[a];
            *node_box(w, wi, 2 * a + 1, i) = c->hi[a];
        }
        if (c->count) {
            *node_child(w, wi, i) = LEAF_BIT | add_leaf(w, b, c);
        } else {
            const size_t ci = w->node_count++;
            *node_child(w, wi, i) = (uint32_t)ci;
            collapse(w, b, kids[i], ci);
        }
    }
}

static bool make_tree(wide_tree *w, const struct isect_bvh *b, int width)
{
    memset(w, 0, sizeof *w);
    w->width = width;
    w->node_size = width == 4 ? sizeof(node4) : sizeof(node8);
    w->node_cap = b->node_count + 1;
    w->nodes = aligned_alloc(64, w->node_cap * w->node_size);
    w->leaves = aligned_alloc(64, (b->node_count + 1) * sizeof(leaf4));
    if (!w->nodes || !w->leaves)
        return false;
    w->node_count = 1;
    if (b->nodes[0].count) { /* a single leaf: a root with one child */
        for (int i = 0; i < width; i++) {
            for (int r = 0; r < 6; r++)
                *node_box(w, 0, r, i) = (r & 1) ? -INFINITY : INFINITY;
            *node_child(w, 0, i) = EMPTY;
        }
        for (int a = 0; a < 3; a++)
            *node_box(w, 0, 2 * a, 0) = b->nodes[0].lo[a], *node_box(w, 0, 2 * a + 1, 0) = b->nodes[0].hi[a];
        *node_child(w, 0, 0) = LEAF_BIT | add_leaf(w, b, &b->nodes[0]);
    } else {
        collapse(w, b, 0, 0);
    }
    return true;
}

/* ---------------------------------------------------------- kernels */

typedef struct ray_consts {
    float org[3], inv[3];
    int near_row[3], far_row[3];
} ray_consts;

static void ray_setup(const isect_ray *r, ray_consts *q)
{
    for (int a = 0; a < 3; a++) {
        q->org[a] = r->org[a];
        q->inv[a] = 1.0f / r->dir[a];
        const bool neg = q->inv[a] < 0.0f;
        q->near_row[a] = 2 * a + (neg ? 1 : 0);
        q->far_row[a] = 2 * a + (neg ? 0 : 1);
    }
}

/* 4-lane Moller-Trumbore (the same for both widths); closest t in *t */
static bool leaf_test(const leaf4 *l, const isect_ray *r, float tmin, float *t)
{
    const __m128 ox = _mm_set1_ps(r->org[0]), oy = _mm_set1_ps(r->org[1]), oz = _mm_set1_ps(r->org[2]);
    const __m128 dx = _mm_set1_ps(r->dir[0]), dy = _mm_set1_ps(r->dir[1]), dz = _mm_set1_ps(r->dir[2]);
    const __m128 ax = _mm_load_ps(l->v[0][0]), ay = _mm_load_ps(l->v[0][1]), az = _mm_load_ps(l->v[0][2]);
    const __m128 e1x = _mm_sub_ps(_mm_load_ps(l->v[1][0]), ax), e1y = _mm_sub_ps(_mm_load_ps(l->v[1][1]), ay),
                 e1z = _mm_sub_ps(_mm_load_ps(l->v[1][2]), az);
    const __m128 e2x = _mm_sub_ps(_mm_load_ps(l->v[2][0]), ax), e2y = _mm_sub_ps(_mm_load_ps(l->v[2][1]), ay),
                 e2z = _mm_sub_ps(_mm_load_ps(l->v[2][2]), az);
    const __m128 px = _mm_sub_ps(_mm_mul_ps(dy, e2z), _mm_mul_ps(dz, e2y));
    const __m128 py = _mm_sub_ps(_mm_mul_ps(dz, e2x), _mm_mul_ps(dx, e2z));
    const __m128 pz = _mm_sub_ps(_mm_mul_ps(dx, e2y), _mm_mul_ps(dy, e2x));
    const __m128 det = _mm_add_ps(_mm_add_ps(_mm_mul_ps(e1x, px), _mm_mul_ps(e1y, py)), _mm_mul_ps(e1z, pz));
    const __m128 inv = _mm_div_ps(_mm_set1_ps(1.0f), det);
    const __m128 sx = _mm_sub_ps(ox, ax), sy = _mm_sub_ps(oy, ay), sz = _mm_sub_ps(oz, az);
    const __m128 u = _mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(sx, px), _mm_mul_ps(sy, py)), _mm_mul_ps(sz, pz)), inv);
    const __m128 qx = _mm_sub_ps(_mm_mul_ps(sy, e1z), _mm_mul_ps(sz, e1y));
    const __m128 qy = _mm_sub_ps(_mm_mul_ps(sz, e1x), _mm_mul_ps(sx, e1z));
    const __m128 qz = _mm_sub_ps(_mm_mul_ps(sx, e1y), _mm_mul_ps(sy, e1x));
    const __m128 v = _mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, qx), _mm_mul_ps(dy, qy)), _mm_mul_ps(dz, qz)), inv);
    const __m128 tt =
        _mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(e2x, qx), _mm_mul_ps(e2y, qy)), _mm_mul_ps(e2z, qz)), inv);
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f);
    __m128 ok = _mm_and_ps(_mm_cmpge_ps(u, zero), _mm_cmpge_ps(v, zero));
    ok = _mm_and_ps(ok, _mm_cmple_ps(_mm_add_ps(u, v), one));
    ok = _mm_and_ps(ok, _mm_and_ps(_mm_cmpge_ps(tt, _mm_set1_ps(tmin)), _mm_cmplt_ps(tt, _mm_set1_ps(*t))));
    int m = _mm_movemask_ps(ok);
    if (!m)
        return false;
    float ts[4];
    _mm_storeu_ps(ts, tt);
    for (; m; m &= m - 1) {
        const int i = __builtin_ctz((unsigned)m);
        if (ts[i] < *t)
            *t = ts[i];
    }
    return true;
}

typedef struct entry {
    uint32_t ref;
    float t;
} entry;

typedef struct counters {
    unsigned long long nodes, leaves;
} counters;

/* the hit children (mask, entry distances tn[]) pushed far to near */
static inline void push_sorted(const uint32_t *child, unsigned mask, const float *tn, entry *stack, int *sp)
{
    entry e[8];
    int n = 0;
    for (; mask; mask &= mask - 1) {
        const int i = __builtin_ctz(mask);
        entry x = {child[i], tn[i]};
        int j = n++;
        while (j > 0 && e[j - 1].t < x.t) { /* descending t */
            e[j] = e[j - 1];
            j--;
        }
        e[j] = x;
    }
    for (int i = 0; i < n; i++)
        stack[(*sp)++] = e[i];
}

/* The traversal, one definition for both widths (the fairness of the
 * comparison): NAME traverses NODE_T nodes of W children with vector type
 * VEC and the given intrinsics. */
#define DEFINE_TRACE(NAME, NODE_T, W, VEC, SET1, LOAD, SUB, MUL, MAX, MIN, LE_MASK, STORE)                    \
    static float NAME(const wide_tree *w, const isect_ray *r, counters *cn)                                 \
    {                                                                                                        \
        ray_consts q;                                                                                        \
        ray_setup(r, &q);                                                                                    \
        const VEC o[3] = {SET1(q.org[0]), SET1(q.org[1]), SET1(q.org[2])};                                   \
        const VEC iv[3] = {SET1(q.inv[0]), SET1(q.inv[1]), SET1(q.inv[2])};                                  \
        const NODE_T *nodes = w->nodes;                                                                      \
        entry stack[64 * W];                                                                                 \
        int sp = 0;                                                                                          \
        float best = r->tmax;                                                                                \
        stack[sp++] = (entry){0, r->tmin};                                                                   \
        while (sp) {                                                                                         \
            const entry e = stack[--sp];                                                                     \
            if (e.t > best)                                                                                  \
                continue;                                                                                    \
            if (e.ref & LEAF_BIT) {                                                                          \
                cn->leaves++;                                                                                \
                leaf_test(&w->leaves[e.ref & ~LEAF_BIT], r, r->tmin, &best);                                 \
                continue;                                                                                    \
            }                                                                                                \
            cn->nodes++;                                                                                     \
            const NODE_T *n = &nodes[e.ref];                                                                 \
            VEC tn = SET1(r->tmin), tf = SET1(best);                                                         \
            for (int a = 0; a < 3; a++) {                                                                    \
                tn = MAX(MUL(SUB(LOAD(n->b[q.near_row[a]]), o[a]), iv[a]), tn);                              \
                tf = MIN(MUL(SUB(LOAD(n->b[q.far_row[a]]), o[a]), iv[a]), tf);                               \
            }                                                                                                \
            const unsigned mask = LE_MASK(tn, tf);                                                           \
            float t[W];                                                                                      \
            STORE(t, tn);                                                                                    \
            push_sorted(n->child, mask, t, stack, &sp);                                                      \
        }                                                                                                    \
        return best;                                                                                         \
    }

#define LE_MASK4(a, b) ((unsigned)_mm_movemask_ps(_mm_cmple_ps(a, b)))
#define LE_MASK8(a, b) ((unsigned)_mm256_movemask_ps(_mm256_cmp_ps(a, b, _CMP_LE_OQ)))
DEFINE_TRACE(trace4, node4, 4, __m128, _mm_set1_ps, _mm_load_ps, _mm_sub_ps, _mm_mul_ps, _mm_max_ps, _mm_min_ps,
             LE_MASK4, _mm_storeu_ps)
DEFINE_TRACE(trace8, node8, 8, __m256, _mm256_set1_ps, _mm256_load_ps, _mm256_sub_ps, _mm256_mul_ps, _mm256_max_ps,
             _mm256_min_ps, LE_MASK8, _mm256_storeu_ps)

/* ---------------------------------------------------------- driver */

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static isect_ray *read_rays(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    const long sz = ftell(f);
    fseek(f, 0, SEEK_SET);
    isect_ray *r = sz > 0 && sz % 32 == 0 ? malloc((size_t)sz) : NULL;
    if (r && fread(r, 1, (size_t)sz, f) != (size_t)sz) {
        free(r);
        r = NULL;
    }
    fclose(f);
    *n = r ? (size_t)sz / 32 : 0;
    return r;
}

int main(int argc, char **argv)
{
    int repeat = 5;
    const char *mesh_path = NULL;
    const char *ray_paths[16];
    int nray = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--repeat") && i + 1 < argc)
            repeat = atoi(argv[++i]);
        else if (!mesh_path)
            mesh_path = argv[i];
        else if (nray < 16)
            ray_paths[nray++] = argv[i];
    }
    if (!mesh_path || !nray || repeat < 1 || repeat > 64) {
        fprintf(stderr, "usage: width_compare MESH RAYS.rays [RAYS.rays ...] [--repeat K (1-64)]\n");
        return 2;
    }
    tool_mesh mesh;
    char err[512];
    if (!mesh_load(mesh_path, &mesh, err, sizeof err)) {
        fprintf(stderr, "width_compare: %s\n", err);
        return 1;
    }
    setenv("ISECT_KERNEL", "binary", 1); /* keep the binary tree and its leaf copies */
    isect_scene *s;
    if (isect_scene_create(&s) != ISECT_OK ||
        isect_scene_add_triangles(s, mesh.vertices, mesh.vertex_count, 0, mesh.indices, mesh.triangle_count,
                                  ISECT_BUFFER_SHARED, NULL) != ISECT_OK ||
        isect_scene_commit(s, NULL) != ISECT_OK || !s->bvh || !s->bvh->prims) {
        fprintf(stderr, "width_compare: %s\n", isect_last_error());
        return 1;
    }
    wide_tree w[2];
    if (!make_tree(&w[0], s->bvh, 4) || !make_tree(&w[1], s->bvh, 8)) {
        fprintf(stderr, "width_compare: out of memory\n");
        return 1;
    }
    printf("%s: %zu triangles; binary nodes %zu\n", mesh_path, mesh.triangle_count, s->bvh->node_count);
    for (int k = 0; k < 2; k++)
        printf("  %d-wide: %zu nodes (%zu bytes), %zu leaves (%zu bytes)\n", w[k].width, w[k].node_count,
               w[k].node_count * w[k].node_size, w[k].leaf_count, w[k].leaf_count * sizeof(leaf4));
    for (int f = 0; f < nray; f++) {
        size_t n;
        isect_ray *rays = read_rays(ray_paths[f], &n);
        if (!rays) {
            fprintf(stderr, "width_compare: cannot read '%s' (32-byte records)\n", ray_paths[f]);
            return 1;
        }
        float *t[2] = {malloc(n * sizeof(float)), malloc(n * sizeof(float))};
        double tm[2][65];
        counters cn[2];
        for (int r = -1; r < repeat; r++)
            for (int k = 0; k < 2; k++) {
                counters c = {0, 0};
                const double t0 = now();
                for (size_t i = 0; i < n; i++)
                    t[k][i] = k ? trace8(&w[1], &rays[i], &c) : trace4(&w[0], &rays[i], &c);
                const double dt = now() - t0;
                if (r >= 0)
                    tm[k][r] = dt;
                cn[k] = c;
            }
        size_t differ = 0;
        for (size_t i = 0; i < n; i++)
            differ += memcmp(&t[0][i], &t[1][i], sizeof(float)) != 0;
        printf("%s (%zu rays):\n", ray_paths[f], n);
        double m[2];
        for (int k = 0; k < 2; k++) {
            qsort(tm[k], (size_t)repeat, sizeof(double), cmp_double);
            m[k] = (double)n / tm[k][repeat / 2] * 1e-6;
            printf("  %d-wide: %.2f node visits, %.2f leaf visits per ray, %.3f Mrays/s\n", w[k].width,
                   (double)cn[k].nodes / (double)n, (double)cn[k].leaves / (double)n, m[k]);
        }
        printf("  8-wide / 4-wide: %.3f; rays with a different t: %zu\n", m[1] / m[0], differ);
        free(t[0]);
        free(t[1]);
        free(rays);
    }
    return 0;
}
