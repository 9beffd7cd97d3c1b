//! Photos as people have them: the EXIF orientation applied, intrinsics from EXIF
//! (`--intrinsics exif`, or by default), `--fov`, and without either a guessed focal length that
//! the user is told about (stderr and `STEM.json`). Fixtures: `tests/data/exif/` (its README
//! has the expected focal lengths). Needs ONNX Runtime and the shipped models (the detector runs).

use std::path::Path;
use std::process::Output;

use msos::io::photo::read_photo_file;
use msos::io::prediction::PredictionFile;

use crate::common::{data_path, msos_bin, Inputs};

fn predict(image: &Path, out: &Path, extra: &[&str]) -> Output {
    msos_bin().arg("predict").arg(image).arg("--out").arg(out).args(extra).output().unwrap()
}

fn record(out: &Path, stem: &str) -> PredictionFile {
    serde_json::from_slice(&std::fs::read(out.join(format!("{stem}.json"))).unwrap()).unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn the_exif_orientation_is_applied_to_the_pixels() {
    let inputs = Inputs::new();
    let raw = image::open(inputs.path("img.png")).unwrap().to_rgb8();
    let photo = read_photo_file(&data_path(&["exif", "phone_portrait.jpg"])).unwrap();
    assert_eq!((photo.orientation, photo.rgb.dimensions()), (6, (48, 64)));
    // Orientation 6: the stored image turned 90° clockwise; upright (x, y) is stored (y, 47 − x).
    let worst = photo
        .rgb
        .enumerate_pixels()
        .map(|(x, y, p)| p.0.iter().zip(raw.get_pixel(y, 47 - x).0).map(|(&a, b)| a.abs_diff(b)).max().unwrap())
        .max()
        .unwrap();
    assert!(worst <= 24, "a channel is {worst} off (JPEG at quality 95)");
    let flat = read_photo_file(&data_path(&["exif", "focal_plane.jpg"])).unwrap();
    assert_eq!((flat.orientation, flat.rgb.dimensions()), (1, (64, 48)));
    assert_eq!(read_photo_file(Path::new(&inputs.path("img.png"))).unwrap().exif, None);
}

/// One run: the photo, the flags, and the intrinsics its STEM.json must record.
struct Case<'a> {
    image: &'a Path,
    flags: &'a [&'a str],
    source: &'a str,
    fx: f64,
    cx: f64,
    cy: f64,
    /// A warning on stderr and in STEM.json.
    warned: bool,
}

#[test]
fn intrinsics_come_from_exif_the_field_of_view_or_a_stated_guess() {
    let dir = tempfile::tempdir().unwrap();
    let portrait = data_path(&["exif", "phone_portrait.jpg"]);
    let plane = data_path(&["exif", "focal_plane.jpg"]);
    let inputs = Inputs::new();
    let plain = Path::new(&inputs.path("img.png")).to_path_buf();
    let diagonal_26mm = |w: f64, h: f64| 26.0 * w.hypot(h) / 36f64.hypot(24.0);
    let cases = [
        Case { image: &portrait, flags: &["--intrinsics", "exif"], source: "exif", fx: diagonal_26mm(48.0, 64.0), cx: 23.5, cy: 31.5, warned: false },
        Case { image: &portrait, flags: &[], source: "exif", fx: diagonal_26mm(48.0, 64.0), cx: 23.5, cy: 31.5, warned: false },
        Case { image: &plane, flags: &[], source: "exif", fx: 262.5, cx: 31.5, cy: 23.5, warned: false },
        Case { image: &plain, flags: &["--fov", "90"], source: "fov", fx: 32.0, cx: 31.5, cy: 23.5, warned: false },
        Case { image: &plain, flags: &[], source: "guessed", fx: diagonal_26mm(64.0, 48.0), cx: 31.5, cy: 23.5, warned: true },
    ];
    for (k, Case { image, flags, source, fx, cx, cy, warned }) in cases.into_iter().enumerate() {
        let out = dir.path().join(format!("run{k}"));
        let run = predict(image, &out, flags);
        let err = stderr(&run);
        assert!(matches!(run.status.code(), Some(0 | 3)), "{flags:?}: {err}");
        let stem = image.file_stem().unwrap().to_str().unwrap();
        let rec = record(&out, stem);
        assert_eq!(rec.intrinsics_source, source, "{image:?} {flags:?}");
        assert!((rec.intrinsics.fx - fx).abs() < 1e-9 && rec.intrinsics.fy == rec.intrinsics.fx, "{flags:?}: fx {} vs {fx}", rec.intrinsics.fx);
        assert_eq!((rec.intrinsics.cx, rec.intrinsics.cy), (cx, cy), "{flags:?}");
        assert_eq!(err.contains("warning:") && err.contains("guessed f ="), warned, "{flags:?}: {err}");
        assert_eq!(!rec.warnings.is_empty(), warned, "{flags:?}: {:?}", rec.warnings);
    }
}

