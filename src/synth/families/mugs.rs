//! Mugs and cups: straight, tapered, bulged and travel mugs, espresso and cappuccino cups on saucers. See the parent module for the build frames and the size table.

use super::*;

/// An open cup of height `h` with outer radius `r_out(y)` (metres), the given wall and floor, a
/// bevelled base and optionally a printed band `(lo, hi)` (heights), sampled densely near the
/// bottom when `bottom_density > 1`. Heights are fitted to exactly `h`.
struct Cup<'a> {
    h: f64,
    r_out: &'a dyn Fn(f64) -> f64,
    thickness: f64,
    floor_y: f64,
    bevel: f64,
    label: Option<(f64, f64)>,
    bottom_density: f64,
}

impl Cup<'_> {
    fn vessel(&self) -> Result<Vessel, SynthError> {
        let y_wall = self.h - self.thickness / 2.0;
        let steps = 14;
        let mut ys: Vec<f64> = (0..=steps)
            .map(|j| lerp(self.bevel, y_wall, (j as f64 / steps as f64).powf(self.bottom_density)))
            .collect();
        if let Some((lo, hi)) = self.label {
            ys.extend([lo, hi].into_iter().filter(|y| *y > self.bevel && *y < y_wall));
        }
        ys.sort_by(f64::total_cmp);
        ys.dedup_by(|a, b| (*a - *b).abs() < 0.3 * MM);
        let mut l = Lathe::new(0.0, 0.8 * MM);
        l.to((self.r_out)(self.bevel) - self.bevel, 0.0, Part::Body);
        let mut prev = ys[0];
        l.to((self.r_out)(prev), prev, Part::Body);
        for &y in &ys[1..] {
            let part = match self.label {
                Some((lo, hi)) if prev >= lo - 1e-9 && y <= hi + 1e-9 => Part::Label,
                _ => Part::Body,
            };
            l.to((self.r_out)(y), y, part);
            prev = y;
        }
        let mut v = Vessel::new(l, 2, self.thickness, self.floor_y, Part::Body, Part::Inner)?;
        v.fit(Some(self.h), None);
        Ok(v)
    }

    /// The cup revolved, with `handle`; returns the builder and the radius of the cup just above
    /// its base (what a saucer's flat must hold).
    fn build(&self, handle: &HandleSpec) -> Result<(MeshBuilder, f64), SynthError> {
        let v = self.vessel()?;
        let mut b = MeshBuilder::new();
        v.lathe.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
        add_handle(&mut b, &v.outer_wall, Some(&v.inner_wall), v.lathe.max_r(), handle)?;
        let base_r = radius_at(&v.outer_wall, (self.h * 0.12).min(8.0 * MM));
        Ok((b, base_r))
    }
}

/// A printed band on a mug of height `h`, with chance `p`.
fn mug_band<R: Rng + ?Sized>(h: f64, p: f64, rng: &mut R) -> Option<(f64, f64)> {
    rng.random_bool(p).then(|| (h * rng.random_range(0.10..0.22), h * rng.random_range(0.75..0.9)))
}

/// How a cup's rim radius is drawn: a fraction of its height (clamped, metres), or absolute.
enum Rim {
    OfHeight { fraction: (f64, f64), clamp_m: (f64, f64) },
    Absolute((f64, f64)),
}

/// The ranges of a small cup that often stands on a saucer (espresso, cappuccino).
struct SaucerCupRanges {
    size: SizeRange,
    family: &'static str,
    rim: Rim,
    /// Base radius as a fraction of the rim's, and the wall's flare exponent.
    base: (f64, f64),
    flare: (f64, f64),
    thickness_mm: (f64, f64),
    bevel_mm: (f64, f64),
    tube_r_mm: (f64, f64),
    /// Handle ends as fractions of the height.
    handle_top: (f64, f64),
    handle_bottom: (f64, f64),
    reach_mm: (f64, f64),
    saucer_probability: f64,
}

