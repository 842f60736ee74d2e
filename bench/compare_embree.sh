#!/bin/bash
# compare_embree.sh: isect trace against embree-peer trace on the standard
# ray sets, interleaved, in one run; prints a Markdown table row per
# (scene, set, threads) and checks isect's hits with embree-peer compare.
#
#   BIN=build/bin PEER=/tmp/peer/embree-peer RAYS=/tmp/rays SCENES="bunny crytek_sponza dragon" \
#   THREADS="1 2" ROUNDS=3 bench/compare_embree.sh
#
# RAYS/<scene>/{primary,shadow,diffuse}.{rays,hits} come from
# `embree-peer gen` with the camera of ../shared/bench/cameras.txt.  Each
# round runs isect then Embree (1 warm-up + 5 timed passes each, median);
# the table gives the median over the rounds of each library's Mrays/s and
# their ratio (> 1: isect is faster).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
BIN=${BIN:-$here/build/bin}
PEER=${PEER:-$here/../shared/bench/embree-peer}
RAYS=${RAYS:-/tmp/rays}
SCN=${SCN:-$here/../shared/scenes}
SCENES=${SCENES:-"bunny crytek_sponza dragon"}
THREADS=${THREADS:-"1 2"}
ROUNDS=${ROUNDS:-3}
field() { grep -o " $1=[0-9.e+-]*" | head -1 | cut -d= -f2; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2}'; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "| scene | set | threads | isect build ms | Embree build ms | isect Mrays/s | Embree Mrays/s | ratio | compare |"
echo "|---|---|---:|---:|---:|---:|---:|---:|---|"
for sc in $SCENES; do
  for set in primary shadow diffuse; do
    occ=""; [ "$set" = shadow ] && occ="--occluded"
    for th in $THREADS; do
      : > "$tmp/i"; : > "$tmp/e"; : > "$tmp/ib"; : > "$tmp/eb"
      for r in $(seq "$ROUNDS"); do
        l=$("$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$RAYS/$sc/$set.rays" $occ --threads "$th" \
              --repeat 5 --out "$tmp/isect.hits" | tail -1)
        echo "$l" | field mrays_per_s >> "$tmp/i"; echo "$l" | field build_ms >> "$tmp/ib"
        l=$("$PEER" trace "$SCN/$sc.obj.gz" --rays "$RAYS/$sc/$set.rays" $occ --mode single \
              --threads "$th" --repeat 5 | tail -1)
        echo "$l" | field mrays_per_s >> "$tmp/e"; echo "$l" | field build_ms >> "$tmp/eb"
      done
      mi=$(median < "$tmp/i"); me=$(median < "$tmp/e")
      bi=$(median < "$tmp/ib"); be=$(median < "$tmp/eb")
      cmp=$("$PEER" compare "$RAYS/$sc/$set.hits" "$tmp/isect.hits" | tail -1)
      pass=$(echo "$cmp" | grep -o "pass=[01]" | cut -d= -f2)
      frac=$(echo "$cmp" | grep -o "disagree_frac=[0-9.e+-]*" | cut -d= -f2)
      awk -v sc="$sc" -v set="$set" -v th="$th" -v bi="$bi" -v be="$be" -v mi="$mi" -v me="$me" \
          -v pass="$pass" -v frac="$frac" 'BEGIN {
        printf "| %s | %s | %s | %.0f | %.0f | %.2f | %.2f | **%.2f** | %s (%s) |\n",
               sc, set, th, bi, be, mi, me, mi / me, pass == 1 ? "PASS" : "FAIL", frac }'
    done
  done
done
