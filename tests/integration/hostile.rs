//! Hostile and odd inputs to `msos predict`, through the binary: every case either fails with
//! exit code 1, an error naming the file and the problem and no output file, or runs (exit 0, or
//! 3 with every failed object's reason). None panics. The whole matrix, with the cases of the
//! other test modules, is `tests/README.md`.
//!
//! The bombs run under an address-space limit (`RLIMIT_AS`, [`BOMB_MEMORY_LIMIT`]): a decoder that
//! believed the header would abort instead of erroring, and the test would see it.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Output;

use image::{ImageBuffer, Luma, Rgb, RgbImage};
use msos::io::prediction::{PredictionFile, StatusRecord};

use crate::common::{data_path, msos_bin, predict_example_with_models, shipped_models_dir, Inputs};

/// What a case must do.
enum Expect {
    /// Exit code 1, stderr holds each of these, no output file.
    Fails(&'static [&'static str]),
    /// Exit code 0 or 3; `img.json` is a readable record whose failed objects all have a reason.
    Runs,
}

/// The address space `msos predict` may take while it refuses a bomb (no model is loaded then).
const BOMB_MEMORY_LIMIT: u64 = 1 << 30;

fn predict(args: &[&str], memory_limit: Option<u64>) -> Output {
    let mut command = msos_bin();
    command.arg("predict").args(args).arg("--models").arg(shipped_models_dir());
    if let Some(bytes) = memory_limit {
        // SAFETY: setrlimit is async-signal-safe, and nothing else runs in the child before exec.
        unsafe {
            command.pre_exec(move || {
                let limit = libc::rlimit { rlim_cur: bytes, rlim_max: bytes };
                if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    command.output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs one case and checks it against `expect`; `case` names it in failures.
fn check(inputs: &Inputs, case: &str, args: &[&str], expect: &Expect, memory_limit: Option<u64>) {
    let out_dir = inputs.dir.path().join("out");
    let _ = std::fs::remove_dir_all(&out_dir);
    let out = predict(args, memory_limit);
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{case}: {err}");
    match expect {
        Expect::Fails(needles) => {
            assert_eq!(out.status.code(), Some(1), "{case}: {err}");
            for needle in *needles {
                assert!(err.contains(needle), "{case}: stderr does not mention {needle:?}:\n{err}");
            }
            inputs.assert_no_outputs();
        }
        Expect::Runs => {
            assert!(matches!(out.status.code(), Some(0 | 3)), "{case}: exit {:?}: {err}", out.status.code());
            let stem = Path::new(args[0]).file_stem().unwrap().to_string_lossy().into_owned();
            let json = out_dir.join(format!("{stem}.json"));
            let record: PredictionFile = serde_json::from_slice(&std::fs::read(&json).unwrap_or_else(|e| panic!("{case}: {}: {e}", json.display())))
                .unwrap_or_else(|e| panic!("{case}: {}: {e}", json.display()));
            for object in &record.objects {
                if object.status != StatusRecord::Ok {
                    assert!(object.reason.as_deref().is_some_and(|r| !r.is_empty()), "{case}: object {} failed without a reason", object.index);
                }
            }
            assert_eq!(out.status.code() == Some(3), record.objects.iter().any(|o| o.status != StatusRecord::Ok), "{case}: exit 3 iff an object failed");
        }
    }
}

/// CRC-32 of PNG chunks (ISO 3309, reflected, polynomial 0xEDB88320).
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { 0xEDB8_8320 ^ (crc >> 1) } else { crc >> 1 };
        }
    }
    !crc
}

fn png_chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut chunk = (data.len() as u32).to_be_bytes().to_vec();
    chunk.extend_from_slice(kind);
    chunk.extend_from_slice(data);
    let mut crc_input = kind.to_vec();
    crc_input.extend_from_slice(data);
    chunk.extend_from_slice(&crc32(&crc_input).to_be_bytes());
    chunk
}

/// A PNG whose header declares `width`×`height` (colour type 6 = RGBA, 8 bits) with valid CRCs,
/// followed by an empty zlib stream: the decoder must refuse it from the header alone.
fn png_declaring(width: u32, height: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 6, 0, 0, 0]);
    png.extend(png_chunk(b"IHDR", &ihdr));
    png.extend(png_chunk(b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]));
    png.extend(png_chunk(b"IEND", &[]));
    png
}

