//! Training samples, cut by the same code inference uses: one per GT instance for the MSOS and
//! NOCS networks, one per frame for the detector. `msos crops` writes them into shards
//! ([`shards::write_training_shards`]).
//!
//! Targets (definitions in [`super::targets`]):
//! * `voxels`: occupancy `V³` of the GT mesh in the normalised view frame: a voxel is occupied
//!   when its centre is inside the (watertight) mesh ([`crate::geometry::voxel::voxelize`]) **or**
//!   the surface passes through it. The second rule keeps parts thinner than a voxel (a laptop
//!   lid, a mug handle) in the target; the surface test samples [`SURFACE_SAMPLES`] points with a
//!   fixed seed, so targets are deterministic;
//! * `z_noce`, `r_norm`: from the GT pose's centre depth `Z` and radius `R = s/2`;
//! * `nocs`: the coord map resampled onto the crop by nearest pixel, as decoded colours
//!   (`x, y, z` + 0.5) scaled to `0..=255`, with `nocs_valid` = the instance's own mask pixels;
//! * `refine` ([`RefineSample`]): for the graph-conv refinement stage, the coarse mesh made from
//!   the voxel target exactly as inference makes it from predicted voxels
//!   ([`mesh_from_occupancy`], then [`mesh_edges`]), its [`CropProjection`] from the GT `r_norm`,
//!   and [`REFINE_TARGET_SAMPLES`] points and normals of the GT surface (fixed seed). Mesh R-CNN
//!   refines cubified *predicted* voxels in training: [`predicted_refine_sample`] rebuilds the
//!   sample on an MSOS network's prediction (`msos crops --coarse-from`), the coarse mesh made
//!   from its voxel logits and the projection from its `r_norm`, exactly as inference makes them,
//!   so the refinement learns to correct the network's shapes, not only to smooth voxel steps.

pub mod detected_masks;
pub mod mask_noise;
pub mod shards;

use crate::dataset::Frame;
use crate::dataset::frame::{FrameInstance, MASK_BACKGROUND};
use crate::geometry::TriMesh;
use crate::geometry::voxel::{voxelize, VoxelGrid};

use rand::SeedableRng;

use super::PipelineError;
use super::batch::instance_mask;
use super::crop::{crop_detection, CropConfig, CropWindow, PixelBox};
use image::{GrayImage, RgbImage};
use super::detector::letterbox::Letterbox;
use super::detector::{detector_input, detector_labels};
use super::models::CropInput;
use super::models::msos::MsosModel;
use super::predict::shape::{mesh_from_occupancy, mesh_from_voxel_logits, ShapeConfig};
use super::refine::{mesh_edges, CropProjection};
use super::targets::{focal_px, mesh_in_view, r_norm, z_noce, VoxelFrame};

/// Surface points sampled per mesh to mark the voxels the surface passes through.
pub const SURFACE_SAMPLES: usize = 40_000;

/// GT surface samples per instance for the refinement stage's chamfer and normal losses.
pub const REFINE_TARGET_SAMPLES: usize = 2048;

/// Settings of the per-instance samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleConfig {
    pub crop: CropConfig,
    /// Side of the voxel grid.
    pub voxel_size: usize,
    /// Instances with fewer mask pixels are skipped (too small to learn from).
    pub min_pixels: usize,
    /// The axes of the voxel targets ([`VoxelFrame`]); the refinement samples stay in camera
    /// axes whatever this is.
    pub voxel_frame: VoxelFrame,
    /// Detector-like errors on the input masks ([`mask_noise`]); `None`: the GT masks.
    pub mask_noise: Option<mask_noise::MaskNoise>,
}

/// One training sample of the MSOS and NOCS networks.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceSample {
    pub class_id: u8,
    /// The GT's `handle_visibility`: false for a mug whose handle the frame does not show (the
    /// benchmark then scores its rotation as a symmetric object's; the NOCS loss treats it so).
    pub handle_visible: bool,
    /// `[4, P, P]`, exactly the network input at inference.
    pub input: Vec<f32>,
    /// `V³`, 0 or 1, index `(z·V + y)·V + x`.
    pub voxels: Vec<u8>,
    pub z_noce: f32,
    pub r_norm: f32,
    /// `[3, P, P]` NOCS colours × 255.
    pub nocs: Vec<u8>,
    /// `[P, P]`, 1 where `nocs` is a pixel of this instance.
    pub nocs_valid: Vec<u8>,
    /// For evaluation: centre depth `Z` (m), radius `R` (m), `τ`, focal (px).
    pub depth_m: f32,
    pub radius_m: f32,
    pub tau: f32,
    pub focal_px: f32,
    /// The instance's box (of its input mask: the GT mask, a perturbed or a detected one) and
    /// crop window in the frame, for evaluating the later pipeline stages on the sample.
    pub bbox: PixelBox,
    /// Where the input mask came from.
    pub mask_source: MaskSource,
    pub window: super::crop::CropWindow,
    pub refine: RefineSample,
}

