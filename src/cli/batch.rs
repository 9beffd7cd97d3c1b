//! `msos batch`: `msos predict` over a split of a NOCS-layout data set (CAMERA25, REAL275,
//! `msos synth` output), frames in parallel with the models loaded once, writing the same
//! per-image outputs plus one benchmark record per frame, gathered into `results.jsonl` for
//! `msos eval`.
//!
//! Resume and shards compose through the per-frame record files: a frame is complete when its
//! record exists (it is written last, in the same all-or-nothing set as the frame's outputs),
//! and `results.jsonl` is rebuilt from all records in the folder at the end of every run.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::predict::{read_file_detections, DepthArg, NocsArg};
use super::progress::progress_bar;
use super::ExitCode;
use crate::dataset::frame::{read_frame, DepthChoice, Frame, GtChoice, ReadOptions};
use crate::dataset::layout::{list_frames, DatasetKind, DatasetSpec, FrameId};
use crate::dataset::writer::read_obj_model;
use crate::eval::depth::DepthMetricsConfig;
use crate::eval::record::parse_line;
use crate::geometry::shape::ShapeMetricsConfig;
use crate::geometry::TriMesh;
use crate::io::atomic::{write_all_atomic, write_atomic};
use crate::io::prediction::prediction_json;
use crate::pipeline::batch::{
    depth_points_from_map, eval_record, frame_depth_map, frame_nocs_map, frame_seed, gt_detections, match_detections, object_metrics,
    GtMatching, ObjectMetricsConfig,
};
use crate::pipeline::detector::{Detection, DetectorConfig};
use crate::pipeline::models::default_models_dir;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::predict::rgbod::mark_missing_depth_points;
use crate::pipeline::predict::outputs::{output_files, prediction_record, OutputNames, RunInfo};
use crate::pipeline::predict::{predict_image, DepthSource, Networks, NocsSource, PredictConfig, PredictModes, ShippedNetworks};
use crate::pipeline::runtime::{Runtime, RuntimeConfig};

