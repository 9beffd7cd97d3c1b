#!/usr/bin/env bash
# scripts/slurm/ on a real Slurm (issue 13 item 4): Debian's slurm-wlm (slurmctld + slurmd) and
# munge, started on this machine as one node for the test and stopped after it. A 4-task array
# of `msos batch` over a small synth set, with one task killed while it runs and requeued
# (`scontrol requeue`), then the gather job; the gathered results.jsonl must be byte-identical
# to a one-process run's. Not part of scripts/test.sh (it installs packages and starts daemons).
#
#   bash scripts/tests/slurm_e2e.sh        (root, or slurm-wlm and munge installed)
#
# Needs target/release/msos (cargo build --release). Prints what it did and exits non-zero on
# the first mismatch.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD
msos=${MSOS:-$repo/target/release/msos}
[[ -x $msos ]] || { echo "slurm_e2e: no $msos (cargo build --release)" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
    echo "slurm_e2e: installing slurm-wlm and munge (Debian)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null
  else
    echo "slurm_e2e: needs slurmctld, slurmd and munged (apt-get install slurm-wlm munge)" >&2
    exit 1
  fi
fi

work=$(mktemp -d /tmp/msos_slurm.XXXX)
conf=$work/etc
mkdir -p "$conf" "$work/state" "$work/spool" "$work/log" "$work/munge"
node=$(hostname -s)
cpus=$(nproc)
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  if [[ ${KEEP:-0} != 1 ]]; then rm -rf "$work"; else echo "slurm_e2e: kept $work"; fi
}
trap cleanup EXIT

# munge: its own key, socket and state under $work (no system service touched).
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge/munge.key"
munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" --seed-file="$work/munge/seed"
pids+=("$(cat "$work/munge/munged.pid")")

cat > "$conf/slurm.conf" <<CONF
ClusterName=msostest
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/socket
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobRequeue=1
SlurmctldPort=${SLURMCTLD_PORT:-16817}
SlurmdPort=${SLURMD_PORT:-16818}
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
NodeName=$node CPUs=$cpus State=UNKNOWN
PartitionName=msostest Nodes=$node Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf/slurm.conf
slurmctld -D -i -f "$SLURM_CONF" &>"$work/log/slurmctld.out" &
pids+=($!)
slurmd -D -f "$SLURM_CONF" &>"$work/log/slurmd.out" &
pids+=($!)
for _ in $(seq 100); do
  sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
  sleep 0.2
done
sinfo -h -o "%P %t %N %c" | sed 's/^/slurm_e2e: sinfo: /'
sinfo -h -o %t | grep -qE '^(idle|mix|alloc)' || { echo "slurm_e2e: the node did not come up" >&2; tail -20 "$work"/log/*; exit 1; }

# A small synth set; the one-process reference.
data=$work/data
"$msos" synth --out "$data" --scenes 12 --frames-per-scene 2 --seed 21 --split val --intrinsics real >/dev/null
options=(--detections gt --outputs json --shape-samples 2000)
"$msos" batch "$data" --split val --out "$work/one" "${options[@]}" >/dev/null
echo "slurm_e2e: one process: $(wc -l < "$work/one/results.jsonl") records"

# The array (1 CPU per task, so all 4 can be queued on a small node) and the gather job.
out=$work/array
export MSOS=$msos
SBATCH_OPTIONS="--cpus-per-task=1" bash scripts/slurm/submit.sh 4 "$data" val "$out" "${options[@]}" | tee "$work/submit.txt"
array=$(sed -n 's/^array \([0-9]*\) .*/\1/p' "$work/submit.txt")
gather=$(sed -n 's/.*gather \([0-9]*\);.*/\1/p' "$work/submit.txt")

# Kill task 1 while it runs, once the array has written a record, and requeue it.
killed=0
for _ in $(seq 600); do
  state=$(squeue -h -j "${array}_1" -o %T 2>/dev/null || true)
  records=$( (find "$out/records" -name '*.json' 2>/dev/null || true) | wc -l)
  if [[ $state == RUNNING && $records -ge 1 ]]; then
    scontrol requeue "${array}_1"
    # Slurm holds a requeued job back (its begin time moves ~3 min ahead, reason BeginTime);
    # once it is pending again, let it start as soon as it can, as an operator would.
    for _ in $(seq 100); do
      [[ $(squeue -h -j "${array}_1" -o %r 2>/dev/null || true) == BeginTime ]] && break
      sleep 0.1
    done
    scontrol update JobId="${array}_1" StartTime=now
    killed=1
    echo "slurm_e2e: requeued task ${array}_1 while it ran ($records records in the folder)"
    break
  fi
  [[ -z $state ]] && break
  sleep 0.1
done
[[ $killed == 1 ]] || { echo "slurm_e2e: task 1 finished before it could be killed; make the set larger" >&2; exit 1; }

for _ in $(seq 1200); do
  [[ -z $(squeue -h -j "$array,$gather" 2>/dev/null) ]] && break
  sleep 0.25
done
[[ -z $(squeue -h -j "$array,$gather" 2>/dev/null) ]] || { echo "slurm_e2e: jobs still queued after 5 minutes" >&2; squeue; exit 1; }
grep -h "restart" "$out"/slurm/batch_*_1.log | sed 's/^/slurm_e2e: task 1 log: /'
restarts=$(grep -c "restart" "$out"/slurm/batch_*_1.log)
[[ $restarts -ge 2 ]] || { echo "slurm_e2e: task 1 ran $restarts time(s); the requeue did not happen" >&2; exit 1; }
grep -q "gathering" "$out"/slurm/gather_*.log || { echo "slurm_e2e: the gather job did not run" >&2; cat "$out"/slurm/*.log; exit 1; }
if cmp "$work/one/results.jsonl" "$out/results.jsonl"; then
  echo "slurm_e2e: OK: 4-task array (task 1 killed and requeued) + gather: results.jsonl byte-identical to one process ($(wc -l < "$out/results.jsonl") records)"
else
  echo "slurm_e2e: results.jsonl differs from the one-process run" >&2
  exit 1
fi
