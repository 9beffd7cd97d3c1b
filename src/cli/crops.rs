//! `msos crops`: training shards for `scripts/train.py`, cut by the inference crop code; the
//! flags and progress here, the run in `pipeline::training::shards`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};

use super::batch::LayoutArg;
use super::progress::progress_bar;
use crate::dataset::layout::{list_frames, DatasetSpec};
use crate::dataset::DatasetKind;
use crate::pipeline::crop::CropConfig;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::models::msos::MsosModel;
use crate::pipeline::runtime::{Device, Runtime, RuntimeConfig};
use crate::pipeline::targets::VoxelFrame;
use crate::pipeline::training::shards::{write_training_shards, CoarseMeshes, DetectorShards, InputMasks, ShardSource, ShardsConfig};
use crate::pipeline::training::mask_noise::MaskNoise;
use crate::pipeline::training::SampleConfig;

/// Write training shards (safetensors) from a data set: `msos synth` output, CAMERA25 or REAL275.
///
/// CAMERA25 and REAL275 are read from the NOCS data/ folder as msos batch reads them (--layout,
/// or found from DATASET), their GT meshes from the release's obj_models/ (CAMERA:
/// obj_models/<split>/<synset>/<model>/model.obj, REAL: obj_models/real_<split>/<name>.obj
/// with <name>.txt), turned into the NOCS frame (src/dataset/obj_models.rs).
///
/// Per GT instance (MSOS and NOCS networks), `crops_NNNN.safetensors` holds: `input` f32 [N,4,P,P]
/// (the exact inference crop; f16 with --input-f16), `class_id` i64 [N], `handle_visible` u8 [N]
/// (the GT's handle_visibility: 0 for a mug whose handle is hidden), `voxels` u8 [N,V,V,V]
/// (normalised view frame, in camera axes or with --voxel-frame ray the ray frame), `z_noce` f32
/// [N], `r_norm` f32 [N], `nocs` u8 [N,3,P,P] (NOCS colour × 255), `nocs_valid` u8 [N,P,P], and
/// `depth_m`, `radius_m`, `tau`, `focal_px` f32 [N] for evaluation. `refine_NNNN.safetensors` (not
/// with --no-refine-shards), row for row with the crops shard, holds the refinement stage's coarse
/// meshes (cubified from the GT voxels, or with --coarse-from from an MSOS model's predicted
/// voxels) (`coarse_vertices` f32 [ΣV,3], `coarse_faces` i32 [ΣF,3], `coarse_edges` i32 [ΣE,2],
/// local indices, with `vertex_offsets`/`face_offsets`/`edge_offsets` i64 [N+1]), `projection` f32
/// [N,5] and the GT surface `target_points`/`target_normals` f32 [N,S,3]
/// (src/pipeline/training/mod.rs explains them). Per frame (detector/2, the default),
/// `detector2_NNNN.safetensors` holds `image` u8 [N,H,W,3] (the frame letterboxed into the
/// WIDTHxHEIGHT canvas as inference scales it), `instances` u8 [N,H,W] (0 = background, distractor
/// or padding, k = the frame's k-th object), `classes` u8 [N,65] (class id of object k at index k)
/// and `content` i64 [N,2] (the image part's height and width); with `--detector v1`,
/// `detector_NNNN.safetensors` holds detector/1's `image` f32 [N,3,H,W], `labels` u8 [N,H,W] (class
/// ids) and `boundary` u8 [N,H,W]. `meta.json` records the preprocessing constants, which the
/// export copies into each model's metadata.
///
/// Example:
///   msos crops data/synth --split train --out data/crops --size 96
///   msos crops data/synth --split train --out data/detector --no-instances
///   msos crops data/synth --split train --out data/refine --detector none --coarse-from models/msos.onnx
///   msos crops data/synth --split train --out data/det_crops --detector none --masks-from models/detector.onnx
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
    #[arg(long, value_enum, default_value_t = DetectorShardsArg::V2)]
    pub detector: DetectorShardsArg,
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
    /// Store the crops' `input` tensor as float16 instead of float32: the shards take about 0.6
    /// times the disk (the input is most of a crop's bytes). The values are the float32 ones
    /// rounded to nearest, an error below 0.001, under a twentieth of one 8-bit grey level after
    /// the RGB normalisation; scripts/train.py reads either and trains in float32.
    #[arg(long)]
    pub input_f16: bool,
    /// Write no `refine_NNNN` shards: only the refinement stage trains on them, and they are
    /// over a third of the bytes (the MSOS and NOCS networks read `crops_NNNN` alone).
    #[arg(long)]
    pub no_refine_shards: bool,
    /// Perturb this share (0 to 1) of the instances' input masks as a detector errs: each edge
    /// moved out by up to ~16 % of the box side or in by up to ~4 %, smoothed and made blocky (a
    /// 1–8 px grid), shifted by up to 3 % (src/pipeline/training/mask_noise.rs). The crop window follows the
    /// perturbed mask and the targets follow the window, so the network learns to read the
    /// object's extent from the image, not from the mask. Seeded by --mask-noise-seed, the frame
    /// and the instance. Not with --coarse-from.
    #[arg(long, value_name = "P")]
    pub mask_noise: Option<f64>,
    /// Seed of --mask-noise.
    #[arg(long, default_value_t = 0)]
    pub mask_noise_seed: u64,
    /// Cut each instance's crop from the mask this detector (a detector.onnx, either contract,
    /// run at its default settings) finds for it, as inference does: the detection overlapping
    /// it best, one to one, at mask IoU ≥ 0.5, whatever its class
    /// (src/pipeline/training/detected_masks.rs). The crop window follows the detected mask and
    /// the targets follow the window. Instances the detector misses keep their GT mask (or
    /// --mask-noise's). Not with --coarse-from or --no-instances.
    #[arg(long, value_name = "DETECTOR_ONNX")]
    pub masks_from: Option<PathBuf>,
    /// ONNX Runtime library (file or folder) for --coarse-from and --masks-from; default as msos
    /// predict finds it.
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

