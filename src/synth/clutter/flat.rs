//! Flat and boxy clutter: books, boxes, phones, keyboards and remote controls (rounded prisms;
//! sizes in the parent module's table).

use nalgebra::{Isometry3, Point3};
use rand::Rng;
use std::f64::consts::PI;

use super::super::SynthError;
use super::super::builder::{MeshBuilder, Part, PrismParts, rounded_rect};
use super::super::families::MM;
use super::super::lathe::{Lathe, lerp};
use super::{BOOK, BOX, ClutterShape, KEYBOARD, PHONE, REMOTE, finish};

/// A book: two cover boards, a page block inset on three sides, and a flat or rounded spine;
/// lying flat (70 %) or standing on its bottom edge.
pub(super) fn book<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let h = BOOK.draw(rng);
    let w = h * rng.random_range(0.62..0.75);
    let t = rng.random_range(0.012..0.055);
    let tb = (rng.random_range(1.0..3.0) * MM).min(t * 0.2);
    let inset = rng.random_range(2.0..4.0) * MM;
    let standing = rng.random_bool(0.3);
    // Book coordinates: a along the height, b from the spine (0) to the fore-edge (w), c
    // through the thickness.
    let place = move |a: f64, b: f64, c: f64| {
        if standing { Point3::new(c, a, b) } else { Point3::new(a, c, b) }
    };
    let board = [[0.0, 0.0], [h, 0.0], [h, w], [0.0, w]];
    let mut bld = MeshBuilder::new();
    bld.prism(&board, 0.0, tb, PrismParts::all(Part::Body), place)?;
    bld.prism(&board, t - tb, t, PrismParts::all(Part::Body), place)?;
    let pages = [[inset, 0.0], [h - inset, 0.0], [h - inset, w - inset], [inset, w - inset]];
    bld.prism(&pages, tb, t - tb, PrismParts::all(Part::Accent), place)?;
    let spine: Vec<[f64; 2]> = if t > 0.02 && rng.random_bool(0.5) {
        let s = t * rng.random_range(0.08..0.15);
        let mut o = vec![[0.0, 0.0]];
        o.extend((1..8).map(|k| {
            let a = PI * k as f64 / 8.0;
            [-s * a.sin(), t / 2.0 - t / 2.0 * a.cos()]
        }));
        o.push([0.0, t]);
        o
    } else {
        vec![[-tb, 0.0], [0.0, 0.0], [0.0, t], [-tb, t]]
    };
    bld.prism(&spine, 0.0, h, PrismParts::all(Part::Body), |u, v, a| place(a, u, v))?;
    finish(bld, "book")
}

/// A box with slightly rounded vertical edges, sometimes with a lid (a shoe or gift box).
pub(super) fn cardboard_box<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let l = BOX.draw(rng);
    let w = l * rng.random_range(0.35..1.0);
    let hb = l * rng.random_range(0.15..0.9);
    let corner = (rng.random_range(0.5..3.0) * MM).min(w / 4.0);
    let lid = rng.random_bool(0.4);
    let off = if lid { 1.2 * MM } else { 0.0 };
    let lid_h = if lid { (hb * rng.random_range(0.15..0.3)).max(0.008).min(hb * 0.5) } else { 0.0 };
    let flat = |u: f64, v: f64, w: f64| Point3::new(u, w, v);
    let mut b = MeshBuilder::new();
    b.prism(
        &rounded_rect(l / 2.0 - off, w / 2.0 - off, corner, 2),
        0.0,
        hb - lid_h,
        PrismParts::all(Part::Body),
        flat,
    )?;
    if lid {
        b.prism(&rounded_rect(l / 2.0, w / 2.0, corner + off, 2), hb - lid_h, hb, PrismParts::all(Part::Accent), flat)?;
    }
    finish(b, "box")
}

