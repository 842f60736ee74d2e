/*
 * commands.h — the subcommands of the isect program (tools/main.c
 * dispatches `isect <command> [args]`).  Each takes the arguments after the
 * command name (argv[0] is the command name itself), prints its output,
 * and returns the process exit status (0 on success, 1 on a runtime error,
 * 2 on bad arguments).  `--help` / `-h` prints the command's usage on
 * stdout and returns 0.
 */
#ifndef ISECT_TOOL_COMMANDS_H
#define ISECT_TOOL_COMMANDS_H

#include "isect.h"

#include <stdbool.h>
#include <stddef.h>

int cmd_render(int argc, char **argv); /* tools/cmd_render.c */
int cmd_trace(int argc, char **argv);  /* tools/cmd_trace.c */
int cmd_bench(int argc, char **argv);  /* tools/cmd_bench.c */
int cmd_info(int argc, char **argv);   /* tools/cmd_info.c (mesh loader engineer) */

/* ---- helpers shared by the commands (tools/main.c) --------------------- */

/* Exit statuses. */
enum { TOOL_EXIT_OK = 0, TOOL_EXIT_FAIL = 1, TOOL_EXIT_USAGE = 2 };

/* "isect <cmd>: error: ..." on stderr. */
void tool_error(const char *cmd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Wall clock in seconds (CLOCK_MONOTONIC). */
double tool_now(void);
/* Median of v[0..n) (sorts v); 0 for n = 0. */
double tool_median(double *v, size_t n);
/* Number of online CPUs (at least 1). */
unsigned tool_cpu_count(void);

/* Strict parsers: the whole string must be the value.  false on error. */
bool tool_parse_long(const char *s, long lo, long hi, long *out);
/* --accel bvh|scan and --quality fast|default|high values; on a bad value
 * they print the error for `cmd` and return false. */
bool tool_parse_accel(const char *cmd, const char *s, isect_accel *out);
bool tool_parse_quality(const char *cmd, const char *s, isect_build_quality *out);
/* isect_build_options.split_budget (option opt's value s): a finite number */
bool tool_parse_split_budget(const char *cmd, const char *opt, const char *s, float *out);
bool tool_parse_size(const char *s, int *w, int *h);           /* "WxH" */
bool tool_parse_floats(const char *s, int n, double *out);      /* "a,b,c" */

/* For option argv[*i]: the value argv[*i + 1] (advancing *i), or NULL with
 * an error message when it is missing. */
const char *tool_opt_value(const char *cmd, int argc, char **argv, int *i);

/* For option argv[*i]: its value (advancing *i) parsed as an integer in
 * [lo, hi] into *out; false with an error message naming the option when
 * the value is missing or not such an integer. */
bool tool_opt_long(const char *cmd, int argc, char **argv, int *i, long lo, long hi, long *out);

/* Is s "-h" or "--help"? */
bool tool_is_help(const char *s);

/* Run fn(ctx, begin, end, worker) over [0, n) in chunks of `chunk` with a
 * dynamic schedule on `threads` threads (the caller's thread is one of
 * them).  worker is in [0, threads). */
typedef void (*tool_range_fn)(void *ctx, size_t begin, size_t end, unsigned worker);
void tool_parallel_for(size_t n, size_t chunk, unsigned threads, tool_range_fn fn, void *ctx);

/* ---- tracing ray arrays into .hits records (tools/cmd_trace.c) -------- */

struct isect_scene;
struct isect_ray;
struct tool_hit16;

/* One pass of closest-hit (or occlusion) queries over rays[0..n) into the
 * 16-byte records of PROTOCOL.md §3, on `threads` threads with a dynamic
 * schedule over chunks of 256 rays (each chunk goes through the batch API
 * with threads = 1, then is converted right away).  Returns the wall time
 * of the pass in seconds. */
double tool_trace_pass(const struct isect_scene *scene, const struct isect_ray *rays,
                       struct tool_hit16 *hits, size_t n, bool occluded, unsigned threads);

/* ---- the same through Embree 3, in process (tools/vs_embree.c) --------- */

struct tool_mesh;
typedef struct tool_embree tool_embree;

/* Was the program built with Embree (ISECT_HAVE_EMBREE)? */
bool tool_embree_available(void);
/* A device with threads=N, one triangle geometry (geomID 0, primID =
 * triangle index), medium build quality, no robust flag; *build_ms = the
 * wall time of rtcCommitScene.  NULL with a message in err on failure or
 * when built without Embree. */
tool_embree *tool_embree_create(const struct tool_mesh *m, unsigned threads, double *build_ms,
                                char *err, size_t err_size);
/* Like tool_trace_pass, with rtcIntersect1 / rtcOccluded1 per ray (FTZ/DAZ
 * on, as Embree recommends). */
double tool_embree_pass(tool_embree *e, const struct isect_ray *rays, struct tool_hit16 *hits,
                        size_t n, bool occluded, unsigned threads);
void tool_embree_release(tool_embree *e);
/* Bytes Embree allocated in rtcCommitScene and kept (its BVH), from its
 * memory monitor; 0 without Embree. */
long long tool_embree_bvh_bytes(const tool_embree *e);

#endif
