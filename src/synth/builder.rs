//! Building procedural meshes from closed parts: surfaces of revolution (lathe profiles),
//! extruded convex outlines (boxes with rounded corners), and swept tubes — and normalising the
//! result into the NOCS object frame.
//!
//! Every part is a closed, consistently oriented (outward) surface with its own vertices, so every
//! edge of the union is shared by exactly two triangles. Parts of one object touch (a lens barrel
//! standing on a camera's front face) or interpenetrate only slightly (a mug handle sunk into the
//! wall by 0.6 of the wall thickness); a nonzero-winding inside test — the one
//! [`crate::geometry::voxel::voxelize`] uses — is exact for such a union, and a parity test
//! would differ only inside those slivers, far below a 32³ voxel.
//!
//! Each triangle carries a [`Part`] label (what it is made of, for texturing and for the mug's
//! handle visibility) and per-corner texture coordinates: around/height for revolved parts, the
//! unit square of the outline's bounding box for the caps of extrusions.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::dataset::Category;
use crate::geometry::TriMesh;

use super::SynthError;

/// What a triangle is made of; the renderer picks a material per part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// The object's main material.
    Body,
    /// A second material (a bottle cap, a can's metal ends, a camera's trim).
    Accent,
    /// A printed label band (bottles, cans).
    Label,
    /// A mug handle (its visibility is part of the ground truth).
    Handle,
    /// The inside of an open container (bowl, mug): shaded darker towards the bottom.
    Inner,
    /// A laptop display.
    Screen,
    /// A laptop keyboard deck.
    Keyboard,
    /// A camera lens barrel.
    Lens,
    /// Lens glass.
    Glass,
    /// Small details (buttons, flash windows).
    Detail,
}

/// A procedural object in the NOCS frame (docs/architecture.md §3): y up, centred on its tight box, unit box
/// diagonal. `extents` are the tight-box extents (the NOCS `scales`), with norm 1.
#[derive(Debug, Clone)]
pub struct SynthMesh {
    /// `None` for a distractor (class 0).
    pub category: Option<Category>,
    pub mesh: TriMesh,
    /// One label per triangle.
    pub parts: Vec<Part>,
    /// Texture coordinates per triangle corner, in the order of the triangle's vertices.
    pub corner_uv: Vec<[[f32; 2]; 3]>,
    pub extents: Vector3<f64>,
    /// How many closed parts the mesh is the union of.
    pub closed_parts: usize,
}

impl SynthMesh {
    /// Shading normals per triangle corner: the mean of the face normals around the corner's
    /// vertex that lie within `crease_deg` of the triangle's own normal, weighted by the face's
    /// angle at the vertex (independent of how quads were split), so curved surfaces look smooth
    /// while rims and box edges stay sharp.
    pub fn corner_normals(&self, crease_deg: f64) -> Vec<[Vector3<f32>; 3]> {
        let positions = self.mesh.positions();
        let triangles = self.mesh.triangles();
        let face: Vec<Vector3<f64>> = (0..triangles.len())
            .map(|t| {
                let [a, b, c] = self.mesh.triangle_points(t);
                (b - a).cross(&(c - a)).try_normalize(1e-300).unwrap_or_else(Vector3::zeros)
            })
            .collect();
        // (triangle, angle at the vertex) for every vertex.
        let mut incident: Vec<Vec<(u32, f64)>> = vec![Vec::new(); positions.len()];
        for (t, tri) in triangles.iter().enumerate() {
            let p = self.mesh.triangle_points(t);
            for k in 0..3 {
                let (e1, e2) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                incident[tri[k] as usize].push((t as u32, e1.angle(&e2)));
            }
        }
        let cos_crease = crease_deg.to_radians().cos();
        triangles
            .iter()
            .enumerate()
            .map(|(t, tri)| {
                let own = if face[t] == Vector3::zeros() { Vector3::y() } else { face[t] };
                tri.map(|v| {
                    let mut sum = Vector3::zeros();
                    for &(other, angle) in &incident[v as usize] {
                        let n = face[other as usize];
                        if n.dot(&own) >= cos_crease && angle.is_finite() {
                            sum += n * angle;
                        }
                    }
                    let n = sum.try_normalize(1e-300).unwrap_or(own);
                    Vector3::new(n.x as f32, n.y as f32, n.z as f32)
                })
            })
            .collect()
    }
}

