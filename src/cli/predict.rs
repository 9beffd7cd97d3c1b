//! `msos predict`: one image → per-object metric mesh, pose and size, written as JSON, `.glb`,
//! a depth PNG and an overlay PNG. Every input is read and checked before a model is loaded, so
//! a bad file fails fast and names itself.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};

use super::ExitCode;
use crate::geometry::ImageSize;
use crate::io::atomic::write_all_atomic;
use crate::io::detections::{CategoryIds, DetectionOptions, DetectionsRead};
use crate::io::intrinsics::{photo_intrinsics, IntrinsicsRequest, IntrinsicsSource};
use crate::io::photo::{read_photo_file, Photo};
use crate::io::png::{read_depth_png, read_rgb_png};
use crate::io::sparse_depth::{read_sparse_depth, SparseDepth};
use crate::pipeline::detector::{read_file_detections, Detection, DetectorConfig};
use crate::pipeline::models::default_models_dir;
use crate::pipeline::predict::outputs::{output_files, OutputNames, OutputOptions, RunInfo};
use crate::pipeline::predict::photo::{in_sparse_depth, object_depth_points, predict_photo, PhotoInputs, PhotoPrediction, SparseDepthInput};
use crate::pipeline::predict::{
    DepthMap, DetectorChoice, ImagePrediction, LoadedModels, ModelsRequest, NocsMap, ObjectStatus, PredictModes, RgbOdOutcome,
};
use crate::pipeline::runtime::{Device, RuntimeConfig};

