/*
 * alloc.c — every allocation of the library goes through here, to the
 * scene's allocator (malloc-based by default), so that a caller can count,
 * limit or fail allocations (the fault-injection tests do).
 */
#include "internal.h"

#include <stdint.h>
#include <string.h>

#include <stdlib.h>
#include <sys/mman.h>

/* Blocks of 1 MiB or more are 2 MiB aligned, rounded up to whole 2 MiB
 * pages and marked for transparent huge pages.  A build touches every page
 * of its arrays once, and on a VM the first-touch fault of each 4 KiB page
 * was a fifth of the build time; and traversal jumps across the node and
 * leaf arrays at random, where each 4 KiB page costs a TLB entry (and on a
 * VM a two-level page walk when it misses): Crytek Sponza's 2 MB node array
 * on huge pages made its diffuse rays 25% faster (BENCHMARKS.md).  The
 * rounding costs at most 2 MiB per array, only for arrays of 1 MiB or more. */
#define HUGE_BLOCK ((size_t)1 << 20)
#define HUGE_PAGE ((size_t)2 << 20)

static void *default_aligned_alloc(void *user, size_t alignment, size_t size)
{
    (void)user;
    void *p = NULL;
    if (alignment < sizeof(void *))
        alignment = sizeof(void *);
    bool huge = size >= HUGE_BLOCK && size <= SIZE_MAX - HUGE_PAGE;
    if (huge) {
        if (alignment < HUGE_PAGE)
            alignment = HUGE_PAGE;
        size = (size + HUGE_PAGE - 1) & ~(HUGE_PAGE - 1);
    }
    if (posix_memalign(&p, alignment, size) != 0)
        return NULL;
#ifdef MADV_HUGEPAGE
    if (huge)
        madvise(p, size, MADV_HUGEPAGE); /* a hint: failure is harmless */
#endif
    return p;
}

static void default_release(void *user, void *ptr)
{
    (void)user;
    free(ptr);
}

const isect_allocator isect__default_allocator = {default_aligned_alloc, default_release, NULL};

void *isect__alloc(const isect_allocator *alloc, size_t size)
{
    return alloc->aligned_alloc(alloc->user, 64, size ? size : 1);
}

void *isect__alloc_array(const isect_allocator *alloc, size_t count, size_t elem)
{
    size_t bytes;
    if (!isect__mul_size(count, elem, &bytes))
        return NULL;
    return isect__alloc(alloc, bytes);
}

void isect__free(const isect_allocator *alloc, void *ptr)
{
    if (ptr)
        alloc->release(alloc->user, ptr);
}

bool isect__grow_array(const isect_allocator *alloc, void **p, size_t *cap, size_t used, size_t need,
                       size_t elem)
{
    if (need <= *cap)
        return true;
    size_t c = *cap > (SIZE_MAX - 64) / 2 ? SIZE_MAX : 2 * *cap + 64;
    if (c < need)
        c = need;
    void *n = isect__alloc_array(alloc, c, elem);
    if (!n)
        return false;
    if (used)
        memcpy(n, *p, used * elem);
    isect__free(alloc, *p);
    *p = n;
    *cap = c;
    return true;
}

/*
 * The first touch of a fresh page costs the kernel its clearing: on this
 * VM 0.65-4 GB/s on one thread, 3.5-20% of a 2-thread commit's samples.  A build's threads
 * write their arrays in small chunks taken from one counter, so two
 * threads often touch a fresh 2 MiB page at once: the second waits for the
 * first's fault, or clears a huge page of its own that the kernel then
 * throws away.  Touched first here, each thread in its own whole huge
 * pages, every page is cleared once and the clearing runs in parallel
 * (Crytek Sponza, 2 threads: the bounds pass 6.1 -> 4.6 ms, its processor
 * time 11.0 -> 8.1 ms; BENCHMARKS.md, "Twelfth session").
 */
#define PAGE_SIZE ((size_t)4096)

typedef struct prefault_job {
    volatile char *p;
    size_t off, end, part; /* p[0, bytes) is [off, end) from p's huge page; parts of part bytes */
} prefault_job;

static void prefault_range(void *ctx, size_t begin, size_t end)
{
    const prefault_job *j = ctx;
    for (size_t k = begin; k < end; k++) {
        size_t b = k * j->part, e = b + j->part;
        b = b > j->off ? b : j->off;
        e = e < j->end ? e : j->end;
        /* every 4 KiB page, for memory without huge pages */
        for (size_t at = b; at < e; at = (at | (PAGE_SIZE - 1)) + 1)
            j->p[at - j->off] = 0;
    }
}

void isect__prefault(void *p, size_t bytes, unsigned threads)
{
    if (threads <= 1 || bytes < HUGE_BLOCK || !p)
        return;
    const uintptr_t a = (uintptr_t)p, base = a & ~(uintptr_t)(HUGE_PAGE - 1);
    const size_t off = (size_t)(a - base), end = off + bytes;
    /* the huge pages it meets, one at a time to whichever thread is free:
     * pages already faulted in (a block a commit reuses, reuse.c) pass
     * quickly, and the fresh ones are shared out evenly */
    prefault_job j = {p, off, end, HUGE_PAGE};
    isect__parallel_for((end + HUGE_PAGE - 1) / HUGE_PAGE, 1, threads, prefault_range, &j);
}
