//! The pipeline on real photographs whose objects were outlined by hand (a COCO annotation file),
//! where no pose or size is known: is each object's metric size within its category's real
//! range ([`category_size_range`], the synth families' product sizes), and does it stand up as
//! the photo shows it ([`upright_error`], against the view elevation a person read off the
//! photo)? `msos check-models --positives` prints it, and the integration tests hold the
//! shipped models to it.
//!
//! The elevations live in the annotation file's `images` entries, which COCO readers ignore
//! beyond their known keys: `"msos_view_elevation_deg": {"<annotation id>": degrees}` (0: seen
//! from the side, 90: from straight above). An object without one gets no upright figures.
//!
//! The photos have no calibration: the intrinsics are the EXIF focal length or msos's guess, as
//! `msos predict` chooses them. The metric size does not depend on the focal length (the
//! network's depth scales with f, its crop-relative radius with 1/f); the rotation does, a
//! little, through the rays.

use std::collections::HashMap;
use std::path::Path;

use serde_json::Value;

use super::detector::{read_file_detections, DetectorConfig};
use super::predict::photo::{predict_photo, PhotoInputs};
use super::predict::{LoadedModels, ObjectStatus, PredictModes};
use super::PipelineError;
use crate::eval::upright::{upright_error, UprightError};
use crate::geometry::ImageSize;
use crate::io::detections::DetectionOptions;
use crate::io::intrinsics::{photo_intrinsics, IntrinsicsRequest};
use crate::io::photo::read_photo_file;
use crate::synth::families::category_size_range;

/// The key of an `images` entry that holds the hand-read view elevations.
pub const ELEVATION_KEY: &str = "msos_view_elevation_deg";

/// How [`check_annotated_photos`] runs the pipeline.
#[derive(Debug, Clone, Copy, Default)]
pub struct AnnotatedCheckConfig {
    /// Seed of the RANSAC draws.
    pub seed: u64,
    /// [`super::predict::PredictConfig::mirror_tta`].
    pub mirror_tta: bool,
}

/// One hand-outlined object and what the pipeline made of it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AnnotatedObject {
    pub file_name: String,
    /// The annotation's `id`, as text (`None` when it has none).
    pub annotation_id: Option<String>,
    pub category: &'static str,
    /// `"ok"`, or the stage and reason the object failed.
    pub status: String,
    /// Where the intrinsics came from (`exif`, `guess`).
    pub intrinsics_source: &'static str,
    /// The predicted metric box extents along the object axes, metres.
    pub size_m: Option<[f64; 3]>,
    /// Which extent the category's range bounds (`height`, `width`, `diameter`).
    pub measure: &'static str,
    /// That extent of `size_m`, metres.
    pub measure_m: Option<f64>,
    /// The category's real range of `measure`, metres.
    pub range_m: [f64; 2],
    /// Whether `measure_m` is within `range_m` (`None` for a failed object).
    pub in_range: Option<bool>,
    /// The view elevation read off the photo, degrees.
    pub view_elevation_deg: Option<f64>,
    pub upright: Option<UprightError>,
}

impl AnnotatedObject {
    pub fn is_ok(&self) -> bool {
        self.status == "ok"
    }
}

