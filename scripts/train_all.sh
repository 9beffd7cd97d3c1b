#!/usr/bin/env bash
# Reproduces the shipped models from nothing: synthetic data, training shards, training, export,
# and the validation figures of models/README.md. CPU only; about four hours on 2 cores.
#
#   bash scripts/train_all.sh [WORK_DIR]        (default WORK_DIR: ./work)
#
# Environment: SCENES / FRAMES (training set size), VAL_SCENES.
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
[[ -x $py ]] || { echo "no .venv: python3 -m venv .venv && .venv/bin/pip install torch numpy safetensors onnx onnxruntime==1.32.0 pillow" >&2; exit 1; }

bash scripts/setup.sh
cargo build --release --locked
msos=target/release/msos

# mix_sets PREFIX OUT DIR:TAG...: one folder of several sets' PREFIX_*.safetensors shards
# (symlinks, renamed PREFIX_TAG_*) for one training run, with the last set's meta.json, its
# frame and instance counts the sums over the sets (the export records the frames). The mixes
# of the shipped models were made before the sums: their exports got --data-frames.
mix_sets() {
  local prefix=$1 out=$2 pair
  shift 2
  mkdir -p "$out"
  for pair in "$@"; do
    for f in "${pair%:*}/${prefix}"_*.safetensors; do
      ln -sf "$(realpath "$f")" "$out/${prefix}_${pair##*:}_$(basename "$f" | sed "s/^${prefix}_//")"
    done
  done
  $py - "$out/meta.json" "$@" <<'PY'
import json, pathlib, sys
metas = [json.loads((pathlib.Path(p.rsplit(":", 1)[0]) / "meta.json").read_text()) for p in sys.argv[2:]]
mixed = {**metas[-1], "frames": sum(m["frames"] for m in metas), "instances": sum(m["instances"] for m in metas)}
pathlib.Path(sys.argv[1]).write_text(json.dumps(mixed, indent=2))
PY
}

# mix_shards PREFIX OUT DIR_v1 DIR_v2: the two sets as PREFIX_v1_* and PREFIX_v2_*, with the v2
# set's meta.json.
mix_shards() {
  mix_sets "$1" "$2" "$3:v1" "$4:v2"
}

# detector2_finetune RUN EPOCHS LR SEED INIT OUT [TRAIN_ARGS...]: detector/2 trained from the
# export INIT on the detector/2 shards $det2_data (data seeds $det2_seeds) without the object-cell
# weight, exported to OUT.
det2_data=$work/det3/shards_mix det2_seeds=3,13
detector2_finetune() {
  local run=$1 epochs=$2 lr=$3 seed=$4 init=$5 out=$6
  shift 6
  $py scripts/train.py --model detector2 --data "$det2_data" --batch 16 --width 20 --negatives "$work/photos" \
    --negative-fraction 0.2 --threads 2 --object-class-weight 0 --out "$work/runs/$run" --epochs "$epochs" --lr "$lr" \
    --seed "$seed" --init "$init" "$@"
  $py scripts/export_onnx.py --checkpoint "$work/runs/$run/last.pt" --out "$out" --data-seed "$det2_seeds"
}

# detector2_settings IN OUT MARGIN: detector/2's calibrated letterbox and threshold (480, 0.45)
# and foreground MARGIN written into the export's metadata.
detector2_settings() {
  $py scripts/set_onnx_metadata.py "$1" "$2" msos.image_long_side=480 msos.score_threshold=0.45 "msos.foreground_margin=$3"
}

$msos synth --out "$work/synth_train" --split train --scenes "$scenes" --frames-per-scene "$frames" --seed $train_seed --style v1
$msos synth --out "$work/synth_val" --split val --scenes "$val_scenes" --frames-per-scene 4 --seed $val_seed --style v1
$msos crops "$work/synth_train" --split train --out "$work/crops" --size 96 --detector v1
# A second, more varied v1 set (4x the scenes of the first), half of the MSOS and NOCS crops.
$msos synth --out "$work/synth_train2" --split train --scenes 960 --frames-per-scene 2 --seed 2 --style v1

# The photo bank: real photographs as textures for synth v2 (and negatives for detector/2).
bash scripts/photo_bank/build.sh "$work/photos"