/// Run msos predict over a split of a NOCS-layout data set and write benchmark records.
///
/// ROOT is a data set in the NOCS layout, one of (--layout, or found from what ROOT holds):
///   synth     `msos synth --out ROOT`: ROOT/<split>/<scene>/<frame>_*.png, ROOT/gts/<split>/,
///             ROOT/obj_models/<split>/ (GT meshes), ROOT/intrinsics.json
///   camera25  the NOCS data/ folder: ROOT/CAMERA/<split>/ (e.g. --split val), ROOT/gts/<split>/
///             (the GT pickles converted to JSON: scripts/convert_nocs_pkl.py gts),
///             ROOT/camera_full_depths/<split>/ when present
///   real275   the NOCS data/ folder: ROOT/Real/<split>/ (e.g. --split test),
///             ROOT/gts/real_<split>/ (converted likewise)
/// Every frame needs its GT file: the records carry the frame's ground truth.
///
/// Per frame the pipeline is msos predict's (see `msos predict --help`), with:
///   --detections gt     the frame's GT instances: class, mask, the mask's box, score 1
///   --detections model  the shipped detector (detector.onnx)
///   --detections DIR    a detections file per frame, DIR/<scene>/<frame>.json or
///                       DIR/<scene>_<frame>.json, in a format msos predict --detections
///                       reads (ours or COCO results; scripts/convert_nocs_pkl.py detections
///                       writes SPD's Mask R-CNN results so); write ./gt for a folder named gt.
///                       These detections are paired with the GT by mask IoU ≥ 0.5 (same
///                       class) for the shape and depth metrics
///   --depth observed    solve the pose against the frame's depth (the RGB-D NOCS pipeline)
///   --nocs gt           use the frame's coord image instead of the NOCS network
///   --rgb-od            RGB-OD with one depth pixel per object from the frame's depth: the
///                       valid mask pixel nearest the mask centroid
/// `--detections gt --nocs gt --depth observed` is the oracle: it checks the plumbing and
/// should score ~100 in `msos eval`. CAMERA25 depth is the composed depth when the data set has
/// camera_full_depths/, else the frame's own.
///
/// Writes, in --out DIR:
///   results.jsonl             one benchmark record per complete frame in DIR (`msos eval`
///                             reads it; rebuilt at the end of every run, so resumed runs and
///                             shards into one DIR compose): the frame's GT and the predictions
///                             that got a pose, in the split's frame order; per prediction, where the frame has GT meshes (synth) and
///                             depth, pred_chamfer (m^2, predicted vs GT metric mesh in the
///                             camera frame), pred_normal_consistency, pred_depth_rmse_m,
///                             pred_depth_rel, pred_depth_delta125 (its rendered depth against
///                             the frame's over the GT mask). No timings: a rerun with the same
///                             seed gives the same bytes.
///   frames/<scene>/<frame>*   msos predict's outputs per frame (--outputs)
///   records/<scene>/<frame>.json  the frame's record (one line), written last
///   batch.json                the run's settings; a later run into DIR must use the same
///   summary.json              counts, failed frames with the reason, time and images/s
///                             (summary_shard<i>of<n>.json with --shard)
/// Every file is written atomically. A frame that cannot be read or run is logged, counted
/// and left out; the others go on.
///
/// Exit codes: 0 every frame done, 3 some frames failed (see summary.json), 1 error, 2 usage.
///
/// Examples:
///   msos batch data/synth_val --split val --out runs/oracle \
///       --detections gt --nocs gt --depth observed
///   msos batch data --layout camera25 --split val --out runs/cam --shard 0/8
///   msos eval runs/oracle/results.jsonl --iou legacy
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct BatchArgs {
    /// The data set root (see above).
    #[arg(value_name = "ROOT")]
    pub root: PathBuf,
    /// Split folder name (synth and CAMERA25: e.g. `val`; REAL275: `test`).
    #[arg(long)]
    pub split: String,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The data set's layout (default: found from ROOT).
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,
    /// Where the detections come from: `gt`, `model`, or a folder of per-frame files.
    #[arg(long, value_name = "gt|model|DIR", default_value = "model")]
    pub detections: String,
    /// Depth the pose is solved against: `rendered` (D_r) or `observed` (the frame's depth).
    #[arg(long, value_enum, default_value_t = DepthArg::Rendered)]
    pub depth: DepthArg,
    /// NOCS coordinates of the pose fit: `model` (the network) or `gt` (the frame's coord image).
    #[arg(long, value_enum, default_value_t = NocsArg::Model)]
    pub nocs: NocsArg,
    /// RGB-OD: one depth reading per object from the frame's depth.
    #[arg(long)]
    pub rgb_od: bool,
    /// Which per-frame outputs to write besides the record: `all` (as msos predict: JSON,
    /// .glb meshes, depth and overlay PNGs), `json` (the JSON only) or `none`.
    #[arg(long, value_enum, default_value_t = OutputsArg::All)]
    pub outputs: OutputsArg,
    /// Run only frames k with k mod n = i (0 ≤ i < n, k = position in the split's frame
    /// list): for job arrays; shards write into the same DIR and compose.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// Skip frames whose record is already in DIR.
    #[arg(long)]
    pub resume: bool,
    /// Use only the first N frames of the split (before sharding).
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,
    /// Seed of the RANSAC draws and of the shape metrics' surface sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Points sampled on each mesh for the shape metrics (chamfer, normal consistency);
    /// 0 = no shape metrics. The default (Mesh R-CNN's) takes most of a run's time; fewer
    /// points are faster and bias the chamfer upwards by about 2·area/(π·N).
    #[arg(long, value_name = "N", default_value_t = 10_000)]
    pub shape_samples: usize,
    /// Skip the graph-conv refinement of the mesh (refine.onnx): the cubified voxels are the
    /// mesh. For ablations; the default runs it.
    #[arg(long)]
    pub no_refine: bool,
    /// Folder with msos.onnx, nocs.onnx, refine.onnx and detector.onnx (default: $MSOS_MODELS, ./models,
    /// the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// ONNX Runtime library file or folder (default: ORT_DYLIB_PATH, the project's .ort/,
    /// a python3 onnxruntime package).
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
}