/// Runs the pipeline on every image of a COCO annotation file (photos found by `file_name`
/// beside it) with its hand-drawn masks as the detections, RGB only, and reports each object
/// (see the module docs). Errors name the file: an unreadable annotation file or photo, an
/// elevation that is not a number, and [`predict_photo`]'s.
pub fn check_annotated_photos(models: &LoadedModels, annotations: &Path, config: &AnnotatedCheckConfig) -> Result<Vec<AnnotatedObject>, PipelineError> {
    let fail = |message: String| PipelineError::Annotated(format!("{}: {message}", annotations.display()));
    let text = std::fs::read_to_string(annotations).map_err(|err| fail(err.to_string()))?;
    let value: Value = serde_json::from_str(&text).map_err(|err| fail(format!("not JSON ({err})")))?;
    let images = value.get("images").and_then(Value::as_array).ok_or_else(|| fail("no `images` list (a COCO annotation file is expected)".to_owned()))?;
    let entries = value.get("annotations").and_then(Value::as_array).ok_or_else(|| fail("no `annotations` list".to_owned()))?;
    let folder = annotations.parent().unwrap_or(Path::new("."));
    let mut objects = Vec::new();
    for image in images {
        let id = image.get("id").map(id_text).ok_or_else(|| fail("an image without an id".to_owned()))?;
        let name = image.get("file_name").and_then(Value::as_str).ok_or_else(|| fail(format!("image {id} has no file_name")))?;
        let elevations = view_elevations(image).map_err(|problem| fail(format!("image {id}: {problem}")))?;
        let photo = read_photo_file(&folder.join(name)).map_err(|err| fail(format!("image {id}: {err}")))?;
        let size = ImageSize::new(photo.rgb.width(), photo.rgb.height());
        let camera = photo_intrinsics(&IntrinsicsRequest::Default, size, photo.exif.as_ref()).map_err(|err| fail(format!("{name}: {err}")))?;
        let options = DetectionOptions { image_id: Some(id.clone()), ..DetectionOptions::default() };
        let (detections, read) = read_file_detections(annotations, size, &options).map_err(|err| fail(format!("image {id}: {err}")))?;
        // The annotation ids, aligned with the detections (file order, classes msos does not
        // estimate left out).
        let ids: Vec<Option<String>> = entries
            .iter()
            .enumerate()
            .filter(|(index, entry)| entry.get("image_id").map(id_text).as_ref() == Some(&id) && !read.skipped.iter().any(|s| s.index == *index))
            .map(|(_, entry)| entry.get("id").map(id_text))
            .collect();
        if ids.len() != detections.len() {
            return Err(fail(format!("image {id}: {} annotations but {} detections were read", ids.len(), detections.len())));
        }
        let inputs = PhotoInputs {
            rgb: &photo.rgb,
            intrinsics: &camera.intrinsics,
            detections: Some(detections),
            sparse_depth: None,
            modes: PredictModes::default(),
            seed: config.seed,
            mirror_tta: config.mirror_tta,
            detector: DetectorConfig::default(),
        };
        let prediction = predict_photo(models, inputs)?.prediction;
        for (object, annotation_id) in prediction.objects.iter().zip(ids) {
            let range = category_size_range(object.category);
            let view_elevation_deg = annotation_id.as_ref().and_then(|a| elevations.get(a).copied());
            let pose = object.pose.as_ref().filter(|_| object.is_ok());
            let measure_m = pose.map(|p| range.measure.of(&p.size_m));
            let upright = match (pose, view_elevation_deg) {
                (Some(p), Some(e)) => {
                    let iso = &p.camera_from_object.isometry;
                    upright_error(iso.rotation.to_rotation_matrix().matrix(), &iso.translation.vector, e)
                }
                _ => None,
            };
            objects.push(AnnotatedObject {
                file_name: name.to_owned(),
                annotation_id,
                category: object.category.name(),
                status: match &object.status {
                    ObjectStatus::Ok => "ok".to_owned(),
                    ObjectStatus::Failed { stage, reason } => format!("failed ({}): {reason}", stage.name()),
                },
                intrinsics_source: camera.source.name(),
                size_m: pose.map(|p| [p.size_m.x, p.size_m.y, p.size_m.z]),
                measure: range.measure.name(),
                measure_m,
                range_m: [range.min_m, range.max_m],
                in_range: measure_m.map(|m| (range.min_m..=range.max_m).contains(&m)),
                view_elevation_deg,
                upright,
            });
        }
    }
    Ok(objects)
}

/// A COCO id (number or text) as text, as the detections reader compares them.
fn id_text(value: &Value) -> String {
    match value {
        Value::String(text) => text.clone(),
        other => other.to_string(),
    }
}

/// An image entry's [`ELEVATION_KEY`] map (empty without one).
fn view_elevations(image: &Value) -> Result<HashMap<String, f64>, String> {
    let Some(map) = image.get(ELEVATION_KEY) else { return Ok(HashMap::new()) };
    let map = map.as_object().ok_or_else(|| format!("{ELEVATION_KEY} must map annotation ids to degrees"))?;
    map.iter()
        .map(|(id, deg)| match deg.as_f64() {
            Some(d) if (-90.0..=90.0).contains(&d) => Ok((id.clone(), d)),
            _ => Err(format!("{ELEVATION_KEY} of annotation {id}: {deg} is not an elevation in degrees (-90 to 90)")),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elevations_are_read_per_annotation_and_bad_ones_are_named() {
        let image: Value = serde_json::json!({"id": 1, ELEVATION_KEY: {"7": 15, "8": 80.5}});
        let map = view_elevations(&image).unwrap();
        assert_eq!(map.get("7"), Some(&15.0));
        assert_eq!(map.get("8"), Some(&80.5));
        assert!(view_elevations(&serde_json::json!({"id": 1})).unwrap().is_empty());
        let err = view_elevations(&serde_json::json!({"id": 1, ELEVATION_KEY: {"7": "high"}})).unwrap_err();
        assert!(err.contains("annotation 7") && err.contains("\"high\""), "{err}");
        let err = view_elevations(&serde_json::json!({"id": 1, ELEVATION_KEY: {"7": 120}})).unwrap_err();
        assert!(err.contains("-90 to 90"), "{err}");
        assert!(view_elevations(&serde_json::json!({"id": 1, ELEVATION_KEY: [15]})).is_err());
    }

    #[test]
    fn ids_compare_as_text() {
        assert_eq!(id_text(&serde_json::json!(7)), "7");
        assert_eq!(id_text(&serde_json::json!("7")), "7");
    }
}
