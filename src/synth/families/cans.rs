//! Cans: beverage cans (soda, slim, tall) and food tins. See the parent module for the build frames and the size table.

use super::*;

/// A drawn-aluminium beverage can: domed bottom on a stand ring, printed body and neck, a rim
/// and a recessed lid.
pub(super) fn beverage_can<R: Rng + ?Sized>(
    size: &'static SizeRange,
    radius: (f64, f64),
    rng: &mut R,
) -> Result<FamilyShape, SynthError> {
    let h = size.draw(rng);
    let r = rng.random_range(radius.0..=radius.1);
    let dome = r * rng.random_range(0.25..0.33);
    let r_ring = r * rng.random_range(0.72..0.78);
    let r_neck = r * rng.random_range(0.80..0.86);
    let recess = rng.random_range(5.0..6.5) * MM;
    let mut l = Lathe::new(0.0, dome);
    l.to(r_ring * 0.55, dome * 0.85, Part::Accent)
        .to(r_ring - 1.5 * MM, 2.0 * MM, Part::Accent)
        .to(r_ring, 0.0, Part::Accent)
        .to(r_ring + 1.2 * MM, 0.3 * MM, Part::Accent)
        .to(r * 0.96, 6.0 * MM, Part::Accent)
        .to(r, 10.0 * MM, Part::Accent)
        .to(r, h - 13.0 * MM, Part::Label)
        .to(lerp(r, r_neck, 0.55), h - 8.5 * MM, Part::Label)
        .to(r_neck, h - 5.0 * MM, Part::Label)
        .to(r_neck + 0.6 * MM, h - 1.5 * MM, Part::Accent)
        .to(r_neck, h, Part::Accent)
        .to(r_neck - 1.8 * MM, h - 0.6 * MM, Part::Accent)
        .to(r_neck - 2.2 * MM, h - recess, Part::Accent)
        .to(0.0, h - recess, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Can, size.name, None)
}

/// A three-piece food tin: double seams top and bottom, recessed ends, a labelled body with
/// beads.
pub(super) fn food_tin<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    let h = FOOD_TIN.draw(rng);
    let r = rng.random_range(0.032..0.052);
    let seam = rng.random_range(0.8..1.3) * MM;
    let (recess_b, recess_t) = (rng.random_range(2.0..3.5) * MM, rng.random_range(2.0..3.5) * MM);
    let mut l = Lathe::new(0.0, recess_b);
    l.to(r - 2.2 * MM, recess_b, Part::Accent)
        .to(r - 1.6 * MM, 0.0, Part::Accent)
        .to(r + seam, 0.0, Part::Accent)
        .to(r + seam, 3.0 * MM, Part::Accent)
        .to(r, 4.5 * MM, Part::Accent);
    let beads = rng.random_range(0..=5);
    l.grooves(r, (8.0 * MM, h - 8.0 * MM), beads, 0.8 * MM, 3.0 * MM, Part::Label);
    l.to(r, h - 4.5 * MM, Part::Label)
        .to(r + seam, h - 3.0 * MM, Part::Accent)
        .to(r + seam, h, Part::Accent)
        .to(r - 1.6 * MM, h, Part::Accent)
        .to(r - 2.2 * MM, h - recess_t, Part::Accent)
        .to(0.0, h - recess_t, Part::Accent);
    let mut b = MeshBuilder::new();
    l.revolve(&mut b, SEGMENTS, &Isometry3::identity())?;
    finish(b, Category::Can, "food_tin", None)
}
