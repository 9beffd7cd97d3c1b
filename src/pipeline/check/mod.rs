//! `msos check-models`: the accuracy of the networks on a validation set with ground truth,
//! through the same wrappers and crop code `msos predict` uses (the figures in
//! `models/README.md`), and the detector on real photographs.
//!
//! [`check_networks`] runs every stage a network answers for on each GT instance: the MSOS
//! network's depth Z, radius R and voxels, the shape stage (cubify, then the refinement with the
//! predicted radius's crop projection, the lift's box fit), the NOCS map; with the detector's
//! figures over the same frames. [`check_detector`] is the detector part alone;
//! [`detector_on_real_photos`] its detections on real photographs. The CLI prints and writes
//! what these return ([`CheckFigures`]); the pipeline on hand-outlined photos is
//! [`super::real_photos`].

mod detector;

use std::path::Path;

use rand::SeedableRng;

pub use self::detector::{detector_on_real_photos, RealPhotoSources, CALIBRATION_FLOOR};
use self::detector::{mean_or_nan, DetectorTally};
use super::batch::instance_mask;
use super::crop::{crop_detection, Crop, CropConfig};
use super::error::with_context;
use super::models::detector::DetectorModel;
use super::models::msos::mirror_averaged;
use super::models::CropInput;
use super::predict::lift::{lift_mesh, LiftConfig};
use super::predict::shape::{mesh_from_voxel_logits, ShapeConfig};
use super::predict::LoadedModels;
use super::real_photos::AnnotatedObject;
use super::refine::CropProjection;
use super::targets::{depth_from_z_noce, mesh_in_view, radius_from_r_norm};
use super::training::{instance_sample, nocs_target, InstanceSample, SampleConfig};
use super::PipelineError;
use crate::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
use crate::dataset::layout::{list_frames, DatasetSpec};
use crate::dataset::obj_models::read_model_mesh;
use crate::dataset::{Category, DatasetKind, FrameId};
use crate::eval::networks::{nocs_error, relative_error, spread, voxel_iou, Spread};
use crate::geometry::shape::{shape_metrics, ShapeMetrics, ShapeMetricsConfig};
use crate::geometry::ImageSize;

/// Visible pixels from which a GT instance counts as large in the recall breakdown.
pub const LARGE_PX: usize = 1000;

/// Every figure of a check, as `msos check-models --json` writes it.
#[derive(Debug, Default, serde::Serialize)]
pub struct CheckFigures {
    pub frames: usize,
    pub gt_instances: usize,
    pub detections: usize,
    pub detector_recall_at_iou50: f64,
    /// Recall over the GT instances with at least [`LARGE_PX`] visible pixels.
    pub detector_recall_at_iou50_large: f64,
    pub large_gt_instances: usize,
    pub detector_precision_at_iou50: f64,
    pub detector_mean_best_mask_iou: f64,
    pub depth_rel_error: Option<Spread>,
    pub radius_rel_error: Option<Spread>,
    /// R after the lifting stage fitted the refined mesh's scale to the GT mask's box (with
    /// `z = Z` held), as `msos predict` does: the radius the pipeline actually uses.
    pub lifted_radius_rel_error: Option<Spread>,
    pub voxel_iou_mean: f64,
    /// Chamfer (squared, normalised view frame) and normal consistency of the cubified
    /// predicted voxels and of the refined mesh against the GT mesh, means over instances.
    pub chamfer_cubified_mean: f64,
    pub chamfer_refined_mean: f64,
    pub normal_consistency_cubified_mean: f64,
    pub normal_consistency_refined_mean: f64,
    /// Instances whose mesh the shape figures above were measured on.
    pub shape_instances: usize,
    /// Instances whose predicted voxels gave no mesh (empty prediction).
    pub empty_shapes: usize,
    pub nocs_error_mean: f64,
    pub evaluated_instances: usize,
    /// The detector's score threshold the figures above are at.
    pub detector_score_threshold: f32,
    /// Detections down to a score of [`CALIBRATION_FLOOR`] in score bins: how many, and the
    /// fraction that match a GT object of their class at mask IoU ≥ 0.5.
    pub detector_calibration: Vec<CalibrationBin>,
    /// The detector on real photographs (--negatives, --positives).
    pub real_photos: Option<RealPhotoFigures>,
    /// The pipeline on --positives' hand-drawn masks: metric size against the category's real
    /// range, up axis against the view elevation read off the photo.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub real_positive_objects: Vec<AnnotatedObject>,
}

/// One score bin of the detector's calibration.
#[derive(Debug, Default, serde::Serialize)]
pub struct CalibrationBin {
    pub score_from: f32,
    pub score_to: f32,
    pub detections: usize,
    pub precision_at_iou50: f64,
}

