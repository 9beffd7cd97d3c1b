//! Similarity transforms between corresponding point sets: Umeyama's closed form, RANSAC around
//! it, and the 4×4 matrix form `[s·R | t; 0 0 0 1]` of the NOCS pose record.
//!
//! The pose stage fits `target ≈ s·R·source + t` between NOCS coordinates (source, object frame)
//! and back-projected rendered depth (target, camera frame); a fraction of the correspondences is
//! wrong (mask bleed, NOCS errors), hence RANSAC.
//!
//! # Degeneracy
//!
//! A similarity is determined by three or more points that are neither coincident nor collinear.
//! "Coincident" means a spread (RMS distance to the centroid) at floating-point rounding level of
//! the coordinates; "collinear" means the second principal variance is below
//! [`COLLINEAR_VARIANCE_RATIO`] times the first (a perpendicular spread under 10⁻⁶ of the
//! length), where no rotation about the line can be told apart.

use nalgebra::{Matrix3, Matrix4, Point3, Rotation3, SVD, Similarity3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use super::GeometryError;

/// Second principal variance over the first below which a point set counts as collinear.
pub const COLLINEAR_VARIANCE_RATIO: f64 = 1e-12;

/// Second singular value of the cross-covariance over the first below which the correspondences
/// do not determine a rotation. nalgebra's 3×3 SVD works on `MᵀM`, so singular values carry an
/// error of about √ε·σ₀ ≈ 1.5·10⁻⁸·σ₀: the tolerance must sit well above that.
const CROSS_COVARIANCE_RANK_RATIO: f64 = 1e-6;

/// Spread over coordinate magnitude below which points count as coincident (rounding level).
const COINCIDENT_RATIO: f64 = 1e-12;

/// Height over longest edge below which a RANSAC minimal sample is rejected as nearly collinear:
/// such a triangle fixes the rotation about its long edge only through noise.
const MIN_SAMPLE_ASPECT: f64 = 1e-3;

/// Iteration cap for nalgebra's SVD (its default of 0 means "until convergence", i.e. maybe never).
const SVD_MAX_ITERATIONS: usize = 10_000;

/// How often RANSAC's final model is refit on its re-collected inliers at most.
const MAX_REFITS: usize = 4;

/// Least-squares similarity `target ≈ s·R·source + t` (Umeyama 1991), returned as
/// `target_from_source`.
///
/// Reflection-safe: when the best orthogonal fit is a reflection (e.g. a mirrored point set), the
/// smallest singular direction is flipped, so `R` is always a proper rotation (det +1) — the
/// best-fitting rotation, with the scale reduced accordingly, as in Umeyama's paper.
///
/// Errors: fewer than 3 points, lengths differ, non-finite coordinates, coincident or collinear
/// source or target points, or correspondences that do not determine a rotation.
pub fn umeyama(source: &[Point3<f64>], target: &[Point3<f64>]) -> Result<Similarity3<f64>, GeometryError> {
    check_point_sets(source, target)?;
    fit(source.iter().copied().zip(target.iter().copied()), source.len())
}

/// RANSAC settings for [`ransac_similarity`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacConfig {
    /// Upper bound on minimal samples drawn (degenerate draws count too). Must be ≥ 1.
    pub max_iterations: usize,
    /// Inlier threshold as a fraction of the source points' diameter, which is taken as the
    /// diagonal of their axis-aligned bounding box (O(n); between the true diameter and √3 times
    /// it). Residuals are measured in source units, `|s·R·p + t − q| / s`, so the threshold does
    /// not depend on the scale of the target. Must be finite and > 0.
    pub inlier_threshold_rel: f64,
    /// Probability that at least one all-inlier sample was drawn, for adaptive stopping:
    /// stop after `ln(1 − confidence) / ln(1 − w³)` draws, `w` = best inlier ratio so far.
    /// Must be in (0, 1).
    pub confidence: f64,
    /// Fewest inliers a model needs to be accepted. Must be ≥ 3.
    pub min_inliers: usize,
}

