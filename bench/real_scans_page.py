#!/usr/bin/python3
"""docs/real-scans.md and docs/real-scans/NAME.png from a bench/real_scans.sh run.

usage: real_scans_page.py [--out out/real_scans] [--page docs/real-scans.md]
                          [--clouds ../shared/data/clouds] [--baseline ../shared/baselines/adtree.md] [--note TEXT]

Reads OUT/runs.tsv and OUT/run_info.txt (written by bench/real_scans.sh), OUT/NAME_report.json,
OUT/NAME_meshdist.json and OUT/NAME.obj; clouds are read with ../shared/eval/meshio_eval.py.
Only the clouds of the last run (runs.tsv) get a row with figures and a picture; pictures of
clouds that are not in that run are deleted so the folder matches the page.
Debian's /usr/bin/python3 with python3-numpy and python3-opencv.
"""
import argparse
import csv
import datetime
import glob
import json
import math
import os
import re
import subprocess
import sys

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(ROOT, "..", "shared")
CLOUD_EXTS = (".xyz", ".las", ".asc", ".txt", ".ply")

# Targets (issue wording): ours against AdTree's figure on the same cloud.
TIME_FACTOR = 0.2
MEMORY_FACTOR = 0.25
RESIDUAL_RATIO = 1.5
RELIABLE_KEPT_SHARE = 0.7  # issue #15: reliable circles that keep their measured radius (within 10 %)
OFF_POINTS_SHARE = 0.02  # the fitted skeleton's length off the points (#15 skeleton target)
YES, NO = "✓", "✗"


def sh(*cmd):
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return ""


# ---------------------------------------------------------------- inputs

def read_runs(out):
    path = os.path.join(out, "runs.tsv")
    if not os.path.exists(path):
        sys.exit(f"real_scans_page: {path} not found: run bench/real_scans.sh first")
    with open(path, newline="") as f:
        return list(csv.DictReader(f, delimiter="\t", quoting=csv.QUOTE_NONE))


def read_info(out):
    info = {}
    path = os.path.join(out, "run_info.txt")
    if os.path.exists(path):
        for line in open(path):
            if "\t" in line:
                k, v = line.rstrip("\n").split("\t", 1)
                info[k] = v
    return info


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def num(s):
    try:
        v = float(s)
        return v if math.isfinite(v) else None
    except (TypeError, ValueError):
        return None


def parse_baseline(path):
    """AdTree's table: {cloud: {wall, mb, mean_cm, within2, area5}} by header names, not positions."""
    rows = {}
    if not os.path.exists(path):
        return rows
    header = None
    want = {"points": "points", "wall": "adtree wall", "mb": "adtree peak", "mean_cm": "adtree mean",
            "within2": "adtree points within", "area5": "adtree model area"}
    for line in open(path, encoding="utf-8"):
        line = line.strip()
        if not line.startswith("|"):
            header = None if not line else header
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if all(re.fullmatch(r":?-+:?", c) for c in cells if c):
            continue
        if cells and cells[0].lower() == "cloud":
            header = [c.lower() for c in cells]
            continue
        if header is None:
            continue
        cols = {}
        for key, prefix in want.items():
            for i, h in enumerate(header):
                if h.startswith(prefix):
                    cols[key] = i
                    break
        entry = {k: num(cells[i]) if i < len(cells) else None for k, i in cols.items()}
        name = cells[0]
        for ext in CLOUD_EXTS:
            if name.endswith(ext):
                name = name[: -len(ext)]
        rows[name] = entry
    return rows


def build_type(binary):
    """CMAKE_BUILD_TYPE from the nearest CMakeCache.txt above the binary ('' when not found)."""
    d = os.path.dirname(os.path.abspath(binary))
    for _ in range(6):
        cache = os.path.join(d, "CMakeCache.txt")
        if os.path.exists(cache):
            for line in open(cache, errors="replace"):
                if line.startswith("CMAKE_BUILD_TYPE:"):
                    return line.split("=", 1)[1].strip()
            return ""
        d = os.path.dirname(d)
    return ""


