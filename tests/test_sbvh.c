/*
 * test_sbvh.c — spatial splits (ISECT_BUILD_HIGH, src/bvh_sbvh.c): HIGH
 * scenes pass both validators (the binary tree's and the wide tree's), every
 * query returns the reference scan's hit byte for byte (random triangle
 * soups, long thin diagonal triangles, axis-aligned triangle grids lying on
 * bin boundaries hit by rays along those planes, mixed with spheres and
 * user boxes; every wide kernel and the binary traversal), the split budget
 * bounds the reference count, a negative budget gives the plain tree, the
 * build is the same for any thread count, the validator reports corrupted
 * trees, and Crytek Sponza from the shared scenes (skipped without them).
 * The scenes are built both with spatial splits tried at every node and with
 * the default handoff of small subtrees to the binned builder.  DEFAULT's
 * spatial splits in its top levels (src/bvh_spatial.c): against the scan
 * with every kernel, the same tree for 1, 2 and 3 threads, the budget.
 * Sizes shrink with ISECT_TEST_SCALE.
 */
#define _POSIX_C_SOURCE 200809L /* setenv */
#include "test_bvh_common.h"
#include "bvh_spatial.h"
#include "wide.h"


static isect_build_options high_opts(float budget, unsigned leaf, unsigned threads)
{
    isect_build_options o = bvh_opts(ISECT_BUILD_HIGH, leaf, threads);
    o.split_budget = budget;
    return o;
}

/* long thin triangles along random diagonal directions across the cube */
static void ts_diagonal(tscene *t, tu_rng *rng, size_t n, float len)
{
    float *v;
    uint32_t *ix;
    ts_add_mesh(t, 3 * n, n, &v, &ix);
    for (size_t i = 0; i < n; i++) {
        float c[3], d[3];
        for (int k = 0; k < 3; k++)
            c[k] = tu_range(rng, -1.0f, 1.0f);
        tu_unit_vector(rng, d);
        float *p = &v[9 * i];
        for (int k = 0; k < 3; k++) {
            p[k] = c[k] - 0.5f * len * d[k];
            p[3 + k] = c[k] + 0.5f * len * d[k];
            p[6 + k] = c[k] + tu_range(rng, -0.01f, 0.01f);
        }
        for (int j = 0; j < 3; j++)
            ix[3 * i + j] = (uint32_t)(3 * i + j);
    }
}

/* a building: floors (y = const, two triangles each across the whole
 * [-1,1]^2 in x and z, slightly tilted) and the four walls, with n small
 * triangles in between: the big triangles overlap every object split,
 * the scenes spatial splits are for (Crytek Sponza's floors and walls) */
static void ts_building(tscene *t, tu_rng *rng, size_t n)
{
    ts_soup(t, rng, n, 0, 1.0f);
    const int floors = 5, quads = floors + 4;
    float *v;
    uint32_t *ix;
    ts_add_mesh(t, 4 * (size_t)quads, 2 * (size_t)quads, &v, &ix);
    for (int q = 0; q < quads; q++) {
        float *p = &v[12 * q];
        for (int c = 0; c < 4; c++) {
            const float a = (c & 1) ? 1.0f : -1.0f, b = (c & 2) ? 1.0f : -1.0f;
            if (q < floors) {
                const float y = -1.0f + 2.0f * (float)q / (float)(floors - 1);
                p[3 * c] = a, p[3 * c + 1] = y + 0.01f * a * b, p[3 * c + 2] = b;
            } else {
                const int w = q - floors, axis = w / 2 ? 2 : 0;
                const float side = (w % 2) ? 1.0f : -1.0f;
                p[3 * c + axis] = side + tu_range(rng, -0.01f, 0.01f);
                p[3 * c + 1] = a;
                p[3 * c + (2 - axis)] = b;
            }
        }
        uint32_t bq = (uint32_t)(4 * q);
        uint32_t *f = &ix[6 * q];
        f[0] = bq, f[1] = bq + 1, f[2] = bq + 3, f[3] = bq, f[4] = bq + 3, f[5] = bq + 2;
    }
}

/* axis-aligned unit squares (two triangles each) in the planes x, y or z =
 * k / 8 for k in 0..8 of [0,1]^3, corners on the grid of eighths: their
 * planes are bin boundaries of the root (32 bins over [0,1]) */
static void ts_axis_grid(tscene *t, tu_rng *rng, size_t quads)
{
    float *v;
    uint32_t *ix;
    ts_add_mesh(t, 4 * quads, 2 * quads, &v, &ix);
    for (size_t q = 0; q < quads; q++) {
        int axis = (int)(q % 3), u = (axis + 1) % 3, w = (axis + 2) % 3;
        float plane = (float)(tu_next(rng) % 9) / 8.0f;
        float u0 = (float)(tu_next(rng) % 8) / 8.0f, w0 = (float)(tu_next(rng) % 8) / 8.0f;
        float size = (float)(1 + tu_next(rng) % 4) / 8.0f;
        float *p = &v[12 * q];
        for (int c = 0; c < 4; c++) {
            p[3 * c + axis] = plane;
            p[3 * c + u] = fminf(1.0f, u0 + ((c & 1) ? size : 0.0f));
            p[3 * c + w] = fminf(1.0f, w0 + ((c & 2) ? size : 0.0f));
        }
        uint32_t b = (uint32_t)(4 * q);
        uint32_t *f = &ix[6 * q];
        f[0] = b, f[1] = b + 1, f[2] = b + 3, f[3] = b, f[4] = b + 3, f[5] = b + 2;
    }
}

