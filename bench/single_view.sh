#!/usr/bin/env bash
# `treerecon image` on every dev photo (../shared/data/photos/) and drawn mask
# (../shared/data/masks/) with the defaults only, measured from the outside, then
# docs/single-view.md and docs/single-view/NAME.png regenerated (bench/single_view_page.py):
# the mask over the photo, the volume and the grown tree side by side, with the IoUs and times.
#
#   bash bench/single_view.sh [TREERECON_FULL_BINARY]   # default build/release/apps/treerecon/treerecon-full
#
# Per input:
#   1. the timed run: /usr/bin/time -f '%e %M' treerecon-full image IN -o OUT/NAME.glb --quiet
#      (the default user command: wall s, peak RSS kB); a failure records its exit code and error line;
#   2. the same input through `volume IN -o OUT/NAME_volume.json --mask-out OUT/NAME_mask.png
#      --preview OUT/NAME_volume.png` (the automatic or cleaned mask and the volume, same defaults);
#   3. `image IN -o OUT/NAME.obj --preview OUT/NAME_preview.png --report OUT/NAME_report.json`;
#   4. ../shared/eval/silhouette_iou.py MASK OUT/NAME.obj (MASK = the input for a mask, the automatic
#      mask for a photo) and, for a photo with a reference mask (../shared/data/photos/masks/ or
#      bench/single_view/reference_masks/), ../shared/eval/mask_iou.py OUT/NAME_mask.png REFERENCE.
# OUT/runs.tsv lists this run's inputs; OUT/run_info.txt the binary and machine load.
#
# Environment:
#   SINGLE_VIEW_ONLY=oak_field_0,palm     only these inputs (names without extension)
#   SINGLE_VIEW_OUT=DIR                   outputs (default out/single_view, gitignored)
#   SINGLE_VIEW_PAGE=FILE.md              the page (default docs/single-view.md; pictures in FILE/)
#   SINGLE_VIEW_NOTE="text"               a line printed at the top of the page
# Needs: GNU time (apt-get install -y time), Debian's python3-numpy, python3-scipy, python3-opencv.
set -uo pipefail

