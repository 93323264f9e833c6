#!/bin/bash
# Gathers the status of every job of a batch into OUT/summary.csv, after its array tasks
# (docs/batch.md). Fails (exit 1) and names the jobs that did not finish, so that
# `sacct` shows whether the campaign is complete:
#   sbatch --dependency=afterany:ARRAY_JOB_ID scripts/slurm/treerecon-merge.sbatch MANIFEST OUT
#SBATCH --job-name=treerecon-merge
#SBATCH --output=treerecon-merge-%j.log
#SBATCH --cpus-per-task=1
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: sbatch --dependency=afterany:ARRAY_JOB_ID $0 MANIFEST OUT" >&2
  exit 1
fi
exec "${TREERECON:-treerecon}" batch "$1" -o "$2" --merge
