//! `msos check-models`: the accuracy of the shipped networks on a validation set, through the
//! same wrappers and crop code `msos predict` uses (the figures in `models/README.md`).

use std::path::PathBuf;

use anyhow::{bail, Context};

use super::progress::progress_bar;
use crate::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
use crate::dataset::layout::{list_frames, DatasetSpec};
use crate::dataset::obj_models::read_model_mesh;
use crate::dataset::DatasetKind;
use super::batch::LayoutArg;
use crate::eval::networks::{nocs_error, relative_error, spread, voxel_iou, Spread};
use crate::io::atomic::write_atomic;
use crate::pipeline::batch::instance_mask;
use crate::pipeline::crop::{crop_detection, Crop, CropConfig};
use crate::pipeline::models::CropInput;
use crate::eval::detection::{match_masks, LabelledMask, MaskMatches};
use crate::io::detections::{read_detections, DetectionOptions};
use crate::io::photo::read_photo;
use crate::pipeline::detector::{Detection, DetectorConfig};
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::models::msos::mirror_averaged;
use crate::pipeline::predict::lift::{lift_mesh, LiftConfig};
use crate::pipeline::predict::shape::{mesh_from_voxel_logits, ShapeConfig};
use crate::pipeline::refine::CropProjection;
use crate::geometry::shape::{shape_metrics, ShapeMetricsConfig};
use rand::SeedableRng;
use crate::pipeline::models::default_models_dir;
use crate::pipeline::real_photos::{check_annotated_photos, AnnotatedCheckConfig, AnnotatedObject};
use crate::pipeline::predict::{DetectorChoice, LoadedModels, ModelsRequest};
use crate::pipeline::runtime::{Device, RuntimeConfig};
use crate::pipeline::targets::{depth_from_z_noce, mesh_in_view, radius_from_r_norm};
use crate::dataset::Category;
use crate::pipeline::training::{instance_sample, nocs_target, InstanceSample, SampleConfig};

/// Measure the networks' accuracy on a data set made by `msos synth` (use a seed not used for
/// training): detector mask IoU and recall, depth Z and radius R relative errors, voxel IoU,
/// symmetry-aware NOCS error, and the mesh's chamfer distance and normal consistency to the GT
/// mesh (Mesh R-CNN's metrics, in the normalised view frame: unit = the object's box diagonal)
/// before and after the graph-conv refinement. Prints a table and optionally writes JSON.
///
/// With --negatives and --positives the detector is also run on real photographs: a folder of
/// photos that show none of the six classes (detections per photo, each one false) and a COCO
/// annotation file of hand-drawn objects (recall at mask IoU 0.5 and the mean best IoU; the
/// images are found by file_name next to the file). Without --detector-only the whole pipeline
/// also runs on the positives' hand-drawn masks: each object's metric size against its category's
/// real range, and its up axis against the view elevation read off the photo (an image entry's
/// "msos_view_elevation_deg": {"<annotation id>": degrees}; 0 = from the side, 90 = from above).
///
/// Examples:
///   msos check-models data/synth_val --split val --json val_metrics.json
///   msos check-models data/synth_val --detector-only \
///       --negatives tests/data/photos/negatives --positives tests/data/photos/positives/annotations.json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct CheckModelsArgs {
    /// The data set root: `msos synth`'s --out folder, or the NOCS data/ folder (CAMERA25:
    /// CAMERA/<split>/, REAL275: Real/<split>/, each with gts/ converted by
    /// scripts/convert_nocs_pkl.py and the release's obj_models/).
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// The data set's layout (default: found from DATASET, as msos batch does).
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,
    #[arg(long, default_value = "val")]
    pub split: String,
    /// Folder with msos.onnx, nocs.onnx, refine.onnx and detector.onnx (default: the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// The detector to check instead of the models folder's detector.onnx (e.g.
    /// models/detector2/detector.onnx).
    #[arg(long, value_name = "FILE")]
    pub detector: Option<PathBuf>,
    /// ONNX Runtime library file or folder.
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
    /// Where the networks run: `cpu` (default) or `cuda` / `cuda:N` (ONNX Runtime's CUDA
    /// execution provider; needs its GPU build, `bash scripts/setup.sh --gpu`, and the NVIDIA
    /// driver with CUDA 12 and cuDNN 9). A device that cannot run them is an error, never a
    /// silent fall-back to the CPU.
    #[arg(long, value_name = "cpu|cuda[:N]", default_value = "cpu")]
    pub device: Device,
    /// Use at most this many frames.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Mirror test-time augmentation: run the MSOS network on each crop and on its mirror image
    /// and average the two answers (voxels mirrored back, depth and radius as geometric means).
    /// Exact for this network, which cannot see where its crop was cut (models/README.md, "Mirror
    /// augmentation"); the MSOS network then runs on twice the crops.
    #[arg(long)]
    pub mirror_tta: bool,
    /// Measure the detector only (no MSOS, NOCS or refinement figures; much faster).
    #[arg(long)]
    pub detector_only: bool,
    /// A folder of real photographs with none of the six classes (JPEG/PNG).
    #[arg(long, value_name = "DIR")]
    pub negatives: Option<PathBuf>,
    /// A COCO annotation file of real photographs' objects (images next to it, by file_name):
    /// the detector's recall on them and, without --detector-only, the pipeline's sizes and up
    /// axes on their masks.
    #[arg(long, value_name = "FILE")]
    pub positives: Option<PathBuf>,
}

