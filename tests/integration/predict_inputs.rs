//! `msos predict`'s COCO detections and depth-PNG sparse depth: bad files of each kind → exit
//! code 1, an error naming the file (and the detection), no output; the depth-map rule against
//! the example's `sparse_depth.json`; and, with the models, the example scene run from a
//! Detectron2-style results file and its depth PNG.

use std::path::{Path, PathBuf};
use std::process::Output;

use image::{GrayImage, Luma, RgbImage};
use msos::io::coco::{encode_counts_string, runs_from_mask};
use msos::io::detections::read_detections_json;
use msos::io::sparse_depth::{read_sparse_depth, read_sparse_depth_json, SparseDepth};
use msos::io::png::{read_depth_png, write_depth_png, write_rgb_png, Depth16Image};
use msos::io::prediction::{PredictionFile, StatusRecord};
use msos::pipeline::predict::rgbod::depth_point_from_map;
use msos::pipeline::predict::DepthMap;

use crate::common::{data_path, msos_bin};

fn example(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join("scene").join(name)
}

fn run(args: &[&str]) -> Output {
    msos_bin().arg("predict").args(args).output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn the_depth_map_rule_gives_the_example_points() {
    // examples/scene/sparse_depth.json was made from depth.png by the same rule: the valid mask
    // pixel nearest the mask's centroid.
    let detections = read_detections_json(&example("detections.json"), 640, 480).unwrap();
    let points = read_sparse_depth_json(&example("sparse_depth.json")).unwrap();
    let SparseDepth::MapMm(depth_mm) = read_sparse_depth(&example("depth.png"), 640, 480).unwrap() else { panic!("not a map") };
    let map = DepthMap::from_depth_mm(&depth_mm);
    assert_eq!(detections.len(), points.len());
    for (detection, expected) in detections.iter().zip(&points) {
        let got = depth_point_from_map(&detection.mask, &map).unwrap().unwrap();
        assert_eq!((f64::from(got.pixel.0), f64::from(got.pixel.1)), (expected.u, expected.v), "{}", detection.category);
        // depth_m from millimetres through f32: exact to the float's precision.
        assert!((got.depth_m - expected.depth_m).abs() < 1e-6, "{}: {} vs {}", detection.category, got.depth_m, expected.depth_m);
    }
}

/// A 64×48 image, K.json, and the object mask (columns 20..40, rows 15..25) as compressed RLE.
struct Inputs {
    dir: tempfile::TempDir,
    rle: String,
}

impl Inputs {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let rgb = RgbImage::from_fn(64, 48, |x, y| image::Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
        write_rgb_png(&dir.path().join("img.png"), &rgb).unwrap();
        std::fs::write(dir.path().join("K.json"), r#"{"fx": 60, "fy": 60, "cx": 31.5, "cy": 23.5}"#).unwrap();
        let mask: Vec<bool> = (0..64 * 48).map(|k| (20..40).contains(&(k % 64)) && (15..25).contains(&(k / 64))).collect();
        let rle = format!(r#"{{"size": [48, 64], "counts": "{}"}}"#, encode_counts_string(&runs_from_mask(&mask, 48, 64)));
        Self { dir, rle }
    }

    fn path(&self, name: &str) -> String {
        self.dir.path().join(name).display().to_string()
    }

    fn write(&self, name: &str, text: &str) -> String {
        std::fs::write(self.dir.path().join(name), text).unwrap();
        self.path(name)
    }

    /// `msos predict img.png` with these extra arguments must fail with exit code 1, name every
    /// needle, not panic and leave no output.
    fn assert_fails(&self, extra: &[&str], needles: &[&str]) {
        let (img, k, out) = (self.path("img.png"), self.path("K.json"), self.path("out"));
        let mut args = vec![img.as_str(), "--intrinsics", k.as_str(), "--out", out.as_str()];
        args.extend_from_slice(extra);
        let result = run(&args);
        let err = stderr(&result);
        assert_eq!(result.status.code(), Some(1), "{extra:?}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{extra:?}: stderr does not mention {needle:?}:\n{err}");
        }
        assert!(!err.contains("panicked"), "{err}");
        let left: Vec<_> = std::fs::read_dir(self.dir.path().join("out")).map(|d| d.map(|e| e.unwrap().file_name()).collect()).unwrap_or_default();
        assert!(left.is_empty(), "outputs left: {left:?}");
    }
}

#[test]
fn bad_coco_detections_are_named_with_their_index() {
    let inputs = Inputs::new();
    let good = inputs.rle.clone();
    let det = |fields: &str| format!(r#"{{"image_id": 1, "bbox": [20, 15, 20, 10], "score": 0.9, {fields}}}"#);
    let cases = [
        ("size.json", format!("[{}]", det(r#""category_id": 6, "segmentation": {"size": [480, 640], "counts": "0"}"#)), vec!["size.json", "detection 0", "[480, 640]", "64x48"]),
        ("rle.json", format!("[{}]", det(r#""category_id": 6, "segmentation": {"size": [48, 64], "counts": "Q~"}"#)), vec!["rle.json", "detection 0", "bad RLE"]),
        ("cocoid.json", format!("[{}, {}]", det(&format!(r#""category_id": 6, "segmentation": {good}"#)), det(&format!(r#""category_id": 47, "segmentation": {good}"#))), vec!["cocoid.json", "detection 1", "--category-ids coco"]),
        ("name.json", format!("[{}]", det(&format!(r#""category": "teapot", "segmentation": {good}"#))), vec!["name.json", "detection 0", "teapot"]),
        ("empty.json", format!("[{}]", det(r#""category_id": 6, "segmentation": []"#)), vec!["empty.json", "detection 0", "empty segmentation"]),
        ("outside.json", format!(r#"[{{"image_id": 1, "category_id": 6, "bbox": [70, 15, 20, 10], "segmentation": {good}}}]"#), vec!["outside.json", "detection 0", "outside the 64x48 image"]),
        ("two.json", format!(r#"[{{"image_id": 1, "category_id": 6, "segmentation": {good}}}, {{"image_id": 2, "category_id": 6, "segmentation": {good}}}]"#), vec!["two.json", "image ids 1, 2", "--image-id"]),
    ];
    for (name, text, needles) in &cases {
        let path = inputs.write(name, text);
        inputs.assert_fails(&["--detections", &path], needles);
    }
    // COCO ids with --category-ids coco: 47 is a cup (mug), accepted; an --image-id the file lacks is an error.
    let two = inputs.path("two.json");
    inputs.assert_fails(&["--detections", &two, "--image-id", "3"], &["two.json", "no image with image_id \"3\""]);
}

/// An own-format detections file whose mask cannot be read (missing, a folder, an empty path):
/// the error names the detections file, the detection and the mask file (found by the property
/// test `detection_files_never_panic_and_errors_name_the_file`: `"mask": ""` read the folder and
/// the error named only the folder).
#[test]
fn a_mask_that_cannot_be_read_is_named_with_its_detections_file() {
    let inputs = Inputs::new();
    std::fs::create_dir(inputs.dir.path().join("folder.png")).unwrap();
    let det = |mask: &str| format!(r#"{{"detections": [{{"category": "mug", "score": 0.8, "bbox": [20, 15, 39, 24], "mask": "{mask}"}}]}}"#);
    let cases = [
        ("missing.json", det("no_such_mask.png"), vec!["missing.json", "the mask of detection 0", "no_such_mask.png"]),
        ("folder.json", det("folder.png"), vec!["folder.json", "the mask of detection 0", "folder.png"]),
        ("blank.json", det(""), vec!["blank.json", "detection 0", "\"mask\" is empty"]),
    ];
    for (name, text, needles) in &cases {
        let path = inputs.write(name, text);
        inputs.assert_fails(&["--detections", &path], needles);
    }
}

#[test]
fn bad_sparse_depth_pngs_are_named() {
    let inputs = Inputs::new();
    let dets = inputs.write("dets.json", &format!(r#"[{{"image_id": 1, "category_id": 6, "segmentation": {}}}]"#, inputs.rle));
    write_depth_png(&inputs.dir.path().join("small.png"), &Depth16Image::new(32, 24)).unwrap();
    let small = inputs.path("small.png");
    inputs.assert_fails(&["--detections", &dets, "--sparse-depth", &small], &["small.png", "32x24 but the image is 64x48"]);
    let fake = inputs.write("fake.png", r#"{"points": []}"#);
    inputs.assert_fails(&["--detections", &dets, "--sparse-depth", &fake], &["fake.png", "not a PNG"]);
    GrayImage::from_pixel(64, 48, Luma([9])).save(inputs.dir.path().join("gray8.png")).unwrap();
    let gray8 = inputs.path("gray8.png");
    inputs.assert_fails(&["--detections", &dets, "--sparse-depth", &gray8], &["gray8.png", "16-bit grey"]);
    std::fs::copy(inputs.dir.path().join("small.png"), inputs.dir.path().join("png.json")).unwrap();
    let misnamed = inputs.path("png.json");
    inputs.assert_fails(&["--detections", &dets, "--sparse-depth", &misnamed], &["png.json", "is a PNG"]);
}

fn read_record(dir: &Path) -> PredictionFile {
    serde_json::from_str(&std::fs::read_to_string(dir.join("color.json")).unwrap()).unwrap()
}

/// Needs the models (the checkout's `models/`) and ONNX Runtime, like the other end-to-end
/// tests. The example from a COCO results file and depth.png (with the mug's depth removed)
/// gives the results of detections.json + sparse_depth.json, except that the mug keeps its RGB
/// result and says why. `--no-refine`: what is tested is the input plumbing, the same with or
/// without the mesh refinement.
#[test]
fn example_scene_from_coco_results_and_a_depth_png() {
    let dir = tempfile::tempdir().unwrap();
    let (mut depth, _) = read_depth_png(&example("depth.png")).unwrap();
    let mug = msos::io::png::read_mask_png(&example("masks/5_mug.png")).unwrap();
    for (d, m) in depth.iter_mut().zip(mug.as_raw()) {
        if *m != 0 {
            *d = 0;
        }
    }
    let depth_png = dir.path().join("depth_no_mug.png");
    write_depth_png(&depth_png, &depth).unwrap();

    let out_coco = dir.path().join("coco");
    let coco = data_path(&["coco", "example_results.json"]);
    let s = |p: &Path| p.display().to_string();
    let (image, k) = (s(&example("color.png")), s(&example("K.json")));
    let result = run(&[&image, "--intrinsics", &k, "--detections", &s(&coco), "--sparse-depth", &s(&depth_png), "--no-refine", "--out", &s(&out_coco)]);
    let code = result.status.code();
    assert!(code == Some(0) || code == Some(3), "exit {code:?}: {}", stderr(&result));
    let out_ours = dir.path().join("ours");
    let (dets, points) = (s(&example("detections.json")), s(&example("sparse_depth.json")));
    let reference = run(&[&image, "--intrinsics", &k, "--detections", &dets, "--sparse-depth", &points, "--no-refine", "--out", &s(&out_ours)]);
    assert_eq!(reference.status.code(), code, "{}", stderr(&reference));

    let (a, b) = (read_record(&out_coco), read_record(&out_ours));
    assert_eq!(a.objects.len(), 6);
    for (x, y) in a.objects.iter().zip(&b.objects) {
        assert_eq!((x.category.as_str(), x.bbox, x.mask_area_px), (y.category.as_str(), y.bbox, y.mask_area_px));
        assert!(x.rgb_od.requested, "{}", x.category);
        if x.category == "mug" {
            assert!(!x.rgb_od.applied && x.rgb_od.pixel.is_none(), "{:?}", x.rgb_od);
            assert!(x.rgb_od.reason.as_deref().is_some_and(|r| r.contains("no pixel of the mask has a depth reading")), "{:?}", x.rgb_od);
            continue;
        }
        assert_eq!((x.status, x.rgb_od.applied, x.rgb_od.pixel), (y.status, y.rgb_od.applied, y.rgb_od.pixel), "{}", x.category);
        if let (Some(p), Some(q)) = (x.rt, y.rt) {
            let diff = p.iter().flatten().zip(q.iter().flatten()).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
            // The depth PNG's reading goes through f32 millimetres → metres; JSON's is exact.
            assert!(diff < 1e-4, "{}: RT differs by {diff}", x.category);
        }
    }
    assert!(a.objects.iter().filter(|o| o.category != "mug").all(|o| o.status != StatusRecord::Ok || o.rgb_od.requested));
}
