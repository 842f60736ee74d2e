#!/bin/bash
# kernel_ab.sh: the working tree's SIMD kernel (src/wide_simd.inc) against
# another version of it, in one process on the same trees and rays.
#
#   bench/kernel_ab.sh [BASE] [SCENES...]
#
# BASE is a git revision (default HEAD) whose src/wide_simd.inc is built as
# a second kernel for the CPU's best instruction set, "avx512b" or, on a CPU
# without AVX-512, "avx2b" (CMake options ISECT_KERNEL_B, ISECT_KERNEL_B_ISA,
# bench/kernel_b.c); `isect bench --b-env ISECT_KERNEL=avx512b` then traces
# scene A (this tree's kernel) and scene B (BASE's) pass by pass, and its B/A
# column is BASE's speed over this tree's: below 1, the working tree is
# faster.  Its "B hits differ" column must be 0.  Only the kernel file is
# swapped: the variant must compile against this tree's wide.h.  Needs an
# AVX2 CPU.  The two kernels sit at different places in the binary, which
# alone moved one row by 5% on a Zen 3 (Sponza diffuse): run both orders
# (the variant in the tree and BASE the change, then the other way round)
# before believing a difference of a few percent.  Environment: BUILD (default build-kernel-ab), THREADS
# (default 1), REPEAT (default 7), QUALITY (default default), SCN (the
# scenes' directory, default ../shared/scenes), CAMERAS (default
# ../shared/bench/cameras.txt, if present).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
BASE=${1:-HEAD}
shift || true
BUILD=${BUILD:-$here/build-kernel-ab}
THREADS=${THREADS:-1}
REPEAT=${REPEAT:-7}
QUALITY=${QUALITY:-default}
SCN=${SCN:-$here/../shared/scenes}
CAMERAS=${CAMERAS:-$here/../shared/bench/cameras.txt}
if [ $# -eq 0 ]; then
  set -- bunny crytek_sponza dragon
fi
# the kernel the CPU runs by default: AVX-512, else AVX2
if grep -q avx512f /proc/cpuinfo; then isa=avx512; else isa=avx2; fi
grep -q avx2 /proc/cpuinfo || { echo "kernel_ab.sh: this CPU has neither AVX-512 nor AVX2" >&2; exit 2; }
mkdir -p "$BUILD"
git -C "$here" show "$BASE:src/wide_simd.inc" > "$BUILD/kernel_b.inc.new"
# rewrite the variant only when it changed, so that make rebuilds only what it must
cmp -s "$BUILD/kernel_b.inc.new" "$BUILD/kernel_b.inc" 2>/dev/null || mv "$BUILD/kernel_b.inc.new" "$BUILD/kernel_b.inc"
rm -f "$BUILD/kernel_b.inc.new"
cmake -S "$here" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DISECT_KERNEL_B="$BUILD/kernel_b.inc" \
  -DISECT_KERNEL_B_ISA=$isa > /dev/null
cmake --build "$BUILD" --target isect -j "$(nproc)" > /dev/null
scenes=()
for sc in "$@"; do
  if [ -f "$sc" ]; then scenes+=("$sc"); else scenes+=("$SCN/$sc.obj.gz"); fi
done
cam=()
[ -f "$CAMERAS" ] && cam=(--camera-file "$CAMERAS")
echo "A = working tree's kernel ($isa), B = $BASE's (${isa}b)"
"$BUILD/bin/isect" bench "${scenes[@]}" "${cam[@]}" --threads "$THREADS" --repeat "$REPEAT" \
  --quality "$QUALITY" --b-env ISECT_KERNEL=${isa}b
