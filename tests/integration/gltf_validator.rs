//! The `.glb` files msos writes, checked by the Khronos glTF-Validator (npm `gltf-validator`,
//! installed into `scripts/gltf-validator/` by `scripts/test.sh`): no errors allowed.

use std::path::{Path, PathBuf};

use msos::geometry::mesh::uv_sphere;
use msos::io::glb::{GlbMesh, write_glb};
use nalgebra::Point3;


fn validator_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts").join("gltf-validator")
}

/// Runs the validator on `files`; panics with its report unless every file has zero errors.
fn assert_valid(files: &[PathBuf]) {
    let dir = validator_dir();
    assert!(
        dir.join("node_modules").join("gltf-validator").is_dir(),
        "the glTF-Validator is not installed: run `bash scripts/test.sh` (or `npm ci --prefix scripts/gltf-validator`)"
    );
    let output = std::process::Command::new("node")
        .arg(dir.join("validate.mjs"))
        .args(files)
        .output()
        .unwrap_or_else(|err| panic!("cannot run node (needed by the glTF-Validator): {err}"));
    let report = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "glTF-Validator found errors:\n{report}\n{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(report.lines().count(), files.len(), "{report}");
    for line in report.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["errors"], 0, "{line}");
    }
}

#[test]
fn library_glb_passes_the_khronos_validator() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = uv_sphere(Point3::new(0.1, -0.05, 0.8), 0.07, 12, 24).unwrap();
    let bytes = write_glb(&[GlbMesh { name: "sphere".into(), mesh_in_camera: &sphere, color_rgba: [0.2, 0.6, 0.9, 1.0] }]).unwrap();
    let path = dir.path().join("sphere.glb");
    std::fs::write(&path, bytes).unwrap();
    assert_valid(&[path]);
}

/// Needs the shipped models and ONNX Runtime, like the other end-to-end tests.
#[test]
fn predicted_meshes_pass_the_khronos_validator() {
    let out = tempfile::tempdir().unwrap();
    let result = crate::common::predict_example(out.path(), &[]);
    assert!(result.status.code().is_some_and(|c| c == 0 || c == 3), "{}", String::from_utf8_lossy(&result.stderr));
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "glb"))
        .collect();
    files.sort();
    assert!(files.len() >= 2, "expected per-object and scene .glb files, got {files:?}");
    assert_valid(&files);
}
