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

mod bottles;
mod cans;
mod bowls;
mod mugs;
mod cameras;
mod laptops;

use bottles::{beer_bottle, sauce_bottle, water_bottle, wine_bottle};
use cans::{beverage_can, food_tin};
use bowls::{bowl};
use mugs::{bulged_mug, cappuccino_cup, espresso_cup, straight_mug, tapered_mug, travel_mug};
use cameras::{compact_camera, dslr, instant_camera, mirrorless};
use laptops::{laptop};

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
    /// Lower-case name (`height`, `width`, `diameter`, `length`).
    pub fn name(self) -> &'static str {
        match self {
            Measure::Height => "height",
            Measure::Width => "width",
            Measure::Diameter => "diameter",
            Measure::Length => "length",
        }
    }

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

/// The real size range of a whole category: the union of its families' ranges (every family of a
/// category bounds the same [`Measure`]: bottle, can and mug heights, bowl rim diameters, camera
/// and laptop widths). Bottles 120–335 mm, bowls 70–280, cameras 95–155, cans 55–170, laptops
/// 255–400, mugs 50–200. The name is the category's.
pub fn category_size_range(category: Category) -> SizeRange {
    let names = FAMILIES.iter().find(|(c, _)| *c == category).map(|(_, names)| *names).expect("FAMILIES lists every category");
    let ranges: Vec<&SizeRange> = names.iter().map(|n| family_size(n).expect("FAMILY_SIZES has every family")).collect();
    let (min_m, max_m) = ranges.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| (lo.min(r.min_m), hi.max(r.max_m)));
    SizeRange { name: category.name(), measure: ranges[0].measure, min_m, max_m }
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

/// Draws of one family a shape may take: a draw whose parameters make no valid solid (about 1
/// in 500 cappuccino cups: a strongly flared wall that the inner wall crosses near the floor, or
/// no wall left to sink the handle into) is drawn again from the same generator.
pub const MAX_FAMILY_DRAWS: usize = 8;

/// A shape of the named family (one of [`FAMILIES`]). A draw that makes an invalid profile is
/// redrawn (the generator goes on, so a seed still gives one shape), up to [`MAX_FAMILY_DRAWS`]
/// draws; a draw that succeeds first time is exactly what it was before redraws existed.
pub fn family_shape<R: Rng + ?Sized>(family: &str, rng: &mut R) -> Result<FamilyShape, SynthError> {
    let mut draw = 1;
    loop {
        match draw_family(family, rng) {
            Err(SynthError::InvalidProfile(_)) if draw < MAX_FAMILY_DRAWS => draw += 1,
            Err(SynthError::InvalidProfile(reason)) => {
                return Err(SynthError::InvalidProfile(format!("{family}: {MAX_FAMILY_DRAWS} draws in a row were invalid, the last: {reason}")));
            }
            result => return result,
        }
    }
}

fn draw_family<R: Rng + ?Sized>(family: &str, rng: &mut R) -> Result<FamilyShape, SynthError> {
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

/// The label band `(lo, hi)` clipped below `top`.
fn label_band(lo: f64, hi: f64, top: f64) -> (f64, f64) {
    (lo, hi.min(top).max(lo + 5.0 * MM))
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::TriMesh;
    use crate::geometry::voxel::{VoxelGrid, voxelize};
    use crate::synth::builder::check_watertight;
    use rand::SeedableRng;

    fn rng(seed: u64) -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(seed)
    }

    /// The checks every v2 mesh passes (category or clutter).
    pub(crate) fn check_mesh(m: &SynthMesh, what: &str) {
        check_watertight(&m.mesh).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(m.mesh.signed_volume() > 0.0, "{what}");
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

    /// Panics unless `m`'s closed parts overlap in under 2 % of its volume or in fewer than 8
    /// voxels ([`overlap_fraction`]); `what` names the shape in the message.
    pub(crate) fn assert_parts_barely_interpenetrate(what: &str, m: &SynthMesh) {
        let (fraction, voxels) = overlap_fraction(m);
        assert!(fraction < 0.02 || voxels < 8, "{what}: {fraction} ({voxels} voxels)");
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
    fn a_category_range_spans_its_families_on_their_common_measure() {
        let mm = |c| {
            let r = category_size_range(c);
            (r.measure, (r.min_m * 1e3).round(), (r.max_m * 1e3).round())
        };
        assert_eq!(mm(Category::Bottle), (Measure::Height, 120.0, 335.0));
        assert_eq!(mm(Category::Bowl), (Measure::Diameter, 70.0, 280.0));
        assert_eq!(mm(Category::Camera), (Measure::Width, 95.0, 155.0));
        assert_eq!(mm(Category::Can), (Measure::Height, 55.0, 170.0));
        assert_eq!(mm(Category::Laptop), (Measure::Width, 255.0, 400.0));
        assert_eq!(mm(Category::Mug), (Measure::Height, 50.0, 200.0));
        for (category, family) in all_families() {
            let (whole, one) = (category_size_range(category), family_size(family).unwrap());
            assert_eq!(whole.measure, one.measure, "{family}");
            assert!(whole.min_m <= one.min_m && one.max_m <= whole.max_m, "{family}");
        }
    }
    /// A draw that fails aborts a whole `msos synth` run (seed 14 of a 2,400-frame v2 set did,
    /// on a cappuccino cup's handle), so every family must build for many seeds. Without the
    /// redraw, seeds 11938, 12128 and 12299 of this range failed (cappuccino cups; 10 in the
    /// 5,000 seeds from 10,000).
    #[test]
    fn every_family_builds_for_many_seeds() {
        let mut failures = Vec::new();
        for (_, family) in all_families() {
            for seed in 11_900..12_300 {
                if let Err(err) = family_shape(family, &mut rng(seed)) {
                    failures.push(format!("{family} (seed {seed}): {err}"));
                }
            }
        }
        assert!(failures.is_empty(), "{} failed draws:\n{}", failures.len(), failures.join("\n"));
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
                assert_parts_barely_interpenetrate(family, &family_shape(family, &mut r).unwrap().mesh);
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
