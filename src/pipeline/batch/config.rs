//! `msos batch`'s settings: [`BatchRequest`] as a command line gives them (text and options),
//! [`BatchConfig`] once checked (layout found, frames listed, detections source and shard
//! parsed), and the [`Manifest`] that a run stores as `batch.json` so that a later run into
//! the same folder must match it.

use std::error::Error;
use std::fmt::Display;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::dataset::layout::{list_frames, DatasetKind, DatasetSpec, FrameId};
use crate::pipeline::detector::check_score_threshold;
use crate::pipeline::error::with_context;
use crate::pipeline::models::default_models_dir;
use crate::pipeline::runtime::{Device, RuntimeConfig};
use crate::pipeline::PipelineError;

/// Which per-frame outputs to write besides the record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchOutputs {
    /// As `msos predict --no-html`: JSON, .glb meshes, depth and overlay PNGs.
    All,
    /// `All` and the page per frame (`<frame>.html`, about 1 MB each: three.js is in every page).
    Html,
    /// The JSON only.
    Json,
    /// The record only.
    None,
}

/// Where the detections come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DetectionsSource {
    /// The frame's GT instances.
    Gt,
    /// The shipped detector.
    Model,
    /// A folder of per-frame detection files.
    Dir(PathBuf),
}

impl DetectionsSource {
    /// `gt`, `model`, or an existing folder.
    pub fn parse(text: &str) -> Result<Self, PipelineError> {
        match text {
            "gt" => Ok(Self::Gt),
            "model" => Ok(Self::Model),
            _ => {
                let dir = PathBuf::from(text);
                if !dir.is_dir() {
                    return Err(PipelineError::Batch(format!("--detections {text}: not `gt`, `model` or a folder of per-frame detection files")));
                }
                Ok(Self::Dir(dir))
            }
        }
    }

    pub(super) fn describe(&self) -> String {
        match self {
            Self::Gt => "gt".to_owned(),
            Self::Model => "model".to_owned(),
            Self::Dir(dir) => dir.display().to_string(),
        }
    }
}

/// A batch run's settings as given (the command line's), before [`BatchConfig::new`] checks
/// them and fills in the defaults.
#[derive(Debug, Clone)]
pub struct BatchRequest {
    pub root: PathBuf,
    pub split: String,
    pub out: PathBuf,
    /// `None`: found from what `root` holds.
    pub layout: Option<DatasetKind>,
    /// `gt`, `model` or a folder.
    pub detections: String,
    /// Solve the pose against the frame's depth.
    pub observed_depth: bool,
    /// The frame's coord image instead of the NOCS network.
    pub gt_nocs: bool,
    pub rgb_od: bool,
    pub outputs: BatchOutputs,
    /// `i/n`.
    pub shard: Option<String>,
    pub resume: bool,
    pub limit: Option<usize>,
    pub seed: u64,
    pub shape_samples: usize,
    pub refine: bool,
    /// [`crate::pipeline::predict::PredictConfig::mirror_tta`].
    pub mirror_tta: bool,
    /// `None`: [`default_models_dir`].
    pub models: Option<PathBuf>,
    /// With [`DetectionsSource::Model`]: the detector file instead of the folder's `detector.onnx`.
    pub detector: Option<PathBuf>,
    /// With [`DetectionsSource::Model`]: keep detections scoring at least this instead of the
    /// model's own threshold ([`crate::pipeline::detector::DetectorConfig::score_threshold`]).
    pub score_threshold: Option<f32>,
    pub runtime: RuntimeConfig,
}

