//! v2 tabletop scenes: objects of the shape families people photograph ([`super::families`]),
//! espresso cups on saucers, clutter that is none of the six categories ([`super::clutter`]),
//! packed closely enough to occlude each other, in the v2 look ([`super::look`]); and views
//! that come closer, tilt and roll more, and cut objects at the image border.
//!
//! World frame as in v1: y up, the table top is `y = 0`, metres.

use nalgebra::{Isometry3, Point3, Similarity3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

use super::builder::SynthMesh;
use super::clutter::clutter_shape;
use super::families::category_shape;
use super::look::{LookConfig, object_look, sample_look, clutter_style};
use super::material::ObjectStyle;
use super::photos::PhotoBank;
use super::scene::{Light, Scene, SceneObject, Table, camera_looking_at, half_fov_rad, pack_footprints};
use super::texture::{TableStyle, WallStyle};
use super::SynthError;
use crate::dataset::Category;
use crate::geometry::Intrinsics;

/// Options of [`sample_scene_v2`].
#[derive(Debug, Clone, PartialEq)]
pub struct SceneConfigV2 {
    /// Category objects per scene, inclusive. Default 1..=6.
    pub objects: (usize, usize),
    /// Clutter objects (none of the six categories) per scene, inclusive. Default 0..=6.
    pub clutter: (usize, usize),
    /// Clearance between footprints, metres, drawn per scene. Default 0.003..0.03.
    pub gap_m: (f64, f64),
    /// How loosely footprints are spread (1: as packed as the placement allows), drawn per scene.
    /// Default 1.0..1.6.
    pub spread: (f64, f64),
    pub look: LookConfig,
}

impl Default for SceneConfigV2 {
    fn default() -> Self {
        Self { objects: (1, 6), clutter: (0, 6), gap_m: (0.003, 0.03), spread: (1.0, 1.6), look: LookConfig::default() }
    }
}

/// Options of [`sample_view_v2`].
#[derive(Debug, Clone, PartialEq)]
pub struct ViewConfigV2 {
    /// Camera elevation above the table plane, degrees. Default 10..80.
    pub elevation_deg: (f64, f64),
    /// Distance as a multiple of the distance that just fits the scene in view: below 1 the
    /// camera comes closer and objects are cut by the image border. Default 0.55..1.4.
    pub zoom: (f64, f64),
    /// Absolute distance limits, metres. Default 0.25..3.0.
    pub distance_m: (f64, f64),
    /// Look-at point jitter, as a fraction of the scene radius. Default 0.35.
    pub target_jitter: f64,
    /// Largest roll about the optical axis, degrees. Default 12.
    pub max_roll_deg: f64,
}

impl Default for ViewConfigV2 {
    fn default() -> Self {
        Self { elevation_deg: (10.0, 80.0), zoom: (0.55, 1.4), distance_m: (0.25, 3.0), target_jitter: 0.35, max_roll_deg: 12.0 }
    }
}

fn count<R: Rng + ?Sized>(rng: &mut R, (a, b): (usize, usize)) -> usize {
    rng.random_range(a..=b.max(a))
}

fn range<R: Rng + ?Sized>(rng: &mut R, (a, b): (f64, f64)) -> f64 {
    if b > a { rng.random_range(a..=b) } else { a }
}

/// What one footprint holds: a single object, or a cup standing on its saucer.
struct Group {
    /// (shape, metric diagonal, name, height of its base above the table).
    members: Vec<(SynthMesh, f64, &'static str, f64)>,
    footprint_m: f64,
}

fn footprint(mesh: &SynthMesh, diagonal_m: f64) -> f64 {
    diagonal_m * mesh.extents.x.hypot(mesh.extents.z) / 2.0
}

/// The height (object frame, unit diagonal) of the top of `mesh` within `radius` of its axis:
/// where a cup of that base radius rests on a saucer.
fn rest_height(mesh: &SynthMesh, radius: f64) -> f64 {
    let top = mesh
        .mesh
        .positions()
        .iter()
        .filter(|p| p.x.hypot(p.z) <= radius)
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max);
    if top.is_finite() { top } else { mesh.extents.y / 2.0 }
}

/// The radius of a mesh's base (the lowest ring of vertices), object frame.
fn base_radius(mesh: &SynthMesh) -> f64 {
    let bottom = -mesh.extents.y / 2.0;
    mesh.mesh
        .positions()
        .iter()
        .filter(|p| p.y < bottom + 0.02 * mesh.extents.y)
        .map(|p| p.x.hypot(p.z))
        .fold(0.0, f64::max)
}

/// Draws a v2 scene. `name_prefix` starts every model name (e.g. `train_00012`).
pub fn sample_scene_v2<R: Rng + ?Sized>(
    config: &SceneConfigV2,
    bank: Option<&PhotoBank>,
    name_prefix: &str,
    rng: &mut R,
) -> Result<Scene, SynthError> {
    let (o0, o1) = config.objects;
    let (c0, c1) = config.clutter;
    if o0 == 0 || o1 < o0 || c1 < c0 || o1 + 2 * c1 > 120 {
        return Err(SynthError::InvalidConfig(format!(
            "v2 scenes: {o0}..={o1} objects and {c0}..={c1} clutter (need 1 ≤ min ≤ max, and at most 120 in all)"
        )));
    }
    // Looks (colours, finishes, photos) come from their own stream, so the geometry — and with it
    // every ground-truth image — is the same with or without a photo bank.
    let mut look_rng = rand_chacha::ChaCha8Rng::from_seed(rng.random());
    let n_objects = count(rng, config.objects);
    let n_clutter = count(rng, config.clutter);
    let gap_m = range(rng, config.gap_m);
    let spread = range(rng, config.spread);

    let mut units: Vec<Group> = Vec::with_capacity(n_objects + n_clutter);
    for _ in 0..n_objects {
        let category = Category::ALL[rng.random_range(0..6)];
        let shape = category_shape(category, rng)?;
        let mut members = Vec::with_capacity(2);
        let mut footprint_m = footprint(&shape.mesh, shape.diagonal_m);
        let mut base_height = 0.0;
        if let Some(saucer) = shape.saucer {
            let saucer_radius_obj = base_radius(&shape.mesh) * shape.diagonal_m / saucer.diagonal_m;
            base_height = rest_height(&saucer.mesh, saucer_radius_obj) * saucer.diagonal_m
                + saucer.mesh.extents.y / 2.0 * saucer.diagonal_m;
            footprint_m = footprint_m.max(footprint(&saucer.mesh, saucer.diagonal_m));
            members.push((saucer.mesh, saucer.diagonal_m, saucer.kind, 0.0));
        }
        members.push((shape.mesh, shape.diagonal_m, shape.family, base_height));
        units.push(Group { members, footprint_m });
    }
    for _ in 0..n_clutter {
        let c = clutter_shape(rng)?;
        let footprint_m = footprint(&c.mesh, c.diagonal_m);
        units.push(Group { members: vec![(c.mesh, c.diagonal_m, c.kind, 0.0)], footprint_m });
    }
    let footprints: Vec<f64> = units.iter().map(|u| u.footprint_m).collect();
    let placed = pack_footprints(&footprints, gap_m, spread, rng);

    let mut objects: Vec<SceneObject> = Vec::new();
    let mut looks = Vec::new();
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for (unit, (x, z)) in units.into_iter().zip(placed) {
        let yaw_unit = rng.random_range(0.0..std::f64::consts::TAU);
        for (mesh, diagonal_m, name, base_height) in unit.members {
            let yaw = if base_height > 0.0 { rng.random_range(0.0..std::f64::consts::TAU) } else { yaw_unit };
            let half_height = diagonal_m * mesh.extents.y / 2.0;
            let world_from_object = Similarity3::from_parts(
                Translation3::new(x, base_height + half_height, z),
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw),
                diagonal_m,
            );
            lo = lo.inf(&Vector3::new(x - unit.footprint_m, 0.0, z - unit.footprint_m));
            hi = hi.sup(&Vector3::new(x + unit.footprint_m, base_height + 2.0 * half_height, z + unit.footprint_m));
            let instance_id = u8::try_from(objects.len() + 1)
                .ok()
                .filter(|&id| id != super::render::MASK_BACKGROUND)
                .ok_or_else(|| SynthError::InvalidConfig("more than 254 objects".into()))?;
            let style = match mesh.category {
                Some(category) => ObjectStyle::sample(Some(category), &mut look_rng),
                None => clutter_style(name, &mut look_rng),
            };
            looks.push(object_look(mesh.category, name, (&mesh.corner_uv, &mesh.parts), bank, &mut look_rng));
            objects.push(SceneObject {
                instance_id,
                model: format!("{name_prefix}_{instance_id:02}_{name}"),
                shape: mesh,
                world_from_object,
                style,
            });
        }
    }
    let centre = Point3::from((lo + hi) / 2.0);
    let radius_m = ((hi - lo) / 2.0).norm();
    let half_size_m = radius_m + rng.random_range(0.3..2.0);
    let slack = half_size_m - radius_m - 0.05;
    let table = Table {
        // The geometry is v1's; the look's table surface replaces the style.
        style: TableStyle::Plain { color: [0.5; 3], seed: 0 },
        half_size_m,
        centre_x_m: centre.x + rng.random_range(-slack..=slack),
        centre_z_m: centre.z + rng.random_range(-slack..=slack),
    };
    let look = sample_look(&config.look, bank, looks, &mut look_rng);
    let key = look.lighting.lights.first().map_or(Vector3::y(), |l| l.towards_light_in_world);
    Ok(Scene {
        objects,
        table,
        // Unused by the v2 renderer (the look has the backdrop and the lights); kept coherent.
        wall: WallStyle { top: [0.5; 3], bottom: [0.4; 3], stripes: None, seed: 0 },
        light: Light { towards_light_in_world: Unit::new_normalize(key), ambient: 0.3, diffuse: 0.7, tint: [1.0; 3] },
        centre_in_world: centre,
        radius_m,
        look: Some(look),
    })
}

