//! Triangle setup and the scan loop of the rasterizer.
//!
//! Coverage is decided on vertices snapped to 1/256 pixel with exact `i64` edge functions, so
//! two triangles that share an edge evaluate bit-identical (negated) edge values there and the
//! top-left rule gives every pixel centre on the edge to exactly one of them. Depth and weights
//! come from the unsnapped vertices (planes of `λᵢ / zᵢ`, affine in the image), which keeps the
//! depth at a pixel centre accurate to f32 rounding instead of to the snapping step.

/// Fractional bits of the snapped pixel coordinates.
pub(super) const SUBPIXEL_BITS: u32 = 8;
const ONE: i64 = 1 << SUBPIXEL_BITS;
const ONE_F64: f64 = ONE as f64;

/// A vertex in front of the near plane, projected to the image.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ScreenVertex {
    /// Unsnapped pixel coordinates.
    pub u: f64,
    pub v: f64,
    /// Snapped pixel coordinates in 1/256 pixel.
    pub x: i64,
    pub y: i64,
    /// Camera-frame depth, > 0.
    pub z: f64,
}

impl ScreenVertex {
    /// Projects a camera-frame point with `z > 0`. The caller keeps `|u|, |v|` under the
    /// guard band (2^21 px), which bounds every edge product below 2^62.
    pub fn project(p: &[f64; 3], fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        let u = fx * p[0] / p[2] + cx;
        let v = fy * p[1] / p[2] + cy;
        Self { u, v, x: snap(u), y: snap(v), z: p[2] }
    }
}

/// Nearest multiple of 1/256 px, in 1/256 px. Any deterministic rounding does; this one avoids
/// `f64::round`, a libm call on baseline x86-64.
fn snap(u: f64) -> i64 {
    let t = u * ONE_F64;
    (t + 0.5_f64.copysign(t)) as i64
}

/// A horizontal band of the buffers: rows `row0 .. row0 + len / width`, row-major. Bands
/// partition the image, so they can be drawn in parallel.
pub(super) struct Band<'a> {
    pub width: usize,
    pub row0: usize,
    pub depth_m: &'a mut [f32],
    /// `None` for a depth-only buffer.
    pub attributes: Option<BandAttributes<'a>>,
}

/// The same band of the id and weight buffers (as long as `Band::depth_m`).
pub(super) struct BandAttributes<'a> {
    pub mesh_id: &'a mut [u32],
    pub triangle_id: &'a mut [u32],
    pub barycentric: &'a mut [[f32; 3]],
}

/// Identity weights: the screen triangle is the mesh triangle itself.
pub(super) const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// A projected triangle that survived culling, with its pixel bounding box clipped to the
/// image (inclusive bounds).
#[derive(Debug, Clone, Copy)]
pub(super) struct ScreenTriangle {
    vertices: [ScreenVertex; 3],
    /// Barycentric weights of each screen vertex w.r.t. the mesh triangle.
    weights: [[f32; 3]; 3],
    /// False when `weights` is the identity (the triangle was not clipped).
    mapped: bool,
    triangle_id: u32,
    /// Doubled signed area of the snapped triangle, in (1/256 px)².
    area2: i64,
    pub cols: (i64, i64),
    pub rows: (i64, i64),
}

impl ScreenTriangle {
    /// `None` when the snapped triangle is degenerate, culled as a back face, or covers no
    /// pixel centre's bounding box inside the `width × height` image.
    pub fn new(
        vertices: [ScreenVertex; 3],
        weights: Option<[[f32; 3]; 3]>,
        triangle_id: u32,
        cull_back_faces: bool,
        width: u32,
        height: u32,
    ) -> Option<Self> {
        let [a, b, c] = &vertices;
        let area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        // With u right and v down, a triangle that is counter-clockwise seen from outside the
        // mesh (and faces the camera) has negative signed area in the image.
        if area2 == 0 || (cull_back_faces && area2 > 0) {
            return None;
        }
        let min_x = a.x.min(b.x).min(c.x);
        let max_x = a.x.max(b.x).max(c.x);
        let min_y = a.y.min(b.y).min(c.y);
        let max_y = a.y.max(b.y).max(c.y);
        // Arithmetic shifts floor, so `(m + ONE - 1) >> BITS` is the ceiling.
        let cols = (((min_x + ONE - 1) >> SUBPIXEL_BITS).max(0), (max_x >> SUBPIXEL_BITS).min(i64::from(width) - 1));
        let rows = (((min_y + ONE - 1) >> SUBPIXEL_BITS).max(0), (max_y >> SUBPIXEL_BITS).min(i64::from(height) - 1));
        if cols.0 > cols.1 || rows.0 > rows.1 {
            return None;
        }
        Some(Self { vertices, weights: weights.unwrap_or(IDENTITY), mapped: weights.is_some(), triangle_id, area2, cols, rows })
    }
}