impl Default for RansacConfig {
    /// 1000 draws at most (adaptive stopping ends far earlier unless most points are outliers:
    /// at 0.999 confidence and 20 % inliers it needs 860), a threshold of 5 % of the source
    /// diameter (NOCS's own alignment uses a tenth of a bounding-sphere diameter; half of that
    /// is a stricter start for the pose stage to tune), and at least 10 inliers, so that three
    /// points that happen to agree are never a pose.
    fn default() -> Self {
        Self { max_iterations: 1000, inlier_threshold_rel: 0.05, confidence: 0.999, min_inliers: 10 }
    }
}

/// What [`ransac_similarity`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct RansacResult {
    /// Umeyama refit on all inliers.
    pub target_from_source: Similarity3<f64>,
    /// Indices of the correspondences within the threshold of `target_from_source`, ascending.
    pub inliers: Vec<usize>,
    /// Minimal samples drawn, degenerate ones included.
    pub iterations: usize,
}

/// Robust similarity `target ≈ s·R·source + t`: RANSAC over minimal samples of 3 correspondences
/// (nearly collinear samples are skipped), adaptive stopping, then Umeyama refit on all inliers
/// with the inliers re-collected, repeated while that gains inliers (at most 4 times).
///
/// Draws from `rng` only, so a seeded RNG gives a reproducible result.
///
/// Errors: invalid `config`, input errors as for [`umeyama`], fewer points than
/// `config.min_inliers` ([`GeometryError::TooFewPoints`]), every sample degenerate
/// ([`GeometryError::DegeneratePoints`]), or no model with `min_inliers` inliers
/// ([`GeometryError::NoConsensus`]).
pub fn ransac_similarity<R: Rng + ?Sized>(
    source: &[Point3<f64>],
    target: &[Point3<f64>],
    config: &RansacConfig,
    rng: &mut R,
) -> Result<RansacResult, GeometryError> {
    check_config(config)?;
    check_point_sets(source, target)?;
    let n = source.len();
    if n < config.min_inliers {
        return Err(GeometryError::TooFewPoints { needed: config.min_inliers, got: n });
    }
    let diameter = bounding_box_diagonal(source);
    if diameter <= 0.0 {
        return Err(GeometryError::DegeneratePoints("all source points coincide".into()));
    }
    let threshold = config.inlier_threshold_rel * diameter;
    let magnitudes = Magnitudes::of(source, target);

    let mut best: Option<Score> = None;
    let mut budget = config.max_iterations;
    let mut iterations = 0;
    while iterations < budget {
        iterations += 1;
        let [i, j, k] = sample_three(n, rng);
        let (s, t) = ([source[i], source[j], source[k]], [target[i], target[j], target[k]]);
        if !well_shaped(&s) || !well_shaped(&t) {
            continue;
        }
        let Ok(model) = fit(s.into_iter().zip(t), 3) else { continue };
        let Some(score) = score(&model, source, target, threshold, &magnitudes, best.as_ref().map_or(0, |b| b.inliers)) else {
            continue;
        };
        if best.as_ref().is_none_or(|b| score.better_than(b)) {
            budget = adaptive_budget(score.inliers, n, config);
            best = Some(score);
        }
    }
    let Some(best) = best else {
        return Err(GeometryError::DegeneratePoints(format!(
            "all {iterations} minimal samples were (nearly) collinear"
        )));
    };
    // The refit may gain inliers, so `min_inliers` is judged after it. The sample itself fits
    // exactly, so there are at least 3 inliers to refit on.
    let mut inliers = collect_inliers(&best.model, source, target, threshold, &magnitudes);
    let mut accepted: Option<(Similarity3<f64>, Vec<usize>)> = None;
    for _ in 0..MAX_REFITS {
        let model = match fit(inliers.iter().map(|&i| (source[i], target[i])), inliers.len()) {
            Ok(model) => model,
            Err(e) if accepted.is_none() => return Err(e),
            Err(_) => break,
        };
        let refit_inliers = collect_inliers(&model, source, target, threshold, &magnitudes);
        if accepted.as_ref().is_some_and(|(_, a)| refit_inliers.len() <= a.len()) {
            break;
        }
        let converged = refit_inliers == inliers;
        inliers.clone_from(&refit_inliers);
        accepted = Some((model, refit_inliers));
        if converged {
            break;
        }
    }
    let Some((target_from_source, inliers)) = accepted else {
        return Err(GeometryError::NoConsensus { best: 0, needed: config.min_inliers });
    };
    if inliers.len() < config.min_inliers {
        return Err(GeometryError::NoConsensus { best: inliers.len(), needed: config.min_inliers });
    }
    Ok(RansacResult { target_from_source, inliers, iterations })
}

