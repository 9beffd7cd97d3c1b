//! Building blocks of the v2 shapes ([`super::families`], [`super::clutter`]): lathe profiles
//! assembled point by point, walled vessels (an outer profile, a wall thickness, a floor), swept
//! mug handles, and the small interpolation helpers they share. Everything in metres, y up.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;
use std::f64::consts::{FRAC_PI_2, PI};

use super::SynthError;
use super::builder::{MeshBuilder, Part};
use super::families::MM;

pub(crate) fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

pub(crate) fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A lathe profile under construction: `[r, y]` points and the part of each band between
/// consecutive points.
#[derive(Debug, Clone)]
pub(crate) struct Lathe {
    pub points: Vec<[f64; 2]>,
    pub parts: Vec<Part>,
}

impl Lathe {
    pub fn new(r: f64, y: f64) -> Self {
        Self { points: vec![[r, y]], parts: Vec::new() }
    }

    /// Adds a point; the band from the previous point gets `part`.
    pub fn to(&mut self, r: f64, y: f64, part: Part) -> &mut Self {
        self.points.push([r, y]);
        self.parts.push(part);
        self
    }

    pub fn max_r(&self) -> f64 {
        self.points.iter().map(|p| p[0]).fold(0.0, f64::max)
    }

    pub fn revolve(&self, b: &mut MeshBuilder, segments: usize, place: &Isometry3<f64>) -> Result<(), SynthError> {
        self.check_simple()?;
        b.revolve(&self.points, &self.parts, segments, place)
    }

    /// [`MeshBuilder::revolve_mapped`] of the profile.
    pub fn revolve_mapped(
        &self,
        b: &mut MeshBuilder,
        segments: usize,
        map: impl Fn(Point3<f64>) -> Point3<f64>,
    ) -> Result<(), SynthError> {
        self.check_simple()?;
        b.revolve_mapped(&self.points, &self.parts, segments, map)
    }

    /// Fails unless the profile, closed along the axis, is a simple polygon: no two bands cross
    /// or touch (but at the point they share), so the revolved part does not pass through
    /// itself.
    pub fn check_simple(&self) -> Result<(), SynthError> {
        let p = &self.points;
        let n = p.len();
        let orient = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            let v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            if v > 0.0 {
                1
            } else if v < 0.0 {
                -1
            } else {
                0
            }
        };
        let within = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
            c[0] >= a[0].min(b[0]) && c[0] <= a[0].max(b[0]) && c[1] >= a[1].min(b[1]) && c[1] <= a[1].max(b[1])
        };
        let meet = |a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]| {
            let apart = |k: usize| a[k].max(b[k]) < c[k].min(d[k]) || c[k].max(d[k]) < a[k].min(b[k]);
            if apart(0) || apart(1) {
                return false;
            }
            let (o1, o2, o3, o4) = (orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b));
            (o1 != o2 && o3 != o4)
                || (o1 == 0 && within(a, b, c))
                || (o2 == 0 && within(a, b, d))
                || (o3 == 0 && within(c, d, a))
                || (o4 == 0 && within(c, d, b))
        };
        let seg = |i: usize| (p[i], p[(i + 1) % n]);
        let bad = |what: String| Err(SynthError::InvalidProfile(format!("profile is not simple: {what}")));
        for i in 0..n {
            let (a, b) = seg(i);
            if a == b {
                return bad(format!("band {i} has no length"));
            }
            for j in i + 1..n {
                let (c, d) = seg(j);
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                if adjacent {
                    // Sharing one end: they must not fold back onto each other.
                    let (shared, u, v) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                    let (du, dv) = ([u[0] - shared[0], u[1] - shared[1]], [v[0] - shared[0], v[1] - shared[1]]);
                    if orient(shared, u, v) == 0 && du[0] * dv[0] + du[1] * dv[1] > 0.0 {
                        return bad(format!("bands {i} and {j} fold back"));
                    }
                } else if meet(a, b, c, d) {
                    return bad(format!("bands {i} ({a:?}–{b:?}) and {j} ({c:?}–{d:?}) meet"));
                }
            }
        }
        Ok(())
    }

    /// Adds `count` shallow grooves (rings of `depth`, at most `width` wide) evenly in
    /// `y0..y1` on a wall of radius `r`.
    pub fn grooves(&mut self, r: f64, (y0, y1): (f64, f64), count: usize, depth: f64, width: f64, part: Part) {
        if count == 0 || y1 - y0 < 3.0 * MM {
            return;
        }
        let pitch = (y1 - y0) / count as f64;
        let w = width.min(pitch * 0.6);
        for g in 0..count {
            let yc = y0 + pitch * (g as f64 + 0.5);
            self.to(r, yc - w / 2.0, part).to(r - depth, yc, part).to(r, yc + w / 2.0, part);
        }
    }
}