/// The intrinsics of one v2 frame: `nominal`, or with `focal_px = Some((lo, hi))` a focal length
/// drawn log-uniformly in that range (fx = fy) and the principal point within 2 % of the nominal
/// one — phones, webcams and RGB-D sensors.
pub fn sample_intrinsics<R: Rng + ?Sized>(
    nominal: &Intrinsics,
    focal_px: Option<(f64, f64)>,
    rng: &mut R,
) -> Result<Intrinsics, SynthError> {
    let Some((lo, hi)) = focal_px else { return Ok(*nominal) };
    let size = nominal.size().ok_or_else(|| SynthError::InvalidConfig("intrinsics need an image size".into()))?;
    if !(lo > 0.0 && lo <= hi && hi.is_finite()) {
        return Err(SynthError::InvalidConfig(format!("focal length range {lo}..{hi} px")));
    }
    let f = if hi > lo { (rng.random_range(lo.ln()..=hi.ln())).exp() } else { lo };
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    let cx = nominal.cx() + rng.random_range(-0.02..=0.02) * w;
    let cy = nominal.cy() + rng.random_range(-0.02..=0.02) * h;
    Ok(Intrinsics::new(f, f, cx, cy, Some(size))?)
}

/// A v2 camera pose looking at the scene. Returns `camera_from_world` (OpenCV axes).
pub fn sample_view_v2<R: Rng + ?Sized>(
    scene: &Scene,
    intrinsics: &Intrinsics,
    config: &ViewConfigV2,
    rng: &mut R,
) -> Result<Isometry3<f64>, SynthError> {
    let (el0, el1) = config.elevation_deg;
    let (d0, d1) = config.distance_m;
    let (z0, z1) = config.zoom;
    if !(0.0 < el0 && el0 <= el1 && el1 < 90.0 && 0.0 < d0 && d0 <= d1 && 0.0 < z0 && z0 <= z1) {
        return Err(SynthError::InvalidConfig(format!(
            "v2 view elevation {el0}..{el1}°, distance {d0}..{d1} m, zoom {z0}..{z1}"
        )));
    }
    let half_fov = half_fov_rad(intrinsics)?;
    let fit = scene.radius_m / half_fov.sin();
    let distance = (fit * range(rng, config.zoom)).clamp(d0, d1);
    let elevation = range(rng, config.elevation_deg).to_radians();
    let azimuth = rng.random_range(0.0..std::f64::consts::TAU);
    let jitter = scene.radius_m * config.target_jitter;
    let mut j = || if jitter > 0.0 { rng.random_range(-jitter..=jitter) } else { 0.0 };
    let target = scene.centre_in_world + Vector3::new(j(), j() * 0.5, j());
    let eye = target
        + Vector3::new(elevation.cos() * azimuth.cos(), elevation.sin(), elevation.cos() * azimuth.sin()) * distance;
    let roll = if config.max_roll_deg > 0.0 { rng.random_range(-config.max_roll_deg..=config.max_roll_deg) } else { 0.0 };
    Ok(camera_looking_at(&eye, &target, roll.to_radians()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn v2_scenes_stand_on_the_table_stack_cups_on_saucers_and_hold_clutter() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (mut stacked, mut clutter, mut categories) = (0, 0, 0);
        for s in 0..30 {
            let scene = sample_scene_v2(&SceneConfigV2::default(), None, &format!("t_{s:05}"), &mut rng).unwrap();
            assert_eq!(scene.look.as_ref().unwrap().objects.len(), scene.objects.len());
            for (i, o) in scene.objects.iter().enumerate() {
                assert_eq!(o.instance_id as usize, i + 1);
                let min_y = o.shape.mesh.positions().iter().map(|p| (o.world_from_object * p).y).fold(f64::INFINITY, f64::min);
                assert!(min_y > -1e-9, "{}: {min_y}", o.model);
                if min_y > 1e-6 {
                    stacked += 1;
                    // A stacked object stands on the object before it (its saucer), centred on it.
                    let below = &scene.objects[i - 1];
                    assert!(below.shape.category.is_none(), "{} stands on {}", o.model, below.model);
                    let d = (o.world_from_object.isometry.translation.vector - below.world_from_object.isometry.translation.vector).xz().norm();
                    assert!(d < 1e-9);
                }
                match o.shape.category {
                    Some(_) => categories += 1,
                    None => clutter += 1,
                }
            }
        }
        assert!(stacked > 0 && clutter > 30 && categories > 60, "{stacked} {clutter} {categories}");
    }

    #[test]
    fn v2_intrinsics_and_views_vary_within_their_ranges() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let k = Intrinsics::real275();
        assert_eq!(sample_intrinsics(&k, None, &mut rng).unwrap(), k);
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for _ in 0..200 {
            let f = sample_intrinsics(&k, Some((400.0, 1600.0)), &mut rng).unwrap();
            assert!((400.0..=1600.0).contains(&f.fx()) && f.fx() == f.fy() && (f.cx() - k.cx()).abs() <= 12.8 + 1e-9);
            (lo, hi) = (lo.min(f.fx()), hi.max(f.fx()));
        }
        assert!(lo < 500.0 && hi > 1300.0);
        assert!(sample_intrinsics(&k, Some((0.0, 10.0)), &mut rng).is_err());
        let scene = sample_scene_v2(&SceneConfigV2::default(), None, "t_00000", &mut rng).unwrap();
        for _ in 0..20 {
            let camera_from_world = sample_view_v2(&scene, &k, &ViewConfigV2::default(), &mut rng).unwrap();
            let eye = camera_from_world.inverse() * Point3::origin();
            let to_eye = eye - scene.centre_in_world;
            let elevation = (to_eye.y / to_eye.norm()).asin().to_degrees();
            assert!((0.0..90.0).contains(&elevation), "{elevation}");
            assert!(camera_from_world.inverse().rotation * Vector3::y() * 1.0 != Vector3::zeros());
        }
    }
}
