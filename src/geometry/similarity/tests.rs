//! Unit tests of [`super`]: seeded random similarities with known answers.

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn random_unit_vector(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// Uniform rotation (normalised uniform sample of the 4-ball), scale in [0.05, 2],
/// translation in [-1, 1]³.
fn random_similarity(rng: &mut ChaCha8Rng) -> Similarity3<f64> {
    let q = loop {
        let q = nalgebra::Quaternion::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if q.norm() > 0.1 && q.norm() <= 1.0 {
            break UnitQuaternion::from_quaternion(q);
        }
    };
    let t = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
    Similarity3::from_parts(Translation3::from(t), q, rng.random_range(0.05..2.0))
}

fn random_points(n: usize, rng: &mut ChaCha8Rng) -> Vec<Point3<f64>> {
    (0..n)
        .map(|_| Point3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)))
        .collect()
}

/// Rotation angle of `a⁻¹·b`, via atan2 (acos loses precision near 0, where we measure).
fn rotation_angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.imag().norm().atan2(d.scalar().abs())
}

/// (rotation angle error [rad], relative scale error, translation error relative to the
/// size of the mapped point set, s·diameter + |t|).
fn errors(estimate: &Similarity3<f64>, truth: &Similarity3<f64>, diameter: f64) -> (f64, f64, f64) {
    let angle = rotation_angle_between(&estimate.isometry.rotation, &truth.isometry.rotation);
    let scale = (estimate.scaling() - truth.scaling()).abs() / truth.scaling();
    let dt = (estimate.isometry.translation.vector - truth.isometry.translation.vector).norm();
    let t = dt / (truth.scaling() * diameter + truth.isometry.translation.vector.norm());
    (angle, scale, t)
}

#[test]
fn umeyama_is_exact_on_noise_free_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for case in 0..50 {
        let truth = random_similarity(&mut rng);
        let source = random_points(3 + case, &mut rng);
        let target: Vec<_> = source.iter().map(|p| truth.transform_point(p)).collect();
        let estimate = umeyama(&source, &target).unwrap();
        let (angle, scale, t) = errors(&estimate, &truth, bounding_box_diagonal(&source));
        assert!(angle < 1e-10 && scale < 1e-12 && t < 1e-12, "case {case}: {angle:e} {scale:e} {t:e}");
    }
}

#[test]
fn mirrored_points_give_a_proper_rotation_with_the_known_fit() {
    // Source: ±a·x, ±b·y, ±c·z; target: the same mirrored in z. The cross-covariance is
    // diag(a², b², −c²)/3, so the best proper rotation flips the smallest axis: R = I,
    // s = (a² + b² − c²) / (a² + b² + c²), t = 0.
    let (a, b, c) = (3.0, 2.0, 1.0);
    let source: Vec<Point3<f64>> = [a, -a]
        .iter()
        .map(|&x| Point3::new(x, 0.0, 0.0))
        .chain([b, -b].iter().map(|&y| Point3::new(0.0, y, 0.0)))
        .chain([c, -c].iter().map(|&z| Point3::new(0.0, 0.0, z)))
        .collect();
    let target: Vec<_> = source.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect();
    let fit = umeyama(&source, &target).unwrap();
    let r = fit.isometry.rotation.to_rotation_matrix().into_inner();
    assert!((r.determinant() - 1.0).abs() < 1e-12);
    assert!((r - Matrix3::identity()).norm() < 1e-12, "{r}");
    let want = (a * a + b * b - c * c) / (a * a + b * b + c * c);
    assert!((fit.scaling() - want).abs() < 1e-12, "{} vs {want}", fit.scaling());
    assert!(fit.isometry.translation.vector.norm() < 1e-12);

    // Random clouds mirrored through a random plane: still det R = +1.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..20 {
        let source = random_points(40, &mut rng);
        let normal = random_unit_vector(&mut rng);
        let mirror = Matrix3::identity() - 2.0 * normal * normal.transpose();
        let target: Vec<_> = source.iter().map(|p| Point3::from(mirror * p.coords)).collect();
        let fit = umeyama(&source, &target).unwrap();
        let det = fit.isometry.rotation.to_rotation_matrix().into_inner().determinant();
        assert!((det - 1.0).abs() < 1e-12 && fit.scaling() > 0.0 && fit.scaling() < 1.0);
    }
}

