//! `<stem>.json`, the result file of `msos predict`: one record per detection.
//!
//! # Schema `msos.prediction/1`
//!
//! Top level ([`PredictionFile`]): `schema`, `image` (the path as given), `image_size`
//! `[width, height]`, `intrinsics` `{fx, fy, cx, cy}`, `detections` (`"detector"`, `"detector:FILE"` with
//! `--detector FILE`, or the detections file), `sparse_depth` (the file or `null`), `depth_source` (`"rendered"`: the pose
//! is solved against the rendered mesh depth `D_r`; `"observed"`: against the measured depth
//! map `observed_depth`, the RGB-D NOCS pipeline), `nocs_source` (`"model"`: the NOCS network;
//! `"gt"`: the given coordinate map `gt_nocs`), `seed`, `outputs` (file names written
//! beside the JSON; `html` only when the page was written), `timings_ms` (stage → milliseconds for the whole image: `read_inputs`,
//! `detect`, `crop`, `msos_network`, `nocs_network`, `objects`, `write_outputs`, `total`), and
//! `objects`.
//!
//! Per object ([`ObjectRecord`]), in detection order:
//!
//! | key | meaning |
//! |---|---|
//! | `index` | position in the detections (file order, or the detector's by descending score) |
//! | `status` | `"ok"` or `"failed"`; a failed object has `failed_stage` (`input`, `crop`, `shape`, `refine`, `lift`, `render`, `pose`) and `reason`, and **no pose**: every pose field is `null` |
//! | `category`, `class_id`, `score` | the detection's class (NOCS ids 1..6) and score |
//! | `bbox` | `[x_min, y_min, x_max, y_max]`, inclusive pixels |
//! | `mask_area_px` | pixels of the mask |
//! | `z_noce`, `r_norm`, `tau` | the MSOS network's outputs and the crop's `τ = H_o / P` |
//! | `network_depth_m`, `network_radius_m` | `Z = z_noce·f/τ`, `R = r_norm·Z` |
//! | `mesh_refined` | whether the mesh is the graph-conv refinement's (`true`) or the cubified voxels (`false`, refinement off); `null` when the shape stage did not finish |
//! | `depth_m`, `radius_m`, `center_m` | the lifted object: centre depth `Z` (= `network_depth_m`, or `Z̃` after RGB-OD), radius `R` after the box fit, centre `(x, y, z)` in the camera frame |
//! | `camera_from_object` | `{rotation: 3×3 row-major, translation_m: [x, y, z], scale_m: s}`: the NOCS object frame (y up, unit box diagonal) → the OpenCV camera frame, metres; `s` = metric box diagonal |
//! | `size_m` | metric box extents along the object axes, `s · scales` |
//! | `RT`, `scales` | the NOCS pose record: `RT = [s·R \| t; 0 0 0 1]` (4×4 row-major), `scales` = unit-diagonal extents (`2·max\|nocs\|` per axis over the RANSAC inliers) |
//! | `correspondences`, `inliers` | NOCS ↔ rendered-depth pairs (mask ∩ rendered mesh) and RANSAC inliers |
//! | `rgb_od` | `{requested, applied, reason, pixel [col, row], observed_depth_m, rendered_depth_m, depth_before_m, depth_after_m, radius_before_m, radius_after_m}`; when `requested` but not `applied`, `reason` says why and the RGB result is kept (`pixel` `null`: the object got no depth point, e.g. no reading on its mask in a `--sparse-depth` PNG) |
//! | `mesh_glb` | the object's `.glb` file (ok objects only) |
//! | `timings_ms` | per-object stages: `shape`, `refine`, `lift`, `render`, `pose`, `rgb_od` |

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The value of [`PredictionFile::schema`].
pub const SCHEMA: &str = "msos.prediction/1";

/// The whole file (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionFile {
    pub schema: String,
    pub image: String,
    /// `[width, height]`.
    pub image_size: [u32; 2],
    pub intrinsics: IntrinsicsRecord,
    /// `"file"`, `"preset"`, `"exif"`, `"fov"`, `"guessed"` (a warning says so) or `"dataset"`
    /// (files written before the field existed: given, `"file"`).
    #[serde(default = "default_intrinsics_source")]
    pub intrinsics_source: String,
    /// What the user must know about these outputs, e.g. that the focal length was guessed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    pub detections: String,
    pub sparse_depth: Option<String>,
    /// `"rendered"` or `"observed"` (files written before the field existed: rendered).
    #[serde(default = "default_depth_source")]
    pub depth_source: String,
    /// The observed depth file, with `depth_source` `"observed"`.
    #[serde(default)]
    pub observed_depth: Option<String>,
    /// `"model"` or `"gt"` (files written before the field existed: model).
    #[serde(default = "default_nocs_source")]
    pub nocs_source: String,
    /// The GT coordinate file, with `nocs_source` `"gt"`.
    #[serde(default)]
    pub gt_nocs: Option<String>,
    pub seed: u64,
    pub outputs: OutputsRecord,
    pub timings_ms: BTreeMap<String, f64>,
    pub objects: Vec<ObjectRecord>,
}

fn default_intrinsics_source() -> String {
    "file".to_owned()
}

fn default_depth_source() -> String {
    "rendered".to_owned()
}

fn default_nocs_source() -> String {
    "model".to_owned()
}

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntrinsicsRecord {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// The files written beside the JSON (names relative to its folder).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputsRecord {
    pub json: String,
    pub scene_glb: String,
    pub depth_png: String,
    pub overlay_png: String,
    pub object_glbs: Vec<String>,
    /// The page (`<stem>.html`) when one was written; absent in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub html: Option<String>,
}

