//! The MSOS network: voxel occupancy of the object in the normalised view frame, and the NOCE
//! depth and radius (see [`crate::pipeline::targets`]).
//!
//! # Contract `msos/2`
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `crop` | f32 | `[batch, 4, P, P]` | the crop of [`crate::pipeline::crop`]: normalised RGB + mask |
//! | out | `voxel_logits` | f32 | `[batch, V, V, V]` | occupancy logits, grid over `[-0.5, 0.5]³` of the normalised view frame, index `[z][y][x]` |
//! | out | `z_noce` | f32 | `[batch]` | `Z · τ / f` (`Z` metres) |
//! | out | `r_crop` | f32 | `[batch]` | `R · f / (Z · H_o)`: the bounding sphere's projected radius over the crop window's side `H_o` (pixels) |
//!
//! # Contract `msos/1` (still read)
//!
//! As `msos/2`, with `r_norm` (`R / Z`) in place of `r_crop`. A crop does not show `r_norm` (the
//! same crop comes from a near object under a short lens and a far one under a long lens); it
//! shows `r_crop`, which the wrapper turns into `r_norm` with the crop's window and focal length.
//!
//! Metadata of both: `msos.crop_size` = P, `msos.voxel_size` = V, `msos.crop_margin`,
//! `msos.rgb_mean`, `msos.rgb_std` (must equal the constants of [`crate::pipeline::crop`], so the
//! export was trained on exactly the crops this binary cuts).

use std::path::Path;

use ort::value::TensorElementType;

use super::{check_preprocessing, CropInput, Dim, ModelContract, OnnxModel, TensorSpec};
use crate::pipeline::PipelineError;
use crate::pipeline::runtime::Runtime;
use crate::pipeline::targets::r_norm_from_r_crop;

const CROP: TensorSpec = TensorSpec {
    name: "crop",
    element_type: TensorElementType::Float32,
    shape: &[Dim::Dynamic("batch"), Dim::Fixed(4), Dim::Metadata("msos.crop_size"), Dim::Metadata("msos.crop_size")],
};
const VOXEL_LOGITS: TensorSpec = TensorSpec {
    name: "voxel_logits",
    element_type: TensorElementType::Float32,
    shape: &[Dim::Dynamic("batch"), Dim::Metadata("msos.voxel_size"), Dim::Metadata("msos.voxel_size"), Dim::Metadata("msos.voxel_size")],
};
const Z_NOCE: TensorSpec = TensorSpec { name: "z_noce", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] };
const METADATA: &[&str] = &["msos.crop_size", "msos.voxel_size", "msos.crop_margin", "msos.rgb_mean", "msos.rgb_std"];

/// `msos/2`: voxels, depth and the crop-relative radius.
pub const CONTRACT: ModelContract = ModelContract {
    id: "msos/2",
    inputs: &[CROP],
    outputs: &[VOXEL_LOGITS, Z_NOCE, TensorSpec { name: "r_crop", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] }],
    required_metadata: METADATA,
};

/// `msos/1`: voxels, depth and `r_norm`.
pub const CONTRACT_V1: ModelContract = ModelContract {
    id: "msos/1",
    inputs: &[CROP],
    outputs: &[VOXEL_LOGITS, Z_NOCE, TensorSpec { name: "r_norm", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] }],
    required_metadata: METADATA,
};

/// What the MSOS network says about one crop.
#[derive(Debug, Clone, PartialEq)]
pub struct MsosOutput {
    /// `V³` logits, index `(z·V + y)·V + x`.
    pub voxel_logits: Vec<f32>,
    pub z_noce: f64,
    /// `R / Z` (a `msos/2` model's `r_crop` converted with the crop's window and focal length).
    pub r_norm: f64,
}

/// The loaded MSOS model.
#[derive(Debug)]
pub struct MsosModel {
    model: OnnxModel,
    crop_size: usize,
    voxel_size: usize,
}

impl MsosModel {
    /// Loads a `msos/2` or `msos/1` model (by its `msos.contract`); any other version is refused
    /// with the versions this msos reads.
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        let model = OnnxModel::load_one_of(runtime, path, &[&CONTRACT, &CONTRACT_V1])?;
        check_preprocessing(&model)?;
        let crop_size = super::metadata_usize(&model, "msos.crop_size")?;
        let voxel_size = super::metadata_usize(&model, "msos.voxel_size")?;
        Ok(Self { model, crop_size, voxel_size })
    }

    /// Side `P` of the crops the model takes.
    pub fn crop_size(&self) -> usize {
        self.crop_size
    }

    /// Side `V` of the voxel grid it predicts.
    pub fn voxel_size(&self) -> usize {
        self.voxel_size
    }

    /// Whether the model predicts `r_crop` (`msos/2`) rather than `r_norm` (`msos/1`).
    fn predicts_r_crop(&self) -> bool {
        self.model.contract_id() == CONTRACT.id
    }

    /// The contract it was checked against (`msos/2` or `msos/1`).
    pub fn contract_id(&self) -> &'static str {
        self.model.contract_id()
    }

    /// Runs a batch of crops.
    pub fn predict(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError> {
        let inputs: Vec<&[f32]> = crops.iter().map(|c| c.input).collect();
        let input = super::stack_crops(&inputs, self.crop_size, "msos")?;
        let outputs = self.model.run_f32(vec![input.into_dyn()])?;
        let broken = |problem: String| PipelineError::Contract { path: self.model.path().to_path_buf(), problem };
        let [voxels, z, r] = <[ndarray::ArrayD<f32>; 3]>::try_from(outputs).map_err(|_| broken("expected 3 outputs".to_owned()))?;
        let n = crops.len();
        let v3 = self.voxel_size.pow(3);
        let voxels = voxels.as_standard_layout();
        let voxels = voxels
            .as_slice()
            .filter(|f| f.len() == n * v3)
            .ok_or_else(|| broken(format!("voxel_logits has shape {:?} for a batch of {n}", voxels.shape())))?;
        let radius = if self.predicts_r_crop() { "r_crop" } else { "r_norm" };
        if z.len() != n || r.len() != n {
            return Err(broken(format!("z_noce / {radius} have {} / {} values for a batch of {n}", z.len(), r.len())));
        }
        Ok(crops
            .iter()
            .enumerate()
            .map(|(i, crop)| {
                let r = f64::from(r[[i]]);
                MsosOutput {
                    voxel_logits: voxels[i * v3..(i + 1) * v3].to_vec(),
                    z_noce: f64::from(z[[i]]),
                    r_norm: if self.predicts_r_crop() { r_norm_from_r_crop(r, crop.focal_px, crop.window_side_px) } else { r },
                }
            })
            .collect())
    }
}
