//! The per-frame pieces of `msos batch`: the pipeline's inputs taken from a NOCS-layout frame
//! (GT detections, the observed depth and coord maps, RGB-OD depth points), and its results
//! turned into a benchmark record ([`crate::eval::record`]) with the frame's ground truth and,
//! where the frame has them, per-object shape and depth metrics.
//!
//! Everything here is a plain function of a decoded [`Frame`] and an [`ImagePrediction`], so a
//! batch run is the same code as `msos predict` plus these conversions, and each can be tested
//! on a synthetic frame without models. [`run`] is the run itself: frames in parallel, their
//! records and outputs written, `results.jsonl` and the summary.

pub mod config;
pub mod index;
mod out_dir;
pub mod run;

use nalgebra::Similarity3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::crop::PixelBox;
use super::detector::Detection;
use super::predict::{DepthMap, ImagePrediction, NocsMap, ObjectPrediction};
use super::PipelineError;
use crate::dataset::gt::matrix_from_rows;
use crate::dataset::Frame;
use crate::eval::depth::{depth_metrics, DepthMetricsConfig};
use crate::eval::networks::mask_iou;
use crate::eval::record::{GroundTruth, ImageRecord, ObjectMetrics, Prediction};
use crate::geometry::boxes::ObjectBox;
use crate::geometry::raster::{DepthBuffer, RasterConfig};
use crate::geometry::shape::{shape_metrics, ShapeMetricsConfig};
use crate::geometry::similarity::similarity_to_matrix4;
use crate::geometry::TriMesh;

/// The mask of one instance of the frame, row-major, `true` = the instance.
pub fn instance_mask(frame: &Frame, instance_id: u8) -> Vec<bool> {
    frame.mask.as_raw().iter().map(|&id| id == instance_id).collect()
}

/// One detection per GT instance of the frame, in the order of `frame.instances`: its class,
/// score 1, its mask and the tight inclusive box of the mask. The detections are thus aligned
/// with the ground truth ([`GtMatching::ByIndex`]).
pub fn gt_detections(frame: &Frame) -> Vec<Detection> {
    let width = frame.mask.width();
    frame
        .instances
        .iter()
        .filter_map(|instance| {
            let mask = instance_mask(frame, instance.instance_id);
            // Instances are the ids present in the mask, so the box always exists.
            let bbox = PixelBox::of_mask(&mask, width)?;
            Some(Detection { category: instance.category, score: 1.0, bbox, mask })
        })
        .collect()
}

/// The frame's depth as a map in metres (0 = no reading), when it was loaded.
pub fn frame_depth_map(frame: &Frame) -> Option<DepthMap> {
    frame.depth.as_ref().map(|d| DepthMap::from_depth_mm(&d.depth_mm))
}

/// The frame's coord image as a NOCS map, when it was loaded.
pub fn frame_nocs_map(frame: &Frame) -> Option<NocsMap> {
    frame.coord.as_ref().map(NocsMap::from_coord_png)
}

/// How detections are paired with GT instances for the per-object metrics (the benchmark's own
/// matching, by 3D IoU, is `msos eval`'s and independent of this).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GtMatching {
    /// Detection `i` is GT instance `i` ([`gt_detections`]).
    ByIndex,
    /// The GT instance of the same class with the highest mask IoU, if it is at least `min_iou`.
    ByMaskIou { min_iou: f64 },
}

/// The GT instance (index into `frame.instances`) each detection is measured against.
pub fn match_detections(detections: &[Detection], frame: &Frame, matching: GtMatching) -> Vec<Option<usize>> {
    match matching {
        GtMatching::ByIndex => (0..detections.len()).map(|i| (i < frame.instances.len()).then_some(i)).collect(),
        GtMatching::ByMaskIou { min_iou } => {
            let gt_masks: Vec<Vec<bool>> = frame.instances.iter().map(|instance| instance_mask(frame, instance.instance_id)).collect();
            detections
                .iter()
                .map(|d| {
                    let mut best: Option<(f64, usize)> = None;
                    for (g, _) in frame.instances.iter().enumerate().filter(|(_, i)| i.category == d.category) {
                        let iou = mask_iou(&d.mask, &gt_masks[g]).unwrap_or(0.0);
                        if iou >= min_iou && best.is_none_or(|(b, _)| iou > b) {
                            best = Some((iou, g));
                        }
                    }
                    best.map(|(_, g)| g)
                })
                .collect()
        }
    }
}

/// Settings of [`object_metrics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectMetricsConfig {
    pub shape: ShapeMetricsConfig,
    pub depth: DepthMetricsConfig,
    /// Rendering of each predicted mesh for the depth metrics (as `D_r` is rendered).
    pub raster: RasterConfig,
    /// Seed of the surface sampling; the stream is the detection index, and the frame's id is
    /// mixed in by the caller ([`frame_seed`]) so frames draw independent samples.
    pub seed: u64,
}

/// A per-frame seed: `seed` mixed with a hash of the frame's id (FNV-1a), so every frame has
/// its own reproducible draws whatever the order frames are run in.
pub fn frame_seed(seed: u64, image_id: &str) -> u64 {
    seed ^ fnv1a(image_id.bytes())
}

