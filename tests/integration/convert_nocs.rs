//! `scripts/convert_nocs_pkl.py` end to end: its Python unit tests (none may be skipped), then
//! pickles in the SPD / NOCS layouts (written by `scripts/tests/nocs_pickle_fixtures.py`, once
//! with numpy arrays as the real files hold them and once as plain lists) converted and read back
//! by msos's own readers: per-frame detections (`msos batch --detections DIR`), GT files (the
//! data-set reader) and benchmark records (`msos eval`).
//!
//! Needs the test venv `.venv-test/` with numpy and pycocotools, which `scripts/test.sh` installs
//! (pinned); without it the test fails and says so — it never skips.

use std::path::{Path, PathBuf};
use std::process::Command;

use msos::dataset::gt::{read_gt_file, AnyGtFile};
use msos::eval::record::read_records;
use msos::io::detections::{frame_detections_path, read_detections_json};
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The test venv's Python, checked to have numpy and pycocotools.
fn python() -> PathBuf {
    let python = root().join(".venv-test").join("bin").join("python");
    let check = Command::new(&python).args(["-c", "import numpy, pycocotools.mask"]).output();
    match check {
        Ok(out) if out.status.success() => python,
        Ok(out) => panic!(
            "{} lacks numpy or pycocotools (run `bash scripts/test.sh`, which installs them):\n{}",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
        ),
        Err(err) => panic!("cannot run {} ({err}): run `bash scripts/test.sh`, which makes the test venv", python.display()),
    }
}

fn run_python(python: &Path, args: &[&str]) -> String {
    let out = Command::new(python).args(args).current_dir(root()).env("PYTHONDONTWRITEBYTECODE", "1").output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{} {args:?} failed:\n{text}", python.display());
    text
}

#[test]
fn converter_unit_tests_run_with_numpy_and_pycocotools_and_skip_none() {
    let unit = run_python(&python(), &["scripts/tests/test_convert_nocs_pkl.py", "-v"]);
    println!("{unit}");
    assert!(unit.contains("test_numpy_arrays") && unit.contains("test_strings_are_pycocotools_strings"), "{unit}");
    assert!(!unit.contains("skipped"), "a Python test was skipped:\n{unit}");
}

#[test]
fn converted_numpy_pickles_read_back_in_msos() {
    converted_pickles_read_back_in_msos(false);
}

#[test]
fn converted_plain_list_pickles_read_back_in_msos() {
    converted_pickles_read_back_in_msos(true);
}

fn converted_pickles_read_back_in_msos(plain: bool) {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).display().to_string();
    let written = run_python(&python, &[&["scripts/tests/nocs_pickle_fixtures.py", &d("")][..], if plain { &["--plain"] } else { &[] }].concat());
    assert!(written.contains(if plain { "plain lists" } else { "numpy arrays" }), "{written}");
    run_python(&python, &["scripts/convert_nocs_pkl.py", "detections", &d("mrcnn"), &d("det")]);
    run_python(&python, &["scripts/convert_nocs_pkl.py", "gts", &d("gts"), &d("gts_json")]);
    run_python(&python, &["scripts/convert_nocs_pkl.py", "records", &d("results"), &d("results.jsonl")]);
    let expected: Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("expected.json")).unwrap()).unwrap();
    let (width, height) = (expected["image_size"][0].as_u64().unwrap() as u32, expected["image_size"][1].as_u64().unwrap() as u32);

    // Detections, where msos batch looks for them.
    for (image_id, detections) in expected["detections"].as_object().unwrap() {
        let (scene, frame) = image_id.split_once('/').unwrap();
        let path = frame_detections_path(&dir.path().join("det"), scene, frame);
        let read = read_detections_json(&path, width, height).unwrap();
        let detections = detections.as_array().unwrap();
        assert_eq!(read.len(), detections.len(), "{image_id}");
        for (got, want) in read.iter().zip(detections) {
            assert_eq!(got.category.name(), want["category"].as_str().unwrap());
            assert_eq!(f64::from(got.score), want["score"].as_f64().unwrap());
            let bbox: Vec<f64> = want["bbox"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            assert_eq!(got.bbox.to_vec(), bbox, "{image_id} {}", got.category);
            let mask: Vec<u64> = got.mask.iter().enumerate().filter(|(_, m)| **m).map(|(k, _)| k as u64).collect();
            let want_mask: Vec<u64> = want["mask"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
            assert_eq!(mask, want_mask, "{image_id} {}", got.category);
        }
    }

    // GT files in the data-set reader's "converted" format.
    for (name, gt) in expected["gts"].as_object().unwrap() {
        let AnyGtFile::Converted(file) = read_gt_file(&dir.path().join("gts_json").join(name)).unwrap() else { panic!("{name}: not the converted format") };
        let ids: Vec<u8> = gt["gt_class_ids"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u8).collect();
        let visible: Vec<u8> = gt["gt_handle_visibility"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u8).collect();
        assert_eq!((file.gt_class_ids, file.gt_handle_visibility), (ids, visible), "{name}");
        assert_eq!(serde_json::to_value(file.gt_rts).unwrap(), gt["gt_RTs"], "{name}");
        assert_eq!(serde_json::to_value(file.gt_scales).unwrap(), gt["gt_scales"], "{name}");
    }

    // Benchmark records, validated by msos eval's own reader.
    let records = read_records(&[dir.path().join("results.jsonl")]).unwrap();
    assert_eq!(records.records.len(), 1);
    let record = &records.records[0];
    assert_eq!(record.image_id, "00000/0003");
    let classes = |c: Vec<msos::dataset::Category>| c.iter().map(|c| c.class_id()).collect::<Vec<_>>();
    assert_eq!(classes(record.ground_truth.iter().map(|g| g.category).collect()), vec![6, 2]);
    assert_eq!(record.ground_truth.iter().map(|g| g.handle_visible).collect::<Vec<_>>(), vec![false, true]);
    assert_eq!(classes(record.predictions.iter().map(|p| p.category).collect()), vec![6, 2, 1]);
    assert_eq!(record.predictions.iter().map(|p| p.score).collect::<Vec<_>>(), vec![0.875, 0.75, 0.5]);
}