/* rays along the grid planes: axis-parallel rays whose origins lie on the
 * eighths (and the 32nds) grid, exactly in the planes of the squares and of
 * the root's bin boundaries; and rays aimed at corners and edge points */
static void gen_plane_rays(tu_rng *rng, isect_ray *rays, size_t n, const tscene *t)
{
    for (size_t i = 0; i < n; i++) {
        isect_ray *r = &rays[i];
        int axis = (int)(tu_next(rng) % 3);
        float den = (i % 2) ? 8.0f : 32.0f;
        for (int k = 0; k < 3; k++) {
            r->org[k] = (float)(tu_next(rng) % ((unsigned)den + 1)) / den;
            r->dir[k] = 0.0f;
        }
        if (i % 3 == 0) {
            /* in a plane, diagonal within it */
            int u = (axis + 1) % 3;
            r->org[u] = -0.5f;
            r->dir[u] = 1.0f;
            r->dir[(axis + 2) % 3] = tu_range(rng, -1.0f, 1.0f);
        } else {
            r->org[axis] = (i % 4 < 2) ? -0.5f : 1.5f;
            r->dir[axis] = (i % 4 < 2) ? 1.0f : -1.0f;
        }
        if (i % 5 == 4 && t->mesh_count) {
            /* towards a corner or an edge midpoint of a random triangle */
            int m = (int)(tu_next(rng) % (unsigned)t->mesh_count);
            const uint32_t *f = t->idx[m] + 3 * (tu_next(rng) % t->tcount[m]);
            const float *a = t->verts[m] + 3 * f[0], *b = t->verts[m] + 3 * f[1];
            for (int k = 0; k < 3; k++) {
                float target = (i % 2) ? a[k] : 0.5f * (a[k] + b[k]);
                r->org[k] = tu_range(rng, -1.5f, 2.5f);
                r->dir[k] = target - r->org[k];
            }
        }
        r->tmin = 0.0f;
        r->tmax = INFINITY;
    }
}

/* rays[0, n) for scene t, a third each: random (origins inside the scene
 * too), from cameras around it, and along its grid planes; returns the
 * scene's statistics (the scan's) */
static isect_scene_stats mixed_rays(tu_rng *rng, const tscene *t, isect_ray *rays, size_t n)
{
    isect_build_options so = scan_opts();
    isect_scene *scan = ts_build(t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(scan, &st));
    isect_scene_release(scan);
    const size_t third = n / 3;
    gen_random_rays(rng, &st, rays, third);
    gen_camera_rays(rng, &st, rays + third, third);
    gen_plane_rays(rng, rays + 2 * third, n - 2 * third, t);
    return st;
}

static size_t valid_count(const isect_scene_stats *st) { return st->primitive_count - st->invalid_primitive_count; }

/* HIGH on scene t: both trees validated, every kernel and the binary
 * traversal against the scan on the rays; returns the reference count */
static size_t check_scene(const char *name, const tscene *t, const isect_ray *rays, size_t n)
{
    answers ref = scan_answers(t, rays, n);
    size_t refs = 0;
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    int variants = 1;
    while (kernels[variants - 1])
        variants++;
    for (int v = 0; v < variants; v++) {
        const bool binary = kernels[v] == NULL;
        if (binary)
            use_binary_traversal(true);
        else
            setenv("ISECT_KERNEL", kernels[v]->name, 1);
        isect_build_options o = high_opts(0.0f, v % 2 ? 2 : 0, 1);
        isect_scene *s = ts_build(t, &o);
        use_binary_traversal(false);
        char what[160];
        snprintf(what, sizeof what, "%s HIGH %s%s", name, binary ? "binary" : kernels[v]->name,
                 binary ? "" : " (wide)");
        CHECK(binary == (s->wide == NULL));
        check_valid(s, what);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.reference_count >= valid_count(&st));
        CHECK(st.reference_count <= (size_t)(1.5 * (double)valid_count(&st)));
        if (v == 0) {
            refs = st.reference_count;
            printf("%s: %zu primitives, %zu references (%.3f per primitive), SAH %.2f, depth %zu, %zu hits of %zu "
                   "rays\n",
                   name, valid_count(&st), st.reference_count,
                   (double)st.reference_count / (double)(valid_count(&st) ? valid_count(&st) : 1), st.sah_cost,
                   st.max_depth, answers_hits(&ref), n);
        }
        diff_answers(&ref, s, rays, what);
        isect_scene_release(s);
    }
    answers_free(&ref);
    return refs;
}

/* every_node: spatial splits evaluated at every node (ISECT_SBVH_BINNED_BELOW=0,
 * set by main), else the default handoff of small subtrees to the binned
 * builder, where these small scenes may not duplicate at all */
