//! Lifting (`f_scale`): the normalised mesh `M_norm`, the network's depth `Z` and radius `R`,
//! and the detected 2D box → the metric mesh in the camera frame.
//!
//! # Model
//!
//! A vertex `m` of `M_norm` (normalised view frame: camera axes, unit = box diagonal) lands at
//! `c + s·m` in the camera frame ([`crate::pipeline::targets::camera_from_view_point`]), where
//! `c = (x, y, z)` is the object centre and `s = 2R` the metric diagonal. The start is the
//! paper's placement: `c` on the ray through the box centre at depth `Z`, `s = 2R`.
//!
//! # What is fitted, and why
//!
//! The projection of `c + s·m` is unchanged when `(c, s)` is multiplied by any `λ > 0`: a box
//! twice as far and twice as big looks the same. So the four box edges fix only three things —
//! the direction of the centre ray (2) and the apparent size `s / z` (1) — and one more fact is
//! needed to fix the scale of the whole. We take it from `Z`: **`z = Z` is held fixed** and
//! `x`, `y`, `s` are fitted. `Z` is the network's direct, scale-free estimate (NOCE), and it is
//! the quantity RGB-OD corrects (`Z̃ = Z + d − D_r`), which assumes the mesh was rendered with
//! its centre at exactly `Z`. Fitting `x, y` and a common factor of `(Z, R)` instead (keeping
//! `R/Z`) would fit nothing: that factor is the invisible `λ` above. Fitting `s` with `z` fixed
//! lets the detected box (a measurement) correct the apparent size the network guessed through
//! `r_norm`; `r_norm` stays as a weak prior.
//!
//! # The fit
//!
//! Least squares over the box edges, in pixels: the projected bounds of the mesh vertices (the
//! bounds of a polyhedron's projection are attained at vertices) against the detected box taken
//! as the continuous extent `[x_min − ½, x_max + ½] × [y_min − ½, y_max + ½]` (a mask covers the
//! pixels whose centres the object covers, so its true edge lies half a pixel out on average).
//! Edges on the image border are **not fitted**: the object may go on beyond them. Priors, also
//! in pixels: `w_s · L · (s/s₀ − 1)` with `L` the longer box side (so `w_s = 0.1` makes a 10 %
//! scale change cost as much as a 1 %-of-box edge error: the box dominates where its edges are
//! seen), and `w_p · f/Z · (x − x₀)` (likewise `y`), which only matters when both edges of an
//! axis are on the border. Gauss–Newton on the active extreme vertices (the bounds are
//! piecewise smooth), with a backtracking line search so the cost never increases; it stops
//! when no edge moves by more than 10⁻⁶ px (at most [`LiftConfig::max_iterations`]).

use nalgebra::{Matrix3, Point3, Vector3};

use crate::geometry::{ImageSize, Intrinsics, TriMesh};
use crate::pipeline::crop::PixelBox;
use crate::pipeline::targets::camera_from_view_point;

/// Settings of the lifting fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftConfig {
    /// Gauss–Newton iterations at most (0 = keep the initial placement).
    pub max_iterations: usize,
    /// Weight `w_s` of the prior `s = 2R` (see the module docs); > 0 keeps the fit well posed
    /// when no edge can be fitted.
    pub scale_prior_weight: f64,
    /// Weight `w_p` of the prior keeping the centre on the box-centre ray; must be > 0.
    pub position_prior_weight: f64,
    /// Every vertex must stay at camera `z ≥ near_m` (metres).
    pub near_m: f64,
}

impl Default for LiftConfig {
    fn default() -> Self {
        Self { max_iterations: 20, scale_prior_weight: 0.1, position_prior_weight: 1e-3, near_m: 0.01 }
    }
}

/// The lifted object.
#[derive(Debug, Clone, PartialEq)]
pub struct LiftResult {
    /// Object centre in the camera frame; its `z` is the `Z` the lift was given.
    pub center_in_camera: Point3<f64>,
    /// Metric diagonal `s = 2R`, metres.
    pub scale_m: f64,
    /// `c + s·m` for every vertex `m` of `M_norm`.
    pub mesh_in_camera: TriMesh,
    /// Which box edges were fitted: left, top, right, bottom (false = on the image border).
    pub fitted_edges: [bool; 4],
    /// Projected mesh bound minus detected box edge, pixels: left, top, right, bottom.
    pub box_residual_px: [f64; 4],
    /// Gauss–Newton iterations taken.
    pub iterations: usize,
}

impl LiftResult {
    /// Centre depth `Z`, metres.
    pub fn depth_m(&self) -> f64 {
        self.center_in_camera.z
    }

    /// Bounding-sphere radius `R = s/2`, metres.
    pub fn radius_m(&self) -> f64 {
        self.scale_m / 2.0
    }
}

/// Projected bounds of the placed mesh and their derivatives with respect to `(x, y, s)`.
struct Bounds {
    /// left, top, right, bottom.
    edges: [f64; 4],
    jacobian: [Vector3<f64>; 4],
}

