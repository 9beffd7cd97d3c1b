//! Detector figures: detections matched to ground-truth masks by mask IoU (same category), as
//! `msos check-models` reports them on synthetic frames and on real photographs.

use crate::dataset::Category;

use super::networks::mask_iou;

/// One mask with its category (a detection or a ground-truth object).
#[derive(Debug, Clone, Copy)]
pub struct LabelledMask<'a> {
    pub category: Category,
    /// Row-major, image size.
    pub mask: &'a [bool],
}

/// The matches of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskMatches {
    /// Per GT object: the best mask IoU of a detection of its category (0 when none).
    pub best_iou: Vec<f64>,
    /// Per detection: whether some GT object of its category overlaps it with IoU ≥ `iou`.
    pub detection_hits: Vec<bool>,
}

impl MaskMatches {
    /// GT objects found at IoU ≥ `iou`.
    pub fn found(&self, iou: f64) -> usize {
        self.best_iou.iter().filter(|&&b| b >= iou).count()
    }
}

/// Matches detections to GT objects of the same category; a detection counts as a hit when it
/// overlaps one with mask IoU ≥ `iou` (not one-to-one: the figures are recall, precision and the
/// mean best IoU per object, as `models/README.md` reports them).
pub fn match_masks(detections: &[LabelledMask], gt: &[LabelledMask], iou: f64) -> MaskMatches {
    let overlap = |d: &LabelledMask, g: &LabelledMask| if d.category == g.category { mask_iou(d.mask, g.mask).unwrap_or(0.0) } else { 0.0 };
    MaskMatches {
        best_iou: gt.iter().map(|g| detections.iter().map(|d| overlap(d, g)).fold(0.0, f64::max)).collect(),
        detection_hits: detections.iter().map(|d| gt.iter().any(|g| overlap(d, g) >= iou)).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_need_the_same_category_and_enough_overlap() {
        let a = [true, true, false, false];
        let b = [true, true, true, false];
        let c = [false, false, false, true];
        let gt = [LabelledMask { category: Category::Mug, mask: &a }, LabelledMask { category: Category::Can, mask: &c }];
        let dets = [
            LabelledMask { category: Category::Mug, mask: &b },  // IoU 2/3 with the mug
            LabelledMask { category: Category::Bowl, mask: &c }, // right place, wrong class
        ];
        let m = match_masks(&dets, &gt, 0.5);
        assert!((m.best_iou[0] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(m.best_iou[1], 0.0);
        assert_eq!(m.detection_hits, vec![true, false]);
        assert_eq!(m.found(0.5), 1);
        assert_eq!(m.found(0.7), 0);
    }
}