# The shipped msos (msos/2) and nocs models: from scratch on the crops of two sets side by side
# (one folder of both sets' shards): synth v2 with photographs and per-frame focal lengths (seed
# 12), and the v1 set of seed 2. The nocs model takes 96 px crops (1 thread, ~38 min); then the
# msos/2 model (shared encoder, trained with a NOCS head it does not export) takes 128 px crops,
# alone with 2 threads (~77 min). A 2-thread process next to anything else slows down many times
# over (docs/architecture.md §6).
$msos synth --out "$work/t12/v2" --split train --scenes 1500 --frames-per-scene 2 --seed 12 \
  --photos "$work/photos" --focal-px 400:1600
$msos crops "$work/t12/v2" --split train --out "$work/t12/crops_v2" --size 96 --detector none
$msos crops "$work/synth_train2" --split train --out "$work/t12/crops_v1" --size 96 --detector none
mix_shards crops "$work/t12/crops_mix" "$work/t12/crops_v1" "$work/t12/crops_v2"
$py scripts/train.py --model nocs --data "$work/t12/crops_mix" --out "$work/runs/nocs_mix" --epochs 6 --lr 2e-3 --threads 1
$msos crops "$work/t12/v2" --split train --out "$work/m2/crops_v2" --size 128 --detector none
$msos crops "$work/synth_train2" --split train --out "$work/m2/crops_v1" --size 128 --detector none
mix_shards crops "$work/m2/mix" "$work/m2/crops_v1" "$work/m2/crops_v2"
$py scripts/train.py --model msos2 --data "$work/m2/mix" --out "$work/m2/runs/msos2" --epochs 6 --lr 2e-3 --threads 2 --seed 0
# Exported now: the refinement's training meshes below are cubified from its predictions.
$py scripts/export_onnx.py --checkpoint "$work/m2/runs/msos2/last.pt" --out models/msos.onnx --data-seed 2,12
# The detector: 10 epochs, then 8 more from those weights with a fresh schedule at lr 1e-3, then
# 12 more at lr 5e-4 (each stage was run after looking at the previous one's validation figures).
$py scripts/train.py --model detector --data "$work/crops" --out "$work/runs/detector" --epochs 10 --batch 8 --threads 2
$py scripts/train.py --model detector --data "$work/crops" --out "$work/runs/detector_ft" --epochs 8 --batch 8 --threads 2 \
  --lr 1e-3 --init "$work/runs/detector/last.pt"
$py scripts/train.py --model detector --data "$work/crops" --out "$work/runs/detector_ft2" --epochs 12 --batch 8 --threads 2 \
  --lr 5e-4 --init "$work/runs/detector_ft/last.pt"

# The detector/2 model (models/detector.onnx, the default): both looks, synth v2 with real photographs as
# textures and per-frame focal lengths (seed 13) and v1 (seed 3), plus the photo bank's
# photographs as pure negatives (none shows the six classes). Three stages, each run after
# reading the previous one's figures (models/README.md): 8 epochs at lr 2e-3, then 4 from those
# weights at lr 7e-4, then 4 at lr 4e-4, the object cells' cross-entropy weighted 2 throughout.
$msos synth --out "$work/det3/v2" --split train --scenes 900 --frames-per-scene 4 --seed 13 \
  --photos "$work/photos" --focal-px 400:1600
$msos synth --out "$work/det3/v1" --split train --scenes 480 --frames-per-scene 4 --seed 3 --style v1
for set in v1 v2; do
  $msos crops "$work/det3/$set" --split train --out "$work/det3/shards_$set" --no-instances
done
mix_shards detector2 "$work/det3/shards_mix" "$work/det3/shards_v1" "$work/det3/shards_v2"
det2=(--model detector2 --data "$work/det3/shards_mix" --batch 16 --width 20 --negatives "$work/photos"
      --negative-fraction 0.2 --threads 2 --object-class-weight 2)
$py scripts/train.py "${det2[@]}" --out "$work/runs/detector2" --epochs 8 --lr 2e-3
$py scripts/train.py "${det2[@]}" --out "$work/runs/detector2_s2" --epochs 4 --lr 7e-4 --init "$work/runs/detector2/last.pt"
$py scripts/train.py "${det2[@]}" --out "$work/runs/detector2_s3" --epochs 4 --lr 4e-4 --init "$work/runs/detector2_s2/last.pt"

# The refinement's two sets (v2 seed 14, v1 seed 4), which no network had been trained on when
# the refinement first was; later the NOCS and MSOS fine-tunes below used them too.
$msos synth --out "$work/r2/v2" --split train --scenes 1200 --frames-per-scene 2 --seed 14 \
  --photos "$work/photos" --focal-px 400:1600
