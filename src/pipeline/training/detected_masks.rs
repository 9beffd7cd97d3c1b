//! A detector's masks as the training crops' input masks (`msos crops --masks-from DETECTOR`).
//!
//! The MSOS network reads the mask as its fourth input channel and takes much of the object's
//! silhouette, extent and so its shape and depth from it. Trained on GT masks alone it is
//! brittle to a detector's errors, which are not random but structured: a shadow taken into the
//! mask, a mug's handle or a laptop's lid edge left out, edges at the detector's stride. With
//! detector/2's true-positive masks (mask IoU ≥ 0.5, classes and scores set right) on a v1
//! calibration set, the pipeline scored 26.1 3D25 and 24.2 10° where the GT masks give 69.0 and
//! 79.5 and the GT masks blurred to an 8-pixel grid still 59.0 and 64.2; with the GT NOCS maps
//! the rotations stayed as poor (10° 51.1 against 93.5): the MSOS shape, from which the pose is
//! solved, is what those masks break. Mesh R-CNN and the paper train their heads on the
//! detector's regions for this reason; [`super::mask_noise`] imitates a detector's errors, this
//! module takes the real ones.
//!
//! Each GT instance is paired, one to one, with the detection whose mask overlaps it best
//! (greedy in decreasing mask IoU, any class: the MSOS and NOCS networks do not read the class),
//! when that IoU is at least [`MIN_MATCH_IOU`], the benchmark's own rule for a detection of
//! that object. The matched mask replaces the GT mask: the crop window follows it, and the
//! targets follow the window (`z_noce` from its `τ`, ray-frame voxels from its centre), so they
//! stay exact; the NOCS target keeps the GT instance pixels. Instances the detector misses keep
//! their GT mask (or the noisy one of `--mask-noise`), so no instance is lost.

use crate::dataset::Frame;
use crate::eval::networks::mask_iou;
use crate::pipeline::batch::instance_mask;
use crate::pipeline::detector::Detection;

/// The least mask IoU at which a detection is taken as a GT instance's.
pub const MIN_MATCH_IOU: f64 = 0.5;

/// For each instance of `frame.instances` (same order), the mask of the detection paired with it,
/// or `None` when no detection overlaps it by [`MIN_MATCH_IOU`] (after the better pairs took
/// theirs).
pub fn matched_masks(frame: &Frame, detections: &[Detection]) -> Vec<Option<Vec<bool>>> {
    let gt_masks: Vec<Vec<bool>> = frame.instances.iter().map(|instance| instance_mask(frame, instance.instance_id)).collect();
    pair_masks(&gt_masks, detections)
}

/// [`matched_masks`] on the GT masks themselves (row-major, the detections' size).
fn pair_masks(gt_masks: &[Vec<bool>], detections: &[Detection]) -> Vec<Option<Vec<bool>>> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (g, gt) in gt_masks.iter().enumerate() {
        for (d, detection) in detections.iter().enumerate() {
            if let Some(iou) = mask_iou(&detection.mask, gt)
                && iou >= MIN_MATCH_IOU
            {
                pairs.push((iou, g, d));
            }
        }
    }
    // Best pairs first; ties in the order of the instances, then of the detections.
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut out: Vec<Option<Vec<bool>>> = vec![None; gt_masks.len()];
    let mut taken = vec![false; detections.len()];
    for (_, g, d) in pairs {
        if out[g].is_none() && !taken[d] {
            taken[d] = true;
            out[g] = Some(detections[d].mask.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Category;
    use crate::pipeline::crop::PixelBox;

    /// A 10×4 image's mask covering `columns` in every row.
    fn columns(columns: std::ops::Range<usize>) -> Vec<bool> {
        (0..40).map(|k| columns.contains(&(k % 10))).collect()
    }

    fn detection(cols: std::ops::Range<usize>) -> Detection {
        let mask = columns(cols);
        let bbox = PixelBox::of_mask(&mask, 10).unwrap();
        Detection { category: Category::Can, score: 0.9, bbox, mask }
    }

    /// Two GT instances: columns 0–3 and 5–9.
    fn gt() -> Vec<Vec<bool>> {
        vec![columns(0..4), columns(5..10)]
    }

    #[test]
    fn pairs_by_mask_iou_one_to_one_whatever_the_class() {
        // Columns 0–2 over instance 0 (IoU 3/4), columns 4–9 over instance 1 (IoU 5/6), and a
        // detection over instance 1 too, worse (columns 6–9: IoU 4/5), which must not take it.
        let detections = vec![detection(6..10), detection(0..3), detection(4..10)];
        let masks = pair_masks(&gt(), &detections);
        assert_eq!(masks[0].as_ref(), Some(&detections[1].mask));
        assert_eq!(masks[1].as_ref(), Some(&detections[2].mask));
        // One detection cannot serve two instances: alone, columns 4–9 go to instance 1 (5/6),
        // and instance 0 (IoU 0) keeps none.
        assert_eq!(pair_masks(&gt(), &detections[2..]), vec![None, Some(detections[2].mask.clone())]);
    }

    #[test]
    fn instances_without_a_good_enough_detection_keep_none() {
        // Column 0 alone over instance 0: IoU 1/4, under the bound; nothing over instance 1.
        assert_eq!(pair_masks(&gt(), &[detection(0..1)]), vec![None, None]);
        // Exactly at the bound (columns 0–1: IoU 2/4 = 0.5) the pair is made.
        let masks = pair_masks(&gt(), &[detection(0..2)]);
        assert!(masks[0].is_some() && masks[1].is_none());
        // One detection over both (columns 0–9): IoU 16/40 and 20/40, only the second reaches 0.5.
        let masks = pair_masks(&gt(), &[detection(0..10)]);
        assert!(masks[0].is_none() && masks[1].is_some());
    }
}
