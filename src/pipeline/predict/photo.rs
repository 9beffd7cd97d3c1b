//! One photograph end to end, as `msos predict` and the Python bindings run it: the detections
//! (given, or found by the loaded detector), each object's RGB-OD depth point from the sparse
//! depth, the pipeline ([`predict_image`]), and why an object that asked for a point got none.
//!
//! Reading files, choosing the intrinsics and writing outputs stay with the callers; this is the
//! part both must do the same way.

use std::time::Instant;

use image::RgbImage;

use super::rgbod::{assign_depth_points, depth_points_from_map, mark_missing_depth_points, DepthPoint};
use super::{predict_image, DepthMap, ImagePrediction, LoadedModels, PredictConfig, PredictModes};
use crate::geometry::{ImageSize, Intrinsics};
use crate::io::sparse_depth::SparseDepth;
use crate::pipeline::detector::{Detection, DetectorConfig};
use crate::pipeline::PipelineError;

/// Sparse depth for RGB-OD and the name its messages give it (a file path, `"sparse_depth"`).
#[derive(Debug, Clone, Copy)]
pub struct SparseDepthInput<'a> {
    pub depth: &'a SparseDepth,
    pub name: &'a str,
}

/// The inputs of [`predict_photo`].
#[derive(Debug, Clone)]
pub struct PhotoInputs<'a> {
    pub rgb: &'a RgbImage,
    /// Of the image's size, or without a size (then bound to it).
    pub intrinsics: &'a Intrinsics,
    /// The objects; `None`: run the loaded detector.
    pub detections: Option<Vec<Detection>>,
    /// At most one point per object; objects without one keep the RGB result.
    pub sparse_depth: Option<SparseDepthInput<'a>>,
    /// Where the pose stage takes its depth and NOCS coordinates from.
    pub modes: PredictModes<'a>,
    /// Seed of the RANSAC draws.
    pub seed: u64,
    /// [`super::PredictConfig::mirror_tta`].
    pub mirror_tta: bool,
    /// How the loaded detector's output is kept (used only when `detections` is `None`).
    pub detector: DetectorConfig,
}

/// What [`predict_photo`] found.
#[derive(Debug, Clone)]
pub struct PhotoPrediction {
    /// The detections the pipeline ran on (given or detected), aligned with
    /// `prediction.objects`.
    pub detections: Vec<Detection>,
    pub prediction: ImagePrediction,
    /// Milliseconds the detector took (0 for given detections).
    pub detect_ms: f64,
}

/// Per detection its RGB-OD point, and why an object that asked for one got none (both aligned
/// with the detections; the second empty when every object that asked got one).
pub type ObjectDepthPoints = (Vec<Option<DepthPoint>>, Vec<Option<String>>);

/// Per detection its RGB-OD point and, for one that asked for a point but got none, why. JSON
/// points go to the mask that holds them (an error for a point outside the image, in no mask or
/// in two); a depth map gives each object the valid pixel of its mask nearest the mask's
/// centroid. `name` names the sparse depth in the reasons.
pub fn object_depth_points(sparse: &SparseDepth, detections: &[Detection], size: ImageSize, name: &str) -> Result<ObjectDepthPoints, PipelineError> {
    match sparse {
        SparseDepth::Points(points) => Ok((assign_depth_points(points, detections, size.width, size.height)?, Vec::new())),
        SparseDepth::MapMm(depth_mm) => {
            let points = depth_points_from_map(detections, &DepthMap::from_depth_mm(depth_mm))?;
            let missing = points.iter().map(|p| p.is_none().then(|| format!("no pixel of the mask has a depth reading in {name}"))).collect();
            Ok((points, missing))
        }
    }
}