/// Estimate the metric mesh, 6D pose and size of every object in one RGB image.
///
/// For every bottle, bowl, camera, can, laptop and mug (the MSOS method, RA-L 2021): from RGB
/// alone, or with one depth reading per object (RGB-OD, --sparse-depth).
///
/// Per detection: a square crop around its box → the MSOS network (voxels → cubified mesh,
/// depth Z, radius R) → the graph-conv refinement of the mesh (refine.onnx; --no-refine skips
/// it) → the mesh placed at depth Z on the box-centre ray and fitted to the 2D box →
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
///   STEM.html         open it in a browser: the overlay, a 3D view of the meshes and boxes
///                     with the camera at the origin and the photo as a backdrop, and the
///                     per-object table; self-contained (three.js inside, ~1 MB; --no-html)
/// The files are written all together or not at all. A failed object is reported as failed,
/// never given a made-up pose.
///
/// Intrinsics: the metric scale (sizes, depths) follows the focal length, so msos must know it.
///   --intrinsics K.json   {"fx", "fy", "cx", "cy"[, "width", "height"]} or {"K": 3x3}
///   --intrinsics camera   CAMERA25's (640x480); `real`: REAL275's (640x480)
///   --intrinsics exif     from the photo's EXIF (FocalLengthIn35mmFilm, or FocalLength with
///                         FocalPlaneXResolution), principal point at the centre
///   --fov DEG             a horizontal field of view, principal point at the centre
///   neither               EXIF when the photo has a focal length; else a guess, a 26 mm
///                         full-frame equivalent (a phone's main camera, ~67° across at 4:3),
///                         with a warning on stderr and in STEM.json (intrinsics_source)
/// The photo's EXIF orientation is applied first (a portrait phone photo is read portrait).
///
/// Detections (--detections FILE), in one of three formats, told apart by the file:
///   msos's own, mask paths relative to FILE:
///     {"detections": [{"category": "mug", "score": 0.9,
///                      "bbox": [x_min, y_min, x_max, y_max], "mask": "mug_mask.png"}]}
///     category  bottle | bowl | camera | can | laptop | mug (or COCO's "cup"), or 1..6
///     score     optional, default 1
///     bbox      inclusive pixel columns and rows (pixel centres at integers)
///     mask      PNG of the image's size, channel 0 non-zero = the object
///   COCO results, as Detectron2 and MMDetection write them:
///     [{"image_id": 7, "category_id": 1, "bbox": [x, y, w, h], "score": 0.9,
///       "segmentation": {"size": [h, w], "counts": "..."}}]
///     segmentation  RLE, compressed (pycocotools' string) or not (a list of ints), of the
///                   image's size; or polygons [[x1, y1, x2, y2, ...], ...], rasterised as
///                   pycocotools does (identical masks)
///     bbox          COCO's [x, y, w, h], origin at the top-left pixel's corner; used as the
///                   inclusive box [x, y, x+w-1, y+h-1] (optional: else the mask's box)
///     category_id   a NOCS class id 1..6 (default), or with --category-ids coco a COCO id
///                   (44 bottle, 47 cup = mug, 51 bowl, 73 laptop; other COCO classes such as
///                   person are skipped and listed); or "category": a name instead
///   a COCO annotation file {"images", "annotations", "categories"}: the annotations as
///     above, category ids through the file's own categories table.
///   A COCO file with several images: --image-id picks one; else the image whose file name
///   (images[].file_name, an entry's file_name, or a string image_id) is IMAGE's name or
///   stem; else it is an error that lists the ids. Details: src/io/detections.rs.
/// Without --detections the shipped detector (detector.onnx, detector/2) finds the objects.
///
/// Sparse depth (--sparse-depth FILE), at most one point per object, either
///   JSON points: {"points": [{"u": 312, "v": 355, "depth_m": 1.31}]}
///     u, v in pixels, depth_m the camera-frame z in metres. Each point goes to the detection
///     whose mask holds its pixel; a point outside the image, in no mask or in two is an error.
///   or a depth PNG: 16-bit grey, millimetres, 0 = no reading, of the image's size (e.g. a
///     depth sensor's frame). Each object takes one pixel: of its mask's pixels with a reading,
///     the one nearest the mask's centroid (ties: first in row-major order); an object whose
///     mask has no reading keeps the RGB result, and STEM.json says why.
///   JSON or PNG is told by the content; an extension that says otherwise is an error.
/// Objects without a point keep the RGB result.
///
/// Modes for study and oracle runs (what ran is recorded in STEM.json: depth_source,
/// nocs_source), each replacing one input of the pose fit with a given map:
///   --depth observed --observed-depth DEPTH.png
///       solve the pose against a measured depth map instead of the rendered mesh depth
///       (the RGB-D NOCS pipeline). DEPTH.png: the image's size, uint16 millimetres (or
///       CAMERA25's 3x8-bit G*256+R), 0 = no reading. The mesh is still made and placed by
///       the network (the .glb files); only the pose uses the measurement.
///   --nocs gt --gt-nocs COORD.png
///       use a data set's NOCS coordinate image instead of the NOCS network (which is then
///       not run): the image's size, x = R/255, y = G/255, z = 1 - B/255 (the NOCS files'
///       convention), black = no coordinate; read at each mask pixel of the full image.
/// With both and GT detections the pose is the ground truth's (an oracle of the plumbing).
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
    /// {"K": 3x3}), a preset (`camera`: CAMERA25, `real`: REAL275), or `exif` (the photo's
    /// EXIF focal length). Without it (and --fov): EXIF if the photo has it, else a guess (26 mm
    /// full-frame equivalent) with a warning.
    #[arg(long, value_name = "K.json|camera|real|exif")]
    pub intrinsics: Option<String>,
    /// The horizontal field of view in degrees, instead of --intrinsics (principal point at the
    /// image centre).
    #[arg(long, value_name = "DEG", conflicts_with = "intrinsics")]
    pub fov: Option<f64>,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub out: PathBuf,
    /// Folder with msos.onnx, nocs.onnx, refine.onnx and detector.onnx (default: $MSOS_MODELS, ./models,
    /// the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// The detector to use instead of the models folder's detector.onnx (detector/2): e.g.
    /// models/detector1/detector.onnx, the first detector (better boxes and rotations on the
    /// procedural v1 look, but 7.5 objects per real photo that holds none; models/README.md
    /// compares them).
    #[arg(long, value_name = "FILE", conflicts_with = "detections")]
    pub detector: Option<PathBuf>,
    /// Keep the detector's objects scoring at least this (0..1; default: the model's own
    /// threshold, 0.45 for the shipped detector/2, the best F1 on its calibration sets). Lower it
    /// to find more objects at the price of more false ones (models/README.md has the precision
    /// per score bin).
    #[arg(long, value_name = "SCORE", conflicts_with = "detections", value_parser = super::parse_score_threshold)]
    pub score_threshold: Option<f32>,
    /// Detections: msos JSON, COCO results or a COCO annotation file (formats above);
    /// default: run the shipped detector.
    #[arg(long, value_name = "FILE")]
    pub detections: Option<PathBuf>,
    /// The image of a COCO --detections file that holds several (its image_id).
    #[arg(long, value_name = "ID", requires = "detections")]
    pub image_id: Option<String>,
    /// What numeric category_ids of a COCO --detections file are: `nocs` class ids 1..6 or
    /// `coco` ids (44 bottle, 47 cup, 51 bowl, 73 laptop). A file's own categories table wins.
    #[arg(long, value_enum, default_value_t = CategoryIdsArg::Nocs)]
    pub category_ids: CategoryIdsArg,
    /// Sparse depth for RGB-OD: JSON points or a uint16 depth PNG in mm (formats above).
    #[arg(long, value_name = "FILE")]
    pub sparse_depth: Option<PathBuf>,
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
    /// Seed of the RANSAC draws (same seed, same result).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Skip the graph-conv refinement of the mesh (refine.onnx): the cubified voxels are the
    /// mesh. For ablations; the default runs it.
    #[arg(long)]
    pub no_refine: bool,
    /// Mirror test-time augmentation: run the MSOS network on each crop and on its mirror image
    /// and average the two answers (voxels mirrored back, depth and radius as geometric means).
    /// Exact for this network, which cannot see where its crop was cut (models/README.md, "Mirror
    /// augmentation"); the MSOS network then runs on twice the crops.
    #[arg(long)]
    pub mirror_tta: bool,
    /// Do not write STEM.html (the page with the overlay, the 3D view and the table).
    #[arg(long)]
    pub no_html: bool,
    /// Depth the pose is solved against: `rendered` (the mesh's own depth, D_r) or `observed`
    /// (--observed-depth; see "Modes" above).
    #[arg(long, value_enum, default_value_t = DepthArg::Rendered)]
    pub depth: DepthArg,
    /// Measured depth for --depth observed: PNG of the image's size, uint16 millimetres.
    #[arg(long, value_name = "DEPTH.png")]
    pub observed_depth: Option<PathBuf>,
    /// NOCS coordinates of the pose fit: `model` (the NOCS network) or `gt` (--gt-nocs).
    #[arg(long, value_enum, default_value_t = NocsArg::Model)]
    pub nocs: NocsArg,
    /// NOCS coordinate image for --nocs gt (a data set's *_coord.png).
    #[arg(long, value_name = "COORD.png")]
    pub gt_nocs: Option<PathBuf>,
}

