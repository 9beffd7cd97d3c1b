//! `msos batch` as a library function: [`run_batch`] runs the pipeline over the frames of a
//! NOCS-layout split, frames in parallel with the models loaded once, and writes per frame the
//! outputs and one benchmark record, then `results.jsonl` and the summary, as its
//! [`BatchConfig`] says ([`super::config`]).
//!
//! Resume and shards compose through the per-frame record files: a frame is complete when its
//! record exists (it is written last, in the same all-or-nothing set as the frame's outputs),
//! and `results.jsonl` is rebuilt from all records in the folder at the end of every run. The
//! settings that decide the records are stored as `batch.json`; a later run into the folder
//! must match them, so `results.jsonl` never mixes two kinds of run.
//!
//! Runs into one folder at once are safe where they compose and refused where they would not
//! ([`super::out_dir`]): shards of one split run side by side (a Slurm array), each shard once;
//! a whole-split run excludes every other run. `results.jsonl` is rebuilt under its own lock,
//! so the last run to finish writes every record. A full disk stops the run with a clear error
//! (no frame after it is tried, no record is half-written); `--resume` finishes it.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::{
    eval_record, frame_depth_map, frame_nocs_map, frame_seed, gt_detections, match_detections, object_metrics, GtMatching,
    ObjectMetricsConfig,
};
use crate::dataset::frame::{read_frame, DepthChoice, Frame, GtChoice, ReadOptions};
use crate::dataset::layout::{list_frames, DatasetSpec, FrameId};
use crate::dataset::obj_models::read_model_mesh;
use crate::eval::depth::DepthMetricsConfig;
use crate::eval::record::{parse_line, ImageRecord};
use super::index::{write_index, IndexInputs};
use crate::geometry::shape::ShapeMetricsConfig;
use crate::geometry::TriMesh;
use crate::io::atomic::{write_all_atomic, write_atomic};
use crate::io::detections::DetectionOptions;
use crate::io::prediction::prediction_json;
use crate::pipeline::detector::{read_file_detections, Detection, DetectorConfig};
use crate::pipeline::predict::outputs::{output_files, prediction_record, OutputNames, OutputOptions, RunInfo};
use crate::pipeline::predict::rgbod::{depth_points_from_map, mark_missing_depth_points};
use crate::pipeline::predict::{predict_image, DetectorChoice, LoadedModels, ModelsRequest, Networks, PredictConfig, PredictModes};
use crate::pipeline::PipelineError;
use super::config::{context, BatchConfig, BatchOutputs, DetectionsSource};
use super::out_dir::{check_out_dir_unchanged, lock_file, lock_out_dir, prepare_out_dir, remove_stale_temporaries, LockKind};

/// What one frame came to.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameOutcome {
    /// Run: its objects and how many got a pose.
    Done { objects: usize, ok: usize },
    /// Left alone: `resume` and its record exists.
    Skipped,
    /// Could not be read or run; the reason. The other frames go on.
    Failed(String),
}

/// Everything the frames share (read-only, so the frames can run in parallel).
struct Shared<'a> {
    config: &'a BatchConfig,
    models: LoadedModels,
    predict: PredictConfig,
}

fn frames_dir(out: &Path, id: &FrameId) -> PathBuf {
    out.join("frames").join(&id.scene)
}

fn record_path(out: &Path, id: &FrameId) -> PathBuf {
    out.join("records").join(&id.scene).join(format!("{}.json", id.frame))
}

