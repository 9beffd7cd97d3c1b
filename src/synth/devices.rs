//! Procedural laptops, cameras and distractor shapes, built from extruded rounded outlines and
//! revolved parts that touch without interpenetrating.
//!
//! Build frames (then normalised, see [`MeshBuilder::build`]): y up, base on `y = 0`, width
//! along x. A laptop's user sits at +z and the hinge is at the back (−z); the lid is opened by
//! 70–130° from closed. A camera looks along +z (lens on the front face, display on the back).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use super::SynthError;
use super::builder::{MeshBuilder, Part, PrismParts, SynthMesh, rounded_rect};
use super::vessels::SEGMENTS;
use crate::dataset::Category;

/// A laptop: a base slab with a keyboard deck on top and a lid (display on its inner face)
/// hinged along the base's back top edge.
pub fn laptop<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    let depth = rng.random_range(0.62..0.74);
    let base_t = rng.random_range(0.025..0.045);
    let lid_t = rng.random_range(0.012..0.025);
    let lid_len = depth * rng.random_range(0.92..1.0);
    let open = rng.random_range(70.0f64..130.0).to_radians();
    let corner = rng.random_range(0.01..0.045);
    let mut b = MeshBuilder::new();
    let base_outline = rounded_rect(0.5, depth / 2.0, corner, 4);
    // Outline (u, v) = (x, z); extruded along y. Keyboard uv: u across, v from back to front.
    b.prism(
        &base_outline,
        0.0,
        base_t,
        PrismParts { cap0: Part::Body, cap1: Part::Keyboard, side: Part::Body },
        |u, v, w| Point3::new(u, w, v),
    )?;
    let (sin, cos) = open.sin_cos();
    let lid_outline: Vec<[f64; 2]> =
        rounded_rect(0.5, lid_len / 2.0, corner, 4).into_iter().map(|[u, v]| [u, v + lid_len / 2.0]).collect();
    // (u, a, b): across, along the lid from the hinge, through its thickness (b = 0: display).
    b.prism(
        &lid_outline,
        0.0,
        lid_t,
        PrismParts { cap0: Part::Screen, cap1: Part::Body, side: Part::Body },
        |u, a, t| Point3::new(u, base_t + a * sin + t * cos, -depth / 2.0 + a * cos - t * sin),
    )?;
    b.build(Some(Category::Laptop))
}

