//! 3D boxes of the NOCS benchmark: corners from extents, and the 3D IoU of two boxes in the three
//! modes `msos eval` offers (docs/architecture.md §5), with the benchmark's symmetric-object maximum.
//!
//! A box is what a benchmark record stores: a raw 4×4 `[s·R | t]` (camera_from_object, s = metric
//! box diagonal) and the extents of the box in the normalised object frame. The matrix is kept as
//! the record has it rather than turned into a [`nalgebra::Similarity3`]: the records round it to 9
//! decimals, so it is only nearly a similarity, and the reference evaluation computes on the raw
//! numbers. Everything is f64; the evaluation rounds IoUs to f32 itself, as the reference does.
//!
//! * [`IouMode::Legacy`]: what NOCS and SPD compute. The min/max reduction runs over the three
//!   coordinates of each corner instead of over the corners, which makes it an 8-dimensional box
//!   IoU (see [`iou_legacy`]). Every paper before ~2022 reports with it.
//! * [`IouMode::Aabb`]: the intended computation, the IoU of the camera-frame axis-aligned boxes of
//!   the 8 transformed corners.
//! * [`IouMode::Oriented`]: the exact IoU of the two oriented boxes (see [`iou_oriented`]).

use std::cell::RefCell;
use std::f64::consts::PI;

use nalgebra::{Matrix3, Matrix4, Point3, Vector3};

use super::GeometryError;

/// Which 3D IoU the benchmark uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IouMode {
    /// The NOCS/SPD code as published, with its min/max over the wrong axis.
    Legacy,
    /// IoU of the camera-frame axis-aligned boxes of the transformed corners.
    Aabb,
    /// Exact IoU of the two oriented boxes.
    Oriented,
}

impl IouMode {
    pub const ALL: [IouMode; 3] = [IouMode::Legacy, IouMode::Aabb, IouMode::Oriented];

    /// The name used on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Legacy => "legacy",
            Self::Aabb => "aabb",
            Self::Oriented => "oriented",
        }
    }

    /// One line saying what the mode computes, for report titles.
    pub const fn description(self) -> &'static str {
        match self {
            Self::Legacy => "the NOCS/SPD code as published, min/max over the wrong axis; papers before ~2022 report it",
            Self::Aabb => "IoU of the camera-frame axis-aligned boxes",
            Self::Oriented => "exact IoU of the oriented boxes",
        }
    }
}

impl std::fmt::Display for IouMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for IouMode {
    type Err = GeometryError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|mode| mode.name() == s)
            .ok_or_else(|| GeometryError::InvalidConfig(format!("unknown IoU mode {s:?} (legacy, aabb or oriented)")))
    }
}

/// A box as the benchmark records store it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectBox {
    /// The raw `[s·R | t]` matrix, last row `0 0 0 1`.
    pub camera_from_object: Matrix4<f64>,
    /// Extents along the object axes in the normalised object frame (the metric box is `s · extents`).
    pub extents: Vector3<f64>,
}

/// Number of rotations about the prediction's y axis tried for symmetric objects (2π·i/20).
pub const SYMMETRY_STEPS: usize = 20;

/// The 8 corners of a box centred at the origin, in the benchmark's order (signs of x, y, z):
/// `(+,+,+) (+,+,−) (−,+,+) (−,+,−) (+,−,+) (+,−,−) (−,−,+) (−,−,−)`. The legacy IoU pairs corners by
/// index, so the order is part of its definition.
pub fn box_corners(extents: &Vector3<f64>) -> [Point3<f64>; 8] {
    let h = extents / 2.0;
    std::array::from_fn(|k| {
        let x = if k & 2 == 0 { h.x } else { -h.x };
        let y = if k & 4 == 0 { h.y } else { -h.y };
        let z = if k & 1 == 0 { h.z } else { -h.z };
        Point3::new(x, y, z)
    })
}

