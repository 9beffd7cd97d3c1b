//! `msos batch` through the binary on a tiny synth set made in a tempdir: the oracle run's
//! records parse and `msos eval` scores them ~100, `--resume` skips complete frames and
//! rewrites the same results, `--shard` splits the frames exactly once and composes to the same
//! bytes, a later run with other settings is refused, and a corrupt frame is logged, counted and
//! leaves the others alone (exit code 3). Needs ONNX Runtime and the shipped models (the MSOS
//! network runs in every mode).

use std::path::{Path, PathBuf};
use std::process::Output;

use msos::eval::read_records;
use msos::geometry::Intrinsics;
use msos::synth::generate::{generate, SynthConfig};

use crate::common::msos_bin;

/// A synth set of `scenes × frames` under `dir/data`.
pub(crate) fn synth_set(dir: &Path, scenes: u32, frames: u32, seed: u64) -> PathBuf {
    let root = dir.join("data");
    generate(&SynthConfig::new(scenes, frames, seed, "val", Intrinsics::camera25()), &root, &|| {}).unwrap();
    root
}

pub(crate) fn batch(root: &Path, out: &Path, extra: &[&str]) -> Output {
    batch_command(root, out, extra).output().unwrap()
}

/// The `msos batch` command of [`batch`], to spawn.
pub(crate) fn batch_command(root: &Path, out: &Path, extra: &[&str]) -> std::process::Command {
    let mut command = msos_bin();
    command.arg("batch").arg(root).args(["--split", "val", "--out"]).arg(out).args(["--shape-samples", "200", "--no-refine"]).args(extra);
    command
}

pub(crate) fn text(out: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

fn summary(out: &Path, name: &str) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join(name)).unwrap()).unwrap()
}

const ORACLE: [&str; 6] = ["--detections", "gt", "--nocs", "gt", "--depth", "observed"];

