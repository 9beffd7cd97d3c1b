//! The detector: a semantic segmenter whose output [`crate::pipeline::detector`] turns into
//! detections (class, score, box, mask).
//!
//! # Contract `detector/1`
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `image` | f32 | `[batch, 3, height, width]` | the image resized to the working size, normalised ([`crate::pipeline::detector::detector_input`]) |
//! | out | `logits` | f32 | `[batch, 8, height, width]` | 7 class logits (0 = background, 1..6 = categories), then the instance-boundary logit |
//!
//! Metadata: `msos.image_height`, `msos.image_width` (the working size it was trained at, which
//! msos resizes every image to), `msos.rgb_mean`, `msos.rgb_std`.

use std::path::Path;

use ndarray::Array4;
use ort::value::TensorElementType;

use super::{check_preprocessing, Dim, ModelContract, OnnxModel, TensorSpec};
use crate::pipeline::PipelineError;
use crate::pipeline::detector::{detections_from_logits, detector_input, Detection, DetectorConfig, OUTPUT_CHANNELS};
use crate::pipeline::runtime::Runtime;

pub const CONTRACT: ModelContract = ModelContract {
    id: "detector/1",
    inputs: &[TensorSpec {
        name: "image",
        element_type: TensorElementType::Float32,
        shape: &[Dim::Dynamic("batch"), Dim::Fixed(3), Dim::Dynamic("height"), Dim::Dynamic("width")],
    }],
    outputs: &[TensorSpec {
        name: "logits",
        element_type: TensorElementType::Float32,
        shape: &[Dim::Dynamic("batch"), Dim::Fixed(OUTPUT_CHANNELS as i64), Dim::Dynamic("height"), Dim::Dynamic("width")],
    }],
    required_metadata: &["msos.image_height", "msos.image_width", "msos.rgb_mean", "msos.rgb_std"],
};

/// The loaded detector.
#[derive(Debug)]
pub struct DetectorModel {
    model: OnnxModel,
    work_width: usize,
    work_height: usize,
}

impl DetectorModel {
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        let model = OnnxModel::load(runtime, path, &CONTRACT)?;
        check_preprocessing(&model)?;
        let work_width = super::metadata_usize(&model, "msos.image_width")?;
        let work_height = super::metadata_usize(&model, "msos.image_height")?;
        Ok(Self { model, work_width, work_height })
    }

    /// The working size `(width, height)` images are resized to.
    pub fn working_size(&self) -> (usize, usize) {
        (self.work_width, self.work_height)
    }

    /// Detects the objects of one RGB image (row-major, 3 bytes a pixel).
    pub fn detect(&self, rgb: &[u8], width: u32, height: u32, config: &DetectorConfig) -> Result<Vec<Detection>, PipelineError> {
        let (w, h) = (self.work_width, self.work_height);
        if rgb.len() != 3 * width as usize * height as usize || width == 0 || height == 0 {
            return Err(PipelineError::InvalidInput {
                model: "detector".to_owned(),
                problem: format!("{} bytes for a {width}x{height} RGB image", rgb.len()),
            });
        }
        let input = Array4::from_shape_vec((1, 3, h, w), detector_input(rgb, width, height, w, h))
            .map_err(|err| PipelineError::InvalidInput { model: "detector".to_owned(), problem: err.to_string() })?;
        let logits = self.model.run_f32(vec![input.into_dyn()])?.remove(0);
        let logits = logits.as_standard_layout();
        let flat = logits.as_slice().ok_or_else(|| PipelineError::Contract {
            path: self.model.path().to_path_buf(),
            problem: "logits are not contiguous".to_owned(),
        })?;
        detections_from_logits(flat, w, h, width, height, config)
    }
}
