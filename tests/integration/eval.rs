//! `msos eval` against the reference evaluation's numbers (tests/data/eval, from the project's
//! shared fixtures): every cell of every expected file in all three IoU modes, the per-pair
//! details, the 3D IoU functions, bad input, and the command line end to end.

use std::path::{Path, PathBuf};

use msos::dataset::Category;
use msos::eval::matching::{match_class, pose_error};
use msos::eval::record::{ObjectMetrics, parse_line};
use msos::eval::report::{text_table, to_json};
use msos::eval::{EvalConfig, EvalError, evaluate, read_records};
use msos::geometry::boxes::{
    IouMode, ObjectBox, benchmark_iou, box_volume, intersection_volume_oriented, iou_aabb, iou_legacy, iou_oriented,
};
use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use crate::common::{data_path, msos_bin};

const CASES: [&str; 2] = ["small", "edge_missing_class"];

fn expected_file(case: &str, mode: IouMode) -> PathBuf {
    let suffix = match mode {
        IouMode::Legacy => "",
        IouMode::Aabb => "_aabb",
        IouMode::Oriented => "_oriented",
    };
    data_path(&["eval", &format!("{case}.expected{suffix}.json")])
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Compares every number of `expected` (recursively) with `actual` within `tol`; null must meet
/// null (NaN). Keys that only describe the expected file's provenance are skipped.
fn compare(actual: &Value, expected: &Value, path: &str, tol: f64, mismatches: &mut Vec<String>) {
    match expected {
        Value::Object(map) => {
            for (key, value) in map {
                if ["case", "reference", "variant", "nocs_reference"].contains(&key.as_str()) {
                    continue;
                }
                match actual.get(key) {
                    Some(a) => compare(a, value, &format!("{path}.{key}"), tol, mismatches),
                    None => mismatches.push(format!("{path}.{key}: missing")),
                }
            }
        }
        Value::Array(items) => match actual.as_array() {
            Some(a) if a.len() == items.len() => {
                for (i, (x, y)) in a.iter().zip(items).enumerate() {
                    compare(x, y, &format!("{path}[{i}]"), tol, mismatches);
                }
            }
            _ => mismatches.push(format!("{path}: array length differs")),
        },
        Value::Number(n) => match actual.as_f64() {
            Some(a) if (a - n.as_f64().unwrap()).abs() <= tol => {}
            _ => mismatches.push(format!("{path}: {actual} vs {n}")),
        },
        other => {
            if actual != other {
                mismatches.push(format!("{path}: {actual} vs {other}"));
            }
        }
    }
}

fn count_numbers(v: &Value) -> usize {
    match v {
        Value::Array(a) => a.iter().map(count_numbers).sum(),
        Value::Object(m) => m.values().map(count_numbers).sum(),
        Value::Number(_) | Value::Null => 1,
        _ => 0,
    }
}

#[test]
fn every_cell_of_every_expected_file_is_reproduced() {
    for case in CASES {
        let records = read_records(&[data_path(&["eval", &format!("{case}.jsonl")])]).unwrap();
        for mode in IouMode::ALL {
            let result = evaluate(&records.records, &EvalConfig::with_mode(mode)).unwrap();
            let actual: Value = serde_json::from_str(&to_json(&result).unwrap()).unwrap();
            let expected = read_json(&expected_file(case, mode));
            let mut mismatches = Vec::new();
            compare(&actual, &expected, "", 1e-9, &mut mismatches);
            assert!(mismatches.is_empty(), "{case} {mode}: {} mismatches, first {:?}", mismatches.len(), &mismatches[..mismatches.len().min(5)]);
            // The comparison really covered the tables (101 + 62×22 cells per row, 7 rows).
            assert!(count_numbers(&expected["pose_aps"]) == 7 * 62 * 22 && count_numbers(&expected["iou_aps"]) == 7 * 101);
        }
    }
}

#[test]
fn edge_case_nan_and_zero_rules() {
    let records = read_records(&[data_path(&["eval", "edge_missing_class.jsonl"])]).unwrap();
    let result = evaluate(&records.records, &EvalConfig::with_mode(IouMode::Legacy)).unwrap();
    // can: neither GT nor predictions → 0; laptop: predictions without GT → NaN, and so the mean.
    assert_eq!(result.iou_aps[3][25], 0.0);
    assert!(result.iou_aps[4][25].is_nan() && result.iou_aps[6][25].is_nan());
    // The laptop never passes the IoU gate, so its pose AP is 0, not NaN.
    assert_eq!(result.pose_ap(4, 10, 21), 0.0);
    let table = text_table(&result);
    assert!(table.contains("3D IoU: legacy") && table.contains("n/a"), "{table}");
}

#[test]
fn small_details_are_reproduced_pair_by_pair() {
    let config = EvalConfig::with_mode(IouMode::Legacy);
    let records = read_records(&[data_path(&["eval", "small.jsonl"])]).unwrap().records;
    let details = std::fs::read_to_string(data_path(&["eval", "small.details.jsonl"])).unwrap();
    let mut checked_pairs = 0;
    for (line, record) in details.lines().zip(&records) {
        let d: Value = serde_json::from_str(line).unwrap();
        assert_eq!(d["image_id"], record.image_id.as_str());
        let classes = d["classes"].as_array().unwrap();
        let present: Vec<Category> = Category::ALL.into_iter().filter(|&c| match_class(record, c, &config).is_some()).collect();
        assert_eq!(present.len(), classes.len(), "{}", record.image_id);
        for c in classes {
            let category = Category::from_class_id(c["class_id"].as_u64().unwrap() as u8).unwrap();
            let m = match_class(record, category, &config).unwrap();
            let ids = |v: &Value| -> Vec<usize> { v.as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect() };
            assert_eq!(m.gt_indices, ids(&c["gt_indices"]));
            assert_eq!(m.pred_indices, ids(&c["pred_indices_by_score"]));
            let used: Vec<usize> = m
                .gt_indices
                .iter()
                .map(|&j| usize::from(category != Category::Mug || record.ground_truth[j].handle_visible))
                .collect();
            assert_eq!(used, ids(&c["gt_handle_visibility_used"]));
            let n_gt = m.gt_indices.len();
            for (i, row) in c["iou_f32"].as_array().unwrap().iter().enumerate() {
                for (j, v) in row.as_array().unwrap().iter().enumerate() {
                    let expected = v.as_f64().unwrap() as f32;
                    let actual = m.iou[i * n_gt + j];
                    assert!((actual - expected).abs() <= 2.0 * f32::EPSILON, "{} iou [{i}][{j}]: {actual} vs {expected}", record.image_id);
                    checked_pairs += 1;
                }
            }
            for (i, row) in c["rt_err_deg_cm"].as_array().unwrap().iter().enumerate() {
                for (j, v) in row.as_array().unwrap().iter().enumerate() {
                    let p = &record.predictions[m.pred_indices[i]].object_box.camera_from_object;
                    let g = &record.ground_truth[m.gt_indices[j]].object_box.camera_from_object;
                    let e = pose_error(p, g, m.gt_symmetric[j]);
                    let (deg, cm) = (v[0].as_f64().unwrap(), v[1].as_f64().unwrap());
                    assert!((e.rotation_deg - deg).abs() < 1e-6, "{} deg [{i}][{j}]: {} vs {deg}", record.image_id, e.rotation_deg);
                    assert!((e.translation_cm - cm).abs() < 1e-9, "{} cm [{i}][{j}]: {} vs {cm}", record.image_id, e.translation_cm);
                }
            }
            let matches = |v: &Value| -> Vec<Option<usize>> {
                v.as_array().unwrap().iter().map(|x| usize::try_from(x.as_i64().unwrap()).ok()).collect()
            };
            for (key, expected) in c["iou_matches"].as_object().unwrap() {
                let t: f64 = key.parse().unwrap();
                let got = m.iou_matching(t);
                assert_eq!(got.pred_to_gt, matches(&expected["pred_to_gt"]), "{} iou {t}", record.image_id);
                assert_eq!(got.gt_to_pred, matches(&expected["gt_to_pred"]), "{} iou {t}", record.image_id);
                // The all-threshold bit flags agree with the single-threshold matching.
                let t_index = config.iou_thresholds.iter().position(|&x| x == t).unwrap();
                for (k, p) in got.pred_to_gt.iter().enumerate() {
                    assert_eq!(m.iou_matched(k, t_index), p.is_some());
                }
            }
            let pose = &c["pose"];
            let kept_preds: Vec<usize> = m.pose_preds.iter().map(|&k| m.pred_indices[k]).collect();
            let kept_gts: Vec<usize> = m.pose_gts.iter().map(|&k| m.gt_indices[k]).collect();
            assert_eq!(kept_preds, ids(&pose["kept_pred_indices"]));
            assert_eq!(kept_gts, ids(&pose["kept_gt_indices"]));
            for (deg, cm) in [(5.0, 2.0), (5.0, 5.0), (10.0, 2.0), (10.0, 5.0), (10.0, 10.0), (10.0, 100.0), (360.0, 10.0)] {
                let key = format!("{deg}deg{cm}cm");
                let got = m.pose_matching(deg, cm);
                assert_eq!(got.pred_to_gt, matches(&pose[&key]["pred_to_gt"]), "{} pose {key}", record.image_id);
                let d = config.degree_thresholds.iter().position(|&x| x == deg).unwrap();
                let s = config.shift_thresholds_cm.iter().position(|&x| x == cm).unwrap();
                for (k, p) in got.pred_to_gt.iter().enumerate() {
                    assert_eq!(m.pose_matched(k, d, s), p.is_some(), "{} flags {key}", record.image_id);
                }
            }
        }
    }
    assert!(checked_pairs >= 26, "only {checked_pairs} IoU pairs checked");
}

fn similarity_box(scale: f64, rotation: &Matrix3<f64>, t: Vector3<f64>, extents: Vector3<f64>) -> ObjectBox {
    let mut m = Matrix4::identity();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(rotation * scale));
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
    ObjectBox { camera_from_object: m, extents }
}