/// The NOCS pose-record matrix `[s·R | t; 0 0 0 1]` of a similarity.
pub fn similarity_to_matrix4(similarity: &Similarity3<f64>) -> Matrix4<f64> {
    similarity.to_homogeneous()
}

/// The similarity in a NOCS pose-record matrix `[s·R | t; 0 0 0 1]`: `s = cbrt(det(sR))` (as the
/// NOCS evaluation takes it), `R` = the nearest rotation to `sR / s` (polar decomposition via
/// SVD, so a slightly non-orthonormal matrix read from text is accepted and cleaned).
///
/// Errors: a non-finite entry, a last row other than `0 0 0 1` (within 10⁻⁹), or
/// `det(sR) ≤ 0` (singular, or a reflection, which no similarity with a rotation represents).
pub fn similarity_from_matrix4(matrix: &Matrix4<f64>) -> Result<Similarity3<f64>, GeometryError> {
    if !matrix.iter().all(|v| v.is_finite()) {
        return Err(GeometryError::InvalidTransform(format!("non-finite entry in {matrix}")));
    }
    let last_row = [matrix[(3, 0)], matrix[(3, 1)], matrix[(3, 2)], matrix[(3, 3)]];
    if last_row.iter().zip([0.0, 0.0, 0.0, 1.0]).any(|(v, want)| (v - want).abs() > 1e-9) {
        return Err(GeometryError::InvalidTransform(format!("last row is {last_row:?}, not [0, 0, 0, 1]")));
    }
    let scaled_rotation: Matrix3<f64> = matrix.fixed_view::<3, 3>(0, 0).into_owned();
    let det = scaled_rotation.determinant();
    if det <= 0.0 {
        return Err(GeometryError::InvalidTransform(format!("det(sR) = {det}: singular or a reflection")));
    }
    let scale = det.cbrt();
    let svd = SVD::try_new(scaled_rotation / scale, true, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or_else(|| GeometryError::InvalidTransform("SVD did not converge".into()))?;
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::InvalidTransform("SVD returned no singular vectors".into()));
    };
    let rotation = u * v_t;
    if rotation.determinant() <= 0.0 {
        return Err(GeometryError::InvalidTransform("polar factor is not a rotation".into()));
    }
    let translation = Vector3::new(matrix[(0, 3)], matrix[(1, 3)], matrix[(2, 3)]);
    Ok(Similarity3::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation)),
        scale,
    ))
}

fn check_point_sets(source: &[Point3<f64>], target: &[Point3<f64>]) -> Result<(), GeometryError> {
    if source.len() != target.len() {
        return Err(GeometryError::LengthMismatch { source_len: source.len(), target_len: target.len() });
    }
    if source.len() < 3 {
        return Err(GeometryError::TooFewPoints { needed: 3, got: source.len() });
    }
    for (name, points) in [("source", source), ("target", target)] {
        if let Some(i) = points.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
            return Err(GeometryError::NonFinite(format!("{name} point {i} is {}", points[i])));
        }
    }
    Ok(())
}

