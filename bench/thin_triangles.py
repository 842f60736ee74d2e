#!/usr/bin/env python3
"""thin_triangles.py: two benchmark scenes of long thin triangles (OBJ),
the case spatial splits are for (issue 5: "measure the speed-up ...
especially on Sponza and long thin triangles").

    bench/thin_triangles.py straws OUT.obj   # 100 000 slivers at random orientations
    bench/thin_triangles.py planks OUT.obj   # 10 gratings of diagonal strips, 52 000 triangles

straws: each triangle 0.25 long and 0.002 wide (aspect 125), its middle
uniform in the unit cube, its direction uniform on the sphere, the third
corner off the long edge's middle in a random perpendicular direction:
a pile of straw or hair, whose boxes are long diagonals that overlap
almost everything.

planks: ten horizontal gratings 0.1 apart, each of 2600 parallel strips
(two triangles each) running diagonally, at 45 degrees to x and z (-45 on
every other grating), 1.41 long and 1/5200 wide along x with gaps as wide:
a floor of long boards laid at an angle to the axes, so that every
triangle's box is a square 1 on a side and the boxes of a grating all
overlap, which no object split can separate (Crytek Sponza's floors and
walls, taken to the extreme).  Axis-aligned slivers would not do: sorted
along their narrow axis, their boxes hardly overlap.

Deterministic: a fixed linear congruential generator, not Python's
random, so the same file wherever Python's math functions round alike
(glibc's do).  Vertices are written with 9 significant digits, and the
OBJ readers round them to float.
"""
import math
import sys


class Lcg:
    """64-bit LCG (Knuth's MMIX constants); uniform() in [0, 1)."""

    def __init__(self, seed):
        self.s = seed & 0xFFFFFFFFFFFFFFFF

    def uniform(self):
        self.s = (self.s * 6364136223846793005 + 1442695040888963407) & 0xFFFFFFFFFFFFFFFF
        return (self.s >> 11) / float(1 << 53)


def unit_vector(rng):
    z = 2.0 * rng.uniform() - 1.0
    a = 2.0 * math.pi * rng.uniform()
    r = math.sqrt(max(0.0, 1.0 - z * z))
    return (r * math.cos(a), r * math.sin(a), z)


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def normalize(v):
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


def straws(n=100000, length=0.25, width=0.002, seed=1):
    rng = Lcg(seed)
    verts, tris = [], []
    for _ in range(n):
        c = (rng.uniform(), rng.uniform(), rng.uniform())
        d = unit_vector(rng)
        # a perpendicular: d x (a random vector), which is almost never parallel to d
        p = normalize(cross(d, unit_vector(rng)))
        h = 0.5 * length
        a = tuple(c[k] - h * d[k] for k in range(3))
        b = tuple(c[k] + h * d[k] for k in range(3))
        e = tuple(c[k] + width * p[k] for k in range(3))
        base = len(verts)
        verts += [a, b, e]
        tris.append((base, base + 1, base + 2))
    return verts, tris


def planks(layers=10, strips=2600):
    verts, tris = [], []
    pitch = 1.0 / strips  # a strip and its gap, along x
    w = 0.5 * pitch
    for layer in range(layers):
        y = 0.1 * layer
        z0, z1 = (0.0, 1.0) if layer % 2 == 0 else (1.0, 0.0)  # +45 or -45 degrees
        for i in range(strips):
            u0, u1 = i * pitch, i * pitch + w
            quad = [(u0, y, z0), (u0 + 1.0, y, z1), (u1 + 1.0, y, z1), (u1, y, z0)]
            base = len(verts)
            verts += quad
            tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return verts, tris


def main():
    if len(sys.argv) != 3 or sys.argv[1] not in ("straws", "planks"):
        sys.stderr.write("usage: thin_triangles.py straws|planks OUT.obj\n")
        return 2
    verts, tris = straws() if sys.argv[1] == "straws" else planks()
    with open(sys.argv[2], "w") as f:
        f.write("# %s: %d triangles (bench/thin_triangles.py)\n" % (sys.argv[1], len(tris)))
        for v in verts:
            f.write("v %.9g %.9g %.9g\n" % v)
        for t in tris:
            f.write("f %d %d %d\n" % (t[0] + 1, t[1] + 1, t[2] + 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
