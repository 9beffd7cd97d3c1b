//! Bowls: soup, cereal, salad, dip and rice bowls (one revolved profile, its proportions per family). See the parent module for the build frames and the size table.

use super::*;

/// A bowl of rim diameter from `size`, height `depth` × diameter, wall curve exponent `k`
/// (larger: flatter bottom, steeper sides), wall `thickness_mm`, a foot ring with chance
/// `p_foot` (`foot_mm` tall), a flared lip with chance `p_flare`; sometimes a printed band.
#[allow(clippy::too_many_arguments)]
pub(super) fn bowl<R: Rng + ?Sized>(
    size: &'static SizeRange,
    depth: (f64, f64),
    k: (f64, f64),
    thickness_mm: (f64, f64),
    p_foot: f64,
    p_flare: f64,
    foot_mm: (f64, f64),
    rng: &mut R,
) -> Result<FamilyShape, SynthError> {
    let d = size.draw(rng);
    let rr = d / 2.0;
    let h = d * rng.random_range(depth.0..depth.1);
    let t = rng.random_range(thickness_mm.0..thickness_mm.1) * MM;
    let k = rng.random_range(k.0..k.1);
    let r_base = rr * rng.random_range(0.36..0.5);
    let mut l;
    let y0 = if rng.random_bool(p_foot) {
        let foot_h = rng.random_range(foot_mm.0..foot_mm.1) * MM;
        let fw = rng.random_range(3.0..5.5) * MM;
        let under = foot_h * 0.55;
        l = Lathe::new(0.0, under);
        l.to(r_base - fw - 0.8 * MM, under, Part::Body)
            .to(r_base - fw, 0.0, Part::Body)
            .to(r_base - 0.8 * MM, 0.0, Part::Body)
            .to(r_base, foot_h, Part::Body);
        foot_h
    } else {
        l = Lathe::new(0.0, 1.2 * MM);
        l.to(r_base - 3.0 * MM, 0.0, Part::Body).to(r_base, 1.8 * MM, Part::Body);
        1.8 * MM
    };
    let wall_start = l.points.len() - 1;
    let flare = if rng.random_bool(p_flare) { rr * rng.random_range(0.03..0.07) } else { 0.0 };
    let band = rng.random_bool(0.3).then(|| (rng.random_range(0.55..0.7), rng.random_range(0.8..0.92)));
    let y_top = h - t / 2.0;
    let steps = 16;
    let mut prev_u = 0.0;
    for j in 1..=steps {
        let u: f64 = (j as f64 / steps as f64).powf(k * 0.8);
        let mut r = lerp(r_base, rr, u.powf(1.0 / k));
        if u > 0.8 {
            r += flare * ((u - 0.8) / 0.2).powi(2);
        }
        let part = match band {
            Some((lo, hi)) if prev_u >= lo && u <= hi => Part::Label,
            _ => Part::Body,
        };
        l.to(r, lerp(y0, y_top, u), part);
        prev_u = u;
    }
    let floor_y = y0 + t * rng.random_range(1.1..1.5);
    let mut v = Vessel::new(l, wall_start, t, floor_y, Part::Body, Part::Inner)?;
    v.fit(Some(h), Some(rr));
    let mut b = MeshBuilder::new();
    v.lathe.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Bowl, size.name, None)
}
