//! `msos detect`: the shipped (or a given) detector over images, written as a COCO results file.

use std::path::PathBuf;

use anyhow::{bail, Context};

use super::predict::CategoryIdsArg;
use super::progress::progress_bar;
use crate::io::atomic::write_atomic;
use crate::pipeline::detect::{coco_results, detect_images};
use crate::pipeline::detector::DetectorConfig;
use crate::pipeline::models::default_models_dir;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::runtime::{Device, Runtime, RuntimeConfig};

/// Find the bottles, bowls, cameras, cans, laptops and mugs in images (COCO results)
///
/// Runs the detector (detector.onnx of --models) on each IMAGE (PNG or JPEG, any size) and
/// writes every detection to one COCO results file, the format Detectron2 writes. The default
/// detector/2 model letterboxes the image (never stretched); the first detector, detector/1
/// (models/detector1/), resizes it to its 320x240 working size.
///
///   [{"image_id": "photo.jpg", "category_id": 6, "bbox": [x, y, w, h], "score": 0.87,
///     "segmentation": {"size": [h, w], "counts": "<compressed RLE>"}, "area": 5210}]
///
///   image_id     the image's file name (so two images of one name cannot share a file)
///   category_id  NOCS class ids (1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug), or with
///                --category-ids coco COCO's (44 bottle, 47 cup, 51 bowl, 73 laptop; COCO has no
///                camera or can class, so those detections are left out and counted)
///   bbox         COCO's [x, y, w, h] of the mask's tight box, origin at the top-left
///                pixel's corner
///   segmentation the mask at the image's full resolution, column-major RLE as pycocotools
///                writes it
///
/// `msos predict IMAGE --detections results.json` reads the file back (it picks IMAGE's
/// entries by file name), and pycocotools decodes the same masks (both tested).
///
/// Scores: detector/2's centre confidence, detector/1's mean class probability over the mask.
/// Detections under --score-threshold are not written (default: detector/2's
/// `msos.score_threshold`, 0.45 for the shipped model, see models/README.md; detector/1 keeps all). An image that cannot be read or run is reported and left out; the others are
/// still written, and the exit code is then 3.
///
/// Examples:
///   msos detect photo.jpg --out detections.json
///   msos detect photo.jpg --out detections.json --models models/detector1
///   msos detect shelf/*.jpg --out shelf.json --category-ids coco --score-threshold 0.5
///   msos predict photo.jpg --intrinsics K.json --detections detections.json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct DetectArgs {
    /// Images (PNG or JPEG).
    #[arg(value_name = "IMAGE", required = true)]
    pub images: Vec<PathBuf>,
    /// The COCO results file to write (written whole or not at all).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// What category_id means in the output: `nocs` class ids 1..6 or `coco` ids.
    #[arg(long, value_enum, default_value_t = CategoryIdsArg::Nocs)]
    pub category_ids: CategoryIdsArg,
    /// Keep detections scoring at least this (0..1; default: the model's own threshold).
    #[arg(long, value_name = "SCORE", value_parser = super::parse_score_threshold)]
    pub score_threshold: Option<f32>,
    /// Drop detections whose mask has fewer pixels than this.
    #[arg(long, value_name = "PIXELS", default_value_t = DetectorConfig::default().min_area_px)]
    pub min_area: usize,
    /// Folder with detector.onnx (default: $MSOS_MODELS, ./models, the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// ONNX Runtime library file or folder (default: ORT_DYLIB_PATH, the project's .ort/,
    /// a python3 onnxruntime package).
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
    /// Where the networks run: `cpu` (default) or `cuda` / `cuda:N` (ONNX Runtime's CUDA
    /// execution provider; needs its GPU build, `bash scripts/setup.sh --gpu`, and the NVIDIA
    /// driver with CUDA 12 and cuDNN 9). A device that cannot run them is an error, never a
    /// silent fall-back to the CPU.
    #[arg(long, value_name = "cpu|cuda[:N]", default_value = "cpu")]
    pub device: Device,
}

pub fn run(args: DetectArgs) -> anyhow::Result<super::ExitCode> {
    if args.out.is_dir() {
        bail!("--out {} is a folder; give the results file to write", args.out.display());
    }
    if let Some(clash) = args.images.iter().find(|p| p.canonicalize().ok().is_some_and(|c| args.out.canonicalize().ok() == Some(c))) {
        bail!("--out {} is one of the input images ({})", args.out.display(), clash.display());
    }
    // Names are checked before the models load: a clash fails at once.
    crate::pipeline::detect::image_ids(&args.images)?;
    let runtime = Runtime::global(&RuntimeConfig { library_path: args.ort_lib.clone(), threads: None, device: args.device })?;
    let models_dir = args.models.clone().unwrap_or_else(default_models_dir);
    let detector = DetectorModel::load(runtime, &models_dir.join("detector.onnx"))?;
    let config = DetectorConfig { min_area_px: args.min_area, score_threshold: args.score_threshold, ..DetectorConfig::default() };
    let progress = progress_bar(args.images.len() as u64, "images");
    let results = detect_images(&detector, &args.images, &config, |r| {
        if let Err(reason) = &r.detections {
            progress.suspend(|| eprintln!("failed: {reason}"));
        }
        progress.inc(1);
    })?;
    progress.finish_and_clear();
    let (bytes, left_out) = coco_results(&results, args.category_ids.into());
    write_atomic(&args.out, &bytes).with_context(|| format!("writing {}", args.out.display()))?;
    let failed = results.iter().filter(|r| r.detections.is_err()).count();
    let found: usize = results.iter().filter_map(|r| r.detections.as_ref().ok()).map(Vec::len).sum();
    let threshold = args.score_threshold.unwrap_or_else(|| detector.default_score_threshold());
    println!(
        "{} images: {} detections (score >= {threshold}){}, {failed} failed; wrote {}",
        results.len(),
        found - left_out,
        if left_out > 0 { format!(", {left_out} camera/can detections left out (no COCO class)") } else { String::new() },
        args.out.display()
    );
    Ok(if failed > 0 { super::ExitCode::PartialFailure } else { super::ExitCode::Success })
}
