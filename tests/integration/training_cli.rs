//! `msos crops` and `msos check-models` through the binary on a tiny `--style v1` synth set:
//! the crops shard read back holds, row for row, what `pipeline::crop` and `pipeline::targets`
//! give for the same frames' GT (the input crop, class, `z_noce`, `r_norm`, `τ`, focal length,
//! depth and radius, voxel occupancy); and check-models' JSON has every figure, finite and in
//! range; `--mask-noise` crops are cut around the perturbed masks, `--masks-from` crops around a
//! detector's. check-models needs ONNX Runtime and the shipped models (pinned: the checkout's).

use std::path::{Path, PathBuf};
use std::process::Output;

use msos::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
use msos::dataset::layout::{list_frames, DatasetSpec};
use msos::dataset::writer::read_obj_model;
use msos::geometry::voxel::{voxelize, VoxelGrid};
use msos::geometry::Intrinsics;
use msos::pipeline::batch::instance_mask;
use msos::pipeline::crop::{crop_detection, CropConfig, PixelBox};
use msos::pipeline::targets::{focal_px, mesh_in_view, r_norm, z_noce, VoxelFrame};
use msos::synth::generate::{generate, SynthConfig, SynthStyle};
use safetensors::SafeTensors;

use crate::common::{msos_bin, shipped_models_dir};

