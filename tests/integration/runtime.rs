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
fn doctor_marks_the_int8_copies() {
    let models = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models");
    let out = msos_bin().args(["doctor", "--models"]).arg(models.join("int8")).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    for line in ["msos.onnx: msos/3: contract OK (int8 copy)", "nocs.onnx: nocs/1: contract OK (int8 copy)", "detector.onnx: detector/2: contract OK (int8 copy)"] {
        assert!(stdout.contains(line), "{line}\n{stdout}");
    }
    // The refinement is the float file itself.
    assert!(stdout.contains("refine.onnx: refine/1: contract OK\n"), "{stdout}");
    let out = msos_bin().args(["doctor", "--models"]).arg(&models).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("msos.onnx: msos/3: contract OK\n") && !stdout.contains("int8"), "{stdout}");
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

#[test]
fn a_cuda_device_that_cannot_run_is_an_error_not_a_cpu_run() {
    // The ONNX Runtime of the tests is the CPU build (scripts/setup.sh): asking for CUDA must
    // stop before any output, name the missing provider and the fix, and never run on the CPU.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // The CPU build by name: a checkout may also hold the GPU build (.ort-gpu/), found first for CUDA.
    let cpu_build = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".ort").join("onnxruntime").join("capi");
    let cpu_build = cpu_build.to_str().unwrap();
    let predict = crate::common::predict_example(&out, &["--device", "cuda", "--ort-lib", cpu_build]);
    let stderr = String::from_utf8_lossy(&predict.stderr);
    assert_eq!(predict.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("device cuda:0: the ONNX Runtime 1.") && stderr.contains("has no CUDA execution provider (a CPU build)"), "{stderr}");
    assert!(stderr.contains("bash scripts/setup.sh --gpu"), "{stderr}");
    let written: Vec<_> = std::fs::read_dir(&out).map(|d| d.flatten().map(|e| e.file_name()).collect()).unwrap_or_default();
    assert!(written.is_empty(), "wrote {written:?}");

    let batch_out = dir.path().join("batch");
    let synth = dir.path().join("synth");
    let made = msos_bin().args(["synth", "--scenes", "1", "--frames-per-scene", "1", "--seed", "3", "--split", "val", "--out"]).arg(&synth).output().unwrap();
    assert!(made.status.success());
    let batch = msos_bin().arg("batch").arg(&synth).args(["--split", "val", "--detections", "gt", "--device", "cuda:1", "--ort-lib", cpu_build, "--out"]).arg(&batch_out).output().unwrap();
    let stderr = String::from_utf8_lossy(&batch.stderr);
    assert_eq!(batch.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("device cuda:1: ") && stderr.contains("has no CUDA execution provider"), "{stderr}");
    assert!(!batch_out.join("results.jsonl").exists() && !batch_out.join("records").exists());

    for command in [&["predict", "x.png"][..], &["batch", "d", "--split", "val", "--out", "o"], &["check-models", "d"]] {
        let usage = msos_bin().args(command).args(["--device", "gpu"]).output().unwrap();
        let stderr = String::from_utf8_lossy(&usage.stderr);
        assert_eq!(usage.status.code(), Some(2), "{command:?}: {stderr}");
        assert!(stderr.contains("unknown device \"gpu\": expected cpu, cuda or cuda:N"), "{command:?}: {stderr}");
    }
}
