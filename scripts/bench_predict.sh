#!/usr/bin/env bash
# Process-level time of `msos predict` on the README's example command, with the release binary:
# what a user waits for — start-up, loading ONNX Runtime and the models, reading the inputs, the
# pipeline (cold: a fresh process runs every network once) and writing the outputs.
#
#   scripts/bench_predict.sh [--detector] [RUNS [BINARY [EXTRA_ARGS...]]]
#
# RUNS (default 20) timed runs after one untimed run (page cache); BINARY defaults to
# target/release/msos (build it first: cargo build --release); EXTRA_ARGS go to msos predict
# (e.g. --no-refine). --detector leaves out --detections and --sparse-depth, so the shipped
# detector finds the objects.
# Prints the median, min and max wall time, the median of the run's own `timings_ms.total`
# (reading inputs to before writing outputs; from the output JSON), and the machine load.
# The warm, in-process figures and the per-stage split are `cargo bench --bench predict`.
set -euo pipefail
cd "$(dirname "$0")/.."

detector=0
if [[ "${1:-}" == "--detector" ]]; then
  detector=1
  shift
fi
runs=${1:-20}
bin=${2:-target/release/msos}
shift $(( $# < 2 ? $# : 2 ))
if [[ ! -x "$bin" ]]; then
  echo "bench_predict: no executable $bin (run: cargo build --release)" >&2
  exit 1
fi

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
args=(predict examples/scene/color.png --intrinsics examples/scene/K.json --out "$out")
if [[ $detector == 0 ]]; then
  args+=(--detections examples/scene/detections.json --sparse-depth examples/scene/sparse_depth.json)
fi
args+=("$@")

# Exit code 3 (some object failed) is a result, not an error of the benchmark.
run_once() {
  local rc=0
  "$bin" "${args[@]}" > /dev/null || rc=$?
  if [[ $rc != 0 && $rc != 3 ]]; then
    echo "bench_predict: $bin exited with $rc" >&2
    exit 1
  fi
}

run_once
wall_ms=()
total_ms=()
for ((i = 0; i < runs; i++)); do
  start=$(date +%s%N)
  run_once
  end=$(date +%s%N)
  wall_ms+=("$(( (end - start) / 1000 ))")
  total_ms+=("$(grep -o '"total": *[0-9.e+-]*' "$out/color.json" | head -1 | sed 's/.*: *//')")
done

# Median (nearest rank, lower middle for even counts), min and max of microsecond / ms lists.
summary() {
  sort -g | awk '{ v[NR] = $1 } END { printf "median %.1f ms  (min %.1f, max %.1f, n %d)", v[int((NR + 1) / 2)] * SCALE, v[1] * SCALE, v[NR] * SCALE, NR }' SCALE="$1"
}
mode=$([[ $detector == 1 ]] && echo "shipped detector, RGB" || echo "detections + sparse depth from file, RGB-OD")
echo "msos predict, examples/scene ($mode), $bin${*:+ $*}:"
echo "  process wall time:    $(printf '%s\n' "${wall_ms[@]}" | summary 0.001)"
echo "  in-process total:     $(printf '%s\n' "${total_ms[@]}" | summary 1)"
echo "  load: $(uptime | sed 's/.*load average/load average/')  ($(nproc) cores)"