/// The refinement stage's sample of one instance (see the module docs). Everything is in the
/// normalised view frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RefineSample {
    /// Coarse mesh vertices `[V, 3]`.
    pub coarse_vertices: Vec<f32>,
    /// Its triangles `[F, 3]`, counter-clockwise from outside.
    pub coarse_faces: Vec<i32>,
    /// Its undirected edges `[E, 2]`.
    pub coarse_edges: Vec<i32>,
    /// [`CropProjection::to_array`].
    pub projection: [f32; 5],
    /// GT surface points and their unit normals, `[S, 3]` each.
    pub target_points: Vec<f32>,
    pub target_normals: Vec<f32>,
}

/// Where an [`InstanceSample`]'s input mask came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaskSource {
    /// The instance's GT mask.
    GroundTruth,
    /// The GT mask perturbed as a detector errs ([`SampleConfig::mask_noise`]).
    Perturbed,
    /// A detector's mask matched to the instance ([`detected_masks`]).
    Detected,
}

/// Why an instance gave no sample (not an error: the frame is fine).
#[derive(Debug, Clone, PartialEq)]
pub enum Skip {
    TooSmall { pixels: usize },
    NoGroundTruth,
}

/// The sample of one GT instance of a frame, with its GT mesh in the NOCS object frame. The
/// frame must have been read with coord and GT.
pub fn instance_sample(frame: &Frame, instance: &FrameInstance, mesh_in_object: &TriMesh, config: &SampleConfig) -> Result<Result<InstanceSample, Skip>, PipelineError> {
    instance_sample_with_mask(frame, instance, mesh_in_object, config, None)
}

