//! Meshes robots can use: every object mesh of a validation run (`msos batch`, RGB with GT
//! masks, on a small synth v2 set with REAL275 intrinsics) is a closed, consistently oriented
//! 2-manifold, checked twice: here (the .glb read back with the `gltf` crate, vertices merged
//! by position, every undirected edge in exactly two triangles of opposite direction) and by
//! trimesh (`is_watertight`, `is_winding_consistent`), the reader grasp planners load meshes
//! with. Needs ONNX Runtime, the shipped models and `.venv-test/` with trimesh
//! (`scripts/test.sh`).

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;

use msos::geometry::Intrinsics;
use msos::synth::generate::{generate, SynthConfig};

use crate::common::{msos_bin, shipped_models_dir};

/// Undirected edge (a < b) → (uses a→b, uses b→a).
type EdgeUses = HashMap<(u32, u32), (usize, usize)>;

/// The edge uses of a .glb's triangles over position-merged vertices, and the triangle count.
fn edge_uses(glb: &std::path::Path) -> (EdgeUses, usize) {
    let (document, buffers, _) = gltf::import(glb).unwrap_or_else(|e| panic!("{}: {e}", glb.display()));
    let mut uses = EdgeUses::new();
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut triangles = 0;
    for mesh in document.meshes() {
        for primitive in mesh.primitives() {
            let reader = primitive.reader(|b| Some(&buffers[b.index()]));
            let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
            let merged: Vec<u32> = positions
                .iter()
                .map(|p| {
                    let next = ids.len() as u32;
                    *ids.entry(p.map(f32::to_bits)).or_insert(next)
                })
                .collect();
            let indices: Vec<u32> = reader.read_indices().map(|i| i.into_u32().collect()).unwrap_or_else(|| (0..positions.len() as u32).collect());
            for t in indices.chunks_exact(3) {
                triangles += 1;
                for i in 0..3 {
                    let (a, b) = (merged[t[i] as usize], merged[t[(i + 1) % 3] as usize]);
                    let entry = uses.entry((a.min(b), a.max(b))).or_default();
                    if a < b { entry.0 += 1 } else { entry.1 += 1 }
                }
            }
        }
    }
    (uses, triangles)
}

#[test]
fn every_mesh_of_a_validation_run_is_a_closed_two_manifold() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    generate(&SynthConfig::new(3, 2, 4242, "val", Intrinsics::real275()), &data, &|| {}).unwrap();
    let out = dir.path().join("out");
    let run = msos_bin()
        .arg("batch")
        .arg(&data)
        .args(["--split", "val", "--detections", "gt", "--outputs", "all", "--shape-samples", "0", "--out"])
        .arg(&out)
        .arg("--models")
        .arg(shipped_models_dir())
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{}{}", String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    let mut meshes: Vec<PathBuf> = walk(&out).into_iter().filter(|p| p.extension().is_some_and(|x| x == "glb") && !p.to_string_lossy().ends_with("_scene.glb")).collect();
    meshes.sort();
    assert!(meshes.len() >= 8, "{} object meshes", meshes.len());
    let mut bad = Vec::new();
    for glb in &meshes {
        let (uses, triangles) = edge_uses(glb);
        assert!(triangles > 0, "{}", glb.display());
        let open = uses.values().filter(|&&u| u != (1, 1)).count();
        if open > 0 {
            bad.push((glb.display().to_string(), open));
        }
    }
    println!("{} object meshes, {} with edges not in exactly two opposite triangles", meshes.len(), bad.len());
    assert!(bad.is_empty(), "{bad:?}");

    let python = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv-test/bin/python");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/tests/check_watertight.py");
    let check = Command::new(&python).arg(&script).args(&meshes).output().unwrap_or_else(|e| panic!("{}: {e} (run scripts/test.sh)", python.display()));
    assert!(check.status.success(), "trimesh: {}", String::from_utf8_lossy(&check.stderr));
    let rows: Vec<serde_json::Value> = String::from_utf8_lossy(&check.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(rows.len(), meshes.len());
    for row in &rows {
        assert_eq!(row["watertight"], true, "{row}");
        assert_eq!(row["winding_consistent"], true, "{row}");
    }
}

fn walk(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else {
            out.push(path);
        }
    }
    out
}
