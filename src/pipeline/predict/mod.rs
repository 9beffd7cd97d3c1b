//! `msos predict`'s pipeline for one image (docs/architecture.md §1), as plain functions over the network
//! outputs, so every stage can be checked against known answers without ONNX.
//!
//! Per detection (class, score, box, mask):
//!
//! 1. **input checks** ([`Stage::Input`]): a non-empty mask of at least
//!    [`PredictConfig::min_mask_pixels`] pixels, a box that meets the image;
//! 2. **crop** ([`crate::pipeline::crop::crop_detection`]), one per network size: the MSOS,
//!    NOCS and refinement networks may each take their own crop side, all cut from the same
//!    window (centre and side `H_o`);
//! 3. **networks**, batched over the image's crops ([`Networks`]): MSOS (voxel logits, `z_noce`,
//!    `r_norm`) and NOCS (`[3, Q, Q]` colours for the detection's class, read through its own
//!    crop's window);
//! 4. **shape** ([`shape`]): voxels with logit > 0 → cubify; then, with
//!    [`PredictConfig::refine_mesh`], the graph-conv **refinement** ([`Stage::Refine`],
//!    [`crate::pipeline::refine`]) of the cubified mesh → `M_norm`;
//! 5. **lift** ([`lift`]): `Z = z_noce·f/τ`, `R = r_norm·Z`, the mesh placed at depth `Z` on the
//!    box-centre ray and fitted to the detected box;
//! 6. **render**: the metric mesh alone into a full-image z-buffer (back faces culled) → `D_r`;
//! 7. **pose** ([`pose`]): RANSAC + Umeyama between NOCS − ½ and back-projected `D_r` on
//!    mask ∩ rendered pixels → `camera_from_object`, size = `s ·` NOCS extents;
//! 8. **RGB-OD** ([`rgbod`]), when the object has a depth point: `Z̃ = Z + d − D_r(u, v)`,
//!    `R̃ = R·Z̃/Z`, then lift, render and solve again (same crop and network outputs). When it
//!    cannot be applied (no `D_r` at the pixel, or a later stage fails) the RGB result is kept
//!    and [`RgbOdOutcome::NotApplied`] says why.
//!
//! **Modes** ([`modes`], [`PredictModes`]): stage 7 can take an observed depth map instead of
//! `D_r` and a given per-image NOCS map instead of the network's (then the NOCS network is not
//! run); the result records which ran ([`ImagePrediction::depth_mode`], `nocs_mode`).
//!
//! An object that fails a stage is reported as failed with the stage and the reason
//! ([`ObjectStatus::Failed`]) — never with an identity or made-up pose. RANSAC draws from a
//! `ChaCha8Rng` seeded with [`PredictConfig::seed`], stream = the detection index, so a run is
//! reproducible and objects do not depend on each other.

pub mod lift;
pub mod modes;
pub mod networks;
pub mod outputs;
pub mod photo;
pub mod pose;
pub mod rgbod;
pub mod shape;

use std::cell::Cell;
use std::time::Instant;

use image::RgbImage;
use nalgebra::Similarity3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

pub use self::modes::{DepthMap, DepthMode, DepthSource, NocsMap, NocsMode, NocsSource, PredictModes};
pub use self::networks::{DetectorChoice, LoadedModels, ModelsRequest, Networks, ShippedNetworks};

use self::lift::{lift_mesh, LiftConfig, LiftResult};
use self::pose::{correspondences_from, solve_pose, NocsSamples, PoseConfig, PoseResult};
use self::rgbod::{correct_depth, DepthCorrection, DepthPoint};
use self::shape::{mesh_from_voxel_logits, ShapeConfig, ShapeResult};
use super::crop::{crop_detection, Crop, CropConfig, CropWindow, PixelBox};
use super::detector::Detection;
use super::models::msos::{mirror_averaged, MsosOutput};
use super::models::CropInput;
use super::refine::CropProjection;
use super::targets::{depth_from_z_noce, focal_px, radius_from_r_norm, VoxelFrame};
use super::PipelineError;
use crate::dataset::Category;
use crate::geometry::raster::{DepthBuffer, RasterConfig};
use crate::geometry::{ImageSize, Intrinsics, TriMesh};

