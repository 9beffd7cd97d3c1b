//! RGB-OD: one observed depth per object corrects the RGB estimate without retraining.
//!
//! With the observed depth `d` at pixel `(u, v)` and the depth `D_r(u, v)` of the lifted mesh
//! rendered there, the whole object moves by the difference along the depth axis and keeps its
//! apparent size: `Z̃ = Z + (d − D_r(u, v))`, `R̃ = R · Z̃ / Z`. The pipeline then lifts, renders
//! and solves again with `Z̃, R̃` — same crop, same network outputs, no second network run.
//!
//! Points come from a sparse-depth file; [`assign_depth_points`] gives each to the detection
//! whose mask holds its pixel (pixel = the point rounded to the nearest pixel centre).

use crate::io::detections::SparseDepthPoint;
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
}
