#!/usr/bin/env bash
# `treerecon batch` on a real one-node Slurm (issue #19 item 4): 20 jobs as 4 array tasks
# (scripts/slurm/treerecon-array.sbatch), one task killed mid-run with scancel, resubmitted, then
# the merge job; the outputs must be complete and byte-identical to a serial run.
# Usage: slurm_batch_test.sh TREERECON SOURCE_DIR WORK_DIR. Exit 77 (skipped) without Slurm.
set -euo pipefail
cli="$(realpath "$1")" src="$(realpath "$2")" work="$(realpath -m "$3")"
source "$src/tests/slurm/slurm_cluster.sh"
if ! slurm_available; then
  echo "SKIP: Slurm (munge, slurmctld, slurmd, slurm-client) not installed; scripts/setup-deps.sh installs it"
  exit 77
fi
rm -rf "$work"
mkdir -p "$work"
trap 'slurm_stop' EXIT
fail() {
  echo "FAIL: $*" >&2
  tail -n 30 "$SLURM_DIR"/log/*.log "$work"/*.log 2>/dev/null >&2 || true
  exit 1
}

# 20 small stems (cylinders of different radii): one job each.
echo "input,id,seed" > "$work/m.csv"
for i in $(seq -w 1 20); do
  awk -v r="0.0$(( 5 + 10#$i % 7 ))" 'BEGIN { for (k = 0; k < 60; k++) for (j = 0; j < 24; j++) {
    a = 6.283185307 * (j + 0.5 * (k % 2)) / 24; printf "%.5f %.5f %.3f\n", r * cos(a), r * sin(a), 0.02 * k } }' \
    > "$work/s$i.xyz"
  echo "s$i.xyz,s$i,$((10#$i))" >> "$work/m.csv"
done

"$cli" batch "$work/m.csv" -o "$work/serial" --quiet || fail "the serial batch failed"

slurm_start "$work/cluster" || { echo "SKIP: the local Slurm cluster did not start (see above)"; exit 77; }
cd "$work"
export TREERECON="$cli"
array="$(sbatch --parsable -c 1 --array=0-3 "$src/scripts/slurm/treerecon-array.sbatch" 4 "$work/m.csv" "$work/array")"
array="${array%%;*}"
# Shard 2 of 4 holds jobs 3, 7, 11, 15 and 19: kill its task after its first job, before its last.
shard2=(s03 s07 s11 s15 s19)
killed=0
for _ in $(seq 1 6000); do
  n=0
  for id in "${shard2[@]}"; do [ -f "$work/array/$id/status.json" ] && n=$((n + 1)); done
  if [ "$n" -ge 1 ] && [ "$n" -lt 5 ]; then
    scancel "${array}_2"
    killed=1
    echo "killed task 2 after $n of its 5 jobs"
    break
  fi
  [ "$n" -ge 5 ] && break
  sleep 0.02
done
[ "$killed" = 1 ] || fail "task 2 finished (or never started) before it could be killed"
for _ in $(seq 1 3000); do
  [ -z "$(squeue -h -j "$array" 2>/dev/null)" ] && break
  sleep 0.1
done
[ -z "$(squeue -h -j "$array" 2>/dev/null)" ] || fail "the array job did not finish"
missing=0
for id in "${shard2[@]}"; do [ -f "$work/array/$id/status.json" ] || missing=$((missing + 1)); done
[ "$missing" -ge 1 ] || fail "the killed task left no job unfinished"
if "$cli" batch "$work/m.csv" -o "$work/array" --merge --quiet 2>/dev/null; then
  fail "merge succeeded although task 2 was killed"
fi

# Resubmit the killed task, then the merge after it.
again="$(sbatch --parsable -c 1 --array=2 "$src/scripts/slurm/treerecon-array.sbatch" 4 "$work/m.csv" "$work/array")"
again="${again%%;*}"
merge="$(sbatch --parsable --dependency=afterany:"$again" "$src/scripts/slurm/treerecon-merge.sbatch" "$work/m.csv" "$work/array")"
merge="${merge%%;*}"
for _ in $(seq 1 3000); do
  [ -z "$(squeue -h -j "$again,$merge" 2>/dev/null)" ] && break
  sleep 0.1
done
[ -f "$work/array/summary.csv" ] || fail "the merge job wrote no summary.csv"
log="$(ls "$work"/treerecon-merge-"$merge".log)"
grep -q "20 jobs, 20 done, 0 failed, 0 not run yet" "$log" || fail "merge: $(cat "$log")"
resumed="$(ls "$work"/treerecon-"$again"_2.log)"
grep -q "up to date" "$resumed" || true

# Complete and identical to the serial run: every mesh and table, and the summary's figures.
for i in $(seq -w 1 20); do
  for f in "s$i.glb" "s$i.csv" "s${i}_tree.csv"; do
    cmp -s "$work/serial/s$i/$f" "$work/array/s$i/$f" || fail "s$i/$f differs from the serial run"
  done
done
cut -d, -f1-5,9- "$work/serial/summary.csv" > "$work/a.csv"
cut -d, -f1-5,9- "$work/array/summary.csv" > "$work/b.csv"
cmp -s "$work/a.csv" "$work/b.csv" || fail "summary.csv differs from the serial run: $(diff "$work/a.csv" "$work/b.csv" | head)"
# The resubmitted task ran only the jobs the kill interrupted.
ran="$(grep -o '[0-9]* ran' "$resumed" | head -1 | cut -d' ' -f1)"
[ "$ran" -eq "$missing" ] || fail "the resubmitted task ran $ran jobs, $missing were unfinished"
echo "PASS: 20 jobs in 4 array tasks, task 2 killed and resubmitted ($missing jobs redone), merge complete, outputs identical to the serial run"