/// The detector on real photographs ([`detector_on_real_photos`]).
#[derive(Debug, Default, serde::Serialize)]
pub struct RealPhotoFigures {
    pub negative_photos: usize,
    pub negative_detections: usize,
    pub negative_detections_per_photo: f64,
    /// Per negative photo with detections: file name and count.
    pub negative_photos_with_detections: Vec<(String, usize)>,
    pub positive_photos: usize,
    pub positive_objects: usize,
    pub positive_detections: usize,
    pub positive_recall_at_iou50: f64,
    pub positive_precision_at_iou50: f64,
    pub positive_mean_best_mask_iou: f64,
    /// Per positive object: image, category, best IoU.
    pub positive_objects_best_iou: Vec<(String, String, f64)>,
}

/// The frames a check runs over.
#[derive(Debug)]
pub struct CheckSet {
    pub spec: DatasetSpec,
    pub frames: Vec<FrameId>,
}

impl CheckSet {
    /// The split's frames (the first `limit` of them): an error naming the folder when it
    /// cannot be read or holds none.
    pub fn open(root: &Path, split: &str, layout: Option<DatasetKind>, limit: Option<usize>) -> Result<Self, PipelineError> {
        let spec = DatasetSpec::open(root, split, layout).map_err(check_error(format!("data set {}", root.display())))?;
        let mut frames = list_frames(&spec).map_err(check_error(format!("listing the frames of split {split}")))?;
        if let Some(limit) = limit {
            frames.truncate(limit);
        }
        if frames.is_empty() {
            return Err(PipelineError::Check(format!("no frames in {}", spec.split_dir.display())));
        }
        Ok(Self { spec, frames })
    }
}

/// How [`check_networks`] runs the MSOS network.
#[derive(Debug, Clone, Copy, Default)]
pub struct NetworkCheckConfig {
    /// [`super::predict::PredictConfig::mirror_tta`].
    pub mirror_tta: bool,
}

/// Turns an error into [`PipelineError::Check`], with what was being done and the error's sources.
pub(crate) fn check_error<E: std::error::Error>(what: impl std::fmt::Display) -> impl FnOnce(E) -> PipelineError {
    with_context(PipelineError::Check, what)
}

/// The detector's figures over the set's frames; `on_frame` is called after each.
pub fn check_detector(detector: &DetectorModel, set: &CheckSet, on_frame: &dyn Fn()) -> Result<CheckFigures, PipelineError> {
    let options = ReadOptions { coord: false, depth: DepthChoice::Skip, gt: GtChoice::Required };
    let mut figures = CheckFigures { frames: set.frames.len(), ..CheckFigures::default() };
    let mut tally = DetectorTally::new(detector);
    for id in &set.frames {
        let frame = read_frame(&set.spec, id, &options).map_err(check_error(format!("reading frame {id}")))?;
        tally.add(&frame)?;
        on_frame();
    }
    tally.finish(&mut figures);
    Ok(figures)
}

/// One GT instance's crops and targets, as the networks of `models` take them.
struct CheckedInstance {
    category: Category,
    sample: InstanceSample,
    gt_in_view: crate::geometry::TriMesh,
    /// The refinement network's own crop, when its size is not the MSOS network's.
    refine_input: Option<Vec<f32>>,
    /// The NOCS network's own crop and its GT map and validity, when its size is not the MSOS
    /// network's.
    nocs_sample: Option<(Crop, Vec<u8>, Vec<u8>)>,
}

/// What [`check_networks`] collects per instance before it sums up.
#[derive(Default)]
struct NetworkTally {
    z_err: Vec<f64>,
    r_err: Vec<f64>,
    lifted_r_err: Vec<f64>,
    vox: Vec<f64>,
    noc: Vec<f64>,
    cubified: Vec<ShapeMetrics>,
    refined: Vec<ShapeMetrics>,
    empty_shapes: usize,
}

