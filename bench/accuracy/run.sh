#!/usr/bin/env bash
# bench/accuracy: both pipelines on a fixed set of synthetic trees (10 trees, 5 species) at
# three scan noise levels, evaluated with `treerecon eval`; writes docs/accuracy.md.
#   bench/accuracy/run.sh [WORK_DIR]        (default: a fresh folder under /tmp)
# Environment: TREERECON (the CLI; default build/release/apps/treerecon/treerecon),
# COUNT (trees, default 10), JOBS (trees processed at once, default 2), OUT (default
# docs/accuracy.md), SPACING (eval surface sample spacing, default 0.01 m), NOISES (default
# "tls 0.01 kinect"), METHOD (the skeleton method of the scan pipeline, default the CLI's),
# SCAN_ONLY=1 (only the clean + skeleton pipeline).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
export bin="${TREERECON:-$root/build/release/apps/treerecon/treerecon}"
export work="${1:-$(mktemp -d /tmp/treerecon-accuracy.XXXXXX)}"
count="${COUNT:-10}"
jobs="${JOBS:-2}"
out="${OUT:-$root/docs/accuracy.md}"
export spacing="${SPACING:-0.01}"
species="oak,birch,pine,maple,willow"
seed=100
export noises="${NOISES:-tls 0.01 kinect}"
export method_args="${METHOD:+--method $METHOD}" scan_only="${SCAN_ONLY:-0}"
[ -x "$bin" ] || { echo "accuracy: $bin not found (build the release preset)" >&2; exit 1; }
mkdir -p "$work/reports" "$work/rec"
export has_cloud=0
if "$bin" cloud --help >/dev/null 2>&1; then has_cloud=1; fi

run() {  # run NAME CMD...: on failure, record the error for the table instead of stopping
  local name="$1"; shift
  if ! "$@" >"$work/rec/$name.log" 2>&1; then
    { echo "$*"; tail -n 3 "$work/rec/$name.log"; } >"$work/reports/$name.failed"
    return 1
  fi
}

one_tree() {  # one_tree NAME: every pipeline on one tree of the datasets
  local name="$1" t="$work/data_tls/$1" sp h tag td noise
  sp="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["species"])' "$t/truth.json")"
  h="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["height_m"])' "$t/truth.json")"
  echo "accuracy: $name ($sp, $h m)" >&2
  # Single view: the front silhouette, the species and the height (the scan noise does not apply).
  tag="image__none__$name"
  if [ "$scan_only" != 1 ]; then
    run "$tag" "$bin" --quiet image "$t/mask.png" --mask --species "$sp" --season winter --height "$h" \
        -o "$work/rec/$tag.glb" &&
      run "$tag.eval" "$bin" --quiet eval "$work/rec/$tag.glb" --truth "$t" --spacing "$spacing" \
          --report "$work/reports/$tag.json" || true
  fi
  for noise in $noises; do
    td="$work/data_$noise/$name"
    tag="scan__${noise}__$name"
    run "$tag.clean" "$bin" --quiet clean "$td/merged.ply" -o "$work/rec/$tag.clean.ply" &&
      run "$tag" "$bin" --quiet skeleton "$work/rec/$tag.clean.ply" -o "$work/rec/$tag.json" $method_args &&
      run "$tag.eval" "$bin" --quiet eval "$work/rec/$tag.json" --truth "$td" --spacing "$spacing" \
          --report "$work/reports/$tag.json" || true
    if [ "$has_cloud" = 1 ] && [ "$scan_only" != 1 ]; then
      tag="cloud__${noise}__$name"
      run "$tag" "$bin" --quiet cloud "$td/merged.ply" -o "$work/rec/$tag.glb" --qsm "$work/rec/$tag.csv" &&
        run "$tag.eval" "$bin" --quiet eval "$work/rec/$tag.csv" --truth "$td" --spacing "$spacing" \
            --report "$work/reports/$tag.json" || true
    fi
  done
}
export -f run one_tree

for noise in $noises; do
  echo "accuracy: synth ($noise)" >&2
  "$bin" --quiet synth -o "$work/data_$noise" --species "$species" --count "$count" --seed "$seed" --noise "$noise"
done
start=$(date +%s)
for t in "$work/data_tls"/tree_*; do basename "$t"; done | xargs -P "$jobs" -I{} bash -c 'one_tree {}'
echo "accuracy: pipelines and eval took $(( $(date +%s) - start )) s" >&2

python3 "$root/bench/accuracy/table.py" "$work/reports" --trees "$count" --species "$species" --seed "$seed" >"$out"
cat "$out"
echo "accuracy: reports in $work/reports, table in $out" >&2