#[test]
fn batch_oracle_evaluates_resumes_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    // Seed 41: the four v2 frames hold all six categories (the oracle must score on each).
    let root = synth_set(dir.path(), 2, 2, 41);
    let full = dir.path().join("full");
    let run = batch(&root, &full, &ORACLE);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    assert!(!text(&run).contains("panicked"));

    // Per frame: msos predict's outputs and the record; results.jsonl has every frame, in order.
    for name in ["0000.json", "0000_scene.glb", "0000_depth.png", "0000_overlay.png", "0000_obj0.glb"] {
        assert!(full.join("frames/00000").join(name).is_file(), "{name} missing");
    }
    let results = full.join("results.jsonl");
    let records = read_records(std::slice::from_ref(&results)).unwrap().records;
    let ids: Vec<&str> = records.iter().map(|r| r.image_id.as_str()).collect();
    assert_eq!(ids, ["00000/0000", "00000/0001", "00001/0000", "00001/0001"]);
    assert!(records.iter().all(|r| r.predictions.len() == r.ground_truth.len()), "the oracle gives every GT object a pose");
    let classes: std::collections::BTreeSet<_> = records.iter().flat_map(|r| &r.ground_truth).map(|g| g.category).collect();
    assert_eq!(classes.len(), 6, "the set must hold all six categories: {classes:?}");
    // Shape and depth metrics where the frame has GT meshes and depth (synth: everywhere).
    assert!(records.iter().flat_map(|r| &r.predictions).all(|p| p.metrics.chamfer.is_some() && p.metrics.depth_rmse_m.is_some()));
    let prediction: msos::io::prediction::PredictionFile = serde_json::from_slice(&std::fs::read(full.join("frames/00000/0000.json")).unwrap()).unwrap();
    assert_eq!((prediction.depth_source.as_str(), prediction.nocs_source.as_str()), ("observed", "gt"));

    // `msos eval` takes the file as it is; the oracle scores ≥ 99 on every headline column.
    let metrics = dir.path().join("metrics.json");
    let eval = msos_bin().arg("eval").arg(&results).args(["--iou", "legacy", "--json"]).arg(&metrics).output().unwrap();
    assert_eq!(eval.status.code(), Some(0), "{}", text(&eval));
    let metrics: serde_json::Value = serde_json::from_slice(&std::fs::read(&metrics).unwrap()).unwrap();
    let mut checked = 0;
    for (class, columns) in metrics["summary_percent"].as_object().unwrap() {
        for (column, value) in columns.as_object().unwrap() {
            if let Some(ap) = value.as_f64() {
                assert!(ap >= 99.0, "oracle {class} {column}: {ap}");
                checked += 1;
            }
        }
    }
    assert!(checked >= 30, "{checked} numbers checked");

    // --resume: nothing left to do, the same results.
    let before = std::fs::read(&results).unwrap();
    let resumed = batch(&root, &full, &[&ORACLE[..], &["--resume"]].concat());
    assert_eq!(resumed.status.code(), Some(0), "{}", text(&resumed));
    let s = summary(&full, "summary.json");
    assert_eq!((s["skipped"].as_u64(), s["done"].as_u64()), (Some(4), Some(0)), "{s}");
    assert_eq!(std::fs::read(&results).unwrap(), before);
    // Delete one record: --resume runs that frame only.
    std::fs::remove_file(full.join("records/00001/0000.json")).unwrap();
    let resumed = batch(&root, &full, &[&ORACLE[..], &["--resume"]].concat());
    assert_eq!(resumed.status.code(), Some(0), "{}", text(&resumed));
    let s = summary(&full, "summary.json");
    assert_eq!((s["skipped"].as_u64(), s["done"].as_u64()), (Some(3), Some(1)), "{s}");
    assert_eq!(std::fs::read(&results).unwrap(), before, "a rerun gives the same bytes");

    // Shards: each frame in exactly one shard, and together the same results as one run.
    let sharded = dir.path().join("sharded");
    let shard0 = batch(&root, &sharded, &[&ORACLE[..], &["--shard", "0/2", "--outputs", "none"]].concat());
    assert_eq!(shard0.status.code(), Some(0), "{}", text(&shard0));
    let after_first = read_records(&[sharded.join("results.jsonl")]).unwrap().records;
    let first: Vec<&str> = after_first.iter().map(|r| r.image_id.as_str()).collect();
    assert_eq!(first, ["00000/0000", "00001/0000"]);
    let shard1 = batch(&root, &sharded, &[&ORACLE[..], &["--shard", "1/2", "--outputs", "none"]].concat());
    assert_eq!(shard1.status.code(), Some(0), "{}", text(&shard1));
    for name in ["summary_shard0of2.json", "summary_shard1of2.json"] {
        let s = summary(&sharded, name);
        assert_eq!((s["frames"].as_u64(), s["done"].as_u64()), (Some(2), Some(2)), "{name}: {s}");
    }
    assert_eq!(std::fs::read(sharded.join("results.jsonl")).unwrap(), before);
    assert!(!sharded.join("frames").exists(), "--outputs none writes records only");

    // Another mode into the same folder is refused: its records would mix.
    let other = batch(&root, &sharded, &["--detections", "gt", "--outputs", "none"]);
    assert_eq!(other.status.code(), Some(1), "{}", text(&other));
    assert!(text(&other).contains("other settings") && text(&other).contains("nocs"), "{}", text(&other));
    // So is resuming with the MSOS network's mirror averaging, which changes every record.
    let mirrored = batch(&root, &full, &[&ORACLE[..], &["--resume", "--mirror-tta"]].concat());
    assert_eq!(mirrored.status.code(), Some(1), "{}", text(&mirrored));
    assert!(text(&mirrored).contains("other settings") && text(&mirrored).contains("mirror_tta: true here, missing there"), "{}", text(&mirrored));
    let mirrored_out = dir.path().join("mirrored");
    let first = batch(&root, &mirrored_out, &[&ORACLE[..], &["--mirror-tta", "--outputs", "none", "--limit", "1"]].concat());
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    let plain = batch(&root, &mirrored_out, &[&ORACLE[..], &["--resume", "--outputs", "none", "--limit", "1"]].concat());
    assert_eq!(plain.status.code(), Some(1), "{}", text(&plain));
    assert!(text(&plain).contains("mirror_tta: missing here, true there"), "{}", text(&plain));
}

