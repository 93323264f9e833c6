#!/usr/bin/python3
"""docs/single-view.md and docs/single-view/NAME.png from a bench/single_view.sh run.

usage: single_view_page.py [--out out/single_view] [--page docs/single-view.md] [--note TEXT]

Reads OUT/runs.tsv and OUT/run_info.txt (written by bench/single_view.sh) and per input
OUT/NAME_mask.png, NAME_volume.png, NAME_preview.png, NAME_silhouette.png, NAME_report.json.
Each picture: the input with the mask over it | the volume | the grown tree (front, three-quarter)
| the tree's silhouette (green) over the mask (blue). Pictures of inputs not in the run are deleted.
Debian's /usr/bin/python3 with python3-numpy and python3-opencv.
"""
import argparse
import csv
import glob
import json
import os
import statistics
import sys

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PANEL_H = 240
# Targets of issue #16 (dev set).
MASK_IOU_MEDIAN, MASK_IOU_WORST = 0.9, 0.8
SIL_IOU_MEDIAN, SIL_IOU_WORST = 0.85, 0.75
SECONDS_PER_1024 = 1.0
YES, NO = "✓", "✗"


def read_runs(out):
    path = os.path.join(out, "runs.tsv")
    if not os.path.exists(path):
        sys.exit(f"single_view_page: {path} not found: run bench/single_view.sh first")
    with open(path, newline="") as f:
        return list(csv.DictReader(f, delimiter="\t"))


def read_info(out):
    info = {}
    p = os.path.join(out, "run_info.txt")
    if os.path.exists(p):
        for line in open(p):
            k, _, v = line.rstrip("\n").partition("\t")
            info[k] = v
    return info


