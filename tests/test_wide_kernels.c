/*
 * test_wide_kernels.c — every traversal kernel this CPU can run (scalar,
 * AVX2, AVX-512), forced one by one through ISECT_KERNEL, against the
 * reference scan: the same hit record, byte for byte (geom_id, prim_id,
 * t, u, v, the normal), for closest hits, the same answer for any-hit, on
 * random scenes of several kinds and distributions, with random rays, rays
 * aimed exactly at vertices and edge points (which exercise the
 * double-precision fallback of the watertight test), axis-parallel rays and
 * camera rays; and on a shared mesh.
 */
#define _POSIX_C_SOURCE 200809L /* setenv */
#include "testutil.h"
#include "wide.h"


typedef struct scene_data {
    float *verts;
    uint32_t *tris;
    size_t nv, nt;
    float *spheres;
    size_t ns;
} scene_data;

static void free_data(scene_data *d)
{
    free(d->verts);
    free(d->tris);
    free(d->spheres);
    memset(d, 0, sizeof *d);
}

enum { DIST_UNIFORM, DIST_CLUSTERED, DIST_THIN, DIST_GRID };

/* Random triangles; DIST_GRID makes a closed-ish height field with shared
 * vertices (many rays meet shared edges). */
static void make_triangles(scene_data *d, tu_rng *rng, size_t n, int dist)
{
    if (dist == DIST_GRID) {
        size_t side = 2;
        while ((side - 1) * (side - 1) * 2 < n)
            side++;
        d->nv = side * side;
        d->nt = (side - 1) * (side - 1) * 2;
        d->verts = malloc(d->nv * 12);
        d->tris = malloc(d->nt * 12);
        for (size_t y = 0; y < side; y++)
            for (size_t x = 0; x < side; x++) {
                float *v = d->verts + 3 * (y * side + x);
                v[0] = (float)x / (float)(side - 1) * 2.0f - 1.0f;
                v[1] = 0.1f * tu_uniform(rng);
                v[2] = (float)y / (float)(side - 1) * 2.0f - 1.0f;
            }
        size_t t = 0;
        for (size_t y = 0; y + 1 < side; y++)
            for (size_t x = 0; x + 1 < side; x++) {
                uint32_t a = (uint32_t)(y * side + x), b = a + 1, c = a + (uint32_t)side, e = c + 1;
                uint32_t *q = d->tris + 3 * t;
                q[0] = a, q[1] = b, q[2] = e, q[3] = a, q[4] = e, q[5] = c;
                t += 2;
            }
        return;
    }
    d->nv = 3 * n;
    d->nt = n;
    d->verts = malloc(d->nv * 12);
    d->tris = malloc(d->nt * 12);
    float centers[8][3];
    for (int c = 0; c < 8; c++)
        for (int k = 0; k < 3; k++)
            centers[c][k] = tu_range(rng, -1, 1);
    for (size_t i = 0; i < n; i++) {
        float c[3], size = 0.05f;
        if (dist == DIST_CLUSTERED) {
            int k = (int)(tu_next(rng) % 8);
            for (int a = 0; a < 3; a++)
                c[a] = centers[k][a] + tu_range(rng, -0.1f, 0.1f);
            size = 0.02f;
        } else {
            for (int a = 0; a < 3; a++)
                c[a] = tu_range(rng, -1, 1);
        }
        for (int k = 0; k < 3; k++) {
            float *v = d->verts + 9 * i + 3 * k;
            for (int a = 0; a < 3; a++)
                v[a] = c[a] + tu_range(rng, -size, size);
            if (dist == DIST_THIN && k == 1)
                v[0] += tu_range(rng, -1.5f, 1.5f); /* long thin slivers */
        }
        uint32_t *q = d->tris + 3 * i;
        q[0] = (uint32_t)(3 * i), q[1] = (uint32_t)(3 * i + 1), q[2] = (uint32_t)(3 * i + 2);
    }
}

static void make_spheres(scene_data *d, tu_rng *rng, size_t n, bool nested)
{
    d->ns = n;
    d->spheres = malloc(n * 16);
    for (size_t i = 0; i < n; i++) {
        float *s = d->spheres + 4 * i;
        if (nested) {
            s[0] = s[1] = s[2] = 0.0f;
            s[3] = 0.05f + 1.5f * (float)(i + 1) / (float)n;
        } else {
            for (int a = 0; a < 3; a++)
                s[a] = tu_range(rng, -1, 1);
            s[3] = tu_range(rng, 0.001f, 0.08f);
        }
    }
}

