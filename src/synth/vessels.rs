//! Procedural bottles, bowls, cans and mugs: lathe profiles revolved about the y axis, with the
//! mug's handle a swept tube on the +x side (the NOCS convention).
//!
//! Every profile is built at height 1 in a build frame with the base on `y = 0`; normalisation
//! into the NOCS frame happens in [`MeshBuilder::build`]. Bowls and mugs are open containers:
//! their profile runs up the outside, over the rim and down the inside, so the revolved solid
//! has walls of real thickness and stays closed.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;

use super::SynthError;
use super::builder::{MeshBuilder, Part, SynthMesh};
use crate::dataset::Category;

/// Angular steps of every revolved body: ~2–3k triangles per object.
pub(crate) const SEGMENTS: usize = 48;

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// A bottle: wine, water, beer or squat sauce bottle proportions, a shoulder (round or
/// conical), a neck, a lip and a cap; a label band on the body.
pub fn bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    // (radius, shoulder start, shoulder length, neck radius factor) ranges per kind.
    let kind = rng.random_range(0..4);
    let (radius, shoulder, shoulder_len, neck) = match kind {
        0 => (
            rng.random_range(0.13..0.17),
            rng.random_range(0.55..0.65),
            rng.random_range(0.10..0.16),
            rng.random_range(0.28..0.36),
        ),
        1 => (
            rng.random_range(0.16..0.22),
            rng.random_range(0.50..0.68),
            rng.random_range(0.12..0.18),
            rng.random_range(0.32..0.45),
        ),
        2 => (
            rng.random_range(0.12..0.15),
            rng.random_range(0.45..0.55),
            rng.random_range(0.18..0.26),
            rng.random_range(0.30..0.40),
        ),
        _ => (
            rng.random_range(0.22..0.30),
            rng.random_range(0.60..0.72),
            rng.random_range(0.08..0.12),
            rng.random_range(0.40..0.55),
        ),
    };
    let round_shoulder = rng.random_bool(0.6);
    let r_neck = radius * neck;
    let cap_h = rng.random_range(0.04..0.09);
    let r_cap = r_neck * rng.random_range(1.05..1.25);
    let lip_h = rng.random_range(0.01..0.025);
    let punt = rng.random_range(0.0..0.03);
    let y_shoulder_end = shoulder + shoulder_len;
    let y_cap = 1.0 - cap_h;
    let label = (rng.random_range(0.10..0.22), shoulder - rng.random_range(0.02..0.12));
    let has_label = rng.random_bool(0.8) && label.1 > label.0 + 0.1;

    let mut profile: Vec<[f64; 2]> = vec![[0.0, punt], [radius * 0.8, 0.0], [radius * 0.95, 0.0], [radius, 0.02]];
    let mut parts = vec![Part::Body; 3];
    if has_label {
        profile.push([radius, label.0]);
        parts.push(Part::Body);
        profile.push([radius, label.1]);
        parts.push(Part::Label);
    }
    profile.push([radius, shoulder]);
    parts.push(Part::Body);
    for k in 1..=8 {
        let t = k as f64 / 8.0;
        let shape = if round_shoulder { (t * std::f64::consts::FRAC_PI_2).cos().powf(0.7) } else { 1.0 - t };
        profile.push([lerp(r_neck, radius, shape), lerp(shoulder, y_shoulder_end, t)]);
        parts.push(Part::Body);
    }
    let y_lip = y_cap - lip_h;
    profile.extend([[r_neck, y_lip], [r_neck * 1.12, y_lip], [r_neck * 1.12, y_cap], [r_cap, y_cap]]);
    parts.extend([Part::Body, Part::Body, Part::Body, Part::Body]);
    profile.extend([[r_cap, 1.0 - 0.012], [r_cap * 0.92, 1.0], [0.0, 1.0]]);
    parts.extend([Part::Accent, Part::Accent, Part::Accent]);
    let mut b = MeshBuilder::new();
    b.revolve(&profile, &parts, SEGMENTS, &Isometry3::identity())?;
    b.build(Some(Category::Bottle))
}

