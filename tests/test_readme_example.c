#include <isect.h>
#include <math.h>
#include <stdio.h>

int main(void)
{
    /* one triangle in the plane z = 0 */
    const float vertices[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint32_t indices[] = {0, 1, 2};
    isect_scene *scene;
    isect_scene_create(&scene);
    isect_scene_add_triangles(scene, vertices, 3, 0, indices, 1, ISECT_BUFFER_COPY, NULL);
    if (isect_scene_commit(scene, NULL) != ISECT_OK) {
        fprintf(stderr, "commit: %s\n", isect_last_error());
        return 1;
    }
    /* a ray from z = 1 straight down through (0.25, 0.25) */
    isect_ray ray = {{0.25f, 0.25f, 1}, 0, {0, 0, -1}, INFINITY};
    isect_hit hit;
    isect_intersect1(scene, &ray, &hit);
    printf("t = %g, prim %u, u = %g, v = %g\n", hit.t, hit.prim_id, hit.u, hit.v);
    isect_scene_release(scene);
    return hit.t == 1.0f ? 0 : 1;
}