/// `--category-ids`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CategoryIdsArg {
    /// NOCS class ids: 1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug.
    Nocs,
    /// COCO's ids: 44 bottle, 47 cup (mug), 51 bowl, 73 laptop; other COCO classes skipped.
    Coco,
}

impl From<CategoryIdsArg> for CategoryIds {
    fn from(arg: CategoryIdsArg) -> Self {
        match arg {
            CategoryIdsArg::Nocs => CategoryIds::Nocs,
            CategoryIdsArg::Coco => CategoryIds::Coco,
        }
    }
}

/// `--depth`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DepthArg {
    /// The depth of the lifted mesh, rendered (the paper's pipeline).
    Rendered,
    /// A measured depth map (msos predict: --observed-depth; msos batch: the frame's depth).
    Observed,
}

/// `--nocs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum NocsArg {
    /// The NOCS network.
    Model,
    /// A given coordinate image (msos predict: --gt-nocs; msos batch: the frame's coord image).
    Gt,
}

/// The maps of `--depth observed` and `--nocs gt`, read and checked against the image size.
/// `--observed-depth` without `--depth observed` (or the reverse) is an error, not ignored.
pub(super) fn read_mode_maps(
    depth: DepthArg,
    observed_depth: Option<&Path>,
    nocs: NocsArg,
    gt_nocs: Option<&Path>,
    size: ImageSize,
) -> anyhow::Result<(Option<DepthMap>, Option<NocsMap>)> {
    let check = |what: &str, path: &Path, got: (u32, u32)| -> anyhow::Result<()> {
        if got != (size.width, size.height) {
            bail!("{what} {} is {}x{} but the image is {}x{}", path.display(), got.0, got.1, size.width, size.height);
        }
        Ok(())
    };
    let depth_map = match (depth, observed_depth) {
        (DepthArg::Observed, Some(path)) => {
            let (image, _) = read_depth_png(path).context("reading --observed-depth")?;
            check("--observed-depth", path, image.dimensions())?;
            Some(DepthMap::from_depth_mm(&image))
        }
        (DepthArg::Observed, None) => bail!("--depth observed needs --observed-depth DEPTH.png"),
        (DepthArg::Rendered, Some(path)) => bail!("--observed-depth {} is only used with --depth observed", path.display()),
        (DepthArg::Rendered, None) => None,
    };
    let nocs_map = match (nocs, gt_nocs) {
        (NocsArg::Gt, Some(path)) => {
            let coord = read_rgb_png(path).context("reading --gt-nocs")?;
            check("--gt-nocs", path, coord.dimensions())?;
            Some(NocsMap::from_coord_png(&coord))
        }
        (NocsArg::Gt, None) => bail!("--nocs gt needs --gt-nocs COORD.png"),
        (NocsArg::Model, Some(path)) => bail!("--gt-nocs {} is only used with --nocs gt", path.display()),
        (NocsArg::Model, None) => None,
    };
    Ok((depth_map, nocs_map))
}

