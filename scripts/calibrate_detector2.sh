#!/usr/bin/env bash
# Calibrates detector/2's foreground margin (`msos.foreground_margin`, models/README.md) on frames
# no model was trained or validated on: for each MARGIN, the detector's mask figures (`msos
# check-models --detector-only`) and the whole pipeline's AP with it (`msos batch --detections
# model` + `msos eval --iou legacy`, the shipped MSOS, NOCS and refinement models) on two
# calibration sets with REAL275 intrinsics, split train (the training objects), seeds 2201 (v1)
# and 2202 (v2 with the photo bank's textures). The validation sets (seed 1001) are left for the
# figures the margin is reported with.
#
#   bash scripts/calibrate_detector2.sh [MODEL] [MARGIN...]
#       (default: models/detector.onnx, margins 0 1 2 2.5 3 3.5 4)
#   WORK=work/calibration   where the sets and runs go
#   NETWORKS=models         the folder of the msos, nocs and refine models to run the pipeline with
#
# Needs the release binary, the photo bank (work/photos) and the venv's onnx. ~1 min a margin.
set -euo pipefail
cd "$(dirname "$0")/.."
model=${1:-models/detector.onnx}
shift || true
margins=("$@")
(( ${#margins[@]} )) || margins=(0 1 2 2.5 3 3.5 4)
work=${WORK:-work/calibration}
networks=${NETWORKS:-models}
msos=target/release/msos
py=.venv/bin/python
[[ -x $msos ]] || { echo "calibrate_detector2.sh: build first: cargo build --release" >&2; exit 1; }
[[ -d work/photos ]] || { echo "calibrate_detector2.sh: no photo bank in work/photos (bash scripts/photo_bank/build.sh)" >&2; exit 1; }
mkdir -p "$work"
[[ -f $work/v1/synth.json ]] || $msos synth --out "$work/v1" --split train --scenes 60 --frames-per-scene 2 --seed 2201 --intrinsics real --style v1 > /dev/null
[[ -f $work/v2/synth.json ]] || $msos synth --out "$work/v2" --split train --scenes 60 --frames-per-scene 2 --seed 2202 --intrinsics real --photos work/photos > /dev/null

echo "| margin | set | mask recall / precision at IoU 0.5 | mean best mask IoU | 3D25 | 3D50 | 10°10cm |"
echo "|---|---|---|---|---|---|---|"
for m in "${margins[@]}"; do
  models=$work/models_$(basename "$networks")_margin_$m
  mkdir -p "$models"
  cp "$networks/msos.onnx" "$networks/nocs.onnx" "$networks/refine.onnx" "$models/"
  $py scripts/set_onnx_metadata.py "$model" "$models/detector.onnx" "msos.foreground_margin=$m"
  for s in v1 v2; do
    run=$work/run_$(basename "$networks")_${m}_$s
    rm -rf "$run"
    $msos check-models "$work/$s" --split train --models "$models" --detector-only --json "$run.check.json" > /dev/null
    $msos batch "$work/$s" --split train --out "$run" --outputs none --shape-samples 0 --models "$models" --detections model > /dev/null 2>&1
    $msos eval "$run/results.jsonl" --iou legacy --json "$run.metrics.json" > /dev/null
    $py - "$m" "$s" "$run.check.json" "$run.metrics.json" <<'PY'
import json, sys
m, s, check, metrics = sys.argv[1], sys.argv[2], json.load(open(sys.argv[3])), json.load(open(sys.argv[4]))
ap = metrics["summary_percent"]["mean"]
print(f"| {m} | {s} | {check['detector_recall_at_iou50']:.3f} / {check['detector_precision_at_iou50']:.3f} | "
      f"{check['detector_mean_best_mask_iou']:.3f} | {ap['3D25']:.1f} | {ap['3D50']:.1f} | {ap['10deg10cm']:.1f} |")
PY
  done
done
