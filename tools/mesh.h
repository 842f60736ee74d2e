/*
 * mesh.h — triangle meshes as the tools load them (OBJ, PLY), never the
 * library.  Triangles are fan-triangulated in file order, so prim_id i is
 * the i-th triangle of the file as ../shared/bench/PROTOCOL.md defines it.
 */
#ifndef ISECT_TOOL_MESH_H
#define ISECT_TOOL_MESH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef struct tool_mesh {
    float *vertices;        /* vertex_count * 3 floats */
    size_t vertex_count;
    uint32_t *indices;      /* triangle_count * 3 */
    size_t triangle_count;
} tool_mesh;

/* Load an OBJ (plain or gzip, detected by content) or a PLY (by its "ply"
 * magic).  On failure returns false, leaves *mesh empty and writes a message
 * naming the file and line (or byte offset) into err. */
bool mesh_load(const char *path, tool_mesh *mesh, char *err, size_t err_size);
void mesh_free(tool_mesh *mesh);

/* ---- loader internals (tools/mesh.c, obj_load.c, ply_load.c) ----------- */

/* The two parsers behind mesh_load; same contract as mesh_load. */
bool mesh_load_obj(const char *path, tool_mesh *mesh, char *err, size_t err_size);
bool mesh_load_ply(const char *path, tool_mesh *mesh, char *err, size_t err_size);

/* Parse a decimal (or anything strtof accepts) starting at p into a float
 * with strtof's rounding (correctly rounded, "C" locale).  Returns the end
 * of the number, or NULL when p does not start a number.  A fast exact path
 * handles ordinary decimals; everything else goes to strtof.  The number
 * must be followed by a NUL somewhere (strtof may look ahead). */
const char *mesh_parse_float(const char *p, float *out);

/* snprintf into err (never overflows; err may be NULL). */
void mesh_error(char *err, size_t err_size, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* *p = realloc(*p, n * elem) with n >= need, growing geometrically from *cap;
 * false on size_t overflow or allocation failure (*p is then unchanged). */
bool mesh_grow(void **p, size_t *cap, size_t need, size_t elem);

#endif
