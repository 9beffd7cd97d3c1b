//! Per image and class: the IoU matrix, greedy IoU matching at every IoU threshold, the pose
//! errors of the pairs that pass the IoU gate, and greedy pose matching at every (degree, cm)
//! threshold pair (fixtures README §3.3–3.4).
//!
//! Orders follow the reference exactly: predictions by descending score, GT candidates of a
//! prediction by descending IoU for IoU matching and by ascending `degrees + cm` for pose matching.
//! Ties keep the order numpy's `argsort` gives short arrays (stable ascending; reversed where the
//! reference reverses it), and NaN sorts as the largest value, as in numpy.

use std::cmp::Ordering;

use nalgebra::Matrix4;

use super::EvalConfig;
use super::record::ImageRecord;
use crate::dataset::Category;
use crate::geometry::boxes::benchmark_iou;

/// Rotation and translation error of a predicted pose against a GT pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseError {
    pub rotation_deg: f64,
    pub translation_cm: f64,
}

/// The benchmark's pose error (fixtures README §3.4). `R = sR / cbrt(det sR)`; with `symmetric`
/// (from the GT: bottle, bowl, can, or a mug whose handle is hidden) the rotation error is the angle
/// between the two object y axes, otherwise `arccos((tr(R1 R2ᵀ) − 1) / 2)`, the cosine clipped to
/// [−1, 1]. The translation error is `‖t1 − t2‖` in centimetres.
pub fn pose_error(prediction: &Matrix4<f64>, ground_truth: &Matrix4<f64>, symmetric: bool) -> PoseError {
    let rotation = |m: &Matrix4<f64>| {
        let linear = m.fixed_view::<3, 3>(0, 0).into_owned();
        linear / linear.determinant().cbrt()
    };
    let (r1, r2) = (rotation(prediction), rotation(ground_truth));
    let cos = if symmetric {
        let (y1, y2) = (r1.column(1), r2.column(1));
        let dot = |a: &nalgebra::Vector3<f64>, b: &nalgebra::Vector3<f64>| a.x * b.x + a.y * b.y + a.z * b.z;
        let (y1, y2) = (y1.into_owned(), y2.into_owned());
        dot(&y1, &y2) / (dot(&y1, &y1).sqrt() * dot(&y2, &y2).sqrt())
    } else {
        let diagonal = |i: usize| r1[(i, 0)] * r2[(i, 0)] + r1[(i, 1)] * r2[(i, 1)] + r1[(i, 2)] * r2[(i, 2)];
        (diagonal(0) + diagonal(1) + diagonal(2) - 1.0) / 2.0
    };
    // numpy's clip propagates NaN; f64::clamp does too.
    let rotation_deg = cos.clamp(-1.0, 1.0).acos() * 180.0 / std::f64::consts::PI;
    let d: [f64; 3] = std::array::from_fn(|i| prediction[(i, 3)] - ground_truth[(i, 3)]);
    let translation_cm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() * 100.0;
    PoseError { rotation_deg, translation_cm }
}

/// Whether the benchmark treats a GT object as symmetric about its y axis.
pub fn is_symmetric(category: Category, handle_visible: bool) -> bool {
    category.is_symmetric() || (category == Category::Mug && !handle_visible)
}

/// A one-to-one matching: for each prediction (in the order given) the GT it matched, and back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Matching {
    pub pred_to_gt: Vec<Option<usize>>,
    pub gt_to_pred: Vec<Option<usize>>,
}

/// Greedy IoU matching at one threshold (README §3.3): predictions in the given (score) order;
/// `iou` is row-major `[pred][gt]`, as stored (f32). A GT is taken by the first candidate whose IoU
/// is strictly above the threshold; the search stops at the first IoU below it.
pub fn match_iou(iou: &[f32], n_pred: usize, n_gt: usize, threshold: f64) -> Matching {
    let order = iou_candidate_order(iou, n_pred, n_gt);
    let (mut pred_match, mut gt_match) = (vec![-1; n_pred], vec![-1; n_gt]);
    greedy_iou(iou, &order, n_gt, threshold, &mut pred_match, &mut gt_match);
    Matching { pred_to_gt: to_options(&pred_match), gt_to_pred: to_options(&gt_match) }
}