/* user geometry: axis-aligned cubes centred on sphere records (the sphere
 * data reinterpreted), intersected by the slab method in double */
static void cube_bounds(void *user, uint32_t prim, float lo[3], float hi[3])
{
    const float *s = (const float *)user + 4 * prim;
    for (int a = 0; a < 3; a++)
        lo[a] = s[a] - s[3], hi[a] = s[a] + s[3];
}

static bool cube_intersect(void *user, uint32_t prim, const isect_ray *ray, isect_hit *hit)
{
    const float *s = (const float *)user + 4 * prim;
    double t0 = ray->tmin, t1 = ray->tmax;
    int axis = -1;
    for (int a = 0; a < 3; a++) {
        double lo = (double)(s[a] - s[3]), hi = (double)(s[a] + s[3]);
        if (ray->dir[a] == 0.0f) {
            if (ray->org[a] < lo || ray->org[a] > hi)
                return false;
            continue;
        }
        double ta = (lo - ray->org[a]) / ray->dir[a], tb = (hi - ray->org[a]) / ray->dir[a];
        if (ta > tb) {
            double x = ta;
            ta = tb;
            tb = x;
        }
        if (ta > t0)
            t0 = ta, axis = a;
        if (tb < t1)
            t1 = tb;
    }
    if (t0 > t1 || axis < 0)
        return false;
    hit->t = (float)t0;
    if (!(hit->t >= ray->tmin && hit->t <= ray->tmax))
        return false;
    hit->u = hit->v = 0.0f;
    hit->ng[0] = hit->ng[1] = hit->ng[2] = 0.0f;
    hit->ng[axis] = 1.0f;
    return true;
}

static isect_scene *build(const scene_data *d, const scene_data *user, isect_accel accel,
                          isect_build_quality q, unsigned leaf)
{
    isect_scene *s;
    if (isect_scene_create(&s) != ISECT_OK)
        return NULL;
    if (d->nt)
        CHECK_OK(isect_scene_add_triangles(s, d->verts, d->nv, 0, d->tris, d->nt, 0, NULL));
    if (d->ns)
        CHECK_OK(isect_scene_add_spheres(s, d->spheres, d->ns, 0, 0, NULL));
    if (user && user->ns) {
        isect_user_geometry g = {cube_bounds, cube_intersect, NULL, user->spheres};
        CHECK_OK(isect_scene_add_user(s, &g, user->ns, NULL));
    }
    isect_build_options o;
    isect_build_options_init(&o);
    o.accel = accel;
    o.quality = q;
    o.max_leaf_size = leaf;
    CHECK_OK(isect_scene_commit(s, &o));
    return s;
}

/* Rays: random origins/directions, aimed at vertices and edge midpoints,
 * axis-parallel, and from a camera. */
static isect_ray *make_rays(const scene_data *d, tu_rng *rng, size_t n)
{
    isect_ray *rays = malloc(n * sizeof *rays);
    for (size_t i = 0; i < n; i++) {
        isect_ray *r = &rays[i];
        int kind = (int)(i % 5);
        float o[3], target[3];
        tu_unit_vector(rng, o);
        for (int a = 0; a < 3; a++)
            o[a] *= 3.0f;
        if ((kind == 1 || kind == 2) && d->nt) {
            const uint32_t *t = d->tris + 3 * (tu_next(rng) % d->nt);
            const float *p = d->verts + 3 * t[0], *q = d->verts + 3 * t[1];
            for (int a = 0; a < 3; a++)
                target[a] = kind == 1 ? p[a] : 0.5f * (p[a] + q[a]);
        } else {
            for (int a = 0; a < 3; a++)
                target[a] = tu_range(rng, -1, 1);
        }
        memcpy(r->org, o, sizeof o);
        for (int a = 0; a < 3; a++)
            r->dir[a] = target[a] - o[a];
        if (kind == 3) { /* axis-parallel: two zero components */
            int axis = (int)(tu_next(rng) % 3);
            for (int a = 0; a < 3; a++)
                if (a != axis)
                    r->dir[a] = 0.0f, r->org[a] = target[a];
        }
        if (kind == 4) { /* camera: from a fixed eye, through a pixel */
            r->org[0] = 0.3f, r->org[1] = 0.4f, r->org[2] = 3.0f;
            r->dir[0] = tu_range(rng, -0.4f, 0.4f);
            r->dir[1] = tu_range(rng, -0.4f, 0.4f);
            r->dir[2] = -1.0f;
        }
        r->tmin = (i % 7 == 0) ? 0.5f : 0.0f;
        r->tmax = (i % 11 == 0) ? 1.0f : INFINITY;
    }
    return rays;
}

