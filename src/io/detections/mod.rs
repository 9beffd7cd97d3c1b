//! Detection files of `msos predict` and `msos batch`: msos's own JSON with PNG masks, or the
//! COCO formats that Detectron2 / MMDetection write. (Sparse depth for RGB-OD:
//! [`super::sparse_depth`].)
//!
//! [`read_detections`] tells the three detection formats apart by their top level: an object
//! with `"detections"` (ours), an array (COCO results), an object with `"annotations"` (a COCO
//! annotation file).
//!
//! # msos detections
//!
//! ```json
//! {"detections": [
//!   {"category": "mug", "score": 0.93, "bbox": [281, 337, 343, 379], "mask": "masks/mug.png"},
//!   {"category": 2, "bbox": [243, 412, 302, 488], "mask": "masks/bowl.png"}
//! ]}
//! ```
//!
//! * `category`: a name (`bottle`, `bowl`, `camera`, `can`, `laptop`, `mug`, or COCO's `cup`
//!   for a mug) or a NOCS class id (1..=6); anything else is an error.
//! * `score`: optional, default 1; a confidence in `[0, 1]` (anything else is an error).
//! * `bbox`: `[x_min, y_min, x_max, y_max]` in pixels, inclusive of the pixels at both ends
//!   (columns `x_min..=x_max`), pixel-centre convention of [`crate::geometry::camera`]; it is
//!   the box the crop is centred on and the lifting fits. `min ≤ max`, and it must meet the image.
//! * `mask`: a PNG file, relative to the JSON file's folder (or absolute), of the image's size;
//!   channel 0 non-zero = the object.
//!
//! Unknown keys are errors (a misspelt `"score"` must not silently become 1).
//!
//! # COCO results (Detectron2, MMDetection)
//!
//! ```json
//! [{"image_id": 7, "category_id": 47, "bbox": [281.0, 337.2, 62.5, 42.0], "score": 0.93,
//!   "segmentation": {"size": [480, 640], "counts": "Xk`52f>4L3N2N1O1O..."}}]
//! ```
//!
//! * `image_id`: an integer or a string. A file may hold several images: see *Which image*.
//! * `category_id` (an integer, see *Category ids*) or `category` (a name, as in our format):
//!   exactly one of them.
//! * `bbox`: `[x, y, w, h]` in COCO's continuous coordinates, where `(0, 0)` is the top-left
//!   **corner** of the top-left pixel. msos puts pixel centres at integers, so COCO's `x` is our
//!   `x − ½` and the box becomes the inclusive pixel box
//!   `[x_min, y_min, x_max, y_max] = [x, y, x + w − 1, y + h − 1]` (same width `w`, same centre;
//!   a tight box of mask columns `c0..=c1` is `x = c0, w = c1 − c0 + 1` and maps back to
//!   `c0..=c1`). `w, h > 0`; a box that does not meet the image is an error. Optional: without
//!   it the mask's tight box is used.
//! * `score`: optional, default 1; in `[0, 1]`.
//! * `segmentation` (required: msos needs each object's mask): RLE `{"size": [h, w], "counts":
//!   "…"}` compressed (pycocotools' string) or `{"size": [h, w], "counts": [int, …]}`
//!   uncompressed, column-major, of the image's size; or polygons `[[x1, y1, x2, y2, …], …]` in
//!   the coordinates of `bbox`, rasterised exactly as pycocotools does and united
//!   ([`crate::io::coco`] states the rule; identical to pycocotools on the test fixtures).
//!   A polygon needs at least 3 points and no vertex more than four image sizes outside the image.
//! * Ignored, as COCO tools write them: `id`, `area`, `iscrowd`; `file_name` (see *Which image*).
//!   Other keys are errors.
//!
//! # COCO annotation files
//!
//! `{"images": [{"id", "file_name", "width", "height"}], "annotations": [entries as above],
//! "categories": [{"id", "name"}]}` (other top-level keys such as `info` are ignored). With a
//! `categories` table, `category_id`s are resolved through its names; the selected image's
//! `width`/`height`, when given, must be the image's.
//!
//! # Category ids
//!
//! A numeric `category_id` is a **NOCS class id** (1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop,
//! 6 mug; [`CategoryIds::Nocs`], the default: what a detector trained on CAMERA25 / REAL275
//! writes), or with [`CategoryIds::Coco`] (`--category-ids coco`) a **COCO id** of a detector
//! trained on COCO's 80 classes: 44 bottle, 47 cup (→ mug), 51 bowl, 73 laptop (COCO has no
//! camera or can). Names and a file's own `categories` table need no choice. Detections of the
//! other COCO classes (`person`, `chair`, …) are not errors but not objects msos estimates: they
//! are skipped and listed in [`DetectionsRead::skipped`]. An id that is neither (0, 7 in NOCS
//! mode, 12 in COCO mode) or an unknown name is an error naming the file and the detection.
//!
//! # Which image
//!
//! A COCO file may hold detections of several images. With `image_id` given
//! ([`DetectionOptions::image_id`], `--image-id`) that image's are used (an id the file does not
//! have is an error). Else, with one image id in the file, that one; with several, the one
//! whose file name (the annotation file's `images[].file_name`, an entry's `file_name`, or a
//! string `image_id`) is the image's file name or stem
//! ([`DetectionOptions::image_file_name`]); none or several such is an error that lists the ids.
//!
//! Errors name the file, the detection (its index in the file's list) and the problem: bad RLE,
//! a size other than the image's, an unknown category, a box outside the image, an empty
//! segmentation.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::de::IgnoredAny;
use serde::Deserialize;
use serde_json::Value;

