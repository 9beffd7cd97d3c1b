//! Cameras: DSLR, mirrorless, compact and instant cameras (bodies, lenses, knobs, displays). See the parent module for the build frames and the size table.

use super::*;

/// Parts of a camera laid out on a body `w` wide, `h` tall, `d` deep (front face at z = d/2).
struct CameraBody {
    w: f64,
    h: f64,
    d: f64,
    corner: f64,
}

impl CameraBody {
    fn add(&self, b: &mut MeshBuilder) -> Result<(), SynthError> {
        let h = self.h;
        b.prism(
            &rounded_rect(self.w / 2.0, h / 2.0, self.corner, 5),
            -self.d / 2.0,
            self.d / 2.0,
            PrismParts::all(Part::Body),
            |u, v, w| Point3::new(u, v + h / 2.0, w),
        )
    }

    /// Half-width of the flat part of the top and bottom faces.
    fn flat(&self) -> f64 {
        self.w / 2.0 - self.corner
    }

    /// A lens of profile `lens` (along its own y) standing on the front face at `(x, y)`.
    fn lens(&self, b: &mut MeshBuilder, lens: &Lathe, x: f64, y: f64) -> Result<(), SynthError> {
        let place = Isometry3::from_parts(
            Translation3::new(x, y, self.d / 2.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
        );
        lens.revolve(b, SEGMENTS, &place)
    }

    /// A display slab on the back face, its outer face the Screen.
    fn display(&self, b: &mut MeshBuilder, x: f64, y: f64, w: f64, h: f64) -> Result<(), SynthError> {
        let z = -self.d / 2.0;
        b.prism(
            &rounded_rect(w / 2.0, h / 2.0, 2.0 * MM, 3),
            z - 1.2 * MM,
            z,
            PrismParts { cap0: Part::Screen, cap1: Part::Body, side: Part::Body },
            |u, v, w| Point3::new(u + x, v + y, w),
        )
    }

    /// A thin window (flash, viewfinder) on the front face.
    fn window(&self, b: &mut MeshBuilder, x: f64, y: f64, w: f64, h: f64, part: Part) -> Result<(), SynthError> {
        let z = self.d / 2.0;
        b.prism(&rounded_rect(w / 2.0, h / 2.0, 1.0 * MM, 2), z, z + 1.0 * MM, PrismParts::all(part), |u, v, w| {
            Point3::new(u + x, v + y, w)
        })
    }

    /// A grip on the front face, `x0..x1` wide, `gh` tall, protruding `depth`.
    fn grip(&self, b: &mut MeshBuilder, x0: f64, x1: f64, gh: f64, depth: f64) -> Result<(), SynthError> {
        let (gw, z, h) = (x1 - x0, self.d / 2.0, self.h);
        b.prism(
            &rounded_rect(gw / 2.0, gh / 2.0, gw * 0.35, 3),
            z,
            z + depth,
            PrismParts::all(Part::Body),
            |u, v, w| Point3::new(u + (x0 + x1) / 2.0, v + h / 2.0, w),
        )
    }

    /// A viewfinder hump (a trapezoid in x–z) on the top face, centred at `x`.
    fn hump(
        &self,
        b: &mut MeshBuilder,
        x: f64,
        half_bottom: f64,
        half_top: f64,
        height: f64,
    ) -> Result<(), SynthError> {
        let hd = self.d * 0.4;
        let outline = [[-half_bottom, -hd], [half_bottom, -hd], [half_top, hd * 0.4], [-half_top, hd * 0.4]];
        let (top, shift) = (self.h, self.d * 0.05);
        b.prism(&outline, 0.0, height, PrismParts::all(Part::Body), |u, v, w| Point3::new(u + x, top + w, v - shift))
    }

    /// A round button or dial standing on the top face.
    fn top_knob(&self, b: &mut MeshBuilder, x: f64, z: f64, r: f64, height: f64) -> Result<(), SynthError> {
        let l = {
            let mut l = Lathe::new(0.0, 0.0);
            l.to(r, 0.0, Part::Detail).to(r, height * 0.7, Part::Detail).to(r * 0.8, height, Part::Detail).to(
                0.0,
                height,
                Part::Detail,
            );
            l
        };
        l.revolve(b, 20, &Isometry3::translation(x, self.h, z))
    }
}

/// A zoom lens profile (mount ring, barrel, zoom and focus rings, front ring, recessed glass),
/// radius `r`, length `len` (≥ 20 mm), with a flared hood of radius `1.18 r` when `hood`.
fn zoom_lens(r: f64, len: f64, hood: Option<f64>) -> Lathe {
    let mut l = Lathe::new(0.0, 0.0);
    l.to(0.86 * r, 0.0, Part::Accent)
        .to(0.86 * r, 5.0 * MM, Part::Accent)
        .to(0.93 * r, 5.5 * MM, Part::Lens)
        .to(0.93 * r, 0.28 * len, Part::Lens)
        .to(r, 0.30 * len, Part::Lens)
        .to(r, 0.58 * len, Part::Lens)
        .to(0.95 * r, 0.60 * len, Part::Lens)
        .to(0.95 * r, 0.78 * len, Part::Lens)
        .to(r, 0.80 * len, Part::Accent)
        .to(r, len, Part::Accent);
    match hood {
        Some(hood_len) => {
            let r_hood = 1.18 * r;
            l.to(r_hood, len + hood_len, Part::Accent)
                .to(r_hood - 1.5 * MM, len + hood_len, Part::Accent)
                .to(r - 2.0 * MM, len + 0.5 * MM, Part::Accent)
                .to(r - 3.0 * MM, len - 1.0 * MM, Part::Accent)
        }
        None => l.to(r - 2.5 * MM, len, Part::Accent),
    };
    l.to(0.78 * (r - 2.5 * MM), len - 3.0 * MM, Part::Glass).to(0.0, len - 4.0 * MM, Part::Glass);
    l
}

/// A compact's telescoping lens: base ring, two barrels, a front ring and the glass.
fn telescoping_lens(r: f64, len: f64) -> Lathe {
    let mut l = Lathe::new(0.0, 0.0);
    l.to(r, 0.0, Part::Accent)
        .to(r, 2.0 * MM, Part::Accent)
        .to(0.9 * r, 2.0 * MM, Part::Lens)
        .to(0.9 * r, 0.45 * len + 2.0 * MM, Part::Lens)
        .to(0.78 * r, 0.45 * len + 2.0 * MM, Part::Lens)
        .to(0.78 * r, len, Part::Lens)
        .to(0.62 * r, len, Part::Accent)
        .to(0.55 * r, len - 1.5 * MM, Part::Glass)
        .to(0.0, len - 1.5 * MM, Part::Glass);
    l
}

/// The max radius of a lens profile.
fn lens_radius(l: &Lathe) -> f64 {
    l.max_r()
}

/// Whether the rectangle `x0..x1 × y0..y1` stays clear of a disc at `(cx, cy)` of radius `r`
/// (by `margin`).
fn clear_of_disc(rect: [f64; 4], cx: f64, cy: f64, r: f64, margin: f64) -> bool {
    let [x0, x1, y0, y1] = rect;
    let dx = (x0 - cx).max(0.0).max(cx - x1);
    let dy = (y0 - cy).max(0.0).max(cy - y1);
    dx.hypot(dy) > r + margin
}

/// A lens axis height near `y` that keeps a lens of radius `r` above the base.
fn lens_height(y: f64, r: f64) -> f64 {
    y.max(r + 0.5 * MM)
}

pub(super) fn dslr<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let w = DSLR.draw(rng);
    let body = CameraBody {
        w,
        h: w * rng.random_range(0.58..0.66),
        d: w * rng.random_range(0.36..0.42),
        corner: rng.random_range(6.0..12.0) * MM,
    };
    let hood = rng.random_bool(0.35).then(|| rng.random_range(0.02..0.04));
    let grow = if hood.is_some() { 1.18 } else { 1.0 };
    let lens_y = body.h * rng.random_range(0.48..0.52);
    let r = rng.random_range(0.033..0.042f64).min((lens_y - 0.5 * MM) / grow).min((body.flat() - 1.0 * MM) / grow);
    let lens = zoom_lens(r, rng.random_range(0.07..0.16), hood);
    let r_max = lens_radius(&lens);
    let lens_x = (-w * rng.random_range(0.04..0.08)).max(-(body.flat() - r_max - 1.0 * MM));
    let mut b = MeshBuilder::new();
    body.add(&mut b)?;
    body.lens(&mut b, &lens, lens_x, lens_y)?;
    let half_bottom = rng.random_range(0.022..0.03f64).min(body.flat() - lens_x.abs() - 1.0 * MM);
    body.hump(
        &mut b,
        lens_x,
        half_bottom,
        half_bottom * rng.random_range(0.5..0.75),
        w * rng.random_range(0.12..0.16),
    )?;
    let (x0, x1) = (lens_x + r_max + 3.0 * MM, w / 2.0 - 1.5 * MM);
    let gw = (x1 - x0).min(0.035);
    if gw >= 0.015 {
        body.grip(&mut b, x1 - gw, x1, body.h * rng.random_range(0.8..0.92), rng.random_range(0.015..0.025))?;
    }
    let dw = w * rng.random_range(0.42..0.52);
    let dh = (dw * 0.72).min(body.h - 12.0 * MM);
    let dx = (-w * rng.random_range(0.05..0.12)).max(-(body.flat() - 2.0 * MM - dw / 2.0));
    body.display(&mut b, dx, body.h * 0.45, dw, dh)?;
    knobs(&body, &mut b, lens_x, half_bottom, rng)?;
    finish(b, Category::Camera, "dslr", None)
}

