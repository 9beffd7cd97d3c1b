//! Synth v2 clutter: everyday things on a table that are none of the six categories (class 0
//! distractors): plates and saucers, cutlery, books, boxes, phones, keyboards, fruit, drinking
//! glasses, cables, potted plants and remote controls.
//!
//! Built like [`super::families`]: in metres, y up, resting on `y = 0` the way they lie on a
//! table (cutlery, phones, keyboards, cables and remotes flat; books flat or standing), then
//! normalised into the NOCS frame (the scene puts the lowest point on the table). Parts: the
//! main material is `Body`; `Accent` is the second material (a phone's frame, a book's page
//! block, a plug, a plant's leaves, a fruit's stem); `Detail` small parts (buttons, soil, a
//! trunk); `Screen` a phone display (on top); `Keyboard` a keyboard's key field (uv: u across,
//! v from back to front); `Inner` the inside of a glass.
//!
//! # Sizes (typical retail dimensions, as for the families)
//!
//! | kind | measure | range (mm) | typical products |
//! |---|---|---|---|
//! | `plate` | diameter | 150–290 | side plates 150–200 mm, dinner plates 250–285 mm |
//! | `saucer` | diameter | 100–170 | espresso saucers 110–130 mm, cup saucers 140–160 mm |
//! | `spoon` | length | 120–205 | teaspoons 125–150 mm, dessert / table spoons 170–200 mm |
//! | `fork` | length | 165–210 | table forks 175–205 mm |
//! | `book` | length (height) | 170–290 | paperbacks 178 × 111 mm to large hardcovers 290 × 210 mm, 12–55 mm thick |
//! | `box` | length | 60–340 | product, gift and shoe boxes |
//! | `phone` | length | 135–170 | smartphones 140–165 × 65–79 × 7–10 mm |
//! | `keyboard` | width | 280–460 | 60 % keyboards ≈ 290 × 100 mm to full size ≈ 440 × 135 mm |
//! | `fruit` | length | 55–240 | apples 65–90 mm, oranges 60–95 mm, bananas 150–230 mm along the curve |
//! | `glass` | height | 75–110 | tumblers / rocks glasses ≈ 85–95 × 80 mm (short and wide: not a can or a bottle) |
//! | `cable` | length | 100–900 | a charging cable, 0.3–0.8 m of it, lying in loose bends, with plugs |
//! | `plant` | height | 80–500 | potted herbs, succulents and small topiaries, pots 75–150 mm tall |
//! | `remote` | length | 140–215 | TV remotes 140–210 × 36–55 × 14–24 mm |

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;
use std::f64::consts::{PI, TAU};

use super::SynthError;
use super::builder::{MeshBuilder, Part, PrismParts, SynthMesh, rounded_rect};
use super::families::{MM, Measure, SEGMENTS, SizeRange};
use super::lathe::{Lathe, Vessel, lerp, smoothstep};

/// A distractor: its mesh in the NOCS frame (category `None`), what it is, its metric size.
#[derive(Debug, Clone)]
pub struct ClutterShape {
    /// Category `None`, normalised by [`MeshBuilder::build`] (unit tight-box diagonal).
    pub mesh: SynthMesh,
    /// One of [`CLUTTER_KINDS`].
    pub kind: &'static str,
    /// Metric tight-box diagonal (metres).
    pub diagonal_m: f64,
}

/// Every kind [`clutter_shape`] draws (uniformly).
pub const CLUTTER_KINDS: &[&str] = &[
    "plate", "saucer", "spoon", "fork", "book", "box", "phone", "keyboard", "fruit", "glass", "cable", "plant",
    "remote",
];