def num(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return None


def panel(img, h=PANEL_H):
    if img is None:
        img = np.full((h, h, 3), 40, np.uint8)
        cv2.putText(img, "none", (10, h // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (200, 200, 200), 1)
        return img
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    w = max(1, int(round(img.shape[1] * h / img.shape[0])))
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


def overlay(input_path, mask_path):
    img = cv2.imread(input_path, cv2.IMREAD_COLOR)
    m = cv2.imread(mask_path, cv2.IMREAD_GRAYSCALE) if mask_path and os.path.exists(mask_path) else None
    if img is None:
        return None
    if m is None:
        return img
    if m.shape != img.shape[:2]:
        m = cv2.resize(m, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_NEAREST)
    on = m > 127
    tint = img.copy()
    tint[on] = (0.55 * tint[on] + 0.45 * np.array([40, 40, 230])).astype(np.uint8)
    contours, _ = cv2.findContours(on.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(tint, contours, -1, (0, 255, 255), max(1, img.shape[0] // 300))
    return tint


def picture(row, out, pics):
    name = row["name"]
    f = lambda s: os.path.join(out, name + s)
    read = lambda p: cv2.imread(p, cv2.IMREAD_COLOR) if os.path.exists(p) else None
    panels = [panel(overlay(row["input"], f("_mask.png"))), panel(read(f("_volume.png"))), panel(read(f("_preview.png"))),
              panel(read(f("_silhouette.png")))]
    gap = np.full((PANEL_H, 6, 3), 255, np.uint8)
    strip = panels[0]
    for p in panels[1:]:
        strip = np.hstack([strip, gap, p])
    path = os.path.join(pics, name + ".png")
    cv2.imwrite(path, strip, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return path


def clean_error(r):
    """The error line without its `error: <input path>: ` prefix (the row names the input)."""
    e = r["error"] or f"exit {r['exit']}"
    for prefix in ("error: ", r["input"] + ": "):
        if e.startswith(prefix):
            e = e[len(prefix):]
    return "error: " + e.replace("|", "\\|")


def fmt(v, nd=2):
    return "—" if v is None else f"{v:.{nd}f}"


def verdict(ok):
    return YES if ok else NO


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "single_view"))
    ap.add_argument("--page", default=os.path.join(ROOT, "docs", "single-view.md"))
    ap.add_argument("--note", default="")
    a = ap.parse_args()
    runs = read_runs(a.out)
    info = read_info(a.out)
    page = os.path.abspath(a.page)
    pics = os.path.splitext(page)[0]
    os.makedirs(pics, exist_ok=True)
    names = {r["name"] for r in runs}
    for p in glob.glob(os.path.join(pics, "*.png")):
        if os.path.splitext(os.path.basename(p))[0] not in names:
            os.remove(p)

    rows = []
    for r in runs:
        rep = {}
        rp = os.path.join(a.out, r["name"] + "_report.json")
        if os.path.exists(rp):
            try:
                rep = json.load(open(rp))
            except ValueError:
                rep = {}
        m = rep.get("metrics", {})
        conf = (m.get("mask") or {}).get("confidence")
        pic = picture(r, a.out, pics) if r["exit"] == "0" else None
        rows.append(dict(r, confidence=conf, picture=pic, triangles=((m.get("lod") or {}).get("0") or {}).get("triangles")))

    ok = lambda r: r["exit"] == "0"
    masks = [r for r in rows if r["kind"] == "mask"]
    photos = [r for r in rows if r["kind"] == "photo"]
    sil_masks = [num(r["silhouette_iou"]) for r in masks if ok(r)]
    sil_masks = [v if v is not None else 0.0 for v in sil_masks] + [0.0 for r in masks if not ok(r)]
    shared_ref = [r for r in photos if r["reference"] and "/photos/masks/" in r["reference"]]
    own_ref = [r for r in photos if r["reference"] and "/photos/masks/" not in r["reference"]]
    miou = lambda rs: [num(r["mask_iou"]) or 0.0 for r in rs]
    walls = [num(r["wall_s"]) for r in rows if ok(r) and num(r["wall_s"]) is not None]
    failed = [r for r in rows if not ok(r)]
    unclear = [r for r in failed if not r["error"]]

    L = []
    L.append("# Single view on the dev photos and masks")
    L.append("")
    L.append("Generated by `bash bench/single_view.sh` (then `bench/single_view_page.py`); do not edit by hand. "
             "Every input runs `treerecon image INPUT -o TREE.glb` with the defaults only (summer, seed 1, 10 m). "
             "Pictures: the input with the mask over it (red, yellow outline) | the volume (sphere-traced from the camera) "
             "| the grown tree (front and three-quarter) | the tree's front silhouette (green) over the mask (blue), "
             "as `../shared/eval/silhouette_iou.py` scores it.")
    L.append("")
    L.append(f"Run {info.get('started', '?')} – {info.get('finished', '?')}, {info.get('cpu', '?')}, load average "
             f"{info.get('load_start', '?')} at the start; binary `{os.path.relpath(info.get('binary', '?'), ROOT)}`.")
    if a.note:
        L.append("")
        L.append(a.note)
    L.append("")
    L.append("## Targets")
    L.append("")
    L.append("| target | measured | met |")
    L.append("|---|---|---|")

    def stat(vals):
        return (statistics.median(vals), min(vals)) if vals else (None, None)

    for label, rs in (("shared reference masks (`photos/masks/`)", shared_ref),
                      ("references drawn here (`bench/single_view/reference_masks/`)", own_ref),
                      ("all references", shared_ref + own_ref)):
        med, worst = stat(miou(rs))
        good = med is not None and med >= MASK_IOU_MEDIAN and worst >= MASK_IOU_WORST
        L.append(f"| automatic mask vs {label}: closed-envelope IoU ≥ {MASK_IOU_MEDIAN} median, ≥ {MASK_IOU_WORST} worst "
                 f"| {len(rs)} photos: median {fmt(med, 3)}, worst {fmt(worst, 3)} | {verdict(good)} |")
    med, worst = stat(sil_masks)
    good = med is not None and med >= SIL_IOU_MEDIAN and worst >= SIL_IOU_WORST
    L.append(f"| grown tree vs its mask (`masks/`, summer, defaults): silhouette IoU ≥ {SIL_IOU_MEDIAN} median, "
             f"≥ {SIL_IOU_WORST} worst (`silhouette_iou.py`) | {len(sil_masks)} masks: median {fmt(med, 3)}, worst {fmt(worst, 3)} | {verdict(good)} |")
    sil_u = [num(r.get("silhouette_iou_union")) or 0.0 for r in masks]
    med, worst = stat(sil_u)
    good = med is not None and med >= SIL_IOU_MEDIAN and worst >= SIL_IOU_WORST
    L.append(f"| the same, every triangle filled on its own (`bench/silhouette_iou_union.py`; the yardstick's single "
             f"`cv2.fillPoly` call fills by the even-odd rule, so the front and back of a tube cancel) "
             f"| {len(sil_u)} masks: median {fmt(med, 3)}, worst {fmt(worst, 3)} | {verdict(good)} |")
    sp = [num(r["silhouette_iou"]) or 0.0 for r in photos if ok(r)]
    med, worst = stat(sp)
    L.append(f"| (informative) grown tree vs the automatic mask, photos | {len(sp)} photos: median {fmt(med, 3)}, "
             f"worst {fmt(worst, 3)} | — |")
    L.append(f"| every input gives a tree or one clear error | {len(rows) - len(failed)} trees, {len(failed)} errors "
             f"({len(unclear)} without an `error:` line) | {verdict(not unclear)} |")
    if walls:
        L.append(f"| wall time per input (whole `image` run at the input's own size; the 1024² figure is "
                 f"`bench/pipeline_bench`, see bench/RESULTS.md) | median {statistics.median(walls):.2f} s, "
                 f"max {max(walls):.2f} s | — |")
    L.append("")
    L.append("## Every input")
    L.append("")
    L.append("| input | kind | result | wall s | peak MB | mask IoU vs reference | tree silhouette IoU | union fill | mask confidence | triangles | warnings |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        link = f"[{r['name']}]({os.path.relpath(r['picture'], os.path.dirname(page))})" if r["picture"] else r["name"]
        res = "tree" if ok(r) else clean_error(r)
        kb = num(r["peak_kb"])
        L.append(f"| {link} | {r['kind']} | {res} | {fmt(num(r['wall_s']))} | {fmt(kb / 1024 if kb else None, 0)} "
                 f"| {fmt(num(r['mask_iou']), 3)} | {fmt(num(r['silhouette_iou']), 3)} | {fmt(num(r.get('silhouette_iou_union')), 3)} "
                 f"| {fmt(r['confidence'])} "
                 f"| {r['triangles'] if r['triangles'] is not None else '—'} | {(r['warnings'] or '').replace('|', chr(92) + '|')} |")
    L.append("")
    with open(page, "w") as f:
        f.write("\n".join(L))
    print(f"single_view_page: wrote {os.path.relpath(page, ROOT)} and {len([r for r in rows if r['picture']])} pictures")


if __name__ == "__main__":
    main()
