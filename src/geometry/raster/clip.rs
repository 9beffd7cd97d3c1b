//! Clipping in the camera frame: the near plane (nothing at `z < near` is drawn) and a guard
//! band far outside the image (so snapped coordinates stay small enough for exact `i64` edge
//! functions).
//!
//! Every plane passes through a fixed point of camera space and is tested as a 3D half-space,
//! which stays meaningful for vertices behind the camera. A new vertex on an edge is always
//! computed from the inside endpoint towards the outside one, so the two triangles sharing that
//! edge get bit-identical vertices and stay watertight after clipping.

/// Planes in clipping order: near first, as the others assume `z > 0`. Outcode bit `i` is
/// plane `i`.
const PLANE_COUNT: usize = 5;

/// Half-width of the guard band around the image, in pixels. Snapped coordinates then stay
/// below 2^21 px · 256 = 2^29, and edge products below 2^61.
pub(super) const GUARD_BAND_PX: f64 = (1u64 << 20) as f64;

/// A vertex of a clipped polygon: camera-frame position and its barycentric weights with
/// respect to the mesh triangle it was cut from.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ClipVertex {
    pub p: [f64; 3],
    pub w: [f64; 3],
}

/// Room for a triangle cut by all five planes (each adds at most one vertex), with slack for
/// the near-degenerate polygons where rounding makes a plane cross more than twice.
pub(super) const MAX_POLYGON: usize = 16;

/// Half-spaces `n·p + d ≥ 0` in the camera frame.
#[derive(Debug, Clone, Copy)]
pub(super) struct ClipPlanes {
    planes: [[f64; 4]; PLANE_COUNT],
}

impl ClipPlanes {
    /// Near plane `z ≥ near_m` and the guard band `u ∈ [−G, W−1+G]`, `v ∈ [−G, H−1+G]`,
    /// written as planes through the camera centre (`fx·x + (cx + G)·z ≥ 0`, …).
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32, near_m: f64) -> Self {
        let g = GUARD_BAND_PX;
        let u_max = f64::from(width) - 1.0 + g;
        let v_max = f64::from(height) - 1.0 + g;
        Self {
            planes: [
                [0.0, 0.0, 1.0, -near_m],
                [fx, 0.0, cx + g, 0.0],
                [-fx, 0.0, u_max - cx, 0.0],
                [0.0, fy, cy + g, 0.0],
                [0.0, -fy, v_max - cy, 0.0],
            ],
        }
    }

    fn distance(&self, plane: usize, p: &[f64; 3]) -> f64 {
        let [a, b, c, d] = self.planes[plane];
        a * p[0] + b * p[1] + c * p[2] + d
    }

    /// Bit `i` set when `p` is outside plane `i`.
    pub fn outcode(&self, p: &[f64; 3]) -> u8 {
        (0..PLANE_COUNT).fold(0, |code, i| if self.distance(i, p) < 0.0 { code | (1 << i) } else { code })
    }

    /// Clips a triangle against the planes named in `mask`; returns the number of polygon
    /// vertices written to `out` (fewer than 3: nothing left).
    pub fn clip(&self, triangle: [ClipVertex; 3], mask: u8, out: &mut [ClipVertex; MAX_POLYGON]) -> usize {
        let mut scratch = [ClipVertex::default(); MAX_POLYGON];
        out[..3].copy_from_slice(&triangle);
        let mut n = 3;
        for plane in 0..PLANE_COUNT {
            if mask & (1 << plane) == 0 {
                continue;
            }
            scratch[..n].copy_from_slice(&out[..n]);
            n = self.clip_polygon(plane, &scratch[..n], out);
            if n < 3 {
                return 0;
            }
        }
        n
    }

    /// One Sutherland–Hodgman pass.
    fn clip_polygon(&self, plane: usize, input: &[ClipVertex], out: &mut [ClipVertex; MAX_POLYGON]) -> usize {
        let mut m = 0;
        let mut push = |v: ClipVertex| {
            if m < MAX_POLYGON {
                out[m] = v;
                m += 1;
            }
        };
        let n = input.len();
        for i in 0..n {
            let current = &input[i];
            let next = &input[(i + 1) % n];
            let dc = self.distance(plane, &current.p);
            let dn = self.distance(plane, &next.p);
            if dc >= 0.0 {
                push(*current);
            }
            if (dc >= 0.0) != (dn >= 0.0) {
                let mut v = if dc >= 0.0 { intersect(current, next, dc, dn) } else { intersect(next, current, dn, dc) };
                if plane == 0 {
                    // On the near plane by construction; rounding must not leave z ≤ 0 when
                    // the near distance is tiny.
                    v.p[2] = -self.planes[0][3];
                }
                push(v);
            }
        }
        m
    }
}

/// The point where the edge from `inside` (distance `di ≥ 0`) to `outside` (`do_ < 0`) meets
/// the plane.
fn intersect(inside: &ClipVertex, outside: &ClipVertex, di: f64, do_: f64) -> ClipVertex {
    let t = di / (di - do_);
    let mut v = ClipVertex::default();
    for k in 0..3 {
        v.p[k] = inside.p[k] + t * (outside.p[k] - inside.p[k]);
        v.w[k] = inside.w[k] + t * (outside.w[k] - inside.w[k]);
    }
    v
}
