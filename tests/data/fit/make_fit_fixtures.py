#!/usr/bin/env python3
"""Fixtures for the fit tests (deterministic): a two-cylinder tree with known radii, its exact
skeleton, and bad variants (tests/data/bad/README.md lists them).
  trunk  r = 0.12 m, (0,0,0) -> (0,0,3)
  branch r = 0.05 m, (0,0,1.75) -> +1.2 m along (1,0,1)/sqrt(2)
3 mm Gaussian noise, 4000 points uniform by area, none inside the other cylinder."""
import json, math, os, random

here = os.path.dirname(os.path.abspath(__file__))
bad = os.path.join(here, "..", "bad")
rng = random.Random(42)
s2 = 1 / math.sqrt(2)
cyl = [((0, 0, 0), (0, 0, 1), 3.0, 0.12), ((0, 0, 1.75), (s2, 0, s2), 1.2, 0.05)]


def basis(d):
    h = (0, 0, 1) if abs(d[2]) < 0.9 else (1, 0, 0)
    u = (d[1] * h[2] - d[2] * h[1], d[2] * h[0] - d[0] * h[2], d[0] * h[1] - d[1] * h[0])
    n = math.sqrt(sum(x * x for x in u))
    u = tuple(x / n for x in u)
    v = (d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0])
    return u, v


def dist_axis(p, c):
    a, d, length, _ = c
    q = [p[i] - a[i] for i in range(3)]
    t = max(0.0, min(length, sum(q[i] * d[i] for i in range(3))))
    return math.sqrt(sum((q[i] - t * d[i]) ** 2 for i in range(3)))


areas = [2 * math.pi * r * l for (_, _, l, r) in cyl]
pts = []
while len(pts) < 4000:
    k = 0 if rng.random() * sum(areas) < areas[0] else 1
    a, d, length, r = cyl[k]
    u, v = basis(d)
    t, phi = rng.random() * length, rng.random() * 2 * math.pi
    p = [a[i] + t * d[i] + r * (math.cos(phi) * u[i] + math.sin(phi) * v[i]) for i in range(3)]
    if dist_axis(p, cyl[1 - k]) < cyl[1 - k][3]:
        continue
    pts.append([x + rng.gauss(0, 0.003) for x in p])


def write_xyz(path, points, scale=1.0):
    with open(path, "w") as f:
        f.write("# two-cylinder tree for the fit tests (tests/data/fit/make_fit_fixtures.py)\n")
        for p in points:
            f.write("%.5f %.5f %.5f\n" % tuple(x * scale for x in p))


write_xyz(os.path.join(here, "two_cylinders.xyz"), pts)
# Crown only: the trunk below 1.5 m is missing (no trunk in the scan).
write_xyz(os.path.join(bad, "fit_no_trunk.xyz"), [p for p in pts if p[2] > 1.5])

nodes = []
for i in range(13):
    nodes.append({"id": i, "parent": i - 1, "position": [0, 0, 0.25 * i], "radius": 0})
for j in range(1, 7):
    t = 0.2 * j
    nodes.append({"id": 12 + j, "parent": 7 if j == 1 else 12 + j - 1,
                  "position": [round(t * s2, 6), 0, round(1.75 + t * s2, 6)], "radius": 0})


def write_skeleton(path, shift=(0, 0, 0), scale=1.0):
    out = [dict(n, position=[round(scale * n["position"][i] + shift[i], 6) for i in range(3)]) for n in nodes]
    with open(path, "w") as f:
        json.dump({"nodes": out}, f, indent=1)
        f.write("\n")


write_skeleton(os.path.join(here, "two_cylinders_skeleton.json"))
write_skeleton(os.path.join(bad, "fit_skeleton_far.json"), shift=(100, 0, 0))
write_skeleton(os.path.join(bad, "fit_skeleton_mm.json"), scale=1000.0)
