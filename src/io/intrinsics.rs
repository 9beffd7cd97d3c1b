//! Camera intrinsics files (`K.json`) and the `--intrinsics` argument (a preset name or a path).
//!
//! Two forms are read, each with an optional image size (`width` and `height` together, positive
//! integers):
//!
//! ```json
//! {"fx": 577.5, "fy": 577.5, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480}
//! {"K": [[577.5, 0, 319.5], [0, 577.5, 239.5], [0, 0, 1]]}
//! ```
//!
//! `K` must be 3×3 with zero skew, `K[1][0] = 0` and last row `0 0 1`; values are pixels in the
//! pixel-centre convention of [`crate::geometry::camera`]. Anything else is an error naming the
//! file and the problem: malformed JSON, a missing or non-numeric value (JSON has no NaN, and
//! `null` or a string such as `"NaN"` is rejected), a non-positive focal length, both forms at
//! once, or an unknown key (a `"distortion"` entry, say, must not be silently ignored: msos
//! models no distortion). [`write_intrinsics_json`] writes the first form, which reads back to
//! the same [`Intrinsics`].
//!
//! For a photo ([`photo_intrinsics`]), the intrinsics come from, in this order of choice: a
//! `K.json` or preset; the photo's EXIF (`--intrinsics exif`, [`super::exif`]); a horizontal
//! field of view (`--fov DEG`); and when nothing is given, the EXIF focal length if the photo has
//! one, else a guess: a 26 mm full-frame-equivalent focal length ([`GUESSED_FOCAL_35MM`]), the
//! main camera of most phones (≈ 0.75·max(W, H) at 4:3, a 67° horizontal field of view). Photos
//! without EXIF are mostly phone photos whose EXIF a messenger or a web upload stripped. Metric
//! sizes and depths scale with the focal length, so a guess always comes with a warning. EXIF,
//! the field of view and the guess put the principal point at the image centre.

use std::path::Path;

use serde_json::{Map, Value};

use super::exif::ExifCamera;
use super::IoError;
use crate::geometry::{ImageSize, Intrinsics};

/// The focal length of the guess, mm full-frame equivalent (see the module docs).
pub const GUESSED_FOCAL_35MM: f64 = 26.0;

/// How the user asked for a photo's intrinsics.
#[derive(Debug, Clone, PartialEq)]
pub enum IntrinsicsRequest {
    /// `--intrinsics SPEC`: a preset name or a `K.json` path ([`resolve_intrinsics`]).
    Spec(String),
    /// `--intrinsics exif`: the photo's EXIF, or an error.
    Exif,
    /// `--fov DEG`: the horizontal field of view, degrees.
    FovDeg(f64),
    /// Nothing given: EXIF when the photo has a focal length, else the guess (with a warning).
    Default,
}

/// Where a photo's intrinsics came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntrinsicsSource {
    /// A `K.json` file (its path is [`PhotoIntrinsics::detail`]).
    File,
    /// A preset (`camera`, `real`).
    Preset,
    /// The photo's EXIF focal length.
    Exif,
    /// `--fov DEG`.
    FieldOfView,
    /// The 26 mm-equivalent guess.
    Guessed,
}

impl IntrinsicsSource {
    /// The name recorded in the prediction JSON (`intrinsics_source`).
    pub fn name(self) -> &'static str {
        match self {
            Self::File => "file",
            Self::Preset => "preset",
            Self::Exif => "exif",
            Self::FieldOfView => "fov",
            Self::Guessed => "guessed",
        }
    }
}

/// A photo's intrinsics, where they came from, and the warning to show when they are a guess.
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoIntrinsics {
    /// Bound to the photo's size.
    pub intrinsics: Intrinsics,
    pub source: IntrinsicsSource,
    /// What the intrinsics were made from, for the user (`"EXIF FocalLengthIn35mmFilm"`).
    pub detail: String,
    /// Set when the intrinsics are a guess: print it, and record it.
    pub warning: Option<String>,
}