fn check_config(config: &RansacConfig) -> Result<(), GeometryError> {
    let problem = if config.max_iterations == 0 {
        Some("max_iterations must be at least 1".to_string())
    } else if !(config.inlier_threshold_rel.is_finite() && config.inlier_threshold_rel > 0.0) {
        Some(format!("inlier_threshold_rel must be finite and > 0, got {}", config.inlier_threshold_rel))
    } else if !(config.confidence > 0.0 && config.confidence < 1.0) {
        Some(format!("confidence must be in (0, 1), got {}", config.confidence))
    } else if config.min_inliers < 3 {
        Some(format!("min_inliers must be at least 3, got {}", config.min_inliers))
    } else {
        None
    };
    problem.map_or(Ok(()), |p| Err(GeometryError::InvalidConfig(format!("RANSAC: {p}"))))
}

/// Centroid, mean squared distance to it, and the largest absolute coordinate (for the
/// rounding-level test of coincidence).
struct Spread {
    centroid: Point3<f64>,
    variance: f64,
    magnitude: f64,
}

fn spread(points: impl Iterator<Item = Point3<f64>> + Clone, n: usize) -> Spread {
    let inv_n = 1.0 / n as f64;
    let centroid = Point3::from(points.clone().fold(Vector3::zeros(), |acc, p| acc + p.coords) * inv_n);
    let (sum_sq, magnitude) =
        points.fold((0.0, 0.0_f64), |(sq, mag), p| ((sq + (p - centroid).norm_squared()), mag.max(p.coords.amax())));
    Spread { centroid, variance: sum_sq * inv_n, magnitude }
}

fn check_spread(name: &str, spread: &Spread, covariance: &Matrix3<f64>) -> Result<(), GeometryError> {
    if spread.variance.sqrt() <= COINCIDENT_RATIO * spread.magnitude {
        return Err(GeometryError::DegeneratePoints(format!("{name} points coincide")));
    }
    // Symmetric eigenvalues are accurate to ε·λ₀ absolutely, unlike the MᵀM-based 3×3 SVD.
    let mut eigenvalues: Vec<f64> = covariance.symmetric_eigenvalues().iter().copied().collect();
    eigenvalues.sort_by(|a, b| b.total_cmp(a));
    // NaN (from an eigen solver failure) counts as degenerate too.
    if eigenvalues[1].is_nan() || eigenvalues[1] <= COLLINEAR_VARIANCE_RATIO * eigenvalues[0] {
        return Err(GeometryError::DegeneratePoints(format!("{name} points are collinear")));
    }
    Ok(())
}

/// Umeyama on `n` already checked (length, count, finiteness) correspondences.
fn fit(
    pairs: impl Iterator<Item = (Point3<f64>, Point3<f64>)> + Clone,
    n: usize,
) -> Result<Similarity3<f64>, GeometryError> {
    let source = spread(pairs.clone().map(|(p, _)| p), n);
    let target = spread(pairs.clone().map(|(_, q)| q), n);
    let inv_n = 1.0 / n as f64;
    let (mut cov_source, mut cov_target, mut cross) = (Matrix3::zeros(), Matrix3::zeros(), Matrix3::zeros());
    for (p, q) in pairs {
        let a = p - source.centroid;
        let b = q - target.centroid;
        cov_source += a * a.transpose();
        cov_target += b * b.transpose();
        cross += b * a.transpose();
    }
    check_spread("source", &source, &(cov_source * inv_n))?;
    check_spread("target", &target, &(cov_target * inv_n))?;
    cross *= inv_n;

    let svd = SVD::try_new(cross, true, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or_else(|| GeometryError::DegeneratePoints("SVD of the cross-covariance did not converge".into()))?;
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(GeometryError::DegeneratePoints("SVD returned no singular vectors".into()));
    };
    let d = svd.singular_values;
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
    if d[order[1]].is_nan() || d[order[1]] <= CROSS_COVARIANCE_RANK_RATIO * d[order[0]] {
        return Err(GeometryError::DegeneratePoints(
            "the correspondences do not determine a rotation (rank-deficient cross-covariance)".into(),
        ));
    }
    let mut signs = Vector3::new(1.0, 1.0, 1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        signs[order[2]] = -1.0;
    }
    let rotation = u * Matrix3::from_diagonal(&signs) * v_t;
    let scale = d.dot(&signs) / source.variance;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(GeometryError::DegeneratePoints(format!("estimated scale {scale} is not positive")));
    }
    let translation = target.centroid.coords - scale * rotation * source.centroid.coords;
    Ok(Similarity3::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation)),
        scale,
    ))
}

