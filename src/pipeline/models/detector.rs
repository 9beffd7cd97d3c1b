//! The detector: an ONNX network whose output [`crate::pipeline::detector`] turns into
//! detections (class, score, box, full-resolution mask). Two contracts are read; the model's
//! `msos.contract` says which.
//!
//! # Contract `detector/2` (centre-and-offset instance segmentation)
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `image` | f32 | `[batch, 3, height, width]` | the letterboxed canvas ([`crate::pipeline::detector::letterbox`]): longer side `msos.image_long_side`, padded to multiples of `msos.size_multiple`, normalised |
//! | out | `semantic` | f32 | `[batch, 7, height/4, width/4]` | class logits (0 = background, 1..6 = categories) per cell |
//! | out | `center` | f32 | `[batch, 1, height/4, width/4]` | instance-centre heat map in `[0, 1]` |
//! | out | `offset` | f32 | `[batch, 2, height/4, width/4]` | `(x, y)` from the cell centre to its instance's centre, canvas pixels |
//!
//! Metadata: `msos.image_long_side`, `msos.size_multiple`, `msos.output_stride` (4),
//! `msos.score_threshold` (the documented default), `msos.rgb_mean`, `msos.rgb_std`; optional
//! `msos.foreground_margin` (the logit margin of the foreground test, 0 when absent).
//!
//! # Contract `detector/1` (semantic segmentation + boundary, the first shipped detector)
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
use crate::pipeline::detector::centers::{detections_from_centers, CenterConfig, CenterOutputs, CLASS_CHANNELS, STRIDE};
use crate::pipeline::detector::letterbox::Letterbox;
use crate::pipeline::detector::{detections_from_logits, detector_input, Detection, DetectorConfig, OUTPUT_CHANNELS};
use crate::pipeline::runtime::Runtime;

const IMAGE: TensorSpec = TensorSpec {
    name: "image",
    element_type: TensorElementType::Float32,
    shape: &[Dim::Dynamic("batch"), Dim::Fixed(3), Dim::Dynamic("height"), Dim::Dynamic("width")],
};

pub const CONTRACT: ModelContract = ModelContract {
    id: "detector/2",
    inputs: &[IMAGE],
    outputs: &[
        TensorSpec {
            name: "semantic",
            element_type: TensorElementType::Float32,
            shape: &[Dim::Dynamic("batch"), Dim::Fixed(CLASS_CHANNELS as i64), Dim::Dynamic("height/4"), Dim::Dynamic("width/4")],
        },
        TensorSpec {
            name: "center",
            element_type: TensorElementType::Float32,
            shape: &[Dim::Dynamic("batch"), Dim::Fixed(1), Dim::Dynamic("height/4"), Dim::Dynamic("width/4")],
        },
        TensorSpec {
            name: "offset",
            element_type: TensorElementType::Float32,
            shape: &[Dim::Dynamic("batch"), Dim::Fixed(2), Dim::Dynamic("height/4"), Dim::Dynamic("width/4")],
        },
    ],
    required_metadata: &["msos.image_long_side", "msos.size_multiple", "msos.output_stride", "msos.score_threshold", "msos.rgb_mean", "msos.rgb_std"],
};

pub const CONTRACT_V1: ModelContract = ModelContract {
    id: "detector/1",
    inputs: &[IMAGE],
    outputs: &[TensorSpec {
        name: "logits",
        element_type: TensorElementType::Float32,
        shape: &[Dim::Dynamic("batch"), Dim::Fixed(OUTPUT_CHANNELS as i64), Dim::Dynamic("height"), Dim::Dynamic("width")],
    }],
    required_metadata: &["msos.image_height", "msos.image_width", "msos.rgb_mean", "msos.rgb_std"],
};

/// How a loaded detector is fed and read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DetectorKind {
    /// detector/2: letterboxed to a long side, any aspect ratio.
    Centers { long_side: usize, size_multiple: usize, score_threshold: f32, foreground_margin: f32 },
    /// detector/1: every image resized to one working size.
    Segmenter { width: usize, height: usize },
}

/// The loaded detector.
#[derive(Debug)]
pub struct DetectorModel {
    model: OnnxModel,
    kind: DetectorKind,
}

