//! `msos crops`' run: a data set's frames cut into the training shards `scripts/train.py` reads
//! (safetensors, each written atomically) and the `meta.json` beside them, which records the
//! preprocessing constants the export copies into each model's metadata.
//!
//! Per shard of [`ShardsConfig::frames_per_shard`] frames: `crops_NNNN` (one row per GT
//! instance: the network input and every target, [`super::InstanceSample`]), `refine_NNNN` (row
//! for row with it: the refinement stage's coarse meshes and GT surfaces) and the detector's
//! `detector2_NNNN` (detector/2) or `detector_NNNN` (detector/1) frames. The tensor layout is
//! `msos crops --help`'s; the samples are cut by [`super`]'s functions, which use the inference
//! crop code.

use std::path::Path;

use rayon::prelude::*;

use super::detected_masks::{matched_masks, MIN_MATCH_IOU};
use super::{
    detector_sample, detector_sample_v2, instance_sample_with_mask, predicted_refine_sample, DetectorSample, DetectorSampleV2, InstanceSample, MaskSource,
    SampleConfig, Skip, MAX_DETECTOR_INSTANCES, REFINE_TARGET_SAMPLES,
};
use crate::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
use crate::dataset::layout::DatasetSpec;
use crate::dataset::obj_models::read_model_mesh;
use crate::dataset::FrameId;
use crate::io::atomic::write_atomic;
use crate::io::shards::Shard;
use crate::io::IoError;
use crate::pipeline::crop::{INPUT_CHANNELS, RGB_MEAN, RGB_STD};
use crate::pipeline::error::with_context;
use crate::pipeline::detector::DetectorConfig;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::models::msos::MsosModel;
use crate::pipeline::predict::shape::ShapeConfig;
use crate::pipeline::PipelineError;
use crate::synth::generate::PROVENANCE_FILE;

/// Which detector samples to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DetectorShards {
    /// detector/1: `image` f32 `[N,3,H,W]`, `labels` and `boundary` u8 `[N,H,W]`.
    V1,
    /// detector/2: the letterboxed canvas, instance map, classes and content size.
    V2,
    None,
}

impl DetectorShards {
    /// The name `meta.json` records (`detector_samples`), as the flag spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::V1 => "v1",
            Self::V2 => "v2",
            Self::None => "none",
        }
    }
}

/// What [`write_training_shards`] writes, and how.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShardsConfig {
    /// The per-instance samples' crop, voxel grid, size floor and voxel axes.
    pub sample: SampleConfig,
    pub detector: DetectorShards,
    /// The detector's working size (detector/1) or canvas (detector/2), width and height in
    /// pixels, multiples of 16.
    pub detector_size_px: (usize, usize),
    /// Write the per-instance shards (`crops_NNNN`; false: detector samples only, and the frames
    /// are read without coord maps).
    pub instances: bool,
    /// Write `refine_NNNN` beside each crops shard (only the refinement stage reads them; they
    /// are over a third of the bytes).
    pub refine: bool,
    /// Store the crops' `input` as float16 (see `Shard::add_f16`) instead of float32.
    pub input_f16: bool,
    pub frames_per_shard: usize,
}

/// Where the refinement shards' coarse meshes come from.
#[derive(Clone, Copy)]
pub enum CoarseMeshes<'a> {
    /// Cubified from the GT voxel targets.
    GroundTruth,
    /// Cubified from this MSOS network's predicted voxels ([`predicted_refine_sample`]); the
    /// path is recorded in `meta.json`.
    Predicted { model: &'a MsosModel, path: &'a Path },
}

/// Where the per-instance samples' input masks come from.
#[derive(Clone, Copy)]
pub enum InputMasks<'a> {
    /// The GT masks (perturbed where [`SampleConfig::mask_noise`] draws it).
    GroundTruth,
    /// This detector's masks, matched to the GT instances ([`super::detected_masks`]; run at
    /// its default settings); the instances it misses keep the GT masks. The path is recorded
    /// in `meta.json`.
    Detected { model: &'a DetectorModel, path: &'a Path },
}

