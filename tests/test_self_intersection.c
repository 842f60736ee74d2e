/*
 * test_self_intersection.c — isect_offset_ray_origin (Wächter & Binder
 * 2019) keeps secondary rays from re-hitting the triangle they leave.
 *
 * For many random primary hits on each scene — the shared bunny and Crytek
 * Sponza (read by tu_load_obj_gz; skipped without ../shared) and generated
 * meshes at coordinates up to 1e6 — the hit point is
 * recomputed from the barycentrics, offset along the geometric normal of the
 * side the secondary ray leaves from (the front, towards the viewer, and the
 * back, for transmission), and a ray with tmin = 0 is traced in a random
 * direction on that side.  Its closest hit must never be the triangle it
 * left.  The rate is printed; the assertion is zero.
 */
#include "internal.h"
#include "testutil.h"


typedef struct mesh {
    float *v;
    uint32_t *ix;
    size_t nv, nt, vcap, tcap;
} mesh;

static void mesh_free(mesh *m)
{
    free(m->v);
    free(m->ix);
    memset(m, 0, sizeof *m);
}

static void push_v(mesh *m, const float p[3])
{
    if (m->nv == m->vcap) {
        m->vcap = m->vcap ? 2 * m->vcap : 1024;
        m->v = realloc(m->v, m->vcap * 3 * sizeof(float));
    }
    memcpy(&m->v[3 * m->nv++], p, 3 * sizeof(float));
}

static void push_t(mesh *m, uint32_t a, uint32_t b, uint32_t c)
{
    if (m->nt == m->tcap) {
        m->tcap = m->tcap ? 2 * m->tcap : 1024;
        m->ix = realloc(m->ix, m->tcap * 3 * sizeof(uint32_t));
    }
    uint32_t *t = &m->ix[3 * m->nt++];
    t[0] = a, t[1] = b, t[2] = c;
}

static bool load_obj_gz(const char *path, mesh *m)
{
    if (!tu_load_obj_gz(path, &m->v, &m->nv, &m->ix, &m->nt))
        return false;
    m->vcap = m->nv, m->tcap = m->nt;
    return true;
}

/* a bumpy height field of n x n quads, side `size`, centred at c */
static void make_terrain(mesh *m, int n, float size, const float c[3], tu_rng *r)
{
    for (int y = 0; y <= n; y++)
        for (int x = 0; x <= n; x++) {
            float p[3] = {c[0] + size * ((float)x / (float)n - 0.5f), c[1] + size * ((float)y / (float)n - 0.5f),
                          c[2] + size * 0.05f * tu_range(r, -1, 1)};
            push_v(m, p);
        }
    for (int y = 0; y < n; y++)
        for (int x = 0; x < n; x++) {
            uint32_t a = (uint32_t)(y * (n + 1) + x), b = a + 1, d = a + (uint32_t)(n + 1), e = d + 1;
            push_t(m, a, b, e);
            push_t(m, a, e, d);
        }
}

/* random triangles of size ~size in a box of side `extent` centred at c */
static void make_soup(mesh *m, size_t count, float size, float extent, const float c[3], tu_rng *r)
{
    for (size_t i = 0; i < count; i++) {
        float base[3];
        for (int k = 0; k < 3; k++)
            base[k] = c[k] + extent * tu_range(r, -0.5f, 0.5f);
        uint32_t first = (uint32_t)m->nv;
        for (int j = 0; j < 3; j++) {
            float p[3];
            for (int k = 0; k < 3; k++)
                p[k] = base[k] + size * tu_range(r, -1, 1);
            push_v(m, p);
        }
        push_t(m, first, first + 1, first + 2);
    }
}

static double dot3(const float a[3], const float b[3])
{
    return (double)a[0] * b[0] + (double)a[1] * b[1] + (double)a[2] * b[2];
}