fn text(out: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

/// 1 scene × 2 frames, style v1, under `dir/data`.
fn synth_set(dir: &Path, seed: u64) -> PathBuf {
    let root = dir.join("data");
    let config = SynthConfig::new(1, 2, seed, "val", Intrinsics::camera25()).with_style(SynthStyle::V1);
    generate(&config, &root, &|| {}).unwrap();
    root
}

/// `msos crops ROOT --split val --out OUT ARGS…` through the binary.
fn crops(root: &Path, out: &Path, args: &[&str]) -> Output {
    msos_bin().arg("crops").arg(root).args(["--split", "val", "--out"]).arg(out).args(args).output().unwrap()
}

fn f32s(tensors: &SafeTensors, name: &str) -> Vec<f32> {
    let view = tensors.tensor(name).unwrap_or_else(|err| panic!("{name}: {err}"));
    view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
}

#[test]
fn crops_shard_reads_back_as_the_targets_of_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 5);
    let out = dir.path().join("crops");
    let (p, v, min_pixels) = (32usize, 16usize, 150usize);
    let (p_arg, v_arg, min_arg) = (p.to_string(), v.to_string(), min_pixels.to_string());
    let run = crops(&root, &out, &["--size", &p_arg, "--voxels", &v_arg, "--detector-size", "160x128", "--min-pixels", &min_arg]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let bytes = std::fs::read(out.join("crops_0000.safetensors")).unwrap();
    let tensors = SafeTensors::deserialize(&bytes).unwrap();
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!((meta["frames"].as_u64(), meta["crop_size"].as_u64(), meta["voxel_size"].as_u64()), (Some(2), Some(p as u64), Some(v as u64)));
    assert_eq!(meta["voxel_frame"].as_str(), Some("camera"));

    // What the targets module and the crop code give for each kept GT instance, in frame order.
    let spec = DatasetSpec::synth(&root, "val").unwrap();
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };
    let config = CropConfig::new(p);
    let (mut inputs, mut classes, mut voxels, mut handles, mut ray_voxels) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut z, mut r, mut tau, mut focal, mut depth, mut radius) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for id in list_frames(&spec).unwrap() {
        let frame = read_frame(&spec, &id, &options).unwrap();
        for instance in frame.instances.iter().filter(|i| i.pixel_count >= min_pixels) {
            let mask = instance_mask(&frame, instance.instance_id);
            let bbox = PixelBox::of_mask(&mask, frame.color.width()).unwrap();
            let crop = crop_detection(frame.color.as_raw(), &mask, frame.color.width(), frame.color.height(), &bbox, &config).unwrap();
            let pose = instance.gt.unwrap().camera_from_object().unwrap();
            let (depth_m, radius_m, f, t) = (pose.isometry.translation.vector.z, pose.scaling() / 2.0, focal_px(&frame.intrinsics), crop.window.tau());
            let mesh = read_obj_model(&root, "val", &instance.model).unwrap();
            let in_view = mesh_in_view(&mesh, &pose).unwrap();
            let grid = voxelize(&in_view, VoxelGrid::unit_cube(v).unwrap()).unwrap();
            let in_ray = VoxelFrame::Ray.mesh_from_view(&in_view, &crop.window.center_px, &frame.intrinsics).unwrap();
            ray_voxels.push(voxelize(&in_ray, VoxelGrid::unit_cube(v).unwrap()).unwrap().occupancy().to_vec());
            inputs.extend(crop.input);
            classes.push(i64::from(instance.category.class_id()));
            handles.push(u8::from(instance.gt.unwrap().handle_visible));
            voxels.push(grid.occupancy().to_vec());
            z.push(z_noce(depth_m, t, f) as f32);
            r.push(r_norm(radius_m, depth_m) as f32);
            tau.push(t as f32);
            focal.push(f as f32);
            depth.push(depth_m as f32);
            radius.push(radius_m as f32);
        }
    }
    let n = classes.len();
    assert!(n >= 4, "{n} instances");
    assert_eq!(meta["instances"].as_u64(), Some(n as u64));
    assert_eq!(tensors.tensor("input").unwrap().shape(), [n, 4, p, p]);
    assert_eq!(f32s(&tensors, "input"), inputs, "the crops are the inference crops");
    let class_ids: Vec<i64> =
        tensors.tensor("class_id").unwrap().data().chunks_exact(8).map(|b| i64::from_le_bytes(b.try_into().unwrap())).collect();
    assert_eq!(class_ids, classes);
    assert_eq!(tensors.tensor("handle_visible").unwrap().data(), handles.as_slice(), "handle visibility");
    for (name, want) in [("z_noce", &z), ("r_norm", &r), ("tau", &tau), ("focal_px", &focal), ("depth_m", &depth), ("radius_m", &radius)] {
        assert_eq!(&f32s(&tensors, name), want, "{name}");
    }
    // The shard's voxels are the solid voxelisation plus the surface voxels: every solid voxel
    // of the targets' view-frame mesh is set.
    let shard_voxels = tensors.tensor("voxels").unwrap().data();
    assert_eq!(shard_voxels.len(), n * v * v * v);
    for (k, solid) in voxels.iter().enumerate() {
        let row = &shard_voxels[k * v * v * v..(k + 1) * v * v * v];
        assert!(solid.iter().zip(row).all(|(&s, &o)| !s || o == 1), "instance {k}: a solid voxel is missing");
        assert!(row.iter().filter(|&&o| o == 1).count() >= solid.iter().filter(|&&s| s).count());
    }

    // --voxel-frame ray (msos/3's targets): the same crops, the voxels of the mesh turned into
    // each window's ray frame, recorded in meta.json.
    let ray_out = dir.path().join("crops_ray");
    let run = crops(&root, &ray_out, &["--size", &p_arg, "--voxels", &v_arg, "--detector", "none", "--min-pixels", &min_arg, "--voxel-frame", "ray"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let ray_meta: serde_json::Value = serde_json::from_slice(&std::fs::read(ray_out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(ray_meta["voxel_frame"].as_str(), Some("ray"));
    let bytes = std::fs::read(ray_out.join("crops_0000.safetensors")).unwrap();
    let ray_tensors = SafeTensors::deserialize(&bytes).unwrap();
    assert_eq!(f32s(&ray_tensors, "input"), inputs);
    let ray_shard = ray_tensors.tensor("voxels").unwrap().data();
    let mut differ = 0;
    for (k, solid) in ray_voxels.iter().enumerate() {
        let row = &ray_shard[k * v * v * v..(k + 1) * v * v * v];
        assert!(solid.iter().zip(row).all(|(&s, &o)| !s || o == 1), "instance {k}: a solid ray-frame voxel is missing");
        differ += usize::from(row != &shard_voxels[k * v * v * v..(k + 1) * v * v * v]);
    }
    assert!(differ > 0, "the ray-frame voxels equal the camera-axes ones for every instance");

    // --input-f16 --no-refine-shards (the 2026-12-24 MSOS shards): the same rows with the input
    // rounded to float16, no refinement shards, both recorded in meta.json.
    let half_out = dir.path().join("crops_half");
    let half_args = ["--size", &p_arg, "--voxels", &v_arg, "--detector", "none", "--min-pixels", &min_arg, "--voxel-frame", "ray", "--input-f16", "--no-refine-shards"];
    let run = crops(&root, &half_out, &half_args);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let half_meta: serde_json::Value = serde_json::from_slice(&std::fs::read(half_out.join("meta.json")).unwrap()).unwrap();
    assert_eq!((half_meta["input_dtype"].as_str(), half_meta["refine_shards"].as_bool()), (Some("f16"), Some(false)));
    assert_eq!(ray_meta["input_dtype"].as_str(), Some("f32"));
    assert!(!half_out.join("refine_0000.safetensors").exists() && ray_out.join("refine_0000.safetensors").exists());
    let bytes = std::fs::read(half_out.join("crops_0000.safetensors")).unwrap();
    let half_tensors = SafeTensors::deserialize(&bytes).unwrap();
    let half_input = half_tensors.tensor("input").unwrap();
    assert_eq!((half_input.dtype(), half_input.shape()), (safetensors::Dtype::F16, &[n, 4, p, p][..]));
    let got: Vec<f32> = half_input.data().chunks_exact(2).map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32()).collect();
    let want: Vec<f32> = inputs.iter().map(|&x| half::f16::from_f32(x).to_f32()).collect();
    assert_eq!(got, want, "the float16 input is the float32 crop rounded to nearest");
    assert!(inputs.iter().zip(&got).all(|(a, b)| (a - b).abs() < 2e-3), "rounding error above 2e-3");
    assert_eq!(half_tensors.tensor("voxels").unwrap().data(), ray_shard, "the other tensors are unchanged");
    assert_eq!(f32s(&half_tensors, "z_noce"), z);

    // --coarse-from builds the refinement shards, so it cannot go with --no-refine-shards.
    let run = crops(&root, &dir.path().join("refused"), &["--detector", "none", "--no-refine-shards", "--coarse-from", "models/msos.onnx"]);
    assert_ne!(run.status.code(), Some(0), "{}", text(&run));
    assert!(String::from_utf8_lossy(&run.stderr).contains("--no-refine-shards"), "{}", text(&run));
    assert!(!dir.path().join("refused").exists(), "a refused run wrote its output folder");
}

/// `--mask-noise`: each instance's input mask is `mask_noise::noisy_mask` of its GT mask (seeded
/// by the flag, the frame and the instance, so a second run writes the same bytes); the crop is
/// cut around the perturbed mask and `z_noce` follows its window's `τ`, while depth, radius and
/// class stay the GT's. Out-of-range shares and `--coarse-from` are refused before anything is
/// written.
#[test]
fn mask_noise_crops_follow_the_perturbed_masks() {
    use msos::pipeline::training::mask_noise::{noisy_mask, MaskNoise};
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 6);
    let (p, min_pixels) = (32usize, 150usize);
    let args = ["--size", "32", "--voxels", "8", "--detector", "none", "--no-refine-shards", "--mask-noise", "1", "--mask-noise-seed", "3"];
    let (out, again) = (dir.path().join("noisy"), dir.path().join("again"));
    for o in [&out, &again] {
        let run = crops(&root, o, &args);
        assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    }
    let bytes = std::fs::read(out.join("crops_0000.safetensors")).unwrap();
    assert_eq!(bytes, std::fs::read(again.join("crops_0000.safetensors")).unwrap(), "a second run wrote other crops");
    let tensors = SafeTensors::deserialize(&bytes).unwrap();
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!((meta["mask_noise"]["probability"].as_f64(), meta["mask_noise"]["seed"].as_u64()), (Some(1.0), Some(3)));

    let spec = DatasetSpec::synth(&root, "val").unwrap();
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };
    let noise = MaskNoise { probability: 1.0, seed: 3 };
    let (mut inputs, mut z, mut tau, mut gt_tau, mut depth, mut perturbed) = (Vec::new(), vec![], vec![], vec![], vec![], 0);
    for id in list_frames(&spec).unwrap() {
        let frame = read_frame(&spec, &id, &options).unwrap();
        let (w, h) = (frame.color.width(), frame.color.height());
        for instance in frame.instances.iter().filter(|i| i.pixel_count >= min_pixels) {
            let gt_mask = instance_mask(&frame, instance.instance_id);
            let gt_box = PixelBox::of_mask(&gt_mask, w).unwrap();
            let mask = match noisy_mask(&gt_mask, w, h, &gt_box, &noise, &frame.id, instance.instance_id) {
                Some(m) => {
                    perturbed += 1;
                    m
                }
                None => gt_mask.clone(),
            };
            let bbox = PixelBox::of_mask(&mask, w).unwrap();
            let crop = crop_detection(frame.color.as_raw(), &mask, w, h, &bbox, &CropConfig::new(p)).unwrap();
            let gt_crop = crop_detection(frame.color.as_raw(), &gt_mask, w, h, &gt_box, &CropConfig::new(p)).unwrap();
            let pose = instance.gt.unwrap().camera_from_object().unwrap();
            let depth_m = pose.isometry.translation.vector.z;
            inputs.extend(crop.input);
            z.push(z_noce(depth_m, crop.window.tau(), focal_px(&frame.intrinsics)) as f32);
            tau.push(crop.window.tau() as f32);
            gt_tau.push(gt_crop.window.tau() as f32);
            depth.push(depth_m as f32);
        }
    }
    let n = tau.len();
    assert!(n >= 4, "{n} instances");
    assert_eq!((meta["instances"].as_u64(), meta["perturbed_masks"].as_u64()), (Some(n as u64), Some(perturbed as u64)));
    assert!(perturbed * 4 >= n * 3, "{perturbed} of {n} perturbed at share 1 (only empty results keep the GT mask)");
    assert_eq!(f32s(&tensors, "input"), inputs, "the crops are cut around the perturbed masks");
    assert_eq!(f32s(&tensors, "tau"), tau);
    assert_eq!(f32s(&tensors, "z_noce"), z, "z_noce follows the perturbed window");
    assert_eq!(f32s(&tensors, "depth_m"), depth);
    assert!(tau.iter().zip(&gt_tau).filter(|(a, b)| a != b).count() * 2 > n, "most windows moved: {tau:?} vs {gt_tau:?}");

    for (bad, needle) in [(&["--mask-noise", "1.5"][..], "[0, 1]"), (&["--mask-noise", "0.5", "--coarse-from", "models/msos.onnx"][..], "--mask-noise")] {
        let refused = dir.path().join("refused");
        let run = crops(&root, &refused, &[&["--detector", "none"][..], bad].concat());
        assert_eq!(run.status.code(), Some(1), "{}", text(&run));
        assert!(String::from_utf8_lossy(&run.stderr).contains(needle), "{}", text(&run));
        assert!(!refused.exists(), "a refused run wrote its output folder");
    }
}

