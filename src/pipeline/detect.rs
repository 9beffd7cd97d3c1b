//! `msos detect`: the detector alone over a list of images, as a COCO results file.
//!
//! Each image is read ([`crate::io::photo::read_photo`]) and run through the detector
//! ([`DetectorModel::detect`]); an image that cannot be read or run is reported as failed with
//! the reason and the others go on. The COCO `image_id` of an image is its file name, which
//! `msos predict --detections` matches against the image it is given (a file of several images
//! is searched by file name and stem) and pycocotools' `loadRes` takes as a key.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::detector::{Detection, DetectorConfig};
use super::models::detector::DetectorModel;
use super::PipelineError;
use crate::io::detections::coco_writer::{coco_results_json, CocoResultEntry};
use crate::io::detections::CategoryIds;

/// One image's outcome.
#[derive(Debug, Clone)]
pub struct ImageDetections {
    pub path: PathBuf,
    /// The COCO `image_id`: the file name.
    pub image_id: String,
    /// `(width, height)` of the image, pixels.
    pub size: (u32, u32),
    /// The detections, highest score first, or why the image failed.
    pub detections: Result<Vec<Detection>, String>,
}

/// The COCO `image_id`s of a list of images (their file names); two images of one name would
/// be indistinguishable in one results file, so that is an error naming both.
pub fn image_ids(images: &[PathBuf]) -> Result<Vec<String>, PipelineError> {
    let mut seen: HashMap<String, &Path> = HashMap::new();
    let mut ids = Vec::with_capacity(images.len());
    for path in images {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty())
            .ok_or_else(|| PipelineError::Predict(format!("{} has no file name to use as its COCO image_id", path.display())))?;
        if let Some(first) = seen.insert(name.clone(), path) {
            return Err(PipelineError::Predict(format!(
                "{} and {} have the same file name, which is the COCO image_id: write them to separate results files",
                first.display(),
                path.display()
            )));
        }
        ids.push(name);
    }
    Ok(ids)
}

/// Runs the detector on each image in turn; `on_image` sees each outcome as it is made (for
/// progress).
pub fn detect_images(
    detector: &DetectorModel,
    images: &[PathBuf],
    config: &DetectorConfig,
    mut on_image: impl FnMut(&ImageDetections),
) -> Result<Vec<ImageDetections>, PipelineError> {
    let ids = image_ids(images)?;
    let mut out = Vec::with_capacity(images.len());
    for (path, image_id) in images.iter().zip(ids) {
        let (size, detections) = match crate::io::photo::read_photo(path) {
            Ok(photo) => {
                let size = photo.dimensions();
                (size, detector.detect(photo.as_raw(), size.0, size.1, config).map_err(|err| format!("{}: {err}", path.display())))
            }
            Err(err) => ((0, 0), Err(super::error::error_chain(&err))),
        };
        let result = ImageDetections { path: path.clone(), image_id, size, detections };
        on_image(&result);
        out.push(result);
    }
    Ok(out)
}

/// The COCO results file of the images that succeeded, and how many detections had no COCO
/// class (`ids` = [`CategoryIds::Coco`]: cameras and cans).
pub fn coco_results(results: &[ImageDetections], ids: CategoryIds) -> (Vec<u8>, usize) {
    let entries: Vec<CocoResultEntry> = results
        .iter()
        .filter_map(|r| r.detections.as_ref().ok().map(|d| (r, d)))
        .flat_map(|(r, detections)| {
            detections.iter().map(move |d| CocoResultEntry {
                image_id: &r.image_id,
                category: d.category,
                score: d.score,
                bbox: [d.bbox.x_min, d.bbox.y_min, d.bbox.x_max, d.bbox.y_max],
                mask: &d.mask,
                width: r.size.0,
                height: r.size.1,
            })
        })
        .collect();
    coco_results_json(&entries, ids)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_ids_are_file_names_and_must_be_unique() {
        let ids = image_ids(&[PathBuf::from("a/x.png"), PathBuf::from("b/y.jpg")]).unwrap();
        assert_eq!(ids, vec!["x.png", "y.jpg"]);
        let err = image_ids(&[PathBuf::from("a/x.png"), PathBuf::from("b/x.png")]).unwrap_err().to_string();
        assert!(err.contains("a/x.png and b/x.png have the same file name"), "{err}");
    }
}
