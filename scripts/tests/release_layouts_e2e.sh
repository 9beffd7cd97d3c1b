#!/usr/bin/env bash
# The training loop on the NOCS release layouts, end to end on a tiny set (issue 14 item 3):
# msos synth -> the CAMERA25 and REAL275 layouts (scripts/tests/synth_to_nocs_release.py) ->
# msos crops over each -> one training step of every network (scripts/train.py) -> ONNX export
# (the NOCS network with each head) -> int8 copies (scripts/quantize_onnx.py) -> msos batch (GT masks, so every network runs) and msos predict (the exported detector) with
# the exported models. Checks that it all runs and reads back, not accuracy (one step).
#
#   bash scripts/tests/release_layouts_e2e.sh        (MSOS=path/to/msos, default target/release/msos)
#
# Needs the training venv (.venv with torch: scripts/train.py says how), so it is not part of
# scripts/test.sh (CI installs no torch); tests/integration/nocs_layouts.rs covers everything
# before the training step. About a minute on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../.."
py=.venv/bin/python
msos=${MSOS:-target/release/msos}
[[ -x $py ]] || { echo "no .venv (the training venv): see scripts/train.py" >&2; exit 1; }
[[ -x $msos ]] || { echo "no $msos: cargo build --release" >&2; exit 1; }
$py -m unittest scripts/tests/test_nocs_bins.py scripts/tests/test_quantize.py scripts/tests/test_training_io.py
w=$(mktemp -d)
trap 'rm -rf "$w"' EXIT
$msos synth --out "$w/synth" --split train --scenes 2 --frames-per-scene 2 --seed 41 >/dev/null
for layout in camera25 real275; do
  data="$w/$layout"
  python3 scripts/tests/synth_to_nocs_release.py "$w/synth" train "$data" --layout "$layout"
  $msos crops "$data" --layout "$layout" --split train --out "$data/shards" --size 96
  for net in msos nocs refine detector2; do
    # The REAL275 layout's NOCS network has the binned head (classification), CAMERA25's regresses.
    extra=()
    [[ $layout == real275 && $net == nocs ]] && extra=(--nocs-bins 32 --mug-handle-symmetry)
    $py scripts/train.py --model "$net" --data "$data/shards" --out "$data/runs/$net" --epochs 1 --batch 4 --threads 2 \
      "${extra[@]}" >"$data/train_$net.log"
    tail -n 1 "$data/train_$net.log"
  done
  mkdir -p "$data/models"
  for net in msos nocs refine; do
    $py scripts/export_onnx.py --checkpoint "$data/runs/$net/last.pt" --out "$data/models/$net.onnx" >/dev/null
  done
  $py scripts/export_onnx.py --checkpoint "$data/runs/detector2/last.pt" --out "$data/models/detector.onnx" >/dev/null
  $msos batch "$data" --layout "$layout" --split train --out "$data/batch" --detections gt --models "$data/models" --shape-samples 500
  $msos eval "$data/batch/results.jsonl" --iou legacy | head -n 4
  # Int8 copies (scripts/quantize_onnx.py), calibrated on the same shards; msos reads them under
  # the float models' contracts. The detector here is detector/2, which stays float.
  mkdir -p "$data/models_int8"
  for net in msos nocs refine; do
    $py scripts/quantize_onnx.py --model "$data/models/$net.onnx" --out "$data/models_int8/$net.onnx" \
      --calibration "$data/shards" --samples 4 --check 2 >"$data/quantize_$net.log" 2>&1
    grep '^wrote' "$data/quantize_$net.log"
  done
  cp "$data/models/detector.onnx" "$data/models_int8/"
  $msos batch "$data" --layout "$layout" --split train --out "$data/batch_int8" --detections gt --models "$data/models_int8" --shape-samples 500
  case $layout in
    camera25) image="$data/CAMERA/train/00000/0000_color.png"; k=camera ;;
    real275) image="$data/Real/train/scene_1/0000_color.png"; k=real ;;
  esac
  code=0
  $msos predict "$image" --intrinsics "$k" --models "$data/models" --out "$data/predict" || code=$?
  [[ $code -eq 0 || $code -eq 3 ]] || { echo "$layout: msos predict exited $code" >&2; exit 1; }
  [[ -f "$data/predict/0000_color.json" ]] || { echo "$layout: no prediction written" >&2; exit 1; }
  echo "$layout: crops -> training -> export -> batch and predict with the exported models: ok"
done
