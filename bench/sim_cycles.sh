#!/bin/bash
# sim_cycles.sh: instructions, simulated cache misses and an estimate of
# cycles per ray inside the traversal kernel, from valgrind's callgrind
# (repeatable, unlike timings on a shared machine).  valgrind cannot run
# AVX-512, so this measures the AVX2 (or scalar) kernel.
#
#   BIN=build/bin RAYS=/tmp/rays SCN=../shared/scenes bench/sim_cycles.sh SCENE SET [--quality Q]
#
# SET is primary, shadow (any hit) or diffuse; RAYS/SCENE/SET.rays is made by
# `embree-peer gen`.  50 000 rays are taken evenly spaced through the file
# (needs python3).  The estimate weighs 0.5 cycle per instruction, 12 per
# simulated L1 miss and 50 per simulated L2 miss (L1 48 KiB, L2 1 MiB): a
# model for comparing two builds on the same rays, not a prediction.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/bench/callgrind_rays.sh"
# the SIMD kernels' batch entries (what isect_intersect and isect_occluded
# call since 2d9d0c0; before, the per-ray entries simd_intersect_ray and
# simd_occluded_ray): the ray's preparation, the search and, for closest
# hits, the miss record and the query's end as well; the counts of
# revisions before acc69ca (toggled on simd_intersect / simd_occluded) had
# no preparation
fn=simd_intersect_batch
[ "$set" = shadow ] && fn=simd_occluded_batch
valgrind --tool=callgrind --cache-sim=yes --D1=49152,12,64 --LL=1048576,16,64 --toggle-collect=$fn \
  --callgrind-out-file="$tmp/cg.out" "$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$tmp/sub.rays" $occ \
  --repeat 1 "$@" >/dev/null 2>&1
# events: Ir Dr Dw I1mr D1mr D1mw ILmr DLmr DLmw; the trace runs each ray twice (warm-up + 1 pass)
grep '^summary:' "$tmp/cg.out" | head -1 | awk -v r=$((2 * nrays)) '{
  ir = $2; d1 = $6 + $7; l2 = $9 + $10
  printf "Ir/ray %.0f  L1 misses/ray %.1f  L2 misses/ray %.1f  est. cycles/ray %.0f\n", ir / r, d1 / r, l2 / r, (0.5 * ir + 12 * d1 + 50 * l2) / r }'