/// The corners of [`box_corners`] mapped into the camera frame by the full 4×4 (w = 1 because the
/// last row is `0 0 0 1`). Sums run in the order of a row-by-column product.
pub fn corners_in_camera(object_box: &ObjectBox) -> [Point3<f64>; 8] {
    let m = &object_box.camera_from_object;
    box_corners(&object_box.extents).map(|c| {
        let row = |i: usize| m[(i, 0)] * c.x + m[(i, 1)] * c.y + m[(i, 2)] * c.z + m[(i, 3)];
        Point3::new(row(0), row(1), row(2))
    })
}

/// The homogeneous rotation by `theta` about the y axis.
pub fn y_rotation(theta: f64) -> Matrix4<f64> {
    let (s, c) = (theta.sin(), theta.cos());
    Matrix4::new(c, 0.0, s, 0.0, 0.0, 1.0, 0.0, 0.0, -s, 0.0, c, 0.0, 0.0, 0.0, 0.0, 1.0)
}

/// The legacy NOCS/SPD 3D IoU, reproduced exactly (fixtures README §3.2).
///
/// For each corner k, `hi_k`/`lo_k` are the max/min of that corner's three camera-frame
/// coordinates; the result is the IoU of the two 8-dimensional boxes `Π_k [lo_k, hi_k]`, corner k of
/// one box paired with corner k of the other. Not a geometric IoU: it depends on where the boxes sit
/// in the camera frame.
pub fn iou_legacy(a: &ObjectBox, b: &ObjectBox) -> f64 {
    let spread = |p: &Point3<f64>| (p.x.max(p.y).max(p.z), p.x.min(p.y).min(p.z));
    let (ca, cb) = (corners_in_camera(a), corners_in_camera(b));
    let mut overlap = [0.0; 8];
    let (mut vol_a, mut vol_b) = (1.0, 1.0);
    for k in 0..8 {
        let ((hi_a, lo_a), (hi_b, lo_b)) = (spread(&ca[k]), spread(&cb[k]));
        overlap[k] = hi_a.min(hi_b) - lo_a.max(lo_b);
        vol_a *= hi_a - lo_a;
        vol_b *= hi_b - lo_b;
    }
    box_iou(&overlap, vol_a, vol_b)
}

/// IoU of the camera-frame axis-aligned bounding boxes of the two sets of transformed corners.
pub fn iou_aabb(a: &ObjectBox, b: &ObjectBox) -> f64 {
    let bounds = |corners: &[Point3<f64>; 8]| {
        let mut lo = corners[0].coords;
        let mut hi = corners[0].coords;
        for c in &corners[1..] {
            lo = lo.inf(&c.coords);
            hi = hi.sup(&c.coords);
        }
        (lo, hi)
    };
    let ((lo_a, hi_a), (lo_b, hi_b)) = (bounds(&corners_in_camera(a)), bounds(&corners_in_camera(b)));
    let overlap: [f64; 3] = std::array::from_fn(|i| hi_a[i].min(hi_b[i]) - lo_a[i].max(lo_b[i]));
    let (ea, eb) = (hi_a - lo_a, hi_b - lo_b);
    box_iou(&overlap, ea.x * ea.y * ea.z, eb.x * eb.y * eb.z)
}

/// The reference's box IoU from per-axis overlaps: intersection 0 if any overlap is negative,
/// otherwise their product (taken in axis order).
fn box_iou(overlap: &[f64], vol_a: f64, vol_b: f64) -> f64 {
    let intersection =
        if overlap.iter().any(|&o| o < 0.0) { 0.0 } else { overlap.iter().fold(1.0, |acc, &o| acc * o) };
    intersection / (vol_a + vol_b - intersection)
}

/// The 3D IoU of two boxes in the given mode.
pub fn iou(mode: IouMode, a: &ObjectBox, b: &ObjectBox) -> f64 {
    match mode {
        IouMode::Legacy => iou_legacy(a, b),
        IouMode::Aabb => iou_aabb(a, b),
        IouMode::Oriented => iou_oriented(a, b),
    }
}