$msos synth --out "$work/r2/v1" --split train --scenes 800 --frames-per-scene 2 --seed 4 --style v1

# Not shipped (models/README.md, "NOCS: classification into bins against regression"): the NOCS
# head compared on the refinement's crops (without --coarse-from), torch seed 0, 6 epochs each:
#   $msos crops "$work/r2/$set" --split train --out "$work/nocs_ab/crops_$set" --size 96 --detector none   (v1, v2; mixed into mix96)
#   $py scripts/train.py --model nocs --data "$work/nocs_ab/mix96" --out ... --epochs 6 --lr 2e-3 --threads 1 --seed 0 \
#     [--nocs-bins 32] [--mug-handle-symmetry]
#   $py scripts/export_onnx.py --checkpoint .../last.pt --out .../nocs.onnx [--nocs-decode peak|mean]

# The shipped nocs model (2026-12-21): the regression head from scratch on the refinement's sets
# (seeds 4, 14), then fine-tuned on those and the seed 2 / 12 sets together (models/README.md,
# "NOCS: longer training on four sets"); 32 + 50 min on 2 cores.
for set in v1 v2; do
  $msos crops "$work/r2/$set" --split train --out "$work/nocs_ab/crops_$set" --size 96 --detector none
done
mix_shards crops "$work/nocs_ab/mix96" "$work/nocs_ab/crops_v1" "$work/nocs_ab/crops_v2"
$py scripts/train.py --model nocs --data "$work/nocs_ab/mix96" --out "$work/nocs_ab/bins0" --epochs 6 --lr 2e-3 --threads 1 --seed 0
mix_sets crops "$work/t12/mix4" "$work/nocs_ab/crops_v1:r2v1" "$work/nocs_ab/crops_v2:r2v2" \
  "$work/t12/crops_v1:t12v1" "$work/t12/crops_v2:t12v2"
$py scripts/train.py --model nocs --data "$work/t12/mix4" --out "$work/t12/runs/nocs_ft" --epochs 6 --lr 1e-3 --threads 2 --seed 0 \
  --init "$work/nocs_ab/bins0/last.pt"

# The shipped nocs model (2026-12-23, second session): that one fine-tuned 3 more epochs on the same
# four sets (cut again at 96 px), lr 5e-4, seed 1, from its export; ~100 crops/s, 17 min.
$py scripts/export_onnx.py --checkpoint "$work/t12/runs/nocs_ft/last.pt" --out "$work/t12/nocs.onnx" --data-seed 2,4,12,14
$py scripts/train.py --model nocs --data "$work/t12/mix4" --out "$work/n2/runs/nocs_ft2" --epochs 3 --lr 5e-4 --threads 2 --seed 1 \
  --init "$work/t12/nocs.onnx"
# The shipped nocs model (2026-12-24, second session): that checkpoint fine-tuned 3 more epochs on
# the same four sets, lr 3e-4, seed 2; ~100 crops/s alone, ~17 min.
$py scripts/train.py --model nocs --data "$work/t12/mix4" --out "$work/m7/runs/nocs_ft3" --epochs 3 --lr 3e-4 --threads 2 --seed 2 \
  --init "$work/n2/runs/nocs_ft2/last.pt"

# The shipped msos model (2026-12-21): the msos/2 export above fine-tuned from the ONNX file itself
# (its checkpoint was lost; train.py --init reads an export, scripts/onnx_import.py) on the four
# sets at 128 px, the MSOS terms only (--nocs-weight 0: no NOCS decoder, 4.5x faster); 80 min.
for set in v1 v2; do
  $msos crops "$work/r2/$set" --split train --out "$work/nocs_ab/crops128_$set" --size 128 --detector none
done
# (m2/crops_v2 last: its meta.json, as the shipped run had)
mix_sets crops "$work/m3/mix" "$work/nocs_ab/crops128_v1:s4v1" "$work/nocs_ab/crops128_v2:s14v2" \
  "$work/m2/crops_v1:s2v1" "$work/m2/crops_v2:s12v2"
cp models/msos.onnx "$work/m3/msos_start.onnx"
$py scripts/train.py --model msos2 --data "$work/m3/mix" --out "$work/m3/runs/msos2_ft" --epochs 6 --lr 1e-3 --threads 2 --seed 0 \
  --init "$work/m3/msos_start.onnx" --nocs-weight 0