/// Runs the whole pipeline on one photograph with the loaded models (see the module docs).
///
/// Errors: no detections given and no detector loaded, a sparse-depth point that fits no object
/// (the error names `sparse_depth.name`), and [`predict_image`]'s. Per-object problems are
/// failure records in the result.
pub fn predict_photo(models: &LoadedModels, inputs: PhotoInputs<'_>) -> Result<PhotoPrediction, PipelineError> {
    let size = ImageSize::new(inputs.rgb.width(), inputs.rgb.height());
    let start = Instant::now();
    let (detections, detect_ms) = match (inputs.detections, &models.detector) {
        (Some(detections), _) => (detections, 0.0),
        (None, Some(detector)) => {
            let found = detector.detect(inputs.rgb.as_raw(), size.width, size.height, &inputs.detector)?;
            (found, start.elapsed().as_secs_f64() * 1e3)
        }
        (None, None) => return Err(PipelineError::Predict("no detections were given and no detector is loaded".to_owned())),
    };
    let (depth_points, missing_points) = match inputs.sparse_depth {
        Some(sparse) => object_depth_points(sparse.depth, &detections, size, sparse.name).map_err(|source| in_sparse_depth(sparse.name, source))?,
        None => (Vec::new(), Vec::new()),
    };
    let config = PredictConfig { mirror_tta: inputs.mirror_tta, ..models.predict_config(inputs.seed) };
    let mut prediction = predict_image(&models.networks, inputs.rgb, inputs.intrinsics, &detections, &depth_points, &inputs.modes, &config)?;
    mark_missing_depth_points(&mut prediction.objects, &missing_points);
    Ok(PhotoPrediction { detections, prediction, detect_ms })
}

/// A sparse-depth error with the input it came from.
pub fn in_sparse_depth(name: &str, source: PipelineError) -> PipelineError {
    PipelineError::SparseDepth { name: name.to_owned(), source: Box::new(source) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Category;
    use crate::io::sparse_depth::SparseDepthPoint;
    use crate::pipeline::crop::PixelBox;

    /// Two 2 × 2 objects side by side in a 4 × 2 image.
    fn detections() -> Vec<Detection> {
        let object = |x0: usize| {
            let mask = (0..8).map(|k| (x0..x0 + 2).contains(&(k % 4))).collect();
            let x = x0 as f64;
            Detection { category: Category::Mug, score: 1.0, bbox: PixelBox { x_min: x, y_min: 0.0, x_max: x + 1.0, y_max: 1.0 }, mask }
        };
        vec![object(0), object(2)]
    }

    #[test]
    fn a_depth_map_gives_each_object_a_reading_or_says_why_not() {
        let size = ImageSize::new(4, 2);
        // A reading only at (3, 1), in the second object.
        let mut mm = image::ImageBuffer::new(4, 2);
        mm.put_pixel(3, 1, image::Luma([1500u16]));
        let (points, missing) = object_depth_points(&SparseDepth::MapMm(mm), &detections(), size, "d.png").unwrap();
        assert_eq!(points, vec![None, Some(DepthPoint { pixel: (3, 1), depth_m: 1.5 })]);
        assert_eq!(missing, vec![Some("no pixel of the mask has a depth reading in d.png".to_owned()), None]);
    }

    #[test]
    fn points_go_to_their_masks_and_a_stray_point_names_the_input() {
        let size = ImageSize::new(4, 2);
        let points = SparseDepth::Points(vec![SparseDepthPoint { u: 2.0, v: 0.0, depth_m: 1.25 }]);
        let (assigned, missing) = object_depth_points(&points, &detections(), size, "p.json").unwrap();
        assert_eq!(assigned, vec![None, Some(DepthPoint { pixel: (2, 0), depth_m: 1.25 })]);
        assert!(missing.is_empty());
        let stray = SparseDepth::Points(vec![SparseDepthPoint { u: 9.0, v: 0.0, depth_m: 1.0 }]);
        let err = object_depth_points(&stray, &detections(), size, "p.json").map_err(|e| in_sparse_depth("p.json", e)).unwrap_err();
        let chain = format!("{err}: {}", std::error::Error::source(&err).unwrap());
        assert!(chain.starts_with("sparse depth p.json: invalid input for sparse depth: point 0"), "{chain}");
    }
}