#[test]
fn bad_intrinsics_requests_are_named() {
    let inputs = Inputs::new();
    let plain = inputs.path("img.png");
    for (flags, code, needle) in [
        (vec!["--intrinsics", "exif"], 1, "has no EXIF"),
        (vec!["--fov", "0"], 1, "not a horizontal field of view"),
        (vec!["--fov", "180"], 1, "not a horizontal field of view"),
        (vec!["--fov", "60", "--intrinsics", "real"], 2, "cannot be used with"),
    ] {
        let run = predict(Path::new(&plain), Path::new(&inputs.out()), &flags);
        assert_eq!(run.status.code(), Some(code), "{flags:?}: {}", stderr(&run));
        assert!(stderr(&run).contains(needle), "{flags:?}: {}", stderr(&run));
        inputs.assert_no_outputs();
    }
}


/// The README's phone example (`examples/phone/IMG_0001.jpg`, made by
/// `scripts/make_phone_example.py`): the example scene stored turned, EXIF Orientation 6 and a
/// 31 mm equivalent, i.e. f = 573.19 px where the scene's K.json says 577.5. Upright and with
/// that focal length it must give the K.json run's objects, each depth scaled by the focal
/// lengths' ratio (Z = z_noce · f / τ) up to what JPEG does to the pixels.
#[test]
fn the_phone_example_gives_the_k_json_result_through_exif() {
    let example = |name: &str| Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name);
    let dir = tempfile::tempdir().unwrap();
    let detections = example("scene/detections.json");
    let detections = detections.to_str().unwrap();
    let phone = predict(&example("phone/IMG_0001.jpg"), &dir.path().join("phone"), &["--detections", detections, "--no-html"]);
    assert_eq!(phone.status.code(), Some(0), "{}", stderr(&phone));
    assert!(!stderr(&phone).contains("warning"), "EXIF has the focal length: nothing is guessed: {}", stderr(&phone));
    let k_json = example("scene/K.json");
    let reference = predict(&example("scene/color.png"), &dir.path().join("k"), &["--intrinsics", k_json.to_str().unwrap(), "--detections", detections, "--no-html"]);
    assert_eq!(reference.status.code(), Some(0), "{}", stderr(&reference));

    let (phone, reference) = (record(&dir.path().join("phone"), "IMG_0001"), record(&dir.path().join("k"), "color"));
    assert_eq!(phone.intrinsics_source, "exif");
    assert_eq!(phone.image_size, [640, 480], "upright");
    let f = 31.0 * 800.0 / 36f64.hypot(24.0);
    assert!((phone.intrinsics.fx - f).abs() < 1e-9 && (phone.intrinsics.cx - 319.5).abs() < 1e-9, "{:?}", phone.intrinsics);
    assert_eq!(phone.objects.len(), reference.objects.len());
    let ratio = f / reference.intrinsics.fx;
    for (a, b) in phone.objects.iter().zip(&reference.objects) {
        assert_eq!((a.category.as_str(), a.status), (b.category.as_str(), b.status));
        assert_eq!(a.tau, b.tau, "the same masks give the same crops");
        let scaled = a.network_depth_m.unwrap() / (b.network_depth_m.unwrap() * ratio);
        // JPEG (quality 95) moves the network's depth: at most 1.9 % (the bowl) with the MSOS
        // model before 2026-12-21's fine-tune, 4.0 % (the bowl again) with the shipped one. The
        // intrinsics check above is the exact one; this one catches a depth that ignores them.
        assert!((scaled - 1.0).abs() < 0.05, "{}: network depth {:?} vs {:?} × {ratio:.4}", a.category, a.network_depth_m, b.network_depth_m);
    }
}