$py scripts/export_onnx.py --checkpoint "$work/m3/runs/msos2_ft/last.pt" --out "$work/m3/msos.onnx" --data-seed 2,4,12,14

# The graph-conv refinement (2026-12-23), trained as Mesh R-CNN trains it: on the meshes cubified
# from that MSOS network's *predicted* voxels (`msos crops --coarse-from`; with the projection of
# its predicted r_norm), on the v2 seed 14 and v1 seed 4 sets, hidden width 32, with a
# uniform-Laplacian smoothness term. 2 epochs, batch 16, lr 1e-3, 2 threads (~35 crops/s, 14 min).
for set in v1 v2; do
  $msos crops "$work/r2/$set" --split train --out "$work/r2/crops_$set" --size 96 --detector none --coarse-from "$work/m3/msos.onnx"
done
mix_shards crops "$work/r2/mix" "$work/r2/crops_v1" "$work/r2/crops_v2"
mix_shards refine "$work/r2/mix" "$work/r2/crops_v1" "$work/r2/crops_v2"
$py scripts/train.py --model refine --data "$work/r2/mix" --out "$work/r2/runs/refine" --epochs 2 --batch 16 --lr 1e-3 --threads 2 \
  --seed 0 --hidden 32 --laplacian-weight 6

# The msos/2 model of 2026-12-23: that export fine-tuned for 3 more epochs on the same four
# sets with mirror augmentation (--flip-augment 0.5: a crop mirrored left-right with its voxels,
# an exact sample of the mirrored scene), lr 5e-4; ~75 crops/s, 23 min on 2 cores.
$py scripts/train.py --model msos2 --data "$work/m3/mix" --out "$work/m4/runs/msos2_flip" --epochs 3 --lr 5e-4 --threads 2 --seed 0 \
  --init "$work/m3/msos.onnx" --nocs-weight 0 --flip-augment 0.5
$py scripts/export_onnx.py --checkpoint "$work/m4/runs/msos2_flip/last.pt" --out "$work/m4/msos.onnx" --data-seed 2,4,12,14

# The msos/3 model of 2026-12-23 (second session): the same four sets cut again with
# ray-frame voxel targets (--voxel-frame ray: the view frame turned to face each crop window's
# centre ray, which the crop can show), then that checkpoint fine-tuned 3 epochs with mirror
# augmentation, lr 3e-4, seed 1; ~76 crops/s, 22 min on 2 cores. (The control, not shipped: the
# same command on "$work/m3/mix", the camera-axes targets; models/README.md, "MSOS: voxels in the
# ray frame".)
for pair in "$work/r2/v1:v1s4" "$work/r2/v2:v2s14" "$work/synth_train2:v1s2" "$work/t12/v2:v2s12"; do
  $msos crops "${pair%:*}" --split train --out "$work/m6/crops_${pair##*:}" --size 128 --detector none --voxel-frame ray
done
mix_sets crops "$work/m6/mix" "$work/m6/crops_v1s4:s4v1" "$work/m6/crops_v2s14:s14v2" "$work/m6/crops_v1s2:s2v1" \
  "$work/m6/crops_v2s12:s12v2"
$py scripts/train.py --model msos2 --data "$work/m6/mix" --out "$work/m6/runs/msos3" --epochs 3 --lr 3e-4 --threads 2 --seed 1 \
  --init "$work/m4/runs/msos2_flip/last.pt" --nocs-weight 0 --flip-augment 0.5

# The msos model of 2026-12-24 (first session; msos/3): that checkpoint fine-tuned 3 more epochs
# on the same ray-frame crops, lr 1.5e-4, seed 2; ~76 crops/s, 25 min on 2 cores.
$py scripts/train.py --model msos2 --data "$work/m6/mix" --out "$work/m7/runs/msos3b" --epochs 3 --lr 1.5e-4 --threads 2 --seed 2 \
  --init "$work/m6/runs/msos3/last.pt" --nocs-weight 0 --flip-augment 0.5
$py scripts/export_onnx.py --checkpoint "$work/m7/runs/msos3b/last.pt" --out "$work/m7/msos.onnx" --data-seed 2,4,12,14 --data-frames 8920

# The shipped refinement (2026-12-24, first session): the 2026-12-23 recipe from scratch on the
# meshes cubified from that msos model's predictions on the refinement's two sets; ~32 crops/s,
# 15 min. (Not retrained for the msos model below.)
for set in v1 v2; do
  $msos crops "$work/r2/$set" --split train --out "$work/m7/rcrops_$set" --size 96 --detector none --coarse-from "$work/m7/msos.onnx"