static void test_scenes(tu_rng *rng, bool every_node)
{
    const size_t nrays = tu_scaled(6000);
    isect_ray *rays = malloc(nrays * sizeof *rays);
    /* random soups, long thin diagonal triangles, axis-aligned grids,
     * mixed with spheres and user boxes */
    for (int kind = 0; kind < 6; kind++) {
        tscene t = {0};
        const char *name = "";
        size_t n = tu_scaled(kind == 0 ? 3000 : 2000);
        switch (kind) {
        case 0: ts_soup(&t, rng, n, 0, 1.0f), name = "soup"; break;
        case 1: ts_soup(&t, rng, n, 2, 1.0f), name = "thin slivers"; break;
        case 2: ts_diagonal(&t, rng, n, 1.5f), name = "diagonal"; break;
        case 3: ts_axis_grid(&t, rng, n / 2), name = "axis grid"; break;
        case 4:
            ts_diagonal(&t, rng, n, 1.0f);
            ts_spheres(&t, 's', rng, n / 4, 0, 1.0f);
            ts_boxes(&t, rng, n / 8, 1.0f);
            ts_spheres(&t, 'u', rng, n / 8, 0, 1.0f);
            name = "diagonal + spheres + user";
            break;
        default:
            ts_axis_grid(&t, rng, n / 4);
            ts_soup(&t, rng, n / 2, 0, 1.0f);
            ts_spheres(&t, 's', rng, n / 4, 1, 0.5f);
            name = "grid + soup + nested spheres";
            break;
        }
        const isect_scene_stats st = mixed_rays(rng, &t, rays, nrays);
        size_t refs = check_scene(name, &t, rays, nrays);
        /* long diagonal triangles: spatial splits must duplicate some
         * references (about 3% at ISECT_TEST_SCALE 0.25, 6% at 1) */
        if (every_node && (kind == 2 || kind == 4))
            CHECK_MSG(refs > valid_count(&st) + valid_count(&st) / 50,
                      "%s: spatial splits expected to duplicate references (%zu for %zu)", name, refs,
                      valid_count(&st));
        ts_free(&t);
    }
    free(rays);
}

/* Handoff sizes above the task size (4096 references): subtrees the
 * calling thread hands to the binned builder must become tasks, with their
 * leaves kept; a 12 000-triangle scene (big enough for a top and several
 * tasks), 2 threads, validated and against the scan at each size, and the
 * same binary tree on 1 and 3 threads. */
static void test_large_handoff(tu_rng *rng)
{
    tscene t = {0};
    ts_diagonal(&t, rng, 6000, 1.5f);
    ts_soup(&t, rng, 6000, 0, 1.0f);
    const size_t nrays = tu_scaled(3000);
    isect_ray *rays = malloc(nrays * sizeof *rays);
    isect_build_options so = scan_opts();
    isect_scene *scan = ts_build(&t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(scan, &st));
    gen_random_rays(rng, &st, rays, nrays / 2);
    gen_camera_rays(rng, &st, rays + nrays / 2, nrays - nrays / 2);
    answers ref = answers_of(scan, rays, nrays);
    isect_scene_release(scan);
    static const char *sizes[] = {"5000", "8000", "100000"};
    for (int i = 0; i < 3; i++) {
        setenv("ISECT_SBVH_BINNED_BELOW", sizes[i], 1);
        for (int binary = 0; binary < 2; binary++) {
            use_binary_traversal(binary);
            isect_build_options o = high_opts(0.0f, 0, 2);
            isect_scene *s = ts_build(&t, &o);
            use_binary_traversal(false);
            char what[96];
            snprintf(what, sizeof what, "handoff below %s (%s)", sizes[i], binary ? "binary" : "wide");
            check_valid(s, what);
            diff_answers(&ref, s, rays, what);
            if (binary) {
                for (unsigned th = 1; th <= 3; th += 2) {
                    use_binary_traversal(true);
                    o.threads = th;
                    isect_scene *u = ts_build(&t, &o);
                    use_binary_traversal(false);
                    const struct isect_bvh *x = s->bvh, *y = u->bvh;
                    CHECK_MSG(x && y && x->node_count == y->node_count && x->prim_count == y->prim_count &&
                                  memcmp(x->nodes, y->nodes, x->node_count * sizeof *x->nodes) == 0 &&
                                  memcmp(x->prims, y->prims, x->prim_count * sizeof *x->prims) == 0,
                              "%s: the tree on %u threads differs from the 2-thread one", what, th);
                    isect_scene_release(u);
                }
            }
            isect_scene_release(s);
        }
    }
    unsetenv("ISECT_SBVH_BINNED_BELOW");
    answers_free(&ref);
    free(rays);
    ts_free(&t);
}

