//! Tabletop scenes: 2–6 category objects (and sometimes distractors) standing upright on a
//! textured table with random yaw and non-overlapping footprints, a light, a background, and
//! camera views of them.
//!
//! World frame: y up, the table top is the plane `y = 0`, objects around the origin; metres.
//! A scene is drawn from one RNG and every frame of it from another, so a frame can be made
//! without the frames before it.

use nalgebra::{Isometry3, Point3, Rotation3, Similarity3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;

use super::builder::SynthMesh;
use super::material::ObjectStyle;
use super::texture::{Rgb, TableStyle, WallStyle, mix};
use super::{SynthError, shape};
use crate::dataset::Category;
use crate::geometry::Intrinsics;

/// Options of [`sample_scene`].
#[derive(Debug, Clone, PartialEq)]
pub struct SceneConfig {
    /// Category objects per scene, inclusive range. Default 2..=6.
    pub min_objects: usize,
    pub max_objects: usize,
    /// Chance that a scene holds distractors (then 1 or 2). Default 0.4.
    pub distractor_probability: f64,
    /// Clearance between footprints, metres. Default 0.01.
    pub gap_m: f64,
}

impl Default for SceneConfig {
    fn default() -> Self {
        Self { min_objects: 2, max_objects: 6, distractor_probability: 0.4, gap_m: 0.01 }
    }
}

/// Options of [`sample_view`].
#[derive(Debug, Clone, PartialEq)]
pub struct ViewConfig {
    /// Camera elevation above the table plane, degrees. Default 20..70.
    pub elevation_deg: (f64, f64),
    /// Distance from the look-at point, metres. Default 0.4..1.5 (the lower bound grows to fit
    /// the scene in the image, never past the upper one).
    pub distance_m: (f64, f64),
    /// Largest roll about the optical axis, degrees. Default 5.
    pub max_roll_deg: f64,
}

impl Default for ViewConfig {
    fn default() -> Self {
        Self { elevation_deg: (20.0, 70.0), distance_m: (0.4, 1.5), max_roll_deg: 5.0 }
    }
}

/// One object placed in a scene.
#[derive(Debug, Clone)]
pub struct SceneObject {
    /// 1-based, the value of its pixels in the mask.
    pub instance_id: u8,
    pub shape: SynthMesh,
    /// Scale = the metric tight-box diagonal (metres).
    pub world_from_object: Similarity3<f64>,
    pub style: ObjectStyle,
    /// Unique within a data set: `<split>_<scene>_<instance>_<category>`.
    pub model: String,
}

/// A directional light with an ambient term.
#[derive(Debug, Clone)]
pub struct Light {
    /// Unit vector from the scene towards the light.
    pub towards_light_in_world: Unit<Vector3<f64>>,
    pub ambient: f32,
    pub diffuse: f32,
    pub tint: Rgb,
}

/// The table: a square top at `y = 0` (with a thin edge band) under the objects.
#[derive(Debug, Clone)]
pub struct Table {
    pub style: TableStyle,
    pub half_size_m: f64,
    pub centre_x_m: f64,
    pub centre_z_m: f64,
}

#[derive(Debug, Clone)]
pub struct Scene {
    pub objects: Vec<SceneObject>,
    pub table: Table,
    pub wall: WallStyle,
    pub light: Light,
    /// Centre and radius of a sphere holding every object.
    pub centre_in_world: Point3<f64>,
    pub radius_m: f64,
    /// The v2 look (photos, lights, finishes); `None` for a v1 scene.
    pub look: Option<super::look::SceneLook>,
}

/// The metric tight-box diagonal for a shape: realistic sizes per category.
fn metric_scale<R: Rng + ?Sized>(shape: &SynthMesh, rng: &mut R) -> f64 {
    let e = shape.extents;
    match shape.category {
        Some(Category::Bottle) => rng.random_range(0.15..0.30) / e.y,
        Some(Category::Bowl) => rng.random_range(0.12..0.20) / e.x.max(e.z),
        Some(Category::Camera) => rng.random_range(0.10..0.15) / e.x,
        Some(Category::Can) => rng.random_range(0.10..0.15) / e.y,
        Some(Category::Laptop) => rng.random_range(0.30..0.40) / e.x,
        Some(Category::Mug) => rng.random_range(0.10..0.13) / e.y,
        None => rng.random_range(0.06..0.18) / e.x.max(e.y).max(e.z),
    }
}

/// Draws a scene. `name_prefix` starts every model name (e.g. `val_00012`).
pub fn sample_scene<R: Rng + ?Sized>(
    config: &SceneConfig,
    name_prefix: &str,
    rng: &mut R,
) -> Result<Scene, SynthError> {
    if config.min_objects == 0 || config.max_objects < config.min_objects || config.max_objects > 200 {
        return Err(SynthError::InvalidConfig(format!(
            "objects per scene {}..={} (need 1 ≤ min ≤ max ≤ 200)",
            config.min_objects, config.max_objects
        )));
    }
    let n = rng.random_range(config.min_objects..=config.max_objects);
    let distractors =
        if rng.random_bool(config.distractor_probability.clamp(0.0, 1.0)) { rng.random_range(1..=2) } else { 0 };
    let mut kinds: Vec<Option<Category>> = (0..n).map(|_| Some(Category::ALL[rng.random_range(0..6)])).collect();
    kinds.extend(std::iter::repeat_n(None, distractors));

    struct Candidate {
        shape: SynthMesh,
        scale: f64,
        footprint_m: f64,
        style: ObjectStyle,
    }
    let mut candidates = Vec::with_capacity(kinds.len());
    for kind in kinds {
        let shape = shape(kind, rng)?;
        let scale = metric_scale(&shape, rng);
        let footprint_m = scale * shape.extents.x.hypot(shape.extents.z) / 2.0;
        let style = ObjectStyle::sample(kind, rng);
        candidates.push(Candidate { shape, scale, footprint_m, style });
    }

    let footprints: Vec<f64> = candidates.iter().map(|c| c.footprint_m).collect();
    let placed = pack_footprints(&footprints, config.gap_m, 1.4, rng);

    let mut objects = Vec::with_capacity(candidates.len());
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for (i, ((x, z), c)) in placed.into_iter().zip(candidates).enumerate() {
        let yaw = rng.random_range(0.0..std::f64::consts::TAU);
        let half_height = c.scale * c.shape.extents.y / 2.0;
        let world_from_object = Similarity3::from_parts(
            Translation3::new(x, half_height, z),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw),
            c.scale,
        );
        let half = c.shape.extents * (c.scale / 2.0);
        lo = lo.inf(&Vector3::new(x - c.footprint_m, 0.0, z - c.footprint_m));
        hi = hi.sup(&Vector3::new(x + c.footprint_m, 2.0 * half.y, z + c.footprint_m));
        let instance_id = u8::try_from(i + 1).map_err(|_| SynthError::InvalidConfig("more than 254 objects".into()))?;
        let name = c.shape.category.map_or("distractor", |k| k.name());
        objects.push(SceneObject {
            instance_id,
            model: format!("{name_prefix}_{instance_id:02}_{name}"),
            shape: c.shape,
            world_from_object,
            style: c.style,
        });
    }
    let centre = Point3::from((lo + hi) / 2.0);
    let radius_m = ((hi - lo) / 2.0).norm();

    let light_elevation = rng.random_range(35.0f64..80.0).to_radians();
    let light_azimuth = rng.random_range(0.0..std::f64::consts::TAU);
    let towards_light = Unit::new_normalize(Vector3::new(
        light_elevation.cos() * light_azimuth.cos(),
        light_elevation.sin(),
        light_elevation.cos() * light_azimuth.sin(),
    ));
    let warm = rng.random_range(-1.0f32..1.0);
    let light = Light {
        towards_light_in_world: towards_light,
        ambient: rng.random_range(0.25..0.45),
        diffuse: rng.random_range(0.55..0.85),
        tint: mix([1.0, 1.0, 1.0], if warm > 0.0 { [1.0, 0.9, 0.78] } else { [0.85, 0.92, 1.0] }, warm.abs() * 0.6),
    };
    // Sometimes small enough that its edge and the wall behind show; always holding the objects.
    let half_size_m = radius_m + rng.random_range(0.3..2.0);
    let slack = half_size_m - radius_m - 0.05;
    let table = Table {
        style: TableStyle::sample(rng),
        half_size_m,
        centre_x_m: centre.x + rng.random_range(-slack..=slack),
        centre_z_m: centre.z + rng.random_range(-slack..=slack),
    };
    Ok(Scene { objects, table, wall: WallStyle::sample(rng), light, centre_in_world: centre, radius_m, look: None })
}

