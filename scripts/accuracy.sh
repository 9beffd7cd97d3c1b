#!/usr/bin/env bash
# Regenerates the accuracy tables of README.md and models/README.md from nothing but the release
# binary and the shipped models: makes the validation sets (fixed seeds), runs `msos batch` +
# `msos eval --iou legacy` for every row and `msos check-models`, writes each run's figures as
# small JSON into docs/accuracy/ (committed) and prints the tables as markdown.
#
#   bash scripts/accuracy.sh [WORK_DIR]          (default WORK_DIR: ./work/accuracy)
#
# The photo-textured v2 set needs the photo bank (bash scripts/photo_bank/build.sh, into
# work/photos). About 5 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-work/accuracy}
msos=target/release/msos
out=docs/accuracy
[[ -x $msos ]] || { echo "accuracy.sh: build first: cargo build --release" >&2; exit 1; }
[[ -d work/photos ]] || { echo "accuracy.sh: no photo bank in work/photos (bash scripts/photo_bank/build.sh)" >&2; exit 1; }
mkdir -p "$work" "$out"

# The two validation sets: v1 (what the published RGB and RGB-OD rows were first measured on) and
# v2 with real photographs as textures (what the detector is measured on). Seed 1001 is not a
# training seed (training used 1, 2 and 11).
[[ -f $work/v1/synth.json ]] || $msos synth --out "$work/v1" --split val --scenes 30 --frames-per-scene 4 --seed 1001 --intrinsics real --style v1
[[ -f $work/v2/synth.json ]] || $msos synth --out "$work/v2" --split val --scenes 60 --frames-per-scene 2 --seed 1001 --intrinsics real --photos work/photos

# The detector/2 model (models/detector2/) with the other shipped models, for its row.
det2_models=$work/models_detector2
mkdir -p "$det2_models"
cp models/msos.onnx models/nocs.onnx models/refine.onnx "$det2_models/"
cp models/detector2/detector.onnx "$det2_models/detector.onnx"

run() { # run NAME SET BATCH_ARGS...   (ONLY="name ..." reruns just those)
  local name=$1 set=$2
  shift 2
  if [[ -n ${ONLY:-} && " $ONLY " != *" $name "* ]]; then return; fi
  rm -rf "$work/runs/$name"
  $msos batch "$work/$set" --split val --out "$work/runs/$name" --outputs none --shape-samples 0 "$@" >/dev/null
  $msos eval "$work/runs/$name/results.jsonl" --iou legacy --json "$work/runs/$name/metrics.json" >/dev/null
  python3 - "$work/runs/$name/metrics.json" "$out/$name.json" "$*" <<'EOF'
import json, sys
metrics = json.load(open(sys.argv[1]))
keep = {"args": sys.argv[3], "num_images": metrics["num_images"], "num_gt_per_class": metrics["num_gt_per_class"],
        "num_pred_per_class": metrics["num_pred_per_class"], "mean_ap_percent": metrics["summary_percent"]["mean"]}
json.dump(keep, open(sys.argv[2], "w"), indent=1, sort_keys=True)
EOF
}

for set in v1 v2; do
  run "${set}_oracle" $set --detections gt --nocs gt --depth observed
  run "${set}_rgb_gt" $set --detections gt
  run "${set}_rgb_detector" $set --detections model
  run "${set}_rgb_detector2" $set --detections model --models "$det2_models"
  run "${set}_rgbod_gt" $set --detections gt --rgb-od
  run "${set}_rgb_gt_no_refine" $set --detections gt --no-refine
done
if [[ -z ${ONLY:-} ]]; then
  for d in default detector2; do
    models=models; [[ $d == detector2 ]] && models=$det2_models
    $msos check-models "$work/v2" --split val --models "$models" --detector-only --json "$out/check_detector_${d}_v2.json" \
      --negatives tests/data/photos/negatives --positives tests/data/photos/positives/annotations.json >/dev/null
  done
fi

python3 - "$out" <<'EOF'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
cols = ["3D25", "3D50", "3D75", "5deg5cm", "10deg5cm", "10deg10cm", "10deg", "10cm"]
rows = [("oracle (checks the plumbing)", "oracle"), ("RGB, GT masks", "rgb_gt"), ("RGB, default detector (detector/1)", "rgb_detector"),
        ("RGB, detector/2 (models/detector2/)", "rgb_detector2"),
        ("RGB-OD, GT masks", "rgbod_gt"), ("RGB, GT masks, no mesh refinement", "rgb_gt_no_refine")]
for s in ["v1", "v2"]:
    print(f"\nset {s}: mean AP over the six classes, %\n")
    print("| run | `msos batch …` | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for label, name in rows:
        d = json.load(open(out / f"{s}_{name}.json"))
        args = d["args"].replace(str(out.parent.parent / "work"), "work")
        print(f"| {label} | `{args}` | " + " | ".join(f"{d['mean_ap_percent'][c]:.1f}" for c in cols) + " |")
    gt = json.load(open(out / f"{s}_rgb_gt.json"))["mean_ap_percent"]
    for name in ["rgb_detector", "rgb_detector2"]:
        det = json.load(open(out / f"{s}_{name}.json"))["mean_ap_percent"]
        print(f"\n{name} / GT masks: " + ", ".join(f"{c} {100 * det[c] / gt[c]:.0f} %" for c in ["3D25", "3D50", "10deg10cm"] if gt[c] > 0))
for d in ["default", "detector2"]:
    c = json.load(open(out / f"check_detector_{d}_v2.json"))
    r = c["real_photos"]
    print(f"\ncheck-models --detector-only, {d} (v2 set): recall {c['detector_recall_at_iou50']:.3f}, precision {c['detector_precision_at_iou50']:.3f}, "
          f"mean best IoU {c['detector_mean_best_mask_iou']:.3f}; real negatives {r['negative_detections']} in {r['negative_photos']} photos "
          f"({r['negative_detections_per_photo']:.3f} per photo); real positives recall {r['positive_recall_at_iou50']:.3f} ({r['positive_objects']} objects)")
EOF
