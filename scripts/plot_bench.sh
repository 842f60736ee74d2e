#!/bin/sh
# plot_bench.sh CSV OUT.png — bar chart of isect/Embree ratios from
# `isect bench --vs-embree --csv CSV` (one bar per scene/set/threads row).
# Optional: needs gnuplot; without it, says so and exits 0 after printing
# the ratios as text.
set -eu
if [ $# -ne 2 ]; then
    echo "usage: scripts/plot_bench.sh CSV OUT.png" >&2
    exit 2
fi
csv=$1
out=$2
[ -r "$csv" ] || { echo "plot_bench.sh: cannot read '$csv'" >&2; exit 1; }
# columns: scene,triangles,set,threads,rays,isect_build_ms,isect_bytes_per_tri,
#          isect_mrays_per_s,embree_build_ms,embree_mrays_per_s,ratio,disagree_frac
data=$(mktemp)
trap 'rm -f "$data"' EXIT
awk -F, 'NR > 1 && $11 != "" { sub(/\.obj(\.gz)?$/, "", $1); printf "\"%s %s %st\" %s\n", $1, $3, $4, $11 }' "$csv" >"$data"
if [ ! -s "$data" ]; then
    echo "plot_bench.sh: no ratios in '$csv' (was it written with --vs-embree?)" >&2
    exit 1
fi
if ! command -v gnuplot >/dev/null 2>&1; then
    echo "plot_bench.sh: gnuplot is not installed; no plot written. The ratios (isect/Embree):"
    sed 's/"//g' "$data"
    exit 0
fi
n=$(wc -l <"$data")
w=$((240 + 48 * n))
[ "$w" -ge 640 ] || w=640
gnuplot <<GP
set terminal pngcairo size $w,480 noenhanced
set output "$out"
set title "isect / Embree 3 (Mrays/s ratio, same run; > 1: isect faster)"
set style data histograms
set style fill solid 0.8 border -1
set boxwidth 0.8
set yrange [0:*]
set xtics rotate by -45 scale 0
set grid ytics
set key off
plot "$data" using 2:xtic(1) lc rgb "#3070b0", 1 with lines lc rgb "#c03030" lw 2
GP
echo "plot_bench.sh: wrote $out"