/* budget: small vs large vs none; the tree the same for any thread count */
static void test_budget(tu_rng *rng)
{
    tscene t = {0};
    ts_diagonal(&t, rng, tu_scaled(4000), 1.5f);
    const size_t n = t.tcount[0];
    use_binary_traversal(true);
    const float budgets[] = {1e-4f, 0.1f, 0.5f, 4.0f, INFINITY};
    size_t prev = 0;
    for (size_t i = 0; i < sizeof budgets / sizeof budgets[0]; i++) {
        isect_build_options o = high_opts(budgets[i], 0, 1);
        isect_scene *s = ts_build(&t, &o);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        check_valid(s, "budget");
        printf("budget %g: %zu references for %zu triangles, SAH %.2f\n", (double)budgets[i], st.reference_count,
               n, st.sah_cost);
        if (isfinite(budgets[i]))
            CHECK(st.reference_count <= (size_t)((double)n * (1.0 + budgets[i])));
        CHECK(st.reference_count >= prev);
        if (i == 3)
            CHECK(st.reference_count > prev); /* more budget is used on this scene */
        prev = st.reference_count;
        isect_scene_release(s);
    }
    /* no spatial splits: exactly the plain tree (the DEFAULT builder's code
     * with HIGH's bins), one reference per primitive */
    {
        isect_build_options o = high_opts(-1.0f, 0, 1);
        isect_scene *s = ts_build(&t, &o);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        check_valid(s, "no spatial splits");
        CHECK(st.reference_count == n);
        isect_scene_release(s);
        o = bvh_opts(ISECT_BUILD_DEFAULT, 0, 1);
        s = ts_build(&t, &o);
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.reference_count == n);
        isect_scene_release(s);
    }
    /* NaN budget: an invalid argument at commit */
    {
        isect_scene *s = NULL;
        CHECK_OK(isect_scene_create(&s));
        CHECK_OK(isect_scene_add_triangles(s, t.verts[0], t.vcount[0], 0, t.idx[0], t.tcount[0], 0, NULL));
        isect_build_options o = high_opts(NAN, 0, 1);
        CHECK_STATUS(isect_scene_commit(s, &o), ISECT_ERROR_INVALID_ARGUMENT);
        CHECK(strstr(isect_last_error(), "split_budget") != NULL);
        o.split_budget = 0.0f;
        CHECK_OK(isect_scene_commit(s, &o)); /* the scene stays usable */
        isect_scene_release(s);
    }
    /* determinism: the same nodes and leaf order for 1, 2 and 4 threads,
     * with spatial splits at every node and with subtrees of fewer than 64
     * references handed to the binned builder */
    for (int handoff = 0; handoff < 2; handoff++) {
        setenv("ISECT_SBVH_BINNED_BELOW", handoff ? "64" : "0", 1);
        isect_build_options o = high_opts(0.0f, 0, 1);
        isect_scene *a = ts_build(&t, &o);
        for (unsigned th = 2; th <= 4; th *= 2) {
            o.threads = th;
            isect_scene *b = ts_build(&t, &o);
            const struct isect_bvh *x = a->bvh, *y = b->bvh;
            CHECK(x && y && x->node_count == y->node_count && x->prim_count == y->prim_count);
            if (x && y && x->node_count == y->node_count && x->prim_count == y->prim_count) {
                CHECK(memcmp(x->nodes, y->nodes, x->node_count * sizeof *x->nodes) == 0);
                CHECK(memcmp(x->prims, y->prims, x->prim_count * sizeof *x->prims) == 0);
            }
            isect_scene_release(b);
        }
        isect_scene_release(a);
    }
    setenv("ISECT_SBVH_BINNED_BELOW", "0", 1);
    use_binary_traversal(false);
    ts_free(&t);
}

