#!/usr/bin/env bash
# `treerecon cloud` on every shared real scan (../shared/data/clouds/), with the defaults only,
# measured from the outside, then docs/real-scans.md and docs/real-scans/NAME.png regenerated
# (bench/real_scans_page.py) beside AdTree's figures (../shared/baselines/adtree.md).
#
#   bash bench/real_scans.sh [TREERECON_BINARY]      # default build/release/apps/treerecon/treerecon
#
# Per cloud:
#   1. the timed run: /usr/bin/time -f '%e %M %U %S' treerecon cloud CLOUD -o OUT/NAME.obj
#      --qsm OUT/NAME.csv --quiet (wall s, peak RSS kB, user s, system s); a failure is recorded
#      (exit code + its stderr error line) and the next cloud runs;
#   2. the same command once more with --report OUT/NAME_report.json (stage timings, fit and QSM
#      figures; its mesh goes to a temporary folder, the timed run's OBJ is the one measured);
#   3. /usr/bin/python3 ../shared/eval/meshdist.py CLOUD OUT/NAME.obj --json > OUT/NAME_meshdist.json.
# OUT/runs.tsv lists this run's clouds (rewritten by every run); OUT/run_info.txt the binary and machine load.
#
# Environment:
#   REAL_SCANS_ONLY=adtree_tree1,ryu_peach   only these clouds (names with or without extension)
#   REAL_SCANS_OUT=DIR                        outputs (default out/real_scans, gitignored)
#   REAL_SCANS_PAGE=FILE.md                   the page (default docs/real-scans.md; pictures in FILE/)
#   REAL_SCANS_TIMEOUT=SECONDS                per treerecon run (default 1800; exit 124 = timed out)
#   REAL_SCANS_NOTE="text"                    a line printed at the top of the page
# Needs: GNU time (apt-get install -y time), Debian's python3-numpy, python3-scipy, python3-opencv.
set -uo pipefail