/// The intrinsics of a `width × height` photo with EXIF facts `exif` (see the module docs).
pub fn photo_intrinsics(request: &IntrinsicsRequest, size: ImageSize, exif: Option<&ExifCamera>) -> Result<PhotoIntrinsics, IoError> {
    let centred = |f: f64| {
        Intrinsics::new(f, f, (f64::from(size.width) - 1.0) / 2.0, (f64::from(size.height) - 1.0) / 2.0, Some(size))
            .map_err(|err| IoError::Invalid { path: "--intrinsics".into(), message: err.to_string() })
    };
    let from_exif = || exif.and_then(|e| e.focal_px(size.width, size.height));
    match request {
        IntrinsicsRequest::Spec(spec) => {
            let intrinsics = resolve_intrinsics(spec)?;
            if let Some(k) = intrinsics.size()
                && k != size
            {
                return Err(IoError::Invalid {
                    path: spec.into(),
                    message: format!("these intrinsics are for {}x{} images, but the image is {}x{}", k.width, k.height, size.width, size.height),
                });
            }
            let intrinsics = intrinsics
                .with_size(size)
                .map_err(|err| IoError::Invalid { path: spec.into(), message: format!("for the {}x{} image: {err}", size.width, size.height) })?;
            let source = if Intrinsics::preset(spec).is_some() { IntrinsicsSource::Preset } else { IntrinsicsSource::File };
            Ok(PhotoIntrinsics { intrinsics, source, detail: spec.clone(), warning: None })
        }
        IntrinsicsRequest::Exif => {
            let (f, tags) = from_exif().ok_or_else(|| IoError::Invalid {
                path: "--intrinsics exif".into(),
                message: if exif.is_some() {
                    "the photo's EXIF has neither FocalLengthIn35mmFilm nor FocalLength with FocalPlaneXResolution; give --intrinsics K.json or --fov DEG".to_owned()
                } else {
                    "the photo has no EXIF; give --intrinsics K.json or --fov DEG".to_owned()
                },
            })?;
            Ok(PhotoIntrinsics { intrinsics: centred(f)?, source: IntrinsicsSource::Exif, detail: tags.describe().to_owned(), warning: None })
        }
        IntrinsicsRequest::FovDeg(fov) => {
            if !(fov.is_finite() && *fov > 0.0 && *fov < 180.0) {
                return Err(IoError::Invalid { path: "--fov".into(), message: format!("{fov}° is not a horizontal field of view (0 < DEG < 180)") });
            }
            let f = f64::from(size.width) / 2.0 / (fov.to_radians() / 2.0).tan();
            Ok(PhotoIntrinsics { intrinsics: centred(f)?, source: IntrinsicsSource::FieldOfView, detail: format!("a {fov}° horizontal field of view"), warning: None })
        }
        IntrinsicsRequest::Default => match from_exif() {
            Some((f, tags)) => Ok(PhotoIntrinsics { intrinsics: centred(f)?, source: IntrinsicsSource::Exif, detail: tags.describe().to_owned(), warning: None }),
            None => {
                let guess = ExifCamera { focal_35mm: Some(GUESSED_FOCAL_35MM), ..ExifCamera::default() };
                let (f, _) = guess.focal_px(size.width, size.height).expect("a 35 mm equivalent always gives a focal length");
                let fov = 2.0 * (f64::from(size.width) / 2.0 / f).atan().to_degrees();
                Ok(PhotoIntrinsics {
                    intrinsics: centred(f)?,
                    source: IntrinsicsSource::Guessed,
                    detail: format!("a {GUESSED_FOCAL_35MM} mm full-frame-equivalent guess"),
                    warning: Some(format!(
                        "no intrinsics given and the photo has no EXIF focal length: guessed f = {f:.1} px (a {GUESSED_FOCAL_35MM} mm \
                         full-frame equivalent, a phone's main camera: {fov:.0}° across); metric sizes and depths scale with f, so give \
                         --intrinsics K.json or --fov DEG"
                    )),
                })
            }
        },
    }
}

const NAMED_KEYS: [&str; 4] = ["fx", "fy", "cx", "cy"];
const SIZE_KEYS: [&str; 2] = ["width", "height"];

/// Reads and validates a `K.json` file (see the module docs for the forms).
pub fn read_intrinsics_json(path: &Path) -> Result<Intrinsics, IoError> {
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    parse_intrinsics_json(&text, path)
}

