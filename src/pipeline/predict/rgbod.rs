//! RGB-OD: one observed depth per object corrects the RGB estimate without retraining.
//!
//! With the observed depth `d` at pixel `(u, v)` and the depth `D_r(u, v)` of the lifted mesh
//! rendered there, the whole object moves by the difference along the depth axis and keeps its
//! apparent size: `Z̃ = Z + (d − D_r(u, v))`, `R̃ = R · Z̃ / Z`. The pipeline then lifts, renders
//! and solves again with `Z̃, R̃` — same crop, same network outputs, no second network run.
//!
//! Points come from a sparse-depth file; [`assign_depth_points`] gives each to the detection
//! whose mask holds its pixel (pixel = the point rounded to the nearest pixel centre). From a
//! depth map (`msos predict --sparse-depth depth.png`, `msos batch --rgb-od`) each object takes
//! one pixel, [`depth_point_from_map`]: the valid mask pixel nearest the mask centroid.

use super::modes::DepthMap;
use super::{ObjectPrediction, RgbOdOutcome};
use crate::io::sparse_depth::SparseDepthPoint;
use crate::pipeline::detector::Detection;
use crate::pipeline::PipelineError;

/// One observed depth for one object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthPoint {
    /// `(col, row)` of the pixel.
    pub pixel: (u32, u32),
    /// Observed camera-frame depth (z), metres.
    pub depth_m: f64,
}

/// The corrected depth and radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthCorrection {
    /// `D_r(u, v)`, metres.
    pub rendered_depth_m: f64,
    pub depth_before_m: f64,
    /// `Z̃ = Z + (d − D_r)`.
    pub depth_after_m: f64,
    pub radius_before_m: f64,
    /// `R̃ = R · Z̃ / Z`.
    pub radius_after_m: f64,
}

/// `Z̃` and `R̃` from the RGB estimate `(Z, R)`, the observed depth `d` and the rendered depth
/// `D_r` at the same pixel. `Err` when `D_r` is missing (`None`: the mesh does not cover the
/// pixel) or the corrected depth is not positive.
pub fn correct_depth(depth_m: f64, radius_m: f64, observed_depth_m: f64, rendered_depth_m: Option<f64>) -> Result<DepthCorrection, String> {
    let Some(rendered) = rendered_depth_m.filter(|d| d.is_finite() && *d > 0.0) else {
        return Err("the rendered mesh does not cover the depth point's pixel (no D_r there)".to_owned());
    };
    let depth_after_m = depth_m + (observed_depth_m - rendered);
    if !(depth_after_m.is_finite() && depth_after_m > 0.0) {
        return Err(format!(
            "corrected depth Z = {depth_m:.4} + ({observed_depth_m:.4} − {rendered:.4}) = {depth_after_m:.4} m is not positive"
        ));
    }
    Ok(DepthCorrection {
        rendered_depth_m: rendered,
        depth_before_m: depth_m,
        depth_after_m,
        radius_before_m: radius_m,
        radius_after_m: radius_m * depth_after_m / depth_m,
    })
}

/// Gives every point to the one detection whose mask holds it; the result is aligned with
/// `detections`. Errors (naming the point by its index in the file and its coordinates): a
/// non-finite coordinate or depth, a depth ≤ 0, a pixel outside the `width × height` image, a
/// pixel in no mask or in several, two points for one detection.
pub fn assign_depth_points(
    points: &[SparseDepthPoint],
    detections: &[Detection],
    width: u32,
    height: u32,
) -> Result<Vec<Option<DepthPoint>>, PipelineError> {
    let invalid = |problem: String| PipelineError::InvalidInput { model: "sparse depth".to_owned(), problem };
    let mut assigned: Vec<Option<(usize, DepthPoint)>> = vec![None; detections.len()];
    for (index, point) in points.iter().enumerate() {
        let what = format!("point {index} (u = {}, v = {}, depth_m = {})", point.u, point.v, point.depth_m);
        if !(point.u.is_finite() && point.v.is_finite() && point.depth_m.is_finite()) {
            return Err(invalid(format!("{what} is not finite")));
        }
        if point.depth_m <= 0.0 {
            return Err(invalid(format!("{what}: depth must be positive")));
        }
        let (col, row) = (point.u.round(), point.v.round());
        if col < 0.0 || row < 0.0 || col >= f64::from(width) || row >= f64::from(height) {
            return Err(invalid(format!("{what} lies outside the {width}x{height} image")));
        }
        let (col, row) = (col as u32, row as u32);
        let k = row as usize * width as usize + col as usize;
        let holders: Vec<usize> = (0..detections.len()).filter(|&d| detections[d].mask.get(k).copied().unwrap_or(false)).collect();
        let detection = match holders.as_slice() {
            [] => return Err(invalid(format!("{what} lies in no detection's mask"))),
            [one] => *one,
            many => return Err(invalid(format!("{what} lies in the masks of detections {many:?}; give it to one"))),
        };
        if let Some((other, _)) = assigned[detection] {
            return Err(invalid(format!("{what} and point {other} both lie in detection {detection}'s mask (one point per object)")));
        }
        assigned[detection] = Some((index, DepthPoint { pixel: (col, row), depth_m: point.depth_m }));
    }
    Ok(assigned.into_iter().map(|a| a.map(|(_, p)| p)).collect())
}