/// Which parts the three kinds of faces of an extruded outline get.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PrismParts {
    /// The cap at the start of the extrusion.
    pub cap0: Part,
    /// The cap at its end.
    pub cap1: Part,
    pub side: Part,
}

impl PrismParts {
    pub fn all(part: Part) -> Self {
        Self { cap0: part, cap1: part, side: part }
    }
}

/// Accumulates closed parts in a build frame (y up, any units), then normalises.
#[derive(Debug, Default)]
pub(crate) struct MeshBuilder {
    positions: Vec<Point3<f64>>,
    triangles: Vec<[u32; 3]>,
    parts: Vec<Part>,
    uvs: Vec<[[f32; 2]; 3]>,
    closed_parts: usize,
}

impl MeshBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Revolves a profile of `[r, y]` points about the y axis (`segments` steps), then places it
    /// with `place`. Either both end points lie on the axis (`r = 0`, a closed solid; all other
    /// points off it), or no point does and the profile is a closed loop (a torus-like part).
    /// `segment_parts[i]` labels the band from point `i` to point `i + 1` (and, for a loop, the
    /// last entry the band closing it). Texture coordinates are (angle / 2π, y).
    pub fn revolve(
        &mut self,
        profile: &[[f64; 2]],
        segment_parts: &[Part],
        segments: usize,
        place: &Isometry3<f64>,
    ) -> Result<(), SynthError> {
        let m = profile.len();
        let on_axis = |p: &[f64; 2]| p[0] == 0.0;
        let closed_by_axis = m >= 3 && on_axis(&profile[0]) && on_axis(&profile[m - 1]);
        let rings: &[[f64; 2]] = if closed_by_axis { &profile[1..m - 1] } else { profile };
        let bands = if closed_by_axis { m - 1 } else { m };
        if segments < 3 || rings.len() < if closed_by_axis { 1 } else { 3 } {
            return Err(SynthError::InvalidProfile(format!("{m} profile points, {segments} segments")));
        }
        if let Some(p) = rings.iter().find(|p| !p[0].is_finite() || p[0] <= 0.0 || !p[1].is_finite()) {
            return Err(SynthError::InvalidProfile(format!(
                "point {p:?}: only the two end points may lie on the axis, and radii must be positive"
            )));
        }
        if segment_parts.len() != bands {
            return Err(SynthError::InvalidProfile(format!(
                "{} part labels for {bands} profile bands",
                segment_parts.len()
            )));
        }
        let start = self.triangles.len();
        let base = self.positions.len() as u32;
        let n = segments;
        let angle = |j: usize| std::f64::consts::TAU * j as f64 / n as f64;
        let ring_base = if closed_by_axis { base + 1 } else { base };
        if closed_by_axis {
            self.positions.push(place * Point3::new(0.0, profile[0][1], 0.0));
        }
        for p in rings {
            for j in 0..n {
                let (s, c) = angle(j).sin_cos();
                self.positions.push(place * Point3::new(p[0] * c, p[1], p[0] * s));
            }
        }
        let pole1 = self.positions.len() as u32;
        if closed_by_axis {
            self.positions.push(place * Point3::new(0.0, profile[m - 1][1], 0.0));
        }
        let vid = |ring: usize, j: usize| ring_base + (ring * n + j % n) as u32;
        let uv = |y: f64, j: usize| [j as f32 / n as f32, y as f32];
        let r = rings.len();
        let quad_bands = if closed_by_axis { r - 1 } else { r };
        for i in 0..quad_bands {
            let i1 = (i + 1) % r;
            let part = segment_parts[if closed_by_axis { i + 1 } else { i }];
            let (y0, y1) = (rings[i][1], rings[i1][1]);
            for j in 0..n {
                self.push([vid(i, j), vid(i, j + 1), vid(i1, j + 1)], [uv(y0, j), uv(y0, j + 1), uv(y1, j + 1)], part);
                self.push([vid(i, j), vid(i1, j + 1), vid(i1, j)], [uv(y0, j), uv(y1, j + 1), uv(y1, j)], part);
            }
        }
        if closed_by_axis {
            let (y_pole0, y_ring0) = (profile[0][1], rings[0][1]);
            let (y_pole1, y_last) = (profile[m - 1][1], rings[r - 1][1]);
            for j in 0..n {
                let mid = (j as f32 + 0.5) / n as f32;
                self.push(
                    [base, vid(0, j + 1), vid(0, j)],
                    [[mid, y_pole0 as f32], uv(y_ring0, j + 1), uv(y_ring0, j)],
                    segment_parts[0],
                );
                self.push(
                    [pole1, vid(r - 1, j), vid(r - 1, j + 1)],
                    [[mid, y_pole1 as f32], uv(y_last, j), uv(y_last, j + 1)],
                    segment_parts[m - 2],
                );
            }
        }
        self.close_part(start)
    }

    /// Extrudes a convex outline of `[u, v]` points (either winding) from `w0` to `w1`; `map`
    /// turns `(u, v, w)` into a build-frame point (so one function serves any axis and any
    /// placement). Caps are fans from the outline's centroid.
    pub fn prism(
        &mut self,
        outline: &[[f64; 2]],
        w0: f64,
        w1: f64,
        parts: PrismParts,
        map: impl Fn(f64, f64, f64) -> Point3<f64>,
    ) -> Result<(), SynthError> {
        let n = outline.len();
        if n < 3 || w1.is_nan() || w0.is_nan() || w1 <= w0 {
            return Err(SynthError::InvalidProfile(format!("prism with {n} outline points from {w0} to {w1}")));
        }
        let start = self.triangles.len();
        let base = self.positions.len() as u32;
        let centroid = outline.iter().fold([0.0, 0.0], |acc, p| [acc[0] + p[0] / n as f64, acc[1] + p[1] / n as f64]);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in outline {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let cap_uv = |p: &[f64; 2]| {
            [((p[0] - lo[0]) / (hi[0] - lo[0]).max(1e-12)) as f32, ((p[1] - lo[1]) / (hi[1] - lo[1]).max(1e-12)) as f32]
        };
        for w in [w0, w1] {
            for p in outline {
                self.positions.push(map(p[0], p[1], w));
            }
        }
        let c0 = self.positions.len() as u32;
        self.positions.push(map(centroid[0], centroid[1], w0));
        self.positions.push(map(centroid[0], centroid[1], w1));
        let c1 = c0 + 1;
        let bottom = |i: usize| base + (i % n) as u32;
        let top = |i: usize| base + (n + i % n) as u32;
        let mut perimeter = vec![0.0f64; n + 1];
        for i in 0..n {
            let (a, b) = (outline[i], outline[(i + 1) % n]);
            perimeter[i + 1] = perimeter[i] + ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        }
        let total = perimeter[n].max(1e-12);
        let cuv = cap_uv(&centroid);
        for i in 0..n {
            let (ua, ub) = ((perimeter[i] / total) as f32, (perimeter[i + 1] / total) as f32);
            self.push([bottom(i), bottom(i + 1), top(i + 1)], [[ua, 0.0], [ub, 0.0], [ub, 1.0]], parts.side);
            self.push([bottom(i), top(i + 1), top(i)], [[ua, 0.0], [ub, 1.0], [ua, 1.0]], parts.side);
            let (pa, pb) = (cap_uv(&outline[i]), cap_uv(&outline[(i + 1) % n]));
            self.push([c0, bottom(i + 1), bottom(i)], [cuv, pb, pa], parts.cap0);
            self.push([c1, top(i), top(i + 1)], [cuv, pa, pb], parts.cap1);
        }
        self.close_part(start)
    }

    /// Sweeps an elliptic cross-section along an open path and caps both ends. The section's
    /// axes are `binormal` (the path should lie in a plane orthogonal to it), with half-axis
    /// `radius_binormal`, and `binormal × tangent`, with half-axis `radius_normal`.
    pub fn tube(
        &mut self,
        path: &[Point3<f64>],
        binormal: Vector3<f64>,
        radius_normal: f64,
        radius_binormal: f64,
        sides: usize,
        part: Part,
    ) -> Result<(), SynthError> {
        let k = path.len();
        let b =
            binormal.try_normalize(1e-12).ok_or_else(|| SynthError::InvalidProfile("tube binormal is zero".into()))?;
        if k < 2 || sides < 3 || !(radius_normal > 0.0 && radius_binormal > 0.0) {
            return Err(SynthError::InvalidProfile(format!("tube of {k} points, {sides} sides")));
        }
        let start = self.triangles.len();
        let base = self.positions.len() as u32;
        for i in 0..k {
            let tangent = path[(i + 1).min(k - 1)] - path[i.saturating_sub(1)];
            let normal = b
                .cross(&tangent)
                .try_normalize(1e-12)
                .ok_or_else(|| SynthError::InvalidProfile(format!("tube path point {i} is degenerate")))?;
            for s in 0..sides {
                let (sin, cos) = (std::f64::consts::TAU * s as f64 / sides as f64).sin_cos();
                self.positions.push(path[i] + normal * (radius_normal * cos) + b * (radius_binormal * sin));
            }
        }
        let cap0 = self.positions.len() as u32;
        self.positions.push(path[0]);
        self.positions.push(path[k - 1]);
        let cap1 = cap0 + 1;
        let vid = |i: usize, s: usize| base + (i * sides + s % sides) as u32;
        let uv = |i: usize, s: usize| [i as f32 / (k - 1) as f32, s as f32 / sides as f32];
        for i in 0..k - 1 {
            for s in 0..sides {
                self.push(
                    [vid(i, s), vid(i + 1, s), vid(i + 1, s + 1)],
                    [uv(i, s), uv(i + 1, s), uv(i + 1, s + 1)],
                    part,
                );
                self.push(
                    [vid(i, s), vid(i + 1, s + 1), vid(i, s + 1)],
                    [uv(i, s), uv(i + 1, s + 1), uv(i, s + 1)],
                    part,
                );
            }
        }
        for s in 0..sides {
            self.push([cap0, vid(0, s), vid(0, s + 1)], [uv(0, 0), uv(0, s), uv(0, s + 1)], part);
            self.push([cap1, vid(k - 1, s + 1), vid(k - 1, s)], [uv(k - 1, 0), uv(k - 1, s + 1), uv(k - 1, s)], part);
        }
        self.close_part(start)
    }

    fn push(&mut self, tri: [u32; 3], uv: [[f32; 2]; 3], part: Part) {
        self.triangles.push(tri);
        self.uvs.push(uv);
        self.parts.push(part);
    }

    /// Orients the part added since triangle `start` outward (positive signed volume) and
    /// counts it.
    fn close_part(&mut self, start: usize) -> Result<(), SynthError> {
        self.orient_outward(start)?;
        self.closed_parts += 1;
        Ok(())
    }

    /// Flips the triangles added since `start` if they enclose negative volume.
    fn orient_outward(&mut self, start: usize) -> Result<(), SynthError> {
        let volume: f64 = self.triangles[start..]
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].coords);
                a.dot(&b.cross(&c))
            })
            .sum();
        if !volume.is_finite() || volume == 0.0 {
            return Err(SynthError::InvalidProfile(format!("part {} encloses no volume", self.closed_parts)));
        }
        if volume < 0.0 {
            for (tri, uv) in self.triangles[start..].iter_mut().zip(&mut self.uvs[start..]) {
                tri.swap(1, 2);
                uv.swap(1, 2);
            }
        }
        Ok(())
    }

    /// Normalises into the NOCS frame: centred on the tight box, unit box diagonal.
    pub fn build(self, category: Option<Category>) -> Result<SynthMesh, SynthError> {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in &self.positions {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        let diagonal = (hi - lo).norm();
        if self.triangles.is_empty() || !diagonal.is_finite() || diagonal <= 0.0 {
            return Err(SynthError::InvalidProfile("empty or degenerate mesh".into()));
        }
        let centre = (lo + hi) / 2.0;
        let positions = self.positions.iter().map(|p| Point3::from((p.coords - centre) / diagonal)).collect();
        let mesh = TriMesh::new(positions, self.triangles)?;
        Ok(SynthMesh {
            category,
            mesh,
            parts: self.parts,
            corner_uv: self.uvs,
            extents: (hi - lo) / diagonal,
            closed_parts: self.closed_parts,
        })
    }
}

