//! `msos check-models`: the accuracy of the shipped networks on a validation set, through the
//! same wrappers and crop code `msos predict` uses (the figures in `models/README.md`).

use std::path::PathBuf;

use anyhow::{bail, Context};

use super::progress::progress_bar;
use crate::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
use crate::dataset::layout::{list_frames, DatasetSpec};
use crate::dataset::writer::read_obj_model;
use crate::eval::networks::{mask_iou, nocs_error, relative_error, spread, voxel_iou, Spread};
use crate::io::atomic::write_atomic;
use crate::pipeline::batch::instance_mask;
use crate::pipeline::crop::CropConfig;
use crate::pipeline::detector::DetectorConfig;
use crate::pipeline::predict::lift::{lift_mesh, LiftConfig};
use crate::pipeline::predict::shape::{mesh_from_voxel_logits, ShapeConfig};
use crate::pipeline::refine::CropProjection;
use crate::geometry::shape::{shape_metrics, ShapeMetricsConfig};
use rand::SeedableRng;
use crate::pipeline::models::default_models_dir;
use crate::pipeline::predict::{LoadedModels, ModelsRequest};
use crate::pipeline::runtime::RuntimeConfig;
use crate::pipeline::targets::{depth_from_z_noce, mesh_in_view, radius_from_r_norm};
use crate::pipeline::training::{instance_sample, SampleConfig};

/// Measure the networks' accuracy on a data set made by `msos synth` (use a seed not used for
/// training): detector mask IoU and recall, depth Z and radius R relative errors, voxel IoU,
/// symmetry-aware NOCS error, and the mesh's chamfer distance and normal consistency to the GT
/// mesh (Mesh R-CNN's metrics, in the normalised view frame: unit = the object's box diagonal)
/// before and after the graph-conv refinement. Prints a table and optionally writes JSON.
///
/// Example:
///   msos check-models data/synth_val --split val --json val_metrics.json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct CheckModelsArgs {
    /// The data set root (the --out folder of `msos synth`).
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    #[arg(long, default_value = "val")]
    pub split: String,
    /// Folder with msos.onnx, nocs.onnx, refine.onnx and detector.onnx (default: the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// ONNX Runtime library file or folder.
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
    /// Use at most this many frames.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Write the figures as JSON here.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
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
}

