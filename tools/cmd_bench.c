/*
 * cmd_bench.c — `isect bench [SCENES...]`: for each scene, the standard ray
 * sets of PROTOCOL.md §4 made in memory (primary rays; shadow and diffuse
 * rays from isect's primary hits), the build time, the BVH's bytes per
 * triangle, and the median Mrays/s of each set at each thread count.  With
 * --vs-embree, Embree 3 runs in the same process on the same rays (same
 * chunking, same threads), the ratio isect/Embree is printed, and the hits
 * are compared by the rules of PROTOCOL.md §5.  With --b-quality,
 * --b-split-budget and/or --b-env, a second isect scene B (another build
 * quality or split budget, or an environment variable the library reads at
 * commit, such as ISECT_KERNEL) is built from
 * the same mesh and traced on the same rays.  All of them alternate pass by
 * pass (A, B, Embree, A, ...), and each ratio is the median over the rounds
 * of the ratio of neighbouring passes: on a shared machine the drift
 * between rounds (another tenant, the clock) then cannot masquerade as a
 * difference.
 */
#include "commands.h"
#include "default_scene.h"
#include "mesh.h"
#include "raygen.h"

#include <isect.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *bench_usage =
    "usage: isect bench [SCENES...] [options]\n"
    "  SCENES                OBJ/PLY meshes (default: the built-in scene, as triangles)\n"
    "  --size WxH            primary rays per image (default 1024x1024)\n"
    "  --threads LIST        comma-separated thread counts (default 1,<cores>)\n"
    "  --repeat K            timed passes per set, after one warm-up (default 5)\n"
    "  --build-repeat K      commit each scene K times (A and B alternated), report the\n"
    "                        median build time, trace the last (default 1)\n"
    "  --camera ex,ey,ez,tx,ty,tz,ux,uy,uz,fovy   one camera for every scene\n"
    "  --camera-file FILE    cameras.txt-style file (line naming each scene's file);\n"
    "                        default: PROTOCOL.md §4's rule\n"
    "  --seed S              diffuse-ray seed (default 1)\n"
    "  --quality fast|default|high   isect BVH build quality (default: default)\n"
    "  --split-budget F      spatial splits' extra references per primitive (0: the\n"
    "                        quality's default, negative: none)\n"
    "  --vs-embree           also run Embree 3 in process (rtcIntersect1/rtcOccluded1),\n"
    "                        alternating with isect pass by pass; print isect/Embree (the\n"
    "                        median of the pass-by-pass ratios) and the hit disagreements\n"
    "                        (PROTOCOL.md §5)\n"
    "  --ref DIR             check against `embree-peer gen` output in DIR: make shadow and\n"
    "                        diffuse rays from DIR/primary.hits, require every generated ray\n"
    "                        to equal DIR/*.rays bit for bit, compare hits with DIR/*.hits\n"
    "  --b-quality fast|default|high   also build scene B with this quality, trace A and B\n"
    "                        alternately pass by pass, print B's Mrays/s, B/A (the median of\n"
    "                        the pass-by-pass ratios) and how many of B's hits differ from\n"
    "                        A's in any bit\n"
    "  --b-env VAR=VALUE     scene B is committed with VAR=VALUE in the environment (e.g.\n"
    "                        ISECT_KERNEL=avx2); alone, B has A's quality\n"
    "  --b-split-budget F    scene B is built with this split budget (else A's)\n"
    "  --csv FILE            one row per (scene, set, threads)\n";

#define MAX_THREAD_COUNTS 16

/* ---- PROTOCOL.md §5 comparison ------------------------------------------ */

typedef struct cmp_stats {
    size_t n, hitmiss, prim, prim_far, t_out, invalid, disagree;
} cmp_stats;

static cmp_stats compare_hits(const tool_hit16 *ref, const tool_hit16 *test, size_t n)
{
    const double t_tol = 1e-4;
    cmp_stats s = {0};
    s.n = n;
    for (size_t i = 0; i < n; i++) {
        const tool_hit16 a = ref[i], b = test[i];
        if (isnan(a.t) || a.t < 0 || isnan(b.t) || b.t < 0) {
            s.invalid++;
            continue;
        }
        const int ha = a.t != INFINITY, hb = b.t != INFINITY;
        if (ha != hb) {
            s.hitmiss++;
            continue;
        }
        if (!ha)
            continue;
        const double den = fmax(fabs(a.t), fabs(b.t));
        const double rel = den > 0 ? fabs((double)a.t - (double)b.t) / den : 0.0;
        if (a.prim != b.prim) {
            s.prim++;
            s.prim_far += rel > t_tol;
        } else {
            s.t_out += rel > t_tol;
        }
    }
    s.disagree = s.hitmiss + s.prim_far + s.t_out + s.invalid;
    return s;
}

