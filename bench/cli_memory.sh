#!/usr/bin/env bash
# Start-up memory of the two CLI executables (docs/cli.md, bench/results/cli-memory.md):
#  1. peak RSS of `--help` (/usr/bin/time -v, median of 3) for treerecon and treerecon-full;
#  2. resident memory per mapping (/proc/PID/smaps, summed per file) of a process that has
#     loaded its libraries and run its static constructors: `treerecon info FIFO.xyz` blocks in
#     open() on a named pipe until it is killed (light binary, and treerecon-full), and
#     `treerecon view examples/scan_small.xyz` serving on 127.0.0.1 (exec'd into treerecon-full).
# Needs a build (default build/release):  bash bench/cli_memory.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
build="${1:-build/release}"
light="$build/apps/treerecon/treerecon"
full="$build/apps/treerecon/treerecon-full"
[ -x "$light" ] && [ -x "$full" ] || { echo "cli_memory: build first: cmake --preset release && cmake --build --preset release -j2" >&2; exit 1; }
tmp="$(mktemp -d)"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT

peak_help() {
  local r=()
  for _ in 1 2 3; do
    /usr/bin/time -v "$1" --help 2> "$tmp/time.txt" >/dev/null
    r+=("$(awk -F': ' '/Maximum resident set size/ {print $2}' "$tmp/time.txt")")
  done
  printf '%s\n' "${r[@]}" | sort -g | sed -n 2p
}

# Rss per mapped file (kB), one "name kB" line each, plus "total".
smaps_by_file() {
  awk '/^[0-9a-f]+-[0-9a-f]+ / {name = (NF >= 6 ? $6 : "[anon]"); sub(/.*\//, "", name); next}
       /^Rss:/ {rss[name] += $2; total += $2}
       END {for (n in rss) print n, rss[n]; print "total", total}' "/proc/$1/smaps"
}

wait_for() {  # until PID has loaded its libraries (its RSS stops growing)
  local last=-1 now
  for _ in $(seq 1 100); do
    now="$(awk '/^VmRSS/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0)"
    [ "$now" = "$last" ] && [ "$now" -gt 0 ] && return 0
    last="$now"
    sleep 0.1
  done
}

mkfifo "$tmp/blocked.xyz"
"$light" --quiet info "$tmp/blocked.xyz" >/dev/null 2>&1 & pids+=($!)
wait_for "${pids[-1]}"; smaps_by_file "${pids[-1]}" > "$tmp/light.txt"
"$full" --quiet info "$tmp/blocked.xyz" >/dev/null 2>&1 & pids+=($!)
wait_for "${pids[-1]}"; smaps_by_file "${pids[-1]}" > "$tmp/full.txt"
port=$((20000 + RANDOM % 20000))
"$light" --quiet view examples/scan_small.xyz --port "$port" >/dev/null 2>&1 & pids+=($!)
for _ in $(seq 1 100); do
  (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break
  sleep 0.1
done
smaps_by_file "${pids[-1]}" > "$tmp/view.txt"

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| --help peak RSS | treerecon | treerecon-full |"
echo "|---|---|---|"
echo "| median of 3 | $(peak_help "$light" | awk '{printf "%.1f", $1 / 1024}') MB |" \
     "$(peak_help "$full" | awk '{printf "%.1f", $1 / 1024}') MB |"
echo
python3 - "$tmp/light.txt" "$tmp/full.txt" "$tmp/view.txt" <<'PY'
import sys
cols = []
for p in sys.argv[1:]:
    d = {}
    for line in open(p):
        name, kb = line.rsplit(" ", 1)
        d[name] = int(kb)
    cols.append(d)
names = sorted({n for d in cols for n in d if n != "total"}, key=lambda n: -max(d.get(n, 0) for d in cols))
print("| mapping (Rss, kB) | treerecon, start-up | treerecon-full, start-up | treerecon view, serving |")
print("|---|---|---|---|")
for n in names:
    if max(d.get(n, 0) for d in cols) < 16:
        continue
    print(f"| {n} | " + " | ".join(str(d[n]) if n in d else "-" for d in cols) + " |")
print("| **total** | " + " | ".join(f"**{d['total']}**" for d in cols) + " |")
PY