/// [`instance_sample`] with the input mask a detector found for the instance
/// ([`detected_masks::matched_masks`]; row-major, the frame's size) in place of its GT mask.
/// `None`: the GT mask, perturbed when [`SampleConfig::mask_noise`] draws it. The size floor is
/// the GT mask's either way.
pub fn instance_sample_with_mask(
    frame: &Frame,
    instance: &FrameInstance,
    mesh_in_object: &TriMesh,
    config: &SampleConfig,
    detected_mask: Option<&[bool]>,
) -> Result<Result<InstanceSample, Skip>, PipelineError> {
    if instance.pixel_count < config.min_pixels {
        return Ok(Err(Skip::TooSmall { pixels: instance.pixel_count }));
    }
    let Some(gt) = &instance.gt else { return Ok(Err(Skip::NoGroundTruth)) };
    let invalid = |problem: String| PipelineError::InvalidInput { model: "crops".to_owned(), problem: format!("{}: {problem}", frame.paths.color.display()) };
    let coord = frame.coord.as_ref().ok_or_else(|| invalid("the frame was read without its coord map".to_owned()))?;
    let (width, height) = (frame.color.width(), frame.color.height());
    let mut mask = instance_mask(frame, instance.instance_id);
    let mut bbox = PixelBox::of_mask(&mask, width).ok_or_else(|| invalid(format!("instance {} has no mask pixels", instance.instance_id)))?;
    let mut mask_source = MaskSource::GroundTruth;
    if let Some(detected) = detected_mask {
        if detected.len() != mask.len() {
            return Err(invalid(format!("instance {}: a detected mask of {} pixels for a {width}x{height} frame", instance.instance_id, detected.len())));
        }
        mask = detected.to_vec();
        mask_source = MaskSource::Detected;
    } else if let Some(noisy) = config.mask_noise.and_then(|noise| mask_noise::noisy_mask(&mask, width, height, &bbox, &noise, &frame.id, instance.instance_id)) {
        mask = noisy;
        mask_source = MaskSource::Perturbed;
    }
    if mask_source != MaskSource::GroundTruth {
        bbox = PixelBox::of_mask(&mask, width).ok_or_else(|| invalid(format!("instance {}: its input mask is empty", instance.instance_id)))?;
    }
    let crop = crop_detection(frame.color.as_raw(), &mask, width, height, &bbox, &config.crop)
        .ok_or_else(|| invalid(format!("cannot crop instance {}", instance.instance_id)))?;

    let pose = gt.camera_from_object().map_err(|err| invalid(format!("instance {}: GT pose: {err}", instance.instance_id)))?;
    let depth_m = pose.isometry.translation.vector.z;
    let radius_m = pose.scaling() / 2.0;
    let focal = focal_px(&frame.intrinsics);
    let tau = crop.window.tau();

    let mesh_in_view = mesh_in_view(mesh_in_object, &pose).map_err(|err| invalid(format!("instance {}: mesh: {err}", instance.instance_id)))?;
    let grid = VoxelGrid::unit_cube(config.voxel_size).map_err(|err| invalid(err.to_string()))?;
    let voxelized = |mesh: &TriMesh| -> Result<VoxelGrid, PipelineError> {
        let mut voxels = voxelize(mesh, grid.clone()).map_err(|err| invalid(format!("instance {}: voxelize: {err}", instance.instance_id)))?;
        mark_surface_voxels(mesh, &mut voxels).map_err(|err| invalid(format!("instance {}: surface voxels: {err}", instance.instance_id)))?;
        Ok(voxels)
    };
    let view_voxels = voxelized(&mesh_in_view)?;
    // The targets: the view-frame voxels themselves, or those of the mesh in the ray frame.
    let ray_voxels = match config.voxel_frame {
        VoxelFrame::Camera => None,
        VoxelFrame::Ray => {
            let mesh = config.voxel_frame.mesh_from_view(&mesh_in_view, &crop.window.center_px, &frame.intrinsics).map_err(|err| invalid(format!("instance {}: mesh: {err}", instance.instance_id)))?;
            Some(voxelized(&mesh)?)
        }
    };
    let voxels = ray_voxels.as_ref().unwrap_or(&view_voxels);

    let occupancy = view_voxels.occupancy().to_vec();
    let refine = refine_sample(&mesh_in_view, occupancy, config.voxel_size, &crop.window, &frame.intrinsics, radius_m / depth_m)
        .map_err(|problem| invalid(format!("instance {}: refinement sample: {problem}", instance.instance_id)))?;

    let (nocs, nocs_valid) = nocs_target(coord, &frame.mask, instance.instance_id, &crop.window);
    Ok(Ok(InstanceSample {
        class_id: instance.category.class_id(),
        handle_visible: gt.handle_visible,
        input: crop.input,
        voxels: voxels.occupancy().iter().map(|&o| u8::from(o)).collect(),
        z_noce: z_noce(depth_m, tau, focal) as f32,
        r_norm: r_norm(radius_m, depth_m) as f32,
        nocs,
        nocs_valid,
        depth_m: depth_m as f32,
        radius_m: radius_m as f32,
        tau: tau as f32,
        focal_px: focal as f32,
        bbox,
        mask_source,
        window: crop.window,
        refine,
    }))
}

/// The NOCS target of instance `instance_id` on a crop `window` (nearest pixel): `[3, P, P]`
/// decoded NOCS colours × 255 (docs/architecture.md §4: z = 1 − B/255, kept at 8-bit precision)
/// and `[P, P]`, 1 where the crop pixel is the instance's. `coord` and `mask` are the frame's.
pub fn nocs_target(coord: &RgbImage, mask: &GrayImage, instance_id: u8, window: &CropWindow) -> (Vec<u8>, Vec<u8>) {
    let (width, height) = (coord.width(), coord.height());
    let coord_px: Vec<[u8; 3]> = coord.as_raw().chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let nocs_px = window.sample_nearest(&coord_px, width, height, [0, 0, 0]);
    let ids_px = window.sample_nearest(mask.as_raw(), width, height, MASK_BACKGROUND);
    let plane = window.size_px * window.size_px;
    let mut nocs = vec![0u8; 3 * plane];
    let mut nocs_valid = vec![0u8; plane];
    for k in 0..plane {
        if ids_px[k] == instance_id {
            let [r, g, b] = nocs_px[k];
            nocs[k] = r;
            nocs[plane + k] = g;
            nocs[2 * plane + k] = 255 - b;
            nocs_valid[k] = 1;
        }
    }
    (nocs, nocs_valid)
}

