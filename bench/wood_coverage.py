#!/usr/bin/python3
"""Where the grown tree's wood is, seen from the front (issue #16 item 4: a tree, not a bush).

usage: wood_coverage.py MASK.png TREE.obj [--json]
The tree is placed on the mask as ../shared/eval/silhouette_iou.py places it (scaled to the mask's
height, bottom-aligned, slid sideways to the best IoU of the whole tree); then, from the wood
(every material but the leaves) and the leaves rasterised apart:
  wood_inside  share of the wood's front pixels that lie on the mask
  limbs_covered share of the mask's limb pixels (the mask minus its opening by a disk of 3 % of
               its height: lines, not foliage masses; the whole mask for a leafless drawing)
               covered by wood
  limbs_visible share of the wood's pixels inside the crown (rows above the lowest leaf) that no
               leaf hides: 0 is a bush, a photographed tree in leaf shows a fifth to a half
"""
import argparse
import json
import sys

import cv2
import numpy as np

sys.path.insert(0, "/work/shared/eval")
from meshio_eval import read_mesh  # noqa: E402
from silhouette_iou import fit, raster  # noqa: E402

OPEN_FRACTION = 0.03  # opening disk diameter, of the mask's height: removes lines, keeps masses


def place(mask, V, F, up, keep_V, keep_F):
    """Rasterises (keep_V, keep_F) with the transform fit() finds for the whole tree."""
    ys, xs = np.nonzero(mask)
    top, bot = ys.min(), ys.max()
    hpx = bot - top + 1
    x = V[:, 0]; y = V[:, up]
    s = hpx / max(y.max() - y.min(), 1e-9)
    H, W = mask.shape
    pad = int(0.15 * W) + 1
    best_iou, best_dx = 0.0, 0
    full = raster(np.column_stack([(x - x.mean()) * s + xs.mean() + pad, bot - (y - y.min()) * s]), F, H, W + 2 * pad) > 0
    mk = mask > 0
    for dx in range(-pad + 1, pad, max(1, pad // 60)):
        img = full[:, pad - dx:pad - dx + W]
        iou = np.logical_and(img, mk).sum() / max(np.logical_or(img, mk).sum(), 1)
        if iou > best_iou:
            best_iou, best_dx = iou, dx
    if len(keep_F) == 0:
        return np.zeros((H, W), bool)
    kx = (keep_V[:, 0] - x.mean()) * s + xs.mean() + pad
    ky = bot - (keep_V[:, up] - y.min()) * s
    part = raster(np.column_stack([kx, ky]), keep_F, H, W + 2 * pad) > 0
    return part[:, pad - best_dx:pad - best_dx + W]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mask"); ap.add_argument("mesh"); ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    m = cv2.imread(a.mask, cv2.IMREAD_GRAYSCALE)
    m = (m > 127).astype(np.uint8) * 255
    V, F = read_mesh(a.mesh, None)
    Vw, Fw = read_mesh(a.mesh, lambda n: "leaf" not in n.lower())
    Vl, Fl = read_mesh(a.mesh, lambda n: "leaf" in n.lower())
    up = max((1, 2), key=lambda u: fit(m, V, F, u)[0])
    wood = place(m, V, F, up, Vw, Fw)
    leaves = place(m, V, F, up, Vl, Fl)
    mk = m > 0
    ys, _ = np.nonzero(mk)
    d = max(3, int(round(OPEN_FRACTION * (ys.max() - ys.min() + 1))) | 1)
    opened = cv2.morphologyEx(m, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (d, d))) > 0
    limbs = mk & ~opened
    out = {"wood_inside": float((wood & mk).sum() / max(wood.sum(), 1)),
           "limbs_covered": float((wood & limbs).sum() / max(limbs.sum(), 1)),
           "limb_pixels": int(limbs.sum())}
    if leaves.any():
        lowest_leaf = np.nonzero(leaves.any(axis=1))[0].max()
        crown_wood = wood.copy(); crown_wood[lowest_leaf + 1:, :] = False
        out["limbs_visible"] = float((crown_wood & ~leaves).sum() / max(crown_wood.sum(), 1))
    else:
        out["limbs_visible"] = 1.0
    print(json.dumps(out) if a.json else "  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
