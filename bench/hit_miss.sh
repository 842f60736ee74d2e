#!/bin/bash
# hit_miss.sh: isect against embree-peer on the rays of a closest-hit set
# that hit and on those that miss, each part timed on its own (interleaved
# rounds, the medians of their Mrays/s): where a set's ratio comes from.
#
#   BIN=build/bin PEER=../shared/bench/embree-peer RAYS=/tmp/rays SCN=../shared/scenes bench/hit_miss.sh SCENE SET
#
# SET is primary or diffuse (RAYS/SCENE/SET.rays, made by `embree-peer
# gen`); ROUNDS (default 3), THREADS (default 1) and CPU (taskset, default
# none) from the environment.  The split is by isect's hits
# (bench/split_hits.py).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
BIN=${BIN:-$here/build/bin}
PEER=${PEER:-$here/../shared/bench/embree-peer}
RAYS=${RAYS:-/tmp/rays}
SCN=${SCN:-$here/../shared/scenes}
ROUNDS=${ROUNDS:-3}
THREADS=${THREADS:-1}
CPU=${CPU:-}
[ $# -eq 2 ] || { echo "usage: $0 SCENE SET" >&2; exit 2; }
sc=$1 set=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pin=()
[ -n "$CPU" ] && pin=(taskset -c "$CPU")
"$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$RAYS/$sc/$set.rays" --out "$tmp/all.hits" --repeat 1 >/dev/null
counts=$(python3 "$here/bench/split_hits.py" "$RAYS/$sc/$set.rays" "$tmp/all.hits" "$tmp/part")
rate() { grep -o "mrays_per_s=[0-9.]*" | cut -d= -f2; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
echo "$sc $set: $counts"
echo "| scene | set | part | isect Mrays/s | Embree Mrays/s | isect / Embree |"
echo "|---|---|---|---:|---:|---:|"
for part in hit miss; do
  : > "$tmp/i"; : > "$tmp/e"
  for r in $(seq "$ROUNDS"); do
    "${pin[@]}" "$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$tmp/part.$part.rays" --threads "$THREADS" --repeat 5 | tail -1 | rate >> "$tmp/i"
    "${pin[@]}" "$PEER" trace "$SCN/$sc.obj.gz" --rays "$tmp/part.$part.rays" --threads "$THREADS" --repeat 5 --mode single | tail -1 | rate >> "$tmp/e"
  done
  i=$(median < "$tmp/i") e=$(median < "$tmp/e")
  echo "| $sc | $set | $part | $i | $e | $(awk -v a="$i" -v b="$e" 'BEGIN {printf "%.2f", a / b}') |"
done