/// An affine function of the pixel offset from the bounding box corner: `c0 + du·u + dv·v`.
#[derive(Clone, Copy)]
struct Plane {
    c0: f64,
    du: f64,
    dv: f64,
}

/// Z-buffers the part of `triangle` that falls in `band`.
pub(super) fn draw_triangle(band: &mut Band<'_>, triangle: &ScreenTriangle, mesh_id: u32) {
    if triangle.mapped { scan::<true>(band, triangle, mesh_id) } else { scan::<false>(band, triangle, mesh_id) }
}

/// `MAPPED = false` promises identity weights and skips the 3×3 product per written pixel. A
/// band without attribute buffers gets the depth alone, from the same arithmetic.
fn scan<const MAPPED: bool>(band: &mut Band<'_>, triangle: &ScreenTriangle, mesh_id: u32) {
    let width = band.width;
    let band_rows = band.depth_m.len() / width;
    let row0 = triangle.rows.0.max(band.row0 as i64);
    let row1 = triangle.rows.1.min((band.row0 + band_rows) as i64 - 1);
    if row0 > row1 {
        return;
    }
    let (col0, col1) = triangle.cols;
    let vertices = &triangle.vertices;
    let [a, b, c] = vertices;
    let area2 = triangle.area2;
    let sign: i64 = if area2 > 0 { 1 } else { -1 };

    // Edge i is opposite vertex i, oriented so the interior is positive. Top-left rule (v down):
    // an edge owns the pixel centres on it if it goes up (dy < 0) or is horizontal going right.
    let x0 = col0 << SUBPIXEL_BITS;
    let y0 = row0 << SUBPIXEL_BITS;
    let mut bounds = [ColumnBound::default(); 3];
    for (i, bound) in bounds.iter_mut().enumerate() {
        let p = &vertices[(i + 1) % 3];
        let q = &vertices[(i + 2) % 3];
        let dx = sign * (q.x - p.x);
        let dy = sign * (q.y - p.y);
        let bias = if dy < 0 || (dy == 0 && dx > 0) { 0 } else { -1 };
        let edge = dx * (y0 - p.y) - dy * (x0 - p.x) + bias;
        *bound = ColumnBound::new(edge, -dy * ONE, dx * ONE);
    }

    // Perspective-correct interpolation: lᵢ = λᵢ / zᵢ and 1/z = Σ lᵢ are affine in the image.
    // The unsnapped vertices give the exact planes; a sliver whose unsnapped area vanishes or
    // flips falls back to the snapped ones (it covers at most a few pixels either way).
    let area_f = (b.u - a.u) * (c.v - a.v) - (b.v - a.v) * (c.u - a.u);
    let exact = area_f.is_finite() && area_f.abs() >= 1e-6 && (area_f > 0.0) == (area2 > 0);
    let coords = |k: usize| -> (f64, f64) {
        let s = &vertices[k];
        if exact { (s.u, s.v) } else { (s.x as f64 / ONE_F64, s.y as f64 / ONE_F64) }
    };
    let area = if exact { area_f } else { area2 as f64 / (ONE_F64 * ONE_F64) };
    let (u0, v0) = (col0 as f64, row0 as f64);
    let mut l = [Plane { c0: 0.0, du: 0.0, dv: 0.0 }; 3];
    for (i, li) in l.iter_mut().enumerate() {
        let (pu, pv) = coords((i + 1) % 3);
        let (qu, qv) = coords((i + 2) % 3);
        let scale = 1.0 / (vertices[i].z * area);
        li.c0 = ((qu - pu) * (v0 - pv) - (qv - pv) * (u0 - pu)) * scale;
        li.du = -(qv - pv) * scale;
        li.dv = (qu - pu) * scale;
    }
    let iz = Plane { c0: l[0].c0 + l[1].c0 + l[2].c0, du: l[0].du + l[1].du + l[2].du, dv: l[0].dv + l[1].dv + l[2].dv };
    // Pixels just outside the unsnapped triangle (snapping moves edges by ≤ 1/512 px) would
    // extrapolate; clamping keeps depth within the triangle's range.
    let z_min = a.z.min(b.z).min(c.z) as f32;
    let z_max = a.z.max(b.z).max(c.z) as f32;
    let (iz_du, l1_du, l2_du) = (iz.du as f32, l[1].du as f32, l[2].du as f32);
    let weights = &triangle.weights;
    let triangle_id = triangle.triangle_id;

    let last_col = col1 - col0;
    for row in row0..=row1 {
        let span = row_span(&bounds, last_col);
        for bound in &mut bounds {
            bound.next_row();
        }
        let Some((first, last)) = span else { continue };
        let dv = (row - row0) as f64;
        let iz_row = (iz.c0 + iz.dv * dv) as f32;
        let l1_row = (l[1].c0 + l[1].dv * dv) as f32;
        let l2_row = (l[2].c0 + l[2].dv * dv) as f32;
        let start = (row as usize - band.row0) * width + col0 as usize;
        let span = start + first..start + last + 1;
        let depth = &mut band.depth_m[span.clone()];
        let Some(attributes) = band.attributes.as_mut() else {
            for (j, depth) in depth.iter_mut().enumerate() {
                let z = pixel_depth(iz_du * (first + j) as f32 + iz_row, z_min, z_max);
                if z < *depth {
                    *depth = z;
                }
            }
            continue;
        };
        let mesh_ids = &mut attributes.mesh_id[span.clone()];
        let triangle_ids = &mut attributes.triangle_id[span.clone()];
        let bary = &mut attributes.barycentric[span];
        // Every pixel of the span is covered: no edge test in this loop, whose only branch is
        // the depth test.
        for (j, depth) in depth.iter_mut().enumerate() {
            let du = (first + j) as f32;
            let z = pixel_depth(iz_du * du + iz_row, z_min, z_max);
            if z < *depth {
                *depth = z;
                mesh_ids[j] = mesh_id;
                triangle_ids[j] = triangle_id;
                let w1 = unit_clamp((l1_du * du + l1_row) * z);
                let w2 = unit_clamp((l2_du * du + l2_row) * z);
                let w0 = 1.0 - w1 - w2;
                let w0 = if w0 < 0.0 { 0.0 } else { w0 };
                bary[j] = if MAPPED {
                    let [m0, m1, m2] = weights;
                    [
                        w0 * m0[0] + w1 * m1[0] + w2 * m2[0],
                        w0 * m0[1] + w1 * m1[1] + w2 * m2[1],
                        w0 * m0[2] + w1 * m1[2] + w2 * m2[2],
                    ]
                } else {
                    [w0, w1, w2]
                };
            }
        }
    }
}

