//! The `msos predict` pipeline with known answers, through the library: lifting of a rendered
//! box, the pose solver on synthesized NOCS + rendered depth with outliers, RGB-OD's depth shift,
//! and the whole image pipeline with exact "networks" (voxels, NOCE depth, radius and NOCS maps
//! computed from the ground truth), including its output files. No ONNX model is needed.

use msos::dataset::Category;
use msos::geometry::raster::{rasterize, DepthBuffer, RasterBuffer, RasterConfig};
use msos::geometry::voxel::{voxelize, VoxelGrid};
use msos::geometry::{ImageSize, Intrinsics, TriMesh};
use msos::pipeline::crop::{CropConfig, CropWindow, PixelBox};
use msos::pipeline::detector::Detection;
use msos::pipeline::models::msos::MsosOutput;
use msos::pipeline::models::CropInput;
use msos::pipeline::predict::lift::{lift_mesh, LiftConfig};
use msos::pipeline::predict::outputs::{output_files, OutputNames, OutputOptions, RunInfo};
use msos::pipeline::predict::pose::{correspondences, solve_pose, PoseConfig};
use msos::pipeline::predict::rgbod::DepthPoint;
use msos::pipeline::predict::{
    predict_image, predict_object, Networks, ObjectInputs, ObjectStatus, PredictConfig, PredictModes, RgbOdOutcome, Stage,
};
use msos::pipeline::targets::{camera_from_view_point, focal_px, view_from_object, z_noce};
use msos::pipeline::PipelineError;
use nalgebra::{Point3, Similarity3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A box of the given extents, scaled to unit diagonal, centred at the origin: 8 vertices,
/// 12 outward counter-clockwise triangles.
fn unit_box(extents: [f64; 3]) -> TriMesh {
    let diag = extents.iter().map(|e| e * e).sum::<f64>().sqrt();
    let positions = (0..8)
        .map(|i| {
            let pick = |bit: u32, e: f64| if i & (1 << bit) == 0 { -e / 2.0 / diag } else { e / 2.0 / diag };
            Point3::new(pick(0, extents[0]), pick(1, extents[1]), pick(2, extents[2]))
        })
        .collect();
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    TriMesh::new(positions, quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect()).unwrap()
}

fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(rng.random_range(-3.0..3.0), rng.random_range(-1.4..1.4), rng.random_range(-3.0..3.0))
}

fn rotation_error_deg(a: &Similarity3<f64>, b: &Similarity3<f64>) -> f64 {
    (a.isometry.rotation * b.isometry.rotation.inverse()).angle().to_degrees()
}

/// A ground-truth object: its unit-diagonal mesh and pose.
struct Truth {
    mesh_in_object: TriMesh,
    camera_from_object: Similarity3<f64>,
    category: Category,
}

/// Intrinsics of the `P × P` crop `window`, so a render with them samples exactly at the crop's
/// pixel centres (`i = (u − u_c + H_o/2)/τ − ½`).
fn crop_intrinsics(k: &Intrinsics, window: &CropWindow) -> Intrinsics {
    let tau = window.tau();
    let half = window.side_px / 2.0;
    let cx = (k.cx() - window.center_px.x + half) / tau - 0.5;
    let cy = (k.cy() - window.center_px.y + half) / tau - 0.5;
    let p = window.size_px as u32;
    Intrinsics::new(k.fx() / tau, k.fy() / tau, cx, cy, Some(ImageSize::new(p, p))).unwrap()
}

/// The exact NOCS map `[3, P, P]` of an object on a crop (0 where the object is not seen).
fn nocs_map(truth: &Truth, k: &Intrinsics, window: &CropWindow) -> Vec<f32> {
    let p = window.size_px;
    let kc = crop_intrinsics(k, window);
    let buffer = rasterize(&truth.mesh_in_object, &truth.camera_from_object, &kc, ImageSize::new(p as u32, p as u32), &RasterConfig::default()).unwrap();
    let mut map = vec![0.0f32; 3 * p * p];
    for j in 0..p {
        for i in 0..p {
            if let Some(hit) = buffer.hit(i as u32, j as u32) {
                let tri = truth.mesh_in_object.triangles()[hit.triangle_id as usize];
                let point = (0..3).fold(Vector3::zeros(), |acc, v| acc + truth.mesh_in_object.positions()[tri[v] as usize].coords * f64::from(hit.barycentric[v]));
                for c in 0..3 {
                    map[c * p * p + j * p + i] = (point[c] + 0.5) as f32;
                }
            }
        }
    }
    map
}