/// Runs the batch: prepares the output folder (`batch.json`), loads ONNX Runtime and the models,
/// runs this shard's frames in parallel (each reported to `on_frame` when done), rebuilds
/// `results.jsonl` and writes the summary (`summary.json`, `summary_shard<i>of<n>.json` with a
/// shard). A frame that fails is counted in the summary, not an error.
pub fn run_batch(config: &BatchConfig, on_frame: &(dyn Fn(&FrameId, &FrameOutcome) + Sync)) -> Result<BatchSummary, PipelineError> {
    let mine = config.shard_frames();
    std::fs::create_dir_all(&config.out).map_err(context(format!("cannot create the output folder {}", config.out.display())))?;
    let _lock = lock_out_dir(&config.out, config.shard)?;
    remove_stale_temporaries(&config.out, config.shard.is_none());
    prepare_out_dir(&config.out, &config.manifest())?;
    let models = LoadedModels::load(&ModelsRequest {
        runtime: &config.runtime,
        dir: &config.models,
        refine: config.refine,
        detector: DetectorChoice::new(config.detections == DetectionsSource::Model, config.detector.as_deref()),
    })?;
    let predict = PredictConfig { mirror_tta: config.mirror_tta, ..models.predict_config(config.seed) };
    let shared = Shared { config, models, predict };

    let start = Instant::now();
    // Set by the first frame that finds the disk full: the frames after it are not tried.
    let disk_full = AtomicBool::new(false);
    let outcomes: Vec<Option<FrameOutcome>> = mine
        .par_iter()
        .map(|id| {
            if disk_full.load(Ordering::Relaxed) {
                return None;
            }
            let outcome = if config.resume && record_path(&config.out, id).is_file() {
                FrameOutcome::Skipped
            } else {
                match run_frame(&shared, id) {
                    Ok((objects, ok)) => FrameOutcome::Done { objects, ok },
                    Err(PipelineError::StorageFull(_)) => {
                        disk_full.store(true, Ordering::Relaxed);
                        return None;
                    }
                    Err(err) => FrameOutcome::Failed(err.to_string()),
                }
            };
            on_frame(id, &outcome);
            Some(outcome)
        })
        .collect();
    let seconds = start.elapsed().as_secs_f64();
    if disk_full.into_inner() {
        let written = outcomes.iter().filter(|o| matches!(o, Some(FrameOutcome::Done { .. }))).count();
        let left = outcomes.iter().filter(|o| o.is_none()).count();
        return Err(PipelineError::StorageFull(format!(
            "the disk holding {} is full: stopped after {written} frames of this run were written completely; {left} frames are left \
             (no record is half-written). Free some space and run the same command with --resume to finish them",
            config.out.display()
        )));
    }
    let outcomes: Vec<FrameOutcome> = outcomes.into_iter().map(|o| o.expect("every frame ran: the disk was not full")).collect();
    check_out_dir_unchanged(&config.out, &config.manifest())?;

    // One run at a time rebuilds results.jsonl and index.html (shards end in any order; the last
    // one's files hold every record).
    let _gathering = lock_file(&config.out.join(".msos-gather.lock"), LockKind::ExclusiveWait)?;
    let (frames, records) = gather_results(&config.out, &frames_for_results(&config.spec)?)?;
    let summary = BatchSummary::new(&mine, &outcomes, seconds, records.len(), config.shard);
    let path = config.out.join(summary.file_name());
    let json = serde_json::to_string_pretty(&summary).map_err(|err| PipelineError::Batch(format!("cannot encode the summary: {err}")))? + "\n";
    write_atomic(&path, json.as_bytes()).map_err(context(format!("cannot write {}", path.display())))?;
    let settings = serde_json::to_string(&config.manifest()).map_err(|err| PipelineError::Batch(format!("cannot encode the settings: {err}")))?;
    write_index(&config.out, &IndexInputs { summary: &summary, settings: &settings, records: &records, frames: &frames })?;
    Ok(summary)
}

/// The frames whose records make results.jsonl: the whole split (not only this run's limit or
/// shard: records of earlier runs with the same settings count too), in the split's order. The
/// split is listed again (it was listed when the run began); if that now fails, the run says so
/// rather than rebuild results.jsonl from fewer frames.
fn frames_for_results(spec: &DatasetSpec) -> Result<Vec<FrameId>, PipelineError> {
    list_frames(spec).map_err(context(format!(
        "listing the frames of {} again to rebuild results.jsonl (the frames' records are written; `--resume` rebuilds it)",
        spec.split_dir.display()
    )))
}

fn missing(what: &str) -> PipelineError {
    PipelineError::Batch(what.to_owned())
}