const ESPRESSO_RANGES: SaucerCupRanges = SaucerCupRanges {
    size: ESPRESSO_CUP,
    family: "espresso_cup",
    rim: Rim::OfHeight { fraction: (0.52, 0.62), clamp_m: (0.0275, 0.0375) },
    base: (0.55, 0.70),
    flare: (0.45, 0.9),
    thickness_mm: (3.5, 5.0),
    bevel_mm: (1.2, 2.2),
    tube_r_mm: (2.5, 3.5),
    handle_top: (0.62, 0.82),
    handle_bottom: (0.25, 0.42),
    reach_mm: (10.0, 16.0),
    saucer_probability: 0.8,
};

const CAPPUCCINO_RANGES: SaucerCupRanges = SaucerCupRanges {
    size: CAPPUCCINO_CUP,
    family: "cappuccino_cup",
    rim: Rim::Absolute((0.044, 0.056)),
    base: (0.45, 0.58),
    flare: (0.4, 0.7),
    thickness_mm: (4.0, 5.5),
    bevel_mm: (1.5, 2.5),
    tube_r_mm: (3.5, 4.5),
    handle_top: (0.6, 0.8),
    handle_bottom: (0.28, 0.42),
    reach_mm: (14.0, 22.0),
    saucer_probability: 0.6,
};

fn saucer_cup<R: Rng + ?Sized>(ranges: &SaucerCupRanges, rng: &mut R) -> Result<FamilyShape, SynthError> {
    let draw = |rng: &mut R, (a, b): (f64, f64)| rng.random_range(a..b);
    let h = ranges.size.draw(rng);
    let rim = match ranges.rim {
        Rim::OfHeight { fraction, clamp_m } => (h * draw(rng, fraction)).clamp(clamp_m.0, clamp_m.1),
        Rim::Absolute(range) => draw(rng, range),
    };
    let r_b = rim * draw(rng, ranges.base);
    let p = draw(rng, ranges.flare);
    let r_out = move |y: f64| lerp(r_b, rim, (y / h).clamp(0.0, 1.0).powf(p));
    let cup = Cup {
        h,
        r_out: &r_out,
        thickness: draw(rng, ranges.thickness_mm) * MM,
        floor_y: rng.random_range(6.0..10.0) * MM,
        bevel: draw(rng, ranges.bevel_mm) * MM,
        label: mug_band(h, 0.3, rng),
        bottom_density: 1.6,
    };
    let tube_r = draw(rng, ranges.tube_r_mm) * MM;
    let handle = HandleSpec {
        y_top: h * draw(rng, ranges.handle_top),
        y_bottom: h * draw(rng, ranges.handle_bottom),
        tube_r,
        tube_w: tube_r * rng.random_range(1.0..1.5),
        reach: draw(rng, ranges.reach_mm) * MM,
        exponent: rng.random_range(2.0..3.5),
    };
    let (b, base_r) = cup.build(&handle)?;
    let saucer = if rng.random_bool(ranges.saucer_probability) { Some(saucer(2.0 * base_r, rng)?) } else { None };
    finish(b, Category::Mug, ranges.family, saucer)
}

pub(super) fn espresso_cup<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    saucer_cup(&ESPRESSO_RANGES, rng)
}

pub(super) fn cappuccino_cup<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    saucer_cup(&CAPPUCCINO_RANGES, rng)
}

pub(super) fn straight_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = STRAIGHT_MUG.draw(rng);
    let r = rng.random_range(0.038..0.047);
    let r_out = move |_: f64| r;
    let cup = Cup {
        h,
        r_out: &r_out,
        thickness: rng.random_range(4.0..6.0) * MM,
        floor_y: rng.random_range(7.0..11.0) * MM,
        bevel: rng.random_range(1.5..4.0) * MM,
        label: mug_band(h, 0.6, rng),
        bottom_density: 1.0,
    };
    let (b, _) = cup.build(&HandleSpec::draw(h, 1.0, rng))?;
    finish(b, Category::Mug, "straight_mug", None)
}

pub(super) fn tapered_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = TAPERED_MUG.draw(rng);
    let r_bottom = rng.random_range(0.030..0.040);
    let r_top = if rng.random_bool(0.7) {
        r_bottom * rng.random_range(1.12..1.35)
    } else {
        r_bottom * rng.random_range(0.82..0.92) + 4.0 * MM
    };
    let r_out = move |y: f64| lerp(r_bottom, r_top, y / h);
    let cup = Cup {
        h,
        r_out: &r_out,
        thickness: rng.random_range(4.0..6.0) * MM,
        floor_y: rng.random_range(7.0..11.0) * MM,
        bevel: rng.random_range(1.5..3.5) * MM,
        label: mug_band(h, 0.6, rng),
        bottom_density: 1.0,
    };
    let (b, _) = cup.build(&HandleSpec::draw(h, 1.0, rng))?;
    finish(b, Category::Mug, "tapered_mug", None)
}

