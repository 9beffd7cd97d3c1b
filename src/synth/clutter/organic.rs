//! Grown and bent clutter: fruit, cables and potted plants (sizes in the parent module's table).

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;
use std::f64::consts::{PI, TAU};

use super::super::SynthError;
use super::super::builder::{MeshBuilder, Part, PrismParts, rounded_rect};
use super::super::families::{MM, SEGMENTS};
use super::super::lathe::{Lathe, lerp};
use super::{ClutterShape, finish};

/// A fruit: an apple (dimpled, wider at the shoulder, with a stem), an orange (with a calyx)
/// or a banana (a tapered, five-sided body bent in the table plane, with a stalk).
pub(super) fn fruit<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let mut b = MeshBuilder::new();
    match rng.random_range(0..3) {
        0 => {
            let d = rng.random_range(0.065..0.09);
            let h = d * rng.random_range(0.82..0.95);
            let widen = rng.random_range(0.0..0.1);
            let (db, dt) = (h * rng.random_range(0.04..0.08), h * rng.random_range(0.08..0.13));
            let l = dimpled_sphere(d / 2.0, h, db, dt, 0.45, widen, Part::Body);
            l.revolve(&mut b, 32, &Isometry3::identity())?;
            let (stem, bend) = (rng.random_range(0.008..0.018), rng.random_range(-0.4..0.4));
            let y0 = h - dt - 1.0 * MM;
            let path: Vec<Point3<f64>> = (0..8)
                .map(|i| {
                    let s = i as f64 / 7.0;
                    Point3::new(bend * stem * s * s, y0 + stem * s, 0.0)
                })
                .collect();
            let r = rng.random_range(1.0..1.6) * MM;
            b.tube(&path, Vector3::z(), r, r, 8, Part::Accent)?;
        }
        1 => {
            let d = rng.random_range(0.06..0.095);
            let h = d * rng.random_range(0.9..0.98);
            let dimple = rng.random_range(1.0..2.5) * MM;
            let l = dimpled_sphere(d / 2.0, h, dimple, dimple, 0.3, 0.0, Part::Body);
            l.revolve(&mut b, 32, &Isometry3::identity())?;
            let (cr, ch) = (rng.random_range(2.5..4.0) * MM, 1.2 * MM);
            let mut calyx = Lathe::new(0.0, 0.0);
            calyx.to(cr, 0.0, Part::Accent).to(cr, ch, Part::Accent).to(cr * 0.6, ch * 1.4, Part::Accent).to(
                0.0,
                ch * 1.4,
                Part::Accent,
            );
            calyx.revolve(&mut b, 16, &Isometry3::translation(0.0, h - dimple - 0.5 * MM, 0.0))?;
        }
        _ => {
            let la = rng.random_range(0.15..0.23);
            let rm = rng.random_range(0.016..0.02);
            let (sr, sl) = (rng.random_range(4.0..5.5) * MM, rng.random_range(0.012..0.02));
            let mut l = Lathe::new(0.0, 0.0);
            l.to(sr, 0.0, Part::Accent).to(sr, sl, Part::Accent);
            let n = 16;
            for j in 1..n {
                let u = j as f64 / n as f64;
                l.to((rm * (PI * u).sin().sqrt()).max(sr), lerp(sl, la, u), Part::Body);
            }
            l.to(0.0, la, Part::Accent);
            let rb = la / rng.random_range(0.6..1.1);
            l.revolve_mapped(&mut b, 24, |p| {
                // Five-sided section, then the axis bent into an arc of radius rb in the x–z
                // plane; the section's local x points to the arc's centre, its z up.
                let k = 1.0 + 0.05 * (5.0 * p.z.atan2(p.x)).cos();
                let (xl, zl) = (p.x * k, p.z * k);
                let theta = (p.y - la / 2.0) / rb;
                let (s, c) = theta.sin_cos();
                Point3::new(rb * s - xl * s, zl, rb * (1.0 - c) + xl * c)
            })?;
        }
    }
    finish(b, "fruit")
}

/// A sphere-like lathe of radius `r` and height `h` with dimples `db` (bottom) and `dt` (top)
/// spread over `t1` radians of the profile, `widen` wider towards the top.
fn dimpled_sphere(r: f64, h: f64, db: f64, dt: f64, t1: f64, widen: f64, part: Part) -> Lathe {
    let n = 20;
    let pts: Vec<[f64; 2]> = (0..=n)
        .map(|k| {
            let t = PI * k as f64 / n as f64;
            let mut y = h / 2.0 * (1.0 - t.cos());
            if t < t1 {
                y += db * (1.0 - t / t1).powi(2);
            }
            if t > PI - t1 {
                y -= dt * (1.0 - (PI - t) / t1).powi(2);
            }
            let rad = if k == 0 || k == n { 0.0 } else { t.sin() * (1.0 - widen * t.cos()) };
            [rad, y]
        })
        .collect();
    let max_r = pts.iter().map(|p| p[0]).fold(0.0, f64::max);
    let mut l = Lathe::new(0.0, pts[0][1]);
    for p in &pts[1..] {
        l.to(p[0] * r / max_r, p[1], part);
    }
    l
}