/// Lifts `M_norm` (see the module docs). `Err` says why it cannot be placed (non-positive depth
/// or radius, an empty mesh, a mesh reaching behind the camera): a per-object failure.
pub fn lift_mesh(
    mesh_in_view: &TriMesh,
    bbox: &PixelBox,
    intrinsics: &Intrinsics,
    image_size: ImageSize,
    depth_m: f64,
    radius_m: f64,
    config: &LiftConfig,
) -> Result<LiftResult, String> {
    if !(depth_m.is_finite() && depth_m > 0.0) {
        return Err(format!("depth Z = {depth_m} m is not positive"));
    }
    if !(radius_m.is_finite() && radius_m > 0.0) {
        return Err(format!("radius R = {radius_m} m is not positive"));
    }
    if mesh_in_view.positions().is_empty() {
        return Err("the mesh has no vertices".to_owned());
    }
    if ![bbox.x_min, bbox.y_min, bbox.x_max, bbox.y_max].iter().all(|v| v.is_finite()) {
        return Err("the box is not finite".to_owned());
    }
    let vertices = mesh_in_view.positions();
    let target = [bbox.x_min - 0.5, bbox.y_min - 0.5, bbox.x_max + 0.5, bbox.y_max + 0.5];
    let (w, h) = (f64::from(image_size.width), f64::from(image_size.height));
    let fitted_edges = [bbox.x_min > 0.0, bbox.y_min > 0.0, bbox.x_max < w - 1.0, bbox.y_max < h - 1.0];
    let start = intrinsics.back_project(&bbox.center(), depth_m);
    let s0 = 2.0 * radius_m;
    let side_px = bbox.width().max(bbox.height()).max(1.0);
    let (fx, fy) = (intrinsics.fx(), intrinsics.fy());

    let bounds = |p: &Vector3<f64>| place_and_project(vertices, p, depth_m, intrinsics, config.near_m);
    // Residual rows (value, gradient): the fitted edges, then the three priors.
    let rows = |p: &Vector3<f64>, b: &Bounds| -> Vec<(f64, Vector3<f64>)> {
        let mut rows: Vec<(f64, Vector3<f64>)> =
            (0..4).filter(|&k| fitted_edges[k]).map(|k| (b.edges[k] - target[k], b.jacobian[k])).collect();
        let ws = config.scale_prior_weight * side_px;
        rows.push((ws * (p.z / s0 - 1.0), Vector3::new(0.0, 0.0, ws / s0)));
        let (wx, wy) = (config.position_prior_weight * fx / depth_m, config.position_prior_weight * fy / depth_m);
        rows.push((wx * (p.x - start.x), Vector3::new(wx, 0.0, 0.0)));
        rows.push((wy * (p.y - start.y), Vector3::new(0.0, wy, 0.0)));
        rows
    };
    let cost = |r: &[(f64, Vector3<f64>)]| r.iter().map(|(v, _)| v * v).sum::<f64>();

    let mut params = Vector3::new(start.x, start.y, s0);
    let Some(mut current) = bounds(&params) else {
        return Err(format!(
            "placed at Z = {depth_m:.3} m with R = {radius_m:.3} m the mesh reaches behind z = {} m",
            config.near_m
        ));
    };
    let mut iterations = 0;
    while iterations < config.max_iterations {
        iterations += 1;
        let r = rows(&params, &current);
        let (normal, gradient) = r.iter().fold((Matrix3::zeros(), Vector3::zeros()), |(a, g), (v, j)| (a + j * j.transpose(), g + j * *v));
        let Some(step) = normal.cholesky().map(|c| -c.solve(&gradient)) else { break };
        let before = cost(&r);
        let mut t = 1.0;
        let mut accepted = None;
        while t > 1e-4 {
            let candidate = params + step * t;
            if candidate.z > 0.0
                && let Some(b) = bounds(&candidate)
                && cost(&rows(&candidate, &b)) <= before
            {
                accepted = Some((candidate, b));
                break;
            }
            t *= 0.5;
        }
        let Some((candidate, b)) = accepted else { break };
        let moved_px = (0..4).map(|k| (b.edges[k] - current.edges[k]).abs()).fold(0.0, f64::max);
        params = candidate;
        current = b;
        if moved_px < 1e-6 {
            break;
        }
    }
    let center_in_camera = Point3::new(params.x, params.y, depth_m);
    let scale_m = params.z;
    let mesh_in_camera = mesh_in_view
        .map_positions(|m| camera_from_view_point(m, &center_in_camera, scale_m / 2.0))
        .map_err(|err| format!("placing the mesh: {err}"))?;
    let box_residual_px = std::array::from_fn(|k| current.edges[k] - target[k]);
    Ok(LiftResult { center_in_camera, scale_m, mesh_in_camera, fitted_edges, box_residual_px, iterations })
}

