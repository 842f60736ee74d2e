/*
 * wide_avx2.c — the AVX2 traversal kernel of the 8-wide BVH (compiled with
 * -mavx2; only called when the CPU has AVX2, see wide_select.c).
 *
 * Node test: one ray against the eight child boxes at once, the
 * conservative slab test of wide.h (NaN distances ignored through the
 * operand order of max/min, margins applied by a sign-selected factor).
 * Leaf test: the watertight test of Woop et al. (2013) on eight triangles
 * at once, with per lane exactly the operations of
 * isect__triangle_watertight (same order, no FMA), including its fallback
 * to double precision when an edge function is exactly zero; so the t, u, v
 * bits equal the scalar test's.  The included file is shared with the
 * AVX-512 kernel, which is the same code compiled for AVX-512VL with mask
 * registers.
 */
#include "wide.h"

#if defined(__x86_64__) || defined(__i386__)
#define WIDE_KERNEL_NAME "avx2"
#define WIDE_KERNEL_SYMBOL isect__wide_kernel_avx2
#include "wide_simd.inc"
#else
const isect_wide_kernel isect__wide_kernel_avx2 = {"avx2", NULL, NULL, NULL, NULL, NULL, NULL};
#endif
