#!/usr/bin/python3
"""Draws the reference masks from hand-placed strokes (shapes in photo pixels) with OpenCV GrabCut.

usage: draw_reference.py PHOTO_DIR OUT_DIR [NAME ...]   (writes OUT_DIR/NAME.png and OUT_DIR/NAME_overlay.png)

Each entry of SPECS: 'box' (outside = background for sure), 'fg' shapes (tree for sure), 'bg' shapes
(background for sure), 'pr_fg' (probably tree). Shapes: ('line', [(x, y), ...], thickness),
('ell', cx, cy, ax, ay), ('rect', x0, y0, x1, y1), ('poly', [(x, y), ...]). The strokes were placed
by looking at the photo with a coordinate grid, then corrected after viewing the overlay.
"""
import sys

import cv2
import numpy as np

SPECS = {
    "oak_field_0": dict(box=(0, 28, 308, 283),
                        fg=[("line", [(150, 185), (162, 230), (170, 278)], 12), ("ell", 160, 125, 110, 55)],
                        bg=[("rect", 0, 268, 150, 320), ("rect", 188, 268, 320, 320)]),
    "akash_tree4": dict(box=(330, 65, 825, 512),
                        fg=[("line", [(555, 430), (560, 505)], 25), ("ell", 575, 250, 170, 150)],
                        bg=[("rect", 0, 508, 540, 600), ("rect", 580, 508, 960, 600)]),
    "tree_hill_5": dict(box=(80, 150, 365, 402),
                        fg=[("line", [(222, 340), (224, 398)], 14), ("ell", 235, 250, 90, 50)],
                        bg=[("ell", 120, 190, 20, 12), ("rect", 0, 399, 214, 612), ("rect", 232, 399, 459, 612)]),
    "treecast_oak": dict(box=(60, 160, 990, 1030),
                         fg=[("line", [(540, 850), (560, 950), (570, 1015)], 70), ("ell", 500, 500, 330, 300)],
                         bg=[("rect", 0, 880, 250, 1010), ("rect", 150, 930, 470, 1015), ("rect", 900, 820, 1024, 1010),
                             ("rect", 0, 1022, 520, 1365), ("rect", 620, 1022, 1024, 1365)]),
    "nucie_chestnut": dict(box=(150, 30, 1250, 1900),
                           fg=[("line", [(790, 1050), (800, 1400), (830, 1890)], 30), ("ell", 700, 550, 380, 380)],
                           bg=[("rect", 0, 1150, 760, 2000), ("rect", 870, 1300, 1500, 2000)]),
    "vx_acacia": dict(box=(15, 28, 555, 252),
                      fg=[("line", [(255, 248), (255, 200), (230, 165)], 18), ("line", [(255, 200), (300, 160)], 12),
                          ("poly", [(60, 120), (150, 65), (250, 45), (350, 55), (450, 90), (520, 130), (450, 135),
                                    (300, 120), (150, 135)])],
                      bg=[("rect", 0, 200, 215, 268), ("rect", 300, 205, 569, 268), ("rect", 0, 250, 569, 268)]),
    # The sun sits in this crown: GrabCut cannot separate the glare, so the outline is drawn by hand.
    "padua_fig1_backlit": dict(direct=True, box=(355, 75, 510, 216),
                               fg=[("poly", [(364, 140), (372, 132), (382, 120), (385, 108), (398, 100), (410, 92),
                                             (420, 80), (432, 75), (445, 76), (458, 80), (470, 85), (480, 92),
                                             (488, 100), (492, 110), (498, 125), (503, 138), (495, 145), (480, 142), (465, 138),
                                             (450, 140), (440, 150), (430, 160), (420, 150), (410, 143), (398, 142),
                                             (385, 143), (370, 145)]),
                                   ("line", [(435, 214), (434, 190), (431, 170), (426, 150)], 7),
                                   ("line", [(425, 150), (412, 140), (405, 128)], 4),
                                   ("line", [(430, 160), (450, 135), (455, 120)], 4), ("ell", 435, 165, 18, 5)]),
}

# chestnut_grey.jpg is nucie_chestnut.jpg in greyscale at half size.
DERIVED = {"chestnut_grey": "nucie_chestnut"}


def draw(m, shape, value):
    kind = shape[0]
    if kind == "line":
        cv2.polylines(m, [np.array(shape[1], np.int32)], False, value, shape[2])
    elif kind == "ell":
        cv2.ellipse(m, (shape[1], shape[2]), (shape[3], shape[4]), 0, 0, 360, value, -1)
    elif kind == "rect":
        cv2.rectangle(m, (shape[1], shape[2]), (shape[3] - 1, shape[4] - 1), value, -1)
    elif kind == "poly":
        cv2.fillPoly(m, [np.array(shape[1], np.int32)], value)


def reference(im, spec):
    h, w = im.shape[:2]
    if spec.get("direct"):
        m = np.zeros((h, w), np.uint8)
        for s in spec["fg"]:
            draw(m, s, 255)
        return m
    gc = np.full((h, w), cv2.GC_BGD, np.uint8)
    x0, y0, x1, y1 = spec["box"]
    gc[y0:y1, x0:x1] = cv2.GC_PR_BGD
    for s in spec.get("pr_fg", []):
        draw(gc, s, cv2.GC_PR_FGD)
    for s in spec.get("bg", []):
        draw(gc, s, cv2.GC_BGD)
    for s in spec["fg"]:
        draw(gc, s, cv2.GC_FGD)
    bgd, fgd = np.zeros((1, 65)), np.zeros((1, 65))
    cv2.grabCut(im, gc, None, bgd, fgd, 6, cv2.GC_INIT_WITH_MASK)
    m = ((gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)).astype(np.uint8) * 255
    # Keep the component holding the sure strokes.
    n, lab = cv2.connectedComponents(m, connectivity=8)
    keep = np.unique(lab[(gc == cv2.GC_FGD) & (m > 0)])
    return np.where(np.isin(lab, keep[keep > 0]), 255, 0).astype(np.uint8)


def main():
    src, out = sys.argv[1], sys.argv[2]
    names = sys.argv[3:] or list(SPECS) + list(DERIVED)
    for n in names:
        if n in DERIVED:  # the same photo at another size: the reference is resized, not redrawn
            base = cv2.imread(f"{out}/{DERIVED[n]}.png", cv2.IMREAD_GRAYSCALE)
            im = cv2.imread(f"{src}/{n}.jpg")
            m = cv2.resize(base, (im.shape[1], im.shape[0]), interpolation=cv2.INTER_AREA)
            cv2.imwrite(f"{out}/{n}.png", np.where(m >= 128, 255, 0).astype(np.uint8))
            print(n, "from", DERIVED[n])
            continue
        im = None
        for ext in ("jpg", "png"):
            im = cv2.imread(f"{src}/{n}.{ext}")
            if im is not None:
                break
        m = reference(im, SPECS[n])
        cv2.imwrite(f"{out}/{n}.png", m)
        ov = im.copy()
        ov[m > 0] = (0.5 * ov[m > 0] + np.array([0, 0, 127])).astype(np.uint8)
        cnt, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(ov, cnt, -1, (255, 255, 0), 1)
        cv2.imwrite(f"{out}/{n}_overlay.png", ov)
        print(n, f"{(m > 0).mean():.3f}")


if __name__ == "__main__":
    main()
