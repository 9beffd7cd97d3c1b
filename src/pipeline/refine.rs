//! The geometry of the graph-conv refinement stage (Mesh R-CNN's mesh head after cubify),
//! written once for its training tensors (`msos crops`) and for inference:
//!
//! * the **mesh graph**: the undirected edges of the cubified mesh ([`mesh_edges`]), and from them
//!   the padded neighbour list `nbr [V, K]` the ONNX graph aggregates with Gather + ReduceSum
//!   ([`neighbour_list`]; padding index `V`, which the graph maps to an appended zero row —
//!   docs/architecture.md §6 explains why not a scatter). Training aggregates over the same edges with
//!   `index_add`, which is the same sum;
//! * the **crop projection** ([`CropProjection`]): where a vertex of the normalised view frame
//!   lands in the crop, so the network can sample image features there (Mesh R-CNN's
//!   vert-align). The object is placed as the lifting stage places it before its fit: centre on
//!   the ray of the crop centre at depth `Z`, unit length `s = 2R`. In the camera frame a vertex
//!   `p` is then at `Z·(ray + a·p)` with `a = s / Z = 2·r_norm`, and its crop coordinate in
//!   `grid_sample`'s convention (`align_corners = False`: −1 and +1 are the crop's outer
//!   edges) is
//!
//!   `gx = (2·fx / H_o) · ((ray_x + a·p_x) / (1 + a·p_z) − ray_x)`, and the same for `y`.
//!
//!   Only `r_norm` enters (not `Z`): the projection is scale-free, as the crop is.
//!   The network computes this itself from the five numbers of [`CropProjection::to_array`], so
//!   every refinement stage samples at its current vertices.

use nalgebra::Point3;

use super::crop::CropWindow;
use crate::geometry::{Intrinsics, TriMesh};

/// The undirected edges of a mesh, each once as `[low, high]`, sorted.
pub fn mesh_edges(mesh: &TriMesh) -> Vec<[u32; 2]> {
    let mut edges: Vec<[u32; 2]> = mesh
        .triangles()
        .iter()
        .flat_map(|&[a, b, c]| [[a, b], [b, c], [c, a]])
        .filter(|[a, b]| a != b)
        .map(|[a, b]| [a.min(b), a.max(b)])
        .collect();
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// A padded neighbour list: row `i` holds the neighbours of vertex `i`, then the padding index
/// `vertices` up to `max_degree` entries.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NeighbourList {
    pub vertices: usize,
    /// `K`, the largest vertex degree (at least 1, so the tensor is never empty).
    pub max_degree: usize,
    /// Row-major `[V, K]`.
    pub indices: Vec<i64>,
}

/// The neighbour list of `vertices` vertices joined by `edges` (each undirected edge once).
/// Neighbours are listed in ascending order.
pub fn neighbour_list(vertices: usize, edges: &[[u32; 2]]) -> NeighbourList {
    let mut rows: Vec<Vec<i64>> = vec![Vec::new(); vertices];
    for &[a, b] in edges {
        let (a, b) = (a as usize, b as usize);
        if a < vertices && b < vertices {
            rows[a].push(b as i64);
            rows[b].push(a as i64);
        }
    }
    let max_degree = rows.iter().map(Vec::len).max().unwrap_or(0).max(1);
    let mut indices = Vec::with_capacity(vertices * max_degree);
    for mut row in rows {
        row.sort_unstable();
        row.resize(max_degree, vertices as i64);
        indices.extend(row);
    }
    NeighbourList { vertices, max_degree, indices }
}

/// The five numbers from which the refinement network projects vertices into the crop (see the
/// module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropProjection {
    /// The crop centre's ray, `x/z` and `y/z`.
    pub ray_x: f64,
    pub ray_y: f64,
    /// `a = s / Z = 2·r_norm`: the view frame's unit length over the centre depth.
    pub diameter_over_depth: f64,
    /// `2·fx / H_o` and `2·fy / H_o`: normalised image coordinates → crop coordinates.
    pub gain_x: f64,
    pub gain_y: f64,
}

