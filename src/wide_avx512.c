/*
 * wide_avx512.c — the AVX-512 traversal kernel of the 8-wide BVH: the code
 * of wide_simd.inc compiled for AVX-512 (F, VL, DQ, BW), where comparisons
 * go to mask registers.  Only called when the CPU has AVX-512 (see
 * wide_select.c).
 */
#include "wide.h"

#if defined(__x86_64__) || defined(__i386__)
#define WIDE_KERNEL_NAME "avx512"
#define WIDE_KERNEL_SYMBOL isect__wide_kernel_avx512
#include "wide_simd.inc"
#else
const isect_wide_kernel isect__wide_kernel_avx512 = {"avx512", NULL, NULL, NULL, NULL, NULL, NULL};
#endif