/// What exact networks would say about an object seen through `window`.
fn exact_msos(truth: &Truth, k: &Intrinsics, window: &CropWindow, voxel_size: usize) -> MsosOutput {
    let rotation = view_from_object(&truth.camera_from_object);
    let mesh_in_view = truth.mesh_in_object.map_positions(|p| rotation * p).unwrap();
    let grid = voxelize(&mesh_in_view, VoxelGrid::unit_cube(voxel_size).unwrap()).unwrap();
    let depth = truth.camera_from_object.isometry.translation.vector.z;
    MsosOutput {
        voxel_logits: grid.occupancy().iter().map(|&o| if o { 4.0 } else { -4.0 }).collect(),
        z_noce: z_noce(depth, window.tau(), focal_px(k)),
        r_norm: truth.camera_from_object.scaling() / 2.0 / depth,
    }
}

/// Returns prepared outputs in order, like a network that is always right.
struct ExactNetworks {
    crop_size: usize,
    voxel_size: usize,
    msos: Vec<MsosOutput>,
    nocs: Vec<Vec<f32>>,
}

impl Networks for ExactNetworks {
    fn crop_size(&self) -> usize {
        self.crop_size
    }
    fn voxel_size(&self) -> usize {
        self.voxel_size
    }
    fn msos(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError> {
        assert_eq!(crops.len(), self.msos.len());
        Ok(self.msos.clone())
    }
    fn nocs(&self, crops: &[CropInput<'_>]) -> Result<Vec<Vec<f32>>, PipelineError> {
        assert_eq!(crops.len(), self.nocs.len());
        Ok(self.nocs.clone())
    }
}

/// Two boxes side by side in a CAMERA25 image, rendered as a scene: detections from the render.
fn two_object_scene() -> (Vec<Truth>, Vec<Detection>, RasterBuffer) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let truths = vec![
        Truth {
            mesh_in_object: unit_box([0.3, 0.5, 0.2]),
            camera_from_object: Similarity3::from_parts(Translation3::new(-0.15, 0.05, 1.0), random_rotation(&mut rng), 0.25),
            category: Category::Camera,
        },
        Truth {
            mesh_in_object: unit_box([0.6, 0.35, 0.45]),
            camera_from_object: Similarity3::from_parts(Translation3::new(0.18, -0.04, 1.2), random_rotation(&mut rng), 0.3),
            category: Category::Laptop,
        },
    ];
    let k = Intrinsics::camera25();
    let size = k.size().unwrap();
    let mut buffer = RasterBuffer::new(size);
    for (id, t) in truths.iter().enumerate() {
        buffer.draw(&t.mesh_in_object, &t.camera_from_object, &k, id as u32, &RasterConfig::default()).unwrap();
    }
    let detections = truths
        .iter()
        .enumerate()
        .map(|(id, t)| {
            let mask: Vec<bool> = buffer.mesh_id().iter().map(|&m| m == id as u32).collect();
            let bbox = PixelBox::of_mask(&mask, size.width).unwrap();
            Detection { category: t.category, score: 0.9, bbox, mask }
        })
        .collect();
    (truths, detections, buffer)
}

#[test]
fn lifting_recovers_the_centre_of_rendered_boxes() {
    let k = Intrinsics::camera25();
    let size = k.size().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for case in 0..6 {
        let rotation = random_rotation(&mut rng);
        let extents = [rng.random_range(0.2..0.6), rng.random_range(0.2..0.6), rng.random_range(0.2..0.6)];
        let mesh_in_view = unit_box(extents).map_positions(|p| rotation * p).unwrap();
        let radius = rng.random_range(0.06..0.15);
        let center = Point3::new(rng.random_range(-0.25..0.25), rng.random_range(-0.15..0.15), rng.random_range(0.7..1.6));
        let placed = mesh_in_view.map_positions(|m| camera_from_view_point(m, &center, radius)).unwrap();
        let render = rasterize(&placed, &Similarity3::identity(), &k, size, &RasterConfig::default()).unwrap();
        let mask: Vec<bool> = render.depth_m().iter().map(|d| d.is_finite()).collect();
        let bbox = PixelBox::of_mask(&mask, size.width).unwrap();
        let lifted = lift_mesh(&mesh_in_view, &bbox, &k, size, center.z, radius, &LiftConfig::default()).unwrap();
        // Box edges are quantised to whole pixels: ±½ px of the ~f/Z metres per pixel.
        let metres_per_px = center.z / k.fx();
        let error = (lifted.center_in_camera - center).norm();
        assert!(error < 0.75 * metres_per_px, "case {case}: centre off by {error} m ({} px)", error / metres_per_px);
        assert!((lifted.radius_m() / radius - 1.0).abs() < 0.02, "case {case}: radius {} vs {radius}", lifted.radius_m());
        assert_eq!(lifted.depth_m(), center.z);
    }
}

#[test]
fn pose_solver_recovers_a_known_similarity_with_20_percent_outliers() {
    let k = Intrinsics::camera25();
    let size = k.size().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for case in 0..4 {
        let truth = Truth {
            mesh_in_object: unit_box([rng.random_range(0.3..0.6), rng.random_range(0.3..0.6), rng.random_range(0.3..0.6)]),
            camera_from_object: Similarity3::from_parts(
                Translation3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.1..0.1), rng.random_range(0.8..1.5)),
                random_rotation(&mut rng),
                rng.random_range(0.15..0.35),
            ),
            category: Category::Camera,
        };
        // D_r through the same render the pipeline uses, the mask from it.
        let render = rasterize(&truth.mesh_in_object, &truth.camera_from_object, &k, size, &RasterConfig { cull_back_faces: true, ..RasterConfig::default() }).unwrap();
        let mask: Vec<bool> = render.depth_m().iter().map(|d| d.is_finite()).collect();
        let bbox = PixelBox::of_mask(&mask, size.width).unwrap();
        let window = CropWindow::for_box(&bbox, &CropConfig::new(128)).unwrap();
        let mut map = nocs_map(&truth, &k, &window);
        // 20 % of the pairs get a random NOCS value (outliers).
        let plane = 128 * 128;
        let mut outliers = 0;
        for c in 0..plane {
            if rng.random_bool(0.2) {
                for ch in 0..3 {
                    map[ch * plane + c] = rng.random::<f32>();
                }
                outliers += 1;
            }
        }
        assert!(outliers > plane / 6);
        let pairs = correspondences(&mask, render.depth_m(), size, &k, &window, &map);
        assert!(pairs.nocs.len() > 1000, "case {case}: {} pairs", pairs.nocs.len());
        let pose = solve_pose(&pairs, &PoseConfig::default(), &mut ChaCha8Rng::seed_from_u64(case)).unwrap();
        let (est, gt) = (&pose.camera_from_object, &truth.camera_from_object);
        let t_err = (est.isometry.translation.vector - gt.isometry.translation.vector).norm();
        let r_err = rotation_error_deg(est, gt);
        let s_err = (est.scaling() / gt.scaling() - 1.0).abs();
        // Not exact: each image pixel takes the NOCS value of the nearest crop pixel, whose centre
        // is up to τ/2 px away, and for τ near 1 that offset drifts slowly across the object (a
        // stretch of up to ~½ px over the object's extent).
        assert!(t_err < 2e-3 && r_err < 1.0 && s_err < 0.01, "case {case}: t {t_err} m, R {r_err}°, s {s_err}");
        let inlier_ratio = pose.inliers as f64 / pose.correspondences as f64;
        assert!((0.7..0.9).contains(&inlier_ratio), "case {case}: inlier ratio {inlier_ratio}");
        // Extents: the box's own, up to the sampling of its silhouette and the odd outlier that
        // lands within the RANSAC threshold.
        let (lo, hi) = truth.mesh_in_object.bounding_box().unwrap();
        let expected = hi - lo;
        for a in 0..3 {
            assert!(pose.extents[a] > expected[a] - 0.03 && pose.extents[a] < expected[a] + 0.2, "case {case}: extents {} vs {expected}", pose.extents);
        }
    }
}