done
mix_shards crops "$work/m7/rmix" "$work/m7/rcrops_v1" "$work/m7/rcrops_v2"
mix_shards refine "$work/m7/rmix" "$work/m7/rcrops_v1" "$work/m7/rcrops_v2"
$py scripts/train.py --model refine --data "$work/m7/rmix" --out "$work/m7/runs/refine" --epochs 2 --batch 16 --lr 1e-3 --threads 2 \
  --seed 0 --hidden 32 --laplacian-weight 6
$py scripts/export_onnx.py --checkpoint "$work/m7/runs/refine/last.pt" --out models/refine.onnx --data-seed 4,14

# The shipped msos model (2026-12-24, second session; msos/3): three more sets, 11,200 frames
# (20,120 in all, 12,600 of them synth v2), cut with float16 inputs and no refinement shards
# (0.6x the disk of the older shards; the frames themselves can go once cut), then that
# checkpoint fine-tuned 3 epochs on all seven sets, lr 1.5e-4, seed 3; ~64 crops/s, ~60 min.
$msos synth --out "$work/m8/v1s5" --split train --scenes 2000 --frames-per-scene 2 --seed 5 --style v1
for seed in 15 16; do
  $msos synth --out "$work/m8/v2s$seed" --split train --scenes 1800 --frames-per-scene 2 --seed $seed \
    --photos "$work/photos" --focal-px 400:1600
done
for set in v1s5 v2s15 v2s16; do
  $msos crops "$work/m8/$set" --split train --out "$work/m8/crops_$set" --size 128 --detector none --voxel-frame ray \
    --input-f16 --no-refine-shards
done
mix_sets crops "$work/m8/mix" "$work/m6/crops_v1s4:s4v1" "$work/m6/crops_v2s14:s14v2" "$work/m6/crops_v1s2:s2v1" \
  "$work/m6/crops_v2s12:s12v2" "$work/m8/crops_v1s5:s5v1" "$work/m8/crops_v2s15:s15v2" "$work/m8/crops_v2s16:s16v2"
$py scripts/train.py --model msos2 --data "$work/m8/mix" --out "$work/m8/runs/msos4" --epochs 3 --lr 1.5e-4 --threads 2 --seed 3 \
  --init "$work/m7/runs/msos3b/last.pt" --nocs-weight 0 --flip-augment 0.5
$py scripts/export_onnx.py --checkpoint "$work/m8/runs/msos4/last.pt" --out "$work/m8/msos.onnx" --data-seed 2,4,5,12,14,15,16 \
  --data-frames 20120
# (That export was the shipped msos.onnx until the fine-tune on detector/2's masks, after the
# detector/2 stages below.)


# Not shipped (models/README.md, "MSOS: 27,320 training frames, and a weight average"): two more
# v2 sets (seeds 17, 18), then the shipped checkpoint 1 epoch on all nine sets, lr 1e-4, seed 17;
# the v2 depth better, the boxes at the noise, the detector rows worse. (The average of its weights
# and the shipped checkpoint's was measured too.)
#   for seed in 17 18; do
#     $msos synth --out "$work/m12/v2s$seed" --split train --scenes 1800 --frames-per-scene 2 --seed $seed \
#       --photos "$work/photos" --focal-px 400:1600
#     $msos crops "$work/m12/v2s$seed" --split train --out "$work/m12/crops_v2s$seed" --size 128 --detector none \
#       --voxel-frame ray --input-f16 --no-refine-shards
#   done
#   mix_sets crops "$work/m12/mix" "$work/m6/crops_v1s4:s4v1" "$work/m6/crops_v2s14:s14v2" "$work/m6/crops_v1s2:s2v1" \
#     "$work/m6/crops_v2s12:s12v2" "$work/m8/crops_v1s5:s5v1" "$work/m8/crops_v2s15:s15v2" "$work/m8/crops_v2s16:s16v2" \
#     "$work/m12/crops_v2s17:s17v2" "$work/m12/crops_v2s18:s18v2"
#   $py scripts/train.py --model msos2 --data "$work/m12/mix" --out "$work/m12/runs/msos8" --epochs 1 --lr 1e-4 --threads 2 \
#     --seed 17 --init "$work/m8/runs/msos4/last.pt" --nocs-weight 0 --flip-augment 0.5