/// Settings of the whole pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictConfig {
    /// Must match the networks' crop size ([`PredictConfig::new`] takes it from them).
    pub crop: CropConfig,
    pub shape: ShapeConfig,
    /// Run the graph-conv refinement of the cubified mesh (needs networks with
    /// [`Networks::has_refinement`]); off = the cubified voxels are `M_norm` (an ablation).
    pub refine_mesh: bool,
    pub lift: LiftConfig,
    /// Rendering of `D_r` (back faces culled: the cubified meshes are closed and outward).
    pub raster: RasterConfig,
    pub pose: PoseConfig,
    /// Masks with fewer pixels fail at [`Stage::Input`].
    pub min_mask_pixels: usize,
    /// Seed of the RANSAC draws (stream = detection index).
    pub seed: u64,
    /// Mirror test-time augmentation of the MSOS network: each crop's outputs averaged with its
    /// mirror image's ([`crate::pipeline::models::msos::mirror_averaged`]; the network runs on
    /// twice the crops).
    pub mirror_tta: bool,
    /// The axes of the MSOS network's voxels (its contract's: [`MsosModel::voxel_frame`]): a
    /// ray-frame mesh is turned into camera axes right after cubifying.
    ///
    /// [`MsosModel::voxel_frame`]: crate::pipeline::models::msos::MsosModel::voxel_frame
    pub voxel_frame: VoxelFrame,
}

impl PredictConfig {
    /// The defaults for networks taking `crop_size` px crops.
    pub fn new(crop_size: usize, seed: u64) -> Self {
        Self {
            crop: CropConfig::new(crop_size),
            shape: ShapeConfig::default(),
            refine_mesh: true,
            lift: LiftConfig::default(),
            raster: RasterConfig { cull_back_faces: true, ..RasterConfig::default() },
            pose: PoseConfig::default(),
            min_mask_pixels: 32,
            seed,
            mirror_tta: false,
            voxel_frame: VoxelFrame::Camera,
        }
    }
}

/// The stage at which an object failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Input,
    Crop,
    Shape,
    Refine,
    Lift,
    Render,
    Pose,
}

impl Stage {
    /// Lower-case name, as in the JSON output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::Crop => "crop",
            Self::Shape => "shape",
            Self::Refine => "refine",
            Self::Lift => "lift",
            Self::Render => "render",
            Self::Pose => "pose",
        }
    }
}

/// Whether an object got a pose.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ObjectStatus {
    Ok,
    Failed { stage: Stage, reason: String },
}

/// The MSOS network's depth and size, before lifting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkEstimate {
    pub z_noce: f64,
    pub r_norm: f64,
    /// `τ = H_o / P` of the crop.
    pub tau: f64,
    /// `Z = z_noce · f / τ`, metres.
    pub depth_m: f64,
    /// `R = r_norm · Z`, metres.
    pub radius_m: f64,
}

/// What RGB-OD did.
#[derive(Debug, Clone, PartialEq)]
pub enum RgbOdOutcome {
    /// The object had no depth point.
    NotRequested,
    /// The result is the corrected one.
    Applied { point: DepthPoint, correction: DepthCorrection },
    /// The RGB result was kept; `reason` says why.
    NotApplied { point: DepthPoint, rendered_depth_m: Option<f64>, reason: String },
    /// RGB-OD was asked for, but the object got no depth point (say, no pixel of its mask has a
    /// reading in the depth map): the RGB result stands. Set after the run by
    /// [`rgbod::mark_missing_depth_points`].
    NoPoint { reason: String },
}

/// Milliseconds spent per stage on one object (network time is per image, in [`ImageTimings`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectTimings {
    pub shape_ms: f64,
    /// The refinement network on this object's mesh.
    pub refine_ms: f64,
    pub lift_ms: f64,
    pub render_ms: f64,
    pub pose_ms: f64,
    pub rgb_od_ms: f64,
}

/// Everything the pipeline found out about one detection.
///
/// Invariant: `status` is [`ObjectStatus::Ok`] exactly when `pose` is `Some`; `lift` then holds
/// the metric mesh (the RGB-OD one when RGB-OD was applied), which is what the pose was solved
/// against unless the depth source was an observed map ([`DepthSource::Observed`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPrediction {
    pub index: usize,
    pub category: Category,
    pub score: f32,
    pub bbox: PixelBox,
    pub mask_area_px: usize,
    pub status: ObjectStatus,
    pub window: Option<CropWindow>,
    pub network: Option<NetworkEstimate>,
    pub shape: Option<ShapeResult>,
    pub lift: Option<LiftResult>,
    pub pose: Option<PoseResult>,
    pub rgb_od: RgbOdOutcome,
    pub timings: ObjectTimings,
}

