//! The whole evaluation: per-image matching in parallel, then per class and threshold the AP and
//! accuracy over all images, and the six-class mean (fixtures README §3.5).
//!
//! Cost: matching produces, per prediction, one bit per IoU threshold and one per (degree, cm)
//! pair. The AP stage sorts each class's predictions by score once, transposes the bits into one
//! bit column per threshold (cost: the number of set bits), and computes the AP of each distinct
//! column from the ranks of its matches (most neighbouring thresholds share a column), so the
//! 101 + 62×22 APs per class cost far less than thresholds × predictions.

use rayon::prelude::*;

use std::collections::HashMap;

use super::ap::{ApScratch, ap_and_accuracy_from_ranks};
use super::matching::{ClassMatches, FlagLayout, match_class};
use super::object_metrics::{ObjectMetricsSummary, summarize_object_metrics};
use super::record::ImageRecord;
use super::{EvalConfig, EvalError, MEAN_ROW, ROW_NAMES, SummaryCell};
use crate::dataset::Category;

/// Everything the benchmark reports. Per-class tables have 7 rows: the six classes in class-id
/// order, then the mean ([`ROW_NAMES`]). Values are fractions in [0, 1]; NaN where the reference
/// gives NaN (a class with predictions but no GT, accuracy without predictions, and the means they
/// enter).
#[derive(Debug, Clone)]
pub struct EvalResult {
    pub config: EvalConfig,
    /// Records evaluated (images without any object included).
    pub num_images: usize,
    pub num_gt_per_class: [usize; 6],
    pub num_pred_per_class: [usize; 6],
    /// `[row][iou threshold]`.
    pub iou_aps: Vec<Vec<f64>>,
    pub iou_acc: Vec<Vec<f64>>,
    /// `[row][degree index * n_shift + cm index]`.
    pub pose_aps: Vec<Vec<f64>>,
    pub pose_acc: Vec<Vec<f64>>,
    pub object_metrics: ObjectMetricsSummary,
}

impl EvalResult {
    /// Pose AP of a row at threshold indices (d, s).
    pub fn pose_ap(&self, row: usize, d: usize, s: usize) -> f64 {
        self.pose_aps[row][d * self.config.shift_thresholds_cm.len() + s]
    }

    /// The value of a headline cell for a row; NaN if the config lacks that threshold.
    pub fn summary_value(&self, row: usize, cell: SummaryCell) -> f64 {
        let find = |list: &[f64], value: f64| list.iter().position(|&t| t == value);
        let c = &self.config;
        match cell {
            SummaryCell::Iou(t) => find(&c.iou_thresholds, t).map_or(f64::NAN, |i| self.iou_aps[row][i]),
            SummaryCell::Pose(deg, cm) => match (find(&c.degree_thresholds, deg), find(&c.shift_thresholds_cm, cm)) {
                (Some(d), Some(s)) => self.pose_ap(row, d, s),
                _ => f64::NAN,
            },
        }
    }

    /// Row names, six classes then `mean`.
    pub fn row_names(&self) -> [&'static str; 7] {
        ROW_NAMES
    }
}

/// Evaluates a set of image records (README §3). Fails only on an invalid config.
pub fn evaluate(records: &[ImageRecord], config: &EvalConfig) -> Result<EvalResult, EvalError> {
    config.validate()?;
    let layout = FlagLayout::new(config);
    let matches: Vec<Vec<ClassMatches>> = records
        .par_iter()
        .map(|record| Category::ALL.iter().filter_map(|&c| match_class(record, c, config)).collect())
        .collect();

    let mut num_gt_per_class = [0; 6];
    let mut num_pred_per_class = [0; 6];
    for record in records {
        for g in &record.ground_truth {
            num_gt_per_class[usize::from(g.category.class_id()) - 1] += 1;
        }
        for p in &record.predictions {
            num_pred_per_class[usize::from(p.category.class_id()) - 1] += 1;
        }
    }

    let curves: Vec<ClassCurves> =
        Category::ALL.par_iter().map(|&c| class_curves(c, &matches, config, &layout)).collect();
    let mut iou_aps: Vec<Vec<f64>> = curves.iter().map(|c| c.iou_ap.clone()).collect();
    let mut iou_acc: Vec<Vec<f64>> = curves.iter().map(|c| c.iou_acc.clone()).collect();
    let mut pose_aps: Vec<Vec<f64>> = curves.iter().map(|c| c.pose_ap.clone()).collect();
    let mut pose_acc: Vec<Vec<f64>> = curves.iter().map(|c| c.pose_acc.clone()).collect();
    for table in [&mut iou_aps, &mut iou_acc, &mut pose_aps, &mut pose_acc] {
        let mean = mean_row(&table[..MEAN_ROW]);
        table.push(mean);
    }
    Ok(EvalResult {
        config: config.clone(),
        num_images: records.len(),
        num_gt_per_class,
        num_pred_per_class,
        iou_aps,
        iou_acc,
        pose_aps,
        pose_acc,
        object_metrics: summarize_object_metrics(records),
    })
}

