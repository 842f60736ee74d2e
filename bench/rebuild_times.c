/*
 * rebuild_times.c — the per-frame rebuild: a mesh whose vertices move every
 * frame, its BVH built again each frame, in one process.
 *
 *   rebuild_times SCENE MODE THREADS FRAMES
 *
 * MODE:
 *   isect-new-default, isect-new-fast        a new scene each frame (shared
 *                                            buffers, commit, release)
 *   isect-rebuild-default, isect-rebuild-fast one scene, isect_scene_rebuild
 *                                            each frame
 *   isect-refit-default, isect-refit-fast    one scene, isect_scene_refit
 *                                            each frame
 *   embree-medium, embree-low, embree-refit  one Embree 3 scene,
 *                                            rtcUpdateGeometryBuffer and
 *                                            rtcCommitScene each frame
 *                                            (MEDIUM; LOW with
 *                                            RTC_SCENE_FLAG_DYNAMIC; and
 *                                            that with the geometry's
 *                                            quality REFIT), when built
 *                                            with Embree
 *
 * Prints the first build's time, the median of the FRAMES rebuilds that
 * follow it (each frame's motion outside the timing), and the resident
 * memory the process holds beyond what it held before the first build, per
 * triangle (/proc/self/statm): after the first build (first_bytes_per_tri)
 * and after the last frame (kept_bytes_per_tri; for the new-scene modes
 * after the last scene's release, so what the C library kept).
 */
#include "isect.h"
#include "mesh.h"

#ifdef ISECT_HAVE_EMBREE
#include <embree3/rtcore.h>
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MAX_FRAMES 1000

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1e3 * (double)t.tv_sec + 1e-6 * (double)t.tv_nsec;
}

