//! Triangle meshes: a validated indexed mesh, its normals, surface sampling and OBJ text.

use nalgebra::{Point3, Vector3};

use super::GeometryError;

/// Points sampled on a mesh surface with the unit normal of the triangle each lies on.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceSamples {
    pub points: Vec<Point3<f64>>,
    pub normals: Vec<Vector3<f64>>,
}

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

    /// `(b − a) × (c − a)` of triangle `t`: twice its area along its normal.
    fn scaled_normal(&self, t: usize) -> Vector3<f64> {
        let [a, b, c] = self.triangle_points(t);
        (b - a).cross(&(c - a))
    }

    /// Unit normal of every triangle by the right-hand rule (counter-clockwise `a → b → c` seen
    /// from the side it points to); the zero vector for a degenerate triangle (collinear
    /// corners, to rounding: the sine of the angle at `a` below 10⁻¹²).
    pub fn face_normals(&self) -> Vec<Vector3<f64>> {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle_points(t);
                let n = self.scaled_normal(t);
                let length = n.norm();
                if length > 1e-12 * (b - a).norm() * (c - a).norm() && length.is_finite() {
                    n / length
                } else {
                    Vector3::zeros()
                }
            })
            .collect()
    }

    /// Unit normal at every vertex: the area-weighted mean of the normals of the triangles
    /// around it; the zero vector for a vertex on no (non-degenerate) triangle.
    pub fn vertex_normals(&self) -> Vec<Vector3<f64>> {
        let mut sums = vec![Vector3::zeros(); self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            let n = self.scaled_normal(t);
            for &i in tri {
                sums[i as usize] += n;
            }
        }
        sums.into_iter().map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::zeros)).collect()
    }

    /// Total area of the triangles.
    pub fn surface_area(&self) -> f64 {
        (0..self.triangles.len()).map(|t| 0.5 * self.scaled_normal(t).norm()).sum()
    }

    /// Signed volume enclosed (divergence theorem): positive for a closed mesh oriented outward.
    pub fn signed_volume(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle_points(t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    /// Axis-aligned bounding box `(min, max)` of the vertices (also those on no triangle);
    /// `None` for a mesh without vertices.
    pub fn bounding_box(&self) -> Option<(Point3<f64>, Point3<f64>)> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))))
    }

    /// `n` points uniformly distributed over the surface (a triangle is picked with probability
    /// proportional to its area, then a uniform point in it by the square-root barycentric
    /// map), each with its triangle's unit normal — the scheme of pytorch3d's
    /// `sample_points_from_meshes`, which Mesh R-CNN's metrics use. Three uniform draws from
    /// `rng` per sample, so a seeded RNG gives the same samples.
    ///
    /// Fails if the mesh has no surface area (no triangles, or only degenerate ones) while
    /// `n > 0`.
    pub fn sample_surface<R: rand::Rng + ?Sized>(
        &self,
        n: usize,
        rng: &mut R,
    ) -> Result<SurfaceSamples, GeometryError> {
        if n == 0 {
            return Ok(SurfaceSamples::default());
        }
        let mut cumulative = Vec::with_capacity(self.triangles.len());
        let mut total = 0.0;
        for t in 0..self.triangles.len() {
            total += 0.5 * self.scaled_normal(t).norm();
            cumulative.push(total);
        }
        if !(total > 0.0 && total.is_finite()) {
            return Err(GeometryError::InvalidMesh(format!(
                "cannot sample a surface of area {total} ({} triangles)",
                self.triangles.len()
            )));
        }
        let face_normals = self.face_normals();
        let mut samples = SurfaceSamples { points: Vec::with_capacity(n), normals: Vec::with_capacity(n) };
        for _ in 0..n {
            let u = rng.random::<f64>() * total;
            // First triangle whose cumulative area exceeds u: zero-area triangles are never picked.
            let t = cumulative.partition_point(|&c| c <= u).min(cumulative.len() - 1);
            let [a, b, c] = self.triangle_points(t);
            let s = rng.random::<f64>().sqrt();
            let r = rng.random::<f64>();
            samples.points.push(Point3::from(a.coords * (1.0 - s) + b.coords * (s * (1.0 - r)) + c.coords * (s * r)));
            samples.normals.push(face_normals[t]);
        }
        Ok(samples)
    }
}