/// Every network's figures over the set's GT instances (see the module docs), with the
/// detector's over the same frames; `on_frame` is called after each frame. `models` must hold
/// the refinement network and the detector. The surface samples of the shape metrics are seeded,
/// so the figures are reproducible.
pub fn check_networks(models: &LoadedModels, set: &CheckSet, config: &NetworkCheckConfig, on_frame: &dyn Fn()) -> Result<CheckFigures, PipelineError> {
    let (msos, nocs) = (&models.networks.msos, &models.networks.nocs);
    let missing = |what: &str| PipelineError::Check(format!("the model check needs {what}, which is not loaded"));
    let refine = models.networks.refine.as_ref().ok_or_else(|| missing("refine.onnx"))?;
    let detector = models.detector.as_ref().ok_or_else(|| missing("the detector"))?;
    let sample_config = SampleConfig { crop: CropConfig::new(msos.crop_size()), voxel_size: msos.voxel_size(), min_pixels: 150, voxel_frame: msos.voxel_frame(), mask_noise: None };
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };

    let mut figures = CheckFigures { frames: set.frames.len(), ..CheckFigures::default() };
    let mut detector_tally = DetectorTally::new(detector);
    let mut tally = NetworkTally::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let metrics_config = ShapeMetricsConfig::default();
    for id in &set.frames {
        let frame = read_frame(&set.spec, id, &options).map_err(check_error(format!("reading frame {id}")))?;
        detector_tally.add(&frame)?;

        let mut instances = Vec::new();
        for instance in &frame.instances {
            let mesh = read_model_mesh(&set.spec, instance).map_err(check_error(format!("frame {id}: reading a GT mesh")))?;
            let Ok(sample) = instance_sample(&frame, instance, &mesh, &sample_config)? else { continue };
            let gt = instance.gt.as_ref().ok_or_else(|| PipelineError::Check(format!("frame {id}: instance {} has no ground truth", instance.instance_id)))?;
            let pose = gt.camera_from_object().map_err(check_error(format!("frame {id}: the GT pose of instance {}", instance.instance_id)))?;
            let gt_in_view = mesh_in_view(&mesh, &pose).map_err(check_error(format!("frame {id}: the GT mesh of instance {}", instance.instance_id)))?;
            // The NOCS and refinement networks' own crops, from the same window, when they
            // take another size than the MSOS network (the NOCS one with its GT map).
            let mask = (nocs.crop_size() != msos.crop_size() || refine.crop_size() != msos.crop_size()).then(|| instance_mask(&frame, instance.instance_id));
            let own_crop = |size: usize| -> Result<Option<Crop>, PipelineError> {
                let Some(mask) = mask.as_ref().filter(|_| size != msos.crop_size()) else { return Ok(None) };
                let crop = crop_detection(frame.color.as_raw(), mask, frame.color.width(), frame.color.height(), &sample.bbox, &CropConfig::new(size));
                crop.map(Some).ok_or_else(|| PipelineError::Check(format!("frame {id}: cannot cut the {size} px crop of instance {}", instance.instance_id)))
            };
            let refine_input = own_crop(refine.crop_size())?.map(|c| c.input);
            let nocs_sample = match own_crop(nocs.crop_size())? {
                None => None,
                Some(crop) => {
                    let coord = frame.coord.as_ref().ok_or_else(|| PipelineError::Check(format!("frame {id} was read without its coord map")))?;
                    let (gt, valid) = nocs_target(coord, &frame.mask, instance.instance_id, &crop.window);
                    Some((crop, gt, valid))
                }
            };
            instances.push(CheckedInstance { category: instance.category, sample, gt_in_view, refine_input, nocs_sample });
        }
        if !instances.is_empty() {
            let crops: Vec<CropInput<'_>> = instances.iter().map(|i| input_of(i.category, &i.sample)).collect();
            let nocs_crops: Vec<CropInput<'_>> = instances
                .iter()
                .map(|i| match &i.nocs_sample {
                    Some((crop, ..)) => CropInput { input: &crop.input, category: i.category, focal_px: f64::from(i.sample.focal_px), window_side_px: crop.window.side_px },
                    None => input_of(i.category, &i.sample),
                })
                .collect();
            let outputs = if config.mirror_tta { mirror_averaged(&crops, msos.crop_size(), msos.voxel_size(), |c| msos.predict(c))? } else { msos.predict(&crops)? };
            let nocs_out = nocs.predict(&nocs_crops)?;
            let size = ImageSize::new(frame.color.width(), frame.color.height());
            for ((checked, out), nocs_pred) in instances.iter().zip(&outputs).zip(&nocs_out) {
                let sample = &checked.sample;
                let (tau, f) = (f64::from(sample.tau), f64::from(sample.focal_px));
                let z = depth_from_z_noce(out.z_noce, tau, f);
                let r = radius_from_r_norm(out.r_norm, z);
                tally.z_err.push(relative_error(z, f64::from(sample.depth_m)));
                tally.r_err.push(relative_error(r, f64::from(sample.radius_m)));
                if let Some(iou) = voxel_iou(&out.voxel_logits, &sample.voxels) {
                    tally.vox.push(iou);
                }
                // The shape stage as `msos predict` runs it: cubify, then refine with the
                // predicted r_norm's crop projection.
                match mesh_from_voxel_logits(&out.voxel_logits, msos.voxel_size(), &ShapeConfig::default()) {
                    Err(_) => tally.empty_shapes += 1,
                    Ok(mut shape) => {
                        // A ray-frame mesh in camera axes, as `msos predict` turns it.
                        msos.voxel_frame()
                            .turn_to_view(&mut shape.mesh_in_view, &sample.window.center_px, &frame.intrinsics)
                            .map_err(check_error(format!("frame {id}: turning a mesh into camera axes")))?;
                        let projection = CropProjection::new(&sample.window, &frame.intrinsics, out.r_norm)
                            .ok_or_else(|| PipelineError::Check(format!("frame {id}: no crop projection for r_norm {}", out.r_norm)))?;
                        let mesh = refine.refine(checked.refine_input.as_deref().unwrap_or(&sample.input), &shape.mesh_in_view, &projection)?;
                        if let Ok(lifted) = lift_mesh(&mesh, &sample.bbox, &frame.intrinsics, size, z, r, &LiftConfig::default()) {
                            tally.lifted_r_err.push(relative_error(lifted.radius_m(), f64::from(sample.radius_m)));
                        }
                        let metrics = |m: &crate::geometry::TriMesh, rng: &mut rand_chacha::ChaCha8Rng| {
                            shape_metrics(m, &checked.gt_in_view, &metrics_config, rng).map_err(check_error(format!("frame {id}: shape metrics")))
                        };
                        tally.cubified.push(metrics(&shape.mesh_in_view, &mut rng)?);
                        tally.refined.push(metrics(&mesh, &mut rng)?);
                    }
                }
                let (gt, valid) = match &checked.nocs_sample {
                    Some((_, gt, valid)) => (gt, valid),
                    None => (&sample.nocs, &sample.nocs_valid),
                };
                let gt: Vec<f32> = gt.iter().map(|&v| f32::from(v) / 255.0).collect();
                let valid: Vec<bool> = valid.iter().map(|&v| v != 0).collect();
                if let Some(e) = nocs_error(nocs_pred, &gt, &valid, checked.category.is_symmetric()) {
                    tally.noc.push(e);
                }
            }
        }
        on_frame();
    }
    detector_tally.finish(&mut figures);
    figures.depth_rel_error = spread(&tally.z_err);
    figures.radius_rel_error = spread(&tally.r_err);
    figures.lifted_radius_rel_error = spread(&tally.lifted_r_err);
    figures.voxel_iou_mean = mean_or_nan(&tally.vox);
    let chamfers = |m: &[ShapeMetrics]| m.iter().map(|m| m.chamfer).collect::<Vec<_>>();
    let normals = |m: &[ShapeMetrics]| m.iter().map(|m| m.normal_consistency).collect::<Vec<_>>();
    figures.chamfer_cubified_mean = mean_or_nan(&chamfers(&tally.cubified));
    figures.chamfer_refined_mean = mean_or_nan(&chamfers(&tally.refined));
    figures.normal_consistency_cubified_mean = mean_or_nan(&normals(&tally.cubified));
    figures.normal_consistency_refined_mean = mean_or_nan(&normals(&tally.refined));
    figures.shape_instances = tally.refined.len();
    figures.empty_shapes = tally.empty_shapes;
    figures.nocs_error_mean = mean_or_nan(&tally.noc);
    figures.evaluated_instances = tally.z_err.len();
    Ok(figures)
}