/// Bounds of the projection of `c + s·m` (`c = (p.x, p.y, z)`, `s = p.z`); `None` when a vertex
/// comes nearer than `near_m`.
fn place_and_project(vertices: &[Point3<f64>], p: &Vector3<f64>, z: f64, k: &Intrinsics, near_m: f64) -> Option<Bounds> {
    let (x, y, s) = (p.x, p.y, p.z);
    let (fx, fy, cx, cy) = (k.fx(), k.fy(), k.cx(), k.cy());
    let mut edges = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    let mut jacobian = [Vector3::zeros(); 4];
    for m in vertices {
        let (px, py, pz) = (x + s * m.x, y + s * m.y, z + s * m.z);
        // NaN fails this test too.
        if pz.is_nan() || pz < near_m {
            return None;
        }
        let u = fx * px / pz + cx;
        let v = fy * py / pz + cy;
        let du = || Vector3::new(fx / pz, 0.0, fx * (m.x * pz - px * m.z) / (pz * pz));
        let dv = || Vector3::new(0.0, fy / pz, fy * (m.y * pz - py * m.z) / (pz * pz));
        if u < edges[0] {
            edges[0] = u;
            jacobian[0] = du();
        }
        if u > edges[2] {
            edges[2] = u;
            jacobian[2] = du();
        }
        if v < edges[1] {
            edges[1] = v;
            jacobian[1] = dv();
        }
        if v > edges[3] {
            edges[3] = v;
            jacobian[3] = dv();
        }
    }
    Some(Bounds { edges, jacobian })
}

#[cfg(test)]
mod tests {
    use nalgebra::{Similarity3, UnitQuaternion};

    use super::*;
    use crate::geometry::raster::{rasterize, RasterConfig};

    /// A box of the given extents (unit diagonal after `/ diag`), rotated into the view frame.
    fn box_in_view(extents: [f64; 3], rotation: &UnitQuaternion<f64>) -> TriMesh {
        let diag = (extents[0].powi(2) + extents[1].powi(2) + extents[2].powi(2)).sqrt();
        let positions = (0..8)
            .map(|i| {
                let pick = |bit: u32, e: f64| if i & (1 << bit) == 0 { -e / 2.0 } else { e / 2.0 } / diag;
                rotation * Point3::new(pick(0, extents[0]), pick(1, extents[1]), pick(2, extents[2]))
            })
            .collect();
        let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
        let triangles = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
        TriMesh::new(positions, triangles).unwrap()
    }

    #[test]
    fn recovers_a_rendered_box_with_the_right_depth_and_a_wrong_radius() {
        let k = Intrinsics::camera25();
        let size = k.size().unwrap();
        let rotation = UnitQuaternion::from_euler_angles(0.4, -0.7, 0.2);
        let mesh_in_view = box_in_view([0.3, 0.5, 0.2], &rotation);
        let (center, radius) = (Point3::new(0.12, -0.05, 0.9), 0.11);
        let placed = mesh_in_view.map_positions(|m| camera_from_view_point(m, &center, radius)).unwrap();
        let buffer = rasterize(&placed, &Similarity3::identity(), &k, size, &RasterConfig::default()).unwrap();
        let mask: Vec<bool> = buffer.depth_m().iter().map(|d| d.is_finite()).collect();
        let bbox = PixelBox::of_mask(&mask, size.width).unwrap();
        let lifted = lift_mesh(&mesh_in_view, &bbox, &k, size, center.z, radius * 1.25, &LiftConfig::default()).unwrap();
        assert_eq!(lifted.fitted_edges, [true; 4]);
        assert_eq!(lifted.depth_m(), center.z);
        let error_m = (lifted.center_in_camera - center).norm();
        assert!(error_m < 1.5e-3, "centre off by {error_m} m: {lifted:?}");
        assert!((lifted.radius_m() / radius - 1.0).abs() < 0.015, "radius {}", lifted.radius_m());
        assert!(lifted.box_residual_px.iter().all(|r| r.abs() < 0.6), "{:?}", lifted.box_residual_px);
        assert!(lifted.iterations <= 10);
    }

    #[test]
    fn border_edges_are_not_fitted_and_the_priors_keep_the_rest() {
        let k = Intrinsics::camera25();
        let size = k.size().unwrap();
        let mesh_in_view = box_in_view([0.3, 0.3, 0.3], &UnitQuaternion::identity());
        // Box touching the left and top image borders: only right and bottom are fitted.
        let bbox = PixelBox { x_min: 0.0, y_min: 0.0, x_max: 60.0, y_max: 80.0 };
        let lifted = lift_mesh(&mesh_in_view, &bbox, &k, size, 1.0, 0.1, &LiftConfig::default()).unwrap();
        assert_eq!(lifted.fitted_edges, [false, false, true, true]);
        assert!(lifted.box_residual_px[2].abs() < 0.5 && lifted.box_residual_px[3].abs() < 0.5, "{:?}", lifted.box_residual_px);
        // A mesh that reaches behind the camera, and bad depths, are failures with a reason.
        let err = lift_mesh(&mesh_in_view, &bbox, &k, size, 0.05, 1.0, &LiftConfig::default()).unwrap_err();
        assert!(err.contains("behind"), "{err}");
        assert!(lift_mesh(&mesh_in_view, &bbox, &k, size, -1.0, 0.1, &LiftConfig::default()).is_err());
        assert!(lift_mesh(&mesh_in_view, &bbox, &k, size, 1.0, f64::NAN, &LiftConfig::default()).is_err());
    }
}
