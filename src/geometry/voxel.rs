//! Voxel occupancy grids and the voxelization of watertight meshes.
//!
//! A [`VoxelGrid`] is an `n × n × n` block of cubic voxels: voxel `(x, y, z)` spans
//! `min + [x, x+1] · s` (and likewise in y, z) for voxel size `s`, its centre is
//! `min + (x + ½, y + ½, z + ½) · s`, and occupancy is stored at `(z·n + y)·n + x`. The MSOS
//! shape branch predicts such a grid over the NOCS unit cube ([`VoxelGrid::unit_cube`]).
//!
//! # Inside test of [`voxelize`]
//!
//! A voxel is occupied iff its centre is inside the mesh, by the **non-zero winding rule along
//! +x**: one line per voxel row (fixed y, z through the row's centres) collects its signed
//! crossings with the triangles (−1 where it leaves through a face whose normal points to +x,
//! +1 where it enters), and a centre is inside iff the crossings before it sum to non-zero.
//! For a watertight mesh this is exact, and it does not depend on the mesh's orientation.
//!
//! Ties are the common case, not the exception (cubified meshes put their face diagonals right
//! on the row lines): the point-in-triangle test in the yz plane evaluates each edge's
//! orientation in a canonical vertex order (so the two triangles sharing an edge get exactly
//! negated values) and breaks exact zeros by a symbolic perturbation of the line (Simulation
//! of Simplicity), so a line through an edge or a vertex counts exactly one crossing per sheet
//! of surface. Cost: each triangle visits only the rows its yz bounding box covers, then one
//! sort of the crossings — a 32³ grid of a 5k-triangle mesh takes about a millisecond.

use nalgebra::Point3;

use super::{GeometryError, TriMesh};

/// Largest supported resolution (1024³ voxels is already a gigabyte of occupancy).
pub const MAX_RESOLUTION: usize = 1024;

/// An `n³` occupancy grid over an axis-aligned cube.
#[derive(Clone, PartialEq)]
pub struct VoxelGrid {
    resolution: usize,
    min: Point3<f64>,
    voxel_size: f64,
    occupancy: Vec<bool>,
}

impl std::fmt::Debug for VoxelGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VoxelGrid")
            .field("resolution", &self.resolution)
            .field("min", &self.min)
            .field("voxel_size", &self.voxel_size)
            .field("occupied", &self.count())
            .finish()
    }
}

impl VoxelGrid {
    /// An empty grid of `resolution³` voxels of side `voxel_size` with its minimum corner at
    /// `min`. Fails unless `1 ≤ resolution ≤ MAX_RESOLUTION`, `min` is finite and `voxel_size`
    /// is finite and positive.
    pub fn new(resolution: usize, min: Point3<f64>, voxel_size: f64) -> Result<Self, GeometryError> {
        if resolution == 0 || resolution > MAX_RESOLUTION {
            return Err(GeometryError::InvalidVoxelGrid(format!(
                "resolution {resolution} is outside 1..={MAX_RESOLUTION}"
            )));
        }
        if !min.coords.iter().all(|c| c.is_finite()) {
            return Err(GeometryError::InvalidVoxelGrid(format!("minimum corner {min} is not finite")));
        }
        if !(voxel_size.is_finite() && voxel_size > 0.0) {
            return Err(GeometryError::InvalidVoxelGrid(format!("voxel size {voxel_size} must be finite and > 0")));
        }
        Ok(Self { resolution, min, voxel_size, occupancy: vec![false; resolution * resolution * resolution] })
    }

    /// An empty grid over the NOCS unit cube `[-0.5, 0.5]³`.
    pub fn unit_cube(resolution: usize) -> Result<Self, GeometryError> {
        let size = 1.0 / resolution.max(1) as f64;
        Self::new(resolution, Point3::new(-0.5, -0.5, -0.5), size)
    }

    /// A grid with the given occupancy, indexed `(z·n + y)·n + x`; fails when its length is
    /// not `n³` or when [`VoxelGrid::new`] would.
    pub fn from_occupancy(
        resolution: usize,
        min: Point3<f64>,
        voxel_size: f64,
        occupancy: Vec<bool>,
    ) -> Result<Self, GeometryError> {
        let mut grid = Self::new(resolution, min, voxel_size)?;
        if occupancy.len() != grid.occupancy.len() {
            return Err(GeometryError::InvalidVoxelGrid(format!(
                "{} occupancy values for a {resolution}³ grid",
                occupancy.len()
            )));
        }
        grid.occupancy = occupancy;
        Ok(grid)
    }