/// The benchmark's IoU of a prediction with a ground-truth box. With `symmetric` (bottle, bowl,
/// can, or a mug whose GT handle is hidden) it is the maximum over the prediction turned about its
/// own object y axis by 2π·i/20, i = 0..19 (the matrix right-multiplied by the rotation; the GT
/// never moves; the running maximum starts at 0). NaN IoUs are skipped by the maximum, as Python's
/// `max(max_iou, nan)` keeps `max_iou`.
pub fn benchmark_iou(mode: IouMode, prediction: &ObjectBox, ground_truth: &ObjectBox, symmetric: bool) -> f64 {
    if !symmetric {
        return iou(mode, prediction, ground_truth);
    }
    let cube_frame = (mode == IouMode::Oriented).then(|| CubeFrame::of(ground_truth));
    let mut best = 0.0f64;
    for i in 0..SYMMETRY_STEPS {
        let theta = 2.0 * PI * i as f64 / SYMMETRY_STEPS as f64;
        let rotated = ObjectBox {
            camera_from_object: product(&prediction.camera_from_object, &y_rotation(theta)),
            extents: prediction.extents,
        };
        let value = match &cube_frame {
            Some(frame) => frame.iou(&rotated),
            None => iou(mode, &rotated, ground_truth),
        };
        // Python's max(a, b) returns a unless b > a.
        if value > best {
            best = value;
        }
    }
    best
}

/// Row-by-column 4×4 product with each sum taken in index order, as a plain matrix product does.
fn product(a: &Matrix4<f64>, b: &Matrix4<f64>) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)] + a[(i, 3)] * b[(3, j)])
}

/// Volume of a box: `|det(sR)| · Π extents` (the matrix may carry a reflection).
pub fn box_volume(object_box: &ObjectBox) -> f64 {
    let e = &object_box.extents;
    linear_part(&object_box.camera_from_object).determinant().abs() * e.x * e.y * e.z
}

fn linear_part(m: &Matrix4<f64>) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(0, 0).into_owned()
}

/// The exact IoU of two oriented boxes (each a parallelepiped if its matrix is not exactly a
/// similarity).
///
/// Method: box `a` is mapped into the frame where box `b` is the cube `[-1, 1]³` (an affine map, so
/// volume ratios are preserved). `a`'s convex polyhedron, as 6 outward face polygons, is clipped by
/// the cube's 6 half-spaces one after another: each face polygon by Sutherland–Hodgman, and each cut
/// closed by a cap polygon on the cutting plane (the cut points ordered by angle). The volume of the
/// clipped polyhedron follows from the divergence theorem, `V = Σ_faces Σ_fan (p0 · (p1 × p2)) / 6`.
/// A cut point is always computed from the inside end of its edge, so the two faces sharing an edge
/// get the same point, and the polyhedron stays closed up to the last bit.
/// Boxes whose bounding spheres are apart, or that a cube plane separates, give 0 without clipping.
pub fn iou_oriented(a: &ObjectBox, b: &ObjectBox) -> f64 {
    CubeFrame::of(b).iou(a)
}

/// The volume of the intersection of two oriented boxes (see [`iou_oriented`]).
pub fn intersection_volume_oriented(a: &ObjectBox, b: &ObjectBox) -> f64 {
    CubeFrame::of(b).intersection_volume(a)
}

/// What the oriented IoU needs of the fixed box `b`, computed once for the 20 turns of a
/// symmetric prediction: the map into the frame where `b` is the cube `[-1, 1]³`, its bounding
/// sphere and its volume. `to_cube` is `None` for a degenerate box.
struct CubeFrame {
    centre: Vector3<f64>,
    radius: f64,
    to_cube: Option<Matrix3<f64>>,
    volume: f64,
}

impl CubeFrame {
    fn of(b: &ObjectBox) -> Self {
        let centre = b.camera_from_object.fixed_view::<3, 1>(0, 3).into_owned();
        let volume = box_volume(b);
        let to_cube = if volume.is_nan() || volume <= 0.0 {
            None
        } else {
            linear_part(&b.camera_from_object)
                .try_inverse()
                .map(|inverse| Matrix3::from_diagonal(&b.extents.map(|e| 2.0 / e)) * inverse)
        };
        Self { centre, radius: bounding_radius(&corners_in_camera(b), &centre), to_cube, volume }
    }