# Not shipped (models/README.md, "MSOS trained on perturbed masks"): the four older sets cut again
# with detector-like mask errors, then the shipped checkpoint 2 epochs on them and the three newer
# GT-mask sets (a), then 1 epoch on all eleven (b); better with detector/2 masks, a real photo's
# up axis past the test's bound.
#   for pair in synth_train2:v1s2:2 r2/v1:v1s4:4 t12/v2:v2s12:12 r2/v2:v2s14:14; do
#     IFS=: read -r set tag seed <<< "$pair"
#     $msos crops "$work/$set" --split train --out "$work/m9/ncrops_$tag" --size 128 --detector none --voxel-frame ray \
#       --input-f16 --no-refine-shards --mask-noise 1.0 --mask-noise-seed $seed
#   done
#   mix_sets crops "$work/m9/mix" "$work/m8/crops_v1s5:s5v1" "$work/m8/crops_v2s15:s15v2" "$work/m8/crops_v2s16:s16v2" \
#     "$work/m9/ncrops_v1s2:n2v1" "$work/m9/ncrops_v1s4:n4v1" "$work/m9/ncrops_v2s12:n12v2" "$work/m9/ncrops_v2s14:n14v2"
#   $py scripts/train.py --model msos2 --data "$work/m9/mix" --out "$work/m9/runs/msos5" --epochs 2 --lr 1e-4 --threads 2 --seed 5 \
#     --init "$work/m8/runs/msos4/last.pt" --nocs-weight 0 --flip-augment 0.5
#   (b): the same with all eleven sets in "$work/m9/mix11", --epochs 1 --lr 7e-5 --seed 6 --init "$work/m9/runs/msos5/last.pt"
#   NOCS the same way (not shipped either): the four sets cut at --size 96 with --mask-noise 1.0, mixed with
#   "$work/m8/ncrops_*", then --model nocs --epochs 1 --lr 3e-4 --seed 7 --init "$work/m7/runs/nocs_ft3/last.pt"
# Not shipped (models/README.md, "MSOS and NOCS trained on detector/2's masks"): the four older sets
# cut with detector/2's masks (480 px, margin 2.5, threshold 0.3), the perturbed-mask checkpoint
# (b) 1 epoch on them and the seven GT-mask sets; the NOCS network the same way at 96 px.
#   det=$work/m10/det2_480_m2.5.onnx
#   $py scripts/set_onnx_metadata.py models/detector.onnx $det msos.image_long_side=480 \
#     msos.score_threshold=0.3 msos.foreground_margin=2.5
#   for pair in synth_train2:v1s2 r2/v1:v1s4 t12/v2:v2s12 r2/v2:v2s14; do
#     IFS=: read -r set tag <<< "$pair"
#     $msos crops "$work/$set" --split train --out "$work/m10/dcrops_$tag" --size 128 --detector none --voxel-frame ray \
#       --input-f16 --no-refine-shards --masks-from $det
#     $msos crops "$work/$set" --split train --out "$work/m10/n96_$tag" --size 96 --detector none \
#       --input-f16 --no-refine-shards --masks-from $det
#   done
#   mix_sets crops "$work/m10/mix11" "$work/m6/crops_v1s2:s2v1" "$work/m6/crops_v1s4:s4v1" "$work/m6/crops_v2s12:s12v2" \
#     "$work/m6/crops_v2s14:s14v2" "$work/m8/crops_v1s5:s5v1" "$work/m8/crops_v2s15:s15v2" "$work/m8/crops_v2s16:s16v2" \
#     "$work/m10/dcrops_v1s2:d2v1" "$work/m10/dcrops_v1s4:d4v1" "$work/m10/dcrops_v2s12:d12v2" "$work/m10/dcrops_v2s14:d14v2"
#   $py scripts/train.py --model msos2 --data "$work/m10/mix11" --out "$work/m10/runs/msos7" --epochs 1 --lr 7e-5 --threads 2 \
#     --seed 10 --init "$work/m9/runs/msos6/last.pt" --nocs-weight 0 --flip-augment 0.5
#   mix_sets crops "$work/m10/nmix" "$work/m8/ncrops_v1s5:s5v1" "$work/m8/ncrops_v2s15:s15v2" "$work/m8/ncrops_v2s16:s16v2" \
#     "$work/m10/n96_v1s2:d2v1" "$work/m10/n96_v1s4:d4v1" "$work/m10/n96_v2s12:d12v2" "$work/m10/n96_v2s14:d14v2"
#   $py scripts/train.py --model nocs --data "$work/m10/nmix" --out "$work/m10/runs/nocs9" --epochs 1 --lr 3e-4 --threads 2 \
#     --seed 11 --init "$work/m7/runs/nocs_ft3/last.pt"
# Not shipped (models/README.md, "NOCS at 128 px"): the shipped NOCS checkpoint fine-tuned 3 epochs
# on the ray-frame mix's 128 px crops (its NOCS targets do not depend on the voxel frame):
#   $py scripts/train.py --model nocs --data "$work/m6/mix" --out "$work/m7/runs/nocs128" --epochs 3 --lr 5e-4 --threads 2 --seed 2 \
#     --init "$work/n2/runs/nocs_ft2/last.pt"
# Not shipped (models/README.md, "The NOCS network on all seven sets"): that checkpoint 2 epochs on
# the seven sets of the msos model cut at 96 px (--input-f16 --no-refine-shards), lr 3e-4, seed 4;
# better on the synthetic sets, worse on the real photographs (a roll past the test's bound).
$py scripts/export_onnx.py --checkpoint "$work/m7/runs/nocs_ft3/last.pt" --out models/nocs.onnx --data-seed 2,4,12,14 --data-frames 8920
# detector/1, the first detector (the default until 2026-12-24; models/detector1/ since).
$py scripts/export_onnx.py --checkpoint "$work/runs/detector_ft2/last.pt" --out models/detector1/detector.onnx --data-seed $train_seed
$py scripts/export_onnx.py --checkpoint "$work/runs/detector2_s3/last.pt" --out "$work/detector2_s3.onnx" --data-seed 3,13
# Its letterbox, threshold and foreground margin, calibrated on frames of seeds 2201/2202
# (models/README.md, "detector/2's foreground margin" and "detector/2 on a 480-pixel letterbox";
# the margin tables: bash scripts/calibrate_detector2.sh MODEL MARGIN...).
detector2_settings "$work/detector2_s3.onnx" "$work/detector2_s3.onnx" 3.5
# Then 3 epochs from that export without the object-cell weight ("detector/2 fine-tuned without
# the object-cell weight"), shipped with no margin.
detector2_finetune detector2_w0 3 4e-4 12 "$work/detector2_s3.onnx" "$work/detector2_w0.onnx"
detector2_settings "$work/detector2_w0.onnx" "$work/detector2_w0.onnx" 0
# Then 6 more epochs from that export, lr 3e-4 ("detector/2: 6 more epochs"), shipped with the
# margin its calibration gave (0.25; bash scripts/calibrate_detector2.sh MODEL -0.25 0 0.25 0.5).
detector2_finetune detector2_long 6 3e-4 14 "$work/detector2_w0.onnx" "$work/detector2_long.onnx"
detector2_settings "$work/detector2_long.onnx" "$work/detector2_long.onnx" 0.25
# Then 6 more epochs from that export on the two sets and a third, new v2 set (seed 23; 9,120
# frames), lr 3e-4 ("detector/2 on a third v2 set"), shipped at the same margin (0.25 was again the
# best of 0 / 0.25 / 0.5 on the calibration sets).
$msos synth --out "$work/det3/v2s23" --split train --scenes 900 --frames-per-scene 4 --seed 23 \
  --photos "$work/photos" --focal-px 400:1600
