//! ONNX Runtime loading and the model contract check, on a real session.

use msos::pipeline::PipelineError;
use msos::pipeline::models::{Dim, ModelContract, OnnxModel, TensorSpec};
use ndarray::{Array2, ArrayD};
use ort::value::TensorElementType;

use crate::common::{data_path, msos_bin, runtime};

// W and b as written by scripts/make_test_model.py.
const W: [[f32; 2]; 3] = [[0.5, -1.0], [0.25, 2.0], [-0.75, 0.125]];
const B: [f32; 2] = [0.1, -0.2];

const TINY: ModelContract = ModelContract {
    id: "test/1",
    inputs: &[TensorSpec { name: "x", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch"), Dim::Fixed(3)] }],
    outputs: &[TensorSpec { name: "y", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch"), Dim::Fixed(2)] }],
    required_metadata: &["msos.description"],
};

fn tiny_path() -> std::path::PathBuf {
    data_path(&["onnx", "tiny_affine_relu.onnx"])
}

#[test]
fn tiny_model_matches_the_affine_map_computed_in_rust() {
    let model = OnnxModel::load(runtime(), &tiny_path(), &TINY).unwrap();
    let x = Array2::from_shape_vec((4, 3), vec![1.0, 2.0, 3.0, -1.0, 0.5, 0.25, 0.0, 0.0, 0.0, 10.0, -3.0, 7.5]).unwrap();
    let y = model.run_f32(vec![x.clone().into_dyn()]).unwrap().remove(0);
    assert_eq!(y.shape(), &[4, 2]);
    for row in 0..4 {
        for col in 0..2 {
            let expected = (0..3).map(|k| x[[row, k]] * W[k][col]).sum::<f32>() + B[col];
            let expected = expected.max(0.0);
            let got = y[[row, col]];
            assert!((got - expected).abs() <= 1e-6, "y[{row},{col}] = {got}, expected {expected}");
        }
    }
}

#[test]
fn runtime_reports_version_and_location() {
    let rt = runtime();
    let version = rt.version();
    let minor: u32 = version.split('.').nth(1).and_then(|m| m.parse().ok()).unwrap_or(0);
    assert!(version.starts_with("1.") && minor >= 31, "version {version}");
    assert!(rt.location().path.exists());
    assert!(rt.threads() >= 1);
}

#[test]
fn contract_mismatches_are_named_at_load() {
    let wrong_id = ModelContract { id: "msos/1", ..TINY };
    let err = OnnxModel::load(runtime(), &tiny_path(), &wrong_id).unwrap_err();
    assert!(matches!(err, PipelineError::Contract { .. }), "{err}");
    assert!(err.to_string().contains("`msos.contract` is `test/1`, expected `msos/1`"), "{err}");

    let wrong_shape = ModelContract {
        outputs: &[TensorSpec { name: "y", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch"), Dim::Fixed(5)] }],
        ..TINY
    };
    let err = OnnxModel::load(runtime(), &tiny_path(), &wrong_shape).unwrap_err().to_string();
    assert!(err.contains("output `y` has shape [-1, 2], expected [batch, 5]"), "{err}");

    let wrong_name = ModelContract {
        inputs: &[TensorSpec { name: "image", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch"), Dim::Fixed(3)] }],
        ..TINY
    };
    let err = OnnxModel::load(runtime(), &tiny_path(), &wrong_name).unwrap_err().to_string();
    assert!(err.contains(r#"inputs are ["x"], expected ["image"]"#), "{err}");

    let wrong_type = ModelContract {
        inputs: &[TensorSpec { name: "x", element_type: TensorElementType::Int64, shape: &[Dim::Dynamic("batch"), Dim::Fixed(3)] }],
        ..TINY
    };
    let err = OnnxModel::load(runtime(), &tiny_path(), &wrong_type).unwrap_err().to_string();
    assert!(err.contains("element type Float32, expected Int64"), "{err}");

    let missing_key = ModelContract { required_metadata: &["msos.voxel_size"], ..TINY };
    let err = OnnxModel::load(runtime(), &tiny_path(), &missing_key).unwrap_err().to_string();
    assert!(err.contains("metadata key `msos.voxel_size` is missing"), "{err}");
}

#[test]
fn wrong_input_shape_is_an_error_not_a_crash() {
    let model = OnnxModel::load(runtime(), &tiny_path(), &TINY).unwrap();
    let err = model.run_f32(vec![ArrayD::zeros(vec![2, 4])]).unwrap_err().to_string();
    assert!(err.contains("input `x` has shape [2, 4], expected [batch, 3]"), "{err}");
    let err = model.run_f32(vec![]).unwrap_err().to_string();
    assert!(err.contains("0 inputs given"), "{err}");
}

#[test]
fn missing_and_corrupt_model_files_are_clear_errors() {
    let err = OnnxModel::load(runtime(), std::path::Path::new("/no/such/model.onnx"), &TINY).unwrap_err().to_string();
    assert!(err.contains("/no/such/model.onnx") && err.contains("no such file"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let corrupt = dir.path().join("corrupt.onnx");
    std::fs::write(&corrupt, b"this is not a protobuf").unwrap();
    let err = OnnxModel::load(runtime(), &corrupt, &TINY).unwrap_err().to_string();
    assert!(err.contains("corrupt.onnx"), "{err}");
}

#[test]
fn binary_reports_a_missing_library_with_the_fix() {
    let out = msos_bin().args(["doctor"]).env("ORT_DYLIB_PATH", "/no/such/libonnxruntime.so.1.32.0").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "stdout: {stdout}\nstderr: {stderr}");
    assert!(stderr.contains("ORT_DYLIB_PATH: /no/such/libonnxruntime.so.1.32.0 does not exist"), "{stderr}");
    assert!(stderr.contains("bash scripts/setup.sh"), "{stderr}");
}

#[test]
fn binary_reports_a_file_that_is_not_a_library() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("libonnxruntime.so.1.32.0");
    std::fs::write(&fake, b"not an ELF file").unwrap();
    let out = msos_bin().args(["doctor"]).env("ORT_DYLIB_PATH", &fake).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot load ONNX Runtime from") && stderr.contains("libonnxruntime.so.1.32.0"), "{stderr}");
}

#[test]
fn doctor_lists_runtime_and_presets() {
    let out = msos_bin().args(["doctor", "--models", data_path(&["onnx"]).to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("ONNX Runtime 1."), "{stdout}");
    assert!(stdout.contains("camera: fx=577.5"), "{stdout}");
    assert!(stdout.contains("tiny_affine_relu.onnx"), "{stdout}");
    assert!(stdout.contains("test/1"), "{stdout}");
}