    fn iou(&self, a: &ObjectBox) -> f64 {
        let vol_a = box_volume(a);
        let intersection = self.intersection_volume(a);
        intersection / (vol_a + self.volume - intersection)
    }

    fn intersection_volume(&self, a: &ObjectBox) -> f64 {
        let vol_a = box_volume(a);
        // Degenerate (zero or NaN volume) boxes intersect nothing.
        let Some(to_cube) = self.to_cube.filter(|_| vol_a > 0.0) else {
            return 0.0;
        };
        let corners_a = corners_in_camera(a);
        let centre_a = a.camera_from_object.fixed_view::<3, 1>(0, 3).into_owned();
        if (centre_a - self.centre).norm() > bounding_radius(&corners_a, &centre_a) + self.radius {
            return 0.0;
        }
        let corners = corners_a.map(|c| Point3::from(to_cube * (c.coords - self.centre)));
        // The map from a's object frame into the cube frame may reverse orientation; faces are
        // listed outward for a proper one.
        let reversed = (to_cube * linear_part(&a.camera_from_object)).determinant() < 0.0;
        let volume_in_cube = with_scratch(|scratch| clipped_volume(&corners, reversed, scratch));
        volume_in_cube * self.volume / 8.0
    }
}

fn bounding_radius(corners: &[Point3<f64>; 8], centre: &Vector3<f64>) -> f64 {
    corners.iter().map(|c| (c.coords - centre).norm()).fold(0.0, f64::max)
}

/// Faces of a box as corner indices, counter-clockwise seen from outside (for the corner order of
/// [`box_corners`] and a proper rotation).
const FACES: [[usize; 4]; 6] = [[1, 0, 4, 5], [7, 6, 2, 3], [2, 0, 1, 3], [7, 5, 4, 6], [4, 0, 2, 6], [7, 3, 1, 5]];

/// A polyhedron as face polygons, each with its own copy of its vertices (faces[i] = start, len).
#[derive(Default)]
struct Polyhedron {
    vertices: Vec<Point3<f64>>,
    faces: Vec<(usize, usize)>,
}

impl Polyhedron {
    fn clear(&mut self) {
        self.vertices.clear();
        self.faces.clear();
    }

    fn volume(&self) -> f64 {
        let mut six_volume = 0.0;
        for &(start, len) in &self.faces {
            let face = &self.vertices[start..start + len];
            let p0 = face[0].coords;
            for w in face[1..].windows(2) {
                six_volume += p0.dot(&w[0].coords.cross(&w[1].coords));
            }
        }
        six_volume / 6.0
    }
}

/// Reused buffers, so the clipping does not allocate once warm.
#[derive(Default)]
struct ClipScratch {
    current: Polyhedron,
    next: Polyhedron,
    cap: Vec<(f64, Point3<f64>)>,
}

thread_local! {
    static SCRATCH: RefCell<ClipScratch> = RefCell::new(ClipScratch::default());
}

fn with_scratch<T>(f: impl Fn(&mut ClipScratch) -> T) -> T {
    let shared = SCRATCH.try_with(|cell| cell.try_borrow_mut().ok().map(|mut scratch| f(&mut scratch)));
    match shared {
        Ok(Some(value)) => value,
        // Re-entered or torn down: a fresh buffer works the same, only slower.
        _ => f(&mut ClipScratch::default()),
    }
}

