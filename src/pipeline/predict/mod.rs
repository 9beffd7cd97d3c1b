//! `msos predict`'s pipeline for one image (DESIGN §1), as plain functions over the network
//! outputs, so every stage can be checked against known answers without ONNX.
//!
//! Per detection (class, score, box, mask):
//!
//! 1. **input checks** ([`Stage::Input`]): a non-empty mask of at least
//!    [`PredictConfig::min_mask_pixels`] pixels, a box that meets the image;
//! 2. **crop** ([`crate::pipeline::crop::crop_detection`]);
//! 3. **networks**, batched over the image's crops ([`Networks`]): MSOS (voxel logits, `z_noce`,
//!    `r_norm`) and NOCS (`[3, P, P]` colours for the detection's class);
//! 4. **shape** ([`shape`]): voxels with logit > 0 → cubify → `M_norm`;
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
//! An object that fails a stage is reported as failed with the stage and the reason
//! ([`ObjectStatus::Failed`]) — never with an identity or made-up pose. RANSAC draws from a
//! `ChaCha8Rng` seeded with [`PredictConfig::seed`], stream = the detection index, so a run is
//! reproducible and objects do not depend on each other.

pub mod lift;
pub mod outputs;
pub mod pose;
pub mod rgbod;
pub mod shape;

use std::path::Path;
use std::time::Instant;

use image::RgbImage;
use nalgebra::Similarity3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use self::lift::{lift_mesh, LiftConfig, LiftResult};
use self::pose::{correspondences, solve_pose, PoseConfig, PoseResult};
use self::rgbod::{correct_depth, DepthCorrection, DepthPoint};
use self::shape::{mesh_from_voxel_logits, ShapeConfig, ShapeResult};
use super::crop::{crop_detection, Crop, CropConfig, CropWindow, PixelBox};
use super::detector::Detection;
use super::models::msos::{MsosModel, MsosOutput};
use super::models::nocs::NocsModel;
use super::runtime::Runtime;
use super::targets::{depth_from_z_noce, focal_px, radius_from_r_norm};
use super::PipelineError;
use crate::dataset::Category;
use crate::geometry::raster::{RasterBuffer, RasterConfig};
use crate::geometry::{ImageSize, Intrinsics};

/// The two per-crop networks, as the pipeline needs them. [`ShippedNetworks`] runs the ONNX
/// models; tests substitute exact answers.
pub trait Networks {
    /// Side `P` of the crops both networks take.
    fn crop_size(&self) -> usize;
    /// Side `V` of the MSOS voxel grid.
    fn voxel_size(&self) -> usize;
    /// MSOS outputs, one per crop.
    fn msos(&self, crops: &[&[f32]]) -> Result<Vec<MsosOutput>, PipelineError>;
    /// NOCS colours `[3, P, P]` of each crop for its category.
    fn nocs(&self, crops: &[&[f32]], categories: &[Category]) -> Result<Vec<Vec<f32>>, PipelineError>;
}

/// `msos.onnx` and `nocs.onnx` of a models folder.
#[derive(Debug)]
pub struct ShippedNetworks {
    pub msos: MsosModel,
    pub nocs: NocsModel,
}

impl ShippedNetworks {
    /// Loads `DIR/msos.onnx` and `DIR/nocs.onnx` and checks they take the same crop size.
    pub fn load(runtime: &Runtime, dir: &Path) -> Result<Self, PipelineError> {
        let msos = MsosModel::load(runtime, &dir.join("msos.onnx"))?;
        let nocs = NocsModel::load(runtime, &dir.join("nocs.onnx"))?;
        if msos.crop_size() != nocs.crop_size() {
            return Err(PipelineError::Contract {
                path: dir.join("nocs.onnx"),
                problem: format!("takes {} px crops but msos.onnx takes {} px", nocs.crop_size(), msos.crop_size()),
            });
        }
        Ok(Self { msos, nocs })
    }
}

impl Networks for ShippedNetworks {
    fn crop_size(&self) -> usize {
        self.msos.crop_size()
    }
    fn voxel_size(&self) -> usize {
        self.msos.voxel_size()
    }
    fn msos(&self, crops: &[&[f32]]) -> Result<Vec<MsosOutput>, PipelineError> {
        self.msos.predict(crops)
    }
    fn nocs(&self, crops: &[&[f32]], categories: &[Category]) -> Result<Vec<Vec<f32>>, PipelineError> {
        self.nocs.predict(crops, categories)
    }
}

