//! Sparse-depth files for RGB-OD (`msos predict --sparse-depth`): observed depths as JSON
//! points, or a depth PNG from which each object takes one pixel.
//!
//! ```json
//! {"points": [{"u": 312.0, "v": 355.0, "depth_m": 1.31}]}
//! ```
//!
//! `u, v` in pixels (pixel-centre convention; the point's pixel is the nearest pixel centre),
//! `depth_m` the camera-frame depth (z) in metres. Or ([`read_sparse_depth`]) a depth PNG:
//! 16-bit grey, millimetres, 0 = no reading, of the image's size; each object then takes one
//! pixel of it ([`crate::pipeline::predict::rgbod::depth_point_from_map`]). JSON and PNG are
//! told apart by the file's content; an extension (`.json`, `.png`) that says otherwise is an
//! error.

use std::path::Path;

use serde::Deserialize;

use super::IoError;
use super::png::{read_depth_png, Depth16Image, DepthEncoding};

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

/// A sparse-depth input: points, or a depth map to take one pixel per object from.
#[derive(Debug, Clone, PartialEq)]
pub enum SparseDepth {
    Points(Vec<SparseDepthPoint>),
    /// Millimetres, 0 = no reading; the image's size.
    MapMm(Depth16Image),
}

/// Reads a sparse-depth file (see the module docs); every depth must be finite and > 0. Errors
/// name the file (and the point); which point belongs to which object (and whether it lies in
/// the image) is checked by the pipeline.
pub fn read_sparse_depth_json(path: &Path) -> Result<Vec<SparseDepthPoint>, IoError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    parse_sparse_depth_json(&text, path)
}

fn parse_sparse_depth_json(text: &str, path: &Path) -> Result<Vec<SparseDepthPoint>, IoError> {
    let file: SparseDepthFile = serde_json::from_str(text).map_err(|err| IoError::Invalid {
        path: path.to_path_buf(),
        message: format!("not a sparse-depth file ({err}); expected {{\"points\": [{{\"u\": 320, \"v\": 240, \"depth_m\": 1.2}}]}} or a uint16 depth PNG"),
    })?;
    if let Some((i, p)) = file.points.iter().enumerate().find(|(_, p)| !(p.depth_m.is_finite() && p.depth_m > 0.0)) {
        return Err(IoError::Invalid {
            path: path.to_path_buf(),
            message: format!("point {i}: depth_m {} is not a depth (a finite number of metres > 0)", p.depth_m),
        });
    }
    Ok(file.points)
}

/// The 8 bytes every PNG file starts with.
const PNG_SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// Reads a sparse-depth file of either kind (JSON points or a depth PNG, told apart by content)
/// for an image of `width × height`. Errors: an extension that contradicts the content, a PNG
/// that is not 16-bit grey or not of the image's size, malformed JSON.
pub fn read_sparse_depth(path: &Path, width: u32, height: u32) -> Result<SparseDepth, IoError> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let is_png = bytes.starts_with(PNG_SIGNATURE);
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match (is_png, extension.as_deref()) {
        (true, Some("json")) => Err(invalid("is named .json but is a PNG image; name it .png to use it as a depth map".into())),
        (false, Some("png")) => Err(invalid("is named .png but is not a PNG image (no PNG signature); a sparse-depth PNG is 16-bit grey, millimetres".into())),
        (true, _) => {
            let (depth, encoding) = read_depth_png(path).map_err(|err| match err {
                IoError::Invalid { path, message } => IoError::Invalid {
                    path,
                    message: format!("{message}; a sparse-depth map is a 16-bit grey PNG in millimetres (0 = no reading)"),
                },
                other => other,
            })?;
            if encoding != DepthEncoding::Uint16Mm {
                return Err(invalid("is an 8-bit colour PNG; a sparse-depth map is a 16-bit grey PNG in millimetres (0 = no reading)".into()));
            }
            if depth.dimensions() != (width, height) {
                return Err(invalid(format!("depth map is {}x{} but the image is {width}x{height}", depth.width(), depth.height())));
            }
            Ok(SparseDepth::MapMm(depth))
        }
        (false, _) => {
            let text = String::from_utf8(bytes).map_err(|_| invalid("is neither a sparse-depth JSON file nor a PNG depth map".into()))?;
            Ok(SparseDepth::Points(parse_sparse_depth_json(&text, path)?))
        }
    }
}

#[cfg(test)]
mod tests {
    use image::{GrayImage, Luma};

    use super::*;
    use crate::io::png::{write_depth_png, write_gray_png};

    use crate::io::error::error_text as message;

    #[test]
    fn reads_sparse_depth_and_rejects_malformed_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pt.json");
        std::fs::write(&path, r#"{"points":[{"u":1.5,"v":2,"depth_m":0.75}]}"#).unwrap();
        assert_eq!(read_sparse_depth_json(&path).unwrap(), vec![SparseDepthPoint { u: 1.5, v: 2.0, depth_m: 0.75 }]);
        assert_eq!(read_sparse_depth(&path, 4, 3).unwrap(), SparseDepth::Points(vec![SparseDepthPoint { u: 1.5, v: 2.0, depth_m: 0.75 }]));
        for text in [r#"{"points":[{"u":1,"v":2}]}"#, r#"{"points":[{"u":1,"v":2,"depth":1}]}"#, "[1, 2]", "{\"points\": [{\"u\": NaN}]}"] {
            std::fs::write(&path, text).unwrap();
            let err = read_sparse_depth_json(&path).unwrap_err().to_string();
            assert!(err.contains("pt.json") && err.contains("not a sparse-depth file"), "{text}: {err}");
        }
        assert!(read_sparse_depth_json(&dir.path().join("missing.json")).unwrap_err().to_string().contains("missing.json"));
    }

    #[test]
    fn sparse_depth_png_is_told_by_content_and_checked() {
        let dir = tempfile::tempdir().unwrap();
        let depth = Depth16Image::from_fn(4, 3, |x, _| Luma([x as u16 * 500]));
        let png = dir.path().join("d.png");
        write_depth_png(&png, &depth).unwrap();
        assert_eq!(read_sparse_depth(&png, 4, 3).unwrap(), SparseDepth::MapMm(depth.clone()));
        // Content decides an unknown extension.
        let other = dir.path().join("d.depth");
        std::fs::copy(&png, &other).unwrap();
        assert!(matches!(read_sparse_depth(&other, 4, 3).unwrap(), SparseDepth::MapMm(_)));
        let err = |path: &Path, w: u32| message(&read_sparse_depth(path, w, 3).unwrap_err());
        assert!(err(&png, 5).contains("d.png") && err(&png, 5).contains("4x3 but the image is 5x3"));
        let named_json = dir.path().join("d.json");
        std::fs::copy(&png, &named_json).unwrap();
        assert!(err(&named_json, 4).contains("is named .json but is a PNG"));
        let fake = dir.path().join("fake.png");
        std::fs::write(&fake, r#"{"points": []}"#).unwrap();
        assert!(err(&fake, 4).contains("is named .png but is not a PNG"));
        let colour = dir.path().join("c.png");
        write_gray_png(&colour, &GrayImage::new(4, 3)).unwrap();
        assert!(err(&colour, 4).contains("16-bit grey"), "{}", err(&colour, 4));
        let binary = dir.path().join("b.bin");
        std::fs::write(&binary, [0xff, 0xfe, 0x00]).unwrap();
        assert!(err(&binary, 4).contains("neither a sparse-depth JSON file nor a PNG"));
    }
}