def machine():
    lscpu = sh("lscpu")
    model = next((l.split(":", 1)[1].strip() for l in lscpu.splitlines() if l.startswith("Model name")), "?")
    arch = next((l.split(":", 1)[1].strip() for l in lscpu.splitlines() if l.startswith("Architecture")), "?")
    mem = sh("free", "-g")
    total = next((l.split()[1] for l in mem.splitlines() if l.startswith("Mem:")), "?")
    osname = "?"
    if os.path.exists("/etc/os-release"):
        for l in open("/etc/os-release"):
            if l.startswith("PRETTY_NAME="):
                osname = l.split("=", 1)[1].strip().strip('"')
    return f"{sh('nproc')} cores ({arch}, {model}), {total} GiB RAM, {osname}"


def get(d, path, default=None):
    for k in path.split("/"):
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


# ---------------------------------------------------------------- pictures

def up_axis(points, report):
    """2 (Z) unless the report says the cloud was read Y-up, or the points say so.

    Report: any metric whose key ends in up / up_axis with the value y/Y/"y-up". Points: a tree's
    lowest tenth (the trunk) is narrow across; Y is taken as up only when that is much clearer
    along Y than along Z (trunk narrowness along Y < 0.15 and < half of Z's). Z is the default; on
    the shared clouds this picks Y for ryu_peach only (the largest extent would not: the peach is
    widest along X, pytlidar_tree2 longest along Y).
    """
    def walk(d, prefix=""):
        if isinstance(d, dict):
            for k, v in d.items():
                yield from walk(v, prefix + "/" + k)
        else:
            yield prefix, d

    for k, v in walk((report or {}).get("metrics", {})):
        last = k.rsplit("/", 1)[-1].lower()
        if last in ("up", "up_axis", "input_up", "frame") and isinstance(v, str):
            s = v.lower()
            if s in ("y", "+y", "y-up", "y_up") or s.startswith("y-up") or s.startswith("y up"):
                return 1, "read Y-up (report)"
            if s in ("z", "+z", "z-up", "z_up") or s.startswith("z-up") or s.startswith("z up"):
                return 2, "Z up (report)"

    def narrow(ax):
        h = [i for i in range(3) if i != ax]
        v = points[:, ax]
        lo, hi = np.percentile(v, [0.5, 99.5])
        base = points[v < lo + 0.1 * (hi - lo)][:, h]
        if len(base) < 10:
            return 1.0

        def width(q):
            e = np.percentile(q, 95, axis=0) - np.percentile(q, 5, axis=0)
            return math.sqrt(max(float(np.prod(e)), 1e-12))
        return width(base) / width(points[:, h])

    ny, nz = narrow(1), narrow(2)
    if ny < 0.15 and ny < 0.5 * nz:
        return 1, "Y up (trunk found at low Y)"
    return 2, "Z up"


def nice_step(x):
    e = 10 ** math.floor(math.log10(x))
    for m in (1, 2, 5, 10):
        if m * e >= x:
            return m * e
    return 10 * e


def put(img, text, org, scale=0.5, colour=(30, 30, 30), thick=1):
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thick + 2, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv2.LINE_AA)