/* the validator must see corrupted trees */
static void test_corruption(tu_rng *rng)
{
    tscene t = {0};
    ts_diagonal(&t, rng, 300, 1.5f);
    ts_spheres(&t, 's', rng, 40, 0, 1.0f);
    use_binary_traversal(true);
    isect_build_options o = high_opts(0.0f, 0, 1);
    isect_scene *s = ts_build(&t, &o);
    use_binary_traversal(false);
    check_valid(s, "before corruption");
    struct isect_bvh *bvh = s->bvh;
    CHECK(bvh != NULL && s->stats.reference_count > valid_count(&s->stats));
    if (!bvh) {
        isect_scene_release(s);
        ts_free(&t);
        return;
    }
    /* references per primitive */
    size_t *refs_of = calloc(s->prim_count, sizeof *refs_of);
    for (size_t i = 0; i < bvh->prim_count; i++)
        refs_of[s->geoms[bvh->prims[i].geom_id].prim_offset + bvh->prims[i].prim_id]++;
    char msg[256];
    int tried_cut = 0, caught_cut = 0, tried_whole = 0, caught_whole = 0;
    for (size_t ni = 0; ni < bvh->node_count; ni++) {
        isect_bvh_node *n = &bvh->nodes[ni];
        if (ni == 1 || !n->count)
            continue;
        bool all_cut = true, any_whole = false;
        for (uint32_t i = n->index; i < n->index + n->count; i++) {
            const isect_bvh_prim *p = &bvh->prims[i];
            bool cut = refs_of[s->geoms[p->geom_id].prim_offset + p->prim_id] > 1;
            all_cut &= cut;
            any_whole |= !cut;
        }
        if (!all_cut && !any_whole)
            continue;
        /* shrink the leaf box to its centre (still inside its parent's) */
        const isect_bvh_node saved = *n;
        for (int k = 0; k < 3; k++)
            n->lo[k] = n->hi[k] = 0.5f * saved.lo[k] + 0.5f * saved.hi[k];
        isect_status st = isect__bvh_validate(s, msg, sizeof msg);
        *n = saved;
        if (all_cut) {
            tried_cut++;
            caught_cut += st != ISECT_OK && strstr(msg, "none of its") != NULL;
        } else {
            tried_whole++;
            caught_whole += st != ISECT_OK;
        }
    }
    printf("corrupted leaves: cut triangles only %d/%d reported by the coverage check, with whole primitives "
           "%d/%d reported\n",
           caught_cut, tried_cut, caught_whole, tried_whole);
    CHECK(tried_cut > 0 && tried_whole > 0);
    CHECK(caught_whole == tried_whole);
    CHECK(caught_cut > 0 && 10 * caught_cut >= 9 * tried_cut);
    check_valid(s, "restored");
    /* a slightly shrunk box (one face moved in by a tenth) of the largest
     * leaf of cut triangles */
    {
        size_t best = 0;
        double best_area = -1.0;
        for (size_t ni = 2; ni < bvh->node_count; ni++) {
            const isect_bvh_node *n = &bvh->nodes[ni];
            if (!n->count)
                continue;
            bool all_cut = true;
            for (uint32_t i = n->index; i < n->index + n->count; i++)
                all_cut &= refs_of[s->geoms[bvh->prims[i].geom_id].prim_offset + bvh->prims[i].prim_id] > 1;
            double d0 = n->hi[0] - n->lo[0], d1 = n->hi[1] - n->lo[1], d2 = n->hi[2] - n->lo[2];
            double a = d0 * d1 + d1 * d2 + d2 * d0;
            if (all_cut && a > best_area)
                best_area = a, best = ni;
        }
        CHECK(best >= 2);
        if (best >= 2) {
            isect_bvh_node *n = &bvh->nodes[best];
            const isect_bvh_node saved = *n;
            int caught = 0;
            for (int k = 0; k < 6; k++) {
                int a = k % 3;
                float d = 0.1f * (saved.hi[a] - saved.lo[a]);
                if (k < 3)
                    n->lo[a] += d;
                else
                    n->hi[a] -= d;
                caught += isect__bvh_validate(s, msg, sizeof msg) != ISECT_OK;
                *n = saved;
            }
            printf("largest leaf of cut triangles: %d of 6 shrunk faces reported\n", caught);
            CHECK(caught >= 1);
        }
    }
    /* a primitive dropped: one reference renamed to another primitive */
    {
        isect_bvh_prim saved = bvh->prims[0];
        uint32_t other = saved.prim_id == 0 ? 1 : 0;
        bvh->prims[0].prim_id = other;
        const isect_geometry *g = &s->geoms[saved.geom_id];
        if (g->kind == ISECT_GEOM_TRIANGLES) {
            const uint32_t *ix = isect__triangle(g, other);
            for (int k = 0; k < 3; k++)
                memcpy(&bvh->prims[0].v[3 * k], isect__vertex(g, ix[k]), 3 * sizeof(float));
        } else {
            memcpy(bvh->prims[0].v, isect__sphere(g, other), 4 * sizeof(float));
        }
        CHECK(isect__bvh_validate(s, msg, sizeof msg) != ISECT_OK);
        bvh->prims[0] = saved;
    }
    /* the reference count in the stats must match the tree */
    s->stats.reference_count++;
    CHECK(isect__bvh_validate(s, msg, sizeof msg) != ISECT_OK);
    s->stats.reference_count--;
    check_valid(s, "restored again");
    free(refs_of);
    isect_scene_release(s);

    /* the wide tree's validator: shrink a leaf slot of the wide root */
    s = ts_build(&t, &o);
    CHECK(s->wide != NULL);
    check_valid(s, "wide before corruption");
    if (s->wide) {
        int tried = 0, caught = 0;
        for (size_t ni = 0; ni < s->wide->node_count; ni++) {
            isect_node8 *n = &s->wide->nodes[ni];
            for (int i = 0; i < ISECT_WIDE; i++) {
                if (n->child[i] == ISECT_CHILD_EMPTY || !(n->child[i] & ISECT_CHILD_LEAF))
                    continue;
                isect_node8 saved = *n;
                n->lo_x[i] = n->hi_x[i] = 0.5f * saved.lo_x[i] + 0.5f * saved.hi_x[i];
                n->lo_y[i] = n->hi_y[i] = 0.5f * saved.lo_y[i] + 0.5f * saved.hi_y[i];
                n->lo_z[i] = n->hi_z[i] = 0.5f * saved.lo_z[i] + 0.5f * saved.hi_z[i];
                tried++;
                caught += isect__bvh_validate(s, msg, sizeof msg) != ISECT_OK;
                *n = saved;
            }
        }
        printf("wide tree: %d of %d shrunk leaves reported\n", caught, tried);
        CHECK(tried > 0 && 10 * caught >= 9 * tried);
        check_valid(s, "wide restored");
    }
    isect_scene_release(s);
    ts_free(&t);
}

/* ------------------------------------------------------ shared scenes */

static bool load_obj_gz(const char *path, tscene *t)
{
    float *v;
    uint32_t *ix;
    size_t nv, nt;
    if (!tu_load_obj_gz(path, &v, &nv, &ix, &nt))
        return false;
    t->mesh_count = 1;
    t->verts[0] = v, t->vcount[0] = nv, t->idx[0] = ix, t->tcount[0] = nt;
    t->order[t->ngeoms++] = 't';
    return true;
}

