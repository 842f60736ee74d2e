/*
 * main.c — the isect program: `isect <command> [args]`, plus the small
 * helpers every command shares (errors, clocks, strict parsers, a
 * dynamic-schedule parallel for on pthreads).
 */
#include "commands.h"

#include <isect.h>

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* ------------------------------------------------------------- helpers */

void tool_error(const char *cmd, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "isect %s: error: ", cmd);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

double tool_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double tool_median(double *v, size_t n)
{
    if (n == 0)
        return 0.0;
    qsort(v, n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

unsigned tool_cpu_count(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (unsigned)n : 1u;
}

bool tool_parse_accel(const char *cmd, const char *s, isect_accel *out)
{
    if (!strcmp(s, "bvh"))
        *out = ISECT_ACCEL_BVH;
    else if (!strcmp(s, "scan"))
        *out = ISECT_ACCEL_SCAN;
    else {
        tool_error(cmd, "--accel: expected bvh or scan, got '%s'", s);
        return false;
    }
    return true;
}

bool tool_parse_quality(const char *cmd, const char *s, isect_build_quality *out)
{
    if (!strcmp(s, "fast"))
        *out = ISECT_BUILD_FAST;
    else if (!strcmp(s, "default"))
        *out = ISECT_BUILD_DEFAULT;
    else if (!strcmp(s, "high"))
        *out = ISECT_BUILD_HIGH;
    else {
        tool_error(cmd, "--quality: expected fast, default or high, got '%s'", s);
        return false;
    }
    return true;
}

bool tool_parse_split_budget(const char *cmd, const char *opt, const char *s, float *out)
{
    char *end;
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || *end || !isfinite(v) || fabs(v) > 1e6) {
        tool_error(cmd, "%s: expected a number (0 = the default, negative = no spatial splits), got '%s'", opt, s);
        return false;
    }
    *out = (float)v;
    return true;
}

bool tool_parse_long(const char *s, long lo, long hi, long *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (end == s || *end || errno || v < lo || v > hi)
        return false;
    *out = v;
    return true;
}

bool tool_parse_size(const char *s, int *w, int *h)
{
    char *end;
    errno = 0;
    long a = strtol(s, &end, 10);
    if (end == s || *end != 'x' || errno || a < 1 || a > 16384)
        return false;
    const char *p = end + 1;
    long b = strtol(p, &end, 10);
    if (end == p || *end || errno || b < 1 || b > 16384)
        return false;
    *w = (int)a;
    *h = (int)b;
    return true;
}

bool tool_parse_floats(const char *s, int n, double *out)
{
    const char *p = s;
    for (int k = 0; k < n; k++) {
        char *end;
        out[k] = strtod(p, &end);
        if (end == p || !isfinite(out[k]) || (k < n - 1 ? *end != ',' : *end != '\0'))
            return false;
        p = end + 1;
    }
    return true;
}

const char *tool_opt_value(const char *cmd, int argc, char **argv, int *i)
{
    if (*i + 1 >= argc) {
        tool_error(cmd, "option %s needs a value", argv[*i]);
        return NULL;
    }
    return argv[++*i];
}

bool tool_opt_long(const char *cmd, int argc, char **argv, int *i, long lo, long hi, long *out)
{
    const char *opt = argv[*i], *v = tool_opt_value(cmd, argc, argv, i);
    if (!v)
        return false;
    if (!tool_parse_long(v, lo, hi, out)) {
        tool_error(cmd, "%s: expected an integer in [%ld, %ld], got '%s'", opt, lo, hi, v);
        return false;
    }
    return true;
}

bool tool_is_help(const char *s) { return !strcmp(s, "-h") || !strcmp(s, "--help"); }

typedef struct par_job {
    size_t n, chunk;
    atomic_size_t next;
    tool_range_fn fn;
    void *ctx;
} par_job;

typedef struct par_worker {
    par_job *job;
    unsigned id;
} par_worker;

static void *par_run(void *arg)
{
    par_worker *w = arg;
    par_job *j = w->job;
    for (;;) {
        size_t b = atomic_fetch_add_explicit(&j->next, j->chunk, memory_order_relaxed);
        if (b >= j->n)
            break;
        size_t e = j->n - b < j->chunk ? j->n : b + j->chunk;
        j->fn(j->ctx, b, e, w->id);
    }
    return NULL;
}

void tool_parallel_for(size_t n, size_t chunk, unsigned threads, tool_range_fn fn, void *ctx)
{
    if (chunk == 0)
        chunk = 1;
    size_t chunks = (n + chunk - 1) / chunk;
    if (threads < 1)
        threads = 1;
    if (threads > chunks)
        threads = chunks ? (unsigned)chunks : 1u;
    par_job job = {n, chunk, 0, fn, ctx};
    par_worker w0 = {&job, 0};
    if (threads == 1) {
        par_run(&w0);
        return;
    }
    pthread_t *tid = malloc(threads * sizeof *tid);
    par_worker *ws = malloc(threads * sizeof *ws);
    unsigned started = 1;
    if (tid && ws)
        for (unsigned t = 1; t < threads; t++) {
            ws[t] = (par_worker){&job, t};
            if (pthread_create(&tid[t], NULL, par_run, &ws[t]) != 0)
                break; /* fewer threads; the work still gets done */
            started++;
        }
    par_run(&w0);
    for (unsigned t = 1; t < started; t++)
        pthread_join(tid[t], NULL);
    free(tid);
    free(ws);
}

/* ------------------------------------------------------------- dispatch */

static const char *usage_text =
    "usage: isect <command> [options]\n"
    "\n"
    "commands:\n"
    "  render [SCENE]   render a scene (default: the built-in scene) to a PNG\n"
    "  trace SCENE      trace a .rays file, write a .hits file (PROTOCOL.md)\n"
    "  bench [SCENES]   standard ray sets: build time, Mrays/s (optionally vs Embree)\n"
    "  info SCENE       load a mesh and print its statistics\n"
    "\n"
    "  isect <command> --help   options of a command\n"
    "  isect --version          version of the program and of the library\n";

int main(int argc, char **argv)
{
    if (argc < 2) {
        fputs(usage_text, stderr);
        return TOOL_EXIT_USAGE;
    }
    const char *c = argv[1];
    if (tool_is_help(c)) {
        fputs(usage_text, stdout);
        return TOOL_EXIT_OK;
    }
    if (!strcmp(c, "--version") || !strcmp(c, "version")) {
        printf("isect %s (library %s)\n", ISECT_VERSION_STRING, isect_version_string());
        return TOOL_EXIT_OK;
    }
    if (!strcmp(c, "render"))
        return cmd_render(argc - 1, argv + 1);
    if (!strcmp(c, "trace"))
        return cmd_trace(argc - 1, argv + 1);
    if (!strcmp(c, "bench"))
        return cmd_bench(argc - 1, argv + 1);
    if (!strcmp(c, "info"))
        return cmd_info(argc - 1, argv + 1);
    fprintf(stderr, "isect: unknown command '%s'\n\n%s", c, usage_text);
    return TOOL_EXIT_USAGE;
}
