#!/usr/bin/python3
"""/work/shared/eval/silhouette_iou.py with a union raster.

That script fills all triangles in one cv2.fillPoly call, which uses the even-odd rule: a pixel
covered by an even number of triangles (the front and back of every tube, two overlapping leaf
cards) comes out empty and only triangle edges survive. Here every triangle is filled on its
own (cv2.fillConvexPoly), so the silhouette is the union of the triangles. Same fit otherwise
(scaled to the mask's height, bottom-aligned, best sideways slide).
usage: silhouette_iou_union.py MASK.png MESH [--save OVERLAY.png] [--json]
"""
import argparse
import json
import sys

import cv2
import numpy as np

import os  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "..", "shared", "eval"))
import silhouette_iou as ref  # noqa: E402
from meshio_eval import read_mesh  # noqa: E402


def raster(V2, F, H, W):
    img = np.zeros((H, W), np.uint8)
    tris = np.round(V2[F] * 4).astype(np.int32)
    for t in tris:
        cv2.fillConvexPoly(img, t, 255, lineType=cv2.LINE_8, shift=2)
    return img


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mask"); ap.add_argument("mesh")
    ap.add_argument("--save"); ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    ref.raster = raster
    m = cv2.imread(a.mask, cv2.IMREAD_GRAYSCALE)
    m = (m > 127).astype(np.uint8) * 255
    V, F = read_mesh(a.mesh, None)
    r = max((ref.fit(m, V, F, up) + (up,) for up in (1, 2)), key=lambda t: t[0])
    if a.save:
        cv2.imwrite(a.save, np.dstack([m, r[1], np.zeros_like(m)]))
    out = {"iou": float(r[0]), "up_axis": "YZ"[r[2] - 1], "triangles": int(len(F))}
    print(json.dumps(out) if a.json else f"iou {out['iou']:.4f}")


if __name__ == "__main__":
    main()