/// Places discs of radius `footprints[i]` (metres) on the table plane without overlap (`gap_m`
/// apart), largest first, uniformly in a disc whose radius starts at `spread` times the packed
/// radius and grows until everything fits. Returns the `(x, z)` centres in input order.
pub(crate) fn pack_footprints<R: Rng + ?Sized>(footprints: &[f64], gap_m: f64, spread: f64, rng: &mut R) -> Vec<(f64, f64)> {
    // Largest first: big footprints are the hard ones to fit.
    let mut order: Vec<usize> = (0..footprints.len()).collect();
    order.sort_by(|&a, &b| footprints[b].total_cmp(&footprints[a]));
    let packed: f64 = footprints.iter().map(|f| (f + gap_m).powi(2)).sum();
    let mut area_r = packed.sqrt() * spread + 0.03;
    let mut placed: Vec<(usize, f64, f64)> = Vec::with_capacity(order.len());
    for &i in &order {
        let r = footprints[i];
        loop {
            let found = (0..200).find_map(|_| {
                let (rho, phi) =
                    ((area_r - r).max(0.0) * rng.random::<f64>().sqrt(), rng.random_range(0.0..std::f64::consts::TAU));
                let (x, z) = (rho * phi.cos(), rho * phi.sin());
                let free = placed.iter().all(|&(j, xj, zj)| (x - xj).hypot(z - zj) > r + footprints[j] + gap_m);
                free.then_some((x, z))
            });
            if let Some((x, z)) = found {
                placed.push((i, x, z));
                break;
            }
            area_r *= 1.15;
        }
    }
    placed.sort_by_key(|p| p.0);
    placed.into_iter().map(|(_, x, z)| (x, z)).collect()
}

