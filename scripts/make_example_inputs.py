#!/usr/bin/env python3
"""Makes the bundled example inputs (our own, deterministic, standard library only):
  examples/tree_mask.png   a drawn tree silhouette (white tree on black), 360 x 480
  examples/scan_small.xyz  a small simulated scan: a forked trunk with branches on a sloped
                           ground, 3 mm noise, and a few stray outliers (x y z, metres, Z up)
Run from the repository root: python3 scripts/make_example_inputs.py
"""
import math
import random
import struct
import zlib


def write_png_gray(path, width, height, pixels):
    raw = b"".join(b"\x00" + bytes(pixels[y * width:(y + 1) * width]) for y in range(height))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def make_mask(path):
    w, h = 360, 480
    rng = random.Random(7)
    px = [0] * (w * h)
    ground = h - 20
    # Trunk: a slightly tapering column from the ground to the crown.
    for y in range(200, ground):
        t = (ground - y) / (ground - 200)
        half = 14 - 5 * t
        for x in range(int(w / 2 - half), int(w / 2 + half) + 1):
            px[y * w + x] = 255
    # Crown: overlapping discs, an irregular round top.
    blobs = [(180, 180, 95)]
    for _ in range(40):
        a, rr = rng.uniform(0, 2 * math.pi), math.sqrt(rng.random())
        blobs.append((180 + 120 * rr * math.cos(a), 175 + 105 * rr * math.sin(a), rng.uniform(22, 45)))
    for cx, cy, r in blobs:
        for y in range(max(0, int(cy - r)), min(h, int(cy + r) + 1)):
            for x in range(max(0, int(cx - r)), min(w, int(cx + r) + 1)):
                if (x - cx) ** 2 + (y - cy) ** 2 <= r * r:
                    px[y * w + x] = 255
    write_png_gray(path, w, h, px)


def make_scan(path):
    rng = random.Random(11)
    pts = []

    def cylinder(a, b, r, n):
        ax = [b[i] - a[i] for i in range(3)]
        length = math.sqrt(sum(v * v for v in ax))
        d = [v / length for v in ax]
        helper = (1.0, 0.0, 0.0) if abs(d[0]) < 0.9 else (0.0, 1.0, 0.0)
        u = [d[1] * helper[2] - d[2] * helper[1], d[2] * helper[0] - d[0] * helper[2], d[0] * helper[1] - d[1] * helper[0]]
        un = math.sqrt(sum(v * v for v in u))
        u = [v / un for v in u]
        v = [d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]]
        for _ in range(n):
            s = rng.random() * length
            phi = rng.random() * 2 * math.pi
            rr = r + rng.gauss(0, 0.003)
            pts.append([a[i] + d[i] * s + rr * (math.cos(phi) * u[i] + math.sin(phi) * v[i]) for i in range(3)])

    cylinder((0, 0, 0), (0, 0, 2.2), 0.12, 4200)
    cylinder((0, 0, 2.2), (0.6, 0.1, 3.6), 0.08, 1800)
    cylinder((0, 0, 2.2), (-0.5, -0.2, 3.8), 0.08, 1800)
    cylinder((0.0, 0.0, 1.4), (0.8, -0.5, 2.0), 0.04, 700)
    cylinder((0.6, 0.1, 3.6), (0.9, 0.5, 4.2), 0.03, 400)
    cylinder((-0.5, -0.2, 3.8), (-0.9, 0.2, 4.4), 0.03, 400)
    # Ground: a 2.5 m square sloping 8 degrees, with the trunk standing on it.
    slope = math.tan(math.radians(8))
    for _ in range(9000):
        x, y = rng.uniform(-1.25, 1.25), rng.uniform(-1.25, 1.25)
        pts.append([x, y, slope * x + rng.gauss(0, 0.003)])
    # Stray outliers (flying pixels).
    for _ in range(40):
        pts.append([rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(0.5, 5)])
    with open(path, "w") as f:
        f.write("# simulated scan for the treerecon examples (metres, Z up)\n//X Y Z\n")
        for p in pts:
            f.write("%.4f %.4f %.4f\n" % tuple(p))


if __name__ == "__main__":
    make_mask("examples/tree_mask.png")
    make_scan("examples/scan_small.xyz")
