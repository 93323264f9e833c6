#!/bin/bash
# Submits a treerecon batch as N array tasks plus the merge that runs after them (docs/batch.md):
#   scripts/slurm/submit.sh N MANIFEST OUT [sbatch options...] [-- treerecon batch options...]
# Prints the two job ids. Example: scripts/slurm/submit.sh 50 trees.csv /scratch/out --time=2:00:00
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: $0 N MANIFEST OUT [sbatch options...] [-- treerecon batch options...]" >&2
  exit 1
fi
here="$(cd "$(dirname "$0")" && pwd)"
shards="$1" manifest="$(realpath "$2")" out="$(realpath -m "$3")"
shift 3
sbatch_opts=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do sbatch_opts+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
array=$(sbatch --parsable --array=0-$((shards - 1)) "${sbatch_opts[@]}" "$here/treerecon-array.sbatch" \
  "$shards" "$manifest" "$out" "$@")
array="${array%%;*}"
merge=$(sbatch --parsable --dependency=afterany:"$array" "$here/treerecon-merge.sbatch" "$manifest" "$out")
echo "array job $array ($shards tasks), merge job ${merge%%;*}"