/// A convex rounded rectangle centred at the origin, counter-clockwise, `corner_segments` steps
/// per corner (0 gives a plain rectangle).
pub(crate) fn rounded_rect(half_u: f64, half_v: f64, radius: f64, corner_segments: usize) -> Vec<[f64; 2]> {
    let radius = radius.clamp(0.0, half_u.min(half_v) * 0.999);
    if corner_segments == 0 || radius <= 0.0 {
        return vec![[half_u, -half_v], [half_u, half_v], [-half_u, half_v], [-half_u, -half_v]];
    }
    let centres = [
        [half_u - radius, -half_v + radius],
        [half_u - radius, half_v - radius],
        [-half_u + radius, half_v - radius],
        [-half_u + radius, -half_v + radius],
    ];
    let mut out = Vec::with_capacity(4 * (corner_segments + 1));
    for (corner, c) in centres.iter().enumerate() {
        let a0 = -std::f64::consts::FRAC_PI_2 + corner as f64 * std::f64::consts::FRAC_PI_2;
        for s in 0..=corner_segments {
            let a = a0 + std::f64::consts::FRAC_PI_2 * s as f64 / corner_segments as f64;
            out.push([c[0] + radius * a.cos(), c[1] + radius * a.sin()]);
        }
    }
    out
}

