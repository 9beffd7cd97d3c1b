//! Laptops: ultrabook, mainstream, gaming and compact laptops, open 40–150°. See the parent module for the build frames and the size table.

use super::*;

/// A laptop of width from `size`: base `base_mm` thick with a keyboard panel and a touchpad on
/// its deck, a lid `lid_mm` thick with a display panel inside its bezel, opened 40–150° about
/// the base's back top edge; corner radius `corner_mm`, side bezel `bezel_mm`.
pub(super) fn laptop<R: Rng + ?Sized>(
    size: &'static SizeRange,
    base_mm: (f64, f64),
    lid_mm: (f64, f64),
    corner_mm: (f64, f64),
    bezel_mm: (f64, f64),
    rng: &mut R,
) -> Result<FamilyShape, SynthError> {
    let w = size.draw(rng);
    // Depth/width of 16:9, 16:10 and 3:2 machines.
    let ratio = match rng.random_range(0..3) {
        0 => rng.random_range(0.64..0.67),
        1 => rng.random_range(0.68..0.71),
        _ => rng.random_range(0.72..0.75),
    };
    let d = w * ratio;
    let base_t = rng.random_range(base_mm.0..base_mm.1) * MM;
    let lid_t = (rng.random_range(lid_mm.0..lid_mm.1) * MM).min(base_t * 0.8);
    let corner = rng.random_range(corner_mm.0..corner_mm.1) * MM;
    let lid_len = d * rng.random_range(0.95..1.0);
    let open = rng.random_range(40.0f64..150.0).to_radians();
    let mut b = MeshBuilder::new();
    b.prism(&rounded_rect(w / 2.0, d / 2.0, corner, 4), 0.0, base_t, PrismParts::all(Part::Body), |u, v, w| {
        Point3::new(u, w, v)
    })?;
    // Keyboard (uv: u across, v from back to front) and touchpad panels on the deck.
    let (kw, kd) = (w * rng.random_range(0.80..0.88), d * rng.random_range(0.36..0.42));
    let zk = -d / 2.0 + d * rng.random_range(0.06..0.1) + kd / 2.0;
    let deck = |outline: &[[f64; 2]], z: f64, t: f64, part: Part, b: &mut MeshBuilder| {
        b.prism(
            outline,
            base_t,
            base_t + t,
            PrismParts { cap0: Part::Body, cap1: part, side: Part::Body },
            |u, v, w| Point3::new(u, w, v + z),
        )
    };
    deck(&rounded_rect(kw / 2.0, kd / 2.0, 1.0 * MM, 2), zk, 0.4 * MM, Part::Keyboard, &mut b)?;
    let (tw, td) = (w * rng.random_range(0.3..0.42), d * rng.random_range(0.2..0.27));
    let zt = (zk + kd / 2.0 + rng.random_range(6.0..12.0) * MM + td / 2.0).min(d / 2.0 - 6.0 * MM - td / 2.0);
    if zt - td / 2.0 > zk + kd / 2.0 + 2.0 * MM {
        deck(&rounded_rect(tw / 2.0, td / 2.0, 2.0 * MM, 3), zt, 0.2 * MM, Part::Detail, &mut b)?;
    }
    // The lid in (u, a, t): across, along the lid from the hinge, through its thickness (t = 0:
    // the display side). Opened by θ the display faces (0, −cos θ, sin θ).
    let (sin, cos) = open.sin_cos();
    let lid = move |u: f64, a: f64, t: f64| Point3::new(u, base_t + a * sin + t * cos, -d / 2.0 + a * cos - t * sin);
    let lid_outline: Vec<[f64; 2]> =
        rounded_rect(w / 2.0, lid_len / 2.0, corner, 4).into_iter().map(|[u, v]| [u, v + lid_len / 2.0]).collect();
    b.prism(&lid_outline, 0.0, lid_t, PrismParts::all(Part::Body), lid)?;
    let side = rng.random_range(bezel_mm.0..bezel_mm.1) * MM;
    let (bottom, top) = (side * rng.random_range(1.2..2.5), side * rng.random_range(0.9..1.3));
    let screen: Vec<[f64; 2]> = rounded_rect(w / 2.0 - side, (lid_len - bottom - top) / 2.0, 1.5 * MM, 2)
        .into_iter()
        .map(|[u, v]| [u, v + bottom + (lid_len - bottom - top) / 2.0])
        .collect();
    b.prism(&screen, -0.4 * MM, 0.0, PrismParts { cap0: Part::Screen, cap1: Part::Body, side: Part::Body }, lid)?;
    finish(b, Category::Laptop, size.name, None)
}
