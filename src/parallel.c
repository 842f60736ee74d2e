/*
 * parallel.c — a minimal parallel-for over index ranges on POSIX threads:
 * the caller plus up to threads-1 workers take fixed-size chunks from a
 * shared atomic counter (a dynamic schedule).  Used by batch queries and the
 * BVH builder.  No pool is kept between calls: nothing global, nothing to
 * shut down.
 */
#include "internal.h"

#include <pthread.h>
#include <stdatomic.h>
#include <unistd.h>

#define ISECT_MAX_THREADS 256

unsigned isect__core_count(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    if (n < 1)
        n = 1;
    if (n > ISECT_MAX_THREADS)
        n = ISECT_MAX_THREADS;
    return (unsigned)n;
}

unsigned isect__resolve_threads(unsigned requested)
{
    if (requested == 0)
        return isect__core_count();
    return requested > ISECT_MAX_THREADS ? ISECT_MAX_THREADS : requested;
}

typedef struct range_job {
    atomic_size_t next;
    size_t count, chunk;
    isect_range_fn fn;
    void *ctx;
} range_job;

static void *range_worker(void *arg)
{
    range_job *job = arg;
    for (;;) {
        size_t begin = atomic_fetch_add_explicit(&job->next, job->chunk, memory_order_relaxed);
        if (begin >= job->count)
            break;
        size_t end = job->count - begin < job->chunk ? job->count : begin + job->chunk;
        job->fn(job->ctx, begin, end);
    }
    return NULL;
}

void isect__parallel_for(size_t count, size_t chunk, unsigned threads, isect_range_fn fn, void *ctx)
{
    if (count == 0)
        return;
    if (chunk == 0)
        chunk = 1;
    size_t chunks = (count + chunk - 1) / chunk;
    if (threads > chunks)
        threads = (unsigned)chunks;
    if (threads <= 1) {
        fn(ctx, 0, count);
        return;
    }
    range_job job;
    atomic_init(&job.next, 0);
    job.count = count;
    job.chunk = chunk;
    job.fn = fn;
    job.ctx = ctx;
    pthread_t tids[ISECT_MAX_THREADS];
    unsigned started = 0;
    for (unsigned i = 1; i < threads; i++) {
        if (pthread_create(&tids[started], NULL, range_worker, &job) != 0)
            break; /* fewer threads; the work still gets done */
        started++;
    }
    range_worker(&job);
    for (unsigned i = 0; i < started; i++)
        pthread_join(tids[i], NULL);
}