/// Visible pixels from which a GT instance counts as large in the recall breakdown.
const LARGE_PX: usize = 1000;

#[derive(Debug, Default, serde::Serialize)]
struct Figures {
    frames: usize,
    gt_instances: usize,
    detections: usize,
    detector_recall_at_iou50: f64,
    /// Recall over the GT instances with at least [`LARGE_PX`] visible pixels.
    detector_recall_at_iou50_large: f64,
    large_gt_instances: usize,
    detector_precision_at_iou50: f64,
    detector_mean_best_mask_iou: f64,
    depth_rel_error: Option<Spread>,
    radius_rel_error: Option<Spread>,
    /// R after the lifting stage fitted the refined mesh's scale to the GT mask's box (with
    /// `z = Z` held), as `msos predict` does: the radius the pipeline actually uses.
    lifted_radius_rel_error: Option<Spread>,
    voxel_iou_mean: f64,
    /// Chamfer (squared, normalised view frame) and normal consistency of the cubified
    /// predicted voxels and of the refined mesh against the GT mesh, means over instances.
    chamfer_cubified_mean: f64,
    chamfer_refined_mean: f64,
    normal_consistency_cubified_mean: f64,
    normal_consistency_refined_mean: f64,
    /// Instances whose predicted voxels gave no mesh (empty prediction).
    empty_shapes: usize,
    nocs_error_mean: f64,
    evaluated_instances: usize,
    /// The detector's score threshold the figures above are at.
    detector_score_threshold: f32,
    /// Detections down to a score of [`CALIBRATION_FLOOR`] in score bins: how many, and the
    /// fraction that match a GT object of their class at mask IoU ≥ 0.5.
    detector_calibration: Vec<CalibrationBin>,
    /// The detector on real photographs (--negatives, --positives).
    real_photos: Option<RealPhotoFigures>,
    /// The pipeline on --positives' hand-drawn masks: metric size against the category's real
    /// range, up axis against the view elevation read off the photo.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    real_positive_objects: Vec<AnnotatedObject>,
}

#[derive(Debug, Default, serde::Serialize)]
struct CalibrationBin {
    score_from: f32,
    score_to: f32,
    detections: usize,
    precision_at_iou50: f64,
}

/// The lowest score the calibration bins look at.
const CALIBRATION_FLOOR: f32 = 0.05;

