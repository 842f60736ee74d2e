/*
 * default_scene.h — the built-in scene of `isect render` / `isect bench`,
 * built in code: a checkered floor of triangles, a twisted torus (a
 * triangle mesh) and spheres resting on the floor.  y is up.
 */
#ifndef ISECT_TOOL_DEFAULT_SCENE_H
#define ISECT_TOOL_DEFAULT_SCENE_H

#include "camera.h"
#include "mesh.h"

#include <isect.h>

#define DEFAULT_SCENE_SPHERES 7

typedef struct default_scene {
    tool_mesh floor;  /* geometry 0 */
    tool_mesh object; /* geometry 1: the twisted torus */
    float spheres[4 * DEFAULT_SCENE_SPHERES]; /* geometry 2: centre, radius */
    float sphere_color[3 * DEFAULT_SCENE_SPHERES];
} default_scene;

/* false on out of memory. */
bool default_scene_build(default_scene *s);
void default_scene_free(default_scene *s);

/* Add the three geometries to an uncommitted scene (ids 0, 1, 2; buffers
 * copied). */
isect_status default_scene_add(const default_scene *s, isect_scene *scene);

/* The whole scene as one triangle mesh (spheres as subdivided icospheres),
 * for the triangle-only paths (bench, trace, Embree).  false on OOM. */
bool default_scene_mesh(tool_mesh *out);

/* The built-in scene's camera.  PROTOCOL.md §4's rule (look at the box
 * centre along -z from 1.5 diagonals) would see the floor edge-on, so this
 * scene frames its box from above and to the right instead: eye = centre +
 * 0.78 D normalize(0.3, 0.42, 1), up = +y, fovy = 40. */
camera default_scene_camera(const double lo[3], const double hi[3]);

#endif