const PLATE: SizeRange = SizeRange::mm("plate", Measure::Diameter, 150.0, 290.0);
const SAUCER: SizeRange = SizeRange::mm("saucer", Measure::Diameter, 100.0, 170.0);
const SPOON: SizeRange = SizeRange::mm("spoon", Measure::Length, 120.0, 205.0);
const FORK: SizeRange = SizeRange::mm("fork", Measure::Length, 165.0, 210.0);
const BOOK: SizeRange = SizeRange::mm("book", Measure::Length, 170.0, 290.0);
const BOX: SizeRange = SizeRange::mm("box", Measure::Length, 60.0, 340.0);
const PHONE: SizeRange = SizeRange::mm("phone", Measure::Length, 135.0, 170.0);
const KEYBOARD: SizeRange = SizeRange::mm("keyboard", Measure::Width, 280.0, 460.0);
const FRUIT: SizeRange = SizeRange::mm("fruit", Measure::Length, 55.0, 240.0);
const GLASS: SizeRange = SizeRange::mm("glass", Measure::Height, 75.0, 110.0);
const CABLE: SizeRange = SizeRange::mm("cable", Measure::Length, 100.0, 900.0);
const PLANT: SizeRange = SizeRange::mm("plant", Measure::Height, 80.0, 500.0);
const REMOTE: SizeRange = SizeRange::mm("remote", Measure::Length, 140.0, 215.0);

/// The size range of every kind, in the order of [`CLUTTER_KINDS`].
pub const CLUTTER_SIZES: &[SizeRange] =
    &[PLATE, SAUCER, SPOON, FORK, BOOK, BOX, PHONE, KEYBOARD, FRUIT, GLASS, CABLE, PLANT, REMOTE];

/// The size range of clutter `kind` (`None` for an unknown name).
pub fn clutter_size(kind: &str) -> Option<&'static SizeRange> {
    CLUTTER_SIZES.iter().find(|s| s.name == kind)
}

/// A random clutter kind (uniformly over [`CLUTTER_KINDS`]).
pub fn clutter_shape<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
    clutter_kind(CLUTTER_KINDS[rng.random_range(0..CLUTTER_KINDS.len())], rng)
}

/// A clutter shape of the named kind (one of [`CLUTTER_KINDS`]).
pub fn clutter_kind<R: Rng + ?Sized>(kind: &str, rng: &mut R) -> Result<ClutterShape, SynthError> {
    match kind {
        "plate" => plate(rng),
        "saucer" => {
            let cup_base = rng.random_range(0.035..0.055);
            saucer(cup_base, rng)
        }
        "spoon" => spoon(rng),
        "fork" => fork(rng),
        "book" => book(rng),
        "box" => cardboard_box(rng),
        "phone" => phone(rng),
        "keyboard" => keyboard(rng),
        "fruit" => fruit(rng),
        "glass" => glass(rng),
        "cable" => cable(rng),
        "plant" => plant(rng),
        "remote" => remote(rng),
        other => Err(SynthError::InvalidConfig(format!("unknown clutter kind {other:?}"))),
    }
}

fn finish(b: MeshBuilder, kind: &'static str) -> Result<ClutterShape, SynthError> {
    let diagonal_m = b.diagonal();
    Ok(ClutterShape { mesh: b.build(None)?, kind, diagonal_m })
}

/// A plate: a foot ring, a flat well and a rim rising to the edge; walls 3.5–5.5 mm.
fn plate<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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
fn spoon<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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
fn fork<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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

/// A book: two cover boards, a page block inset on three sides, and a flat or rounded spine;
/// lying flat (70 %) or standing on its bottom edge.
fn book<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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
fn cardboard_box<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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
fn phone<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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
fn keyboard<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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

/// A fruit: an apple (dimpled, wider at the shoulder, with a stem), an orange (with a calyx)
/// or a banana (a tapered, five-sided body bent in the table plane, with a stalk).
fn fruit<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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

/// A tumbler: a thick base, thin walls slightly flared, open top (a short wide glass, neither a
/// can nor a bottle).
fn glass<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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

/// A cable lying on the table along a smooth random planar curve whose heading stays within
/// ±63° of its mean direction (so it never crosses itself), with a plug at each end.
fn cable<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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
fn plant<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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

