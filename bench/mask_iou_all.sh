#!/bin/bash
# Silhouette IoU and wall time of `treerecon-full image MASK -o X.obj` (defaults) for every mask in
# a folder: bench/mask_iou_all.sh [MASK_DIR] [OUT_DIR] [extra image options...]
set -u
dir=${1:-/work/shared/data/masks}
out=${2:-out/mask_iou}
shift 2 2>/dev/null
bin=${BIN:-build/release/apps/treerecon/treerecon-full}
mkdir -p "$out"
ious=(); unions=()
printf "%-20s %7s %7s %6s %s\n" mask iou union secs "trunk_px covered/inside(report)"
for m in "$dir"/*.png; do
  name=$(basename "$m" .png)
  start=$(date +%s.%N)
  if "$bin" image "$m" -o "$out/$name.obj" --quiet --report "$out/$name.json" "$@" 2>"$out/$name.err"; then
    end=$(date +%s.%N)
    iou=$(/usr/bin/python3 /work/shared/eval/silhouette_iou.py "$m" "$out/$name.obj" --json ${SAVE:+--save "$out/$name.png"} |
          /usr/bin/python3 -c 'import json,sys; print("%.4f" % json.load(sys.stdin)["iou"])')
    uni=$(/usr/bin/python3 "$(dirname "$0")/silhouette_iou_union.py" "$m" "$out/$name.obj" --json ${SAVE:+--save "$out/${name}_union.png"} |
          /usr/bin/python3 -c 'import json,sys; print("%.4f" % json.load(sys.stdin)["iou"])')
    tw=$(/usr/bin/python3 -c 'import json,sys; m=json.load(open(sys.argv[1]))["metrics"]; print("%.1f %.2f/%.2f" % (m["silhouette"]["trunk_width_px"], m["mask"]["covered_fraction"], m["mask"]["tree_inside_fraction"]))' "$out/$name.json" 2>/dev/null)
  else
    end=$(date +%s.%N); iou=0.0000; uni=0.0000; tw="ERROR: $(head -c 80 "$out/$name.err")"
  fi
  printf "%-20s %7s %7s %6.2f %s\n" "$name" "$iou" "$uni" "$(echo "$end - $start" | bc)" "$tw"
  ious+=("$iou"); unions+=("$uni")
done
printf "%s\n" "${ious[@]}" | /usr/bin/python3 -c 'import sys,statistics as s; v=[float(x) for x in sys.stdin]; print("silhouette_iou.py (even-odd fill): median %.4f worst %.4f" % (s.median(v), min(v)))'
printf "%s\n" "${unions[@]}" | /usr/bin/python3 -c 'import sys,statistics as s; v=[float(x) for x in sys.stdin]; print("union fill:                       median %.4f worst %.4f" % (s.median(v), min(v)))'