fn bounding_box_diagonal(points: &[Point3<f64>]) -> f64 {
    let (min, max) =
        points.iter().fold((Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| {
            (lo.inf(&p.coords), hi.sup(&p.coords))
        });
    (max - min).norm()
}

/// Three distinct indices, uniformly, in `0..n` (`n ≥ 3`).
fn sample_three<R: Rng + ?Sized>(n: usize, rng: &mut R) -> [usize; 3] {
    let a = rng.random_range(0..n);
    let mut b = rng.random_range(0..n - 1);
    if b >= a {
        b += 1;
    }
    let (lo, hi) = (a.min(b), a.max(b));
    let mut c = rng.random_range(0..n - 2);
    if c >= lo {
        c += 1;
    }
    if c >= hi {
        c += 1;
    }
    [a, b, c]
}

/// Whether a triangle's height over its longest edge is at least [`MIN_SAMPLE_ASPECT`].
fn well_shaped(p: &[Point3<f64>; 3]) -> bool {
    let edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    let longest_sq = edges.iter().map(|e| e.norm_squared()).fold(0.0, f64::max);
    // |e0 × e2| = longest · height
    let twice_area = edges[0].cross(&edges[2]).norm();
    longest_sq > 0.0 && twice_area > MIN_SAMPLE_ASPECT * longest_sq
}

struct Score {
    model: Similarity3<f64>,
    inliers: usize,
    /// Sum of squared inlier residuals: breaks ties between equal inlier counts.
    cost: f64,
}

impl Score {
    fn better_than(&self, other: &Score) -> bool {
        self.inliers > other.inliers || (self.inliers == other.inliers && self.cost < other.cost)
    }
}

/// Squared residual in source units: `|s·R·p + t − q|² / s²`.
fn residual_sq(model: &Similarity3<f64>, p: &Point3<f64>, q: &Point3<f64>) -> f64 {
    (model.transform_point(p) - q).norm_squared() / (model.scaling() * model.scaling())
}

/// The largest coordinate norms of the source and target points: they bound the rounding error
/// of a residual, for [`InlierTest`].
struct Magnitudes {
    source: f64,
    target: f64,
}

impl Magnitudes {
    fn of(source: &[Point3<f64>], target: &[Point3<f64>]) -> Self {
        let largest = |points: &[Point3<f64>]| points.iter().map(|p| p.coords.norm()).fold(0.0, f64::max);
        Self { source: largest(source), target: largest(target) }
    }
}

/// A cheap test that decides most correspondences without [`residual_sq`].
///
/// The residual is evaluated as `|M·p + t − q|²` with `M = s·R` as a 3×3 matrix (12 products, no
/// quaternion, no division), which differs from [`residual_sq`]'s quaternion rotation only by
/// rounding: far less than `10⁻¹²·(s·|p| + |t| + |q|)` (a few ε times those magnitudes). A point
/// whose cheap residual is farther than that bound from `s·threshold` is on the same side of the
/// threshold whichever way the exact residual is rounded; only the points within the bound get
/// the exact [`residual_sq`]. So inlier decisions and counts are those of [`residual_sq`] bit for
/// bit.
struct InlierTest<'a> {
    model: &'a Similarity3<f64>,
    m: Matrix3<f64>,
    t: Vector3<f64>,
    /// `(s·threshold + margin)²` and `(s·threshold − margin)²` (0 when the margin is larger), in
    /// target units squared.
    outside_sq: f64,
    inside_sq: f64,
    threshold_sq: f64,
}