/// One object of the two-object scene through stages 4–8 with exact network outputs.
fn run_exact_object(index: usize, depth_point: Option<DepthPoint>, detection: Option<&Detection>) -> msos::pipeline::predict::ObjectPrediction {
    let (truths, detections, _) = two_object_scene();
    let k = Intrinsics::camera25();
    let config = PredictConfig::new(128, 1);
    let detection = detection.unwrap_or(&detections[index]);
    let window = CropWindow::for_box(&detection.bbox, &config.crop).unwrap();
    let msos = exact_msos(&truths[index], &k, &window, 64);
    let map = nocs_map(&truths[index], &k, &window);
    let inputs = ObjectInputs { index, detection, window, msos: &msos, voxel_size: 64, nocs_map: &map, nocs_window: window, depth_point, modes: PredictModes::default(), refine: None };
    predict_object(&inputs, &k, &config, &mut DepthBuffer::new(k.size().unwrap()))
}

#[test]
fn rgb_od_moves_the_depth_by_exactly_the_offset() {
    let k = Intrinsics::camera25();
    let rgb = run_exact_object(1, None, None);
    assert!(rgb.is_ok(), "{:?}", rgb.status);
    let lift = rgb.lift.as_ref().unwrap();
    // D_r of the RGB lift at the mask pixel nearest the box centre.
    let render = rasterize(&lift.mesh_in_camera, &Similarity3::identity(), &k, k.size().unwrap(), &RasterConfig { cull_back_faces: true, ..RasterConfig::default() }).unwrap();
    let c = rgb.bbox.center();
    let (col, row) = (c.x.round() as u32, c.y.round() as u32);
    let rendered = f64::from(render.hit(col, row).unwrap().depth_m);
    let offset = 0.0625;
    let point = DepthPoint { pixel: (col, row), depth_m: rendered + offset };
    let od = run_exact_object(1, Some(point), None);
    assert!(od.is_ok(), "{:?}", od.status);
    let RgbOdOutcome::Applied { correction, .. } = od.rgb_od else { panic!("RGB-OD not applied: {:?}", od.rgb_od) };
    assert_eq!(correction.rendered_depth_m, rendered);
    assert_eq!(correction.depth_before_m, lift.depth_m());
    assert!((correction.depth_after_m - correction.depth_before_m - offset).abs() < 1e-12);
    assert!((correction.radius_after_m / correction.depth_after_m - correction.radius_before_m / correction.depth_before_m).abs() < 1e-12);
    let od_lift = od.lift.as_ref().unwrap();
    assert_eq!(od_lift.depth_m(), correction.depth_after_m);
    // The re-lift keeps the apparent size: the box fit gives R̃ back.
    assert!((od_lift.radius_m() / correction.radius_after_m - 1.0).abs() < 0.01);
    // The pose moved with the object: its centre's depth by about the offset.
    let dz = od.pose.as_ref().unwrap().camera_from_object.isometry.translation.vector.z - rgb.pose.as_ref().unwrap().camera_from_object.isometry.translation.vector.z;
    assert!((dz - offset).abs() < 0.01, "pose z moved by {dz}");

    // A depth point where the mesh is not rendered: not applied, the RGB result is kept.
    let (_, detections, _) = two_object_scene();
    let mut detection = detections[1].clone();
    detection.mask[0] = true;
    let missed = run_exact_object(1, Some(DepthPoint { pixel: (0, 0), depth_m: 1.0 }), Some(&detection));
    assert!(missed.is_ok());
    let RgbOdOutcome::NotApplied { reason, .. } = &missed.rgb_od else { panic!("{:?}", missed.rgb_od) };
    assert!(reason.contains("no D_r"), "{reason}");
    assert_eq!(missed.lift.as_ref().unwrap().depth_m(), lift.depth_m());
}