/// A camera: compact, mirrorless or DSLR proportions; a rounded body, a stepped lens barrel with
/// recessed glass, and depending on the kind a viewfinder hump, a grip, a flash window and a
/// shutter button. The back face carries the display.
pub fn camera<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    let kind = rng.random_range(0..3);
    let (height, depth, lens_r, lens_len): (f64, f64, f64, f64) = match kind {
        0 => (
            rng.random_range(0.55..0.65),
            rng.random_range(0.22..0.32),
            rng.random_range(0.14..0.20),
            rng.random_range(0.08..0.22),
        ),
        1 => (
            rng.random_range(0.55..0.70),
            rng.random_range(0.30..0.40),
            rng.random_range(0.20..0.26),
            rng.random_range(0.25..0.50),
        ),
        _ => (
            rng.random_range(0.65..0.80),
            rng.random_range(0.45..0.60),
            rng.random_range(0.25..0.31),
            rng.random_range(0.40..0.75),
        ),
    };
    let corner = rng.random_range(0.03..0.09);
    let lens_x = match kind {
        0 => rng.random_range(0.05..0.15),
        _ => -rng.random_range(0.04..0.10),
    };
    // The lens must stay within the body's height, or the camera would stand on its lens.
    let lens_r = lens_r.min((height / 2.0 - 0.01) / 1.06);
    let front_r = lens_r * 1.06;
    let lens_y = (height / 2.0 - rng.random_range(0.0..0.05)).clamp(front_r + 0.005, height - front_r - 0.005);
    let mut b = MeshBuilder::new();
    let body = rounded_rect(0.5, height / 2.0, corner, 5);
    b.prism(
        &body,
        -depth / 2.0,
        depth / 2.0,
        PrismParts { cap0: Part::Screen, cap1: Part::Body, side: Part::Body },
        |u, v, w| Point3::new(u, v + height / 2.0, w),
    )?;

    // The lens is revolved about its own y axis, then turned so that axis is +z and stood on the
    // front face (its base disc lies inside the face, so barrel and body only touch).
    let profile = [
        [0.0, 0.0],
        [lens_r * 0.9, 0.0],
        [lens_r * 0.9, lens_len * 0.12],
        [lens_r, lens_len * 0.14],
        [lens_r, lens_len * 0.55],
        [front_r, lens_len * 0.58],
        [front_r, lens_len],
        [lens_r * 0.86, lens_len],
        [lens_r * 0.82, lens_len * 0.97],
        [0.0, lens_len * 0.97],
    ];
    let parts = [
        Part::Accent,
        Part::Accent,
        Part::Lens,
        Part::Lens,
        Part::Lens,
        Part::Lens,
        Part::Accent,
        Part::Glass,
        Part::Glass,
    ];
    let place = Isometry3::from_parts(
        Translation3::new(lens_x, lens_y, depth / 2.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    b.revolve(&profile, &parts, SEGMENTS, &place)?;

    let top_inner = 0.5 - corner;
    if kind > 0 {
        // Viewfinder hump: a trapezoid in (x, z) on the top face, above the lens.
        let half_bottom = rng.random_range(0.12..0.18);
        let half_top = half_bottom * rng.random_range(0.5..0.8);
        let hump_h = height * rng.random_range(0.12..0.25);
        let hd = depth * 0.4;
        let outline = [[-half_bottom, -hd], [half_bottom, -hd], [half_top, hd * 0.4], [-half_top, hd * 0.4]];
        // Outline v is z; the hump leans back so the front stays clear of the lens.
        b.prism(&outline, 0.0, hump_h, PrismParts::all(Part::Body), |u, v, w| {
            Point3::new(u + lens_x, height + w, v - depth * 0.05)
        })?;
    }
    if kind == 2 {
        let lens_right = lens_x + front_r + 0.02;
        let grip_w = (top_inner - lens_right).min(0.2);
        if grip_w > 0.06 {
            let grip = rounded_rect(grip_w / 2.0, height * 0.42, grip_w * 0.3, 3);
            let grip_d = depth * rng.random_range(0.25..0.45);
            b.prism(&grip, depth / 2.0, depth / 2.0 + grip_d, PrismParts::all(Part::Body), |u, v, w| {
                Point3::new(u + top_inner - grip_w / 2.0, v + height / 2.0, w)
            })?;
        }
    }
    if kind == 0 {
        let right = lens_x - front_r - 0.04;
        let left = (right - 0.18).max(-top_inner + 0.02);
        if right - left > 0.06 {
            let flash = rounded_rect((right - left) / 2.0, height * 0.07, 0.01, 2);
            b.prism(&flash, depth / 2.0, depth / 2.0 + 0.012, PrismParts::all(Part::Detail), |u, v, w| {
                Point3::new(u + (left + right) / 2.0, v + height * 0.82, w)
            })?;
        }
    }
    // Shutter button on the top face, right of any hump.
    let button_r = rng.random_range(0.035..0.05);
    let button = [[0.0, 0.0], [button_r, 0.0], [button_r, 0.025], [button_r * 0.8, 0.035], [0.0, 0.035]];
    let button_x = (top_inner - button_r - 0.04).min(0.32);
    b.revolve(
        &button,
        &[Part::Detail; 4],
        16,
        &Isometry3::translation(button_x, height, rng.random_range(-0.3..0.1) * depth),
    )?;
    b.build(Some(Category::Camera))
}

/// A distractor (class 0): a rounded box, a ball, a cone, a ring or a spool.
pub fn distractor<R: Rng + ?Sized>(rng: &mut R) -> Result<SynthMesh, SynthError> {
    let mut b = MeshBuilder::new();
    match rng.random_range(0..5) {
        0 => {
            let (hx, hz, h) = (rng.random_range(0.2..0.5), rng.random_range(0.2..0.5), rng.random_range(0.2..1.0));
            let outline = rounded_rect(hx, hz, rng.random_range(0.0..0.08), 3);
            b.prism(&outline, 0.0, h, PrismParts::all(Part::Body), |u, v, w| Point3::new(u, w, v))?;
        }
        1 => {
            let steps = 16;
            let mut profile: Vec<[f64; 2]> = (0..=steps)
                .map(|i| {
                    let a = std::f64::consts::PI * i as f64 / steps as f64;
                    [a.sin(), 1.0 - a.cos()]
                })
                .collect();
            profile[0][0] = 0.0;
            profile[steps][0] = 0.0;
            b.revolve(&profile, &vec![Part::Body; steps], 32, &Isometry3::identity())?;
        }
        2 => {
            let (r, h, top) = (rng.random_range(0.3..0.6), rng.random_range(0.5..1.2), rng.random_range(0.0..0.5));
            let mut profile = vec![[0.0, 0.0], [r, 0.0]];
            if top > 0.05 {
                profile.push([r * top, h]);
            }
            profile.push([0.0, h]);
            let n = profile.len() - 1;
            b.revolve(&profile, &vec![Part::Body; n], 32, &Isometry3::identity())?;
        }
        3 => {
            let (r, t) = (rng.random_range(0.5..1.0), rng.random_range(0.1..0.3));
            let ring: Vec<[f64; 2]> = (0..12)
                .map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / 12.0;
                    [r + t * a.cos(), t + t * a.sin()]
                })
                .collect();
            b.revolve(&ring, &[Part::Body; 12], 32, &Isometry3::identity())?;
        }
        _ => {
            let (r, h, waist) = (rng.random_range(0.3..0.5), rng.random_range(0.4..1.0), rng.random_range(0.5..0.8));
            let profile = [
                [0.0, 0.0],
                [r, 0.0],
                [r, h * 0.15],
                [r * waist, h * 0.2],
                [r * waist, h * 0.8],
                [r, h * 0.85],
                [r, h],
                [0.0, h],
            ];
            b.revolve(
                &profile,
                &[Part::Accent, Part::Accent, Part::Accent, Part::Body, Part::Accent, Part::Accent, Part::Accent],
                32,
                &Isometry3::identity(),
            )?;
        }
    }
    b.build(None)
}

