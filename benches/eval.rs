//! Benchmark of the NOCS evaluation on a REAL275-sized synthetic result set: 2754 images,
//! 13,824 GT objects and about 14.5k predictions (the reference takes ~109 s on it, docs/architecture.md §6).
//!
//! The set is generated with a seeded RNG: 4–6 objects per image of all six classes, upright-ish
//! poses 0.5–1.5 m in front of the camera; ~90 % of the GT detected with realistic noise (≈1.5 cm,
//! ≈5°, ±5 % size), a few duplicate detections, and false positives at random poses with lower
//! scores. Times the whole evaluation (matching + APs) in each IoU mode, and parsing the JSON Lines.
//!
//! Run: `cargo bench --bench eval -- --warm-up-time 1 --measurement-time 5`; with
//! `MSOS_EVAL_BENCH_DUMP=FILE` the set is also written to FILE (JSON Lines).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use msos::dataset::Category;
use msos::eval::matching::match_class;
use msos::eval::record::{GroundTruth, ImageRecord, ObjectMetrics, Prediction, parse_records};
use msos::eval::{EvalConfig, evaluate};
use msos::geometry::boxes::{IouMode, ObjectBox};
use nalgebra::{Matrix4, Rotation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

const IMAGES: usize = 2754;
const GT_OBJECTS: usize = 13_824;

/// Typical metric diagonal (m) and normalised extents of each class.
fn class_shape(category: Category) -> (f64, Vector3<f64>) {
    let (s, e) = match category {
        Category::Bottle => (0.25, Vector3::new(0.30, 0.90, 0.30)),
        Category::Bowl => (0.20, Vector3::new(0.67, 0.30, 0.67)),
        Category::Camera => (0.18, Vector3::new(0.71, 0.52, 0.47)),
        Category::Can => (0.15, Vector3::new(0.48, 0.74, 0.48)),
        Category::Laptop => (0.40, Vector3::new(0.70, 0.49, 0.52)),
        Category::Mug => (0.16, Vector3::new(0.67, 0.55, 0.49)),
    };
    (s, e.normalize())
}

fn pose_matrix(scale: f64, rotation: &Rotation3<f64>, t: &Vector3<f64>) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(rotation.matrix() * scale));
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(t);
    m
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller; rand_distr is not a dependency.
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

fn random_axis(rng: &mut ChaCha8Rng) -> Unit<Vector3<f64>> {
    Unit::new_normalize(Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)))
}

/// A camera looking down at a table: the object's y axis roughly against the camera's y (down).
fn random_gt(rng: &mut ChaCha8Rng, category: Category) -> GroundTruth {
    let (diag, extents) = class_shape(category);
    let upright = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + rng.random_range(0.3..0.9));
    let spin = Rotation3::from_axis_angle(&Vector3::y_axis(), rng.random_range(0.0..std::f64::consts::TAU));
    let t = Vector3::new(rng.random_range(-0.35..0.35), rng.random_range(-0.25..0.25), rng.random_range(0.5..1.5));
    let scale = diag * rng.random_range(0.8..1.2);
    let extents = extents.map(|e| e * rng.random_range(0.9..1.1));
    GroundTruth {
        category,
        object_box: ObjectBox { camera_from_object: pose_matrix(scale, &(upright * spin), &t), extents },
        handle_visible: category != Category::Mug || rng.random_bool(0.8),
    }
}

fn noisy_prediction(rng: &mut ChaCha8Rng, gt: &GroundTruth, score: f64) -> Prediction {
    let m = &gt.object_box.camera_from_object;
    let linear = m.fixed_view::<3, 3>(0, 0).into_owned();
    let scale = linear.determinant().cbrt();
    let rotation = Rotation3::from_matrix(&(linear / scale));
    let turn = Rotation3::from_axis_angle(&random_axis(rng), (5.0 * gaussian(rng)).to_radians());
    let t = m.fixed_view::<3, 1>(0, 3).into_owned() + Vector3::new(gaussian(rng), gaussian(rng), 1.5 * gaussian(rng)) * 0.012;
    Prediction {
        category: gt.category,
        score,
        object_box: ObjectBox {
            camera_from_object: pose_matrix(scale * (1.0 + 0.05 * gaussian(rng)), &(turn * rotation), &t),
            extents: gt.object_box.extents.map(|e| e * (1.0 + 0.04 * gaussian(rng))),
        },
        metrics: ObjectMetrics::default(),
    }
}