/// One frame, start to end; returns (objects, objects with a pose).
fn run_frame(cx: &Shared<'_>, id: &FrameId) -> Result<(usize, usize), PipelineError> {
    let config = cx.config;
    let paths = config.spec.frame_paths(id);
    let need_depth = config.observed_depth || config.rgb_od;
    let have_depth = paths.depth.is_file() || paths.composed_depth.as_ref().is_some_and(|p| p.is_file());
    let options = ReadOptions {
        coord: config.gt_nocs,
        // Depth is read when a mode needs it (then missing is an error) or for the depth metrics.
        depth: if need_depth || have_depth { DepthChoice::PreferComposed } else { DepthChoice::Skip },
        gt: GtChoice::Required,
    };
    let frame = read_frame(&config.spec, id, &options).map_err(context("reading the frame"))?;
    let size = frame.size();

    let (detections, matching, source) = match &config.detections {
        DetectionsSource::Gt => (gt_detections(&frame), GtMatching::ByIndex, "gt".to_owned()),
        DetectionsSource::Model => {
            let detector = cx.models.detector.as_ref().ok_or_else(|| missing("the detector is not loaded"))?;
            let settings = DetectorConfig { score_threshold: config.score_threshold, ..DetectorConfig::default() };
            let found = detector.detect(frame.color.as_raw(), size.width, size.height, &settings).map_err(context("running the detector"))?;
            (found, GtMatching::ByMaskIou { min_iou: 0.5 }, "detector".to_owned())
        }
        DetectionsSource::Dir(dir) => {
            let path = detections_file(dir, id)?;
            let (found, _) = read_file_detections(&path, size, &DetectionOptions::default()).map_err(context("reading the detections"))?;
            (found, GtMatching::ByMaskIou { min_iou: 0.5 }, path.display().to_string())
        }
    };

    let depth_map = frame_depth_map(&frame);
    let depth_path = frame.depth.as_ref().map(|d| if d.composed { paths.composed_depth.clone().unwrap_or_default() } else { paths.depth.clone() });
    let nocs_map = if config.gt_nocs { Some(frame_nocs_map(&frame).ok_or_else(|| missing("the frame has no coord image"))?) } else { None };
    let depth_points = if config.rgb_od {
        let depth = depth_map.as_ref().ok_or_else(|| missing("--rgb-od needs the frame's depth"))?;
        depth_points_from_map(&detections, depth)?
    } else {
        Vec::new()
    };
    let observed = if config.observed_depth { Some(depth_map.as_ref().ok_or_else(|| missing("--depth observed needs the frame's depth"))?) } else { None };
    let modes = PredictModes::from_maps(observed, nocs_map.as_ref());
    let networks: &dyn Networks = &cx.models.networks;
    let mut prediction = predict_image(networks, &frame.color, &frame.intrinsics, &detections, &depth_points, &modes, &cx.predict)?;
    if config.rgb_od {
        let missing: Vec<Option<String>> =
            depth_points.iter().map(|p| p.is_none().then(|| "no pixel of its mask has a reading in the frame's depth".to_owned())).collect();
        mark_missing_depth_points(&mut prediction.objects, &missing);
    }

    let matches = match_detections(&detections, &frame, matching);
    let gt_meshes = if config.shape_samples > 0 { gt_meshes(config, &frame) } else { Vec::new() };
    let image_id = id.to_string();
    let metrics_config = ObjectMetricsConfig {
        shape: ShapeMetricsConfig { samples: config.shape_samples },
        depth: DepthMetricsConfig::default(),
        raster: cx.predict.raster,
        seed: frame_seed(config.seed, &image_id),
    };
    let metrics = object_metrics(&prediction, &frame, &matches, &gt_meshes, &metrics_config);
    let record = eval_record(&frame, &prediction, &metrics)?;
    let line = record.to_json_line().map_err(context("encoding the record"))? + "\n";

    let out_dir = frames_dir(&config.out, id);
    let names = OutputNames { stem: id.frame.clone() };
    let info = RunInfo {
        image: paths.color.display().to_string(),
        intrinsics_source: "dataset".to_owned(),
        warnings: Vec::new(),
        detections: source,
        sparse_depth: config.rgb_od.then(|| depth_path.as_ref().map(|p| p.display().to_string())).flatten(),
        observed_depth: config.observed_depth.then(|| depth_path.as_ref().map(|p| p.display().to_string())).flatten(),
        gt_nocs: config.gt_nocs.then(|| paths.coord.display().to_string()),
        seed: config.seed,
        timings_ms: Default::default(),
    };
    let mut files = match config.outputs {
        BatchOutputs::All | BatchOutputs::Html => {
            let masks: Vec<&[bool]> = detections.iter().map(|d: &Detection| d.mask.as_slice()).collect();
            let options = OutputOptions { raster: cx.predict.raster, html: config.outputs == BatchOutputs::Html };
            output_files(&prediction, &frame.color, &masks, &names, &out_dir, &info, &options)?
        }
        BatchOutputs::Json => {
            let json = prediction_json(&prediction_record(&prediction, &names, &info)).map_err(context("encoding the prediction"))?;
            vec![(out_dir.join(names.json()), json.into_bytes())]
        }
        BatchOutputs::None => Vec::new(),
    };
    let record_file = record_path(&config.out, id);
    files.push((record_file.clone(), line.into_bytes()));
    for dir in files.iter().filter_map(|(p, _)| p.parent()) {
        std::fs::create_dir_all(dir).map_err(|err| storage_full_or(err, format!("cannot create {}", dir.display())))?;
    }
    write_all_atomic(&files).map_err(|err| match err {
        crate::io::IoError::Write { path, source } => storage_full_or(source, format!("writing the frame's outputs (none were written): cannot write {}", path.display())),
        other => context("writing the frame's outputs (none were written)")(other),
    })?;
    let ok = prediction.objects.iter().filter(|o| o.is_ok()).count();
    Ok((prediction.objects.len(), ok))
}