/// A batch run's validated settings: the layout is known (`spec.kind`), the split's frames are
/// listed, the detections source and shard are parsed.
#[derive(Debug, Clone)]
pub struct BatchConfig {
    pub root: PathBuf,
    pub split: String,
    pub out: PathBuf,
    pub spec: DatasetSpec,
    pub detections: DetectionsSource,
    pub observed_depth: bool,
    pub gt_nocs: bool,
    pub rgb_od: bool,
    pub outputs: BatchOutputs,
    /// `(i, n)`, `0 ≤ i < n`.
    pub shard: Option<(usize, usize)>,
    pub resume: bool,
    pub seed: u64,
    pub shape_samples: usize,
    pub refine: bool,
    pub mirror_tta: bool,
    pub models: PathBuf,
    /// The detector file instead of `models/detector.onnx` (only with [`DetectionsSource::Model`]).
    pub detector: Option<PathBuf>,
    /// The detector's score threshold instead of the model's own (only with
    /// [`DetectionsSource::Model`]; in `[0, 1]`).
    pub score_threshold: Option<f32>,
    pub runtime: RuntimeConfig,
    /// The split's frames after `--limit`, in the split's order.
    pub frames: Vec<FrameId>,
}

impl BatchConfig {
    /// Checks a request and lists its frames. Errors name the flag or the folder at fault.
    pub fn new(request: BatchRequest) -> Result<Self, PipelineError> {
        let spec = DatasetSpec::open(&request.root, &request.split, request.layout)
            .map_err(context(format!("data set {}", request.root.display())))?;
        let detections = DetectionsSource::parse(&request.detections)?;
        if let Some(path) = &request.detector
            && detections != DetectionsSource::Model
        {
            return Err(PipelineError::Batch(format!("--detector {} is only used with --detections model", path.display())));
        }
        if let Some(t) = request.score_threshold {
            if detections != DetectionsSource::Model {
                return Err(PipelineError::Batch(format!("--score-threshold {t} is only used with --detections model")));
            }
            check_score_threshold(t).map_err(|problem| PipelineError::Batch(format!("--score-threshold: {problem}")))?;
        }
        let shard = request.shard.as_deref().map(parse_shard).transpose()?;
        let mut frames = list_frames(&spec).map_err(context(format!("listing the frames of split {}", request.split)))?;
        if let Some(limit) = request.limit {
            frames.truncate(limit);
        }
        Ok(Self {
            models: request.models.unwrap_or_else(default_models_dir),
            detector: request.detector,
            score_threshold: request.score_threshold,
            root: request.root,
            split: request.split,
            out: request.out,
            spec,
            detections,
            observed_depth: request.observed_depth,
            gt_nocs: request.gt_nocs,
            rgb_od: request.rgb_od,
            outputs: request.outputs,
            shard,
            resume: request.resume,
            seed: request.seed,
            shape_samples: request.shape_samples,
            refine: request.refine,
            mirror_tta: request.mirror_tta,
            runtime: request.runtime,
            frames,
        })
    }

    /// The frames this run (its shard) is responsible for, in the split's order.
    pub fn shard_frames(&self) -> Vec<FrameId> {
        let (index, count) = self.shard.unwrap_or((0, 1));
        self.frames.iter().enumerate().filter(|(k, _)| k % count == index).map(|(_, id)| id.clone()).collect()
    }

    pub(super) fn manifest(&self) -> Manifest {
        Manifest {
            schema: MANIFEST_SCHEMA.to_owned(),
            root: self.root.display().to_string(),
            layout: self.spec.kind,
            split: self.split.clone(),
            detections: self.detections.describe(),
            depth: if self.observed_depth { "observed" } else { "rendered" }.to_owned(),
            nocs: if self.gt_nocs { "gt" } else { "model" }.to_owned(),
            rgb_od: self.rgb_od,
            refine: self.refine,
            mirror_tta: self.mirror_tta,
            seed: self.seed,
            shape_samples: self.shape_samples,
            models: self.models.display().to_string(),
            detector: self.detector.as_ref().map(|p| p.display().to_string()),
            score_threshold: self.score_threshold,
            device: (self.runtime.device != Device::Cpu).then(|| self.runtime.device.to_string()),
        }
    }
}

