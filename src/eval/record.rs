//! Benchmark records: one JSON object per image per line (JSON Lines), their validation and their
//! serialisation.
//!
//! # Schema (one line = one image)
//!
//! ```text
//! {"image_id": "scene_1/0000",
//!  "gt_class_ids": [int], "gt_RTs": [4x4], "gt_scales": [[sx,sy,sz]], "gt_handle_visibility": [0|1],
//!  "pred_class_ids": [int], "pred_scores": [float], "pred_RTs": [4x4], "pred_scales": [[sx,sy,sz]],
//!  optional, one entry per prediction, each a number or null (not measured):
//!  "pred_chamfer": [..], "pred_normal_consistency": [..],
//!  "pred_depth_rmse_m": [..], "pred_depth_rel": [..], "pred_depth_delta125": [..]}
//! ```
//!
//! * Class ids 1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug.
//! * `*_RTs`: camera_from_object `[[s·R | t], [0 0 0 1]]`, row-major, metres, OpenCV camera frame;
//!   s is the metric box diagonal. The last row must be exactly `0 0 0 1`.
//! * `*_scales`: box extents in the normalised object frame (metric box = s · scales), > 0.
//! * `gt_handle_visibility`: 0/1 (or false/true); only read for mugs.
//! * The optional per-prediction fields carry shape and depth quality measured by whoever produced
//!   the record, against the GT object it matched; the evaluation only averages them per class
//!   ([`super::object_metrics`]). `pred_chamfer` and `pred_normal_consistency` are what
//!   [`crate::geometry::shape::shape_metrics`] returns for the predicted and GT metric meshes
//!   (chamfer-L2 in m², normal consistency in [0, 1]), `pred_depth_rmse_m` in metres,
//!   `pred_depth_rel` (mean |Δd|/d) and
//!   `pred_depth_delta125` (fraction of object pixels with max(d/d̂, d̂/d) < 1.25) as
//!   [`super::depth::depth_metrics`] computes them.
//!
//! Lists in one record have equal lengths; empty lists are allowed; blank lines are skipped;
//! unknown fields are ignored (the converted NOCS pickles carry boxes and paths too). Rejected,
//! with the file, line and field named: malformed JSON, missing fields, lists of different
//! lengths, an RT that is not 4×4, whose last row is not exactly `0 0 0 1` or whose `s·R` is
//! singular, unknown class ids, extents ≤ 0, handle flags other than 0/1, and non-finite numbers
//! (`NaN`/`Infinity` tokens as Python writes them, or literals beyond f64). An image id seen
//! twice, in one file or across files, is rejected too.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix4, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::EvalError;
use crate::dataset::Category;
use crate::geometry::boxes::ObjectBox;

/// A ground-truth object of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    pub category: Category,
    pub object_box: ObjectBox,
    /// Whether the mug's handle is visible (the benchmark treats a hidden-handle mug as symmetric).
    /// Records may say 0 for other classes; the evaluation ignores it there.
    pub handle_visible: bool,
}

/// A predicted object of one image.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub category: Category,
    pub score: f64,
    pub object_box: ObjectBox,
    pub metrics: ObjectMetrics,
}

/// Optional per-object shape and depth quality carried by a prediction (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ObjectMetrics {
    pub chamfer: Option<f64>,
    pub normal_consistency: Option<f64>,
    pub depth_rmse_m: Option<f64>,
    pub depth_rel: Option<f64>,
    pub depth_delta125: Option<f64>,
}

impl ObjectMetrics {
    /// The fields in the order of [`ObjectMetrics::FIELD_NAMES`].
    pub fn values(&self) -> [Option<f64>; 5] {
        [self.chamfer, self.normal_consistency, self.depth_rmse_m, self.depth_rel, self.depth_delta125]
    }

    /// Record field names of the values, in order.
    pub const FIELD_NAMES: [&'static str; 5] =
        ["pred_chamfer", "pred_normal_consistency", "pred_depth_rmse_m", "pred_depth_rel", "pred_depth_delta125"];
}

/// One image: its ground truth and the predictions for it.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageRecord {
    pub image_id: String,
    pub ground_truth: Vec<GroundTruth>,
    pub predictions: Vec<Prediction>,
}

