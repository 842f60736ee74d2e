/*
 * tool_tracecheck — helper of the `isect trace` round-trip test
 * (tests/tool_trace.sh):
 *   tool_tracecheck gen DIR     writes DIR/scene.obj (a generated mesh, one
 *                               quad face included) and DIR/scene.rays
 *   tool_tracecheck check DIR CLOSEST.hits OCCLUDED.hits
 *                               rebuilds the same mesh in memory, calls the
 *                               library directly and requires both files to
 *                               hold exactly its answers (PROTOCOL.md §3)
 * Vertices are printed with %.9g, so the OBJ parses back to the same floats.
 */
#include <isect.h>

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define GRID 24      /* GRID x GRID cells of 2 triangles, a bumpy height field */
#define NRAYS 6000

typedef struct mesh {
    float v[(GRID + 1) * (GRID + 1) * 3 + 4 * 3];
    uint32_t t[(2 * GRID * GRID + 2) * 3];
    size_t nv, nt;
} mesh;

static uint32_t rng_state = 12345u;
static float frand(void) /* [0, 1) */
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return (float)(rng_state >> 8) * 0x1p-24f;
}

static void make_mesh(mesh *m)
{
    m->nv = 0;
    for (int j = 0; j <= GRID; j++)
        for (int i = 0; i <= GRID; i++) {
            float *p = &m->v[3 * m->nv++];
            p[0] = (float)i / GRID * 2.0f - 1.0f;
            p[2] = (float)j / GRID * 2.0f - 1.0f;
            p[1] = 0.15f * sinf(5.0f * p[0]) * cosf(4.0f * p[2]);
        }
    m->nt = 0;
    for (int j = 0; j < GRID; j++)
        for (int i = 0; i < GRID; i++) {
            uint32_t a = (uint32_t)(j * (GRID + 1) + i), b = a + 1, c = a + GRID + 1, d = c + 1;
            uint32_t *t = &m->t[3 * m->nt];
            t[0] = a, t[1] = c, t[2] = b, t[3] = b, t[4] = c, t[5] = d;
            m->nt += 2;
        }
    /* a floating quad above the field: one OBJ face, two fan triangles */
    const float q[4][3] = {{-0.3f, 0.4f, -0.3f}, {0.3f, 0.4f, -0.3f}, {0.3f, 0.45f, 0.3f},
                           {-0.3f, 0.45f, 0.3f}};
    uint32_t base = (uint32_t)m->nv;
    for (int k = 0; k < 4; k++)
        memcpy(&m->v[3 * m->nv++], q[k], sizeof q[k]);
    uint32_t *t = &m->t[3 * m->nt];
    t[0] = base, t[1] = base + 1, t[2] = base + 2;
    t[3] = base, t[4] = base + 2, t[5] = base + 3;
    m->nt += 2;
}

static void make_rays(isect_ray *r)
{
    for (int i = 0; i < NRAYS; i++) {
        float o[3] = {frand() * 3 - 1.5f, 1.0f + frand(), frand() * 3 - 1.5f};
        float target[3] = {frand() * 2 - 1, frand() * 0.5f - 0.2f, frand() * 2 - 1};
        r[i] = (isect_ray){{o[0], o[1], o[2]}, 0.0f,
                           {target[0] - o[0], target[1] - o[1], target[2] - o[2]},
                           i % 3 == 0 ? 0.9f : INFINITY};
        if (i % 7 == 0) /* upward: mostly misses */
            r[i].dir[1] = -r[i].dir[1];
    }
}

