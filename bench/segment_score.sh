#!/usr/bin/env bash
# Plot segmentation scored against known membership (issue #19 item 2, docs/segment.md):
# `treerecon synth --plot 20` for seeds 1-5 with the TLS and the ALS scanner, then
# `treerecon segment plot.ply --truth plot.ply`; prints one row per plot (trees found, min and
# mean share of a found tree's points assigned to it, timings) and the totals. Then the two
# shared real plots (../shared/data/plots/), segmented with previews in OUT/.
#
#   bash bench/segment_score.sh [TREERECON_BINARY]   # default build/release/apps/treerecon/treerecon
#
# Environment: SEGMENT_OUT=DIR (default out/segment_score, gitignored), SEGMENT_SEEDS="1 2 3 4 5",
# SEGMENT_TREES=20.
set -uo pipefail
if [ $# -ge 1 ] && [ -n "$1" ]; then cli="$(realpath -m -- "$1")"; else cli=""; fi
cd "$(dirname "${BASH_SOURCE[0]}")/.." || exit 1
root="$(pwd)"
[ -n "$cli" ] || cli="$root/build/release/apps/treerecon/treerecon"
out="${SEGMENT_OUT:-$root/out/segment_score}"
seeds="${SEGMENT_SEEDS:-1 2 3 4 5}"
trees="${SEGMENT_TREES:-20}"
mkdir -p "$out"
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(uptime | sed 's/.*load/load/'), $(nproc) cores, $cli"
printf '%-4s %-4s %7s %6s %8s %8s %9s %8s %8s\n' scan seed points found min_pts mean_pts predicted synth_s seg_s
for scan in tls als; do
  extra=""
  [ "$scan" = als ] && extra="--leaves"
  for seed in $seeds; do
    d="$out/${scan}_$seed"
    rm -rf "$d"
    t0=$(date +%s.%N)
    "$cli" synth --plot "$trees" --seed "$seed" --scanner "$scan" $extra -o "$d/synth" --quiet || { echo "$scan $seed: synth failed"; continue; }
    t1=$(date +%s.%N)
    "$cli" segment "$d/synth/plot.ply" -o "$d/trees" --truth "$d/synth/plot.ply" --preview "$d/preview.png" \
      --report "$d/report.json" --quiet || { echo "$scan $seed: segment failed"; continue; }
    t2=$(date +%s.%N)
    /usr/bin/python3 - "$d/report.json" "$scan" "$seed" "$(echo "$t1 - $t0" | bc)" "$(echo "$t2 - $t1" | bc)" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
m = r["metrics"]
s = m["score"]
print(f'{sys.argv[2]:<4} {sys.argv[3]:<4} {m["input"]["points"]:>7} {s["found"]:>3}/{s["true_trees"]:<2} '
      f'{100*s["min_point_share"]:>7.1f}% {100*s["mean_point_share"]:>7.1f}% {s["predicted_trees"]:>9} '
      f'{float(sys.argv[4]):>8.1f} {float(sys.argv[5]):>8.1f}')
EOF
  done
done

shared="$(realpath -m -- "$root/../shared/data/plots")"
[ -d "$shared" ] || { echo "real plots: $shared absent, skipped"; exit 0; }
for f in "$shared"/*.las; do
  name="$(basename "$f" .las)"
  /usr/bin/time -f "$name: %e s wall, %U s user, %M kB peak" "$cli" segment "$f" -o "$out/$name" \
    --preview "$out/$name.png" --report "$out/${name}_report.json" || echo "$name: segment failed"
done