/// A camera pose looking at the scene: elevation and distance from `config`, random azimuth, a
/// look-at point jittered around the scene centre, a small roll. Returns `camera_from_world`
/// (OpenCV axes: x right, y down, z forward).
pub fn sample_view<R: Rng + ?Sized>(
    scene: &Scene,
    intrinsics: &Intrinsics,
    config: &ViewConfig,
    rng: &mut R,
) -> Result<Isometry3<f64>, SynthError> {
    let (el0, el1) = config.elevation_deg;
    let (d0, d1) = config.distance_m;
    if !(0.0 < el0 && el0 <= el1 && el1 < 90.0 && 0.0 < d0 && d0 <= d1) {
        return Err(SynthError::InvalidConfig(format!("view elevation {el0}..{el1}°, distance {d0}..{d1} m")));
    }
    let half_fov = half_fov_rad(intrinsics)?;
    let fit = scene.radius_m / half_fov.sin();
    let near = (fit * 0.8).clamp(d0, d1);
    let distance = near + (d1 - near) * rng.random::<f64>().powi(2);
    let elevation = rng.random_range(el0..=el1).to_radians();
    let azimuth = rng.random_range(0.0..std::f64::consts::TAU);
    let jitter = scene.radius_m * 0.15;
    let target = scene.centre_in_world
        + Vector3::new(
            rng.random_range(-jitter..=jitter),
            rng.random_range(-jitter..=jitter) * 0.5,
            rng.random_range(-jitter..=jitter),
        );
    let eye = target
        + Vector3::new(elevation.cos() * azimuth.cos(), elevation.sin(), elevation.cos() * azimuth.sin()) * distance;
    let roll = rng.random_range(-config.max_roll_deg..=config.max_roll_deg).to_radians();
    Ok(camera_looking_at(&eye, &target, roll))
}