/// `np.mean(rows, axis=0)`: summed row by row in order, divided by the row count. NaN propagates;
/// no class is left out.
fn mean_row(rows: &[Vec<f64>]) -> Vec<f64> {
    let n = rows.first().map_or(0, Vec::len);
    (0..n).map(|i| rows.iter().fold(0.0, |acc, row| acc + row[i]) / rows.len() as f64).collect()
}

struct ClassCurves {
    iou_ap: Vec<f64>,
    iou_acc: Vec<f64>,
    pose_ap: Vec<f64>,
    pose_acc: Vec<f64>,
}

/// One class's match flags transposed for the AP: per threshold column, one bit per prediction,
/// the predictions in the order the AP needs (descending score over the concatenation: images in
/// record order, each image's predictions in score order; ties as `np.argsort(scores)[::-1]`).
struct Columns {
    n: usize,
    words: usize,
    bits: Vec<u64>,
}

impl Columns {
    /// `entries`: (score, per-prediction flags of `pred_words` words); `column_of(q, b)` maps bit b
    /// of flag word q to its column, columns of word q forming the range `ranges[q]`.
    fn transpose(entries: Vec<(f64, &[u64])>, pred_words: usize, ranges: &[(usize, usize)], column_of: impl Fn(usize, usize) -> usize + Sync) -> Self {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        // Scores are finite (validated), so partial_cmp is total here.
        order.sort_by(|&a, &b| entries[a].0.partial_cmp(&entries[b].0).unwrap_or(std::cmp::Ordering::Equal));
        order.reverse();
        let sorted: Vec<&[u64]> = order.iter().map(|&k| entries[k].1).collect();
        let n = sorted.len();
        let words = n.div_ceil(64);
        let n_cols = ranges.last().map_or(0, |r| r.1);
        let mut bits = vec![0u64; n_cols * words];
        let mut blocks = Vec::with_capacity(pred_words);
        let mut rest = bits.as_mut_slice();
        for (q, &(c0, c1)) in ranges.iter().enumerate() {
            let (block, tail) = rest.split_at_mut((c1 - c0) * words);
            blocks.push((q, c0, c1, block));
            rest = tail;
        }
        // 64 predictions at a time: their flag word q is a 64×64 bit matrix (row = prediction,
        // bit = column), whose transpose holds the 64 columns' words for these predictions.
        blocks.into_par_iter().for_each(|(q, c0, c1, block)| {
            let mut matrix = [0u64; 64];
            for (kb, chunk) in sorted.chunks(64).enumerate() {
                matrix.fill(0);
                for (row, flags) in matrix.iter_mut().zip(chunk) {
                    *row = flags[q];
                }
                transpose64(&mut matrix);
                for (b, &word) in matrix.iter().enumerate() {
                    let col = column_of(q, b);
                    if word != 0 && (c0..c1).contains(&col) {
                        block[(col - c0) * words + kb] = word;
                    }
                }
            }
        });
        Self { n, words, bits }
    }

