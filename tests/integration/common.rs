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
    msos_bin()
        .arg("predict")
        .arg(example_path("color.png"))
        .arg("--intrinsics")
        .arg(example_path("K.json"))
        .arg("--detections")
        .arg(example_path("detections.json"))
        .args(extra)
        .arg("--models")
        .arg(shipped_models_dir())
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}