/// Greedy pose matching at one (degree, cm) threshold pair (README §3.4): `errors` is row-major
/// `[pred][gt]`; candidates by ascending `deg + cm`; the first unmatched one within both limits
/// (inclusive) is taken, failing candidates are skipped.
pub fn match_pose(errors: &[PoseError], n_pred: usize, n_gt: usize, max_deg: f64, max_cm: f64) -> Matching {
    let order = pose_candidate_order(errors, n_pred, n_gt);
    let (mut pred_match, mut gt_match) = (vec![-1; n_pred], vec![-1; n_gt]);
    for i in 0..n_pred {
        for &j in &order[i * n_gt..(i + 1) * n_gt] {
            let e = &errors[i * n_gt + j];
            if gt_match[j] > -1 || e.rotation_deg > max_deg || e.translation_cm > max_cm {
                continue;
            }
            gt_match[j] = i as i64;
            pred_match[i] = j as i64;
            break;
        }
    }
    Matching { pred_to_gt: to_options(&pred_match), gt_to_pred: to_options(&gt_match) }
}

fn to_options(matches: &[i64]) -> Vec<Option<usize>> {
    matches.iter().map(|&m| usize::try_from(m).ok()).collect()
}

/// NaN-is-largest ascending order, as numpy sorts.
fn nan_last(a: f64, b: f64) -> Ordering {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => Ordering::Equal,
        (true, false) => Ordering::Greater,
        (false, true) => Ordering::Less,
        (false, false) => a.partial_cmp(&b).unwrap_or(Ordering::Equal),
    }
}

/// Indices sorted like `np.argsort(values)[::-1]` on a short array: stable ascending, reversed.
fn descending_order(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| nan_last(values[a], values[b]));
    order.reverse();
    order
}

fn iou_candidate_order(iou: &[f32], n_pred: usize, n_gt: usize) -> Vec<usize> {
    let mut order = Vec::with_capacity(n_pred * n_gt);
    for row in iou.chunks(n_gt.max(1)).take(n_pred) {
        let start = order.len();
        order.extend(0..row.len());
        order[start..].sort_by(|&a, &b| nan_last(f64::from(row[a]), f64::from(row[b])));
        order[start..].reverse();
    }
    order
}

fn pose_candidate_order(errors: &[PoseError], n_pred: usize, n_gt: usize) -> Vec<usize> {
    let mut order = Vec::with_capacity(n_pred * n_gt);
    for row in errors.chunks(n_gt.max(1)).take(n_pred) {
        let sums: Vec<f64> = row.iter().map(|e| e.rotation_deg + e.translation_cm).collect();
        let mut idx: Vec<usize> = (0..row.len()).collect();
        idx.sort_by(|&a, &b| nan_last(sums[a], sums[b]));
        order.extend(idx);
    }
    order
}

fn greedy_iou(iou: &[f32], order: &[usize], n_gt: usize, threshold: f64, pred_match: &mut [i64], gt_match: &mut [i64]) {
    pred_match.fill(-1);
    gt_match.fill(-1);
    for (i, slot) in pred_match.iter_mut().enumerate() {
        for &j in &order[i * n_gt..(i + 1) * n_gt] {
            if gt_match[j] > -1 {
                continue;
            }
            let value = f64::from(iou[i * n_gt + j]);
            if value < threshold {
                break;
            }
            if value > threshold {
                gt_match[j] = i as i64;
                *slot = j as i64;
                break;
            }
        }
    }
}

/// Layout of the per-prediction match flags of one evaluation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FlagLayout {
    pub iou_words: usize,
    pub n_deg: usize,
    pub n_shift: usize,
    pub row_words: usize,
}