/// A cable lying on the table along a smooth random planar curve whose heading stays within
/// ±63° of its mean direction (so it never crosses itself), with a plug at each end.
pub(super) fn cable<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let length = rng.random_range(0.3..0.8);
    let r = rng.random_range(1.5..3.5) * MM;
    let n = ((length / 0.005f64).ceil() as usize).clamp(40, 160);
    let ds = length / (n - 1) as f64;
    let a1 = rng.random_range(0.3..0.8);
    let a2 = rng.random_range(0.0..1.1 - a1);
    let (l1, l2) = (rng.random_range(0.12..0.4), rng.random_range(0.12..0.4));
    let (p1, p2) = (rng.random_range(0.0..TAU), rng.random_range(0.0..TAU));
    let mut path = Vec::with_capacity(n);
    let (mut x, mut z) = (0.0, 0.0);
    for i in 0..n {
        path.push(Point3::new(x, r, z));
        let s = i as f64 * ds;
        let heading = a1 * (TAU * s / l1 + p1).sin() + a2 * (TAU * s / l2 + p2).sin();
        x += ds * heading.cos();
        z += ds * heading.sin();
    }
    let mut b = MeshBuilder::new();
    b.tube(&path, Vector3::y(), r, r, 8, Part::Body)?;
    let (pw, ph) =
        (rng.random_range((2.0 * r + 3.0 * MM).max(8.0 * MM)..16.0 * MM), 2.0 * r + rng.random_range(1.0..4.0) * MM);
    for (end, prev) in [(path[n - 1], path[n - 2]), (path[0], path[1])] {
        let t = (end - prev).normalize();
        let side = Vector3::y().cross(&t);
        let pl = rng.random_range(0.015..0.03);
        let base = Point3::new(end.x, 0.0, end.z);
        b.prism(&rounded_rect(pw / 2.0, ph / 2.0, 0.8 * MM, 2), 0.0, pl, PrismParts::all(Part::Accent), |u, v, w| {
            base + t * w + side * u + Vector3::y() * (v + ph / 2.0)
        })?;
    }
    finish(b, "cable")
}

/// A potted plant: a tapered pot with a rim and soil, and either strap leaves (flat blades
/// arching out of the soil, each in its own vertical half-plane so they cannot cross) or a
/// ball of leaves (in the pot, or a topiary on a trunk).
pub(super) fn plant<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let pot_h = rng.random_range(0.075..0.15);
    let r_top = (pot_h * rng.random_range(0.42..0.6f64)).clamp(0.035, 0.085);
    let r_base = r_top * rng.random_range(0.7..0.85);
    let rim_h = pot_h * rng.random_range(0.12..0.2);
    let (rim_out, wall) = (rng.random_range(2.0..4.0) * MM, rng.random_range(4.0..7.0) * MM);
    let y_soil = pot_h - rim_h * rng.random_range(0.4..0.8);
    let y_rim0 = pot_h - rim_h;
    let r_rim = r_top + rim_out;
    let r_in = r_rim - wall;
    let mut pot = Lathe::new(0.0, 1.5 * MM);
    pot.to(r_base - 4.0 * MM, 0.0, Part::Body)
        .to(r_base, 3.0 * MM, Part::Body)
        .to(lerp(r_base, r_top, y_rim0 / pot_h), y_rim0, Part::Body)
        .to(r_rim, y_rim0, Part::Body)
        .to(r_rim, pot_h, Part::Body)
        .to(r_in, pot_h, Part::Body)
        .to(r_in - 0.5 * MM, y_soil, Part::Body)
        .to(0.0, y_soil, Part::Detail);
    let mut b = MeshBuilder::new();
    pot.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    let r_open = r_in - 0.5 * MM;
    let blades = rng.random_bool(0.65) && strap_leaves(&mut b, r_open, r_rim, y_soil, pot_h, rng)? > 0;
    if !blades {
        leaf_ball(&mut b, r_open, y_soil, pot_h, rng)?;
    }
    finish(b, "plant")
}

