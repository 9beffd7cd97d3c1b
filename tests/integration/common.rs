//! Helpers shared by the integration tests.

#![allow(dead_code)]

use std::path::PathBuf;

/// `tests/data/<parts...>` inside the checkout.
pub fn data_path(parts: &[&str]) -> PathBuf {
    let mut path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests").join("data");
    for part in parts {
        path.push(part);
    }
    path
}

/// The `msos` binary Cargo built for these tests, run in the checkout with `$MSOS_MODELS`
/// removed: a test that gives no `--models` gets the checkout's `models/`, never an override
/// from the environment.
pub fn msos_bin() -> std::process::Command {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_msos"));
    command.current_dir(env!("CARGO_MANIFEST_DIR")).env_remove(msos::pipeline::models::MODELS_ENV_VAR);
    command
}

/// The checkout's `models/` (the shipped models), for tests: pinned, whatever `$MSOS_MODELS` says.
pub fn shipped_models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// The process-wide ONNX Runtime, found the way the binary finds it. Tests that need it fail
/// (not skip) when it is missing: the README's test command installs it first.
pub fn runtime() -> &'static msos::pipeline::runtime::Runtime {
    match msos::pipeline::runtime::Runtime::global(&Default::default()) {
        Ok(runtime) => runtime,
        Err(err) => panic!("ONNX Runtime is needed by this test: {err}"),
    }
}

/// A file of the shipped example scene (`examples/scene/<name>`).
pub fn example_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join("scene").join(name)
}

/// `msos predict` on the example scene with its detections file, the shipped models and
/// `extra` flags, writing into `out`.
pub fn predict_example(out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    predict_example_with_models(&shipped_models_dir(), out, extra)
}

/// [`predict_example`] with the models of `models`.
pub fn predict_example_with_models(models: &std::path::Path, out: &std::path::Path, extra: &[&str]) -> std::process::Output {
    msos_bin()
        .arg("predict")
        .arg(example_path("color.png"))
        .arg("--intrinsics")
        .arg(example_path("K.json"))
        .arg("--detections")
        .arg(example_path("detections.json"))
        .args(extra)
        .arg("--models")
        .arg(models)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// A 64×48 image, K.json for it, a mask of its object (20×10 block) and detections using it.
pub struct Inputs {
    pub dir: tempfile::TempDir,
}

impl Inputs {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let rgb = image::RgbImage::from_fn(64, 48, |x, y| image::Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
        msos::io::png::write_rgb_png(&dir.path().join("img.png"), &rgb).unwrap();
        std::fs::write(dir.path().join("K.json"), r#"{"fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5}"#).unwrap();
        let mask = image::GrayImage::from_fn(64, 48, |x, y| image::Luma([u8::from((20..40).contains(&x) && (15..25).contains(&y)) * 255]));
        msos::io::png::write_gray_png(&dir.path().join("mask.png"), &mask).unwrap();
        let inputs = Self { dir };
        inputs.write("dets.json", r#"{"detections": [{"category": "mug", "score": 0.8, "bbox": [20, 15, 39, 24], "mask": "mask.png"}]}"#);
        inputs
    }

    pub fn path(&self, name: &str) -> String {
        self.dir.path().join(name).display().to_string()
    }

    pub fn write(&self, name: &str, text: &str) -> String {
        std::fs::write(self.dir.path().join(name), text).unwrap();
        self.path(name)
    }

    /// The output folder of a run (not created beforehand).
    pub fn out(&self) -> String {
        self.path("out")
    }

    pub fn assert_no_outputs(&self) {
        let out = self.dir.path().join("out");
        let left: Vec<_> = std::fs::read_dir(&out).map(|d| d.map(|e| e.unwrap().file_name()).collect()).unwrap_or_default();
        assert!(left.is_empty(), "files left in {}: {left:?}", out.display());
    }
}