# The binary is named relative to the caller's folder; everything else relative to the repo root.
if [ $# -ge 1 ] && [ -n "$1" ]; then
  cli="$(realpath -m -- "$1")"
else
  cli=""
fi
cd "$(dirname "${BASH_SOURCE[0]}")/.." || exit 1
root="$(pwd)"
[ -n "$cli" ] || cli="$root/build/release/apps/treerecon/treerecon"

shared="$(realpath -m -- "$root/../shared")"
clouds_dir="$shared/data/clouds"
if [ ! -d "$clouds_dir" ]; then
  echo "real_scans: $clouds_dir not found (../shared is absent): skipped"
  exit 0
fi
if [ ! -x "$cli" ]; then
  echo "real_scans: no treerecon binary at $cli; build first (cmake --preset release && cmake --build --preset release -j2) or name one: bash bench/real_scans.sh PATH" >&2
  exit 1
fi
py=/usr/bin/python3
meshdist="$shared/eval/meshdist.py"
[ -f "$meshdist" ] || { echo "real_scans: $meshdist not found" >&2; exit 1; }
if [ ! -x /usr/bin/time ]; then
  echo "real_scans: /usr/bin/time missing: apt-get install -y time"
  if [ "$(id -u)" -eq 0 ]; then apt-get install -y time >/dev/null || true; fi
  [ -x /usr/bin/time ] || { echo "real_scans: install GNU time first: apt-get install -y time" >&2; exit 1; }
fi
if ! "$py" -c 'import numpy, scipy, cv2' 2>/dev/null; then
  echo "real_scans: $py needs numpy, scipy and OpenCV: apt-get install -y python3-numpy python3-scipy python3-opencv" >&2
  exit 1
fi

out="${REAL_SCANS_OUT:-out/real_scans}"
mkdir -p "$out" || exit 1
out="$(cd "$out" && pwd)"
page="${REAL_SCANS_PAGE:-docs/real-scans.md}"
limit="${REAL_SCANS_TIMEOUT:-1800}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

# The clouds: every file of the four formats (and PLY), sorted; optionally a subset.
shopt -s nullglob
all=()
for f in "$clouds_dir"/*.xyz "$clouds_dir"/*.las "$clouds_dir"/*.asc "$clouds_dir"/*.txt "$clouds_dir"/*.ply; do
  all+=("$f")
done
mapfile -t all < <(printf '%s\n' "${all[@]}" | sort)
selected=()
if [ -n "${REAL_SCANS_ONLY:-}" ]; then
  IFS=',' read -r -a wanted <<< "$REAL_SCANS_ONLY"
  for w in "${wanted[@]}"; do
    w="${w// /}"
    [ -n "$w" ] || continue
    hit=""
    for f in "${all[@]}"; do
      b="$(basename "$f")"
      if [ "$b" = "$w" ] || [ "${b%.*}" = "$w" ]; then hit="$f"; fi
    done
    if [ -n "$hit" ]; then selected+=("$hit"); else echo "real_scans: REAL_SCANS_ONLY: no cloud named '$w' in $clouds_dir" >&2; fi
  done
else
  selected=("${all[@]}")
fi
if [ ${#selected[@]} -eq 0 ]; then
  echo "real_scans: no clouds to run" >&2
  exit 1
fi

{
  echo "binary	$cli"
  echo "started	$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
  echo "load_start	$(cut -d' ' -f1-3 /proc/loadavg)"
  echo "clouds_total	${#all[@]}"
} > "$out/run_info.txt"
runs="$out/runs.tsv"
printf 'name\tcloud\texit\twall_s\tpeak_kb\tuser_s\tsys_s\tload1\terror\treport_exit\tmeshdist_exit\tmeshdist_error\n' > "$runs"

echo "real_scans: ${#selected[@]} of ${#all[@]} clouds, binary $cli, outputs in $out (load average $(cut -d' ' -f1-3 /proc/loadavg))"
oneline() { tr '\t\r\n' '   ' | sed 's/  */ /g; s/^ //; s/ $//'; }
for cloud in "${selected[@]}"; do
  base="$(basename "$cloud")"
  name="${base%.*}"
  rm -f "$out/$name.obj" "$out/$name.csv" "$out/$name"_*.csv "$out/$name"_*.json "$out/$name".time "$out/$name".stderr
  load1="$(cut -d' ' -f1 /proc/loadavg)"

  # 1. The timed run (no --report).
  timeout "$limit" /usr/bin/time -f '%e %M %U %S' -o "$out/$name.time" \
    "$cli" cloud "$cloud" -o "$out/$name.obj" --qsm "$out/$name.csv" --quiet \
    > /dev/null 2> "$out/$name.stderr"
  rc=$?
  wall=""; kb=""; user=""; sys=""
  if [ -s "$out/$name.time" ]; then
    read -r wall kb user sys < <(grep -E '^[0-9.]+ [0-9]+ [0-9.]+ [0-9.]+$' "$out/$name.time" | tail -n 1) || true
  fi
  err=""
  if [ "$rc" -ne 0 ]; then
    if [ "$rc" -eq 124 ]; then
      err="timed out after ${limit} s"
    else
      err="$(grep -E '^error: ' "$out/$name.stderr" | tail -n 1 | oneline)"
      [ -n "$err" ] || err="$(grep -v '^[[:space:]]*$' "$out/$name.stderr" | tail -n 1 | oneline)"
      [ -n "$err" ] || err="$(grep -i 'terminated by signal' "$out/$name.time" | tail -n 1 | oneline)"
    fi
  fi

  # 2. The report run.
  rrc=""
  if [ "$rc" -eq 0 ]; then
    timeout "$limit" "$cli" cloud "$cloud" -o "$tmp/$name.obj" --qsm "$tmp/$name.csv" --quiet \
      --report "$out/${name}_report.json" > /dev/null 2> "$tmp/report.stderr"
    rrc=$?
    rm -f "$tmp/$name".* "$tmp/$name"_*
  fi

  # 3. Fidelity from the outside.
  mrc=""; merr=""
  if [ "$rc" -eq 0 ] && [ -s "$out/$name.obj" ]; then
    "$py" "$meshdist" "$cloud" "$out/$name.obj" --json > "$out/${name}_meshdist.json" 2> "$tmp/meshdist.stderr"
    mrc=$?
    if [ "$mrc" -ne 0 ]; then
      merr="$(grep -v '^[[:space:]]*$' "$tmp/meshdist.stderr" | tail -n 1 | oneline)"
      rm -f "$out/${name}_meshdist.json"
    fi
  elif [ "$rc" -eq 0 ]; then
    mrc=1; merr="no OBJ written"
  fi

  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$cloud" "$rc" "$wall" "$kb" "$user" "$sys" \
    "$load1" "$err" "$rrc" "$mrc" "$merr" >> "$runs"
  if [ "$rc" -eq 0 ]; then
    echo "  $name: ${wall} s, $(( ${kb:-0} / 1024 )) MB$( [ -n "$mrc" ] && [ "$mrc" -ne 0 ] && echo ", meshdist failed: $merr")$( [ "${rrc:-0}" -ne 0 ] && echo ", report run exit $rrc")"
  else
    echo "  $name: FAILED (exit $rc): $err"
  fi
done
{
  echo "finished	$(date -u '+%Y-%m-%d %H:%M:%S UTC')"
  echo "load_end	$(cut -d' ' -f1-3 /proc/loadavg)"
} >> "$out/run_info.txt"

"$py" "$root/bench/real_scans_page.py" --out "$out" --page "$page" --clouds "$clouds_dir" \
  --baseline "$shared/baselines/adtree.md" --note "${REAL_SCANS_NOTE:-}"