/// A sample's crop as the networks take it.
fn input_of(category: Category, s: &InstanceSample) -> CropInput<'_> {
    CropInput { input: &s.input, category, focal_px: f64::from(s.focal_px), window_side_px: s.window.side_px }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_check_set_names_what_it_cannot_use() {
        let dir = tempfile::tempdir().unwrap();
        let err = CheckSet::open(dir.path(), "val", None, None).unwrap_err().to_string();
        assert!(err.contains(&dir.path().display().to_string()) && err.contains("give --layout"), "{err}");

        let data = dir.path().join("data");
        let config = crate::synth::generate::SynthConfig::new(1, 2, 3, "val", crate::geometry::Intrinsics::real275());
        crate::synth::generate::generate(&config, &data, &|| {}).unwrap();
        let set = CheckSet::open(&data, "val", None, None).unwrap();
        assert_eq!(set.frames.len(), 2);
        assert_eq!(CheckSet::open(&data, "val", None, Some(1)).unwrap().frames, set.frames[..1]);
        let err = CheckSet::open(&data, "val", None, Some(0)).unwrap_err().to_string();
        assert!(err.starts_with("no frames in") && err.contains("val"), "{err}");
    }

    #[test]
    fn unmeasured_means_are_nan_and_errors_keep_their_sources() {
        assert!(mean_or_nan(&[]).is_nan());
        assert_eq!(mean_or_nan(&[1.0, 2.0]), 1.5);
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let err = check_error::<crate::io::IoError>("a negative photo")(crate::io::IoError::Read { path: "a.png".into(), source: io });
        assert_eq!(err.to_string(), "a negative photo: cannot read a.png: gone");
    }
}
