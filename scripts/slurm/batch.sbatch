#!/usr/bin/env bash
# One shard of `msos batch` as a task of a Slurm job array; the tasks write into one shared
# output folder, where their records compose. Submit with scripts/slurm/submit.sh, which also
# queues the gather job (gather.sbatch) after the array. By hand:
#
#   sbatch --array=0-7 scripts/slurm/batch.sbatch ROOT SPLIT OUT [msos batch options...]
#
# Task i of an array of N (--array=0-(N-1)) runs `msos batch ROOT --split SPLIT --out OUT
# --shard i/N --resume [options]`: frames k with k mod N = i, skipping those already recorded.
# A task that is killed, preempted or requeued (`scontrol requeue`) therefore goes on where it
# stopped when it runs again; records are written atomically, so nothing half-written is left.
# $MSOS names the binary (default: msos on PATH). OUT must be on a file system every node sees.
#SBATCH --job-name=msos-batch
#SBATCH --requeue
#SBATCH --open-mode=append
set -euo pipefail
if [[ $# -lt 3 ]]; then
  echo "usage: sbatch --array=0-(N-1) batch.sbatch ROOT SPLIT OUT [msos batch options...]" >&2
  exit 2
fi
root=$1 split=$2 out=$3
shift 3
if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
  echo "batch.sbatch: not a job array task (submit with sbatch --array=0-(N-1))" >&2
  exit 2
fi
if [[ ${SLURM_ARRAY_TASK_MIN} -ne 0 || ${SLURM_ARRAY_TASK_STEP:-1} -ne 1 ]]; then
  echo "batch.sbatch: the array must be 0-(N-1) with step 1 (got min ${SLURM_ARRAY_TASK_MIN}, step ${SLURM_ARRAY_TASK_STEP:-1})" >&2
  exit 2
fi
shards=$((SLURM_ARRAY_TASK_MAX + 1))
echo "batch.sbatch: job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} (restart ${SLURM_RESTART_COUNT:-0}) on $(hostname): shard ${SLURM_ARRAY_TASK_ID}/${shards}"
exec "${MSOS:-msos}" batch "$root" --split "$split" --out "$out" --shard "${SLURM_ARRAY_TASK_ID}/${shards}" --resume "$@"