/// `"ok"` or `"failed"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StatusRecord {
    Ok,
    Failed,
}

/// A similarity `camera_from_object`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimilarityRecord {
    /// Row-major rotation, object → camera.
    pub rotation: [[f64; 3]; 3],
    pub translation_m: [f64; 3],
    /// Metric box diagonal.
    pub scale_m: f64,
}

/// What RGB-OD did for an object.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RgbOdRecord {
    pub requested: bool,
    pub applied: bool,
    pub reason: Option<String>,
    /// `[col, row]`.
    pub pixel: Option<[u32; 2]>,
    pub observed_depth_m: Option<f64>,
    pub rendered_depth_m: Option<f64>,
    pub depth_before_m: Option<f64>,
    pub depth_after_m: Option<f64>,
    pub radius_before_m: Option<f64>,
    pub radius_after_m: Option<f64>,
}

/// One object (see the module docs for every key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    pub index: usize,
    pub status: StatusRecord,
    pub failed_stage: Option<String>,
    pub reason: Option<String>,
    pub category: String,
    pub class_id: u8,
    pub score: f32,
    pub bbox: [f64; 4],
    pub mask_area_px: usize,
    pub z_noce: Option<f64>,
    pub r_norm: Option<f64>,
    pub tau: Option<f64>,
    pub network_depth_m: Option<f64>,
    pub network_radius_m: Option<f64>,
    /// Absent in files written before the refinement stage existed.
    #[serde(default)]
    pub mesh_refined: Option<bool>,
    pub depth_m: Option<f64>,
    pub radius_m: Option<f64>,
    pub center_m: Option<[f64; 3]>,
    pub camera_from_object: Option<SimilarityRecord>,
    pub size_m: Option<[f64; 3]>,
    #[serde(rename = "RT")]
    pub rt: Option<[[f64; 4]; 4]>,
    pub scales: Option<[f64; 3]>,
    pub correspondences: Option<usize>,
    pub inliers: Option<usize>,
    pub rgb_od: RgbOdRecord,
    pub mesh_glb: Option<String>,
    pub timings_ms: BTreeMap<String, f64>,
}

/// The JSON text of a prediction file (pretty-printed, newline at the end).
pub fn prediction_json(file: &PredictionFile) -> Result<String, serde_json::Error> {
    serde_json::to_string_pretty(file).map(|mut text| {
        text.push('\n');
        text
    })
}

/// A file of `objects` as `msos predict` writes for `color.png` (640 × 480, CAMERA25's K, the
/// detector, RGB), for tests of what reads or shows records.
#[cfg(test)]
pub(crate) fn test_file(objects: Vec<ObjectRecord>) -> PredictionFile {
    PredictionFile {
        schema: SCHEMA.into(),
        image: "color.png".into(),
        image_size: [640, 480],
        intrinsics: IntrinsicsRecord { fx: 577.5, fy: 577.5, cx: 319.5, cy: 239.5 },
        intrinsics_source: "guessed".into(),
        warnings: vec![],
        detections: "detector".into(),
        sparse_depth: None,
        depth_source: "rendered".into(),
        observed_depth: None,
        nocs_source: "model".into(),
        gt_nocs: None,
        seed: 0,
        outputs: OutputsRecord {
            json: "color.json".into(),
            scene_glb: "color_scene.glb".into(),
            depth_png: "color_depth.png".into(),
            overlay_png: "color_overlay.png".into(),
            object_glbs: vec![],
            html: None,
        },
        timings_ms: BTreeMap::new(),
        objects,
    }
}

/// Object 0, a mug that failed at `stage` for `reason`: no pose, nothing lifted.
#[cfg(test)]
pub(crate) fn test_failed_object(stage: &str, reason: &str) -> ObjectRecord {
    ObjectRecord {
        index: 0,
        status: StatusRecord::Failed,
        failed_stage: Some(stage.into()),
        reason: Some(reason.into()),
        category: "mug".into(),
        class_id: 6,
        score: 0.5,
        bbox: [1.0, 2.0, 3.0, 4.0],
        mask_area_px: 0,
        z_noce: None,
        r_norm: None,
        tau: None,
        network_depth_m: None,
        network_radius_m: None,
        mesh_refined: None,
        depth_m: None,
        radius_m: None,
        center_m: None,
        camera_from_object: None,
        size_m: None,
        rt: None,
        scales: None,
        correspondences: None,
        inliers: None,
        rgb_od: RgbOdRecord::default(),
        mesh_glb: None,
        timings_ms: BTreeMap::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_failed_objects_have_null_poses() {
        let file = PredictionFile {
            warnings: vec!["a guessed focal length".into()],
            depth_source: "observed".into(),
            observed_depth: Some("depth.png".into()),
            seed: 7,
            timings_ms: BTreeMap::from([("total".to_owned(), 12.5)]),
            ..test_file(vec![ObjectRecord { index: 1, ..test_failed_object("input", "empty mask") }])
        };
        let text = prediction_json(&file).unwrap();
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(value["objects"][0]["status"], "failed");
        assert!(value["objects"][0]["RT"].is_null() && value["objects"][0]["camera_from_object"].is_null());
        let back: PredictionFile = serde_json::from_str(&text).unwrap();
        assert_eq!(back, file);
    }
}
