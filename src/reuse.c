/*
 * reuse.c — a commit's large blocks, kept for reuse.  While a commit or a
 * rebuild runs, the scene's allocator is this one (isect__reuse_begin): it
 * forwards to the caller's allocator, but remembers the size of every
 * block of ISECT_REUSE_MIN bytes or more, keeps such a block when it is
 * freed, and hands it out again for a later request it fits (the smallest
 * that does, not more than about twice too big).  A page's first touch is
 * the kernel clearing it, and on this project's VMs often the host backing
 * it first: 0.65-4 GB/s (alloc.c).  A FAST rebuild of Crytek Sponza,
 * which touches almost none, took 0.5-0.9 of a new scene's time
 * (bench/rebuild_times; BENCHMARKS.md, "Per-frame rebuilds").  A commit
 * reuses within itself; a rebuild (isect_scene_rebuild) also takes the
 * previous structure's blocks and keeps its own freed blocks for the next
 * rebuild.
 *
 * Only the calling thread allocates during a commit (the build's workers
 * never do), so the state needs no lock.  ISECT_REUSE_MIN=N in the
 * environment sets the size from which blocks are kept (for the tests,
 * whose scenes are small).
 */
#include "internal.h"

#include <string.h>

/* find p among n records; n if absent */
static unsigned find_block(const isect_reuse_block *b, unsigned n, const void *p)
{
    unsigned i = 0;
    while (i < n && b[i].p != p)
        i++;
    return i;
}

static void *reuse_alloc(void *user, size_t alignment, size_t size)
{
    isect_scene *s = user;
    isect_reuse *r = &s->reuse;
    if (size >= r->min && alignment <= 64 && r->owned_n < ISECT_REUSE_SLOTS) {
        /* the smallest kept block that fits, if it wastes at most size + 2 MiB */
        unsigned best = r->spare_n;
        for (unsigned i = 0; i < r->spare_n; i++)
            if (r->spare[i].bytes >= size && r->spare[i].bytes - size <= size + ((size_t)2 << 20) &&
                (best == r->spare_n || r->spare[i].bytes < r->spare[best].bytes))
                best = i;
        if (best < r->spare_n) {
            r->owned[r->owned_n++] = r->spare[best];
            void *p = r->spare[best].p;
            r->spare[best] = r->spare[--r->spare_n];
            return p;
        }
    }
    void *p = r->user.aligned_alloc(r->user.user, alignment, size);
    /* (every block the reuse may hand out was allocated with alignment 64,
     * isect__alloc's) */
    if (p && size >= r->min && alignment == 64 && r->owned_n < ISECT_REUSE_SLOTS)
        r->owned[r->owned_n++] = (isect_reuse_block){p, size};
    return p;
}

static void reuse_release(void *user, void *p)
{
    isect_scene *s = user;
    isect_reuse *r = &s->reuse;
    const unsigned i = find_block(r->owned, r->owned_n, p);
    if (i < r->owned_n) {
        const isect_reuse_block b = r->owned[i];
        r->owned[i] = r->owned[--r->owned_n];
        if (r->spare_n < ISECT_REUSE_SLOTS) {
            r->spare[r->spare_n++] = b;
            return;
        }
    }
    r->user.release(r->user.user, p);
}

void isect__reuse_begin(isect_scene *s, bool keep)
{
    isect_reuse *r = &s->reuse;
    r->user = s->alloc;
    r->keep = keep;
    if (!isect__env_size("ISECT_REUSE_MIN", &r->min) || !r->min)
        r->min = ISECT_REUSE_MIN;
    s->alloc = (isect_allocator){reuse_alloc, reuse_release, s};
}

void isect__reuse_end(isect_scene *s)
{
    isect_reuse *r = &s->reuse;
    s->alloc = r->user;
    if (!r->keep)
        isect__reuse_free(s);
}

void isect__reuse_free(isect_scene *s)
{
    isect_reuse *r = &s->reuse;
    for (unsigned i = 0; i < r->spare_n; i++)
        isect__free(&s->alloc, r->spare[i].p);
    r->spare_n = 0;
}
