//! Accuracy of the individual networks on a validation set (what `models/README.md` reports):
//! relative errors of depth and radius, voxel IoU, symmetry-aware NOCS error, detector mask IoU.
//!
//! Definitions:
//! * relative error `|pred − gt| / gt`, summarised by its median and 90th percentile
//!   (nearest-rank on the sorted values);
//! * voxel IoU: `|P ∩ G| / |P ∪ G|` of the occupied voxels, prediction occupied where its logit
//!   is > 0 (probability > 0.5);
//! * NOCS error: the mean Euclidean distance, in NOCS units (the object's box diagonal = 1),
//!   between predicted and GT NOCS coordinates over the GT-valid pixels of the crop; for the
//!   classes symmetric about y (bottle, bowl, can) the minimum over [`SYMMETRY_STEPS`] rotations
//!   of the GT about the y axis;
//! * mask IoU of two boolean masks, and detection recall at a mask-IoU threshold.

use nalgebra::{Rotation3, Vector3};

/// Rotations about y tried for symmetric classes in the NOCS error.
pub const SYMMETRY_STEPS: usize = 36;

/// Median and 90th percentile of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Spread {
    pub median: f64,
    pub p90: f64,
    pub count: usize,
}

/// Median and 90th percentile (nearest rank); `None` for no values or a non-finite one.
pub fn spread(values: &[f64]) -> Option<Spread> {
    if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    Some(Spread { median: rank(0.5), p90: rank(0.9), count: sorted.len() })
}

/// `|pred − gt| / |gt|`.
pub fn relative_error(predicted: f64, ground_truth: f64) -> f64 {
    (predicted - ground_truth).abs() / ground_truth.abs()
}

/// IoU of predicted voxel logits (occupied where > 0) and GT occupancy (non-zero = occupied).
/// `None` when the lengths differ or both are empty.
pub fn voxel_iou(logits: &[f32], ground_truth: &[u8]) -> Option<f64> {
    if logits.len() != ground_truth.len() {
        return None;
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for (&l, &g) in logits.iter().zip(ground_truth) {
        let (p, g) = (l > 0.0, g != 0);
        inter += usize::from(p && g);
        union += usize::from(p || g);
    }
    (union > 0).then(|| inter as f64 / union as f64)
}

/// Mean NOCS distance over valid pixels (see the module docs). `predicted` and `ground_truth`
/// are `[3, P, P]` NOCS colours in `[0, 1]`; `valid` is `[P, P]`. `None` when no pixel is valid
/// or the lengths disagree.
pub fn nocs_error(predicted: &[f32], ground_truth: &[f32], valid: &[bool], symmetric: bool) -> Option<f64> {
    let plane = valid.len();
    if predicted.len() != 3 * plane || ground_truth.len() != 3 * plane || !valid.iter().any(|v| *v) {
        return None;
    }
    let at = |buf: &[f32], k: usize| Vector3::new(buf[k] as f64, buf[plane + k] as f64, buf[2 * plane + k] as f64) - Vector3::repeat(0.5);
    let steps = if symmetric { SYMMETRY_STEPS } else { 1 };
    let mut best = f64::INFINITY;
    for step in 0..steps {
        let rotation = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::TAU * step as f64 / steps as f64);
        let (mut sum, mut count) = (0.0, 0usize);
        for k in (0..plane).filter(|&k| valid[k]) {
            sum += (at(predicted, k) - rotation * at(ground_truth, k)).norm();
            count += 1;
        }
        best = best.min(sum / count as f64);
    }
    Some(best)
}

/// IoU of two boolean masks of equal length (row-major, the same image): the one mask IoU of
/// msos (`msos check-models`' detector figures, `msos batch`'s pairing of detections with GT).
/// `None` only when the lengths differ (masks of different images). An empty mask overlaps
/// nothing, so its IoU is 0 — also against another empty mask, where 0/0 is undefined: an
/// empty detection never matches anything.
pub fn mask_iou(a: &[bool], b: &[bool]) -> Option<f64> {
    if a.len() != b.len() {
        return None;
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for (&x, &y) in a.iter().zip(b) {
        inter += usize::from(x && y);
        union += usize::from(x || y);
    }
    Some(if union == 0 { 0.0 } else { inter as f64 / union as f64 })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_nearest_rank() {
        let s = spread(&[5.0, 1.0, 3.0, 2.0, 4.0, 6.0, 7.0, 8.0, 9.0, 10.0]).unwrap();
        assert_eq!((s.median, s.p90, s.count), (5.0, 9.0, 10));
        assert!(spread(&[]).is_none());
        assert!(spread(&[1.0, f64::NAN]).is_none());
    }

    #[test]
    fn voxel_and_mask_iou_count_exactly() {
        assert_eq!(voxel_iou(&[1.0, 1.0, -1.0, -1.0], &[1, 0, 1, 0]), Some(1.0 / 3.0));
        assert_eq!(voxel_iou(&[-1.0; 4], &[0; 4]), None);
        assert_eq!(mask_iou(&[true, true, false], &[true, false, false]), Some(0.5));
        assert_eq!(mask_iou(&[true], &[true, false]), None);
        // Empty masks overlap nothing: IoU 0, also two empty ones.
        assert_eq!(mask_iou(&[false, false], &[true, false]), Some(0.0));
        assert_eq!(mask_iou(&[false, false], &[false, false]), Some(0.0));
        assert_eq!(mask_iou(&[], &[]), Some(0.0));
    }

    #[test]
    fn nocs_error_is_zero_for_a_rotated_copy_only_when_symmetric() {
        // Two valid pixels; the prediction is the GT rotated 90 degrees about y.
        let gt = [0.9f32, 0.5, /* y */ 0.3, 0.7, /* z */ 0.5, 0.2];
        let rot = Rotation3::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let mut pred = [0.0f32; 6];
        for k in 0..2 {
            let v = rot * Vector3::new(gt[k] as f64 - 0.5, gt[2 + k] as f64 - 0.5, gt[4 + k] as f64 - 0.5);
            pred[k] = (v.x + 0.5) as f32;
            pred[2 + k] = (v.y + 0.5) as f32;
            pred[4 + k] = (v.z + 0.5) as f32;
        }
        let valid = [true, true];
        assert!(nocs_error(&pred, &gt, &valid, true).unwrap() < 1e-6);
        let plain = nocs_error(&pred, &gt, &valid, false).unwrap();
        assert!(plain > 0.1, "{plain}");
        assert_eq!(nocs_error(&pred, &gt, &[false, false], true), None);
    }
}
