#!/bin/sh
# `isect trace` round trip: a generated OBJ and ray file, traced by the
# program (closest hit and occlusion, BVH and scan, 1 and 2 threads), must
# give exactly the library's own answers as PROTOCOL.md §3 records.
# usage: tool_trace.sh ISECT TRACECHECK
set -u
ISECT=$1
CHECK=$2
T=$(mktemp -d) || exit 1
trap 'rm -rf "$T"' EXIT
fail=0
run() { if "$@" >"$T/log" 2>&1; then tail -n 1 "$T/log"; else echo "FAIL (exit $?): $*"; cat "$T/log"; fail=1; fi; }

run "$CHECK" gen "$T"
for accel in bvh scan; do
    for th in 1 2; do
        run "$ISECT" trace "$T/scene.obj" --rays "$T/scene.rays" --out "$T/c.hits" --accel $accel --threads $th --repeat 2
        grep -q "^isect mode=single threads=$th rays=6000 build_ms=" "$T/log" || { echo "FAIL: last line"; fail=1; }
        run "$ISECT" trace "$T/scene.obj" --rays "$T/scene.rays" --out "$T/o.hits" --occluded --accel $accel --threads $th --repeat 1
        grep -q "occluded=1" "$T/log" || { echo "FAIL: occluded=1 in the last line"; fail=1; }
        run "$CHECK" check "$T" "$T/c.hits" "$T/o.hits"
    done
done
exit $fail
