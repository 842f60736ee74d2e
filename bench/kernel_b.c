/*
 * kernel_b.c — development only: the file named by the CMake option
 * ISECT_KERNEL_B (a variant of src/wide_simd.inc, e.g. the committed one
 * while the working tree's is being changed) compiled as a second AVX-512
 * kernel, "avx512b", or with ISECT_KERNEL_B_ISA=avx2 as a second AVX2
 * kernel, "avx2b".  bench/kernel_ab.sh builds it and compares the two
 * kernels in one process: on this project's shared, noisy machines, runs
 * in separate processes differ by more than most kernel changes gain.
 */
#include "wide.h"

#ifdef ISECT_KERNEL_B_AVX2
#define WIDE_KERNEL_NAME "avx2b"
#else
#define WIDE_KERNEL_NAME "avx512b"
#endif
#define WIDE_KERNEL_SYMBOL isect__wide_kernel_b
#include ISECT_KERNEL_B_FILE
