//! The pages msos writes (`STEM.html` of `msos predict`, `index.html` of `msos batch`), opened
//! in a real headless browser: Debian's Chromium driven by puppeteer-core
//! (`scripts/viewer/check_page.mjs`, installed by `scripts/test.sh`). A page must load without a
//! console error or a failed request, its 3D view must draw what the record says (every ok
//! object's mesh and box) and the screenshot must not be blank.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::batch::{batch, synth_set, text};
use crate::common::{example_path, msos_bin, predict_example};

fn viewer_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts").join("viewer")
}

fn chromium() -> PathBuf {
    let path = std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    assert!(path.is_file(), "no Chromium at {}: run `bash scripts/test.sh` (it installs Debian's chromium) or set CHROMIUM", path.display());
    path
}

/// What `check_page.mjs` saw, and the screenshot it took.
fn open_in_browser(page: &Path, screenshot: &Path) -> serde_json::Value {
    assert!(
        viewer_dir().join("node_modules").join("puppeteer-core").is_dir(),
        "puppeteer-core is not installed: run `bash scripts/test.sh` (or `npm ci --prefix scripts/viewer`)"
    );
    let output = Command::new("node")
        .arg(viewer_dir().join("check_page.mjs"))
        .arg(page)
        .arg(screenshot)
        .env("CHROMIUM", chromium())
        .output()
        .unwrap_or_else(|err| panic!("cannot run node: {err}"));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "check_page.mjs failed on {}:\n{stdout}\n{}", page.display(), String::from_utf8_lossy(&output.stderr));
    serde_json::from_str(stdout.trim()).unwrap_or_else(|err| panic!("check_page.mjs printed no JSON ({err}): {stdout}"))
}

fn assert_clean_load(state: &serde_json::Value, what: &str) {
    assert_eq!(state["console_errors"], serde_json::json!([]), "{what}: console errors: {state}");
    assert_eq!(state["failed_requests"], serde_json::json!([]), "{what}: failed requests: {state}");
    for image in state["images"].as_array().unwrap() {
        assert!(image["width"].as_u64().unwrap() > 0, "{what}: an image did not load: {image}");
    }
}

/// The screenshot is a picture, not one colour: the spread of its grey levels.
fn grey_spread(screenshot: &Path) -> f64 {
    let grey = image::open(screenshot).unwrap().to_luma8();
    let n = grey.len() as f64;
    let mean = grey.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    (grey.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n).sqrt()
}

#[test]
fn the_prediction_page_loads_and_draws_every_object() {
    let out = tempfile::tempdir().unwrap();
    let run = predict_example(out.path(), &[]);
    assert!(run.status.code().is_some_and(|c| c == 0 || c == 3), "{}", String::from_utf8_lossy(&run.stderr));
    let record: serde_json::Value = serde_json::from_slice(&std::fs::read(out.path().join("color.json")).unwrap()).unwrap();
    assert_eq!(record["outputs"]["html"], "color.html");
    let ok = record["objects"].as_array().unwrap().iter().filter(|o| o["status"] == "ok").count();
    assert!(ok >= 4, "the example scene has ok objects: {ok}");

    let shot = out.path().join("page.png");
    let state = open_in_browser(&out.path().join("color.html"), &shot);
    assert_clean_load(&state, "color.html");
    assert_eq!(state["viewer"], "ready", "{state}");
    assert_eq!(state["meshes"].as_u64(), Some(ok as u64), "one mesh per ok object, from the embedded .glb: {state}");
    assert_eq!(state["boxes"].as_u64(), Some(ok as u64), "{state}");
    let drawn = state["canvas"]["non_background"].as_f64().unwrap();
    assert!(drawn > 0.05, "the 3D view is nearly blank: {drawn}");
    assert_eq!(state["images"].as_array().unwrap().len(), 1, "the overlay: {state}");
    assert!(grey_spread(&shot) > 20.0, "the screenshot looks blank");
}

#[test]
fn a_page_with_no_objects_loads_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let detections = dir.path().join("none.json");
    std::fs::write(&detections, "[]").unwrap();
    let out = dir.path().join("out");
    let run = msos_bin()
        .arg("predict")
        .arg(example_path("color.png"))
        .arg("--intrinsics")
        .arg(example_path("K.json"))
        .arg("--detections")
        .arg(&detections)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
    let html = std::fs::read_to_string(out.join("color.html")).unwrap();
    assert!(html.contains("no objects were detected"));
    let state = open_in_browser(&out.join("color.html"), &dir.path().join("empty.png"));
    assert_clean_load(&state, "the empty page");
    assert_eq!(state["viewer"], "ready", "{state}");
    assert_eq!(state["meshes"].as_u64(), Some(0), "{state}");
}

#[test]
fn no_html_writes_no_page() {
    let out = tempfile::tempdir().unwrap();
    let run = predict_example(out.path(), &["--no-html"]);
    assert!(run.status.code().is_some_and(|c| c == 0 || c == 3), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(!out.path().join("color.html").exists());
    let record: serde_json::Value = serde_json::from_slice(&std::fs::read(out.path().join("color.json")).unwrap()).unwrap();
    assert!(record["outputs"].get("html").is_none(), "{}", record["outputs"]);
}

#[test]
fn the_batch_index_shows_the_benchmark_plots_and_links_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 1, 2, 41);
    let out = dir.path().join("out");
    let run = batch(&root, &out, &["--detections", "gt", "--outputs", "html"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    assert!(text(&run).contains("index.html"), "the run names its page: {}", text(&run));
    let index = out.join("index.html");
    let html = std::fs::read_to_string(&index).unwrap();
    assert!(html.contains("msos eval results.jsonl --iou legacy"), "{html}");
    for frame in ["00000/0000", "00000/0001"] {
        let (scene, name) = frame.split_once('/').unwrap();
        assert!(html.contains(&format!("href=\"frames/{scene}/{name}.html\"")), "{frame} is linked: {html}");
        assert!(out.join("frames").join(scene).join(format!("{name}.html")).is_file());
    }
    let state = open_in_browser(&index, &dir.path().join("index.png"));
    assert_clean_load(&state, "index.html");
    let plots = state["images"].as_array().unwrap();
    assert_eq!(plots.len(), 3, "AP against IoU, rotation and translation: {state}");
    let frame_page = open_in_browser(&out.join("frames/00000/0000.html"), &dir.path().join("frame.png"));
    assert_clean_load(&frame_page, "a frame's page");
    assert_eq!(frame_page["viewer"], "ready", "{frame_page}");

    // The default --outputs all writes no frame pages; the index links the overlays instead.
    let plain = dir.path().join("plain");
    let run = batch(&root, &plain, &["--detections", "gt"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    let html = std::fs::read_to_string(plain.join("index.html")).unwrap();
    assert!(html.contains("href=\"frames/00000/0000_overlay.png\"") && !html.contains(".html\">page"), "{html}");
}
