/*
 * fuzz_file.h — the loader harnesses' helpers: the current input as a file
 * (a memfd, rewritten per run, read back through /proc/self/fd/N), and the
 * checks every load result must pass.
 */
#ifndef ISECT_FUZZ_FILE_H
#define ISECT_FUZZ_FILE_H

#include "mesh.h"

#include <stdbool.h>
#include <sys/mman.h>
#include <unistd.h>

static bool fz_file_set(const uint8_t *data, size_t size, char *path, size_t path_size)
{
    static int fd = -1;
    if (fd < 0) {
        fd = memfd_create("isect-fuzz", 0);
        if (fd < 0) {
            perror("memfd_create");
            abort();
        }
    }
    if (ftruncate(fd, 0) != 0)
        abort();
    size_t done = 0;
    while (done < size) {
        ssize_t w = pwrite(fd, data + done, size - done, (off_t)done);
        if (w <= 0)
            abort();
        done += (size_t)w;
    }
    snprintf(path, path_size, "/proc/self/fd/%d", fd);
    return true;
}

static void fz_check_mesh(bool ok, const tool_mesh *m, const char *err)
{
    if (!ok) {
        if (m->vertices || m->indices || m->vertex_count || m->triangle_count || !err[0]) {
            fprintf(stderr, "failed load left a non-empty mesh or no message (\"%s\")\n", err);
            abort();
        }
        return;
    }
    if (m->triangle_count && (!m->indices || !m->vertices)) {
        fprintf(stderr, "mesh with triangles but no buffers\n");
        abort();
    }
    for (size_t i = 0; i < 3 * m->triangle_count; i++) {
        uint32_t v = m->indices[i];
        if (v >= m->vertex_count) {
            fprintf(stderr, "index %u out of range (%zu vertices)\n", v, m->vertex_count);
            abort();
        }
        for (int k = 0; k < 3; k++)
            if (!isfinite(m->vertices[3 * (size_t)v + k])) {
                fprintf(stderr, "non-finite position of vertex %u\n", v);
                abort();
            }
    }
}

#endif
