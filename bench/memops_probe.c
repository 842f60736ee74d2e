/*
 * memops_probe.c — how fast each CPU runs a tight loop right now, against
 * how fast it runs a chain of arithmetic.
 *
 * On this project's shared VMs a vCPU is at times in a state where a loop
 * of a few instructions and a taken branch a pass takes about 1.7x as
 * long, while arithmetic latency does not change: most likely another
 * tenant's thread sharing the physical core's front end (BENCHMARKS.md,
 * "Per-ray overhead", ninth session).  isect's traversal then slows by up
 * to 2x on rays that miss the scene and by ~20% on whole ray sets,
 * Embree's by a few percent (it runs about half the instructions a ray).
 * Run this just before a benchmark and keep its lines with the numbers.
 * Seen on 2026-12-14: loop 2.25-2.35 ns and st+ld 4.8-5.0 ns in the fast
 * state, 3.6-4.4 and 7.8-8.6 ns in the slow one (isect's miss rays 60-65
 * against 33-40 Mrays/s on the same CPU just after); the states change
 * within seconds to minutes.
 *
 *   build/bin/memops_probe          # every CPU this process may run on
 *
 * Each figure is the median of five runs of a fixed loop, in ns per pass:
 * fma    a chain of 64 dependent multiply-adds (latency only);
 * loop   eight passes of a one-store, one-load loop (not unrolled);
 * st+ld  8 stores to one cache line, then 8 loads of another, in loops.
 */
#define _GNU_SOURCE
#include <sched.h>
#include <stdio.h>
#include <time.h>
#include <unistd.h>

static double now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

enum { PASSES = 2000000, RUNS = 5 };

static volatile double sink;

static double fma_chain(void)
{
    double x = 1.0, y = 0.999999, z = 1e-9;
    const double t0 = now_ns();
    for (long i = 0; i < PASSES / 8; i++)
        for (int k = 0; k < 64; k++) {
            x = x * y + z;
            __asm__("" : "+x"(x)); /* keep the chain */
        }
    sink = x;
    return (now_ns() - t0) / (PASSES / 8);
}

/* a loop of a store and a load a pass, not unrolled: about 5 instructions
 * and a taken branch a pass, which the front end bounds */
static double tight_loop(void)
{
    volatile long line[16] __attribute__((aligned(64)));
    line[8] = 1;
    long acc = 0;
    const double t0 = now_ns();
#pragma GCC unroll 1
    for (long i = 0; i < 8 * PASSES; i++) {
        line[0] = i;
        acc += line[8];
    }
    sink = (double)acc;
    return (now_ns() - t0) / PASSES;
}

/* 8 stores to one line, then 8 loads of another, in loops of 8 passes */
static double stores_loads(void)
{
    volatile long line[16] __attribute__((aligned(64)));
    for (int k = 0; k < 16; k++)
        line[k] = k;
    long acc = 0;
    const double t0 = now_ns();
    for (long i = 0; i < PASSES; i++) {
#pragma GCC unroll 1
        for (int k = 0; k < 8; k++)
            line[k] = i + k;
#pragma GCC unroll 1
        for (int k = 8; k < 16; k++)
            acc += line[k];
    }
    sink = (double)acc;
    return (now_ns() - t0) / PASSES;
}

static double median_of(double (*f)(void))
{
    double t[RUNS];
    for (int r = 0; r < RUNS; r++) {
        t[r] = f();
        for (int j = r; j > 0 && t[j] < t[j - 1]; j--) {
            const double x = t[j];
            t[j] = t[j - 1];
            t[j - 1] = x;
        }
    }
    return t[RUNS / 2];
}

int main(void)
{
    cpu_set_t online;
    if (sched_getaffinity(0, sizeof online, &online) != 0) {
        perror("memops_probe: sched_getaffinity");
        return 1;
    }
    for (int cpu = 0; cpu < CPU_SETSIZE; cpu++) {
        if (!CPU_ISSET(cpu, &online))
            continue;
        cpu_set_t one;
        CPU_ZERO(&one);
        CPU_SET(cpu, &one);
        if (sched_setaffinity(0, sizeof one, &one) != 0) {
            perror("memops_probe: sched_setaffinity");
            return 1;
        }
        const double f = median_of(fma_chain), t = median_of(tight_loop), sl = median_of(stores_loads);
        printf("cpu %d: fma %.1f ns  loop %.2f ns  st+ld %.2f ns\n", cpu, f, t, sl);
    }
    return 0;
}
