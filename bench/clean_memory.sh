#!/usr/bin/env bash
# Peak memory and wall time of `treerecon clean` on an 800k-point XYZ (issue #5 target:
# < 100 bytes per input point at peak). Usage: bench/clean_memory.sh [BUILD_DIR] [POINTS]
# The input is a shared real cloud duplicated with jitter when present, else synthetic
# cylinders (bench/make_cloud.py).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-$here/../build/release}
points=${2:-800000}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 "$here/make_cloud.py" "$points" "$tmp/in.xyz"
cli="$build/apps/treerecon/treerecon"
/usr/bin/time -v "$cli" --quiet clean "$tmp/in.xyz" -o "$tmp/out.xyz" --report "$tmp/report.json" 2> "$tmp/time.txt"
rss_kb=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$tmp/time.txt")
wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$tmp/time.txt")
# Baseline: the same binary on a 2,000-point cloud (code, TBB, allocator arenas).
python3 "$here/make_cloud.py" 2000 "$tmp/small.xyz"
/usr/bin/time -v "$cli" --quiet clean "$tmp/small.xyz" -o "$tmp/small_out.xyz" 2> "$tmp/time_small.txt"
base_kb=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$tmp/time_small.txt")
echo "points: $points"
echo "peak RSS: $rss_kb KiB ($(( rss_kb * 1024 / points )) bytes/point; baseline $base_kb KiB on 2k points, $(( (rss_kb - base_kb) * 1024 / points )) bytes/point above it)"
echo "wall: $wall"
python3 - "$tmp/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("stages:", ", ".join(f"{s['name']} {s['seconds']:.3f}s" for s in r["stages"]))
m = r["metrics"]
print("points:", m["points"], "removed:", m["removed"])
print("parameters:", m["parameters"])
PY