#[test]
fn whole_image_with_exact_networks_gives_the_poses_and_readable_outputs() {
    let (truths, mut detections, _) = two_object_scene();
    let k = Intrinsics::camera25();
    let size = k.size().unwrap();
    // Exact networks have no refinement model: the cubified exact voxels are the mesh.
    let config = PredictConfig { refine_mesh: false, ..PredictConfig::new(128, 3) };
    let windows: Vec<CropWindow> = detections.iter().map(|d| CropWindow::for_box(&d.bbox, &config.crop).unwrap()).collect();
    let networks = ExactNetworks {
        crop_size: 128,
        voxel_size: 64,
        msos: truths.iter().zip(&windows).map(|(t, w)| exact_msos(t, &k, w, 64)).collect(),
        nocs: truths.iter().zip(&windows).map(|(t, w)| nocs_map(t, &k, w)).collect(),
    };
    // Failures that never reach the networks: an empty mask, a box outside the image.
    let empty = Detection { category: Category::Mug, score: 0.4, bbox: PixelBox { x_min: 10.0, y_min: 10.0, x_max: 20.0, y_max: 20.0 }, mask: vec![false; size.area()] };
    let outside = Detection { bbox: PixelBox { x_min: 700.0, y_min: 10.0, x_max: 720.0, y_max: 20.0 }, ..detections[0].clone() };
    detections.extend([empty, outside]);
    let photo = image::RgbImage::from_pixel(size.width, size.height, image::Rgb([90, 90, 90]));
    let prediction = predict_image(&networks, &photo, &k, &detections, &[], &PredictModes::default(), &config).unwrap();
    assert_eq!(prediction.objects.len(), 4);
    for (truth, object) in truths.iter().zip(&prediction.objects) {
        assert_eq!(object.status, ObjectStatus::Ok, "object {}", object.index);
        let pose = object.pose.as_ref().unwrap();
        let (est, gt) = (&pose.camera_from_object, &truth.camera_from_object);
        let t_err = (est.isometry.translation.vector - gt.isometry.translation.vector).norm();
        let r_err = rotation_error_deg(est, gt);
        let s_err = (est.scaling() / gt.scaling() - 1.0).abs();
        // The shape is the 64³ cubified box, so D_r carries voxel steps of ~4 mm.
        assert!(t_err < 0.01 && r_err < 3.0 && s_err < 0.05, "object {}: t {t_err} m, R {r_err}°, s {s_err}", object.index);
    }
    assert!(matches!(&prediction.objects[2].status, ObjectStatus::Failed { stage: Stage::Input, reason } if reason == "empty mask"));
    assert!(matches!(&prediction.objects[3].status, ObjectStatus::Failed { stage: Stage::Input, reason } if reason.contains("outside")));
    assert!(prediction.objects[2..].iter().all(|o| o.pose.is_none() && o.lift.is_none()));

    // The output files: JSON that parses back, .glb that the gltf crate loads, image sizes.
    let dir = tempfile::tempdir().unwrap();
    let names = OutputNames { stem: "scene".into() };
    let info = RunInfo { image: "scene.png".into(), intrinsics_source: "file".into(), warnings: Vec::new(), detections: "test".into(), sparse_depth: None, observed_depth: None, gt_nocs: None, seed: 3, timings_ms: Default::default() };
    let masks: Vec<&[bool]> = detections.iter().map(|d| d.mask.as_slice()).collect();
    let files = output_files(&prediction, &photo, &masks, &names, dir.path(), &info, &OutputOptions { raster: config.raster, html: false }).unwrap();
    msos::io::atomic::write_all_atomic(&files).unwrap();
    let mut written: Vec<String> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    written.sort();
    assert_eq!(written, ["scene.json", "scene_depth.png", "scene_obj0.glb", "scene_obj1.glb", "scene_overlay.png", "scene_scene.glb"]);
    let record: msos::io::prediction::PredictionFile = serde_json::from_slice(&std::fs::read(dir.path().join("scene.json")).unwrap()).unwrap();
    assert_eq!(record.objects.len(), 4);
    assert_eq!(record.objects[2].reason.as_deref(), Some("empty mask"));
    assert!(record.objects[2].rt.is_none() && record.objects[3].camera_from_object.is_none());
    let rt = record.objects[0].rt.unwrap();
    let pose = prediction.objects[0].pose.as_ref().unwrap();
    assert!((rt[2][3] - pose.camera_from_object.isometry.translation.vector.z).abs() < 1e-12);
    for name in ["scene_obj0.glb", "scene_obj1.glb", "scene_scene.glb"] {
        let (document, _, _) = gltf::import(dir.path().join(name)).unwrap();
        assert!(document.meshes().count() >= 1, "{name}");
    }
    let (depth, _) = msos::io::png::read_depth_png(&dir.path().join("scene_depth.png")).unwrap();
    assert_eq!(depth.dimensions(), (640, 480));
    // The depth PNG holds the rendered meshes: nearly all of the first object's mask is covered,
    // at about its depth.
    let z0 = truths[0].camera_from_object.isometry.translation.vector.z;
    let mask_depths: Vec<f64> = detections[0].mask.iter().zip(depth.as_raw()).filter(|(m, _)| **m).map(|(_, &d)| f64::from(d) / 1000.0).collect();
    let covered = mask_depths.iter().filter(|&&d| d > 0.0).count();
    assert!(covered as f64 > 0.95 * mask_depths.len() as f64, "{covered} of {} mask pixels", mask_depths.len());
    assert!(mask_depths.iter().filter(|&&d| d > 0.0).all(|d| (d - z0).abs() < 0.2));
    let overlay = msos::io::png::read_rgb_png(&dir.path().join("scene_overlay.png")).unwrap();
    assert_eq!(overlay.dimensions(), (640, 480));
    assert_ne!(overlay.as_raw(), photo.as_raw());
}

