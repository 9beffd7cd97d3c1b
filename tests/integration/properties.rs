//! Property-based tests (proptest) of every reader and each geometry entry point: arbitrary
//! input never panics, errors name the input, and the geometry keeps its known answers.
//!
//! The readers get *mutated valid documents*: a valid file parsed to JSON, then one node
//! replaced by an arbitrary JSON value (extreme numbers, wrong types, nesting), removed, or the
//! text cut at an arbitrary byte. That reaches every validation branch far more often than random
//! bytes, which are almost all rejected by the JSON parser. Case counts are fixed
//! ([`CASES`]) and the runs seeded by proptest's deterministic default, so CI time is bounded
//! (a few seconds in all).

use std::path::Path;

use msos::dataset::gt::read_gt_file;
use msos::dataset::meta::parse_meta;
use msos::eval::record::parse_line;
use msos::geometry::camera::{ImageSize, Intrinsics};
use msos::geometry::cubify::{close_non_manifold, cubify};
use msos::geometry::mesh::TriMesh;
use msos::geometry::raster::{rasterize, RasterConfig};
use msos::geometry::similarity::{ransac_similarity, umeyama, RansacConfig};
use msos::geometry::voxel::VoxelGrid;
use msos::io::coco::{decode_counts_string, encode_counts_string, mask_from_runs, polygon_runs, runs_from_mask};
use msos::io::detections::{read_detections, DetectionOptions};
use msos::io::intrinsics::parse_intrinsics_json;
use msos::io::sparse_depth::read_sparse_depth;
use nalgebra::{Point3, Similarity3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use proptest::test_runner::Config;
use rand::{Rng as _, SeedableRng};
use serde_json::{json, Value};

/// Cases per property.
const CASES: u32 = 192;

fn config() -> Config {
    Config { cases: CASES, failure_persistence: None, ..Config::default() }
}

// ---------------------------------------------------------------------------------------------
// Arbitrary JSON and mutations of valid documents.

fn number() -> impl Strategy<Value = Value> {
    prop_oneof![
        prop::sample::select(vec![0.0, -0.0, -1.0, 1.0, 0.5, -0.5, 1e308, -1e308, 5e-324, 63.0, 64.0, 47.0, 48.0, 640.0, 1e20, 4294967296.0, 65535.5])
            .prop_map(|f| json!(f)),
        any::<i64>().prop_map(|i| json!(i)),
        any::<u64>().prop_map(|u| json!(u)),
        (-100.0f64..1000.0).prop_map(|f| json!(f)),
    ]
}

fn text() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec!["", "mug", "cup", "bottle", "teapot", "NaN", "inf", "-1", "0000", "mask.png", "/", "..", "\u{0}", "🙂", "~~~~~~~~", "0k0"])
            .prop_map(str::to_owned),
        prop::collection::vec(any::<char>(), 0..10).prop_map(|c| c.into_iter().collect()),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "fx", "fy", "cx", "cy", "K", "width", "height", "detections", "category", "category_id", "score", "bbox", "mask", "segmentation",
            "size", "counts", "image_id", "points", "u", "v", "depth_m", "images", "annotations", "categories", "id", "name", "file_name",
        ])
        .prop_map(str::to_owned),
        text(),
    ]
}

fn json_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![Just(Value::Null), any::<bool>().prop_map(Value::Bool), number(), text().prop_map(Value::String)];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(Value::Array),
            prop::collection::vec((key(), inner), 0..4).prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// One change to a valid document.
#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the node with this index (in a depth-first listing, root excluded) by a value.
    Replace(usize, Value),
    /// Remove the node with this index from its parent.
    Remove(usize),
    /// Add a key with a value to the object node with this index (or the root).
    Insert(usize, String, Value),
    /// Cut the serialised text at this byte (rounded down to a character boundary).
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), json_value()).prop_map(|(i, v)| Mutation::Replace(i, v)),
        1 => any::<usize>().prop_map(Mutation::Remove),
        1 => (any::<usize>(), key(), json_value()).prop_map(|(i, k, v)| Mutation::Insert(i, k, v)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
    ]
}

/// JSON pointers of every node below the root, depth first.
fn pointers(value: &Value, at: String, out: &mut Vec<String>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                let p = format!("{at}/{}", k.replace('~', "~0").replace('/', "~1"));
                out.push(p.clone());
                pointers(v, p, out);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                let p = format!("{at}/{i}");
                out.push(p.clone());
                pointers(v, p, out);
            }
        }
        _ => {}
    }
}

fn split_pointer(pointer: &str) -> (&str, String) {
    let cut = pointer.rfind('/').unwrap();
    (&pointer[..cut], pointer[cut + 1..].replace("~1", "/").replace("~0", "~"))
}

