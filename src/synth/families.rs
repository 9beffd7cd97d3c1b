//! Synth v2 category shapes, "shapes as people photograph them": several *families* per
//! category, each modelled on a kind of product (an espresso cup on its saucer, a ridged PET
//! water bottle, a DSLR with a zoom lens, a thin ultrabook), built in metres at a size drawn
//! from the family's real range, then normalised into the NOCS frame (docs/architecture.md §3: y up, mug
//! handle along +x, camera lens along +z, centred on the tight box, unit box diagonal).
//!
//! Build frames: y up, the base on `y = 0`, metres. Revolved families (bottles, bowls, cans, the
//! cups' bodies) turn about the y axis with [`SEGMENTS`] steps, so they are symmetric about y;
//! mugs add a handle swept in the `z = 0` plane on the +x side; cameras look along +z with the
//! display on the back (−z); laptops put the user at +z and the hinge at the back (−z).
//! Parts follow [`Part`]: `Label` for bottle and can labels and for a mug's printed band,
//! `Screen` for laptop and camera displays, `Handle` for mug handles, `Inner` for the insides of
//! open containers. Texture coordinates keep the builder's convention — revolved parts get
//! u = angle / 2π and v = height, here in metres (so a label band's v range over its
//! circumference 2πr gives its true aspect), extrusion caps the unit square of their outline
//! (a display's or keyboard's uv spans exactly the panel).
//!
//! # Sizes
//!
//! Every family draws its size from a range of one measure of the tight box (see [`Measure`]);
//! the other dimensions follow from the family's proportions. The ranges are *typical retail
//! dimensions* of the products named — standard can and bottle formats, manufacturers'
//! published specifications of common models — gathered from memory of such spec sheets, not
//! measured here; they agree with the v1 per-category ranges (REAL275-like sizes, see
//! `scene.rs::metric_scale`) where the families overlap.
//!
//! | family | measure | range (mm) | typical products |
//! |---|---|---|---|
//! | `wine_bottle` | height | 285–325 | 750 ml Bordeaux ≈ 300 × 75 mm, Burgundy ≈ 295 × 80 mm |
//! | `water_bottle` | height | 180–335 | PET 500 ml ≈ 205–230 × 65 mm, 1.5 l ≈ 310–335 × 90 mm; 28 mm screw cap |
//! | `beer_bottle` | height | 180–255 | 330 ml long-neck ≈ 235–250 × 60 mm, stubby/steinie ≈ 185–200 × 64 mm; 26 mm crown |
//! | `sauce_bottle` | height | 120–210 | ketchup, soy and hot-sauce bottles, 48–74 mm wide, flip caps |
//! | `soup_bowl` | rim diameter | 150–200 | soup / pasta bowls |
//! | `cereal_bowl` | rim diameter | 130–165 | cereal bowls, deeper (height 0.40–0.50 of the rim) |
//! | `salad_bowl` | rim diameter | 200–280 | serving / salad bowls, wide and shallow |
//! | `dip_bowl` | rim diameter | 70–110 | dip and sauce bowls, ramekins |
//! | `rice_bowl` | rim diameter | 105–130 | rice bowls on a tall foot ring |
//! | `dslr` | body width | 125–150 | Canon EOS 90D 141 × 105 × 77 mm, Nikon D3500 124 × 97 × 70 mm; zoom lens 70–160 mm long |
//! | `mirrorless` | body width | 110–135 | Sony α6400 120 × 67 × 60 mm, Fujifilm X-T30 118 × 83 × 47 mm |
//! | `compact_camera` | body width | 95–115 | Sony RX100 102 × 58 × 41 mm, Canon G7 X 105 × 61 × 41 mm |
//! | `instant_camera` | body width | 100–155 | Instax Mini 12 104 × 122 × 67 mm, Polaroid Now 150 × 112 × 94 mm |
//! | `soda_can` | height | 112–123 | 330 ml 115 × 66 mm, 355 ml (US) 122 × 66 mm |
//! | `slim_can` | height | 130–160 | 250 ml slim 134 × 53 mm, 330/355 ml sleek 146–157 × 58 mm |
//! | `tall_can` | height | 145–170 | 440 ml and 500 ml cans, 66 mm wide |
//! | `food_tin` | height | 55–120 | food tins 65–104 mm wide (400 g ≈ 73 × 110 mm) |
//! | `ultrabook` | width | 295–325 | 13–14" thin laptops (MacBook Air 13" 304 × 215 × 11 mm, Dell XPS 13 296 × 199 × 15 mm) |
//! | `mainstream_laptop` | width | 340–380 | 15.6" laptops ≈ 360 × 240 × 20 mm |
//! | `gaming_laptop` | width | 355–400 | 15–17" gaming laptops, 22–32 mm thick |
//! | `compact_laptop` | width | 255–300 | 11–12" laptops and 3:2 notebooks |
//! | `espresso_cup` | height | 50–68 | 60–90 ml demitasse cups, rim 55–75 mm; on a 100–170 mm saucer most of the time |
//! | `straight_mug` | height | 80–115 | 300–450 ml cylindrical mugs (11 oz ≈ 95 × 80 mm) |
//! | `tapered_mug` | height | 85–120 | conical mugs, wider (or narrower) at the rim |
//! | `bulged_mug` | height | 80–110 | barrel / belly mugs |
//! | `travel_mug` | height | 150–200 | 350–470 ml insulated travel mugs with lid and handle, 75–90 mm wide |
//! | `cappuccino_cup` | height | 60–82 | 150–250 ml cappuccino / latte cups, rim 88–112 mm; on a saucer often |
//!
//! Laptops open 40–150° (the lid's angle from closed) and take a 16:9, 16:10 or 3:2 depth/width
//! ratio. Every mesh stays under 6000 triangles.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use std::f64::consts::{FRAC_PI_2, PI};

