/* testutil.c — see testutil.h. */
#include "testutil.h"

#include <stdarg.h>
#include <sys/stat.h>

long tu_checks, tu_failures;

void tu_fail(const char *file, int line, const char *fmt, ...)
{
    tu_failures++;
    if (tu_failures > 50)
        return; /* keep the log readable */
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "%s:%d: FAILED: ", file, line);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

int tu_finish(const char *name)
{
    printf("%s: %ld passed, %ld failed\n", name, tu_checks - tu_failures, tu_failures);
    return tu_failures ? 1 : 0;
}

void tu_seed(tu_rng *r, uint64_t state, uint64_t seq)
{
    r->state = 0;
    r->inc = (seq << 1) | 1u;
    tu_next(r);
    r->state += state;
    tu_next(r);
}

uint32_t tu_next(tu_rng *r)
{
    uint64_t old = r->state;
    r->state = old * 6364136223846793005ULL + r->inc;
    uint32_t x = (uint32_t)(((old >> 18) ^ old) >> 27);
    uint32_t rot = (uint32_t)(old >> 59);
    return (x >> rot) | (x << ((-rot) & 31));
}

float tu_uniform(tu_rng *r) { return (float)(tu_next(r) >> 8) * 0x1p-24f; }

float tu_range(tu_rng *r, float lo, float hi) { return lo + (hi - lo) * tu_uniform(r); }

void tu_unit_vector(tu_rng *r, float v[3])
{
    for (;;) {
        float x = tu_range(r, -1, 1), y = tu_range(r, -1, 1), z = tu_range(r, -1, 1);
        float l2 = x * x + y * y + z * z;
        if (l2 > 1e-4f && l2 <= 1.0f) {
            float inv = 1.0f / sqrtf(l2);
            v[0] = x * inv, v[1] = y * inv, v[2] = z * inv;
            return;
        }
    }
}

const char *tu_shared_dir(void)
{
    static char path[4096];
    struct stat st;
    const char *env = getenv("ISECT_SHARED_DIR");
    const char *cand[2] = {env, "../shared"};
    for (int i = 0; i < 2; i++) {
        if (!cand[i])
            continue;
        snprintf(path, sizeof path, "%s/scenes", cand[i]);
        if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) {
            snprintf(path, sizeof path, "%s", cand[i]);
            return path;
        }
    }
    return NULL;
}

double tu_scale(void)
{
    const char *e = getenv("ISECT_TEST_SCALE");
    double s = e ? atof(e) : 1.0;
    return s > 0.0 ? s : 1.0;
}

size_t tu_scaled(size_t n)
{
    double v = (double)n * tu_scale();
    return v < 1.0 ? 1 : (size_t)v;
}