/// `--detector`: which detector samples `msos crops` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DetectorShardsArg {
    V1,
    V2,
    None,
}

impl From<DetectorShardsArg> for DetectorShards {
    fn from(arg: DetectorShardsArg) -> Self {
        match arg {
            DetectorShardsArg::V1 => DetectorShards::V1,
            DetectorShardsArg::V2 => DetectorShards::V2,
            DetectorShardsArg::None => DetectorShards::None,
        }
    }
}

pub fn run(args: CropsArgs) -> anyhow::Result<super::ExitCode> {
    let detector_size_px = parse_size(&args.detector_size).with_context(|| format!("--detector-size {}", args.detector_size))?;
    if args.size < 16 || !args.size.is_multiple_of(16) {
        bail!("--size must be a positive multiple of 16 (the networks downsample by 16), got {}", args.size);
    }
    if args.no_instances && args.detector == DetectorShardsArg::None {
        bail!("--no-instances with --detector none writes nothing");
    }
    if args.voxels == 0 || args.frames_per_shard == 0 {
        bail!("--voxels and --frames-per-shard must be positive");
    }
    if let Some(p) = args.mask_noise
        && !(0.0..=1.0).contains(&p)
    {
        bail!("--mask-noise is a share of the instances, in [0, 1]; got {p}");
    }
    if args.mask_noise.is_some() && args.coarse_from.is_some() {
        bail!("--coarse-from cuts the predicted meshes' crops from the GT masks: it cannot be combined with --mask-noise");
    }
    if args.masks_from.is_some() && args.coarse_from.is_some() {
        bail!("--coarse-from cuts the predicted meshes' crops from the GT masks: it cannot be combined with --masks-from");
    }
    if args.masks_from.is_some() && args.no_instances {
        bail!("--masks-from gives the instance crops their masks; with --no-instances there are none");
    }
    if args.no_refine_shards && args.coarse_from.is_some() {
        bail!("--coarse-from makes the refinement shards' meshes; with --no-refine-shards there are none");
    }
    let spec = DatasetSpec::open(&args.dataset, &args.split, args.layout.map(DatasetKind::from)).with_context(|| format!("data set {}", args.dataset.display()))?;
    let frames = list_frames(&spec).with_context(|| format!("listing frames of {}", spec.split_dir.display()))?;
    let config = ShardsConfig {
        sample: SampleConfig { crop: CropConfig::new(args.size), voxel_size: args.voxels, min_pixels: args.min_pixels,
            voxel_frame: args.voxel_frame.into(),
            mask_noise: args.mask_noise.map(|probability| MaskNoise { probability, seed: args.mask_noise_seed }),
        },
        detector: args.detector.into(),
        detector_size_px,
        instances: !args.no_instances,
        refine: !args.no_refine_shards,
        input_f16: args.input_f16,
        frames_per_shard: args.frames_per_shard,
    };
    let runtime = || Runtime::global(&RuntimeConfig { library_path: args.ort_lib.clone(), threads: None, device: Device::Cpu });
    let coarse_model = match &args.coarse_from {
        None => None,
        Some(_) if args.no_instances => bail!("--coarse-from needs the instance shards (drop --no-instances)"),
        Some(path) => {
            let model = MsosModel::load(runtime()?, path)?;
            if model.voxel_size() != args.voxels {
                bail!("{}: the model predicts a {}³ voxel grid, --voxels is {}", path.display(), model.voxel_size(), args.voxels);
            }
            Some((model, path))
        }
    };
    let coarse = match &coarse_model {
        None => CoarseMeshes::GroundTruth,
        Some((model, path)) => CoarseMeshes::Predicted { model, path },
    };
    let mask_model = match &args.masks_from {
        None => None,
        Some(path) => Some((DetectorModel::load(runtime()?, path)?, path)),
    };
    let masks = match &mask_model {
        None => InputMasks::GroundTruth,
        Some((model, path)) => InputMasks::Detected { model, path },
    };

    let start = Instant::now();
    let progress = progress_bar(frames.len() as u64, "frames");
    let source = ShardSource { root: &args.dataset, split: &args.split, spec: &spec, frames: &frames };
    let summary = write_training_shards(&source, &args.out, &config, coarse, masks, &|| progress.inc(1))?;
    progress.finish_and_clear();
    let perturbed = if args.mask_noise.is_some() { format!(", {} with a perturbed mask", summary.perturbed_masks) } else { String::new() };
    let detected = if mask_model.is_some() { format!(", {} with a detected mask", summary.detected_masks) } else { String::new() };
    let unpredicted = if coarse_model.is_some() { format!(", {} without a predicted mesh", summary.no_predicted_shape) } else { String::new() };
    println!(
        "wrote {} instance crops ({} skipped{unpredicted}{perturbed}{detected}) and {} detector frames to {} in {:.1} s",
        summary.instances,
        summary.skipped_instances,
        summary.frames,
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(super::ExitCode::Success)
}

fn parse_size(text: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = text.split_once('x').context("expected WIDTHxHEIGHT, e.g. 320x240")?;
    let (w, h): (usize, usize) = (w.trim().parse().context("width")?, h.trim().parse().context("height")?);
    if w == 0 || h == 0 || w % 16 != 0 || h % 16 != 0 {
        bail!("width and height must be positive multiples of 16, got {w}x{h}");
    }
    Ok((w, h))
}
