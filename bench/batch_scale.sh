#!/usr/bin/env bash
# Cost per tree of `treerecon batch` from 10 to 1,000 trees (issue #19: flat within 10 %).
# One synthetic tree (treerecon synth, 4 views at 96x96 rays) listed N times with distinct ids
# and seeds, run with --jobs J; per N: batch wall, wall per tree, CPU per tree (the jobs' user +
# system, from summary.csv), the largest job's and the batch's own peak memory.
# Usage: bash bench/batch_scale.sh [TREERECON_BINARY] [OUT]   (env: BATCH_SIZES="10 100 1000", BATCH_JOBS=2)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cli="$(realpath -m -- "${1:-$root/build/release/apps/treerecon/treerecon}")"
out="$(realpath -m -- "${2:-$root/out/batch_scale}")"
sizes="${BATCH_SIZES:-10 100 1000}"
jobs="${BATCH_JOBS:-2}"
py=/usr/bin/python3
mkdir -p "$out"
if [ ! -f "$out/tree/tree_0000/merged.ply" ]; then
  rm -rf "$out/tree"
  "${cli%/*}/treerecon-full" synth -o "$out/tree" --count 1 --seed 7 --rays 96x96 --quiet
fi
cloud="$out/tree/tree_0000/merged.ply"
echo "machine: $(nproc) cores, $(uname -m); $(date -u '+%Y-%m-%d %H:%M UTC'); load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "cloud: $cloud ($(head -c 2000 "$cloud" | grep -a 'element vertex' | cut -d' ' -f3) points), --jobs $jobs"
printf '| trees | batch wall s | wall s per tree | CPU s per tree | largest job MB | batch MB | load |\n|---|---|---|---|---|---|---|\n'
for n in $sizes; do
  d="$out/n$n"
  rm -rf "$d"
  mkdir -p "$d"
  { echo "input,id,seed"; for i in $(seq 1 "$n"); do echo "$cloud,t$i,$i"; done; } > "$d/m.csv"
  load="$(cut -d' ' -f1 /proc/loadavg)"
  start=$(date +%s.%N)
  "$cli" batch "$d/m.csv" -o "$d/out" --jobs "$jobs" --quiet --report "$d/report.json"
  end=$(date +%s.%N)
  "$py" - "$d" "$n" "$start" "$end" "$load" <<'PY'
import csv, json, sys
d, n, start, end, load = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
rows = list(csv.DictReader(open(f"{d}/out/summary.csv")))
assert len(rows) == n and all(r["state"] == "done" for r in rows), "not every job finished"
cpu = sum(float(r["cpu_seconds"]) for r in rows) / n
rss = max(float(r["peak_rss_mb"]) for r in rows)
rep = json.load(open(f"{d}/report.json"))["metrics"]
wall = end - start
print(f"| {n} | {wall:.1f} | {wall / n:.3f} | {cpu:.3f} | {rss:.0f} | {rep['batch_peak_rss_mb']:.1f} | {load} |")
PY
done