impl ObjectPrediction {
    pub fn is_ok(&self) -> bool {
        self.status == ObjectStatus::Ok
    }

    fn new(index: usize, detection: &Detection) -> Self {
        Self {
            index,
            category: detection.category,
            score: detection.score,
            bbox: detection.bbox,
            mask_area_px: detection.mask.iter().filter(|&&m| m).count(),
            status: ObjectStatus::Ok,
            window: None,
            network: None,
            shape: None,
            lift: None,
            pose: None,
            rgb_od: RgbOdOutcome::NotRequested,
            timings: ObjectTimings::default(),
        }
    }

    fn failed(mut self, stage: Stage, reason: String) -> Self {
        self.status = ObjectStatus::Failed { stage, reason };
        self.pose = None;
        self
    }
}

/// Milliseconds spent per stage on the whole image.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImageTimings {
    pub crop_ms: f64,
    pub msos_network_ms: f64,
    pub nocs_network_ms: f64,
    /// Shape, lift, render, pose and RGB-OD of all objects.
    pub objects_ms: f64,
}

/// The pipeline's result for one image.
#[derive(Debug, Clone, PartialEq)]
pub struct ImagePrediction {
    pub size: ImageSize,
    /// Bound to the image size.
    pub intrinsics: Intrinsics,
    /// One per detection, in detection order.
    pub objects: Vec<ObjectPrediction>,
    /// The depth the poses were solved against.
    pub depth_mode: DepthMode,
    /// Where the NOCS coordinates came from.
    pub nocs_mode: NocsMode,
    pub timings: ImageTimings,
}

/// The inputs of the per-object stages 4–8 (after the networks ran).
#[derive(Clone, Copy)]
pub struct ObjectInputs<'a> {
    pub index: usize,
    pub detection: &'a Detection,
    /// The MSOS network's crop window.
    pub window: CropWindow,
    pub msos: &'a MsosOutput,
    /// `V`, the side of `msos.voxel_logits`.
    pub voxel_size: usize,
    /// `[3, Q, Q]` NOCS colours of the NOCS network's crop (unused, and may be empty, with
    /// [`NocsSource::Gt`]).
    pub nocs_map: &'a [f32],
    /// That crop's window: `window` with the NOCS network's side `Q` (often `Q = P`).
    pub nocs_window: CropWindow,
    pub depth_point: Option<DepthPoint>,
    /// The pose stage's sources (maps of the image's size).
    pub modes: PredictModes<'a>,
    /// The refinement stage for this object's crop, or `None` to use the cubified mesh as is.
    pub refine: Option<&'a RefineFn<'a>>,
}

/// The refinement stage as [`predict_object`] calls it: the cubified `M_norm` and its crop
/// projection → the refined mesh (the crop is bound by the caller).
pub type RefineFn<'a> = dyn Fn(&TriMesh, &CropProjection) -> Result<TriMesh, PipelineError> + 'a;

