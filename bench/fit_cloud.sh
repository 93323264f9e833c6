#!/usr/bin/env bash
# End-to-end `treerecon cloud` on the shared clouds (bench/results/fit.md): wall time and peak
# memory (/usr/bin/time -v, median of 3 runs, no --report), then one run with --report for the
# outside accuracy (eval/surface_distance.h) and the fit statistics. Needs the release build.
#   bash bench/fit_cloud.sh [CLOUD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
cli=build/release/apps/treerecon/treerecon
dir="${1:-../shared/data/clouds}"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
[ -x "$cli" ] || { echo "fit_cloud: build first: cmake --preset release && cmake --build --preset release -j2" >&2; exit 1; }
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| cloud | points | wall (median of 3) | peak RSS | runs (s) | pts->surface mean | invented surface | volume m3 | sampled | closed |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for f in "$dir"/adtree_tree1.xyz "$dir"/adtree_tree13.xyz "$dir"/archi_tree2.las "$dir"/pytlidar_tree2.las; do
  [ -f "$f" ] || continue
  name="$(basename "${f%.*}")"
  walls=(); rss=()
  for i in 1 2 3; do
    /usr/bin/time -v "$cli" --quiet cloud "$f" -o "$out/$name.glb" 2> "$out/time.txt" >/dev/null
    walls+=("$(awk -F': ' '/Elapsed \(wall clock\)/ {n=split($2,a,":"); s=0; for(i=1;i<=n;i++) s=s*60+a[i]; print s}' "$out/time.txt")")
    rss+=("$(awk -F': ' '/Maximum resident set size/ {print $2}' "$out/time.txt")")
  done
  wall="$(printf '%s\n' "${walls[@]}" | sort -g | sed -n 2p)"
  mem="$(printf '%s\n' "${rss[@]}" | sort -g | sed -n 2p)"
  "$cli" --quiet cloud "$f" -o "$out/$name.glb" --report "$out/$name.json" >/dev/null
  python3 - "$out/$name.json" "$name" "$wall" "$mem" "${walls[*]}" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))["metrics"]
name, wall, mem, runs = sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
pts = r.get("points", {}).get("in", r.get("clean", {}).get("points_in", "?"))
e, f, q, m = r["eval"], r["fit"], r["qsm"], r["mesh"]
print(f"| {name} | {pts} | {wall:.2f} s | {mem/1024:.0f} MB | {runs} | {e['points_to_surface_mean_m']*1000:.1f} mm | "
      f"{100*e['invented_surface_share']:.1f} % | {q['total_volume_m3']:.4f} | {f['sampled']}/{f['nodes']} | {m['closed']} |")
PY
done