/* returns the number of self-hits */
static size_t run_scene(const char *name, const mesh *m, size_t nrays, uint64_t seed)
{
    isect_scene *s;
    CHECK_OK(isect_scene_create(&s));
    CHECK_OK(isect_scene_add_triangles(s, m->v, m->nv, 0, m->ix, m->nt, ISECT_BUFFER_SHARED, NULL));
    CHECK_OK(isect_scene_commit(s, NULL));
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(s, &st));
    float c[3], ext = 0.0f;
    for (int k = 0; k < 3; k++) {
        c[k] = 0.5f * (st.bounds_lower[k] + st.bounds_upper[k]);
        float e = st.bounds_upper[k] - st.bounds_lower[k];
        ext = e > ext ? e : ext;
    }
    tu_rng r;
    tu_seed(&r, seed, 3);
    size_t secondary = 0, self = 0, shown = 0;
    for (size_t i = 0; i < nrays; i++) {
        /* a primary ray from outside the box towards a random point in it */
        float d[3], target[3];
        tu_unit_vector(&r, d);
        isect_ray pr;
        for (int k = 0; k < 3; k++) {
            target[k] = c[k] + 0.45f * ext * tu_range(&r, -1, 1);
            pr.org[k] = c[k] + 1.5f * ext * d[k];
            pr.dir[k] = target[k] - pr.org[k];
        }
        pr.tmin = 0.0f, pr.tmax = INFINITY;
        isect_hit h;
        CHECK_OK(isect_intersect1(s, &pr, &h));
        if (h.geom_id == ISECT_INVALID_ID)
            continue;
        const uint32_t *t = &m->ix[3 * (size_t)h.prim_id];
        const float *a = &m->v[3 * t[0]], *b = &m->v[3 * t[1]], *cc = &m->v[3 * t[2]];
        float p[3];
        for (int k = 0; k < 3; k++)
            p[k] = (1.0f - h.u - h.v) * a[k] + h.u * b[k] + h.v * cc[k];
        for (int side = 0; side < 2; side++) {
            /* side 0: back towards the viewer (reflection); 1: through (transmission) */
            float n[3];
            double facing = dot3(h.ng, pr.dir);
            float sgn = (facing < 0.0) == (side == 0) ? 1.0f : -1.0f;
            for (int k = 0; k < 3; k++)
                n[k] = sgn * h.ng[k];
            isect_ray sr;
            isect_offset_ray_origin(p, n, sr.org);
            /* a random direction strictly on n's side; one in four grazing */
            float w[3];
            do {
                tu_unit_vector(&r, w);
                if ((i & 3) == 3) { /* nearly tangent: project onto the plane, keep a sliver */
                    double nn = dot3(n, n), wn = dot3(w, n);
                    for (int k = 0; k < 3; k++)
                        w[k] = (float)(w[k] - (wn / nn) * n[k] + 1e-3 * fabs(wn) / sqrt(nn) * n[k]);
                }
            } while (!(dot3(w, n) > 0.0));
            memcpy(sr.dir, w, sizeof w);
            sr.tmin = 0.0f, sr.tmax = INFINITY;
            isect_hit h2;
            CHECK_OK(isect_intersect1(s, &sr, &h2));
            secondary++;
            if (h2.geom_id == h.geom_id && h2.prim_id == h.prim_id) {
                self++;
                if (shown++ < 3)
                    fprintf(stderr, "%s: self-hit prim %u at t %g: p (%a %a %a) org (%a %a %a) dir (%a %a %a)\n",
                            name, h.prim_id, h2.t, p[0], p[1], p[2], sr.org[0], sr.org[1], sr.org[2], sr.dir[0],
                            sr.dir[1], sr.dir[2]);
            }
        }
    }
    printf("self-intersection: %-22s %8zu triangles, %7zu secondary rays, %zu self-hits (rate %.2g)\n", name,
           m->nt, secondary, self, secondary ? (double)self / (double)secondary : 0.0);
    CHECK(secondary > nrays / 4);
    isect_scene_release(s);
    return self;
}

int main(void)
{
    size_t total_self = 0;
    size_t nrays = tu_scaled(20000);
    tu_rng r;
    tu_seed(&r, 77, 1);
    /* generated scenes: near the origin (the fixed-offset branch of the
     * method), and at 1e2 .. 1e6 (the integer-ulp branch) */
    const float centres[][3] = {{0, 0, 0}, {100, -200, 300}, {1e4f, 1e4f, -1e4f}, {1e6f, -1e6f, 1e6f}};
    for (int i = 0; i < 4; i++) {
        float scale = i == 0 ? 0.05f : fabsf(centres[i][0]) * 0.01f;
        char name[64];
        mesh m = {0};
        make_terrain(&m, 64, scale * 10.0f, centres[i], &r);
        snprintf(name, sizeof name, "terrain at %g", (double)centres[i][0]);
        total_self += run_scene(name, &m, nrays, 10 + (uint64_t)i);
        mesh_free(&m);
        make_soup(&m, 5000, scale * 0.5f, scale * 10.0f, centres[i], &r);
        snprintf(name, sizeof name, "soup at %g", (double)centres[i][0]);
        total_self += run_scene(name, &m, nrays, 20 + (uint64_t)i);
        mesh_free(&m);
    }
    const char *dir = tu_shared_dir();
    if (dir) {
        const char *files[2] = {"bunny.obj.gz", "crytek_sponza.obj.gz"};
        for (int i = 0; i < 2; i++) {
            char path[4200];
            snprintf(path, sizeof path, "%s/scenes/%s", dir, files[i]);
            mesh m = {0};
            if (!load_obj_gz(path, &m)) {
                printf("self-intersection: %s not readable, skipped\n", path);
                mesh_free(&m);
                continue;
            }
            total_self += run_scene(files[i], &m, nrays, 30 + (uint64_t)i);
            mesh_free(&m);
        }
    } else {
        printf("self-intersection: no ../shared, shared scenes skipped\n");
    }
    CHECK(total_self == 0);
    return tu_finish("test_self_intersection");
}
