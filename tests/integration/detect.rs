//! `msos detect` end to end with the shipped detector: the COCO results file it writes is read
//! back identically by msos (`read_detections`, as `msos predict --detections` reads it) and by
//! the real pycocotools (masks decoded from the RLE, areas and boxes); `msos predict` takes it
//! as its detections; `msos crops --no-instances` writes detector/2 canvases that match the
//! letterbox inference uses; and the shipped detector stays quiet on the held-out real photos
//! that show none of the six classes.
//!
//! Needs ONNX Runtime, the shipped models (pinned: the checkout's) and the test venv
//! `.venv-test/` with pycocotools (`scripts/test.sh` makes it).

use std::path::PathBuf;
use std::process::{Command, Output};

use msos::io::detections::{read_detections, DetectionOptions};
use msos::io::photo::read_photo;
use msos::pipeline::detector::DetectorConfig;
use msos::pipeline::models::detector::DetectorModel;

use crate::common::{data_path, msos_bin, runtime, shipped_models_dir};

fn text(out: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// FNV-1a (64-bit) of a mask as row-major 0/1 bytes: the same on the Python side.
fn mask_hash(mask: &[bool]) -> u64 {
    mask.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &m| (h ^ u64::from(m)).wrapping_mul(0x0100_0000_01b3))
}

/// The images of the test: the example scene and the hand-annotated real photographs.
fn images() -> Vec<PathBuf> {
    let mut images = vec![root().join("examples/scene/color.png")];
    let positives = data_path(&["photos", "positives"]);
    let mut photos: Vec<PathBuf> = std::fs::read_dir(&positives).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "jpg")).collect();
    photos.sort();
    images.extend(photos);
    images
}

/// The first detector, detector/1 (`models/detector1/`), shipped beside the default detector/2
/// (models/README.md, "Which detector is the default").
fn detector1_dir() -> PathBuf {
    shipped_models_dir().join("detector1")
}

#[test]
fn detect_writes_coco_results_that_msos_and_pycocotools_read_back_identically() {
    detect_round_trip(&shipped_models_dir(), "detector/2");
}

#[test]
fn detect_with_the_detector1_model_reads_back_identically() {
    detect_round_trip(&detector1_dir(), "detector/1");
}

fn detect_round_trip(models: &std::path::Path, contract: &str) {
    let dir = tempfile::tempdir().unwrap();
    let results = dir.path().join("results.json");
    let images = images();
    let run = msos_bin().arg("detect").args(&images).arg("--out").arg(&results).args(["--score-threshold", "0.05", "--models"]).arg(models).output().unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));

    // In process, the same detector on the same images.
    let detector = DetectorModel::load(runtime(), &models.join("detector.onnx")).unwrap();
    let kind = match detector.kind() {
        msos::pipeline::models::detector::DetectorKind::Centers { long_side, score_threshold, foreground_margin, .. } => {
            // The shipped model carries the letterbox, threshold and foreground margin calibrated
            // for it (models/README.md, "detector/2 on a 480-pixel letterbox"; its margin is 0.25:
            // trained without the object-cell weight, it needs next to none; "detector/2: 6 more
            // epochs").
            assert_eq!(long_side, 480);
            assert!((score_threshold - 0.45).abs() < 1e-6, "msos.score_threshold {score_threshold}");
            assert!((foreground_margin - 0.25).abs() < 1e-6, "msos.foreground_margin {foreground_margin}");
            "detector/2"
        }
        msos::pipeline::models::detector::DetectorKind::Segmenter { .. } => "detector/1",
    };
    assert_eq!(kind, contract);
    let config = DetectorConfig { score_threshold: Some(0.05), ..DetectorConfig::default() };
    let mut expected = Vec::new(); // (image_id, class id, score, box, area, mask hash)
    for path in &images {
        let photo = read_photo(path).unwrap();
        let (w, h) = photo.dimensions();
        let detections = detector.detect(photo.as_raw(), w, h, &config).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        // msos's reader, as `msos predict --detections` uses it.
        let options = DetectionOptions { image_file_name: Some(name.clone()), ..DetectionOptions::default() };
        if detections.is_empty() {
            let err = read_detections(&results, w, h, &options);
            assert!(err.as_ref().map_or(true, |r| r.detections.is_empty()), "{name}: {err:?}");
            continue;
        }
        let read = read_detections(&results, w, h, &options).unwrap();
        assert_eq!(read.detections.len(), detections.len(), "{name}");
        for (got, want) in read.detections.iter().zip(&detections) {
            assert_eq!(got.category, want.category, "{name}");
            assert_eq!(got.score, want.score, "{name}");
            assert_eq!(got.mask, want.mask, "{name}");
            assert_eq!(got.bbox, [want.bbox.x_min, want.bbox.y_min, want.bbox.x_max, want.bbox.y_max], "{name}");
            let area = want.mask.iter().filter(|m| **m).count();
            expected.push((name.clone(), want.category.class_id(), want.score, want.bbox, area, mask_hash(&want.mask)));
        }
    }
    assert!(expected.iter().any(|e| e.0 == "color.png"), "{contract}: the detector found nothing in the example scene");

    // pycocotools: decode every RLE, compute area and box, hash the mask the same way.
    let script = r#"
