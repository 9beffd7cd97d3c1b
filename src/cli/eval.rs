//! `msos eval`: the NOCS category-level pose and size benchmark on JSON Lines result records.

use std::path::PathBuf;

use anyhow::Context;

use crate::eval::plot::{PlotConfig, write_plots};
use crate::eval::report::{text_table, to_json};
use crate::eval::{EvalConfig, evaluate, read_records};
use crate::geometry::boxes::IouMode;
use crate::io::atomic::write_atomic;

/// Which 3D IoU decides the IoU matches (and so which pairs enter the pose stage).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum IouArg {
    /// The NOCS/SPD code as published: its min/max runs over the wrong array axis, so it is an
    /// 8-dimensional box IoU that depends on where the boxes sit. Use it to compare with papers
    /// of 2019–2021 (NOCS, SPD, SGPA, ...), which all report with it.
    Legacy,
    /// The fix: IoU of the camera-frame axis-aligned boxes of the 8 transformed corners.
    Aabb,
    /// The exact IoU of the two oriented 3D boxes.
    Oriented,
}

impl From<IouArg> for IouMode {
    fn from(arg: IouArg) -> Self {
        match arg {
            IouArg::Legacy => IouMode::Legacy,
            IouArg::Aabb => IouMode::Aabb,
            IouArg::Oriented => IouMode::Oriented,
        }
    }
}

/// Shown by `msos eval --help` after the options: what the numbers mean and how to get them.
const EVAL_HELP: &str = "\
What it computes:
  Per class and for the mean of the six classes (bottle, bowl, camera, can, laptop, mug), the
  AP at 3D IoU 25/50/75 % and at the pose limits 5°2cm, 5°5cm, 10°2cm, 10°5cm, 10°10cm,
  10° (any translation) and 10cm (any rotation). The numbers are those of the reference
  evaluation (SPD's compute_mAP, identical to NOCS's), bit for bit: predictions are matched to
  GT greedily by score and IoU per image and class; only pairs matched at IoU 0.1 enter the
  pose stage; bottle, bowl, can and mugs with a hidden handle are symmetric about their y axis;
  AP is VOC all-points, averaged over all six classes (a class with predictions but no GT makes
  its AP and the mean n/a).

Input, one image per line (JSON Lines):
  {\"image_id\": \"scene_1/0000\",
   \"gt_class_ids\": [1, 6], \"gt_RTs\": [4x4, ...], \"gt_scales\": [[sx, sy, sz], ...],
   \"gt_handle_visibility\": [1, 0],
   \"pred_class_ids\": [...], \"pred_scores\": [...], \"pred_RTs\": [...], \"pred_scales\": [...]}
  RTs are camera_from_object [[s*R | t], [0 0 0 1]] (OpenCV camera frame, metres, s = metric
  box diagonal); scales are the box extents in the normalised object frame (metric box =
  s * scales). Class ids: 1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug.
  Optional per prediction (numbers or null), summarised per class when present:
  pred_chamfer (m^2), pred_normal_consistency, pred_depth_rmse_m, pred_depth_rel,
  pred_depth_delta125.
  A bad line stops the run with its file, line and field named (exit code 1).

Examples:
  msos eval results.jsonl
  msos eval shard_*.jsonl --iou legacy --json metrics.json --plots plots/
";

// The subcommand's one-line summary is the doc comment of `Command::Eval` in mod.rs.
#[derive(Debug, clap::Args)]
#[command(after_long_help = EVAL_HELP)]
pub struct EvalArgs {
    /// Result files (JSON Lines); several files are merged, e.g. the shards of a batch run. An
    /// image id that appears twice is an error.
    #[arg(required = true, value_name = "RESULTS.jsonl")]
    pub results: Vec<PathBuf>,
    /// 3D IoU used for the IoU APs and for the IoU-0.1 gate of the pose stage. `legacy` gives
    /// the numbers published before ~2022; `aabb` and `oriented` are correct IoUs.
    #[arg(long, value_enum, default_value_t = IouArg::Aabb)]
    pub iou: IouArg,
    /// Also write every AP and accuracy (all thresholds, per class and mean) as JSON to FILE,
    /// in the layout of the reference's expected files; undefined values are null.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Also draw PNG curves into DIR: AP against the IoU threshold, the rotation limit and the
    /// translation limit, per class and mean (ap_iou.png, ap_rotation.png, ap_translation.png,
    /// and ap_curves.png with all three).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
}

pub fn run(args: EvalArgs) -> anyhow::Result<super::ExitCode> {
    let config = EvalConfig::with_mode(args.iou.into());
    let records = read_records(&args.results).context("reading the result records")?;
    let result = evaluate(&records.records, &config).context("evaluating")?;
    print!("{}", text_table(&result));
    if let Some(path) = &args.json {
        let json = to_json(&result)?;
        write_atomic(path, json.as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
        println!("\nwrote {}", path.display());
    }
    if let Some(dir) = &args.plots {
        let plots = write_plots(&result, dir, &PlotConfig::default()).context("drawing the plots")?;
        for file in plots.files {
            println!("wrote {}", file.display());
        }
    }
    Ok(super::ExitCode::Success)
}
