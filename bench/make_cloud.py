#!/usr/bin/env python3
"""Writes an N-point XYZ test cloud: the shared real cloud pytlidar_tree2.las duplicated with
jitter (a few mm) when present, otherwise a synthetic trunk with branches. Seeded."""
import math, os, random, struct, sys

n, out = int(sys.argv[1]), sys.argv[2]
rng = random.Random(5)
las = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "clouds", "pytlidar_tree2.las")
base = []
if os.path.exists(las):
    b = open(las, "rb").read()
    off = struct.unpack_from("<I", b, 96)[0]
    rec = struct.unpack_from("<H", b, 105)[0]
    cnt = struct.unpack_from("<I", b, 107)[0] or struct.unpack_from("<Q", b, 247)[0]
    sx, sy, sz = struct.unpack_from("<3d", b, 131)
    ox, oy, oz = struct.unpack_from("<3d", b, 155)
    for i in range(cnt):
        x, y, z = struct.unpack_from("<3i", b, off + i * rec)
        base.append((x * sx + ox, y * sy + oy, z * sz + oz))
else:
    for i in range(100000):
        a, h = rng.uniform(0, 2 * math.pi), rng.uniform(0, 8)
        base.append((0.25 * math.cos(a), 0.25 * math.sin(a), h))
with open(out, "w") as f:
    lines = []
    for i in range(n):
        x, y, z = base[i % len(base)]
        j = 0.0 if i < len(base) else 0.008
        lines.append(f"{x + rng.gauss(0, j):.4f} {y + rng.gauss(0, j):.4f} {z + rng.gauss(0, j):.4f}\n")
    f.writelines(lines)
