//! Input files of `msos predict`: detections (msos's own JSON, masks as PNG files) and sparse
//! depth points for RGB-OD.
//!
//! # Detections
//!
//! ```json
//! {"detections": [
//!   {"category": "mug", "score": 0.93, "bbox": [281, 337, 343, 379], "mask": "masks/mug.png"},
//!   {"category": 2, "bbox": [243, 412, 302, 488], "mask": "masks/bowl.png"}
//! ]}
//! ```
//!
//! * `category`: a name (`bottle`, `bowl`, `camera`, `can`, `laptop`, `mug`) or a NOCS class id
//!   (1..=6); resolved by the caller.
//! * `score`: optional, default 1.
//! * `bbox`: `[x_min, y_min, x_max, y_max]` in pixels, inclusive of the pixels at both ends
//!   (columns `x_min..=x_max`), pixel-centre convention of [`crate::geometry::camera`]; it is
//!   the box the crop is centred on and the lifting fits.
//! * `mask`: a PNG file, relative to the JSON file's folder (or absolute), of the image's size;
//!   channel 0 non-zero = the object.
//!
//! Unknown keys are errors (a misspelt `"score"` must not silently become 1).
//!
//! # Sparse depth
//!
//! ```json
//! {"points": [{"u": 312.0, "v": 355.0, "depth_m": 1.31}]}
//! ```
//!
//! `u, v` in pixels (pixel-centre convention; the point's pixel is the nearest pixel centre),
//! `depth_m` the camera-frame depth (z) in metres.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::IoError;
use super::png::read_mask_png;

/// A detection's category as the file gives it.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(untagged)]
pub enum CategoryLabel {
    /// A NOCS class id.
    Id(u8),
    /// A category name.
    Name(String),
}

impl std::fmt::Display for CategoryLabel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Id(id) => write!(f, "class id {id}"),
            Self::Name(name) => write!(f, "{name:?}"),
        }
    }
}

/// One detection read from a file, its mask loaded and checked against the image size.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionInput {
    pub category: CategoryLabel,
    pub score: f32,
    /// `[x_min, y_min, x_max, y_max]`, inclusive, pixels.
    pub bbox: [f64; 4],
    /// Row-major, image size, `true` = object.
    pub mask: Vec<bool>,
    /// Where the mask came from (for messages).
    pub mask_path: PathBuf,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DetectionsFile {
    detections: Vec<DetectionEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DetectionEntry {
    category: CategoryLabel,
    #[serde(default = "default_score")]
    score: f32,
    bbox: [f64; 4],
    mask: PathBuf,
}

fn default_score() -> f32 {
    1.0
}

/// Reads a detections file (see the module docs) for an image of `width × height`. Errors name
/// the file at fault: malformed JSON, an unknown key, a non-finite or inverted box, a missing or
/// unreadable mask, a mask of another size.
pub fn read_detections_json(path: &Path, width: u32, height: u32) -> Result<Vec<DetectionInput>, IoError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let file: DetectionsFile = serde_json::from_str(&text).map_err(|err| {
        invalid(format!(
            "not a detections file ({err}); expected {{\"detections\": [{{\"category\": \"mug\", \"score\": 0.9, \"bbox\": [x_min, y_min, x_max, y_max], \"mask\": \"mask.png\"}}]}}"
        ))
    })?;
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::with_capacity(file.detections.len());
    for (index, entry) in file.detections.into_iter().enumerate() {
        let [x_min, y_min, x_max, y_max] = entry.bbox;
        if !entry.bbox.iter().all(|v| v.is_finite()) || x_min > x_max || y_min > y_max {
            return Err(invalid(format!("detection {index}: bbox {:?} is not [x_min, y_min, x_max, y_max] with min ≤ max", entry.bbox)));
        }
        if !entry.score.is_finite() {
            return Err(invalid(format!("detection {index}: score {} is not finite", entry.score)));
        }
        let mask_path = folder.join(&entry.mask);
        let mask = read_mask_png(&mask_path)?;
        if (mask.width(), mask.height()) != (width, height) {
            return Err(IoError::Invalid {
                path: mask_path,
                message: format!(
                    "mask of detection {index} in {} is {}x{} but the image is {width}x{height}",
                    path.display(),
                    mask.width(),
                    mask.height()
                ),
            });
        }
        out.push(DetectionInput {
            category: entry.category,
            score: entry.score,
            bbox: entry.bbox,
            mask: mask.as_raw().iter().map(|&v| v != 0).collect(),
            mask_path,
        });
    }
    Ok(out)
}