/// The depth from the interpolated `1/z`, clamped to the triangle's range (comparisons instead
/// of f32::min/max: cheaper, and a NaN fails the depth test).
#[inline(always)]
fn pixel_depth(inv_z: f32, z_min: f32, z_max: f32) -> f32 {
    let z = 1.0 / inv_z;
    let z = if z > z_max { z_max } else { z };
    if z < z_min { z_min } else { z }
}

fn unit_clamp(w: f32) -> f32 {
    let w = if w > 1.0 { 1.0 } else { w };
    if w < 0.0 { 0.0 } else { w }
}

/// Where one edge lets a row's span start or end, stepped exactly from row to row.
///
/// Along a row the edge value is `e + k·step_col` at column offset `k`, and it grows by
/// `step_row` from one row to the next. With `f = ⌊e / |step_col|⌋` the pixels the edge keeps
/// are `k ≥ −f` when `step_col > 0` and `k ≤ f` when `step_col < 0` (all or none of the row when
/// `step_col = 0`). `f` and the remainder `e − f·|step_col|` are carried from row to row as
/// quotient and remainder (a Bresenham-style step): one division per triangle and edge, none per
/// row, and the same pixels as testing `e + k·step_col ≥ 0` at every one.
#[derive(Debug, Clone, Copy, Default)]
struct ColumnBound {
    /// `step_col`'s sign: +1 a lower bound, −1 an upper bound, 0 all or nothing.
    sense: i8,
    /// `⌊e / |step_col|⌋` and `e − quotient·|step_col|` ∈ `[0, |step_col|)`; for `sense = 0`,
    /// `e` itself in `remainder` (the row is kept when it is ≥ 0).
    quotient: i64,
    remainder: i64,
    /// `|step_col|` (1 when `sense = 0`).
    divisor: i64,
    /// `step_row` as `⌊step_row / divisor⌋` and its remainder; for `sense = 0`, `step_row` in
    /// `step_remainder`.
    step_quotient: i64,
    step_remainder: i64,
}

