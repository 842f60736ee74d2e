/*
 * test_bvh_mesh.c — the BVH against the scan on the shared real meshes
 * (bunny, wuson, spider, box quads; skipped cleanly without ../shared):
 * every quality, the binary traversal and the wide one, validator on every
 * tree; camera rays from several viewpoints and random rays, a subset of
 * them against the scan (byte-identical hits, equal any-hit), all of them
 * across the BVH variants (which must agree with each other just as
 * exactly).  The meshes are read by tu_load_obj_gz (testutil_obj.c).
 */
#define _POSIX_C_SOURCE 200809L
#include "test_bvh_common.h"


static void test_mesh(const char *dir, const char *file, tu_rng *rng)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/scenes/%s", dir, file);
    tscene t = {0};
    float *v;
    uint32_t *ix;
    size_t nv, nt;
    if (!tu_load_obj_gz(path, &v, &nv, &ix, &nt)) {
        printf("%s: not readable, skipped\n", path);
        return;
    }
    t.mesh_count = 1;
    t.verts[0] = v, t.vcount[0] = nv, t.idx[0] = ix, t.tcount[0] = nt;
    t.order[t.ngeoms++] = 't';

    isect_build_options so = scan_opts();
    isect_scene *ref = ts_build(&t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(ref, &st));
    /* the scan is O(n) per ray: its subset keeps rays x triangles ~ 1e8 */
    size_t nref = tu_scaled((size_t)(1.5e8 / (double)(nt + 1)));
    if (nref > 6000)
        nref = 6000;
    size_t nall = tu_scaled(60000);
    isect_ray *rays = malloc(nall * sizeof *rays);
    size_t ncam = nall / 2 / 3;
    for (int c = 0; c < 3; c++)
        gen_camera_rays(rng, &st, rays + c * ncam, ncam);
    gen_random_rays(rng, &st, rays + 3 * ncam, nall - 3 * ncam);
    /* secondary rays: from the camera rays' hits (offset off the surface),
     * in random directions, like the protocol's diffuse and shadow sets;
     * they leave large triangles near others, where the watertight t
     * cancels most */
    {
        isect_hit *h = malloc(ncam * sizeof *h);
        isect_build_options go = bvh_opts(ISECT_BUILD_DEFAULT, 0, 0);
        isect_scene *gen = ts_build(&t, &go); /* only to place the origins */
        CHECK_OK(isect_intersect(gen, rays, h, ncam, 0));
        isect_scene_release(gen);
        size_t k = 3 * ncam;
        for (size_t i = 0; i < ncam && k < nall; i++) {
            if (h[i].geom_id == ISECT_INVALID_ID || (i % 3) != 0)
                continue;
            float p[3], n[3], o[3];
            isect_hit_position(&rays[i], &h[i], p);
            memcpy(n, h[i].ng, sizeof n);
            float dn = n[0] * rays[i].dir[0] + n[1] * rays[i].dir[1] + n[2] * rays[i].dir[2];
            if (dn > 0.0f)
                n[0] = -n[0], n[1] = -n[1], n[2] = -n[2];
            isect_offset_ray_origin(p, n, o);
            isect_ray *r = &rays[k++];
            memcpy(r->org, o, sizeof o);
            tu_unit_vector(rng, r->dir);
            if (r->dir[0] * n[0] + r->dir[1] * n[1] + r->dir[2] * n[2] < 0.0f)
                r->dir[0] = -r->dir[0], r->dir[1] = -r->dir[1], r->dir[2] = -r->dir[2];
            r->tmin = 0.0f;
            r->tmax = (k % 2) ? INFINITY : 0.5f * (st.bounds_upper[0] - st.bounds_lower[0]);
        }
        free(h);
    }
    /* the scan subset: every k-th ray, plus the secondary rays' share twice */
    size_t step = nall / nref ? nall / nref : 1;
    size_t nsub = (nall + step - 1) / step;
    isect_ray *sub = malloc(2 * nsub * sizeof *sub);
    for (size_t i = 0; i < nsub; i++)
        sub[i] = rays[i * step];
    for (size_t i = 0; i < nsub / 2 && 3 * ncam + i * step + 1 < nall; i++)
        sub[nsub + i] = rays[3 * ncam + i * step + 1];
    nsub += nsub / 2;
    answers ref_sub = answers_of(ref, sub, nsub);
    isect_scene_release(ref);

    answers first = {0};
    const isect_build_quality qs[3] = {ISECT_BUILD_DEFAULT, ISECT_BUILD_FAST, ISECT_BUILD_HIGH};
    for (int i = 0; i < 4; i++) {
        bool binary = i < 3;
        isect_build_options o = bvh_opts(qs[i % 3], i == 1 ? 2 : 0, 0);
        use_binary_traversal(binary);
        isect_scene *s = ts_build(&t, &o);
        use_binary_traversal(false);
        char what[128];
        snprintf(what, sizeof what, "%s q%d %s", file, (int)qs[i % 3], binary ? "binary" : "wide");
        check_valid(s, what);
        isect_scene_stats bs;
        CHECK_OK(isect_scene_get_stats(s, &bs));
        printf("%s: %zu triangles, build %.1f ms, nodes %zu, depth %zu, SAH %.2f; %zu rays vs scan, %zu across "
               "variants\n",
               what, nt, 1e3 * bs.build_seconds, bs.node_count, bs.max_depth, bs.sah_cost, nsub, nall);
        diff_answers(&ref_sub, s, sub, what);
        if (i == 0) {
            first = answers_of(s, rays, nall);
            CHECK(answers_hits(&first) > 0);
        } else {
            diff_answers(&first, s, rays, what);
        }
        isect_scene_release(s);
    }
    answers_free(&first);
    answers_free(&ref_sub);
    free(sub);
    free(rays);
    ts_free(&t);
}

int main(void)
{
    const char *dir = tu_shared_dir();
    if (!dir) {
        printf("test_bvh_mesh: no shared directory, skipped\n");
        return TU_SKIP;
    }
    tu_rng rng;
    tu_seed(&rng, 0x3E5, 11);
    const char *files[] = {"bunny.obj.gz", "assimp_wuson.obj.gz", "assimp_spider.obj.gz", "assimp_box_quads.obj.gz",
                           "crytek_sponza.obj.gz"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++)
        test_mesh(dir, files[i], &rng);
    return tu_finish("test_bvh_mesh");
}