/// A can: soda, slim energy-drink or food-tin proportions, a domed bottom, a necked top with a
/// rim and a recessed lid; the label covers the body.
pub fn can<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    let radius = match rng.random_range(0..3) {
        0 => rng.random_range(0.26..0.32), // soda
        1 => rng.random_range(0.18..0.23), // slim
        _ => rng.random_range(0.36..0.46), // food tin
    };
    let neck = rng.random_range(0.86..0.94);
    let recess = rng.random_range(0.01..0.03);
    let profile = [
        [0.0, 0.035],
        [radius * 0.75, 0.0],
        [radius * 0.92, 0.0],
        [radius, 0.05],
        [radius, 0.08],
        [radius, 0.90],
        [radius * lerp(neck, 1.0, 0.5), 0.95],
        [radius * neck, 0.985],
        [radius * neck, 1.0],
        [radius * (neck - 0.04), 1.0],
        [radius * (neck - 0.05), 1.0 - recess],
        [0.0, 1.0 - recess],
    ];
    let parts = [
        Part::Accent,
        Part::Accent,
        Part::Accent,
        Part::Accent,
        Part::Label,
        Part::Accent,
        Part::Accent,
        Part::Accent,
        Part::Accent,
        Part::Accent,
        Part::Accent,
    ];
    let mut b = MeshBuilder::new();
    b.revolve(&profile, &parts, SEGMENTS, &Isometry3::identity())?;
    b.build(Some(Category::Can))
}

/// A bowl: a foot ring (or none), a curved wall whose steepness varies, a rounded rim, and an
/// inner surface offset by the wall thickness.
pub fn bowl<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    let radius = rng.random_range(0.95..1.6);
    let thickness = rng.random_range(0.035..0.07);
    let r_foot = radius * rng.random_range(0.35..0.55);
    let foot_h = if rng.random_bool(0.7) { rng.random_range(0.03..0.08) } else { 0.0 };
    let t_bottom = foot_h + rng.random_range(0.05..0.09);
    let k_out = rng.random_range(1.5..3.2);
    let k_in = k_out * rng.random_range(0.9..1.1);
    let r_out = |y: f64| {
        let u = ((y - foot_h) / (1.0 - foot_h)).clamp(0.0, 1.0);
        lerp(r_foot, radius, u.powf(1.0 / k_out))
    };
    let r_in_top = radius - thickness;
    let r_in = |y: f64| {
        let u = ((y - t_bottom) / (1.0 - t_bottom)).clamp(0.0, 1.0);
        (r_in_top * u.powf(1.0 / k_in)).min(r_out(y) - 0.7 * thickness)
    };
    let steps = 14;
    let mut profile = vec![[0.0, 0.0], [r_foot, 0.0]];
    if foot_h > 0.0 {
        profile.push([r_foot, foot_h]);
    }
    for j in 1..=steps {
        // Denser samples near the bottom, where the curve turns.
        let u = (j as f64 / steps as f64).powf(k_out * 0.8);
        let y = lerp(foot_h, 1.0, u);
        profile.push([r_out(y), y]);
    }
    let rim = profile.len();
    profile.push([radius - thickness * 0.5, 1.0 + thickness * 0.35]);
    for j in (1..=steps).rev() {
        let u = (j as f64 / steps as f64).powf(k_in * 0.8);
        let y = lerp(t_bottom, 1.0, u);
        let r = r_in(y);
        if r > 1e-3 {
            profile.push([r, y]);
        }
    }
    profile.push([0.0, t_bottom]);
    // Bands past the rim face the cavity.
    let parts: Vec<Part> = (0..profile.len() - 1).map(|i| if i > rim { Part::Inner } else { Part::Body }).collect();
    let mut b = MeshBuilder::new();
    b.revolve(&profile, &parts, SEGMENTS, &Isometry3::identity())?;
    b.build(Some(Category::Bowl))
}