use super::IoError;
use super::coco::{
    category_of_name, coco_class_name, decode_counts_string, mask_from_runs, polygon_runs, NamedCategory,
};
use super::png::read_mask_png;
use crate::dataset::Category;

/// A detection's category as the file gives it (for messages).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CategoryLabel {
    /// A NOCS class id.
    Id(u8),
    /// A COCO category id.
    CocoId(u16),
    /// A category name.
    Name(String),
}

impl std::fmt::Display for CategoryLabel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Id(id) => write!(f, "class id {id}"),
            Self::CocoId(id) => write!(f, "COCO category id {id}"),
            Self::Name(name) => write!(f, "{name:?}"),
        }
    }
}

/// One detection read from a file, its category resolved and its mask checked against the
/// image size.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionInput {
    pub category: Category,
    /// The category as the file wrote it.
    pub label: CategoryLabel,
    pub score: f32,
    /// `[x_min, y_min, x_max, y_max]`, inclusive, pixels (pixel centres at integers).
    pub bbox: [f64; 4],
    /// Row-major, image size, `true` = object.
    pub mask: Vec<bool>,
    /// Where the mask came from: its PNG, or the detections file itself for COCO masks.
    pub mask_path: PathBuf,
}

/// What numeric `category_id`s of a COCO file mean (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CategoryIds {
    /// NOCS class ids 1..=6.
    #[default]
    Nocs,
    /// COCO's ids (44 bottle, 47 cup → mug, 51 bowl, 73 laptop; other COCO classes skipped).
    Coco,
}

/// How to read a detections file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct DetectionOptions {
    /// The image to take from a COCO file with several (compared as text: `7` and `"7"` match).
    pub image_id: Option<String>,
    /// The image's file name (`color.png`), to find it in a COCO file with several images.
    pub image_file_name: Option<String>,
    pub category_ids: CategoryIds,
}

/// Which format a detections file had.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DetectionsFormat {
    Msos,
    CocoResults,
    CocoAnnotations,
}

impl DetectionsFormat {
    pub fn name(self) -> &'static str {
        match self {
            Self::Msos => "msos detections",
            Self::CocoResults => "COCO results",
            Self::CocoAnnotations => "COCO annotations",
        }
    }
}

/// A detection of a COCO class that is none of the six categories.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedDetection {
    /// Index in the file's list.
    pub index: usize,
    /// The COCO class name.
    pub class: String,
}