/// The detector's figures over synthetic frames: recall, precision and mean best IoU at the
/// model's default threshold, and the precision per score bin (detections down to
/// [`CALIBRATION_FLOOR`]).
struct DetectorTally<'a> {
    detector: &'a DetectorModel,
    threshold: f32,
    gt: usize,
    gt_large: usize,
    found: usize,
    found_large: usize,
    detections: usize,
    hits: usize,
    best_ious: Vec<f64>,
    /// (score, hit) of every detection down to the calibration floor.
    scored: Vec<(f32, bool)>,
}

impl<'a> DetectorTally<'a> {
    fn new(detector: &'a DetectorModel) -> Self {
        Self {
            detector,
            threshold: detector.default_score_threshold(),
            gt: 0,
            gt_large: 0,
            found: 0,
            found_large: 0,
            detections: 0,
            hits: 0,
            best_ious: Vec::new(),
            scored: Vec::new(),
        }
    }

    fn add(&mut self, frame: &crate::dataset::Frame) -> anyhow::Result<()> {
        let (w, h) = (frame.color.width(), frame.color.height());
        let config = DetectorConfig { score_threshold: Some(CALIBRATION_FLOOR.min(self.threshold)), ..DetectorConfig::default() };
        let all = self.detector.detect(frame.color.as_raw(), w, h, &config)?;
        let gt_masks: Vec<Vec<bool>> = frame.instances.iter().map(|i| instance_mask(frame, i.instance_id)).collect();
        let all_matches = match_frame(frame, &gt_masks, &all);
        self.scored.extend(all.iter().zip(&all_matches.detection_hits).map(|(d, &hit)| (d.score, hit)));
        let kept: Vec<Detection> = all.into_iter().filter(|d| d.score >= self.threshold).collect();
        let matches = match_frame(frame, &gt_masks, &kept);
        self.detections += kept.len();
        self.hits += matches.detection_hits.iter().filter(|h| **h).count();
        for (instance, &best) in frame.instances.iter().zip(&matches.best_iou) {
            self.gt += 1;
            self.best_ious.push(best);
            self.found += usize::from(best >= 0.5);
            if instance.pixel_count >= LARGE_PX {
                self.gt_large += 1;
                self.found_large += usize::from(best >= 0.5);
            }
        }
        Ok(())
    }

    fn finish(&self, figures: &mut Figures) {
        figures.gt_instances = self.gt;
        figures.large_gt_instances = self.gt_large;
        figures.detections = self.detections;
        figures.detector_recall_at_iou50 = self.found as f64 / self.gt.max(1) as f64;
        figures.detector_recall_at_iou50_large = self.found_large as f64 / self.gt_large.max(1) as f64;
        figures.detector_precision_at_iou50 = self.hits as f64 / self.detections.max(1) as f64;
        figures.detector_mean_best_mask_iou = if self.best_ious.is_empty() { f64::NAN } else { self.best_ious.iter().sum::<f64>() / self.best_ious.len() as f64 };
        figures.detector_score_threshold = self.threshold;
        let edges = [CALIBRATION_FLOOR, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0001];
        figures.detector_calibration = edges
            .windows(2)
            .map(|e| {
                let inside: Vec<bool> = self.scored.iter().filter(|(s, _)| *s >= e[0] && *s < e[1]).map(|(_, hit)| *hit).collect();
                CalibrationBin {
                    score_from: e[0],
                    score_to: e[1].min(1.0),
                    detections: inside.len(),
                    precision_at_iou50: inside.iter().filter(|h| **h).count() as f64 / inside.len().max(1) as f64,
                }
            })
            .collect();
    }
}

#[derive(Debug, Default, serde::Serialize)]
struct RealPhotoFigures {
    negative_photos: usize,
    negative_detections: usize,
    negative_detections_per_photo: f64,
    /// Per negative photo with detections: file name and count.
    negative_photos_with_detections: Vec<(String, usize)>,
    positive_photos: usize,
    positive_objects: usize,
    positive_detections: usize,
    positive_recall_at_iou50: f64,
    positive_precision_at_iou50: f64,
    positive_mean_best_mask_iou: f64,
    /// Per positive object: image, category, best IoU.
    positive_objects_best_iou: Vec<(String, String, f64)>,
}

