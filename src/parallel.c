/*
 * parallel.c — a minimal parallel-for over index ranges on POSIX threads:
 * the caller plus up to threads-1 workers take fixed-size chunks from a
 * shared atomic counter (a dynamic schedule).  Used by batch queries and the
 * BVH builder.  Nothing global, nothing to shut down: a call starts its
 * workers and joins them, unless the calling thread has a team
 * (isect__team_begin, for the length of a scene commit), whose workers wait
 * between calls.
 */
#include "internal.h"

#include <pthread.h>
#include <stdatomic.h>
#include <time.h>
#include <unistd.h>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SPIN_PAUSE() _mm_pause()
#else
#define SPIN_PAUSE() ((void)0)
#endif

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

/*
 * A team: workers kept between the calls of one thread (a scene commit
 * makes some forty, many of them a millisecond or less).  Starting a
 * thread took 20-60 us here and up to a millisecond when its vCPU was
 * idle, and it then started late into its share of a short call.  A
 * team's workers wait for the next call spinning for TEAM_SPIN_NS, then
 * asleep; the caller waits for their last chunks the same way.
 */
#define TEAM_SPIN_NS 200000L

typedef struct isect_team {
    const isect_allocator *alloc;
    unsigned workers; /* started: threads - 1 or fewer */
    bool busy;        /* a call is running (a nested call starts its own threads) */
    pthread_t tids[ISECT_MAX_THREADS];
    pthread_mutex_t lock;
    pthread_cond_t wake, idle;
    atomic_uint generation; /* one more for each call, and for the end */
    atomic_uint finished;   /* workers done with the current call */
    atomic_bool quit;
    range_job *job;
} isect_team;

static _Thread_local isect_team *current_team;

static long elapsed_ns(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)(t.tv_sec - t0->tv_sec) * 1000000000L + (t.tv_nsec - t0->tv_nsec);
}

/* whether *v == x (equal) or *v != x (!equal), read with acquire */
static inline bool holds(atomic_uint *v, unsigned x, bool equal)
{
    return (atomic_load_explicit(v, memory_order_acquire) == x) == equal;
}

/* Wait until holds(v, x, equal): spinning for up to TEAM_SPIN_NS, then
 * asleep on cond (whoever changes *v signals it under t's lock). */
static void team_wait(isect_team *t, pthread_cond_t *cond, atomic_uint *v, unsigned x, bool equal)
{
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (unsigned k = 1; !holds(v, x, equal); k++) {
        SPIN_PAUSE();
        if (!(k & 255) && elapsed_ns(&t0) > TEAM_SPIN_NS) {
            pthread_mutex_lock(&t->lock);
            while (!holds(v, x, equal))
                pthread_cond_wait(cond, &t->lock);
            pthread_mutex_unlock(&t->lock);
            return;
        }
    }
}

static void *team_worker(void *arg)
{
    isect_team *t = arg;
    unsigned seen = 0;
    for (;;) {
        team_wait(t, &t->wake, &t->generation, seen, false); /* the next call */
        seen = atomic_load_explicit(&t->generation, memory_order_acquire);
        if (atomic_load_explicit(&t->quit, memory_order_acquire))
            return NULL;
        range_worker(t->job);
        if (atomic_fetch_add_explicit(&t->finished, 1, memory_order_acq_rel) + 1 == t->workers) {
            pthread_mutex_lock(&t->lock);
            pthread_cond_signal(&t->idle);
            pthread_mutex_unlock(&t->lock);
        }
    }
}

/* the next call for the workers (generation bumped under the lock, so that
 * a worker about to sleep sees it) */
static void team_publish(isect_team *t)
{
    pthread_mutex_lock(&t->lock);
    atomic_fetch_add_explicit(&t->generation, 1, memory_order_acq_rel);
    pthread_cond_broadcast(&t->wake);
    pthread_mutex_unlock(&t->lock);
}

static void team_run(isect_team *t, range_job *job)
{
    t->busy = true;
    t->job = job;
    atomic_store_explicit(&t->finished, 0, memory_order_relaxed);
    team_publish(t);
    range_worker(job);
    team_wait(t, &t->idle, &t->finished, t->workers, true); /* the workers' last chunks */
    t->busy = false;
}

bool isect__team_begin(const isect_allocator *alloc, unsigned threads, isect_team **team)
{
    *team = NULL;
    if (threads <= 1 || current_team)
        return true;
    isect_team *t = isect__alloc(alloc, sizeof *t);
    if (!t)
        return false;
    t->alloc = alloc;
    t->workers = 0;
    t->busy = false;
    t->job = NULL;
    atomic_init(&t->generation, 0);
    atomic_init(&t->finished, 0);
    atomic_init(&t->quit, false);
    const int e_lock = pthread_mutex_init(&t->lock, NULL), e_wake = pthread_cond_init(&t->wake, NULL),
              e_idle = pthread_cond_init(&t->idle, NULL);
    if (e_lock || e_wake || e_idle) {
        if (!e_lock)
            pthread_mutex_destroy(&t->lock);
        if (!e_wake)
            pthread_cond_destroy(&t->wake);
        if (!e_idle)
            pthread_cond_destroy(&t->idle);
        isect__free(alloc, t);
        return true; /* the calls start their own threads */
    }
    for (unsigned i = 1; i < threads && i < ISECT_MAX_THREADS; i++) {
        if (pthread_create(&t->tids[t->workers], NULL, team_worker, t) != 0)
            break;
        t->workers++;
    }
    if (!t->workers) {
        isect__team_end(t);
        return true;
    }
    current_team = t;
    *team = t;
    return true;
}

void isect__team_end(isect_team *t)
{
    if (!t)
        return;
    if (current_team == t)
        current_team = NULL;
    atomic_store_explicit(&t->quit, true, memory_order_release);
    team_publish(t);
    for (unsigned i = 0; i < t->workers; i++)
        pthread_join(t->tids[i], NULL);
    pthread_cond_destroy(&t->wake);
    pthread_cond_destroy(&t->idle);
    pthread_mutex_destroy(&t->lock);
    isect__free(t->alloc, t);
}

void isect__parallel_for(size_t count, size_t chunk, unsigned threads, isect_range_fn fn, void *ctx)
{
    if (count == 0)
        return;
    if (chunk == 0)
        chunk = 1;
    size_t chunks = (count + chunk - 1) / chunk;
    isect_team *t = current_team;
    const bool on_team = t && !t->busy && threads == t->workers + 1 && chunks > 1;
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
    if (on_team) {
        team_run(t, &job); /* (workers beyond the chunks find none) */
        return;
    }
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
