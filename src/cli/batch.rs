//! `msos batch`: `msos predict` over a split of a NOCS-layout data set (CAMERA25, REAL275,
//! `msos synth` output). The command line, the progress bar and the printed summary; the run
//! itself (frames, records, `results.jsonl`, resume and shards) is [`crate::pipeline::batch::run`].

use std::path::{Path, PathBuf};

use super::predict::{DepthArg, NocsArg};
use super::progress::progress_bar;
use super::ExitCode;
use crate::pipeline::batch::index::INDEX_FILE;
use crate::dataset::DatasetKind;
use crate::pipeline::batch::config::{BatchConfig, BatchOutputs, BatchRequest};
use crate::pipeline::batch::run::{run_batch, BatchSummary, FrameOutcome};
use crate::pipeline::runtime::{Device, RuntimeConfig};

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
///   index.html, plots/        open it in a browser: the summary, msos eval's table of
///                             results.jsonl (--iou legacy) and its plots, a row per frame
///                             linking its outputs (its page with --outputs html)
/// Every file is written atomically. A frame that cannot be read or run is logged, counted
/// and left out; the others go on. A full disk stops the run (no record is half-written): free
/// space and rerun the same command with --resume.
///
/// Runs into one DIR at once: shards (--shard i/n) run side by side, each shard once (a Slurm
/// array: scripts/slurm/submit.sh N ROOT SPLIT DIR [options] queues one with --resume and a
/// gather job after it); a run without --shard runs alone. Another run is refused with an error
/// naming the lock it found; locks go with their process, so a killed run leaves none.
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
    /// Which per-frame outputs to write besides the record: `all` (as msos predict --no-html:
    /// JSON, .glb meshes, depth and overlay PNGs), `html` (`all` and the page per frame,
    /// frames/<scene>/<frame>.html, about 1 MB each), `json` (the JSON only) or `none`.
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
    /// Mirror test-time augmentation: run the MSOS network on each crop and on its mirror image
    /// and average the two answers (voxels mirrored back, depth and radius as geometric means).
    /// Exact for this network, which cannot see where its crop was cut (models/README.md, "Mirror
    /// augmentation"); the MSOS network then runs on twice the crops.
    #[arg(long)]
    pub mirror_tta: bool,
    /// Folder with msos.onnx, nocs.onnx, refine.onnx and detector.onnx (default: $MSOS_MODELS, ./models,
    /// the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// With --detections model: the detector to use instead of the models folder's
    /// detector.onnx (e.g. models/detector1/detector.onnx, the first detector; recorded in
    /// batch.json).
    #[arg(long, value_name = "FILE")]
    pub detector: Option<PathBuf>,
    /// With --detections model: keep detections scoring at least this (0..1; default: the
    /// model's own threshold, 0.45 for the shipped detector/2; recorded in batch.json).
    #[arg(long, value_name = "SCORE", value_parser = super::parse_score_threshold)]
    pub score_threshold: Option<f32>,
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

/// `--layout`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LayoutArg {
    Synth,
    Camera25,
    Real275,
}

/// `--outputs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputsArg {
    All,
    Html,
    Json,
    None,
}

impl From<LayoutArg> for DatasetKind {
    fn from(arg: LayoutArg) -> Self {
        match arg {
            LayoutArg::Synth => Self::Synth,
            LayoutArg::Camera25 => Self::Camera25,
            LayoutArg::Real275 => Self::Real275,
        }
    }
}

impl From<OutputsArg> for BatchOutputs {
    fn from(arg: OutputsArg) -> Self {
        match arg {
            OutputsArg::All => Self::All,
            OutputsArg::Html => Self::Html,
            OutputsArg::Json => Self::Json,
            OutputsArg::None => Self::None,
        }
    }
}

/// The raw settings of the command line, for [`BatchConfig::new`] to check.
fn request(args: BatchArgs) -> BatchRequest {
    BatchRequest {
        root: args.root,
        split: args.split,
        out: args.out,
        layout: args.layout.map(DatasetKind::from),
        detections: args.detections,
        observed_depth: args.depth == DepthArg::Observed,
        gt_nocs: args.nocs == NocsArg::Gt,
        rgb_od: args.rgb_od,
        outputs: args.outputs.into(),
        shard: args.shard,
        resume: args.resume,
        limit: args.limit,
        seed: args.seed,
        shape_samples: args.shape_samples,
        refine: !args.no_refine,
        mirror_tta: args.mirror_tta,
        models: args.models,
        detector: args.detector,
        score_threshold: args.score_threshold,
        runtime: RuntimeConfig { library_path: args.ort_lib, threads: None, device: args.device },
    }
}

pub fn run(args: BatchArgs) -> anyhow::Result<ExitCode> {
    let config = BatchConfig::new(request(args))?;
    let progress = progress_bar(config.shard_frames().len() as u64, "frames");
    let summary = run_batch(&config, &|id, outcome| {
        if let FrameOutcome::Failed(message) = outcome {
            progress.suspend(|| eprintln!("frame {id} failed: {message}"));
        }
        progress.inc(1);
    });
    progress.finish_and_clear();
    let summary = summary?;
    print_summary(&summary, &config.out);
    Ok(if summary.failed > 0 { ExitCode::PartialFailure } else { ExitCode::Success })
}

fn print_summary(summary: &BatchSummary, out: &Path) {
    let shard = summary.summary_shard_text();
    println!(
        "batch{shard}: {} frames: {} done, {} skipped (already complete), {} failed; {} objects, {} with a pose",
        summary.frames, summary.done, summary.skipped, summary.failed, summary.objects, summary.objects_ok
    );
    println!("  {:.1} s, {:.2} images/s", summary.seconds, summary.images_per_s);
    for failed in &summary.failed_frames {
        println!("  failed {}: {}", failed.frame, failed.error);
    }
    let results = out.join("results.jsonl");
    println!("wrote {} ({} records); evaluate with: msos eval {}", results.display(), summary.records, results.display());
    println!("open {} in a browser: the summary, the benchmark table and plots, and the frames", out.join(INDEX_FILE).display());
}