#[test]
fn readme_laptop_table_legacy_and_aabb() {
    let r = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    let extents = Vector3::new(0.698005, 0.488603, 0.523504);
    let t = Vector3::new(0.10, -0.05, 0.80);
    let base = similarity_box(0.3, &r, t, extents);
    let rows = [
        (similarity_box(0.3, &r, t + Vector3::new(0.02, 0.0, 0.0), extents), 0.9504, 0.8256),
        (similarity_box(0.3, &r, t + Vector3::new(0.0, 0.02, 0.0), extents), 0.8685, 0.7599),
        (similarity_box(0.3, &r, t + Vector3::new(0.0, 0.0, 0.02), extents), 0.8292, 0.7741),
        (similarity_box(0.3, &r, t + Vector3::new(0.05, 0.0, 0.0), extents), 0.9310, 0.6145),
        (similarity_box(0.33, &r, t, extents), 0.8635, 0.7513),
    ];
    for (moved, legacy, aabb) in rows {
        assert_eq!(format!("{:.4}", iou_legacy(&moved, &base)), format!("{legacy:.4}"));
        assert_eq!(format!("{:.4}", iou_aabb(&moved, &base)), format!("{aabb:.4}"));
        // For these axis-aligned boxes the oriented IoU is the aabb one.
        assert!((iou_oriented(&moved, &base) - iou_aabb(&moved, &base)).abs() < 1e-12);
    }
}