/// `--layout`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LayoutArg {
    Synth,
    Camera25,
    Real275,
}

/// `--outputs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputsArg {
    All,
    Json,
    None,
}

/// `--detections`, parsed.
#[derive(Debug, Clone, PartialEq, Eq)]
enum DetectionsSource {
    Gt,
    Model,
    Dir(PathBuf),
}

impl DetectionsSource {
    fn parse(text: &str) -> anyhow::Result<Self> {
        match text {
            "gt" => Ok(Self::Gt),
            "model" => Ok(Self::Model),
            _ => {
                let dir = PathBuf::from(text);
                if !dir.is_dir() {
                    bail!("--detections {text}: not `gt`, `model` or a folder of per-frame detection files");
                }
                Ok(Self::Dir(dir))
            }
        }
    }

    fn describe(&self) -> String {
        match self {
            Self::Gt => "gt".to_owned(),
            Self::Model => "model".to_owned(),
            Self::Dir(dir) => dir.display().to_string(),
        }
    }
}

/// The settings that decide a run's records: stored as DIR/batch.json, and a later run into
/// DIR (resume, other shards) must match them, so results.jsonl never mixes two kinds of run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    schema: String,
    root: String,
    layout: LayoutArg,
    split: String,
    detections: String,
    depth: String,
    nocs: String,
    rgb_od: bool,
    refine: bool,
    seed: u64,
    shape_samples: usize,
    models: String,
}

const MANIFEST_SCHEMA: &str = "msos.batch/1";

/// `--shard i/n`.
fn parse_shard(text: &str) -> anyhow::Result<(usize, usize)> {
    let parsed = text.split_once('/').and_then(|(i, n)| Some((i.trim().parse::<usize>().ok()?, n.trim().parse::<usize>().ok()?)));
    match parsed {
        Some((i, n)) if n >= 1 && i < n => Ok((i, n)),
        _ => bail!("--shard {text}: expected i/n with 0 ≤ i < n, e.g. 0/4"),
    }
}

fn detect_layout(root: &Path, split: &str) -> anyhow::Result<LayoutArg> {
    if root.join("intrinsics.json").is_file() && root.join(split).is_dir() {
        return Ok(LayoutArg::Synth);
    }
    if root.join("CAMERA").join(split).is_dir() {
        return Ok(LayoutArg::Camera25);
    }
    if root.join("Real").join(split).is_dir() {
        return Ok(LayoutArg::Real275);
    }
    bail!(
        "cannot tell the layout of {root}: none of {synth} (with intrinsics.json), {camera}, {real} is a folder; \
         give --layout and check --split",
        root = root.display(),
        synth = root.join(split).display(),
        camera = root.join("CAMERA").join(split).display(),
        real = root.join("Real").join(split).display(),
    )
}

fn dataset_spec(layout: LayoutArg, root: &Path, split: &str) -> anyhow::Result<DatasetSpec> {
    Ok(match layout {
        LayoutArg::Synth => DatasetSpec::synth(root, split).with_context(|| format!("data set {}", root.display()))?,
        LayoutArg::Camera25 => DatasetSpec::camera25(root, split),
        LayoutArg::Real275 => DatasetSpec::real275(root, split),
    })
}

/// Everything the frames share (read-only, so the frames can run in parallel).
struct Shared<'a> {
    root: &'a Path,
    split: &'a str,
    spec: DatasetSpec,
    out: &'a Path,
    detections: DetectionsSource,
    depth: DepthArg,
    nocs: NocsArg,
    rgb_od: bool,
    outputs: OutputsArg,
    networks: ShippedNetworks,
    detector: Option<DetectorModel>,
    config: PredictConfig,
    seed: u64,
    shape_samples: usize,
}

/// What one frame came to.
enum FrameOutcome {
    Done { objects: usize, ok: usize },
    Skipped,
    Failed(String),
}

fn frames_dir(out: &Path, id: &FrameId) -> PathBuf {
    out.join("frames").join(&id.scene)
}

fn record_path(out: &Path, id: &FrameId) -> PathBuf {
    out.join("records").join(&id.scene).join(format!("{}.json", id.frame))
}

