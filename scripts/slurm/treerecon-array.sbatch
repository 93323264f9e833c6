#!/bin/bash
# One Slurm array task per shard of a treerecon batch (docs/batch.md):
#   sbatch --array=0-$((N-1)) scripts/slurm/treerecon-array.sbatch N MANIFEST OUT [treerecon batch options]
# Task I runs `treerecon batch MANIFEST -o OUT --shard I/N`: every N-th job from the I-th. A task
# that is killed or preempted loses only its running job: submit the same task again
# (--array=I) and it redoes what had not finished. Then gather: treerecon-merge.sbatch.
# TREERECON: the executable (default: treerecon on PATH); TREERECON_JOBS: jobs at once per task
# (default 1; each job also uses threads, so give the task --cpus-per-task).
#SBATCH --job-name=treerecon
#SBATCH --output=treerecon-%A_%a.log
#SBATCH --cpus-per-task=2
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: sbatch --array=0-\$((N-1)) $0 N MANIFEST OUT [treerecon batch options]" >&2
  exit 1
fi
shards="$1" manifest="$2" out="$3"
shift 3
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "error: $0: not an array task (submit with sbatch --array=0-$((shards - 1)))" >&2
  exit 1
fi
exec "${TREERECON:-treerecon}" batch "$manifest" -o "$out" --shard "$SLURM_ARRAY_TASK_ID/$shards" \
  --jobs "${TREERECON_JOBS:-1}" "$@"