pub(super) fn bulged_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = BULGED_MUG.draw(rng);
    let r_end = rng.random_range(0.033..0.041);
    let r_top = r_end * rng.random_range(0.95..1.05);
    let bulge = rng.random_range(3.0..7.0) * MM;
    let r_out = move |y: f64| lerp(r_end, r_top, y / h) + bulge * (PI * y / h).sin();
    let cup = Cup {
        h,
        r_out: &r_out,
        thickness: rng.random_range(4.0..6.0) * MM,
        floor_y: rng.random_range(7.0..11.0) * MM,
        bevel: rng.random_range(2.0..4.0) * MM,
        label: mug_band(h, 0.5, rng),
        bottom_density: 1.0,
    };
    let mut handle = HandleSpec::draw(h, 1.0, rng);
    handle.reach += bulge;
    let (b, _) = cup.build(&handle)?;
    finish(b, Category::Mug, "bulged_mug", None)
}

/// A tall insulated travel mug: a solid (closed) body narrowing towards the base, a lid with a
/// recessed top, and a D handle (the NOCS mug class has a handle along +x).
pub(super) fn travel_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = TRAVEL_MUG.draw(rng);
    let r_top = rng.random_range(0.037..0.045);
    let r_bottom = r_top * rng.random_range(0.78..0.92);
    let y_lid = h - rng.random_range(0.020..0.032);
    let r_lid = r_top + rng.random_range(1.0..2.5) * MM;
    let r_out = |y: f64| lerp(r_bottom, r_top, y / y_lid);
    let band = rng.random_bool(0.6).then(|| (y_lid * rng.random_range(0.2..0.3), y_lid * rng.random_range(0.7..0.85)));
    let mut ys: Vec<f64> = (0..=6).map(|j| lerp(3.0 * MM, y_lid, j as f64 / 6.0)).collect();
    if let Some((lo, hi)) = band {
        ys.extend([lo, hi]);
    }
    ys.sort_by(f64::total_cmp);
    ys.dedup_by(|a, b| (*a - *b).abs() < 0.3 * MM);
    let mut l = Lathe::new(0.0, 1.5 * MM);
    l.to(r_bottom - 3.0 * MM, 0.0, Part::Body);
    let wall_start = l.points.len();
    let mut prev = ys[0];
    l.to(r_out(prev), prev, Part::Body);
    for &y in &ys[1..] {
        let part = match band {
            Some((lo, hi)) if prev >= lo - 1e-9 && y <= hi + 1e-9 => Part::Label,
            _ => Part::Body,
        };
        l.to(r_out(y), y, part);
        prev = y;
    }
    let outer_wall = l.points[wall_start..].to_vec();
    let dip = rng.random_range(2.0..4.0) * MM;
    l.to(r_lid, y_lid, Part::Accent)
        .to(r_lid, h - 5.0 * MM, Part::Accent)
        .to(r_lid - 3.0 * MM, h, Part::Accent)
        .to(r_lid * 0.55, h, Part::Accent)
        .to(r_lid * 0.5, h - dip, Part::Accent)
        .to(0.0, h - dip, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    let tube_r = rng.random_range(5.0..7.0) * MM;
    let handle = HandleSpec {
        y_top: y_lid - rng.random_range(0.018..0.03),
        y_bottom: (h * rng.random_range(0.12..0.28)).max(3.0 * MM + tube_r + 2.0 * MM),
        tube_r,
        tube_w: tube_r * rng.random_range(1.0..1.35),
        reach: rng.random_range(22.0..32.0) * MM,
        exponent: rng.random_range(2.5..4.0),
    };
    add_handle(&mut b, &outer_wall, None, l.max_r(), &handle)?;
    finish(b, Category::Mug, "travel_mug", None)
}
