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
    let cut = |size: usize| -> Vec<_> {
        detections
            .iter()
            .map(|d| {
                let [x_min, y_min, x_max, y_max] = d.bbox;
                crop_detection(photo.as_raw(), &d.mask, w, h, &PixelBox { x_min, y_min, x_max, y_max }, &CropConfig::new(size)).unwrap()
            })
            .collect()
    };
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