/// A valid JPEG (`Inputs`'s image) whose frame header (SOF0) is patched to declare
/// `width`×`height`: the decoder must refuse it from the header alone.
fn jpeg_declaring(jpeg: &[u8], width: u16, height: u16) -> Vec<u8> {
    let mut patched = jpeg.to_vec();
    let sof = patched.windows(2).position(|w| w == [0xFF, 0xC0]).expect("a baseline JPEG has an SOF0 marker");
    patched[sof + 5..sof + 7].copy_from_slice(&height.to_be_bytes());
    patched[sof + 7..sof + 9].copy_from_slice(&width.to_be_bytes());
    patched
}

/// `Inputs`'s image in other encodings, written beside it.
fn encodings(inputs: &Inputs) -> RgbImage {
    let rgb = image::open(inputs.path("img.png")).unwrap().to_rgb8();
    let dir = inputs.dir.path();
    rgb.save_with_format(dir.join("photo.jpg"), image::ImageFormat::Jpeg).unwrap();
    image::DynamicImage::ImageRgb8(rgb.clone()).to_luma8().save(dir.join("grey.png")).unwrap();
    image::DynamicImage::ImageRgb8(rgb.clone()).to_rgba8().save(dir.join("alpha.png")).unwrap();
    let rgb16: ImageBuffer<Rgb<u16>, Vec<u16>> = ImageBuffer::from_fn(64, 48, |x, y| {
        let p = rgb.get_pixel(x, y).0;
        Rgb([u16::from(p[0]) * 257, u16::from(p[1]) * 257, u16::from(p[2]) * 257])
    });
    rgb16.save(dir.join("rgb16.png")).unwrap();
    let grey16: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(64, 48, |x, _| Luma([x as u16 * 1000]));
    grey16.save(dir.join("depth16.png")).unwrap();
    rgb
}

