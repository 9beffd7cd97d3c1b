//! The shipped models (the checkout's `models/`, pinned: never `$MSOS_MODELS`) through their Rust wrappers on real crops
//! of the example scene (a `msos synth` frame): every output has its contract's shape and is
//! finite, and the refinement keeps the mesh's triangles and moves each vertex by at most its
//! documented bound. Needs ONNX Runtime and the models.

use msos::geometry::voxel::VoxelGrid;
use msos::io::detections::read_detections_json;
use msos::io::intrinsics::resolve_intrinsics;
use msos::io::photo::read_photo;
use msos::pipeline::crop::{crop_detection, CropConfig, PixelBox};
use msos::pipeline::detector::DetectorConfig;
use msos::pipeline::models::detector::DetectorModel;
use msos::pipeline::models::msos::MsosModel;
use msos::pipeline::models::CropInput;
use msos::pipeline::targets::focal_px;
use msos::pipeline::models::nocs::{NocsModel, CHANNELS};
use msos::pipeline::models::refine::RefineModel;
use msos::pipeline::predict::shape::{mesh_from_voxel_logits, ShapeConfig};
use msos::pipeline::refine::CropProjection;

use super::common::{runtime, shipped_models_dir};

fn example(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join("scene").join(name)
}

/// Refinement stages of the shipped export × the per-stage offset bound (0.05 of the box
/// diagonal: `0.05·tanh`, scripts/msos_nets.py::RefineNet).
fn max_refine_offset(stages: usize) -> f64 {
    0.05 * stages as f64
}

/// The crops of the example's detections as the networks take them.
fn inputs_of<'a>(crops: &'a [msos::pipeline::crop::Crop], detections: &[msos::io::detections::DetectionInput], focal_px: f64) -> Vec<CropInput<'a>> {
    crops.iter().zip(detections).map(|(c, d)| CropInput { input: &c.input, category: d.category, focal_px, window_side_px: c.window.side_px }).collect()
}

/// The crops of the example's detections, cut at `size` px as the pipeline cuts them.
fn example_crops(photo: &image::RgbImage, detections: &[msos::io::detections::DetectionInput], size: usize) -> Vec<msos::pipeline::crop::Crop> {
    let (w, h) = (photo.width(), photo.height());
    detections
        .iter()
        .map(|d| {
            let [x_min, y_min, x_max, y_max] = d.bbox;
            crop_detection(photo.as_raw(), &d.mask, w, h, &PixelBox { x_min, y_min, x_max, y_max }, &CropConfig::new(size)).unwrap()
        })
        .collect()
}

#[test]
fn shipped_models_give_finite_outputs_of_the_contract_shapes_on_example_crops() {
    let runtime = runtime();
    let dir = shipped_models_dir();
    let msos = MsosModel::load(runtime, &dir.join("msos.onnx")).unwrap();
    let nocs = NocsModel::load(runtime, &dir.join("nocs.onnx")).unwrap();
    let refine = RefineModel::load(runtime, &dir.join("refine.onnx")).unwrap();
    let detector = DetectorModel::load(runtime, &dir.join("detector.onnx")).unwrap();
    assert_eq!(refine.voxel_size(), msos.voxel_size());

    let photo = read_photo(&example("color.png")).unwrap();
    let (w, h) = (photo.width(), photo.height());
    let intrinsics = resolve_intrinsics(example("K.json").to_str().unwrap()).unwrap();
    let detections = read_detections_json(&example("detections.json"), w, h).unwrap();
    let cut = |size: usize| example_crops(&photo, &detections, size);
    let crops = cut(msos.crop_size());
    let nocs_crops = cut(nocs.crop_size());
    let refine_crops = cut(refine.crop_size());
    let focal = focal_px(&intrinsics);
    let inputs = inputs_of(&crops, &detections, focal);

    let (q, v) = (nocs.crop_size(), msos.voxel_size());
    let outputs = msos.predict(&inputs).unwrap();
    assert_eq!(outputs.len(), crops.len());
    for out in &outputs {
        assert_eq!(out.voxel_logits.len(), v * v * v);
        assert!(out.voxel_logits.iter().all(|l| l.is_finite()));
        assert!(out.z_noce.is_finite() && out.z_noce > 0.0 && out.r_norm.is_finite() && out.r_norm > 0.0);
    }
    let colours = nocs.predict(&inputs_of(&nocs_crops, &detections, focal)).unwrap();
    assert!(CHANNELS == 18 && colours.iter().all(|c| c.len() == 3 * q * q && c.iter().all(|x| (0.0..=1.0).contains(x))));

    let size = intrinsics.size().unwrap();
    let intrinsics = intrinsics.with_size(size).unwrap();
    let stages = refine.stages();
    for ((crop, out), detection) in refine_crops.iter().zip(&outputs).zip(&detections) {
        let shape = mesh_from_voxel_logits(&out.voxel_logits, v, &ShapeConfig::default()).unwrap();
        let projection = CropProjection::new(&crop.window, &intrinsics, out.r_norm).unwrap();
        let refined = refine.refine(&crop.input, &shape.mesh_in_view, &projection).unwrap();
        assert_eq!(refined.triangles(), shape.mesh_in_view.triangles(), "{:?}", detection.category);
        let moved = refined
            .positions()
            .iter()
            .zip(shape.mesh_in_view.positions())
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        assert!(moved > 0.0 && moved <= max_refine_offset(stages) + 1e-6, "{:?}: largest vertex move {moved}", detection.category);
        // The refined mesh stays around the unit cube of the voxel grid it came from.
        let grid = VoxelGrid::unit_cube(v).unwrap();
        let (lo, hi) = refined.bounding_box().unwrap();
        for k in 0..3 {
            assert!(lo[k] >= grid.min()[k] - max_refine_offset(stages) && hi[k] <= -grid.min()[k] + max_refine_offset(stages));
        }
    }

    let found = detector.detect(photo.as_raw(), w, h, &DetectorConfig::default()).unwrap();
    assert!(!found.is_empty());
    for d in &found {
        assert_eq!(d.mask.len(), (w * h) as usize);
        assert!(d.score.is_finite() && (0.0..=1.0).contains(&d.score));
    }
}

