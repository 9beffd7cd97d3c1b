//! The GT meshes of a data set's instances, read into the NOCS object frame (centred, unit box
//! diagonal, the frame of the coord maps), from each layout's `obj_models/` as its release has
//! it (`docs/architecture.md` §4):
//!
//! | layout | file of an instance | to the NOCS frame |
//! |---|---|---|
//! | synth | `obj_models/<split>/<model>.obj` | as written by `msos synth` |
//! | CAMERA25 | `obj_models/<split>/<synset>/<model>/model.obj` (ShapeNetCore, unit diagonal) | z negated (the coord maps' z is the model's −z), faces turned to keep them outward |
//! | REAL275 | `obj_models/real_<split>/<model>.obj` (metric) with `<model>.txt`, its box extents in metres | divided by the extents' norm, the object's diagonal |
//!
//! The meta files name the model (`_meta.txt`: CAMERA's synset and model id, REAL's model name).
//! A CAMERA mesh whose box diagonal is not 1 (±10 %), or a REAL mesh whose box disagrees with its
//! `.txt` by more than 10 %, is refused with the file named: the files are not the release's.
//! SPD re-centres mugs on their body for its own shape prior; the coord maps do not, so neither
//! does msos.

use std::path::{Path, PathBuf};

use nalgebra::Point3;

use super::frame::FrameInstance;
use super::layout::{DatasetKind, DatasetSpec};
use super::DatasetError;
use crate::geometry::obj::parse_obj;
use crate::geometry::TriMesh;

/// How far a mesh's box may be from what its layout promises (relative).
const DIAGONAL_TOLERANCE: f64 = 0.1;

/// The mesh file of `instance` in `spec`'s layout (whether or not it exists).
pub fn model_mesh_path(spec: &DatasetSpec, instance: &FrameInstance) -> Result<PathBuf, DatasetError> {
    let dir = &spec.models_dir;
    Ok(match spec.kind {
        DatasetKind::Synth => dir.join(format!("{}.obj", instance.model)),
        DatasetKind::Camera25 => {
            let synset = instance.synset.as_deref().ok_or_else(|| DatasetError::Inconsistent {
                path: dir.clone(),
                message: format!("instance {} ({}) has no synset in its meta line; CAMERA25 meshes are found by synset and model id", instance.instance_id, instance.model),
            })?;
            dir.join(synset).join(&instance.model).join("model.obj")
        }
        DatasetKind::Real275 => dir.join(format!("{}.obj", instance.model)),
    })
}

/// An OBJ file's mesh as written (no change of frame); errors name the file.
pub fn read_obj_file(path: &Path) -> Result<TriMesh, DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|source| DatasetError::Read { path: path.to_path_buf(), source })?;
    parse_obj(&text).map_err(|source| DatasetError::Geometry { path: path.to_path_buf(), source })
}

fn box_diagonal(mesh: &TriMesh) -> f64 {
    mesh.bounding_box().map_or(0.0, |(lo, hi)| (hi - lo).norm())
}

/// REAL275's `<model>.txt`: the three box extents in metres (whitespace or newlines between).
fn read_extents(path: &Path) -> Result<[f64; 3], DatasetError> {
    let text = std::fs::read_to_string(path).map_err(|source| DatasetError::Read { path: path.to_path_buf(), source })?;
    let values: Vec<f64> = text.split_whitespace().map(str::parse::<f64>).collect::<Result<_, _>>().map_err(|_| DatasetError::Inconsistent {
        path: path.to_path_buf(),
        message: "expected three box extents in metres, found text that is not a number".into(),
    })?;
    match values[..] {
        [x, y, z] if [x, y, z].iter().all(|v| v.is_finite() && *v > 0.0) => Ok([x, y, z]),
        _ => Err(DatasetError::Inconsistent { path: path.to_path_buf(), message: format!("expected three positive box extents in metres, found {values:?}") }),
    }
}

