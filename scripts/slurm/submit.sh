#!/usr/bin/env bash
# Runs `msos batch` as a Slurm job array of N shards into one output folder, then the gather
# step; prints the two job ids. Options after OUT go to every `msos batch` (the same for all).
#
#   scripts/slurm/submit.sh N ROOT SPLIT OUT [msos batch options...]
#   e.g. MSOS=$PWD/target/release/msos scripts/slurm/submit.sh 8 data val runs/val --layout real275 --detections gt
#
# Extra sbatch options (partition, time, CPUs per task) go in $SBATCH_OPTIONS, e.g.
# SBATCH_OPTIONS="--partition=cpu --cpus-per-task=4 --time=1:00:00". $MSOS (the msos binary,
# default: msos on PATH) is passed to the jobs. Re-running the same command after a failure
# goes on where the runs stopped (--resume).
set -euo pipefail
if [[ $# -lt 4 ]]; then
  echo "usage: submit.sh N ROOT SPLIT OUT [msos batch options...]" >&2
  exit 2
fi
shards=$1 root=$2 split=$3 out=$4
shift 4
if ! [[ $shards =~ ^[1-9][0-9]*$ ]]; then
  echo "submit.sh: N must be a positive integer, got '$shards'" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
log=$out/slurm
mkdir -p "$log"
# shellcheck disable=SC2086
array=$(sbatch --parsable ${SBATCH_OPTIONS:-} --export=ALL --array="0-$((shards - 1))" \
  --output="$log/batch_%A_%a.log" "$here/batch.sbatch" "$root" "$split" "$out" "$@")
array=${array%%;*}
# shellcheck disable=SC2086
gather=$(sbatch --parsable ${SBATCH_OPTIONS:-} --export=ALL --dependency="afterany:$array" \
  --output="$log/gather_%j.log" "$here/gather.sbatch" "$root" "$split" "$out" "$@")
gather=${gather%%;*}
echo "array $array ($shards shards), gather $gather; logs in $log/"
