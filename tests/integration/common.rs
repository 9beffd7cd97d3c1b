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

/// The `msos` binary Cargo built for these tests.
pub fn msos_bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_msos"))
}

/// The process-wide ONNX Runtime, found the way the binary finds it. Tests that need it fail
/// (not skip) when it is missing: the README's test command installs it first.
pub fn runtime() -> &'static msos::pipeline::runtime::Runtime {
    match msos::pipeline::runtime::Runtime::global(&Default::default()) {
        Ok(runtime) => runtime,
        Err(err) => panic!("ONNX Runtime is needed by this test: {err}"),
    }
}