/// A smartphone lying screen up: a rounded slab (its side the frame) with a display panel.
pub(super) fn phone<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let l = PHONE.draw(rng);
    let w = l * rng.random_range(0.45..0.5);
    let t = rng.random_range(0.007..0.0105);
    let corner = w * rng.random_range(0.1..0.16);
    let bezel = rng.random_range(1.5..4.0) * MM;
    let flat = |u: f64, v: f64, w: f64| Point3::new(u, w, v);
    let mut b = MeshBuilder::new();
    b.prism(
        &rounded_rect(l / 2.0, w / 2.0, corner, 5),
        0.0,
        t,
        PrismParts { cap0: Part::Body, cap1: Part::Body, side: Part::Accent },
        flat,
    )?;
    b.prism(
        &rounded_rect(l / 2.0 - bezel, w / 2.0 - bezel, (corner - bezel).max(1.0 * MM), 5),
        t,
        t + 0.3 * MM,
        PrismParts { cap0: Part::Body, cap1: Part::Screen, side: Part::Body },
        flat,
    )?;
    finish(b, "phone")
}

/// A keyboard: a wedge (higher at the back, −z) with a key field parallel to its top.
pub(super) fn keyboard<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let w = KEYBOARD.draw(rng);
    let d = rng.random_range(0.11..0.16f64).min(w * 0.45);
    let front = rng.random_range(0.010..0.018);
    let back = front + rng.random_range(0.004..0.016);
    let height = move |z: f64| lerp(back, front, (z + d / 2.0) / d);
    let corner = rng.random_range(3.0..8.0) * MM;
    let mut b = MeshBuilder::new();
    b.prism(&rounded_rect(w / 2.0, d / 2.0, corner, 3), 0.0, 1.0, PrismParts::all(Part::Body), |u, v, s| {
        Point3::new(u, s * height(v), v)
    })?;
    let mx = rng.random_range(8.0..15.0) * MM;
    let (mz_back, mz_front) = (rng.random_range(8.0..14.0) * MM, rng.random_range(10.0..25.0) * MM);
    let (kw, kd) = (w - 2.0 * mx, d - mz_back - mz_front);
    let zc = -d / 2.0 + mz_back + kd / 2.0;
    b.prism(
        &rounded_rect(kw / 2.0, kd / 2.0, 1.0 * MM, 2),
        0.0,
        0.6 * MM,
        PrismParts { cap0: Part::Body, cap1: Part::Keyboard, side: Part::Body },
        |u, v, s| Point3::new(u, height(v + zc) + s, v + zc),
    )?;
    finish(b, "keyboard")
}

/// A remote control: a rounded slab with a big round pad, a power button and a grid of
/// buttons on top.
pub(super) fn remote<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    let l = REMOTE.draw(rng);
    let w = rng.random_range(0.036..0.055);
    let t = rng.random_range(0.014..0.024);
    let corner = w * rng.random_range(0.2..0.45);
    let mut b = MeshBuilder::new();
    b.prism(&rounded_rect(l / 2.0, w / 2.0, corner, 5), 0.0, t, PrismParts::all(Part::Body), |u, v, s| {
        Point3::new(u, s, v)
    })?;
    let button = |b: &mut MeshBuilder, x: f64, z: f64, r: f64| {
        let h = 1.5 * MM;
        let mut k = Lathe::new(0.0, 0.0);
        k.to(r, 0.0, Part::Detail).to(r, h * 0.7, Part::Detail).to(r * 0.85, h, Part::Detail).to(0.0, h, Part::Detail);
        k.revolve(b, 12, &Isometry3::translation(x, t, z))
    };
    let x_end = l / 2.0 - corner.max(6.0 * MM);
    button(&mut b, x_end - 3.0 * MM, w / 4.0, 3.0 * MM)?;
    let pad = w * rng.random_range(0.25..0.32);
    let x_pad = x_end - 10.0 * MM - pad;
    button(&mut b, x_pad, 0.0, pad)?;
    let r = (w / 8.0 - 1.0 * MM).min(3.5 * MM);
    let pitch = 2.0 * r + rng.random_range(3.0..6.0) * MM;
    let rows = rng.random_range(3..=5);
    let start = x_pad - pad - 4.0 * MM - r;
    for row in 0..rows {
        let x = start - row as f64 * pitch;
        if x - r < -l / 2.0 + corner.max(6.0 * MM) {
            break;
        }
        for col in [-1.0, 0.0, 1.0] {
            button(&mut b, x, col * w / 4.0, r)?;
        }
    }
    finish(b, "remote")
}
