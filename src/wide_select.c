/*
 * wide_select.c — run-time choice of the traversal kernel from the CPU
 * (__builtin_cpu_supports), so one binary runs the fastest kernel the
 * machine has and runs correctly on any x86-64.  The environment variable
 * ISECT_KERNEL=scalar|avx2|avx512 forces one (for tests and benchmarks);
 * a kernel the CPU cannot run is never chosen.
 */
#include "wide.h"

#include <pthread.h>

#include <stdlib.h>

static bool cpu_has_avx2(void)
{
#if defined(__x86_64__) || defined(__i386__)
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
    return false;
#endif
}

static bool cpu_has_avx512(void)
{
#if defined(__x86_64__) || defined(__i386__)
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
           __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw");
#else
    return false;
#endif
}

/* Filled once: commits on several threads call this at the same time, and
 * rewriting the list on every call was a data race (ThreadSanitizer,
 * tests/test_tsan_stress.c). */
#ifdef ISECT_HAVE_KERNEL_B
/* bench/kernel_b.c: a development build's second AVX-512 (or AVX2) kernel,
 * never the default (it is listed before avx2), chosen only by
 * ISECT_KERNEL */
extern const isect_wide_kernel isect__wide_kernel_b;
#endif
static const isect_wide_kernel *kernel_list[5];
static pthread_once_t kernel_list_once = PTHREAD_ONCE_INIT;

static void fill_kernel_list(void)
{
    int n = 0;
    kernel_list[n++] = &isect__wide_kernel_scalar;
#ifdef ISECT_HAVE_KERNEL_B
#ifdef ISECT_KERNEL_B_AVX2
    if (cpu_has_avx2())
#else
    if (cpu_has_avx512())
#endif
        kernel_list[n++] = &isect__wide_kernel_b;
#endif
    if (cpu_has_avx2() && isect__wide_kernel_avx2.intersect_ray)
        kernel_list[n++] = &isect__wide_kernel_avx2;
    if (cpu_has_avx512() && isect__wide_kernel_avx512.intersect_ray)
        kernel_list[n++] = &isect__wide_kernel_avx512;
    kernel_list[n] = NULL;
}

const isect_wide_kernel *const *isect__wide_kernels_available(void)
{
    pthread_once(&kernel_list_once, fill_kernel_list);
    return kernel_list;
}

const isect_wide_kernel *isect__wide_select_kernel(void)
{
    const isect_wide_kernel *const *avail = isect__wide_kernels_available();
    const isect_wide_kernel *best = avail[0];
    for (int i = 0; avail[i]; i++)
        best = avail[i]; /* the list is ordered slowest to fastest */
    const char *force = getenv("ISECT_KERNEL");
    if (force && *force)
        for (int i = 0; avail[i]; i++)
            if (strcmp(avail[i]->name, force) == 0)
                return avail[i];
    return best;
}