/// The volume of the part of the box with these corners inside the cube `[-1, 1]³`.
fn clipped_volume(corners: &[Point3<f64>; 8], reversed: bool, scratch: &mut ClipScratch) -> f64 {
    // Planes that all corners satisfy cannot cut; a plane that all corners violate separates.
    let mut planes = [(0usize, 0.0f64); 6];
    let mut n_planes = 0;
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let distances = corners.map(|c| sign * c[axis] - 1.0);
            if distances.iter().all(|&d| d > 0.0) {
                return 0.0;
            }
            if distances.iter().any(|&d| d > 0.0) {
                planes[n_planes] = (axis, sign);
                n_planes += 1;
            }
        }
    }
    let current = &mut scratch.current;
    current.clear();
    for face in FACES {
        let start = current.vertices.len();
        if reversed {
            current.vertices.extend(face.iter().rev().map(|&k| corners[k]));
        } else {
            current.vertices.extend(face.iter().map(|&k| corners[k]));
        }
        current.faces.push((start, 4));
    }
    for &(axis, sign) in &planes[..n_planes] {
        clip(&scratch.current, axis, sign, &mut scratch.next, &mut scratch.cap);
        std::mem::swap(&mut scratch.current, &mut scratch.next);
        if scratch.current.faces.is_empty() {
            return 0.0;
        }
    }
    scratch.current.volume().max(0.0)
}

/// Clips `src` by the half-space `sign · p[axis] ≤ 1` into `dst`, closing the cut with a cap face.
fn clip(src: &Polyhedron, axis: usize, sign: f64, dst: &mut Polyhedron, cap: &mut Vec<(f64, Point3<f64>)>) {
    dst.clear();
    cap.clear();
    let distance = |p: &Point3<f64>| sign * p[axis] - 1.0;
    let cut = |inside: &Point3<f64>, d_in: f64, outside: &Point3<f64>, d_out: f64| {
        let t = d_in / (d_in - d_out);
        let mut x = inside + (outside - inside) * t;
        x[axis] = sign; // exactly on the plane
        x
    };
    for &(start, len) in &src.faces {
        let face = &src.vertices[start..start + len];
        let out_start = dst.vertices.len();
        // Edges (previous → current), starting with the closing edge.
        let mut p = &face[len - 1];
        let mut dp = distance(p);
        for q in face {
            let dq = distance(q);
            if dp <= 0.0 {
                dst.vertices.push(*p);
            }
            if (dp <= 0.0) != (dq <= 0.0) {
                let x = if dp <= 0.0 { cut(p, dp, q, dq) } else { cut(q, dq, p, dp) };
                dst.vertices.push(x);
                cap.push((0.0, x));
            }
            (p, dp) = (q, dq);
        }
        let out_len = dst.vertices.len() - out_start;
        if out_len >= 3 {
            dst.faces.push((out_start, out_len));
        } else {
            dst.vertices.truncate(out_start);
        }
    }
    if cap.len() < 3 {
        return;
    }
    // Cap on the plane: (u, v) = the next two axes cyclically, so e_u × e_v = e_axis; counter-
    // clockwise in (u, v) is outward for sign > 0.
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let n = cap.len() as f64;
    let (cu, cv) = cap.iter().fold((0.0, 0.0), |(su, sv), (_, p)| (su + p[u] / n, sv + p[v] / n));
    for (angle, p) in cap.iter_mut() {
        *angle = sign * pseudo_angle(p[u] - cu, p[v] - cv);
    }
    cap.sort_by(|x, y| x.0.total_cmp(&y.0));
    let start = dst.vertices.len();
    for (_, p) in cap.iter() {
        if dst.vertices.len() == start || dst.vertices.last() != Some(p) {
            dst.vertices.push(*p);
        }
    }
    while dst.vertices.len() > start + 1 && dst.vertices.last() == dst.vertices.get(start) {
        dst.vertices.pop();
    }
    let len = dst.vertices.len() - start;
    if len >= 3 {
        dst.faces.push((start, len));
    } else {
        dst.vertices.truncate(start);
    }
}