static void test_sponza(tu_rng *rng)
{
    const char *dir = tu_shared_dir();
    if (!dir) {
        printf("sponza: no shared directory, skipped\n");
        return;
    }
    char path[4200];
    snprintf(path, sizeof path, "%s/scenes/crytek_sponza.obj.gz", dir);
    tscene t = {0};
    if (!load_obj_gz(path, &t)) {
        printf("%s: not readable, skipped\n", path);
        ts_free(&t);
        return;
    }
    isect_build_options so = scan_opts();
    isect_scene *scan = ts_build(&t, &so);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(scan, &st));
    /* the scan is O(n) per ray: keep rays x triangles ~ 1e8 */
    size_t n = tu_scaled((size_t)(5e7 / (double)(t.tcount[0] + 1)));
    isect_ray *rays = malloc(n * sizeof *rays);
    gen_camera_rays(rng, &st, rays, n / 2);
    gen_random_rays(rng, &st, rays + n / 2, n - n / 2);
    answers ref = answers_of(scan, rays, n);
    isect_scene_release(scan);
    for (int binary = 0; binary < 2; binary++) {
        use_binary_traversal(binary);
        isect_build_options o = high_opts(0.0f, 0, 0);
        isect_scene *s = ts_build(&t, &o);
        use_binary_traversal(false);
        const char *what = binary ? "sponza HIGH binary" : "sponza HIGH wide";
        check_valid(s, what);
        isect_scene_stats bs;
        CHECK_OK(isect_scene_get_stats(s, &bs));
        printf("%s: %zu triangles, %zu references (%.3f), build %.0f ms, SAH %.2f, %zu rays vs scan (%zu hits)\n",
               what, t.tcount[0], bs.reference_count, (double)bs.reference_count / (double)t.tcount[0],
               1e3 * bs.build_seconds, bs.sah_cost, n, answers_hits(&ref));
        CHECK(bs.reference_count > t.tcount[0]);
        diff_answers(&ref, s, rays, what);
        isect_scene_release(s);
    }
    answers_free(&ref);
    free(rays);
    ts_free(&t);
}

/* ------------------------------------------- DEFAULT: spatial splits at the top */

static isect_build_options default_opts(float budget, unsigned threads)
{
    isect_build_options o = bvh_opts(ISECT_BUILD_DEFAULT, 0, threads);
    o.split_budget = budget;
    return o;
}

/* the same binary tree, node by node from the roots (the node arrays are
 * laid out differently for different thread counts) */
static bool same_subtree(const struct isect_bvh *x, uint32_t i, const struct isect_bvh *y, uint32_t j, unsigned depth)
{
    if (depth > ISECT_BVH_MAX_DEPTH || i >= x->node_count || j >= y->node_count)
        return false;
    const isect_bvh_node *a = &x->nodes[i], *b = &y->nodes[j];
    if (memcmp(a->lo, b->lo, sizeof a->lo) || memcmp(a->hi, b->hi, sizeof a->hi) || a->count != b->count)
        return false;
    if (a->count)
        return a->index + (size_t)a->count <= x->prim_count && b->index + (size_t)b->count <= y->prim_count &&
               memcmp(&x->prims[a->index], &y->prims[b->index], a->count * sizeof *x->prims) == 0;
    return same_subtree(x, a->index, y, b->index, depth + 1) &&
           same_subtree(x, a->index + 1, y, b->index + 1, depth + 1);
}

/* DEFAULT on scene t (spatial splits in its top levels): the binary tree
 * on 1 thread, validated, the same on 2 and 3; every kernel and the
 * binary traversal against the scan on the rays, on 2 threads (the
 * parallel binning of big nodes); returns the reference count */
static size_t check_default(const char *name, const tscene *t, const isect_ray *rays, size_t n)
{
    answers ref = scan_answers(t, rays, n);
    use_binary_traversal(true);
    isect_build_options o = default_opts(0.0f, 1);
    isect_scene *one = ts_build(t, &o);
    char what[160];
    snprintf(what, sizeof what, "%s DEFAULT binary", name);
    check_valid(one, what);
    diff_answers(&ref, one, rays, what);
    isect_scene_stats st;
    CHECK_OK(isect_scene_get_stats(one, &st));
    const size_t refs = st.reference_count;
    CHECK(refs >= valid_count(&st));
    CHECK(refs <= (size_t)((1.0 + ISECT_BVH_DEFAULT_TOP_SPLIT_BUDGET) * (double)valid_count(&st)));
    printf("%s DEFAULT: %zu primitives, %zu references (%.3f per primitive), SAH %.2f, %zu hits of %zu rays\n",
           name, valid_count(&st), refs, (double)refs / (double)(valid_count(&st) ? valid_count(&st) : 1),
           st.sah_cost, answers_hits(&ref), n);
    for (unsigned th = 2; th <= 3; th++) {
        o.threads = th;
        isect_scene *u = ts_build(t, &o);
        CHECK_MSG(u->bvh && one->bvh && same_subtree(one->bvh, 0, u->bvh, 0, 1),
                  "%s: the tree on %u threads differs from the 1-thread one", what, th);
        isect_scene_release(u);
    }
    isect_scene_release(one);
    use_binary_traversal(false);
    const isect_wide_kernel *const *kernels = isect__wide_kernels_available();
    for (int v = 0; kernels[v]; v++) {
        setenv("ISECT_KERNEL", kernels[v]->name, 1);
        o.threads = 2;
        isect_scene *s = ts_build(t, &o);
        snprintf(what, sizeof what, "%s DEFAULT %s (wide)", name, kernels[v]->name);
        check_valid(s, what);
        diff_answers(&ref, s, rays, what);
        isect_scene_release(s);
    }
    unsetenv("ISECT_KERNEL");
    answers_free(&ref);
    return refs;
}