/// Parses `K.json` text; `path` is only used to name the file in errors.
pub fn parse_intrinsics_json(text: &str, path: &Path) -> Result<Intrinsics, IoError> {
    parse(text).map_err(|message| IoError::Invalid { path: path.to_path_buf(), message })
}

/// The intrinsics an `--intrinsics` argument names: a preset ([`Intrinsics::PRESET_NAMES`]:
/// `camera` = CAMERA25, `real` = REAL275) or else the path of a `K.json` file.
pub fn resolve_intrinsics(spec: &str) -> Result<Intrinsics, IoError> {
    if let Some(preset) = Intrinsics::preset(spec) {
        return Ok(preset);
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(IoError::Invalid {
            path: path.to_path_buf(),
            message: format!(
                "neither an intrinsics preset ({}) nor an existing K.json file",
                Intrinsics::PRESET_NAMES.join(", ")
            ),
        });
    }
    read_intrinsics_json(path)
}

/// `K.json` text in the `fx/fy/cx/cy[/width/height]` form, ending in a newline. Values are
/// written in Rust's shortest round-trip notation, so reading the text back gives the same
/// intrinsics exactly.
pub fn write_intrinsics_json(intrinsics: &Intrinsics) -> String {
    // `Intrinsics` holds only finite values, so `{}` always prints a valid JSON number.
    let mut text = format!(
        "{{\n  \"fx\": {},\n  \"fy\": {},\n  \"cx\": {},\n  \"cy\": {}",
        intrinsics.fx(),
        intrinsics.fy(),
        intrinsics.cx(),
        intrinsics.cy()
    );
    if let Some(size) = intrinsics.size() {
        text.push_str(&format!(",\n  \"width\": {},\n  \"height\": {}", size.width, size.height));
    }
    text.push_str("\n}\n");
    text
}

fn parse(text: &str) -> Result<Intrinsics, String> {
    let value: Value = serde_json::from_str(text).map_err(|e| format!("malformed JSON: {e}"))?;
    let Value::Object(map) = value else {
        return Err(format!("expected a JSON object, got {}", describe(&value)));
    };
    if let Some(key) =
        map.keys().find(|k| !(k.as_str() == "K" || NAMED_KEYS.contains(&k.as_str()) || SIZE_KEYS.contains(&k.as_str())))
    {
        return Err(format!("unknown key {key:?} (expected fx, fy, cx, cy or K, and optionally width and height)"));
    }
    let has_named = NAMED_KEYS.iter().any(|k| map.contains_key(*k));
    let [fx, fy, cx, cy] = match map.get("K") {
        Some(_) if has_named => return Err("give either K or fx/fy/cx/cy, not both".into()),
        Some(k) => parse_matrix(k)?,
        None => {
            let mut values = [0.0; 4];
            for (slot, key) in values.iter_mut().zip(NAMED_KEYS) {
                let value = map.get(key).ok_or_else(|| format!("missing {key:?} (or give a 3×3 \"K\")"))?;
                *slot = number(key, value)?;
            }
            values
        }
    };
    let size = parse_size(&map)?;
    Intrinsics::new(fx, fy, cx, cy, size).map_err(|e| e.to_string())
}

/// `[fx, fy, cx, cy]` of a 3×3 `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
fn parse_matrix(k: &Value) -> Result<[f64; 4], String> {
    let rows = k.as_array().ok_or_else(|| format!("K must be a 3×3 array of rows, got {}", describe(k)))?;
    if rows.len() != 3 {
        return Err(format!("K must have 3 rows, got {}", rows.len()));
    }
    let mut m = [[0.0; 3]; 3];
    for (r, row) in rows.iter().enumerate() {
        let row = row.as_array().ok_or_else(|| format!("K row {r} must be an array, got {}", describe(row)))?;
        if row.len() != 3 {
            return Err(format!("K row {r} must have 3 entries, got {}", row.len()));
        }
        for (c, v) in row.iter().enumerate() {
            m[r][c] = number(&format!("K[{r}][{c}]"), v)?;
        }
    }
    if m[0][1] != 0.0 {
        return Err(format!("K[0][1] (skew) must be 0, got {}", m[0][1]));
    }
    if m[1][0] != 0.0 {
        return Err(format!("K[1][0] must be 0, got {}", m[1][0]));
    }
    if m[2] != [0.0, 0.0, 1.0] {
        return Err(format!("the last row of K must be [0, 0, 1], got {:?}", m[2]));
    }
    Ok([m[0][0], m[1][1], m[0][2], m[1][2]])
}

