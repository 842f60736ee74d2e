#!/usr/bin/env python3
"""exact_check.py: where two hit files disagree, which one exact arithmetic
supports.

    bench/exact_check.py SCENE.obj[.gz] RAYS.rays A.hits B.hits [--names A,B] [--t-tol 1e-4]

For every ray whose closest-hit records in A and B (PROTOCOL.md section 3)
disagree the way `embree-peer compare` counts (section 5: a hit against a
miss, or the same primID with t differing by more than --t-tol relative),
the ray is intersected with the reported triangle(s) in exact rational
arithmetic from the float32 corners and ray (Python's fractions):

- same primID, t apart: the exact ray/plane distance, and each file's
  relative error from it;
- a hit against a miss: whether the ray meets the reported triangle
  exactly (all barycentrics >= 0, t in the ray's interval), and if not, how
  far the hit point lies outside it (in scene units; compare with the
  coordinates' float spacing).

The scene is read by PROTOCOL.md section 1's rules (v and f lines, fan
triangulation, negative indices); vertices are rounded to float32 as the
libraries read them.  Needs only Python 3.  Slow for big scenes (it keeps
the mesh in Python lists), but only the disagreeing rays are intersected.
"""
import gzip
import math
import struct
import sys
from fractions import Fraction


def f32(x):
    return struct.unpack("f", struct.pack("f", x))[0]


def load_obj(path):
    raw = open(path, "rb").read()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    verts, tris = [], []
    for line in raw.decode("latin-1").split("\n"):
        tok = line.replace("\r", " ").split("#", 1)[0].split()
        if not tok:
            continue
        if tok[0] == "v":
            verts.append(tuple(f32(float(x)) for x in tok[1:4]))
        elif tok[0] == "f":
            idx = []
            for c in tok[1:]:
                i = int(c.split("/")[0])
                idx.append(i - 1 if i > 0 else len(verts) + i)
            for j in range(1, len(idx) - 1):
                tris.append((idx[0], idx[j], idx[j + 1]))
    return verts, tris


def exact_hit(ray, tri):
    """(inside, t, u, v) of the ray's plane hit, exactly; None if parallel."""
    o = [Fraction(x) for x in ray[0:3]]
    d = [Fraction(x) for x in ray[4:7]]
    a, b, c = ([Fraction(x) for x in p] for p in tri)
    e1 = [b[k] - a[k] for k in range(3)]
    e2 = [c[k] - a[k] for k in range(3)]
    s = [o[k] - a[k] for k in range(3)]

    def cross(x, y):
        return [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]

    def dot(x, y):
        return sum(x[k] * y[k] for k in range(3))

    p = cross(d, e2)
    det = dot(e1, p)
    if det == 0:
        return None
    q = cross(s, e1)
    u, v, t = dot(s, p) / det, dot(d, q) / det, dot(e2, q) / det
    in_range = t >= Fraction(ray[3]) and (math.isinf(ray[7]) or t <= Fraction(ray[7]))
    return (u >= 0 and v >= 0 and u + v <= 1 and in_range, t, u, v)


def distance_outside(ray, tri, t):
    """Distance (double) from the ray's point at t to the triangle's nearest edge."""
    pt = [ray[k] + float(t) * ray[4 + k] for k in range(3)]

    def seg(a, b):
        ab = [b[k] - a[k] for k in range(3)]
        ap = [pt[k] - a[k] for k in range(3)]
        den = sum(x * x for x in ab)
        w = 0.0 if den == 0 else max(0.0, min(1.0, sum(ab[k] * ap[k] for k in range(3)) / den))
        return math.sqrt(sum((ap[k] - w * ab[k]) ** 2 for k in range(3)))

    a, b, c = tri
    return min(seg(a, b), seg(b, c), seg(c, a))


def main(argv):
    args, names, tol = [], ["A", "B"], 1e-4
    i = 1
    while i < len(argv):
        if argv[i] == "--names" and i + 1 < len(argv):
            names = argv[i + 1].split(",")
            i += 2
        elif argv[i] == "--t-tol" and i + 1 < len(argv):
            tol = float(argv[i + 1])
            i += 2
        else:
            args.append(argv[i])
            i += 1
    if len(args) != 4 or len(names) != 2:
        sys.stderr.write(__doc__.split("\n\n")[1] + "\n")
        return 2
    verts, tris = load_obj(args[0])
    rays = open(args[1], "rb").read()
    ha, hb = open(args[2], "rb").read(), open(args[3], "rb").read()
    n = len(rays) // 32
    if len(ha) != 16 * n or len(hb) != 16 * n:
        sys.stderr.write("exact_check.py: the hit files must hold one 16-byte record per ray\n")
        return 2
    t_err = [0.0, 0.0]
    t_count = [0, 0]  # rays where A / B is the closer to the exact t
    hm = {}  # (who hit, exactly inside?) -> count
    far = 0.0
    for r in range(n):
        ray = struct.unpack_from("8f", rays, 32 * r)
        rec = [struct.unpack_from("fffI", h, 16 * r) for h in (ha, hb)]
        hit = [not math.isinf(x[0]) for x in rec]
        if hit[0] and hit[1] and rec[0][3] == rec[1][3]:
            ta, tb = rec[0][0], rec[1][0]
            if ta == tb or abs(ta - tb) <= tol * max(abs(ta), abs(tb)):
                continue
            e = exact_hit(ray, [verts[k] for k in tris[rec[0][3]]])
            if e is None:
                continue
            te = e[1]
            errs = [abs(Fraction(x) - te) / abs(te) if te != 0 else Fraction(abs(x)) for x in (ta, tb)]
            for k in range(2):
                t_err[k] = max(t_err[k], float(errs[k]))
            t_count[0 if errs[0] < errs[1] else 1] += 1
        elif hit[0] != hit[1]:
            who = 0 if hit[0] else 1
            tri = [verts[k] for k in tris[rec[who][3]]]
            e = exact_hit(ray, tri)
            inside = bool(e and e[0])
            hm[(who, inside)] = hm.get((who, inside), 0) + 1
            if e and not inside:
                far = max(far, distance_outside(ray, tri, e[1]))
    print("rays %d" % n)
    print("same primID, t apart by more than %g: %d; closer to the exact t: %s %d, %s %d; "
          "largest relative error: %s %.3g, %s %.3g"
          % (tol, sum(t_count), names[0], t_count[0], names[1], t_count[1], names[0], t_err[0], names[1], t_err[1]))
    for who in range(2):
        print("hit in %s only: %d inside the triangle exactly, %d outside it"
              % (names[who], hm.get((who, True), 0), hm.get((who, False), 0)))
    print("largest distance of such an outside hit from the triangle: %.3g (scene units)" % far)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
