//! `msos predict` through the binary: bad input of every kind → a clear error naming the file,
//! exit code 1 and no output file (no model is needed: inputs are checked before models load);
//! and end-to-end runs on `examples/scene/` with the models of the default models folder
//! (the checkout's `models/`: `common::msos_bin` removes `$MSOS_MODELS`).

use std::path::{Path, PathBuf};
use std::process::Output;

use image::GrayImage;
use msos::io::png::write_gray_png;
use msos::io::prediction::{PredictionFile, StatusRecord};

use crate::common::{msos_bin, Inputs};

fn run(args: &[&str]) -> Output {
    msos_bin().arg("predict").args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn example(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join("scene").join(name).display().to_string()
}

/// Runs `msos predict` and checks exit code 1, that stderr names `needle`, and no outputs.
fn assert_fails(inputs: &Inputs, args: &[&str], needles: &[&str]) {
    let out = run(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{args:?}: stderr does not mention {needle:?}:\n{err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    inputs.assert_no_outputs();
}

#[test]
fn missing_and_corrupt_images_are_named() {
    let inputs = Inputs::new();
    let (k, dets, out) = (inputs.path("K.json"), inputs.path("dets.json"), inputs.out());
    let missing = inputs.path("missing.png");
    assert_fails(&inputs, &[&missing, "--intrinsics", &k, "--detections", &dets, "--out", &out], &["missing.png"]);
    let corrupt = inputs.write("corrupt.png", "\u{89}PNG\r\n\u{1a}\nnot really");
    assert_fails(&inputs, &[&corrupt, "--intrinsics", &k, "--detections", &dets, "--out", &out], &["corrupt.png"]);
}

#[test]
fn bad_intrinsics_are_named() {
    let inputs = Inputs::new();
    let (img, dets, out) = (inputs.path("img.png"), inputs.path("dets.json"), inputs.out());
    for (text, needle) in [
        (r#"{"fx": 0, "fy": 60, "cx": 31.5, "cy": 23.5}"#, "focal"),
        (r#"{"fx": "NaN", "fy": 60, "cx": 31.5, "cy": 23.5}"#, "fx"),
        (r#"{"fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5, "width": 640, "height": 480}"#, "640x480"),
    ] {
        let k = inputs.write("badK.json", text);
        assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &dets, "--out", &out], &["badK.json", needle]);
    }
    // A preset for another image size.
    assert_fails(&inputs, &[&img, "--intrinsics", "camera", "--detections", &dets, "--out", &out], &["640x480", "64x48"]);
}

#[test]
fn bad_detections_are_named() {
    let inputs = Inputs::new();
    let (img, k, out) = (inputs.path("img.png"), inputs.path("K.json"), inputs.out());
    write_gray_png(&inputs.dir.path().join("small.png"), &GrayImage::new(32, 32)).unwrap();
    let wrong_size = inputs.write("wrong.json", r#"{"detections": [{"category": "mug", "bbox": [0, 0, 9, 9], "mask": "small.png"}]}"#);
    assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &wrong_size, "--out", &out], &["small.png", "32x32", "64x48"]);
    let malformed = inputs.write("malformed.json", r#"{"detections": [{"category": "mug", "bbox": [0, 0, 9]"#);
    assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &malformed, "--out", &out], &["malformed.json", "not a detections file"]);
    let unknown = inputs.write("unknown.json", r#"{"detections": [{"category": "teapot", "bbox": [0, 0, 9, 9], "mask": "mask.png"}]}"#);
    assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &unknown, "--out", &out], &["unknown.json", "teapot"]);
}

#[test]
fn bad_sparse_depth_is_named() {
    let inputs = Inputs::new();
    let (img, k, dets, out) = (inputs.path("img.png"), inputs.path("K.json"), inputs.path("dets.json"), inputs.out());
    let malformed = inputs.write("pts.json", r#"{"points": [{"u": 30, "v": 20}]}"#);
    assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &dets, "--sparse-depth", &malformed, "--out", &out], &["pts.json", "depth_m"]);
    let outside = inputs.write("outside.json", r#"{"points": [{"u": 64.2, "v": 20, "depth_m": 1.0}]}"#);
    assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &dets, "--sparse-depth", &outside, "--out", &out], &["outside.json", "outside the 64x48 image"]);
    let no_mask = inputs.write("nomask.json", r#"{"points": [{"u": 2, "v": 2, "depth_m": 1.0}]}"#);
    assert_fails(&inputs, &[&img, "--intrinsics", &k, "--detections", &dets, "--sparse-depth", &no_mask, "--out", &out], &["nomask.json", "no detection's mask"]);
}

#[test]
fn unwritable_output_folder_is_named() {
    let inputs = Inputs::new();
    let (img, k, dets) = (inputs.path("img.png"), inputs.path("K.json"), inputs.path("dets.json"));
    // A folder inside a regular file cannot be made, whoever runs the test (root included).
    let blocker = inputs.write("blocker", "a file");
    let out = format!("{blocker}/out");
    let result = run(&[&img, "--intrinsics", &k, "--detections", &dets, "--out", &out]);
    assert_eq!(result.status.code(), Some(1), "{}", stderr(&result));
    assert!(stderr(&result).contains("blocker/out"), "{}", stderr(&result));
    assert_eq!(std::fs::read_to_string(&blocker).unwrap(), "a file");
}

