#!/usr/bin/env bash
# The gather step after a batch.sbatch array (scripts/slurm/submit.sh queues it with
# --dependency=afterany on the array): `msos batch ROOT --split SPLIT --out OUT --resume
# [options]` over all frames. When every shard finished it finds every frame recorded, runs
# none, and rebuilds results.jsonl, summary.json and index.html from the records, in the split's
# frame order; frames a failed shard left out it runs itself, so the folder ends complete. It
# must get the same msos batch options as the array (batch.json refuses others).
#
#   sbatch --dependency=afterany:ARRAY_JOB gather.sbatch ROOT SPLIT OUT [msos batch options...]
#SBATCH --job-name=msos-gather
#SBATCH --open-mode=append
set -euo pipefail
if [[ $# -lt 3 ]]; then
  echo "usage: sbatch gather.sbatch ROOT SPLIT OUT [msos batch options...]" >&2
  exit 2
fi
root=$1 split=$2 out=$3
shift 3
echo "gather.sbatch: job ${SLURM_JOB_ID:-?} on $(hostname): gathering $out"
exec "${MSOS:-msos}" batch "$root" --split "$split" --out "$out" --resume "$@"
