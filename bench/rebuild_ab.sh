#!/bin/bash
# rebuild_ab.sh: bench/rebuild_times modes interleaved round by round (each
# a process of its own), the median of ROUNDS rounds of each mode's
# rebuild_ms (itself the median of FRAMES frames), one line per mode:
#
#   BIN=build/bin SCN=../shared/scenes ROUNDS=5 bench/rebuild_ab.sh SCENE THREADS MODE...
#
# A MODE may be DIR:MODE, to take that mode from another build's bin
# directory (two commits compared in the same rounds).  CPU=N pins every
# run to that CPU (taskset), for one-vCPU A/B runs.  The refit tables of
# BENCHMARKS.md ("Sixteenth session") are this script's output.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
BIN=${BIN:-$here/build/bin}
SCN=${SCN:-$here/../shared/scenes}
ROUNDS=${ROUNDS:-5}
FRAMES=${FRAMES:-15}
CPU=${CPU:-}
[ $# -ge 3 ] || { echo "usage: $0 SCENE THREADS MODE..." >&2; exit 2; }
sc=$1 th=$2
shift 2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pin=()
[ -n "$CPU" ] && pin=(taskset -c "$CPU")
for r in $(seq "$ROUNDS"); do
  i=0
  for m in "$@"; do
    bin=$BIN mode=$m
    case $m in *:*) bin=${m%%:*} mode=${m##*:};; esac
    "${pin[@]}" "$bin/rebuild_times" "$SCN/$sc.obj.gz" "$mode" "$th" "$FRAMES" |
      grep -o 'rebuild_ms=[0-9.]*' | cut -d= -f2 >> "$tmp/$i"
    i=$((i + 1))
  done
done
i=0
for m in "$@"; do
  med=$(sort -g "$tmp/$i" | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}')
  echo "$sc threads=$th $m median_ms=$med rounds=$(paste -sd' ' "$tmp/$i")"
  i=$((i + 1))
done
