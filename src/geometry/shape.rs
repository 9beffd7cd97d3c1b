//! Shape metrics between a predicted and a ground-truth mesh: chamfer distance and normal
//! consistency on sampled surface points, with the definitions of Mesh R-CNN's evaluation
//! (`meshrcnn/utils/metrics.py`, `compare_meshes`), which the MSOS paper reports.
//!
//! Sample `P` (with normals `n_p`) from the prediction and `Q` (normals `n_q`) from the ground
//! truth, [`TriMesh::sample_surface`] with the same count for both; `nn_Q(p)` is the point of `Q`
//! nearest to `p`, and `n(nn_Q(p))` its normal.
//!
//! * **Chamfer** ("Chamfer-L2"): squared Euclidean distances, each direction averaged, the two
//!   added (not averaged):
//!   `chamfer = mean_{p∈P} |p − nn_Q(p)|² + mean_{q∈Q} |q − nn_P(q)|²`,
//!   as pytorch3d's `chamfer_distance` with its defaults. In squared mesh units (m² for metric
//!   meshes; the benchmark tables print it ×10³). No rescaling: Mesh R-CNN's ShapeNet protocol
//!   first scales the ground truth to a longest box edge of 10 — a caller that wants that
//!   scales both meshes first.
//! * **Normal consistency** (Mesh R-CNN's "AbsNormalConsistency", the column its tables call
//!   normal consistency): the mean absolute cosine between each sample's normal and the normal
//!   of its nearest neighbour in the other set, the two directions averaged:
//!   `NC = ½ · (mean_{p∈P} |cos(n_p, n(nn_Q(p)))| + mean_{q∈Q} |cos(n_q, n(nn_P(q)))|)`.
//!   1 for identical surfaces, independent of the orientation of the normals; in [0, 1].
//!
//! Both are estimates from a finite sample: two independent samplings of one surface of area
//! `A` with `N` points each have a chamfer of about `2·A / (π·N)` (the mean squared distance to
//! the nearest point of a uniform 2D Poisson process of density `N / A` is `A / (π·N)`), and the
//! bias adds to the distance between different surfaces too.

use nalgebra::Vector3;
use rand::Rng;

use super::knn::KdTree;
use super::mesh::SurfaceSamples;
use super::{GeometryError, TriMesh};

/// Settings for [`shape_metrics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeMetricsConfig {
    /// Points sampled on each mesh. 10 000, as Mesh R-CNN: the sampling bias of the chamfer
    /// (see the module docs) is then ~6·10⁻⁵·A, small against typical errors.
    pub samples: usize,
}

impl Default for ShapeMetricsConfig {
    fn default() -> Self {
        Self { samples: 10_000 }
    }
}

/// Chamfer distance (squared mesh units) and normal consistency (in [0, 1]); see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeMetrics {
    pub chamfer: f64,
    pub normal_consistency: f64,
}

/// Samples `config.samples` points on each mesh (prediction first, then ground truth, from the
/// same `rng`) and compares them with [`sample_metrics`].
///
/// Errors: `config.samples == 0`, or a mesh without surface area.
pub fn shape_metrics<R: Rng + ?Sized>(
    predicted: &TriMesh,
    ground_truth: &TriMesh,
    config: &ShapeMetricsConfig,
    rng: &mut R,
) -> Result<ShapeMetrics, GeometryError> {
    if config.samples == 0 {
        return Err(GeometryError::InvalidConfig("shape metrics need at least 1 sample".into()));
    }
    let predicted = predicted.sample_surface(config.samples, rng)?;
    let ground_truth = ground_truth.sample_surface(config.samples, rng)?;
    sample_metrics(&predicted, &ground_truth)
}