/* ---- helpers ------------------------------------------------------------ */

static void *alloc64(size_t bytes)
{
    return aligned_alloc(64, (bytes + 63) / 64 * 64 + 64);
}

/* A whole binary file of `rec`-byte records; NULL (message printed) on error. */
static void *read_records(const char *path, size_t rec, size_t *count)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        tool_error("bench", "cannot open '%s': %s", path, strerror(errno));
        return NULL;
    }
    fseeko(f, 0, SEEK_END);
    off_t size = ftello(f);
    rewind(f);
    void *data = size >= 0 && (size_t)size % rec == 0 ? alloc64((size_t)size) : NULL;
    if (!data || fread(data, 1, (size_t)size, f) != (size_t)size) {
        tool_error("bench", "cannot read '%s' (%lld bytes, records of %zu)", path,
                   (long long)size, rec);
        free(data);
        fclose(f);
        return NULL;
    }
    fclose(f);
    *count = (size_t)size / rec;
    return data;
}

static const char *base_name(const char *path)
{
    const char *s = strrchr(path, '/');
    return s ? s + 1 : path;
}

typedef struct bench_opts {
    int width, height;
    unsigned threads[MAX_THREAD_COUNTS];
    int nthreads;
    long repeat, build_repeat;
    const char *camera_arg, *camera_file, *ref_dir;
    uint64_t seed;
    isect_build_quality quality;
    float split_budget;
    bool vs_embree;
    /* scene B (--b-quality, --b-split-budget, --b-env) */
    bool with_b;
    isect_build_quality b_quality;
    float b_split_budget;
    const char *b_env; /* "VAR=VALUE" or NULL */
    FILE *csv;
} bench_opts;

typedef struct ray_set {
    const char *name;
    isect_ray *rays;
    size_t n;
    bool occluded;
    tool_hit16 *ref; /* from --ref, or NULL */
} ray_set;

/* One configuration traced on a ray set: an isect scene (A or B) or
 * Embree's, its hit records and its seconds per timed pass. */
typedef struct pass_target {
    const isect_scene *scene; /* NULL: emb */
    tool_embree *emb;
    tool_hit16 *hits;
    double *secs; /* repeat entries */
} pass_target;

/* The timed passes of n configurations on one ray set, alternated pass by
 * pass after one untimed warm-up pass of each: the machine's drift (another
 * tenant, the clock) then falls on all of them alike. */
static void alternate_passes(pass_target *t, int n, const ray_set *s, unsigned threads, long repeat)
{
    for (long r = -1; r < repeat; r++)
        for (int i = 0; i < n; i++) {
            const double x = t[i].emb ? tool_embree_pass(t[i].emb, s->rays, t[i].hits, s->n, s->occluded, threads)
                                      : tool_trace_pass(t[i].scene, s->rays, t[i].hits, s->n, s->occluded, threads);
            if (r >= 0)
                t[i].secs[r] = x;
        }
}

/* The median of a's passes (seconds), in scratch. */
static double median_secs(const double *a, long repeat, double *scratch)
{
    memcpy(scratch, a, (size_t)repeat * sizeof *scratch);
    return tool_median(scratch, (size_t)repeat);
}

/* How much faster x ran than y, the median over the rounds of y's pass time
 * over x's pass of the same round (a ratio of neighbouring passes, which
 * drift between rounds does not move). */
static double median_speedup(const double *x, const double *y, long repeat, double *scratch)
{
    for (long r = 0; r < repeat; r++)
        scratch[r] = y[r] / x[r];
    return tool_median(scratch, (size_t)repeat);
}

/* Commit a scene of the mesh's triangles with `threads` threads, quality q
 * and split budget `budget`, with env ("VAR=VALUE", or NULL) set in the
 * environment during the commit only; the build time in *ms.  NULL on
 * failure, after an error message that starts with `what`. */