/// A mug: a tapered or bulging cylindrical cup with wall thickness and a thick bottom, and a
/// handle swept along a (super-)elliptic arc on the +x side, its ends sunk 0.6 of the wall thickness
/// into the wall.
pub fn mug<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    let r_bottom = rng.random_range(0.33..0.48);
    let r_top = r_bottom * rng.random_range(0.85..1.18);
    let bulge = if rng.random_bool(0.3) { rng.random_range(-0.03..0.06) } else { 0.0 };
    let thickness = rng.random_range(0.035..0.065);
    let t_bottom = rng.random_range(0.05..0.10);
    let bevel = rng.random_range(0.01..0.04);
    let r_out = |y: f64| lerp(r_bottom, r_top, y) + bulge * (std::f64::consts::PI * y).sin();
    let mut profile = vec![[0.0, 0.0], [r_bottom - bevel, 0.0]];
    let steps = 12;
    for j in 0..=steps {
        let y = lerp(bevel, 1.0, j as f64 / steps as f64);
        profile.push([r_out(y), y]);
    }
    let rim = profile.len();
    profile.push([r_out(1.0) - thickness * 0.5, 1.0 + thickness * 0.3]);
    for j in (0..=steps).rev() {
        let y = lerp(t_bottom, 1.0, j as f64 / steps as f64);
        profile.push([r_out(y) - thickness, y]);
    }
    profile.push([0.0, t_bottom]);
    // Bands past the rim face the cavity.
    let parts: Vec<Part> = (0..profile.len() - 1).map(|i| if i > rim { Part::Inner } else { Part::Body }).collect();
    let mut b = MeshBuilder::new();
    b.revolve(&profile, &parts, SEGMENTS, &Isometry3::identity())?;

    let y_top = rng.random_range(0.70..0.86);
    let y_bottom = rng.random_range(0.14..0.34);
    let tube_r = rng.random_range(0.035..0.055);
    let tube_w = tube_r * rng.random_range(1.0..1.7);
    let reach = rng.random_range(0.17..0.30);
    let exponent = rng.random_range(2.0..4.0);
    // Sunk into the wall but short of its inner surface, so the handle meets the cup without a gap.
    let inset = 0.6 * thickness;
    let (x_top, x_bottom) = (r_out(y_top) - inset, r_out(y_bottom) - inset);
    let (y_mid, half) = ((y_top + y_bottom) / 2.0, (y_top - y_bottom) / 2.0);
    let signed_pow = |v: f64| v.signum() * v.abs().powf(2.0 / exponent);
    let path: Vec<Point3<f64>> = (0..=28)
        .map(|i| {
            let phi = std::f64::consts::FRAC_PI_2 - std::f64::consts::PI * i as f64 / 28.0;
            let x_attach = lerp(x_top, x_bottom, (1.0 - phi.sin()) / 2.0);
            Point3::new(x_attach + reach * signed_pow(phi.cos()), y_mid + half * signed_pow(phi.sin()), 0.0)
        })
        .collect();
    b.tube(&path, Vector3::z(), tube_r, tube_w, 12, Part::Handle)?;
    b.build(Some(Category::Mug))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::builder::check_watertight;
    use rand::SeedableRng;

    #[test]
    fn every_vessel_is_closed_normalised_and_small() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..20 {
            for m in [bottle(&mut rng), can(&mut rng), bowl(&mut rng), mug(&mut rng)] {
                let m = m.unwrap();
                check_watertight(&m.mesh).unwrap();
                assert!((m.extents.norm() - 1.0).abs() < 1e-12);
                assert!(m.mesh.triangles().len() < 5000, "{}", m.mesh.triangles().len());
            }
        }
    }

    #[test]
    fn mug_handle_points_along_plus_x() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let m = mug(&mut rng).unwrap();
        let handle_x: Vec<f64> = m
            .mesh
            .triangles()
            .iter()
            .zip(&m.parts)
            .filter(|(_, p)| **p == Part::Handle)
            .map(|(t, _)| m.mesh.positions()[t[0] as usize].x)
            .collect();
        assert!(!handle_x.is_empty());
        let max_x = handle_x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        // The handle reaches the +x face of the tight box.
        assert!((max_x - m.extents.x / 2.0).abs() < 1e-9, "{max_x} vs {}", m.extents.x / 2.0);
    }
}