/// Relative bound of the rounding difference between the two residual evaluations (ε ≈ 2.2e-16:
/// thousands of times the error of either).
const RESIDUAL_ROUNDING_BOUND: f64 = 1e-12;

impl<'a> InlierTest<'a> {
    fn new(model: &'a Similarity3<f64>, threshold: f64, magnitudes: &Magnitudes) -> Self {
        let s = model.scaling();
        let m = model.isometry.rotation.to_rotation_matrix().into_inner() * s;
        let t = model.isometry.translation.vector;
        let reach = s * threshold;
        let margin = RESIDUAL_ROUNDING_BOUND * (s * magnitudes.source + t.norm() + magnitudes.target + reach);
        let inside = (reach - margin).max(0.0);
        Self { model, m, t, outside_sq: (reach + margin) * (reach + margin), inside_sq: inside * inside, threshold_sq: threshold * threshold }
    }

    /// Whether `residual_sq(model, p, q) <= threshold²`. A NaN residual is never inside.
    #[inline]
    fn inside(&self, p: &Point3<f64>, q: &Point3<f64>) -> bool {
        let r = (self.m * p.coords + self.t - q.coords).norm_squared();
        if r < self.inside_sq {
            true
        } else if r > self.outside_sq {
            false
        } else {
            residual_sq(self.model, p, q) <= self.threshold_sq
        }
    }
}

/// The model's inliers and their cost, or `None` as soon as it cannot reach `to_beat` inliers.
///
/// A model with fewer inliers than the best so far changes nothing (neither the best nor the
/// adaptive budget), so counting stops once even all remaining points could not lift it to
/// `to_beat` (a tie must still be counted in full: the cost breaks it). Most minimal samples hold
/// an outlier and fall short early, so this skips most of RANSAC's residuals without changing
/// its result in any bit; [`InlierTest`] decides most of the rest without the exact residual,
/// which only the cost of a model that reaches `to_beat` needs (summed in index order, as ever).
fn score(
    model: &Similarity3<f64>,
    source: &[Point3<f64>],
    target: &[Point3<f64>],
    threshold: f64,
    magnitudes: &Magnitudes,
    to_beat: usize,
) -> Option<Score> {
    let test = InlierTest::new(model, threshold, magnitudes);
    let n = source.len();
    let mut inliers = 0;
    for (i, (p, q)) in source.iter().zip(target).enumerate() {
        if test.inside(p, q) {
            inliers += 1;
        } else if inliers + (n - i - 1) < to_beat {
            return None;
        }
    }
    let cost = source.iter().zip(target).filter(|(p, q)| test.inside(p, q)).fold(0.0, |c, (p, q)| c + residual_sq(model, p, q));
    Some(Score { model: *model, inliers, cost })
}

fn collect_inliers(
    model: &Similarity3<f64>,
    source: &[Point3<f64>],
    target: &[Point3<f64>],
    threshold: f64,
    magnitudes: &Magnitudes,
) -> Vec<usize> {
    let test = InlierTest::new(model, threshold, magnitudes);
    (0..source.len()).filter(|&i| test.inside(&source[i], &target[i])).collect()
}

/// Draws needed for `config.confidence` given `inliers` of `n`, capped at `max_iterations`.
fn adaptive_budget(inliers: usize, n: usize, config: &RansacConfig) -> usize {
    let all_inlier_sample = (inliers as f64 / n as f64).powi(3);
    if all_inlier_sample >= 1.0 {
        return 0;
    }
    let needed = (1.0 - config.confidence).ln() / (-all_inlier_sample).ln_1p();
    if needed.is_finite() && needed < config.max_iterations as f64 {
        needed.ceil() as usize
    } else {
        config.max_iterations
    }
}

#[cfg(test)]
mod tests;