fn ms_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// Runs the pipeline on one RGB image. `depth_points` is empty (RGB only) or aligned with
/// `detections` (see [`rgbod::assign_depth_points`]); `modes` says where the pose stage takes
/// its depth and NOCS coordinates from (`&PredictModes::default()`: the paper's RGB pipeline).
///
/// Errors are about the run, not an object: intrinsics for another image size, a mask or mode
/// map of the wrong size, misaligned depth points, a crop size other than the networks', a
/// network error. Per-object problems are failure records in the result.
pub fn predict_image(
    networks: &dyn Networks,
    rgb: &RgbImage,
    intrinsics: &Intrinsics,
    detections: &[Detection],
    depth_points: &[Option<DepthPoint>],
    modes: &PredictModes<'_>,
    config: &PredictConfig,
) -> Result<ImagePrediction, PipelineError> {
    let size = ImageSize::new(rgb.width(), rgb.height());
    let invalid = |problem: String| PipelineError::Predict(problem);
    let intrinsics = match intrinsics.size() {
        Some(k) if k != size => {
            return Err(invalid(format!("the intrinsics are for {}x{} images but the image is {}x{}", k.width, k.height, size.width, size.height)));
        }
        _ => intrinsics.with_size(size).map_err(|err| invalid(err.to_string()))?,
    };
    if let Some((i, d)) = detections.iter().enumerate().find(|(_, d)| d.mask.len() != size.area()) {
        return Err(invalid(format!("detection {i}: mask has {} pixels, the {}x{} image {}", d.mask.len(), size.width, size.height, size.area())));
    }
    if !depth_points.is_empty() && depth_points.len() != detections.len() {
        return Err(invalid(format!("{} depth points for {} detections", depth_points.len(), detections.len())));
    }
    modes.check_size(size)?;
    if config.crop.size_px != networks.crop_size() {
        return Err(invalid(format!("crop size {} but the networks take {}", config.crop.size_px, networks.crop_size())));
    }
    if config.refine_mesh && !networks.has_refinement() {
        return Err(invalid("the mesh refinement is on but the networks have no refinement model (load refine.onnx, or turn it off)".to_owned()));
    }

    let start = Instant::now();
    let mut objects: Vec<ObjectPrediction> = Vec::with_capacity(detections.len());
    let mut crops: Vec<(usize, Crop)> = Vec::new();
    // The crops are independent: cut in parallel, gathered in detection order.
    let prepared: Vec<_> = detections
        .par_iter()
        .enumerate()
        .map(|(index, detection)| {
            let object = ObjectPrediction::new(index, detection);
            let crop = prepare(detection, object.mask_area_px, rgb, size, config);
            (object, crop)
        })
        .collect();
    for (object, crop) in prepared {
        match crop {
            Ok(crop) => {
                crops.push((object.index, crop));
                objects.push(object);
            }
            Err((stage, reason)) => objects.push(object.failed(stage, reason)),
        }
    }
    let mut timings = ImageTimings { crop_ms: ms_since(start), ..ImageTimings::default() };

    if !crops.is_empty() {
        let focal = focal_px(&intrinsics);
        let inputs = crop_inputs(&crops, detections, focal);
        let start = Instant::now();
        let msos = if config.mirror_tta {
            mirror_averaged(&inputs, networks.crop_size(), networks.voxel_size(), |crops| networks.msos(crops))?
        } else {
            networks.msos(&inputs)?
        };
        timings.msos_network_ms = ms_since(start);
        // The NOCS network's crops: the same windows, cut at its own size when it differs (and
        // it runs).
        let nocs_size = networks.nocs_crop_size();
        let nocs_crops: Vec<(usize, Crop)> = if nocs_size == networks.crop_size() || modes.nocs != NocsSource::Model {
            Vec::new()
        } else {
            let config = CropConfig { size_px: nocs_size, ..config.crop };
            crops.par_iter().map(|(i, _)| Ok((*i, recrop(&detections[*i], rgb, size, &config)?))).collect::<Result<_, PipelineError>>()?
        };
        let nocs_from = if nocs_crops.is_empty() { &crops } else { &nocs_crops };
        // With a given NOCS map the network's answer would be thrown away: it is not run.
        let nocs = match modes.nocs {
            NocsSource::Model => {
                let start = Instant::now();
                let nocs = networks.nocs(&crop_inputs(nocs_from, detections, focal))?;
                timings.nocs_network_ms = ms_since(start);
                nocs
            }
            NocsSource::Gt(_) => vec![Vec::new(); crops.len()],
        };
        let v = networks.voxel_size();
        if msos.len() != crops.len() || nocs.len() != crops.len() {
            return Err(invalid(format!("the networks returned {} MSOS and {} NOCS outputs for {} crops", msos.len(), nocs.len(), crops.len())));
        }
        if let Some(bad) = msos.iter().find(|o| o.voxel_logits.len() != v.pow(3)) {
            return Err(invalid(format!("the MSOS network returned {} voxel logits, a {v}³ grid has {}", bad.voxel_logits.len(), v.pow(3))));
        }
        let q = nocs_size;
        if modes.nocs == NocsSource::Model
            && let Some(bad) = nocs.iter().find(|n| n.len() != 3 * q * q)
        {
            return Err(invalid(format!("the NOCS network returned {} values, a [3, {q}, {q}] map has {}", bad.len(), 3 * q * q)));
        }

        let refine_crop_config = CropConfig { size_px: networks.refine_crop_size(), ..config.crop };
        let start = Instant::now();
        // Objects are independent (each has its own RNG stream and z-buffer), so they run in
        // parallel; the result is the same for any number of threads.
        let predicted: Vec<ObjectPrediction> = crops
            .par_iter()
            .zip(&msos)
            .zip(nocs.par_iter().zip(nocs_from.par_iter()))
            .map(|(((index, crop), out), (nocs_map, (_, nocs_crop)))| {
                let nocs_window = &nocs_crop.window;
                let refine_crop = |mesh: &TriMesh, projection: &CropProjection| {
                    // The refinement's crop is the MSOS or the NOCS network's when it has that
                    // size (the same window and margin, so the same values); else its own.
                    if refine_crop_config.size_px == crop.window.size_px {
                        return networks.refine(&crop.input, mesh, projection);
                    }
                    if refine_crop_config.size_px == nocs_window.size_px {
                        return networks.refine(&nocs_crop.input, mesh, projection);
                    }
                    let own = recrop(&detections[*index], rgb, size, &refine_crop_config)?;
                    networks.refine(&own.input, mesh, projection)
                };
                let inputs = ObjectInputs {
                    index: *index,
                    detection: &detections[*index],
                    window: crop.window,
                    msos: out,
                    voxel_size: v,
                    nocs_map,
                    nocs_window: *nocs_window,
                    depth_point: depth_points.get(*index).copied().flatten(),
                    modes: *modes,
                    refine: config.refine_mesh.then_some(&refine_crop as &RefineFn<'_>),
                };
                with_scratch_buffer(size, |buffer| predict_object(&inputs, &intrinsics, config, buffer))
            })
            .collect();
        for object in predicted {
            let index = object.index;
            objects[index] = object;
        }
        timings.objects_ms = ms_since(start);
    }
    Ok(ImagePrediction { size, intrinsics, objects, depth_mode: modes.depth.mode(), nocs_mode: modes.nocs.mode(), timings })
}

thread_local! {
    /// A z-buffer per thread, kept between objects and images: a fresh 640×480 buffer is 7.4 MB
    /// of first-touch page faults, more than drawing an object costs, while `clear` resets only
    /// the rectangle the last draws touched.
    static SCRATCH_BUFFER: Cell<Option<DepthBuffer>> = const { Cell::new(None) };
}

/// Runs `f` with this thread's scratch z-buffer of `size` (made on first use). The buffer is
/// taken out while `f` runs: a rayon thread that steals another object while it waits inside
/// `f` (the rasterizer is parallel too) finds none and makes its own, never a shared one.
fn with_scratch_buffer<T>(size: ImageSize, f: impl FnOnce(&mut DepthBuffer) -> T) -> T {
    let mut buffer = SCRATCH_BUFFER.take().filter(|b| b.size() == size).unwrap_or_else(|| DepthBuffer::new(size));
    let result = f(&mut buffer);
    SCRATCH_BUFFER.set(Some(buffer));
    result
}

/// Stages 1–2: the input checks and the crop.
fn prepare(detection: &Detection, mask_area: usize, rgb: &RgbImage, size: ImageSize, config: &PredictConfig) -> Result<Crop, (Stage, String)> {
    if mask_area == 0 {
        return Err((Stage::Input, "empty mask".to_owned()));
    }
    if mask_area < config.min_mask_pixels {
        return Err((Stage::Input, format!("mask has {mask_area} pixels, fewer than {}", config.min_mask_pixels)));
    }
    let b = &detection.bbox;
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    if b.x_max < 0.0 || b.y_max < 0.0 || b.x_min > w - 1.0 || b.y_min > h - 1.0 {
        return Err((Stage::Input, format!("box [{}, {}, {}, {}] lies outside the {}x{} image", b.x_min, b.y_min, b.x_max, b.y_max, size.width, size.height)));
    }
    crop_detection(rgb.as_raw(), &detection.mask, size.width, size.height, b, &config.crop)
        .ok_or_else(|| (Stage::Crop, format!("cannot crop box [{}, {}, {}, {}]", b.x_min, b.y_min, b.x_max, b.y_max)))
}

/// The crops of `(detection index, crop)` pairs as the networks take them.
fn crop_inputs<'a>(crops: &'a [(usize, Crop)], detections: &[Detection], focal_px: f64) -> Vec<CropInput<'a>> {
    crops.iter().map(|(i, c)| CropInput { input: &c.input, category: detections[*i].category, focal_px, window_side_px: c.window.side_px }).collect()
}