/// The metrics between two sets of already sampled points with normals (which need not be
/// unit: cosines are normalised; a zero normal has cosine 0 with everything).
///
/// Errors: an empty set, points and normals of different counts, or a non-finite point.
pub fn sample_metrics(
    predicted: &SurfaceSamples,
    ground_truth: &SurfaceSamples,
) -> Result<ShapeMetrics, GeometryError> {
    for (name, samples) in [("predicted", predicted), ("ground-truth", ground_truth)] {
        if samples.points.is_empty() {
            return Err(GeometryError::TooFewPoints { needed: 1, got: 0 });
        }
        if samples.points.len() != samples.normals.len() {
            return Err(GeometryError::InvalidConfig(format!(
                "{name} samples have {} points but {} normals",
                samples.points.len(),
                samples.normals.len()
            )));
        }
    }
    let predicted_tree = KdTree::new(&predicted.points)?;
    let ground_truth_tree = KdTree::new(&ground_truth.points)?;
    let (to_ground_truth, cos_to_ground_truth) = one_way(predicted, &predicted_tree, ground_truth, &ground_truth_tree);
    let (to_predicted, cos_to_predicted) = one_way(ground_truth, &ground_truth_tree, predicted, &predicted_tree);
    Ok(ShapeMetrics {
        chamfer: to_ground_truth + to_predicted,
        normal_consistency: 0.5 * (cos_to_ground_truth + cos_to_predicted),
    })
}

/// `(mean squared distance, mean |cos|)` from each sample of `from` to its nearest in `to`
/// (the trees are over their points). The sums run in `from`'s order, whatever order the
/// search visits the samples in.
fn one_way(from: &SurfaceSamples, from_tree: &KdTree, to: &SurfaceSamples, to_tree: &KdTree) -> (f64, f64) {
    let (mut distance_sum, mut cos_sum) = (0.0, 0.0);
    for (n, &(j, d)) in from.normals.iter().zip(to_tree.nearest_for_each(from_tree).unwrap_or_default().iter()) {
        distance_sum += d;
        cos_sum += abs_cos(n, &to.normals[j]);
    }
    let count = from.points.len() as f64;
    (distance_sum / count, cos_sum / count)
}

