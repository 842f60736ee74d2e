#!/bin/bash
# build_times.sh: commit (build) wall time of isect, default and fast
# quality, against embree-peer's rtcCommitScene (MEDIUM), interleaved, the
# median of ROUNDS rounds; a Markdown row per (scene, threads).
#
#   BIN=build/bin PEER=../shared/bench/embree-peer SCENES="bunny crytek_sponza dragon" bench/build_times.sh
#
# BIN_B=DIR adds another isect binary's default build, interleaved in the
# same rounds (two commits compared): its median and B / A, B / Embree.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
BIN=${BIN:-$here/build/bin}
PEER=${PEER:-$here/../shared/bench/embree-peer}
SCN=${SCN:-$here/../shared/scenes}
SCENES=${SCENES:-"bunny crytek_sponza dragon"}
THREADS=${THREADS:-"1 2"}
ROUNDS=${ROUNDS:-5}
BIN_B=${BIN_B:-}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# 256 rays: the trace itself is negligible, only build_ms is read
head -c 8192 /dev/zero > "$tmp/zero.rays"
field() { grep -o " $1=[0-9.e+-]*" | head -1 | cut -d= -f2; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
if [ -n "$BIN_B" ]; then
  echo "| scene | threads | isect default ms | isect fast ms | Embree MEDIUM ms | default / Embree | fast / Embree | B default ms | B / A | B / Embree |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
else
  echo "| scene | threads | isect default ms | isect fast ms | Embree MEDIUM ms | default / Embree | fast / Embree |"
  echo "|---|---:|---:|---:|---:|---:|---:|"
fi
for sc in $SCENES; do
  for th in $THREADS; do
    : > "$tmp/d"; : > "$tmp/f"; : > "$tmp/e"; : > "$tmp/b"
    for r in $(seq "$ROUNDS"); do
      "$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$tmp/zero.rays" --threads "$th" --repeat 1 | tail -1 | field build_ms >> "$tmp/d"
      "$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$tmp/zero.rays" --threads "$th" --repeat 1 --quality fast | tail -1 | field build_ms >> "$tmp/f"
      "$PEER" trace "$SCN/$sc.obj.gz" --rays "$tmp/zero.rays" --threads "$th" --repeat 1 | tail -1 | field build_ms >> "$tmp/e"
      if [ -n "$BIN_B" ]; then
        "$BIN_B/isect" trace "$SCN/$sc.obj.gz" --rays "$tmp/zero.rays" --threads "$th" --repeat 1 | tail -1 | field build_ms >> "$tmp/b"
      fi
    done
    if [ -n "$BIN_B" ]; then
      awk -v sc="$sc" -v th="$th" -v d="$(median < "$tmp/d")" -v f="$(median < "$tmp/f")" -v e="$(median < "$tmp/e")" -v b="$(median < "$tmp/b")" \
        'BEGIN { printf "| %s | %s | %.0f | %.0f | %.0f | %.2f | %.2f | %.0f | %.3f | %.2f |\n", sc, th, d, f, e, d / e, f / e, b, b / d, b / e }'
      continue
    fi
    awk -v sc="$sc" -v th="$th" -v d="$(median < "$tmp/d")" -v f="$(median < "$tmp/f")" -v e="$(median < "$tmp/e")" \
      'BEGIN { printf "| %s | %s | %.0f | %.0f | %.0f | %.2f | %.2f |\n", sc, th, d, f, e, d / e, f / e }'
  done
done
