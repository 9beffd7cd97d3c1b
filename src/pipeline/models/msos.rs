//! The MSOS network: voxel occupancy of the object in the normalised view frame, and the NOCE
//! depth and normalised radius (see [`crate::pipeline::targets`]).
//!
//! # Contract `msos/1`
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `crop` | f32 | `[batch, 4, P, P]` | the crop of [`crate::pipeline::crop`]: normalised RGB + mask |
//! | out | `voxel_logits` | f32 | `[batch, V, V, V]` | occupancy logits, grid over `[-0.5, 0.5]³` of the normalised view frame, index `[z][y][x]` |
//! | out | `z_noce` | f32 | `[batch]` | `Z · τ / f` (`Z` metres) |
//! | out | `r_norm` | f32 | `[batch]` | `R / Z` (`R` = bounding-sphere radius, metres) |
//!
//! Metadata: `msos.crop_size` = P, `msos.voxel_size` = V, `msos.crop_margin`, `msos.rgb_mean`,
//! `msos.rgb_std` (must equal the constants of [`crate::pipeline::crop`], so the export was
//! trained on exactly the crops this binary cuts).

use std::path::Path;

use ort::value::TensorElementType;

use super::{check_preprocessing, Dim, ModelContract, OnnxModel, TensorSpec};
use crate::pipeline::PipelineError;
use crate::pipeline::runtime::Runtime;

pub const CONTRACT: ModelContract = ModelContract {
    id: "msos/1",
    inputs: &[TensorSpec {
        name: "crop",
        element_type: TensorElementType::Float32,
        shape: &[Dim::Dynamic("batch"), Dim::Fixed(4), Dim::Metadata("msos.crop_size"), Dim::Metadata("msos.crop_size")],
    }],
    outputs: &[
        TensorSpec {
            name: "voxel_logits",
            element_type: TensorElementType::Float32,
            shape: &[
                Dim::Dynamic("batch"),
                Dim::Metadata("msos.voxel_size"),
                Dim::Metadata("msos.voxel_size"),
                Dim::Metadata("msos.voxel_size"),
            ],
        },
        TensorSpec { name: "z_noce", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] },
        TensorSpec { name: "r_norm", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] },
    ],
    required_metadata: &["msos.crop_size", "msos.voxel_size", "msos.crop_margin", "msos.rgb_mean", "msos.rgb_std"],
};

/// What the MSOS network says about one crop.
#[derive(Debug, Clone, PartialEq)]
pub struct MsosOutput {
    /// `V³` logits, index `(z·V + y)·V + x`.
    pub voxel_logits: Vec<f32>,
    pub z_noce: f64,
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
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        let model = OnnxModel::load(runtime, path, &CONTRACT)?;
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

    /// Runs a batch of crops (each `[4, P, P]` flattened).
    pub fn predict(&self, crops: &[&[f32]]) -> Result<Vec<MsosOutput>, PipelineError> {
        let p = self.crop_size;
        let input = super::stack_crops(crops, p, "msos")?;
        let outputs = self.model.run_f32(vec![input.into_dyn()])?;
        let [voxels, z, r] = <[ndarray::ArrayD<f32>; 3]>::try_from(outputs).map_err(|_| PipelineError::Contract {
            path: self.model.path().to_path_buf(),
            problem: "expected 3 outputs".to_owned(),
        })?;
        let v3 = self.voxel_size.pow(3);
        let voxels = voxels.as_standard_layout();
        let flat = voxels.as_slice().filter(|f| f.len() == crops.len() * v3).ok_or_else(|| PipelineError::Contract {
            path: self.model.path().to_path_buf(),
            problem: format!("voxel_logits has shape {:?} for a batch of {}", voxels.shape(), crops.len()),
        })?;
        if z.len() != crops.len() || r.len() != crops.len() {
            return Err(PipelineError::Contract {
                path: self.model.path().to_path_buf(),
                problem: format!("z_noce / r_norm have {} / {} values for a batch of {}", z.len(), r.len(), crops.len()),
            });
        }
        Ok((0..crops.len())
            .map(|i| MsosOutput {
                voxel_logits: flat[i * v3..(i + 1) * v3].to_vec(),
                z_noce: z[[i]] as f64,
                r_norm: r[[i]] as f64,
            })
            .collect())
    }
}