/// The records of one or more files, in file order then line order.
#[derive(Debug, Clone, Default)]
pub struct RecordSet {
    pub records: Vec<ImageRecord>,
}

/// Reads and validates JSON Lines records from one or more files, merged in the given order (shards
/// of one batch run can be evaluated together). An image id that appears twice is an error, since
/// it would count the image twice. No records at all is an error too.
pub fn read_records(paths: &[PathBuf]) -> Result<RecordSet, EvalError> {
    let mut texts = Vec::with_capacity(paths.len());
    for path in paths {
        let text = std::fs::read_to_string(path).map_err(|source| EvalError::Read { path: path.clone(), source })?;
        texts.push((path.clone(), text));
    }
    records_of_texts(&texts)
}

/// [`read_records`] over texts already read, each with the path its errors name (the Python
/// bindings give their records as one text named `records`).
pub fn records_of_texts(texts: &[(PathBuf, String)]) -> Result<RecordSet, EvalError> {
    let mut records = Vec::new();
    let mut seen: HashMap<String, (usize, usize)> = HashMap::new();
    for (file_index, (path, text)) in texts.iter().enumerate() {
        for (line, record) in parse_records_with_lines(text, path)? {
            if let Some(&(first_file, first_line)) = seen.get(&record.image_id) {
                return Err(EvalError::DuplicateImage {
                    path: path.clone(),
                    line,
                    image_id: record.image_id,
                    first_path: texts[first_file].0.clone(),
                    first_line,
                });
            }
            seen.insert(record.image_id.clone(), (file_index, line));
            records.push(record);
        }
    }
    if records.is_empty() {
        let names: Vec<String> = texts.iter().map(|(p, _)| p.display().to_string()).collect();
        return Err(EvalError::NoRecords(names.join(", ")));
    }
    Ok(RecordSet { records })
}

/// Parses the records of one file's text; `path` only names the file in errors. Lines are parsed
/// in parallel; the error reported is the one on the first bad line.
pub fn parse_records(text: &str, path: &Path) -> Result<Vec<ImageRecord>, EvalError> {
    Ok(parse_records_with_lines(text, path)?.into_iter().map(|(_, r)| r).collect())
}

fn parse_records_with_lines(text: &str, path: &Path) -> Result<Vec<(usize, ImageRecord)>, EvalError> {
    let lines: Vec<(usize, &str)> =
        text.split('\n').enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty()).collect();
    let parsed: Vec<Result<(usize, ImageRecord), EvalError>> =
        lines.par_iter().map(|&(line, text)| parse_line(text, path, line).map(|r| (line, r))).collect();
    parsed.into_iter().collect()
}

impl ImageRecord {
    /// The record as one line of the schema above (no trailing newline); floats are written in
    /// their shortest exact form, so reading the line back gives the same record.
    pub fn to_json_line(&self) -> Result<String, EvalError> {
        let rt = |b: &ObjectBox| -> [[f64; 4]; 4] { std::array::from_fn(|r| std::array::from_fn(|c| b.camera_from_object[(r, c)])) };
        let scales = |b: &ObjectBox| [b.extents.x, b.extents.y, b.extents.z];
        let metric = |k: usize| -> Option<Vec<Option<f64>>> {
            let values: Vec<Option<f64>> = self.predictions.iter().map(|p| p.metrics.values()[k]).collect();
            values.iter().any(Option::is_some).then_some(values)
        };
        let out = RecordOut {
            image_id: &self.image_id,
            gt_class_ids: self.ground_truth.iter().map(|g| g.category.class_id()).collect(),
            gt_rts: self.ground_truth.iter().map(|g| rt(&g.object_box)).collect(),
            gt_scales: self.ground_truth.iter().map(|g| scales(&g.object_box)).collect(),
            gt_handle_visibility: self.ground_truth.iter().map(|g| u8::from(g.handle_visible)).collect(),
            pred_class_ids: self.predictions.iter().map(|p| p.category.class_id()).collect(),
            pred_scores: self.predictions.iter().map(|p| p.score).collect(),
            pred_rts: self.predictions.iter().map(|p| rt(&p.object_box)).collect(),
            pred_scales: self.predictions.iter().map(|p| scales(&p.object_box)).collect(),
            pred_chamfer: metric(0),
            pred_normal_consistency: metric(1),
            pred_depth_rmse_m: metric(2),
            pred_depth_rel: metric(3),
            pred_depth_delta125: metric(4),
        };
        serde_json::to_string(&out).map_err(|e| EvalError::InvalidInput(format!("cannot serialise record: {e}")))
    }
}