static long compare_scene(const char *label, const scene_data *d, const scene_data *user,
                          size_t nrays, uint64_t seed)
{
    tu_rng rng;
    tu_seed(&rng, seed, 7);
    isect_ray *rays = make_rays(d, &rng, nrays);
    isect_hit *ref = malloc(nrays * sizeof *ref), *got = malloc(nrays * sizeof *got);
    bool *ref_occ = malloc(nrays), *got_occ = malloc(nrays);
    isect_scene *scan = build(d, user, ISECT_ACCEL_SCAN, ISECT_BUILD_DEFAULT, 0);
    CHECK_OK(isect_intersect(scan, rays, ref, nrays, 0));
    CHECK_OK(isect_occluded(scan, rays, ref_occ, nrays, 0));
    isect_scene_release(scan);
    long bad_total = 0;
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    static const isect_build_quality qualities[3] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    for (int k = 0; kernels[k]; k++) {
        setenv("ISECT_KERNEL", kernels[k]->name, 1);
        for (int qi = 0; qi < 3; qi++) {
            unsigned leaf = qi == 2 ? 16 : 0;
            isect_scene *s = build(d, user, ISECT_ACCEL_BVH, qualities[qi], leaf);
            CHECK_OK(isect_intersect(s, rays, got, nrays, 0));
            CHECK_OK(isect_occluded(s, rays, got_occ, nrays, 0));
            long bad = 0;
            for (size_t i = 0; i < nrays; i++) {
                /* the whole record: t, u, v, the normal, the ids */
                bool same = memcmp(&ref[i], &got[i], sizeof ref[i]) == 0 && ref_occ[i] == got_occ[i];
                if (!same && bad++ < 3)
                    fprintf(stderr,
                            "%s kernel %s quality %d ray %zu: scan (%u,%u,t=%.9g) bvh (%u,%u,t=%.9g) occ %d/%d\n",
                            label, kernels[k]->name, qi, i, ref[i].geom_id, ref[i].prim_id, ref[i].t,
                            got[i].geom_id, got[i].prim_id, got[i].t, ref_occ[i], got_occ[i]);
                /* occlusion must agree with the closest hit's hit/miss */
                if (got_occ[i] != (got[i].geom_id != ISECT_INVALID_ID) && bad++ < 3)
                    fprintf(stderr, "%s ray %zu: occluded disagrees with closest hit\n", label, i);
                /* the single-ray calls (the kernels' per-ray entries; the
                 * batches have their own loop) give the same records */
                if (i % 4 == 0) {
                    isect_hit one;
                    bool one_occ;
                    CHECK_OK(isect_intersect1(s, &rays[i], &one));
                    CHECK_OK(isect_occluded1(s, &rays[i], &one_occ));
                    if ((memcmp(&one, &got[i], sizeof one) != 0 || one_occ != got_occ[i]) && bad++ < 3)
                        fprintf(stderr, "%s kernel %s ray %zu: isect_intersect1 (%u,%u,t=%.9g) occ %d, batch occ %d\n",
                                label, kernels[k]->name, i, one.geom_id, one.prim_id, one.t, one_occ, got_occ[i]);
                }
            }
            CHECK_MSG(bad == 0, "%s: kernel %s quality %d: %ld of %zu rays differ from the scan", label,
                      kernels[k]->name, qi, bad, nrays);
            bad_total += bad;
            isect_scene_release(s);
        }
    }
    unsetenv("ISECT_KERNEL");
    free(rays), free(ref), free(got), free(ref_occ), free(got_occ);
    return bad_total;
}

/* The collapse runs subtrees as tasks on the build threads: the wide tree
 * must be byte for byte the same for every thread count and quality. */