#[test]
fn degenerate_inputs_are_typed_errors() {
    let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
    let tri = vec![p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0)];
    assert!(umeyama(&tri, &tri).is_ok());
    assert_eq!(umeyama(&tri[..2], &tri[..2]), Err(GeometryError::TooFewPoints { needed: 3, got: 2 }));
    assert_eq!(umeyama(&tri, &tri[..2]), Err(GeometryError::LengthMismatch { source_len: 3, target_len: 2 }));
    let line = vec![p(0.0, 0.0, 0.0), p(1.0, 1.0, 1.0), p(2.0, 2.0, 2.0), p(-3.0, -3.0, -3.0)];
    let spread = vec![p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0), p(0.0, 0.0, 1.0)];
    assert!(
        matches!(umeyama(&line, &spread), Err(GeometryError::DegeneratePoints(m)) if m.contains("source points are collinear"))
    );
    assert!(
        matches!(umeyama(&spread, &line), Err(GeometryError::DegeneratePoints(m)) if m.contains("target points are collinear"))
    );
    let same = vec![p(0.3, 0.2, 0.1); 4];
    assert!(matches!(umeyama(&same, &spread), Err(GeometryError::DegeneratePoints(m)) if m.contains("coincide")));
    assert!(matches!(umeyama(&spread, &same), Err(GeometryError::DegeneratePoints(m)) if m.contains("coincide")));
    let mut nan = spread.clone();
    nan[2].y = f64::NAN;
    assert!(matches!(umeyama(&nan, &spread), Err(GeometryError::NonFinite(m)) if m.contains("source point 2")));
    let mut inf = spread.clone();
    inf[1].z = f64::INFINITY;
    assert!(matches!(umeyama(&spread, &inf), Err(GeometryError::NonFinite(m)) if m.contains("target point 1")));
}

#[test]
fn ransac_recovers_similarity_with_30_percent_outliers() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let config = RansacConfig { inlier_threshold_rel: 0.01, ..RansacConfig::default() };
    for case in 0..30 {
        let truth = random_similarity(&mut rng);
        let n = 60 + 10 * case;
        let source = random_points(n, &mut rng);
        let diameter = bounding_box_diagonal(&source);
        let mut target: Vec<_> = source.iter().map(|p| truth.transform_point(p)).collect();
        // Every third-ish point is displaced by 0.2..1 diameters (in target units): 30 % outliers,
        // each far outside the threshold, so the inlier set is known exactly.
        let outliers = rand::seq::index::sample(&mut rng, n, n * 3 / 10).into_vec();
        for &i in &outliers {
            let length = rng.random_range(0.2..1.0) * diameter * truth.scaling();
            target[i] += random_unit_vector(&mut rng) * length;
        }
        let result = ransac_similarity(&source, &target, &config, &mut rng).unwrap();
        let (angle, scale, t) = errors(&result.target_from_source, &truth, diameter);
        assert!(angle < 1e-9 && scale < 1e-9 && t < 1e-9, "case {case}: {angle:e} {scale:e} {t:e}");
        let want: Vec<usize> = (0..n).filter(|i| !outliers.contains(i)).collect();
        assert_eq!(result.inliers, want, "case {case}");
        // 70 % inliers at 0.999 confidence: ln(0.001) / ln(1 − 0.343) ≈ 17 draws suffice.
        assert!(result.iterations <= 40, "case {case}: {} iterations", result.iterations);
    }
}