impl DetectorModel {
    /// Loads a detector/2 or detector/1 model (by its `msos.contract`).
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        let model = OnnxModel::load_one_of(runtime, path, &[&CONTRACT, &CONTRACT_V1])?;
        check_preprocessing(&model)?;
        let kind = if model.contract_id() == CONTRACT.id {
            let stride = super::metadata_usize(&model, "msos.output_stride")?;
            let size_multiple = super::metadata_usize(&model, "msos.size_multiple")?;
            let long_side = super::metadata_usize(&model, "msos.image_long_side")?;
            let broken = |problem: String| PipelineError::Contract { path: path.to_path_buf(), problem };
            if stride != STRIDE {
                return Err(broken(format!("metadata `msos.output_stride` = {stride}, but this msos reads stride {STRIDE}")));
            }
            if size_multiple == 0 || size_multiple % STRIDE != 0 || long_side < size_multiple {
                return Err(broken(format!("`msos.size_multiple` = {size_multiple} must be a multiple of {STRIDE} and at most `msos.image_long_side` = {long_side}")));
            }
            let text = model.metadata_value("msos.score_threshold")?;
            let score_threshold: f32 = text
                .trim()
                .parse()
                .ok()
                .filter(|t: &f32| (0.0..=1.0).contains(t))
                .ok_or_else(|| broken(format!("metadata `msos.score_threshold` = `{text}` is not a number in [0, 1]")))?;
            let foreground_margin = parse_foreground_margin(model.metadata().get("msos.foreground_margin").map(String::as_str)).map_err(broken)?;
            DetectorKind::Centers { long_side, size_multiple, score_threshold, foreground_margin }
        } else {
            DetectorKind::Segmenter {
                width: super::metadata_usize(&model, "msos.image_width")?,
                height: super::metadata_usize(&model, "msos.image_height")?,
            }
        };
        Ok(Self { model, kind })
    }

    pub fn kind(&self) -> DetectorKind {
        self.kind
    }

    /// The model's default score threshold (detector/2; detector/1 keeps every component).
    pub fn default_score_threshold(&self) -> f32 {
        match self.kind {
            DetectorKind::Centers { score_threshold, .. } => score_threshold,
            DetectorKind::Segmenter { .. } => 0.0,
        }
    }

    /// Detects the objects of one RGB image (row-major, 3 bytes a pixel). Masks are at the
    /// image's resolution.
    pub fn detect(&self, rgb: &[u8], width: u32, height: u32, config: &DetectorConfig) -> Result<Vec<Detection>, PipelineError> {
        if rgb.len() != 3 * width as usize * height as usize || width == 0 || height == 0 {
            return Err(PipelineError::InvalidInput {
                model: "detector".to_owned(),
                problem: format!("{} bytes for a {width}x{height} RGB image", rgb.len()),
            });
        }
        let shape_error = |err: ndarray::ShapeError| PipelineError::InvalidInput { model: "detector".to_owned(), problem: err.to_string() };
        match self.kind {
            DetectorKind::Segmenter { width: w, height: h } => {
                let input = Array4::from_shape_vec((1, 3, h, w), detector_input(rgb, width, height, w, h)).map_err(shape_error)?;
                let logits = self.model.run_f32(vec![input.into_dyn()])?.remove(0);
                let flat = self.contiguous(&logits, "logits")?;
                let mut detections = detections_from_logits(&flat, w, h, width, height, config)?;
                if let Some(threshold) = config.score_threshold {
                    detections.retain(|d| d.score >= threshold);
                }
                Ok(detections)
            }
            DetectorKind::Centers { long_side, size_multiple, score_threshold, foreground_margin } => {
                let letterbox = Letterbox::fit_long_side(width, height, long_side, size_multiple);
                let (cw, ch) = (letterbox.canvas_w, letterbox.canvas_h);
                let input = Array4::from_shape_vec((1, 3, ch, cw), letterbox.input(rgb)).map_err(shape_error)?;
                let outputs = self.model.run_f32(vec![input.into_dyn()])?;
                let (gw, gh) = (cw / STRIDE, ch / STRIDE);
                for (name, output) in ["semantic", "center", "offset"].iter().zip(&outputs) {
                    if output.shape()[2..] != [gh, gw] {
                        return Err(PipelineError::Contract {
                            path: self.model.path().to_path_buf(),
                            problem: format!("output `{name}` is {:?} for a {cw}x{ch} input; stride {STRIDE} gives {gh}x{gw}", output.shape()),
                        });
                    }
                }
                let semantic = self.contiguous(&outputs[0], "semantic")?;
                let center = self.contiguous(&outputs[1], "center")?;
                let offset = self.contiguous(&outputs[2], "offset")?;
                let out = CenterOutputs { semantic: &semantic, center: &center, offset: &offset, grid_w: gw, grid_h: gh };
                let centers = CenterConfig {
                    score_threshold: config.score_threshold.unwrap_or(score_threshold),
                    min_area_px: config.min_area_px,
                    foreground_margin,
                    ..CenterConfig::default()
                };
                detections_from_centers(&out, &letterbox, &centers)
            }
        }
    }

    fn contiguous(&self, array: &ndarray::ArrayD<f32>, name: &str) -> Result<Vec<f32>, PipelineError> {
        let standard = array.as_standard_layout();
        standard.as_slice().map(<[f32]>::to_vec).ok_or_else(|| PipelineError::Contract {
            path: self.model.path().to_path_buf(),
            problem: format!("output `{name}` is not contiguous"),
        })
    }
}

/// `msos.foreground_margin`: optional, 0 when absent (the models before it were measured so).
fn parse_foreground_margin(text: Option<&str>) -> Result<f32, String> {
    let Some(text) = text else { return Ok(0.0) };
    text.trim()
        .parse()
        .ok()
        .filter(|m: &f32| m.is_finite())
        .ok_or_else(|| format!("metadata `msos.foreground_margin` = `{text}` is not a finite number"))
}

#[cfg(test)]
mod tests {
    use super::parse_foreground_margin;

    #[test]
    fn foreground_margin_is_optional_and_must_be_a_finite_number() {
        assert_eq!(parse_foreground_margin(None), Ok(0.0));
        assert_eq!(parse_foreground_margin(Some(" 3.0 ")), Ok(3.0));
        assert_eq!(parse_foreground_margin(Some("-0.5")), Ok(-0.5));
        for bad in ["", "three", "NaN", "inf"] {
            let err = parse_foreground_margin(Some(bad)).unwrap_err();
            assert!(err.contains("msos.foreground_margin") && err.contains(&format!("`{bad}`")), "{err}");
        }
    }
}
