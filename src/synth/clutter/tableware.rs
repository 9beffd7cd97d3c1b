//! Clutter from the kitchen: plates, saucers, spoons, forks and drinking glasses (lathed or
//! swept; sizes in the parent module's table).

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;
use std::f64::consts::PI;

use super::super::SynthError;
use super::super::builder::{MeshBuilder, Part, PrismParts};
use super::super::families::{MM, SEGMENTS};
use super::super::lathe::{Lathe, Vessel, lerp, smoothstep};
use super::{ClutterShape, GLASS, PLATE, SAUCER, finish};

/// A plate: a foot ring, a flat well and a rim rising to the edge; walls 3.5–5.5 mm.
pub(super) fn plate<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let d = PLATE.draw(rng);
    let rr = d / 2.0;
    let h = (rng.random_range(0.016..0.026) * (d / 0.27).sqrt()).clamp(0.012, 0.03);
    let t = rng.random_range(3.5..5.5) * MM;
    let r_foot = rr * rng.random_range(0.5..0.62);
    let (fw, foot_h) = (rng.random_range(3.0..5.0) * MM, rng.random_range(2.5..4.0) * MM);
    let r_well = rr * rng.random_range(0.62..0.74);
    let mut l = foot_ring(r_foot, fw, foot_h);
    let wall_start = l.points.len() - 1;
    let y_well = foot_h + 0.6 * MM;
    l.to(r_well, y_well, Part::Body);
    let lift = rng.random_range(1.3..2.0);
    for j in 1..=8 {
        let u = j as f64 / 8.0;
        l.to(lerp(r_well, rr, u), lerp(y_well, h - t / 2.0, u.powf(lift)), Part::Body);
    }
    let mut v = Vessel::new(l, wall_start, t, foot_h + t, Part::Body, Part::Body)?;
    v.fit(Some(h), Some(rr));
    let mut b = MeshBuilder::new();
    v.lathe.revolve(&mut b, 64, &Isometry3::identity())?;
    finish(b, "plate")
}

/// The underside of a plate or saucer: a lathe from the axis (recessed by half the foot's
/// height) out over a foot ring of width `fw` ending at radius `r_foot`, `foot_h` high.
fn foot_ring(r_foot: f64, fw: f64, foot_h: f64) -> Lathe {
    let mut l = Lathe::new(0.0, foot_h * 0.5);
    l.to(r_foot - fw - 0.5 * MM, foot_h * 0.5, Part::Body)
        .to(r_foot - fw, 0.0, Part::Body)
        .to(r_foot - 0.6 * MM, 0.0, Part::Body)
        .to(r_foot, foot_h, Part::Body);
    l
}

/// A saucer for a cup whose base is `cup_base_diameter_m` wide: about 2.4–3.2 times as wide
/// (100–170 mm), its top flat out to 4–7 mm beyond the cup's base radius (where the cup
/// stands: the scene finds that height as the saucer's top within the cup's base), then a
/// gently rising rim.
pub fn saucer<R: Rng + ?Sized>(cup_base_diameter_m: f64, rng: &mut R) -> Result<ClutterShape, SynthError> {
    if !(0.015..=0.1).contains(&cup_base_diameter_m) {
        return Err(SynthError::InvalidConfig(format!(
            "a saucer for a cup base of {cup_base_diameter_m} m (need 0.015..=0.1)"
        )));
    }
    let d = (cup_base_diameter_m * rng.random_range(2.4..3.2)).clamp(SAUCER.min_m, SAUCER.max_m);
    let rr = d / 2.0;
    let h = rng.random_range(0.014..0.022);
    let t = rng.random_range(3.5..5.0) * MM;
    let r_flat = (cup_base_diameter_m / 2.0 + rng.random_range(4.0..7.0) * MM).min(rr * 0.72);
    let r_foot = (rr * rng.random_range(0.4..0.55)).min(r_flat - 3.0 * MM);
    let (fw, foot_h) = (rng.random_range(2.5..4.0) * MM, rng.random_range(2.0..3.0) * MM);
    let mut l = foot_ring(r_foot, fw, foot_h);
    let wall_start = l.points.len() - 1;
    // Flat underside out to r_flat, so the top is flat (at the floor) out to there.
    let y_flat = foot_h;
    l.to(r_flat, y_flat, Part::Body);
    for j in 1..=8 {
        let u = j as f64 / 8.0;
        l.to(lerp(r_flat, rr, u), lerp(y_flat, h - t / 2.0, u.powf(1.8)), Part::Body);
    }
    let mut v = Vessel::new(l, wall_start, t, foot_h + t + 0.25 * MM, Part::Body, Part::Body)?;
    v.fit(Some(h), Some(rr));
    let mut b = MeshBuilder::new();
    v.lathe.revolve(&mut b, 64, &Isometry3::identity())?;
    finish(b, "saucer")
}

