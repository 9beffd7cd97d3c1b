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
# The networks' own validation set (models/README.md, "Accuracy on the validation set"): v1 with the
# CAMERA25 intrinsics the models were trained with, the set `scripts/train_all.sh` validates on.
[[ -f $work/v1_camera/synth.json ]] || $msos synth --out "$work/v1_camera" --split val --scenes 30 --frames-per-scene 4 --seed 1001 --style v1
# The accuracy regression test's set (tests/integration/accuracy.rs makes the same one in the test
# and reads its floors from the regression_*.json written below).
[[ -f $work/regression/synth.json ]] || $msos synth --out "$work/regression" --split val --scenes 5 --frames-per-scene 4 --seed 7003 --intrinsics real --style v1

# The first detector, detector/1 (models/detector1/), with the other shipped models, for its row.
det1_models=$work/models_detector1
mkdir -p "$det1_models"
cp models/msos.onnx models/nocs.onnx models/refine.onnx "$det1_models/"
cp models/detector1/detector.onnx "$det1_models/detector.onnx"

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

# The regression test's three modes, exactly as the test runs them.
run regression_rgb_gt regression --detections gt
run regression_rgbod_gt regression --detections gt --rgb-od
run regression_rgb_detector regression --detections model

for set in v1 v2; do
  run "${set}_oracle" $set --detections gt --nocs gt --depth observed
  run "${set}_rgb_gt" $set --detections gt
  run "${set}_rgb_detector" $set --detections model
  run "${set}_rgb_detector1" $set --detections model --models "$det1_models"
  run "${set}_rgbod_gt" $set --detections gt --rgb-od
  run "${set}_rgb_gt_no_refine" $set --detections gt --no-refine
  run "${set}_rgb_gt_mirror_tta" $set --detections gt --mirror-tta
  run "${set}_rgbod_gt_mirror_tta" $set --detections gt --rgb-od --mirror-tta
done
if [[ -z ${ONLY:-} ]]; then
  $msos check-models "$work/v1_camera" --split val --models models --json "$out/check_models_v1_camera.json" \
    --positives tests/data/photos/positives/annotations.json >/dev/null
  $msos check-models "$work/v1_camera" --split val --models models --mirror-tta --json "$out/check_models_v1_camera_mirror_tta.json" >/dev/null
  for d in default detector1; do
    models=models; [[ $d == detector1 ]] && models=$det1_models
    $msos check-models "$work/v2" --split val --models "$models" --detector-only --json "$out/check_detector_${d}_v2.json" \
      --negatives tests/data/photos/negatives --positives tests/data/photos/positives/annotations.json >/dev/null
  done
fi

python3 - "$out" <<'EOF'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
cols = ["3D25", "3D50", "3D75", "5deg5cm", "10deg5cm", "10deg10cm", "10deg", "10cm"]
rows = [("oracle (checks the plumbing)", "oracle"), ("RGB, GT masks", "rgb_gt"), ("RGB, default detector (detector/2)", "rgb_detector"),
        ("RGB, detector/1 (models/detector1/)", "rgb_detector1"),
        ("RGB-OD, GT masks", "rgbod_gt"), ("RGB, GT masks, no mesh refinement", "rgb_gt_no_refine"),
        ("RGB, GT masks, mirror test-time augmentation", "rgb_gt_mirror_tta"),
        ("RGB-OD, GT masks, mirror test-time augmentation", "rgbod_gt_mirror_tta")]
