//! Bottles: wine, PET water, beer and sauce bottles (revolved, labelled, capped). See the parent module for the build frames and the size table.

use super::*;

pub(super) fn wine_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = WINE_BOTTLE.draw(rng);
    let r = rng.random_range(0.0355..0.041);
    let burgundy = rng.random_bool(0.4);
    let (y_shoulder, shoulder_len) = if burgundy {
        (h * rng.random_range(0.42..0.50), h * rng.random_range(0.20..0.25))
    } else {
        (h * rng.random_range(0.60..0.66), h * rng.random_range(0.09..0.12))
    };
    let r_neck = rng.random_range(0.0135..0.0155);
    let punt = rng.random_range(0.012..0.028);
    let y_capsule = h - rng.random_range(0.040..0.050);
    let lo = rng.random_range(0.055..0.09);
    let (lo, hi) = label_band(lo, lo + rng.random_range(0.08..0.11), y_shoulder - 0.01);
    let mut l = Lathe::new(0.0, punt);
    l.to(r * 0.78, 0.0, Part::Body).to(r - 1.5 * MM, 0.7 * MM, Part::Body).to(r, 4.0 * MM, Part::Body);
    l.to(r, lo, Part::Body).to(r, hi, Part::Label).to(r, y_shoulder, Part::Body);
    let y_neck = y_shoulder + shoulder_len;
    for k in 1..=10 {
        let t = k as f64 / 10.0;
        let shape = if burgundy { 1.0 - smoothstep(t) } else { (t * FRAC_PI_2).cos().powf(0.7) };
        l.to(lerp(r_neck, r, shape), lerp(y_shoulder, y_neck, t), Part::Body);
    }
    // The foil capsule covers the top of the neck and the lip under it.
    let r_top = r_neck * 0.97;
    l.to(r_top, y_capsule, Part::Body)
        .to(r_top + 0.2 * MM, h - 9.0 * MM, Part::Accent)
        .to(r_neck + 1.5 * MM, h - 8.0 * MM, Part::Accent)
        .to(r_neck + 1.5 * MM, h - 1.0 * MM, Part::Accent)
        .to(r_neck + 0.5 * MM, h, Part::Accent)
        .to(0.0, h, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Bottle, "wine_bottle", None)
}

pub(super) fn water_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = WATER_BOTTLE.draw(rng);
    let r = (h * rng.random_range(0.135..0.16)).clamp(0.029, 0.048);
    let r_neck = rng.random_range(0.0115..0.013);
    let y_cap = h - rng.random_range(0.015..0.021);
    let r_cap = r_neck + rng.random_range(2.0..3.0) * MM;
    let y_ring = y_cap - rng.random_range(3.0..5.0) * MM;
    let y_neck = y_ring - rng.random_range(4.0..8.0) * MM;
    let y_shoulder = h * rng.random_range(0.58..0.66);
    let (lo, hi) = (h * rng.random_range(0.30..0.34), h * rng.random_range(0.50..0.56));
    let (depth, width) = (rng.random_range(1.2..2.5) * MM, rng.random_range(4.0..7.0) * MM);
    // Petaloid-ish base: a dimple and a rounded heel.
    let mut l = Lathe::new(0.0, 3.0 * MM);
    l.to(r * 0.55, 0.0, Part::Body).to(r * 0.88, 0.6 * MM, Part::Body).to(r, 7.0 * MM, Part::Body);
    l.grooves(r, ((0.05 * h).max(9.0 * MM), lo - 3.0 * MM), rng.random_range(2..=5), depth, width, Part::Body);
    l.to(r, lo, Part::Body).to(r, hi, Part::Label);
    if rng.random_bool(0.5) {
        l.grooves(r, (hi + 3.0 * MM, y_shoulder - 2.0 * MM), rng.random_range(1..=3), depth, width, Part::Body);
    }
    l.to(r, y_shoulder, Part::Body);
    let curve = rng.random_range(0.8..1.6);
    for k in 1..=10 {
        let t = k as f64 / 10.0;
        l.to(lerp(r_neck, r, (t * FRAC_PI_2).cos().powf(curve)), lerp(y_shoulder, y_neck, t), Part::Body);
    }
    // Neck finish: the support ring, then the screw cap.
    let r_ring = r_neck + 3.5 * MM;
    l.to(r_neck, y_ring, Part::Body)
        .to(r_ring, y_ring, Part::Body)
        .to(r_ring, y_ring + 1.2 * MM, Part::Body)
        .to(r_neck, y_ring + 1.2 * MM, Part::Body)
        .to(r_neck, y_cap, Part::Body)
        .to(r_cap, y_cap, Part::Accent)
        .to(r_cap, h - 1.0 * MM, Part::Accent)
        .to(r_cap - 1.0 * MM, h, Part::Accent)
        .to(0.0, h, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Bottle, "water_bottle", None)
}