fn parse_size(map: &Map<String, Value>) -> Result<Option<ImageSize>, String> {
    let dimension = |key: &str, v: &Value| {
        v.as_u64()
            .and_then(|d| u32::try_from(d).ok())
            .ok_or_else(|| format!("{key} must be a positive integer, got {}", describe(v)))
    };
    match (map.get("width"), map.get("height")) {
        (None, None) => Ok(None),
        (Some(w), Some(h)) => Ok(Some(ImageSize::new(dimension("width", w)?, dimension("height", h)?))),
        _ => Err("width and height must be given together".into()),
    }
}

fn number(name: &str, value: &Value) -> Result<f64, String> {
    value
        .as_f64()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{name} must be a finite number, got {}", describe(value)))
}

/// A JSON value for an error message: numbers and short strings as written, others by kind.
fn describe(value: &Value) -> String {
    match value {
        Value::Null => "null".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) if s.chars().count() <= 20 => format!("the string {s:?}"),
        Value::String(_) => "a string".into(),
        Value::Array(a) => format!("an array of {}", a.len()),
        Value::Object(_) => "an object".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_temp(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn reads_both_forms() {
        let dir = tempfile::tempdir().unwrap();
        let named = write_temp(&dir, "a.json", r#"{"fx": 600, "fy": 610.5, "cx": 320.25, "cy": 240}"#);
        assert_eq!(read_intrinsics_json(&named).unwrap(), Intrinsics::new(600.0, 610.5, 320.25, 240.0, None).unwrap());
        let sized = write_temp(
            &dir,
            "b.json",
            r#"{"fx": 600, "fy": 610.5, "cx": 320.25, "cy": 240, "width": 641, "height": 481}"#,
        );
        assert_eq!(read_intrinsics_json(&sized).unwrap().size(), Some(ImageSize::new(641, 481)));
        let matrix = write_temp(
            &dir,
            "K.json",
            r#"{"K": [[591.0125, 0, 322.525], [0, 590.16775, 244.11084], [0, 0, 1]], "width": 640, "height": 480}"#,
        );
        assert_eq!(read_intrinsics_json(&matrix).unwrap(), Intrinsics::real275());
        let bare = write_temp(&dir, "c.json", r#"{"K": [[577.5, 0.0, 319.5], [0.0, 577.5, 239.5], [0.0, 0.0, 1.0]]}"#);
        assert_eq!(read_intrinsics_json(&bare).unwrap(), Intrinsics::new(577.5, 577.5, 319.5, 239.5, None).unwrap());
    }

    #[test]
    fn write_then_read_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        for k in [
            Intrinsics::camera25(),
            Intrinsics::real275(),
            Intrinsics::new(1.0 / 3.0, 1e-7, -12.125, 1e10, None).unwrap(),
        ] {
            let path = write_temp(&dir, "intrinsics.json", &write_intrinsics_json(&k));
            assert_eq!(read_intrinsics_json(&path).unwrap(), k);
        }
        assert_eq!(
            write_intrinsics_json(&Intrinsics::camera25()),
            "{\n  \"fx\": 577.5,\n  \"fy\": 577.5,\n  \"cx\": 319.5,\n  \"cy\": 239.5,\n  \"width\": 640,\n  \"height\": 480\n}\n"
        );
    }

    #[test]
    fn resolves_presets_and_paths() {
        assert_eq!(resolve_intrinsics("camera").unwrap(), Intrinsics::camera25());
        assert_eq!(resolve_intrinsics("real").unwrap(), Intrinsics::real275());
        let dir = tempfile::tempdir().unwrap();
        let path = write_temp(&dir, "K.json", &write_intrinsics_json(&Intrinsics::real275()));
        assert_eq!(resolve_intrinsics(path.to_str().unwrap()).unwrap(), Intrinsics::real275());
        let missing = dir.path().join("nope.json");
        match resolve_intrinsics(missing.to_str().unwrap()) {
            Err(IoError::Invalid { path, message }) => {
                assert_eq!(path, missing);
                assert!(message.contains("camera, real"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        // A folder exists but is no file: a read error naming it.
        assert!(matches!(resolve_intrinsics(dir.path().to_str().unwrap()), Err(IoError::Read { .. })));
    }

    #[test]
    fn every_problem_is_an_error_naming_the_file() {
        let k = |rows: &str| format!(r#"{{"K": {rows}}}"#);
        let cases: Vec<(String, &str)> = vec![
            (
                r#"{"fx": "NaN", "fy": 500, "cx": 320, "cy": 240}"#.into(),
                "fx must be a finite number, got the string \"NaN\"",
            ),
            (r#"{"fx": 500, "fy": null, "cx": 320, "cy": 240}"#.into(), "fy must be a finite number, got null"),
            (r#"{"fx": NaN, "fy": 500, "cx": 320, "cy": 240}"#.into(), "malformed JSON"),
            (r#"{"fx": 0, "fy": 500, "cx": 320, "cy": 240}"#.into(), "focal lengths must be positive"),
            (r#"{"fx": 500, "fy": -500, "cx": 320, "cy": 240}"#.into(), "focal lengths must be positive"),
            (r#"{"fx": 500, "fy": 500, "cx": 320}"#.into(), "missing \"cy\""),
            (r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240"#.into(), "malformed JSON"),
            ("".into(), "malformed JSON"),
            ("[500, 500, 320, 240]".into(), "expected a JSON object, got an array of 4"),
            (r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640}"#.into(), "together"),
            (
                r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640.5, "height": 480}"#.into(),
                "width must be a positive integer",
            ),
            (
                r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": -1}"#.into(),
                "height must be a positive integer",
            ),
            (r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 0, "height": 480}"#.into(), "non-empty"),
            (
                r#"{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "distortion": [0, 0, 0, 0]}"#.into(),
                "unknown key \"distortion\"",
            ),
            (r#"{"fx": 500, "K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]}"#.into(), "not both"),
            (k("[[500, 0, 320], [0, 500, 240]]"), "K must have 3 rows, got 2"),
            (k("[[500, 0, 320, 0], [0, 500, 240, 0], [0, 0, 1, 0]]"), "K row 0 must have 3 entries, got 4"),
            (k("[[500, 0, 320], 7, [0, 0, 1]]"), "K row 1 must be an array"),
            (k("[500, 0, 320, 0, 500, 240, 0, 0, 1]"), "K must have 3 rows, got 9"),
            (k("[500, 0, 320]"), "K row 0 must be an array, got 500"),
            (k("\"eye\""), "K must be a 3×3 array"),
            (k("[[500, 0.5, 320], [0, 500, 240], [0, 0, 1]]"), "skew"),
            (k("[[500, 0, 320], [1, 500, 240], [0, 0, 1]]"), "K[1][0] must be 0"),
            (k("[[500, 0, 320], [0, 500, 240], [0, 0, 2]]"), "last row of K must be [0, 0, 1]"),
            (k("[[500, 0, 320], [0, 500, 240], [0.1, 0, 1]]"), "last row of K"),
            (k("[[500, 0, 320], [0, null, 240], [0, 0, 1]]"), "K[1][1] must be a finite number, got null"),
            (k("[[-500, 0, 320], [0, 500, 240], [0, 0, 1]]"), "focal lengths must be positive"),
        ];
        let dir = tempfile::tempdir().unwrap();
        for (i, (text, needle)) in cases.iter().enumerate() {
            let path = write_temp(&dir, &format!("case{i}.json"), text);
            match read_intrinsics_json(&path) {
                Err(e @ IoError::Invalid { .. }) => {
                    let shown = e.to_string();
                    assert!(shown.starts_with(&path.display().to_string()), "{shown}");
                    assert!(shown.contains(needle), "case {i} {text}: {shown}");
                }
                other => panic!("case {i} {text}: expected an invalid-file error, got {other:?}"),
            }
        }
        let missing = dir.path().join("missing.json");
        assert!(matches!(read_intrinsics_json(&missing), Err(IoError::Read { path, .. }) if path == missing));
    }
}