fn random_box(rng: &mut ChaCha8Rng, centre: Vector3<f64>, spread: f64) -> ObjectBox {
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    ));
    let rotation: Rotation3<f64> = q.to_rotation_matrix();
    let jitter = Vector3::new(rng.random_range(-spread..spread), rng.random_range(-spread..spread), rng.random_range(-spread..spread));
    let extents = Vector3::new(rng.random_range(0.3..1.0), rng.random_range(0.3..1.0), rng.random_range(0.3..1.0));
    similarity_box(rng.random_range(0.15..0.3), rotation.matrix(), centre + jitter, extents)
}

#[test]
fn oriented_iou_bounds_and_symmetry() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let centre = Vector3::new(0.0, 0.0, 0.8);
    for _ in 0..500 {
        let (a, b) = (random_box(&mut rng, centre, 0.08), random_box(&mut rng, centre, 0.08));
        let o = iou_oriented(&a, &b);
        assert!((0.0..=1.0).contains(&o), "{o}");
        assert!((o - iou_oriented(&b, &a)).abs() < 1e-12);
        // A∩B lies inside AABB(A)∩AABB(B), so the oriented intersection volume never exceeds the
        // aabb one. (The IoUs themselves are not ordered: the aabb union is larger too; a box
        // against itself turned by a few degrees has oriented IoU > aabb IoU.)
        let aabb_iou = iou_aabb(&a, &b);
        let aabb_union_part = |x: &ObjectBox| {
            let c = msos::geometry::boxes::corners_in_camera(x);
            let lo = c.iter().fold(Vector3::repeat(f64::INFINITY), |m, p| m.inf(&p.coords));
            let hi = c.iter().fold(Vector3::repeat(f64::NEG_INFINITY), |m, p| m.sup(&p.coords));
            (hi - lo).product()
        };
        let (va, vb) = (aabb_union_part(&a), aabb_union_part(&b));
        let aabb_intersection = aabb_iou * (va + vb) / (1.0 + aabb_iou);
        assert!(intersection_volume_oriented(&a, &b) <= aabb_intersection + 1e-12);
    }
    // Oriented ≤ aabb does not hold for IoUs in general; the counterexample:
    let a = similarity_box(0.3, &Matrix3::identity(), centre, Vector3::new(0.5, 0.5, 0.5));
    let turned = Rotation3::from_axis_angle(&Vector3::y_axis(), 5f64.to_radians());
    let b = similarity_box(0.3, turned.matrix(), centre, Vector3::new(0.5, 0.5, 0.5));
    assert!(iou_oriented(&a, &b) > iou_aabb(&a, &b));
}