/// Linear interpolation of a wall polyline's radius at height `y` (the first segment spanning
/// `y`; the nearer end's radius outside the wall).
pub(crate) fn radius_at(wall: &[[f64; 2]], y: f64) -> f64 {
    for s in wall.windows(2) {
        let (a, b) = (s[0], s[1]);
        let (lo, hi) = (a[1].min(b[1]), a[1].max(b[1]));
        if y >= lo && y <= hi {
            let t = if hi > lo { (y - a[1]) / (b[1] - a[1]) } else { 0.5 };
            return lerp(a[0], b[0], t);
        }
    }
    let (first, last) = (wall[0], wall[wall.len() - 1]);
    if (y - first[1]).abs() < (y - last[1]).abs() { first[0] } else { last[0] }
}

/// An open container's profile: the outside, a half-round rim and the inside at a normal
/// offset of the wall thickness, down to a flat floor.
#[derive(Debug, Clone)]
pub(crate) struct Vessel {
    pub lathe: Lathe,
    /// The outside from the wall's start up to the rim's outer edge.
    pub outer_wall: Vec<[f64; 2]>,
    /// The inside from the rim's inner edge down to the floor.
    pub inner_wall: Vec<[f64; 2]>,
    pub floor_y: f64,
}

impl Vessel {
    /// `outside` runs from the axis (its first point) round the underside and up the outside to
    /// the rim's outer edge (its last point); the inside is offset from `outside[wall_start..]`
    /// by `thickness` along the wall's normal, and meets a flat floor at `floor_y` (raised to
    /// just above the lowest offset point where that is higher).
    pub fn new(
        mut outside: Lathe,
        wall_start: usize,
        thickness: f64,
        floor_y: f64,
        rim: Part,
        inside: Part,
    ) -> Result<Self, SynthError> {
        let wall: Vec<[f64; 2]> = outside.points[wall_start.min(outside.points.len())..].to_vec();
        let n = wall.len();
        if n < 2 || thickness.is_nan() || thickness <= 0.0 {
            return Err(SynthError::InvalidProfile(format!("vessel wall of {n} points, thickness {thickness}")));
        }
        let tangent = |i: usize| {
            let (a, b) = (wall[i.saturating_sub(1)], wall[(i + 1).min(n - 1)]);
            let (dr, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dr.hypot(dy).max(1e-12);
            [dr / len, dy / len]
        };
        // Inward normal of a wall running up and out: (−t_y, t_r).
        let inner: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let t = tangent(i);
                [wall[i][0] - thickness * t[1], wall[i][1] + thickness * t[0]]
            })
            .collect();
        let (p, q, t) = (wall[n - 1], inner[n - 1], tangent(n - 1));
        let centre = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
        let out = [(p[0] - centre[0]) * 2.0 / thickness, (p[1] - centre[1]) * 2.0 / thickness];
        for k in 1..=5 {
            let a = PI * k as f64 / 6.0;
            let (s, c) = a.sin_cos();
            outside.to(
                centre[0] + thickness / 2.0 * (c * out[0] + s * t[0]),
                centre[1] + thickness / 2.0 * (c * out[1] + s * t[1]),
                rim,
            );
        }
        outside.to(q[0], q[1], rim);
        let lowest = inner.iter().filter(|p| p[0] > 1e-4).map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let floor_y = floor_y.max(lowest + 0.2 * MM);
        let mut inner_wall = vec![q];
        let mut prev = q;
        for &r in inner[..n - 1].iter().rev() {
            if r[1] <= floor_y || r[0] <= 1e-4 {
                if r[1] <= floor_y && prev[1] > floor_y {
                    let s = (prev[1] - floor_y) / (prev[1] - r[1]);
                    let rr = lerp(prev[0], r[0], s);
                    if rr > 1e-4 {
                        outside.to(rr, floor_y, inside);
                        inner_wall.push([rr, floor_y]);
                    }
                }
                break;
            }
            outside.to(r[0], r[1], inside);
            inner_wall.push(r);
            prev = r;
        }
        outside.to(0.0, floor_y, inside);
        Ok(Self { lathe: outside, outer_wall: wall, inner_wall, floor_y })
    }

    /// Scales heights so the top is at `height` and radii so the widest point is at `radius`.
    pub fn fit(&mut self, height: Option<f64>, radius: Option<f64>) {
        let top = self.lathe.points.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        let sy = height.map_or(1.0, |h| h / top);
        let sr = radius.map_or(1.0, |r| r / self.lathe.max_r());
        for p in self.lathe.points.iter_mut().chain(&mut self.outer_wall).chain(&mut self.inner_wall) {
            p[0] *= sr;
            p[1] *= sy;
        }
        self.floor_y *= sy;
    }
}

