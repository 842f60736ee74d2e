/*
 * testutil.h — the small harness every test program uses: CHECK macros that
 * count and report failures with file and line, a seeded PCG32 generator,
 * and access to ../shared (tests that need it skip cleanly without it).
 */
#ifndef ISECT_TESTUTIL_H
#define ISECT_TESTUTIL_H

#include "isect.h"

#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

extern long tu_checks, tu_failures;

void tu_fail(const char *file, int line, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

#define CHECK(cond)                                                                               \
    do {                                                                                          \
        tu_checks++;                                                                              \
        if (!(cond))                                                                              \
            tu_fail(__FILE__, __LINE__, "CHECK(%s)", #cond);                                      \
    } while (0)

#define CHECK_MSG(cond, ...)                                                                      \
    do {                                                                                          \
        tu_checks++;                                                                              \
        if (!(cond))                                                                              \
            tu_fail(__FILE__, __LINE__, __VA_ARGS__);                                             \
    } while (0)

/* exact equality of two floats (bitwise for NaN-free values, +0 == -0) */
#define CHECK_FEQ(a, b)                                                                           \
    do {                                                                                          \
        double tu_a = (a), tu_b = (b);                                                            \
        tu_checks++;                                                                              \
        if (!(tu_a == tu_b))                                                                      \
            tu_fail(__FILE__, __LINE__, "%s == %s: %.9g != %.9g", #a, #b, tu_a, tu_b);            \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                                     \
    do {                                                                                          \
        double tu_a = (a), tu_b = (b);                                                            \
        tu_checks++;                                                                              \
        if (!(fabs(tu_a - tu_b) <= (tol)))                                                        \
            tu_fail(__FILE__, __LINE__, "%s ~ %s: %.9g vs %.9g (tol %g)", #a, #b, tu_a, tu_b,     \
                    (double)(tol));                                                               \
    } while (0)

#define CHECK_STATUS(call, expected)                                                              \
    do {                                                                                          \
        isect_status tu_s = (call);                                                               \
        tu_checks++;                                                                              \
        if (tu_s != (expected))                                                                   \
            tu_fail(__FILE__, __LINE__, "%s returned %s, expected %s (%s)", #call,                \
                    isect_status_string(tu_s), isect_status_string(expected), isect_last_error()); \
    } while (0)

#define CHECK_OK(call) CHECK_STATUS(call, ISECT_OK)

/* Print the summary line ("name: N passed, N failed") and return the exit code. */
int tu_finish(const char *name);

/* PCG32 (O'Neill), seeded like pcg32_srandom_r. */
typedef struct tu_rng {
    uint64_t state, inc;
} tu_rng;
void tu_seed(tu_rng *r, uint64_t state, uint64_t seq);
uint32_t tu_next(tu_rng *r);
float tu_uniform(tu_rng *r);                  /* [0, 1) */
float tu_range(tu_rng *r, float lo, float hi); /* [lo, hi) */
void tu_unit_vector(tu_rng *r, float v[3]);    /* uniform on the sphere */

/* Path of ../shared (env ISECT_SHARED_DIR, else ../shared from the
 * working directory), or NULL when it is not there. */
const char *tu_shared_dir(void);

/* Scale factor for test sizes: env ISECT_TEST_SCALE (default 1; the
 * sanitizer runs in CI set it below 1).  tu_scaled(n) = max(1, n * scale). */
double tu_scale(void);
size_t tu_scaled(size_t n);

/* Read a (gzipped or plain) OBJ's `v` and `f` lines: triangles
 * fan-triangulated in file order (PROTOCOL.md's numbering), 1-based or
 * negative indices, /vt/vn suffixes skipped.  On success *verts (3 floats
 * per vertex) and *tris (3 indices per triangle) are malloc'd for the
 * caller to free; false on a missing file, a malformed line or an index out
 * of range (testutil_obj.c). */
bool tu_load_obj_gz(const char *path, float **verts, size_t *nv, uint32_t **tris, size_t *nt);

/* Exit code ctest reads as "skipped". */
#define TU_SKIP 77

#endif