pub(super) fn beer_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = BEER_BOTTLE.draw(rng);
    let stubby = h < 0.19 || (h < 0.205 && rng.random_bool(0.7));
    let r = rng.random_range(0.0285..0.0325);
    let (y_shoulder, y_neck, r_neck) = if stubby {
        (h * rng.random_range(0.56..0.62), h * rng.random_range(0.74..0.78), rng.random_range(0.0135..0.015))
    } else {
        (h * rng.random_range(0.47..0.55), h * rng.random_range(0.70..0.76), rng.random_range(0.0118..0.0132))
    };
    let r_top = r_neck * rng.random_range(0.92..0.97);
    let (r_lip, y_crown) = (r_top + 1.3 * MM, h - 6.0 * MM);
    let lo = h * rng.random_range(0.09..0.12);
    let (lo, hi) = label_band(lo, lo + h * rng.random_range(0.2..0.28), y_shoulder - 8.0 * MM);
    let mut l = Lathe::new(0.0, 4.0 * MM);
    l.to(r * 0.75, 0.0, Part::Body).to(r - 1.5 * MM, 0.6 * MM, Part::Body).to(r, 5.0 * MM, Part::Body);
    l.to(r, lo, Part::Body).to(r, hi, Part::Label).to(r, y_shoulder, Part::Body);
    for k in 1..=10 {
        let t = k as f64 / 10.0;
        l.to(lerp(r_neck, r, 1.0 - smoothstep(t)), lerp(y_shoulder, y_neck, t), Part::Body);
    }
    l.to(r_top, y_crown - 4.0 * MM, Part::Body)
        .to(r_lip, y_crown - 3.0 * MM, Part::Body)
        .to(r_lip, y_crown, Part::Body)
        .to(r_lip + 0.6 * MM, y_crown, Part::Accent)
        .to(r_lip + 0.6 * MM, h - 1.5 * MM, Part::Accent)
        .to(r_lip - 0.9 * MM, h, Part::Accent)
        .to(0.0, h, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Bottle, "beer_bottle", None)
}

pub(super) fn sauce_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = SAUCE_BOTTLE.draw(rng);
    let r = rng.random_range(0.024..0.037);
    let y_shoulder = h * rng.random_range(0.50..0.62);
    let y_neck = y_shoulder + h * rng.random_range(0.08..0.14);
    let r_neck = r * rng.random_range(0.42..0.62);
    let y_cap = h - (h * rng.random_range(0.13..0.2)).max(0.018);
    let r_cap = r_neck + rng.random_range(1.5..3.0) * MM;
    let lo = h * rng.random_range(0.10..0.14);
    let (lo, hi) = label_band(lo, y_shoulder - rng.random_range(0.005..0.015), y_shoulder - 5.0 * MM);
    let mut l = Lathe::new(0.0, 2.0 * MM);
    l.to(r - 4.0 * MM, 0.0, Part::Body).to(r, 4.0 * MM, Part::Body);
    l.to(r, lo, Part::Body).to(r, hi, Part::Label).to(r, y_shoulder, Part::Body);
    for k in 1..=8 {
        let t = k as f64 / 8.0;
        l.to(lerp(r_neck, r, (t * FRAC_PI_2).cos().powf(0.8)), lerp(y_shoulder, y_neck, t), Part::Body);
    }
    // A flip cap with a domed top.
    l.to(r_neck, y_cap, Part::Body)
        .to(r_cap, y_cap, Part::Accent)
        .to(r_cap, h - 4.0 * MM, Part::Accent)
        .to(r_cap * 0.85, h - 1.0 * MM, Part::Accent)
        .to(r_cap * 0.45, h, Part::Accent)
        .to(0.0, h, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Bottle, "sauce_bottle", None)
}