/// The one depth pixel an object takes from a depth map: of the pixels of `mask` with a
/// measurement in `depth` (finite, > 0), the one nearest the centroid of the whole mask
/// (Euclidean, pixel centres; a tie goes to the first in row-major order, so the choice is
/// deterministic). The centroid rather than, say, the box centre: it lies on the object for the
/// convex shapes of the six classes, and the nearest measured pixel to it is a point of the
/// object's visible surface near its middle, where the rendered mesh is most likely to cover it.
///
/// `Ok(None)` when the mask has no pixel with a measurement; `Err` when `mask` is not of the
/// depth map's size.
pub fn depth_point_from_map(mask: &[bool], depth: &DepthMap) -> Result<Option<DepthPoint>, PipelineError> {
    let size = depth.size();
    if mask.len() != size.area() {
        return Err(PipelineError::Predict(format!(
            "a mask of {} pixels for a {}x{} depth map ({} pixels)",
            mask.len(),
            size.width,
            size.height,
            size.area()
        )));
    }
    let width = size.width as usize;
    let (mut count, mut sum_col, mut sum_row) = (0usize, 0.0f64, 0.0f64);
    for (k, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        count += 1;
        sum_col += (k % width) as f64;
        sum_row += (k / width) as f64;
    }
    if count == 0 {
        return Ok(None);
    }
    let (centroid_col, centroid_row) = (sum_col / count as f64, sum_row / count as f64);
    let mut best: Option<(f64, DepthPoint)> = None;
    for (k, (&inside, &d)) in mask.iter().zip(depth.depth_m()).enumerate() {
        if !inside || !super::modes::is_valid_depth(d) {
            continue;
        }
        let (col, row) = (k % width, k / width);
        let distance2 = (col as f64 - centroid_col).powi(2) + (row as f64 - centroid_row).powi(2);
        if best.is_none_or(|(b, _)| distance2 < b) {
            best = Some((distance2, DepthPoint { pixel: (col as u32, row as u32), depth_m: f64::from(d) }));
        }
    }
    Ok(best.map(|(_, point)| point))
}

/// RGB-OD points from a depth map, one per detection ([`depth_point_from_map`]; `None` where
/// the mask has no reading), aligned with `detections`.
pub fn depth_points_from_map(detections: &[Detection], depth: &DepthMap) -> Result<Vec<Option<DepthPoint>>, PipelineError> {
    detections.iter().map(|d| depth_point_from_map(&d.mask, depth)).collect()
}

