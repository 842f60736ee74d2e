#!/bin/sh
# `isect render`: the default invocation writes isect.png of the default
# size (800x600) that is not one colour; --size is honoured; every shading
# mode works; the image does not depend on the thread count, nor on the
# traversal kernel (ISECT_KERNEL; one the CPU lacks falls back to the
# default, which then must match too), nor on BVH against the scan.
# usage: tool_render.sh ISECT PNGCHECK
set -u
ISECT=$1
PNGCHECK=$2
T=$(mktemp -d) || exit 1
trap 'rm -rf "$T"' EXIT
fail=0
run() { if "$@"; then :; else echo "FAIL (exit $?): $*"; fail=1; fi; }

(cd "$T" && run "$ISECT" render) || fail=1
run "$PNGCHECK" "$T/isect.png" 800 600

run "$ISECT" render --size 96x64 -o "$T/small.png"
run "$PNGCHECK" "$T/small.png" 96 64

for m in normals eyelight diffuse ao path; do
    run "$ISECT" render --size 64x48 --shade "$m" --spp 2 -o "$T/$m.png"
    run "$PNGCHECK" "$T/$m.png" 64 48
done

# deterministic: the same bytes for 1 and 3 threads
run "$ISECT" render --size 80x60 --shade path --spp 3 --threads 1 -o "$T/t1.png"
run "$ISECT" render --size 80x60 --shade path --spp 3 --threads 3 -o "$T/t3.png"
if ! cmp -s "$T/t1.png" "$T/t3.png"; then echo "FAIL: images differ between 1 and 3 threads"; fail=1; fi

# the same bytes whichever kernel traces (the kernels return bit-identical hits)
run "$ISECT" render --size 80x60 --shade path --spp 2 --threads 2 -o "$T/k_default.png"
for k in scalar avx2 avx512 binary; do
    run env ISECT_KERNEL=$k "$ISECT" render --size 80x60 --shade path --spp 2 --threads 2 -o "$T/k_$k.png"
    if ! cmp -s "$T/k_default.png" "$T/k_$k.png"; then echo "FAIL: ISECT_KERNEL=$k renders a different image"; fail=1; fi
done

# a scene from a file, with its camera from a cameras.txt-style file
printf 'v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\nv 0 1 0\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\nf 1 2 3 4\n' >"$T/pyr.obj"
printf '# comment\nother.obj 0,0,9,0,0,0,0,1,0,40\npyr.obj 2,2,3,0,0.3,0,0,1,0,45\n' >"$T/cams.txt"
run "$ISECT" render "$T/pyr.obj" --camera-file "$T/cams.txt" --size 64x64 -o "$T/pyr.png"
run "$PNGCHECK" "$T/pyr.png" 64 64
run "$ISECT" render "$T/pyr.obj" --camera 2,2,3,0,0.3,0,0,1,0,45 --size 64x64 -o "$T/pyr2.png"
if ! cmp -s "$T/pyr.png" "$T/pyr2.png"; then echo "FAIL: --camera-file and --camera differ"; fail=1; fi
# the BVH renders what the reference scan renders, shadows and all
run "$ISECT" render "$T/pyr.obj" --camera 2,2,3,0,0.3,0,0,1,0,45 --size 64x64 --accel scan -o "$T/pyr_scan.png"
if ! cmp -s "$T/pyr.png" "$T/pyr_scan.png"; then echo "FAIL: BVH and scan renders differ"; fail=1; fi
for k in scalar avx2 avx512 binary; do
    run env ISECT_KERNEL=$k "$ISECT" render "$T/pyr.obj" --camera 2,2,3,0,0.3,0,0,1,0,45 --size 64x64 -o "$T/pyr_$k.png"
    if ! cmp -s "$T/pyr.png" "$T/pyr_$k.png"; then echo "FAIL: ISECT_KERNEL=$k renders the pyramid differently"; fail=1; fi
done
exit $fail