#[derive(Serialize)]
struct RecordOut<'a> {
    image_id: &'a str,
    gt_class_ids: Vec<u8>,
    #[serde(rename = "gt_RTs")]
    gt_rts: Vec<[[f64; 4]; 4]>,
    gt_scales: Vec<[f64; 3]>,
    gt_handle_visibility: Vec<u8>,
    pred_class_ids: Vec<u8>,
    pred_scores: Vec<f64>,
    #[serde(rename = "pred_RTs")]
    pred_rts: Vec<[[f64; 4]; 4]>,
    pred_scales: Vec<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pred_chamfer: Option<Vec<Option<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pred_normal_consistency: Option<Vec<Option<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pred_depth_rmse_m: Option<Vec<Option<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pred_depth_rel: Option<Vec<Option<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pred_depth_delta125: Option<Vec<Option<f64>>>,
}

/// Parses and validates one line.
pub fn parse_line(text: &str, path: &Path, line: usize) -> Result<ImageRecord, EvalError> {
    match serde_json::from_str::<RawRecord>(text) {
        Ok(raw) => validate(raw, &Context { path, line }),
        Err(err) => Err(explain_parse_error(text, &err, path, line)),
    }
}

struct Context<'a> {
    path: &'a Path,
    line: usize,
}

impl Context<'_> {
    fn field(&self, field: impl Into<String>, message: impl Into<String>) -> EvalError {
        EvalError::Field { path: self.path.to_path_buf(), line: self.line, field: field.into(), message: message.into() }
    }
}

/// A JSON boolean or number, for the 0/1 handle visibility flags.
#[derive(Deserialize)]
#[serde(untagged)]
enum Flag {
    Bool(bool),
    Number(f64),
}

#[derive(Deserialize)]
struct RawRecord {
    image_id: String,
    gt_class_ids: Vec<f64>,
    #[serde(rename = "gt_RTs")]
    gt_rts: Vec<Vec<Vec<f64>>>,
    gt_scales: Vec<Vec<f64>>,
    gt_handle_visibility: Vec<Flag>,
    pred_class_ids: Vec<f64>,
    pred_scores: Vec<f64>,
    #[serde(rename = "pred_RTs")]
    pred_rts: Vec<Vec<Vec<f64>>>,
    pred_scales: Vec<Vec<f64>>,
    #[serde(default)]
    pred_chamfer: Option<Vec<Option<f64>>>,
    #[serde(default)]
    pred_normal_consistency: Option<Vec<Option<f64>>>,
    #[serde(default)]
    pred_depth_rmse_m: Option<Vec<Option<f64>>>,
    #[serde(default)]
    pred_depth_rel: Option<Vec<Option<f64>>>,
    #[serde(default)]
    pred_depth_delta125: Option<Vec<Option<f64>>>,
}