/// Records, for each object that RGB-OD was asked for but that got no depth point, why
/// (`reasons` aligned with the objects by their index, `Some` = asked for, no point): its
/// outcome becomes [`RgbOdOutcome::NoPoint`], its RGB result stands. Objects that had a point
/// (their outcome is not [`RgbOdOutcome::NotRequested`]) are left alone.
pub fn mark_missing_depth_points(objects: &mut [ObjectPrediction], reasons: &[Option<String>]) {
    for object in objects.iter_mut() {
        if let (RgbOdOutcome::NotRequested, Some(Some(reason))) = (&object.rgb_od, reasons.get(object.index)) {
            object.rgb_od = RgbOdOutcome::NoPoint { reason: reason.clone() };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Category;
    use crate::pipeline::crop::PixelBox;

    #[test]
    fn correction_moves_depth_by_the_offset_and_keeps_the_apparent_size() {
        let c = correct_depth(1.2, 0.1, 1.05, Some(1.15)).unwrap();
        assert!((c.depth_after_m - (1.2 - 0.1)).abs() < 1e-15);
        assert!((c.radius_after_m / c.depth_after_m - 0.1 / 1.2).abs() < 1e-15);
        assert!(correct_depth(1.2, 0.1, 1.05, None).unwrap_err().contains("no D_r"));
        assert!(correct_depth(1.2, 0.1, 1.05, Some(f64::INFINITY)).is_err());
        assert!(correct_depth(0.2, 0.1, 0.1, Some(1.0)).unwrap_err().contains("not positive"));
    }

    fn detection(mask: Vec<bool>) -> Detection {
        Detection { category: Category::Mug, score: 1.0, bbox: PixelBox { x_min: 0.0, y_min: 0.0, x_max: 3.0, y_max: 1.0 }, mask }
    }

    #[test]
    fn points_go_to_the_mask_that_holds_them_and_bad_points_are_errors() {
        // 4x2 image; detection 0 holds column 0, detection 1 columns 2..=3, both detections row 1 col 1.
        let dets = [
            detection(vec![true, false, false, false, true, true, false, false]),
            detection(vec![false, false, true, true, false, true, true, true]),
        ];
        let p = |u: f64, v: f64, d: f64| SparseDepthPoint { u, v, depth_m: d };
        let got = assign_depth_points(&[p(2.6, 0.2, 1.5), p(0.0, 0.0, 0.9)], &dets, 4, 2).unwrap();
        assert_eq!(got, vec![Some(DepthPoint { pixel: (0, 0), depth_m: 0.9 }), Some(DepthPoint { pixel: (3, 0), depth_m: 1.5 })]);
        assert_eq!(assign_depth_points(&[], &dets, 4, 2).unwrap(), vec![None, None]);
        let message = |points: &[SparseDepthPoint]| assign_depth_points(points, &dets, 4, 2).unwrap_err().to_string();
        assert!(message(&[p(4.0, 0.0, 1.0)]).contains("outside the 4x2 image"));
        assert!(message(&[p(-0.6, 0.0, 1.0)]).contains("outside"));
        assert!(message(&[p(1.0, 0.0, 1.0)]).contains("no detection's mask"));
        assert!(message(&[p(1.0, 1.0, 1.0)]).contains("masks of detections [0, 1]"));
        assert!(message(&[p(2.0, 0.0, 1.0), p(3.0, 0.0, 1.0)]).contains("one point per object"));
        assert!(message(&[p(f64::NAN, 0.0, 1.0)]).contains("not finite"));
        assert!(message(&[p(0.0, 0.0, 0.0)]).contains("positive"));
    }

    #[test]
    fn depth_point_is_the_valid_mask_pixel_nearest_the_centroid() {
        use crate::geometry::ImageSize;
        // 5x3 image, mask = the middle row; centroid (2, 1). Its depth is missing, so the
        // nearest valid pixels are (1, 1) and (3, 1) at distance 1: the first in row-major order wins.
        let size = ImageSize::new(5, 3);
        let mask: Vec<bool> = (0..15).map(|k| k / 5 == 1).collect();
        let mut depth = vec![2.0f32; 15];
        depth[7] = 0.0;
        depth[6] = 1.5;
        let map = DepthMap::new(size, depth.clone()).unwrap();
        assert_eq!(depth_point_from_map(&mask, &map).unwrap(), Some(DepthPoint { pixel: (1, 1), depth_m: 1.5 }));
        depth[7] = 1.25;
        let map = DepthMap::new(size, depth.clone()).unwrap();
        assert_eq!(depth_point_from_map(&mask, &map).unwrap(), Some(DepthPoint { pixel: (2, 1), depth_m: 1.25 }));
        // No measurement on the mask, an empty mask, a mask of another size.
        let none = DepthMap::new(size, depth.iter().enumerate().map(|(k, &d)| if k / 5 == 1 { f32::NAN } else { d }).collect()).unwrap();
        assert_eq!(depth_point_from_map(&mask, &none).unwrap(), None);
        assert_eq!(depth_point_from_map(&[false; 15], &map).unwrap(), None);
        assert!(depth_point_from_map(&[true; 4], &map).is_err());
    }

    #[test]
    fn a_ring_takes_its_nearest_pixel_to_the_centroid_and_a_mask_without_depth_gets_a_reason() {
        use crate::geometry::ImageSize;
        // 7x7 image, the mask a ring: the border of the 5x5 square at columns/rows 1..=5. Its
        // centroid (3, 3) is the hole; the nearest ring pixels are (3, 1), (1, 3), (5, 3), (3, 5)
        // at distance 2, and the first in row-major order, (3, 1), is taken.
        let size = ImageSize::new(7, 7);
        let ring: Vec<bool> = (0..49)
            .map(|k| {
                let (c, r) = (k % 7, k / 7);
                (1..=5).contains(&c) && (1..=5).contains(&r) && (c == 1 || c == 5 || r == 1 || r == 5)
            })
            .collect();
        let depth: Vec<f32> = (0..49).map(|k| 1.0 + k as f32 / 100.0).collect();
        let map = DepthMap::new(size, depth).unwrap();
        assert_eq!(depth_point_from_map(&ring, &map).unwrap().map(|p| p.pixel), Some((3, 1)));
        // No reading anywhere on the ring: no point, and the object records why.
        let dry = DepthMap::new(size, vec![0.0; 49]).unwrap();
        assert_eq!(depth_point_from_map(&ring, &dry).unwrap(), None);
        let object = |index: usize, rgb_od: RgbOdOutcome| {
            let mut o = ObjectPrediction::new(index, &Detection { category: Category::Can, score: 1.0, bbox: PixelBox { x_min: 1.0, y_min: 1.0, x_max: 5.0, y_max: 5.0 }, mask: ring.clone() });
            o.rgb_od = rgb_od;
            o
        };
        let point = DepthPoint { pixel: (3, 1), depth_m: 1.0 };
        let kept = RgbOdOutcome::NotApplied { point, rendered_depth_m: None, reason: "x".into() };
        let mut objects = vec![object(0, RgbOdOutcome::NotRequested), object(1, kept.clone()), object(2, RgbOdOutcome::NotRequested)];
        mark_missing_depth_points(&mut objects, &[Some("no reading on its mask".into()), Some("ignored".into()), None]);
        assert_eq!(objects[0].rgb_od, RgbOdOutcome::NoPoint { reason: "no reading on its mask".into() });
        assert_eq!(objects[1].rgb_od, kept);
        assert_eq!(objects[2].rgb_od, RgbOdOutcome::NotRequested);
    }
}