/* isect__float_down / isect__float_up (the clip's and the refit's outward
 * rounding) against nextafterf after the conversion, at every magnitude */
static void test_outward_rounding(tu_rng *rng)
{
    const double special[] = {0.0, -0.0, 0x1p-149, -0x1p-149, 0x1p-160, -0x1p-160, FLT_MAX, -FLT_MAX,
                              1e39, -1e39, INFINITY, -INFINITY, 1.0, -1.0};
    for (int i = 0; i < 14 + 200000; i++) {
        double x = special[i < 14 ? i : 0];
        if (i >= 14) {
            x = ldexp((double)tu_uniform(rng) + (double)tu_uniform(rng) * 0x1p-24, (int)(tu_next(rng) % 300) - 160);
            if (tu_next(rng) & 1)
                x = -x;
        }
        const float f = (float)x;
        const float down = (double)f > x ? nextafterf(f, -INFINITY) : f, up = (double)f < x ? nextafterf(f, INFINITY) : f;
        const float d = isect__float_down(x), u = isect__float_up(x);
        CHECK_MSG(!memcmp(&d, &down, sizeof d) && !memcmp(&u, &up, sizeof u), "%a: %a %a, expected %a %a", x,
                  (double)d, (double)u, (double)down, (double)up);
    }
}

/* isect__spatial_bin_sampled (the top nodes' full binning, the pieces of
 * every fourth reference) against isect__spatial_bin's full binning: the
 * same counts, each slab's box inside the full one's, and the same bins
 * however the references are cut into chunks (the parallel binning's, of
 * any length), so the tree cannot depend on the thread count */
static void test_sampled_binning(tu_rng *rng)
{
    tscene t = {0};
    ts_building(&t, rng, tu_scaled(6000));
    isect_build_options o = default_opts(-1.0f, 1); /* (the commit only sets up the geometries) */
    isect_scene *s = ts_build(&t, &o);
    size_t n = 0;
    for (uint32_t gi = 0; gi < s->geom_count; gi++)
        n += s->geoms[gi].prim_count;
    isect_prim_ref *refs = malloc(n * sizeof *refs);
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    size_t m = 0;
    for (uint32_t gi = 0; gi < s->geom_count; gi++) {
        const isect_geometry *g = &s->geoms[gi];
        isect__triangle_refs(g, 0, g->prim_count, false, true, refs, lo, hi, NULL);
        for (size_t i = 0; i < g->prim_count; i++)
            if (refs[g->prim_offset + i].geom_id != ISECT_INVALID_ID)
                refs[m++] = refs[g->prim_offset + i];
    }
    bbox nb;
    memcpy(nb.lo, lo, sizeof lo);
    memcpy(nb.hi, hi, sizeof hi);
    isect_spatial_setup ss;
    CHECK(isect__spatial_setup(s, true, &nb, &ss));
    isect_spatial_bins *full = malloc(sizeof *full), *one = malloc(sizeof *one), *sum = malloc(sizeof *sum),
                       *part = malloc(sizeof *part);
    for (int trial = 0; trial < 8; trial++) {
        /* a node [begin, end) of the array, binned whole and in chunks */
        const size_t begin = tu_next(rng) % (m / 4), end = m - tu_next(rng) % (m / 4);
        isect__spatial_bins_clear(full);
        isect__spatial_bin(&ss, refs, begin, end, 1, full);
        isect__spatial_bins_clear(one);
        isect__spatial_bin_sampled(&ss, refs, begin, end, begin, 4, one);
        isect__spatial_bins_clear(sum);
        for (size_t c = begin; c < end;) {
            const size_t len = 1 + tu_next(rng) % 3000, e = end - c < len ? end : c + len;
            isect__spatial_bins_clear(part);
            isect__spatial_bin_sampled(&ss, refs, c, e, begin, 4, part);
            isect__spatial_bins_merge(sum, part);
            c = e;
        }
        size_t boxed = 0, slabs = 0;
        for (int a = 0; a < 3; a++)
            for (unsigned k = 0; k < ISECT_SPATIAL_BINS; k++) {
                const isect_spatial_bin *f = &full->bin[a][k], *q = &one->bin[a][k], *u = &sum->bin[a][k];
                CHECK_MSG(q->enter == f->enter && q->exit == f->exit, "axis %d slab %u: counts %u %u, full %u %u", a,
                          k, q->enter, q->exit, f->enter, f->exit);
                CHECK_MSG(!memcmp(q, u, offsetof(isect_spatial_bin, pad)), "axis %d slab %u: chunks change the bin",
                          a, k);
                float flo[4], fhi[4], qlo[4], qhi[4];
                v4_store(flo, f->lo), v4_store(fhi, f->hi), v4_store(qlo, q->lo), v4_store(qhi, q->hi);
                for (int d = 0; d < 3; d++)
                    CHECK(!(qlo[d] <= qhi[d]) || (qlo[d] >= flo[d] && qhi[d] <= fhi[d]));
                slabs += flo[0] <= fhi[0];
                boxed += qlo[0] <= qhi[0];
            }
        /* (a quarter of a few thousand references leaves few slabs empty) */
        CHECK_MSG(slabs > 0 && boxed * 10 >= slabs * 9, "%zu of %zu slabs have a box", boxed, slabs);
    }
    free(full), free(one), free(sum), free(part);
    free(refs);
    isect_scene_release(s);
    ts_free(&t);
}

