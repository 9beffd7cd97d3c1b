//! `msos synth` and the data-set reader end to end: the written ground truth is the pose that
//! the written images themselves imply (Umeyama between decoded coord and back-projected depth,
//! as the NOCS data sets' GT was made), a generated set reads back exactly, one seed gives one set
//! of bytes, and every procedural mesh is closed and normalised.

use std::collections::BTreeMap;
use std::path::Path;

use msos::dataset::{Category, DatasetError, DatasetSpec, FrameId, ReadOptions, decode_nocs, list_frames, read_frame};
use msos::geometry::similarity::umeyama;
use msos::geometry::{Intrinsics, TriMesh};
use msos::synth::builder::check_watertight;
use msos::synth::generate::{SynthConfig, frame_records, generate, make_frame, make_scene};
use msos::synth::shape;
use nalgebra::{Point2, Point3, Similarity3};
use rand::SeedableRng;

use crate::common::msos_bin;

/// Instances with fewer mask pixels are too small to pin a rotation to 0.1° through 8-bit
/// coords and millimetre depth: measured on 110 instances of 24 frames (dithered encoding), the
/// worst rotation error is 0.108° at ≥ 400 px (a thin bottle), 0.056° at ≥ 1000 px, 0.039° at
/// ≥ 2000 px; translation stays under 0.04 mm throughout.
const MIN_PIXELS: usize = 1000;

fn small_config(scenes: u32, frames: u32, seed: u64) -> SynthConfig {
    SynthConfig::new(scenes, frames, seed, "val", Intrinsics::camera25())
}

/// Translation error (mm), rotation error (degrees), scale (box diagonal) error (mm).
fn pose_errors(fit: &Similarity3<f64>, truth: &Similarity3<f64>) -> (f64, f64, f64) {
    let dt_mm = (fit.isometry.translation.vector - truth.isometry.translation.vector).norm() * 1000.0;
    let dr_deg = fit.isometry.rotation.angle_to(&truth.isometry.rotation).to_degrees();
    let ds_mm = (fit.scaling() - truth.scaling()).abs() * 1000.0;
    (dt_mm, dr_deg, ds_mm)
}

