#!/usr/bin/env bash
# Runs every built fuzzer in build/fuzz/fuzz/ for SECONDS each (default 60) with the seed corpus
# tests/data + tests/data/bad. Builds nothing: `cmake --preset fuzz && cmake --build --preset fuzz -j2`.
# New inputs go to fuzz/corpus-<name>/ (git-ignored); crashes to fuzz/crash-<name>-*.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_EACH="${1:-60}"
shopt -s nullglob
fuzzers=(build/fuzz/fuzz/*_fuzz)
if [ ${#fuzzers[@]} -eq 0 ]; then
  echo "run_all: no fuzzers in build/fuzz/fuzz/; build them: cmake --preset fuzz && cmake --build --preset fuzz -j2" >&2
  exit 1
fi
status=0
for f in "${fuzzers[@]}"; do
  name="$(basename "$f")"
  corpus="fuzz/corpus-${name}"
  mkdir -p "$corpus"
  # Seeds: every fixture file (the fuzzer reads directories of files; sub-folders are ignored).
  seeds=(tests/data tests/data/bad tests/data/ply tests/data/xyz tests/data/laz)
  echo "== $name: ${SECONDS_EACH}s"
  if ! "$f" -max_total_time="$SECONDS_EACH" -max_len=65536 -rss_limit_mb=2048 -timeout=10 \
       -artifact_prefix="fuzz/crash-${name}-" -print_final_stats=1 "$corpus" "${seeds[@]}" 2>"fuzz/${name}.log"; then
    echo "!! $name found a problem, see fuzz/${name}.log and fuzz/crash-${name}-*" >&2
    status=1
  fi
  grep -E "stat::number_of_executed_units|stat::average_exec_per_sec|stat::new_units_added|stat::peak_rss_mb" "fuzz/${name}.log" || true
done
exit $status
