/*
 * fuzz_ply.c — the tool's PLY loader (tools/ply_load.c: ascii, binary
 * little and big endian, gzip) on arbitrary bytes, through a memfd; the same
 * checks on the result as fuzz_obj.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"
#include "fuzz_file.h"

#include "mesh.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[64];
    if (!fz_file_set(data, size, path, sizeof path))
        return 0;
    tool_mesh m;
    char err[256];
    bool ok = mesh_load_ply(path, &m, err, sizeof err);
    fz_check_mesh(ok, &m, err);
    mesh_free(&m);
    return 0;
}
