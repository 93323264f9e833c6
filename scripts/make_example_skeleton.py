#!/usr/bin/env python3
"""Writes the example skeletons examples/skeleton_oak.json and examples/skeleton_y.json.

Standard library only and deterministic (random.Random with a fixed seed; only random() is
used, whose sequence Python guarantees across versions), so re-running gives the same bytes.

The oak: a ~6 m trunk, Z up, with three orders of laterals (phyllotactic azimuths, branching
angles that narrow with order, gravitropic bending up), nodes every 0.15-0.3 m. Radii follow the
pipe model (Shinozaki et al. 1964): at a junction r^2 = sum of the children's r_i^2, with a slow
taper along each chain (secondary growth), scaled so the trunk base is 0.22 m.

Usage: python3 scripts/make_example_skeleton.py [OUT_DIR]   (default: examples)
Format: {"up":"z","nodes":[{"id":0,"parent":-1,"position":[x,y,z],"radius":r},...]}
"""
import json
import math
import os
import random
import sys

GOLDEN = math.radians(137.5)


class Tree:
    def __init__(self):
        self.pos = []
        self.parent = []

    def add(self, p, parent):
        self.pos.append(p)
        self.parent.append(parent)
        return len(self.pos) - 1


def norm(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def perpendicular(d):
    e = [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0]
    return norm(cross(d, e))


def rotate(v, axis, angle):
    """Rodrigues rotation of v about unit axis."""
    c, s = math.cos(angle), math.sin(angle)
    k = axis
    kv = cross(k, v)
    kd = sum(a * b for a, b in zip(k, v))
    return [v[i] * c + kv[i] * s + k[i] * kd * (1 - c) for i in range(3)]


def branch_dir(parent_dir, azimuth, angle):
    """A direction at `angle` from parent_dir, turned by `azimuth` around it."""
    side = rotate(perpendicular(parent_dir), parent_dir, azimuth)
    return norm(rotate(parent_dir, norm(cross(parent_dir, side)), angle))


def grow(tree, rng, start, direction, length, step, order, max_order, azimuth0):
    """Grows one axis from node `start`; laterals recursively. Returns nothing."""
    n = max(2, int(round(length / step)))
    seg = length / n
    d = direction
    p = tree.pos[start]
    node = start
    az = azimuth0
    # Where laterals start along this axis (fraction of its length), and how long they are.
    first = 0.30 if order == 0 else 0.15
    spacing = {0: 1, 1: 1, 2: 1}.get(order, 1)
    for i in range(1, n + 1):
        # Wobble, and bend towards +Z (gravitropism; weaker for thin high-order shoots).
        jitter = [rng.random() - 0.5 for _ in range(3)]
        up = 0.10 if order == 0 else 0.06
        d = norm([d[0] + 0.12 * jitter[0], d[1] + 0.12 * jitter[1], d[2] + 0.12 * jitter[2] + up])
        p = [p[k] + d[k] * seg for k in range(3)]
        node = tree.add(p, node)
        t = i / n
        if order < max_order and i < n and t >= first and i % spacing == 0:
            az += GOLDEN + 0.3 * (rng.random() - 0.5)
            angle = math.radians([55, 45, 40][order] + 15 * (rng.random() - 0.5))
            child_len = length * [0.55, 0.45, 0.40][order] * (1.0 - 0.6 * t) * (0.8 + 0.4 * rng.random())
            if child_len > 0.15:
                grow(tree, rng, node, branch_dir(d, az, angle), child_len,
                     [0.25, 0.2, 0.15][order], order + 1, max_order, az + 1.0)


def pipe_radii(tree, tip_radius, base_radius, taper):
    n = len(tree.pos)
    children = [[] for _ in range(n)]
    for i, p in enumerate(tree.parent):
        if p >= 0:
            children[p].append(i)
    r = [0.0] * n
    # Children have larger ids than parents (built depth first), so reverse id order works.
    for i in range(n - 1, -1, -1):
        if not children[i]:
            r[i] = tip_radius
            continue
        s2 = sum(r[c] ** 2 for c in children[i])
        if len(children[i]) == 1:
            c = children[i][0]
            seg = math.dist(tree.pos[i], tree.pos[c])
            r[i] = math.sqrt(s2) + taper * seg
        else:
            r[i] = math.sqrt(s2)
    scale = base_radius / r[0]
    return [x * scale for x in r]


def write(path, tree, radii):
    lines = []
    for i, (p, par, r) in enumerate(zip(tree.pos, tree.parent, radii)):
        lines.append(json.dumps({"id": i, "parent": par,
                                 "position": [round(c, 4) for c in p],
                                 "radius": round(r, 5)}, separators=(",", ":")))
    with open(path, "w", encoding="utf-8") as f:
        f.write('{"up":"z","nodes":[\n' + ",\n".join(lines) + "\n]}\n")


def oak():
    rng = random.Random(20261213)
    tree = Tree()
    root = tree.add([0.0, 0.0, 0.0], -1)
    grow(tree, rng, root, [0.0, 0.0, 1.0], 6.0, 0.3, 0, 3, 0.0)
    return tree, pipe_radii(tree, tip_radius=0.004, base_radius=0.22, taper=0.01)


def y_shape():
    tree = Tree()
    p = tree.add([0.0, 0.0, 0.0], -1)
    for z in (0.4, 0.8, 1.2):
        p = tree.add([0.0, 0.0, z], p)
    fork = p
    for sx in (1.0, -1.0):
        q = fork
        for k in range(1, 4):
            q = tree.add([sx * 0.25 * k, 0.0, 1.2 + 0.3 * k], q)
    # Arms 0.05 m, stem sqrt(2) * 0.05 by the pipe model.
    radii = [0.0707, 0.0707, 0.0707, 0.0707, 0.06, 0.055, 0.05, 0.06, 0.055, 0.05]
    return tree, radii


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "examples"
    os.makedirs(out, exist_ok=True)
    tree, radii = oak()
    write(os.path.join(out, "skeleton_oak.json"), tree, radii)
    tips = sum(1 for i in range(len(tree.pos)) if i not in set(tree.parent))
    print(f"skeleton_oak.json: {len(tree.pos)} nodes, {tips} tips, base radius {radii[0]:.3f} m")
    tree, radii = y_shape()
    write(os.path.join(out, "skeleton_y.json"), tree, radii)
    print(f"skeleton_y.json: {len(tree.pos)} nodes")


if __name__ == "__main__":
    main()