impl FlagLayout {
    pub fn new(config: &EvalConfig) -> Self {
        let n_shift = config.shift_thresholds_cm.len();
        Self {
            iou_words: config.iou_thresholds.len().div_ceil(64),
            n_deg: config.degree_thresholds.len(),
            n_shift,
            row_words: n_shift.div_ceil(64),
        }
    }

    pub fn pose_words(&self) -> usize {
        self.n_deg * self.row_words
    }

    pub fn pose_bit(&self, flags: &[u64], d: usize, s: usize) -> bool {
        flags[d * self.row_words + s / 64] >> (s % 64) & 1 == 1
    }
}

pub(crate) fn bit(flags: &[u64], index: usize) -> bool {
    flags[index / 64] >> (index % 64) & 1 == 1
}

/// Everything the evaluation needs from one image and class, and what the details report shows.
#[derive(Debug, Clone)]
pub struct ClassMatches {
    pub category: Category,
    /// Image-level indices of the class's GT, in record order.
    pub gt_indices: Vec<usize>,
    /// Whether each GT is treated as symmetric (class, or a mug whose handle is hidden).
    pub gt_symmetric: Vec<bool>,
    /// Image-level indices of the class's predictions, by descending score.
    pub pred_indices: Vec<usize>,
    pub pred_scores: Vec<f64>,
    /// Benchmark IoU as the reference stores it (f32), row-major `[pred][gt]` in the orders above.
    pub iou: Vec<f32>,
    /// Per prediction, bit t set when it matched at IoU threshold t (`iou_words` words each).
    pub(crate) iou_flags: Vec<u64>,
    /// Positions in `pred_indices` / `gt_indices` that passed the IoU gate of the pose stage.
    pub pose_preds: Vec<usize>,
    pub pose_gts: Vec<usize>,
    /// Pose errors, row-major `[pose_preds][pose_gts]`.
    pub pose_errors: Vec<PoseError>,
    /// Per gated prediction, bit (d, s) set when it matched there (`pose_words` words each).
    pub(crate) pose_flags: Vec<u64>,
    pub(crate) layout: FlagLayout,
}

impl ClassMatches {
    /// The IoU matching at one threshold, with image-level indices.
    pub fn iou_matching(&self, threshold: f64) -> Matching {
        let m = match_iou(&self.iou, self.pred_indices.len(), self.gt_indices.len(), threshold);
        Matching {
            pred_to_gt: m.pred_to_gt.iter().map(|g| g.map(|g| self.gt_indices[g])).collect(),
            gt_to_pred: m.gt_to_pred.iter().map(|p| p.map(|p| self.pred_indices[p])).collect(),
        }
    }

    /// The pose matching at one threshold pair, with image-level indices, for the gated
    /// predictions in score order.
    pub fn pose_matching(&self, max_deg: f64, max_cm: f64) -> Matching {
        let m = match_pose(&self.pose_errors, self.pose_preds.len(), self.pose_gts.len(), max_deg, max_cm);
        Matching {
            pred_to_gt: m.pred_to_gt.iter().map(|g| g.map(|g| self.gt_indices[self.pose_gts[g]])).collect(),
            gt_to_pred: m.gt_to_pred.iter().map(|p| p.map(|p| self.pred_indices[self.pose_preds[p]])).collect(),
        }
    }

    /// Whether gated prediction `k` (position in `pose_preds`) matched at threshold indices (d, s)
    /// of the config it was matched with; false outside the lists.
    pub fn pose_matched(&self, k: usize, d: usize, s: usize) -> bool {
        let l = &self.layout;
        if k >= self.pose_preds.len() || d >= l.n_deg || s >= l.n_shift {
            return false;
        }
        l.pose_bit(&self.pose_flags[k * l.pose_words()..], d, s)
    }

