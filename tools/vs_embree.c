/*
 * vs_embree.c — Embree 3 in the same process as isect, for
 * `isect bench --vs-embree`: the same mesh, the same rays, the same
 * chunking and threads, timed the same way, so the ratio comes from one
 * run.  Without ISECT_HAVE_EMBREE every entry point reports that Embree is
 * not available.
 */
#include "commands.h"
#include "mesh.h"
#include "raygen.h"

#include <stdio.h>
#include <stdlib.h>

#ifdef ISECT_HAVE_EMBREE

#include <embree3/rtcore.h>
#include <math.h>
#include <pmmintrin.h>
#include <string.h>
#include <xmmintrin.h>

struct tool_embree {
    RTCDevice device;
    RTCScene scene;
    _Atomic long long bytes; /* Embree's allocations, net, from its memory monitor */
    long long bvh_bytes;     /* what rtcCommitScene kept (the BVH and leaves) */
};

/* Embree reports every allocation and release here (from its threads). */
static bool on_memory(void *user, ssize_t bytes, bool post)
{
    (void)post;
    struct tool_embree *e = user;
    e->bytes += bytes;
    return true;
}

bool tool_embree_available(void) { return true; }

long long tool_embree_bvh_bytes(const tool_embree *e) { return e ? e->bvh_bytes : 0; }

static char g_embree_error[256];

static void on_error(void *user, enum RTCError code, const char *str)
{
    (void)user;
    snprintf(g_embree_error, sizeof g_embree_error, "embree error %d: %s", (int)code,
             str ? str : "(no message)");
}

tool_embree *tool_embree_create(const tool_mesh *m, unsigned threads, double *build_ms,
                                char *err, size_t err_size)
{
    char cfg[64];
    snprintf(cfg, sizeof cfg, "threads=%u", threads);
    g_embree_error[0] = '\0';
    tool_embree *e = calloc(1, sizeof *e);
    if (!e) {
        snprintf(err, err_size, "out of memory");
        return NULL;
    }
    const unsigned csr = _mm_getcsr();
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    e->device = rtcNewDevice(cfg);
    if (!e->device) {
        snprintf(err, err_size, "rtcNewDevice(\"%s\") failed (error %d)", cfg,
                 (int)rtcGetDeviceError(NULL));
        free(e);
        _mm_setcsr(csr);
        return NULL;
    }
    rtcSetDeviceErrorFunction(e->device, on_error, NULL);
    rtcSetDeviceMemoryMonitorFunction(e->device, on_memory, e);
    e->scene = rtcNewScene(e->device);
    rtcSetSceneFlags(e->scene, RTC_SCENE_FLAG_NONE);
    rtcSetSceneBuildQuality(e->scene, RTC_BUILD_QUALITY_MEDIUM);
    RTCGeometry g = rtcNewGeometry(e->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, RTC_BUILD_QUALITY_MEDIUM);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                        3 * sizeof(float), m->vertex_count);
    uint32_t *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           3 * sizeof(uint32_t), m->triangle_count);
    if (vb && ib) {
        memcpy(vb, m->vertices, m->vertex_count * 3 * sizeof(float));
        memcpy(ib, m->indices, m->triangle_count * 3 * sizeof(uint32_t));
    }
    rtcCommitGeometry(g);
    rtcAttachGeometry(e->scene, g);
    rtcReleaseGeometry(g);
    const long long before = e->bytes;
    const double t0 = tool_now();
    rtcCommitScene(e->scene);
    *build_ms = (tool_now() - t0) * 1e3;
    e->bvh_bytes = e->bytes - before;
    _mm_setcsr(csr);
    if (g_embree_error[0]) {
        snprintf(err, err_size, "%s", g_embree_error);
        tool_embree_release(e);
        return NULL;
    }
    return e;
}

typedef struct embree_job {
    RTCScene scene;
    const isect_ray *rays;
    tool_hit16 *hits;
    bool occluded;
} embree_job;

static void embree_chunk(void *ctx, size_t b, size_t e, unsigned worker)
{
    (void)worker;
    const embree_job *j = ctx;
    const unsigned csr = _mm_getcsr();
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    struct RTCIntersectContext ictx;
    rtcInitIntersectContext(&ictx);
    for (size_t i = b; i < e; i++) {
        const isect_ray *s = &j->rays[i];
        struct RTCRayHit rh;
        rh.ray.org_x = s->org[0];
        rh.ray.org_y = s->org[1];
        rh.ray.org_z = s->org[2];
        rh.ray.tnear = s->tmin;
        rh.ray.dir_x = s->dir[0];
        rh.ray.dir_y = s->dir[1];
        rh.ray.dir_z = s->dir[2];
        rh.ray.time = 0.0f;
        rh.ray.tfar = s->tmax;
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        if (j->occluded) {
            rtcOccluded1(j->scene, &ictx, &rh.ray);
            j->hits[i] = rh.ray.tfar == -INFINITY ? (tool_hit16){0.0f, 0.0f, 0.0f, 0u}
                                                  : (tool_hit16){INFINITY, 0.0f, 0.0f, TOOL_MISS_PRIM};
        } else {
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(j->scene, &ictx, &rh);
            j->hits[i] = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID
                             ? (tool_hit16){INFINITY, 0.0f, 0.0f, TOOL_MISS_PRIM}
                             : (tool_hit16){rh.ray.tfar, rh.hit.u, rh.hit.v, rh.hit.primID};
        }
    }
    _mm_setcsr(csr);
}

double tool_embree_pass(tool_embree *e, const isect_ray *rays, tool_hit16 *hits, size_t n,
                        bool occluded, unsigned threads)
{
    embree_job j = {e->scene, rays, hits, occluded};
    const double t0 = tool_now();
    tool_parallel_for(n, 256, threads, embree_chunk, &j);
    return tool_now() - t0;
}

void tool_embree_release(tool_embree *e)
{
    if (!e)
        return;
    if (e->scene)
        rtcReleaseScene(e->scene);
    if (e->device)
        rtcReleaseDevice(e->device);
    free(e);
}

#else /* !ISECT_HAVE_EMBREE */

bool tool_embree_available(void) { return false; }

long long tool_embree_bvh_bytes(const tool_embree *e)
{
    (void)e;
    return 0;
}

tool_embree *tool_embree_create(const tool_mesh *m, unsigned threads, double *build_ms,
                                char *err, size_t err_size)
{
    (void)m, (void)threads, (void)build_ms;
    snprintf(err, err_size, "this isect was built without Embree 3 (install libembree-dev and "
                            "reconfigure)");
    return NULL;
}

double tool_embree_pass(tool_embree *e, const struct isect_ray *rays, tool_hit16 *hits, size_t n,
                        bool occluded, unsigned threads)
{
    (void)e, (void)rays, (void)hits, (void)n, (void)occluded, (void)threads;
    return 0.0;
}

void tool_embree_release(tool_embree *e) { (void)e; }

#endif