fn refine_sample(
    mesh_in_view: &TriMesh,
    occupancy: Vec<bool>,
    voxel_size: usize,
    window: &super::crop::CropWindow,
    intrinsics: &crate::geometry::Intrinsics,
    r_norm: f64,
) -> Result<RefineSample, String> {
    let coarse = mesh_from_occupancy(occupancy, voxel_size, true)?.mesh_in_view;
    let projection = CropProjection::new(window, intrinsics, r_norm).ok_or_else(|| format!("no crop projection for r_norm {r_norm}"))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x7a26e7);
    let targets = mesh_in_view.sample_surface(REFINE_TARGET_SAMPLES, &mut rng).map_err(|err| err.to_string())?;
    let flat = |points: &mut dyn Iterator<Item = [f64; 3]>| points.flat_map(|p| p.map(|v| v as f32)).collect::<Vec<f32>>();
    Ok(RefineSample {
        target_points: flat(&mut targets.points.iter().map(|p| [p.x, p.y, p.z])),
        target_normals: flat(&mut targets.normals.iter().map(|n| [n.x, n.y, n.z])),
        ..coarse_sample(&coarse, &projection)
    })
}

/// A [`RefineSample`] of a coarse mesh and its projection, with no targets yet.
fn coarse_sample(coarse: &TriMesh, projection: &CropProjection) -> RefineSample {
    RefineSample {
        coarse_vertices: coarse.positions().iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect(),
        coarse_faces: coarse.triangles().iter().flat_map(|t| t.map(|i| i as i32)).collect(),
        coarse_edges: mesh_edges(coarse).iter().flat_map(|e| e.map(|i| i as i32)).collect(),
        projection: projection.to_array(),
        target_points: Vec::new(),
        target_normals: Vec::new(),
    }
}

/// Why [`predicted_refine_sample`] gave no sample for an instance (the instance is left out).
#[derive(Debug, Clone, PartialEq)]
pub enum PredictedSkip {
    /// The network's voxels give no mesh (none above the threshold, say): inference would
    /// report the object failed at the shape stage, so there is nothing to refine.
    NoShape(String),
    /// The predicted `r_norm` gives no crop projection (not finite or not positive).
    NoProjection(f64),
}

/// The refinement sample of `sample` (an [`instance_sample`] of `instance` in `frame`) rebuilt
/// on `msos`'s prediction for the instance: the network's crop is cut at its own size from the
/// sample's window (as inference cuts it), the coarse mesh is cubified from the predicted voxel
/// logits with `shape` ([`mesh_from_voxel_logits`], as inference does) and the crop projection
/// uses the predicted `r_norm`. The GT surface targets stay. The model's voxel grid must be the
/// sample's.
pub fn predicted_refine_sample(
    frame: &Frame,
    instance: &FrameInstance,
    sample: &InstanceSample,
    msos: &MsosModel,
    shape: &ShapeConfig,
    crop: &CropConfig,
) -> Result<Result<RefineSample, PredictedSkip>, PipelineError> {
    let invalid = |problem: String| PipelineError::InvalidInput { model: "crops".to_owned(), problem: format!("{}: {problem}", frame.paths.color.display()) };
    let (width, height) = (frame.color.width(), frame.color.height());
    let mask = instance_mask(frame, instance.instance_id);
    let config = CropConfig { size_px: msos.crop_size(), ..*crop };
    let own = crop_detection(frame.color.as_raw(), &mask, width, height, &sample.bbox, &config)
        .ok_or_else(|| invalid(format!("cannot cut the {} px crop of instance {}", config.size_px, instance.instance_id)))?;
    let focal = focal_px(&frame.intrinsics);
    let input = CropInput { input: &own.input, category: instance.category, focal_px: focal, window_side_px: own.window.side_px };
    let prediction = msos.predict(&[input])?.remove(0);
    let mut coarse = match mesh_from_voxel_logits(&prediction.voxel_logits, msos.voxel_size(), shape) {
        Ok(result) => result.mesh_in_view,
        Err(reason) => return Ok(Err(PredictedSkip::NoShape(reason))),
    };
    msos.voxel_frame()
        .turn_to_view(&mut coarse, &own.window.center_px, &frame.intrinsics)
        .map_err(|err| invalid(format!("instance {}: predicted mesh: {err}", instance.instance_id)))?;
    let Some(projection) = CropProjection::new(&sample.window, &frame.intrinsics, prediction.r_norm) else {
        return Ok(Err(PredictedSkip::NoProjection(prediction.r_norm)));
    };
    Ok(Ok(RefineSample {
        target_points: sample.refine.target_points.clone(),
        target_normals: sample.refine.target_normals.clone(),
        ..coarse_sample(&coarse, &projection)
    }))
}