    fn index(&self, x: usize, y: usize, z: usize) -> Option<usize> {
        let n = self.resolution;
        (x < n && y < n && z < n).then(|| (z * n + y) * n + x)
    }

    /// Whether voxel `(x, y, z)` is occupied; outside the grid everything is empty.
    pub fn get(&self, x: usize, y: usize, z: usize) -> bool {
        self.index(x, y, z).is_some_and(|i| self.occupancy[i])
    }

    /// Sets voxel `(x, y, z)`; indices outside the grid are ignored (there is nothing to set).
    pub fn set(&mut self, x: usize, y: usize, z: usize, occupied: bool) {
        if let Some(i) = self.index(x, y, z) {
            self.occupancy[i] = occupied;
        }
    }

    /// `n`, the number of voxels along each axis.
    pub fn resolution(&self) -> usize {
        self.resolution
    }

    /// Minimum corner of the grid.
    pub fn min(&self) -> Point3<f64> {
        self.min
    }

    /// Side of one voxel.
    pub fn voxel_size(&self) -> f64 {
        self.voxel_size
    }

    /// Occupancy indexed `(z·n + y)·n + x`.
    pub fn occupancy(&self) -> &[bool] {
        &self.occupancy
    }

    /// Centre of voxel `(x, y, z)` (also defined past the grid, by the same formula).
    pub fn voxel_center(&self, x: usize, y: usize, z: usize) -> Point3<f64> {
        Point3::new(self.center_coordinate(0, x), self.center_coordinate(1, y), self.center_coordinate(2, z))
    }

    fn center_coordinate(&self, axis: usize, i: usize) -> f64 {
        self.min[axis] + (i as f64 + 0.5) * self.voxel_size
    }

    /// Number of occupied voxels.
    pub fn count(&self) -> usize {
        self.occupancy.iter().filter(|&&o| o).count()
    }
}

/// The grid with every voxel occupied iff its centre is inside `mesh` (non-zero winding along
/// +x, see the module docs); the input occupancy is replaced. Exact for watertight meshes; for
/// a mesh with holes, rows through a hole may fill or empty wrongly.
pub fn voxelize(mesh: &TriMesh, mut grid: VoxelGrid) -> Result<VoxelGrid, GeometryError> {
    let n = grid.resolution;
    // Row centres computed once, so every triangle tests the very same numbers.
    let ys: Vec<f64> = (0..n).map(|i| grid.center_coordinate(1, i)).collect();
    let zs: Vec<f64> = (0..n).map(|i| grid.center_coordinate(2, i)).collect();
    let row_range = |lo: f64, hi: f64, axis: usize| -> std::ops::Range<usize> {
        // Rows with centres in [lo, hi] are ceil(a)..=floor(b) for the fractional indices a, b;
        // floor(a)..=ceil(b) keeps a row whose centre the float estimate puts a hair outside
        // (the exact predicate, not this estimate, decides).
        let first = ((lo - grid.min[axis]) / grid.voxel_size - 0.5).floor();
        let last = ((hi - grid.min[axis]) / grid.voxel_size - 0.5).ceil();
        // Saturating casts: NaN and negatives go to 0, so an empty range stays empty.
        (first.max(0.0) as usize)..((last + 1.0).min(n as f64) as usize)
    };

    let mut crossings: Vec<Crossing> = Vec::new();
    for t in 0..mesh.triangles().len() {
        let [a, b, c] = mesh.triangle_points(t);
        let (y_lo, y_hi) = (a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y));
        let (z_lo, z_hi) = (a.z.min(b.z).min(c.z), a.z.max(b.z).max(c.z));
        if y_hi < ys[0] - grid.voxel_size || y_lo > ys[n - 1] + grid.voxel_size {
            continue;
        }
        if z_hi < zs[0] - grid.voxel_size || z_lo > zs[n - 1] + grid.voxel_size {
            continue;
        }
        let (j_rows, k_rows) = (row_range(y_lo, y_hi, 1), row_range(z_lo, z_hi, 2));
        let (pa, pb, pc) = ((a.y, a.z), (b.y, b.z), (c.y, c.z));
        for k in k_rows {
            for j in j_rows.clone() {
                let p = (ys[j], zs[k]);
                let (ea, sa) = edge_side(pb, pc, p);
                let (eb, sb) = edge_side(pc, pa, p);
                let (ec, sc) = edge_side(pa, pb, p);
                if sa != sb || sb != sc {
                    continue;
                }
                let sum = ea + eb + ec;
                let x = if sum != 0.0 { (ea * a.x + eb * b.x + ec * c.x) / sum } else { (a.x + b.x + c.x) / 3.0 };
                // Counter-clockwise in (y, z) = normal towards +x = leaving the solid along +x.
                let winding = if sa { -1 } else { 1 };
                crossings.push(Crossing { row: (k * n + j) as u32, x, winding });
            }
        }
    }
    crossings.sort_unstable_by(|p, q| p.row.cmp(&q.row).then(p.x.total_cmp(&q.x)));

    grid.occupancy.fill(false);
    let xs: Vec<f64> = (0..n).map(|i| grid.center_coordinate(0, i)).collect();
    let mut rest = crossings.as_slice();
    while let Some(first) = rest.first() {
        let row = first.row as usize;
        let end = rest.iter().position(|c| c.row != first.row).unwrap_or(rest.len());
        let (in_row, tail) = rest.split_at(end);
        rest = tail;
        let mut winding = 0_i32;
        let mut next = 0;
        for (i, &x) in xs.iter().enumerate() {
            while next < in_row.len() && in_row[next].x < x {
                winding += i32::from(in_row[next].winding);
                next += 1;
            }
            grid.occupancy[row * n + i] = winding != 0;
        }
    }
    Ok(grid)
}

