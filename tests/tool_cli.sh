#!/bin/sh
# `isect` command line: --help for the program and every command, --version,
# and bad arguments (non-zero exit and a message on stderr).
# usage: tool_cli.sh ISECT
set -u
ISECT=$1
T=$(mktemp -d) || exit 1
trap 'rm -rf "$T"' EXIT
fail=0
ok() { printf 'ok   %s\n' "$*"; }
bad() { printf 'FAIL %s\n' "$*"; fail=1; }

# expect_ok DESC CMD...: exit 0 and something on stdout
expect_ok() {
    d=$1; shift
    if "$@" >"$T/out" 2>"$T/err" && [ -s "$T/out" ]; then ok "$d"; else bad "$d (exit $?)"; cat "$T/err"; fi
}
# expect_fail DESC CMD...: non-zero exit and a message on stderr
expect_fail() {
    d=$1; shift
    if "$@" >"$T/out" 2>"$T/err"; then bad "$d: exit 0"; return; fi
    if [ -s "$T/err" ]; then ok "$d: $(head -n 1 "$T/err")"; else bad "$d: nothing on stderr"; fi
}

expect_ok "isect --help" "$ISECT" --help
expect_ok "isect --version" "$ISECT" --version
grep -q "isect 0\." "$T/out" || bad "--version prints the version"
for c in render trace bench info; do
    expect_ok "isect $c --help" "$ISECT" "$c" --help
    grep -qi "usage" "$T/out" || bad "isect $c --help prints a usage"
done

expect_fail "no command" "$ISECT"
expect_fail "unknown command" "$ISECT" frobnicate
expect_fail "render unknown option" "$ISECT" render --frobnicate
expect_fail "render --size 0x10" "$ISECT" render --size 0x10 -o "$T/x.png"
expect_fail "render --size abc" "$ISECT" render --size abc -o "$T/x.png"
expect_fail "render --size without value" "$ISECT" render --size
expect_fail "render --shade bogus" "$ISECT" render --shade bogus -o "$T/x.png"
expect_fail "render --spp 0" "$ISECT" render --spp 0 -o "$T/x.png"
expect_fail "render --camera with 9 numbers" "$ISECT" render --camera 1,2,3,0,0,0,0,1,0 -o "$T/x.png"
expect_fail "render --camera fovy 180" "$ISECT" render --camera 0,0,5,0,0,0,0,1,0,180 -o "$T/x.png"
expect_fail "render a missing scene" "$ISECT" render "$T/missing.obj" -o "$T/x.png"
expect_fail "render into a missing directory" "$ISECT" render --size 8x8 -o "$T/no/such/dir/x.png"
[ ! -e "$T/x.png" ] || bad "a failed render wrote no image"

printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >"$T/tri.obj"
printf 'bunny.obj.gz 0,0,5,0,0,0,0,1,0,40\n' >"$T/cams.txt"
expect_fail "render --camera-file without a matching line" "$ISECT" render "$T/tri.obj" --camera-file "$T/cams.txt" -o "$T/x.png"
expect_fail "trace without --rays" "$ISECT" trace "$T/tri.obj"
expect_fail "trace without SCENE" "$ISECT" trace
head -c 33 /dev/zero >"$T/bad.rays"
expect_fail "trace a .rays file of 33 bytes" "$ISECT" trace "$T/tri.obj" --rays "$T/bad.rays" --out "$T/x.hits"
: >"$T/empty.rays"
expect_fail "trace an empty .rays file" "$ISECT" trace "$T/tri.obj" --rays "$T/empty.rays"
expect_fail "trace a missing .rays file" "$ISECT" trace "$T/tri.obj" --rays "$T/none.rays"
head -c 64 /dev/zero >"$T/two.rays"
expect_fail "trace --threads 0" "$ISECT" trace "$T/tri.obj" --rays "$T/two.rays" --threads 0
expect_fail "trace --accel bogus" "$ISECT" trace "$T/tri.obj" --rays "$T/two.rays" --accel bogus
expect_fail "trace --quality bogus" "$ISECT" trace "$T/tri.obj" --rays "$T/two.rays" --quality bogus
expect_fail "trace a missing scene" "$ISECT" trace "$T/none.obj" --rays "$T/two.rays"
expect_fail "trace --split-budget nan" "$ISECT" trace "$T/tri.obj" --rays "$T/two.rays" --split-budget nan
expect_fail "trace --split-budget 1x" "$ISECT" trace "$T/tri.obj" --rays "$T/two.rays" --split-budget 1x
expect_fail "info --split-budget without value" "$ISECT" info "$T/tri.obj" --split-budget
expect_fail "bench --b-split-budget inf" "$ISECT" bench --b-split-budget inf
# --split-budget reaches the build: four gratings of 40 diagonal strips, whose
# spatial splits (quality high) fill whatever budget they are given
awk 'BEGIN { n = 0; for (L = 0; L < 4; L++) { y = 0.1 * L; z0 = L % 2; z1 = 1 - z0;
  for (i = 0; i < 40; i++) { u0 = i / 40; u1 = u0 + 0.5 / 40;
    printf "v %g %g %g\nv %g %g %g\n", u0, y, z0, u0 + 1, y, z1;
    printf "v %g %g %g\nv %g %g %g\n", u1 + 1, y, z1, u1, y, z0;
    printf "f %d %d %d\nf %d %d %d\n", n + 1, n + 2, n + 3, n + 1, n + 3, n + 4; n += 4 } } }' >"$T/strips.obj"
for budget in -1 1; do
    "$ISECT" info "$T/strips.obj" --quality high --split-budget $budget >"$T/info.$budget" 2>&1 ||
        bad "info --split-budget $budget"
done
if grep -q 'references: *320 ' "$T/info.-1" && grep -q 'references: *640 ' "$T/info.1"; then
    ok "info --split-budget -1 / 1: 320 / 640 references"
else
    bad "info --split-budget -1 / 1: $(grep references "$T/info.-1") / $(grep references "$T/info.1")"
fi
expect_fail "bench --threads x" "$ISECT" bench --threads x
expect_fail "bench --threads 1,,2" "$ISECT" bench --threads 1,,2x
expect_fail "bench --repeat 0" "$ISECT" bench --repeat 0
expect_fail "bench unknown option" "$ISECT" bench --frobnicate
expect_fail "bench a missing scene" "$ISECT" bench --size 4x4 --repeat 1 "$T/none.obj"
if ! "$ISECT" bench --help | grep -q -- --vs-embree; then bad "bench --help mentions --vs-embree"; fi
exit $fail