/// A shutter button right of a hump of half-width `half` at `x`, and a mode dial left of it
/// where the top face has room.
fn knobs<R: Rng + ?Sized>(
    body: &CameraBody,
    b: &mut MeshBuilder,
    x: f64,
    half: f64,
    rng: &mut R,
) -> Result<(), SynthError> {
    let br = rng.random_range(4.0..5.5) * MM;
    let bx = (body.flat() - br - 4.0 * MM).min(x + half + br + 12.0 * MM);
    if bx - br > x + half + 2.0 * MM {
        body.top_knob(b, bx, body.d / 2.0 - br - 3.0 * MM, br, rng.random_range(3.0..4.5) * MM)?;
    }
    let dr = rng.random_range(8.0..12.0) * MM;
    let dx = x - half - dr - 3.0 * MM;
    if dx - dr > -body.flat() {
        body.top_knob(b, dx, -body.d * 0.1, dr, rng.random_range(5.0..7.0) * MM)?;
    }
    Ok(())
}

pub(super) fn mirrorless<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let w = MIRRORLESS.draw(rng);
    let body = CameraBody {
        w,
        h: w * rng.random_range(0.56..0.66),
        d: rng.random_range(0.032..0.045),
        corner: rng.random_range(4.0..10.0) * MM,
    };
    let hood = rng.random_bool(0.1).then(|| rng.random_range(0.012..0.025));
    let grow = if hood.is_some() { 1.18 } else { 1.0 };
    let lens_y = body.h * rng.random_range(0.46..0.52);
    let r = rng.random_range(0.026..0.034f64).min((lens_y - 0.5 * MM) / grow).min((body.flat() - 1.0 * MM) / grow);
    let lens = zoom_lens(r, rng.random_range(0.028..0.075), hood);
    let r_max = lens_radius(&lens);
    let lens_x = (-w * rng.random_range(0.0..0.1)).max(-(body.flat() - r_max - 1.0 * MM));
    let mut b = MeshBuilder::new();
    body.add(&mut b)?;
    body.lens(&mut b, &lens, lens_x, lens_y)?;
    let half = rng.random_range(0.016..0.024f64).min(body.flat() - lens_x.abs() - 1.0 * MM);
    if rng.random_bool(0.6) {
        body.hump(&mut b, lens_x, half, half * rng.random_range(0.55..0.8), rng.random_range(0.010..0.016))?;
    }
    let (x0, x1) = (lens_x + r_max + 3.0 * MM, w / 2.0 - 1.5 * MM);
    let gw = (x1 - x0).min(0.03);
    if gw >= 0.012 && rng.random_bool(0.85) {
        body.grip(&mut b, x1 - gw, x1, body.h * rng.random_range(0.75..0.9), rng.random_range(0.010..0.02))?;
    }
    let dw = w * rng.random_range(0.5..0.6);
    let dh = (dw * 0.68).min(body.h - 10.0 * MM);
    let dx = (-w * rng.random_range(0.0..0.1)).max(-(body.flat() - 2.0 * MM - dw / 2.0));
    body.display(&mut b, dx, body.h * 0.47, dw, dh)?;
    knobs(&body, &mut b, lens_x, half, rng)?;
    finish(b, Category::Camera, "mirrorless", None)
}

