//! `msos check-models`: its arguments and the tables it prints; the checks themselves are
//! [`crate::pipeline::check`] and [`crate::pipeline::real_photos`].

use anyhow::Context;

use super::batch::LayoutArg;
use super::progress::progress_bar;
use crate::dataset::DatasetKind;
use crate::io::atomic::write_atomic;
use crate::pipeline::check::{check_detector, check_networks, detector_on_real_photos, CheckFigures, CheckSet, NetworkCheckConfig, RealPhotoFigures, RealPhotoSources, LARGE_PX};
use crate::pipeline::models::default_models_dir;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::predict::{DetectorChoice, LoadedModels, ModelsRequest};
use crate::pipeline::real_photos::{check_annotated_photos, AnnotatedCheckConfig, AnnotatedObject};
use crate::pipeline::runtime::{Device, Runtime, RuntimeConfig};
use std::path::PathBuf;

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
    /// models/detector1/detector.onnx, the first detector).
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

pub fn run(args: CheckModelsArgs) -> anyhow::Result<super::ExitCode> {
    let dir = args.models.clone().unwrap_or_else(default_models_dir);
    let runtime = RuntimeConfig { library_path: args.ort_lib.clone(), threads: None, device: args.device };
    let sources = RealPhotoSources { negatives: args.negatives.as_deref(), positives: args.positives.as_deref() };
    if args.detector_only {
        let detector = DetectorModel::load(Runtime::global(&runtime)?, &args.detector.clone().unwrap_or_else(|| dir.join("detector.onnx")))?;
        let set = CheckSet::open(&args.dataset, &args.split, args.layout.map(DatasetKind::from), args.limit)?;
        let progress = progress_bar(set.frames.len() as u64, "frames");
        let mut figures = check_detector(&detector, &set, &|| progress.inc(1))?;
        progress.finish_and_clear();
        print_detector_figures(&figures);
        figures.real_photos = detector_on_real_photos(&detector, &sources)?;
        print_real_photos(figures.real_photos.as_ref());
        return write_json(&args, &figures);
    }
    // The networks (crop sizes and voxel grids checked against each other), refine and detector.
    let models = LoadedModels::load(&ModelsRequest { runtime: &runtime, dir: &dir, refine: true, detector: DetectorChoice::new(true, args.detector.as_deref()) })?;
    let set = CheckSet::open(&args.dataset, &args.split, args.layout.map(DatasetKind::from), args.limit)?;
    let progress = progress_bar(set.frames.len() as u64, "frames");
    let mut figures = check_networks(&models, &set, &NetworkCheckConfig { mirror_tta: args.mirror_tta }, &|| progress.inc(1))?;
    progress.finish_and_clear();
    print_detector_figures(&figures);
    let detector = models.detector.as_ref().context("the detector is not loaded")?;
    figures.real_photos = detector_on_real_photos(detector, &sources)?;
    print_real_photos(figures.real_photos.as_ref());
    if let Some(file) = &args.positives {
        let config = AnnotatedCheckConfig { seed: 0, mirror_tta: args.mirror_tta };
        figures.real_positive_objects = check_annotated_photos(&models, file, &config)?;
    }
    print_network_figures(&figures);
    print_real_positive_objects(&figures.real_positive_objects);
    write_json(&args, &figures)
}

/// `--json`: every figure, written atomically.
fn write_json(args: &CheckModelsArgs, figures: &CheckFigures) -> anyhow::Result<super::ExitCode> {
    if let Some(path) = &args.json {
        write_atomic(path, serde_json::to_string_pretty(figures)?.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(super::ExitCode::Success)
}

/// The rows of the MSOS, refinement and NOCS networks.
fn print_network_figures(figures: &CheckFigures) {
    let show = |s: &Option<crate::eval::networks::Spread>| s.map_or("n/a".to_owned(), |s| format!("median {:.3}, p90 {:.3}", s.median, s.p90));
    let lifted = figures.lifted_radius_rel_error.map_or(0, |s| s.count);
    println!("| depth Z relative error ({} crops) | {} |", figures.evaluated_instances, show(&figures.depth_rel_error));
    println!("| radius R relative error | {} |", show(&figures.radius_rel_error));
    println!("| radius R relative error after the lift's box fit ({lifted} crops) | {} |", show(&figures.lifted_radius_rel_error));
    println!("| voxel IoU (mean) | {:.3} |", figures.voxel_iou_mean);
    println!(
        "| chamfer ×10³, cubified → refined ({} meshes, {} empty) | {:.3} → {:.3} |",
        figures.shape_instances,
        figures.empty_shapes,
        1e3 * figures.chamfer_cubified_mean,
        1e3 * figures.chamfer_refined_mean
    );
    println!(
        "| normal consistency, cubified → refined | {:.3} → {:.3} |",
        figures.normal_consistency_cubified_mean, figures.normal_consistency_refined_mean
    );
    println!("| NOCS error, symmetry-aware (mean) | {:.4} |", figures.nocs_error_mean);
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
fn print_detector_figures(figures: &CheckFigures) {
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

fn print_calibration(figures: &CheckFigures) {
    let bins: Vec<String> = figures
        .detector_calibration
        .iter()
        .filter(|b| b.detections > 0)
        .map(|b| format!("{:.2}–{:.2}: {:.2} of {}", b.score_from, b.score_to, b.precision_at_iou50, b.detections))
        .collect();
    println!("| detector precision per score bin (threshold {}) | {} |", figures.detector_score_threshold, bins.join("; "));
}