/// The synthetic REAL275-sized set (scores unique, as the benchmark assumes).
fn synthetic_set(seed: u64) -> Vec<ImageRecord> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut gt_left = GT_OBJECTS;
    let mut records = Vec::with_capacity(IMAGES);
    for image in 0..IMAGES {
        let images_left = IMAGES - image;
        let n_gt = if images_left == 1 { gt_left } else { (gt_left / images_left + rng.random_range(0..3)).saturating_sub(1).min(gt_left) };
        gt_left -= n_gt;
        let ground_truth: Vec<GroundTruth> =
            (0..n_gt).map(|_| {
                let category = Category::ALL[rng.random_range(0..6)];
                random_gt(&mut rng, category)
            }).collect();
        let mut predictions = Vec::new();
        for gt in &ground_truth {
            if rng.random_bool(0.9) {
                let score = rng.random_range(0.5..1.0);
                predictions.push(noisy_prediction(&mut rng, gt, score));
            }
            if rng.random_bool(0.05) {
                let score = rng.random_range(0.2..0.6);
                predictions.push(noisy_prediction(&mut rng, gt, score));
            }
        }
        for _ in 0..usize::from(rng.random_bool(0.5)) {
            let category = Category::ALL[rng.random_range(0..6)];
            let fake = random_gt(&mut rng, category);
            let score = rng.random_range(0.05..0.7);
            predictions.push(noisy_prediction(&mut rng, &fake, score));
        }
        // Unique scores: a tiny per-prediction offset.
        for (k, p) in predictions.iter_mut().enumerate() {
            p.score += (image * 16 + k) as f64 * 1e-9;
        }
        records.push(ImageRecord { image_id: format!("scene_{}/{:04}", image / 500 + 1, image % 500), ground_truth, predictions });
    }
    records
}

/// User + system CPU seconds of this process (all threads), from /proc (Linux; USER_HZ = 100).
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn bench(c: &mut Criterion) {
    let records = synthetic_set(275);
    let n_gt: usize = records.iter().map(|r| r.ground_truth.len()).sum();
    let n_pred: usize = records.iter().map(|r| r.predictions.len()).sum();
    eprintln!("synthetic set: {} images, {n_gt} GT, {n_pred} predictions, {} rayon threads", records.len(), rayon::current_num_threads());
    let text: String = records.iter().map(|r| r.to_json_line().unwrap_or_default() + "\n").collect();
    // MSOS_EVAL_BENCH_DUMP=FILE writes the set, e.g. to try `msos eval FILE --plots DIR` on it.
    if let Some(path) = std::env::var_os("MSOS_EVAL_BENCH_DUMP") {
        match std::fs::write(&path, &text) {
            Ok(()) => eprintln!("wrote the synthetic set to {}", Path::new(&path).display()),
            Err(e) => eprintln!("cannot write {}: {e}", Path::new(&path).display()),
        }
    }
    let mut group = c.benchmark_group("eval_real275_size");
    group.sample_size(10);
    for mode in IouMode::ALL {
        let config = EvalConfig::with_mode(mode);
        if let Ok(result) = evaluate(&records, &config) {
            eprintln!("{mode}: mAP 3D50 {:.1} %, 10°5cm {:.1} %", 100.0 * result.iou_aps[6][50], 100.0 * result.pose_ap(6, 10, 10));
        }
        // CPU time of all threads per evaluation: unlike wall time, it does not suffer when other
        // processes share the machine.
        if let Some(start) = process_cpu_seconds() {
            let runs = 10;
            for _ in 0..runs {
                black_box(evaluate(&records, &config).ok());
            }
            if let Some(end) = process_cpu_seconds() {
                eprintln!("{mode}: {:.0} ms CPU (all threads) per evaluation", 1000.0 * (end - start) / runs as f64);
            }
        }
        group.bench_function(format!("evaluate_{mode}"), |b| b.iter(|| evaluate(black_box(&records), &config)));
    }
    // The per-image stage alone (IoU matrices, IoU and pose matching), to split the cost.
    let config = EvalConfig::with_mode(IouMode::Legacy);
    group.bench_function("match_only_legacy", |b| {
        b.iter(|| {
            records
                .par_iter()
                .map(|r| Category::ALL.iter().filter_map(|&c| match_class(r, c, &config)).count())
                .sum::<usize>()
        })
    });
    group.bench_function(format!("parse_jsonl_{}MB", text.len() / 1_000_000), |b| {
        b.iter(|| parse_records(black_box(&text), Path::new("bench.jsonl")))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
