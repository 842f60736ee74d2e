#!/bin/bash
# kernel_profile.sh: instructions per ray in each part of a query (the ray
# setup, the node test, the child ordering, the leaf test, the completion,
# the calls around them), from valgrind's callgrind (repeatable, unlike
# timings on a shared machine).  valgrind cannot run AVX-512, so this
# measures the AVX2 (or scalar) kernel.  The isect binary needs debug
# information, to map each instruction to the inlined function it came from:
#
#   cmake -S . -B build-g -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_FLAGS=-g && cmake --build build-g --target isect
#   BIN=build-g/bin RAYS=/tmp/rays SCN=../shared/scenes bench/kernel_profile.sh SCENE SET [isect trace options]
#
# SET is primary, shadow (any hit) or diffuse; RAYS/SCENE/SET.rays is made by
# `embree-peer gen`.  50 000 rays are taken evenly spaced through the file
# (needs python3 and addr2line).  Each instruction is counted in the first
# function of its inline chain that is one of the query's parts (the
# innermost), else in the outermost function.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
. "$here/bench/callgrind_rays.sh"
fn=intersect_range
[ "$set" = shadow ] && fn=occluded_range
valgrind --tool=callgrind --dump-instr=yes --toggle-collect=$fn --callgrind-out-file="$tmp/cg.out" \
  "$BIN/isect" trace "$SCN/$sc.obj.gz" --rays "$tmp/sub.rays" $occ --repeat 1 "$@" >/dev/null 2>&1
# the trace runs each ray twice (warm-up + 1 pass)
python3 - "$tmp/cg.out" "$BIN/isect" $((2 * nrays)) <<'PY'
import sys, collections, subprocess
out, binary, nrays = sys.argv[1], sys.argv[2], float(sys.argv[3])
cost = collections.Counter()
addr = line = 0
skip = False
def step(cur, tok):
    # callgrind's position compression: absolute, +delta, -delta or * (same)
    if tok == '*':
        return cur
    num = lambda t: int(t, 16) if t.startswith('0x') else int(t)
    if tok[0] == '+':
        return cur + num(tok[1:])
    if tok[0] == '-':
        return cur - num(tok[1:])
    return num(tok)
for raw in open(out):
    if raw.startswith('calls='):
        skip = True  # the next cost line is the call's inclusive cost
        continue
    if not raw.strip() or raw[0] not in '0123456789+-*':
        continue
    t = raw.split()
    if len(t) < 3:
        continue
    addr, line = step(addr, t[0]), step(line, t[1])
    if skip:
        skip = False
        continue
    cost[addr] += int(t[2])
addrs = sorted(cost)
lines = subprocess.run(['addr2line', '-a', '-i', '-f', '-e', binary] + ['0x%x' % a for a in addrs],
                       capture_output=True, text=True, check=True).stdout.split('\n')
chains, cur, i = {}, None, 0
while i < len(lines):
    if lines[i].startswith('0x'):
        cur = int(lines[i], 16)
        chains[cur] = []
        i += 1
    elif cur is not None and lines[i]:
        chains[cur].append(lines[i])  # function name; the next line is file:line
        i += 2
    else:
        i += 1
parts = ['simd_ray_setup', 'simd_ray_init_v', 'simd_ray_init', 'node_test_fast', 'node_test', 'tri_block_test',
         'push_hit_children', 'leaf_triangles_intersect', 'leaf_triangles_occluded', 'simd_complete',
         'intersect_impl', 'occluded_impl', 'trace_prepared', 'occluded_prepared', 'simd_intersect_batch',
         'simd_occluded_batch', 'simd_intersect_ray', 'simd_occluded_ray', 'simd_intersect',
         'simd_occluded', 'intersect_one', 'occluded_one', 'intersect_range', 'occluded_range']
by = collections.Counter()
for a in addrs:
    ch = chains.get(a, [])
    by[next((f for f in ch if f in parts), ch[-1] if ch else '?')] += cost[a]
for name, c in by.most_common():
    print('%-26s %7.1f instructions/ray' % (name, c / nrays))
print('%-26s %7.1f instructions/ray' % ('total', sum(by.values()) / nrays))
PY
