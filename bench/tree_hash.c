/*
 * tree_hash.c — a fingerprint of the tree a commit builds: the FNV-1a hash
 * of the committed 8-wide tree's node and leaf-block arrays, for each
 * build quality and thread count.  Builder changes meant to keep the trees
 * (a faster binning, a different schedule) are checked by running it before
 * and after: equal lines, the same trees bit for bit; the lines of 1 and 2
 * threads must always agree (the tree never depends on the thread count).
 *
 *   tree_hash MESH|--builtin [...]
 *
 * One line per mesh, quality (default, high, fast) and thread count (1, 2):
 * the wide node and block counts and the hash.  --builtin is the isect
 * tool's built-in scene as one triangle mesh (default_scene_mesh), for
 * checks that have no mesh files: CI compares its lines between the
 * SSE2 build and the portable one (-U__SSE2__), whose builders must make
 * the same trees.
 */
#define _POSIX_C_SOURCE 200809L
#include "default_scene.h"
#include "internal.h"
#include "mesh.h"
#include "wide.h"

#include <stdio.h>
#include <string.h>

static uint64_t fnv1a(uint64_t h, const void *p, size_t n)
{
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++) {
        h ^= c[i];
        h *= 1099511628211ull;
    }
    return h;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: tree_hash MESH|--builtin [...]\n");
        return 2;
    }
    static const struct {
        const char *name;
        isect_build_quality q;
    } qualities[] = {{"default", ISECT_BUILD_DEFAULT}, {"high", ISECT_BUILD_HIGH}, {"fast", ISECT_BUILD_FAST}};
    for (int i = 1; i < argc; i++) {
        tool_mesh mesh;
        char err[512];
        if (strcmp(argv[i], "--builtin") == 0) {
            if (!default_scene_mesh(&mesh)) {
                fprintf(stderr, "tree_hash: out of memory for the built-in scene\n");
                return 1;
            }
        } else if (!mesh_load(argv[i], &mesh, err, sizeof err)) {
            fprintf(stderr, "tree_hash: %s\n", err);
            return 1;
        }
        for (size_t q = 0; q < sizeof qualities / sizeof qualities[0]; q++)
            for (unsigned threads = 1; threads <= 2; threads++) {
                isect_scene *s = NULL;
                isect_build_options o;
                isect_build_options_init(&o);
                o.quality = qualities[q].q;
                o.threads = threads;
                if (isect_scene_create(&s) != ISECT_OK ||
                    isect_scene_add_triangles(s, mesh.vertices, mesh.vertex_count, 0, mesh.indices,
                                              mesh.triangle_count, 0, NULL) != ISECT_OK ||
                    isect_scene_commit(s, &o) != ISECT_OK) {
                    fprintf(stderr, "tree_hash: %s: %s\n", argv[i], isect_last_error());
                    return 1;
                }
                const isect_wide_bvh *w = s->wide;
                uint64_t h = 1469598103934665603ull;
                size_t nodes = 0, blocks = 0;
                if (w) {
                    h = fnv1a(h, w->nodes, w->node_count * sizeof *w->nodes);
                    h = fnv1a(h, w->blocks, w->block_count * sizeof *w->blocks);
                    nodes = w->node_count;
                    blocks = w->block_count;
                }
                printf("%s %s threads=%u nodes=%zu blocks=%zu hash=%016llx\n", argv[i], qualities[q].name, threads,
                       nodes, blocks, (unsigned long long)h);
                isect_scene_release(s);
            }
        mesh_free(&mesh);
    }
    return 0;
}
