//! The pose stage's modes (`--depth observed`, `--nocs gt`) with known answers, through the
//! library on a frame written by `msos synth`'s code: observed depth + GT NOCS on GT detections
//! give the GT pose (the oracle), the NOCS network is not run with `--nocs gt`, and the records
//! `msos batch` makes from it evaluate to 100. No ONNX model is needed: a stand-in MSOS network
//! returns a ball, which only the mesh outputs use in these modes.

use msos::dataset::{list_frames, read_frame, DatasetSpec, Frame, ReadOptions};
use msos::eval::{evaluate, EvalConfig, MEAN_ROW, ROW_NAMES, SUMMARY_COLUMNS};
use msos::geometry::boxes::IouMode;
use msos::geometry::Intrinsics;
use msos::pipeline::batch::{eval_record, frame_depth_map, frame_nocs_map, gt_detections};
use msos::pipeline::crop::CropWindow;
use msos::pipeline::detector::Detection;
use msos::pipeline::models::msos::MsosOutput;
use msos::pipeline::models::CropInput;
use msos::pipeline::predict::{
    predict_image, DepthMode, DepthSource, ImagePrediction, Networks, NocsMode, NocsSource, PredictConfig, PredictModes,
};
use msos::pipeline::targets::{focal_px, z_noce};
use msos::pipeline::PipelineError;
use msos::synth::generate::{generate, SynthConfig};

const CROP: usize = 64;
const VOXELS: usize = 16;

/// An MSOS network that sees a ball at the GT depth of each detection, and a NOCS network that
/// must not be asked (the tests run with `--nocs gt`) unless `nocs_allowed`.
struct BallNetworks {
    outputs: Vec<MsosOutput>,
    nocs_allowed: bool,
}

impl BallNetworks {
    fn new(frame: &Frame, detections: &[Detection], config: &PredictConfig, nocs_allowed: bool) -> Self {
        let v = VOXELS as f64;
        let ball: Vec<f32> = (0..VOXELS.pow(3))
            .map(|k| {
                let (x, y, z) = ((k % VOXELS) as f64, ((k / VOXELS) % VOXELS) as f64, (k / VOXELS / VOXELS) as f64);
                let r = ((x + 0.5 - v / 2.0).powi(2) + (y + 0.5 - v / 2.0).powi(2) + (z + 0.5 - v / 2.0).powi(2)).sqrt();
                if r < 0.4 * v { 4.0 } else { -4.0 }
            })
            .collect();
        let outputs = frame
            .instances
            .iter()
            .zip(detections)
            .map(|(instance, detection)| {
                let pose = instance.gt.unwrap().camera_from_object().unwrap();
                let depth = pose.isometry.translation.vector.z;
                let tau = CropWindow::for_box(&detection.bbox, &config.crop).unwrap().tau();
                MsosOutput { voxel_logits: ball.clone(), z_noce: z_noce(depth, tau, focal_px(&frame.intrinsics)), r_norm: pose.scaling() / 2.0 / depth }
            })
            .collect();
        Self { outputs, nocs_allowed }
    }
}