/// A detections file, read.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionsRead {
    pub format: DetectionsFormat,
    /// The image id whose detections these are (COCO files that name one).
    pub image_id: Option<String>,
    pub detections: Vec<DetectionInput>,
    pub skipped: Vec<SkippedDetection>,
}

/// The per-frame detections file of frame `scene/frame` in a folder of them (`msos batch
/// --detections DIR`; `scripts/convert_nocs_pkl.py` writes this layout): `DIR/<scene>/<frame>.json`.
pub fn frame_detections_path(dir: &Path, scene: &str, frame: &str) -> PathBuf {
    dir.join(scene).join(format!("{frame}.json"))
}

/// Reads a detections file with the default options (NOCS class ids, one image per file) and
/// returns its detections; COCO-class detections that are none of the six categories are left
/// out ([`read_detections`] lists them).
pub fn read_detections_json(path: &Path, width: u32, height: u32) -> Result<Vec<DetectionInput>, IoError> {
    Ok(read_detections(path, width, height, &DetectionOptions::default())?.detections)
}

/// Reads a detections file of any of the three formats (see the module docs) for an image of
/// `width × height`. Errors name the file, the detection and the problem.
pub fn read_detections(path: &Path, width: u32, height: u32, options: &DetectionOptions) -> Result<DetectionsRead, IoError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let value: Value = serde_json::from_str(&text).map_err(|err| {
        invalid(format!(
            "not a detections file ({err}); expected {{\"detections\": [{{\"category\": \"mug\", \"score\": 0.9, \"bbox\": [x_min, y_min, x_max, y_max], \"mask\": \"mask.png\"}}]}} or COCO results [{{\"image_id\", \"category_id\", \"bbox\", \"score\", \"segmentation\"}}]"
        ))
    })?;
    let image = ImageSpec { width, height };
    match &value {
        Value::Object(map) if map.contains_key("detections") => {
            if options.image_id.is_some() {
                return Err(invalid("an image id was given, but msos detections files hold one image and no ids".into()));
            }
            let detections = read_own(&text, path, image)?;
            Ok(DetectionsRead { format: DetectionsFormat::Msos, image_id: None, detections, skipped: Vec::new() })
        }
        Value::Array(_) => read_coco_results(value, path, image, options),
        Value::Object(map) if map.contains_key("annotations") => read_coco_annotations(value, path, image, options),
        _ => Err(invalid(
            "neither msos detections ({\"detections\": [...]}), nor COCO results ([{\"image_id\", \"category_id\", \"bbox\", \"score\", \"segmentation\"}, ...]), nor a COCO annotation file ({\"images\", \"annotations\", \"categories\"})".into(),
        )),
    }
}

#[derive(Debug, Clone, Copy)]
struct ImageSpec {
    width: u32,
    height: u32,
}