    /// Whether prediction `k` (position in `pred_indices`) matched at IoU threshold index t; false
    /// outside the lists.
    pub fn iou_matched(&self, k: usize, t: usize) -> bool {
        let l = &self.layout;
        if k >= self.pred_indices.len() || t >= l.iou_words * 64 {
            return false;
        }
        bit(&self.iou_flags[k * l.iou_words..], t)
    }
}

/// Matches one image and class at every threshold of `config`. `None` when the image has neither
/// GT nor predictions of the class.
pub fn match_class(record: &ImageRecord, category: Category, config: &EvalConfig) -> Option<ClassMatches> {
    let layout = FlagLayout::new(config);
    let gt_indices: Vec<usize> =
        record.ground_truth.iter().enumerate().filter(|(_, g)| g.category == category).map(|(i, _)| i).collect();
    let class_preds: Vec<usize> =
        record.predictions.iter().enumerate().filter(|(_, p)| p.category == category).map(|(i, _)| i).collect();
    if gt_indices.is_empty() && class_preds.is_empty() {
        return None;
    }
    let scores: Vec<f64> = class_preds.iter().map(|&i| record.predictions[i].score).collect();
    let pred_indices: Vec<usize> = descending_order(&scores).into_iter().map(|k| class_preds[k]).collect();
    let pred_scores: Vec<f64> = pred_indices.iter().map(|&i| record.predictions[i].score).collect();
    let gt_symmetric: Vec<bool> =
        gt_indices.iter().map(|&j| is_symmetric(category, record.ground_truth[j].handle_visible)).collect();
    let (n_pred, n_gt) = (pred_indices.len(), gt_indices.len());

    let mut iou = Vec::with_capacity(n_pred * n_gt);
    for &i in &pred_indices {
        for (k, &j) in gt_indices.iter().enumerate() {
            let (p, g) = (&record.predictions[i].object_box, &record.ground_truth[j].object_box);
            iou.push(benchmark_iou(config.iou_mode, p, g, gt_symmetric[k]) as f32);
        }
    }

    let order = iou_candidate_order(&iou, n_pred, n_gt);
    let mut iou_flags = vec![0u64; n_pred * layout.iou_words];
    let (mut pred_match, mut gt_match) = (vec![-1i64; n_pred], vec![-1i64; n_gt]);
    let (mut pose_preds, mut pose_gts) = (Vec::new(), Vec::new());
    let pose_gate = config.pose_threshold_index();
    // The greedy outcome at a threshold depends only on how it compares with each stored IoU
    // (below, equal, above; NaN compares false either way): on (how many distinct IoUs lie below
    // it, whether it equals one). Thresholds with the same key share one greedy run.
    let mut values: Vec<f64> = iou.iter().map(|&v| f64::from(v)).filter(|v| !v.is_nan()).collect();
    values.sort_by(|a, b| a.partial_cmp(b).unwrap_or(Ordering::Equal));
    values.dedup();
    let key = |t: f64| {
        let below = values.partition_point(|&v| v < t);
        (below, values.get(below) == Some(&t))
    };
    // Key (below, equal) as one number, 2·below + equal; thresholds sorted by key form runs.
    let keys: Vec<usize> = config.iou_thresholds.iter().map(|&t| key(t)).map(|(below, eq)| 2 * below + usize::from(eq)).collect();
    let mut by_key: Vec<usize> = (0..keys.len()).collect();
    by_key.sort_by_key(|&t| keys[t]);
    for run in by_key.chunk_by(|&a, &b| keys[a] == keys[b]) {
        greedy_iou(&iou, &order, n_gt, config.iou_thresholds[run[0]], &mut pred_match, &mut gt_match);
        for (i, &m) in pred_match.iter().enumerate() {
            if m > -1 {
                for &t in run {
                    iou_flags[i * layout.iou_words + t / 64] |= 1 << (t % 64);
                }
            }
        }
        if pose_gate.is_some_and(|g| run.contains(&g)) {
            pose_preds = (0..n_pred).filter(|&i| pred_match[i] > -1).collect();
            pose_gts = (0..n_gt).filter(|&j| gt_match[j] > -1).collect();
        }
    }

    let mut pose_errors = Vec::with_capacity(pose_preds.len() * pose_gts.len());
    for &i in &pose_preds {
        for &j in &pose_gts {
            let (p, g) = (&record.predictions[pred_indices[i]], &record.ground_truth[gt_indices[j]]);
            pose_errors.push(pose_error(&p.object_box.camera_from_object, &g.object_box.camera_from_object, gt_symmetric[j]));
        }
    }
    let pose_flags = pose_sweep(&pose_errors, pose_preds.len(), pose_gts.len(), config, &layout);
    Some(ClassMatches {
        category,
        gt_indices,
        gt_symmetric,
        pred_indices,
        pred_scores,
        iou,
        iou_flags,
        pose_preds,
        pose_gts,
        pose_errors,
        pose_flags,
        layout,
    })
}

