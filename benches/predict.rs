//! Speed of `msos predict`'s pipeline (issue 6 item 8: ≤ 150 ms warm for a 640×480 image with 5
//! objects on 2 cores), on the shipped example scene: 640×480, six objects (bottle, laptop,
//! camera, can, mug, bowl), the CAMERA25 intrinsics, GT masks from `examples/scene/`.
//!
//! ONNX Runtime and the shipped models are loaded once; every timed call is warm (the first runs
//! of a session, which allocate its arenas, are done before timing). Timed:
//!
//! * `predict/rgb_gt_detections` — [`predict_image`] with the file's detections, RGB only;
//! * `predict/rgb_od_gt_detections` — the same with the sparse depth (the README's command);
//! * `predict/detector` — the shipped detector alone (segmenter + instance post-processing);
//! * `predict/detector_and_rgb` — detector, then [`predict_image`] on its detections.
//!
//! Before the criterion groups a per-stage summary is printed: medians (and the 10th–90th
//! percentile spread) over `MSOS_PREDICT_BENCH_RUNS` runs (default 50; 3 under `cargo test`),
//! of the pipeline's own [`ImageTimings`] and per-object timings. Object stages are summed over the
//! objects (per-object elapsed times: the objects run in parallel, so the sums can exceed
//! "objects (wall)", the stage's elapsed time). The mesh refinement runs, as in `msos predict`,
//! when `refine.onnx` exists, unless `MSOS_PREDICT_BENCH_REFINE=off`. Models are found as
//! `msos predict` finds them (`$MSOS_MODELS`, `./models`, the checkout's `models/`).
//!
//! Run: `cargo bench --bench predict` (the summary alone: add `-- --summary-only`). Without an
//! ONNX Runtime library (see `scripts/setup.sh`) the bench prints why and skips.
//! The process-level time of the release binary (start-up, model loading, reading and writing
//! files included) is `scripts/bench_predict.sh`.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode};
use image::RgbImage;
use msos::dataset::Category;
use msos::geometry::Intrinsics;
use msos::io::sparse_depth::SparseDepthPoint;
use msos::io::intrinsics::read_intrinsics_json;
use msos::io::photo::read_photo;
use msos::pipeline::crop::PixelBox;
use msos::pipeline::detector::{Detection, DetectorConfig};
use msos::pipeline::models::default_models_dir;
use msos::pipeline::models::detector::DetectorModel;
use msos::pipeline::predict::rgbod::{assign_depth_points, DepthPoint};
use msos::pipeline::predict::{predict_image, ImagePrediction, ImageTimings, PredictConfig, PredictModes, ShippedNetworks};
use msos::pipeline::runtime::{Runtime, RuntimeConfig};

/// Everything loaded once.
struct Setup {
    networks: ShippedNetworks,
    detector: DetectorModel,
    rgb: RgbImage,
    intrinsics: Intrinsics,
    detections: Vec<Detection>,
    depth_points: Vec<Option<DepthPoint>>,
    config: PredictConfig,
    /// Whether `models/refine.onnx` exists and the mesh refinement runs (as `msos predict` does
    /// by default).
    refine: bool,
}

fn scene_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scene")
}