pub fn run(args: CheckModelsArgs) -> anyhow::Result<super::ExitCode> {
    let dir = args.models.clone().unwrap_or_else(default_models_dir);
    let runtime = RuntimeConfig { library_path: args.ort_lib.clone(), threads: None };
    // The networks (crop sizes and voxel grids checked against each other), refine and detector.
    let models = LoadedModels::load(&ModelsRequest { runtime: &runtime, dir: &dir, refine: true, detector: true })?;
    let (msos, nocs) = (&models.networks.msos, &models.networks.nocs);
    let refine = models.networks.refine.as_ref().context("refine.onnx is not loaded")?;
    let detector = models.detector.as_ref().context("detector.onnx is not loaded")?;
    let spec = DatasetSpec::synth(&args.dataset, &args.split).with_context(|| format!("data set {}", args.dataset.display()))?;
    let mut frames = list_frames(&spec)?;
    if let Some(limit) = args.limit {
        frames.truncate(limit);
    }
    if frames.is_empty() {
        bail!("no frames in {}", spec.split_dir.display());
    }
    let config = SampleConfig { crop: CropConfig::new(msos.crop_size()), voxel_size: msos.voxel_size(), min_pixels: 150 };
    let options = ReadOptions { coord: true, depth: DepthChoice::Skip, gt: GtChoice::Required };

    let mut figures = Figures { frames: frames.len(), ..Figures::default() };
    let (mut found, mut found_large, mut true_dets, mut best_ious) = (0usize, 0usize, 0usize, Vec::new());
    let (mut z_err, mut r_err, mut vox, mut noc) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut cubified, mut refined, mut lifted_r_err) = (Vec::new(), Vec::new(), Vec::new());
    // Seeded surface sampling, so the figures are reproducible.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let metrics_config = ShapeMetricsConfig::default();
    let progress = progress_bar(frames.len() as u64, "frames");
    for id in &frames {
        let frame = read_frame(&spec, id, &options)?;
        let (w, h) = (frame.color.width(), frame.color.height());
        let detections = detector.detect(frame.color.as_raw(), w, h, &DetectorConfig::default())?;
        figures.detections += detections.len();
        let gt_masks: Vec<Vec<bool>> = frame.instances.iter().map(|i| instance_mask(&frame, i.instance_id)).collect();
        for (instance, gt_mask) in frame.instances.iter().zip(&gt_masks) {
            figures.gt_instances += 1;
            let best = detections
                .iter()
                .filter(|d| d.category == instance.category)
                .filter_map(|d| mask_iou(&d.mask, gt_mask))
                .fold(0.0, f64::max);
            best_ious.push(best);
            found += usize::from(best >= 0.5);
            if instance.pixel_count >= LARGE_PX {
                figures.large_gt_instances += 1;
                found_large += usize::from(best >= 0.5);
            }
        }
        for d in &detections {
            let hit = frame.instances.iter().zip(&gt_masks).any(|(i, m)| i.category == d.category && mask_iou(&d.mask, m).is_some_and(|iou| iou >= 0.5));
            true_dets += usize::from(hit);
        }

        let mut samples = Vec::new();
        for instance in &frame.instances {
            let mesh = read_obj_model(&args.dataset, &args.split, &instance.model).context("reading a GT mesh")?;
            if let Ok(sample) = instance_sample(&frame, instance, &mesh, &config)? {
                let pose = instance.gt.as_ref().context("GT required")?.camera_from_object()?;
                let gt_in_view = mesh_in_view(&mesh, &pose)?;
                samples.push((instance.category, sample, gt_in_view));
            }
        }
        if !samples.is_empty() {
            let crops: Vec<&[f32]> = samples.iter().map(|(_, s, _)| s.input.as_slice()).collect();
            let categories: Vec<_> = samples.iter().map(|(c, _, _)| *c).collect();
            let outputs = msos.predict(&crops)?;
            let nocs_out = nocs.predict(&crops, &categories)?;
            for (((category, sample, gt_in_view), out), nocs_pred) in samples.iter().zip(&outputs).zip(&nocs_out) {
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
                    Ok(shape) => {
                        let projection = CropProjection::new(&sample.window, &frame.intrinsics, out.r_norm).context("crop projection")?;
                        let mesh = refine.refine(&sample.input, &shape.mesh_in_view, &projection)?;
                        let size = crate::geometry::ImageSize::new(frame.color.width(), frame.color.height());
                        let r = radius_from_r_norm(out.r_norm, z);
                        if let Ok(lifted) = lift_mesh(&mesh, &sample.bbox, &frame.intrinsics, size, z, r, &LiftConfig::default()) {
                            lifted_r_err.push(relative_error(lifted.radius_m(), f64::from(sample.radius_m)));
                        }
                        cubified.push(shape_metrics(&shape.mesh_in_view, gt_in_view, &metrics_config, &mut rng)?);
                        refined.push(shape_metrics(&mesh, gt_in_view, &metrics_config, &mut rng)?);
                    }
                }
                let gt: Vec<f32> = sample.nocs.iter().map(|&v| f32::from(v) / 255.0).collect();
                let valid: Vec<bool> = sample.nocs_valid.iter().map(|&v| v != 0).collect();
                if let Some(e) = nocs_error(nocs_pred, &gt, &valid, category.is_symmetric()) {
                    noc.push(e);
                }
            }
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    figures.detector_recall_at_iou50 = found as f64 / figures.gt_instances.max(1) as f64;
    figures.detector_recall_at_iou50_large = found_large as f64 / figures.large_gt_instances.max(1) as f64;
    figures.detector_precision_at_iou50 = true_dets as f64 / figures.detections.max(1) as f64;
    figures.detector_mean_best_mask_iou = mean(&best_ious);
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
    println!("| metric | value |\n|---|---|");
    println!("| frames / GT instances / detections | {} / {} / {} |", figures.frames, figures.gt_instances, figures.detections);
    println!("| detector recall at mask IoU 0.5 | {:.3} |", figures.detector_recall_at_iou50);
    println!(
        "| detector recall at mask IoU 0.5, GT ≥ {LARGE_PX} px ({} instances) | {:.3} |",
        figures.large_gt_instances, figures.detector_recall_at_iou50_large
    );
    println!("| detector precision at mask IoU 0.5 | {:.3} |", figures.detector_precision_at_iou50);
    println!("| detector mean best mask IoU per GT | {:.3} |", figures.detector_mean_best_mask_iou);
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
    if let Some(path) = &args.json {
        write_atomic(path, serde_json::to_string_pretty(&figures)?.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(super::ExitCode::Success)
}