def draw_picture(path, name, points, V, F, up, up_note, caption, metres=True, size=(900, 600)):
    """Two orthographic panels, front (looking along +depth, right = first axis) and side; same scale."""
    W, H = size
    pw = W // 2
    if up == 2:
        views = [("front (X right, Z up)", 0, 2), ("side (Y right, Z up)", 1, 2)]
    else:
        views = [("front (X right, Y up)", 0, 1), ("side (Z right, Y up)", 2, 1)]
    if up_note != "Z up":
        views[1] = (views[1][0][:-1] + ": " + up_note.split(" ", 2)[-1].strip("()") + ")", views[1][1], views[1][2])
    # Frame: the points' extent (0.2-99.8 %), widened a little; model parts far outside are cut.
    lo = np.percentile(points, 0.2, axis=0)
    hi = np.percentile(points, 99.8, axis=0)
    pad = 0.04 * (hi - lo).max()
    lo, hi = lo - pad, hi + pad
    top_margin, bottom_margin, side_margin = 46, 40, 14
    avail_w, avail_h = pw - 2 * side_margin, H - top_margin - bottom_margin
    scale = min(min(avail_w / max(hi[a] - lo[a], 1e-9), avail_h / max(hi[b] - lo[b], 1e-9)) for _, a, b in views)
    img = np.full((H, W, 3), 255, np.uint8)
    model_colour = np.array([40, 120, 235], np.float32)   # BGR orange
    MODEL_ALPHA, OUTLINE = 0.5, (20, 70, 150)
    for i, (label, a, b) in enumerate(views):
        x0 = i * pw + side_margin + (avail_w - (hi[a] - lo[a]) * scale) / 2
        y0 = top_margin + avail_h - (avail_h - (hi[b] - lo[b]) * scale) / 2  # ground line

        def px(P):
            return np.column_stack([x0 + (P[:, a] - lo[a]) * scale, y0 - (P[:, b] - lo[b]) * scale])

        panel = img[:, i * pw:(i + 1) * pw]
        # Points: darker where more points fall on a pixel.
        q = np.round(px(points)).astype(np.int64)
        q[:, 0] -= i * pw
        ok = (q[:, 0] >= 0) & (q[:, 0] < pw) & (q[:, 1] >= 0) & (q[:, 1] < H)
        count = np.zeros((H, pw), np.int32)
        np.add.at(count, (q[ok, 1], q[ok, 0]), 1)
        dot = 1 if len(points) > 30000 else 2 if len(points) > 3000 else 3   # sparse clouds: bigger dots
        if dot > 1:
            count = cv2.boxFilter(count.astype(np.float32), -1, (dot, dot), normalize=False).round().astype(np.int32)
        # Model first: every triangle filled into one coverage mask, blended over white, outlined
        # after the points; then the points over it, so they show inside the model as well.
        if len(F):
            T = px(V)[F]                                      # (n, 3, 2)
            T[:, :, 0] -= i * pw
            keep = ((T[:, :, 0].max(1) >= 0) & (T[:, :, 0].min(1) < pw) &
                    (T[:, :, 1].max(1) >= 0) & (T[:, :, 1].min(1) < H))
            T = np.round(T[keep] * 4).astype(np.int32)         # 2 fractional bits
            mask = np.zeros((H, pw), np.uint8)
            # One call per triangle: fillPoly with many polygons fills by parity, so overlaps would cancel.
            for t in T:
                cv2.fillConvexPoly(mask, t, 255, cv2.LINE_8, 2)
            m = mask > 0
            blend = panel[m].astype(np.float32) * (1 - MODEL_ALPHA) + model_colour * MODEL_ALPHA
            panel[m] = blend.astype(np.uint8)
        else:
            mask = None
        # Points: a dark dot, more opaque where more points fall on one pixel.
        alpha = np.where(count > 0, np.clip(0.5 + 0.15 * (count - 1), 0, 0.9), 0.0)[:, :, None]
        panel[:] = (panel.astype(np.float32) * (1 - alpha) + 35.0 * alpha).astype(np.uint8)
        if mask is not None:
            contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(panel, contours, -1, OUTLINE, 1, cv2.LINE_AA)
        put(panel, label, (side_margin, top_margin - 10), 0.45, (60, 60, 60))
        if i == 1:
            cv2.line(panel, (0, top_margin - 4), (0, H - 8), (200, 200, 200), 1)
    # Title, scale bar, legend.
    put(img, name, (side_margin, 20), 0.6, (0, 0, 0), 1)
    (tw, _), _ = cv2.getTextSize(name, cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
    put(img, caption, (side_margin + tw + 12, 20), 0.42, (60, 60, 60))
    step = nice_step(0.18 * pw / scale)
    bar = int(round(step * scale))
    yb = H - 16
    cv2.line(img, (side_margin, yb), (side_margin + bar, yb), (0, 0, 0), 2)
    for x in (side_margin, side_margin + bar):
        cv2.line(img, (x, yb - 5), (x, yb + 5), (0, 0, 0), 2)
    label = f"{step:g} m" if metres else f"{step:g} (cloud units)"
    put(img, label, (side_margin + bar + 8, yb + 5), 0.45, (0, 0, 0))
    lx = pw + side_margin
    cv2.rectangle(img, (lx, yb - 6), (lx + 12, yb + 6), (90, 90, 90), -1)
    put(img, "points", (lx + 18, yb + 5), 0.42)
    cv2.rectangle(img, (lx + 90, yb - 6), (lx + 102, yb + 6),
                  tuple(int(c) for c in model_colour * MODEL_ALPHA + 255 * (1 - MODEL_ALPHA)), -1)
    cv2.rectangle(img, (lx + 90, yb - 6), (lx + 102, yb + 6), OUTLINE, 1)
    put(img, "model (treerecon cloud, defaults)", (lx + 108, yb + 5), 0.42)
    return write_small_png(path, img)


def write_small_png(path, img, limit=150_000):
    """PNG, compression 9; coarser colour levels until it fits the size limit."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    for levels in (0, 32, 16, 8):   # colour values per channel (0: all 256); white stays white
        step = 255.0 / (levels - 1) if levels else 1.0
        q = img if levels == 0 else (np.round(img / step) * step).clip(0, 255).astype(np.uint8)
        ok, buf = cv2.imencode(".png", q, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        if ok and (len(buf) <= limit or levels == 8):
            with open(path, "wb") as f:
                f.write(buf.tobytes())
            return len(buf)
    return 0


# ---------------------------------------------------------------- page

def fmt(v, digits=2, none="—"):
    return none if v is None else f"{v:.{digits}f}"


def verdict(ok):
    return "" if ok is None else (YES if ok else NO)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "real_scans"))
    ap.add_argument("--page", default="docs/real-scans.md")
    ap.add_argument("--clouds", default=os.path.join(SHARED, "data", "clouds"))
    ap.add_argument("--baseline", default=os.path.join(SHARED, "baselines", "adtree.md"))
    ap.add_argument("--note", default="")
    a = ap.parse_args()
    page = a.page if os.path.isabs(a.page) else os.path.join(ROOT, a.page)
    pic_dir = os.path.splitext(page)[0]
    pic_rel = os.path.basename(pic_dir)

    sys.path.insert(0, os.path.join(SHARED, "eval"))
    from meshio_eval import read_cloud, read_mesh  # noqa: E402

    runs = read_runs(a.out)
    info = read_info(a.out)
    base = parse_baseline(a.baseline)
    all_clouds = sorted(os.path.splitext(os.path.basename(f))[0] for f in glob.glob(os.path.join(a.clouds, "*"))
                        if f.lower().endswith(CLOUD_EXTS))
    total = len(all_clouds) or int(info.get("clouds_total", 0) or 0)
    binary = info.get("binary", "?")
    btype = build_type(binary) if binary != "?" else ""
    commit = sh("git", "-C", ROOT, "rev-parse", "--short", "HEAD") or "?"
    dirty = sh("git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no")
    by_name = {r["name"]: r for r in runs}

    rows = []
    for r in sorted(runs, key=lambda r: r["name"]):
        name = r["name"]
        rep = read_json(os.path.join(a.out, f"{name}_report.json"))
        md = read_json(os.path.join(a.out, f"{name}_meshdist.json"))
        ok = r["exit"] == "0"
        d = {"name": name, "run": r, "ok": ok, "rep": rep, "md": md, "base": base.get(name)}
        d["wall"] = num(r["wall_s"]) if ok else None
        d["mb"] = num(r["peak_kb"]) / 1024 if ok and num(r["peak_kb"]) is not None else None
        d["mean_cm"] = md.get("cloud_to_mesh_mean_cm") if md else None
        d["within2"] = md.get("points_within_2cm") if md else None
        d["area5"] = md.get("mesh_area_beyond_5cm") if md else None
        b = d["base"] or {}
        # Per-target verdicts: None where there is nothing to compare (no AdTree row).
        def cmp(ours, theirs, better):
            if not b or theirs is None:
                return None
            if ours is None:
                return False
            return better(ours, theirs)
        d["v_mean"] = cmp(d["mean_cm"], b.get("mean_cm"), lambda o, t: o <= t)
        d["v_within"] = cmp(d["within2"], b.get("within2"), lambda o, t: o >= t)
        d["v_area"] = cmp(d["area5"], b.get("area5"), lambda o, t: o <= t)
        d["v_time"] = cmp(d["wall"], b.get("wall"), lambda o, t: o <= TIME_FACTOR * t)
        d["v_mem"] = cmp(d["mb"], b.get("mb"), lambda o, t: o <= MEMORY_FACTOR * t)
        dm = get(rep, "metrics/fit/residual/slice/direct/median")
        sm = get(rep, "metrics/fit/residual/slice/swept/median")
        d["res_direct"], d["res_swept"] = dm, sm
        d["res_ratio"] = sm / dm if dm and sm is not None and dm > 0 else None
        d["v_ratio"] = None if not ok else (d["res_ratio"] is not None and d["res_ratio"] <= RESIDUAL_RATIO)
        d["reliable"] = get(rep, "metrics/fit/reliable")
        d["reliable_kept"] = get(rep, "metrics/fit/reliable_kept")
        # No reliable circle at all: the share is undefined, counted as not met.
        d["v_reliable"] = None if not ok else (bool(d["reliable"]) and d["reliable_kept"] is not None and
                                               d["reliable_kept"] >= RELIABLE_KEPT_SHARE * d["reliable"])
        d["off"] = get(rep, "metrics/fit/skeleton_off_points_share")
        d["cover"] = get(rep, "metrics/fit/skeleton_point_coverage")
        d["v_off"] = None if not ok else (d["off"] is not None and d["off"] <= OFF_POINTS_SHARE)
        rows.append(d)

    # Pictures (only this run's clouds; stale ones removed).
    os.makedirs(pic_dir, exist_ok=True)
    names_run = {d["name"] for d in rows}
    for f in glob.glob(os.path.join(pic_dir, "*.png")):
        if os.path.splitext(os.path.basename(f))[0] not in names_run:
            os.remove(f)
    for d in rows:
        d["png"] = None
        obj = os.path.join(a.out, d["name"] + ".obj")
        cloud = d["run"]["cloud"]
        if not (d["ok"] and os.path.exists(obj) and os.path.exists(cloud)):
            continue
        pts = read_cloud(cloud)
        V, F = read_mesh(obj)
        up, note = up_axis(pts, d["rep"])
        d["up"] = note
        cap = (f"{len(pts):,} points, {len(F):,} triangles; mean point->model {fmt(d['mean_cm'], 1)} cm, "
               f"{fmt(None if d['within2'] is None else 100 * d['within2'], 0)} % within 2 cm")
        out_png = os.path.join(pic_dir, d["name"] + ".png")
        # treerecon takes coordinates as metres; when it warned that they may not be, say "cloud units".
        metres = get(d["rep"], "metrics/units/warning") is None
        nbytes = draw_picture(out_png, d["name"], pts, V, F, up, note, cap, metres)
        d["png"] = f"{pic_rel}/{d['name']}.png"
        print(f"real_scans_page: {out_png} ({nbytes // 1024} KB, {note})")

    # ------------------------------------------------------------ the page
    L = []
    L.append("# `treerecon cloud` on the shared real scans, beside AdTree")
    L.append("")
    L.append("Generated by `bench/real_scans.sh` (`bench/real_scans_page.py`); do not edit by hand: rerun "
             "`bash bench/real_scans.sh [TREERECON_BINARY]`.")
    L.append("")
    dev = btype.lower() not in ("release", "relwithdebinfo", "minsizerel")
    if dev or len(rows) < total or a.note:
        L.append("> **Development run" + (f" with a {btype or 'non-release'} binary" if dev else "") +
                 (f", {len(rows)} of {total} clouds" if len(rows) < total else "") +
                 ": these numbers are not the project's figures and will be replaced by a full run with a release "
                 "binary.** " + (f"Times and memory of a {btype or 'non-release'} build are several times a release "
                                 "build's, so the time and memory verdicts below say nothing about the release. "
                                 if dev else "") + (a.note or ""))
        L.append("")
    L.append(f"- Machine: {machine()}; load average {info.get('load_start', '?')} at the start, "
             f"{info.get('load_end', '?')} at the end (other work was running when it is above ~2).")
    L.append(f"- Date: {info.get('started', '?')} – {info.get('finished', '?')}; page written "
             f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC.")
    L.append(f"- Commit: `{commit}`{' (with uncommitted changes)' if dirty else ''}; binary `{binary}`"
             f"{f' (CMAKE_BUILD_TYPE {btype})' if btype else ''}.")
    L.append("- Command, the same defaults for every cloud: `treerecon cloud CLOUD -o NAME.obj --qsm NAME.csv --quiet`; "
             "wall time and peak RSS from `/usr/bin/time -f '%e %M'` (one run, without `--report`); then one more run "
             "with `--report NAME_report.json` for the second table.")
    L.append("- Fidelity from the outside: `../shared/eval/meshdist.py CLOUD NAME.obj --json` — mean distance from every "
             "point to the model (cm), share of points within 2 cm of it, share of the model's area farther than 5 cm "
             "from every point (invented surface).")
    L.append("- AdTree: `../shared/baselines/adtree.md` (AdTree @c140430, release, the same kind of machine, its own "
             "measurements); — where it has no row.")
    L.append("")
    L.append("## Against AdTree")
    L.append("")
    L.append("Each cell: ours / AdTree, then the target's verdict. Targets: time ≤ "
             f"{TIME_FACTOR:g} × AdTree's, peak memory ≤ {MEMORY_FACTOR:g} × AdTree's, mean point→model ≤ AdTree's, "
             "points within 2 cm ≥ AdTree's, model area > 5 cm ≤ AdTree's.")
    L.append("")
    L.append("| cloud | points | wall s | peak MB | mean point→model cm | points within 2 cm | model area > 5 cm | picture |")
    L.append("|---|---|---|---|---|---|---|---|")

    def cell(ours, theirs, v, digits):
        return f"{fmt(ours, digits)} / {fmt(theirs, digits)} {verdict(v)}".strip()

    for name in all_clouds or [d["name"] for d in rows]:
        d = next((x for x in rows if x["name"] == name), None)
        if d is None:
            L.append(f"| {name} | | not run | | | | | |")
            continue
        b = d["base"] or {}
        pts = (d["md"] or {}).get("points") or get(d["rep"], "metrics/points/in") or b.get("points")
        if pts is None and os.path.exists(d["run"]["cloud"]):
            pts = len(read_cloud(d["run"]["cloud"]))
        pts = int(pts) if pts is not None else None
        if not d["ok"]:
            err = d["run"]["error"].replace("|", "\\|") or "no error line"
            L.append(f"| {name} | {pts or ''} | **failed** (exit {d['run']['exit']}): `{err}` | | | | | |")
            continue
        mdnote = "" if d["md"] else f" (meshdist failed: {d['run'].get('meshdist_error', '')})"
        pic = f"[png]({d['png']})" if d["png"] else ""
        L.append(f"| {name} | {pts if pts is not None else ''} | {cell(d['wall'], b.get('wall'), d['v_time'], 2)} | "
                 f"{cell(d['mb'], b.get('mb'), d['v_mem'], 0)} | {cell(d['mean_cm'], b.get('mean_cm'), d['v_mean'], 2)}{mdnote} | "
                 f"{cell(d['within2'], b.get('within2'), d['v_within'], 3)} | {cell(d['area5'], b.get('area5'), d['v_area'], 3)} | {pic} |")
    L.append("")
    nobase = [d["name"] for d in rows if not d["base"]]
    L.append(f"Counts, over the {total} shared clouds ({len(rows)} run" +
             (f"; {', '.join(nobase)} without an AdTree row, counted as not met" if nobase else "") +
             (f"; {sum(not d['ok'] for d in rows)} failed" if any(not d["ok"] for d in rows) else "") + "):")
    L.append("")
    for key, label in (("v_time", f"time ≤ {TIME_FACTOR:g} × AdTree"), ("v_mem", f"memory ≤ {MEMORY_FACTOR:g} × AdTree"),
                       ("v_mean", "mean point→model ≤ AdTree"), ("v_within", "points within 2 cm ≥ AdTree"),
                       ("v_area", "model area > 5 cm ≤ AdTree"),
                       ("v_ratio", f"median slice residual swept / direct ≤ {RESIDUAL_RATIO:g}"),
                       ("v_reliable", f"reliable circles keeping their radius (within 10 %) ≥ {100 * RELIABLE_KEPT_SHARE:g} % (none: not met)"),
                       ("v_off", f"fitted skeleton length off the points ≤ {100 * OFF_POINTS_SHARE:g} %")):
        n = sum(1 for d in rows if d[key])
        L.append(f"- {label}: targets met on {n} of {total} clouds")
    L.append("")

    L.append("## The fit, from `--report`")
    L.append("")
    L.append("Cross-sections: `fit/sampled` of `fit/nodes` skeleton nodes were cut; kept = `fit/kept` / `fit/sampled` (`fit/kept`: consistent cross-sections whose final radius is within 5 % of "
             "their own circle's, not the same count as the verdict `kept`). "
             "Verdicts: `fit/verdict/*` (non-zero ones). Residuals: median per-slice |r_i − r_p| in mm, direct "
             f"(the slice's inliers against the circle fitted to them) and swept (against the swept cylinder: its axis and radius); target ratio ≤ {RESIDUAL_RATIO:g}. "
             f"Reliable kept: `fit/reliable_kept` / `fit/reliable` (cross-sections with a reliable circle whose swept radius is within 10 % of it); target ≥ {100 * RELIABLE_KEPT_SHARE:g} %. "
             "Volume, height and DBH: `qsm/*`. Skeleton support (`fit/skeleton_off_points_share`, "
             "`fit/skeleton_point_coverage`, skeleton/compare.h): share of the fitted skeleton's length farther than "
             "max(5 cm, 2 × its swept radius) from every cleaned point (an edge across empty space; target ≤ "
             f"{100 * OFF_POINTS_SHARE:g} %), and share of the cleaned points within that distance of it.")
    L.append("")
    L.append("| cloud | nodes | sampled | kept | verdicts | slice residual direct / swept mm | ratio | reliable kept | volume m³ | height m | DBH cm | cylinders | skeleton off points | point coverage |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for d in rows:
        m = (d["rep"] or {}).get("metrics")
        if not m:
            why = "failed" if not d["ok"] else "no report"
            L.append(f"| {d['name']} | {why} | | | | | | | | | | | | |")
            continue
        sampled, kept, nodes = get(m, "fit/sampled"), get(m, "fit/kept"), get(m, "fit/nodes")
        share = f"{kept} ({100 * kept / sampled:.1f} %)" if sampled else f"{kept}"
        verd = get(m, "fit/verdict", {}) or {}
        vtxt = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in verd.items() if v)
        dm, sm = d["res_direct"], d["res_swept"]
        res = f"{fmt(None if dm is None else dm * 1000, 1)} / {fmt(None if sm is None else sm * 1000, 1)}"
        ratio = f"{fmt(d['res_ratio'], 2)} {verdict(d['v_ratio'])}"
        rel, relk = d["reliable"], d["reliable_kept"]
        rk = (f"{relk} / {rel} ({100 * relk / rel:.0f} %) {verdict(d['v_reliable'])}" if rel else f"0 / 0 {verdict(d['v_reliable'])}") if rel is not None else "—"
        dbh = get(m, "qsm/dbh_m")
        L.append(f"| {d['name']} | {nodes} | {sampled} | {share} | {vtxt} | {res} | {ratio} | {rk} | "
                 f"{fmt(get(m, 'qsm/total_volume_m3'), 3)} | {fmt(get(m, 'qsm/height_m'), 2)} | "
                 f"{fmt(None if dbh is None else dbh * 100, 1)} | {get(m, 'qsm/cylinders', '')} | "
                 f"{fmt(None if d['off'] is None else 100 * d['off'], 1)} % {verdict(d['v_off'])} | "
                 f"{fmt(None if d['cover'] is None else 100 * d['cover'], 1)} % |")
    L.append("")

    L.append("## Where the time goes")
    L.append("")
    # Top-level stages; a group reported only by its parts (skeleton/prepare, skeleton/graph, ...)
    # gets the sum of its parts.
    def top_stages(rep):
        st = (rep or {}).get("stages", [])
        tops = {s["name"] for s in st if "/" not in s["name"]}
        out = {}
        for s in st:
            head = s["name"].split("/", 1)[0]
            if s["name"] == head or head not in tops:
                out[head] = out.get(head, 0.0) + s["seconds"]
        return out
    stage_names = []
    for d in rows:
        for n in top_stages(d["rep"]):
            if n not in stage_names:
                stage_names.append(n)
    L.append("Stage seconds from the `--report` run (not the timed run: `--report` adds the `eval` stage, the "
             "program's own point/surface distances); `skeleton` = the sum of its parts; CPU = user + system of the timed run; "
             "load = 1-minute load average when the timed run started.")
    L.append("")
    L.append("| cloud | " + " | ".join(stage_names) + " | report total s | timed wall s | CPU s | load |")
    L.append("|---|" + "---|" * (len(stage_names) + 4))
    for d in rows:
        st = top_stages(d["rep"])
        cpu = None
        if d["ok"] and num(d["run"]["user_s"]) is not None:
            cpu = num(d["run"]["user_s"]) + (num(d["run"]["sys_s"]) or 0)
        L.append(f"| {d['name']} | " + " | ".join(fmt(st.get(n), 3) for n in stage_names) +
                 f" | {fmt((d['rep'] or {}).get('total_seconds'), 2)} | {fmt(d['wall'], 2)} | {fmt(cpu, 2)} | {d['run']['load1']} |")
    L.append("")

    L.append("## Pictures")
    L.append("")
    L.append("Two orthographic views of each cloud at one scale: front (seen from −Y, X to the right; for a Y-up cloud "
             "seen from +Z) and side (seen from +X, Y to the right; for a Y-up cloud seen from −X, Z to the right). "
             "Points grey, darker where several fall on a pixel; the model's triangles filled "
             "in semi-transparent orange with a brown outline, so points inside the model stay visible. Up is Z, "
             "unless the report says the cloud was read Y-up, or the points show a narrow trunk at low Y and not at "
             "low Z (on the shared clouds: ryu_peach only, which is Y up in normalised units). The largest extent is "
             "not used as up: ryu_peach is widest along X and pytlidar_tree2 longest along Y. Frame: 0.2–99.8 % of "
             "the points; model parts beyond it are cut.")
    L.append("")
    for d in rows:
        if d["png"]:
            L.append(f"### {d['name']}")
            L.append("")
            L.append(f"![{d['name']}: points and model, front and side]({d['png']})")
            L.append("")
    os.makedirs(os.path.dirname(page), exist_ok=True)
    with open(page, "w", encoding="utf-8") as f:
        f.write("\n".join(L).rstrip() + "\n")
    print(f"real_scans_page: wrote {page}")


if __name__ == "__main__":
    main()