/// The document's text after `mutation`.
fn mutate(doc: &Value, mutation: &Mutation) -> String {
    let mut doc = doc.clone();
    let mut all = Vec::new();
    pointers(&doc, String::new(), &mut all);
    match mutation {
        Mutation::Replace(i, value) if !all.is_empty() => *doc.pointer_mut(&all[i % all.len()]).unwrap() = value.clone(),
        Mutation::Remove(i) if !all.is_empty() => {
            let (parent, last) = split_pointer(&all[i % all.len()]);
            match doc.pointer_mut(parent).unwrap() {
                Value::Object(map) => {
                    map.remove(&last);
                }
                Value::Array(items) => {
                    items.remove(last.parse::<usize>().unwrap());
                }
                _ => unreachable!("a parent is an object or an array"),
            }
        }
        Mutation::Insert(i, key, value) => {
            let objects: Vec<String> = std::iter::once(String::new()).chain(all.iter().cloned()).filter(|p| doc.pointer(p).is_some_and(Value::is_object)).collect();
            if let Some(Value::Object(map)) = doc.pointer_mut(&objects[i % objects.len()]) {
                map.insert(key.clone(), value.clone());
            }
        }
        Mutation::Truncate(at) => {
            let text = doc.to_string();
            let mut cut = at % (text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_owned();
        }
        _ => {}
    }
    doc.to_string()
}

/// `err` (a reader's error with its sources) must name `name`.
fn assert_names(err: &dyn std::error::Error, name: &str) -> Result<(), TestCaseError> {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(s) = source {
        text.push_str(&format!(": {s}"));
        source = s.source();
    }
    prop_assert!(text.contains(name), "the error does not name {name}: {text}");
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Readers.

/// A 64×48 frame's folder: the image size, a mask PNG of a 20×10 block and its COCO RLE.
struct Folder {
    dir: tempfile::TempDir,
    counts: Vec<u64>,
}

fn folder() -> Folder {
    let dir = tempfile::tempdir().unwrap();
    let mask = image::GrayImage::from_fn(64, 48, |x, y| image::Luma([u8::from((20..40).contains(&x) && (15..25).contains(&y)) * 255]));
    msos::io::png::write_gray_png(&dir.path().join("mask.png"), &mask).unwrap();
    // COCO RLE is column-major.
    let column_major: Vec<bool> = (0..64 * 48).map(|k| (20..40).contains(&(k / 48)) && (15..25).contains(&(k % 48))).collect();
    Folder { dir, counts: runs_from_mask(&column_major, 48, 64) }
}

fn detection_documents(counts: &[u64]) -> Vec<Value> {
    vec![
        json!({"detections": [{"category": "mug", "score": 0.8, "bbox": [20, 15, 39, 24], "mask": "mask.png"}, {"category": 2, "bbox": [0, 0, 9, 9], "mask": "mask.png"}]}),
        json!([{"image_id": 1, "category_id": 6, "score": 0.9, "bbox": [20.0, 15.0, 20.0, 10.0], "segmentation": {"size": [48, 64], "counts": counts}}]),
        json!([{"image_id": "img", "category": "bowl", "segmentation": {"size": [48, 64], "counts": encode_counts_string(counts)}}]),
        json!([{"image_id": 3, "category_id": 1, "segmentation": [[20.0, 15.0, 39.0, 15.0, 39.0, 24.0, 20.0, 24.0]]}]),
        json!({"images": [{"id": 1, "file_name": "img.png", "width": 64, "height": 48}],
               "annotations": [{"id": 1, "image_id": 1, "category_id": 47, "bbox": [20, 15, 20, 10], "segmentation": [[20, 15, 39, 15, 39, 24]], "area": 100, "iscrowd": 0}],
               "categories": [{"id": 47, "name": "cup"}]}),
    ]
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn detection_files_never_panic_and_errors_name_the_file(doc in 0usize..5, m in mutation()) {
        let folder = folder();
        let text = mutate(&detection_documents(&folder.counts)[doc], &m);
        let path = folder.dir.path().join("dets.json");
        std::fs::write(&path, &text).unwrap();
        let options = DetectionOptions { image_file_name: Some("img.png".into()), ..DetectionOptions::default() };
        match read_detections(&path, 64, 48, &options) {
            Ok(read) => {
                for d in &read.detections {
                    prop_assert_eq!(d.mask.len(), 64 * 48);
                    prop_assert!((0.0..=1.0).contains(&d.score), "score {}", d.score);
                }
            }
            Err(err) => assert_names(&err, "dets.json")?,
        }
    }

    #[test]
    fn intrinsics_never_panic_and_errors_name_the_file(doc in 0usize..2, m in mutation()) {
        let docs = [json!({"fx": 60, "fy": 60.5, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}), json!({"K": [[60, 0, 31.5], [0, 60, 23.5], [0, 0, 1]]})];
        match parse_intrinsics_json(&mutate(&docs[doc], &m), Path::new("dir/K.json")) {
            Ok(k) => prop_assert!(k.fx() > 0.0 && k.fy() > 0.0 && k.cx().is_finite() && k.cy().is_finite()),
            Err(err) => assert_names(&err, "dir/K.json")?,
        }
    }

    #[test]
    fn sparse_depth_never_panics_and_errors_name_the_file(m in mutation()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pts.json");
        std::fs::write(&path, mutate(&json!({"points": [{"u": 30, "v": 20, "depth_m": 1.2}, {"u": 0.5, "v": 47, "depth_m": 0.3}]}), &m)).unwrap();
        match read_sparse_depth(&path, 64, 48) {
            Ok(msos::io::sparse_depth::SparseDepth::Points(points)) => {
                for p in points {
                    prop_assert!(p.depth_m.is_finite() && p.depth_m > 0.0, "depth {}", p.depth_m);
                }
            }
            Ok(_) => {}
            Err(err) => assert_names(&err, "pts.json")?,
        }
    }

    #[test]
    fn gt_files_never_panic_and_errors_name_the_file(m in mutation()) {
        let doc: Value = serde_json::from_slice(&std::fs::read(crate::common::example_path("gt.json")).unwrap()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gt.json");
        std::fs::write(&path, mutate(&doc, &m)).unwrap();
        if let Err(err) = read_gt_file(&path) {
            assert_names(&err, "gt.json")?;
        }
    }

    #[test]
    fn eval_records_never_panic_and_errors_name_the_file_and_line(m in mutation()) {
        let line = std::fs::read_to_string(crate::common::data_path(&["eval", "small.jsonl"])).unwrap().lines().next().unwrap().to_owned();
        let doc: Value = serde_json::from_str(&line).unwrap();
        if let Err(err) = parse_line(&mutate(&doc, &m), Path::new("results.jsonl"), 17) {
            assert_names(&err, "results.jsonl")?;
            assert_names(&err, "17")?;
        }
    }

    #[test]
    fn meta_files_never_panic_and_errors_name_the_file(lines in prop::collection::vec(prop::collection::vec(prop_oneof![
        Just("1".to_owned()), Just("6".to_owned()), Just("0".to_owned()), Just("-3".to_owned()), Just("99999999999999999999".to_owned()),
        Just("bottle_red".to_owned()), Just("".to_owned()), Just("\t".to_owned()), text()], 0..5), 0..6)) {
        let text: String = lines.iter().map(|l| l.join(" ") + "\n").collect();
        if let Err(err) = parse_meta(&text, Path::new("scene/0000_meta.txt")) {
            assert_names(&err, "0000_meta.txt")?;
        }
    }

    // -----------------------------------------------------------------------------------------
    // COCO RLE and polygons.

    #[test]
    fn rle_strings_never_panic(counts in prop::collection::vec(any::<char>(), 0..40), h in 0u32..12, w in 0u32..12) {
        let counts: String = counts.into_iter().collect();
        if let Ok(runs) = decode_counts_string(&counts)
            && let Ok(mask) = mask_from_runs(&runs, h, w) {
                prop_assert_eq!(mask.len(), (h * w) as usize);
            }
    }

    #[test]
    fn rle_round_trips_any_mask(h in 1u32..14, w in 1u32..14, bits in prop::collection::vec(any::<bool>(), 196)) {
        let mask: Vec<bool> = bits[..(h * w) as usize].to_vec();
        let runs = runs_from_mask(&mask, h, w);
        prop_assert_eq!(runs.iter().sum::<u64>(), u64::from(h * w));
        prop_assert_eq!(decode_counts_string(&encode_counts_string(&runs)).unwrap(), runs.clone());
        prop_assert_eq!(mask_from_runs(&runs, h, w).unwrap(), mask);
    }

    #[test]
    fn polygons_never_panic_and_cover_the_image_once(xy in prop::collection::vec(prop_oneof![any::<f64>(), -20.0f64..40.0], 0..16), h in 1u32..16, w in 1u32..16) {
        // Arbitrary numbers: an error (too few, non-finite, far outside) or runs covering the image.
        if let Ok(runs) = polygon_runs(&xy, h, w) {
            prop_assert_eq!(runs.iter().sum::<u64>(), u64::from(h * w));
        }
    }

    // -----------------------------------------------------------------------------------------
    // Geometry.

    #[test]
    fn umeyama_recovers_random_similarities(seed in any::<u64>(), n in 3usize..40, scale in 0.01f64..20.0,
        axis in prop::array::uniform3(-1.0f64..1.0), angle in -3.1f64..3.1, t in prop::array::uniform3(-5.0f64..5.0)) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let source: Vec<Point3<f64>> = (0..n).map(|_| Point3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect();
        let axis = Vector3::from(axis);
        prop_assume!(axis.norm() > 0.1);
        let rotation = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
        let truth = Similarity3::from_parts(Translation3::from(Vector3::from(t)), rotation, scale);
        let target: Vec<Point3<f64>> = source.iter().map(|p| truth * p).collect();
        let found = umeyama(&source, &target).unwrap();
        prop_assert!((found.scaling() - scale).abs() < 1e-6 * scale);
        prop_assert!(found.isometry.rotation.angle_to(&rotation) < 1e-6);
        prop_assert!((found.isometry.translation.vector - Vector3::from(t)).norm() < 1e-6);
        // RANSAC on the same points with a third of them moved off by ≥ 0.5 source units (ten
        // times its threshold of 5 % of the source diameter) finds it too.
        let mut noisy = target.clone();
        for p in noisy.iter_mut().take(n / 3) {
            let direction = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0f64));
            let direction = if direction.norm() > 1e-3 { direction.normalize() } else { Vector3::x() };
            *p += direction * scale * rng.random_range(0.5..3.0);
        }
        if n - n / 3 >= RansacConfig::default().min_inliers {
            let result = ransac_similarity(&source, &noisy, &RansacConfig::default(), &mut rng).unwrap();
            prop_assert!((result.target_from_source.scaling() - scale).abs() < 1e-6 * scale);
        }
    }

    #[test]
    fn umeyama_and_ransac_never_panic(points in prop::collection::vec((prop::array::uniform3(any::<f64>()), prop::array::uniform3(prop_oneof![any::<f64>(), -1.0f64..1.0])), 0..20), seed in any::<u64>()) {
        let source: Vec<Point3<f64>> = points.iter().map(|(s, _)| Point3::from(*s)).collect();
        let target: Vec<Point3<f64>> = points.iter().map(|(_, t)| Point3::from(*t)).collect();
        if let Ok(s) = umeyama(&source, &target) {
            prop_assert!(s.scaling().is_finite() && s.scaling() > 0.0);
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let config = RansacConfig { max_iterations: 50, ..RansacConfig::default() };
        if let Ok(r) = ransac_similarity(&source, &target, &config, &mut rng) {
            prop_assert!(r.target_from_source.scaling().is_finite());
        }
    }

    #[test]
    fn raster_never_panics_and_keeps_depths_in_front(vertices in prop::collection::vec(prop::array::uniform3(-3.0f64..3.0), 3..12),
        faces in prop::collection::vec(prop::array::uniform3(0u32..12), 1..12), z in -1.0f64..4.0, w in 1u32..24, h in 1u32..24) {
        let n = vertices.len() as u32;
        let triangles: Vec<[u32; 3]> = faces.iter().map(|f| [f[0] % n, f[1] % n, f[2] % n]).collect();
        let Ok(mesh) = TriMesh::new(vertices.iter().map(|v| Point3::from(*v)).collect(), triangles) else { return Ok(()) };
        let camera_from_object = Similarity3::from_parts(Translation3::new(0.0, 0.0, z), UnitQuaternion::identity(), 1.0);
        let intrinsics = Intrinsics::new(20.0, 20.0, f64::from(w) / 2.0, f64::from(h) / 2.0, Some(ImageSize::new(w, h))).unwrap();
        if let Ok(buffer) = rasterize(&mesh, &camera_from_object, &intrinsics, ImageSize::new(w, h), &RasterConfig::default()) {
            for d in buffer.depth_m() {
                prop_assert!(!d.is_finite() || *d > 0.0, "a drawn depth behind the camera: {}", d);
            }
        }
    }

    #[test]
    fn cubified_grids_are_closed_two_manifolds(n in 1usize..6, bits in prop::collection::vec(any::<bool>(), 125)) {
        let occupancy: Vec<bool> = bits[..n * n * n].to_vec();
        let mut grid = VoxelGrid::from_occupancy(n, Point3::origin(), 1.0, occupancy).unwrap();
        close_non_manifold(&mut grid);
        let Ok(mesh) = cubify(&grid) else { return Ok(()) };
        let mut edges = std::collections::HashMap::<(u32, u32), usize>::new();
        for t in mesh.triangles() {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        prop_assert!(edges.values().all(|&c| c == 2), "an edge not in exactly two faces");
    }
}
