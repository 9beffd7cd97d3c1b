//! Average precision and accuracy of one class at one threshold, exactly as the reference's
//! `compute_ap_and_acc` computes them (fixtures README §3.5), including its float32 recall and
//! numpy's pairwise summation.

/// Buffers reused across thresholds.
#[derive(Debug, Default)]
pub struct ApScratch {
    precision: Vec<f64>,
    recall: Vec<f64>,
    terms: Vec<f64>,
}

/// AP and accuracy of predictions already sorted by descending score; `matched[k]` says whether
/// prediction k matched, `n_gt` is the recall denominator.
///
/// * `precision_k = tp_k / k` (f64), `recall_k = f32(tp_k) / f32(n_gt)` rounded in f32;
/// * precisions padded with 0 on both sides, recalls with 0 before and 1 after; precisions made
///   non-increasing from the right;
/// * `AP = Σ (r_i − r_{i−1}) · p_i` over the i where the recall changes (VOC all-points; NaN
///   recalls, from `n_gt = 0` with predictions, compare unequal and make the AP NaN);
/// * `acc = #matched / #predictions`, NaN without predictions.
pub fn ap_and_accuracy(matched: impl ExactSizeIterator<Item = bool>, n_gt: usize, scratch: &mut ApScratch) -> (f64, f64) {
    let n = matched.len();
    let ApScratch { precision, recall, terms } = scratch;
    precision.clear();
    recall.clear();
    terms.clear();
    precision.push(0.0);
    recall.push(0.0);
    let mut tp = 0usize;
    let n_gt_f32 = n_gt as f32;
    for (k, m) in matched.enumerate() {
        tp += usize::from(m);
        precision.push(tp as f64 / (k + 1) as f64);
        recall.push(f64::from(tp as f32 / n_gt_f32));
    }
    precision.push(0.0);
    recall.push(1.0);
    for i in (0..precision.len() - 1).rev() {
        precision[i] = precision[i].max(precision[i + 1]);
    }
    for i in 1..recall.len() {
        #[allow(clippy::float_cmp)]
        if recall[i - 1] != recall[i] {
            terms.push((recall[i] - recall[i - 1]) * precision[i]);
        }
    }
    let ap = numpy_sum(terms);
    let accuracy = tp as f64 / n as f64;
    (ap, accuracy)
}

/// [`ap_and_accuracy`] from the 0-based ranks of the matched predictions (ascending) among `n`
/// predictions, in O(#matched): the recall changes exactly at the matches (f32(i)/f32(n_gt) are
/// distinct for n_gt < 2^24), the running maximum of the precision at match i is the largest
/// `l / k_l` over the matches l ≥ i, and the padded end adds the term `(1 − r_m) · 0`. The terms,
/// their order and the pairwise sum are those of the full computation, so the results are
/// bit-identical. `n_gt = 0` (NaN recalls) falls back to the full computation.
pub fn ap_and_accuracy_from_ranks(ranks: &[usize], n: usize, n_gt: usize, scratch: &mut ApScratch) -> (f64, f64) {
    if n_gt == 0 || n_gt >= 1 << 24 {
        let mut next = ranks.iter().copied().peekable();
        let matched = (0..n).map(move |k| {
            let hit = next.peek() == Some(&k);
            if hit {
                next.next();
            }
            hit
        });
        return ap_and_accuracy(matched, n_gt, scratch);
    }
    let ApScratch { precision, terms, .. } = scratch;
    precision.clear();
    terms.clear();
    precision.extend(ranks.iter().enumerate().map(|(i, &k)| (i + 1) as f64 / (k + 1) as f64));
    for i in (0..precision.len().saturating_sub(1)).rev() {
        precision[i] = precision[i].max(precision[i + 1]);
    }
    let n_gt_f32 = n_gt as f32;
    let mut previous = 0.0f64;
    for (i, &p) in precision.iter().enumerate() {
        let recall = f64::from((i + 1) as f32 / n_gt_f32);
        terms.push((recall - previous) * p);
        previous = recall;
    }
    #[allow(clippy::float_cmp)]
    if previous != 1.0 {
        terms.push((1.0 - previous) * 0.0);
    }
    (numpy_sum(terms), ranks.len() as f64 / n as f64)
}

/// `np.sum` of a contiguous f64 array: the reduction starts from 0 and adds numpy's pairwise sum
/// (blocks of 128 with 8 accumulators, halved recursively above that).
pub fn numpy_sum(values: &[f64]) -> f64 {
    0.0 + pairwise_sum(values)
}

fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &x in a {
            res += x;
        }
        res
    } else if n <= 128 {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i < n - n % 8 {
            for (j, acc) in r.iter_mut().enumerate() {
                *acc += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[i..] {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ap(flags: &[bool], n_gt: usize) -> (f64, f64) {
        ap_and_accuracy(flags.iter().copied(), n_gt, &mut ApScratch::default())
    }

    #[test]
    fn perfect_and_empty_cases() {
        assert_eq!(ap(&[true, true], 2), (1.0, 1.0));
        // No GT, no predictions: AP 0 (pulls the mean down), accuracy NaN.
        let (a, acc) = ap(&[], 0);
        assert_eq!(a, 0.0);
        assert!(acc.is_nan());
        // Predictions but no GT: NaN AP.
        assert!(ap(&[false, false], 0).0.is_nan());
        // GT but no predictions: AP 0.
        assert_eq!(ap(&[], 3).0, 0.0);
    }

    #[test]
    fn voc_all_points_with_float32_recall() {
        // TP, FP, TP over 3 GT: recall 1/3, 1/3, 2/3 (f32), precision 1, 1/2, 2/3 → running max
        // 1, 2/3, 2/3. AP = r1·1 + (r2 − r1)·2/3.
        let r1 = f64::from(1.0f32 / 3.0);
        let r2 = f64::from(2.0f32 / 3.0);
        let expected = r1 * 1.0 + (r2 - r1) * (2.0 / 3.0);
        let (a, acc) = ap(&[true, false, true], 3);
        assert_eq!(a, expected);
        assert_eq!(acc, 2.0 / 3.0);
    }

    #[test]
    fn rank_form_is_bit_identical_to_the_full_form() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut scratch = ApScratch::default();
        for _ in 0..300 {
            let n = rng.random_range(0..300);
            let flags: Vec<bool> = (0..n).map(|_| rng.random_bool(0.6)).collect();
            let tp = flags.iter().filter(|&&f| f).count();
            let n_gt = if rng.random_bool(0.1) { 0 } else { tp + rng.random_range(0..20) };
            let ranks: Vec<usize> = (0..n).filter(|&k| flags[k]).collect();
            let full = ap_and_accuracy(flags.iter().copied(), n_gt, &mut scratch);
            let fast = ap_and_accuracy_from_ranks(&ranks, n, n_gt, &mut scratch);
            assert_eq!(full.0.to_bits(), fast.0.to_bits(), "n {n} n_gt {n_gt}: {full:?} vs {fast:?}");
            assert_eq!(full.1.to_bits(), fast.1.to_bits());
        }
    }

    #[test]
    fn pairwise_sum_matches_plain_sum_on_exact_values() {
        let values: Vec<f64> = (0..1000).map(|i| i as f64).collect();
        assert_eq!(numpy_sum(&values), 499_500.0);
        assert_eq!(numpy_sum(&values[..13]), 78.0);
    }
}