import json, sys
import numpy as np
from pycocotools import mask as mask_util
entries = json.load(open(sys.argv[1]))
for e in entries:
    rle = {"size": e["segmentation"]["size"], "counts": e["segmentation"]["counts"].encode()}
    m = mask_util.decode(rle)
    h = 0xcbf29ce484222325
    for v in m.reshape(-1).tolist():
        h = ((h ^ int(v)) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    box = mask_util.toBbox(rle).tolist()
    print(json.dumps([e["image_id"], e["category_id"], e["score"], int(mask_util.area(rle)), box, str(h), e["bbox"], e["area"]]))
"#;
    let python = root().join(".venv-test/bin/python");
    let out = Command::new(&python).args(["-c", script]).arg(&results).output().unwrap_or_else(|e| panic!("{}: {e} (run scripts/test.sh)", python.display()));
    assert!(out.status.success(), "pycocotools failed:\n{}", text(&out));
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(rows.len(), expected.len());
    for (row, (name, class, score, bbox, area, hash)) in rows.iter().zip(&expected) {
        assert_eq!(row[0].as_str(), Some(name.as_str()));
        assert_eq!(row[1].as_u64(), Some(u64::from(*class)));
        assert!((row[2].as_f64().unwrap() - f64::from(*score)).abs() < 1e-6);
        assert_eq!(row[3].as_u64(), Some(*area as u64), "{name}: pycocotools' area");
        assert_eq!(row[5].as_str(), Some(hash.to_string().as_str()), "{name}: the mask pycocotools decodes");
        // pycocotools' box of the mask is the box written: [x_min, y_min, width, height].
        let boxes: Vec<f64> = row[4].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(boxes, vec![bbox.x_min, bbox.y_min, bbox.x_max - bbox.x_min + 1.0, bbox.y_max - bbox.y_min + 1.0], "{name}");
        assert_eq!(row[6].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>(), boxes);
        assert_eq!(row[7].as_u64(), Some(*area as u64));
    }

    // `msos predict` takes the file as its detections for the example scene.
    let out_dir = dir.path().join("predict");
    let scene = root().join("examples/scene");
    let run = msos_bin()
        .arg("predict")
        .arg(scene.join("color.png"))
        .arg("--intrinsics")
        .arg(scene.join("K.json"))
        .arg("--detections")
        .arg(&results)
        .arg("--models")
        .arg(shipped_models_dir())
        .arg("--out")
        .arg(&out_dir)
        .output()
        .unwrap();
    assert!(matches!(run.status.code(), Some(0 | 3)), "{}", text(&run));
    let prediction: serde_json::Value = serde_json::from_slice(&std::fs::read(out_dir.join("color.json")).unwrap()).unwrap();
    let in_example = expected.iter().filter(|e| e.0 == "color.png").count();
    assert_eq!(prediction["objects"].as_array().unwrap().len(), in_example, "{prediction}");
}

#[test]
fn detect_reports_a_bad_image_and_still_writes_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("not_an_image.png");
    std::fs::write(&bad, b"hello").unwrap();
    let results = dir.path().join("results.json");
    let run = msos_bin().arg("detect").arg(root().join("examples/scene/color.png")).arg(&bad).arg("--out").arg(&results).output().unwrap();
    assert_eq!(run.status.code(), Some(3), "{}", text(&run));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("not_an_image.png") && stderr.contains("not a PNG or JPEG"), "{}", text(&run));
    let entries: Vec<serde_json::Value> = serde_json::from_slice(&std::fs::read(&results).unwrap()).unwrap();
    assert!(entries.iter().all(|e| e["image_id"] == "color.png"));
    // Two inputs of one file name cannot share a results file: refused before anything runs.
    let copy = dir.path().join("sub");
    std::fs::create_dir(&copy).unwrap();
    std::fs::copy(root().join("examples/scene/color.png"), copy.join("color.png")).unwrap();
    let run = msos_bin().arg("detect").arg(root().join("examples/scene/color.png")).arg(copy.join("color.png")).arg("--out").arg(dir.path().join("r2.json")).output().unwrap();
    assert_eq!(run.status.code(), Some(1), "{}", text(&run));
    assert!(String::from_utf8_lossy(&run.stderr).contains("same file name"), "{}", text(&run));
    assert!(!dir.path().join("r2.json").exists());
}