if [ $# -ge 1 ] && [ -n "$1" ]; then
  cli="$(realpath -m -- "$1")"
else
  cli=""
fi
cd "$(dirname "${BASH_SOURCE[0]}")/.." || exit 1
root="$(pwd)"
[ -n "$cli" ] || cli="$root/build/release/apps/treerecon/treerecon-full"

shared="$(realpath -m -- "$root/../shared")"
photos_dir="$shared/data/photos"
masks_dir="$shared/data/masks"
if [ ! -d "$photos_dir" ] && [ ! -d "$masks_dir" ]; then
  echo "single_view: $photos_dir and $masks_dir not found (../shared is absent): skipped"
  exit 0
fi
if [ ! -x "$cli" ]; then
  echo "single_view: no treerecon-full binary at $cli; build first (cmake --preset release && cmake --build --preset release -j2) or name one: bash bench/single_view.sh PATH" >&2
  exit 1
fi
py=/usr/bin/python3
sil="$shared/eval/silhouette_iou.py"
miou="$shared/eval/mask_iou.py"
[ -f "$sil" ] && [ -f "$miou" ] || { echo "single_view: $shared/eval/{silhouette_iou,mask_iou}.py not found" >&2; exit 1; }
if [ ! -x /usr/bin/time ]; then
  if [ "$(id -u)" -eq 0 ]; then apt-get install -y time >/dev/null || true; fi
  [ -x /usr/bin/time ] || { echo "single_view: install GNU time first: apt-get install -y time" >&2; exit 1; }
fi
if ! "$py" -c 'import numpy, scipy, cv2' 2>/dev/null; then
  echo "single_view: $py needs numpy, scipy and OpenCV: apt-get install -y python3-numpy python3-scipy python3-opencv" >&2
  exit 1
fi

out="${SINGLE_VIEW_OUT:-out/single_view}"
mkdir -p "$out" || exit 1
out="$(cd "$out" && pwd)"
page="${SINGLE_VIEW_PAGE:-docs/single-view.md}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

shopt -s nullglob
inputs=()
for f in "$photos_dir"/*.jpg "$photos_dir"/*.jpeg "$photos_dir"/*.png "$masks_dir"/*.png; do inputs+=("$f"); done
selected=()
if [ -n "${SINGLE_VIEW_ONLY:-}" ]; then
  IFS=',' read -r -a wanted <<< "$SINGLE_VIEW_ONLY"
  for w in "${wanted[@]}"; do
    w="${w// /}"
    hit=""
    for f in "${inputs[@]}"; do b="$(basename "$f")"; [ "${b%.*}" = "$w" ] && hit="$f"; done
    if [ -n "$hit" ]; then selected+=("$hit"); else echo "single_view: SINGLE_VIEW_ONLY: no input named '$w'" >&2; fi
  done
else
  selected=("${inputs[@]}")
fi
[ ${#selected[@]} -gt 0 ] || { echo "single_view: no inputs to run" >&2; exit 1; }

reference_for() {  # NAME -> a reference mask path or ""
  local r
  for r in "$photos_dir/masks/$1.png" "$root/bench/single_view/reference_masks/$1.png"; do
    [ -f "$r" ] && { echo "$r"; return; }
  done
  echo ""
}
oneline() { tr '\t\r\n' '   ' | sed 's/  */ /g; s/^ //; s/ $//'; }
error_of() { grep -E '^error: ' "$1" | tail -n 1 | oneline; }

{
  echo "binary	$cli"
  echo "started	$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
  echo "load_start	$(cut -d' ' -f1-3 /proc/loadavg)"
  echo "cpu	$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //'), $(nproc) cores"
} > "$out/run_info.txt"
runs="$out/runs.tsv"
printf 'name\tinput\tkind\texit\twall_s\tpeak_kb\tload1\terror\tsilhouette_iou\treference\tmask_iou\twarnings\tsilhouette_iou_union\n' > "$runs"

echo "single_view: ${#selected[@]} inputs, binary $cli, outputs in $out (load average $(cut -d' ' -f1-3 /proc/loadavg))"
for in in "${selected[@]}"; do
  base="$(basename "$in")"
  name="${base%.*}"
  case "$in" in "$masks_dir"/*) kind=mask ;; *) kind=photo ;; esac
  rm -f "$out/$name".* "$out/$name"_*
  load1="$(cut -d' ' -f1 /proc/loadavg)"

  # 1. The timed run: the command a user types.
  /usr/bin/time -f '%e %M' -o "$out/$name.time" "$cli" image "$in" -o "$tmp/$name.glb" --quiet \
    > /dev/null 2> "$out/$name.stderr"
  rc=$?
  rm -f "$tmp/$name.glb"
  wall=""; kb=""
  read -r wall kb < <(grep -E '^[0-9.]+ [0-9]+$' "$out/$name.time" | tail -n 1) || true
  err=""; [ "$rc" -eq 0 ] || err="$(error_of "$out/$name.stderr")"
  [ "$rc" -eq 0 ] || [ -n "$err" ] || err="exit $rc: $(grep -v '^[[:space:]]*$' "$out/$name.stderr" | tail -n 1 | oneline)"

  # 2-3. The mask and volume, then the tree with its preview and report.
  siou=""; siou_u=""; ref=""; mi=""; warn=""
  if [ "$rc" -eq 0 ]; then
    "$cli" volume "$in" -o "$out/${name}_volume.json" --mask-out "$out/${name}_mask.png" \
      --preview "$out/${name}_volume.png" --preview-size 384x512 --quiet > /dev/null 2> "$tmp/volume.stderr"
    "$cli" image "$in" -o "$out/$name.obj" --preview "$out/${name}_preview.png" \
      --report "$out/${name}_report.json" > /dev/null 2> "$out/$name.stderr"
    warn="$(grep -E '^warning: ' "$out/$name.stderr" | sed 's/^warning: [^:]*: //' | oneline)"
    # 4. From the outside.
    target="$in"; [ "$kind" = photo ] && target="$out/${name}_mask.png"
    if [ -s "$out/$name.obj" ] && [ -s "$target" ]; then
      siou="$("$py" "$sil" "$target" "$out/$name.obj" --json --save "$out/${name}_silhouette.png" 2>/dev/null |
        "$py" -c 'import json,sys; print(round(json.load(sys.stdin)["iou"], 4))' 2>/dev/null)"
      # The same fit with every triangle filled on its own (the yardstick's one fillPoly call
      # fills by the even-odd rule: see bench/silhouette_iou_union.py).
      siou_u="$("$py" "$root/bench/silhouette_iou_union.py" "$target" "$out/$name.obj" --json 2>/dev/null |
        "$py" -c 'import json,sys; print(round(json.load(sys.stdin)["iou"], 4))' 2>/dev/null)"
    fi
    ref="$(reference_for "$name")"
    if [ "$kind" = photo ] && [ -n "$ref" ] && [ -s "$out/${name}_mask.png" ]; then
      mi="$("$py" "$miou" "$out/${name}_mask.png" "$ref" 2>/dev/null | grep -Eo '[0-9]+\.[0-9]+' | head -n 1)"
    fi
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$in" "$kind" "$rc" "$wall" "$kb" "$load1" "$err" \
    "$siou" "$ref" "$mi" "$warn" "$siou_u" >> "$runs"
  if [ "$rc" -eq 0 ]; then
    echo "  $name ($kind): ${wall} s, silhouette IoU ${siou:-?} (union fill ${siou_u:-?})$( [ -n "$mi" ] && echo ", mask IoU $mi")"
  else
    echo "  $name ($kind): exit $rc: $err"
  fi
done
{
  echo "finished	$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
  echo "load_end	$(cut -d' ' -f1-3 /proc/loadavg)"
} >> "$out/run_info.txt"

"$py" "$root/bench/single_view_page.py" --out "$out" --page "$page" --note "${SINGLE_VIEW_NOTE:-}"
