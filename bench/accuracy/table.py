#!/usr/bin/env python3
"""Aggregates `treerecon eval --report` files into the accuracy table (docs/accuracy.md).

Report names: <pipeline>__<noise>__<tree>.json; a <name>.failed file marks a run that failed.
For every pipeline and noise level: the median and the worst case over the trees of each metric.
"""
import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess

PIPELINES = {
    "image": "single view: `treerecon image MASK --mask --species S --season winter --height H` (mesh)",
    "scan": "scan: `treerecon clean` + `treerecon skeleton` (skeleton)",
    "cloud": "scan: `treerecon cloud MERGED -o T.glb --qsm T.csv` (clean, skeleton, fit; the cylinder table is evaluated)",
}
NOISE = {"none": "-", "tls": "TLS (2 mm)", "0.01": "fixed 10 mm", "kinect": "Kinect (Nguyen 2012)"}


def radius_class(acc, r_min):
    for c in acc.get("radius_classes", []):
        if abs(c["r_min_m"] - r_min) < 1e-9 and c["matched"] > 0:
            return c["mean_signed_rel"], c["mean_rel"]
    return None, None


# (column title, extractor, "higher" or "lower" is better, format)
def metrics():
    def get(path):
        def f(acc):
            v = acc
            for k in path:
                if v is None:
                    return None
                v = v.get(k) if isinstance(v, dict) else None
            return v
        return f

    def absval(f):
        return lambda acc: None if f(acc) is None else abs(f(acc))

    return [
        ("recall", get(["recall"]), "higher", "{:.2f}"),
        ("precision", get(["precision"]), "higher", "{:.2f}"),
        ("radius err >= 5 cm", lambda a: radius_class(a, 0.05)[1], "lower", "{:.0%}"),
        ("radius err 2.5-5 cm", lambda a: radius_class(a, 0.025)[1], "lower", "{:.0%}"),
        ("radius err 1-2.5 cm", lambda a: radius_class(a, 0.01)[1], "lower", "{:.0%}"),
        ("|volume err|", absval(get(["volume", "rel_error"])), "lower", "{:.0%}"),
        ("|DBH err|", absval(get(["dbh", "rel_error"])), "lower", "{:.0%}"),
        ("rec->truth median (mm)", lambda a: a["surface"]["reconstruction_to_truth_m"]["median"] * 1000, "lower", "{:.1f}"),
        ("truth->rec median (mm)", lambda a: a["surface"]["truth_to_reconstruction_m"]["median"] * 1000, "lower", "{:.1f}"),
        ("IoU", get(["silhouette_iou"]), "higher", "{:.2f}"),
    ]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("reports")
    ap.add_argument("--trees", type=int, default=10)
    ap.add_argument("--species", default="")
    ap.add_argument("--seed", default="")
    args = ap.parse_args()

    runs = {}  # (pipeline, noise) -> {"ok": [acc], "failed": [names]}
    for name in sorted(os.listdir(args.reports)):
        base, ext = os.path.splitext(name)
        parts = base.split("__")
        if len(parts) != 3 or ext not in (".json", ".failed"):
            continue
        pipeline, noise, tree = parts[0], parts[1], parts[2].split(".")[0]
        r = runs.setdefault((pipeline, noise), {"ok": {}, "failed": set()})
        if ext == ".failed":
            r["failed"].add(tree)
        else:
            with open(os.path.join(args.reports, name)) as f:
                r["ok"][tree] = json.load(f)["metrics"]["accuracy"]

    cols = metrics()
    today = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    except OSError:
        rev = "?"
    print("# Accuracy of treerecon on synthetic ground truth")
    print()
    print(f"Measured {today} (commit {rev}) by `bench/accuracy/run.sh` on {platform.machine()}, "
          f"{os.cpu_count()} cores. Regenerate: build the release preset, then `bench/accuracy/run.sh`.")
    print()
    print(f"Data: `treerecon synth --species {args.species} --count {args.trees} --seed {args.seed} --noise N` "
          "(bare trees 4-7 m, 12 growth cycles, 4 scan views of 320 x 320 rays on a ring, ground square), "
          "the same trees at every noise level. Metrics are from `treerecon eval` (docs/synth.md): "
          "radius errors are mean relative |r_rec - r_true| / r_true over the truth axis samples of each "
          "radius class that a reconstructed axis matched within 5 cm; recall and precision are shares of "
          "the length (recall over axes >= 1 cm); surface distances are medians over area samples 1 cm apart, bark only. "
          "Each cell is `median / worst` over the trees; worst = largest error or smallest score. "
          "`-` = not measurable for that output (a mesh has no skeleton) or no run succeeded.")
    print()
    print("| pipeline | noise | ok / trees | " + " | ".join(c[0] for c in cols) + " |")
    print("|---|---|---|" + "---|" * len(cols))
    order = {"image": 0, "scan": 1, "cloud": 2}
    norder = {"none": 0, "tls": 1, "0.01": 2, "kinect": 3}
    for (pipeline, noise) in sorted(runs, key=lambda k: (order.get(k[0], 9), norder.get(k[1], 9))):
        r = runs[(pipeline, noise)]
        accs = list(r["ok"].values())
        total = len(set(r["ok"]) | r["failed"])
        cells = []
        for title, f, better, fmt in cols:
            vals = []
            for a in accs:
                try:
                    v = f(a)
                except (KeyError, TypeError):
                    v = None
                if v is not None:
                    vals.append(v)
            if not vals:
                cells.append("-")
                continue
            med = statistics.median(vals)
            worst = min(vals) if better == "higher" else max(vals)
            cells.append(fmt.format(med) + " / " + fmt.format(worst))
        print(f"| {pipeline} | {NOISE.get(noise, noise)} | {len(accs)} / {total} | " + " | ".join(cells) + " |")
    print()
    print("Pipelines:")
    print()
    for k in sorted({p for p, _ in runs}, key=lambda p: order.get(p, 9)):
        print(f"- `{k}`: {PIPELINES.get(k, k)}")
    failed = [(p, n, t) for (p, n), r in runs.items() for t in sorted(r["failed"])]
    if failed:
        print()
        print("Failed runs (no reconstruction to evaluate; counted in `ok / trees`):")
        print()
        for p, n, t in failed:
            with open(os.path.join(args.reports, f"{p}__{n}__{t}.failed")) as fh:
                msg = " ".join(fh.read().split())[:200]
            print(f"- {p}, {NOISE.get(n, n)}, {t}: {msg}")


if __name__ == "__main__":
    main()