/// Marks every voxel that a surface sample of `mesh` falls into.
fn mark_surface_voxels(mesh: &TriMesh, grid: &mut VoxelGrid) -> Result<(), crate::geometry::GeometryError> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let samples = mesh.sample_surface(SURFACE_SAMPLES, &mut rng)?;
    let (n, min, size) = (grid.resolution(), grid.min(), grid.voxel_size());
    for p in &samples.points {
        let cell = |c: f64, lo: f64| ((c - lo) / size).floor();
        let (x, y, z) = (cell(p.x, min.x), cell(p.y, min.y), cell(p.z, min.z));
        let inside = |v: f64| v >= 0.0 && v < n as f64;
        if inside(x) && inside(y) && inside(z) {
            grid.set(x as usize, y as usize, z as usize, true);
        }
    }
    Ok(())
}

/// One training sample of the detector.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorSample {
    /// `[3, H', W']`.
    pub image: Vec<f32>,
    /// `[H', W']` class ids (0 = background).
    pub labels: Vec<u8>,
    /// `[H', W']` instance-boundary flags.
    pub boundary: Vec<u8>,
}

/// The detector sample of a frame at the working size `width × height`.
pub fn detector_sample(frame: &Frame, width: usize, height: usize) -> DetectorSample {
    let (w, h) = (frame.color.width(), frame.color.height());
    let class_of = |id: u8| frame.instances.iter().find(|i| i.instance_id == id).map_or(0, |i| i.category.class_id());
    let (labels, boundary) = detector_labels(frame.mask.as_raw(), w, h, width, height, class_of);
    DetectorSample { image: detector_input(frame.color.as_raw(), w, h, width, height), labels, boundary }
}

/// Object instances a detector/2 sample can number (ids `1..=MAX_DETECTOR_INSTANCES`).
pub const MAX_DETECTOR_INSTANCES: usize = 64;

/// One training sample of the detector/2 (centre-and-offset instance segmenter): the frame
/// letterboxed into a fixed canvas ([`Letterbox::fit_canvas`]), exactly as inference would
/// scale it. Targets (centre heat map, offsets, classes) are made from `instances` after
/// augmentation, in `scripts/train.py`.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorSampleV2 {
    /// `[H, W, 3]` canvas RGB (the padding is [`super::detector::letterbox::PAD_RGB`]).
    pub image: Vec<u8>,
    /// `[H, W]`: 0 = background, distractor or padding; `k` = the frame's `k`-th object instance.
    pub instances: Vec<u8>,
    /// `[MAX_DETECTOR_INSTANCES + 1]`: the class id of instance `k` at index `k` (0 unused).
    pub classes: Vec<u8>,
    /// `[content_h, content_w]`, the canvas part that is image.
    pub content: [u16; 2],
}

/// The detector/2 sample of a frame in a `width × height` canvas. Instances past
/// [`MAX_DETECTOR_INSTANCES`] count as background.
pub fn detector_sample_v2(frame: &Frame, width: usize, height: usize) -> DetectorSampleV2 {
    let (w, h) = (frame.color.width(), frame.color.height());
    let lb = Letterbox::fit_canvas(w, h, width, height);
    let mut number = [0u8; 256];
    let mut classes = vec![0u8; MAX_DETECTOR_INSTANCES + 1];
    for (k, instance) in frame.instances.iter().take(MAX_DETECTOR_INSTANCES).enumerate() {
        number[instance.instance_id as usize] = (k + 1) as u8;
        classes[k + 1] = instance.category.class_id();
    }
    number[MASK_BACKGROUND as usize] = 0;
    let numbered: Vec<u8> = frame.mask.as_raw().iter().map(|&id| number[id as usize]).collect();
    DetectorSampleV2 {
        image: lb.canvas_rgb(frame.color.as_raw()),
        instances: lb.canvas_map(&numbered, 0),
        classes,
        content: [lb.content_h as u16, lb.content_w as u16],
    }
}