/// Adds strap leaves; returns how many fitted.
fn strap_leaves<R: Rng + ?Sized>(
    b: &mut MeshBuilder,
    r_open: f64,
    r_rim: f64,
    y_soil: f64,
    pot_h: f64,
    rng: &mut R,
) -> Result<usize, SynthError> {
    let n = rng.random_range(3..=7);
    let spacing = TAU / n as f64 * 0.6;
    let mut added = 0;
    for i in 0..n {
        let azimuth = TAU * (i as f64 + rng.random_range(-0.2..0.2)) / n as f64;
        let r0 = r_open * rng.random_range(0.3..0.5);
        let w = (rng.random_range(4.0..10.0) * MM).min(0.2 * r_open).min((r0 - 1.0 * MM) * (spacing / 2.0).sin());
        let tn = rng.random_range(0.8..1.3) * MM;
        let alpha = rng.random_range(60.0f64..85.0).to_radians();
        let len = pot_h * rng.random_range(0.8..1.8);
        let mut turn = rng.random_range(0.3..alpha + 0.1);
        if w < 1.0 * MM {
            continue;
        }
        // Trace the arc in its half-plane (ρ, y); shallower until it clears the pot.
        let fits = |pts: &[[f64; 2]]| {
            pts.iter().all(|&[rho, y]| {
                let over_soil = y > y_soil && rho + w < r_open - 1.0 * MM;
                let over_rim = y > pot_h + tn + 2.0 * MM;
                let outside = rho - w > r_rim + 2.0 * MM && y > 0.85 * pot_h;
                over_soil || over_rim || outside
            })
        };
        let trace = |turn: f64| -> Vec<[f64; 2]> {
            let steps = 16;
            let ds = len / steps as f64;
            let (mut rho, mut y) = (r0, y_soil - 3.0 * MM);
            let mut pts = vec![[rho, y]];
            for k in 0..steps {
                let heading = alpha - turn * (k as f64 + 0.5) / steps as f64;
                rho += ds * heading.cos();
                y += ds * heading.sin();
                pts.push([rho, y]);
            }
            pts
        };
        let mut pts = trace(turn);
        let mut tries = 0;
        while !fits(&pts[1..]) && tries < 6 {
            turn *= 0.6;
            pts = trace(turn);
            tries += 1;
        }
        if !fits(&pts[1..]) {
            continue;
        }
        let (s, c) = azimuth.sin_cos();
        let path: Vec<Point3<f64>> = pts.iter().map(|&[rho, y]| Point3::new(rho * c, y, rho * s)).collect();
        b.tube(&path, Vector3::new(-s, 0.0, c), tn, w, 8, Part::Accent)?;
        added += 1;
    }
    Ok(added)
}

/// Adds a lumpy ball of leaves: sitting in the pot's opening, or on a trunk above the rim.
fn leaf_ball<R: Rng + ?Sized>(
    b: &mut MeshBuilder,
    r_open: f64,
    y_soil: f64,
    pot_h: f64,
    rng: &mut R,
) -> Result<(), SynthError> {
    let bump = rng.random_range(0.05..0.12);
    let (k1, p1, p2) = (rng.random_range(4..8) as f64, rng.random_range(0.0..TAU), rng.random_range(0.0..TAU));
    let (radius, centre_y) = if rng.random_bool(0.5) {
        let radius = (r_open - 1.0 * MM) / (1.0 + bump);
        (radius, y_soil + 0.8 * radius)
    } else {
        let radius = r_open * rng.random_range(0.8..1.1);
        let trunk = pot_h * rng.random_range(0.3..0.6);
        let centre_y = pot_h + trunk + radius * (1.0 + bump);
        let tr = rng.random_range(3.0..5.0) * MM;
        let top = centre_y - radius * (1.0 - bump) + 2.0 * MM;
        let mut t = Lathe::new(0.0, y_soil - 2.0 * MM);
        t.to(tr, y_soil - 2.0 * MM, Part::Detail).to(tr, top, Part::Detail).to(0.0, top, Part::Detail);
        t.revolve(b, 12, &Isometry3::identity())?;
        (radius, centre_y)
    };
    let mut ball = Lathe::new(0.0, -radius);
    for k in 1..=12 {
        let t = PI * k as f64 / 12.0;
        ball.to(if k == 12 { 0.0 } else { radius * t.sin() }, -radius * t.cos(), Part::Accent);
    }
    ball.revolve_mapped(b, 32, |p| {
        let theta = (p.y / radius).clamp(-1.0, 1.0).acos();
        let phi = p.z.atan2(p.x);
        let k = 1.0 + bump * (k1 * phi + p1).sin() * (3.0 * theta).sin() + 0.5 * bump * (5.0 * theta + p2).cos();
        Point3::new(p.x * k, centre_y + p.y * k, p.z * k)
    })
}
