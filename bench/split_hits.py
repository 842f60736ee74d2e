#!/usr/bin/env python3
"""split_hits.py: a ray set cut in two by its hits, to time the rays that hit
and the rays that miss on their own (PROTOCOL.md's .rays and .hits files).

    split_hits.py RAYS HITS OUT_PREFIX

HITS is a hit file for RAYS (`isect trace ... --out HITS`); writes
OUT_PREFIX.hit.rays (the rays with a finite t) and OUT_PREFIX.miss.rays
(the others), in their order in RAYS, and prints the two counts.
"""
import math
import struct
import sys


def main():
    if len(sys.argv) != 4:
        sys.exit('usage: split_hits.py RAYS HITS OUT_PREFIX')
    rays_path, hits_path, prefix = sys.argv[1:]
    rays = open(rays_path, 'rb').read()
    hits = open(hits_path, 'rb').read()
    if len(rays) % 32 or len(hits) % 16 or len(rays) // 32 != len(hits) // 16:
        sys.exit(f'{rays_path}: {len(rays)} bytes and {hits_path}: {len(hits)} bytes are not N rays and N hits')
    hit, miss = bytearray(), bytearray()
    for i in range(len(rays) // 32):
        (t,) = struct.unpack_from('<f', hits, 16 * i)
        (hit if math.isfinite(t) else miss).extend(rays[32 * i:32 * i + 32])
    with open(prefix + '.hit.rays', 'wb') as f:
        f.write(hit)
    with open(prefix + '.miss.rays', 'wb') as f:
        f.write(miss)
    print(f'{len(hit) // 32} rays hit, {len(miss) // 32} miss')


if __name__ == '__main__':
    main()
