//! Triangle meshes: a validated indexed mesh, its normals, surface sampling and OBJ text.

use nalgebra::Point3;

use super::GeometryError;

/// An indexed triangle mesh. Positions are in whatever frame the owner says (the name of the
/// variable holding it should say it: `mesh_in_object`, `mesh_in_camera`), in metres or in
/// normalised object units.
///
/// Invariants, checked by [`TriMesh::new`]: every position is finite and every index is in range.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    positions: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A validated mesh. Rejects non-finite positions and out-of-range indices.
    pub fn new(positions: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self, GeometryError> {
        if let Some(i) = positions.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
            return Err(GeometryError::InvalidMesh(format!("vertex {i} is not finite")));
        }
        let n = positions.len();
        if let Some((t, tri)) = triangles.iter().enumerate().find(|(_, tri)| tri.iter().any(|&i| i as usize >= n)) {
            return Err(GeometryError::InvalidMesh(format!(
                "triangle {t} {tri:?} indexes past the {n} vertices"
            )));
        }
        Ok(Self { positions, triangles })
    }

    pub fn positions(&self) -> &[Point3<f64>] {
        &self.positions
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Consumes the mesh into its parts.
    pub fn into_parts(self) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        (self.positions, self.triangles)
    }

    /// The three corners of triangle `t`.
    pub fn triangle_points(&self, t: usize) -> [Point3<f64>; 3] {
        let [a, b, c] = self.triangles[t];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    /// The same mesh with every vertex mapped by `f` (e.g. a similarity into the camera frame).
    /// Fails if `f` produces a non-finite position.
    pub fn map_positions(&self, f: impl Fn(&Point3<f64>) -> Point3<f64>) -> Result<Self, GeometryError> {
        Self::new(self.positions.iter().map(f).collect(), self.triangles.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validates_indices_and_finiteness() {
        let p = vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0)];
        assert!(TriMesh::new(p.clone(), vec![[0, 1, 2]]).is_ok());
        assert!(TriMesh::new(p.clone(), vec![[0, 1, 3]]).is_err());
        let mut bad = p;
        bad[1].x = f64::NAN;
        assert!(TriMesh::new(bad, vec![[0, 1, 2]]).is_err());
    }
}