/// A cheap stand-in for `atan2(dy, dx)` with the same order: increasing with the angle from the
/// +x direction, in [0, 4). The centre itself maps to 0.
fn pseudo_angle(dx: f64, dy: f64) -> f64 {
    let l1 = dx.abs() + dy.abs();
    if l1 == 0.0 {
        return 0.0;
    }
    let p = dx / l1;
    if dy >= 0.0 { 1.0 - p } else { 3.0 + p }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn object_box(scale: f64, rotation: Rotation3<f64>, t: Vector3<f64>, extents: Vector3<f64>) -> ObjectBox {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(rotation.matrix() * scale));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
        ObjectBox { camera_from_object: m, extents }
    }

    fn laptop() -> ObjectBox {
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0)));
        object_box(0.3, r, Vector3::new(0.10, -0.05, 0.80), Vector3::new(0.698005, 0.488603, 0.523504))
    }

    fn shifted(b: &ObjectBox, d: Vector3<f64>) -> ObjectBox {
        let mut moved = *b;
        for i in 0..3 {
            moved.camera_from_object[(i, 3)] += d[i];
        }
        moved
    }

    #[test]
    fn corners_follow_the_reference_order() {
        let c = box_corners(&Vector3::new(2.0, 4.0, 6.0));
        let signs = [(1, 1, 1), (1, 1, -1), (-1, 1, 1), (-1, 1, -1), (1, -1, 1), (1, -1, -1), (-1, -1, 1), (-1, -1, -1)];
        for (k, (sx, sy, sz)) in signs.into_iter().enumerate() {
            assert_eq!(c[k], Point3::new(sx as f64, 2.0 * sy as f64, 3.0 * sz as f64));
        }
    }

    #[test]
    fn faces_are_outward_and_give_the_box_volume() {
        let mut scratch = ClipScratch::default();
        let corners = box_corners(&Vector3::new(0.5, 0.25, 1.0));
        // Entirely inside the cube: no plane cuts, the volume is the box's own.
        assert!((clipped_volume(&corners, false, &mut scratch) - 0.125).abs() < 1e-15);
    }

    #[test]
    fn readme_laptop_table() {
        let b = laptop();
        let cases = [
            (Vector3::new(0.02, 0.0, 0.0), 0.9504, 0.8256),
            (Vector3::new(0.0, 0.02, 0.0), 0.8685, 0.7599),
            (Vector3::new(0.0, 0.0, 0.02), 0.8292, 0.7741),
            (Vector3::new(0.05, 0.0, 0.0), 0.9310, 0.6145),
        ];
        for (d, legacy, aabb) in cases {
            let moved = shifted(&b, d);
            assert!((iou_legacy(&moved, &b) - legacy).abs() < 5e-5, "legacy {d:?}: {}", iou_legacy(&moved, &b));
            assert!((iou_aabb(&moved, &b) - aabb).abs() < 5e-5, "aabb {d:?}: {}", iou_aabb(&moved, &b));
        }
    }

    #[test]
    fn identical_boxes_have_iou_one_in_every_mode() {
        let b = laptop();
        assert_eq!(iou_legacy(&b, &b), 1.0);
        assert_eq!(iou_aabb(&b, &b), 1.0);
        assert!((iou_oriented(&b, &b) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn oriented_matches_aabb_for_axis_aligned_boxes() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let e = |rng: &mut ChaCha8Rng| Vector3::new(rng.random_range(0.2..1.0), rng.random_range(0.2..1.0), rng.random_range(0.2..1.0));
            let t = |rng: &mut ChaCha8Rng| Vector3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(0.5..0.7));
            let a = object_box(rng.random_range(0.1..0.3), Rotation3::identity(), t(&mut rng), e(&mut rng));
            let b = object_box(rng.random_range(0.1..0.3), Rotation3::identity(), t(&mut rng), e(&mut rng));
            let (o, x) = (iou_oriented(&a, &b), iou_aabb(&a, &b));
            assert!((o - x).abs() < 1e-12, "oriented {o} aabb {x}");
        }
    }

    #[test]
    fn oriented_of_a_turned_cube_is_analytic() {
        // A unit cube and the same cube turned 45° about z: the intersection is an octagonal
        // prism of height 1.
        let e = Vector3::new(1.0, 1.0, 1.0);
        let a = object_box(1.0, Rotation3::identity(), Vector3::zeros(), e);
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::z()), PI / 4.0);
        let b = object_box(1.0, r, Vector3::zeros(), e);
        // Octagon = unit square minus 4 corner triangles cut by |x + y| ≤ √2/2, legs 1 − √2/2.
        let leg = 1.0 - 2f64.sqrt() / 2.0;
        let inter = 1.0 - 2.0 * leg * leg;
        let expected = inter / (2.0 - inter);
        assert!((iou_oriented(&a, &b) - expected).abs() < 1e-12, "{} vs {expected}", iou_oriented(&a, &b));
        assert!((iou_oriented(&b, &a) - expected).abs() < 1e-12);
    }

    #[test]
    fn separated_and_reflected_boxes() {
        let b = laptop();
        assert_eq!(iou_oriented(&shifted(&b, Vector3::new(1.0, 0.0, 0.0)), &b), 0.0);
        // A reflection in the matrix (det < 0) describes the same box.
        let mut mirrored = b;
        for i in 0..3 {
            mirrored.camera_from_object[(i, 0)] *= -1.0;
        }
        assert!((iou_oriented(&mirrored, &b) - 1.0).abs() < 1e-12);
        assert!((box_volume(&mirrored) - box_volume(&b)).abs() < 1e-15);
    }

    #[test]
    fn oriented_is_exact_in_degenerate_configurations() {
        let e = Vector3::new(0.4, 0.6, 0.4);
        let a = object_box(0.5, Rotation3::identity(), Vector3::new(0.0, 0.0, 1.0), e);
        // Coplanar faces everywhere: a quarter turn about y maps the box onto itself.
        let quarter = Rotation3::from_axis_angle(&Vector3::y_axis(), PI / 2.0);
        let b = object_box(0.5, quarter, Vector3::new(0.0, 0.0, 1.0), e);
        assert!((iou_oriented(&a, &b) - 1.0).abs() < 1e-12);
        // Touching along a face: no volume in common.
        let touching = shifted(&a, Vector3::new(0.2, 0.0, 0.0));
        assert!(iou_oriented(&a, &touching).abs() < 1e-12);
        // Half overlap along x: I = V/2, U = 3V/2.
        let half = shifted(&a, Vector3::new(0.1, 0.0, 0.0));
        assert!((iou_oriented(&a, &half) - 1.0 / 3.0).abs() < 1e-12);
        // Nearly identical: tiny turns give IoUs just below 1, never NaN or above 1.
        for k in 1..8 {
            let tiny = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0)), 10f64.powi(-2 * k));
            let c = object_box(0.5, tiny, Vector3::new(0.0, 0.0, 1.0), e);
            let v = iou_oriented(&a, &c);
            assert!(v <= 1.0 + 1e-12 && v > 0.9, "{v}");
        }
    }

    #[test]
    fn symmetric_maximum_is_at_least_the_plain_iou_and_identity_first() {
        let b = laptop();
        let moved = shifted(&b, Vector3::new(0.01, 0.0, 0.0));
        for mode in IouMode::ALL {
            let plain = iou(mode, &moved, &b);
            assert!(benchmark_iou(mode, &moved, &b, true) >= plain);
            assert_eq!(benchmark_iou(mode, &moved, &b, false), plain);
        }
        assert_eq!(y_rotation(0.0), Matrix4::identity());
    }

    #[test]
    fn pseudo_angle_orders_like_atan2() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let angle = |dx: f64, dy: f64| dy.atan2(dx).rem_euclid(2.0 * PI);
        for _ in 0..2000 {
            let (a, b): ((f64, f64), (f64, f64)) =
                ((rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)), (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)));
            let (pa, pb) = (pseudo_angle(a.0, a.1), pseudo_angle(b.0, b.1));
            assert_eq!(pa < pb, angle(a.0, a.1) < angle(b.0, b.1), "{a:?} {b:?}");
        }
    }

    #[test]
    fn mode_names_round_trip() {
        for mode in IouMode::ALL {
            assert_eq!(mode.name().parse::<IouMode>().unwrap(), mode);
        }
        assert!("bogus".parse::<IouMode>().is_err());
    }
}