/// Half the field of view of the narrower image side, on its shorter half (an off-centre
/// principal point narrows one side), radians.
pub(crate) fn half_fov_rad(intrinsics: &Intrinsics) -> Result<f64, SynthError> {
    let size = intrinsics.size().ok_or_else(|| SynthError::InvalidConfig("intrinsics need an image size".into()))?;
    Ok([
        (intrinsics.cx() + 0.5) / intrinsics.fx(),
        (f64::from(size.width) - 0.5 - intrinsics.cx()) / intrinsics.fx(),
        (intrinsics.cy() + 0.5) / intrinsics.fy(),
        (f64::from(size.height) - 0.5 - intrinsics.cy()) / intrinsics.fy(),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min)
    .max(1e-3)
    .atan())
}

/// `camera_from_world` of a camera at `eye` looking at `target` with world `y` up, rolled by
/// `roll` radians about its optical axis (OpenCV axes: x right, y down, z forward).
pub(crate) fn camera_looking_at(eye: &Point3<f64>, target: &Point3<f64>, roll: f64) -> Isometry3<f64> {
    let forward = (target - eye).normalize();
    let right = forward.cross(&Vector3::y()).normalize();
    let down = forward.cross(&right);
    let world_from_camera_rotation =
        Rotation3::from_basis_unchecked(&[right, down, forward]) * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
    let world_from_camera = Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&world_from_camera_rotation),
    );
    world_from_camera.inverse()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn objects_stand_on_the_table_without_overlapping() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for s in 0..20 {
            let scene = sample_scene(&SceneConfig::default(), &format!("t_{s:05}"), &mut rng).unwrap();
            let real = scene.objects.iter().filter(|o| o.shape.category.is_some()).count();
            assert!((2..=6).contains(&real));
            for (i, a) in scene.objects.iter().enumerate() {
                assert_eq!(a.instance_id as usize, i + 1);
                // The lowest vertex touches y = 0.
                let min_y =
                    a.shape.mesh.positions().iter().map(|p| (a.world_from_object * p).y).fold(f64::INFINITY, f64::min);
                assert!(min_y.abs() < 1e-9, "{min_y}");
                let ra = a.world_from_object.scaling() * a.shape.extents.x.hypot(a.shape.extents.z) / 2.0;
                for b in &scene.objects[i + 1..] {
                    let rb = b.world_from_object.scaling() * b.shape.extents.x.hypot(b.shape.extents.z) / 2.0;
                    let d = (a.world_from_object.isometry.translation.vector
                        - b.world_from_object.isometry.translation.vector)
                        .xz()
                        .norm();
                    assert!(d > ra + rb, "footprints overlap: {d} < {ra} + {rb}");
                }
            }
        }
    }

    #[test]
    fn views_look_at_the_scene_from_the_requested_elevation() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let k = Intrinsics::camera25();
        let config = ViewConfig::default();
        for s in 0..10 {
            let scene = sample_scene(&SceneConfig::default(), &format!("t_{s:05}"), &mut rng).unwrap();
            let camera_from_world = sample_view(&scene, &k, &config, &mut rng).unwrap();
            let eye = camera_from_world.inverse() * Point3::origin();
            let centre_in_camera = camera_from_world * scene.centre_in_world;
            assert!(centre_in_camera.z > 0.3, "{centre_in_camera}");
            let uv = k.project(&centre_in_camera).unwrap();
            assert!((0.0..640.0).contains(&uv.x) && (0.0..480.0).contains(&uv.y), "{uv}");
            let to_eye = eye - scene.centre_in_world;
            let elevation = (to_eye.y / to_eye.norm()).asin().to_degrees();
            assert!((15.0..75.0).contains(&elevation), "{elevation}");
            // Image "down" points down in the world (no camera upside down).
            let down_in_world = camera_from_world.inverse().rotation * Vector3::y();
            assert!(down_in_world.y < 0.0);
        }
    }
}