#[test]
fn scoring_stops_early_only_for_models_that_cannot_win() {
    // RANSAC keeps a model only when it has more inliers than the best (or as many at a lower
    // cost): a score cut short must be one that could not reach `to_beat`, and a finished score
    // must be bit-identical to the full one, so that the result does not change.
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let truth = random_similarity(&mut rng);
    let source = random_points(300, &mut rng);
    let target: Vec<_> = source
        .iter()
        .map(|p| truth.transform_point(p) + random_unit_vector(&mut rng) * rng.random_range(0.0..0.3) * truth.scaling())
        .collect();
    let threshold = 0.05 * bounding_box_diagonal(&source);
    let magnitudes = Magnitudes::of(&source, &target);
    let mut cut_short = 0;
    for case in 0..40 {
        let model = if case % 4 == 0 { truth } else { random_similarity(&mut rng) };
        let full = score(&model, &source, &target, threshold, &magnitudes, 0).unwrap();
        for to_beat in [0, 1, full.inliers / 2, full.inliers, full.inliers + 1, full.inliers + 50, source.len()] {
            match score(&model, &source, &target, threshold, &magnitudes, to_beat) {
                Some(s) => assert!(s.inliers == full.inliers && s.cost.to_bits() == full.cost.to_bits(), "case {case}, to_beat {to_beat}"),
                None => {
                    assert!(full.inliers < to_beat, "case {case}: cut short at to_beat {to_beat} with {} inliers", full.inliers);
                    cut_short += 1;
                }
            }
        }
    }
    assert!(cut_short > 0, "the early stop was never taken");
}

#[test]
fn the_outlier_test_changes_no_inlier_decision_even_at_the_threshold() {
    // Targets placed at the threshold itself (relative offsets down to 1e-15, either side), far
    // from the origin and at small and large scales: the scores and inlier lists must be those of
    // the exact residual at every point, bit for bit.
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut boundary_points = 0;
    for case in 0..60 {
        let mut model = random_similarity(&mut rng);
        model.set_scaling([1e-3, 1.0, 1e3][case % 3]);
        let shift = Vector3::repeat([0.0, 10.0, -1e4][case % 3]);
        let source: Vec<_> = random_points(400, &mut rng).into_iter().map(|p| p + shift).collect();
        let threshold = 0.05 * bounding_box_diagonal(&source);
        let target: Vec<_> = source
            .iter()
            .map(|p| {
                let relative = [0.0, 1e-15, -1e-15, 1e-13, -1e-13, 1e-9, 0.5, 2.0][rng.random_range(0..8)];
                let distance = threshold * model.scaling() * (1.0 + relative);
                model.transform_point(p) + random_unit_vector(&mut rng) * distance
            })
            .collect();
        let magnitudes = Magnitudes::of(&source, &target);
        let threshold_sq = threshold * threshold;
        let exact: Vec<f64> = source.iter().zip(&target).map(|(p, q)| residual_sq(&model, p, q)).collect();
        let want: Vec<usize> = (0..source.len()).filter(|&i| exact[i] <= threshold_sq).collect();
        boundary_points += exact.iter().filter(|&&r| (r / threshold_sq - 1.0).abs() < 1e-12).count();
        let want_cost = want.iter().fold(0.0, |c, &i| c + exact[i]);
        assert_eq!(collect_inliers(&model, &source, &target, threshold, &magnitudes), want, "case {case}");
        let got = score(&model, &source, &target, threshold, &magnitudes, 0).unwrap();
        assert_eq!((got.inliers, got.cost.to_bits()), (want.len(), want_cost.to_bits()), "case {case}");
    }
    assert!(boundary_points > 1000, "only {boundary_points} points at the threshold");
}

#[test]
fn ransac_is_reproducible_with_a_seed() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let truth = random_similarity(&mut rng);
    let source = random_points(200, &mut rng);
    let target: Vec<_> =
        source.iter().map(|p| truth.transform_point(p) + random_unit_vector(&mut rng) * 1e-3).collect();
    let run =
        |seed| ransac_similarity(&source, &target, &RansacConfig::default(), &mut ChaCha8Rng::seed_from_u64(seed));
    assert_eq!(run(9).unwrap(), run(9).unwrap());
}

