//! The NOCS network: per-pixel normalised object coordinates on the crop, for each category.
//!
//! # Contract `nocs/1`
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `crop` | f32 | `[batch, 4, P, P]` | the crop of [`crate::pipeline::crop`]: normalised RGB + mask |
//! | out | `nocs` | f32 | `[batch, 18, P, P]` | NOCS colours in `[0, 1]` (coordinate + 0.5, object frame of docs/architecture.md §3), channels `3·(class_id − 1) + {x, y, z}` |
//!
//! Metadata: `msos.crop_size` = P, `msos.rgb_mean`, `msos.rgb_std`, `msos.crop_margin`.

use std::path::Path;

use ort::value::TensorElementType;

use super::{check_preprocessing, CropInput, Dim, ModelContract, OnnxModel, TensorSpec};
use crate::dataset::Category;
use crate::pipeline::PipelineError;
use crate::pipeline::runtime::Runtime;

/// Output channels: x, y, z for each of the six categories.
pub const CHANNELS: usize = 18;

pub const CONTRACT: ModelContract = ModelContract {
    id: "nocs/1",
    inputs: &[TensorSpec {
        name: "crop",
        element_type: TensorElementType::Float32,
        shape: &[Dim::Dynamic("batch"), Dim::Fixed(4), Dim::Metadata("msos.crop_size"), Dim::Metadata("msos.crop_size")],
    }],
    outputs: &[TensorSpec {
        name: "nocs",
        element_type: TensorElementType::Float32,
        shape: &[Dim::Dynamic("batch"), Dim::Fixed(CHANNELS as i64), Dim::Metadata("msos.crop_size"), Dim::Metadata("msos.crop_size")],
    }],
    required_metadata: &["msos.crop_size", "msos.crop_margin", "msos.rgb_mean", "msos.rgb_std"],
};

/// The loaded NOCS model.
#[derive(Debug)]
pub struct NocsModel {
    model: OnnxModel,
    crop_size: usize,
}

impl NocsModel {
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        let model = OnnxModel::load(runtime, path, &CONTRACT)?;
        check_preprocessing(&model)?;
        let crop_size = super::metadata_usize(&model, "msos.crop_size")?;
        Ok(Self { model, crop_size })
    }

    pub fn crop_size(&self) -> usize {
        self.crop_size
    }

    /// NOCS colours of each crop for its category: `[3, P, P]` flattened, values in `[0, 1]`.
    pub fn predict(&self, crops: &[CropInput<'_>]) -> Result<Vec<Vec<f32>>, PipelineError> {
        let p = self.crop_size;
        let inputs: Vec<&[f32]> = crops.iter().map(|c| c.input).collect();
        let input = super::stack_crops(&inputs, p, "nocs")?;
        let output = self.model.run_f32(vec![input.into_dyn()])?.remove(0);
        let output = output.as_standard_layout();
        let flat = output.as_slice().filter(|f| f.len() == crops.len() * CHANNELS * p * p).ok_or_else(|| PipelineError::Contract {
            path: self.model.path().to_path_buf(),
            problem: format!("nocs has shape {:?} for a batch of {}", output.shape(), crops.len()),
        })?;
        Ok(crops.iter().enumerate().map(|(i, crop)| class_channels(flat, i, crop.category, p * p).to_vec()).collect())
    }
}

/// The 3 planes of `category` for crop `i` of a `[batch, 18, P, P]` NOCS output (`plane` = P²).
fn class_channels(flat: &[f32], i: usize, category: Category, plane: usize) -> &[f32] {
    let start = (i * CHANNELS + 3 * (category.class_id() as usize - 1)) * plane;
    &flat[start..start + 3 * plane]
}