fn validate(raw: RawRecord, cx: &Context<'_>) -> Result<ImageRecord, EvalError> {
    let n_gt = raw.gt_class_ids.len();
    check_len(cx, "gt_RTs", raw.gt_rts.len(), "gt_class_ids", n_gt)?;
    check_len(cx, "gt_scales", raw.gt_scales.len(), "gt_class_ids", n_gt)?;
    check_len(cx, "gt_handle_visibility", raw.gt_handle_visibility.len(), "gt_class_ids", n_gt)?;
    let n_pred = raw.pred_class_ids.len();
    check_len(cx, "pred_scores", raw.pred_scores.len(), "pred_class_ids", n_pred)?;
    check_len(cx, "pred_RTs", raw.pred_rts.len(), "pred_class_ids", n_pred)?;
    check_len(cx, "pred_scales", raw.pred_scales.len(), "pred_class_ids", n_pred)?;
    let extras = [
        ("pred_chamfer", &raw.pred_chamfer),
        ("pred_normal_consistency", &raw.pred_normal_consistency),
        ("pred_depth_rmse_m", &raw.pred_depth_rmse_m),
        ("pred_depth_rel", &raw.pred_depth_rel),
        ("pred_depth_delta125", &raw.pred_depth_delta125),
    ];
    for (name, values) in extras {
        if let Some(values) = values {
            check_len(cx, name, values.len(), "pred_class_ids", n_pred)?;
            for (i, v) in values.iter().enumerate() {
                if let Some(v) = v {
                    check_finite(cx, format!("{name}[{i}]"), *v)?;
                }
            }
        }
    }
    let mut ground_truth = Vec::with_capacity(n_gt);
    for i in 0..n_gt {
        let handle_visible = match raw.gt_handle_visibility[i] {
            Flag::Bool(b) => b,
            Flag::Number(0.0) => false,
            Flag::Number(1.0) => true,
            Flag::Number(x) => {
                return Err(cx.field(format!("gt_handle_visibility[{i}]"), format!("must be 0 or 1, got {x}")));
            }
        };
        ground_truth.push(GroundTruth {
            category: category(cx, format!("gt_class_ids[{i}]"), raw.gt_class_ids[i])?,
            object_box: object_box(cx, "gt", i, &raw.gt_rts[i], &raw.gt_scales[i])?,
            handle_visible,
        });
    }
    let extra = |values: &Option<Vec<Option<f64>>>, i: usize| values.as_ref().and_then(|v| v[i]);
    let mut predictions = Vec::with_capacity(n_pred);
    for i in 0..n_pred {
        predictions.push(Prediction {
            category: category(cx, format!("pred_class_ids[{i}]"), raw.pred_class_ids[i])?,
            score: check_finite(cx, format!("pred_scores[{i}]"), raw.pred_scores[i])?,
            object_box: object_box(cx, "pred", i, &raw.pred_rts[i], &raw.pred_scales[i])?,
            metrics: ObjectMetrics {
                chamfer: extra(&raw.pred_chamfer, i),
                normal_consistency: extra(&raw.pred_normal_consistency, i),
                depth_rmse_m: extra(&raw.pred_depth_rmse_m, i),
                depth_rel: extra(&raw.pred_depth_rel, i),
                depth_delta125: extra(&raw.pred_depth_delta125, i),
            },
        });
    }
    Ok(ImageRecord { image_id: raw.image_id, ground_truth, predictions })
}

fn check_len(cx: &Context<'_>, field: &str, len: usize, reference: &str, expected: usize) -> Result<(), EvalError> {
    if len == expected {
        Ok(())
    } else {
        Err(cx.field(field, format!("has {len} entries but `{reference}` has {expected}")))
    }
}

fn check_finite(cx: &Context<'_>, field: String, value: f64) -> Result<f64, EvalError> {
    if value.is_finite() { Ok(value) } else { Err(cx.field(field, format!("not a finite number ({value})"))) }
}

fn category(cx: &Context<'_>, field: String, id: f64) -> Result<Category, EvalError> {
    let known = if id.fract() == 0.0 && (0.0..=255.0).contains(&id) { Category::from_class_id(id as u8) } else { None };
    known.ok_or_else(|| {
        cx.field(field, format!("unknown class id {id} (1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug)"))
    })
}