/// The held-out negatives (40 real photographs with none of the six classes, never trained on):
/// the default detector (detector/2) finds 1 in them (models/README.md); this holds it to issue
/// 11's target, at most 0.1 per photo at its default threshold, so that a model that starts
/// hallucinating fails. (The detector/1 model finds 300, 7.5 per photo.)
#[test]
fn the_default_detector_stays_quiet_on_real_photos_without_the_classes() {
    let detector = DetectorModel::load(runtime(), &shipped_models_dir().join("detector.onnx")).unwrap();
    assert!(matches!(detector.kind(), msos::pipeline::models::detector::DetectorKind::Centers { .. }), "the default detector is detector/2");
    let dir = data_path(&["photos", "negatives"]);
    let mut photos: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    photos.sort();
    let mut total = 0usize;
    let mut noisy = Vec::new();
    for path in &photos {
        let photo = read_photo(path).unwrap();
        let n = detector.detect(photo.as_raw(), photo.width(), photo.height(), &DetectorConfig::default()).unwrap().len();
        total += n;
        if n > 0 {
            noisy.push((path.file_name().unwrap().to_string_lossy().into_owned(), n));
        }
    }
    let per_photo = total as f64 / photos.len() as f64;
    println!("{} negatives: {total} detections ({per_photo:.3} per photo): {noisy:?}", photos.len());
    assert!(photos.len() >= 30);
    assert!(per_photo <= 0.1, "{per_photo:.3} detections per photo: {noisy:?}");
}

/// `msos crops --no-instances` writes detector/2 canvases: the frame letterboxed exactly as
/// inference letterboxes it, and the instance map numbered by the frame's objects.
#[test]
fn detector2_shards_hold_the_inference_letterbox_of_each_frame() {
    use msos::dataset::frame::{read_frame, DepthChoice, GtChoice, ReadOptions};
    use msos::dataset::layout::{list_frames, DatasetSpec};
    use msos::geometry::Intrinsics;
    use msos::pipeline::detector::letterbox::Letterbox;
    use msos::synth::generate::{generate, SynthConfig};
    use safetensors::SafeTensors;

    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    generate(&SynthConfig::new(1, 2, 9, "val", Intrinsics::real275()), &data, &|| {}).unwrap();
    let out = dir.path().join("det");
    let run = msos_bin().arg("crops").arg(&data).args(["--split", "val", "--no-instances", "--out"]).arg(&out).output().unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    assert!(!out.join("crops_0000.safetensors").exists());
    let bytes = std::fs::read(out.join("detector2_0000.safetensors")).unwrap();
    let tensors = SafeTensors::deserialize(&bytes).unwrap();
    let image = tensors.tensor("image").unwrap();
    assert_eq!(image.shape(), &[2, 240, 320, 3]);
    let instances = tensors.tensor("instances").unwrap();
    let classes = tensors.tensor("classes").unwrap();
    let spec = DatasetSpec::synth(&data, "val").unwrap();
    let options = ReadOptions { coord: false, depth: DepthChoice::Skip, gt: GtChoice::Required };
    for (k, id) in list_frames(&spec).unwrap().iter().enumerate() {
        let frame = read_frame(&spec, id, &options).unwrap();
        let lb = Letterbox::fit_long_side(frame.color.width(), frame.color.height(), 320, 16);
        let plane = 240 * 320;
        assert_eq!(&image.data()[k * 3 * plane..(k + 1) * 3 * plane], lb.canvas_rgb(frame.color.as_raw()).as_slice());
        let map = &instances.data()[k * plane..(k + 1) * plane];
        let table = &classes.data()[k * 65..(k + 1) * 65];
        for (n, instance) in frame.instances.iter().enumerate() {
            assert_eq!(table[n + 1], instance.category.class_id());
            let pixels = map.iter().filter(|&&v| v as usize == n + 1).count();
            // A 2x reduction keeps about a quarter of the instance's pixels.
            let expected = instance.pixel_count as f64 / 4.0;
            assert!((pixels as f64 - expected).abs() <= 0.25 * expected + 8.0, "instance {n}: {pixels} of ~{expected}");
        }
    }
}