/// A spoon lying on its back: a shallow elliptic bowl (a revolved dish squashed across and
/// egg-shaped towards the tip, +x) and a flat handle (−x) arching up from the bowl's rim and
/// down to the table.
pub(super) fn spoon<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let length = rng.random_range(0.125..0.2);
    let bl = length * rng.random_range(0.28..0.34);
    let bw = bl * rng.random_range(0.6..0.72);
    let bd = rng.random_range(0.005..0.009);
    let st = rng.random_range(1.2..1.8) * MM;
    let rb = bl / 2.0;
    let mut l = Lathe::new(0.0, 0.0);
    for j in 1..=10 {
        let u = j as f64 / 10.0;
        l.to(rb * u, bd * u * u, Part::Body);
    }
    let v = Vessel::new(l, 1, st, 0.0, Part::Body, Part::Body)?;
    let egg = rng.random_range(0.0..0.25);
    let squash = bw / bl;
    let mut b = MeshBuilder::new();
    v.lathe.revolve_mapped(&mut b, 32, |p| Point3::new(p.x * (1.0 + egg * p.x / rb), p.y, p.z * squash))?;
    let (hr, hw) = (rng.random_range(1.0..1.5) * MM, rng.random_range(3.5..6.0) * MM);
    let x0 = -rb * (1.0 - egg) + 0.6 * st;
    let y0 = bd + 0.3 * st;
    let handle_len = length - rb * (1.0 + egg) + x0;
    let arch = rng.random_range(1.5..4.0) * MM;
    handle(&mut b, x0, y0, handle_len, hr, hw, arch)?;
    finish(b, "spoon")
}

/// A flat handle from `(x0, y0)` along −x, arching by `arch` and ending on the table.
fn handle(b: &mut MeshBuilder, x0: f64, y0: f64, len: f64, hr: f64, hw: f64, arch: f64) -> Result<(), SynthError> {
    let path: Vec<Point3<f64>> = (0..=24)
        .map(|i| {
            let s = i as f64 / 24.0;
            Point3::new(x0 - len * s, lerp(y0, hr, smoothstep(s)) + arch * (PI * s).sin(), 0.0)
        })
        .collect();
    b.tube(&path, Vector3::z(), hr, hw, 10, Part::Body)
}

/// A fork lying flat: a trapezoid head, three or four pointed tines touching it, and a handle.
pub(super) fn fork<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let length = rng.random_range(0.17..0.205);
    let th = rng.random_range(1.6..2.2) * MM;
    let tines = if rng.random_bool(0.8) { 4 } else { 3 };
    let (tw, gap) = (rng.random_range(2.2..2.8) * MM, rng.random_range(1.6..2.4) * MM);
    let hw = tines as f64 * tw + (tines - 1) as f64 * gap;
    let (tl, head_len, nw) =
        (rng.random_range(0.03..0.04), rng.random_range(0.018..0.026), rng.random_range(7.0..10.0) * MM);
    let flat = |u: f64, v: f64, w: f64| Point3::new(u, w, v);
    let mut b = MeshBuilder::new();
    let head = [[0.0, -nw / 2.0], [head_len, -hw / 2.0], [head_len, hw / 2.0], [0.0, nw / 2.0]];
    b.prism(&head, 0.0, th, PrismParts::all(Part::Body), flat)?;
    for i in 0..tines {
        let zc = -hw / 2.0 + tw / 2.0 + i as f64 * (tw + gap);
        let tine = [
            [head_len, zc - tw / 2.0],
            [head_len + tl * 0.92, zc - tw / 2.0],
            [head_len + tl, zc],
            [head_len + tl * 0.92, zc + tw / 2.0],
            [head_len, zc + tw / 2.0],
        ];
        b.prism(&tine, 0.0, th, PrismParts::all(Part::Body), flat)?;
    }
    let hr = th / 2.0 * rng.random_range(0.8..1.0);
    let x0 = 0.8 * MM;
    handle(
        &mut b,
        x0,
        th / 2.0,
        length - tl - head_len + x0,
        hr,
        nw / 2.0 * rng.random_range(0.7..0.95),
        rng.random_range(1.5..4.0) * MM,
    )?;
    finish(b, "fork")
}

/// A tumbler: a thick base, thin walls slightly flared, open top (a short wide glass, neither a
/// can nor a bottle).
pub(super) fn glass<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let d = rng.random_range(0.065..0.09);
    let h = (d * rng.random_range(0.95..1.3f64)).clamp(GLASS.min_m, GLASS.max_m);
    let rr = d / 2.0;
    let r_b = rr * rng.random_range(0.82..0.95);
    let t = rng.random_range(2.0..3.0) * MM;
    let mut l = Lathe::new(0.0, 1.0 * MM);
    l.to(r_b - 2.0 * MM, 0.0, Part::Body).to(r_b, 2.0 * MM, Part::Body);
    for j in 1..=6 {
        let u = j as f64 / 6.0;
        l.to(lerp(r_b, rr, u), lerp(2.0 * MM, h - t / 2.0, u), Part::Body);
    }
    let mut v = Vessel::new(l, 2, t, rng.random_range(0.008..0.018), Part::Body, Part::Inner)?;
    v.fit(Some(h), None);
    let mut b = MeshBuilder::new();
    v.lathe.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, "glass")
}