static void same_tree_any_threads(tu_rng *rng)
{
    scene_data d = {0};
    make_triangles(&d, rng, tu_scaled(60000), DIST_CLUSTERED);
    make_spheres(&d, rng, 300, false);
    static const isect_build_quality qs[] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    for (int qi = 0; qi < 3; qi++) {
        isect_scene *ref = NULL;
        for (unsigned th = 1; th <= 3; th++) {
            isect_scene *s;
            CHECK_OK(isect_scene_create(&s));
            CHECK_OK(isect_scene_add_triangles(s, d.verts, d.nv, 0, d.tris, d.nt, 0, NULL));
            CHECK_OK(isect_scene_add_spheres(s, d.spheres, d.ns, 0, 0, NULL));
            isect_build_options o;
            isect_build_options_init(&o);
            o.quality = qs[qi];
            o.threads = th;
            CHECK_OK(isect_scene_commit(s, &o));
            char msg[256];
            CHECK_MSG(isect__wide_validate(s, msg, sizeof msg) == ISECT_OK, "quality %d, %u threads: %s",
                      (int)qs[qi], th, msg);
            if (!ref) {
                ref = s;
                continue;
            }
            const isect_wide_bvh *a = ref->wide, *b = s->wide;
            bool same = a->node_count == b->node_count && a->block_count == b->block_count &&
                        a->root == b->root && a->root_aux == b->root_aux &&
                        memcmp(a->nodes, b->nodes, a->node_count * sizeof *a->nodes) == 0 &&
                        memcmp(a->blocks, b->blocks, a->block_count * sizeof *a->blocks) == 0;
            CHECK_MSG(same, "quality %d: the wide tree built on %u threads differs from 1 thread's",
                      (int)qs[qi], th);
            /* the binary tree's statistics too (summed per subtree on the
             * build threads, merged in a fixed order) */
            isect_scene_stats sa, sb;
            CHECK_OK(isect_scene_get_stats(ref, &sa));
            CHECK_OK(isect_scene_get_stats(s, &sb));
            CHECK_MSG(memcmp(&sa.sah_cost, &sb.sah_cost, sizeof sa.sah_cost) == 0 &&
                          sa.leaf_count == sb.leaf_count && sa.node_count == sb.node_count &&
                          sa.max_depth == sb.max_depth && sa.max_leaf_primitives == sb.max_leaf_primitives,
                      "quality %d: the statistics on %u threads differ from 1 thread's (SAH %.17g, %.17g)",
                      (int)qs[qi], th, sa.sah_cost, sb.sah_cost);
            isect_scene_release(s);
        }
        printf("quality %d: %zu wide nodes, %zu blocks, the same on 1-3 build threads\n", (int)qs[qi],
               ref->wide->node_count, ref->wide->block_count);
        isect_scene_release(ref);
    }
    free_data(&d);
}

int main(void)
{
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    printf("kernels:");
    for (int k = 0; kernels[k]; k++)
        printf(" %s", kernels[k]->name);
    printf(" (default %s)\n", isect__wide_select_kernel()->name);

    tu_rng rng;
    tu_seed(&rng, 42, 1);
    static const size_t sizes[] = {1, 7, 100, 3000, 40000};
    static const char *names[] = {"uniform", "clustered", "thin", "grid"};
    for (int dist = 0; dist < 4; dist++)
        for (size_t si = 0; si < sizeof sizes / sizeof sizes[0]; si++) {
            size_t n = sizes[si];
            if (n > 3000 && tu_scale() < 1.0)
                continue;
            scene_data d = {0};
            make_triangles(&d, &rng, n, dist);
            char label[64];
            snprintf(label, sizeof label, "%s/%zu", names[dist], n);
            compare_scene(label, &d, NULL, n > 3000 ? 2000 : 3000, 1000 + si);
            free_data(&d);
        }
    /* mixed kinds: triangles, spheres (also nested), user cubes */
    for (int nested = 0; nested < 2; nested++) {
        scene_data d = {0}, user = {0};
        make_triangles(&d, &rng, 2000, DIST_UNIFORM);
        make_spheres(&d, &rng, nested ? 40 : 500, nested);
        make_spheres(&user, &rng, 300, false);
        compare_scene(nested ? "mixed-nested" : "mixed", &d, &user, 3000, 77);
        free_data(&d);
        free_data(&user);
    }
    same_tree_any_threads(&rng);
    const char *shared = tu_shared_dir();
    if (shared) {
        char path[4096];
        snprintf(path, sizeof path, "%s/scenes/assimp_wuson.obj.gz", shared);
        scene_data d = {0};
        if (tu_load_obj_gz(path, &d.verts, &d.nv, &d.tris, &d.nt)) {
            compare_scene("wuson", &d, NULL, tu_scaled(4000), 5);
        } else {
            CHECK_MSG(false, "could not read %s", path);
        }
        free_data(&d);
    } else {
        printf("../shared not found: shared-scene part skipped\n");
    }
    return tu_finish("test_wide_kernels");
}
