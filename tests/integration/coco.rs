//! COCO masks against the real pycocotools (fixtures in `tests/data/coco/`, made by
//! `scripts/make_coco_fixtures.py`): RLE decoding and encoding must match exactly, polygon
//! rasterisation within the tolerance stated in `src/io/coco.rs` (0 pixels), and a
//! Detectron2-style results file of the example scene must give the very detections of
//! `examples/scene/detections.json`.

use std::path::{Path, PathBuf};

use msos::io::coco::{decode_counts_string, encode_counts_string, mask_from_runs, polygon_runs, runs_from_mask};
use msos::io::detections::{read_detections, read_detections_json, DetectionOptions, DetectionsFormat};
use msos::io::png::read_mask_png;
use serde_json::Value;

use crate::common::data_path;

fn fixture(name: &str) -> Value {
    let text = std::fs::read_to_string(data_path(&["coco", name])).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Case `case` of an atlas (see tests/data/coco/README.md), row-major.
fn atlas_mask(atlas: &image::GrayImage, case: &Value) -> (u32, u32, Vec<bool>) {
    let (h, w) = (case["size"][0].as_u64().unwrap() as u32, case["size"][1].as_u64().unwrap() as u32);
    let row = case["row"].as_u64().unwrap() as u32;
    let mask = (0..h * w).map(|k| atlas.get_pixel(k % w, row + k / w)[0] != 0).collect();
    (h, w, mask)
}

#[test]
fn rle_decodes_and_encodes_exactly_as_pycocotools() {
    let cases = fixture("rle.json");
    let atlas = read_mask_png(&data_path(&["coco", "rle_masks.png"])).unwrap();
    let cases = cases["cases"].as_array().unwrap();
    assert!(cases.len() >= 40);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let (h, w, expected) = atlas_mask(&atlas, case);
        let counts = case["counts"].as_str().unwrap();
        let runs = decode_counts_string(counts).unwrap();
        assert_eq!(mask_from_runs(&runs, h, w).unwrap(), expected, "{name}: compressed");
        let uncompressed: Vec<u64> = case["uncompressed_counts"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
        assert_eq!(runs, uncompressed, "{name}: runs");
        assert_eq!(mask_from_runs(&uncompressed, h, w).unwrap(), expected, "{name}: uncompressed");
        // Our encoder writes pycocotools' string, byte for byte.
        assert_eq!(encode_counts_string(&runs_from_mask(&expected, h, w)), counts, "{name}: encoding");
        assert_eq!(expected.iter().filter(|&&m| m).count() as u64, case["area"].as_u64().unwrap(), "{name}: area");
    }
}

#[test]
fn polygons_rasterise_as_pycocotools() {
    let cases = fixture("polygons.json");
    let atlas = read_mask_png(&data_path(&["coco", "polygon_masks.png"])).unwrap();
    let cases = cases["cases"].as_array().unwrap();
    let (mut pixels, mut differing, mut differing_cases) = (0usize, 0usize, Vec::new());
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let (h, w, expected) = atlas_mask(&atlas, case);
        let mut mask = vec![false; (h * w) as usize];
        for polygon in case["polygons"].as_array().unwrap() {
            let xy: Vec<f64> = polygon.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let part = mask_from_runs(&polygon_runs(&xy, h, w).unwrap(), h, w).unwrap();
            mask.iter_mut().zip(part).for_each(|(m, p)| *m |= p);
        }
        let diff = mask.iter().zip(&expected).filter(|(a, b)| a != b).count();
        pixels += mask.len();
        differing += diff;
        if diff > 0 {
            differing_cases.push(format!("{name}: {diff} px"));
        }
        if diff == 0 {
            assert_eq!(encode_counts_string(&runs_from_mask(&mask, h, w)), case["counts"].as_str().unwrap(), "{name}");
        }
    }
    println!("polygons vs pycocotools: {} cases, {pixels} pixels, {differing} differ", cases.len());
    // The stated tolerance (src/io/coco.rs): none.
    assert_eq!(differing, 0, "differing cases: {differing_cases:?}");
}

/// A results file for one `h × w` image with the given segmentation JSON.
fn results_file(dir: &Path, segmentation: &str) -> PathBuf {
    let path = dir.join("results.json");
    std::fs::write(&path, format!(r#"[{{"image_id": 1, "category_id": 6, "score": 0.5, "segmentation": {segmentation}}}]"#)).unwrap();
    path
}

#[test]
fn coco_files_with_fixture_masks_read_back_the_same_masks() {
    let dir = tempfile::tempdir().unwrap();
    let rle = fixture("rle.json");
    let atlas = read_mask_png(&data_path(&["coco", "rle_masks.png"])).unwrap();
    for case in rle["cases"].as_array().unwrap() {
        let (h, w, expected) = atlas_mask(&atlas, case);
        if !expected.iter().any(|&m| m) {
            continue;
        }
        for counts in [case["counts"].to_string(), case["uncompressed_counts"].to_string()] {
            let path = results_file(dir.path(), &format!(r#"{{"size": [{h}, {w}], "counts": {counts}}}"#));
            let read = read_detections(&path, w, h, &DetectionOptions::default()).unwrap();
            assert_eq!(read.detections[0].mask, expected, "{}", case["name"]);
        }
    }
    let polygons = fixture("polygons.json");
    let atlas = read_mask_png(&data_path(&["coco", "polygon_masks.png"])).unwrap();
    let mut read_through = 0;
    for case in polygons["cases"].as_array().unwrap() {
        let (h, w, expected) = atlas_mask(&atlas, case);
        let path = results_file(dir.path(), &case["polygons"].to_string());
        match read_detections(&path, w, h, &DetectionOptions::default()) {
            Ok(read) => {
                assert_eq!(read.detections[0].mask, expected, "{}", case["name"]);
                read_through += 1;
            }
            // The reader refuses empty masks and vertices far outside the image (documented).
            Err(err) => {
                let text = err.to_string();
                assert!(text.contains("covers no pixel") || text.contains("outside the"), "{}: {text}", case["name"]);
            }
        }
    }
    assert!(read_through >= 250, "{read_through}");
}

#[test]
fn detectron2_style_results_of_the_example_give_its_detections() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join("scene");
    let ours = read_detections_json(&scene.join("detections.json"), 640, 480).unwrap();
    let coco = read_detections(&data_path(&["coco", "example_results.json"]), 640, 480, &DetectionOptions::default()).unwrap();
    assert_eq!((coco.format, coco.image_id.as_deref()), (DetectionsFormat::CocoResults, Some("5")));
    assert_eq!(coco.detections.len(), ours.len());
    for (c, o) in coco.detections.iter().zip(&ours) {
        assert_eq!(c.category, o.category);
        // pycocotools' toBbox [x, y, w, h] of the mask → the mask's tight inclusive box.
        assert_eq!(c.bbox, o.bbox, "{}", o.category);
        assert!(c.mask == o.mask, "{}: masks differ", o.category);
    }
}