fn all_files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, root, out);
            } else {
                let key = path.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(key, std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

#[test]
fn synth_gt_poses_are_what_the_written_coord_and_depth_imply() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(6, 2, 17);
    generate(&config, dir.path(), &|| {}).unwrap();
    let spec = DatasetSpec::synth(dir.path(), "val").unwrap();
    let (mut checked, mut worst) = (0, (0.0f64, 0.0f64, 0.0f64));
    for id in list_frames(&spec).unwrap() {
        let frame = read_frame(&spec, &id, &ReadOptions::default()).unwrap();
        for instance in &frame.instances {
            let gt = instance.gt.unwrap();
            if instance.pixel_count < MIN_PIXELS {
                continue;
            }
            let pairs = frame.correspondences(instance.instance_id).unwrap();
            assert_eq!(pairs.nocs.len(), instance.pixel_count, "every object pixel has depth");
            let fit = umeyama(&pairs.nocs, &pairs.points_in_camera).unwrap();
            let (dt, dr, ds) = pose_errors(&fit, &gt.camera_from_object().unwrap());
            worst = (worst.0.max(dt), worst.1.max(dr), worst.2.max(ds));
            assert!(
                dt < 1.0 && dr < 0.1 && ds < 1.0,
                "{id} instance {}: {dt} mm, {dr}°, scale {ds} mm",
                instance.instance_id
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} instances were large enough");
    eprintln!(
        "GT check on {checked} instances from files: worst {:.3} mm, {:.4}°, diagonal {:.3} mm",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn synth_gt_poses_match_the_unquantised_buffers_exactly() {
    let config = small_config(2, 1, 5);
    let k = config.intrinsics;
    for s in 0..2 {
        let scene = make_scene(&config, s).unwrap();
        let frame = make_frame(&config, &scene, s, 0).unwrap();
        for inst in frame.instances.iter().filter(|i| i.category.is_some() && i.pixel_count >= MIN_PIXELS) {
            let (mut nocs, mut points) = (Vec::new(), Vec::new());
            for (i, &m) in frame.mask.as_raw().iter().enumerate() {
                if m == inst.instance_id {
                    let (col, row) = ((i % 640) as f64, (i / 640) as f64);
                    let p = frame.exact_nocs[i];
                    nocs.push(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                    points.push(k.back_project(&Point2::new(col, row), frame.exact_depth_m[i] as f64));
                }
            }
            let fit = umeyama(&nocs, &points).unwrap();
            let (dt, dr, ds) = pose_errors(&fit, &inst.camera_from_object);
            assert!(dt < 0.05 && dr < 0.005 && ds < 0.05, "{dt} mm {dr}° {ds} mm");
        }
    }
}

#[test]
fn synth_set_reads_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config(2, 2, 99);
    let result = generate(&config, dir.path(), &|| {}).unwrap();
    assert_eq!(result.frames, 4);
    // The provenance record names the split's seed; a second split is added beside it.
    let mut other = small_config(1, 1, 7);
    other.split = "train".to_owned();
    generate(&other, dir.path(), &|| {}).unwrap();
    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("synth.json")).unwrap()).unwrap();
    assert_eq!((record["splits"]["val"]["seed"].as_u64(), record["splits"]["val"]["scenes"].as_u64()), (Some(99), Some(2)));
    assert_eq!(record["splits"]["train"]["seed"].as_u64(), Some(7));
    let spec = DatasetSpec::synth(dir.path(), "val").unwrap();
    assert_eq!(spec.intrinsics, config.intrinsics);
    let ids = list_frames(&spec).unwrap();
    assert_eq!(ids, [FrameId::synth(0, 0), FrameId::synth(0, 1), FrameId::synth(1, 0), FrameId::synth(1, 1)]);
    let mut instances = 0;
    for s in 0..2 {
        let scene = make_scene(&config, s).unwrap();
        for f in 0..2 {
            let id = FrameId::synth(s, f);
            let rendered = make_frame(&config, &scene, s, f).unwrap();
            let (meta, gt) = frame_records(&id, &rendered);
            let frame = read_frame(&spec, &id, &ReadOptions::default()).unwrap();
            assert_eq!(frame.color, rendered.color);
            assert_eq!(frame.mask, rendered.mask);
            assert_eq!(frame.coord.as_ref().unwrap(), &rendered.coord);
            let depth = frame.depth.as_ref().unwrap();
            assert_eq!(depth.depth_mm, rendered.depth_mm);
            assert!(!depth.composed);
            assert_eq!(frame.meta, meta);
            // Coord decoding: within one (dithered) quantisation step of the exact coordinate.
            for (i, px) in frame.coord.as_ref().unwrap().as_raw().chunks_exact(3).enumerate() {
                let id = frame.mask.as_raw()[i];
                let is_category = rendered.instances.iter().any(|r| r.instance_id == id && r.category.is_some());
                if is_category {
                    let p = decode_nocs([px[0], px[1], px[2]]);
                    let e = rendered.exact_nocs[i];
                    for a in 0..3 {
                        assert!((p[a] - e[a] as f64).abs() <= 1.0 / 255.0 + 1e-6, "{id}: pixel {i} axis {a}: {} vs {}", p[a], e[a]);
                    }
                }
            }
            assert_eq!(frame.instances.len(), gt.instances.len());
            for (inst, record) in frame.instances.iter().zip(&gt.instances) {
                assert_eq!(inst.instance_id, record.instance_id);
                assert_eq!(inst.category.class_id(), record.class_id);
                assert_eq!(inst.model, record.model);
                assert_eq!(inst.pixel_count, record.pixels);
                let pose = inst.gt.unwrap();
                assert_eq!(pose.rt, record.rt, "RT survives JSON bit for bit");
                assert_eq!(pose.scales, record.scales);
                assert_eq!(pose.handle_visible, record.handle_visibility == 1);
                instances += 1;
            }
            // Sorted ids, distractors skipped.
            let ids: Vec<u8> = frame.instances.iter().map(|i| i.instance_id).collect();
            assert!(ids.windows(2).all(|w| w[0] < w[1]));
        }
        // The meshes on disk are the scene's meshes in the NOCS frame.
        for object in &scene.objects {
            let mesh: TriMesh = msos::dataset::writer::read_obj_model(dir.path(), "val", &object.model).unwrap();
            assert_eq!(mesh.triangles(), object.shape.mesh.triangles());
            for (a, b) in mesh.positions().iter().zip(object.shape.mesh.positions()) {
                assert!((a - b).norm() < 1e-9);
            }
        }
    }
    assert!(instances > 4);
}

#[test]
fn synth_same_seed_same_bytes_whatever_the_thread_count() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let config = small_config(2, 2, 7);
    generate(&config, a.path(), &|| {}).unwrap();
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    one_thread.install(|| generate(&config, b.path(), &|| {})).unwrap();
    let (fa, fb) = (all_files(a.path()), all_files(b.path()));
    // Per frame 4 PNGs + meta, 4 GT files, intrinsics.json and synth.json, the models.
    assert_eq!(fa.len(), 4 * 5 + 4 + 2 + fa.keys().filter(|k| k.ends_with(".obj")).count());
    assert!(fa == fb, "same seed, different bytes");
    generate(&small_config(2, 2, 8), c.path(), &|| {}).unwrap();
    let fc = all_files(c.path());
    assert_ne!(fa.get("val/00000/0000_color.png"), fc.get("val/00000/0000_color.png"));
}

#[test]
fn synth_category_meshes_are_watertight_and_normalised() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
    for kind in Category::ALL.iter().copied().map(Some).chain([None]) {
        for _ in 0..25 {
            let m = shape(kind, &mut rng).unwrap();
            assert_eq!(m.category, kind);
            check_watertight(&m.mesh).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
            assert!(m.mesh.signed_volume() > 0.0, "{kind:?} is inside out");
            let (lo, hi) = m.mesh.bounding_box().unwrap();
            assert!(((hi - lo).norm() - 1.0).abs() < 1e-12, "{kind:?}: diagonal {}", (hi - lo).norm());
            assert!((lo.coords + hi.coords).norm() < 1e-12, "{kind:?} is not centred");
            assert!(((hi - lo) - m.extents).norm() < 1e-12);
            assert!(m.mesh.triangles().len() <= 5000, "{kind:?}: {} triangles", m.mesh.triangles().len());
            assert_eq!(m.parts.len(), m.mesh.triangles().len());
            // Standing upright: y is the symmetry axis of the revolved categories.
            if matches!(kind, Some(Category::Bottle | Category::Bowl | Category::Can)) {
                assert!((m.extents.x - m.extents.z).abs() < 0.01 * m.extents.x, "{kind:?}: {}", m.extents);
            }
        }
    }
}

#[test]
fn synth_cli_writes_a_set_the_reader_accepts() {
    let dir = tempfile::tempdir().unwrap();
    let k_path = dir.path().join("K.json");
    std::fs::write(&k_path, r#"{"fx": 300, "fy": 300, "cx": 159.5, "cy": 119.5, "width": 320, "height": 240}"#)
        .unwrap();
    let out = dir.path().join("set");
    let status = msos_bin()
        .args(["synth", "--out", out.to_str().unwrap(), "--scenes", "1", "--frames-per-scene", "2", "--seed", "3"])
        .args(["--split", "train", "--intrinsics", k_path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let spec = DatasetSpec::synth(&out, "train").unwrap();
    assert_eq!((spec.intrinsics.fx(), spec.intrinsics.size().unwrap().width), (300.0, 320));
    let ids = list_frames(&spec).unwrap();
    assert_eq!(ids.len(), 2);
    let frame = read_frame(&spec, &ids[1], &ReadOptions::default()).unwrap();
    assert_eq!(frame.color.dimensions(), (320, 240));
    assert!(!frame.instances.is_empty());
    // A preset without a K.json, and a bad argument.
    let bad = msos_bin().args(["synth", "--out", out.to_str().unwrap(), "--intrinsics", "nonesuch"]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("nonesuch"));
}

#[test]
fn reader_errors_name_the_broken_file() {
    let dir = tempfile::tempdir().unwrap();
    generate(&small_config(1, 1, 4), dir.path(), &|| {}).unwrap();
    let spec = DatasetSpec::synth(dir.path(), "val").unwrap();
    let id = FrameId::synth(0, 0);
    let paths = spec.frame_paths(&id);
    let read = || read_frame(&spec, &id, &ReadOptions::default());
    assert!(read().is_ok());

    // A mask id without a meta line.
    let meta = std::fs::read_to_string(&paths.meta).unwrap();
    let first_id = meta.lines().next().unwrap().split(' ').next().unwrap().to_string();
    let without_first: String = meta.lines().skip(1).map(|l| format!("{l}\n")).collect();
    std::fs::write(&paths.meta, &without_first).unwrap();
    let err = read().unwrap_err();
    assert!(matches!(err, DatasetError::Inconsistent { ref path, .. } if *path == paths.mask), "{err}");
    assert!(err.to_string().contains(&format!("instance {first_id}")), "{err}");
    std::fs::write(&paths.meta, &meta).unwrap();

    // A depth image of the wrong size.
    let depth = std::fs::read(&paths.depth).unwrap();
    let small = msos::io::png::Depth16Image::from_pixel(10, 10, image::Luma([5]));
    msos::io::png::write_depth_png(&paths.depth, &small).unwrap();
    let err = read().unwrap_err().to_string();
    assert!(err.contains("0000_depth.png") && err.contains("10x10"), "{err}");
    std::fs::write(&paths.depth, &depth).unwrap();

    // A GT file that disagrees with the mask.
    let gt_path = paths.gt.clone().unwrap();
    let gt = std::fs::read_to_string(&gt_path).unwrap();
    let converted = r#"{"gt_class_ids":[],"gt_RTs":[],"gt_scales":[],"gt_handle_visibility":[]}"#;
    std::fs::write(&gt_path, converted).unwrap();
    let err = read().unwrap_err().to_string();
    assert!(err.contains("00000_0000.json") && err.contains("class ids"), "{err}");
    std::fs::write(&gt_path, gt).unwrap();

    // A missing file.
    std::fs::remove_file(&paths.coord).unwrap();
    let err = read().unwrap_err();
    assert!(matches!(err, DatasetError::Missing { ref path, .. } if *path == paths.coord), "{err}");
    let no_coord = ReadOptions { coord: false, ..ReadOptions::default() };
    assert!(read_frame(&spec, &id, &no_coord).is_ok());
    assert!(DatasetSpec::synth(&dir.path().join("nowhere"), "val").is_err());
}

#[test]
fn synth_containers_voxelize_as_open_cups_and_solids_as_solids() {
    use msos::geometry::voxel::{VoxelGrid, voxelize};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
    let n = 32;
    for kind in Category::ALL {
        for _ in 0..10 {
            let m = shape(Some(kind), &mut rng).unwrap();
            let grid = voxelize(&m.mesh, VoxelGrid::unit_cube(n).unwrap()).unwrap();
            assert!(grid.count() > 50, "{kind}: {} voxels", grid.count());
            // The voxel nearest a point of the object frame.
            let at = |x: f64, y: f64, z: f64| {
                let idx = |v: f64| (((v + 0.5) * n as f64).floor() as usize).min(n - 1);
                grid.get(idx(x), idx(y), idx(z))
            };
            let ey = m.extents.y;
            match kind {
                // Open containers: the axis just below the rim is empty, the bottom is solid.
                Category::Bowl | Category::Mug => {
                    // The cup's axis: the middle of the non-handle vertices' x range.
                    let body_x: Vec<f64> = m
                        .mesh
                        .triangles()
                        .iter()
                        .zip(&m.parts)
                        .filter(|(_, p)| **p != msos::synth::Part::Handle)
                        .map(|(t, _)| m.mesh.positions()[t[0] as usize].x)
                        .collect();
                    let axis_x = (body_x.iter().cloned().fold(f64::INFINITY, f64::min)
                        + body_x.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
                        / 2.0;
                    assert!(!at(axis_x, 0.3 * ey, 0.0), "{kind} is not hollow");
                    let bottom = (0..8).any(|k| at(axis_x, -0.5 * ey + k as f64 * 0.1 * ey / 8.0, 0.0));
                    assert!(bottom, "{kind} has no bottom");
                }
                // Solids of revolution are full on their axis.
                Category::Bottle | Category::Can => assert!(at(0.0, 0.0, 0.0), "{kind} is hollow"),
                Category::Camera | Category::Laptop => {}
            }
        }
    }
}

#[test]
fn example_scene_files_agree_with_each_other() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/scene");
    let k = msos::io::intrinsics::read_intrinsics_json(&dir.join("K.json")).unwrap();
    assert_eq!(k, Intrinsics::camera25());
    let color = msos::io::png::read_rgb_png(&dir.join("color.png")).unwrap();
    let mask = msos::io::png::read_mask_png(&dir.join("mask.png")).unwrap();
    let (depth, _) = msos::io::png::read_depth_png(&dir.join("depth.png")).unwrap();
    assert_eq!((color.dimensions(), mask.dimensions(), depth.dimensions()), ((640, 480), (640, 480), (640, 480)));
    let meta = msos::dataset::meta::read_meta(&dir.join("meta.txt")).unwrap();
    let gt = match msos::dataset::gt::read_gt_file(&dir.join("gt.json")).unwrap() {
        msos::dataset::AnyGtFile::Ours(gt) => gt,
        other => panic!("not our GT format: {other:?}"),
    };
    let classes: std::collections::BTreeSet<u8> = gt.instances.iter().map(|r| r.class_id).collect();
    assert_eq!(classes.len(), 6, "all six categories");
    for r in &gt.instances {
        let pixels = mask.as_raw().iter().filter(|&&m| m == r.instance_id).count();
        assert_eq!(pixels, r.pixels);
        assert!(meta.iter().any(|l| l.instance_id == r.instance_id && l.class_id == r.class_id && l.model == r.model));
    }
}

/// A synth frame re-laid out as CAMERA25 (3×8-bit depth, composed depth, converted GT pickle)
/// and as REAL275 (3-column meta), read through the presets of the real data sets.
#[test]
fn reader_reads_camera25_and_real275_layouts() {
    use msos::dataset::gt::ConvertedGtFile;
    use msos::dataset::{AnyGtFile, DepthChoice, GtChoice};
    use msos::io::png::{DepthEncoding, write_depth_png, write_rgb_png};

    let synth = tempfile::tempdir().unwrap();
    generate(&small_config(1, 1, 12), synth.path(), &|| {}).unwrap();
    let synth_spec = DatasetSpec::synth(synth.path(), "val").unwrap();
    let id = FrameId::synth(0, 0);
    let original = read_frame(&synth_spec, &id, &ReadOptions::default()).unwrap();
    let src = synth_spec.frame_paths(&id);
    let depth_mm = original.depth.as_ref().unwrap().depth_mm.clone();

    let data = tempfile::tempdir().unwrap();
    let camera = DatasetSpec::camera25(data.path(), "val");
    let dst = camera.frame_paths(&id);
    std::fs::create_dir_all(dst.color.parent().unwrap()).unwrap();
    for (from, to) in
        [(&src.color, &dst.color), (&src.coord, &dst.coord), (&src.mask, &dst.mask), (&src.meta, &dst.meta)]
    {
        std::fs::copy(from, to).unwrap();
    }
    // CAMERA's own depth: objects only, 3×8 bits with depth = G·256 + R.
    let three = image::RgbImage::from_fn(640, 480, |x, y| {
        let i = (y * 640 + x) as usize;
        let d = if original.mask.as_raw()[i] == 255 { 0 } else { depth_mm.as_raw()[i] };
        image::Rgb([(d % 256) as u8, (d / 256) as u8, 0])
    });
    write_rgb_png(&dst.depth, &three).unwrap();
    let composed_dir = data.path().join("camera_full_depths/val/00000");
    std::fs::create_dir_all(&composed_dir).unwrap();
    write_depth_png(&composed_dir.join("0000_composed.png"), &depth_mm).unwrap();
    let AnyGtFile::Ours(ours) = msos::dataset::gt::read_gt_file(src.gt.as_ref().unwrap()).unwrap() else { panic!() };
    let converted = ConvertedGtFile {
        gt_class_ids: ours.instances.iter().map(|r| r.class_id).collect(),
        gt_rts: ours.instances.iter().map(|r| r.rt).collect(),
        gt_scales: ours.instances.iter().map(|r| r.scales).collect(),
        gt_handle_visibility: ours.instances.iter().map(|r| r.handle_visibility).collect(),
        gt_instance_ids: None,
    };
    std::fs::create_dir_all(data.path().join("gts/val")).unwrap();
    std::fs::write(data.path().join("gts/val/results_val_00000_0000.json"), serde_json::to_string(&converted).unwrap())
        .unwrap();

    // Rebuilt after the composed folder exists (the preset looks for it).
    let camera = DatasetSpec::camera25(data.path(), "val");
    assert_eq!(list_frames(&camera).unwrap(), std::slice::from_ref(&id));
    let required = ReadOptions { gt: GtChoice::Required, ..ReadOptions::default() };
    let frame = read_frame(&camera, &id, &required).unwrap();
    let depth = frame.depth.as_ref().unwrap();
    assert!(depth.composed && depth.encoding == DepthEncoding::Uint16Mm);
    assert_eq!(depth.depth_mm, depth_mm);
    assert_eq!(frame.instances, original.instances, "poses by order from the converted file");
    let raw = read_frame(&camera, &id, &ReadOptions { depth: DepthChoice::Raw, ..ReadOptions::default() }).unwrap();
    let raw_depth = raw.depth.unwrap();
    assert_eq!(raw_depth.encoding, DepthEncoding::Camera3x8);
    for (i, (&r, &c)) in raw_depth.depth_mm.as_raw().iter().zip(depth_mm.as_raw()).enumerate() {
        assert_eq!(r, if original.mask.as_raw()[i] == 255 { 0 } else { c });
    }

    // REAL275: 3-column meta, `scene_N` folders, the REAL intrinsics.
    let real = DatasetSpec::real275(data.path(), "test");
    let real_id = FrameId { scene: "scene_1".into(), frame: "0000".into() };
    let rp = real.frame_paths(&real_id);
    std::fs::create_dir_all(rp.color.parent().unwrap()).unwrap();
    for (from, to) in [(&src.color, &rp.color), (&src.coord, &rp.coord), (&src.mask, &rp.mask), (&src.depth, &rp.depth)]
    {
        std::fs::copy(from, to).unwrap();
    }
    let meta3: String =
        original.meta.iter().map(|l| format!("{} {} {}\n", l.instance_id, l.class_id, l.model)).collect();
    std::fs::write(&rp.meta, meta3).unwrap();
    let frame = read_frame(&real, &real_id, &ReadOptions::default()).unwrap();
    assert_eq!(frame.intrinsics, Intrinsics::real275());
    assert!(frame.instances.iter().all(|i| i.synset.is_none() && i.gt.is_none()));
    let ids: Vec<u8> = frame.instances.iter().map(|i| i.instance_id).collect();
    assert_eq!(ids, original.instances.iter().map(|i| i.instance_id).collect::<Vec<_>>());
}

/// FNV-1a 64 of a file's bytes (the hash the v1 golden list was written with).
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// `--style v1` keeps its bytes: the golden list was written by the v1 generator before v2 was
/// added (`msos synth --out D --scenes 2 --frames-per-scene 2 --seed 5 --split val`, CAMERA25
/// intrinsics), every file but `synth.json` (which records more now).
#[test]
fn synth_v1_still_gives_its_old_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v1");
    let run = msos_bin()
        .args(["synth", "--out", out.to_str().unwrap(), "--scenes", "2", "--frames-per-scene", "2", "--seed", "5"])
        .args(["--split", "val", "--style", "v1"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let golden = std::fs::read_to_string(crate::common::data_path(&["synth_v1", "seed5_2x2.fnv1a64"])).unwrap();
    let files = all_files(&out);
    let mut checked = 0;
    for line in golden.lines() {
        let (hash, name) = line.split_once("  ").unwrap();
        let bytes = files.get(name).unwrap_or_else(|| panic!("v1 no longer writes {name}"));
        assert_eq!(format!("{:016x}", fnv1a64(bytes)), hash, "{name} changed");
        checked += 1;
    }
    assert_eq!(checked, 40);
    assert_eq!(files.len(), checked + 1, "v1 writes a file it did not write before");
    let record: serde_json::Value = serde_json::from_slice(&files["synth.json"]).unwrap();
    assert_eq!(record["splits"]["val"]["style"], "v1");
}

/// Photographs of the test: smooth gradients with a few blobs (no real photo needed here).
fn write_test_photos(dir: &Path, count: u32) {
    std::fs::create_dir_all(dir).unwrap();
    for k in 0..count {
        let image = image::RgbImage::from_fn(160 + 16 * k, 120, |x, y| {
            let blob = ((x as i32 - 60).pow(2) + (y as i32 - 50).pow(2)) < 400;
            image::Rgb([(x * 255 / (160 + 16 * k)) as u8, (y * 2) as u8, if blob { 250 } else { (40 * k) as u8 }])
        });
        image.save(dir.join(format!("photo_{k}.png"))).unwrap();
    }
}

fn v2_config_with_photos(photos: &Path, scenes: u32, frames: u32, seed: u64) -> SynthConfig {
    let bank = msos::synth::photos::PhotoBank::load(photos, &Default::default()).unwrap();
    SynthConfig {
        photos: Some(std::sync::Arc::new(bank)),
        focal_px: Some((400.0, 1600.0)),
        ..SynthConfig::new(scenes, frames, seed, "val", Intrinsics::real275())
    }
}

/// v2 with photos and per-frame focal lengths: the GT pose is still what the written coord and
/// depth imply (through each frame's own intrinsics file), and the bytes do not depend on the
/// thread count.
#[test]
fn synth_v2_with_photos_and_focal_lengths_keeps_exact_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    write_test_photos(&dir.path().join("photos"), 3);
    let config = v2_config_with_photos(&dir.path().join("photos"), 4, 2, 23);
    let root = dir.path().join("set");
    generate(&config, &root, &|| {}).unwrap();
    let spec = DatasetSpec::synth(&root, "val").unwrap();
    let (mut checked, mut focal) = (0, Vec::new());
    for id in list_frames(&spec).unwrap() {
        let frame = read_frame(&spec, &id, &ReadOptions::default()).unwrap();
        assert!(spec.frame_paths(&id).intrinsics.unwrap().is_file(), "{id}: no per-frame intrinsics");
        assert_ne!(frame.intrinsics, spec.intrinsics);
        focal.push(frame.intrinsics.fx());
        for instance in frame.instances.iter().filter(|i| i.pixel_count >= MIN_PIXELS) {
            let pairs = frame.correspondences(instance.instance_id).unwrap();
            let fit = umeyama(&pairs.nocs, &pairs.points_in_camera).unwrap();
            let (dt, dr, ds) = pose_errors(&fit, &instance.gt.unwrap().camera_from_object().unwrap());
            assert!(dt < 1.0 && dr < 0.1 && ds < 1.0, "{id} instance {}: {dt} mm, {dr}°, {ds} mm", instance.instance_id);
            checked += 1;
        }
    }
    assert!(checked >= 8, "only {checked} instances were large enough");
    assert!(focal.iter().all(|f| (400.0..=1600.0).contains(f)) && focal.windows(2).any(|w| w[0] != w[1]));
    let record: serde_json::Value = serde_json::from_slice(&std::fs::read(root.join("synth.json")).unwrap()).unwrap();
    let v2 = &record["splits"]["val"]["v2"];
    assert_eq!((v2["photos"]["count"].as_u64(), record["splits"]["val"]["style"].as_str()), (Some(3), Some("v2")));
    assert_eq!(v2["focal_px"], serde_json::json!([400.0, 1600.0]));

    let one = dir.path().join("one_thread");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| generate(&config, &one, &|| {})).unwrap();
    let (a, b) = (all_files(&root), all_files(&one));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in &a {
        if name != "synth.json" {
            assert!(bytes == &b[name], "{name} differs with one thread");
        }
    }
}

/// v2 scenes hold clutter (class 0 in the meta, no GT record), objects of several families per
/// category, and photos show up in the colour image but never in coord, depth or mask.
#[test]
fn synth_v2_scenes_have_families_clutter_and_photo_textures() {
    let dir = tempfile::tempdir().unwrap();
    write_test_photos(&dir.path().join("photos"), 2);
    let with = v2_config_with_photos(&dir.path().join("photos"), 12, 1, 5);
    let without = SynthConfig { photos: None, ..with.clone() };
    let (mut families, mut clutter, mut categories) = (std::collections::BTreeSet::new(), 0, std::collections::BTreeSet::new());
    for s in 0..12 {
        let a = make_frame(&with, &make_scene(&with, s).unwrap(), s, 0).unwrap();
        let b = make_frame(&without, &make_scene(&without, s).unwrap(), s, 0).unwrap();
        // (Compared with assert!, not assert_eq!: a failure must not print two images.)
        assert!(a.mask == b.mask && a.coord == b.coord && a.depth_mm == b.depth_mm, "scene {s}: photos moved the geometry");
        assert!(a.color != b.color, "scene {s}: the photos do not show");
        let (meta, gt) = frame_records(&FrameId::synth(s, 0), &a);
        clutter += meta.iter().filter(|m| m.class_id == 0).count();
        assert!(gt.instances.iter().all(|r| r.class_id != 0));
        for line in meta.iter().filter(|m| m.class_id != 0) {
            let family = line.model.splitn(4, '_').nth(3).unwrap().to_owned();
            families.insert(family);
            categories.insert(line.class_id);
        }
    }
    assert!(clutter >= 10, "{clutter} clutter objects");
    assert!(families.len() >= 10, "{families:?}");
    assert_eq!(categories.len(), 6, "{categories:?}");
}

#[test]
fn synth_cli_v2_options_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("set");
    let run = |extra: &[&str]| {
        let o = msos_bin().args(["synth", "--out", out.to_str().unwrap(), "--scenes", "1", "--frames-per-scene", "1"]).args(extra).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (code, err) = run(&["--photos", dir.path().join("nowhere").to_str().unwrap()]);
    assert_ne!(code, Some(0));
    assert!(err.contains("nowhere") && err.contains("photo"), "{err}");
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let (code, err) = run(&["--photos", empty.to_str().unwrap()]);
    assert_ne!(code, Some(0));
    assert!(err.contains("no .jpg"), "{err}");
    let (code, err) = run(&["--style", "v1", "--focal-px", "400:800"]);
    assert_ne!(code, Some(0));
    assert!(err.contains("--style v2"), "{err}");
    for bad in ["400", "x:800", "900:400", "0:10"] {
        let (code, err) = run(&["--focal-px", bad]);
        assert_eq!(code, Some(2), "{bad}: {err}");
        assert!(err.contains("--focal-px"), "{err}");
    }
    assert!(!out.exists(), "nothing written on bad options");
}

/// The sha256 column of a photo manifest (`output_name package version path sha256 …`).
fn manifest_hashes(path: &Path) -> std::collections::BTreeSet<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().skip(1).filter(|l| !l.trim().is_empty()).map(|l| l.split('\t').nth(4).unwrap().to_owned()).collect()
}

/// The held-out real photographs of the tests (none of the six classes, for the detector's
/// negatives) decode through the photo bank's loader, and none of them is in the default bank
/// the training data is textured from.
#[test]
fn test_photographs_load_and_stay_out_of_the_training_bank() {
    let negatives = crate::common::data_path(&["photos", "negatives"]);
    let bank = msos::synth::photos::PhotoBank::load(&negatives, &Default::default()).unwrap();
    assert!(bank.len() >= 35, "{} negatives", bank.len());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let training = manifest_hashes(&root.join("scripts/photo_bank/manifest.tsv"));
    assert!(training.len() >= 150, "{} photos in the bank manifest", training.len());
    for held_out in ["negatives.tsv", "positives.tsv"] {
        let hashes = manifest_hashes(&crate::common::data_path(&["photos", held_out]));
        assert!(!hashes.is_empty());
        let shared: Vec<_> = hashes.intersection(&training).collect();
        assert!(shared.is_empty(), "{held_out} shares photos with the training bank: {shared:?}");
    }
    let listed = manifest_hashes(&crate::common::data_path(&["photos", "negatives.tsv"])).len();
    assert_eq!(listed, bank.len(), "negatives.tsv lists every negative once");
}