static isect_scene *build_scene(const tool_mesh *mesh, unsigned threads, isect_build_quality q, float budget,
                                const char *env, const char *what, double *ms)
{
    char var[256] = "", *old = NULL;
    bool had = false;
    if (env) {
        const char *eq = strchr(env, '=');
        snprintf(var, sizeof var, "%.*s", (int)(eq - env), env);
        const char *cur = getenv(var);
        had = cur != NULL;
        old = had ? strdup(cur) : NULL;
        if ((had && !old) || setenv(var, eq + 1, 1) != 0) {
            tool_error("bench", "%scannot set %s in the environment", what, var);
            free(old);
            return NULL;
        }
    }
    isect_scene *scene = NULL;
    isect_build_options bo;
    isect_build_options_init(&bo);
    bo.threads = threads;
    bo.quality = q;
    bo.split_budget = budget;
    isect_status st = isect_scene_create(&scene);
    if (st == ISECT_OK)
        st = isect_scene_add_triangles(scene, mesh->vertices, mesh->vertex_count, 0, mesh->indices,
                                       mesh->triangle_count, ISECT_BUFFER_SHARED, NULL);
    const double b0 = tool_now();
    if (st == ISECT_OK)
        st = isect_scene_commit(scene, &bo);
    *ms = (tool_now() - b0) * 1e3;
    if (env) {
        if (had)
            setenv(var, old, 1);
        else
            unsetenv(var);
        free(old);
    }
    if (st != ISECT_OK) {
        tool_error("bench", "%s%s", what, isect_last_error());
        isect_scene_release(scene);
        return NULL;
    }
    return scene;
}