#[test]
fn oriented_iou_agrees_with_monte_carlo() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let centre = Vector3::new(0.05, -0.02, 0.9);
    let samples = 200_000;
    for _ in 0..6 {
        let (a, b) = (random_box(&mut rng, centre, 0.05), random_box(&mut rng, centre, 0.05));
        // Uniform points in box a (through its own affine map), counted inside box b.
        let b_inverse = b.camera_from_object.try_inverse().unwrap();
        let mut inside = 0usize;
        for _ in 0..samples {
            let local = Vector3::new(rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5))
                .component_mul(&a.extents);
            let p = a.camera_from_object.transform_point(&local.into());
            let q = b_inverse.transform_point(&p);
            if (0..3).all(|k| q[k].abs() <= b.extents[k] / 2.0) {
                inside += 1;
            }
        }
        let fraction = inside as f64 / samples as f64;
        let estimate = fraction * box_volume(&a);
        let sigma = (fraction * (1.0 - fraction) / samples as f64).sqrt() * box_volume(&a);
        let exact = intersection_volume_oriented(&a, &b);
        assert!((estimate - exact).abs() <= 4.0 * sigma + 1e-12, "MC {estimate} ± {sigma}, exact {exact}");
    }
}

#[test]
fn symmetric_classes_take_the_best_turn_about_the_prediction_y_axis() {
    // A can's box turned 90° about its own y axis has the same IoU with the GT as unturned only
    // because the maximum over the 20 turns (steps of 18°) finds the 90° = 5 steps turn back.
    let extents = Vector3::new(0.4, 0.9, 0.6);
    let gt = similarity_box(0.2, &Matrix3::identity(), Vector3::new(0.0, 0.0, 0.7), extents);
    let turned = Rotation3::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    let pred = similarity_box(0.2, turned.matrix(), Vector3::new(0.0, 0.0, 0.7), extents);
    for mode in IouMode::ALL {
        assert!(benchmark_iou(mode, &pred, &gt, false) < 0.9);
        assert!((benchmark_iou(mode, &pred, &gt, true) - 1.0).abs() < 1e-9, "{mode}");
    }
}