#[test]
fn batch_isolates_a_corrupt_frame() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 1, 3, 32);
    std::fs::write(root.join("val/00000/0001_color.png"), b"not a png").unwrap();
    let out = dir.path().join("out");
    let run = batch(&root, &out, &["--detections", "gt", "--rgb-od", "--outputs", "json"]);
    assert_eq!(run.status.code(), Some(3), "{}", text(&run));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("frame 00000/0001 failed") && err.contains("0001_color.png"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let s = summary(&out, "summary.json");
    assert_eq!((s["done"].as_u64(), s["failed"].as_u64()), (Some(2), Some(1)), "{s}");
    assert_eq!(s["failed_frames"][0]["frame"], "00000/0001");
    let records = read_records(&[out.join("results.jsonl")]).unwrap().records;
    let ids: Vec<&str> = records.iter().map(|r| r.image_id.as_str()).collect();
    assert_eq!(ids, ["00000/0000", "00000/0002"]);
    // RGB-OD took a depth pixel for the objects, and says so.
    let prediction: msos::io::prediction::PredictionFile = serde_json::from_slice(&std::fs::read(out.join("frames/00000/0000.json")).unwrap()).unwrap();
    assert!(prediction.objects.iter().all(|o| o.rgb_od.requested), "{:?}", prediction.objects.iter().map(|o| &o.rgb_od).collect::<Vec<_>>());
    assert!(prediction.sparse_depth.as_deref().is_some_and(|p| p.ends_with("0000_depth.png")));
    assert!(!out.join("frames/00000/0000_scene.glb").exists(), "--outputs json writes the JSON only");
}

#[test]
fn batch_reads_per_frame_detection_files() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 1, 3, 33);
    let spec = msos::dataset::DatasetSpec::synth(&root, "val").unwrap();
    let dets = dir.path().join("dets");
    // Frame 0 as DIR/<scene>/<frame>.json, frame 1 as DIR/<scene>_<frame>.json, frame 2 has none.
    for (k, name) in [(0, "00000/0000.json"), (1, "00000_0001.json")] {
        let id = msos::dataset::FrameId::synth(0, k);
        let frame = msos::dataset::read_frame(&spec, &id, &msos::dataset::ReadOptions::default()).unwrap();
        let file = dets.join(name);
        std::fs::create_dir_all(file.parent().unwrap()).unwrap();
        let mut entries = Vec::new();
        for (i, detection) in msos::pipeline::batch::gt_detections(&frame).iter().enumerate() {
            let (w, h) = frame.mask.dimensions();
            let mask = image::GrayImage::from_fn(w, h, |x, y| image::Luma([u8::from(detection.mask[(y * w + x) as usize]) * 255]));
            let mask_name = format!("m{k}_{i}.png");
            msos::io::png::write_gray_png(&file.parent().unwrap().join(&mask_name), &mask).unwrap();
            let b = detection.bbox;
            entries.push(format!(
                r#"{{"category": "{}", "score": 0.9, "bbox": [{}, {}, {}, {}], "mask": "{mask_name}"}}"#,
                detection.category.name(),
                b.x_min,
                b.y_min,
                b.x_max,
                b.y_max
            ));
        }
        std::fs::write(&file, format!(r#"{{"detections": [{}]}}"#, entries.join(", "))).unwrap();
    }
    let out = dir.path().join("out");
    let run = batch(&root, &out, &["--detections", dets.to_str().unwrap(), "--nocs", "gt", "--depth", "observed", "--outputs", "none"]);
    assert_eq!(run.status.code(), Some(3), "{}", text(&run));
    assert!(text(&run).contains("no detections file for frame 00000/0002"), "{}", text(&run));
    let records = read_records(&[out.join("results.jsonl")]).unwrap().records;
    assert_eq!(records.len(), 2);
    for record in &records {
        assert_eq!(record.predictions.len(), record.ground_truth.len(), "{}", record.image_id);
        assert!(record.predictions.iter().all(|p| p.score == f64::from(0.9f32)));
        // Matched to the GT by mask IoU for the per-object metrics.
        assert!(record.predictions.iter().all(|p| p.metrics.depth_rmse_m.is_some()));
    }
}