/// A signed crossing of the line of voxel row `row = z·n + y` with the surface at `x`.
#[derive(Debug, Clone, Copy)]
struct Crossing {
    row: u32,
    x: f64,
    winding: i8,
}

/// Orientation of `p` against the directed edge `a → b` in the plane: the signed doubled
/// area (positive to the left) and whether `p` counts as left. The value is computed in a
/// canonical order of the endpoints, so `edge_side(b, a, p)` is its exact negation; a zero is
/// broken by moving `p` by `(ε, ε²)`, which is antisymmetric as well for distinct endpoints.
fn edge_side(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> (f64, bool) {
    let orient = |a: (f64, f64), b: (f64, f64)| (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0);
    let e = if a <= b { orient(a, b) } else { -orient(b, a) };
    let left = if e != 0.0 { e > 0.0 } else { a.1 > b.1 || (a.1 == b.1 && b.0 > a.0) };
    (e, left)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regular octahedron |x−c| + |y−c| + |z−c| ≤ r, outward counter-clockwise.
    fn octahedron(c: Point3<f64>, r: f64) -> TriMesh {
        let v = [
            c + nalgebra::Vector3::new(r, 0.0, 0.0),
            c + nalgebra::Vector3::new(-r, 0.0, 0.0),
            c + nalgebra::Vector3::new(0.0, r, 0.0),
            c + nalgebra::Vector3::new(0.0, -r, 0.0),
            c + nalgebra::Vector3::new(0.0, 0.0, r),
            c + nalgebra::Vector3::new(0.0, 0.0, -r),
        ];
        let triangles = vec![[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]];
        TriMesh::new(v.to_vec(), triangles).unwrap()
    }

    #[test]
    fn grid_indexing_and_validation() {
        let mut g = VoxelGrid::new(4, Point3::new(1.0, 2.0, 3.0), 0.5).unwrap();
        g.set(1, 2, 3, true);
        g.set(4, 0, 0, true); // ignored
        assert!(g.get(1, 2, 3) && !g.get(3, 2, 1) && !g.get(9, 9, 9));
        assert_eq!(g.count(), 1);
        assert!(g.occupancy()[(3 * 4 + 2) * 4 + 1]);
        assert_eq!(g.voxel_center(1, 2, 3), Point3::new(1.75, 3.25, 4.75));
        let u = VoxelGrid::unit_cube(32).unwrap();
        assert_eq!(u.voxel_center(0, 0, 0), Point3::new(-0.5 + 1.0 / 64.0, -0.5 + 1.0 / 64.0, -0.5 + 1.0 / 64.0));
        assert!(VoxelGrid::new(0, Point3::origin(), 1.0).is_err());
        assert!(VoxelGrid::new(MAX_RESOLUTION + 1, Point3::origin(), 1.0).is_err());
        assert!(VoxelGrid::new(4, Point3::origin(), 0.0).is_err());
        assert!(VoxelGrid::new(4, Point3::new(f64::NAN, 0.0, 0.0), 1.0).is_err());
        assert!(VoxelGrid::from_occupancy(2, Point3::origin(), 1.0, vec![true; 7]).is_err());
        assert_eq!(VoxelGrid::from_occupancy(2, Point3::origin(), 1.0, vec![true; 8]).unwrap().count(), 8);
    }

    #[test]
    fn sphere_matches_analytic_inside_test_away_from_the_surface() {
        let (c, r) = (Point3::new(0.013, -0.02, 0.007), 0.4);
        let sphere = crate::geometry::mesh::uv_sphere(c, r, 32, 64).unwrap();
        // Inscribed facets sit at most r(1 − cos(π/32)) ≈ 2e-3 inside the sphere.
        let band = 3e-3;
        for (n, flip) in [(32, false), (17, false), (32, true)] {
            let mesh = if flip {
                // Inward orientation: the non-zero rule does not care.
                let (p, t) = sphere.clone().into_parts();
                TriMesh::new(p, t.into_iter().map(|[a, b, c]| [a, c, b]).collect()).unwrap()
            } else {
                sphere.clone()
            };
            let g = voxelize(&mesh, VoxelGrid::unit_cube(n).unwrap()).unwrap();
            let mut checked = 0;
            for z in 0..n {
                for y in 0..n {
                    for x in 0..n {
                        let d = (g.voxel_center(x, y, z) - c).norm();
                        if (d - r).abs() > band {
                            assert_eq!(g.get(x, y, z), d < r, "voxel ({x}, {y}, {z}) at distance {d}");
                            checked += 1;
                        }
                    }
                }
            }
            assert!(checked > n * n * n * 9 / 10);
        }
    }

    #[test]
    fn lines_through_vertices_and_edges_count_once() {
        // 8³ unit grid, s = 1/8: centres at −7/16, −5/16, … The octahedron's tips and equatorial
        // vertices lie exactly on row lines, its yz-projected edges run along them.
        let g = VoxelGrid::unit_cube(8).unwrap();
        let s = g.voxel_size();
        let c = g.voxel_center(4, 4, 4) - nalgebra::Vector3::new(s / 4.0, 0.0, 0.0);
        let r = 2.0 * s;
        let oct = voxelize(&octahedron(c, r), g).unwrap();
        for z in 0..8 {
            for y in 0..8 {
                for x in 0..8 {
                    let d = oct.voxel_center(x, y, z) - c;
                    let l1 = d.x.abs() + d.y.abs() + d.z.abs();
                    assert!((l1 - r).abs() > 1e-9);
                    assert_eq!(oct.get(x, y, z), l1 < r, "voxel ({x}, {y}, {z}), |d|₁ = {l1}");
                }
            }
        }
        // |m + ¼| + |j| + |k| < 2 for integers m, j, k: 4 + 4·2 voxels.
        assert_eq!(oct.count(), 12);
    }

    #[test]
    fn boxes_fill_exactly_and_outside_meshes_leave_the_grid_empty() {
        // A box with faces between voxel centres, partly outside the grid.
        let positions = [[0.1, -0.3, -0.2], [0.6, 0.2, 0.45]];
        let corner = |i: usize| Point3::new(positions[i & 1][0], positions[(i >> 1) & 1][1], positions[(i >> 2) & 1][2]);
        let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
        let triangles: Vec<[u32; 3]> = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        let cube = TriMesh::new((0..8).map(corner).collect(), triangles.clone()).unwrap();
        let g = voxelize(&cube, VoxelGrid::unit_cube(10).unwrap()).unwrap();
        let mut expected = 0;
        for z in 0..10 {
            for y in 0..10 {
                for x in 0..10 {
                    let p = g.voxel_center(x, y, z);
                    let inside = (0..3).all(|k| p[k] > positions[0][k] && p[k] < positions[1][k]);
                    assert_eq!(g.get(x, y, z), inside);
                    expected += usize::from(inside);
                }
            }
        }
        assert_eq!(g.count(), expected);
        assert_eq!(expected, 4 * 5 * 6);
        let far = cube.map_positions(|p| p + nalgebra::Vector3::new(5.0, 0.0, 0.0)).unwrap();
        assert_eq!(voxelize(&far, VoxelGrid::unit_cube(10).unwrap()).unwrap().count(), 0);
    }
}