/// FNV-1a (64-bit) of a byte stream: stable across platforms and runs, unlike `std`'s hasher.
pub(crate) fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325, |hash, byte| (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3))
}

/// Shape and depth metrics of every object of `prediction`, aligned with its objects, against
/// the GT instance `matches` gives it:
///
/// * **shape** (`chamfer` m², `normal_consistency`): the predicted metric mesh in the camera
///   frame against the GT mesh (`gt_meshes[g]`, NOCS object frame) placed by the GT pose, so the
///   placement error counts as well as the shape's ([`shape_metrics`]);
/// * **depth** (RMSE m, REL, δ<1.25): the predicted mesh rendered alone against the frame's
///   depth, over the GT instance's mask ([`depth_metrics`]).
///
/// A field is `None` where it cannot be measured: a failed object, no match, no GT mesh or
/// depth, or no pixel in common. Never an error: the metrics are extras of a record.
pub fn object_metrics(
    prediction: &ImagePrediction,
    frame: &Frame,
    matches: &[Option<usize>],
    gt_meshes: &[Option<TriMesh>],
    config: &ObjectMetricsConfig,
) -> Vec<ObjectMetrics> {
    let gt_depth = frame_depth_map(frame).filter(|d| d.size() == prediction.size);
    let mut buffer = DepthBuffer::new(prediction.size);
    prediction
        .objects
        .iter()
        .map(|object| {
            let (Some(g), Some(lift)) = (matches.get(object.index).copied().flatten(), object.lift.as_ref().filter(|_| object.is_ok())) else {
                return ObjectMetrics::default();
            };
            let Some(instance) = frame.instances.get(g) else { return ObjectMetrics::default() };
            let mut metrics = ObjectMetrics::default();
            let gt_pose = instance.gt.and_then(|gt| gt.camera_from_object().ok());
            if let (Some(mesh), Some(pose)) = (gt_meshes.get(g).and_then(Option::as_ref), gt_pose) {
                let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
                rng.set_stream(object.index as u64);
                if let Some(shape) = place(mesh, &pose).and_then(|gt| shape_metrics(&lift.mesh_in_camera, &gt, &config.shape, &mut rng).ok()) {
                    metrics.chamfer = Some(shape.chamfer).filter(|v| v.is_finite());
                    metrics.normal_consistency = Some(shape.normal_consistency).filter(|v| v.is_finite());
                }
            }
            if let Some(gt_depth) = &gt_depth {
                buffer.clear();
                if buffer.draw(&lift.mesh_in_camera, &Similarity3::identity(), &prediction.intrinsics, &config.raster).is_ok() {
                    let mask = instance_mask(frame, instance.instance_id);
                    if let Ok(d) = depth_metrics(buffer.depth_m(), gt_depth.depth_m(), &mask, &config.depth)
                        && d.pixels > 0
                    {
                        metrics.depth_rmse_m = Some(d.rmse_m);
                        metrics.depth_rel = Some(d.rel);
                        metrics.depth_delta125 = Some(d.delta125);
                    }
                }
            }
            metrics
        })
        .collect()
}

fn place(mesh_in_object: &TriMesh, camera_from_object: &Similarity3<f64>) -> Option<TriMesh> {
    mesh_in_object.map_positions(|p| camera_from_object.transform_point(p)).ok()
}

/// The benchmark record of a frame ([`crate::eval::record`] schema): the frame's ground truth
/// (every instance, with its pose) and one prediction per object that got a pose, with
/// `metrics` (aligned with `prediction.objects`; empty: none). The image id is the frame id
/// (`scene/frame`).
///
/// Errors: an instance without a GT pose (the frame was read without its GT file). Objects
/// whose extents are not all positive (a degenerate fit) cannot be boxes and are left out.
pub fn eval_record(frame: &Frame, prediction: &ImagePrediction, metrics: &[ObjectMetrics]) -> Result<ImageRecord, PipelineError> {
    let mut ground_truth = Vec::with_capacity(frame.instances.len());
    for instance in &frame.instances {
        let gt = instance.gt.ok_or_else(|| {
            PipelineError::Predict(format!("frame {}: instance {} has no ground-truth pose (is the GT file there?)", frame.id, instance.instance_id))
        })?;
        ground_truth.push(GroundTruth {
            category: instance.category,
            object_box: ObjectBox { camera_from_object: matrix_from_rows(&gt.rt), extents: gt.extents() },
            handle_visible: gt.handle_visible,
        });
    }
    let predictions = prediction
        .objects
        .iter()
        .filter_map(|object| prediction_of(object, metrics.get(object.index).copied().unwrap_or_default()))
        .collect();
    Ok(ImageRecord { image_id: frame.id.to_string(), ground_truth, predictions })
}

fn prediction_of(object: &ObjectPrediction, metrics: ObjectMetrics) -> Option<Prediction> {
    let pose = object.pose.as_ref().filter(|_| object.is_ok())?;
    if !pose.extents.iter().all(|e| e.is_finite() && *e > 0.0) {
        return None;
    }
    Some(Prediction {
        category: object.category,
        score: f64::from(object.score),
        object_box: ObjectBox { camera_from_object: similarity_to_matrix4(&pose.camera_from_object), extents: pose.extents },
        metrics,
    })
}
