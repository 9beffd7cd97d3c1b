#!/usr/bin/env bash
# Reproduces the shipped models from nothing: synthetic data, training shards, training, export,
# and the validation figures of models/README.md. CPU only; about an hour on 2 cores.
#
#   bash scripts/train_all.sh [WORK_DIR]        (default WORK_DIR: ./work)
#
# Environment: SCENES / FRAMES (training set size), VAL_SCENES, EPOCHS_* to shorten or lengthen.
# Needs the training venv (see scripts/train.py) at .venv/.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-work}
scenes=${SCENES:-240}
frames=${FRAMES:-8}
val_scenes=${VAL_SCENES:-30}
train_seed=1
val_seed=1001
py=.venv/bin/python
[[ -x $py ]] || { echo "no .venv: python3 -m venv .venv && .venv/bin/pip install torch numpy safetensors onnx onnxruntime==1.32.0" >&2; exit 1; }

bash scripts/setup.sh
cargo build --release --locked
msos=target/release/msos

$msos synth --out "$work/synth_train" --split train --scenes "$scenes" --frames-per-scene "$frames" --seed $train_seed
$msos synth --out "$work/synth_val" --split val --scenes "$val_scenes" --frames-per-scene 4 --seed $val_seed
$msos crops "$work/synth_train" --split train --out "$work/crops" --size 96

# One model at a time: two training processes on two cores slow each other down tenfold.
$py scripts/train.py --model msos --data "$work/crops" --out "$work/runs/msos" --epochs "${EPOCHS_MSOS:-14}"
$py scripts/train.py --model nocs --data "$work/crops" --out "$work/runs/nocs" --epochs "${EPOCHS_NOCS:-10}"
$py scripts/train.py --model detector --data "$work/crops" --out "$work/runs/detector" --epochs "${EPOCHS_DETECTOR:-12}" --batch 8

for m in msos nocs detector; do
  $py scripts/export_onnx.py --checkpoint "$work/runs/$m/last.pt" --out "models/$m.onnx"
done
$msos check-models "$work/synth_val" --split val --models models --json "$work/val_metrics.json"
sha256sum models/*.onnx