use super::SynthError;
use super::builder::{MeshBuilder, Part, PrismParts, SynthMesh, rounded_rect};
use super::clutter::{ClutterShape, saucer};
use super::lathe::{HandleSpec, Lathe, Vessel, add_handle, lerp, radius_at, smoothstep};
use crate::dataset::Category;

/// Angular steps of every revolved v2 body (a multiple of 4, so the polygon is symmetric under
/// quarter turns and its tight box is centred on the axis).
pub(crate) const SEGMENTS: usize = 48;
/// One millimetre, in the metre build frames.
pub(crate) const MM: f64 = 1e-3;

/// A v2 category object: its mesh in the NOCS frame, the family it was drawn from, its metric size,
/// and for an espresso cup the saucer it stands on.
#[derive(Debug, Clone)]
pub struct FamilyShape {
    /// Category `Some(c)`, normalised by [`MeshBuilder::build`] (unit tight-box diagonal).
    pub mesh: SynthMesh,
    /// One of [`FAMILIES`], e.g. `"espresso_cup"`.
    pub family: &'static str,
    /// Metric tight-box diagonal (metres), drawn within the family's real size range.
    pub diagonal_m: f64,
    /// Some for cups that come with a saucer (a distractor the scene stacks the cup on).
    pub saucer: Option<ClutterShape>,
}

/// Every family name per category (for galleries, tests and the provenance file).
pub const FAMILIES: [(Category, &[&str]); 6] = [
    (Category::Bottle, &["wine_bottle", "water_bottle", "beer_bottle", "sauce_bottle"]),
    (Category::Bowl, &["soup_bowl", "cereal_bowl", "salad_bowl", "dip_bowl", "rice_bowl"]),
    (Category::Camera, &["dslr", "mirrorless", "compact_camera", "instant_camera"]),
    (Category::Can, &["soda_can", "slim_can", "tall_can", "food_tin"]),
    (Category::Laptop, &["ultrabook", "mainstream_laptop", "gaming_laptop", "compact_laptop"]),
    (Category::Mug, &["espresso_cup", "straight_mug", "tapered_mug", "bulged_mug", "travel_mug", "cappuccino_cup"]),
];

/// Which dimension of the metric tight box a size range bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// Along y (standing height).
    Height,
    /// Along x (a laptop's or camera's width).
    Width,
    /// The larger of x and z (a bowl's rim, a fruit).
    Diameter,
    /// The largest extent (a spoon, a book, a cable).
    Length,
}