impl ColumnBound {
    fn new(edge: i64, step_col: i64, step_row: i64) -> Self {
        if step_col == 0 {
            return Self { sense: 0, quotient: 0, remainder: edge, divisor: 1, step_quotient: 0, step_remainder: step_row };
        }
        let divisor = step_col.abs();
        Self {
            sense: if step_col > 0 { 1 } else { -1 },
            quotient: edge.div_euclid(divisor),
            remainder: edge.rem_euclid(divisor),
            divisor,
            step_quotient: step_row.div_euclid(divisor),
            step_remainder: step_row.rem_euclid(divisor),
        }
    }

    #[inline]
    fn next_row(&mut self) {
        if self.sense == 0 {
            self.remainder += self.step_remainder;
            return;
        }
        self.quotient += self.step_quotient;
        self.remainder += self.step_remainder;
        if self.remainder >= self.divisor {
            self.quotient += 1;
            self.remainder -= self.divisor;
        }
    }
}

/// The columns `first..=last` (offsets from the bounding box's first column, within
/// `0..=last_col`) where all three edges are ≥ 0 on the current row, or `None`. A triangle's
/// row is one span (it is convex).
#[inline]
fn row_span(bounds: &[ColumnBound; 3], last_col: i64) -> Option<(usize, usize)> {
    let (mut first, mut last) = (0_i64, last_col);
    for b in bounds {
        match b.sense {
            1 => first = first.max(-b.quotient),
            -1 => last = last.min(b.quotient),
            _ if b.remainder < 0 => return None,
            _ => {}
        }
    }
    (first <= last).then_some((first as usize, last as usize))
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn row_spans_are_the_pixels_every_edge_keeps() {
        // Edge values and steps as the scan sets them up: at small and at guard-band scales,
        // with horizontal edges (step_col = 0) and rows that start or end outside the box.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20_000 {
            let last_col = rng.random_range(0..200_i64);
            let scale = 1_i64 << rng.random_range(0..30);
            let e = [0; 3].map(|_| rng.random_range(-200 * scale..200 * scale));
            let step_col = [0; 3].map(|_| if rng.random_bool(0.1) { 0 } else { rng.random_range(-3 * scale..=3 * scale) });
            let step_row = [0; 3].map(|_| rng.random_range(-3 * scale..=3 * scale));
            let mut bounds = [0, 1, 2].map(|i| ColumnBound::new(e[i], step_col[i], step_row[i]));
            for row in 0..6_i64 {
                let kept = |k: i64| (0..3).all(|i| e[i] + row * step_row[i] + k * step_col[i] >= 0);
                let covered: Vec<i64> = (0..=last_col).filter(|&k| kept(k)).collect();
                let span = row_span(&bounds, last_col);
                match span {
                    None => assert!(covered.is_empty(), "row {row}: e {e:?} col {step_col:?} row {step_row:?}"),
                    Some((first, last)) => {
                        let expected: Vec<i64> = (first as i64..=last as i64).collect();
                        assert_eq!(covered, expected, "row {row}: e {e:?} col {step_col:?} row {step_row:?}");
                    }
                }
                for b in &mut bounds {
                    b.next_row();
                }
            }
        }
    }
}