/// One observed depth of a sparse-depth file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SparseDepthPoint {
    pub u: f64,
    pub v: f64,
    pub depth_m: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SparseDepthFile {
    points: Vec<SparseDepthPoint>,
}

/// Reads a sparse-depth file (see the module docs). Errors name the file; which point belongs
/// to which object (and whether it lies in the image) is checked by the pipeline.
pub fn read_sparse_depth_json(path: &Path) -> Result<Vec<SparseDepthPoint>, IoError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let file: SparseDepthFile = serde_json::from_str(&text).map_err(|err| IoError::Invalid {
        path: path.to_path_buf(),
        message: format!("not a sparse-depth file ({err}); expected {{\"points\": [{{\"u\": 320, \"v\": 240, \"depth_m\": 1.2}}]}}"),
    })?;
    Ok(file.points)
}

#[cfg(test)]
mod tests {
    use image::GrayImage;

    use super::*;
    use crate::io::png::write_gray_png;

    #[test]
    fn reads_detections_with_masks_relative_to_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("m")).unwrap();
        let mask = GrayImage::from_fn(4, 3, |x, y| image::Luma([if x == 1 && y == 2 { 200 } else { 0 }]));
        write_gray_png(&dir.path().join("m/a.png"), &mask).unwrap();
        let json = dir.path().join("dets.json");
        std::fs::write(&json, r#"{"detections":[{"category":"mug","score":0.5,"bbox":[1,2,1,2],"mask":"m/a.png"},{"category":4,"bbox":[0,0,3,2],"mask":"m/a.png"}]}"#).unwrap();
        let dets = read_detections_json(&json, 4, 3).unwrap();
        assert_eq!(dets.len(), 2);
        assert_eq!(dets[0].category, CategoryLabel::Name("mug".into()));
        assert_eq!(dets[1].category, CategoryLabel::Id(4));
        assert_eq!((dets[0].score, dets[1].score), (0.5, 1.0));
        assert_eq!(dets[0].mask.iter().position(|&m| m), Some(2 * 4 + 1));
        assert_eq!(dets[0].mask.iter().filter(|&&m| m).count(), 1);

        // Wrong image size: the error names the mask file and both sizes.
        let err = read_detections_json(&json, 5, 3).unwrap_err().to_string();
        assert!(err.contains("a.png") && err.contains("4x3") && err.contains("5x3"), "{err}");
        // Malformed JSON, unknown keys, bad boxes, missing masks.
        for (text, needle) in [
            ("{\"detections\": [", "not a detections file"),
            (r#"{"detections":[{"category":"mug","scroe":1,"bbox":[0,0,1,1],"mask":"m/a.png"}]}"#, "scroe"),
            (r#"{"detections":[{"category":"mug","bbox":[3,0,1,1],"mask":"m/a.png"}]}"#, "min ≤ max"),
            (r#"{"detections":[{"category":"mug","bbox":[0,0,1,1],"mask":"m/none.png"}]}"#, "none.png"),
        ] {
            std::fs::write(&json, text).unwrap();
            let err = read_detections_json(&json, 4, 3).unwrap_err();
            let message = format!("{err} {:?}", std::error::Error::source(&err).map(|s| s.to_string()));
            assert!(message.contains(needle), "{text}: {message}");
        }
    }

    #[test]
    fn reads_sparse_depth_and_rejects_malformed_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pt.json");
        std::fs::write(&path, r#"{"points":[{"u":1.5,"v":2,"depth_m":0.75}]}"#).unwrap();
        assert_eq!(read_sparse_depth_json(&path).unwrap(), vec![SparseDepthPoint { u: 1.5, v: 2.0, depth_m: 0.75 }]);
        for text in [r#"{"points":[{"u":1,"v":2}]}"#, r#"{"points":[{"u":1,"v":2,"depth":1}]}"#, "[1, 2]", "{\"points\": [{\"u\": NaN}]}"] {
            std::fs::write(&path, text).unwrap();
            let err = read_sparse_depth_json(&path).unwrap_err().to_string();
            assert!(err.contains("pt.json") && err.contains("not a sparse-depth file"), "{text}: {err}");
        }
        assert!(read_sparse_depth_json(&dir.path().join("missing.json")).unwrap_err().to_string().contains("missing.json"));
    }
}