/// `--detector FILE` runs another detector beside the folder's networks: the record names it, it
/// cannot be combined with a detections file, and `msos batch` takes it with `--detections
/// model` only and records it in batch.json (a resume with another detector is refused).
#[test]
fn predict_and_batch_take_another_detector_file() {
    let dir = tempfile::tempdir().unwrap();
    let detector = detector1_dir().join("detector.onnx");
    let predict = |extra: &[&std::ffi::OsStr]| {
        msos_bin()
            .arg("predict")
            .arg(crate::common::example_path("color.png"))
            .arg("--intrinsics")
            .arg(crate::common::example_path("K.json"))
            .arg("--no-html")
            .arg("--out")
            .arg(dir.path().join("out"))
            .args(extra)
            .output()
            .unwrap()
    };
    let run = predict(&["--detector".as_ref(), detector.as_os_str()]);
    assert!(run.status.code().is_some_and(|c| c == 0 || c == 3), "{}", text(&run));
    let record: msos::io::prediction::PredictionFile = serde_json::from_slice(&std::fs::read(dir.path().join("out/color.json")).unwrap()).unwrap();
    assert_eq!(record.detections, format!("detector:{}", detector.display()));
    assert!(!record.objects.is_empty(), "detector/1 finds the example's objects");
    let both = predict(&["--detector".as_ref(), detector.as_os_str(), "--detections".as_ref(), crate::common::example_path("detections.json").as_os_str()]);
    assert_eq!(both.status.code(), Some(2), "{}", text(&both));
    assert!(text(&both).contains("--detector"), "{}", text(&both));

    let root = crate::batch::synth_set(dir.path(), 1, 1, 41);
    let detector_arg = detector.to_str().unwrap();
    let gt = crate::batch::batch(&root, &dir.path().join("gt"), &["--detections", "gt", "--detector", detector_arg]);
    assert_eq!(gt.status.code(), Some(1), "{}", text(&gt));
    assert!(text(&gt).contains("only used with --detections model"), "{}", text(&gt));
    let out = dir.path().join("model");
    let run = crate::batch::batch(&root, &out, &["--detections", "model", "--detector", detector_arg, "--outputs", "none"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("batch.json")).unwrap()).unwrap();
    assert_eq!(manifest["detector"], detector_arg);
    let other = crate::batch::batch(&root, &out, &["--detections", "model", "--outputs", "none", "--resume"]);
    assert_eq!(other.status.code(), Some(1), "the folder's detector differs: {}", text(&other));
}

/// `--score-threshold` keeps the detector's objects scoring at least it: on the example (the
/// default detector finds its six objects), a threshold between the two lowest scores drops
/// exactly the lowest; out of [0, 1] it is a usage error, beside a detections file a conflict;
/// `msos batch` takes it with `--detections model` only and records it in batch.json (a resume
/// without it is refused).
#[test]
fn predict_and_batch_take_a_score_threshold() {
    let dir = tempfile::tempdir().unwrap();
    let predict = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let run = msos_bin()
            .arg("predict")
            .arg(crate::common::example_path("color.png"))
            .arg("--intrinsics")
            .arg(crate::common::example_path("K.json"))
            .args(["--no-html", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        (run, out.join("color.json"))
    };
    let scores = |path: &PathBuf| -> Vec<f64> {
        let record: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        let mut s: Vec<f64> = record["objects"].as_array().unwrap().iter().map(|o| o["score"].as_f64().unwrap()).collect();
        s.sort_by(f64::total_cmp);
        s
    };
    let (run, json) = predict("default", &[]);
    assert!(run.status.code().is_some_and(|c| c == 0 || c == 3), "{}", text(&run));
    let all = scores(&json);
    assert!(all.len() >= 2, "{all:?}");
    let cut = format!("{}", (all[0] + all[1]) / 2.0);
    let (run, json) = predict("strict", &["--score-threshold", &cut]);
    assert!(run.status.code().is_some_and(|c| c == 0 || c == 3), "{}", text(&run));
    assert_eq!(scores(&json), all[1..]);

    for bad in ["1.5", "-0.1", "NaN", "high"] {
        let flag = format!("--score-threshold={bad}");
        let (run, json) = predict(&format!("bad_{bad}"), &[&flag]);
        assert_eq!(run.status.code(), Some(2), "{bad}: {}", text(&run));
        assert!(text(&run).contains("--score-threshold"), "{bad}: {}", text(&run));
        assert!(!json.exists(), "{bad}: a refused run wrote outputs");
    }
    let detections = crate::common::example_path("detections.json");
    let (run, _) = predict("both", &["--score-threshold", "0.5", "--detections", detections.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(2), "{}", text(&run));

    let root = crate::batch::synth_set(dir.path(), 1, 1, 43);
    let gt = crate::batch::batch(&root, &dir.path().join("gt"), &["--detections", "gt", "--score-threshold", "0.5"]);
    assert_eq!(gt.status.code(), Some(1), "{}", text(&gt));
    assert!(text(&gt).contains("only used with --detections model"), "{}", text(&gt));
    let out = dir.path().join("model");
    let run = crate::batch::batch(&root, &out, &["--detections", "model", "--score-threshold", "0.6", "--outputs", "none"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("batch.json")).unwrap()).unwrap();
    assert!((manifest["score_threshold"].as_f64().unwrap() - 0.6).abs() < 1e-6, "{manifest}");
    let other = crate::batch::batch(&root, &out, &["--detections", "model", "--outputs", "none", "--resume"]);
    assert_eq!(other.status.code(), Some(1), "the threshold differs: {}", text(&other));
}