static int bench_scene(const char *path, const bench_opts *o)
{
    const char *cmd = "bench";
    const char *name = path ? base_name(path) : "builtin";
    char err[512];
    int rc = TOOL_EXIT_FAIL;
    tool_mesh mesh = {0};
    isect_ray *primary = NULL, *shadow = NULL, *diffuse = NULL;
    tool_hit16 *phits = NULL, *hits = NULL, *ehits = NULL, *bhits = NULL, *ref[3] = {NULL, NULL, NULL};
    double *tt = malloc(4 * (size_t)o->repeat * sizeof *tt); /* A, B, Embree, scratch */
    double *bt = malloc(2 * (size_t)o->build_repeat * sizeof *bt);
    isect_scene *scene = NULL, *scene_b = NULL;

    if (path ? !mesh_load(path, &mesh, err, sizeof err) : !default_scene_mesh(&mesh)) {
        tool_error(cmd, "%s", path ? err : "out of memory building the built-in scene");
        goto done;
    }
    raygen_bounds b;
    if (!raygen_bounds_of(&mesh, &b)) {
        tool_error(cmd, "'%s': no triangles, or a degenerate bounding box", name);
        goto done;
    }
    camera cam;
    const char *cam_src = "PROTOCOL.md default rule";
    if (o->camera_arg) {
        camera_parse(o->camera_arg, &cam); /* checked by the caller */
        cam_src = "--camera";
    } else if (o->camera_file) {
        if (!camera_from_file(o->camera_file, path ? path : "builtin", &cam, err, sizeof err)) {
            tool_error(cmd, "%s", err);
            goto done;
        }
        cam_src = o->camera_file;
    } else if (path) {
        cam = camera_default(b.lo, b.hi);
    } else {
        cam = default_scene_camera(b.lo, b.hi);
        cam_src = "the built-in scene's camera";
    }
    camera_frame f;
    if (!camera_make_frame(&cam, o->width, o->height, &f)) {
        tool_error(cmd, "%s: degenerate camera", name);
        goto done;
    }
    const size_t np = (size_t)o->width * (size_t)o->height;
    primary = alloc64(np * sizeof *primary);
    phits = alloc64(np * sizeof *phits);
    hits = alloc64(np * sizeof *hits);
    ehits = o->vs_embree ? alloc64(np * sizeof *ehits) : NULL;
    bhits = o->with_b ? alloc64(np * sizeof *bhits) : NULL;
    if (!tt || !bt || !primary || !phits || !hits || (o->vs_embree && !ehits) || (o->with_b && !bhits)) {
        tool_error(cmd, "out of memory");
        goto done;
    }
    raygen_primary(&f, primary);

    printf("scene %s: %zu triangles, %zu vertices; %dx%d rays, camera: %s\n", name,
           mesh.triangle_count, mesh.vertex_count, o->width, o->height, cam_src);
    if (o->ref_dir) {
        static const char *files[3] = {"primary", "shadow", "diffuse"};
        for (int k = 0; k < 3; k++) {
            char p[4096];
            size_t cnt;
            snprintf(p, sizeof p, "%s/%s.hits", o->ref_dir, files[k]);
            if (!(ref[k] = read_records(p, sizeof(tool_hit16), &cnt)))
                goto done;
            if (k == 0 && cnt != np) {
                tool_error(cmd, "'%s' has %zu records, expected %zu (--size?)", p, cnt, np);
                goto done;
            }
        }
    }

    int nt = 0;
    const unsigned *tl = o->threads;
    printf("%-8s %-7s %9s %10s %7s %12s", "threads", "set", "rays", "build_ms", "B/tri",
           "isect_Mray/s");
    if (o->vs_embree)
        printf(" %10s %12s %7s %10s", "emb_build", "embree_Mr/s", "ratio", "disagree");
    if (o->with_b)
        printf(" %10s %7s %12s %7s %8s", "B_build_ms", "B_B/tri", "B_Mray/s", "B/A", "B_differ");
    printf("\n");
    size_t ns = 0;
    for (int ti = 0; ti < o->nthreads; ti++, nt++) {
        const unsigned T = tl[ti];
        /* ---- isect build with T threads ---- */
        double build_ms = 0, b_build_ms = 0, b_bpt = 0;
        /* --build-repeat K: K commits of each (A and B alternated), the
         * median time counts, the last scenes are traced */
        for (long k = 0; k < o->build_repeat; k++) {
            isect_scene_release(scene);
            isect_scene_release(scene_b);
            scene = scene_b = NULL;
            if (!(scene = build_scene(&mesh, T, o->quality, o->split_budget, NULL, "", &bt[k])) ||
                (o->with_b && !(scene_b = build_scene(&mesh, T, o->b_quality, o->b_split_budget, o->b_env,
                                                      "scene B: ", &bt[o->build_repeat + k]))))
                goto done;
        }
        build_ms = tool_median(bt, (size_t)o->build_repeat);
        if (o->with_b) {
            b_build_ms = tool_median(bt + o->build_repeat, (size_t)o->build_repeat);
            isect_scene_stats bs;
            isect_scene_get_stats(scene_b, &bs);
            b_bpt = (double)bs.accel_bytes / (double)mesh.triangle_count;
        }
        isect_scene_stats stats;
        isect_scene_get_stats(scene, &stats);
        const double bpt = (double)stats.accel_bytes / (double)mesh.triangle_count;

        if (ti == 0) { /* the secondary sets, from isect's (or the reference's) primary hits */
            tool_trace_pass(scene, primary, phits, np, false, T);
            const tool_hit16 *src = ref[0] ? ref[0] : phits;
            size_t nh = 0;
            for (size_t i = 0; i < np; i++)
                nh += src[i].t != INFINITY;
            shadow = alloc64((nh ? nh : 1) * sizeof *shadow);
            diffuse = alloc64((nh ? nh : 1) * sizeof *diffuse);
            if (!shadow || !diffuse) {
                tool_error(cmd, "out of memory");
                goto done;
            }
            ns = raygen_secondary(&mesh, &b, &f, primary, src, np, o->seed, shadow, diffuse);
            if (o->ref_dir) {
                static const char *files[3] = {"primary", "shadow", "diffuse"};
                const isect_ray *mine[3] = {primary, shadow, diffuse};
                const size_t cnt[3] = {np, ns, ns};
                bool all = true;
                for (int k = 0; k < 3; k++) {
                    char p[4096];
                    size_t rn = 0;
                    snprintf(p, sizeof p, "%s/%s.rays", o->ref_dir, files[k]);
                    isect_ray *rr = read_records(p, sizeof(isect_ray), &rn);
                    if (!rr)
                        goto done;
                    size_t diff = 0, first = (size_t)-1;
                    if (rn == cnt[k])
                        for (size_t i = 0; i < rn; i++)
                            if (memcmp(&rr[i], &mine[k][i], sizeof rr[i]) != 0) {
                                if (!diff)
                                    first = i;
                                diff++;
                            }
                    free(rr);
                    printf("ref %s.rays: %zu rays (generated %zu), %zu differ%s", files[k], rn,
                           cnt[k], diff, rn == cnt[k] && !diff ? ": bit-identical\n" : "");
                    if (diff)
                        printf(" (first: ray %zu)\n", first);
                    else if (rn != cnt[k])
                        printf(": COUNT MISMATCH\n");
                    all = all && rn == cnt[k] && !diff;
                }
                if (!all) {
                    tool_error(cmd, "the generated rays differ from %s", o->ref_dir);
                    goto done;
                }
            }
        }
        ray_set sets[3] = {{"primary", primary, np, false, ref[0]},
                           {"shadow", shadow, ns, true, ref[1]},
                           {"diffuse", diffuse, ns, false, ref[2]}};

        tool_embree *emb = NULL;
        double emb_build_ms = 0;
        if (o->vs_embree && !(emb = tool_embree_create(&mesh, T, &emb_build_ms, err, sizeof err))) {
            tool_error(cmd, "%s", err);
            goto done;
        }
        for (int k = 0; k < 3; k++) {
            const ray_set *s = &sets[k];
            if (s->n == 0)
                continue;
            /* A, then B, then Embree, pass by pass */
            pass_target tg[3];
            int ntg = 0;
            double *scratch = tt + 3 * o->repeat;
            tg[ntg] = (pass_target){scene, NULL, hits, tt + ntg * o->repeat}, ntg++;
            const int ib = scene_b ? ntg : -1;
            if (scene_b)
                tg[ntg] = (pass_target){scene_b, NULL, bhits, tt + ntg * o->repeat}, ntg++;
            const int ie = emb ? ntg : -1;
            if (emb)
                tg[ntg] = (pass_target){NULL, emb, ehits, tt + ntg * o->repeat}, ntg++;
            alternate_passes(tg, ntg, s, T, o->repeat);
            size_t b_differ = 0;
            if (scene_b)
                for (size_t i = 0; i < s->n; i++)
                    b_differ += memcmp(&hits[i], &bhits[i], sizeof hits[i]) != 0;
            const double mi = s->n / median_secs(tg[0].secs, o->repeat, scratch) * 1e-6;
            const double mb = scene_b ? s->n / median_secs(tg[ib].secs, o->repeat, scratch) * 1e-6 : 0;
            const double b_over_a = scene_b ? median_speedup(tg[ib].secs, tg[0].secs, o->repeat, scratch) : 0;
            printf("%-8u %-7s %9zu %10.2f %7.1f %12.3f", T, s->name, s->n, build_ms, bpt, mi);
            double me = 0, ratio = 0;
            cmp_stats cs = {0};
            if (emb) {
                me = s->n / median_secs(tg[ie].secs, o->repeat, scratch) * 1e-6;
                ratio = median_speedup(tg[0].secs, tg[ie].secs, o->repeat, scratch);
                cs = compare_hits(ehits, hits, s->n);
                printf(" %10.2f %12.3f %7.3f %10.2e", emb_build_ms, me, ratio,
                       (double)cs.disagree / (double)s->n);
            }
            if (scene_b)
                printf(" %10.2f %7.1f %12.3f %7.3f %8zu", b_build_ms, b_bpt, mb, b_over_a, b_differ);
            printf("\n");
            cmp_stats rs = {0};
            if (s->ref) {
                rs = compare_hits(s->ref, hits, s->n);
                printf("         vs %s/%s.hits: disagree %zu (%.2e) [hit/miss %zu, far prim %zu, "
                       "t %zu, invalid %zu; prim ties %zu]\n",
                       o->ref_dir, s->name, rs.disagree, (double)rs.disagree / (double)s->n,
                       rs.hitmiss, rs.prim_far, rs.t_out, rs.invalid, rs.prim - rs.prim_far);
            }
            printf("bench scene=%s set=%s threads=%u rays=%zu build_ms=%.3f bytes_per_tri=%.2f "
                   "mrays_per_s=%.4f",
                   name, s->name, T, s->n, build_ms, bpt, mi);
            if (emb)
                printf(" embree_build_ms=%.3f embree_bytes_per_tri=%.2f embree_mrays_per_s=%.4f ratio=%.4f "
                       "disagree=%zu disagree_frac=%.3g hitmiss=%zu prim_far=%zu t_out=%zu",
                       emb_build_ms, (double)tool_embree_bvh_bytes(emb) / (double)mesh.triangle_count, me,
                       ratio, cs.disagree, (double)cs.disagree / (double)s->n, cs.hitmiss, cs.prim_far,
                       cs.t_out);
            if (scene_b)
                printf(" b_build_ms=%.3f b_bytes_per_tri=%.2f b_mrays_per_s=%.4f b_over_a=%.4f b_differ=%zu",
                       b_build_ms, b_bpt, mb, b_over_a, b_differ);
            printf("\n");
            if (o->csv) {
                fprintf(o->csv, "%s,%zu,%s,%u,%zu,%.3f,%.2f,%.4f,", name, mesh.triangle_count,
                        s->name, T, s->n, build_ms, bpt, mi);
                if (emb)
                    fprintf(o->csv, "%.3f,%.4f,%.4f,%.6g", emb_build_ms, me, ratio,
                            (double)cs.disagree / (double)s->n);
                else
                    fprintf(o->csv, ",,,");
                if (o->with_b)
                    fprintf(o->csv, ",%.3f,%.2f,%.4f,%.4f,%zu", b_build_ms, b_bpt, mb, b_over_a, b_differ);
                fprintf(o->csv, "\n");
            }
        }
        tool_embree_release(emb);
    }
    rc = TOOL_EXIT_OK;
done:
    isect_scene_release(scene);
    isect_scene_release(scene_b);
    mesh_free(&mesh);
    free(tt);
    free(bt);
    free(primary);
    free(shadow);
    free(diffuse);
    free(phits);
    free(hits);
    free(ehits);
    free(bhits);
    for (int k = 0; k < 3; k++)
        free(ref[k]);
    return rc;
}