pub fn run(args: BatchArgs) -> anyhow::Result<ExitCode> {
    let layout = match args.layout {
        Some(layout) => layout,
        None => detect_layout(&args.root, &args.split)?,
    };
    let spec = dataset_spec(layout, &args.root, &args.split)?;
    let detections = DetectionsSource::parse(&args.detections)?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let mut frames = list_frames(&spec).with_context(|| format!("listing the frames of split {}", args.split))?;
    if let Some(limit) = args.limit {
        frames.truncate(limit);
    }
    let (shard_index, shard_count) = shard.unwrap_or((0, 1));
    let mine: Vec<FrameId> = frames.iter().enumerate().filter(|(k, _)| k % shard_count == shard_index).map(|(_, id)| id.clone()).collect();

    let models_dir = args.models.clone().unwrap_or_else(default_models_dir);
    let manifest = Manifest {
        schema: MANIFEST_SCHEMA.to_owned(),
        root: args.root.display().to_string(),
        layout,
        split: args.split.clone(),
        detections: detections.describe(),
        depth: match args.depth {
            DepthArg::Rendered => "rendered",
            DepthArg::Observed => "observed",
        }
        .to_owned(),
        nocs: match args.nocs {
            NocsArg::Model => "model",
            NocsArg::Gt => "gt",
        }
        .to_owned(),
        rgb_od: args.rgb_od,
        refine: !args.no_refine,
        seed: args.seed,
        shape_samples: args.shape_samples,
        models: models_dir.display().to_string(),
    };
    prepare_out_dir(&args.out, &manifest)?;

    let runtime = Runtime::global(&RuntimeConfig { library_path: args.ort_lib.clone(), threads: None })?;
    let networks = ShippedNetworks::load(runtime, &models_dir, !args.no_refine)?;
    let detector = match detections {
        DetectionsSource::Model => Some(DetectorModel::load(runtime, &models_dir.join("detector.onnx"))?),
        _ => None,
    };
    let config = PredictConfig { refine_mesh: !args.no_refine, ..PredictConfig::new(networks.crop_size(), args.seed) };
    let context = Shared {
        root: &args.root,
        split: &args.split,
        spec,
        out: &args.out,
        detections,
        depth: args.depth,
        nocs: args.nocs,
        rgb_od: args.rgb_od,
        outputs: args.outputs,
        networks,
        detector,
        config,
        seed: args.seed,
        shape_samples: args.shape_samples,
    };

    let start = Instant::now();
    let progress = progress_bar(mine.len() as u64, "frames");
    let failed_count = AtomicUsize::new(0);
    let outcomes: Vec<FrameOutcome> = mine
        .par_iter()
        .map(|id| {
            let outcome = if args.resume && record_path(context.out, id).is_file() {
                FrameOutcome::Skipped
            } else {
                match run_frame(&context, id) {
                    Ok((objects, ok)) => FrameOutcome::Done { objects, ok },
                    Err(err) => {
                        failed_count.fetch_add(1, Ordering::Relaxed);
                        let message = format!("{err:#}");
                        progress.suspend(|| eprintln!("frame {id} failed: {message}"));
                        FrameOutcome::Failed(message)
                    }
                }
            };
            progress.inc(1);
            outcome
        })
        .collect();
    progress.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();

    let records = gather_results(&args.out, &frames_for_results(&context.spec, &frames))?;
    let summary = Summary::new(&mine, &outcomes, seconds, records, shard);
    let name = match shard {
        Some((i, n)) => format!("summary_shard{i}of{n}.json"),
        None => "summary.json".to_owned(),
    };
    let path = args.out.join(name);
    write_atomic(&path, (serde_json::to_string_pretty(&summary)? + "\n").as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
    summary.print(&args.out, shard);
    Ok(if failed_count.load(Ordering::Relaxed) > 0 { ExitCode::PartialFailure } else { ExitCode::Success })
}

/// The frames whose records make results.jsonl: the whole split (not only this run's limit or
/// shard: records of earlier runs with the same settings count too), in the split's order.
fn frames_for_results(spec: &DatasetSpec, limited: &[FrameId]) -> Vec<FrameId> {
    list_frames(spec).unwrap_or_else(|_| limited.to_vec())
}

/// Creates DIR, checks it is writable, and writes or checks batch.json.
fn prepare_out_dir(out: &Path, manifest: &Manifest) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create the output folder {}", out.display()))?;
    let path = out.join("batch.json");
    if path.is_file() {
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let existing: Manifest = serde_json::from_str(&text)
            .with_context(|| format!("{} is not the settings file of a batch run; choose another --out", path.display()))?;
        if existing != *manifest {
            let ours = serde_json::to_value(manifest)?;
            let theirs = serde_json::to_value(&existing)?;
            let differ: Vec<String> = ours
                .as_object()
                .into_iter()
                .flatten()
                .filter(|(k, v)| theirs.get(k.as_str()) != Some(v))
                .map(|(k, v)| format!("{k}: {v} here, {} there", theirs.get(k.as_str()).map_or("missing".to_owned(), |t| t.to_string())))
                .collect();
            bail!(
                "{} holds a batch run with other settings ({}); its records would mix with this run's. Choose another --out",
                out.display(),
                differ.join("; ")
            );
        }
    } else {
        let json = serde_json::to_string_pretty(manifest)? + "\n";
        write_atomic(&path, json.as_bytes()).with_context(|| format!("the output folder {} is not writable", out.display()))?;
    }
    Ok(())
}