/// The crop of a detection that [`prepare`] already cut once, at another size (the same window).
fn recrop(detection: &Detection, rgb: &RgbImage, size: ImageSize, config: &CropConfig) -> Result<Crop, PipelineError> {
    crop_detection(rgb.as_raw(), &detection.mask, size.width, size.height, &detection.bbox, config)
        .ok_or_else(|| PipelineError::Predict(format!("cannot cut the {} px crop of box {:?}", config.size_px, detection.bbox)))
}

/// Stages 4–8 of one object (see the module docs). `intrinsics` must carry the image size;
/// `buffer` is a scratch z-buffer of that size (reused between objects); the maps of
/// `inputs.modes` must be of that size too (else the pose finds no correspondences).
pub fn predict_object(inputs: &ObjectInputs<'_>, intrinsics: &Intrinsics, config: &PredictConfig, buffer: &mut DepthBuffer) -> ObjectPrediction {
    let detection = inputs.detection;
    let mut object = ObjectPrediction::new(inputs.index, detection);
    object.window = Some(inputs.window);

    let tau = inputs.window.tau();
    let depth_m = depth_from_z_noce(inputs.msos.z_noce, tau, focal_px(intrinsics));
    let network = NetworkEstimate {
        z_noce: inputs.msos.z_noce,
        r_norm: inputs.msos.r_norm,
        tau,
        depth_m,
        radius_m: radius_from_r_norm(inputs.msos.r_norm, depth_m),
    };
    object.network = Some(network);

    let start = Instant::now();
    let shape = mesh_from_voxel_logits(&inputs.msos.voxel_logits, inputs.voxel_size, &config.shape);
    object.timings.shape_ms = ms_since(start);
    let mut shape = match shape {
        Ok(shape) => shape,
        Err(reason) => return object.failed(Stage::Shape, reason),
    };
    if let Err(err) = config.voxel_frame.turn_to_view(&mut shape.mesh_in_view, &inputs.window.center_px, intrinsics) {
        return object.failed(Stage::Shape, format!("turning the ray-frame mesh into camera axes: {err}"));
    }
    if let Some(refine) = inputs.refine {
        let start = Instant::now();
        let refined = refine_shape(refine, &inputs.window, intrinsics, network.r_norm, &mut shape);
        object.timings.refine_ms = ms_since(start);
        if let Err(err) = refined {
            object.shape = Some(shape);
            return object.failed(err.stage, err.reason);
        }
    }

    let solver = Solver { inputs, intrinsics, config, mesh_in_view: &shape.mesh_in_view };
    let mut timings = object.timings;
    let rgb = solver.solve(network.depth_m, network.radius_m, buffer, &mut timings);
    object.timings = timings;
    let Solved { lifted, pose } = match rgb {
        Ok(solved) => solved,
        Err(err) => {
            object.shape = Some(shape);
            return object.failed(err.stage, err.reason);
        }
    };

    // RGB-OD needs D_r of the RGB lift, which is what the buffer holds now.
    let mut outcome = RgbOdOutcome::NotRequested;
    let mut corrected = None;
    if let Some(point) = inputs.depth_point {
        let start = Instant::now();
        let (od_outcome, od_solved) = solver.rgb_od(point, &lifted, buffer);
        outcome = od_outcome;
        corrected = od_solved;
        object.timings.rgb_od_ms = ms_since(start);
    }
    object.rgb_od = outcome;
    object.shape = Some(shape);
    match corrected {
        Some((od_lift, od_pose)) => {
            object.lift = Some(od_lift);
            object.pose = Some(od_pose);
            object
        }
        None => {
            object.lift = Some(lifted);
            match pose {
                Ok(pose) => {
                    object.pose = Some(pose);
                    object
                }
                Err(reason) => object.failed(Stage::Pose, reason),
            }
        }
    }
}