$msos crops "$work/det3/v2s23" --split train --out "$work/det3/shards_v2s23" --no-instances
mix_sets detector2 "$work/det3/shards_mix3" "$work/det3/shards_v1:v1" "$work/det3/shards_v2:v2" "$work/det3/shards_v2s23:v2s23"
det2_data=$work/det3/shards_mix3 det2_seeds=3,13,23
# The shipped default detector (models/detector.onnx; "Which detector is the default").
detector2_finetune detector2_more 6 3e-4 15 "$work/detector2_long.onnx" models/detector.onnx
detector2_settings models/detector.onnx models/detector.onnx 0.25
# Its int8 copy (models/README.md, "Int8 copies"), calibrated on the canvases inference
# letterboxes a 640x480 image into, from two small sets of training seeds.
$msos synth --out "$work/m14/v2s14" --split train --scenes 64 --frames-per-scene 2 --seed 14 --intrinsics real --photos "$work/photos"
$msos synth --out "$work/m14/v1s4" --split train --scenes 64 --frames-per-scene 2 --seed 4 --intrinsics real --style v1
for set in v1s4 v2s14; do
  $msos crops "$work/m14/$set" --split train --out "$work/m14/det480_$set" --detector v2 --detector-size 480x368 --no-instances
done
$py scripts/quantize_onnx.py --model models/detector.onnx --out models/int8/detector.onnx \
  --calibration "$work/m14/det480_v1s4" "$work/m14/det480_v2s14" --samples 192 --check 64