/// [`PipelineError::StorageFull`] when `err` says the disk or quota is full, else `what: err`.
fn storage_full_or(err: std::io::Error, what: String) -> PipelineError {
    if matches!(err.kind(), std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded) {
        PipelineError::StorageFull(format!("{what}: {err}"))
    } else {
        context(what)(err)
    }
}

/// The detections file of a frame in a `--detections DIR`.
fn detections_file(dir: &Path, id: &FrameId) -> Result<PathBuf, PipelineError> {
    let nested = dir.join(&id.scene).join(format!("{}.json", id.frame));
    let flat = dir.join(format!("{}_{}.json", id.scene, id.frame));
    [&nested, &flat].into_iter().find(|p| p.is_file()).cloned().ok_or_else(|| {
        PipelineError::Batch(format!("no detections file for frame {id}: neither {} nor {}", nested.display(), flat.display()))
    })
}

/// The GT meshes (NOCS object frame) of the frame's instances, from the layout's `obj_models/`
/// ([`read_model_mesh`]); `None` where a mesh cannot be read (that object then has no shape
/// metrics; `msos eval` counts how many predictions carry them).
fn gt_meshes(config: &BatchConfig, frame: &Frame) -> Vec<Option<TriMesh>> {
    frame.instances.iter().map(|instance| read_model_mesh(&config.spec, instance).ok()).collect()
}

/// Rewrites DIR/results.jsonl from the record files of `frames` (in that order), each checked
/// by the evaluation's own parser; returns the frames that have one and their records.
fn gather_results(out: &Path, frames: &[FrameId]) -> Result<(Vec<FrameId>, Vec<ImageRecord>), PipelineError> {
    let mut text = String::new();
    let (mut found, mut records) = (Vec::new(), Vec::new());
    for id in frames {
        let path = record_path(out, id);
        if !path.is_file() {
            continue;
        }
        let line = std::fs::read_to_string(&path).map_err(context(format!("cannot read {}", path.display())))?;
        let line = line.trim();
        let record = parse_line(line, &path, 1).map_err(context(format!("{} is not a valid record; delete it and run the frame again", path.display())))?;
        text.push_str(line);
        text.push('\n');
        found.push(id.clone());
        records.push(record);
    }
    let path = out.join("results.jsonl");
    write_atomic(&path, text.as_bytes()).map_err(context(format!("cannot write {}", path.display())))?;
    Ok((found, records))
}

/// A frame that failed, with the reason.
#[derive(Debug, Clone, Serialize)]
pub struct FailedFrame {
    pub frame: String,
    pub error: String,
}

/// DIR/summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct BatchSummary {
    /// `[i, n]` with a shard.
    pub shard: Option<[usize; 2]>,
    pub frames: usize,
    pub done: usize,
    pub skipped: usize,
    pub failed: usize,
    pub objects: usize,
    pub objects_ok: usize,
    pub failed_frames: Vec<FailedFrame>,
    pub seconds: f64,
    /// Frames run (not skipped) per second of wall time, after the models were loaded.
    pub images_per_s: f64,
    /// Records in results.jsonl after this run.
    pub records: usize,
}

impl BatchSummary {
    fn new(frames: &[FrameId], outcomes: &[FrameOutcome], seconds: f64, records: usize, shard: Option<(usize, usize)>) -> Self {
        let mut summary = BatchSummary {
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

    /// `summary.json`, or `summary_shard<i>of<n>.json` for a shard.
    /// `" (shard i/n)"` with a shard, else empty.
    pub fn summary_shard_text(&self) -> String {
        self.shard.map_or(String::new(), |[i, n]| format!(" (shard {i}/{n})"))
    }

    /// A summary of `frames` frames, `done` done and `failed` failed (frame k fails with
    /// "frame k failed"), for tests of what reads summaries.
    #[cfg(test)]
    pub(crate) fn for_tests(frames: usize, done: usize, failed: usize) -> Self {
        Self {
            shard: None,
            frames,
            done,
            skipped: frames - done - failed,
            failed,
            objects: 0,
            objects_ok: 0,
            failed_frames: (0..failed)
                .map(|k| FailedFrame { frame: FrameId::synth(0, k as u32).to_string(), error: format!("frame {k} failed") })
                .collect(),
            seconds: 0.0,
            images_per_s: 0.0,
            records: done,
        }
    }

    pub fn file_name(&self) -> String {
        match self.shard {
            Some([i, n]) => format!("summary_shard{i}of{n}.json"),
            None => "summary.json".to_owned(),
        }
    }
}