/// A sample's crop as the networks take it.
fn input_of(category: Category, s: &InstanceSample) -> CropInput<'_> {
    CropInput { input: &s.input, category, focal_px: f64::from(s.focal_px), window_side_px: s.window.side_px }
}

pub fn run(args: CheckModelsArgs) -> anyhow::Result<super::ExitCode> {
    let dir = args.models.clone().unwrap_or_else(default_models_dir);
    let runtime = RuntimeConfig { library_path: args.ort_lib.clone(), threads: None, device: args.device };
    // The networks (crop sizes and voxel grids checked against each other), refine and detector.
    if args.detector_only {
        let runtime = crate::pipeline::runtime::Runtime::global(&runtime)?;
        let detector = DetectorModel::load(runtime, &args.detector.clone().unwrap_or_else(|| dir.join("detector.onnx")))?;
        return check_detector(&args, &detector);
    }
    let models = LoadedModels::load(&ModelsRequest { runtime: &runtime, dir: &dir, refine: true, detector: DetectorChoice::new(true, args.detector.as_deref()) })?;
    let (msos, nocs) = (&models.networks.msos, &models.networks.nocs);
    let refine = models.networks.refine.as_ref().context("refine.onnx is not loaded")?;
    let detector = models.detector.as_ref().context("detector.onnx is not loaded")?;
    let spec = DatasetSpec::open(&args.dataset, &args.split, args.layout.map(DatasetKind::from)).with_context(|| format!("data set {}", args.dataset.display()))?;
    let mut frames = list_frames(&spec)?;
    if let Some(limit) = args.limit {
        frames.truncate(limit);
    }
    if frames.is_empty() {
        bail!("no frames in {}", spec.split_dir.display());
    }
    let config = SampleConfig { crop: CropConfig::new(msos.crop_size()), voxel_size: msos.voxel_size(), min_pixels: 150, voxel_frame: msos.voxel_frame() };
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };

    let mut figures = Figures { frames: frames.len(), ..Figures::default() };
    let mut tally = DetectorTally::new(detector);
    let (mut z_err, mut r_err, mut vox, mut noc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut cubified, mut refined, mut lifted_r_err) = (Vec::new(), Vec::new(), Vec::new());
    // Seeded surface sampling, so the figures are reproducible.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let metrics_config = ShapeMetricsConfig::default();
    let progress = progress_bar(frames.len() as u64, "frames");
    for id in &frames {
        let frame = read_frame(&spec, id, &options)?;
        tally.add(&frame)?;

        let mut samples = Vec::new();
        for instance in &frame.instances {
            let mesh = read_model_mesh(&spec, instance).context("reading a GT mesh")?;
            if let Ok(sample) = instance_sample(&frame, instance, &mesh, &config)? {
                let pose = instance.gt.as_ref().context("GT required")?.camera_from_object()?;
                let gt_in_view = mesh_in_view(&mesh, &pose)?;
                // The NOCS and refinement networks' own crops, from the same window, when they
                // take another size than the MSOS network (the NOCS one with its GT map).
                let mask = (nocs.crop_size() != msos.crop_size() || refine.crop_size() != msos.crop_size()).then(|| instance_mask(&frame, instance.instance_id));
                let own_crop = |size: usize| -> anyhow::Result<Option<Crop>> {
                    let Some(mask) = mask.as_ref().filter(|_| size != msos.crop_size()) else { return Ok(None) };
                    let crop = crop_detection(frame.color.as_raw(), mask, frame.color.width(), frame.color.height(), &sample.bbox, &CropConfig::new(size));
                    crop.map(Some).with_context(|| format!("cutting the {size} px crop of instance {}", instance.instance_id))
                };
                let refine_input = own_crop(refine.crop_size())?.map(|c| c.input);
                let nocs_sample = match own_crop(nocs.crop_size())? {
                    None => None,
                    Some(crop) => {
                        let coord = frame.coord.as_ref().context("the frame was read without its coord map")?;
                        let (gt, valid) = nocs_target(coord, &frame.mask, instance.instance_id, &crop.window);
                        Some((crop, gt, valid))
                    }
                };
                samples.push((instance.category, sample, gt_in_view, refine_input, nocs_sample));
            }
        }
        if !samples.is_empty() {
            let crops: Vec<CropInput<'_>> = samples.iter().map(|(c, s, ..)| input_of(*c, s)).collect();
            let nocs_crops: Vec<CropInput<'_>> = samples
                .iter()
                .map(|(c, s, _, _, own)| match own {
                    Some((crop, ..)) => CropInput { input: &crop.input, category: *c, focal_px: f64::from(s.focal_px), window_side_px: crop.window.side_px },
                    None => input_of(*c, s),
                })
                .collect();
            let outputs = if args.mirror_tta {
                mirror_averaged(&crops, msos.crop_size(), msos.voxel_size(), |c| msos.predict(c))?
            } else {
                msos.predict(&crops)?
            };
            let nocs_out = nocs.predict(&nocs_crops)?;
            for (((category, sample, gt_in_view, refine_input, nocs_sample), out), nocs_pred) in samples.iter().zip(&outputs).zip(&nocs_out) {
                let (tau, f) = (f64::from(sample.tau), f64::from(sample.focal_px));
                let z = depth_from_z_noce(out.z_noce, tau, f);
                z_err.push(relative_error(z, f64::from(sample.depth_m)));
                r_err.push(relative_error(radius_from_r_norm(out.r_norm, z), f64::from(sample.radius_m)));
                if let Some(iou) = voxel_iou(&out.voxel_logits, &sample.voxels) {
                    vox.push(iou);
                }
                // The shape stage as `msos predict` runs it: cubify, then refine with the
                // predicted r_norm's crop projection.
                match mesh_from_voxel_logits(&out.voxel_logits, msos.voxel_size(), &ShapeConfig::default()) {
                    Err(_) => figures.empty_shapes += 1,
                    Ok(mut shape) => {
                        // A ray-frame mesh in camera axes, as `msos predict` turns it.
                        msos.voxel_frame().turn_to_view(&mut shape.mesh_in_view, &sample.window.center_px, &frame.intrinsics)?;
                        let projection = CropProjection::new(&sample.window, &frame.intrinsics, out.r_norm).context("crop projection")?;
                        let mesh = refine.refine(refine_input.as_deref().unwrap_or(&sample.input), &shape.mesh_in_view, &projection)?;
                        let size = crate::geometry::ImageSize::new(frame.color.width(), frame.color.height());
                        let r = radius_from_r_norm(out.r_norm, z);
                        if let Ok(lifted) = lift_mesh(&mesh, &sample.bbox, &frame.intrinsics, size, z, r, &LiftConfig::default()) {
                            lifted_r_err.push(relative_error(lifted.radius_m(), f64::from(sample.radius_m)));
                        }
                        cubified.push(shape_metrics(&shape.mesh_in_view, gt_in_view, &metrics_config, &mut rng)?);
                        refined.push(shape_metrics(&mesh, gt_in_view, &metrics_config, &mut rng)?);
                    }
                }
                let (gt, valid) = match nocs_sample {
                    Some((_, gt, valid)) => (gt, valid),
                    None => (&sample.nocs, &sample.nocs_valid),
                };
                let gt: Vec<f32> = gt.iter().map(|&v| f32::from(v) / 255.0).collect();
                let valid: Vec<bool> = valid.iter().map(|&v| v != 0).collect();
                if let Some(e) = nocs_error(nocs_pred, &gt, &valid, category.is_symmetric()) {
                    noc.push(e);
                }
            }
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    tally.finish(&mut figures);
    figures.depth_rel_error = spread(&z_err);
    figures.radius_rel_error = spread(&r_err);
    figures.lifted_radius_rel_error = spread(&lifted_r_err);
    figures.voxel_iou_mean = mean(&vox);
    let chamfers = |m: &[crate::geometry::shape::ShapeMetrics]| m.iter().map(|m| m.chamfer).collect::<Vec<_>>();
    let normals = |m: &[crate::geometry::shape::ShapeMetrics]| m.iter().map(|m| m.normal_consistency).collect::<Vec<_>>();
    figures.chamfer_cubified_mean = mean(&chamfers(&cubified));
    figures.chamfer_refined_mean = mean(&chamfers(&refined));
    figures.normal_consistency_cubified_mean = mean(&normals(&cubified));
    figures.normal_consistency_refined_mean = mean(&normals(&refined));
    figures.nocs_error_mean = mean(&noc);
    figures.evaluated_instances = z_err.len();

    let show = |s: &Option<Spread>| s.map_or("n/a".to_owned(), |s| format!("median {:.3}, p90 {:.3}", s.median, s.p90));
    print_detector_figures(&figures);
    figures.real_photos = real_photo_figures(&args, detector)?;
    print_real_photos(figures.real_photos.as_ref());
    if let Some(file) = &args.positives {
        let config = AnnotatedCheckConfig { seed: 0, mirror_tta: args.mirror_tta };
        figures.real_positive_objects = check_annotated_photos(&models, file, &config)?;
    }
    println!("| depth Z relative error ({} crops) | {} |", figures.evaluated_instances, show(&figures.depth_rel_error));
    println!("| radius R relative error | {} |", show(&figures.radius_rel_error));
    println!("| radius R relative error after the lift's box fit ({} crops) | {} |", lifted_r_err.len(), show(&figures.lifted_radius_rel_error));
    println!("| voxel IoU (mean) | {:.3} |", figures.voxel_iou_mean);
    println!(
        "| chamfer ×10³, cubified → refined ({} meshes, {} empty) | {:.3} → {:.3} |",
        cubified.len(),
        figures.empty_shapes,
        1e3 * figures.chamfer_cubified_mean,
        1e3 * figures.chamfer_refined_mean
    );
    println!(
        "| normal consistency, cubified → refined | {:.3} → {:.3} |",
        figures.normal_consistency_cubified_mean, figures.normal_consistency_refined_mean
    );
    println!("| NOCS error, symmetry-aware (mean) | {:.4} |", figures.nocs_error_mean);
    print_real_positive_objects(&figures.real_positive_objects);
    if let Some(path) = &args.json {
        write_atomic(path, serde_json::to_string_pretty(&figures)?.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(super::ExitCode::Success)
}

/// GT masks of a frame against its detections.
fn match_frame(frame: &crate::dataset::Frame, gt_masks: &[Vec<bool>], detections: &[Detection]) -> MaskMatches {
    let gt: Vec<LabelledMask> = frame.instances.iter().zip(gt_masks).map(|(i, m)| LabelledMask { category: i.category, mask: m }).collect();
    let dets: Vec<LabelledMask> = detections.iter().map(|d| LabelledMask { category: d.category, mask: &d.mask }).collect();
    match_masks(&dets, &gt, 0.5)
}

/// `--detector-only`: the detector's figures on the synthetic frames and the real photographs.
fn check_detector(args: &CheckModelsArgs, detector: &DetectorModel) -> anyhow::Result<super::ExitCode> {
    let spec = DatasetSpec::open(&args.dataset, &args.split, args.layout.map(DatasetKind::from)).with_context(|| format!("data set {}", args.dataset.display()))?;
    let mut frames = list_frames(&spec)?;
    if let Some(limit) = args.limit {
        frames.truncate(limit);
    }
    if frames.is_empty() {
        bail!("no frames in {}", spec.split_dir.display());
    }
    let options = ReadOptions { coord: false, depth: DepthChoice::Skip, gt: GtChoice::Required };
    let mut figures = Figures { frames: frames.len(), ..Figures::default() };
    let mut tally = DetectorTally::new(detector);
    let progress = progress_bar(frames.len() as u64, "frames");
    for id in &frames {
        let frame = read_frame(&spec, id, &options)?;
        tally.add(&frame)?;
        progress.inc(1);
    }
    progress.finish_and_clear();
    tally.finish(&mut figures);
    print_detector_figures(&figures);
    figures.real_photos = real_photo_figures(args, detector)?;
    print_real_photos(figures.real_photos.as_ref());
    if let Some(path) = &args.json {
        write_atomic(path, serde_json::to_string_pretty(&figures)?.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(super::ExitCode::Success)
}

/// The detector on `--negatives` and `--positives` (None when neither is given).
fn real_photo_figures(args: &CheckModelsArgs, detector: &DetectorModel) -> anyhow::Result<Option<RealPhotoFigures>> {
    if args.negatives.is_none() && args.positives.is_none() {
        return Ok(None);
    }
    let mut fig = RealPhotoFigures::default();
    if let Some(dir) = &args.negatives {
        let mut photos: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("reading --negatives {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| matches!(x.to_string_lossy().to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png")))
            .collect();
        photos.sort();
        if photos.is_empty() {
            bail!("--negatives {}: no JPEG or PNG files", dir.display());
        }
        for path in &photos {
            let photo = read_photo(path)?;
            let n = detector.detect(photo.as_raw(), photo.width(), photo.height(), &DetectorConfig::default())?.len();
            fig.negative_photos += 1;
            fig.negative_detections += n;
            if n > 0 {
                fig.negative_photos_with_detections.push((path.file_name().unwrap_or_default().to_string_lossy().into_owned(), n));
            }
        }
        fig.negative_detections_per_photo = fig.negative_detections as f64 / fig.negative_photos as f64;
    }
    if let Some(file) = &args.positives {
        let text = std::fs::read_to_string(file).with_context(|| format!("reading --positives {}", file.display()))?;
        let value: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("--positives {} is not JSON", file.display()))?;
        let images = value.get("images").and_then(|v| v.as_array()).with_context(|| format!("--positives {}: no `images` list (a COCO annotation file is expected)", file.display()))?;
        let folder = file.parent().unwrap_or(std::path::Path::new("."));
        let (mut found, mut hits, mut ious) = (0usize, 0usize, Vec::new());
        for image in images {
            let name = image.get("file_name").and_then(|v| v.as_str()).with_context(|| format!("--positives {}: an image without file_name", file.display()))?;
            let path = folder.join(name);
            let photo = read_photo(&path)?;
            let (w, h) = photo.dimensions();
            let options = DetectionOptions { image_file_name: Some(name.to_owned()), ..DetectionOptions::default() };
            let gt = read_detections(file, w, h, &options).with_context(|| format!("annotations of {name}"))?;
            let detections = detector.detect(photo.as_raw(), w, h, &DetectorConfig::default())?;
            let gt_masks: Vec<LabelledMask> = gt.detections.iter().map(|g| LabelledMask { category: g.category, mask: &g.mask }).collect();
            let dets: Vec<LabelledMask> = detections.iter().map(|d| LabelledMask { category: d.category, mask: &d.mask }).collect();
            let m = match_masks(&dets, &gt_masks, 0.5);
            fig.positive_photos += 1;
            fig.positive_objects += gt_masks.len();
            fig.positive_detections += detections.len();
            found += m.found(0.5);
            hits += m.detection_hits.iter().filter(|h| **h).count();
            for (g, &best) in gt.detections.iter().zip(&m.best_iou) {
                ious.push(best);
                fig.positive_objects_best_iou.push((name.to_owned(), g.category.name().to_owned(), best));
            }
        }
        fig.positive_recall_at_iou50 = found as f64 / fig.positive_objects.max(1) as f64;
        fig.positive_precision_at_iou50 = hits as f64 / fig.positive_detections.max(1) as f64;
        fig.positive_mean_best_mask_iou = if ious.is_empty() { f64::NAN } else { ious.iter().sum::<f64>() / ious.len() as f64 };
    }
    Ok(Some(fig))
}

fn print_real_photos(fig: Option<&RealPhotoFigures>) {
    let Some(fig) = fig else { return };
    if fig.negative_photos > 0 {
        println!(
            "| real negatives: detections per photo ({} photos, {} detections) | {:.3} |",
            fig.negative_photos, fig.negative_detections, fig.negative_detections_per_photo
        );
    }
    if fig.positive_photos > 0 {
        println!(
            "| real positives: recall / precision at mask IoU 0.5 ({} objects in {} photos, {} detections) | {:.3} / {:.3} |",
            fig.positive_objects, fig.positive_photos, fig.positive_detections, fig.positive_recall_at_iou50, fig.positive_precision_at_iou50
        );
        println!("| real positives: mean best mask IoU | {:.3} |", fig.positive_mean_best_mask_iou);
    }
}

/// The pipeline on the hand-drawn real objects: one table row per object.
fn print_real_positive_objects(objects: &[AnnotatedObject]) {
    if objects.is_empty() {
        return;
    }
    let in_range = objects.iter().filter(|o| o.in_range == Some(true)).count();
    let judged: Vec<f64> = objects.iter().filter_map(|o| o.upright.map(|u| u.angle_to_up_deg)).collect();
    println!(
        "\nReal photographs, hand-drawn masks (RGB; intrinsics from EXIF or the guess): {in_range} of {} sizes in the category's real range, {} of {} up axes within 20° of the up read off the photo\n",
        objects.len(),
        judged.iter().filter(|a| **a <= 20.0).count(),
        judged.len()
    );
    println!("| photo | class | status | measure | predicted | real range | view elevation: read / predicted | angle to up | roll |\n|---|---|---|---|---|---|---|---|---|");
    for o in objects {
        let mm = |m: f64| format!("{:.0} mm", m * 1e3);
        let (read, predicted, angle, roll) = match (o.view_elevation_deg, o.upright) {
            (Some(e), Some(u)) => (format!("{e:.0}°"), format!("{:.0}°", u.elevation_deg), format!("{:.1}°", u.angle_to_up_deg), format!("{:+.1}°", u.roll_deg)),
            (Some(e), None) => (format!("{e:.0}°"), "n/a".to_owned(), "n/a".to_owned(), "n/a".to_owned()),
            _ => ("n/a".to_owned(), "n/a".to_owned(), "n/a".to_owned(), "n/a".to_owned()),
        };
        println!(
            "| {} | {} | {} | {} | {} | {}–{} | {read} / {predicted} | {angle} | {roll} |",
            o.file_name,
            o.category,
            o.status,
            o.measure,
            o.measure_m.map_or("n/a".to_owned(), mm),
            mm(o.range_m[0]),
            mm(o.range_m[1]),
        );
    }
}

/// The table's head and the detector's rows (both check-models paths print them).
fn print_detector_figures(figures: &Figures) {
    println!("| metric | value |\n|---|---|");
    println!("| frames / GT instances / detections | {} / {} / {} |", figures.frames, figures.gt_instances, figures.detections);
    println!("| detector recall at mask IoU 0.5 | {:.3} |", figures.detector_recall_at_iou50);
    println!(
        "| detector recall at mask IoU 0.5, GT ≥ {LARGE_PX} px ({} instances) | {:.3} |",
        figures.large_gt_instances, figures.detector_recall_at_iou50_large
    );
    println!("| detector precision at mask IoU 0.5 | {:.3} |", figures.detector_precision_at_iou50);
    println!("| detector mean best mask IoU per GT | {:.3} |", figures.detector_mean_best_mask_iou);
    print_calibration(figures);
}

fn print_calibration(figures: &Figures) {
    let bins: Vec<String> = figures
        .detector_calibration
        .iter()
        .filter(|b| b.detections > 0)
        .map(|b| format!("{:.2}–{:.2}: {:.2} of {}", b.score_from, b.score_to, b.precision_at_iou50, b.detections))
        .collect();
    println!("| detector precision per score bin (threshold {}) | {} |", figures.detector_score_threshold, bins.join("; "));
}