/// Why a stage of one object failed (the object is then reported failed with these).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageError {
    pub stage: Stage,
    pub reason: String,
}

impl StageError {
    fn new(stage: Stage, reason: impl Into<String>) -> Self {
        Self { stage, reason: reason.into() }
    }
}

/// The refinement stage: replaces the cubified mesh by the refined one.
fn refine_shape(refine: &RefineFn<'_>, window: &CropWindow, intrinsics: &Intrinsics, r_norm: f64, shape: &mut ShapeResult) -> Result<(), StageError> {
    let projection =
        CropProjection::new(window, intrinsics, r_norm).ok_or_else(|| StageError::new(Stage::Refine, format!("no crop projection for r_norm = {r_norm}")))?;
    shape.mesh_in_view = refine(&shape.mesh_in_view, &projection).map_err(|err| StageError::new(Stage::Refine, err.to_string()))?;
    shape.refined = true;
    Ok(())
}

/// One lift, render and pose solve. The pose's own failure is kept apart from the stages
/// before it: the lift and its rendered depth are still what RGB-OD corrects.
struct Solved {
    lifted: LiftResult,
    pose: Result<PoseResult, String>,
}

/// Stages 5–7 (lift, render, pose) for one object's mesh, at any depth and radius: run once
/// with the network's, and again with RGB-OD's corrected ones.
struct Solver<'a> {
    inputs: &'a ObjectInputs<'a>,
    intrinsics: &'a Intrinsics,
    config: &'a PredictConfig,
    mesh_in_view: &'a TriMesh,
}