#[test]
fn refinement_model_checks_its_inputs() {
    let refine = RefineModel::load(runtime(), &shipped_models_dir().join("refine.onnx")).unwrap();
    let p = refine.crop_size();
    let mesh = msos::geometry::mesh::uv_sphere(nalgebra::Point3::origin(), 0.3, 6, 8).unwrap();
    let intrinsics = msos::geometry::Intrinsics::camera25();
    let window = msos::pipeline::crop::CropWindow::for_box(&PixelBox { x_min: 300.0, y_min: 200.0, x_max: 339.0, y_max: 259.0 }, &CropConfig::new(p)).unwrap();
    let projection = CropProjection::new(&window, &intrinsics, 0.1).unwrap();
    let err = refine.refine(&[0.0; 7], &mesh, &projection).unwrap_err().to_string();
    assert!(err.contains("crop of 7 values"), "{err}");
    let crop = vec![0.0; 4 * p * p];
    let refined = refine.refine(&crop, &mesh, &projection).unwrap();
    assert_eq!(refined.positions().len(), mesh.positions().len());
}

/// The refinement's per-object sessions run on the calling thread when there are several
/// (`OnnxModel::load_sessions`), on the shared pool when there is one: both give the same
/// vertices, bit for bit, also when two threads run at once.
#[test]
fn refinement_on_the_calling_thread_equals_the_shared_pool_bit_for_bit() {
    let path = shipped_models_dir().join("refine.onnx");
    let pool = |threads| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let shared = pool(1).install(|| RefineModel::load(runtime(), &path)).unwrap();
    let caller = pool(2).install(|| RefineModel::load(runtime(), &path)).unwrap();
    let p = shared.crop_size();
    let mesh = msos::geometry::mesh::uv_sphere(nalgebra::Point3::origin(), 0.3, 12, 16).unwrap();
    let intrinsics = msos::geometry::Intrinsics::camera25();
    let window = msos::pipeline::crop::CropWindow::for_box(&PixelBox { x_min: 300.0, y_min: 200.0, x_max: 339.0, y_max: 259.0 }, &CropConfig::new(p)).unwrap();
    let projection = CropProjection::new(&window, &intrinsics, 0.1).unwrap();
    let crop: Vec<f32> = (0..4 * p * p).map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0).collect();
    let want = shared.refine(&crop, &mesh, &projection).unwrap();
    let (a, b) = pool(2).install(|| rayon::join(|| caller.refine(&crop, &mesh, &projection).unwrap(), || caller.refine(&crop, &mesh, &projection).unwrap()));
    assert!(want.positions().iter().zip(mesh.positions()).any(|(x, y)| x != y), "the refinement moved nothing");
    assert_eq!(a.positions(), want.positions());
    assert_eq!(b.positions(), want.positions());
}