/// `--masks-from` with the shipped (detector/2) model: each row is cut around the mask of the
/// detection the detector pairs with the instance (mask IoU ≥ 0.5, one to one), or around the
/// GT mask when it has none; the targets follow that window, and meta.json counts the rows.
#[test]
fn crops_from_detected_masks_follow_the_detector() {
    use msos::pipeline::detector::DetectorConfig;
    use msos::pipeline::models::detector::DetectorModel;
    use msos::pipeline::training::detected_masks::matched_masks;
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 8);
    let detector_path = shipped_models_dir().join("detector.onnx");
    let out = dir.path().join("detected");
    let run = crops(&root, &out, &["--size", "32", "--voxels", "8", "--detector", "none", "--no-refine-shards", "--masks-from", detector_path.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let bytes = std::fs::read(out.join("crops_0000.safetensors")).unwrap();
    let tensors = SafeTensors::deserialize(&bytes).unwrap();
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["masks_from"]["detector"].as_str(), detector_path.to_str());
    assert_eq!(meta["masks_from"]["min_mask_iou"].as_f64(), Some(0.5));

    let detector = DetectorModel::load(crate::common::runtime(), &detector_path).unwrap();
    let spec = DatasetSpec::synth(&root, "val").unwrap();
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };
    let (mut inputs, mut z, mut detected, mut moved) = (Vec::new(), vec![], 0usize, 0usize);
    for id in list_frames(&spec).unwrap() {
        let frame = read_frame(&spec, &id, &options).unwrap();
        let (w, h) = (frame.color.width(), frame.color.height());
        let detections = detector.detect(frame.color.as_raw(), w, h, &DetectorConfig::default()).unwrap();
        let masks = matched_masks(&frame, &detections);
        for (instance, matched) in frame.instances.iter().zip(masks) {
            if instance.pixel_count < 150 {
                continue;
            }
            let gt_mask = instance_mask(&frame, instance.instance_id);
            let mask = match matched {
                Some(m) => {
                    detected += 1;
                    moved += usize::from(m != gt_mask);
                    m
                }
                None => gt_mask,
            };
            let crop = crop_detection(frame.color.as_raw(), &mask, w, h, &PixelBox::of_mask(&mask, w).unwrap(), &CropConfig::new(32)).unwrap();
            let depth_m = instance.gt.unwrap().camera_from_object().unwrap().isometry.translation.vector.z;
            inputs.extend(crop.input);
            z.push(z_noce(depth_m, crop.window.tau(), focal_px(&frame.intrinsics)) as f32);
        }
    }
    let n = z.len();
    assert!(n >= 4, "{n} instances");
    // The shipped detector finds most objects of a v1 frame; its masks are never the GT's exactly.
    assert!(detected * 2 >= n && moved == detected, "{detected} of {n} instances detected, {moved} with a mask other than the GT's");
    assert_eq!((meta["instances"].as_u64(), meta["detected_masks"].as_u64()), (Some(n as u64), Some(detected as u64)));
    assert_eq!(f32s(&tensors, "input"), inputs, "the crops are cut around the detected masks");
    assert_eq!(f32s(&tensors, "z_noce"), z, "z_noce follows the detected window");

    for (bad, needle) in [(&["--coarse-from", "models/msos.onnx"][..], "--masks-from"), (&["--no-instances"][..], "--no-instances")] {
        let refused = dir.path().join("refused");
        let run = crops(&root, &refused, &[&["--detector", "v2", "--masks-from", detector_path.to_str().unwrap()][..], bad].concat());
        assert_eq!(run.status.code(), Some(1), "{}", text(&run));
        assert!(String::from_utf8_lossy(&run.stderr).contains(needle), "{}", text(&run));
        assert!(!refused.exists(), "a refused run wrote its output folder");
    }
}

