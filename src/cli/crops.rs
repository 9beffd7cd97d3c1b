//! `msos crops`: training shards for `scripts/train.py`, cut by the inference crop code.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use rayon::prelude::*;

use super::progress::progress_bar;
use crate::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
use crate::dataset::layout::{list_frames, DatasetSpec};
use crate::dataset::obj_models::read_model_mesh;
use crate::dataset::DatasetKind;
use super::batch::LayoutArg;
use crate::io::atomic::write_atomic;
use crate::io::shards::Shard;
use crate::pipeline::crop::{CropConfig, INPUT_CHANNELS, RGB_MEAN, RGB_STD};
use crate::pipeline::models::msos::MsosModel;
use crate::pipeline::predict::shape::ShapeConfig;
use crate::pipeline::runtime::{Device, Runtime, RuntimeConfig};
use crate::pipeline::targets::VoxelFrame;
use crate::pipeline::training::{
    detector_sample, detector_sample_v2, instance_sample, predicted_refine_sample, DetectorSample, DetectorSampleV2, InstanceSample, SampleConfig, Skip, MAX_DETECTOR_INSTANCES,
};

/// Write training shards (safetensors) from a data set: `msos synth` output, CAMERA25 or REAL275.
///
/// CAMERA25 and REAL275 are read from the NOCS data/ folder as msos batch reads them (--layout,
/// or found from DATASET), their GT meshes from the release's obj_models/ (CAMERA:
/// obj_models/<split>/<synset>/<model>/model.obj, REAL: obj_models/real_<split>/<name>.obj
/// with <name>.txt), turned into the NOCS frame (src/dataset/obj_models.rs).
///
/// Per GT instance (MSOS and NOCS networks), `crops_NNNN.safetensors` holds: `input`
/// f32 [N,4,P,P] (the exact inference crop), `class_id` i64 [N], `handle_visible` u8 [N] (the
/// GT's handle_visibility: 0 for a mug whose handle is hidden), `voxels` u8 [N,V,V,V]
/// (normalised view frame, in camera axes or with --voxel-frame ray the ray frame), `z_noce` f32 [N], `r_norm` f32 [N], `nocs` u8 [N,3,P,P] (NOCS
/// colour × 255), `nocs_valid` u8 [N,P,P], and `depth_m`, `radius_m`, `tau`, `focal_px` f32 [N]
/// for evaluation. `refine_NNNN.safetensors`, row for row with the crops shard, holds the
/// refinement stage's coarse meshes (cubified from the GT voxels, or with --coarse-from from an
/// MSOS model's predicted voxels) (`coarse_vertices` f32 [ΣV,3], `coarse_faces` i32 [ΣF,3],
/// `coarse_edges` i32 [ΣE,2], local indices, with `vertex_offsets`/`face_offsets`/`edge_offsets`
/// i64 [N+1]), `projection` f32 [N,5] and the GT surface `target_points`/`target_normals` f32
/// [N,S,3] (src/pipeline/training.rs explains them). Per frame (detector/2, the default),
/// `detector2_NNNN.safetensors` holds `image` u8 [N,H,W,3] (the frame letterboxed into the
/// WIDTHxHEIGHT canvas as inference scales it), `instances` u8 [N,H,W] (0 = background,
/// distractor or padding, k = the frame's k-th object), `classes` u8 [N,65] (class id of object
/// k at index k) and `content` i64 [N,2] (the image part's height and width); with
/// `--detector v1`, `detector_NNNN.safetensors` holds detector/1's `image` f32 [N,3,H,W],
/// `labels` u8 [N,H,W] (class ids) and `boundary` u8 [N,H,W]. `meta.json` records the
/// preprocessing constants, which the export copies into each model's metadata.
///
/// Example:
///   msos crops data/synth --split train --out data/crops --size 96
///   msos crops data/synth --split train --out data/detector --no-instances
///   msos crops data/synth --split train --out data/refine --detector none --coarse-from models/msos.onnx
///   msos crops nocs/data --layout camera25 --split train --out data/camera_crops
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct CropsArgs {
    /// The data set root: `msos synth`'s --out folder, or the NOCS data/ folder (CAMERA25:
    /// CAMERA/<split>/, REAL275: Real/<split>/, each with gts/ converted by
    /// scripts/convert_nocs_pkl.py and the release's obj_models/).
    #[arg(value_name = "DATASET")]
    pub dataset: PathBuf,
    /// The data set's layout (default: found from DATASET, as msos batch does).
    #[arg(long, value_enum)]
    pub layout: Option<LayoutArg>,
    /// Split folder name.
    #[arg(long, default_value = "train")]
    pub split: String,
    /// Output folder for the shards and meta.json.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Crop side P in pixels.
    #[arg(long, default_value_t = 96)]
    pub size: usize,
    /// Voxel grid side V.
    #[arg(long, default_value_t = 32)]
    pub voxels: usize,
    /// Detector samples to write: v2 (detector/2 canvases and instance maps), v1 (detector/1
    /// inputs and labels) or none.
    #[arg(long, value_enum, default_value_t = DetectorShards::V2)]
    pub detector: DetectorShards,
    /// Detector working size (v1) or canvas (v2), WIDTHxHEIGHT.
    #[arg(long, default_value = "320x240")]
    pub detector_size: String,
    /// Write no per-instance crops or refinement shards (detector samples only; much faster,
    /// and needs neither coord maps nor meshes).
    #[arg(long)]
    pub no_instances: bool,
    /// Frames per shard.
    #[arg(long, default_value_t = 256)]
    pub frames_per_shard: usize,
    /// Instances with fewer mask pixels are left out.
    #[arg(long, default_value_t = 150)]
    pub min_pixels: usize,
    /// Build the refinement shards' coarse meshes from this MSOS model's predictions (an
    /// msos.onnx, run on its own crop size from each instance's window) instead of from the GT
    /// voxels: the mesh cubified from the predicted voxel logits and the crop projection of the
    /// predicted r_norm, as inference makes them (Mesh R-CNN trains its refinement so).
    /// Instances whose prediction gives no mesh are left out of both shards. The model's voxel
    /// grid must be --voxels.
    #[arg(long, value_name = "MSOS_ONNX")]
    pub coarse_from: Option<PathBuf>,
    /// The axes of the voxel targets: `camera` (msos/2 networks) or `ray` (msos/3: turned to
    /// face the ray through the crop window's centre, src/pipeline/targets.rs). The refinement
    /// shards stay in camera axes either way.
    #[arg(long, value_enum, default_value = "camera")]
    pub voxel_frame: VoxelFrameArg,
    /// ONNX Runtime library (file or folder) for --coarse-from; default as msos predict finds it.
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
}

