//! Training and evaluating on the NOCS release's layouts (CAMERA25, REAL275): a `msos synth`
//! split is rewritten as the release lays it out by `scripts/tests/synth_to_nocs_release.py`
//! (written from the release's conventions, not from msos's readers: frames, converted GT JSON,
//! `obj_models/` with CAMERA's z-negated unit-diagonal ShapeNet files and REAL's metric meshes
//! with their extents). `msos crops`, `msos check-models` and `msos batch` over the rewritten
//! set must give what they give on the synth split itself: the same frames, the same meshes
//! once in the NOCS frame.

use std::path::{Path, PathBuf};
use std::process::Output;

use msos::geometry::Intrinsics;
use msos::synth::generate::{generate, SynthConfig};
use safetensors::SafeTensors;

use crate::batch::{batch, text};
use crate::common::{msos_bin, shipped_models_dir};

fn synth_split(dir: &Path, name: &str, intrinsics: Intrinsics) -> PathBuf {
    let root = dir.join(name);
    generate(&SynthConfig::new(1, 2, 41, "val", intrinsics), &root, &|| {}).unwrap();
    root
}

/// The release layout `layout` of `synth`'s val split, under `dir/<layout>`.
fn release_layout(synth: &Path, dir: &Path, layout: &str) -> PathBuf {
    let data = dir.join(layout);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/tests/synth_to_nocs_release.py");
    let run = std::process::Command::new("python3").arg(script).arg(synth).arg("val").arg(&data).args(["--layout", layout]).output().unwrap();
    assert!(run.status.success(), "{}", text(&run));
    data
}

fn crops(root: &Path, out: &Path, extra: &[&str]) -> Output {
    msos_bin().arg("crops").arg(root).args(["--split", "val", "--out"]).arg(out).args(["--size", "96"]).args(extra).output().unwrap()
}

fn tensor<'a>(tensors: &'a SafeTensors<'a>, name: &str) -> Vec<u8> {
    tensors.tensor(name).unwrap_or_else(|_| panic!("no tensor {name}")).data().to_vec()
}

#[test]
fn crops_over_camera25_and_real275_are_the_synth_splits_crops() {
    let dir = tempfile::tempdir().unwrap();
    // CAMERA25: the same intrinsics as the synth split, so every shard is byte for byte the same.
    let synth = synth_split(dir.path(), "synth_camera", Intrinsics::camera25());
    let camera = release_layout(&synth, dir.path(), "camera25");
    let (from_synth, from_camera) = (dir.path().join("crops_synth"), dir.path().join("crops_camera"));
    let run = crops(&synth, &from_synth, &[]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let run = crops(&camera, &from_camera, &[]);
    assert_eq!(run.status.code(), Some(0), "found from the folder: {}", text(&run));
    for shard in ["crops_0000.safetensors", "refine_0000.safetensors", "detector2_0000.safetensors"] {
        assert!(std::fs::read(from_synth.join(shard)).unwrap() == std::fs::read(from_camera.join(shard)).unwrap(), "{shard} differs");
    }
    let meta: serde_json::Value = serde_json::from_slice(&std::fs::read(from_camera.join("meta.json")).unwrap()).unwrap();
    assert!(meta["instances"].as_u64().unwrap() >= 2, "{meta}");

    // REAL275: the metric meshes are divided by their extents' norm, which is the NOCS mesh's
    // box diagonal up to rounding: the crops and depth targets are the same, the voxels all but
    // the odd boundary cell.
    let synth = synth_split(dir.path(), "synth_real", Intrinsics::real275());
    let real = release_layout(&synth, dir.path(), "real275");
    let (from_synth, from_real) = (dir.path().join("crops_synth_real"), dir.path().join("crops_real"));
    assert_eq!(crops(&synth, &from_synth, &[]).status.code(), Some(0));
    let run = crops(&real, &from_real, &["--layout", "real275"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let (a, b) = (std::fs::read(from_synth.join("crops_0000.safetensors")).unwrap(), std::fs::read(from_real.join("crops_0000.safetensors")).unwrap());
    let (a, b) = (SafeTensors::deserialize(&a).unwrap(), SafeTensors::deserialize(&b).unwrap());
    for name in ["input", "class_id", "z_noce", "r_norm", "nocs", "nocs_valid", "focal_px", "tau"] {
        assert_eq!(tensor(&a, name), tensor(&b, name), "{name}");
    }
    let (va, vb) = (tensor(&a, "voxels"), tensor(&b, "voxels"));
    let differ = va.iter().zip(&vb).filter(|(x, y)| x != y).count();
    let filled = va.iter().filter(|&&v| v != 0).count();
    assert!(differ * 100 <= filled, "{differ} of {filled} filled voxels differ");
}

#[test]
fn batch_shape_metrics_read_the_release_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let synth = synth_split(dir.path(), "synth", Intrinsics::camera25());
    let camera = release_layout(&synth, dir.path(), "camera25");
    let mode = ["--detections", "gt"];
    let (out_synth, out_camera) = (dir.path().join("out_synth"), dir.path().join("out_camera"));
    let run = batch(&synth, &out_synth, &mode);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let run = batch(&camera, &out_camera, &mode);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let (expected, got) = (std::fs::read_to_string(out_synth.join("results.jsonl")).unwrap(), std::fs::read_to_string(out_camera.join("results.jsonl")).unwrap());
    assert_eq!(got, expected, "CAMERA25 records (shape metrics from obj_models/) equal the synth split's");
    let chamfers = got.matches("\"pred_chamfer\":").count();
    assert!(chamfers >= 2 && !got.contains("\"pred_chamfer\":null"), "every prediction has a chamfer: {got}");
}

#[test]
fn check_models_reads_a_release_layout() {
    let dir = tempfile::tempdir().unwrap();
    let synth = synth_split(dir.path(), "synth", Intrinsics::camera25());
    let camera = release_layout(&synth, dir.path(), "camera25");
    let figures = |root: &Path, name: &str, extra: &[&str]| -> serde_json::Value {
        let json = dir.path().join(name);
        let run = msos_bin().arg("check-models").arg(root).args(["--split", "val", "--models"]).arg(shipped_models_dir()).arg("--json").arg(&json).args(extra).output().unwrap();
        assert_eq!(run.status.code(), Some(0), "{}", text(&run));
        serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap()
    };
    let expected = figures(&synth, "synth.json", &[]);
    let got = figures(&camera, "camera.json", &["--layout", "camera25"]);
    assert_eq!(got, expected, "the same networks on the same frames and meshes");
    assert!(got["evaluated_instances"].as_u64().unwrap() >= 2 && got["chamfer_refined_mean"].as_f64().unwrap() > 0.0, "{got}");
}