int cmd_bench(int argc, char **argv)
{
    const char *cmd = "bench", *v, *csv_path = NULL;
    bench_opts o;
    memset(&o, 0, sizeof o);
    o.width = o.height = 1024;
    o.repeat = 5;
    o.build_repeat = 1;
    o.seed = 1;
    o.quality = ISECT_BUILD_DEFAULT;
    bool b_quality_set = false, b_budget_set = false;
    const char **scenes = calloc((size_t)argc + 1, sizeof *scenes);
    int nscenes = 0;
    if (!scenes)
        return TOOL_EXIT_FAIL;
#define NEED_VALUE()                                                                               \
    do {                                                                                           \
        if (!(v = tool_opt_value(cmd, argc, argv, &i))) {                                          \
            free(scenes);                                                                          \
            return TOOL_EXIT_USAGE;                                                                \
        }                                                                                          \
    } while (0)
#define BAD(...)                                                                                   \
    do {                                                                                           \
        tool_error(cmd, __VA_ARGS__);                                                              \
        free(scenes);                                                                              \
        return TOOL_EXIT_USAGE;                                                                    \
    } while (0)
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (tool_is_help(a)) {
            fputs(bench_usage, stdout);
            free(scenes);
            return TOOL_EXIT_OK;
        } else if (!strcmp(a, "--size")) {
            NEED_VALUE();
            if (!tool_parse_size(v, &o.width, &o.height))
                BAD("--size: expected WxH with 1 <= W,H <= 16384, got '%s'", v);
        } else if (!strcmp(a, "--threads")) {
            NEED_VALUE();
            char buf[256];
            snprintf(buf, sizeof buf, "%s", v);
            o.nthreads = 0;
            for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok;
                 tok = strtok_r(NULL, ",", &save)) {
                long t;
                if (o.nthreads == MAX_THREAD_COUNTS || !tool_parse_long(tok, 1, 1024, &t))
                    BAD("--threads: expected a list like 1,2 (at most %d counts in [1, 1024]), "
                        "got '%s'", MAX_THREAD_COUNTS, v);
                o.threads[o.nthreads++] = (unsigned)t;
            }
            if (o.nthreads == 0)
                BAD("--threads: empty list");
        } else if (!strcmp(a, "--repeat")) {
            if (!tool_opt_long(cmd, argc, argv, &i, 1, 1000, &o.repeat)) {
                free(scenes);
                return TOOL_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--build-repeat")) {
            if (!tool_opt_long(cmd, argc, argv, &i, 1, 100, &o.build_repeat)) {
                free(scenes);
                return TOOL_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--seed")) {
            NEED_VALUE();
            long s;
            if (!tool_parse_long(v, 0, 0x7FFFFFFFL, &s))
                BAD("--seed: expected an integer in [0, 2^31), got '%s'", v);
            o.seed = (uint64_t)s;
        } else if (!strcmp(a, "--camera")) {
            NEED_VALUE();
            camera c;
            if (!camera_parse(v, &c))
                BAD("--camera: expected ex,ey,ez,tx,ty,tz,ux,uy,uz,fovy, got '%s'", v);
            o.camera_arg = v;
        } else if (!strcmp(a, "--camera-file")) {
            NEED_VALUE();
            o.camera_file = v;
        } else if (!strcmp(a, "--ref")) {
            NEED_VALUE();
            o.ref_dir = v;
        } else if (!strcmp(a, "--quality")) {
            NEED_VALUE();
            if (!tool_parse_quality(cmd, v, &o.quality)) {
                free(scenes);
                return TOOL_EXIT_USAGE;
            }
        } else if (!strcmp(a, "--split-budget") || !strcmp(a, "--b-split-budget")) {
            NEED_VALUE();
            const bool b = a[2] == 'b';
            if (!tool_parse_split_budget(cmd, a, v, b ? &o.b_split_budget : &o.split_budget)) {
                free(scenes);
                return TOOL_EXIT_USAGE;
            }
            if (b)
                o.with_b = b_budget_set = true;
        } else if (!strcmp(a, "--vs-embree")) {
            o.vs_embree = true;
        } else if (!strcmp(a, "--b-quality")) {
            NEED_VALUE();
            if (!tool_parse_quality(cmd, v, &o.b_quality)) {
                free(scenes);
                return TOOL_EXIT_USAGE;
            }
            o.with_b = b_quality_set = true;
        } else if (!strcmp(a, "--b-env")) {
            NEED_VALUE();
            const char *eq = strchr(v, '=');
            if (!eq || eq == v || (size_t)(eq - v) >= 255)
                BAD("--b-env: expected VAR=VALUE, got '%s'", v);
            o.b_env = v;
            o.with_b = true;
        } else if (!strcmp(a, "--csv")) {
            NEED_VALUE();
            csv_path = v;
        } else if (a[0] == '-' && a[1]) {
            BAD("unknown option '%s' (see isect bench --help)", a);
        } else {
            scenes[nscenes++] = a;
        }
    }
    if (o.with_b && !b_quality_set)
        o.b_quality = o.quality;
    if (o.with_b && !b_budget_set)
        o.b_split_budget = o.split_budget;
    if (o.vs_embree && !tool_embree_available())
        BAD("--vs-embree: this isect was built without Embree 3 (install libembree-dev, "
            "reconfigure and rebuild)");
    if (o.ref_dir && nscenes > 1)
        BAD("--ref DIR goes with exactly one scene");
    if (o.nthreads == 0) {
        o.threads[o.nthreads++] = 1;
        if (tool_cpu_count() > 1)
            o.threads[o.nthreads++] = tool_cpu_count();
    }
    if (csv_path) {
        if (!(o.csv = fopen(csv_path, "w"))) {
            tool_error(cmd, "cannot create '%s': %s", csv_path, strerror(errno));
            free(scenes);
            return TOOL_EXIT_FAIL;
        }
        fprintf(o.csv, "scene,triangles,set,threads,rays,isect_build_ms,isect_bytes_per_tri,"
                       "isect_mrays_per_s,embree_build_ms,embree_mrays_per_s,ratio,"
                       "disagree_frac%s\n",
                o.with_b ? ",b_build_ms,b_bytes_per_tri,b_mrays_per_s,b_over_a,b_differ" : "");
    }
    int rc = TOOL_EXIT_OK;
    if (nscenes == 0)
        rc = bench_scene(NULL, &o);
    for (int s = 0; s < nscenes && rc == TOOL_EXIT_OK; s++)
        rc = bench_scene(scenes[s], &o);
    if (o.csv && fclose(o.csv) != 0) {
        tool_error(cmd, "cannot write '%s'", csv_path);
        rc = TOOL_EXIT_FAIL;
    }
    free(scenes);
    return rc;
#undef NEED_VALUE
#undef BAD
}