/// A valid one-image record as a JSON value, to break in the bad-input tests.
fn valid_record() -> Value {
    let text = std::fs::read_to_string(data_path(&["eval", "small.jsonl"])).unwrap();
    serde_json::from_str(text.lines().nth(1).unwrap()).unwrap()
}

fn write_lines(dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

/// Writes a file whose line 2 is `bad` (line 1 valid) and returns its path and the error
/// reading it.
fn error_for(bad: &str) -> (PathBuf, String) {
    let dir = tempfile::tempdir().unwrap();
    let mut first = valid_record();
    first["image_id"] = "ok/0000".into();
    let path = write_lines(dir.path(), "results.jsonl", &[first.to_string(), bad.to_string()]);
    let err = read_records(std::slice::from_ref(&path)).unwrap_err();
    (path, err.to_string())
}

#[test]
fn bad_input_errors_name_file_line_and_field() {
    let mutate = |f: &dyn Fn(&mut Value)| {
        let mut v = valid_record();
        f(&mut v);
        v.to_string()
    };
    let cases: Vec<(String, &str, &str)> = vec![
        ("{\"image_id\": \"x\", ".to_string(), "malformed", ""),
        (mutate(&|v| v.as_object_mut().unwrap().remove("pred_scores").map(|_| ()).unwrap()), "missing field `pred_scores`", ""),
        (mutate(&|v| v["pred_scores"].as_array_mut().unwrap().push(0.5.into())), "has 4 entries", "pred_scores"),
        (mutate(&|v| v["gt_RTs"][1][3][2] = 0.5.into()), "last row must be exactly", "gt_RTs[1]"),
        (mutate(&|v| v["pred_class_ids"][0] = 7.into()), "unknown class id 7", "pred_class_ids[0]"),
        (mutate(&|v| v["pred_class_ids"][0] = 0.into()), "unknown class id 0", "pred_class_ids[0]"),
        (mutate(&|v| v["pred_RTs"][2].as_array_mut().unwrap().pop().map(|_| ()).unwrap()), "4x4", "pred_RTs[2]"),
        (mutate(&|v| v["gt_scales"][0][1] = (-1.0).into()), "positive", "gt_scales[0][1]"),
        (mutate(&|v| v["gt_handle_visibility"][0] = 3.into()), "0 or 1", "gt_handle_visibility[0]"),
        (mutate(&|v| v["pred_chamfer"] = serde_json::json!([0.1])), "has 1 entries", "pred_chamfer"),
        (mutate(&|v| v["pred_RTs"][0] = serde_json::json!([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1]])), "singular", "pred_RTs[0]"),
    ];
    for (line, message, field) in cases {
        let (path, err) = error_for(&line);
        let location = format!("{}:2:", path.display());
        assert!(err.contains(&location), "no file:line in {err:?}");
        assert!(err.contains(message), "{err:?} lacks {message:?}");
        assert!(err.contains(&format!("`{field}`")) || field.is_empty(), "{err:?} lacks field {field:?}");
    }
    // Non-finite numbers: JSON has no NaN, but Python's json writes NaN / Infinity tokens; and a
    // literal past f64's range. Each is named by its field.
    let text = valid_record().to_string();
    let nan = text.replacen("0.96", "NaN", 1);
    let (_, err) = error_for(&nan);
    assert!(err.contains(":2: field `pred_scores[0]`: not a finite number (NaN)"), "{err}");
    let inf = text.replacen("[0.2,", "[-Infinity,", 1);
    let (_, err) = error_for(&inf);
    assert!(err.contains("field `gt_RTs[0][0][0]`: not a finite number (-Infinity)"), "{err}");
    let huge = text.replacen("0.96", "1e999", 1);
    let (_, err) = error_for(&huge);
    assert!(err.contains("field `pred_scores[0]`: not a finite number (1e999)"), "{err}");
}