/// The int8 copies (`models/int8/`, scripts/quantize_onnx.py): each is the shipped float model of
/// the same name quantized (its `msos.*` metadata is the float model's, plus how it was
/// quantized; the refinement, which int8 does not speed up, is the float file itself), loads
/// under the same contract, and gives nearly the float model's outputs on the example's crops.
/// The bounds are a few times the differences measured when they were made (models/README.md,
/// "Int8 copies").
#[test]
fn int8_copies_are_the_shipped_models_quantized_and_agree_with_them_on_example_crops() {
    let runtime = runtime();
    let float_dir = shipped_models_dir();
    let int8_dir = float_dir.join("int8");
    for name in ["msos.onnx", "nocs.onnx", "detector.onnx"] {
        let float = msos::pipeline::models::inspect(runtime, &float_dir.join(name)).unwrap().metadata;
        let int8 = msos::pipeline::models::inspect(runtime, &int8_dir.join(name)).unwrap().metadata;
        let how = int8.get("msos.quantization").unwrap_or_else(|| panic!("{name}: no msos.quantization"));
        assert!(how.starts_with("int8 QDQ"), "{name}: {how}");
        let own: std::collections::BTreeMap<_, _> = int8.iter().filter(|(k, _)| !k.starts_with("msos.quantization")).collect();
        let shipped: std::collections::BTreeMap<_, _> = float.iter().filter(|(k, _)| k.starts_with("msos.")).collect();
        assert_eq!(own, shipped, "{name}: re-quantize after a new export (scripts/quantize_onnx.py)");
    }
    assert_eq!(std::fs::read(int8_dir.join("refine.onnx")).unwrap(), std::fs::read(float_dir.join("refine.onnx")).unwrap());

    let photo = read_photo(&example("color.png")).unwrap();
    let (w, h) = (photo.width(), photo.height());
    let intrinsics = resolve_intrinsics(example("K.json").to_str().unwrap()).unwrap();
    let detections = read_detections_json(&example("detections.json"), w, h).unwrap();
    let focal = focal_px(&intrinsics);
    let cut = |size: usize| example_crops(&photo, &detections, size);

    let (msos_f, msos_q) = (MsosModel::load(runtime, &float_dir.join("msos.onnx")).unwrap(), MsosModel::load(runtime, &int8_dir.join("msos.onnx")).unwrap());
    let crops = cut(msos_f.crop_size());
    let (a, b) = (msos_f.predict(&inputs_of(&crops, &detections, focal)).unwrap(), msos_q.predict(&inputs_of(&crops, &detections, focal)).unwrap());
    for (f, q) in a.iter().zip(&b) {
        let z = (q.z_noce / f.z_noce - 1.0).abs();
        let r = (q.r_norm / f.r_norm - 1.0).abs();
        let both = f.voxel_logits.iter().zip(&q.voxel_logits).filter(|(x, y)| **x > 0.0 && **y > 0.0).count();
        let either = f.voxel_logits.iter().zip(&q.voxel_logits).filter(|(x, y)| **x > 0.0 || **y > 0.0).count();
        let occupancy_iou = both as f64 / either.max(1) as f64;
        eprintln!("int8 msos: z_noce {z:.4}, r_norm {r:.4} (relative), occupancy IoU {occupancy_iou:.3}");
        assert!(z < 0.03 && r < 0.03, "z_noce or r_norm moved by {z:.4} / {r:.4} (relative)");
        // Voxels at the surface (logits near 0) may flip; the occupied volume stays.
        assert!(occupancy_iou > 0.75, "occupancy IoU {occupancy_iou:.3}");
    }

    let (nocs_f, nocs_q) = (NocsModel::load(runtime, &float_dir.join("nocs.onnx")).unwrap(), NocsModel::load(runtime, &int8_dir.join("nocs.onnx")).unwrap());
    let crops = cut(nocs_f.crop_size());
    let (a, b) = (nocs_f.predict(&inputs_of(&crops, &detections, focal)).unwrap(), nocs_q.predict(&inputs_of(&crops, &detections, focal)).unwrap());
    for (f, q) in a.iter().zip(&b) {
        let mean = f.iter().zip(q).map(|(x, y)| f64::from((x - y).abs())).sum::<f64>() / f.len() as f64;
        eprintln!("int8 nocs: mean |difference| {mean:.4}");
        assert!(mean < 0.01, "NOCS colours moved by {mean:.4} on average");
    }

    let (det_f, det_q) = (DetectorModel::load(runtime, &float_dir.join("detector.onnx")).unwrap(), DetectorModel::load(runtime, &int8_dir.join("detector.onnx")).unwrap());
    let (a, b) = (det_f.detect(photo.as_raw(), w, h, &DetectorConfig::default()).unwrap(), det_q.detect(photo.as_raw(), w, h, &DetectorConfig::default()).unwrap());
    let iou = |x: &[bool], y: &[bool]| {
        let inter = x.iter().zip(y).filter(|(p, q)| **p && **q).count();
        let union = x.iter().zip(y).filter(|(p, q)| **p || **q).count();
        inter as f64 / union.max(1) as f64
    };
    for f in &a {
        let best = b.iter().filter(|q| q.category == f.category).map(|q| iou(&f.mask, &q.mask)).fold(0.0, f64::max);
        eprintln!("int8 detector: {:?} best mask IoU {best:.3}", f.category);
        assert!(best > 0.8, "{:?}: the int8 detector's best mask IoU with the float one's is {best:.3}", f.category);
    }
}

