#!/bin/sh
# `isect bench` on the built-in scene at a tiny size: the table, the
# machine-readable lines and the CSV (one row per set and thread count);
# with Embree, --vs-embree must report ratios and no disagreement beyond
# PROTOCOL.md's 1e-4.  A second configuration (--b-quality, --b-env) must
# give the same hits bit for bit (every path equals the scan), and a
# malformed --b-env is refused.
# usage: tool_bench.sh ISECT
set -u
ISECT=$1
T=$(mktemp -d) || exit 1
trap 'rm -rf "$T"' EXIT
fail=0
if ! "$ISECT" bench --size 48x40 --repeat 1 --threads 1,2 --csv "$T/b.csv" >"$T/log" 2>&1; then
    echo "FAIL: bench"; cat "$T/log"; exit 1
fi
cat "$T/log"
[ "$(grep -c '^bench scene=builtin set=' "$T/log")" -eq 6 ] || { echo "FAIL: 6 bench lines"; fail=1; }
[ "$(wc -l <"$T/b.csv")" -eq 7 ] || { echo "FAIL: CSV header + 6 rows"; fail=1; }
head -n 1 "$T/b.csv" | grep -q '^scene,triangles,set,threads,rays,' || { echo "FAIL: CSV header"; fail=1; }
grep -q '^builtin,[0-9]*,primary,1,1920,' "$T/b.csv" || { echo "FAIL: primary row (48x40 = 1920 rays)"; fail=1; }

if ! "$ISECT" bench --size 48x40 --repeat 1 --threads 1,2 --build-repeat 2 --b-quality high --b-env ISECT_KERNEL=scalar \
        --csv "$T/ab.csv" >"$T/log" 2>&1; then
    echo "FAIL: bench --b-quality --b-env"; cat "$T/log"; exit 1
fi
cat "$T/log"
[ "$(grep -c ' b_over_a=[0-9.]* b_differ=0$' "$T/log")" -eq 6 ] ||
    { echo "FAIL: 6 A/B lines with b_differ=0"; fail=1; }
awk -F, 'NR == 1 && $NF != "b_differ" { bad = 1 } NR > 1 && (NF != 17 || $17 != 0 || $15 <= 0) { bad = 1 }
         END { exit bad }' "$T/ab.csv" || { echo "FAIL: A/B CSV columns"; cat "$T/ab.csv"; fail=1; }
"$ISECT" bench --size 8x8 --b-env NOVALUE >"$T/log" 2>&1
[ $? -eq 2 ] && grep -q "expected VAR=VALUE" "$T/log" || { echo "FAIL: malformed --b-env accepted"; cat "$T/log"; fail=1; }

if "$ISECT" bench --size 48x40 --repeat 1 --threads 2 --vs-embree --csv "$T/e.csv" >"$T/log" 2>&1; then
    cat "$T/log"
    awk -F, 'NR > 1 && ($11 == "" || $12 > 1e-4) { bad = 1 } END { exit bad }' "$T/e.csv" ||
        { echo "FAIL: --vs-embree ratios / agreement"; cat "$T/e.csv"; fail=1; }
elif grep -q "built without Embree" "$T/log"; then
    echo "(no Embree: --vs-embree refused as it should be)"
else
    echo "FAIL: bench --vs-embree"; cat "$T/log"; fail=1
fi
exit $fail