/// A shape of `category` (`None`: a distractor).
pub fn shape<R: Rng + ?Sized>(category: Option<Category>, rng: &mut R) -> Result<SynthMesh, SynthError> {
    match category {
        Some(Category::Bottle) => super::vessels::bottle(rng),
        Some(Category::Bowl) => super::vessels::bowl(rng),
        Some(Category::Camera) => camera(rng),
        Some(Category::Can) => super::vessels::can(rng),
        Some(Category::Laptop) => laptop(rng),
        Some(Category::Mug) => super::vessels::mug(rng),
        None => distractor(rng),
    }
}

/// A laptop's lid opening (degrees from closed) from its display's area-weighted normal, and
/// that normal's x component (0 for a lid hinged along x). Closed, the display faces down (−y);
/// opened by θ it faces (0, −cos θ, sin θ).
#[cfg(test)]
pub(crate) fn lid_opening_deg(m: &SynthMesh) -> (f64, f64) {
    let screen_normal: Vector3<f64> = m
        .parts
        .iter()
        .enumerate()
        .filter(|(_, p)| **p == Part::Screen)
        .map(|(t, _)| {
            let [a, b, c] = m.mesh.triangle_points(t);
            (b - a).cross(&(c - a))
        })
        .sum::<Vector3<f64>>()
        .normalize();
    (screen_normal.z.atan2(-screen_normal.y).to_degrees(), screen_normal.x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::builder::check_watertight;
    use rand::SeedableRng;

    #[test]
    fn devices_and_distractors_are_closed_and_normalised() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..30 {
            for m in [laptop(&mut rng), camera(&mut rng), distractor(&mut rng)] {
                let m = m.unwrap();
                check_watertight(&m.mesh).unwrap();
                assert!(m.mesh.signed_volume() > 0.0);
                assert!((m.extents.norm() - 1.0).abs() < 1e-12);
                assert!(m.mesh.triangles().len() < 5000);
            }
        }
    }

    #[test]
    fn laptop_lid_is_open_between_70_and_130_degrees() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20 {
            let m = laptop(&mut rng).unwrap();
            let (open, across) = lid_opening_deg(&m);
            assert!((70.0..=130.0).contains(&open), "{open}");
            assert!(across.abs() < 1e-9);
        }
    }
}