/// Pose matching at every threshold pair at once. Pair (i, j) passes at (d, s) iff d ≥ D_ij and
/// s ≥ S_ij, where D_ij / S_ij are the first threshold indices the errors fit under (the lists are
/// ascending; a NaN error passes everywhere, as `nan > t` is false in the reference). The greedy
/// result is therefore constant on the grid cells cut out by the distinct D and S values: it runs
/// once per cell and fills the cell's rectangle of flags.
fn pose_sweep(errors: &[PoseError], n_pred: usize, n_gt: usize, config: &EvalConfig, layout: &FlagLayout) -> Vec<u64> {
    let words = layout.pose_words();
    let mut flags = vec![0u64; n_pred * words];
    if n_pred == 0 || n_gt == 0 {
        return flags;
    }
    let first_fit = |list: &[f64], value: f64| list.partition_point(|&t| value > t);
    let d_index: Vec<usize> = errors.iter().map(|e| first_fit(&config.degree_thresholds, e.rotation_deg)).collect();
    let s_index: Vec<usize> = errors.iter().map(|e| first_fit(&config.shift_thresholds_cm, e.translation_cm)).collect();
    let cuts = |indices: &[usize], n: usize| {
        let mut c: Vec<usize> = indices.iter().copied().filter(|&x| x < n).chain([0, n]).collect();
        c.sort_unstable();
        c.dedup();
        c
    };
    let (d_cuts, s_cuts) = (cuts(&d_index, layout.n_deg), cuts(&s_index, layout.n_shift));
    let order = pose_candidate_order(errors, n_pred, n_gt);
    let mut gt_taken = vec![false; n_gt];
    for dw in d_cuts.windows(2) {
        for sw in s_cuts.windows(2) {
            let (d0, s0) = (dw[0], sw[0]);
            gt_taken.fill(false);
            for i in 0..n_pred {
                let matched = order[i * n_gt..(i + 1) * n_gt].iter().copied().find(|&j| {
                    !gt_taken[j] && d_index[i * n_gt + j] <= d0 && s_index[i * n_gt + j] <= s0
                });
                if let Some(j) = matched {
                    gt_taken[j] = true;
                    let pred_flags = &mut flags[i * words..(i + 1) * words];
                    for d in dw[0]..dw[1] {
                        set_bits(&mut pred_flags[d * layout.row_words..(d + 1) * layout.row_words], sw[0], sw[1]);
                    }
                }
            }
        }
    }
    flags
}