for s in ["v1", "v2"]:
    print(f"\nset {s}: mean AP over the six classes, %\n")
    print("| run | `msos batch …` | " + " | ".join(cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    for label, name in rows:
        d = json.load(open(out / f"{s}_{name}.json"))
        args = d["args"].replace(str(out.parent.parent / "work"), "work")
        print(f"| {label} | `{args}` | " + " | ".join(f"{d['mean_ap_percent'][c]:.1f}" for c in cols) + " |")
    gt = json.load(open(out / f"{s}_rgb_gt.json"))["mean_ap_percent"]
    for name, label in [("rgb_detector", "Default detector (detector/2)"), ("rgb_detector1", "detector/1")]:
        det = json.load(open(out / f"{s}_{name}.json"))["mean_ap_percent"]
        print(f"\n{label} / GT masks: " + ", ".join(f"{c} {100 * det[c] / gt[c]:.0f} %" for c in ["3D25", "3D50", "10deg10cm"] if gt[c] > 0))

# models/README.md, "Which detector is the default": both detectors on both sets.
checks = {d: json.load(open(out / f"check_detector_{d}_v2.json")) for d in ["default", "detector1"]}
camera = json.load(open(out / "check_models_v1_camera.json"))
print("\n| set | detector | 3D25 | 3D50 | 10°10cm | mask recall / precision at IoU 0.5 | detections per real negative photo |")
print("|---|---|---|---|---|---|---|")
for s, set_label in [("v1", "v1"), ("v2", "v2 with photos")]:
    first = json.load(open(out / f"{s}_rgb_gt.json"))
    size = f" ({first['num_images']} frames, {sum(first['num_gt_per_class'].values())} objects)"
    for name, d, label in [("rgb_detector", "default", "detector/2 (default)"), ("rgb_detector1", "detector1", "detector/1")]:
        m = json.load(open(out / f"{s}_{name}.json"))["mean_ap_percent"]
        r = checks[d]["real_photos"]
        if s == "v2":
            masks = f"{checks[d]['detector_recall_at_iou50']:.3f} / {checks[d]['detector_precision_at_iou50']:.3f}"
        elif d == "default":
            masks = f"{camera['detector_recall_at_iou50']:.3f} / {camera['detector_precision_at_iou50']:.3f} (on the CAMERA-K v1 set)"
        else:
            masks = "—"
        negatives = f"{r['negative_detections_per_photo']:.3g} ({r['negative_detections']} in {r['negative_photos']} photos)"
        row_set = set_label + size if d == "default" else set_label
        print(f"| {row_set} | {label} | {m['3D25']:.1f} | {m['3D50']:.1f} | {m['10deg10cm']:.1f} | {masks} | {negatives} |")
c = json.load(open(out / "check_models_v1_camera.json"))
spread = lambda s: f"median **{s['median']:.3f}**, p90 {s['p90']:.3f}"
print(f"\ncheck-models, v1 set with CAMERA25 intrinsics ({c['frames']} frames, {c['gt_instances']} GT instances)\n")
print("| metric | value | first target (issue) |\n|---|---|---|")
print(f"| depth Z relative error, {c['depth_rel_error']['count']} crops | {spread(c['depth_rel_error'])} | median ≤ 0.10{' — **not met**' if c['depth_rel_error']['median'] > 0.10 else ''} |")
print(f"| radius R relative error (`R = r_norm·Z`) | {spread(c['radius_rel_error'])} | median ≤ 0.10{' — **not met**' if c['radius_rel_error']['median'] > 0.10 else ''} |")
print(f"| radius R relative error after the lifting's box fit (what `msos predict` uses) | {spread(c['lifted_radius_rel_error']).replace('**', '')} | — |")
print(f"| voxel IoU (mean) | {c['voxel_iou_mean']:.3f} | — |")
print(f"| mesh chamfer ×10³ (normalised view frame, unit = box diagonal; 10k samples each), cubified → refined | {1e3 * c['chamfer_cubified_mean']:.3f} → **{1e3 * c['chamfer_refined_mean']:.3f}** | — |")
print(f"| mesh normal consistency, cubified → refined | {c['normal_consistency_cubified_mean']:.3f} → {c['normal_consistency_refined_mean']:.3f} | — |")
print(f"| NOCS error, symmetry-aware (mean, NOCS units) | **{c['nocs_error_mean']:.4f}** | ≤ 0.08 |")
print(f"| detector recall at mask IoU 0.5 (all {c['gt_instances']} GT) | **{c['detector_recall_at_iou50']:.3f}** | ≥ 0.9{' — **not met**' if c['detector_recall_at_iou50'] < 0.9 else ''} |")
print(f"| detector recall at mask IoU 0.5, GT ≥ 1000 px ({c['large_gt_instances']}) | {c['detector_recall_at_iou50_large']:.3f} | — |")
print(f"| detector precision at mask IoU 0.5 ({c['detections']} detections) | {c['detector_precision_at_iou50']:.3f} | — |")
print(f"| detector mean best mask IoU per GT | {c['detector_mean_best_mask_iou']:.3f} | — |")
t = json.load(open(out / "check_models_v1_camera_mirror_tta.json"))
print(f"\nwith --mirror-tta: Z median {t['depth_rel_error']['median']:.3f} (p90 {t['depth_rel_error']['p90']:.3f}), R {t['radius_rel_error']['median']:.3f}, "
      f"lifted R {t['lifted_radius_rel_error']['median']:.3f}, voxel IoU {t['voxel_iou_mean']:.3f}, chamfer x1e3 {1e3 * t['chamfer_cubified_mean']:.3f} -> "
      f"{1e3 * t['chamfer_refined_mean']:.3f}, normal consistency {t['normal_consistency_cubified_mean']:.3f} -> {t['normal_consistency_refined_mean']:.3f}")

# The regression test's table: measured, and in brackets the floors the test derives from these
# JSON files (measured − max(2, 10 %)) for the columns it checks.
checked = {"rgb_gt": ["3D25", "3D50", "10deg10cm", "10cm"], "rgbod_gt": ["3D50", "3D75", "5deg5cm", "10deg5cm"],
           "rgb_detector": ["3D25", "3D50", "10deg10cm", "10cm"]}
labels = {"rgb_gt": "RGB, GT masks (`--detections gt`)", "rgbod_gt": "RGB-OD, GT masks (`--rgb-od`)", "rgb_detector": "RGB, shipped detector (`--detections model`)"}
rcols = ["3D25", "3D50", "3D75", "5deg5cm", "10deg5cm", "10deg10cm", "10cm"]
d = json.load(open(out / "regression_rgb_gt.json"))
print(f"\nregression set ({d['num_images']} frames, {sum(d['num_gt_per_class'].values())} GT objects)\n")
print("| run | 3D25 | 3D50 | 3D75 | 5°5cm | 10°5cm | 10°10cm | 10cm |\n|---|---|---|---|---|---|---|---|")
for run, label in labels.items():
    m = json.load(open(out / f"regression_{run}.json"))["mean_ap_percent"]
    cell = lambda c: f"{m[c]:.1f} (floor {m[c] - max(2, 0.1 * m[c]):.1f})" if c in checked[run] else f"{m[c]:.1f}"
    print(f"| {label} | " + " | ".join(cell(c) for c in rcols) + " |")

bins = [b for b in checks["default"]["detector_calibration"] if b["detections"] > 0]
print("\ndetector/2's precision per score bin on the v2 set: " + ", ".join(f"{b['precision_at_iou50']:.2f} at {b['score_from']:g}–{b['score_to']:g}" for b in bins))
for d in ["default", "detector1"]:
    c = json.load(open(out / f"check_detector_{d}_v2.json"))
    r = c["real_photos"]
    print(f"\ncheck-models --detector-only, {d} (v2 set): recall {c['detector_recall_at_iou50']:.3f}, precision {c['detector_precision_at_iou50']:.3f}, "
          f"mean best IoU {c['detector_mean_best_mask_iou']:.3f}; real negatives {r['negative_detections']} in {r['negative_photos']} photos "
          f"({r['negative_detections_per_photo']:.3f} per photo); real positives recall {r['positive_recall_at_iou50']:.3f} ({r['positive_objects']} objects)")
objects = json.load(open(out / "check_models_v1_camera.json")).get("real_positive_objects", [])
if objects:
    print("\nreal photographs, hand-drawn masks (tests/data/photos/positives; RGB, intrinsics from EXIF or the guess)\n")
    print("| photo | class | measure | predicted | real range | view elevation read / predicted | angle to up | roll |\n|---|---|---|---|---|---|---|---|")
    mm = lambda m: f"{1e3 * m:.0f} mm"
    for o in objects:
        u = o["upright"] or {}
        print(f"| `{o['file_name']}` | {o['category']} | {o['measure']} | {mm(o['measure_m'])} | {mm(o['range_m'][0])}–{mm(o['range_m'][1])} | "
              f"{o['view_elevation_deg']:.0f}° / {u.get('elevation_deg', float('nan')):.0f}° | {u.get('angle_to_up_deg', float('nan')):.1f}° | {u.get('roll_deg', float('nan')):+.1f}° |")
EOF