pub(super) fn compact_camera<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let w = COMPACT_CAMERA.draw(rng);
    let body = CameraBody {
        w,
        h: w * rng.random_range(0.54..0.62),
        d: rng.random_range(0.024..0.034),
        corner: rng.random_range(4.0..12.0) * MM,
    };
    let lens_y = body.h * rng.random_range(0.45..0.52);
    let r = rng.random_range(0.016..0.023f64).min(lens_y - 0.5 * MM);
    let lens = telescoping_lens(r, rng.random_range(0.008..0.03));
    let lens_x = (w * rng.random_range(0.05..0.15)).min(body.flat() - r - 1.0 * MM);
    let mut b = MeshBuilder::new();
    body.add(&mut b)?;
    body.lens(&mut b, &lens, lens_x, lens_y)?;
    let (fw, fh) = (rng.random_range(10.0..16.0) * MM, rng.random_range(5.0..8.0) * MM);
    let (fx, fy) = (-body.flat() + 3.0 * MM + fw / 2.0, body.h - 4.0 * MM - fh / 2.0);
    if clear_of_disc([fx - fw / 2.0, fx + fw / 2.0, fy - fh / 2.0, fy + fh / 2.0], lens_x, lens_y, r, 1.5 * MM) {
        body.window(&mut b, fx, fy, fw, fh, Part::Detail)?;
    }
    let dw = w * rng.random_range(0.62..0.72);
    let dh = (dw * 0.68).min(body.h - 8.0 * MM);
    body.display(&mut b, -w * rng.random_range(0.0..0.06), body.h * 0.5, dw, dh)?;
    let br = rng.random_range(3.5..5.0) * MM;
    body.top_knob(&mut b, body.flat() - br - 6.0 * MM, 0.0, br, rng.random_range(2.0..3.0) * MM)?;
    finish(b, Category::Camera, "compact_camera", None)
}