fn object_box(cx: &Context<'_>, side: &str, i: usize, rt: &[Vec<f64>], scales: &[f64]) -> Result<ObjectBox, EvalError> {
    let rt_field = format!("{side}_RTs[{i}]");
    if rt.len() != 4 || rt.iter().any(|row| row.len() != 4) {
        let shape: Vec<usize> = rt.iter().map(Vec::len).collect();
        return Err(cx.field(rt_field, format!("must be a 4x4 matrix, got rows of lengths {shape:?}")));
    }
    let mut m = Matrix4::zeros();
    for (r, row) in rt.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            m[(r, c)] = check_finite(cx, format!("{rt_field}[{r}][{c}]"), v)?;
        }
    }
    if rt[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(cx.field(rt_field, format!("last row must be exactly [0, 0, 0, 1], got {:?}", rt[3])));
    }
    let det = m.fixed_view::<3, 3>(0, 0).determinant();
    if !(det.abs() > 0.0 && det.is_finite()) {
        return Err(cx.field(rt_field, format!("the 3x3 block s·R is singular (det = {det}): not a similarity")));
    }
    let scales_field = format!("{side}_scales[{i}]");
    if scales.len() != 3 {
        return Err(cx.field(scales_field, format!("must have 3 extents, got {}", scales.len())));
    }
    for (k, &v) in scales.iter().enumerate() {
        check_finite(cx, format!("{scales_field}[{k}]"), v)?;
        if v <= 0.0 {
            return Err(cx.field(format!("{scales_field}[{k}]"), format!("extents must be positive, got {v}")));
        }
    }
    Ok(ObjectBox { camera_from_object: m, extents: Vector3::new(scales[0], scales[1], scales[2]) })
}

/// Turns a serde error into a message naming the line; a NaN/Infinity token or a number that
/// overflows f64 (which JSON parsers reject as syntax) becomes a field error naming the field.
fn explain_parse_error(text: &str, err: &serde_json::Error, path: &Path, line: usize) -> EvalError {
    if let Some((field, token)) = find_non_finite(text) {
        return EvalError::Field {
            path: path.to_path_buf(),
            line,
            field,
            message: format!("not a finite number ({token})"),
        };
    }
    let message = err.to_string();
    let message = match message.rfind(" at line ") {
        Some(at) => format!("{} (column {})", &message[..at], err.column()),
        None => message,
    };
    EvalError::Malformed { path: path.to_path_buf(), line, message }
}

const SENTINEL: &str = "@@msos-non-finite@@:";

/// Finds the first non-finite number token (`NaN`, `Infinity`, `-Infinity`, or a literal beyond
/// f64's range) outside strings and returns its field path (`pred_RTs[0][1][2]`) and the token.
/// Such tokens are replaced by marker strings, so the line parses and the marker can be located.
fn find_non_finite(text: &str) -> Option<(String, String)> {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len() + 32);
    let (mut i, mut copied, mut in_string, mut escaped) = (0, 0, false, false);
    while i < bytes.len() {
        let c = bytes[i];
        if in_string {
            in_string = escaped || c != b'"';
            escaped = !escaped && c == b'\\';
            i += 1;
            continue;
        }
        if c == b'"' {
            in_string = true;
            i += 1;
            continue;
        }
        let rest = &text[i..];
        let (len, non_finite) = if let Some(t) = ["-Infinity", "Infinity", "NaN"].iter().find(|t| rest.starts_with(*t)) {
            (t.len(), true)
        } else if c == b'-' || c.is_ascii_digit() {
            let len = rest.bytes().take_while(|b| b.is_ascii_digit() || b"+-.eE".contains(b)).count();
            (len, rest[..len].parse::<f64>().is_ok_and(f64::is_infinite))
        } else {
            (rest.chars().next().map_or(1, char::len_utf8), false)
        };
        if non_finite {
            out.push_str(&text[copied..i]);
            out.push_str(&format!("\"{SENTINEL}{}\"", &rest[..len]));
            copied = i + len;
        }
        i += len;
    }
    if copied == 0 {
        return None;
    }
    out.push_str(&text[copied..]);
    let value: serde_json::Value = serde_json::from_str(&out).ok()?;
    sentinel_path(&value, String::new())
}

fn sentinel_path(value: &serde_json::Value, path: String) -> Option<(String, String)> {
    match value {
        serde_json::Value::String(s) => s.strip_prefix(SENTINEL).map(|token| (path, token.to_string())),
        serde_json::Value::Array(items) => {
            items.iter().enumerate().find_map(|(i, v)| sentinel_path(v, format!("{path}[{i}]")))
        }
        serde_json::Value::Object(map) => map.iter().find_map(|(k, v)| {
            let child = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
            sentinel_path(v, child)
        }),
        _ => None,
    }
}
