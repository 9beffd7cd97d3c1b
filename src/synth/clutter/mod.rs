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
//! The builders live by kind of thing: [`tableware`] (plates, saucers, spoons, forks, glasses),
//! [`flat`] (books, boxes, phones, keyboards, remotes) and [`organic`] (fruit, cables, plants);
//! this module holds the size table, the draw and the tests.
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

use rand::Rng;

mod flat;
mod organic;
mod tableware;

use flat::{book, cardboard_box, keyboard, phone, remote};
use organic::{cable, fruit, plant};
pub use tableware::saucer;
use tableware::{fork, glass, plate, spoon};

use super::SynthError;
use super::builder::{MeshBuilder, SynthMesh};
use super::families::{Measure, SizeRange};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::builder::Part;
    use crate::synth::families::MM;
    use crate::synth::families::tests::{assert_parts_barely_interpenetrate, check_mesh};
    use nalgebra::{Point3, Vector3};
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
                assert_parts_barely_interpenetrate(kind, &clutter_kind(kind, &mut r).unwrap().mesh);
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
