/*
 * camera.h — the pinhole camera of ../shared/bench/PROTOCOL.md §4, in double
 * precision so that primary rays match `embree-peer gen` bit for bit, and
 * the double 3-vectors the ray generators use.
 */
#ifndef ISECT_TOOL_CAMERA_H
#define ISECT_TOOL_CAMERA_H

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

typedef struct dvec3 { double x, y, z; } dvec3;

static inline dvec3 dv3(double x, double y, double z) { return (dvec3){x, y, z}; }
static inline dvec3 dv_add(dvec3 a, dvec3 b) { return dv3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline dvec3 dv_sub(dvec3 a, dvec3 b) { return dv3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline dvec3 dv_scale(dvec3 a, double s) { return dv3(a.x * s, a.y * s, a.z * s); }
static inline double dv_dot(dvec3 a, dvec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline double dv_len(dvec3 a) { return sqrt(dv_dot(a, a)); }
/* normalize(v) = v * (1 / sqrt(v.v)), exactly as PROTOCOL.md writes it. */
static inline dvec3 dv_norm(dvec3 a) { return dv_scale(a, 1.0 / dv_len(a)); }
static inline dvec3 dv_cross(dvec3 a, dvec3 b)
{
    return dv3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
/* Round each component to float and back (the value as stored). */
static inline dvec3 dv_to_float(dvec3 a) { return dv3((float)a.x, (float)a.y, (float)a.z); }

typedef struct camera {
    dvec3 eye, target, up;
    double fovy; /* degrees, in (0, 180) */
} camera;

/* The frame derived from a camera and an image size. */
typedef struct camera_frame {
    dvec3 eye, F, R, U; /* forward, right, up (unit) */
    double h, aspect;   /* tan(fovy/2), W/H */
    int width, height;
} camera_frame;

/* "ex,ey,ez,tx,ty,tz,ux,uy,uz,fovy" -> false on a malformed string or a
 * fovy outside (0, 180). */
bool camera_parse(const char *s, camera *cam);

/* A cameras.txt-style file: lines "name ex,ey,...,fovy"; picks the line
 * whose name is the base name of scene_path.  false with a message in err
 * when the file cannot be read or has no such line. */
bool camera_from_file(const char *file, const char *scene_path, camera *cam, char *err,
                      size_t err_size);

/* PROTOCOL.md §4's default: C = bbox centre, D = its diagonal,
 * E = C + (0, 0, 1.5 D), T = C, Up = +y, fovy = 40. */
camera camera_default(const double lo[3], const double hi[3]);

/* false when eye == target or up is parallel to the view direction. */
bool camera_make_frame(const camera *cam, int width, int height, camera_frame *f);

/* The unit direction through image point (x + jx, y + jy) (pixel x from the
 * left, y from the top; jx = jy = 0.5 is the pixel centre, PROTOCOL.md's
 * primary ray). */
dvec3 camera_dir(const camera_frame *f, int x, int y, double jx, double jy);

#endif