/// `--voxel-frame`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VoxelFrameArg {
    Camera,
    Ray,
}

impl From<VoxelFrameArg> for VoxelFrame {
    fn from(arg: VoxelFrameArg) -> Self {
        match arg {
            VoxelFrameArg::Camera => VoxelFrame::Camera,
            VoxelFrameArg::Ray => VoxelFrame::Ray,
        }
    }
}

/// Which detector samples `msos crops` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DetectorShards {
    V1,
    V2,
    None,
}

pub fn run(args: CropsArgs) -> anyhow::Result<super::ExitCode> {
    let (det_w, det_h) = parse_size(&args.detector_size).with_context(|| format!("--detector-size {}", args.detector_size))?;
    if args.size < 16 || !args.size.is_multiple_of(16) {
        bail!("--size must be a positive multiple of 16 (the networks downsample by 16), got {}", args.size);
    }
    if args.no_instances && args.detector == DetectorShards::None {
        bail!("--no-instances with --detector none writes nothing");
    }
    if args.voxels == 0 || args.frames_per_shard == 0 {
        bail!("--voxels and --frames-per-shard must be positive");
    }
    let spec = DatasetSpec::open(&args.dataset, &args.split, args.layout.map(DatasetKind::from)).with_context(|| format!("data set {}", args.dataset.display()))?;
    let frames = list_frames(&spec).with_context(|| format!("listing frames of {}", spec.split_dir.display()))?;
    if frames.is_empty() {
        bail!("no frames in {}", spec.split_dir.display());
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let config = SampleConfig { crop: CropConfig::new(args.size), voxel_size: args.voxels, min_pixels: args.min_pixels, voxel_frame: args.voxel_frame.into() };
    let options = ReadOptions { coord: !args.no_instances, depth: DepthChoice::Skip, gt: GtChoice::Required };

    let coarse_model = match &args.coarse_from {
        None => None,
        Some(_) if args.no_instances => bail!("--coarse-from needs the instance shards (drop --no-instances)"),
        Some(path) => {
            let runtime = Runtime::global(&RuntimeConfig { library_path: args.ort_lib.clone(), threads: None, device: Device::Cpu })?;
            let model = MsosModel::load(runtime, path)?;
            if model.voxel_size() != args.voxels {
                bail!("{}: the model predicts a {}³ voxel grid, --voxels is {}", path.display(), model.voxel_size(), args.voxels);
            }
            Some(model)
        }
    };
    let shape = ShapeConfig::default();

    let start = Instant::now();
    let progress = progress_bar(frames.len() as u64, "frames");
    let (mut instances, mut skipped, mut no_prediction) = (0usize, 0usize, 0usize);
    for (shard_index, chunk) in frames.chunks(args.frames_per_shard).enumerate() {
        let per_frame = chunk
            .par_iter()
            .map(|id| {
                let frame = read_frame(&spec, id, &options)?;
                let mut samples = Vec::new();
                let (mut skips, mut unpredicted) = (0usize, 0usize);
                if !args.no_instances {
                    for instance in &frame.instances {
                        let mesh = read_model_mesh(&spec, instance).context("reading a GT mesh")?;
                        let mut sample = match instance_sample(&frame, instance, &mesh, &config)? {
                            Ok(sample) => sample,
                            Err(Skip::TooSmall { .. } | Skip::NoGroundTruth) => {
                                skips += 1;
                                continue;
                            }
                        };
                        if let Some(model) = &coarse_model {
                            match predicted_refine_sample(&frame, instance, &sample, model, &shape, &config.crop)? {
                                Ok(refine) => sample.refine = refine,
                                Err(_) => {
                                    unpredicted += 1;
                                    continue;
                                }
                            }
                        }
                        samples.push(sample);
                    }
                }
                let detector = match args.detector {
                    DetectorShards::V1 => DetectorSamples::V1(detector_sample(&frame, det_w, det_h)),
                    DetectorShards::V2 => DetectorSamples::V2(detector_sample_v2(&frame, det_w, det_h)),
                    DetectorShards::None => DetectorSamples::None,
                };
                progress.inc(1);
                anyhow::Ok((samples, skips, unpredicted, detector))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut crops: Vec<InstanceSample> = Vec::new();
        let mut detector = Vec::new();
        for (samples, skips, unpredicted, det) in per_frame {
            skipped += skips;
            no_prediction += unpredicted;
            crops.extend(samples);
            detector.push(det);
        }
        match args.detector {
            DetectorShards::V1 => detector_shard_v1(&detector, det_w, det_h)?.write(&args.out.join(format!("detector_{shard_index:04}.safetensors")))?,
            DetectorShards::V2 => detector_shard_v2(&detector, det_w, det_h)?.write(&args.out.join(format!("detector2_{shard_index:04}.safetensors")))?,
            DetectorShards::None => {}
        }
        if args.no_instances {
            continue;
        }
        instances += crops.len();
        crops_shard(&crops, &config)?.write(&args.out.join(format!("crops_{shard_index:04}.safetensors")))?;
        refine_shard(&crops)?.write(&args.out.join(format!("refine_{shard_index:04}.safetensors")))?;
    }
    progress.finish_and_clear();

    let meta = serde_json::json!({
        "dataset": args.dataset.display().to_string(),
        "split": args.split,
        "frames": frames.len(),
        "instances": instances,
        "skipped_instances": skipped,
        "coarse_from": args.coarse_from.as_ref().map(|p| p.display().to_string()),
        "no_predicted_shape": no_prediction,
        "min_pixels": args.min_pixels,
        "crop_size": args.size,
        "crop_margin": config.crop.margin,
        "voxel_size": args.voxels,
        "voxel_frame": config.voxel_frame.name(),
        "rgb_mean": RGB_MEAN,
        "rgb_std": RGB_STD,
        "image_width": det_w,
        "image_height": det_h,
        "detector_samples": format!("{:?}", args.detector).to_lowercase(),
        "max_detector_instances": MAX_DETECTOR_INSTANCES,
        "data_seed": read_synth_seed(&args.dataset, &args.split),
    });
    let meta_path = args.out.join("meta.json");
    write_atomic(&meta_path, serde_json::to_string_pretty(&meta)?.as_bytes()).with_context(|| format!("writing {}", meta_path.display()))?;
    let unpredicted = if coarse_model.is_some() { format!(", {no_prediction} without a predicted mesh") } else { String::new() };
    println!(
        "wrote {instances} instance crops ({skipped} skipped{unpredicted}) and {} detector frames to {} in {:.1} s",
        frames.len(),
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(super::ExitCode::Success)
}

/// One frame's detector sample, of the kind `--detector` asks for.
enum DetectorSamples {
    V1(DetectorSample),
    V2(DetectorSampleV2),
    None,
}

fn detector_shard_v1(samples: &[DetectorSamples], w: usize, h: usize) -> anyhow::Result<Shard> {
    let samples: Vec<&DetectorSample> = samples.iter().filter_map(|s| if let DetectorSamples::V1(s) = s { Some(s) } else { None }).collect();
    let n = samples.len();
    let mut shard = Shard::new();
    shard.add_f32("image", &[n, 3, h, w], &samples.iter().flat_map(|s| s.image.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("labels", &[n, h, w], &samples.iter().flat_map(|s| s.labels.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("boundary", &[n, h, w], &samples.iter().flat_map(|s| s.boundary.iter().copied()).collect::<Vec<_>>())?;
    Ok(shard)
}

fn detector_shard_v2(samples: &[DetectorSamples], w: usize, h: usize) -> anyhow::Result<Shard> {
    let samples: Vec<&DetectorSampleV2> = samples.iter().filter_map(|s| if let DetectorSamples::V2(s) = s { Some(s) } else { None }).collect();
    let n = samples.len();
    let mut shard = Shard::new();
    shard.add_u8("image", &[n, h, w, 3], &samples.iter().flat_map(|s| s.image.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("instances", &[n, h, w], &samples.iter().flat_map(|s| s.instances.iter().copied()).collect::<Vec<_>>())?;
    shard.add_u8("classes", &[n, MAX_DETECTOR_INSTANCES + 1], &samples.iter().flat_map(|s| s.classes.iter().copied()).collect::<Vec<_>>())?;
    shard.add_i64("content", &[n, 2], &samples.iter().flat_map(|s| s.content.map(i64::from)).collect::<Vec<_>>())?;
    Ok(shard)
}

fn crops_shard(crops: &[InstanceSample], config: &SampleConfig) -> anyhow::Result<Shard> {
    let (n, p, v) = (crops.len(), config.crop.size_px, config.voxel_size);
    let mut shard = Shard::new();
    let cat_f32 = |f: fn(&InstanceSample) -> &[f32]| crops.iter().flat_map(|c| f(c).iter().copied()).collect::<Vec<f32>>();
    let cat_u8 = |f: fn(&InstanceSample) -> &[u8]| crops.iter().flat_map(|c| f(c).iter().copied()).collect::<Vec<u8>>();
    let scalar = |f: fn(&InstanceSample) -> f32| crops.iter().map(f).collect::<Vec<f32>>();
    shard.add_f32("input", &[n, INPUT_CHANNELS, p, p], &cat_f32(|c| &c.input))?;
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
fn refine_shard(crops: &[InstanceSample]) -> anyhow::Result<Shard> {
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
    let samples = crate::pipeline::training::REFINE_TARGET_SAMPLES;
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

/// The seed `msos synth` recorded for the split (for provenance in the models' metadata);
/// `null` for data sets made before it recorded one.
fn read_synth_seed(root: &std::path::Path, split: &str) -> serde_json::Value {
    std::fs::read_to_string(root.join(crate::synth::generate::PROVENANCE_FILE))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .and_then(|v| v.get("splits")?.get(split)?.get("seed").cloned())
        .unwrap_or(serde_json::Value::Null)
}

fn parse_size(text: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = text.split_once('x').context("expected WIDTHxHEIGHT, e.g. 320x240")?;
    let (w, h): (usize, usize) = (w.trim().parse().context("width")?, h.trim().parse().context("height")?);
    if w == 0 || h == 0 || w % 16 != 0 || h % 16 != 0 {
        bail!("width and height must be positive multiples of 16, got {w}x{h}");
    }
    Ok((w, h))
}