static int gen(const char *dir)
{
    static mesh m;
    make_mesh(&m);
    char p[4096];
    snprintf(p, sizeof p, "%s/scene.obj", dir);
    FILE *f = fopen(p, "w");
    if (!f)
        return perror(p), 1;
    fprintf(f, "# tool_tracecheck mesh\n");
    for (size_t i = 0; i < m.nv; i++)
        fprintf(f, "v %.9g %.9g %.9g\n", m.v[3 * i], m.v[3 * i + 1], m.v[3 * i + 2]);
    for (size_t i = 0; i + 2 < m.nt; i++)
        fprintf(f, "f %u %u %u\n", m.t[3 * i] + 1, m.t[3 * i + 1] + 1, m.t[3 * i + 2] + 1);
    const uint32_t *q = &m.t[3 * (m.nt - 2)];
    fprintf(f, "f %u/1 %u/2 %u/3 %u/4\n", q[0] + 1, q[1] + 1, q[2] + 1, q[5] + 1);
    if (fclose(f) != 0)
        return perror(p), 1;
    static isect_ray rays[NRAYS];
    make_rays(rays);
    snprintf(p, sizeof p, "%s/scene.rays", dir);
    f = fopen(p, "wb");
    if (!f || fwrite(rays, sizeof rays[0], NRAYS, f) != NRAYS || fclose(f) != 0)
        return perror(p), 1;
    return 0;
}

typedef struct hit16 {
    float t, u, v;
    uint32_t prim;
} hit16;

static hit16 *read_hits(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return perror(path), NULL;
    hit16 *h = malloc((NRAYS + 1) * sizeof *h);
    size_t n = fread(h, sizeof *h, NRAYS + 1, f);
    fclose(f);
    if (n != NRAYS) {
        fprintf(stderr, "%s: %zu records, expected %d\n", path, n, NRAYS);
        free(h);
        return NULL;
    }
    return h;
}

static int check(const char *dir, const char *closest, const char *occl)
{
    (void)dir;
    static mesh m;
    make_mesh(&m);
    static isect_ray rays[NRAYS];
    make_rays(rays);
    isect_scene *s;
    if (isect_scene_create(&s) != ISECT_OK ||
        isect_scene_add_triangles(s, m.v, m.nv, 0, m.t, m.nt, 0, NULL) != ISECT_OK ||
        isect_scene_commit(s, NULL) != ISECT_OK) {
        fprintf(stderr, "library: %s\n", isect_last_error());
        return 1;
    }
    hit16 *hc = read_hits(closest), *ho = read_hits(occl);
    if (!hc || !ho)
        return 1;
    int bad = 0, nhit = 0, nocc = 0;
    for (int i = 0; i < NRAYS; i++) {
        isect_hit h;
        bool occ;
        isect_intersect1(s, &rays[i], &h);
        isect_occluded1(s, &rays[i], &occ);
        hit16 want = h.t == INFINITY ? (hit16){INFINITY, 0, 0, 0xFFFFFFFFu}
                                     : (hit16){h.t, h.u, h.v, h.prim_id};
        hit16 wocc = occ ? (hit16){0, 0, 0, 0} : (hit16){INFINITY, 0, 0, 0xFFFFFFFFu};
        nhit += h.t != INFINITY;
        nocc += occ;
        if (memcmp(&want, &hc[i], sizeof want) != 0 && bad++ < 5)
            fprintf(stderr, "ray %d closest: file (%g %g %g %u), library (%g %g %g %u)\n", i,
                    hc[i].t, hc[i].u, hc[i].v, hc[i].prim, want.t, want.u, want.v, want.prim);
        if (memcmp(&wocc, &ho[i], sizeof wocc) != 0 && bad++ < 5)
            fprintf(stderr, "ray %d occluded: file (%g %u), library %d\n", i, ho[i].t, ho[i].prim,
                    occ);
    }
    isect_scene_release(s);
    free(hc);
    free(ho);
    printf("%d rays: %d hits, %d occluded, %d mismatches\n", NRAYS, nhit, nocc, bad);
    /* the test is only meaningful if both kinds of answer occur */
    if (nhit < NRAYS / 10 || nhit > NRAYS - NRAYS / 20) {
        fprintf(stderr, "unexpected hit count %d\n", nhit);
        return 1;
    }
    return bad != 0;
}

int main(int argc, char **argv)
{
    if (argc == 3 && !strcmp(argv[1], "gen"))
        return gen(argv[2]);
    if (argc == 5 && !strcmp(argv[1], "check"))
        return check(argv[2], argv[3], argv[4]);
    fprintf(stderr, "usage: tool_tracecheck gen DIR | check DIR CLOSEST.hits OCCLUDED.hits\n");
    return 2;
}