/* resident bytes of the process (0 where /proc/self/statm cannot be read) */
static double resident_bytes(void)
{
    FILE *f = fopen("/proc/self/statm", "r");
    long size = 0, resident = 0;
    if (!f)
        return 0.0;
    if (fscanf(f, "%ld %ld", &size, &resident) != 2)
        resident = 0;
    fclose(f);
    return (double)resident * 4096.0;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* the frame's motion: every vertex up by 1e-4 */
static void move(float *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        v[3 * i + 1] += 1e-4f;
}

static bool isect_frames(tool_mesh *m, bool rebuild, bool refit, bool fast, unsigned threads, int frames,
                         double *first, double *t, double *held, double *kept)
{
    const double before = resident_bytes();
    isect_build_options o;
    isect_build_options_init(&o);
    o.threads = threads;
    o.quality = fast ? ISECT_BUILD_FAST : ISECT_BUILD_DEFAULT;
    isect_scene *s = NULL;
    for (int k = -1; k < frames; k++) {
        if (k >= 0)
            move(m->vertices, m->vertex_count);
        const double t0 = now_ms();
        isect_status st;
        if (refit && s) {
            st = isect_scene_refit(s);
        } else if (rebuild && s) {
            st = isect_scene_rebuild(s, &o);
        } else {
            st = isect_scene_create(&s);
            if (st == ISECT_OK)
                st = isect_scene_add_triangles(s, m->vertices, m->vertex_count, 0, m->indices, m->triangle_count,
                                               ISECT_BUFFER_SHARED, NULL);
            if (st == ISECT_OK)
                st = isect_scene_commit(s, &o);
        }
        if (st != ISECT_OK) {
            fprintf(stderr, "rebuild_times: %s\n", isect_last_error());
            isect_scene_release(s);
            return false;
        }
        if (!rebuild && !refit) {
            isect_scene_release(s);
            s = NULL;
        }
        const double ms = now_ms() - t0;
        if (k < 0) {
            *first = ms;
            *held = resident_bytes() - before;
        } else {
            t[k] = ms;
        }
    }
    *kept = resident_bytes() - before;
    isect_scene_release(s);
    return true;
}

#ifdef ISECT_HAVE_EMBREE
static bool embree_frames(const tool_mesh *m, bool low, bool refit, unsigned threads, int frames, double *first, double *t,
                          double *held, double *kept)
{
    const double before = resident_bytes();
    char cfg[64];
    snprintf(cfg, sizeof cfg, "threads=%u", threads);
    RTCDevice d = rtcNewDevice(cfg);
    if (!d) {
        fprintf(stderr, "rebuild_times: rtcNewDevice failed\n");
        return false;
    }
    RTCScene s = rtcNewScene(d);
    rtcSetSceneFlags(s, low ? RTC_SCENE_FLAG_DYNAMIC : RTC_SCENE_FLAG_NONE);
    rtcSetSceneBuildQuality(s, low ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_MEDIUM);
    RTCGeometry g = rtcNewGeometry(d, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, refit ? RTC_BUILD_QUALITY_REFIT : low ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_MEDIUM);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                        m->vertex_count);
    uint32_t *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t),
                                           m->triangle_count);
    if (!vb || !ib) {
        fprintf(stderr, "rebuild_times: Embree could not allocate the buffers\n");
        rtcReleaseGeometry(g);
        rtcReleaseScene(s);
        rtcReleaseDevice(d);
        return false;
    }
    memcpy(vb, m->vertices, m->vertex_count * 3 * sizeof(float));
    memcpy(ib, m->indices, m->triangle_count * 3 * sizeof(uint32_t));
    rtcCommitGeometry(g);
    rtcAttachGeometry(s, g);
    double t0 = now_ms();
    rtcCommitScene(s);
    *first = now_ms() - t0;
    *held = resident_bytes() - before;
    for (int k = 0; k < frames; k++) {
        move(vb, m->vertex_count);
        t0 = now_ms();
        rtcUpdateGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0);
        rtcCommitGeometry(g);
        rtcCommitScene(s);
        t[k] = now_ms() - t0;
    }
    *kept = resident_bytes() - before;
    rtcReleaseGeometry(g);
    rtcReleaseScene(s);
    rtcReleaseDevice(d);
    return true;
}
#endif

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: rebuild_times SCENE MODE THREADS FRAMES (see the source for MODE)\n");
        return 2;
    }
    const char *mode = argv[2];
    const int threads = atoi(argv[3]), frames = atoi(argv[4]);
    if (threads < 0 || frames < 1 || frames > MAX_FRAMES) {
        fprintf(stderr, "rebuild_times: THREADS >= 0 and FRAMES in 1..%d\n", MAX_FRAMES);
        return 2;
    }
    tool_mesh m;
    char err[512];
    if (!mesh_load(argv[1], &m, err, sizeof err)) {
        fprintf(stderr, "rebuild_times: %s\n", err);
        return 1;
    }
    static double t[MAX_FRAMES];
    double first = 0, held = 0, kept = 0;
    bool ok;
    if (!strcmp(mode, "isect-new-default") || !strcmp(mode, "isect-new-fast") ||
        !strcmp(mode, "isect-rebuild-default") || !strcmp(mode, "isect-rebuild-fast") ||
        !strcmp(mode, "isect-refit-default") || !strcmp(mode, "isect-refit-fast")) {
        ok = isect_frames(&m, strstr(mode, "rebuild") != NULL, strstr(mode, "refit") != NULL,
                          strstr(mode, "fast") != NULL, (unsigned)threads, frames, &first, t, &held, &kept);
    } else if (!strcmp(mode, "embree-medium") || !strcmp(mode, "embree-low") || !strcmp(mode, "embree-refit")) {
#ifdef ISECT_HAVE_EMBREE
        ok = embree_frames(&m, strcmp(mode, "embree-medium") != 0, !strcmp(mode, "embree-refit"), (unsigned)threads,
                           frames, &first, t, &held, &kept);
#else
        fprintf(stderr, "rebuild_times: built without Embree\n");
        ok = false;
#endif
    } else {
        fprintf(stderr, "rebuild_times: unknown mode %s\n", mode);
        mesh_free(&m);
        return 2;
    }
    const size_t triangles = m.triangle_count;
    mesh_free(&m);
    if (!ok)
        return 1;
    qsort(t, (size_t)frames, sizeof *t, cmp_double);
    const double per = triangles ? 1.0 / (double)triangles : 0.0;
    printf("rebuild_times mode=%s threads=%d frames=%d first_ms=%.2f rebuild_ms=%.2f first_bytes_per_tri=%.1f "
           "kept_bytes_per_tri=%.1f\n",
           mode, threads, frames, first, t[frames / 2], held * per, kept * per);
    return 0;
}