# Not shipped (models/README.md, "A fourth v2 set"): that export 6 more epochs with a fourth v2 set
# (seed 24) in the mix, seed 16; better v2 masks, worse boxes and rotations on both sets:
#   $msos synth --out "$work/det3/v2s24" --split train --scenes 900 --frames-per-scene 4 --seed 24 --photos "$work/photos" --focal-px 400:1600
#   $msos crops "$work/det3/v2s24" --split train --out "$work/det3/shards_v2s24" --no-instances
#   mix_sets detector2 "$work/det3/shards_mix4" "$work/det3/shards_v1:v1" "$work/det3/shards_v2:v2" "$work/det3/shards_v2s23:v2s23" "$work/det3/shards_v2s24:v2s24"
#   det2_data=$work/det3/shards_mix4 det2_seeds=3,13,23,24 detector2_finetune detector2_more2 6 3e-4 16 models/detector.onnx "$work/det_more2.onnx"
# Not shipped (models/README.md, "detector/2 with its scale augmentation at the letterbox it runs
# on"): the fine-tune without the object-cell weight again from its export, with the scale
# augmentation at 0.9-2.2; better v1 boxes, worse v2 ones. Its margin 0.25 from bash
# scripts/calibrate_detector2.sh.
#   det2_data=$work/det3/shards_mix det2_seeds=3,13 detector2_finetune det_scale 3 4e-4 13 "$work/detector2_w0.onnx" "$work/det_scale.onnx" --scale-range 0.9 2.2
# The shipped msos model (2026-12-24, seventh session; models/README.md, "MSOS trained on the
# default detector's masks"): the four older sets cut again around the masks the shipped detector/2
# finds, then the msos4 checkpoint 1 epoch on those and the seven GT-mask sets, lr 1e-4, seed 19;
# ~70 crops/s, 25 min. The int8 copy remade from it (models/README.md, "Int8 copies").
for pair in synth_train2:v1s2 r2/v1:v1s4 t12/v2:v2s12 r2/v2:v2s14; do
  IFS=: read -r set tag <<< "$pair"
  $msos crops "$work/$set" --split train --out "$work/m14/dcrops_$tag" --size 128 --detector none --voxel-frame ray \
    --input-f16 --no-refine-shards --masks-from models/detector.onnx
done
mix_sets crops "$work/m14/mix11" "$work/m6/crops_v1s2:s2v1" "$work/m6/crops_v1s4:s4v1" "$work/m6/crops_v2s12:s12v2" \
  "$work/m6/crops_v2s14:s14v2" "$work/m8/crops_v1s5:s5v1" "$work/m8/crops_v2s15:s15v2" "$work/m8/crops_v2s16:s16v2" \
  "$work/m14/dcrops_v1s2:d2v1" "$work/m14/dcrops_v1s4:d4v1" "$work/m14/dcrops_v2s12:d12v2" "$work/m14/dcrops_v2s14:d14v2"
$py scripts/train.py --model msos2 --data "$work/m14/mix11" --out "$work/m14/runs/msos9" --epochs 1 --lr 1e-4 --threads 2 \
  --seed 19 --init "$work/m8/runs/msos4/last.pt" --nocs-weight 0 --flip-augment 0.5
$py scripts/export_onnx.py --checkpoint "$work/m14/runs/msos9/last.pt" --out models/msos.onnx --data-seed 2,4,5,12,14,15,16 \
  --data-frames 20120
$py scripts/quantize_onnx.py --model models/msos.onnx --out models/int8/msos.onnx --calibration "$work/m6/crops_v1s4" "$work/m6/crops_v2s14"
# Not shipped (same section): the refinement retrained on this model's meshes (the recipe above,
# --coarse-from models/msos.onnx into "$work/m14/rcrops_v1|v2", 2 epochs, seed 0), and the average
# of this checkpoint's weights with msos4's.
$msos check-models "$work/synth_val" --split val --models models --json "$work/val_metrics.json"
sha256sum models/*.onnx models/detector1/detector.onnx models/int8/*.onnx