impl Measure {
    /// The measure of tight-box `extents` (any unit).
    pub fn of(self, extents: &Vector3<f64>) -> f64 {
        match self {
            Measure::Height => extents.y,
            Measure::Width => extents.x,
            Measure::Diameter => extents.x.max(extents.z),
            Measure::Length => extents.x.max(extents.y).max(extents.z),
        }
    }
}

/// The real size range of a family or a clutter kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizeRange {
    pub name: &'static str,
    pub measure: Measure,
    pub min_m: f64,
    pub max_m: f64,
}

impl SizeRange {
    pub(crate) const fn mm(name: &'static str, measure: Measure, min_mm: f64, max_mm: f64) -> Self {
        Self { name, measure, min_m: min_mm / 1000.0, max_m: max_mm / 1000.0 }
    }

    pub(crate) fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        rng.random_range(self.min_m..=self.max_m)
    }

    /// Whether a shape of unit-diagonal `extents` and metric diagonal `diagonal_m` is in range
    /// (to a part in 10⁹).
    pub fn contains(&self, diagonal_m: f64, extents: &Vector3<f64>) -> bool {
        let v = diagonal_m * self.measure.of(extents);
        v >= self.min_m * (1.0 - 1e-9) && v <= self.max_m * (1.0 + 1e-9)
    }
}

const WINE_BOTTLE: SizeRange = SizeRange::mm("wine_bottle", Measure::Height, 285.0, 325.0);
const WATER_BOTTLE: SizeRange = SizeRange::mm("water_bottle", Measure::Height, 180.0, 335.0);
const BEER_BOTTLE: SizeRange = SizeRange::mm("beer_bottle", Measure::Height, 180.0, 255.0);
const SAUCE_BOTTLE: SizeRange = SizeRange::mm("sauce_bottle", Measure::Height, 120.0, 210.0);
const SOUP_BOWL: SizeRange = SizeRange::mm("soup_bowl", Measure::Diameter, 150.0, 200.0);
const CEREAL_BOWL: SizeRange = SizeRange::mm("cereal_bowl", Measure::Diameter, 130.0, 165.0);
const SALAD_BOWL: SizeRange = SizeRange::mm("salad_bowl", Measure::Diameter, 200.0, 280.0);
const DIP_BOWL: SizeRange = SizeRange::mm("dip_bowl", Measure::Diameter, 70.0, 110.0);
const RICE_BOWL: SizeRange = SizeRange::mm("rice_bowl", Measure::Diameter, 105.0, 130.0);
const DSLR: SizeRange = SizeRange::mm("dslr", Measure::Width, 125.0, 150.0);
const MIRRORLESS: SizeRange = SizeRange::mm("mirrorless", Measure::Width, 110.0, 135.0);
const COMPACT_CAMERA: SizeRange = SizeRange::mm("compact_camera", Measure::Width, 95.0, 115.0);
const INSTANT_CAMERA: SizeRange = SizeRange::mm("instant_camera", Measure::Width, 100.0, 155.0);
const SODA_CAN: SizeRange = SizeRange::mm("soda_can", Measure::Height, 112.0, 123.0);
const SLIM_CAN: SizeRange = SizeRange::mm("slim_can", Measure::Height, 130.0, 160.0);
const TALL_CAN: SizeRange = SizeRange::mm("tall_can", Measure::Height, 145.0, 170.0);
const FOOD_TIN: SizeRange = SizeRange::mm("food_tin", Measure::Height, 55.0, 120.0);
const ULTRABOOK: SizeRange = SizeRange::mm("ultrabook", Measure::Width, 295.0, 325.0);
const MAINSTREAM_LAPTOP: SizeRange = SizeRange::mm("mainstream_laptop", Measure::Width, 340.0, 380.0);
const GAMING_LAPTOP: SizeRange = SizeRange::mm("gaming_laptop", Measure::Width, 355.0, 400.0);
const COMPACT_LAPTOP: SizeRange = SizeRange::mm("compact_laptop", Measure::Width, 255.0, 300.0);
const ESPRESSO_CUP: SizeRange = SizeRange::mm("espresso_cup", Measure::Height, 50.0, 68.0);
const STRAIGHT_MUG: SizeRange = SizeRange::mm("straight_mug", Measure::Height, 80.0, 115.0);
const TAPERED_MUG: SizeRange = SizeRange::mm("tapered_mug", Measure::Height, 85.0, 120.0);
const BULGED_MUG: SizeRange = SizeRange::mm("bulged_mug", Measure::Height, 80.0, 110.0);
const TRAVEL_MUG: SizeRange = SizeRange::mm("travel_mug", Measure::Height, 150.0, 200.0);
const CAPPUCCINO_CUP: SizeRange = SizeRange::mm("cappuccino_cup", Measure::Height, 60.0, 82.0);