impl CropProjection {
    /// The projection for a crop window of an image with `intrinsics` and an object of
    /// normalised radius `r_norm`. `None` unless every number is finite (and `r_norm > 0`).
    pub fn new(window: &CropWindow, intrinsics: &Intrinsics, r_norm: f64) -> Option<Self> {
        let projection = Self {
            ray_x: (window.center_px.x - intrinsics.cx()) / intrinsics.fx(),
            ray_y: (window.center_px.y - intrinsics.cy()) / intrinsics.fy(),
            diameter_over_depth: 2.0 * r_norm,
            gain_x: 2.0 * intrinsics.fx() / window.side_px,
            gain_y: 2.0 * intrinsics.fy() / window.side_px,
        };
        let numbers = projection.to_array();
        (numbers.iter().all(|v| v.is_finite()) && r_norm > 0.0).then_some(projection)
    }

    /// `[ray_x, ray_y, a, gain_x, gain_y]`, the network's `proj` input.
    pub fn to_array(&self) -> [f32; 5] {
        [self.ray_x, self.ray_y, self.diameter_over_depth, self.gain_x, self.gain_y].map(|v| v as f32)
    }

    /// The crop coordinate (`grid_sample` convention) of a point of the normalised view frame,
    /// or `None` if it is not in front of the camera.
    pub fn project(&self, point_in_view: &Point3<f64>) -> Option<[f64; 2]> {
        let a = self.diameter_over_depth;
        let z = 1.0 + a * point_in_view.z;
        (z > 0.0).then(|| {
            [
                self.gain_x * ((self.ray_x + a * point_in_view.x) / z - self.ray_x),
                self.gain_y * ((self.ray_y + a * point_in_view.y) / z - self.ray_y),
            ]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::crop::{CropConfig, PixelBox};
    use crate::pipeline::targets::camera_from_view_point;
    use nalgebra::Point2;

    #[test]
    fn edges_and_neighbours_of_a_tetrahedron() {
        let positions = vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0), Point3::new(0.0, 1.0, 0.0), Point3::new(0.0, 0.0, 1.0)];
        let mesh = TriMesh::new(positions, vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]).unwrap();
        let edges = mesh_edges(&mesh);
        assert_eq!(edges, vec![[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]);
        let nbr = neighbour_list(4, &edges);
        assert_eq!(nbr.max_degree, 3);
        assert_eq!(nbr.indices, vec![1, 2, 3, 0, 2, 3, 0, 1, 3, 0, 1, 2]);
    }

    #[test]
    fn rows_are_padded_with_the_vertex_count() {
        // A path 0 - 1 - 2 and an isolated vertex 3.
        let nbr = neighbour_list(4, &[[0, 1], [1, 2]]);
        assert_eq!(nbr.max_degree, 2);
        assert_eq!(nbr.indices, vec![1, 4, 0, 2, 1, 4, 4, 4]);
        // No edges at all still gives a [V, 1] tensor of padding.
        assert_eq!(neighbour_list(2, &[]).indices, vec![2, 2]);
    }

    #[test]
    fn projection_matches_the_camera_on_the_crop() {
        // A known answer: the camera projection of the placed vertex, mapped to the crop window.
        let intrinsics = Intrinsics::camera25();
        let bbox = PixelBox { x_min: 400.0, y_min: 100.0, x_max: 479.0, y_max: 199.0 };
        let window = CropWindow::for_box(&bbox, &CropConfig::new(96)).unwrap();
        let (depth_m, radius_m) = (0.9, 0.12);
        let projection = CropProjection::new(&window, &intrinsics, radius_m / depth_m).unwrap();
        let ray = nalgebra::Vector3::new(projection.ray_x, projection.ray_y, 1.0);
        let center = Point3::from(ray * depth_m);
        for p in [Point3::new(0.0, 0.0, 0.0), Point3::new(0.3, -0.2, 0.1), Point3::new(-0.5, 0.5, -0.4)] {
            let [gx, gy] = projection.project(&p).unwrap();
            let pixel = intrinsics.project(&camera_from_view_point(&p, &center, radius_m)).unwrap();
            // grid_sample: crop coordinate c ∈ [-1, 1] ↔ crop pixel (c + 1)·P/2 − ½.
            let p_px = window.size_px as f64;
            let expected = window.crop_from_image(&Point2::new(pixel.x, pixel.y));
            assert!(((gx + 1.0) * p_px / 2.0 - 0.5 - expected.x).abs() < 1e-9, "{gx} {expected}");
            assert!(((gy + 1.0) * p_px / 2.0 - 0.5 - expected.y).abs() < 1e-9, "{gy} {expected}");
        }
        assert!(projection.project(&Point3::new(0.0, 0.0, -1.0 / projection.diameter_over_depth)).is_none());
        assert!(CropProjection::new(&window, &intrinsics, 0.0).is_none());
    }
}