/// An instant camera: a tall boxy body with large rounded corners, a big stubby lens, a flash
/// window and a viewfinder window; no display.
pub(super) fn instant_camera<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let w = INSTANT_CAMERA.draw(rng);
    let h = rng.random_range(0.100..0.125);
    let body = CameraBody { w, h, d: rng.random_range(0.060..0.095), corner: rng.random_range(10.0..22.0) * MM };
    let r = (w * rng.random_range(0.2..0.25f64)).min(0.034).min(body.flat() - 2.0 * MM);
    let len = rng.random_range(0.012..0.028);
    let mut lens = Lathe::new(0.0, 0.0);
    lens.to(r, 0.0, Part::Accent)
        .to(r, 0.3 * len, Part::Accent)
        .to(0.92 * r, 0.35 * len, Part::Lens)
        .to(0.92 * r, len, Part::Lens)
        .to(0.8 * r, len, Part::Accent)
        .to(0.62 * r, len - 2.0 * MM, Part::Glass)
        .to(0.0, len - 2.5 * MM, Part::Glass);
    let lens_y = lens_height((h * 0.46).min(h - r - 26.0 * MM), r);
    let lens_x = rng.random_range(-0.008..0.008);
    let mut b = MeshBuilder::new();
    body.add(&mut b)?;
    body.lens(&mut b, &lens, lens_x, lens_y)?;
    let (fw, fh) = (rng.random_range(0.018..0.03), rng.random_range(0.010..0.016));
    let (fx, fy) = (-body.flat() + 3.0 * MM + fw / 2.0, h - 6.0 * MM - fh / 2.0);
    if clear_of_disc([fx - fw / 2.0, fx + fw / 2.0, fy - fh / 2.0, fy + fh / 2.0], lens_x, lens_y, r, 1.5 * MM) {
        body.window(&mut b, fx, fy, fw, fh, Part::Detail)?;
    }
    let (vw, vh) = (rng.random_range(0.010..0.014), rng.random_range(0.008..0.012));
    let (vx, vy) = (body.flat() - 3.0 * MM - vw / 2.0, h - 7.0 * MM - vh / 2.0);
    if clear_of_disc([vx - vw / 2.0, vx + vw / 2.0, vy - vh / 2.0, vy + vh / 2.0], lens_x, lens_y, r, 1.5 * MM) {
        body.window(&mut b, vx, vy, vw, vh, Part::Glass)?;
    }
    let br = rng.random_range(4.0..6.0) * MM;
    body.top_knob(&mut b, body.flat() - br - 4.0 * MM, body.d * 0.2, br, rng.random_range(2.0..3.5) * MM)?;
    finish(b, Category::Camera, "instant_camera", None)
}