/// Settings of the whole pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictConfig {
    /// Must match the networks' crop size ([`PredictConfig::new`] takes it from them).
    pub crop: CropConfig,
    pub shape: ShapeConfig,
    pub lift: LiftConfig,
    /// Rendering of `D_r` (back faces culled: the cubified meshes are closed and outward).
    pub raster: RasterConfig,
    pub pose: PoseConfig,
    /// Masks with fewer pixels fail at [`Stage::Input`].
    pub min_mask_pixels: usize,
    /// Seed of the RANSAC draws (stream = detection index).
    pub seed: u64,
}

impl PredictConfig {
    /// The defaults for networks taking `crop_size` px crops.
    pub fn new(crop_size: usize, seed: u64) -> Self {
        Self {
            crop: CropConfig::new(crop_size),
            shape: ShapeConfig::default(),
            lift: LiftConfig::default(),
            raster: RasterConfig { cull_back_faces: true, ..RasterConfig::default() },
            pose: PoseConfig::default(),
            min_mask_pixels: 32,
            seed,
        }
    }
}

/// The stage at which an object failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Input,
    Crop,
    Shape,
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
}

/// Milliseconds spent per stage on one object (network time is per image, in [`ImageTimings`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectTimings {
    pub shape_ms: f64,
    pub lift_ms: f64,
    pub render_ms: f64,
    pub pose_ms: f64,
    pub rgb_od_ms: f64,
}

/// Everything the pipeline found out about one detection.
///
/// Invariant: `status` is [`ObjectStatus::Ok`] exactly when `pose` is `Some`; `lift` then holds
/// the metric mesh the pose was solved against (the RGB-OD one when RGB-OD was applied).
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
    pub timings: ImageTimings,
}

/// The inputs of the per-object stages 4–8 (after the networks ran).
#[derive(Debug, Clone, Copy)]
pub struct ObjectInputs<'a> {
    pub index: usize,
    pub detection: &'a Detection,
    pub window: CropWindow,
    pub msos: &'a MsosOutput,
    /// `V`, the side of `msos.voxel_logits`.
    pub voxel_size: usize,
    /// `[3, P, P]` NOCS colours of the crop.
    pub nocs_map: &'a [f32],
    pub depth_point: Option<DepthPoint>,
}