/// Exact networks whose NOCS and refinement stages take crops of their own sizes: the NOCS
/// network checks it gets crops of its size and returns exact maps for them; the refinement
/// records its crops and returns the mesh unmoved.
struct OwnSizeNetworks {
    exact: ExactNetworks,
    nocs_size: usize,
    refine_size: usize,
    refine_crops: std::sync::Mutex<Vec<Vec<f32>>>,
}

impl Networks for OwnSizeNetworks {
    fn crop_size(&self) -> usize {
        self.exact.crop_size
    }
    fn nocs_crop_size(&self) -> usize {
        self.nocs_size
    }
    fn refine_crop_size(&self) -> usize {
        self.refine_size
    }
    fn voxel_size(&self) -> usize {
        self.exact.voxel_size
    }
    fn msos(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError> {
        assert!(crops.iter().all(|c| c.input.len() == 4 * self.exact.crop_size.pow(2)));
        self.exact.msos(crops)
    }
    fn nocs(&self, crops: &[CropInput<'_>]) -> Result<Vec<Vec<f32>>, PipelineError> {
        assert!(crops.iter().all(|c| c.input.len() == 4 * self.nocs_size.pow(2)), "NOCS crops of another size");
        self.exact.nocs(crops)
    }
    fn has_refinement(&self) -> bool {
        true
    }
    fn refine(&self, crop: &[f32], mesh_in_view: &TriMesh, _: &msos::pipeline::refine::CropProjection) -> Result<TriMesh, PipelineError> {
        self.refine_crops.lock().unwrap().push(crop.to_vec());
        Ok(mesh_in_view.clone())
    }
}

#[test]
fn nocs_and_refinement_networks_get_crops_of_their_own_size_from_the_same_window() {
    let (truths, detections, _) = two_object_scene();
    let k = Intrinsics::camera25();
    let size = k.size().unwrap();
    let config = PredictConfig { refine_mesh: true, ..PredictConfig::new(128, 3) };
    // The exact NOCS maps are made for 64 px windows: they give the right poses only if the
    // pipeline reads them with the NOCS crop's own window.
    let nocs_config = CropConfig::new(64);
    let windows: Vec<CropWindow> = detections.iter().map(|d| CropWindow::for_box(&d.bbox, &config.crop).unwrap()).collect();
    let nocs_windows: Vec<CropWindow> = detections.iter().map(|d| CropWindow::for_box(&d.bbox, &nocs_config).unwrap()).collect();
    let networks = OwnSizeNetworks {
        exact: ExactNetworks {
            crop_size: 128,
            voxel_size: 64,
            msos: truths.iter().zip(&windows).map(|(t, w)| exact_msos(t, &k, w, 64)).collect(),
            nocs: truths.iter().zip(&nocs_windows).map(|(t, w)| nocs_map(t, &k, w)).collect(),
        },
        nocs_size: 64,
        refine_size: 48,
        refine_crops: Default::default(),
    };
    // A textured image, so crops of different places differ.
    let photo = image::RgbImage::from_fn(size.width, size.height, |x, y| image::Rgb([(x % 251) as u8, (y % 241) as u8, ((x * y) % 239) as u8]));
    let prediction = predict_image(&networks, &photo, &k, &detections, &[], &PredictModes::default(), &config).unwrap();
    for (truth, object) in truths.iter().zip(&prediction.objects) {
        assert_eq!(object.status, ObjectStatus::Ok, "object {}", object.index);
        let (est, gt) = (&object.pose.as_ref().unwrap().camera_from_object, &truth.camera_from_object);
        let t_err = (est.isometry.translation.vector - gt.isometry.translation.vector).norm();
        let r_err = rotation_error_deg(est, gt);
        assert!(t_err < 0.01 && r_err < 3.0, "object {}: t {t_err} m, R {r_err}°", object.index);
    }
    // The refinement got, for each object, the 48 px crop of the detection's own window.
    let mut got = networks.refine_crops.into_inner().unwrap();
    let mut want: Vec<Vec<f32>> = detections
        .iter()
        .map(|d| msos::pipeline::crop::crop_detection(photo.as_raw(), &d.mask, size.width, size.height, &d.bbox, &CropConfig::new(48)).unwrap().input)
        .collect();
    let key = |c: &Vec<f32>| c.iter().map(|&v| f64::from(v)).sum::<f64>();
    got.sort_by(|a, b| key(a).total_cmp(&key(b)));
    want.sort_by(|a, b| key(a).total_cmp(&key(b)));
    assert!(got.len() == 2 && got.iter().all(|c| c.len() == 4 * 48 * 48));
    assert_eq!(got, want);
}