/// `--coarse-from` with the tiny closed-form `msos/2` model (16 px crops, 4³ voxels whose logits
/// are all the crop's mean m, r_crop = 0.4 + 0.1 m): each kept instance's refinement row holds
/// the mesh cubified from those logits and the crop projection of the predicted r_norm; an
/// instance with m ≤ 0 (no voxel above the threshold) is left out of both shards and counted.
#[test]
fn coarse_meshes_from_a_model_are_its_predictions_cubified() {
    use msos::pipeline::predict::shape::{mesh_from_voxel_logits, ShapeConfig};
    use msos::pipeline::refine::{mesh_edges, CropProjection};
    use msos::pipeline::targets::r_norm_from_r_crop;

    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 5);
    let spec = DatasetSpec::synth(&root, "val").unwrap();
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };
    // The synth frames' crops have negative means (no shape): brighten the first frame so that
    // its crops have positive ones and both cases occur.
    let first = read_frame(&spec, &list_frames(&spec).unwrap()[0], &options).unwrap();
    let mut bright = first.color.clone();
    bright.pixels_mut().for_each(|px| px.0 = px.0.map(|c| 200 + c / 5));
    bright.save(&first.paths.color).unwrap();
    let out = dir.path().join("crops");
    let (p, v) = (32usize, 4usize);
    let model = crate::common::data_path(&["onnx", "tiny_msos_v2.onnx"]);
    let run = crops(&root, &out, &["--size", &p.to_string(), "--voxels", &v.to_string(), "--detector", "none", "--coarse-from", model.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();

    let (mut want_inputs, mut want_vertices, mut want_edges, mut want_projection, mut left_out) = (vec![], vec![], vec![], vec![], 0u64);
    for id in list_frames(&spec).unwrap() {
        let frame = read_frame(&spec, &id, &options).unwrap();
        for instance in frame.instances.iter().filter(|i| i.pixel_count >= 150) {
            let mask = instance_mask(&frame, instance.instance_id);
            let bbox = PixelBox::of_mask(&mask, frame.color.width()).unwrap();
            let (w, h) = (frame.color.width(), frame.color.height());
            let tiny = crop_detection(frame.color.as_raw(), &mask, w, h, &bbox, &CropConfig::new(16)).unwrap();
            let m = tiny.input.iter().map(|&x| f64::from(x)).sum::<f64>() / tiny.input.len() as f64;
            let logits = vec![m as f32; v * v * v];
            let Ok(shape) = mesh_from_voxel_logits(&logits, v, &ShapeConfig::default()) else {
                left_out += 1;
                continue;
            };
            let crop = crop_detection(frame.color.as_raw(), &mask, w, h, &bbox, &CropConfig::new(p)).unwrap();
            let r_norm = r_norm_from_r_crop(f64::from(0.4f32 + 0.1 * m as f32), focal_px(&frame.intrinsics), crop.window.side_px);
            let projection = CropProjection::new(&crop.window, &frame.intrinsics, r_norm).unwrap().to_array();
            want_inputs.extend(crop.input);
            want_vertices.extend(shape.mesh_in_view.positions().iter().flat_map(|q| [q.x as f32, q.y as f32, q.z as f32]));
            want_edges.push(mesh_edges(&shape.mesh_in_view).len());
            want_projection.extend(projection);
        }
    }
    let kept = want_edges.len();
    assert!(kept >= 2 && left_out >= 2, "{kept} instances kept, {left_out} left out");
    assert_eq!((meta["instances"].as_u64(), meta["no_predicted_shape"].as_u64()), (Some(kept as u64), Some(left_out)), "{meta}");
    let crops_bytes = std::fs::read(out.join("crops_0000.safetensors")).unwrap();
    assert_eq!(f32s(&SafeTensors::deserialize(&crops_bytes).unwrap(), "input"), want_inputs, "the crops shard keeps the same rows");
    let bytes = std::fs::read(out.join("refine_0000.safetensors")).unwrap();
    let refine = SafeTensors::deserialize(&bytes).unwrap();
    let vertices = f32s(&refine, "coarse_vertices");
    for (got, want) in vertices.iter().zip(&want_vertices) {
        assert!((got - want).abs() < 1e-6, "coarse vertex {got} want {want}");
    }
    assert_eq!(vertices.len(), want_vertices.len());
    assert_eq!(refine.tensor("coarse_edges").unwrap().shape(), [want_edges.iter().sum::<usize>(), 2]);
    let projection = f32s(&refine, "projection");
    assert_eq!(projection.len(), want_projection.len());
    for (got, want) in projection.iter().zip(&want_projection) {
        assert!((got - want).abs() <= 1e-5 * want.abs().max(1.0), "projection {got} want {want}");
    }
}

#[test]
fn check_models_json_is_complete_and_finite() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 6);
    let json = dir.path().join("figures.json");
    let run = msos_bin()
        .arg("check-models")
        .arg(&root)
        .args(["--split", "val", "--models"])
        .arg(shipped_models_dir())
        .arg("--json")
        .arg(&json)
        .arg("--negatives")
        .arg(crate::common::data_path(&["photos", "negatives"]))
        .arg("--positives")
        .arg(crate::common::data_path(&["photos", "positives", "annotations.json"]))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let mut figures: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    // The real photographs' block: every photo and hand-drawn object counted.
    let real = figures.as_object_mut().unwrap().remove("real_photos").expect("real_photos with --negatives and --positives");
    assert_eq!(real["negative_photos"].as_u64(), Some(40), "{real}");
    assert_eq!((real["positive_photos"].as_u64(), real["positive_objects"].as_u64()), (Some(4), Some(4)), "{real}");
    assert_eq!(real["positive_objects_best_iou"].as_array().map(Vec::len), Some(4), "{real}");
    for key in ["positive_recall_at_iou50", "positive_mean_best_mask_iou"] {
        assert!(real[key].as_f64().is_some_and(|v| (0.0..=1.0).contains(&v)), "{key}: {real}");
    }
    let per_photo = real["negative_detections_per_photo"].as_f64().unwrap();
    assert!((per_photo - real["negative_detections"].as_f64().unwrap() / 40.0).abs() < 1e-12, "{real}");
    // The pipeline on the hand-drawn masks: one record per object, each with a size and the
    // upright figures its view elevation asks for (their values: accuracy.rs).
    let objects = figures.as_object_mut().unwrap().remove("real_positive_objects").expect("real_positive_objects with --positives");
    let objects = objects.as_array().unwrap();
    assert_eq!(objects.len(), 4, "{objects:?}");
    for o in objects {
        assert!(o["size_m"].as_array().is_some_and(|s| s.len() == 3), "{o}");
        assert!(o["view_elevation_deg"].as_f64().is_some() && o["upright"]["angle_to_up_deg"].as_f64().is_some(), "{o}");
    }
    let calibration = figures.as_object_mut().unwrap().remove("detector_calibration").expect("detector_calibration");
    let bins = calibration.as_array().unwrap();
    assert_eq!(bins.len(), 10, "{calibration}");
    assert!(bins.iter().all(|b| b["precision_at_iou50"].as_f64().is_some_and(|p| (0.0..=1.0).contains(&p))), "{calibration}");
    let figures = figures.as_object().unwrap();
    let counts = ["frames", "gt_instances", "detections", "large_gt_instances", "evaluated_instances", "shape_instances", "empty_shapes"];
    let fractions = [
        "detector_recall_at_iou50",
        "detector_recall_at_iou50_large",
        "detector_precision_at_iou50",
        "detector_mean_best_mask_iou",
        "detector_score_threshold",
        "voxel_iou_mean",
        "normal_consistency_cubified_mean",
        "normal_consistency_refined_mean",
    ];
    let positive = ["chamfer_cubified_mean", "chamfer_refined_mean", "nocs_error_mean"];
    let spreads = ["depth_rel_error", "radius_rel_error", "lifted_radius_rel_error"];
    let mut expected: Vec<&str> = [&counts[..], &fractions, &positive, &spreads].concat();
    expected.sort_unstable();
    let mut keys: Vec<&str> = figures.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, expected, "the JSON's fields");
    assert_eq!(figures["frames"].as_u64(), Some(2));
    for key in counts {
        assert!(figures[key].as_u64().is_some(), "{key}: {}", figures[key]);
    }
    assert!(figures["gt_instances"].as_u64() >= Some(4) && figures["evaluated_instances"].as_u64() >= Some(4), "{figures:?}");
    // Every evaluated instance's mesh is measured, or counted as empty.
    let (evaluated, shapes, empty) = (figures["evaluated_instances"].as_u64(), figures["shape_instances"].as_u64(), figures["empty_shapes"].as_u64());
    assert_eq!(shapes.zip(empty).map(|(s, e)| s + e), evaluated, "{figures:?}");
    assert!(shapes >= Some(1), "{figures:?}");
    for key in fractions {
        let value = figures[key].as_f64().unwrap_or(f64::NAN);
        assert!((0.0..=1.0).contains(&value), "{key}: {}", figures[key]);
    }
    for key in positive {
        let value = figures[key].as_f64().unwrap_or(f64::NAN);
        assert!(value.is_finite() && value > 0.0, "{key}: {}", figures[key]);
    }
    for key in spreads {
        let spread = figures[key].as_object().unwrap_or_else(|| panic!("{key}: {}", figures[key]));
        assert!(!spread.is_empty());
        for (name, value) in spread {
            let value = value.as_f64().unwrap_or(f64::NAN);
            assert!(value.is_finite() && value >= 0.0, "{key}.{name}: {value}");
        }
    }
}
