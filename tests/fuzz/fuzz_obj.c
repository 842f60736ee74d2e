/*
 * fuzz_obj.c — the tool's OBJ loader (tools/obj_load.c through mesh_load)
 * on arbitrary bytes, and its float parser against strtof.
 *
 * mesh_load takes only a path, so each input is written to a memfd and
 * loaded as /proc/self/fd/N.  A successful load must give a mesh whose
 * indices are all in range and whose used positions are finite; a failed
 * one an empty mesh and a message.  mesh_parse_float must return exactly
 * strtof's value (bits; any NaN for NaN) and end pointer, or NULL where
 * strtof parses nothing.
 */
#define _GNU_SOURCE
#include "fuzz_common.h"
#include "fuzz_file.h"

#include "mesh.h"

#include <stdbool.h>

static void check_float_parser(const uint8_t *data, size_t size)
{
    size_t n = size < 64 ? size : 64;
    char buf[65];
    memcpy(buf, data, n);
    buf[n] = '\0';
    float a = 0.0f;
    const char *end = mesh_parse_float(buf, &a);
    char *send;
    float b = strtof(buf, &send);
    if (send == buf) {
        if (end != NULL) {
            fprintf(stderr, "mesh_parse_float parsed \"%s\" where strtof parses nothing\n", buf);
            abort();
        }
        return;
    }
    if (end != send || !((isnan(a) && isnan(b)) || fz_floatbits(a) == fz_floatbits(b))) {
        fprintf(stderr, "mesh_parse_float(\"%s\") = %a (end +%td), strtof = %a (end +%td)\n", buf, a,
                end ? end - buf : -1, b, send - buf);
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    check_float_parser(data, size);
    char path[64];
    if (!fz_file_set(data, size, path, sizeof path))
        return 0;
    tool_mesh m;
    char err[256];
    bool ok = mesh_load_obj(path, &m, err, sizeof err);
    fz_check_mesh(ok, &m, err);
    mesh_free(&m);
    /* through the content sniffing too (it may pick the PLY parser) */
    ok = mesh_load(path, &m, err, sizeof err);
    fz_check_mesh(ok, &m, err);
    mesh_free(&m);
    return 0;
}