#[test]
fn ransac_errors_are_typed() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let config = RansacConfig::default();
    let few = random_points(5, &mut rng);
    assert_eq!(
        ransac_similarity(&few, &few, &config, &mut rng),
        Err(GeometryError::TooFewPoints { needed: 10, got: 5 })
    );
    // Unrelated point clouds: no model explains min_inliers of them.
    let source = random_points(100, &mut rng);
    let target = random_points(100, &mut rng);
    let strict = RansacConfig { inlier_threshold_rel: 0.001, min_inliers: 20, ..config };
    assert!(matches!(
        ransac_similarity(&source, &target, &strict, &mut rng),
        Err(GeometryError::NoConsensus { needed: 20, .. })
    ));
    let line: Vec<_> = (0..20).map(|i| Point3::new(i as f64, 2.0 * i as f64, 0.5)).collect();
    assert!(matches!(ransac_similarity(&line, &line, &config, &mut rng), Err(GeometryError::DegeneratePoints(_))));
    for bad in [
        RansacConfig { max_iterations: 0, ..config },
        RansacConfig { inlier_threshold_rel: 0.0, ..config },
        RansacConfig { inlier_threshold_rel: f64::NAN, ..config },
        RansacConfig { confidence: 1.0, ..config },
        RansacConfig { min_inliers: 2, ..config },
    ] {
        assert!(matches!(ransac_similarity(&source, &source, &bad, &mut rng), Err(GeometryError::InvalidConfig(_))));
    }
}

#[test]
fn sample_three_is_distinct_and_covers_all_indices() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut seen = [0usize; 5];
    for _ in 0..3000 {
        let [a, b, c] = sample_three(5, &mut rng);
        assert!(a != b && b != c && a != c);
        for i in [a, b, c] {
            seen[i] += 1;
        }
    }
    // Each index is in a sample with probability 3/5: 1800 expected, σ ≈ 27.
    assert!(seen.iter().all(|&s| (1650..1950).contains(&s)), "{seen:?}");
}

#[test]
fn matrix4_round_trip_and_orthonormalisation() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let truth = random_similarity(&mut rng);
        let m = similarity_to_matrix4(&truth);
        let s = truth.scaling();
        let r = truth.isometry.rotation.to_rotation_matrix().into_inner();
        assert!((m.fixed_view::<3, 3>(0, 0) - s * r).norm() < 1e-12);
        assert_eq!(m.row(3), nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0));
        let back = similarity_from_matrix4(&m).unwrap();
        let (angle, scale, t) = errors(&back, &truth, 1.0);
        assert!(angle < 1e-12 && scale < 1e-12 && t < 1e-12);

        // A matrix printed with 6 digits is no longer exactly s·R: still accepted, cleaned.
        let rounded = m.map(|v| (v * 1e6).round() / 1e6);
        let cleaned = similarity_from_matrix4(&rounded).unwrap();
        let cr = cleaned.isometry.rotation.to_rotation_matrix().into_inner();
        assert!((cr * cr.transpose() - Matrix3::identity()).norm() < 1e-12);
        assert!(rotation_angle_between(&cleaned.isometry.rotation, &truth.isometry.rotation) < 1e-4);
    }
}

#[test]
fn matrix4_rejects_non_similarities() {
    let good = similarity_to_matrix4(&Similarity3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.0, 0.5, 0.0), 0.25));
    assert!(similarity_from_matrix4(&good).is_ok());
    let mut reflection = good;
    reflection.set_column(0, &(-good.column(0)));
    let mut singular = good;
    singular.set_column(2, &Vector3::zeros().push(0.0));
    let mut nan = good;
    nan[(1, 3)] = f64::NAN;
    let mut projective = good;
    projective[(3, 0)] = 0.1;
    let mut not_one = good;
    not_one[(3, 3)] = 2.0;
    for (name, m) in
        [("reflection", reflection), ("singular", singular), ("nan", nan), ("projective", projective), ("w", not_one)]
    {
        assert!(matches!(similarity_from_matrix4(&m), Err(GeometryError::InvalidTransform(_))), "{name}");
    }
}
