//! Ground-truth pose files, one JSON per frame, in two formats:
//!
//! * **ours** (`msos synth`, `gts/<split>/<scene>_<frame>.json`): `{"scene", "frame",
//!   "instances": [{"instance_id", "class_id", "model", "RT", "scales", "handle_visibility",
//!   "bbox", "pixels"}]}` — `RT` the 4×4 NOCS pose `[s·R | t; 0 0 0 1]` (camera_from_object,
//!   `s` = metric box diagonal, metres), `scales` the unit-diagonal extents, `handle_visibility`
//!   0/1 (1 for every non-mug), `bbox` `[y1, x1, y2, x2]` of the mask with exclusive maxima,
//!   `pixels` the mask pixel count. Instances are the non-distractors present in the mask, in
//!   increasing instance id.
//! * **converted** (what `scripts/convert_nocs_pkl.py` writes from the NOCS / SPD
//!   `gts/*/results_*.pkl`, same stem with `.json`): `{"gt_class_ids": [int], "gt_RTs": [4×4],
//!   "gt_scales": [[sx, sy, sz]], "gt_handle_visibility": [0|1]}` and optionally
//!   `"gt_instance_ids": [int]`; the lists are parallel, in the GT order (increasing instance
//!   id of the non-distractors in the mask), like the records of `tests/data/eval`. Other keys
//!   (the converter adds `"image_id": "<scene>/<frame>"`) are ignored.

use std::path::Path;

use nalgebra::{Matrix4, Similarity3, Vector3};

use super::DatasetError;
use crate::geometry::GeometryError;
use crate::geometry::similarity::similarity_from_matrix4;

/// The 4×4 pose record, row-major.
pub type PoseMatrix = [[f64; 4]; 4];

/// One instance in our GT format.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GtRecord {
    pub instance_id: u8,
    pub class_id: u8,
    pub model: String,
    #[serde(rename = "RT")]
    pub rt: PoseMatrix,
    pub scales: [f64; 3],
    pub handle_visibility: u8,
    /// `[y1, x1, y2, x2]`, maxima exclusive.
    pub bbox: [u32; 4],
    pub pixels: usize,
}

/// Our per-frame GT file.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GtFile {
    pub scene: String,
    pub frame: String,
    pub instances: Vec<GtRecord>,
}

/// The converted NOCS `results_*.pkl` format.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ConvertedGtFile {
    pub gt_class_ids: Vec<u8>,
    #[serde(rename = "gt_RTs")]
    pub gt_rts: Vec<PoseMatrix>,
    pub gt_scales: Vec<[f64; 3]>,
    pub gt_handle_visibility: Vec<u8>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gt_instance_ids: Option<Vec<u8>>,
}

/// Either format, told apart by its fields.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(untagged)]
pub enum AnyGtFile {
    Ours(GtFile),
    Converted(ConvertedGtFile),
}

/// A ground-truth pose as the data sets record it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtPose {
    /// `[s·R | t; 0 0 0 1]`, camera_from_object.
    pub rt: PoseMatrix,
    /// Unit-diagonal extents.
    pub scales: [f64; 3],
    pub handle_visible: bool,
}

impl GtPose {
    /// The pose as a similarity (scale = `cbrt(det(sR))`, as the NOCS evaluation takes it).
    pub fn camera_from_object(&self) -> Result<Similarity3<f64>, GeometryError> {
        similarity_from_matrix4(&matrix_from_rows(&self.rt))
    }

    pub fn extents(&self) -> Vector3<f64> {
        Vector3::from(self.scales)
    }
}

/// A row-major 4×4 array as a matrix.
pub fn matrix_from_rows(rows: &PoseMatrix) -> Matrix4<f64> {
    Matrix4::from_fn(|r, c| rows[r][c])
}

/// A matrix as a row-major 4×4 array.
pub fn rows_from_matrix(m: &Matrix4<f64>) -> PoseMatrix {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// Reads a GT file of either format.
pub fn read_gt_file(path: &Path) -> Result<AnyGtFile, DatasetError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| DatasetError::Read { path: path.to_path_buf(), source })?;
    let file: AnyGtFile =
        serde_json::from_str(&text).map_err(|source| DatasetError::Json { path: path.to_path_buf(), source })?;
    if let AnyGtFile::Converted(c) = &file {
        let n = c.gt_class_ids.len();
        let lens = [c.gt_rts.len(), c.gt_scales.len(), c.gt_handle_visibility.len()];
        let ids_len = c.gt_instance_ids.as_ref().map_or(n, Vec::len);
        if lens.iter().any(|&l| l != n) || ids_len != n {
            return Err(DatasetError::Inconsistent {
                path: path.to_path_buf(),
                message: format!(
                    "lists of different lengths: {n} class ids, {lens:?} RTs/scales/visibilities, {ids_len} instance ids"
                ),
            });
        }
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_formats_parse_and_ours_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let ours = GtFile {
            scene: "00001".into(),
            frame: "0002".into(),
            instances: vec![GtRecord {
                instance_id: 2,
                class_id: 6,
                model: "val_00001_02_mug".into(),
                rt: [[0.1, 0.0, 0.0, 0.01], [0.0, 0.1, 0.0, -0.02], [0.0, 0.0, 0.1, 0.7], [0.0, 0.0, 0.0, 1.0]],
                scales: [0.6, 0.6, 0.52915026],
                handle_visibility: 0,
                bbox: [10, 20, 30, 40],
                pixels: 321,
            }],
        };
        let path = dir.path().join("00001_0002.json");
        std::fs::write(&path, serde_json::to_string(&ours).unwrap()).unwrap();
        assert_eq!(read_gt_file(&path).unwrap(), AnyGtFile::Ours(ours.clone()));
        let pose = GtPose { rt: ours.instances[0].rt, scales: ours.instances[0].scales, handle_visible: false };
        let sim = pose.camera_from_object().unwrap();
        assert!((sim.scaling() - 0.1).abs() < 1e-12);
        assert_eq!(rows_from_matrix(&matrix_from_rows(&pose.rt)), pose.rt);

        let converted = r#"{"gt_class_ids":[1],"gt_RTs":[[[1,0,0,0],[0,1,0,0],[0,0,1,1],[0,0,0,1]]],"gt_scales":[[0.3,0.9,0.3]],"gt_handle_visibility":[1]}"#;
        std::fs::write(&path, converted).unwrap();
        assert!(matches!(read_gt_file(&path).unwrap(), AnyGtFile::Converted(c) if c.gt_class_ids == vec![1]));
        let broken = r#"{"gt_class_ids":[1,2],"gt_RTs":[],"gt_scales":[],"gt_handle_visibility":[]}"#;
        std::fs::write(&path, broken).unwrap();
        let err = read_gt_file(&path).unwrap_err().to_string();
        assert!(err.contains("00001_0002.json") && err.contains("different lengths"), "{err}");
    }
}