/// Mirror test-time augmentation (`--mirror-tta`) rests on two facts, checked on the example:
/// the crop of the mirrored image (masks and boxes mirrored) is the mirrored crop, and the
/// shipped MSOS network's averaged answer for the mirrored crops is its averaged answer for the
/// crops, mirrored: voxels reversed along x, the same depth and radius.
#[test]
fn mirror_averaging_answers_the_mirrored_image_with_the_mirrored_object() {
    use msos::pipeline::models::msos::{mirror_averaged, mirror_crop};
    let runtime = runtime();
    let msos = MsosModel::load(runtime, &shipped_models_dir().join("msos.onnx")).unwrap();
    let (p, v) = (msos.crop_size(), msos.voxel_size());
    let photo = read_photo(&example("color.png")).unwrap();
    let (w, h) = (photo.width(), photo.height());
    let detections = read_detections_json(&example("detections.json"), w, h).unwrap();
    let mirrored_photo = image::imageops::flip_horizontal(&photo);
    let mirrored_detections: Vec<_> = detections
        .iter()
        .map(|d| {
            let mut m = d.clone();
            let [x_min, y_min, x_max, y_max] = d.bbox;
            m.bbox = [f64::from(w - 1) - x_max, y_min, f64::from(w - 1) - x_min, y_max];
            m.mask = d.mask.chunks_exact(w as usize).flat_map(|row| row.iter().rev().copied()).collect();
            m
        })
        .collect();
    let crops = example_crops(&photo, &detections, p);
    let mirrored_crops = example_crops(&mirrored_photo, &mirrored_detections, p);
    for (c, m) in crops.iter().zip(&mirrored_crops) {
        let want = mirror_crop(&c.input, p);
        let worst = want.iter().zip(&m.input).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "the mirrored image's crop differs from the mirrored crop by {worst}");
    }
    let focal = 600.0;
    let plain = mirror_averaged(&inputs_of(&crops, &detections, focal), p, v, |c| msos.predict(c)).unwrap();
    let mirrored = mirror_averaged(&inputs_of(&mirrored_crops, &detections, focal), p, v, |c| msos.predict(c)).unwrap();
    for (a, b) in plain.iter().zip(&mirrored) {
        assert!((a.z_noce / b.z_noce - 1.0).abs() < 1e-4, "z_noce {} vs {}", a.z_noce, b.z_noce);
        assert!((a.r_norm / b.r_norm - 1.0).abs() < 1e-4, "r_norm {} vs {}", a.r_norm, b.r_norm);
        let back = mirror_crop(&b.voxel_logits, v);
        let worst = a.voxel_logits.iter().zip(&back).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-3, "voxel logits differ from the mirrored answer's by {worst}");
    }
    // Without the averaging the network is not mirror-symmetric: the test would find that.
    let one = msos.predict(&inputs_of(&crops, &detections, focal)).unwrap();
    let one_mirrored = msos.predict(&inputs_of(&mirrored_crops, &detections, focal)).unwrap();
    let moved = one.iter().zip(&one_mirrored).map(|(a, b)| (a.z_noce / b.z_noce - 1.0).abs()).fold(0.0, f64::max);
    assert!(moved > 1e-6, "the network alone answered the mirrored crops alike (depth within {moved})");
}