/// The size range of every family, in the order of [`FAMILIES`].
pub const FAMILY_SIZES: &[SizeRange] = &[
    WINE_BOTTLE,
    WATER_BOTTLE,
    BEER_BOTTLE,
    SAUCE_BOTTLE,
    SOUP_BOWL,
    CEREAL_BOWL,
    SALAD_BOWL,
    DIP_BOWL,
    RICE_BOWL,
    DSLR,
    MIRRORLESS,
    COMPACT_CAMERA,
    INSTANT_CAMERA,
    SODA_CAN,
    SLIM_CAN,
    TALL_CAN,
    FOOD_TIN,
    ULTRABOOK,
    MAINSTREAM_LAPTOP,
    GAMING_LAPTOP,
    COMPACT_LAPTOP,
    ESPRESSO_CUP,
    STRAIGHT_MUG,
    TAPERED_MUG,
    BULGED_MUG,
    TRAVEL_MUG,
    CAPPUCCINO_CUP,
];

/// The size range of `family` (`None` for an unknown name).
pub fn family_size(family: &str) -> Option<&'static SizeRange> {
    FAMILY_SIZES.iter().find(|s| s.name == family)
}

/// A random family of `category` (uniformly), drawn at a random size of its range.
pub fn category_shape<R: Rng + ?Sized>(category: Category, rng: &mut R) -> Result<FamilyShape, SynthError> {
    let names = FAMILIES
        .iter()
        .find(|(c, _)| *c == category)
        .map(|(_, names)| *names)
        .ok_or_else(|| SynthError::InvalidConfig(format!("no shape families for {category:?}")))?;
    family_shape(names[rng.random_range(0..names.len())], rng)
}

/// A shape of the named family (one of [`FAMILIES`]).
pub fn family_shape<R: Rng + ?Sized>(family: &str, rng: &mut R) -> Result<FamilyShape, SynthError> {
    match family {
        "wine_bottle" => wine_bottle(rng),
        "water_bottle" => water_bottle(rng),
        "beer_bottle" => beer_bottle(rng),
        "sauce_bottle" => sauce_bottle(rng),
        "soup_bowl" => bowl(&SOUP_BOWL, (0.30, 0.40), (1.6, 2.6), (4.0, 6.0), 0.7, 0.5, (4.0, 8.0), rng),
        "cereal_bowl" => bowl(&CEREAL_BOWL, (0.40, 0.50), (1.6, 2.4), (4.0, 6.0), 0.5, 0.2, (4.0, 7.0), rng),
        "salad_bowl" => bowl(&SALAD_BOWL, (0.28, 0.38), (2.0, 3.2), (5.0, 8.0), 0.4, 0.3, (5.0, 9.0), rng),
        "dip_bowl" => bowl(&DIP_BOWL, (0.33, 0.48), (1.5, 2.5), (3.5, 5.0), 0.3, 0.2, (3.0, 5.0), rng),
        "rice_bowl" => bowl(&RICE_BOWL, (0.48, 0.56), (1.8, 2.6), (3.5, 5.0), 1.0, 0.3, (6.0, 10.0), rng),
        "dslr" => dslr(rng),
        "mirrorless" => mirrorless(rng),
        "compact_camera" => compact_camera(rng),
        "instant_camera" => instant_camera(rng),
        "soda_can" => beverage_can(&SODA_CAN, (0.0325, 0.0335), rng),
        "slim_can" => beverage_can(&SLIM_CAN, (0.026, 0.0295), rng),
        "tall_can" => beverage_can(&TALL_CAN, (0.0325, 0.0335), rng),
        "food_tin" => food_tin(rng),
        "ultrabook" => laptop(&ULTRABOOK, (9.0, 14.0), (4.0, 6.0), (4.0, 8.0), (4.0, 8.0), rng),
        "mainstream_laptop" => laptop(&MAINSTREAM_LAPTOP, (17.0, 23.0), (6.0, 9.0), (3.0, 7.0), (6.0, 14.0), rng),
        "gaming_laptop" => laptop(&GAMING_LAPTOP, (22.0, 32.0), (8.0, 12.0), (2.0, 5.0), (7.0, 14.0), rng),
        "compact_laptop" => laptop(&COMPACT_LAPTOP, (14.0, 20.0), (6.0, 9.0), (4.0, 9.0), (7.0, 15.0), rng),
        "espresso_cup" => espresso_cup(rng),
        "straight_mug" => straight_mug(rng),
        "tapered_mug" => tapered_mug(rng),
        "bulged_mug" => bulged_mug(rng),
        "travel_mug" => travel_mug(rng),
        "cappuccino_cup" => cappuccino_cup(rng),
        other => Err(SynthError::InvalidConfig(format!("unknown shape family {other:?}"))),
    }
}