#[test]
fn outputs_never_overwrite_inputs() {
    let inputs = Inputs::new();
    let (img, k) = (inputs.path("img.png"), inputs.path("K.json"));
    // Detections saved as img.json beside img.png, and --out that folder.
    let dets = inputs.write("img.json", &std::fs::read_to_string(inputs.path("dets.json")).unwrap());
    let dir = inputs.dir.path().display().to_string();
    let result = run(&[&img, "--intrinsics", &k, "--detections", &dets, "--out", &dir]);
    assert_eq!(result.status.code(), Some(1), "{}", stderr(&result));
    assert!(stderr(&result).contains("would overwrite an input"), "{}", stderr(&result));
    assert!(std::fs::read_to_string(&dets).unwrap().contains("\"detections\""));
}

fn read_record(dir: &Path, stem: &str) -> PredictionFile {
    let text = std::fs::read_to_string(dir.join(format!("{stem}.json"))).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The checks every successful run's outputs must pass.
fn check_outputs(dir: &Path, record: &PredictionFile) {
    assert_eq!(record.image_size, [640, 480]);
    for object in &record.objects {
        match object.status {
            StatusRecord::Ok => {
                assert!(object.rt.is_some() && object.camera_from_object.is_some() && object.size_m.is_some(), "object {}", object.index);
                let glb = dir.join(object.mesh_glb.as_ref().unwrap());
                let (document, _, _) = gltf::import(&glb).unwrap();
                assert_eq!(document.meshes().count(), 1, "{}", glb.display());
            }
            StatusRecord::Failed => {
                assert!(object.reason.is_some() && object.rt.is_none() && object.camera_from_object.is_none(), "object {}", object.index);
                assert!(object.mesh_glb.is_none());
            }
        }
    }
    let ok = record.objects.iter().filter(|o| o.status == StatusRecord::Ok).count();
    let (scene, _, _) = gltf::import(dir.join(&record.outputs.scene_glb)).unwrap();
    assert_eq!(scene.meshes().count(), ok);
    let (depth, _) = msos::io::png::read_depth_png(&dir.join(&record.outputs.depth_png)).unwrap();
    assert_eq!(depth.dimensions(), (640, 480));
    let overlay = msos::io::png::read_rgb_png(&dir.join(&record.outputs.overlay_png)).unwrap();
    assert_eq!(overlay.dimensions(), (640, 480));
}

/// Needs the models (the checkout's `models/`) and ONNX Runtime.
#[test]
fn example_scene_end_to_end_with_detections_and_sparse_depth() {
    let out = tempfile::tempdir().unwrap();
    let args = [
        example("color.png"),
        "--intrinsics".into(),
        example("K.json"),
        "--detections".into(),
        example("detections.json"),
        "--sparse-depth".into(),
        example("sparse_depth.json"),
        "--out".into(),
        out.path().display().to_string(),
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let result = run(&args);
    let code = result.status.code();
    assert!(code == Some(0) || code == Some(3), "exit {code:?}: {}", stderr(&result));
    let record = read_record(out.path(), "color");
    assert_eq!(record.objects.len(), 6);
    assert_eq!(code == Some(0), record.objects.iter().all(|o| o.status == StatusRecord::Ok));
    assert!(record.objects.iter().all(|o| o.rgb_od.requested), "every example object has a depth point");
    check_outputs(out.path(), &record);

    // Same seed, same results (timings aside).
    let again = tempfile::tempdir().unwrap();
    let again_path = again.path().display().to_string();
    let mut args2 = args.clone();
    let last = args2.len() - 1;
    args2[last] = &again_path;
    assert_eq!(run(&args2).status.code(), code);
    let second = read_record(again.path(), "color");
    let strip = |r: &PredictionFile| r.objects.iter().map(|o| (o.rt, o.scales, o.status, o.reason.clone())).collect::<Vec<_>>();
    assert_eq!(strip(&record), strip(&second));
}

/// Needs the models. An empty mask is a failure record, exit code 3.
#[test]
fn empty_mask_is_a_failure_record_with_exit_code_3() {
    let dir = tempfile::tempdir().unwrap();
    write_gray_png(&dir.path().join("empty.png"), &GrayImage::new(640, 480)).unwrap();
    std::fs::copy(example("masks/5_mug.png"), dir.path().join("mug.png")).unwrap();
    let dets = dir.path().join("dets.json");
    std::fs::write(
        &dets,
        r#"{"detections": [{"category": "mug", "bbox": [337, 281, 378, 342], "mask": "mug.png"}, {"category": 2, "bbox": [10, 10, 50, 50], "mask": "empty.png"}]}"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let result = run(&[&example("color.png"), "--intrinsics", "camera", "--detections", &dets.display().to_string(), "--out", &out.display().to_string()]);
    assert_eq!(result.status.code(), Some(3), "{}", stderr(&result));
    let record = read_record(&out, "color");
    let failed = &record.objects[1];
    assert_eq!((failed.status, failed.failed_stage.as_deref(), failed.reason.as_deref()), (StatusRecord::Failed, Some("input"), Some("empty mask")));
    check_outputs(&out, &record);
}

/// Needs the models, the detector included.
#[test]
fn example_scene_with_the_shipped_detector() {
    let out = tempfile::tempdir().unwrap();
    let result = run(&[&example("color.png"), "--intrinsics", &example("K.json"), "--out", &out.path().display().to_string()]);
    let code = result.status.code();
    assert!(code == Some(0) || code == Some(3), "exit {code:?}: {}", stderr(&result));
    let record = read_record(out.path(), "color");
    assert_eq!(record.detections, "detector");
    check_outputs(out.path(), &record);
}
