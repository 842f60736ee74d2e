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

#endif
