//! Benchmark metrics: the NOCS category-level pose and size mAP exactly as the reference
//! evaluation (SPD's `compute_mAP`, which NOCS's matches) computes it, in the three 3D IoU modes
//! of [`crate::geometry::boxes`]; per-class shape/depth summaries; reports (JSON, text, plots).
//!
//! The semantics are written down in `tests/data/eval/FIXTURES_README.md` (§3) and
//! reproduced to the last bit where it matters: f32 IoU storage and f32 recall, strict `>` at the
//! IoU threshold, inclusive pose limits, the IoU-0.1 gate of the pose stage, VOC all-points AP, and
//! the mean over six classes with its NaN and zero rules.
//!
//! Flow: [`record::read_records`] → [`evaluate`] → [`EvalResult`] → [`report`] / [`plot`].

pub mod ap;
pub mod depth;
pub mod detection;
pub mod error;
pub mod matching;
pub mod metrics;
pub mod networks;
pub mod object_metrics;
pub mod plot;
pub mod record;
pub mod report;
pub mod upright;

pub use error::EvalError;
pub use metrics::{EvalResult, evaluate};
pub use record::{ImageRecord, read_records};

use crate::geometry::boxes::IouMode;

/// Names of the result rows: the six classes in class-id order, then the mean.
pub const ROW_NAMES: [&str; 7] = ["bottle", "bowl", "camera", "can", "laptop", "mug", "mean"];

/// Index of the mean row in every per-class table.
pub const MEAN_ROW: usize = 6;

/// The evaluation's thresholds and IoU mode.
///
/// The defaults are SPD's `evaluate.py` settings (and thus the published numbers'): IoU thresholds
/// i/100 for i = 0..100, degrees 0..60 plus 360 (rotation ignored), cm 0, 0.5, .., 10 plus 100
/// (translation ignored), the pose stage gated at IoU 0.1. The lists here are the final lists (the
/// sentinels included).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalConfig {
    pub iou_mode: IouMode,
    pub iou_thresholds: Vec<f64>,
    /// Rotation limits in degrees, ascending.
    pub degree_thresholds: Vec<f64>,
    /// Translation limits in centimetres, ascending.
    pub shift_thresholds_cm: Vec<f64>,
    /// Only predictions and GT matched at this IoU threshold (one of `iou_thresholds`) enter the
    /// pose stage.
    pub iou_pose_threshold: f64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self::with_mode(IouMode::Aabb)
    }
}

impl EvalConfig {
    /// The reference thresholds with the given IoU mode.
    pub fn with_mode(iou_mode: IouMode) -> Self {
        Self {
            iou_mode,
            iou_thresholds: (0..=100).map(|i| i as f64 / 100.0).collect(),
            degree_thresholds: (0..=60).map(f64::from).chain([360.0]).collect(),
            shift_thresholds_cm: (0..=20).map(|i| f64::from(i) * 0.5).chain([100.0]).collect(),
            iou_pose_threshold: 0.1,
        }
    }

    /// Index of the pose gate in `iou_thresholds`.
    pub fn pose_threshold_index(&self) -> Option<usize> {
        self.iou_thresholds.iter().position(|&t| t == self.iou_pose_threshold)
    }

    /// Checks the lists: non-empty, finite, pose lists ascending, the gate among the IoU thresholds.
    pub fn validate(&self) -> Result<(), EvalError> {
        let lists = [
            ("iou_thresholds", &self.iou_thresholds),
            ("degree_thresholds", &self.degree_thresholds),
            ("shift_thresholds_cm", &self.shift_thresholds_cm),
        ];
        for (name, list) in lists {
            if list.is_empty() || list.iter().any(|t| !t.is_finite()) {
                return Err(EvalError::InvalidConfig(format!("{name} must be a non-empty list of finite numbers")));
            }
        }
        for (name, list) in &lists[1..] {
            if list.windows(2).any(|w| w[0] > w[1]) {
                return Err(EvalError::InvalidConfig(format!("{name} must be ascending")));
            }
        }
        if self.pose_threshold_index().is_none() {
            return Err(EvalError::InvalidConfig(format!(
                "iou_pose_threshold {} is not one of iou_thresholds",
                self.iou_pose_threshold
            )));
        }
        Ok(())
    }
}

/// The headline columns: the key in `summary_percent`, the label in tables, and the cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SummaryCell {
    /// AP at this IoU threshold.
    Iou(f64),
    /// Pose AP at (degrees, cm).
    Pose(f64, f64),
}

/// The ten headline columns of the benchmark, as (key, label, cell).
pub const SUMMARY_COLUMNS: [(&str, &str, SummaryCell); 10] = [
    ("3D25", "3D25", SummaryCell::Iou(0.25)),
    ("3D50", "3D50", SummaryCell::Iou(0.5)),
    ("3D75", "3D75", SummaryCell::Iou(0.75)),
    ("5deg2cm", "5°2cm", SummaryCell::Pose(5.0, 2.0)),
    ("5deg5cm", "5°5cm", SummaryCell::Pose(5.0, 5.0)),
    ("10deg2cm", "10°2cm", SummaryCell::Pose(10.0, 2.0)),
    ("10deg5cm", "10°5cm", SummaryCell::Pose(10.0, 5.0)),
    ("10deg10cm", "10°10cm", SummaryCell::Pose(10.0, 10.0)),
    ("10deg", "10°", SummaryCell::Pose(10.0, 100.0)),
    ("10cm", "10cm", SummaryCell::Pose(360.0, 10.0)),
];