/// Sets bits [from, to) of a little-endian bit row.
fn set_bits(row: &mut [u64], from: usize, to: usize) {
    let mut s = from;
    while s < to {
        let (word, offset) = (s / 64, s % 64);
        let count = (to - s).min(64 - offset);
        let mask = if count == 64 { u64::MAX } else { ((1u64 << count) - 1) << offset };
        row[word] |= mask;
        s += count;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(deg: f64, cm: f64) -> PoseError {
        PoseError { rotation_deg: deg, translation_cm: cm }
    }

    #[test]
    fn iou_matching_is_strict_and_stops_below_the_threshold() {
        // Two predictions, two GT. Pred 0 prefers GT 1 (0.8); pred 1 then gets GT 0 (0.6).
        let iou = [0.3f32, 0.8, 0.6, 0.7];
        let m = match_iou(&iou, 2, 2, 0.5);
        assert_eq!(m.pred_to_gt, vec![Some(1), Some(0)]);
        // An IoU exactly at the threshold does not match; the search moves on to the next one.
        let m = match_iou(&[0.5f32, 0.25], 1, 2, 0.25);
        assert_eq!(m.pred_to_gt, vec![Some(0)]);
        let m = match_iou(&[0.5f32], 1, 1, 0.5);
        assert_eq!(m.pred_to_gt, vec![None]);
        // IoU 0 never matches at t = 0, IoU 1 never at t = 1.
        assert_eq!(match_iou(&[0.0f32], 1, 1, 0.0).pred_to_gt, vec![None]);
        assert_eq!(match_iou(&[1.0f32], 1, 1, 1.0).pred_to_gt, vec![None]);
    }

    #[test]
    fn pose_matching_skips_failing_candidates() {
        // Pred 0's nearest GT (by deg + cm) fails the cm limit; it takes the next one.
        let errors = [err(1.0, 3.0), err(3.0, 1.5), err(2.0, 1.0), err(9.0, 9.0)];
        let m = match_pose(&errors, 2, 2, 5.0, 2.0);
        assert_eq!(m.pred_to_gt, vec![Some(1), Some(0)]);
        // Limits are inclusive.
        assert_eq!(match_pose(&[err(5.0, 2.0)], 1, 1, 5.0, 2.0).pred_to_gt, vec![Some(0)]);
    }

    #[test]
    fn pose_sweep_agrees_with_single_threshold_matching() {
        let config = EvalConfig::default();
        let layout = FlagLayout::new(&config);
        let errors = [err(4.2, 1.3), err(12.0, 0.2), err(0.4, 7.7), err(f64::NAN, 3.0), err(7.5, 2.5), err(30.0, 0.9)];
        let flags = pose_sweep(&errors, 3, 2, &config, &layout);
        for (d, &deg) in config.degree_thresholds.iter().enumerate() {
            for (s, &cm) in config.shift_thresholds_cm.iter().enumerate() {
                let m = match_pose(&errors, 3, 2, deg, cm);
                for i in 0..3 {
                    let bit = layout.pose_bit(&flags[i * layout.pose_words()..], d, s);
                    assert_eq!(bit, m.pred_to_gt[i].is_some(), "pred {i} at {deg}° {cm}cm");
                }
            }
        }
    }

    #[test]
    fn pose_error_of_known_rotations() {
        let turn = |deg: f64| {
            let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), deg.to_radians());
            let mut m = Matrix4::identity();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r.matrix() * 0.25));
            m
        };
        let mut moved = turn(0.0);
        moved[(0, 3)] = 0.03;
        moved[(1, 3)] = 0.04;
        let e = pose_error(&turn(30.0), &moved, false);
        assert!((e.rotation_deg - 30.0).abs() < 1e-9 && (e.translation_cm - 5.0).abs() < 1e-12);
        // About the x axis, the y axis turns by the same angle; about y it would not move.
        assert!((pose_error(&turn(30.0), &turn(0.0), true).rotation_deg - 30.0).abs() < 1e-9);
        // An exact 180° flip is 180 (the cosine is clipped), not NaN.
        assert!((pose_error(&turn(180.0), &turn(0.0), false).rotation_deg - 180.0).abs() < 1e-6);
    }

    #[test]
    fn set_bits_fills_ranges_across_words() {
        let mut row = [0u64; 2];
        set_bits(&mut row, 60, 70);
        assert_eq!(row[0], 0xF << 60);
        assert_eq!(row[1], 0x3F);
        let mut row = [0u64; 1];
        set_bits(&mut row, 0, 64);
        assert_eq!(row[0], u64::MAX);
    }
}
