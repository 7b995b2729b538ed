#!/usr/bin/env python3
"""A synthetic CT-like phantom as an NRRD volume, without numpy: nested
spheres and ellipsoids of constant density (sharp edges, as in CT), u8,
x fastest. Used by bench-prepare.sh for the memory and cache figures.

    python3 scripts/make-phantom.py SIZE OUT.nrrd [--gzip]
"""
import sys
import zlib

size = int(sys.argv[1])
out = sys.argv[2]
gzip = "--gzip" in sys.argv[3:]

# (centre x, y, z, radii x, y, z, value) in units of the volume's side.
SHAPES = [
    (0.50, 0.50, 0.50, 0.45, 0.40, 0.42, 60),
    (0.50, 0.50, 0.50, 0.40, 0.35, 0.37, 120),
    (0.38, 0.55, 0.50, 0.10, 0.18, 0.20, 200),
    (0.62, 0.55, 0.50, 0.10, 0.18, 0.20, 200),
    (0.50, 0.35, 0.45, 0.06, 0.06, 0.06, 255),
    (0.50, 0.65, 0.60, 0.15, 0.05, 0.08, 30),
]


def row(j, k):
    """Voxels (i, j, k) for every i: the last shape that holds a voxel
    gives its value, built from each shape's interval on the row."""
    values = bytearray(size)
    y, z = (j + 0.5) / size, (k + 0.5) / size
    for cx, cy, cz, rx, ry, rz, value in SHAPES:
        rest = 1.0 - ((y - cy) / ry) ** 2 - ((z - cz) / rz) ** 2
        if rest <= 0.0:
            continue
        half = rx * rest ** 0.5
        first = max(0, int((cx - half) * size - 0.5) + 1)
        last = min(size, int((cx + half) * size - 0.5) + 1)
        if last > first:
            values[first:last] = bytes([value]) * (last - first)
    return bytes(values)


header = (
    "NRRD0004\n# scripts/make-phantom.py\ntype: uchar\ndimension: 3\n"
    f"sizes: {size} {size} {size}\nencoding: {'gzip' if gzip else 'raw'}\n"
    "spacings: 0.5 0.5 0.5\n\n"
)
with open(out, "wb") as f:
    f.write(header.encode())
    packer = zlib.compressobj(6, zlib.DEFLATED, 31) if gzip else None
    for k in range(size):
        slab = b"".join(row(j, k) for j in range(size))
        f.write(packer.compress(slab) if packer else slab)
    if packer:
        f.write(packer.flush())
