#!/bin/bash
# Automatic mask accuracy: runs `treerecon-full image` on every dev photo that has a reference mask
# (the shared ones in $DATA/photos/masks and ours in bench/single_view/reference_masks), scores the
# cleaned mask with the envelope IoU of /work/shared/eval/mask_iou.py, and prints per photo the IoU,
# the mask confidence and the mask stage time, then the median and worst of each set.
# usage: bench/mask_accuracy.sh [OUT_DIR]     (env: DATA=/work/shared/data, BIN=build/release/apps/treerecon/treerecon-full)
set -u
cd "$(dirname "$0")/.."
DATA=${DATA:-/work/shared/data}
BIN=${BIN:-build/release/apps/treerecon/treerecon-full}
EVAL=${EVAL:-/work/shared/eval/mask_iou.py}
OUT=${1:-/tmp/mask_accuracy}
mkdir -p "$OUT"
[ -x "$BIN" ] || { echo "build first: cmake --build --preset release --target treerecon-full" >&2; exit 1; }

score() {  # set name photo reference
  local set=$1 name=$2 photo=$3 ref=$4 iou conf secs
  rm -f "$OUT/$name.png" "$OUT/$name.json"
  if "$BIN" image "$photo" -o "$OUT/$name.glb" --mask-out "$OUT/$name.png" --report "$OUT/$name.json" --quiet 2> "$OUT/$name.err"; then
    iou=$(/usr/bin/python3 "$EVAL" "$OUT/$name.png" "$ref")
  else
    iou=0.000
  fi
  read -r conf secs < <(/usr/bin/python3 - "$OUT/$name.json" <<'PY'
import json, sys
try:
    d = json.load(open(sys.argv[1]))
    c = d["metrics"].get("mask", {}).get("confidence", float("nan"))
    t = sum(s["seconds"] for s in d["stages"] if s["name"] == "mask")
    print(f"{c:.2f} {t:.3f}")
except Exception:
    print("- -")
PY
)
  printf "%-8s %-28s %6s %6s %7s  %s\n" "$set" "$name" "$iou" "$conf" "$secs" "$(head -c 100 "$OUT/$name.err" | tr '\n' ' ')"
  echo "$set $iou" >> "$OUT/ious.txt"
}

rm -f "$OUT/ious.txt"
printf "%-8s %-28s %6s %6s %7s  %s\n" set photo iou conf mask_s message
for ref in "$DATA"/photos/masks/*.png; do
  name=$(basename "$ref" .png)
  photo=$(ls "$DATA/photos/$name".* 2>/dev/null | head -1)
  [ -n "$photo" ] && score shared "$name" "$photo" "$ref"
done
for ref in bench/single_view/reference_masks/*.png; do
  name=$(basename "$ref" .png)
  case $name in *_overlay) continue ;; esac
  photo=$(ls "$DATA/photos/$name".* 2>/dev/null | head -1)
  [ -n "$photo" ] && score ours "$name" "$photo" "$ref"
done
/usr/bin/python3 - "$OUT/ious.txt" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for s in ("shared", "ours", "all"):
    v = [float(i) for k, i in rows if s == "all" or k == s]
    if v:
        print(f"{s:8s} n={len(v):2d}  median {statistics.median(v):.3f}  worst {min(v):.3f}")
PY