    /// AP and accuracy of every column; identical columns are computed once.
    fn ap_all(&self, n_cols: usize, n_gt: usize) -> (Vec<f64>, Vec<f64>) {
        let mut scratch = ApScratch::default();
        let mut ranks = Vec::new();
        let mut done: HashMap<&[u64], (f64, f64)> = HashMap::new();
        let mut out = (Vec::with_capacity(n_cols), Vec::with_capacity(n_cols));
        for c in 0..n_cols {
            let column = &self.bits[c * self.words..(c + 1) * self.words];
            let (ap, acc) = *done.entry(column).or_insert_with(|| {
                ranks.clear();
                for (q, &word) in column.iter().enumerate() {
                    let mut w = word;
                    while w != 0 {
                        ranks.push(q * 64 + w.trailing_zeros() as usize);
                        w &= w - 1;
                    }
                }
                ap_and_accuracy_from_ranks(&ranks, self.n, n_gt, &mut scratch)
            });
            out.0.push(ap);
            out.1.push(acc);
        }
        out
    }
}

/// Transposes a 64×64 bit matrix in place (row i bit j ↔ row j bit i, least significant bit
/// first) by swapping ever smaller off-diagonal blocks.
fn transpose64(a: &mut [u64; 64]) {
    let mut j = 32;
    let mut mask: u64 = 0x0000_0000_FFFF_FFFF;
    while j != 0 {
        let mut k = 0;
        while k < 64 {
            let t = ((a[k] >> j) ^ a[k + j]) & mask;
            a[k] ^= t << j;
            a[k + j] ^= t;
            k = (k + j + 1) & !j;
        }
        j >>= 1;
        mask ^= mask << j;
    }
}

fn class_curves(category: Category, matches: &[Vec<ClassMatches>], config: &EvalConfig, layout: &FlagLayout) -> ClassCurves {
    let (mut iou_entries, mut pose_entries) = (Vec::new(), Vec::new());
    let (mut n_gt, mut n_gt_pose) = (0, 0);
    let pose_words = layout.pose_words();
    for m in matches.iter().flat_map(|image| image.iter()).filter(|m| m.category == category) {
        n_gt += m.gt_indices.len();
        n_gt_pose += m.pose_gts.len();
        for (k, &score) in m.pred_scores.iter().enumerate() {
            iou_entries.push((score, &m.iou_flags[k * layout.iou_words..(k + 1) * layout.iou_words]));
        }
        for (k, &p) in m.pose_preds.iter().enumerate() {
            pose_entries.push((m.pred_scores[p], &m.pose_flags[k * pose_words..(k + 1) * pose_words]));
        }
    }
    // IoU flags: bit t of the flags is column t. Pose flags: word q = d·row_words + r holds
    // columns d·n_shift + 64r + b.
    let n_iou = config.iou_thresholds.len();
    let iou_ranges: Vec<(usize, usize)> = (0..layout.iou_words).map(|q| (64 * q, (64 * q + 64).min(n_iou))).collect();
    let iou = Columns::transpose(iou_entries, layout.iou_words, &iou_ranges, |q, b| 64 * q + b);
    let (n_shift, row_words) = (layout.n_shift, layout.row_words);
    let pose_ranges: Vec<(usize, usize)> = (0..pose_words)
        .map(|q| {
            let (d, r) = (q / row_words, q % row_words);
            (d * n_shift + 64 * r, d * n_shift + (64 * r + 64).min(n_shift))
        })
        .collect();
    let pose = Columns::transpose(pose_entries, pose_words, &pose_ranges, |q, b| (q / row_words) * n_shift + 64 * (q % row_words) + b);
    let (iou_ap, iou_acc) = iou.ap_all(n_iou, n_gt);
    let (pose_ap, pose_acc) = pose.ap_all(layout.n_deg * n_shift, n_gt_pose);
    ClassCurves { iou_ap, iou_acc, pose_ap, pose_acc }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn transpose64_swaps_rows_and_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let original: [u64; 64] = std::array::from_fn(|_| rng.random());
        let mut t = original;
        transpose64(&mut t);
        for (i, row) in original.iter().enumerate() {
            for (j, column) in t.iter().enumerate() {
                assert_eq!(row >> j & 1, column >> i & 1);
            }
        }
    }
}