// ---- msos's own format ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DetectionsFile {
    detections: Vec<DetectionEntry>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum OwnCategory {
    Id(u8),
    Name(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DetectionEntry {
    category: OwnCategory,
    #[serde(default = "default_score")]
    score: f32,
    bbox: [f64; 4],
    mask: PathBuf,
}

fn default_score() -> f32 {
    1.0
}

fn read_own(text: &str, path: &Path, image: ImageSpec) -> Result<Vec<DetectionInput>, IoError> {
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let file: DetectionsFile = serde_json::from_str(text).map_err(|err| {
        invalid(format!(
            "not a detections file ({err}); expected {{\"detections\": [{{\"category\": \"mug\", \"score\": 0.9, \"bbox\": [x_min, y_min, x_max, y_max], \"mask\": \"mask.png\"}}]}}"
        ))
    })?;
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::with_capacity(file.detections.len());
    for (index, entry) in file.detections.into_iter().enumerate() {
        let label = match entry.category {
            OwnCategory::Id(id) => CategoryLabel::Id(id),
            OwnCategory::Name(name) => CategoryLabel::Name(name),
        };
        let category = match &label {
            CategoryLabel::Id(id) => Category::from_class_id(*id),
            CategoryLabel::Name(name) => match category_of_name(name) {
                NamedCategory::Ours(category) => Some(category),
                NamedCategory::OtherCoco | NamedCategory::Unknown => None,
            },
            CategoryLabel::CocoId(_) => None,
        };
        let Some(category) = category else {
            return Err(invalid(format!(
                "detection {index}: unknown category {label} (bottle, bowl, camera, can, laptop, mug, cup, or a class id 1..6)"
            )));
        };
        let [x_min, y_min, x_max, y_max] = entry.bbox;
        if !entry.bbox.iter().all(|v| v.is_finite()) || x_min > x_max || y_min > y_max {
            return Err(invalid(format!("detection {index}: bbox {:?} is not [x_min, y_min, x_max, y_max] with min ≤ max", entry.bbox)));
        }
        // The same rule as a COCO box's ([x, y, x_max − x + 1, y_max − y + 1] must meet the image).
        if x_max <= -1.0 || y_max <= -1.0 || x_min >= f64::from(image.width) || y_min >= f64::from(image.height) {
            return Err(invalid(format!("detection {index}: bbox {:?} lies outside the {}x{} image", entry.bbox, image.width, image.height)));
        }
        if !(entry.score.is_finite() && (0.0..=1.0).contains(&entry.score)) {
            return Err(invalid(format!("detection {index}: score {} is not a confidence in [0, 1]", entry.score)));
        }
        if entry.mask.as_os_str().is_empty() {
            return Err(invalid(format!("detection {index}: \"mask\" is empty; give its mask PNG's path, relative to {}", folder.display())));
        }
        let mask_path = folder.join(&entry.mask);
        let mask = read_mask_png(&mask_path)
            .map_err(|source| IoError::Referenced { path: path.to_path_buf(), what: format!("the mask of detection {index}"), source: Box::new(source) })?;
        if (mask.width(), mask.height()) != (image.width, image.height) {
            return Err(IoError::Invalid {
                path: mask_path,
                message: format!(
                    "mask of detection {index} in {} is {}x{} but the image is {}x{}",
                    path.display(),
                    mask.width(),
                    mask.height(),
                    image.width,
                    image.height
                ),
            });
        }
        out.push(DetectionInput {
            category,
            label,
            score: entry.score,
            bbox: entry.bbox,
            mask: mask.as_raw().iter().map(|&v| v != 0).collect(),
            mask_path,
        });
    }
    Ok(out)
}

mod coco_files;
pub mod coco_writer;
use coco_files::{read_coco_annotations, read_coco_results};

#[cfg(test)]
mod tests {
    use image::{GrayImage, Luma};

    use super::*;
    use crate::io::coco::{encode_counts_string, runs_from_mask};
    use crate::io::png::write_gray_png;

    use crate::io::error::error_text as message;

    #[test]
    fn reads_detections_with_masks_relative_to_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("m")).unwrap();
        let mask = GrayImage::from_fn(4, 3, |x, y| Luma([if x == 1 && y == 2 { 200 } else { 0 }]));
        write_gray_png(&dir.path().join("m/a.png"), &mask).unwrap();
        let json = dir.path().join("dets.json");
        std::fs::write(&json, r#"{"detections":[{"category":"mug","score":0.5,"bbox":[1,2,1,2],"mask":"m/a.png"},{"category":4,"bbox":[0,0,3,2],"mask":"m/a.png"}]}"#).unwrap();
        let dets = read_detections_json(&json, 4, 3).unwrap();
        assert_eq!(dets.len(), 2);
        assert_eq!((dets[0].category, &dets[0].label), (Category::Mug, &CategoryLabel::Name("mug".into())));
        assert_eq!((dets[1].category, &dets[1].label), (Category::Can, &CategoryLabel::Id(4)));
        assert_eq!((dets[0].score, dets[1].score), (0.5, 1.0));
        assert_eq!(dets[0].mask.iter().position(|&m| m), Some(2 * 4 + 1));
        assert_eq!(dets[0].mask.iter().filter(|&&m| m).count(), 1);

        // Wrong image size: the error names the mask file and both sizes.
        let err = read_detections_json(&json, 5, 3).unwrap_err().to_string();
        assert!(err.contains("a.png") && err.contains("4x3") && err.contains("5x3"), "{err}");
        // Malformed JSON, unknown keys, bad boxes, missing masks, unknown categories (a COCO
        // class that is not ours is an error in our own format).
        for (text, needle) in [
            ("{\"detections\": [", "not a detections file"),
            (r#"{"detections":[{"category":"mug","scroe":1,"bbox":[0,0,1,1],"mask":"m/a.png"}]}"#, "scroe"),
            (r#"{"detections":[{"category":"mug","bbox":[3,0,1,1],"mask":"m/a.png"}]}"#, "min ≤ max"),
            (r#"{"detections":[{"category":"mug","bbox":[0,0,1,1],"mask":"m/none.png"}]}"#, "none.png"),
            (r#"{"detections":[{"category":"person","bbox":[0,0,1,1],"mask":"m/a.png"}]}"#, "detection 0: unknown category \"person\""),
            (r#"{"detections":[{"category":7,"bbox":[0,0,1,1],"mask":"m/a.png"}]}"#, "class id 7"),
            ("{\"dets\": []}", "neither msos detections"),
        ] {
            std::fs::write(&json, text).unwrap();
            let err = read_detections_json(&json, 4, 3).unwrap_err();
            assert!(message(&err).contains(needle), "{text}: {}", message(&err));
        }
        // Our format has no image ids.
        std::fs::write(&json, r#"{"detections":[]}"#).unwrap();
        let options = DetectionOptions { image_id: Some("3".into()), ..DetectionOptions::default() };
        assert!(read_detections(&json, 4, 3, &options).unwrap_err().to_string().contains("image id"));
    }

    /// A 6×4 (w × h) image; the object is columns 1..=3 of rows 1..=2.
    fn object_mask() -> Vec<bool> {
        (0..24).map(|k| (1..=3).contains(&(k % 6)) && (1..=2).contains(&(k / 6))).collect()
    }

    fn rle_json(mask: &[bool]) -> String {
        format!(r#"{{"size": [4, 6], "counts": "{}"}}"#, encode_counts_string(&runs_from_mask(mask, 4, 6)))
    }

    fn read_text(text: &str, options: &DetectionOptions) -> Result<DetectionsRead, IoError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("coco.json");
        std::fs::write(&path, text).unwrap();
        read_detections(&path, 6, 4, options)
    }

    #[test]
    fn coco_results_with_rle_and_polygons_and_the_box_rule() {
        let mask = object_mask();
        let runs = runs_from_mask(&mask, 4, 6);
        let uncompressed = format!("{runs:?}");
        let text = format!(
            r#"[{{"image_id": 3, "category_id": 6, "bbox": [1, 1, 3, 2], "score": 0.75, "segmentation": {}}},
                {{"image_id": 3, "category": "cup", "bbox": [0.5, 1.25, 3.5, 2.5], "segmentation": {{"size": [4, 6], "counts": {uncompressed}}}, "iscrowd": 0, "id": 9, "area": 6}},
                {{"image_id": 3, "category_id": 2, "segmentation": [[1, 1, 4, 1, 4, 3, 1, 3]]}}]"#,
            rle_json(&mask)
        );
        let read = read_text(&text, &DetectionOptions::default()).unwrap();
        assert_eq!((read.format, read.image_id.as_deref()), (DetectionsFormat::CocoResults, Some("3")));
        let d = &read.detections;
        assert_eq!(d.len(), 3);
        assert_eq!((d[0].category, d[0].score, &d[0].label), (Category::Mug, 0.75, &CategoryLabel::Id(6)));
        // The box of mask columns 1..=3, rows 1..=2 in COCO is [1, 1, 3, 2]; back to 1..=3 × 1..=2.
        assert_eq!(d[0].bbox, [1.0, 1.0, 3.0, 2.0]);
        assert_eq!(d[1].bbox, [0.5, 1.25, 3.0, 2.75]);
        assert_eq!((d[1].category, d[1].score), (Category::Mug, 1.0));
        assert_eq!(d[0].mask, mask);
        assert_eq!(d[1].mask, mask);
        // The polygon around pixel columns 1..=3 and rows 1..=2 (corners at 1 and 4, 1 and 3)
        // holds their centres; no bbox: the mask's tight box.
        assert_eq!((d[2].category, &d[2].mask, d[2].bbox), (Category::Bowl, &mask, [1.0, 1.0, 3.0, 2.0]));
    }

    #[test]
    fn category_ids_follow_the_chosen_table_and_other_coco_classes_are_skipped() {
        let det = |category: &str| format!(r#"{{"image_id": 1, {category}, "bbox": [1, 1, 3, 2], "segmentation": {}}}"#, rle_json(&object_mask()));
        let text = format!("[{}, {}, {}]", det(r#""category_id": 47"#), det(r#""category_id": 1"#), det(r#""category_id": 73"#));
        let coco = DetectionOptions { category_ids: CategoryIds::Coco, ..DetectionOptions::default() };
        let read = read_text(&text, &coco).unwrap();
        let got: Vec<(Category, CategoryLabel)> = read.detections.iter().map(|d| (d.category, d.label.clone())).collect();
        assert_eq!(got, vec![(Category::Mug, CategoryLabel::CocoId(47)), (Category::Laptop, CategoryLabel::CocoId(73))]);
        assert_eq!(read.skipped, vec![SkippedDetection { index: 1, class: "person".into() }]);
        // The same file with NOCS ids: 47 is no NOCS class, and the error says what to do.
        let err = read_text(&text, &DetectionOptions::default()).unwrap_err().to_string();
        assert!(err.contains("coco.json") && err.contains("detection 0") && err.contains("--category-ids coco"), "{err}");
        let err = read_text(&format!("[{}]", det(r#""category_id": 12"#)), &coco).unwrap_err().to_string();
        assert!(err.contains("detection 0") && err.contains("not a COCO class id"), "{err}");
        let err = read_text(&format!("[{}]", det(r#""category": "teapot""#)), &coco).unwrap_err().to_string();
        assert!(err.contains("unknown category \"teapot\""), "{err}");
        // Names of other COCO classes are skipped in either mode.
        let read = read_text(&format!("[{}]", det(r#""category": "chair""#)), &DetectionOptions::default()).unwrap();
        assert_eq!((read.detections.len(), read.skipped.len()), (0, 1));
    }

    #[test]
    fn several_images_are_chosen_by_id_or_file_name() {
        let det = |id: &str, name: &str| format!(r#"{{"image_id": {id}, "category_id": 1, "file_name": "{name}", "segmentation": {}}}"#, rle_json(&object_mask()));
        let text = format!("[{}, {}, {}]", det("1", "a/color.png"), det("2", "other.png"), det("2", "other.png"));
        let err = read_text(&text, &DetectionOptions::default()).unwrap_err().to_string();
        assert!(err.contains("coco.json") && err.contains("2 images (image ids 1, 2)") && err.contains("--image-id"), "{err}");
        let by_id = DetectionOptions { image_id: Some("2".into()), ..DetectionOptions::default() };
        assert_eq!(read_text(&text, &by_id).unwrap().detections.len(), 2);
        let by_name = DetectionOptions { image_file_name: Some("color.png".into()), ..DetectionOptions::default() };
        let read = read_text(&text, &by_name).unwrap();
        assert_eq!((read.image_id.as_deref(), read.detections.len()), (Some("1"), 1));
        let missing = DetectionOptions { image_id: Some("5".into()), ..DetectionOptions::default() };
        assert!(read_text(&text, &missing).unwrap_err().to_string().contains("no image with image_id \"5\""));
        // String ids that are file stems.
        let text = format!("[{}, {}]", det(r#""scene_1/0005""#, "x"), det(r#""color""#, "y"));
        assert_eq!(read_text(&text, &by_name).unwrap().image_id.as_deref(), Some("color"));

        // A COCO annotation file: the images table names the files, the categories table the ids.
        let text = format!(
            r#"{{"info": {{}}, "images": [{{"id": 4, "file_name": "color.png", "width": 6, "height": 4}}, {{"id": 5, "file_name": "b.png"}}],
                "categories": [{{"id": 1, "name": "cup"}}, {{"id": 2, "name": "person"}}],
                "annotations": [{}, {}, {}]}}"#,
            det("4", "color.png").replace(r#""category_id": 1"#, r#""category_id": 1, "iscrowd": 0"#),
            det("4", "color.png").replace(r#""category_id": 1"#, r#""category_id": 2"#),
            det("5", "b.png")
        );
        let read = read_text(&text, &by_name).unwrap();
        assert_eq!((read.format, read.image_id.as_deref()), (DetectionsFormat::CocoAnnotations, Some("4")));
        assert_eq!((read.detections.len(), read.detections[0].category, read.skipped.len()), (1, Category::Mug, 1));
        let wrong_size = text.replace(r#""width": 6"#, r#""width": 7"#);
        assert!(read_text(&wrong_size, &by_name).unwrap_err().to_string().contains("7x4 in the file"));
    }

    #[test]
    fn malformed_coco_detections_are_errors_naming_file_and_index() {
        let good = rle_json(&object_mask());
        let cases: Vec<(String, &str)> = vec![
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": {"size": [4, 6], "counts": "a~"}}]"#.into(), "bad RLE"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": {"size": [4, 6], "counts": [3, 4]}}]"#.into(), "sum to 7"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": {"size": [4, 6], "counts": [3, -4]}}]"#.into(), "not a non-negative integer"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": {"size": [480, 640], "counts": "PPYo1"}}]"#.into(), "[h, w] = [480, 640] but the image is 6x4"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": {"counts": "3"}}]"#.into(), "no \"size\""),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": []}]"#.into(), "empty segmentation"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": [[1, 1, 2, 2]]}]"#.into(), "at least 3 points"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": [1, 1, 2, 2, 3, 1]}]"#.into(), "list of lists"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": [[1, 1, 2, 2, 1e9, 1]]}]"#.into(), "outside the 6x4 image"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": [[0.1, 0.1, 0.2, 0.1, 0.2, 0.2]]}]"#.into(), "covers no pixel"),
            (r#"[{"image_id": 1, "category_id": 1, "segmentation": "x"}]"#.into(), "neither RLE"),
            (r#"[{"image_id": 1, "category_id": 1}]"#.into(), "no segmentation"),
            (format!(r#"[{{"image_id": 1, "category_id": 1, "bbox": [10, 1, 2, 2], "segmentation": {good}}}]"#), "lies outside the 6x4 image"),
            (format!(r#"[{{"image_id": 1, "category_id": 1, "bbox": [1, 1, 0, 2], "segmentation": {good}}}]"#), "w, h > 0"),
            (format!(r#"[{{"image_id": 1, "category_id": 0, "segmentation": {good}}}]"#), "not a NOCS class id"),
            (format!(r#"[{{"image_id": 1, "segmentation": {good}}}]"#), "no category_id or category"),
            (format!(r#"[{{"image_id": 1, "category_id": 1, "category": "mug", "segmentation": {good}}}]"#), "both category_id and category"),
            (format!(r#"[{{"image_id": 1, "category_id": 1, "scroe": 1, "segmentation": {good}}}]"#), "scroe"),
            (format!(r#"[{{"image_id": 1, "category_id": 1.5, "segmentation": {good}}}]"#), "detection 0"),
            (format!(r#"[{{"image_id": 1, "category_id": 1, "segmentation": {good}}}, {{"category_id": 1, "segmentation": {good}}}]"#), "detection 1 has no image_id"),
        ];
        for (text, needle) in cases {
            let err = read_text(&text, &DetectionOptions::default()).unwrap_err().to_string();
            assert!(err.contains("coco.json") && err.contains(needle), "{text}: {err}");
            assert!(err.contains("detection "), "{text}: {err}");
        }
        assert_eq!(read_text("[]", &DetectionOptions::default()).unwrap().detections, vec![]);
    }

    #[test]
    fn frame_files_are_scene_then_frame() {
        assert_eq!(frame_detections_path(Path::new("d"), "scene_1", "0007"), Path::new("d/scene_1/0007.json"));
    }
}