static void test_default_spatial(tu_rng *rng)
{
    const size_t nrays = tu_scaled(4000);
    isect_ray *rays = malloc(nrays * sizeof *rays);
    /* runs 4 and 5: kinds 0 and 2 again with the spatial reorder's blocks
     * and merge items tiny (bvh_sah.c), so that a node has many of each */
    for (int run = 0; run < 6; run++) {
        const int kind = run < 4 ? run : run == 4 ? 0 : 2;
        if (run == 4) {
            setenv("ISECT_REORDER_BLOCK", "97", 1);
            setenv("ISECT_MERGE_CHUNK", "13", 1);
        }
        tscene t = {0};
        const char *name = "";
        /* the parallel binning needs nodes of 2^15 references */
        size_t n = tu_scaled(kind == 0 ? 40000 : 8000);
        switch (kind) {
        case 0: ts_building(&t, rng, n), name = "big building"; break;
        case 1: ts_building(&t, rng, n), name = "building"; break;
        case 2:
            ts_building(&t, rng, n);
            ts_spheres(&t, 's', rng, n / 4, 0, 1.0f);
            ts_boxes(&t, rng, n / 8, 1.0f);
            ts_spheres(&t, 'u', rng, n / 8, 0, 1.0f);
            name = "building + spheres + user";
            break;
        default:
            ts_axis_grid(&t, rng, n / 2);
            ts_diagonal(&t, rng, n / 2, 1.5f);
            name = "axis grid + diagonal";
            break;
        }
        const isect_scene_stats st = mixed_rays(rng, &t, rays, nrays);
        const size_t refs = check_default(name, &t, rays, nrays);
        /* the floors and walls: the top's spatial splits must cut them */
        if (kind <= 2)
            CHECK_MSG(refs > valid_count(&st), "%s: spatial splits expected in DEFAULT's top (%zu for %zu)", name,
                      refs, valid_count(&st));
        ts_free(&t);
    }
    unsetenv("ISECT_REORDER_BLOCK");
    unsetenv("ISECT_MERGE_CHUNK");
    free(rays);

    /* the budget: none for a negative one or ISECT_SPATIAL_TOP_MIN=0, a
     * small one holds */
    tscene t = {0};
    ts_building(&t, rng, tu_scaled(8000));
    const size_t n = t.tcount[0] + t.tcount[1];
    use_binary_traversal(true);
    const float budgets[] = {-1.0f, 1e-3f, 0.0f};
    for (int i = 0; i < 3; i++) {
        isect_build_options o = default_opts(budgets[i], 1);
        isect_scene *s = ts_build(&t, &o);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        check_valid(s, "DEFAULT budget");
        printf("DEFAULT budget %g: %zu references for %zu triangles\n", (double)budgets[i], st.reference_count, n);
        if (budgets[i] < 0.0f)
            CHECK(st.reference_count == n);
        else if (budgets[i] > 0.0f)
            CHECK(st.reference_count <= (size_t)((double)n * (1.0 + budgets[i])));
        else
            CHECK(st.reference_count > n);
        isect_scene_release(s);
    }
    setenv("ISECT_SPATIAL_TOP_MIN", "0", 1);
    {
        isect_build_options o = default_opts(0.0f, 1);
        isect_scene *s = ts_build(&t, &o);
        isect_scene_stats st;
        CHECK_OK(isect_scene_get_stats(s, &st));
        CHECK(st.reference_count == n);
        isect_scene_release(s);
    }
    unsetenv("ISECT_SPATIAL_TOP_MIN");
    use_binary_traversal(false);
    ts_free(&t);
}

int main(void)
{
    tu_rng rng;
    tu_seed(&rng, 0x5B7A, 3);
    /* the properties of spatial splits themselves, on small scenes: split
     * at every node */
    setenv("ISECT_SBVH_BINNED_BELOW", "0", 1);
    test_scenes(&rng, true);
    test_budget(&rng);
    test_corruption(&rng);
    /* the default: small subtrees handed to the binned builder */
    unsetenv("ISECT_SBVH_BINNED_BELOW");
    test_scenes(&rng, false);
    test_large_handoff(&rng);
    test_outward_rounding(&rng);
    test_sampled_binning(&rng);
    test_default_spatial(&rng);
    test_sponza(&rng);
    return tu_finish("test_sbvh");
}