fn finish(
    b: MeshBuilder,
    category: Category,
    family: &'static str,
    saucer: Option<ClutterShape>,
) -> Result<FamilyShape, SynthError> {
    let diagonal_m = b.diagonal();
    Ok(FamilyShape { mesh: b.build(Some(category))?, family, diagonal_m, saucer })
}

// ---------------------------------------------------------------------------------------------
// Bottles.

/// The label band `(lo, hi)` clipped below `top`.
fn label_band(lo: f64, hi: f64, top: f64) -> (f64, f64) {
    (lo, hi.min(top).max(lo + 5.0 * MM))
}

fn wine_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn water_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn beer_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn sauce_bottle<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

// ---------------------------------------------------------------------------------------------
// Cans.

/// A drawn-aluminium beverage can: domed bottom on a stand ring, printed body and neck, a rim
/// and a recessed lid.
fn beverage_can<R: Rng + ?Sized>(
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
fn food_tin<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

// ---------------------------------------------------------------------------------------------
// Bowls.

/// A bowl of rim diameter from `size`, height `depth` × diameter, wall curve exponent `k`
/// (larger: flatter bottom, steeper sides), wall `thickness_mm`, a foot ring with chance
/// `p_foot` (`foot_mm` tall), a flared lip with chance `p_flare`; sometimes a printed band.
#[allow(clippy::too_many_arguments)]
fn bowl<R: Rng + ?Sized>(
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

// ---------------------------------------------------------------------------------------------
// Mugs and cups.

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

fn espresso_cup<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    saucer_cup(&ESPRESSO_RANGES, rng)
}

fn cappuccino_cup<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
    saucer_cup(&CAPPUCCINO_RANGES, rng)
}

fn straight_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn tapered_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn bulged_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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
fn travel_mug<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

// ---------------------------------------------------------------------------------------------
// Cameras.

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

fn dslr<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn mirrorless<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