/// The GT mesh of `instance` in the NOCS object frame (see the module docs).
pub fn read_model_mesh(spec: &DatasetSpec, instance: &FrameInstance) -> Result<TriMesh, DatasetError> {
    let path = model_mesh_path(spec, instance)?;
    let mesh = read_obj_file(&path)?;
    let geometry = |source| DatasetError::Geometry { path: path.clone(), source };
    match spec.kind {
        DatasetKind::Synth => Ok(mesh),
        DatasetKind::Camera25 => {
            let diagonal = box_diagonal(&mesh);
            if (diagonal - 1.0).abs() > DIAGONAL_TOLERANCE {
                return Err(DatasetError::Inconsistent {
                    path,
                    message: format!("its box diagonal is {diagonal:.3}, where CAMERA25's ShapeNet meshes have 1: not the NOCS release's obj_models?"),
                });
            }
            // A reflection: turning each face keeps the normals outward.
            let (positions, triangles) = mesh.into_parts();
            let positions = positions.into_iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect();
            let triangles = triangles.into_iter().map(|[a, b, c]| [a, c, b]).collect();
            TriMesh::new(positions, triangles).map_err(geometry)
        }
        DatasetKind::Real275 => {
            let extents_path = path.with_extension("txt");
            let extents = read_extents(&extents_path)?;
            let diagonal = (extents[0].powi(2) + extents[1].powi(2) + extents[2].powi(2)).sqrt();
            let measured = box_diagonal(&mesh);
            if (measured / diagonal - 1.0).abs() > DIAGONAL_TOLERANCE {
                return Err(DatasetError::Inconsistent {
                    path,
                    message: format!("its box diagonal is {measured:.4} m but {} says {diagonal:.4} m", extents_path.display()),
                });
            }
            mesh.map_positions(|p| Point3::from(p.coords / diagonal)).map_err(geometry)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Category;
    use crate::geometry::obj::write_obj;

    fn instance(model: &str, synset: Option<&str>) -> FrameInstance {
        FrameInstance { instance_id: 1, category: Category::Mug, model: model.into(), synset: synset.map(Into::into), pixel_count: 10, gt: None }
    }

    /// A box with corners (0, 0, 0) and (a, b, c) shifted by `offset`, outward faces.
    fn cuboid(a: f64, b: f64, c: f64, offset: f64) -> TriMesh {
        let p = |x: f64, y: f64, z: f64| Point3::new(x * a + offset, y * b + offset, z * c + offset);
        let positions = vec![p(0., 0., 0.), p(1., 0., 0.), p(1., 1., 0.), p(0., 1., 0.), p(0., 0., 1.), p(1., 0., 1.), p(1., 1., 1.), p(0., 1., 1.)];
        let triangles = vec![[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [2, 3, 7], [2, 7, 6], [1, 2, 6], [1, 6, 5], [0, 4, 7], [0, 7, 3]];
        TriMesh::new(positions, triangles).unwrap()
    }

    #[test]
    fn camera25_meshes_get_their_z_negated_and_stay_outward() {
        let dir = tempfile::tempdir().unwrap();
        let spec = DatasetSpec::camera25(dir.path(), "val");
        let mesh = cuboid(0.6, 0.64, 0.48, -0.3); // diagonal 1
        let path = dir.path().join("obj_models/val/03797390/abc/model.obj");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, write_obj(&mesh)).unwrap();
        let read = read_model_mesh(&spec, &instance("abc", Some("03797390"))).unwrap();
        for (a, b) in read.positions().iter().zip(mesh.positions()) {
            assert_eq!((a.x, a.y, a.z), (b.x, b.y, -b.z));
        }
        assert!(mesh.signed_volume() > 0.0 && (read.signed_volume() - mesh.signed_volume()).abs() < 1e-12, "outward faces stay outward");

        // Not unit-diagonal, no synset, no file: errors that name the file.
        std::fs::write(&path, write_obj(&cuboid(2.0, 2.0, 2.0, 0.0))).unwrap();
        let err = read_model_mesh(&spec, &instance("abc", Some("03797390"))).unwrap_err().to_string();
        assert!(err.contains("model.obj") && err.contains("box diagonal is 3.464"), "{err}");
        let err = read_model_mesh(&spec, &instance("abc", None)).unwrap_err().to_string();
        assert!(err.contains("no synset"), "{err}");
        let err = read_model_mesh(&spec, &instance("nope", Some("03797390"))).unwrap_err().to_string();
        assert!(err.contains("nope/model.obj"), "{err}");
    }

    #[test]
    fn real275_meshes_are_divided_by_their_diagonal() {
        let dir = tempfile::tempdir().unwrap();
        let spec = DatasetSpec::real275(dir.path(), "test");
        let (a, b, c) = (0.08, 0.2, 0.06);
        let models = dir.path().join("obj_models/real_test");
        std::fs::create_dir_all(&models).unwrap();
        std::fs::write(models.join("bottle_x_norm.obj"), write_obj(&cuboid(a, b, c, -0.03))).unwrap();
        std::fs::write(models.join("bottle_x_norm.txt"), format!("{a} {b} {c}\n")).unwrap();
        let read = read_model_mesh(&spec, &instance("bottle_x_norm", None)).unwrap();
        let diagonal = (a * a + b * b + c * c).sqrt();
        assert!((box_diagonal(&read) - 1.0).abs() < 1e-12);
        assert!((read.positions()[6].y - (b - 0.03) / diagonal).abs() < 1e-12);

        std::fs::write(models.join("bottle_x_norm.txt"), "0.5 0.5 0.5\n").unwrap();
        let err = read_model_mesh(&spec, &instance("bottle_x_norm", None)).unwrap_err().to_string();
        assert!(err.contains("bottle_x_norm.obj") && err.contains("bottle_x_norm.txt says 0.8660 m"), "{err}");
        std::fs::write(models.join("bottle_x_norm.txt"), "0.1 zero 0.1\n").unwrap();
        let err = read_model_mesh(&spec, &instance("bottle_x_norm", None)).unwrap_err().to_string();
        assert!(err.contains("bottle_x_norm.txt") && err.contains("not a number"), "{err}");
    }
}