/// The counts of a [`write_training_shards`] run (also in `meta.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardsSummary {
    pub frames: usize,
    /// Rows of the crops shards.
    pub instances: usize,
    /// GT instances left out: mask smaller than the floor, or no GT pose.
    pub skipped_instances: usize,
    /// With [`CoarseMeshes::Predicted`], instances left out because the prediction gave no mesh.
    pub no_predicted_shape: usize,
    /// Crops whose input mask is a perturbed GT mask ([`super::mask_noise`]).
    pub perturbed_masks: usize,
    /// Crops whose input mask is a detector's ([`InputMasks::Detected`]).
    pub detected_masks: usize,
}

/// The frames to cut: a split of a data set, as `msos crops` was given it.
#[derive(Debug, Clone, Copy)]
pub struct ShardSource<'a> {
    /// The data set root as given (recorded in `meta.json`, with the split).
    pub root: &'a Path,
    pub split: &'a str,
    pub spec: &'a DatasetSpec,
    pub frames: &'a [FrameId],
}

/// Cuts `source`'s frames into shards in `out` (created if need be) and writes `meta.json`
/// last; `on_frame` is called after each frame (from the worker threads). The refinement
/// shards' coarse meshes come from `coarse`, the crops' input masks from `masks`. A frame, mesh or
/// shard that cannot be read or written stops the run with an error naming it; the shards
/// written before it stay.
pub fn write_training_shards(
    source: &ShardSource<'_>,
    out: &Path,
    config: &ShardsConfig,
    coarse: CoarseMeshes<'_>,
    masks: InputMasks<'_>,
    on_frame: &(dyn Fn() + Sync),
) -> Result<ShardsSummary, PipelineError> {
    let (spec, frames) = (source.spec, source.frames);
    if frames.is_empty() {
        return Err(PipelineError::Shards(format!("no frames in {}", spec.split_dir.display())));
    }
    if config.frames_per_shard == 0 {
        return Err(PipelineError::Shards("frames per shard must be positive".to_owned()));
    }
    if config.sample.mask_noise.is_some() && matches!(coarse, CoarseMeshes::Predicted { .. }) {
        // predicted_refine_sample cuts the prediction's crop with the GT mask.
        return Err(PipelineError::Shards("predicted coarse meshes are cut from the GT masks: they cannot be combined with mask noise".to_owned()));
    }
    if let InputMasks::Detected { .. } = masks {
        if matches!(coarse, CoarseMeshes::Predicted { .. }) {
            return Err(PipelineError::Shards("predicted coarse meshes are cut from the GT masks: they cannot be combined with detected masks".to_owned()));
        }
        if !config.instances {
            return Err(PipelineError::Shards("detected input masks are for the instance crops, and none are written".to_owned()));
        }
    }
    std::fs::create_dir_all(out).map_err(shards_error(format!("creating {}", out.display())))?;
    let options = ReadOptions { coord: config.instances, depth: DepthChoice::Skip, gt: GtChoice::Required };
    let shape = ShapeConfig::default();
    let (width, height) = config.detector_size_px;

    let mut summary = ShardsSummary { frames: frames.len(), instances: 0, skipped_instances: 0, no_predicted_shape: 0, perturbed_masks: 0, detected_masks: 0 };
    for (shard_index, chunk) in frames.chunks(config.frames_per_shard).enumerate() {
        let per_frame = chunk
            .par_iter()
            .map(|id| {
                let sample = frame_samples(spec, id, &options, config, coarse, masks, &shape);
                on_frame();
                sample
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut crops: Vec<InstanceSample> = Vec::new();
        let mut detector = Vec::with_capacity(per_frame.len());
        for frame in per_frame {
            summary.skipped_instances += frame.skipped;
            summary.no_predicted_shape += frame.unpredicted;
            summary.perturbed_masks += frame.instances.iter().filter(|c| c.mask_source == MaskSource::Perturbed).count();
            summary.detected_masks += frame.instances.iter().filter(|c| c.mask_source == MaskSource::Detected).count();
            crops.extend(frame.instances);
            detector.push(frame.detector);
        }
        // A shard builder fails only when a tensor's values do not fill its shape.
        let write = |shard: Result<Shard, IoError>, prefix: &str| {
            let path = out.join(format!("{prefix}_{shard_index:04}.safetensors"));
            shard.map_err(shards_error(format!("building {}", path.display())))?.write(&path).map_err(shards_error(format!("writing {}", path.display())))
        };
        match config.detector {
            DetectorShards::V1 => write(detector_shard_v1(&detector, width, height), "detector")?,
            DetectorShards::V2 => write(detector_shard_v2(&detector, width, height), "detector2")?,
            DetectorShards::None => {}
        }
        if config.instances {
            summary.instances += crops.len();
            write(crops_shard(&crops, &config.sample, config.input_f16), "crops")?;
            if config.refine {
                write(refine_shard(&crops), "refine")?;
            }
        }
    }

    let meta = serde_json::json!({
        "dataset": source.root.display().to_string(),
        "split": source.split,
        "frames": summary.frames,
        "instances": summary.instances,
        "skipped_instances": summary.skipped_instances,
        "coarse_from": match coarse {
            CoarseMeshes::GroundTruth => None,
            CoarseMeshes::Predicted { path, .. } => Some(path.display().to_string()),
        },
        "no_predicted_shape": summary.no_predicted_shape,
        "mask_noise": config.sample.mask_noise.map(|n| serde_json::json!({"probability": n.probability, "seed": n.seed})),
        "perturbed_masks": summary.perturbed_masks,
        "masks_from": match masks {
            InputMasks::GroundTruth => None,
            InputMasks::Detected { path, .. } => Some(serde_json::json!({"detector": path.display().to_string(), "min_mask_iou": MIN_MATCH_IOU})),
        },
        "detected_masks": summary.detected_masks,
        "min_pixels": config.sample.min_pixels,
        "crop_size": config.sample.crop.size_px,
        "crop_margin": config.sample.crop.margin,
        "voxel_size": config.sample.voxel_size,
        "voxel_frame": config.sample.voxel_frame.name(),
        "input_dtype": if config.input_f16 { "f16" } else { "f32" },
        "refine_shards": config.instances && config.refine,
        "rgb_mean": RGB_MEAN,
        "rgb_std": RGB_STD,
        "image_width": width,
        "image_height": height,
        "detector_samples": config.detector.name(),
        "max_detector_instances": MAX_DETECTOR_INSTANCES,
        "data_seed": synth_seed(source.root, source.split)?,
    });
    let meta_path = out.join("meta.json");
    let text = serde_json::to_string_pretty(&meta).map_err(shards_error(format!("encoding {}", meta_path.display())))?;
    write_atomic(&meta_path, text.as_bytes()).map_err(shards_error(format!("writing {}", meta_path.display())))?;
    Ok(summary)
}

/// A `map_err` closure: what was being done, and the error with its sources.
fn shards_error<E: std::error::Error>(what: impl std::fmt::Display) -> impl FnOnce(E) -> PipelineError {
    with_context(PipelineError::Shards, what)
}

/// One frame's samples.
struct FrameSamples {
    instances: Vec<InstanceSample>,
    skipped: usize,
    unpredicted: usize,
    detector: DetectorSamples,
}

/// One frame's detector sample, of the kind [`ShardsConfig::detector`] asks for.
enum DetectorSamples {
    V1(DetectorSample),
    V2(DetectorSampleV2),
    None,
}

fn frame_samples(
    spec: &DatasetSpec,
    id: &FrameId,
    options: &ReadOptions,
    config: &ShardsConfig,
    coarse: CoarseMeshes<'_>,
    masks: InputMasks<'_>,
    shape: &ShapeConfig,
) -> Result<FrameSamples, PipelineError> {
    let frame = read_frame(spec, id, options).map_err(shards_error(format!("frame {id}")))?;
    let mut out = FrameSamples { instances: Vec::new(), skipped: 0, unpredicted: 0, detector: DetectorSamples::None };
    if config.instances {
        let detected = match masks {
            InputMasks::GroundTruth => vec![None; frame.instances.len()],
            InputMasks::Detected { model, .. } => {
                let (width, height) = (frame.color.width(), frame.color.height());
                let detections = model.detect(frame.color.as_raw(), width, height, &DetectorConfig::default()).map_err(shards_error(format!("frame {id}: the detector")))?;
                matched_masks(&frame, &detections)
            }
        };
        for (instance, detected) in frame.instances.iter().zip(&detected) {
            let what = || format!("frame {id}, instance {}", instance.instance_id);
            let mesh = read_model_mesh(spec, instance).map_err(shards_error(format!("{}: its GT mesh", what())))?;
            let mut sample = match instance_sample_with_mask(&frame, instance, &mesh, &config.sample, detected.as_deref()).map_err(shards_error(what()))? {
                Ok(sample) => sample,
                Err(Skip::TooSmall { .. } | Skip::NoGroundTruth) => {
                    out.skipped += 1;
                    continue;
                }
            };
            if let CoarseMeshes::Predicted { model, .. } = coarse {
                match predicted_refine_sample(&frame, instance, &sample, model, shape, &config.sample.crop).map_err(shards_error(what()))? {
                    Ok(refine) => sample.refine = refine,
                    Err(_) => {
                        out.unpredicted += 1;
                        continue;
                    }
                }
            }
            out.instances.push(sample);
        }
    }
    let (width, height) = config.detector_size_px;
    out.detector = match config.detector {
        DetectorShards::V1 => DetectorSamples::V1(detector_sample(&frame, width, height)),
        DetectorShards::V2 => DetectorSamples::V2(detector_sample_v2(&frame, width, height)),
        DetectorShards::None => DetectorSamples::None,
    };
    Ok(out)
}

fn detector_shard_v1(samples: &[DetectorSamples], w: usize, h: usize) -> Result<Shard, IoError> {
    let samples: Vec<&DetectorSample> = samples.iter().filter_map(|s| if let DetectorSamples::V1(s) = s { Some(s) } else { None }).collect();
    let n = samples.len();
    let mut shard = Shard::new();
    shard.add_f32("image", &[n, 3, h, w], &samples.iter().flat_map(|s| s.image.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("labels", &[n, h, w], &samples.iter().flat_map(|s| s.labels.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("boundary", &[n, h, w], &samples.iter().flat_map(|s| s.boundary.iter().copied()).collect::<Vec<_>>())?;
    Ok(shard)
}

fn detector_shard_v2(samples: &[DetectorSamples], w: usize, h: usize) -> Result<Shard, IoError> {
    let samples: Vec<&DetectorSampleV2> = samples.iter().filter_map(|s| if let DetectorSamples::V2(s) = s { Some(s) } else { None }).collect();
    let n = samples.len();
    let mut shard = Shard::new();
    shard.add_u8("image", &[n, h, w, 3], &samples.iter().flat_map(|s| s.image.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("instances", &[n, h, w], &samples.iter().flat_map(|s| s.instances.iter().copied()).collect::<Vec<_>>())?;
    shard
        .add_u8("classes", &[n, MAX_DETECTOR_INSTANCES + 1], &samples.iter().flat_map(|s| s.classes.iter().copied()).collect::<Vec<_>>())
        ?;
    shard.add_i64("content", &[n, 2], &samples.iter().flat_map(|s| s.content.map(i64::from)).collect::<Vec<_>>())?;
    Ok(shard)
}

fn crops_shard(crops: &[InstanceSample], config: &SampleConfig, input_f16: bool) -> Result<Shard, IoError> {
    let (n, p, v) = (crops.len(), config.crop.size_px, config.voxel_size);
    let mut shard = Shard::new();
    let cat_f32 = |f: fn(&InstanceSample) -> &[f32]| crops.iter().flat_map(|c| f(c).iter().copied()).collect::<Vec<f32>>();
    let cat_u8 = |f: fn(&InstanceSample) -> &[u8]| crops.iter().flat_map(|c| f(c).iter().copied()).collect::<Vec<u8>>();
    let scalar = |f: fn(&InstanceSample) -> f32| crops.iter().map(f).collect::<Vec<f32>>();
    let input_shape = [n, INPUT_CHANNELS, p, p];
    if input_f16 {
        shard.add_f16("input", &input_shape, &cat_f32(|c| &c.input))?;
    } else {
        shard.add_f32("input", &input_shape, &cat_f32(|c| &c.input))?;
    }
    shard.add_i64("class_id", &[n], &crops.iter().map(|c| i64::from(c.class_id)).collect::<Vec<_>>())?;
    shard.add_u8("handle_visible", &[n], &crops.iter().map(|c| u8::from(c.handle_visible)).collect::<Vec<_>>())?;
    shard.add_u8("voxels", &[n, v, v, v], &cat_u8(|c| &c.voxels))?;
    shard.add_u8("nocs", &[n, 3, p, p], &cat_u8(|c| &c.nocs))?;
    shard.add_u8("nocs_valid", &[n, p, p], &cat_u8(|c| &c.nocs_valid))?;
    shard.add_f32("z_noce", &[n], &scalar(|c| c.z_noce))?;
    shard.add_f32("r_norm", &[n], &scalar(|c| c.r_norm))?;
    shard.add_f32("depth_m", &[n], &scalar(|c| c.depth_m))?;
    shard.add_f32("radius_m", &[n], &scalar(|c| c.radius_m))?;
    shard.add_f32("tau", &[n], &scalar(|c| c.tau))?;
    shard.add_f32("focal_px", &[n], &scalar(|c| c.focal_px))?;
    Ok(shard)
}

/// The refinement stage's tensors of a shard, row `i` belonging to row `i` of the crops shard.
/// Meshes differ in size, so they are concatenated with offsets (`[N + 1]`, the first 0).
fn refine_shard(crops: &[InstanceSample]) -> Result<Shard, IoError> {
    let n = crops.len();
    let mut shard = Shard::new();
    let offsets = |count: fn(&InstanceSample) -> usize| {
        let mut o = vec![0i64];
        for c in crops {
            o.push(o[o.len() - 1] + count(c) as i64);
        }
        o
    };
    let (vertex_offsets, face_offsets, edge_offsets) =
        (offsets(|c| c.refine.coarse_vertices.len() / 3), offsets(|c| c.refine.coarse_faces.len() / 3), offsets(|c| c.refine.coarse_edges.len() / 2));
    let total = |o: &[i64]| o[o.len() - 1] as usize;
    let cat_f32 = |f: fn(&InstanceSample) -> &[f32]| crops.iter().flat_map(|c| f(c).iter().copied()).collect::<Vec<f32>>();
    let cat_i32 = |f: fn(&InstanceSample) -> &[i32]| crops.iter().flat_map(|c| f(c).iter().copied()).collect::<Vec<i32>>();
    let samples = REFINE_TARGET_SAMPLES;
    shard.add_f32("coarse_vertices", &[total(&vertex_offsets), 3], &cat_f32(|c| &c.refine.coarse_vertices))?;
    shard.add_i32("coarse_faces", &[total(&face_offsets), 3], &cat_i32(|c| &c.refine.coarse_faces))?;
    shard.add_i32("coarse_edges", &[total(&edge_offsets), 2], &cat_i32(|c| &c.refine.coarse_edges))?;
    shard.add_i64("vertex_offsets", &[n + 1], &vertex_offsets)?;
    shard.add_i64("face_offsets", &[n + 1], &face_offsets)?;
    shard.add_i64("edge_offsets", &[n + 1], &edge_offsets)?;
    shard.add_f32("projection", &[n, 5], &cat_f32(|c| &c.refine.projection))?;
    shard.add_f32("target_points", &[n, samples, 3], &cat_f32(|c| &c.refine.target_points))?;
    shard.add_f32("target_normals", &[n, samples, 3], &cat_f32(|c| &c.refine.target_normals))?;
    Ok(shard)
}

/// The seed `msos synth` recorded for the split in its provenance file (for the models'
/// metadata): `null` when the data set has no such file (CAMERA25, REAL275, sets made before
/// it was written) or it records no seed for the split; an error when the file is there but
/// cannot be read or is not JSON.
fn synth_seed(root: &Path, split: &str) -> Result<serde_json::Value, PipelineError> {
    let path = root.join(PROVENANCE_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => return Ok(serde_json::Value::Null),
        Err(err) => return Err(PipelineError::Shards(format!("reading {}: {err}", path.display()))),
    };
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|err| PipelineError::Shards(format!("{}: not JSON: {err}", path.display())))?;
    Ok(value.get("splits").and_then(|s| s.get(split)).and_then(|s| s.get("seed")).cloned().unwrap_or(serde_json::Value::Null))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synth_seed_is_null_without_a_provenance_file_and_an_error_for_a_broken_one() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(synth_seed(dir.path(), "train").unwrap(), serde_json::Value::Null);
        std::fs::write(dir.path().join(PROVENANCE_FILE), r#"{"splits": {"train": {"seed": 7}}}"#).unwrap();
        assert_eq!(synth_seed(dir.path(), "train").unwrap(), serde_json::json!(7));
        assert_eq!(synth_seed(dir.path(), "val").unwrap(), serde_json::Value::Null);
        std::fs::write(dir.path().join(PROVENANCE_FILE), "{not json").unwrap();
        let err = synth_seed(dir.path(), "train").unwrap_err().to_string();
        assert!(err.contains(PROVENANCE_FILE) && err.contains("not JSON"), "{err}");
    }
}