#[test]
fn hostile_image_files_are_refused_with_their_problem_named() {
    let inputs = Inputs::new();
    encodings(&inputs);
    let (k, dets) = (inputs.path("K.json"), inputs.path("dets.json"));
    let png = std::fs::read(inputs.path("img.png")).unwrap();
    let jpeg = std::fs::read(inputs.path("photo.jpg")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &'static [&'static str])> = vec![
        ("zero-byte image", Vec::new(), &["empty.png", "empty (0 bytes)"]),
        ("truncated PNG", png[..png.len() / 2].to_vec(), &["truncated.png", "not a readable PNG"]),
        ("PNG cut after its header", png[..40].to_vec(), &["header_only.png", "not a readable PNG"]),
        ("truncated JPEG", jpeg[..jpeg.len() / 2].to_vec(), &["truncated.jpg", "not a readable JPEG"]),
        ("text under a .png name", b"hello, I am not an image".to_vec(), &["text.png", "not a PNG or JPEG"]),
        ("a GIF", b"GIF89a\x01\x00\x01\x00\x00\x00\x00;".to_vec(), &["anim.gif", "not supported"]),
        ("PNG declaring 100000 x 100000", png_declaring(100_000, 100_000), &["huge_side.png", "too large to decode"]),
        ("PNG bomb: 16384 x 16384 RGBA (1 GiB) in 70 bytes", png_declaring(16_384, 16_384), &["bomb.png", "too large to decode"]),
        ("JPEG declaring 65000 x 65000", jpeg_declaring(&jpeg, 65_000, 65_000), &["huge.jpg", "too large to decode"]),
    ];
    let names = ["empty.png", "truncated.png", "header_only.png", "truncated.jpg", "text.png", "anim.gif", "huge_side.png", "bomb.png", "huge.jpg"];
    for ((case, bytes, needles), name) in cases.into_iter().zip(names) {
        let path = inputs.dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let path = path.display().to_string();
        let out = inputs.out();
        check(&inputs, case, &[&path, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Fails(needles), Some(BOMB_MEMORY_LIMIT));
    }
    // 16-bit grey is refused: far more likely a depth map than a photo.
    let (depth16, out) = (inputs.path("depth16.png"), inputs.out());
    check(&inputs, "16-bit grey PNG", &[&depth16, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Fails(&["depth16.png", "16-bit grey"]), None);
}

#[test]
fn odd_but_valid_colour_inputs_run() {
    let inputs = Inputs::new();
    let rgb = encodings(&inputs);
    for name in ["palette.png", "cmyk.jpg"] {
        std::fs::copy(data_path(&["hostile", name]), inputs.dir.path().join(name)).unwrap();
    }
    // Each decodes to the image's pixels (exactly for lossless encodings, closely for JPEG).
    let grey_of = |p: &Rgb<u8>| image::DynamicImage::ImageRgb8(RgbImage::from_pixel(1, 1, *p)).to_luma8().get_pixel(0, 0).0[0];
    for (name, tolerance) in [("alpha.png", 0), ("rgb16.png", 0), ("palette.png", 40), ("photo.jpg", 24), ("cmyk.jpg", 40), ("grey.png", 0)] {
        let decoded = msos::io::photo::read_photo(&inputs.dir.path().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(decoded.dimensions(), (64, 48), "{name}");
        let worst = decoded
            .enumerate_pixels()
            .map(|(x, y, p)| {
                let want = rgb.get_pixel(x, y);
                if name == "grey.png" {
                    p.0.iter().map(|&v| v.abs_diff(grey_of(want))).max().unwrap()
                } else {
                    p.0.iter().zip(want.0).map(|(&a, b)| a.abs_diff(b)).max().unwrap()
                }
            })
            .max()
            .unwrap();
        assert!(worst <= tolerance, "{name}: a channel is {worst} off");
    }
    let (k, dets) = (inputs.path("K.json"), inputs.path("dets.json"));
    for name in ["grey.png", "alpha.png", "rgb16.png", "palette.png", "cmyk.jpg", "photo.jpg"] {
        let (path, out) = (inputs.path(name), inputs.out());
        check(&inputs, name, &[&path, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Runs, None);
    }
}

#[test]
fn a_one_pixel_image_runs_with_the_detector_and_with_a_detection() {
    let inputs = Inputs::new();
    msos::io::png::write_rgb_png(&inputs.dir.path().join("dot.png"), &RgbImage::from_pixel(1, 1, Rgb([200, 10, 10]))).unwrap();
    msos::io::png::write_gray_png(&inputs.dir.path().join("dot_mask.png"), &image::GrayImage::from_pixel(1, 1, Luma([255]))).unwrap();
    let k = inputs.write("K1.json", r#"{"fx": 1, "fy": 1, "cx": 0, "cy": 0}"#);
    let dets = inputs.write("dot_dets.json", r#"{"detections": [{"category": "can", "bbox": [0, 0, 0, 0], "mask": "dot_mask.png"}]}"#);
    let (img, out) = (inputs.path("dot.png"), inputs.out());
    check(&inputs, "1x1 image, the shipped detector", &[&img, "--intrinsics", &k, "--out", &out], &Expect::Runs, None);
    check(&inputs, "1x1 image, one detection", &[&img, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Runs, None);
}

#[test]
fn hostile_detections_are_refused_with_the_detection_named() {
    let inputs = Inputs::new();
    let (img, k) = (inputs.path("img.png"), inputs.path("K.json"));
    let ones = image::GrayImage::from_pixel(64, 48, Luma([255]));
    msos::io::png::write_gray_png(&inputs.dir.path().join("ones.png"), &ones).unwrap();
    let coco = |segmentation: &str, extra: &str| format!(r#"[{{"image_id": 1, "category_id": 6, "score": 0.9{extra}, "segmentation": {segmentation}}}]"#);
    let rle = |counts: &str| format!(r#"{{"size": [48, 64], "counts": {counts}}}"#);
    let nested = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let huge = format!(r#"{{"detections": "{}"}}"#, "a".repeat(100 << 20));
    let cases: Vec<(&str, String, &'static [&'static str])> = vec![
        ("zero-byte detections file", String::new(), &["case.json", "not a detections file"]),
        ("truncated detections file", r#"{"detections": [{"category": "mug", "bbox": [20, 15,"#.to_owned(), &["case.json", "not a detections file"]),
        ("100000-deep nesting", nested, &["case.json", "recursion limit"]),
        ("100 MB JSON of the wrong shape", huge, &["case.json", "not a detections file"]),
        ("bbox coordinate 1e999", r#"{"detections": [{"category": "mug", "bbox": [20, 15, 1e999, 24], "mask": "mask.png"}]}"#.to_owned(), &["case.json", "number out of range"]),
        ("bbox outside the image", r#"{"detections": [{"category": "mug", "bbox": [-90, -80, -70, -60], "mask": "mask.png"}]}"#.to_owned(), &["case.json", "detection 0"]),
        ("bbox inverted", r#"{"detections": [{"category": "mug", "bbox": [39, 24, 20, 15], "mask": "mask.png"}]}"#.to_owned(), &["case.json", "detection 0"]),
        ("score negative", r#"{"detections": [{"category": "mug", "score": -0.5, "bbox": [20, 15, 39, 24], "mask": "mask.png"}]}"#.to_owned(), &["case.json", "score"]),
        ("score above 1", r#"{"detections": [{"category": "mug", "score": 7, "bbox": [20, 15, 39, 24], "mask": "mask.png"}]}"#.to_owned(), &["case.json", "score"]),
        ("score a string \"NaN\"", r#"{"detections": [{"category": "mug", "score": "NaN", "bbox": [20, 15, 39, 24], "mask": "mask.png"}]}"#.to_owned(), &["case.json", "score"]),
        ("unknown NOCS class id 7", coco(&rle("[3072]"), "").replace("\"category_id\": 6", "\"category_id\": 7"), &["case.json", "7"]),
        ("category id negative", coco(&rle("[3072]"), "").replace("\"category_id\": 6", "\"category_id\": -6"), &["case.json", "detection 0", "-6"]),
        ("RLE counts summing to less than h*w", coco(&rle("[100, 20]"), ""), &["case.json", "detection 0"]),
        ("RLE counts summing to more than h*w", coco(&rle("[3000, 100]"), ""), &["case.json", "detection 0"]),
        ("RLE count overflowing u64", coco(&rle("[18446744073709551615, 18446744073709551615]"), ""), &["case.json", "detection 0"]),
        ("RLE count beyond u64", coco(&rle("[99999999999999999999999]"), ""), &["case.json", "detection 0", "not a non-negative integer"]),
        ("RLE size not the image's", coco(r#"{"size": [10, 10], "counts": [100]}"#, ""), &["case.json", "detection 0", "[10, 10] but the image is 64x48"]),
        ("compressed RLE string garbage", coco(&rle("\"\u{7f}\u{7f}!!\""), ""), &["case.json", "detection 0"]),
        ("compressed RLE whose runs overflow", coco(&rle("\"~~~~~~~~~~~~~~~~~~\""), ""), &["case.json", "detection 0"]),
        ("polygon of two points", coco("[[10, 10, 20, 20]]", ""), &["case.json", "detection 0"]),
        ("polygon far outside the image", coco("[[10, 10, 1e300, 20, 30, 40]]", ""), &["case.json", "detection 0"]),
        ("COCO bbox of zero width", coco(&rle("[3072]"), r#", "bbox": [10, 10, 0, 5]"#), &["case.json", "detection 0"]),
    ];
    for (case, text, needles) in cases {
        let dets = inputs.write("case.json", &text);
        let out = inputs.out();
        check(&inputs, case, &[&img, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Fails(needles), None);
    }
    // A mask of every pixel is an object like any other: it runs.
    let dets = inputs.write("all.json", r#"{"detections": [{"category": "laptop", "bbox": [0, 0, 63, 47], "mask": "ones.png"}]}"#);
    let out = inputs.out();
    check(&inputs, "mask of every pixel", &[&img, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Runs, None);
    let all_rle = inputs.write("all_rle.json", &coco(&rle("[0, 3072]"), ""));
    check(&inputs, "RLE of every pixel", &[&img, "--intrinsics", &k, "--detections", &all_rle, "--out", &out], &Expect::Runs, None);
}

#[test]
fn hostile_intrinsics_and_sparse_depth_are_refused() {
    let inputs = Inputs::new();
    let (img, dets) = (inputs.path("img.png"), inputs.path("dets.json"));
    for (case, text, needles) in [
        ("zero-byte K.json", "", &["case_K.json"][..]),
        ("truncated K.json", r#"{"fx": 60, "fy""#, &["case_K.json"][..]),
        ("negative focal length", r#"{"fx": -60, "fy": 60, "cx": 31.5, "cy": 23.5}"#, &["case_K.json", "focal"][..]),
        ("focal length 1e999", r#"{"fx": 1e999, "fy": 60, "cx": 31.5, "cy": 23.5}"#, &["case_K.json", "number out of range"][..]),
        ("principal point NaN as a string", r#"{"fx": 60, "fy": 60, "cx": "NaN", "cy": 23.5}"#, &["case_K.json", "cx"][..]),
        ("principal point far outside the image", r#"{"fx": 60, "fy": 60, "cx": -5000, "cy": 23.5}"#, &["case_K.json", "principal point"][..]),
        ("a key missing", r#"{"fx": 60, "fy": 60, "cx": 31.5}"#, &["case_K.json", "cy"][..]),
        ("a 3x3 matrix with a non-zero bottom row", r#"[[60, 0, 31.5], [0, 60, 23.5], [1, 0, 1]]"#, &["case_K.json"][..]),
    ] {
        let k = inputs.write("case_K.json", text);
        let out = inputs.out();
        check(&inputs, case, &[&img, "--intrinsics", &k, "--detections", &dets, "--out", &out], &Expect::Fails(needles), None);
    }
    let k = inputs.path("K.json");
    for (case, text, needles) in [
        ("zero-byte sparse depth", "", &["pts.json"][..]),
        ("negative depth", r#"{"points": [{"u": 30, "v": 20, "depth_m": -1.0}]}"#, &["pts.json", "depth_m"][..]),
        ("zero depth", r#"{"points": [{"u": 30, "v": 20, "depth_m": 0}]}"#, &["pts.json", "depth_m"][..]),
        ("depth 1e999", r#"{"points": [{"u": 30, "v": 20, "depth_m": 1e999}]}"#, &["pts.json", "number out of range"][..]),
        ("pixel coordinate NaN as a string", r#"{"points": [{"u": "NaN", "v": 20, "depth_m": 1.0}]}"#, &["pts.json"][..]),
        ("negative pixel coordinate", r#"{"points": [{"u": -3, "v": 20, "depth_m": 1.0}]}"#, &["pts.json", "outside the 64x48 image"][..]),
    ] {
        let pts = inputs.write("pts.json", text);
        let out = inputs.out();
        check(&inputs, case, &[&img, "--intrinsics", &k, "--detections", &dets, "--sparse-depth", &pts, "--out", &out], &Expect::Fails(needles), None);
    }
}

/// The shipped models in a temporary folder, with `nocs.onnx` replaced by `bytes`.
fn models_with_nocs(bytes: &[u8]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(shipped_models_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "onnx") {
            std::fs::copy(&path, dir.path().join(path.file_name().unwrap())).unwrap();
        }
    }
    std::fs::write(dir.path().join("nocs.onnx"), bytes).unwrap();
    dir
}

#[test]
fn broken_models_are_refused_at_load_or_fail_their_objects() {
    let shipped = std::fs::read(shipped_models_dir().join("nocs.onnx")).unwrap();
    let cases: Vec<(&str, Vec<u8>, &[&str])> = vec![
        ("zero-byte model", Vec::new(), &["nocs.onnx"]),
        ("truncated model", shipped[..shipped.len() / 2].to_vec(), &["nocs.onnx"]),
        ("garbage model", b"this is not a protobuf at all".repeat(10), &["nocs.onnx"]),
        ("a model of the wrong output shape", std::fs::read(data_path(&["hostile", "short_nocs.onnx"])).unwrap(), &["nocs.onnx", "nocs", "18"]),
    ];
    for (case, bytes, needles) in cases {
        let models = models_with_nocs(&bytes);
        let out = tempfile::tempdir().unwrap();
        let run = predict_example_with_models(models.path(), &out.path().join("out"), &[]);
        let err = stderr(&run);
        assert_eq!(run.status.code(), Some(1), "{case}: {err}");
        assert!(!err.contains("panicked"), "{case}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{case}: stderr does not mention {needle:?}:\n{err}");
        }
        assert!(!out.path().join("out").join("color.json").exists(), "{case}: an output was written");
    }
    // A model that returns NaN: the image fails, naming the model and the non-finite output;
    // nothing downstream sees a NaN, and no output is written.
    let models = models_with_nocs(&std::fs::read(data_path(&["hostile", "nan_nocs.onnx"])).unwrap());
    let out = tempfile::tempdir().unwrap();
    let run = predict_example_with_models(models.path(), &out.path().join("out"), &[]);
    let err = stderr(&run);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(err.contains("nocs.onnx") && err.contains("non-finite value (NaN)"), "{err}");
    assert!(!out.path().join("out").join("color.json").exists(), "an output was written");
}

#[test]
fn hostile_results_files_are_refused_by_eval_with_the_line_named() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(data_path(&["eval", "small.jsonl"])).unwrap();
    let first = good.lines().next().unwrap();
    let cases: Vec<(&str, String, &[&str])> = vec![
        ("zero-byte results", String::new(), &["results.jsonl", "no image records"]),
        ("a line that is not JSON", format!("{first}\nhello\n"), &["results.jsonl:2"]),
        ("a record cut short (a killed writer)", format!("{first}\n{}\n", &first[..first.len() / 2]), &["results.jsonl:2"]),
        ("a pose entry 1e999", format!("{}\n", first.replacen("-0.375", "1e999", 1)), &["results.jsonl:1"]),
        ("100000-deep nesting", format!("{}{}\n", "[".repeat(100_000), "]".repeat(100_000)), &["results.jsonl:1"]),
    ];
    for (case, text, needles) in cases {
        let path = dir.path().join("results.jsonl");
        std::fs::write(&path, text).unwrap();
        let json = dir.path().join("metrics.json");
        let run = msos_bin().arg("eval").arg(&path).args(["--iou", "legacy", "--json"]).arg(&json).output().unwrap();
        let err = stderr(&run);
        assert_eq!(run.status.code(), Some(1), "{case}: {err}");
        assert!(!err.contains("panicked"), "{case}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{case}: stderr does not mention {needle:?}:\n{err}");
        }
        assert!(!json.exists(), "{case}: metrics were written");
    }
}

/// `tests/README.md`'s matrix: at least 40 numbered cases, and every `module::test` it names is
/// a test function of that module.
#[test]
fn the_matrix_names_real_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("tests/README.md")).unwrap();
    let rows = readme.lines().filter(|l| l.strip_prefix("| ").and_then(|r| r.split(' ').next()).is_some_and(|n| n.starts_with(|c: char| c.is_ascii_digit()))).count();
    assert!(rows >= 40, "{rows} cases in the matrix");
    let mut named = 0;
    for token in readme.split('`').skip(1).step_by(2) {
        let Some((module, test)) = token.split_once("::") else { continue };
        if !module.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
            continue;
        }
        let source = std::fs::read_to_string(root.join("tests/integration").join(format!("{module}.rs"))).unwrap_or_else(|e| panic!("{token}: {e}"));
        assert!(source.contains(&format!("fn {test}(")), "tests/README.md names {token}, which is not a test");
        named += 1;
    }
    assert!(named >= rows, "{named} test names for {rows} cases");
}