impl Networks for BallNetworks {
    fn crop_size(&self) -> usize {
        CROP
    }
    fn voxel_size(&self) -> usize {
        VOXELS
    }
    fn msos(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError> {
        assert_eq!(crops.len(), self.outputs.len());
        Ok(self.outputs.clone())
    }
    fn nocs(&self, crops: &[CropInput<'_>]) -> Result<Vec<Vec<f32>>, PipelineError> {
        assert!(self.nocs_allowed, "the NOCS network ran although the NOCS map was given");
        // A constant guess: what a poor network would say.
        Ok(vec![vec![0.5; 3 * CROP * CROP]; crops.len()])
    }
}

fn synth_frames(scenes: u32, frames: u32, seed: u64) -> (tempfile::TempDir, Vec<Frame>) {
    let dir = tempfile::tempdir().unwrap();
    generate(&SynthConfig::new(scenes, frames, seed, "val", Intrinsics::camera25()), dir.path(), &|| {}).unwrap();
    let spec = DatasetSpec::synth(dir.path(), "val").unwrap();
    let frames = list_frames(&spec).unwrap().iter().map(|id| read_frame(&spec, id, &ReadOptions::default()).unwrap()).collect();
    (dir, frames)
}

fn run(frame: &Frame, modes: &PredictModes<'_>, nocs_allowed: bool) -> ImagePrediction {
    let detections = gt_detections(frame);
    let config = PredictConfig { refine_mesh: false, ..PredictConfig::new(CROP, 7) };
    let networks = BallNetworks::new(frame, &detections, &config, nocs_allowed);
    predict_image(&networks, &frame.color, &frame.intrinsics, &detections, &[], modes, &config).unwrap()
}

#[test]
fn observed_depth_and_gt_nocs_give_the_gt_pose() {
    let (_dir, frames) = synth_frames(3, 1, 21);
    let mut checked = 0;
    for frame in &frames {
        let depth = frame_depth_map(frame).unwrap();
        let nocs = frame_nocs_map(frame).unwrap();
        let modes = PredictModes { depth: DepthSource::Observed(&depth), nocs: NocsSource::Gt(&nocs) };
        let prediction = run(frame, &modes, false);
        assert_eq!((prediction.depth_mode, prediction.nocs_mode), (DepthMode::Observed, NocsMode::Gt));
        for (object, instance) in prediction.objects.iter().zip(&frame.instances) {
            assert!(object.is_ok(), "{} instance {}: {:?}", frame.id, instance.instance_id, object.status);
            let pose = &object.pose.as_ref().unwrap().camera_from_object;
            let gt = instance.gt.unwrap().camera_from_object().unwrap();
            let dt_mm = (pose.isometry.translation.vector - gt.isometry.translation.vector).norm() * 1e3;
            let dr_deg = (pose.isometry.rotation * gt.isometry.rotation.inverse()).angle().to_degrees();
            let ds_mm = (pose.scaling() - gt.scaling()).abs() * 1e3;
            // The bounds of the synth GT check (8-bit coord, mm depth): the fit is the GT's own.
            assert!(dt_mm < 1.0 && dr_deg < 0.1 && ds_mm < 1.0, "{} instance {}: {dt_mm} mm, {dr_deg}°, {ds_mm} mm", frame.id, instance.instance_id);
            // Extents come from the visible part: never larger than the box (1/255 quantisation).
            let extents = object.pose.as_ref().unwrap().extents;
            let gt_extents = instance.gt.unwrap().extents();
            assert!((extents - gt_extents).iter().all(|d| *d < 2.0 / 255.0), "{extents:?} vs {gt_extents:?}");
            checked += 1;
        }
    }
    assert!(checked >= 8, "only {checked} objects");
}

#[test]
fn oracle_records_evaluate_to_one_hundred() {
    // Seed 32: the six v2 frames hold all six categories.
    let (_dir, frames) = synth_frames(3, 2, 32);
    let records: Vec<_> = frames
        .iter()
        .map(|frame| {
            let depth = frame_depth_map(frame).unwrap();
            let nocs = frame_nocs_map(frame).unwrap();
            let modes = PredictModes { depth: DepthSource::Observed(&depth), nocs: NocsSource::Gt(&nocs) };
            let prediction = run(frame, &modes, false);
            let record = eval_record(frame, &prediction, &[]).unwrap();
            // The record survives its own serialisation exactly.
            let line = record.to_json_line().unwrap();
            assert_eq!(msos::eval::record::parse_line(&line, std::path::Path::new("mem"), 1).unwrap(), record);
            record
        })
        .collect();
    let classes: std::collections::BTreeSet<_> = records.iter().flat_map(|r| &r.ground_truth).map(|g| g.category).collect();
    assert_eq!(classes.len(), 6, "the set must hold all six categories: {classes:?}");
    for mode in [IouMode::Legacy, IouMode::Aabb] {
        let result = evaluate(&records, &EvalConfig::with_mode(mode)).unwrap();
        // Per class (the mean is n/a when this small set misses a class): every headline column.
        for (row, class) in ROW_NAMES[..MEAN_ROW].iter().enumerate() {
            for (_, label, cell) in SUMMARY_COLUMNS {
                let ap = 100.0 * result.summary_value(row, cell);
                assert!(ap.is_nan() || ap >= 99.0, "{mode:?} {class} {label}: {ap}");
            }
        }
        assert!((0..MEAN_ROW).filter(|&row| !result.summary_value(row, SUMMARY_COLUMNS[0].2).is_nan()).count() >= 4);
    }
}

#[test]
fn each_mode_alone_changes_only_its_input() {
    let (_dir, frames) = synth_frames(1, 1, 23);
    let frame = &frames[0];
    let nocs = frame_nocs_map(frame).unwrap();
    // GT NOCS against the rendered ball: a pose is found, but not the GT's (the ball is not the object).
    let prediction = run(frame, &PredictModes { depth: DepthSource::Rendered, nocs: NocsSource::Gt(&nocs) }, false);
    assert_eq!((prediction.depth_mode, prediction.nocs_mode), (DepthMode::Rendered, NocsMode::Gt));
    assert!(prediction.objects.iter().any(|o| o.is_ok()));
    // Observed depth with the network's (constant) NOCS: the network runs; a constant NOCS map
    // has no spread, so no object gets a pose, and each says why.
    let depth = frame_depth_map(frame).unwrap();
    let prediction = run(frame, &PredictModes { depth: DepthSource::Observed(&depth), nocs: NocsSource::Model }, true);
    assert_eq!(prediction.depth_mode, DepthMode::Observed);
    for object in &prediction.objects {
        assert!(!object.is_ok() && object.pose.is_none(), "{:?}", object.status);
    }
    // A map of another size is an error of the run, not of an object.
    let small = msos::pipeline::predict::DepthMap::new(msos::geometry::ImageSize::new(2, 2), vec![1.0; 4]).unwrap();
    let detections = gt_detections(frame);
    let config = PredictConfig { refine_mesh: false, ..PredictConfig::new(CROP, 7) };
    let networks = BallNetworks::new(frame, &detections, &config, true);
    let err = predict_image(&networks, &frame.color, &frame.intrinsics, &detections, &[], &PredictModes { depth: DepthSource::Observed(&small), nocs: NocsSource::Model }, &config)
        .unwrap_err()
        .to_string();
    assert!(err.contains("observed depth map is 2x2"), "{err}");
}

/// `msos predict --depth observed --nocs gt` on a synth frame with its GT masks as detections:
/// the JSON records the modes, and every pose is the GT's. Needs the shipped models (the MSOS
/// network still makes the meshes).
#[test]
fn predict_cli_oracle_gives_the_gt_pose_and_records_the_modes() {
    let (dir, frames) = synth_frames(1, 1, 24);
    let frame = &frames[0];
    let mut entries = Vec::new();
    for (k, (detection, instance)) in gt_detections(frame).iter().zip(&frame.instances).enumerate() {
        let mask = image::GrayImage::from_fn(frame.mask.width(), frame.mask.height(), |x, y| {
            image::Luma([u8::from(detection.mask[(y * frame.mask.width() + x) as usize]) * 255])
        });
        msos::io::png::write_gray_png(&dir.path().join(format!("mask{k}.png")), &mask).unwrap();
        let b = detection.bbox;
        entries.push(format!(
            r#"{{"category": {}, "bbox": [{}, {}, {}, {}], "mask": "mask{k}.png"}}"#,
            instance.category.class_id(),
            b.x_min,
            b.y_min,
            b.x_max,
            b.y_max
        ));
    }
    let detections = dir.path().join("detections.json");
    std::fs::write(&detections, format!(r#"{{"detections": [{}]}}"#, entries.join(", "))).unwrap();
    let out = dir.path().join("out");
    let predict = |extra: &[&std::ffi::OsStr]| {
        crate::common::msos_bin()
            .arg("predict")
            .arg(&frame.paths.color)
            .args(["--intrinsics", "camera", "--no-refine", "--detections"])
            .arg(&detections)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    let os = |s: &'static str| std::ffi::OsStr::new(s);
    let run = predict(&[os("--depth"), os("observed"), os("--observed-depth"), frame.paths.depth.as_os_str(), os("--nocs"), os("gt"), os("--gt-nocs"), frame.paths.coord.as_os_str()]);
    let log = format!("{}{}", String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    assert_eq!(run.status.code(), Some(0), "{log}");
    let record: msos::io::prediction::PredictionFile = serde_json::from_slice(&std::fs::read(out.join("0000_color.json")).unwrap()).unwrap();
    assert_eq!((record.depth_source.as_str(), record.nocs_source.as_str()), ("observed", "gt"));
    assert!(record.observed_depth.as_deref().is_some_and(|p| p.ends_with("0000_depth.png")));
    for (object, instance) in record.objects.iter().zip(&frame.instances) {
        let rt = object.rt.unwrap_or_else(|| panic!("object {} failed: {:?}", object.index, object.reason));
        let gt = instance.gt.unwrap().rt;
        let worst = (0..3).flat_map(|r| (0..4).map(move |c| (r, c))).map(|(r, c)| (rt[r][c] - gt[r][c]).abs()).fold(0.0, f64::max);
        assert!(worst < 2e-3, "object {}: RT differs from the GT by {worst}", object.index);
    }

    // A mode without its map, or a map without its mode, is refused before any model loads.
    for (args, needle) in [
        (vec![os("--depth"), os("observed")], "--depth observed needs --observed-depth"),
        (vec![os("--nocs"), os("gt")], "--nocs gt needs --gt-nocs"),
        (vec![os("--gt-nocs"), frame.paths.coord.as_os_str()], "only used with --nocs gt"),
        (vec![os("--depth"), os("observed"), os("--observed-depth"), frame.paths.mask.as_os_str()], "0000_mask.png"),
    ] {
        let run = predict(&args);
        let err = String::from_utf8_lossy(&run.stderr).into_owned();
        assert_eq!(run.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// Chamfer distance (squared, normalised view frame) between two meshes, seeded.
fn chamfer(a: &msos::geometry::TriMesh, b: &msos::geometry::TriMesh) -> f64 {
    use msos::geometry::shape::{shape_metrics, ShapeMetricsConfig};
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    shape_metrics(a, b, &ShapeMetricsConfig { samples: 4000 }, &mut rng).unwrap().chamfer
}

/// Ray-frame voxels (msos/3) round trip: GT voxels cut in the ray frame and read by the pipeline
/// in the ray frame give meshes close to the GT mesh in camera axes; read as camera-axes voxels
/// they are farther from it, the more so the farther the object is off the image centre. And
/// the ray-frame mesh is exactly the camera-frame one turned by the window centre's ray rotation.
#[test]
fn ray_frame_voxels_are_turned_into_camera_axes_as_their_targets_were_cut() {
    use msos::dataset::obj_models::read_model_mesh;
    use msos::pipeline::targets::{mesh_in_view, VoxelFrame};
    use msos::pipeline::training::{instance_sample, SampleConfig};

    let (dir, frames) = synth_frames(4, 1, 21);
    let spec = DatasetSpec::synth(dir.path(), "val").unwrap();
    let camera = PredictConfig { refine_mesh: false, ..PredictConfig::new(CROP, 7) };
    let ray = PredictConfig { voxel_frame: VoxelFrame::Ray, ..camera };
    let samples = SampleConfig { crop: camera.crop, voxel_size: VOXELS, min_pixels: 0, voxel_frame: VoxelFrame::Ray, mask_noise: None };
    // (degrees off the centre, chamfer read in the ray frame, chamfer read as camera axes)
    let mut rows = Vec::new();
    for frame in &frames {
        let detections = gt_detections(frame);
        let mut gt_meshes = Vec::new();
        let outputs = frame
            .instances
            .iter()
            .map(|instance| {
                let mesh = read_model_mesh(&spec, instance).unwrap();
                let sample = instance_sample(frame, instance, &mesh, &samples).unwrap().unwrap();
                gt_meshes.push(mesh_in_view(&mesh, &instance.gt.unwrap().camera_from_object().unwrap()).unwrap());
                let logits = sample.voxels.iter().map(|&v| if v > 0 { 4.0 } else { -4.0 }).collect();
                MsosOutput { voxel_logits: logits, z_noce: f64::from(sample.z_noce), r_norm: f64::from(sample.r_norm) }
            })
            .collect();
        // The ball's stand-in with the GT voxels as its answers.
        let networks = BallNetworks { outputs, nocs_allowed: true };
        let run = |config: &PredictConfig| predict_image(&networks, &frame.color, &frame.intrinsics, &detections, &[], &PredictModes::default(), config).unwrap();
        let (as_ray, as_camera) = (run(&ray), run(&camera));
        for ((r, c), gt) in as_ray.objects.iter().zip(&as_camera.objects).zip(&gt_meshes) {
            let (r_mesh, c_mesh) = (&r.shape.as_ref().unwrap().mesh_in_view, &c.shape.as_ref().unwrap().mesh_in_view);
            let turn = frame.intrinsics.camera_from_ray(&r.window.unwrap().center_px);
            for (a, b) in r_mesh.positions().iter().zip(c_mesh.positions()) {
                assert!((a - turn * b).norm() < 1e-12);
            }
            rows.push((turn.angle().to_degrees(), chamfer(r_mesh, gt), chamfer(c_mesh, gt)));
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let far: Vec<_> = rows.iter().filter(|r| r.0 > 8.0).collect();
    let (ray_far, camera_far) = (mean(&far.iter().map(|r| r.1).collect::<Vec<_>>()), mean(&far.iter().map(|r| r.2).collect::<Vec<_>>()));
    println!("{rows:.4?}\n{} objects more than 8° off the centre: chamfer x1e3 {:.3} (ray frame) vs {:.3} (read as camera axes)", far.len(), 1e3 * ray_far, 1e3 * camera_far);
    assert!(far.len() >= 5, "only {} objects off the centre: {rows:?}", far.len());
    assert!(ray_far < 0.8 * camera_far, "ray {ray_far} vs camera {camera_far}");
    // Near the centre the two readings agree.
    let near: Vec<_> = rows.iter().filter(|r| r.0 < 4.0).collect();
    assert!(!near.is_empty(), "{rows:?}");
    for &&(deg, r, c) in &near {
        assert!((r - c).abs() <= 0.1 * c, "{deg}°: {r} vs {c}");
    }
}
