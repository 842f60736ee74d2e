/*
 * alloc.c — every allocation of the library goes through here, to the
 * scene's allocator (malloc-based by default), so that a caller can count,
 * limit or fail allocations (the fault-injection tests do).
 */
#include "internal.h"

#include <string.h>

#include <stdlib.h>
#include <sys/mman.h>

/* Blocks this big are 2 MiB aligned and marked for transparent huge pages:
 * a build touches every page of its arrays once, and on a VM the first-touch
 * fault of each 4 KiB page was a fifth of the build time. */
#define HUGE_BLOCK ((size_t)8 << 20)
#define HUGE_PAGE ((size_t)2 << 20)

static void *default_aligned_alloc(void *user, size_t alignment, size_t size)
{
    (void)user;
    void *p = NULL;
    if (alignment < sizeof(void *))
        alignment = sizeof(void *);
    if (size >= HUGE_BLOCK && alignment < HUGE_PAGE)
        alignment = HUGE_PAGE;
    if (posix_memalign(&p, alignment, size) != 0)
        return NULL;
#ifdef MADV_HUGEPAGE
    if (size >= HUGE_BLOCK)
        madvise(p, size & ~(HUGE_PAGE - 1), MADV_HUGEPAGE); /* a hint: failure is harmless */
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
