#!/usr/bin/env bash
# LAZ decoding speed: treerecon's decoder (io_bench BM_DecodeLaz, records only, 1 thread and
# all threads) against laz-perf (npm WebAssembly build run by node, tests/lazperf/decode.js:
# its decode loop only, module start-up excluded; each file decoded 4 times in one process,
# the median of the last 3 reported). Needs build/release/bench/io_bench, node and
# tests/lazperf/node_modules (scripts/setup-deps.sh). Prints one table; note `uptime` beside it.
set -euo pipefail
cd "$(dirname "$0")/.."
data=../shared/data/laz
files=(treels_spruce treels_pine treels_pine_plot lidr_forest_plot pytreedb_oak_als_leafon)
uptime
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
args=()
for r in 1 2 3 4; do
  for f in "${files[@]}"; do args+=("$data/$f.laz" "$tmp/$f.bin"); done
done
node tests/lazperf/decode.js "${args[@]}" > "$tmp/lazperf.jsonl"
build/release/bench/io_bench --benchmark_filter=DecodeLaz --benchmark_repetitions=3 \
  --benchmark_report_aggregates_only=true --benchmark_format=json > "$tmp/ours.json" 2>/dev/null
/usr/bin/python3 - "$tmp" "${files[@]}" <<'EOF'
import json, sys, collections
tmp, files = sys.argv[1], sys.argv[2:]
lp = collections.defaultdict(list)
for line in open(f"{tmp}/lazperf.jsonl"):
    j = json.loads(line)
    lp[j["file"].split("/")[-1][:-4]].append((j["decode_ms"], j["count"]))
ours = {}
for b in json.load(open(f"{tmp}/ours.json"))["benchmarks"]:
    if b.get("aggregate_name") != "median":
        continue
    _, idx, threads = b["run_name"].split("/")[:3]
    ours[(files[int(idx)], int(threads))] = b["real_time"]
print("| file | points | laz-perf (wasm) ms | ours 1 thread ms | ours all threads ms | speed-up (1 thread) |")
print("|---|---|---|---|---|---|")
for f in files:
    times = sorted(t for t, _ in lp[f][1:])
    med = times[len(times) // 2]
    one, alln = ours[(f, 1)], ours[(f, 0)]
    print(f"| {f} | {lp[f][0][1]:,} | {med:.1f} | {one:.1f} | {alln:.1f} | {med / one:.1f}x |")
EOF