fn abs_cos(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let norms = a.norm() * b.norm();
    if norms > 0.0 { (a.dot(b) / norms).abs().min(1.0) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::knn::split_plane::SplitPlaneKdTree;
    use crate::geometry::mesh::fixtures::{cube, cuboid, uv_sphere};
    use nalgebra::Point3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::PI;

    fn rng() -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(2021)
    }

    #[test]
    fn a_mesh_against_itself() {
        // Chamfer = the sampling bias 2A/(πN) of two independent samplings (module docs); the
        // 2D Poisson value ignores the cube's edges, hence a ±25 % band.
        let mesh = cube(1.0);
        let config = ShapeMetricsConfig::default();
        let m = shape_metrics(&mesh, &mesh, &config, &mut rng()).unwrap();
        let bias = 2.0 * 6.0 / (PI * config.samples as f64);
        assert!((m.chamfer / bias - 1.0).abs() < 0.25, "chamfer {} vs bias {bias}", m.chamfer);
        // Only samples whose nearest neighbour lies across one of the 12 edges (length 12 in
        // all) see a perpendicular normal: those within about one sample spacing
        // √(A/N) ≈ 0.024 of an edge, on both sides, at most 2·12·0.024/6 ≈ 10 % of the area.
        assert!(m.normal_consistency > 0.9 && m.normal_consistency <= 1.0, "{}", m.normal_consistency);

        // A smooth closed surface is consistent almost everywhere.
        let sphere = uv_sphere(1.0, 48, 96);
        let m = shape_metrics(&sphere, &sphere, &config, &mut rng()).unwrap();
        assert!(m.normal_consistency > 0.99, "{}", m.normal_consistency);
        // Identical samples: zero distance, consistency 1 exactly.
        let samples = sphere.sample_surface(1000, &mut rng()).unwrap();
        let same = sample_metrics(&samples, &samples).unwrap();
        assert_eq!(same.chamfer, 0.0);
        assert!((same.normal_consistency - 1.0).abs() < 1e-15);
    }

    #[test]
    fn unit_cube_against_a_shifted_cube_matches_the_analytic_value() {
        // A = [0,1]³, B = A + d·x, d < ½. Mean over A's surface of the squared distance to
        // B's surface: the x = 0 face is at d from B; the x = 1 face lies inside B, at
        // min(d, distance to the face's border) from B's surface, whose square has mean
        // ∫₀ᵈ 2r(1 − 2r)² dr = d² − 8d³/3 + 2d⁴; the four side faces overlap B except for a
        // strip x < d at distance d − x, each ∫₀ᵈ (d − x)² dx = d³/3. Sum over area 6:
        // (2d² − 4d³/3 + 2d⁴)/6 per direction, the same from B by symmetry, so
        // chamfer = (2d² − 4d³/3 + 2d⁴)/3, plus the sampling bias 2A/(πN).
        let d: f64 = 0.1;
        let config = ShapeMetricsConfig { samples: 20_000 };
        let analytic = (2.0 * d * d - 4.0 * d.powi(3) / 3.0 + 2.0 * d.powi(4)) / 3.0;
        let bias = 2.0 * 6.0 / (PI * config.samples as f64);
        let a = cube(1.0);
        let b = cuboid(Point3::new(d, 0.0, 0.0), Point3::new(1.0 + d, 1.0, 1.0));
        let m = shape_metrics(&a, &b, &config, &mut rng()).unwrap();
        // The bias is ~3 % of the value here; allow half of it as the error of its estimate,
        // plus 2 % of the analytic value for the sampling noise of the means (measured: the
        // sum is off by 0.4 %).
        let tolerance = 0.5 * bias + 0.02 * analytic;
        assert!((m.chamfer - analytic - bias).abs() < tolerance, "{} vs {analytic} + {bias} ± {tolerance}", m.chamfer);

        // Twice the shift: the analytic value grows as ~d², the test must see it.
        let b2 = cuboid(Point3::new(2.0 * d, 0.0, 0.0), Point3::new(1.0 + 2.0 * d, 1.0, 1.0));
        let m2 = shape_metrics(&a, &b2, &config, &mut rng()).unwrap();
        let analytic2 = (2.0 * 4.0 * d * d - 4.0 * 8.0 * d.powi(3) / 3.0 + 2.0 * 16.0 * d.powi(4)) / 3.0;
        assert!((m2.chamfer - analytic2 - bias).abs() < 0.5 * bias + 0.02 * analytic2, "{} vs {analytic2}", m2.chamfer);
    }

    #[test]
    fn orthogonal_planes_have_zero_consistency_and_flipped_normals_full() {
        // Square in z = 0 vs square in x = 0: every nearest-neighbour pair is perpendicular.
        let floor = TriMesh::new(
            vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(1.0, 1.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        let wall = TriMesh::new(
            vec![
                Point3::new(-0.5, 0.0, 0.0),
                Point3::new(-0.5, 1.0, 0.0),
                Point3::new(-0.5, 1.0, 1.0),
                Point3::new(-0.5, 0.0, 1.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
        .unwrap();
        let m = shape_metrics(&floor, &wall, &ShapeMetricsConfig { samples: 2000 }, &mut rng()).unwrap();
        assert!(m.normal_consistency.abs() < 1e-12, "{}", m.normal_consistency);
        // Reversed triangles: same surface, opposite normals; |cos| makes that consistent.
        let (p, t) = floor.clone().into_parts();
        let flipped = TriMesh::new(p, t.iter().map(|&[a, b, c]| [a, c, b]).collect()).unwrap();
        let m = shape_metrics(&floor, &flipped, &ShapeMetricsConfig { samples: 2000 }, &mut rng()).unwrap();
        assert!((m.normal_consistency - 1.0).abs() < 1e-12);
    }

    /// `sample_metrics` with another nearest-neighbour search, summed in the same order.
    fn metrics_with(
        predicted: &SurfaceSamples,
        ground_truth: &SurfaceSamples,
        nearest: impl Fn(&SurfaceSamples, &Point3<f64>) -> (usize, f64),
    ) -> ShapeMetrics {
        let one_way = |from: &SurfaceSamples, to: &SurfaceSamples| {
            let (mut distance_sum, mut cos_sum) = (0.0, 0.0);
            for (p, n) in from.points.iter().zip(&from.normals) {
                let (j, d) = nearest(to, p);
                distance_sum += d;
                cos_sum += abs_cos(n, &to.normals[j]);
            }
            (distance_sum / from.points.len() as f64, cos_sum / from.points.len() as f64)
        };
        let (a, ca) = one_way(predicted, ground_truth);
        let (b, cb) = one_way(ground_truth, predicted);
        ShapeMetrics { chamfer: a + b, normal_consistency: 0.5 * (ca + cb) }
    }

    /// A seeded soup of `n` random triangles in a box of `size` about `center`.
    fn random_mesh(rng: &mut ChaCha8Rng, n: usize, center: Point3<f64>, size: f64) -> TriMesh {
        let positions: Vec<Point3<f64>> = (0..3 * n)
            .map(|_| center + Vector3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)) * size)
            .collect();
        TriMesh::new(positions, (0..n as u32).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect()).unwrap()
    }

    #[test]
    fn metrics_equal_brute_force_and_the_split_plane_tree_on_seeded_meshes() {
        // Random triangle soups and spheres, overlapping and apart (a misplaced prediction):
        // the k-d tree's metrics are those of a brute-force search and of the previous
        // split-plane tree, bit for bit (the same nearest points, summed in the same order).
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let sphere = uv_sphere(0.07, 24, 48);
        for (case, offset, samples) in [(0, 0.0, 3000), (1, 0.02, 2500), (2, 0.3, 2000), (3, 0.01, 10_000)] {
            let predicted = random_mesh(&mut rng, 400, Point3::new(0.0, 0.0, 0.6), 0.15);
            let ground_truth = if case == 3 {
                sphere.map_positions(|p| p + Vector3::new(offset, 0.0, 0.6)).unwrap()
            } else {
                random_mesh(&mut rng, 300, Point3::new(offset, 0.0, 0.6), 0.12)
            };
            let config = ShapeMetricsConfig { samples };
            let m = shape_metrics(&predicted, &ground_truth, &config, &mut ChaCha8Rng::seed_from_u64(case)).unwrap();
            let mut sampling = ChaCha8Rng::seed_from_u64(case);
            let p = predicted.sample_surface(samples, &mut sampling).unwrap();
            let g = ground_truth.sample_surface(samples, &mut sampling).unwrap();
            assert_eq!(sample_metrics(&p, &g).unwrap(), m);
            let split_plane = |to: &SurfaceSamples| SplitPlaneKdTree::new(&to.points).unwrap();
            let (p_tree, g_tree) = (split_plane(&p), split_plane(&g));
            let old = metrics_with(&p, &g, |to, q| if std::ptr::eq(to, &p) { p_tree.nearest(q) } else { g_tree.nearest(q) }.unwrap());
            assert_eq!(m, old, "case {case}: the previous tree's values");
            if samples <= 3000 {
                let brute = metrics_with(&p, &g, |to, q| {
                    to.points.iter().enumerate().map(|(i, x)| (i, (x - q).norm_squared())).fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b })
                });
                assert_eq!(m, brute, "case {case}: brute force");
            }
            assert!(m.chamfer > 0.0 && m.normal_consistency > 0.0 && m.normal_consistency < 1.0, "case {case}: {m:?}");
        }
    }

    #[test]
    fn errors_are_typed() {
        let mesh = cube(1.0);
        let empty = TriMesh::new(vec![], vec![]).unwrap();
        assert!(matches!(
            shape_metrics(&mesh, &mesh, &ShapeMetricsConfig { samples: 0 }, &mut rng()),
            Err(GeometryError::InvalidConfig(_))
        ));
        assert!(matches!(
            shape_metrics(&mesh, &empty, &ShapeMetricsConfig::default(), &mut rng()),
            Err(GeometryError::InvalidMesh(_))
        ));
        let samples = mesh.sample_surface(10, &mut rng()).unwrap();
        let mut odd = samples.clone();
        odd.normals.pop();
        assert!(matches!(sample_metrics(&samples, &odd), Err(GeometryError::InvalidConfig(_))));
        assert!(matches!(
            sample_metrics(&SurfaceSamples::default(), &samples),
            Err(GeometryError::TooFewPoints { .. })
        ));
    }
}