/// The example's `detections.json` (the plain msos format: category name, score, inclusive box,
/// mask PNG), read here rather than through `msos::io::detections` so that the bench measures the
/// pipeline on a fixed input whatever readers the CLI grows.
fn read_scene_detections(dir: &Path) -> Result<Vec<Detection>, String> {
    let path = dir.join("detections.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let entries = json["detections"].as_array().ok_or("detections.json has no `detections` list")?;
    entries
        .iter()
        .map(|entry| {
            let name = entry["category"].as_str().ok_or("a detection without a category name")?;
            let category = Category::ALL.into_iter().find(|c| c.name() == name).ok_or(format!("unknown category {name}"))?;
            let b: Vec<f64> = entry["bbox"].as_array().ok_or("a detection without a bbox")?.iter().filter_map(|v| v.as_f64()).collect();
            let [x_min, y_min, x_max, y_max] = <[f64; 4]>::try_from(b).map_err(|_| "a bbox without 4 numbers")?;
            let mask_path = dir.join(entry["mask"].as_str().ok_or("a detection without a mask")?);
            let mask = image::open(&mask_path).map_err(|e| format!("{}: {e}", mask_path.display()))?.to_luma8();
            Ok(Detection {
                category,
                score: entry["score"].as_f64().unwrap_or(1.0) as f32,
                bbox: PixelBox { x_min, y_min, x_max, y_max },
                mask: mask.as_raw().iter().map(|&v| v != 0).collect(),
            })
        })
        .collect()
}

fn read_scene_points(dir: &Path) -> Result<Vec<SparseDepthPoint>, String> {
    let path = dir.join("sparse_depth.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let points = json["points"].as_array().ok_or("sparse_depth.json has no `points` list")?;
    points
        .iter()
        .map(|p| match (p["u"].as_f64(), p["v"].as_f64(), p["depth_m"].as_f64()) {
            (Some(u), Some(v), Some(depth_m)) => Ok(SparseDepthPoint { u, v, depth_m }),
            _ => Err("a sparse-depth point without u, v, depth_m".to_owned()),
        })
        .collect()
}

/// Loads the runtime, models and scene; `Err` says why the bench cannot run.
fn load() -> Result<Setup, String> {
    let runtime = Runtime::global(&RuntimeConfig::default()).map_err(|e| e.to_string())?;
    // As `msos predict` finds them: $MSOS_MODELS, else ./models, else the checkout's models/.
    let models = default_models_dir();
    // MSOS_PREDICT_BENCH_REFINE=off times the pipeline without the refinement (`--no-refine`).
    let refine = models.join("refine.onnx").is_file() && std::env::var("MSOS_PREDICT_BENCH_REFINE").map_or(true, |v| v != "off");
    let networks = ShippedNetworks::load(runtime, &models, refine).map_err(|e| e.to_string())?;
    let detector = DetectorModel::load(runtime, &models.join("detector.onnx")).map_err(|e| e.to_string())?;
    let dir = scene_dir();
    let rgb = read_photo(&dir.join("color.png")).map_err(|e| e.to_string())?;
    let intrinsics = read_intrinsics_json(&dir.join("K.json")).map_err(|e| e.to_string())?;
    let detections = read_scene_detections(&dir)?;
    let points = read_scene_points(&dir)?;
    let depth_points = assign_depth_points(&points, &detections, rgb.width(), rgb.height()).map_err(|e| e.to_string())?;
    let config = networks.predict_config(0);
    eprintln!(
        "predict bench: {}x{} image, {} detections, models {}, mesh refinement {}, ONNX Runtime {} ({} intra-op threads), rayon {} threads",
        rgb.width(),
        rgb.height(),
        detections.len(),
        models.display(),
        if refine { "on" } else { "off" },
        runtime.version(),
        runtime.threads(),
        rayon::current_num_threads()
    );
    Ok(Setup { networks, detector, rgb, intrinsics, detections, depth_points, config, refine })
}

impl Setup {
    fn predict(&self, detections: &[Detection], depth_points: &[Option<DepthPoint>]) -> ImagePrediction {
        predict_image(&self.networks, &self.rgb, &self.intrinsics, detections, depth_points, &PredictModes::default(), &self.config)
            .expect("predict_image on the example scene")
    }

    fn detect(&self) -> Vec<Detection> {
        self.detector.detect(self.rgb.as_raw(), self.rgb.width(), self.rgb.height(), &DetectorConfig::default()).expect("the detector on the example scene")
    }
}

/// Sorted samples of one quantity.
struct Samples(Vec<f64>);

impl Samples {
    fn new(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        Self(values)
    }
    fn quantile(&self, q: f64) -> f64 {
        let n = self.0.len();
        if n == 0 {
            return f64::NAN;
        }
        // Nearest rank: no interpolation, so every figure is a time that was measured.
        self.0[((q * (n - 1) as f64).round() as usize).min(n - 1)]
    }
    fn line(&self, name: &str) -> String {
        format!("  {name:<24} {:>8.2} ms   [{:>7.2} – {:>7.2}]", self.quantile(0.5), self.quantile(0.1), self.quantile(0.9))
    }
}

/// Per-object stage times summed over the objects of one run.
#[derive(Default)]
struct ObjectSums {
    shape_ms: f64,
    refine_ms: f64,
    lift_ms: f64,
    render_ms: f64,
    pose_ms: f64,
    rgb_od_ms: f64,
}

/// Per-stage timings of one run.
struct Run {
    detector_ms: f64,
    total_ms: f64,
    image: ImageTimings,
    objects: ObjectSums,
}

fn timed_run(setup: &Setup, mode: Mode) -> Run {
    let start = Instant::now();
    let (detector_ms, prediction) = match mode {
        Mode::Rgb => (0.0, setup.predict(&setup.detections, &[])),
        Mode::RgbOd => (0.0, setup.predict(&setup.detections, &setup.depth_points)),
        Mode::DetectorRgb => {
            let detections = setup.detect();
            let detector_ms = start.elapsed().as_secs_f64() * 1e3;
            (detector_ms, setup.predict(&detections, &[]))
        }
    };
    let total_ms = start.elapsed().as_secs_f64() * 1e3;
    let objects = prediction.objects.iter().fold(ObjectSums::default(), |a, o| ObjectSums {
        shape_ms: a.shape_ms + o.timings.shape_ms,
        refine_ms: a.refine_ms + o.timings.refine_ms,
        lift_ms: a.lift_ms + o.timings.lift_ms,
        render_ms: a.render_ms + o.timings.render_ms,
        pose_ms: a.pose_ms + o.timings.pose_ms,
        rgb_od_ms: a.rgb_od_ms + o.timings.rgb_od_ms,
    });
    Run { detector_ms, total_ms, image: prediction.timings, objects }
}

#[derive(Debug, Clone, Copy)]
enum Mode {
    Rgb,
    RgbOd,
    DetectorRgb,
}

fn print_summary(setup: &Setup, runs: usize) {
    for (mode, title) in [
        (Mode::Rgb, "RGB, detections from file"),
        (Mode::RgbOd, "RGB-OD, detections and sparse depth from file (the README command)"),
        (Mode::DetectorRgb, "RGB, shipped detector"),
    ] {
        let all: Vec<Run> = (0..runs).map(|_| timed_run(setup, mode)).collect();
        let column = |f: &dyn Fn(&Run) -> f64| Samples::new(all.iter().map(f).collect());
        eprintln!("\n{title}: median [p10 – p90] over {runs} warm runs");
        if matches!(mode, Mode::DetectorRgb) {
            eprintln!("{}", column(&|r| r.detector_ms).line("detector"));
        }
        eprintln!("{}", column(&|r| r.image.crop_ms).line("crop"));
        eprintln!("{}", column(&|r| r.image.msos_network_ms).line("MSOS network"));
        eprintln!("{}", column(&|r| r.image.nocs_network_ms).line("NOCS network"));
        eprintln!("{}", column(&|r| r.objects.shape_ms).line("shape (cubify), Σ obj"));
        if setup.refine {
            eprintln!("{}", column(&|r| r.objects.refine_ms).line("refine network, Σ obj"));
        }
        eprintln!("{}", column(&|r| r.objects.lift_ms).line("lift, Σ obj"));
        eprintln!("{}", column(&|r| r.objects.render_ms).line("render, Σ obj"));
        eprintln!("{}", column(&|r| r.objects.pose_ms).line("pose, Σ obj"));
        if matches!(mode, Mode::RgbOd) {
            eprintln!("{}", column(&|r| r.objects.rgb_od_ms).line("RGB-OD, Σ obj"));
        }
        eprintln!("{}", column(&|r| r.image.objects_ms).line("objects (wall)"));
        eprintln!("{}", column(&|r| r.total_ms).line("total"));
    }
    eprintln!();
}

fn bench(c: &mut Criterion, setup: &Setup) {
    let mut group = c.benchmark_group("predict");
    // One call is 0.1–0.3 s: flat sampling (the same iteration count in every sample) keeps a
    // benchmark to about sample_size × one call instead of criterion's linear ramp.
    group.sampling_mode(SamplingMode::Flat).sample_size(20).measurement_time(Duration::from_secs(4));
    group.bench_function("rgb_gt_detections", |b| b.iter(|| setup.predict(black_box(&setup.detections), &[])));
    group.bench_function("rgb_od_gt_detections", |b| b.iter(|| setup.predict(black_box(&setup.detections), &setup.depth_points)));
    group.bench_function("detector", |b| b.iter(|| setup.detect()));
    group.bench_function("detector_and_rgb", |b| b.iter(|| setup.predict(&setup.detect(), &[])));
    group.finish();
}

fn main() {
    let setup = match load() {
        Ok(setup) => setup,
        Err(reason) => {
            eprintln!("predict bench skipped: {reason}");
            return;
        }
    };
    // Warm-up: a session's first runs allocate its memory arenas; RGB-OD and the detector path
    // touch every code path.
    for mode in [Mode::Rgb, Mode::RgbOd, Mode::DetectorRgb] {
        for _ in 0..3 {
            timed_run(&setup, mode);
        }
    }
    let args: Vec<String> = std::env::args().collect();
    // `cargo bench` passes --bench; without it (`cargo test --benches`) criterion runs each
    // benchmark once, and the summary is kept as short.
    let benchmarking = args.iter().any(|a| a == "--bench");
    let runs = std::env::var("MSOS_PREDICT_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(if benchmarking { 50 } else { 3 });
    print_summary(&setup, runs);
    if args.iter().any(|a| a == "--summary-only") {
        return;
    }
    let mut criterion = Criterion::default().configure_from_args();
    bench(&mut criterion, &setup);
    criterion.final_summary();
}