/// A UV sphere of `radius` about `center`: poles on ±y, `stacks` bands (≥ 2), `slices` sectors
/// (≥ 3), outward counter-clockwise triangles, `2·slices·(stacks − 1)` of them. Closed and
/// watertight (a test mesh for rasterizing, voxelizing and benchmarks).
pub fn uv_sphere(center: Point3<f64>, radius: f64, stacks: u32, slices: u32) -> Result<TriMesh, GeometryError> {
    if stacks < 2 || slices < 3 || !(radius.is_finite() && radius > 0.0) {
        return Err(GeometryError::InvalidMesh(format!(
            "a UV sphere needs stacks >= 2, slices >= 3 and a positive radius (got {stacks}, {slices}, {radius})"
        )));
    }
    let mut positions = vec![center + Vector3::new(0.0, radius, 0.0)];
    for i in 1..stacks {
        let theta = std::f64::consts::PI * f64::from(i) / f64::from(stacks);
        for j in 0..slices {
            let phi = 2.0 * std::f64::consts::PI * f64::from(j) / f64::from(slices);
            positions.push(center + radius * Vector3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin()));
        }
    }
    positions.push(center + Vector3::new(0.0, -radius, 0.0));
    let south = positions.len() as u32 - 1;
    let ring = |i: u32, j: u32| 1 + (i - 1) * slices + j % slices;
    let mut triangles = Vec::new();
    for j in 0..slices {
        triangles.push([0, ring(1, j + 1), ring(1, j)]);
        for i in 1..stacks - 1 {
            let (a, b, c, d) = (ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
        triangles.push([south, ring(stacks - 1, j), ring(stacks - 1, j + 1)]);
    }
    TriMesh::new(positions, triangles)
}

/// Small meshes with known geometry for the tests of the geometry module.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;

    /// The axis-aligned box `[min, max]`, 8 vertices, 12 outward counter-clockwise triangles.
    pub(crate) fn cuboid(min: Point3<f64>, max: Point3<f64>) -> TriMesh {
        // Corner i has x from bit 0, y from bit 1, z from bit 2.
        let positions = (0..8)
            .map(|i| {
                let pick = |bit: u32, lo: f64, hi: f64| if i & (1 << bit) == 0 { lo } else { hi };
                Point3::new(pick(0, min.x, max.x), pick(1, min.y, max.y), pick(2, min.z, max.z))
            })
            .collect();
        let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
        let triangles = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
        TriMesh::new(positions, triangles).unwrap()
    }

    /// The cube `[0, side]³`.
    pub(crate) fn cube(side: f64) -> TriMesh {
        cuboid(Point3::origin(), Point3::new(side, side, side))
    }

    /// A UV sphere of `radius` about the origin (see [`super::uv_sphere`]).
    pub(crate) fn uv_sphere(radius: f64, stacks: u32, slices: u32) -> TriMesh {
        super::uv_sphere(Point3::origin(), radius, stacks, slices).unwrap()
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

    use super::fixtures::{cube, uv_sphere};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn face_normals_follow_the_right_hand_rule() {
        let p =
            vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0), Point3::new(2.0, 0.0, 0.0)];
        let mesh = TriMesh::new(p, vec![[0, 1, 2], [0, 2, 1], [0, 1, 3], [1, 1, 2]]).unwrap();
        let n = mesh.face_normals();
        assert_eq!(n[0], Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(n[1], Vector3::new(0.0, 0.0, -1.0));
        assert_eq!(n[2], Vector3::zeros(), "collinear");
        assert_eq!(n[3], Vector3::zeros(), "repeated vertex");
    }

    #[test]
    fn cube_normals_point_outward_and_area_is_six() {
        let mesh = cube(1.0);
        let centre = Point3::new(0.5, 0.5, 0.5);
        for (t, n) in mesh.face_normals().iter().enumerate() {
            let [a, b, c] = mesh.triangle_points(t);
            let face_centre = Point3::from((a.coords + b.coords + c.coords) / 3.0);
            // Axis-aligned, unit, pointing away from the centre.
            assert_eq!(n.iter().map(|v| v.abs()).sum::<f64>(), 1.0, "{n}");
            assert!(n.dot(&(face_centre - centre)) > 0.0, "triangle {t}: {n}");
        }
        for (v, n) in mesh.positions().iter().zip(mesh.vertex_normals()) {
            assert!((n.norm() - 1.0).abs() < 1e-15);
            // Every corner normal lies strictly inside the corner's octant.
            let outward = v - centre;
            assert!((0..3).all(|k| n[k] * outward[k] > 0.0), "{v}: {n}");
        }
        assert!((mesh.surface_area() - 6.0).abs() < 1e-15);
        assert_eq!(mesh.bounding_box(), Some((Point3::origin(), Point3::new(1.0, 1.0, 1.0))));
    }

    #[test]
    fn uv_sphere_is_closed_and_rejects_bad_arguments() {
        let sphere = super::uv_sphere(Point3::new(1.0, 2.0, 3.0), 0.5, 4, 6).unwrap();
        assert_eq!(sphere.triangles().len(), 2 * 6 * 3);
        assert!(sphere.positions().iter().all(|p| ((p - Point3::new(1.0, 2.0, 3.0)).norm() - 0.5).abs() < 1e-12));
        assert!(super::uv_sphere(Point3::origin(), 1.0, 1, 6).is_err());
        assert!(super::uv_sphere(Point3::origin(), 1.0, 4, 2).is_err());
        assert!(super::uv_sphere(Point3::origin(), 0.0, 4, 6).is_err());
        assert!(super::uv_sphere(Point3::origin(), f64::NAN, 4, 6).is_err());
    }

    #[test]
    fn sphere_vertex_normals_are_radial_and_area_converges() {
        let mesh = uv_sphere(2.0, 32, 64);
        for (v, n) in mesh.positions().iter().zip(mesh.vertex_normals()) {
            assert!(n.dot(&(v.coords / 2.0)) > 0.999, "{v}: {n}");
        }
        // The inscribed polyhedron's area is a little under 4πr² = 50.27.
        let area = mesh.surface_area();
        assert!(area < 16.0 * std::f64::consts::PI && area > 0.99 * 16.0 * std::f64::consts::PI, "{area}");
        let (lo, hi) = mesh.bounding_box().unwrap();
        assert!((lo.y + 2.0).abs() < 1e-15 && (hi.y - 2.0).abs() < 1e-15);
    }

    #[test]
    fn empty_mesh_has_no_box_and_cannot_be_sampled() {
        let mesh = TriMesh::new(vec![], vec![]).unwrap();
        assert_eq!(mesh.bounding_box(), None);
        assert_eq!(mesh.surface_area(), 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(matches!(mesh.sample_surface(10, &mut rng), Err(GeometryError::InvalidMesh(_))));
        assert_eq!(mesh.sample_surface(0, &mut rng).unwrap(), SurfaceSamples::default());
        let flat = TriMesh::new(
            vec![Point3::origin(), Point3::new(1.0, 1.0, 1.0), Point3::new(2.0, 2.0, 2.0)],
            vec![[0, 1, 2]],
        )
        .unwrap();
        assert!(matches!(flat.sample_surface(10, &mut rng), Err(GeometryError::InvalidMesh(_))));
    }

    #[test]
    fn sampling_is_area_weighted_uniform_and_seeded() {
        // Triangle 0 (z = 0) has area 1, triangle 1 (z = 1) area 3, and a degenerate one between.
        let p = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(3.0, 0.0, 1.0),
            Point3::new(0.0, 2.0, 1.0),
        ];
        let mesh = TriMesh::new(p, vec![[0, 1, 2], [0, 0, 1], [3, 4, 5]]).unwrap();
        assert_eq!(mesh.surface_area(), 4.0);
        let n = 40_000;
        let samples = mesh.sample_surface(n, &mut ChaCha8Rng::seed_from_u64(11)).unwrap();
        assert_eq!(samples, mesh.sample_surface(n, &mut ChaCha8Rng::seed_from_u64(11)).unwrap());
        let on_first: Vec<_> = samples.points.iter().filter(|p| p.z == 0.0).collect();
        let on_second: Vec<_> = samples.points.iter().filter(|p| (p.z - 1.0).abs() < 1e-15).collect();
        assert_eq!(on_first.len() + on_second.len(), n, "every sample lies on a triangle's plane");
        // Binomial(40000, 1/4): mean 10000, σ ≈ 87; 4σ.
        assert!((on_first.len() as f64 - 10_000.0).abs() < 350.0, "{}", on_first.len());
        // Inside the triangles, and uniform there: the mean of the samples is the centroid
        // (σ of each coordinate's mean ≲ 0.01 for the larger triangle at these counts).
        assert!(on_first.iter().all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x / 2.0 + p.y <= 1.0 + 1e-12));
        assert!(on_second.iter().all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x / 3.0 + p.y / 2.0 <= 1.0 + 1e-12));
        let mean = |pts: &[&Point3<f64>]| pts.iter().fold(Vector3::zeros(), |acc, p| acc + p.coords) / pts.len() as f64;
        assert!((mean(&on_first) - Vector3::new(2.0 / 3.0, 1.0 / 3.0, 0.0)).norm() < 0.02);
        assert!((mean(&on_second) - Vector3::new(1.0, 2.0 / 3.0, 1.0)).norm() < 0.03);
        assert!(samples.normals.iter().all(|n| *n == Vector3::new(0.0, 0.0, 1.0)));
    }
}