/// One frame, start to end; returns (objects, objects with a pose).
fn run_frame(cx: &Shared<'_>, id: &FrameId) -> anyhow::Result<(usize, usize)> {
    let paths = cx.spec.frame_paths(id);
    let need_depth = cx.depth == DepthArg::Observed || cx.rgb_od;
    let have_depth = paths.depth.is_file() || paths.composed_depth.as_ref().is_some_and(|p| p.is_file());
    let options = ReadOptions {
        coord: cx.nocs == NocsArg::Gt,
        // Depth is read when a mode needs it (then missing is an error) or for the depth metrics.
        depth: if need_depth || have_depth { DepthChoice::PreferComposed } else { DepthChoice::Skip },
        gt: GtChoice::Required,
    };
    let frame = read_frame(&cx.spec, id, &options).context("reading the frame")?;
    let size = frame.size();

    let (detections, matching, source) = match &cx.detections {
        DetectionsSource::Gt => (gt_detections(&frame), GtMatching::ByIndex, "gt".to_owned()),
        DetectionsSource::Model => {
            let detector = cx.detector.as_ref().context("the detector is not loaded")?;
            let found = detector.detect(frame.color.as_raw(), size.width, size.height, &DetectorConfig::default()).context("running the detector")?;
            (found, GtMatching::ByMaskIou { min_iou: 0.5 }, "detector".to_owned())
        }
        DetectionsSource::Dir(dir) => {
            let path = detections_file(dir, id)?;
            let (found, _) = read_file_detections(&path, size)?;
            (found, GtMatching::ByMaskIou { min_iou: 0.5 }, path.display().to_string())
        }
    };

    let depth_map = frame_depth_map(&frame);
    let depth_path = frame.depth.as_ref().map(|d| if d.composed { paths.composed_depth.clone().unwrap_or_default() } else { paths.depth.clone() });
    let nocs_map = match cx.nocs {
        NocsArg::Gt => Some(frame_nocs_map(&frame).context("the frame has no coord image")?),
        NocsArg::Model => None,
    };
    let depth_points = if cx.rgb_od {
        let depth = depth_map.as_ref().context("--rgb-od needs the frame's depth")?;
        depth_points_from_map(&detections, depth)?
    } else {
        Vec::new()
    };
    let modes = PredictModes {
        depth: match cx.depth {
            DepthArg::Observed => DepthSource::Observed(depth_map.as_ref().context("--depth observed needs the frame's depth")?),
            DepthArg::Rendered => DepthSource::Rendered,
        },
        nocs: nocs_map.as_ref().map_or(NocsSource::Model, NocsSource::Gt),
    };
    let networks: &dyn Networks = &cx.networks;
    let mut prediction = predict_image(networks, &frame.color, &frame.intrinsics, &detections, &depth_points, &modes, &cx.config)?;
    if cx.rgb_od {
        let missing: Vec<Option<String>> =
            depth_points.iter().map(|p| p.is_none().then(|| "no pixel of its mask has a reading in the frame's depth".to_owned())).collect();
        mark_missing_depth_points(&mut prediction.objects, &missing);
    }

    let matches = match_detections(&detections, &frame, matching);
    let gt_meshes = if cx.shape_samples > 0 { gt_meshes(cx, &frame) } else { Vec::new() };
    let image_id = id.to_string();
    let metrics_config = ObjectMetricsConfig {
        shape: ShapeMetricsConfig { samples: cx.shape_samples },
        depth: DepthMetricsConfig::default(),
        raster: cx.config.raster,
        seed: frame_seed(cx.seed, &image_id),
    };
    let metrics = object_metrics(&prediction, &frame, &matches, &gt_meshes, &metrics_config);
    let record = eval_record(&frame, &prediction, &metrics)?;
    let line = record.to_json_line()? + "\n";

    let out_dir = frames_dir(cx.out, id);
    let names = OutputNames { stem: id.frame.clone() };
    let info = RunInfo {
        image: paths.color.display().to_string(),
        detections: source,
        sparse_depth: cx.rgb_od.then(|| depth_path.as_ref().map(|p| p.display().to_string())).flatten(),
        observed_depth: (cx.depth == DepthArg::Observed).then(|| depth_path.as_ref().map(|p| p.display().to_string())).flatten(),
        gt_nocs: (cx.nocs == NocsArg::Gt).then(|| paths.coord.display().to_string()),
        seed: cx.seed,
        timings_ms: Default::default(),
    };
    let mut files = match cx.outputs {
        OutputsArg::All => {
            let masks: Vec<&[bool]> = detections.iter().map(|d: &Detection| d.mask.as_slice()).collect();
            output_files(&prediction, &frame.color, &masks, &names, &out_dir, &info, &cx.config.raster)?
        }
        OutputsArg::Json => {
            let json = prediction_json(&prediction_record(&prediction, &names, &info))?;
            vec![(out_dir.join(names.json()), json.into_bytes())]
        }
        OutputsArg::None => Vec::new(),
    };
    let record_file = record_path(cx.out, id);
    files.push((record_file.clone(), line.into_bytes()));
    for dir in files.iter().filter_map(|(p, _)| p.parent()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    write_all_atomic(&files).context("writing the frame's outputs (none were written)")?;
    let ok = prediction.objects.iter().filter(|o| o.is_ok()).count();
    Ok((prediction.objects.len(), ok))
}

/// The detections file of a frame in a `--detections DIR`.
fn detections_file(dir: &Path, id: &FrameId) -> anyhow::Result<PathBuf> {
    let nested = dir.join(&id.scene).join(format!("{}.json", id.frame));
    let flat = dir.join(format!("{}_{}.json", id.scene, id.frame));
    [&nested, &flat]
        .into_iter()
        .find(|p| p.is_file())
        .cloned()
        .with_context(|| format!("no detections file for frame {id}: neither {} nor {}", nested.display(), flat.display()))
}

/// The GT meshes (NOCS object frame) of the frame's instances, where the layout has them in a
/// form msos reads (synth); `None` elsewhere.
fn gt_meshes(cx: &Shared<'_>, frame: &Frame) -> Vec<Option<TriMesh>> {
    frame
        .instances
        .iter()
        .map(|instance| match cx.spec.kind {
            DatasetKind::Synth => read_obj_model(cx.root, cx.split, &instance.model).ok(),
            // CAMERA25's meshes need their z flipped and REAL275's are metric; not read yet.
            DatasetKind::Camera25 | DatasetKind::Real275 => None,
        })
        .collect()
}

/// Rewrites DIR/results.jsonl from the record files of `frames` (in that order), each checked
/// by the evaluation's own parser; returns the number of records.
fn gather_results(out: &Path, frames: &[FrameId]) -> anyhow::Result<usize> {
    let mut text = String::new();
    let mut count = 0;
    for id in frames {
        let path = record_path(out, id);
        if !path.is_file() {
            continue;
        }
        let line = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let line = line.trim();
        parse_line(line, &path, 1).with_context(|| format!("{} is not a valid record; delete it and run the frame again", path.display()))?;
        text.push_str(line);
        text.push('\n');
        count += 1;
    }
    let path = out.join("results.jsonl");
    write_atomic(&path, text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(count)
}

#[derive(Debug, Serialize)]
struct FailedFrame {
    frame: String,
    error: String,
}

/// DIR/summary.json.
#[derive(Debug, Serialize)]
struct Summary {
    /// `[i, n]` with --shard.
    shard: Option<[usize; 2]>,
    frames: usize,
    done: usize,
    skipped: usize,
    failed: usize,
    objects: usize,
    objects_ok: usize,
    failed_frames: Vec<FailedFrame>,
    seconds: f64,
    /// Frames run (not skipped) per second of wall time, after the models were loaded.
    images_per_s: f64,
    /// Records in results.jsonl after this run.
    records: usize,
}

impl Summary {
    fn new(frames: &[FrameId], outcomes: &[FrameOutcome], seconds: f64, records: usize, shard: Option<(usize, usize)>) -> Self {
        let mut summary = Summary {
            shard: shard.map(|(i, n)| [i, n]),
            frames: frames.len(),
            done: 0,
            skipped: 0,
            failed: 0,
            objects: 0,
            objects_ok: 0,
            failed_frames: Vec::new(),
            seconds,
            images_per_s: 0.0,
            records,
        };
        for (id, outcome) in frames.iter().zip(outcomes) {
            match outcome {
                FrameOutcome::Done { objects, ok } => {
                    summary.done += 1;
                    summary.objects += objects;
                    summary.objects_ok += ok;
                }
                FrameOutcome::Skipped => summary.skipped += 1,
                FrameOutcome::Failed(error) => {
                    summary.failed += 1;
                    summary.failed_frames.push(FailedFrame { frame: id.to_string(), error: error.clone() });
                }
            }
        }
        let run = summary.done + summary.failed;
        summary.images_per_s = if seconds > 0.0 { run as f64 / seconds } else { 0.0 };
        summary
    }

    fn print(&self, out: &Path, shard: Option<(usize, usize)>) {
        let shard = shard.map_or(String::new(), |(i, n)| format!(" (shard {i}/{n})"));
        println!(
            "batch{shard}: {} frames: {} done, {} skipped (already complete), {} failed; {} objects, {} with a pose",
            self.frames, self.done, self.skipped, self.failed, self.objects, self.objects_ok
        );
        println!("  {:.1} s, {:.2} images/s", self.seconds, self.images_per_s);
        for failed in &self.failed_frames {
            println!("  failed {}: {}", failed.frame, failed.error);
        }
        let results = out.join("results.jsonl");
        println!("wrote {} ({} records); evaluate with: msos eval {}", results.display(), self.records, results.display());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_bad_ones_are_explained() {
        assert_eq!(parse_shard("0/1").unwrap(), (0, 1));
        assert_eq!(parse_shard("3/4").unwrap(), (3, 4));
        for bad in ["4/4", "1", "a/b", "0/0", "-1/2"] {
            assert!(parse_shard(bad).unwrap_err().to_string().contains("0 ≤ i < n"), "{bad}");
        }
    }

    #[test]
    fn detections_source_parses_words_and_folders() {
        assert_eq!(DetectionsSource::parse("gt").unwrap(), DetectionsSource::Gt);
        assert_eq!(DetectionsSource::parse("model").unwrap(), DetectionsSource::Model);
        let dir = tempfile::tempdir().unwrap();
        let text = dir.path().display().to_string();
        assert_eq!(DetectionsSource::parse(&text).unwrap(), DetectionsSource::Dir(dir.path().to_path_buf()));
        assert!(DetectionsSource::parse("no/such/dir").unwrap_err().to_string().contains("not `gt`, `model` or a folder"));
    }
}
