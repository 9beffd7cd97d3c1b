//! Reports of an [`EvalResult`]: the JSON document (the layout of the reference's
//! `*.expected.json`: same keys, same nesting, fractions in [0, 1], `summary_percent` in %, NaN as
//! `null`) and the text table printed by `msos eval`.

use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

use super::object_metrics::METRIC_LABELS;
use super::record::ObjectMetrics;
use super::{EvalError, EvalResult, MEAN_ROW, ROW_NAMES, SUMMARY_COLUMNS};

/// A JSON object whose keys keep the given order (class names in class-id order, then `mean`).
struct Ordered<T>(Vec<(&'static str, T)>);

impl<T: Serialize> Serialize for Ordered<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

#[derive(Serialize)]
struct EvalJson<'a> {
    iou_mode: &'static str,
    num_images: usize,
    num_gt_per_class: Ordered<usize>,
    num_pred_per_class: Ordered<usize>,
    class_names: [&'static str; 7],
    iou_thres_list: &'a [f64],
    degree_thres_list: &'a [f64],
    shift_thres_list: &'a [f64],
    iou_pose_thres: f64,
    summary_percent: Ordered<Ordered<f64>>,
    iou_aps: Ordered<&'a [f64]>,
    pose_aps: Ordered<Vec<&'a [f64]>>,
    iou_acc: Ordered<&'a [f64]>,
    pose_acc: Ordered<Vec<&'a [f64]>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    object_metrics: Option<Ordered<Ordered<ObjectMetricJson>>>,
}

#[derive(Serialize)]
struct ObjectMetricJson {
    count: usize,
    mean: f64,
}

/// The result as a pretty-printed JSON document. `object_metrics` (per class and field: count
/// and mean) appears only when some prediction carried shape or depth fields.
pub fn to_json(result: &EvalResult) -> Result<String, EvalError> {
    let c = &result.config;
    let n_shift = c.shift_thresholds_cm.len();
    let per_class = |counts: &[usize; 6]| Ordered(ROW_NAMES[..MEAN_ROW].iter().copied().zip(counts.iter().copied()).collect());
    let summary = Ordered(
        ROW_NAMES
            .iter()
            .enumerate()
            .map(|(row, &name)| {
                let cells = SUMMARY_COLUMNS.iter().map(|&(key, _, cell)| (key, 100.0 * result.summary_value(row, cell))).collect();
                (name, Ordered(cells))
            })
            .collect(),
    );
    let object_metrics = result.object_metrics.any().then(|| {
        Ordered(
            ROW_NAMES
                .iter()
                .copied()
                .zip(&result.object_metrics.rows)
                .map(|(name, row)| {
                    let fields = ObjectMetrics::FIELD_NAMES
                        .iter()
                        .zip(row)
                        .map(|(&field, s)| (field.trim_start_matches("pred_"), ObjectMetricJson { count: s.count, mean: s.mean }))
                        .collect();
                    (name, Ordered(fields))
                })
                .collect(),
        )
    });
    let doc = EvalJson {
        iou_mode: c.iou_mode.name(),
        num_images: result.num_images,
        num_gt_per_class: per_class(&result.num_gt_per_class),
        num_pred_per_class: per_class(&result.num_pred_per_class),
        class_names: ROW_NAMES,
        iou_thres_list: &c.iou_thresholds,
        degree_thres_list: &c.degree_thresholds,
        shift_thres_list: &c.shift_thresholds_cm,
        iou_pose_thres: c.iou_pose_threshold,
        summary_percent: summary,
        iou_aps: rows(&result.iou_aps),
        pose_aps: grid(&result.pose_aps, n_shift),
        iou_acc: rows(&result.iou_acc),
        pose_acc: grid(&result.pose_acc, n_shift),
        object_metrics,
    };
    serde_json::to_string_pretty(&doc).map_err(|e| EvalError::InvalidInput(format!("cannot serialise the result: {e}")))
}

fn rows(table: &[Vec<f64>]) -> Ordered<&[f64]> {
    Ordered(ROW_NAMES.iter().copied().zip(table.iter().map(Vec::as_slice)).collect())
}

/// Rows of `[degree][cm]` grids stored flat.
fn grid(table: &[Vec<f64>], n_shift: usize) -> Ordered<Vec<&[f64]>> {
    Ordered(ROW_NAMES.iter().copied().zip(table.iter().map(|row| row.chunks(n_shift.max(1)).collect())).collect())
}

fn percent(value: f64) -> String {
    if value.is_nan() { "n/a".to_string() } else { format!("{:.1}", 100.0 * value) }
}

/// The text report: a title naming the IoU mode, then per class and mean the GT and prediction
/// counts and the ten headline APs in %; `n/a` where the AP is undefined (predictions of a class
/// without GT). A second table summarises shape/depth fields when records carry them.
pub fn text_table(result: &EvalResult) -> String {
    let mode = result.config.iou_mode;
    let total_gt: usize = result.num_gt_per_class.iter().sum();
    let total_pred: usize = result.num_pred_per_class.iter().sum();
    let mut out = format!(
        "NOCS benchmark, 3D IoU: {} ({})\n{} images, {} GT objects, {} predictions; AP in %\n\n",
        mode.name(),
        mode.description(),
        result.num_images,
        total_gt,
        total_pred
    );
    out.push_str(&format!("{:<8} {:>5} {:>6}", "class", "#GT", "#pred"));
    for (_, label, _) in SUMMARY_COLUMNS {
        out.push_str(&format!(" {label:>7}"));
    }
    out.push('\n');
    for (row, name) in ROW_NAMES.iter().enumerate() {
        let (gt, pred) = if row == MEAN_ROW {
            (total_gt, total_pred)
        } else {
            (result.num_gt_per_class[row], result.num_pred_per_class[row])
        };
        out.push_str(&format!("{name:<8} {gt:>5} {pred:>6}"));
        for (_, _, cell) in SUMMARY_COLUMNS {
            out.push_str(&format!(" {:>7}", percent(result.summary_value(row, cell))));
        }
        out.push('\n');
    }
    if result.object_metrics.any() {
        out.push_str("\nshape and depth, mean over the predictions that carry them (n = how many)\n");
        out.push_str(&format!("{:<8}", "class"));
        let units = ["×10⁻³", "", "mm", "", ""];
        for (label, unit) in METRIC_LABELS.iter().zip(units) {
            let head = if unit.is_empty() { label.to_string() } else { format!("{label} {unit}") };
            out.push_str(&format!(" {head:>16}"));
        }
        out.push('\n');
        let scale = [1e3, 1.0, 1e3, 1.0, 1.0];
        for (name, row) in ROW_NAMES.iter().zip(&result.object_metrics.rows) {
            out.push_str(&format!("{name:<8}"));
            for (s, k) in row.iter().zip(scale) {
                let cell = if s.count == 0 { "—".to_string() } else { format!("{:.4} (n={})", s.mean * k, s.count) };
                out.push_str(&format!(" {cell:>16}"));
            }
            out.push('\n');
        }
    }
    out
}