impl Solver<'_> {
    fn solve(&self, depth_m: f64, radius_m: f64, buffer: &mut DepthBuffer, timings: &mut ObjectTimings) -> Result<Solved, StageError> {
        let (inputs, intrinsics, config) = (self.inputs, self.intrinsics, self.config);
        let detection = inputs.detection;
        let size = buffer.size();
        let start = Instant::now();
        let lifted = lift_mesh(self.mesh_in_view, &detection.bbox, intrinsics, size, depth_m, radius_m, &config.lift);
        timings.lift_ms += ms_since(start);
        let lifted = lifted.map_err(|reason| StageError::new(Stage::Lift, reason))?;
        let start = Instant::now();
        buffer.clear();
        let drawn = buffer.draw(&lifted.mesh_in_camera, &Similarity3::identity(), intrinsics, &config.raster);
        timings.render_ms += ms_since(start);
        drawn.map_err(|err| StageError::new(Stage::Render, err.to_string()))?;
        let start = Instant::now();
        let depth_m = match inputs.modes.depth {
            DepthSource::Rendered => buffer.depth_m(),
            DepthSource::Observed(map) => map.depth_m(),
        };
        let nocs = match inputs.modes.nocs {
            NocsSource::Model => NocsSamples::Crop { window: &inputs.nocs_window, map: inputs.nocs_map },
            NocsSource::Gt(map) => NocsSamples::Image(map),
        };
        let pairs = correspondences_from(&detection.mask, depth_m, size, intrinsics, nocs);
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(inputs.index as u64);
        let pose = solve_pose(&pairs, &config.pose, &mut rng);
        timings.pose_ms += ms_since(start);
        Ok(Solved { lifted, pose })
    }

    /// Stage 8: the depth correction at the object's point, then [`Solver::solve`] again. The
    /// outcome says whether it was applied, and why not; applied, the corrected lift and pose.
    fn rgb_od(&self, point: DepthPoint, lifted: &LiftResult, buffer: &mut DepthBuffer) -> (RgbOdOutcome, Option<(LiftResult, PoseResult)>) {
        let rendered = buffer.depth_at(point.pixel.0, point.pixel.1).map(f64::from);
        let not_applied = |reason: String| RgbOdOutcome::NotApplied { point, rendered_depth_m: rendered, reason };
        let correction = match correct_depth(lifted.depth_m(), lifted.radius_m(), point.depth_m, rendered) {
            Ok(correction) => correction,
            Err(reason) => return (not_applied(reason), None),
        };
        let mut timings = ObjectTimings::default();
        match self.solve(correction.depth_after_m, correction.radius_after_m, buffer, &mut timings) {
            Ok(Solved { lifted, pose: Ok(pose) }) => (RgbOdOutcome::Applied { point, correction }, Some((lifted, pose))),
            Ok(Solved { pose: Err(reason), .. }) => (not_applied(format!("after the depth correction, pose: {reason}")), None),
            Err(err) => (not_applied(format!("after the depth correction, {}: {}", err.stage.name(), err.reason)), None),
        }
    }
}