/// A remote control: a rounded slab with a big round pad, a power button and a grid of
/// buttons on top.
fn remote<R: Rng + ?Sized>(rng: &mut R) -> Result<ClutterShape, SynthError> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::families::tests::{check_mesh, overlap_fraction};
    use rand::SeedableRng;

    fn rng(seed: u64) -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(seed)
    }

    #[test]
    fn every_kind_is_closed_normalised_small_and_in_its_size_range() {
        assert_eq!(CLUTTER_KINDS, CLUTTER_SIZES.iter().map(|s| s.name).collect::<Vec<_>>());
        let mut r = rng(1);
        for kind in CLUTTER_KINDS {
            let size = clutter_size(kind).unwrap();
            for _ in 0..12 {
                let c = clutter_kind(kind, &mut r).unwrap();
                assert_eq!(c.kind, *kind);
                assert!(c.mesh.category.is_none());
                check_mesh(&c.mesh, kind);
                assert!(
                    size.contains(c.diagonal_m, &c.mesh.extents),
                    "{kind}: {} m outside {}..{}",
                    c.diagonal_m * size.measure.of(&c.mesh.extents),
                    size.min_m,
                    size.max_m
                );
            }
        }
    }

    #[test]
    fn every_kind_is_drawn_and_deterministic() {
        let mut r = rng(2);
        let mut seen = std::collections::HashSet::new();
        for _ in 0..20 * CLUTTER_KINDS.len() {
            seen.insert(clutter_shape(&mut r).unwrap().kind);
        }
        assert_eq!(seen.len(), CLUTTER_KINDS.len(), "{seen:?}");
        let (a, b) = (clutter_shape(&mut rng(5)).unwrap(), clutter_shape(&mut rng(5)).unwrap());
        assert_eq!(a.kind, b.kind);
        assert_eq!(a.mesh.mesh.positions(), b.mesh.mesh.positions());
        assert_eq!(a.diagonal_m.to_bits(), b.diagonal_m.to_bits());
    }

    #[test]
    fn flat_things_lie_flat_and_phones_face_up() {
        let mut r = rng(3);
        for kind in ["plate", "saucer", "spoon", "fork", "phone", "keyboard", "cable", "remote"] {
            for _ in 0..6 {
                let c = clutter_kind(kind, &mut r).unwrap();
                let e = c.mesh.extents;
                assert!(e.y < e.x && e.y < e.z, "{kind}: {e}");
                if kind == "phone" {
                    let n: Vector3<f64> = c
                        .mesh
                        .parts
                        .iter()
                        .enumerate()
                        .filter(|(_, p)| **p == Part::Screen)
                        .map(|(t, _)| {
                            let [a, b, c] = c.mesh.mesh.triangle_points(t);
                            (b - a).cross(&(c - a))
                        })
                        .sum();
                    assert!(n.normalize().y > 1.0 - 1e-9, "{n}");
                }
            }
        }
    }

    #[test]
    fn saucer_is_flat_where_the_cup_stands() {
        let mut r = rng(4);
        for _ in 0..20 {
            let cup_base = r.random_range(0.03..0.06);
            let s = saucer(cup_base, &mut r).unwrap();
            assert!(SAUCER.contains(s.diagonal_m, &s.mesh.extents));
            let metric: Vec<Point3<f64>> = s.mesh.mesh.positions().iter().map(|p| p * s.diagonal_m).collect();
            let within = |radius: f64| {
                metric.iter().filter(|p| p.x.hypot(p.z) <= radius).map(|p| p.y).fold(f64::NEG_INFINITY, f64::max)
            };
            // The top is one flat level out to 3 mm beyond the cup's base radius, below the rim.
            let centre = within(1e-9);
            assert!((within(cup_base / 2.0 + 3.0 * MM) - centre).abs() < 1e-12);
            assert!(within(1.0) > centre + 5.0 * MM);
        }
        assert!(saucer(0.5, &mut r).is_err());
    }

    #[test]
    fn clutter_parts_barely_interpenetrate() {
        let mut r = rng(6);
        for kind in CLUTTER_KINDS {
            for _ in 0..3 {
                let c = clutter_kind(kind, &mut r).unwrap();
                let (fraction, voxels) = overlap_fraction(&c.mesh);
                assert!(fraction < 0.02 || voxels < 8, "{kind}: {fraction} ({voxels} voxels)");
            }
        }
    }

    #[test]
    fn plants_stand_on_their_pot() {
        let mut r = rng(7);
        for _ in 0..20 {
            let c = clutter_kind("plant", &mut r).unwrap();
            let m = &c.mesh;
            let lowest = |part: Part| {
                m.parts
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| **p == part)
                    .flat_map(|(t, _)| m.mesh.triangle_points(t).map(|p| p.y))
                    .fold(f64::INFINITY, f64::min)
            };
            let bottom = -m.extents.y / 2.0;
            assert!((lowest(Part::Body) - bottom).abs() < 1e-12);
            assert!(lowest(Part::Accent) > bottom + 0.02 / c.diagonal_m);
        }
    }
}
