//! Depth accuracy over an object's pixels: RMSE, mean relative error (REL) and the δ < 1.25
//! inlier ratio, the usual monocular-depth metrics restricted to one object.
//!
//! Buffers are row-major with one entry per pixel (as [`crate::geometry::raster`] produces them),
//! depths in metres. A pixel counts when it is in the object mask and both depths are valid
//! (finite, within the config's range); rendered depth is `+inf` where nothing was drawn, so those
//! pixels drop out and show in `coverage`.

use super::EvalError;

/// Which depths are valid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthMetricsConfig {
    /// Depths at or below this are missing readings (sensors write 0). Default 1 mm.
    pub min_depth_m: f64,
    /// Depths above this are ignored. Default: no limit.
    pub max_depth_m: f64,
}

impl Default for DepthMetricsConfig {
    fn default() -> Self {
        Self { min_depth_m: 1e-3, max_depth_m: f64::INFINITY }
    }
}

/// Depth metrics of one object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthMetrics {
    /// sqrt(mean((d̂ − d)²)), metres.
    pub rmse_m: f64,
    /// mean(|d̂ − d| / d).
    pub rel: f64,
    /// Fraction of pixels with max(d̂/d, d/d̂) < 1.25.
    pub delta125: f64,
    /// Pixels used (mask, both depths valid).
    pub pixels: usize,
    /// Mask pixels with a valid GT depth; `pixels / gt_pixels` is the prediction's coverage.
    pub gt_pixels: usize,
}

impl DepthMetrics {
    /// Fraction of the object's valid GT pixels the prediction covers (NaN without GT pixels).
    pub fn coverage(&self) -> f64 {
        self.pixels as f64 / self.gt_pixels as f64
    }
}

/// Depth metrics of a predicted depth map against GT over the object's mask. The metrics are NaN
/// when no pixel qualifies. Fails when the three buffers differ in length.
pub fn depth_metrics(
    predicted_depth_m: &[f32],
    gt_depth_m: &[f32],
    object_mask: &[bool],
    config: &DepthMetricsConfig,
) -> Result<DepthMetrics, EvalError> {
    if predicted_depth_m.len() != gt_depth_m.len() || object_mask.len() != gt_depth_m.len() {
        return Err(EvalError::InvalidInput(format!(
            "depth buffers differ in size: predicted {}, GT {}, mask {}",
            predicted_depth_m.len(),
            gt_depth_m.len(),
            object_mask.len()
        )));
    }
    let valid = |d: f64| d.is_finite() && d > config.min_depth_m && d <= config.max_depth_m;
    let (mut pixels, mut gt_pixels) = (0usize, 0usize);
    let (mut squared, mut relative, mut inliers) = (0.0f64, 0.0f64, 0usize);
    for ((&p, &g), &inside) in predicted_depth_m.iter().zip(gt_depth_m).zip(object_mask) {
        let (p, g) = (f64::from(p), f64::from(g));
        if !inside || !valid(g) {
            continue;
        }
        gt_pixels += 1;
        if !valid(p) {
            continue;
        }
        pixels += 1;
        let diff = p - g;
        squared += diff * diff;
        relative += diff.abs() / g;
        if (p / g).max(g / p) < 1.25 {
            inliers += 1;
        }
    }
    let n = pixels as f64;
    let (rmse_m, rel, delta125) =
        if pixels == 0 { (f64::NAN, f64::NAN, f64::NAN) } else { ((squared / n).sqrt(), relative / n, inliers as f64 / n) };
    Ok(DepthMetrics { rmse_m, rel, delta125, pixels, gt_pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values_over_the_mask() {
        // Four pixels: two in the mask with valid depths (errors +0.1 and −0.2 at 1 m and 2 m), one
        // in the mask without a prediction (inf), one outside the mask.
        let predicted = [1.1f32, 1.8, f32::INFINITY, 9.0];
        let gt = [1.0f32, 2.0, 1.5, 1.0];
        let mask = [true, true, true, false];
        let m = depth_metrics(&predicted, &gt, &mask, &DepthMetricsConfig::default()).unwrap();
        assert_eq!((m.pixels, m.gt_pixels), (2, 3));
        let (e1, e2) = (f64::from(1.1f32) - 1.0, f64::from(1.8f32) - 2.0);
        assert!((m.rmse_m - ((e1 * e1 + e2 * e2) / 2.0).sqrt()).abs() < 1e-12);
        assert!((m.rel - (e1.abs() / 1.0 + e2.abs() / 2.0) / 2.0).abs() < 1e-12);
        assert_eq!(m.delta125, 1.0);
        assert!((m.coverage() - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn outliers_and_empty_masks() {
        let m = depth_metrics(&[2.0, 1.0], &[1.0, 1.0], &[true, true], &DepthMetricsConfig::default()).unwrap();
        assert_eq!(m.delta125, 0.5);
        let empty = depth_metrics(&[1.0], &[1.0], &[false], &DepthMetricsConfig::default()).unwrap();
        assert!(empty.rmse_m.is_nan() && empty.pixels == 0);
        assert!(depth_metrics(&[1.0], &[1.0, 2.0], &[true], &DepthMetricsConfig::default()).is_err());
    }
}