/// The settings that decide a run's records: stored as DIR/batch.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Manifest {
    schema: String,
    root: String,
    layout: DatasetKind,
    split: String,
    detections: String,
    depth: String,
    nocs: String,
    rgb_od: bool,
    refine: bool,
    /// `--mirror-tta`; absent when off (and from folders written before it existed).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    mirror_tta: bool,
    seed: u64,
    shape_samples: usize,
    models: String,
    /// `--detector`; absent from folders written before it existed (and without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    detector: Option<String>,
    /// `--score-threshold`; absent when the model's own threshold is used (and from older folders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    score_threshold: Option<f32>,
    /// `--device` when not the CPU (a GPU's arithmetic differs in the last bits, so a resume
    /// on another device is refused); absent for CPU runs and older folders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    device: Option<String>,
}

const MANIFEST_SCHEMA: &str = "msos.batch/1";

/// An error with what was being done, and its sources, as one line: `what: error: source…`.
pub(super) fn context<E: Error>(what: impl Display) -> impl FnOnce(E) -> PipelineError {
    with_context(PipelineError::Batch, what)
}

/// `--shard i/n`.
fn parse_shard(text: &str) -> Result<(usize, usize), PipelineError> {
    let parsed = text.split_once('/').and_then(|(i, n)| Some((i.trim().parse::<usize>().ok()?, n.trim().parse::<usize>().ok()?)));
    match parsed {
        Some((i, n)) if n >= 1 && i < n => Ok((i, n)),
        _ => Err(PipelineError::Batch(format!("--shard {text}: expected i/n with 0 ≤ i < n, e.g. 0/4"))),
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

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

    #[test]
    fn errors_carry_their_context_and_sources() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let err = context::<crate::io::IoError>("reading the frame")(crate::io::IoError::Read { path: "a.png".into(), source: io });
        assert_eq!(err.to_string(), "reading the frame: cannot read a.png: gone");
    }

    /// A request for the split `val` of `root` with GT detections and nothing else, into `out`.
    fn gt_request(root: &Path, out: PathBuf, runtime: RuntimeConfig) -> BatchRequest {
        BatchRequest {
            root: root.to_path_buf(),
            split: "val".into(),
            out,
            layout: None,
            detections: "gt".into(),
            observed_depth: false,
            gt_nocs: false,
            rgb_od: false,
            outputs: BatchOutputs::None,
            shard: None,
            resume: false,
            limit: None,
            seed: 0,
            shape_samples: 0,
            refine: true,
            mirror_tta: false,
            models: None,
            detector: None,
            score_threshold: None,
            runtime,
        }
    }

    #[test]
    fn a_missing_split_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let request = gt_request(dir.path(), dir.path().join("out"), RuntimeConfig::default());
        let err = BatchConfig::new(request).unwrap_err().to_string();
        assert!(err.contains("cannot tell the layout") && err.contains("give --layout"), "{err}");
    }

    #[test]
    fn batch_json_records_a_gpu_device_and_cpu_folders_stay_as_they_were() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        crate::synth::generate::generate(&crate::synth::generate::SynthConfig::new(1, 1, 3, "val", crate::geometry::Intrinsics::real275()), &data, &|| {}).unwrap();
        let manifest = |device| {
            let request = gt_request(&data, dir.path().join("out"), RuntimeConfig { device, ..RuntimeConfig::default() });
            BatchConfig::new(request).unwrap().manifest()
        };
        let (cpu, gpu) = (manifest(Device::Cpu), manifest(Device::Cuda { id: 1 }));
        let cpu_json = serde_json::to_value(&cpu).unwrap();
        assert!(cpu_json.get("device").is_none(), "a CPU run writes batch.json as before: {cpu_json}");
        assert_eq!(serde_json::to_value(&gpu).unwrap()["device"], "cuda:1");
        // A folder written on one device is not resumed on another (batch.json must match).
        assert_ne!(cpu, gpu);
        let old: Manifest = serde_json::from_value(cpu_json).unwrap();
        assert_eq!(old, cpu);
    }
}