fn compact_camera<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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
fn instant_camera<R: Rng + ?Sized>(rng: &mut R) -> Result<FamilyShape, SynthError> {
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

// ---------------------------------------------------------------------------------------------
// Laptops.

/// A laptop of width from `size`: base `base_mm` thick with a keyboard panel and a touchpad on
/// its deck, a lid `lid_mm` thick with a display panel inside its bezel, opened 40–150° about
/// the base's back top edge; corner radius `corner_mm`, side bezel `bezel_mm`.
fn laptop<R: Rng + ?Sized>(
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::TriMesh;
    use crate::geometry::voxel::{VoxelGrid, voxelize};
    use crate::synth::builder::{check_watertight, signed_volume};
    use rand::SeedableRng;

    fn rng(seed: u64) -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(seed)
    }

    /// The checks every v2 mesh passes (category or clutter).
    pub(crate) fn check_mesh(m: &SynthMesh, what: &str) {
        check_watertight(&m.mesh).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(signed_volume(&m.mesh) > 0.0, "{what}");
        assert!((m.extents.norm() - 1.0).abs() < 1e-12, "{what}: {}", m.extents);
        let n = m.mesh.triangles().len();
        assert_eq!(m.parts.len(), n, "{what}");
        assert_eq!(m.corner_uv.len(), n, "{what}");
        assert!(n < 6000, "{what}: {n} triangles");
        assert!(m.corner_uv.iter().flatten().flatten().all(|c| c.is_finite()), "{what}");
        // Centred on the tight box.
        let (lo, hi) = m.mesh.bounding_box().unwrap();
        assert!((lo.coords + hi.coords).norm() < 1e-12, "{what}");
    }

    /// The closed parts of a mesh (its connected components: parts share no vertices).
    pub(crate) fn components(mesh: &TriMesh) -> Vec<TriMesh> {
        let n = mesh.positions().len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn root(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for t in mesh.triangles() {
            let a = root(&mut parent, t[0] as usize);
            for &v in &t[1..] {
                let r = root(&mut parent, v as usize);
                parent[r] = a;
            }
        }
        let mut groups: std::collections::BTreeMap<usize, Vec<[u32; 3]>> = Default::default();
        for t in mesh.triangles() {
            let r = root(&mut parent, t[0] as usize);
            groups.entry(r).or_default().push(*t);
        }
        groups.into_values().map(|tris| TriMesh::new(mesh.positions().to_vec(), tris).unwrap()).collect()
    }

    /// Volume (as a fraction of the union's) where two or more closed parts overlap, sampled at
    /// the voxel centres of a 128³ grid over the unit cube: Σ parts − union counts every centre
    /// inside k parts k − 1 times.
    pub(crate) fn overlap_fraction(m: &SynthMesh) -> (f64, usize) {
        let res = 128;
        let union = voxelize(&m.mesh, VoxelGrid::unit_cube(res).unwrap()).unwrap().count();
        let sum: usize =
            components(&m.mesh).iter().map(|c| voxelize(c, VoxelGrid::unit_cube(res).unwrap()).unwrap().count()).sum();
        let extra = sum.saturating_sub(union);
        (extra as f64 / union.max(1) as f64, extra)
    }

    fn all_families() -> impl Iterator<Item = (Category, &'static str)> {
        FAMILIES.iter().flat_map(|(c, names)| names.iter().map(move |n| (*c, *n)))
    }

    #[test]
    fn every_family_is_closed_normalised_small_and_in_its_size_range() {
        let mut r = rng(1);
        for (category, family) in all_families() {
            let size = family_size(family).unwrap();
            for _ in 0..12 {
                let s = family_shape(family, &mut r).unwrap();
                assert_eq!(s.family, family);
                assert_eq!(s.mesh.category, Some(category));
                check_mesh(&s.mesh, family);
                assert!(
                    size.contains(s.diagonal_m, &s.mesh.extents),
                    "{family}: {} m outside {}..{}",
                    s.diagonal_m * size.measure.of(&s.mesh.extents),
                    size.min_m,
                    size.max_m
                );
                if let Some(saucer) = &s.saucer {
                    check_mesh(&saucer.mesh, "saucer");
                    assert_eq!(saucer.kind, "saucer");
                    assert!(saucer.mesh.category.is_none());
                }
            }
        }
    }

    #[test]
    fn family_tables_agree_and_every_family_is_drawn() {
        let names: Vec<&str> = all_families().map(|(_, n)| n).collect();
        assert_eq!(names, FAMILY_SIZES.iter().map(|s| s.name).collect::<Vec<_>>());
        let mut r = rng(2);
        for (category, families) in FAMILIES {
            let mut seen = std::collections::HashSet::new();
            for _ in 0..20 * families.len() {
                seen.insert(category_shape(category, &mut r).unwrap().family);
            }
            assert_eq!(seen.len(), families.len(), "{category:?}: {seen:?}");
        }
    }

    #[test]
    fn shapes_are_deterministic_for_a_seed() {
        for (category, _) in FAMILIES {
            let (a, b) =
                (category_shape(category, &mut rng(9)).unwrap(), category_shape(category, &mut rng(9)).unwrap());
            assert_eq!(a.family, b.family);
            assert_eq!(a.diagonal_m.to_bits(), b.diagonal_m.to_bits());
            assert_eq!(a.mesh.mesh.positions(), b.mesh.mesh.positions());
            assert_eq!(a.mesh.mesh.triangles(), b.mesh.mesh.triangles());
            assert_eq!(a.mesh.parts, b.mesh.parts);
        }
    }

    #[test]
    fn bottles_bowls_and_cans_are_symmetric_about_y() {
        let mut r = rng(3);
        for (category, family) in all_families() {
            if !matches!(category, Category::Bottle | Category::Bowl | Category::Can) {
                continue;
            }
            for _ in 0..3 {
                let s = family_shape(family, &mut r).unwrap();
                let mut pts: Vec<Point3<f64>> = s.mesh.mesh.positions().to_vec();
                pts.sort_by(|a, b| a.y.total_cmp(&b.y));
                // A quarter turn about y maps the vertex set onto itself.
                for p in &pts {
                    let q = Point3::new(p.z, p.y, -p.x);
                    let from = pts.partition_point(|o| o.y < q.y - 1e-9);
                    let found = pts[from..].iter().take_while(|o| o.y <= q.y + 1e-9).any(|o| (o - q).norm() < 1e-9);
                    assert!(found, "{family}: {p} has no quarter-turn image");
                }
            }
        }
    }

    #[test]
    fn mug_handles_reach_plus_x() {
        let mut r = rng(4);
        for family in FAMILIES[5].1 {
            for _ in 0..8 {
                let s = family_shape(family, &mut r).unwrap();
                let m = &s.mesh;
                let handle_x = m
                    .mesh
                    .triangles()
                    .iter()
                    .zip(&m.parts)
                    .filter(|(_, p)| **p == Part::Handle)
                    .flat_map(|(t, _)| t.iter().map(|&i| m.mesh.positions()[i as usize].x))
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!((handle_x - m.extents.x / 2.0).abs() < 1e-9, "{family}: {handle_x} vs {}", m.extents.x / 2.0);
                // Nothing else reaches as far: the body's widest point is well inside.
                let body_x = m
                    .mesh
                    .triangles()
                    .iter()
                    .zip(&m.parts)
                    .filter(|(_, p)| **p != Part::Handle)
                    .flat_map(|(t, _)| t.iter().map(|&i| m.mesh.positions()[i as usize].x))
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!(body_x < handle_x - 0.003 / s.diagonal_m, "{family}");
            }
        }
    }

    #[test]
    fn laptop_lids_open_between_40_and_150_degrees() {
        let mut r = rng(5);
        let mut range = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..40 {
            let s = category_shape(Category::Laptop, &mut r).unwrap();
            let (open, across) = crate::synth::devices::lid_opening_deg(&s.mesh);
            assert!((40.0..=150.0).contains(&open), "{}: {open}", s.family);
            assert!(across.abs() < 1e-9);
            range = (range.0.min(open), range.1.max(open));
        }
        assert!(range.0 < 70.0 && range.1 > 120.0, "{range:?}");
    }

    #[test]
    fn camera_lenses_face_plus_z_and_displays_minus_z() {
        let mut r = rng(6);
        for family in FAMILIES[2].1 {
            for _ in 0..6 {
                let s = family_shape(family, &mut r).unwrap();
                let m = &s.mesh;
                let mean_z = |part: Part| {
                    let zs: Vec<f64> = m
                        .parts
                        .iter()
                        .enumerate()
                        .filter(|(_, p)| **p == part)
                        .map(|(t, _)| m.mesh.triangle_points(t)[0].z)
                        .collect();
                    (!zs.is_empty()).then(|| zs.iter().sum::<f64>() / zs.len() as f64)
                };
                // In front of the body (+z): the lens; behind it: the display.
                let body = mean_z(Part::Body).unwrap();
                assert!(mean_z(Part::Lens).unwrap() > body, "{family}");
                assert!(mean_z(Part::Glass).unwrap() > mean_z(Part::Lens).unwrap(), "{family}");
                match mean_z(Part::Screen) {
                    Some(z) => assert!(z < body, "{family}"),
                    None => assert_eq!(*family, "instant_camera"),
                }
                // Standing on its base: the lens stays above the table.
                let lens_low = m
                    .parts
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| matches!(p, Part::Lens | Part::Glass))
                    .flat_map(|(t, _)| m.mesh.triangle_points(t).map(|p| p.y))
                    .fold(f64::INFINITY, f64::min);
                assert!(lens_low > -m.extents.y / 2.0 + 0.0004 / s.diagonal_m, "{family}");
            }
        }
    }

    #[test]
    fn espresso_cups_mostly_come_on_a_saucer_that_holds_them() {
        let mut r = rng(7);
        let mut with = 0;
        for _ in 0..30 {
            let s = family_shape("espresso_cup", &mut r).unwrap();
            let Some(saucer) = &s.saucer else { continue };
            with += 1;
            // The saucer is wider than the cup, and flat (at its top within the cup's base) out to
            // beyond the cup's base radius.
            let cup_d = s.diagonal_m * s.mesh.extents.z;
            let saucer_d = saucer.diagonal_m * saucer.mesh.extents.x;
            assert!(saucer_d > cup_d, "{saucer_d} vs {cup_d}");
            let m = &s.mesh;
            let bottom = -m.extents.y / 2.0;
            let base_r = m
                .mesh
                .positions()
                .iter()
                .filter(|p| p.y < bottom + 0.05 * m.extents.y)
                .map(|p| p.x.hypot(p.z))
                .fold(0.0, f64::max)
                * s.diagonal_m;
            let sm = &saucer.mesh;
            let inside: Vec<f64> = sm
                .mesh
                .positions()
                .iter()
                .filter(|p| p.x.hypot(p.z) * saucer.diagonal_m <= base_r + 1e-3)
                .map(|p| p.y)
                .collect();
            let top = inside.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let centre_top = sm
                .mesh
                .positions()
                .iter()
                .filter(|p| p.x.hypot(p.z) < 1e-9)
                .map(|p| p.y)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!((top - centre_top).abs() < 1e-12, "the saucer rises under the cup");
        }
        assert!(with >= 18, "{with} of 30 with a saucer");
    }

    #[test]
    fn family_parts_barely_interpenetrate() {
        let mut r = rng(8);
        for (_, family) in all_families() {
            for _ in 0..2 {
                let s = family_shape(family, &mut r).unwrap();
                let (fraction, voxels) = overlap_fraction(&s.mesh);
                assert!(fraction < 0.02 || voxels < 8, "{family}: {fraction} ({voxels} voxels)");
            }
        }
    }

    #[test]
    fn lathe_profiles_that_cross_themselves_are_rejected() {
        let mut ok = Lathe::new(0.0, 0.0);
        ok.to(1.0, 0.0, Part::Body).to(1.0, 1.0, Part::Body).to(0.5, 1.0, Part::Body).to(0.5, 0.5, Part::Inner).to(
            0.0,
            0.5,
            Part::Inner,
        );
        ok.check_simple().unwrap();
        // The inside dips below the underside.
        let mut crossing = Lathe::new(0.0, 0.2);
        crossing
            .to(1.0, 0.0, Part::Body)
            .to(1.0, 1.0, Part::Body)
            .to(0.5, 1.0, Part::Body)
            .to(0.5, -0.5, Part::Inner)
            .to(0.0, -0.5, Part::Inner);
        assert!(crossing.check_simple().is_err());
        let mut folded = Lathe::new(0.0, 0.0);
        folded.to(1.0, 0.0, Part::Body).to(1.0, 1.0, Part::Body).to(1.0, 0.5, Part::Body).to(0.0, 0.5, Part::Body);
        assert!(folded.check_simple().is_err());
        assert!(folded.revolve(&mut MeshBuilder::new(), 8, &Isometry3::identity()).is_err());
    }

    #[test]
    fn labels_and_displays_are_where_the_renderer_expects_them() {
        let mut r = rng(10);
        for (category, family) in all_families() {
            let s = family_shape(family, &mut r).unwrap();
            let has = |part: Part| s.mesh.parts.contains(&part);
            match category {
                Category::Bottle | Category::Can => {
                    assert!(has(Part::Label) && has(Part::Accent), "{family}")
                }
                Category::Laptop => assert!(has(Part::Screen) && has(Part::Keyboard), "{family}"),
                Category::Mug => assert!(has(Part::Handle) && (has(Part::Inner) || family == "travel_mug"), "{family}"),
                Category::Bowl => assert!(has(Part::Inner), "{family}"),
                Category::Camera => assert!(has(Part::Lens) && has(Part::Glass), "{family}"),
            }
        }
    }
}