/// Edge-manifold check: every undirected edge is used by exactly two triangles, once in each
/// direction (closed and consistently oriented). Returns the first offending edge.
pub fn check_watertight(mesh: &TriMesh) -> Result<(), String> {
    let mut directed = std::collections::HashMap::<(u32, u32), u32>::new();
    for tri in mesh.triangles() {
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            return Err(format!("triangle {tri:?} repeats a vertex"));
        }
        for k in 0..3 {
            *directed.entry((tri[k], tri[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    for (&(a, b), &count) in &directed {
        let back = directed.get(&(b, a)).copied().unwrap_or(0);
        if count != 1 || back != 1 {
            return Err(format!("edge {a}-{b} is used {count} times forward and {back} times backward"));
        }
    }
    Ok(())
}

/// Helpers of the v2 shape families ([`super::families`], [`super::clutter`]), which build in
/// metres and deform solids of revolution.
impl MeshBuilder {
    /// Like [`revolve`](Self::revolve) about the build frame's y axis, then moves the part's new
    /// vertices through `map` (a non-uniform scale, a bend, bumps): a deformed solid of
    /// revolution. Texture coordinates stay those of the undeformed profile. The part is
    /// re-oriented outward afterwards; `map` must not fold it onto itself.
    pub fn revolve_mapped(
        &mut self,
        profile: &[[f64; 2]],
        segment_parts: &[Part],
        segments: usize,
        map: impl Fn(Point3<f64>) -> Point3<f64>,
    ) -> Result<(), SynthError> {
        let (first_vertex, first_triangle) = (self.positions.len(), self.triangles.len());
        self.revolve(profile, segment_parts, segments, &Isometry3::identity())?;
        for p in &mut self.positions[first_vertex..] {
            *p = map(*p);
        }
        // Mapping can mirror the part; orient it again (it was counted by `revolve`).
        self.orient_outward(first_triangle).map_err(|_| {
            SynthError::InvalidProfile("a mapped revolved part encloses no volume".into())
        })
    }

    /// The tight-box diagonal of everything added so far, in build-frame units (metres for the
    /// v2 families): the metric size [`build`](Self::build) normalises away. 0 when empty.
    pub fn diagonal(&self) -> f64 {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in &self.positions {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        if self.positions.is_empty() { 0.0 } else { (hi - lo).norm() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn revolved_cylinder_is_closed_outward_and_has_the_right_volume() {
        let mut b = MeshBuilder::new();
        let profile = [[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [0.0, 2.0]];
        b.revolve(&profile, &[Part::Accent, Part::Body, Part::Accent], 256, &Isometry3::identity()).unwrap();
        let m = b.build(None).unwrap();
        check_watertight(&m.mesh).unwrap();
        // Unit diagonal: the build-frame box is 2 x 2 x 2 (up to the polygon), diagonal ≈ 2√3.
        let d = (m.extents.norm() - 1.0).abs();
        assert!(d < 1e-12, "{}", m.extents);
        let diag = 2.0 * 3f64.sqrt();
        let expected = std::f64::consts::PI * 2.0 / diag.powi(3);
        let v = m.mesh.signed_volume();
        assert!((v - expected).abs() / expected < 1e-3, "{v} vs {expected}");
        assert_eq!(m.parts.len(), m.mesh.triangles().len());
    }

    #[test]
    fn loop_prism_and_tube_parts_are_closed_and_outward() {
        let mut b = MeshBuilder::new();
        // A square-section torus.
        let ring = [[1.0, 0.0], [1.5, 0.0], [1.5, 0.5], [1.0, 0.5]];
        b.revolve(&ring, &[Part::Body; 4], 32, &Isometry3::identity()).unwrap();
        b.prism(&rounded_rect(0.5, 0.3, 0.1, 4), 0.0, 1.0, PrismParts::all(Part::Body), |u, v, w| {
            Point3::new(u + 3.0, v, w)
        })
        .unwrap();
        let path: Vec<Point3<f64>> =
            (0..10).map(|i| Point3::new(0.0, (i as f64 * 0.3).sin(), (i as f64 * 0.3).cos() + 5.0)).collect();
        b.tube(&path, Vector3::x(), 0.1, 0.15, 8, Part::Handle).unwrap();
        let m = b.build(None).unwrap();
        assert_eq!(m.closed_parts, 3);
        check_watertight(&m.mesh).unwrap();
        assert!(m.mesh.signed_volume() > 0.0);
        // Torus section 0.5 x 0.5 at mean radius 1.25: volume 2π·1.25·0.25 (polygonal: a bit less).
        let mut t = MeshBuilder::new();
        t.revolve(&ring, &[Part::Body; 4], 512, &Isometry3::identity()).unwrap();
        let (pos, tri) = (t.positions.clone(), t.triangles.clone());
        let v = TriMesh::new(pos, tri).unwrap().signed_volume();
        let expected = std::f64::consts::TAU * 1.25 * 0.25;
        assert!((v - expected).abs() / expected < 1e-3, "{v} vs {expected}");
    }

    #[test]
    fn rejects_profiles_touching_the_axis_inside() {
        let mut b = MeshBuilder::new();
        let profile = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 2.0], [0.0, 2.0]];
        assert!(b.revolve(&profile, &[Part::Body; 4], 16, &Isometry3::identity()).is_err());
        assert!(
            b.revolve(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], &[Part::Body; 1], 16, &Isometry3::identity()).is_err()
        );
    }

    #[test]
    fn corner_normals_are_smooth_on_a_cylinder_and_sharp_at_its_rim() {
        let mut b = MeshBuilder::new();
        b.revolve(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], &[Part::Body; 3], 64, &Isometry3::identity())
            .unwrap();
        let m = b.build(None).unwrap();
        let normals = m.corner_normals(45.0);
        for (t, tri) in m.mesh.triangles().iter().enumerate() {
            for k in 0..3 {
                let p = m.mesh.positions()[tri[k] as usize];
                let n = normals[t][k];
                let face = {
                    let [a, b2, c] = m.mesh.triangle_points(t);
                    (b2 - a).cross(&(c - a)).normalize()
                };
                if face.y.abs() > 0.9 {
                    // Caps keep their flat normal even at the rim vertices.
                    assert!((n.y.abs() - 1.0).abs() < 1e-5);
                } else {
                    // Walls: the radial direction.
                    let radial = Vector3::new(p.x, 0.0, p.z).normalize();
                    assert!((n.cast::<f64>() - radial).norm() < 1e-5);
                }
            }
        }
    }
}