fn ms_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

pub fn run(args: PredictArgs) -> anyhow::Result<ExitCode> {
    let total = Instant::now();
    let Photo { rgb: photo, exif, .. } = read_photo_file(&args.image).context("reading the image")?;
    let size = ImageSize::new(photo.width(), photo.height());
    let request = match (&args.intrinsics, args.fov) {
        (Some(spec), _) if spec == "exif" => IntrinsicsRequest::Exif,
        (Some(spec), _) => IntrinsicsRequest::Spec(spec.clone()),
        (None, Some(fov)) => IntrinsicsRequest::FovDeg(fov),
        (None, None) => IntrinsicsRequest::Default,
    };
    let camera = photo_intrinsics(&request, size, exif.as_ref()).context("choosing the intrinsics")?;
    if let Some(warning) = &camera.warning {
        eprintln!("warning: {}: {warning}", args.image.display());
    }
    let intrinsics = camera.intrinsics;
    let mut input_files = vec![args.image.clone()];
    if camera.source == IntrinsicsSource::File {
        input_files.push(PathBuf::from(&camera.detail));
    }
    input_files.extend(args.detections.iter().chain(&args.sparse_depth).chain(&args.observed_depth).chain(&args.gt_nocs).cloned());
    let (depth_map, nocs_map) = read_mode_maps(args.depth, args.observed_depth.as_deref(), args.nocs, args.gt_nocs.as_deref(), size)?;
    let file_detections = match &args.detections {
        Some(path) => {
            let options = DetectionOptions {
                image_id: args.image_id.clone(),
                image_file_name: args.image.file_name().map(|n| n.to_string_lossy().into_owned()),
                category_ids: args.category_ids.into(),
            };
            let (detections, read) = read_file_detections_with(path, size, &options)?;
            report_detections_read(path, &read);
            input_files.extend(read.detections.iter().map(|d| d.mask_path.clone()));
            Some(detections)
        }
        None => None,
    };
    let sparse = match &args.sparse_depth {
        Some(path) => Some((path.display().to_string(), read_sparse_depth(path, size.width, size.height).context("reading the sparse depth")?)),
        None => None,
    };
    // JSON points are checked against the detections before any model is loaded when both are
    // files (a point in no mask is an error). A depth map cannot fail that way (its size was
    // checked on reading), so its per-mask pass runs once, in predict_photo.
    if let (Some(detections), Some((name, sparse @ SparseDepth::Points(_)))) = (&file_detections, &sparse) {
        object_depth_points(sparse, detections, size, name).map_err(|source| in_sparse_depth(name, source))?;
    }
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
    if !args.no_html {
        planned.push(names.html());
    }
    planned.extend((0..file_detections.as_ref().map_or(0, Vec::len)).map(|i| names.object_glb(i)));
    let planned: Vec<(PathBuf, Vec<u8>)> = planned.into_iter().map(|name| (args.out.join(name), Vec::new())).collect();
    check_no_clobber(&planned, &input_files)?;
    let read_ms = ms_since(total);

    let models_dir = args.models.clone().unwrap_or_else(default_models_dir);
    let models = LoadedModels::load(&ModelsRequest {
        runtime: &RuntimeConfig { library_path: args.ort_lib.clone(), threads: None, device: args.device },
        dir: &models_dir,
        refine: !args.no_refine,
        detector: DetectorChoice::new(file_detections.is_none(), args.detector.as_deref()),
    })?;
    let detections_source = match (&args.detections, &args.detector) {
        (Some(path), _) => path.display().to_string(),
        (None, Some(path)) => format!("detector:{}", path.display()),
        (None, None) => "detector".to_owned(),
    };
    let modes = PredictModes::from_maps(depth_map.as_ref(), nocs_map.as_ref());
    let PhotoPrediction { detections, prediction, detect_ms } = predict_photo(
        &models,
        PhotoInputs {
            rgb: &photo,
            intrinsics: &intrinsics,
            detections: file_detections,
            sparse_depth: sparse.as_ref().map(|(name, depth)| SparseDepthInput { depth, name }),
            modes,
            seed: args.seed,
            mirror_tta: args.mirror_tta,
            detector: DetectorConfig { score_threshold: args.score_threshold, ..DetectorConfig::default() },
        },
    )?;
    let config = models.predict_config(args.seed);

    let info = RunInfo {
        image: args.image.display().to_string(),
        intrinsics_source: camera.source.name().to_owned(),
        warnings: camera.warning.iter().cloned().collect(),
        detections: detections_source,
        sparse_depth: args.sparse_depth.as_ref().map(|p| p.display().to_string()),
        observed_depth: args.observed_depth.as_ref().map(|p| p.display().to_string()),
        gt_nocs: args.gt_nocs.as_ref().map(|p| p.display().to_string()),
        seed: args.seed,
        timings_ms: BTreeMap::from([("read_inputs".to_owned(), read_ms), ("detect".to_owned(), detect_ms), ("total".to_owned(), ms_since(total))]),
    };
    let masks: Vec<&[bool]> = detections.iter().map(|d| d.mask.as_slice()).collect();
    let options = OutputOptions { raster: config.raster, html: !args.no_html };
    let files = output_files(&prediction, &photo, &masks, &names, &args.out, &info, &options)?;
    check_no_clobber(&files, &input_files)?;
    write_all_atomic(&files).context("writing the outputs (none were written)")?;

    print_summary(&args.image, &prediction, &files);
    Ok(if prediction.objects.iter().all(|o| o.is_ok()) { ExitCode::Success } else { ExitCode::PartialFailure })
}

/// The detections of a file as the pipeline takes them, and what the reader found.
fn read_file_detections_with(path: &Path, size: ImageSize, options: &DetectionOptions) -> anyhow::Result<(Vec<Detection>, DetectionsRead)> {
    read_file_detections(path, size, options).context("reading the detections")
}

/// Says which image of a COCO file was read and which detections were skipped.
fn report_detections_read(path: &Path, read: &DetectionsRead) {
    if let Some(id) = &read.image_id {
        println!("{}: {}, image_id {id}: {} detections", path.display(), read.format.name(), read.detections.len());
    }
    if !read.skipped.is_empty() {
        let mut classes: Vec<String> = read.skipped.iter().map(|s| s.class.clone()).collect();
        classes.sort();
        classes.dedup();
        println!(
            "{}: skipped {} detections of COCO classes msos does not estimate ({})",
            path.display(),
            read.skipped.len(),
            classes.join(", ")
        );
    }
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
                    RgbOdOutcome::NotApplied { reason, .. } | RgbOdOutcome::NoPoint { reason } => format!("  RGB-OD not applied: {reason}"),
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
