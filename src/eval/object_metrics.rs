//! Per-class summary of the optional shape and depth fields that records may carry per
//! prediction (`pred_chamfer`, `pred_normal_consistency`, `pred_depth_rmse_m`, `pred_depth_rel`,
//! `pred_depth_delta125`; see [`super::record`]).
//!
//! Each class's value is the mean over its predictions that carry the field (null entries and
//! records without the field are left out); the mean row is the unweighted mean of the classes
//! that have values, like the mAP, with the total count.

use super::record::ImageRecord;

/// Count and mean of one field in one row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricStats {
    pub count: usize,
    /// NaN when `count` is 0.
    pub mean: f64,
}

/// Seven rows (six classes, then the mean) of the five fields in the order of
/// [`super::record::ObjectMetrics::FIELD_NAMES`].
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectMetricsSummary {
    pub rows: Vec<[MetricStats; 5]>,
}

impl ObjectMetricsSummary {
    /// Whether any prediction carried any field.
    pub fn any(&self) -> bool {
        self.rows.iter().any(|row| row.iter().any(|s| s.count > 0))
    }
}

/// Summarises the optional fields of all predictions.
pub fn summarize_object_metrics(records: &[ImageRecord]) -> ObjectMetricsSummary {
    let mut sums = [[(0usize, 0.0f64); 5]; 6];
    for p in records.iter().flat_map(|r| r.predictions.iter()) {
        let class = usize::from(p.category.class_id()) - 1;
        for (k, value) in p.metrics.values().into_iter().enumerate() {
            if let Some(v) = value {
                sums[class][k].0 += 1;
                sums[class][k].1 += v;
            }
        }
    }
    let mut rows: Vec<[MetricStats; 5]> = sums
        .iter()
        .map(|class| class.map(|(count, sum)| MetricStats { count, mean: if count > 0 { sum / count as f64 } else { f64::NAN } }))
        .collect();
    let mean: [MetricStats; 5] = std::array::from_fn(|k| {
        let present: Vec<&MetricStats> = rows.iter().map(|r| &r[k]).filter(|s| s.count > 0).collect();
        let count = present.iter().map(|s| s.count).sum();
        let mean = if present.is_empty() { f64::NAN } else { present.iter().map(|s| s.mean).sum::<f64>() / present.len() as f64 };
        MetricStats { count, mean }
    });
    rows.push(mean);
    ObjectMetricsSummary { rows }
}

/// Column labels for reports, in field order.
pub const METRIC_LABELS: [&str; 5] = ["chamfer", "normal cons.", "depth RMSE", "depth REL", "δ<1.25"];