fn ms_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// Runs the pipeline on one RGB image. `depth_points` is empty (RGB only) or aligned with
/// `detections` (see [`rgbod::assign_depth_points`]).
///
/// Errors are about the run, not an object: intrinsics for another image size, a mask of the
/// wrong size, misaligned depth points, a crop size other than the networks', a network error.
/// Per-object problems are failure records in the result.
pub fn predict_image(
    networks: &dyn Networks,
    rgb: &RgbImage,
    intrinsics: &Intrinsics,
    detections: &[Detection],
    depth_points: &[Option<DepthPoint>],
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
    if config.crop.size_px != networks.crop_size() {
        return Err(invalid(format!("crop size {} but the networks take {}", config.crop.size_px, networks.crop_size())));
    }

    let start = Instant::now();
    let mut objects: Vec<ObjectPrediction> = Vec::with_capacity(detections.len());
    let mut crops: Vec<(usize, Crop)> = Vec::new();
    for (index, detection) in detections.iter().enumerate() {
        let object = ObjectPrediction::new(index, detection);
        match prepare(detection, object.mask_area_px, rgb, size, config) {
            Ok(crop) => crops.push((index, crop)),
            Err((stage, reason)) => {
                objects.push(object.failed(stage, reason));
                continue;
            }
        }
        objects.push(object);
    }
    let mut timings = ImageTimings { crop_ms: ms_since(start), ..ImageTimings::default() };

    if !crops.is_empty() {
        let inputs: Vec<&[f32]> = crops.iter().map(|(_, c)| c.input.as_slice()).collect();
        let categories: Vec<Category> = crops.iter().map(|(i, _)| detections[*i].category).collect();
        let start = Instant::now();
        let msos = networks.msos(&inputs)?;
        timings.msos_network_ms = ms_since(start);
        let start = Instant::now();
        let nocs = networks.nocs(&inputs, &categories)?;
        timings.nocs_network_ms = ms_since(start);
        let (v, p) = (networks.voxel_size(), networks.crop_size());
        if msos.len() != crops.len() || nocs.len() != crops.len() {
            return Err(invalid(format!("the networks returned {} MSOS and {} NOCS outputs for {} crops", msos.len(), nocs.len(), crops.len())));
        }
        if let Some(bad) = msos.iter().find(|o| o.voxel_logits.len() != v.pow(3)) {
            return Err(invalid(format!("the MSOS network returned {} voxel logits, a {v}³ grid has {}", bad.voxel_logits.len(), v.pow(3))));
        }
        if let Some(bad) = nocs.iter().find(|n| n.len() != 3 * p * p) {
            return Err(invalid(format!("the NOCS network returned {} values, a [3, {p}, {p}] map has {}", bad.len(), 3 * p * p)));
        }

        let start = Instant::now();
        let mut buffer = RasterBuffer::new(size);
        for (((index, crop), out), nocs_map) in crops.iter().zip(&msos).zip(&nocs) {
            let inputs = ObjectInputs {
                index: *index,
                detection: &detections[*index],
                window: crop.window,
                msos: out,
                voxel_size: v,
                nocs_map,
                depth_point: depth_points.get(*index).copied().flatten(),
            };
            objects[*index] = predict_object(&inputs, &intrinsics, config, &mut buffer);
        }
        timings.objects_ms = ms_since(start);
    }
    Ok(ImagePrediction { size, intrinsics, objects, timings })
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

/// Stages 4–8 of one object (see the module docs). `intrinsics` must carry the image size;
/// `buffer` is a scratch z-buffer of that size (reused between objects).
pub fn predict_object(inputs: &ObjectInputs<'_>, intrinsics: &Intrinsics, config: &PredictConfig, buffer: &mut RasterBuffer) -> ObjectPrediction {
    let detection = inputs.detection;
    let mut object = ObjectPrediction::new(inputs.index, detection);
    object.window = Some(inputs.window);
    let size = buffer.size();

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
    let shape = match shape {
        Ok(shape) => shape,
        Err(reason) => return object.failed(Stage::Shape, reason),
    };

    let solve = |depth_m: f64, radius_m: f64, buffer: &mut RasterBuffer, timings: &mut ObjectTimings| -> Result<(LiftResult, Result<PoseResult, String>), (Stage, String)> {
        let start = Instant::now();
        let lifted = lift_mesh(&shape.mesh_in_view, &detection.bbox, intrinsics, size, depth_m, radius_m, &config.lift);
        timings.lift_ms += ms_since(start);
        let lifted = lifted.map_err(|reason| (Stage::Lift, reason))?;
        let start = Instant::now();
        buffer.clear();
        let drawn = buffer.draw(&lifted.mesh_in_camera, &Similarity3::identity(), intrinsics, 0, &config.raster);
        timings.render_ms += ms_since(start);
        drawn.map_err(|err| (Stage::Render, err.to_string()))?;
        let start = Instant::now();
        let pairs = correspondences(&detection.mask, buffer.depth_m(), size, intrinsics, &inputs.window, inputs.nocs_map);
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(inputs.index as u64);
        let pose = solve_pose(&pairs, &config.pose, &mut rng);
        timings.pose_ms += ms_since(start);
        Ok((lifted, pose))
    };

    let mut timings = object.timings;
    let rgb = solve(network.depth_m, network.radius_m, buffer, &mut timings);
    object.timings = timings;
    let (lifted, pose) = match rgb {
        Ok(result) => result,
        Err((stage, reason)) => {
            object.shape = Some(shape);
            return object.failed(stage, reason);
        }
    };

    // RGB-OD needs D_r of the RGB lift, which is what the buffer holds now.
    let mut outcome = RgbOdOutcome::NotRequested;
    let mut corrected = None;
    if let Some(point) = inputs.depth_point {
        let start = Instant::now();
        let rendered = buffer.hit(point.pixel.0, point.pixel.1).map(|hit| f64::from(hit.depth_m));
        let mut od_timings = ObjectTimings::default();
        outcome = match correct_depth(lifted.depth_m(), lifted.radius_m(), point.depth_m, rendered) {
            Err(reason) => RgbOdOutcome::NotApplied { point, rendered_depth_m: rendered, reason },
            Ok(correction) => match solve(correction.depth_after_m, correction.radius_after_m, buffer, &mut od_timings) {
                Ok((od_lift, Ok(od_pose))) => {
                    corrected = Some((od_lift, od_pose));
                    RgbOdOutcome::Applied { point, correction }
                }
                Ok((_, Err(reason))) => RgbOdOutcome::NotApplied { point, rendered_depth_m: rendered, reason: format!("after the depth correction, pose: {reason}") },
                Err((stage, reason)) => RgbOdOutcome::NotApplied { point, rendered_depth_m: rendered, reason: format!("after the depth correction, {}: {reason}", stage.name()) },
            },
        };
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