#[test]
fn shards_merge_and_duplicates_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(data_path(&["eval", "small.jsonl"])).unwrap();
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let a = write_lines(dir.path(), "a.jsonl", &lines[..5]);
    let b = write_lines(dir.path(), "b.jsonl", &lines[5..]);
    let merged = read_records(&[a.clone(), b]).unwrap();
    let whole = read_records(&[data_path(&["eval", "small.jsonl"])]).unwrap();
    assert_eq!(merged.records, whole.records);
    let err = read_records(&[a.clone(), a]).unwrap_err();
    assert!(matches!(err, EvalError::DuplicateImage { line: 1, .. }), "{err}");
    let empty = write_lines(dir.path(), "empty.jsonl", &[]);
    assert!(matches!(read_records(&[empty]), Err(EvalError::NoRecords(_))));
}

#[test]
fn records_round_trip_and_object_metrics_are_summarised() {
    let mut v = valid_record();
    v["pred_chamfer"] = serde_json::json!([0.002, null, 0.004]);
    v["pred_depth_rmse_m"] = serde_json::json!([0.01, 0.03, null]);
    let record = parse_line(&v.to_string(), Path::new("x.jsonl"), 1).unwrap();
    let again = parse_line(&record.to_json_line().unwrap(), Path::new("x.jsonl"), 1).unwrap();
    assert_eq!(record, again);
    assert_eq!(record.predictions[1].metrics, ObjectMetrics { depth_rmse_m: Some(0.03), ..Default::default() });
    let result = evaluate(std::slice::from_ref(&record), &EvalConfig::default()).unwrap();
    let summary = &result.object_metrics;
    assert!(summary.any());
    // Predictions of this record: bowl (0.002, 0.01), mug (-, 0.03), can (0.004, -).
    let (bowl, can, mug) = (&summary.rows[1], &summary.rows[3], &summary.rows[5]);
    assert_eq!((bowl[0].count, bowl[0].mean), (1, 0.002));
    assert_eq!((mug[2].count, mug[2].mean), (1, 0.03));
    assert_eq!(can[2].count, 0);
    assert!((summary.rows[6][0].mean - 0.003).abs() < 1e-15);
    let json: Value = serde_json::from_str(&to_json(&result).unwrap()).unwrap();
    assert_eq!(json["object_metrics"]["bowl"]["chamfer"]["count"], 1);
    assert!(text_table(&result).contains("shape and depth"));
}

#[test]
fn cli_writes_the_expected_json_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.json");
    let plots = dir.path().join("plots");
    let status = msos_bin()
        .args(["eval", data_path(&["eval", "small.jsonl"]).to_str().unwrap(), "--iou", "legacy", "--json"])
        .arg(&out)
        .arg("--plots")
        .arg(&plots)
        .output()
        .unwrap();
    assert_eq!(status.status.code(), Some(0), "{}", String::from_utf8_lossy(&status.stderr));
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("3D IoU: legacy") && stdout.contains("10°10cm"), "{stdout}");
    let mut mismatches = Vec::new();
    compare(&read_json(&out), &read_json(&expected_file("small", IouMode::Legacy)), "", 1e-9, &mut mismatches);
    assert!(mismatches.is_empty(), "{mismatches:?}");
    for name in ["ap_iou.png", "ap_rotation.png", "ap_translation.png", "ap_curves.png"] {
        let picture = image::open(plots.join(name)).unwrap();
        assert!(picture.width() >= 800 && picture.height() >= 600, "{name}");
    }
}

#[test]
fn cli_reports_a_malformed_file_with_exit_code_1() {
    let dir = tempfile::tempdir().unwrap();
    let path = write_lines(dir.path(), "broken.jsonl", &[valid_record().to_string(), "not json".into()]);
    let output = msos_bin().arg("eval").arg(&path).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains(&format!("{}:2:", path.display())) && stderr.contains("malformed"), "{stderr}");
    let help = msos_bin().args(["eval", "--help"]).output().unwrap();
    assert!(String::from_utf8_lossy(&help.stdout).contains("--iou <IOU>"));
}
