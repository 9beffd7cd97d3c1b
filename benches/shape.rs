//! Shape-metric speed on the batch's workload: two object-sized meshes of ~4k triangles,
//! 10,000 samples on each (`ShapeMetricsConfig::default()`), as `msos batch` compares every
//! matched prediction with its ground truth.
//!
//! The prediction is an ellipsoid (UV sphere, 3,968 triangles, 8 × 6 × 7 cm semi-axes), the
//! ground truth a sphere of 7 cm (4,900 triangles), its centre 1 cm off (a good prediction) or
//! 6 cm off (a misplaced one). For each: the nearest-neighbour part of the chamfer (both trees
//! built, both directions queried) with the previous split-plane tree
//! ([`msos::geometry::knn::split_plane`]) and with today's tree, and the whole `shape_metrics`
//! (sampling included). The two searches' metrics are checked equal before timing and printed.
//!
//! Run: `cargo bench --bench shape -- --warm-up-time 1 --measurement-time 5`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use msos::geometry::knn::KdTree;
use msos::geometry::knn::split_plane::SplitPlaneKdTree;
use msos::geometry::mesh::uv_sphere;
use msos::geometry::shape::{ShapeMetrics, ShapeMetricsConfig, sample_metrics, shape_metrics};
use msos::geometry::{SurfaceSamples, TriMesh};
use nalgebra::{Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn abs_cos(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let norms = a.norm() * b.norm();
    if norms > 0.0 { (a.dot(b) / norms).abs().min(1.0) } else { 0.0 }
}

/// `sample_metrics` as it was, on the split-plane tree, one query at a time.
fn split_plane_metrics(predicted: &SurfaceSamples, ground_truth: &SurfaceSamples) -> ShapeMetrics {
    let one_way = |from: &SurfaceSamples, to: &SurfaceSamples, tree: &SplitPlaneKdTree| {
        let (mut distance_sum, mut cos_sum) = (0.0, 0.0);
        for (p, n) in from.points.iter().zip(&from.normals) {
            let (j, d) = tree.nearest(p).unwrap();
            distance_sum += d;
            cos_sum += abs_cos(n, &to.normals[j]);
        }
        (distance_sum / from.points.len() as f64, cos_sum / from.points.len() as f64)
    };
    let predicted_tree = SplitPlaneKdTree::new(&predicted.points).unwrap();
    let ground_truth_tree = SplitPlaneKdTree::new(&ground_truth.points).unwrap();
    let (a, ca) = one_way(predicted, ground_truth, &ground_truth_tree);
    let (b, cb) = one_way(ground_truth, predicted, &predicted_tree);
    ShapeMetrics { chamfer: a + b, normal_consistency: 0.5 * (ca + cb) }
}

/// Both directions' nearest neighbours with today's tree (what `sample_metrics` searches).
fn kd_tree_search(predicted: &SurfaceSamples, ground_truth: &SurfaceSamples) -> f64 {
    let predicted_tree = KdTree::new(&predicted.points).unwrap();
    let ground_truth_tree = KdTree::new(&ground_truth.points).unwrap();
    let a = ground_truth_tree.nearest_for_each(&predicted_tree).unwrap();
    let b = predicted_tree.nearest_for_each(&ground_truth_tree).unwrap();
    a.iter().chain(&b).map(|&(_, d)| d).sum()
}

/// The same with the split-plane tree.
fn split_plane_search(predicted: &SurfaceSamples, ground_truth: &SurfaceSamples) -> f64 {
    let predicted_tree = SplitPlaneKdTree::new(&predicted.points).unwrap();
    let ground_truth_tree = SplitPlaneKdTree::new(&ground_truth.points).unwrap();
    let a = predicted.points.iter().map(|p| ground_truth_tree.nearest(p).unwrap().1);
    let b = ground_truth.points.iter().map(|q| predicted_tree.nearest(q).unwrap().1);
    a.chain(b).sum()
}

fn meshes(offset_m: f64) -> (TriMesh, TriMesh) {
    let unit = uv_sphere(Point3::origin(), 1.0, 32, 64).unwrap();
    let predicted = unit.map_positions(|p| Point3::new(0.08 * p.x, 0.06 * p.y, 0.07 * p.z + 0.6)).unwrap();
    let ground_truth = uv_sphere(Point3::new(offset_m, 0.0, 0.6), 0.07, 36, 70).unwrap();
    (predicted, ground_truth)
}

fn bench(c: &mut Criterion) {
    let config = ShapeMetricsConfig::default();
    for (name, offset_m) in [("1cm", 0.01), ("6cm", 0.06)] {
        let (predicted, ground_truth) = meshes(offset_m);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let p = predicted.sample_surface(config.samples, &mut rng).unwrap();
        let g = ground_truth.sample_surface(config.samples, &mut rng).unwrap();
        let new = sample_metrics(&p, &g).unwrap();
        let old = split_plane_metrics(&p, &g);
        assert_eq!(new, old, "the two searches give the same metrics");
        println!(
            "{name} off: {} + {} triangles, {} samples each: chamfer {:.6e} m², normal consistency {:.6} (both trees)",
            predicted.triangles().len(),
            ground_truth.triangles().len(),
            config.samples,
            new.chamfer,
            new.normal_consistency
        );
        let mut group = c.benchmark_group(format!("shape_{name}"));
        group.sample_size(20);
        group.bench_function("search_split_plane_tree", |b| b.iter(|| split_plane_search(black_box(&p), black_box(&g))));
        group.bench_function("search_kd_tree", |b| b.iter(|| kd_tree_search(black_box(&p), black_box(&g))));
        group.bench_function("sample_metrics_split_plane_tree", |b| b.iter(|| split_plane_metrics(black_box(&p), black_box(&g))));
        group.bench_function("sample_metrics", |b| b.iter(|| sample_metrics(black_box(&p), black_box(&g)).unwrap()));
        group.bench_function("shape_metrics", |b| {
            b.iter(|| shape_metrics(black_box(&predicted), black_box(&ground_truth), &config, &mut ChaCha8Rng::seed_from_u64(7)).unwrap())
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
