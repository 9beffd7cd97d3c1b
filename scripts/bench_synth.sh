#!/usr/bin/env bash
# Throughput and disk use of `msos synth` at 640x480 with the release binary, v1 (the baseline)
# and v2 (without and with the photo bank) measured in the same run:
#
#   scripts/bench_synth.sh [FRAMES [PHOTOS_DIR [BINARY]]]
#
# FRAMES (default 400) per style, as FRAMES/4 scenes x 4 views, REAL275 intrinsics, seed 77, into
# a temporary folder that is removed afterwards. PHOTOS_DIR defaults to work/photos (made by
# scripts/photo_bank/build.sh); the photo row is skipped, saying so, when it does not exist.
# Prints per row: frames/s (wall, all cores rayon uses), MB per 1000 frames, the load average.
# Photo-bank loading is timed apart (msos prints it) and not counted in frames/s.
set -euo pipefail
cd "$(dirname "$0")/.."

frames=${1:-400}
photos=${2:-work/photos}
bin=${3:-target/release/msos}
if [[ ! -x "$bin" ]]; then
  echo "bench_synth: no executable $bin (run: cargo build --release)" >&2
  exit 1
fi
scenes=$(( (frames + 3) / 4 ))
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

run() {
  local name=$1
  shift
  local out="$tmp/$name"
  local log
  log=$("$bin" synth --out "$out" --scenes "$scenes" --frames-per-scene 4 --seed 77 --intrinsics real "$@" 2>&1)
  local line
  line=$(grep '^wrote' <<<"$log")
  local fps
  fps=$(sed -E 's/.*\(([0-9.]+) frames\/s\).*/\1/' <<<"$line")
  local bytes
  bytes=$(du -sb "$out" | cut -f1)
  local per_1000
  per_1000=$(python3 -c "print(f'{$bytes / ($scenes * 4) * 1000 / 1e6:.0f}')")
  printf '%-22s %8s frames/s  %6s MB/1000 frames  load %s\n' "$name" "$fps" "$per_1000" "$(cut -d' ' -f1-3 /proc/loadavg)"
  grep '^loaded' <<<"$log" | sed 's/^/                       /' || true
  rm -rf "$out"
}

echo "msos synth, $((scenes * 4)) frames per row, 640x480, $(nproc) cores"
run v1 --style v1
run v2_procedural --style v2
if [[ -d "$photos" ]]; then
  run v2_photos --style v2 --photos "$photos"
  run v2_photos_focal --style v2 --photos "$photos" --focal-px 400:1600
else
  echo "v2_photos              skipped: no photo bank at $photos (bash scripts/photo_bank/build.sh)"
fi
