#!/usr/bin/env bash
# Runs every benchmark binary in build/release/bench/ (build first: cmake --preset release &&
# cmake --build --preset release -j2). Extra arguments go to each binary, e.g.
#   bash bench/run_all.sh --benchmark_filter=Read
# JSON results land in build/release/bench/results/<name>.json.
set -euo pipefail
cd "$(dirname "$0")/.."
shopt -s nullglob
bins=()
for f in build/release/bench/*_bench; do [ -x "$f" ] && bins+=("$f"); done
if [ ${#bins[@]} -eq 0 ]; then
  echo "run_all: no benchmarks in build/release/bench/; build: cmake --preset release && cmake --build --preset release -j2" >&2
  exit 1
fi
mkdir -p build/release/bench/results
for b in "${bins[@]}"; do
  name="$(basename "$b")"
  echo "== $name"
  "$b" --benchmark_out="build/release/bench/results/${name}.json" --benchmark_out_format=json "$@"
done