/// A handle swept along a (super-)elliptic arc in the `z = 0` plane on the +x side, its ends
/// sunk into the wall (0.4 of the way from the inside to the outside, or `solid_inset` into a
/// solid body).
#[derive(Debug, Clone)]
pub(crate) struct HandleSpec {
    pub y_top: f64,
    pub y_bottom: f64,
    /// Cross-section half-axes: in the arc's plane, and across it (along z).
    pub tube_r: f64,
    pub tube_w: f64,
    /// How far the arc reaches out from the wall (raised so the handle is the +x-most part).
    pub reach: f64,
    pub exponent: f64,
}

impl HandleSpec {
    /// A typical mug handle for a cup of height `h`, scaled by `s` (1: a 300 ml mug).
    pub(crate) fn draw<R: Rng + ?Sized>(h: f64, s: f64, rng: &mut R) -> Self {
        let tube_r = rng.random_range(4.0..6.0) * MM * s;
        Self {
            y_top: h * rng.random_range(0.70..0.86),
            y_bottom: h * rng.random_range(0.16..0.34),
            tube_r,
            tube_w: tube_r * rng.random_range(1.0..1.6),
            reach: rng.random_range(20.0..30.0) * MM * s,
            exponent: rng.random_range(2.0..4.0),
        }
    }
}

pub(crate) fn add_handle(
    b: &mut MeshBuilder,
    outer: &[[f64; 2]],
    inner: Option<&[[f64; 2]]>,
    body_max_r: f64,
    h: &HandleSpec,
) -> Result<(), SynthError> {
    let attach = |y: f64| -> Result<f64, SynthError> {
        let span = (0..=8).map(|k| y - h.tube_r + 2.0 * h.tube_r * k as f64 / 8.0);
        let out_min = span.clone().map(|y| radius_at(outer, y)).fold(f64::INFINITY, f64::min);
        let x = match inner {
            Some(inner) => {
                let in_max = span.map(|y| radius_at(inner, y)).fold(0.0, f64::max);
                if out_min - in_max < 0.8 * MM {
                    return Err(SynthError::InvalidProfile(format!("no wall to hold a handle at y = {y}")));
                }
                // Deep enough that the cross-section's far corners stay inside the outer wall.
                let corners = (out_min * out_min - h.tube_w * h.tube_w).max(0.0).sqrt() - 0.3 * MM;
                lerp(in_max, out_min, 0.4).min(corners).max(in_max + 0.3 * MM)
            }
            None => out_min - 3.0 * MM,
        };
        Ok(x)
    };
    let (x_top, x_bottom) = (attach(h.y_top)?, attach(h.y_bottom)?);
    let reach = h.reach.max(body_max_r + 3.0 * MM - (x_top + x_bottom) / 2.0);
    let (y_mid, half) = ((h.y_top + h.y_bottom) / 2.0, (h.y_top - h.y_bottom) / 2.0);
    let signed_pow = |v: f64| v.signum() * v.abs().powf(2.0 / h.exponent);
    let path: Vec<Point3<f64>> = (0..=28)
        .map(|i| {
            let phi = FRAC_PI_2 - PI * i as f64 / 28.0;
            let x_attach = lerp(x_top, x_bottom, (1.0 - phi.sin()) / 2.0);
            Point3::new(x_attach + reach * signed_pow(phi.cos()), y_mid + half * signed_pow(phi.sin()), 0.0)
        })
        .collect();
    b.tube(&path, Vector3::z(), h.tube_r, h.tube_w, 12, Part::Handle)
}
