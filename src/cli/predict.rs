//! `msos predict`: one image → per-object metric mesh, pose and size, written as JSON, `.glb`,
//! a depth PNG and an overlay PNG. Every input is read and checked before a model is loaded, so
//! a bad file fails fast and names itself.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};

use super::ExitCode;
use crate::dataset::Category;
use crate::geometry::{ImageSize, Intrinsics};
use crate::io::atomic::write_all_atomic;
use crate::io::detections::{read_detections_json, read_sparse_depth_json, CategoryLabel, DetectionInput, SparseDepthPoint};
use crate::io::intrinsics::resolve_intrinsics;
use crate::io::photo::read_photo;
use crate::pipeline::crop::PixelBox;
use crate::pipeline::detector::{Detection, DetectorConfig};
use crate::pipeline::models::default_models_dir;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::predict::outputs::{output_files, OutputNames, RunInfo};
use crate::pipeline::predict::rgbod::{assign_depth_points, DepthPoint};
use crate::pipeline::predict::{predict_image, ImagePrediction, Networks, ObjectStatus, PredictConfig, RgbOdOutcome, ShippedNetworks};
use crate::pipeline::runtime::{Runtime, RuntimeConfig};

/// Estimate the metric mesh, 6D pose and size of every object in one RGB image.
///
/// For every bottle, bowl, camera, can, laptop and mug (the MSOS method, RA-L 2021): from RGB
/// alone, or with one depth reading per object (RGB-OD, --sparse-depth).
///
/// Per detection: a square crop around its box → the MSOS network (voxels → mesh, depth Z,
/// radius R) → the mesh placed at depth Z on the box-centre ray and fitted to the 2D box →
/// its rendered depth → the NOCS network → RANSAC + Umeyama between the NOCS points and the
/// rendered depth on the mask → pose and size. RGB-OD shifts Z by (observed − rendered depth)
/// at the point, scales R with it, and solves again.
///
/// Outputs in --out DIR, named after IMAGE's file stem (e.g. `color` for color.png):
///   STEM.json         per object: class, score, box, mask area, status ok/failed with the
///                     failed stage and reason, camera_from_object {rotation, translation_m,
///                     scale_m}, size_m, the NOCS-style RT and scales, Z, R, RGB-OD applied or
///                     not (and why), timings per stage. Schema: src/io/prediction.rs
///   STEM_obj<i>.glb   the metric mesh of object i in the camera frame (OpenCV axes in the
///                     file; a root node turns them so glTF viewers show the camera's view)
///   STEM_scene.glb    all objects that got a pose
///   STEM_depth.png    their rendered depth, uint16 millimetres, 0 = no object
///   STEM_overlay.png  masks tinted by class, projected 3D boxes, object axes (x red, y green,
///                     z blue), a class-colour square at each box (bottle blue, bowl orange,
///                     camera green, can red, laptop purple, mug pink; failed: grey 2D box)
/// The files are written all together or not at all. A failed object is reported as failed,
/// never given a made-up pose.
///
/// Detections (--detections FILE), mask paths relative to FILE:
///   {"detections": [{"category": "mug", "score": 0.9,
///                    "bbox": [x_min, y_min, x_max, y_max], "mask": "mug_mask.png"}]}
///   category  bottle | bowl | camera | can | laptop | mug (or COCO's "cup"), or 1..6
///   score     optional, default 1
///   bbox      inclusive pixel columns and rows (pixel centres at integers)
///   mask      PNG of the image's size, channel 0 non-zero = the object
/// Without --detections the shipped detector (detector.onnx) finds the objects.
///
/// Sparse depth (--sparse-depth FILE), at most one point per object:
///   {"points": [{"u": 312, "v": 355, "depth_m": 1.31}]}
/// u, v in pixels, depth_m the camera-frame z in metres. Each point goes to the detection
/// whose mask holds its pixel; a point outside the image, in no mask or in two is an error.
/// Objects without a point keep the RGB result.
///
/// Exit codes: 0 every object ok, 3 some objects failed (see STEM.json), 1 error, 2 usage.
///
/// Example:
///   msos predict examples/scene/color.png --intrinsics examples/scene/K.json \
///       --detections examples/scene/detections.json \
///       --sparse-depth examples/scene/sparse_depth.json --out out/
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct PredictArgs {
    /// The RGB image (PNG or JPEG).
    #[arg(value_name = "IMAGE")]
    pub image: PathBuf,
    /// Camera intrinsics: a K.json file ({"fx", "fy", "cx", "cy"[, "width", "height"]} or
    /// {"K": 3x3}) or a preset: `camera` (CAMERA25) or `real` (REAL275).
    #[arg(long, value_name = "K.json|camera|real")]
    pub intrinsics: String,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub out: PathBuf,
    /// Folder with msos.onnx, nocs.onnx and detector.onnx (default: $MSOS_MODELS, ./models,
    /// the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// Detections JSON (format above); default: run the shipped detector.
    #[arg(long, value_name = "FILE")]
    pub detections: Option<PathBuf>,
    /// Sparse depth JSON for RGB-OD (format above).
    #[arg(long, value_name = "FILE")]
    pub sparse_depth: Option<PathBuf>,
    /// ONNX Runtime library file or folder (default: ORT_DYLIB_PATH, the project's .ort/,
    /// a python3 onnxruntime package).
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
    /// Seed of the RANSAC draws (same seed, same result).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn ms_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

pub fn run(args: PredictArgs) -> anyhow::Result<ExitCode> {
    let total = Instant::now();
    let photo = read_photo(&args.image).context("reading the image")?;
    let size = ImageSize::new(photo.width(), photo.height());
    let intrinsics = bind_intrinsics(&args.intrinsics, size)?;
    let mut input_files = vec![args.image.clone()];
    if Intrinsics::preset(&args.intrinsics).is_none() {
        input_files.push(PathBuf::from(&args.intrinsics));
    }
    input_files.extend(args.detections.iter().chain(&args.sparse_depth).cloned());
    let file_detections = match &args.detections {
        Some(path) => {
            let (detections, masks) = read_file_detections(path, size)?;
            input_files.extend(masks);
            Some(detections)
        }
        None => None,
    };
    let points = match &args.sparse_depth {
        Some(path) => Some(read_sparse_depth_json(path).context("reading the sparse depth")?),
        None => None,
    };
    // Points are checked against the detections before any model is loaded when both are files.
    let early_points = match (&file_detections, &points) {
        (Some(detections), Some(points)) => Some(assign(points, detections, size, args.sparse_depth.as_deref())?),
        _ => None,
    };
    prepare_out_dir(&args.out)?;
    let stem = args
        .image
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .with_context(|| format!("{} has no file name to name the outputs after", args.image.display()))?;
    // The same check runs on the actual files before writing; this one fails before the models run.
    let names = OutputNames { stem };
    let mut planned = vec![names.json(), names.scene_glb(), names.depth_png(), names.overlay_png()];
    planned.extend((0..file_detections.as_ref().map_or(0, Vec::len)).map(|i| names.object_glb(i)));
    let planned: Vec<(PathBuf, Vec<u8>)> = planned.into_iter().map(|name| (args.out.join(name), Vec::new())).collect();
    check_no_clobber(&planned, &input_files)?;
    let read_ms = ms_since(total);

    let runtime = Runtime::global(&RuntimeConfig { library_path: args.ort_lib.clone(), threads: None })?;
    let models_dir = args.models.clone().unwrap_or_else(default_models_dir);
    let networks = ShippedNetworks::load(runtime, &models_dir)?;
    let start = Instant::now();
    let (detections, detections_source) = match file_detections {
        Some(detections) => (detections, args.detections.as_ref().map(|p| p.display().to_string()).unwrap_or_default()),
        None => {
            let detector = DetectorModel::load(runtime, &models_dir.join("detector.onnx"))?;
            (detector.detect(photo.as_raw(), size.width, size.height, &DetectorConfig::default())?, "detector".to_owned())
        }
    };
    let detect_ms = ms_since(start);
    let depth_points = match (early_points, &points) {
        (Some(assigned), _) => assigned,
        (None, Some(points)) => assign(points, &detections, size, args.sparse_depth.as_deref())?,
        (None, None) => Vec::new(),
    };

    let config = PredictConfig::new(networks.crop_size(), args.seed);
    let prediction = predict_image(&networks, &photo, &intrinsics, &detections, &depth_points, &config)?;

    let info = RunInfo {
        image: args.image.display().to_string(),
        detections: detections_source,
        sparse_depth: args.sparse_depth.as_ref().map(|p| p.display().to_string()),
        seed: args.seed,
        timings_ms: BTreeMap::from([("read_inputs".to_owned(), read_ms), ("detect".to_owned(), detect_ms), ("total".to_owned(), ms_since(total))]),
    };
    let masks: Vec<&[bool]> = detections.iter().map(|d| d.mask.as_slice()).collect();
    let files = output_files(&prediction, &photo, &masks, &names, &args.out, &info, &config.raster)?;
    check_no_clobber(&files, &input_files)?;
    write_all_atomic(&files).context("writing the outputs (none were written)")?;

    print_summary(&args.image, &prediction, &files);
    Ok(if prediction.objects.iter().all(|o| o.is_ok()) { ExitCode::Success } else { ExitCode::PartialFailure })
}

/// The intrinsics of `--intrinsics`, bound to the image size (an error if they name another).
fn bind_intrinsics(spec: &str, size: ImageSize) -> anyhow::Result<Intrinsics> {
    let intrinsics = resolve_intrinsics(spec).context("reading the intrinsics")?;
    if let Some(k) = intrinsics.size() {
        if k != size {
            bail!("--intrinsics {spec} is for {}x{} images, but the image is {}x{}", k.width, k.height, size.width, size.height);
        }
    }
    Ok(intrinsics.with_size(size)?)
}

/// The detections of a file, and the mask files they came from.
fn read_file_detections(path: &Path, size: ImageSize) -> anyhow::Result<(Vec<Detection>, Vec<PathBuf>)> {
    let inputs = read_detections_json(path, size.width, size.height).context("reading the detections")?;
    let masks = inputs.iter().map(|d| d.mask_path.clone()).collect();
    let detections = inputs.into_iter().enumerate().map(|(index, input)| to_detection(input, index, path)).collect::<anyhow::Result<_>>()?;
    Ok((detections, masks))
}

/// Refuses to write an output over one of the run's input files (say, detections saved as
/// `color.json` beside `color.png`, with `--out` that folder).
fn check_no_clobber(files: &[(PathBuf, Vec<u8>)], inputs: &[PathBuf]) -> anyhow::Result<()> {
    let canonical: Vec<PathBuf> = inputs.iter().filter_map(|p| std::fs::canonicalize(p).ok()).collect();
    for (path, _) in files {
        let Ok(existing) = std::fs::canonicalize(path) else { continue };
        if canonical.contains(&existing) {
            bail!("the output {} would overwrite an input file; choose another --out folder", path.display());
        }
    }
    Ok(())
}

fn to_detection(input: DetectionInput, index: usize, path: &Path) -> anyhow::Result<Detection> {
    let category = category_of(&input.category).with_context(|| {
        format!(
            "{}: detection {index}: unknown category {} (bottle, bowl, camera, can, laptop, mug, cup, or a class id 1..6)",
            path.display(),
            input.category
        )
    })?;
    let [x_min, y_min, x_max, y_max] = input.bbox;
    Ok(Detection { category, score: input.score, bbox: PixelBox { x_min, y_min, x_max, y_max }, mask: input.mask })
}

/// A category name (case-insensitive; COCO's `cup` is a mug) or class id.
fn category_of(label: &CategoryLabel) -> Option<Category> {
    match label {
        CategoryLabel::Id(id) => Category::from_class_id(*id),
        CategoryLabel::Name(name) => {
            let name = name.trim().to_ascii_lowercase();
            if name == "cup" {
                return Some(Category::Mug);
            }
            Category::ALL.into_iter().find(|c| c.name() == name)
        }
    }
}

fn assign(points: &[SparseDepthPoint], detections: &[Detection], size: ImageSize, path: Option<&Path>) -> anyhow::Result<Vec<Option<DepthPoint>>> {
    let name = path.map(|p| p.display().to_string()).unwrap_or_default();
    assign_depth_points(points, detections, size.width, size.height).with_context(|| format!("sparse depth file {name}"))
}

/// Creates the output folder and checks that a file can be written in it, so an unwritable
/// folder fails before the models run.
fn prepare_out_dir(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let probe = dir.join(format!(".msos_write_test.{}", std::process::id()));
    std::fs::write(&probe, b"").with_context(|| format!("the output folder {} is not writable", dir.display()))?;
    // Best effort: the probe is ours and empty.
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn print_summary(image: &Path, prediction: &ImagePrediction, files: &[(PathBuf, Vec<u8>)]) {
    let ok = prediction.objects.iter().filter(|o| o.is_ok()).count();
    println!("{}: {} objects, {ok} ok, {} failed", image.display(), prediction.objects.len(), prediction.objects.len() - ok);
    for object in &prediction.objects {
        let head = format!("  #{:<2} {:<7}", object.index, object.category.name());
        match (&object.status, &object.pose) {
            (ObjectStatus::Ok, Some(pose)) => {
                let t = pose.camera_from_object.isometry.translation.vector;
                let s = pose.size_m;
                let od = match &object.rgb_od {
                    RgbOdOutcome::NotRequested => String::new(),
                    RgbOdOutcome::Applied { correction, .. } => {
                        format!("  RGB-OD: Z {:.3} → {:.3} m", correction.depth_before_m, correction.depth_after_m)
                    }
                    RgbOdOutcome::NotApplied { reason, .. } => format!("  RGB-OD not applied: {reason}"),
                };
                println!("{head} ok      t = [{:.3}, {:.3}, {:.3}] m  size = [{:.3}, {:.3}, {:.3}] m{od}", t.x, t.y, t.z, s.x, s.y, s.z);
            }
            (ObjectStatus::Failed { stage, reason }, _) => println!("{head} failed  {}: {reason}", stage.name()),
            (ObjectStatus::Ok, None) => println!("{head} ok"),
        }
    }
    let names: Vec<String> = files.iter().map(|(p, _)| p.display().to_string()).collect();
    println!("wrote {}", names.join(", "));
}
