//! Rendering a scene view into the four NOCS images and the per-instance ground truth.
//!
//! One [`RasterBuffer`] holds the whole view: the table is mesh 0, `scene.objects[k]` is mesh
//! `k + 1` (its mask value is its `instance_id`). Every output pixel comes from the same hit — its depth, its mask id, and its
//! NOCS coordinate (the barycentric interpolation of the object-frame vertex positions) — so
//! the images agree with each other and with the pose exactly, up to their 8/16-bit encodings.
//!
//! Colour: per-part albedo (procedural patterns) × (ambient + Lambertian from the scene's
//! directional light, shadowed through a shadow map of the objects) + Blinn–Phong highlights;
//! the background is a wall texture of the viewing direction; then mild seeded sensor noise.

use image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Point2, Point3, Rotation3, Similarity3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;

use super::SynthError;
use super::builder::Part;
use super::scene::Scene;
use super::texture::{self, scale};
use crate::dataset::Category;
use crate::geometry::raster::{NO_HIT, RasterBuffer, RasterConfig};
use crate::geometry::{ImageSize, Intrinsics, TriMesh};
use crate::io::png::Depth16Image;

/// Mask value of pixels that show no object.
pub const MASK_BACKGROUND: u8 = 255;

/// Options of [`render_frame`].
#[derive(Debug, Clone, PartialEq)]
pub struct RenderConfig {
    /// Standard deviation of the sensor noise, drawn per frame from this range (0..1 colour
    /// units). Default 1/255..3/255.
    pub noise_sigma: (f32, f32),
    /// Dither the coord and depth quantisation (add a uniform offset of up to one step before
    /// flooring). Each value stays within one step of the truth, but the errors become
    /// independent of the signal: without it every flat face of constant NOCS coordinate (a
    /// laptop deck, a camera's front) is shifted by one and the same rounding error, which biases
    /// a pose fit over the face by up to ~0.2° — well above the GT check's 0.1°. Default true.
    pub dither: bool,
    /// Side of the square shadow map, pixels. Default 512; 0 turns shadows off.
    pub shadow_map_px: u32,
    /// Faces meeting at more than this angle are shaded with a sharp edge. Default 40°.
    pub crease_deg: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self { noise_sigma: (1.0 / 255.0, 3.0 / 255.0), dither: true, shadow_map_px: 512, crease_deg: 40.0 }
    }
}

/// What a frame shows of one scene object.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedInstance {
    pub instance_id: u8,
    /// `None`: a distractor.
    pub category: Option<Category>,
    pub model: String,
    /// Scale = metric tight-box diagonal; maps NOCS coordinates (−0.5..0.5) into the camera.
    pub camera_from_object: Similarity3<f64>,
    /// Unit-diagonal tight-box extents (the NOCS `scales`).
    pub extents: Vector3<f64>,
    /// Mask pixels of the instance (0: out of view or hidden).
    pub pixel_count: usize,
    /// `[y1, x1, y2, x2]` of the mask pixels, maxima exclusive (the NOCS `rois` layout).
    pub bbox: Option<[u32; 4]>,
    /// Mugs: whether any handle pixel is visible. Other categories: true (the NOCS convention).
    pub handle_visible: bool,
}

/// The images of one view, plus the unquantised buffers they were encoded from.
#[derive(Debug, Clone)]
pub struct RenderedFrame {
    pub color: RgbImage,
    /// NOCS colours: R = x·255, G = y·255, B = (1 − z)·255 with (x, y, z) = coordinate + 0.5;
    /// 0 outside category objects (background, table, distractors).
    pub coord: RgbImage,
    pub depth_mm: Depth16Image,
    /// Instance id per pixel, [`MASK_BACKGROUND`] elsewhere (the table included).
    pub mask: GrayImage,
    /// Every scene object, in instance-id order, visible or not.
    pub instances: Vec<RenderedInstance>,
    /// Camera-frame depth before quantisation, `f32::INFINITY` where nothing was hit.
    pub exact_depth_m: Vec<f32>,
    /// Object-frame NOCS coordinate (−0.5..0.5) before quantisation; NaN off objects.
    pub exact_nocs: Vec<[f32; 3]>,
    /// The camera of this frame (with its image size).
    pub intrinsics: Intrinsics,
}

/// Encodes a NOCS coordinate (−0.5..0.5 per axis) as the data sets' coord colour, rounding
/// each channel after adding `dither[c] − 0.5` steps (all 0.5: plain rounding).
pub fn encode_nocs(p: [f32; 3], dither: [f32; 3]) -> [u8; 3] {
    let q = |v: f32, d: f32| ((v * 255.0 + d).floor()).clamp(0.0, 255.0) as u8;
    [q(p[0] + 0.5, dither[0]), q(p[1] + 0.5, dither[1]), q(0.5 - p[2], dither[2])]
}

/// Eight uniform values in [0, 1) from one 64-bit draw (8-bit resolution is plenty for dither
/// and noise, and one draw per pixel keeps the RNG off the profile).
pub(crate) fn uniforms8<R: Rng + ?Sized>(rng: &mut R) -> [f32; 8] {
    rng.random::<u64>().to_le_bytes().map(|b| (f32::from(b) + 0.5) / 256.0)
}

/// The raster mesh id of `scene.objects[k]` (0 is the table).
pub(crate) fn mesh_id_of(k: usize) -> Result<u32, SynthError> {
    u32::try_from(k + 1)
        .ok()
        .filter(|&id| id != NO_HIT)
        .ok_or_else(|| SynthError::InvalidConfig(format!("{k} objects do not fit the raster's mesh ids")))
}

/// The per-triangle tables of a shape must cover its triangles (the fields are public).
fn check_object(object: &super::scene::SceneObject) -> Result<(), SynthError> {
    let n = object.shape.mesh.triangles().len();
    if object.shape.parts.len() != n || object.shape.corner_uv.len() != n {
        return Err(SynthError::InvalidConfig(format!(
            "object {}: {} triangles but {} part labels and {} uv triples",
            object.instance_id,
            n,
            object.shape.parts.len(),
            object.shape.corner_uv.len()
        )));
    }
    if object.instance_id == 0 || object.instance_id == MASK_BACKGROUND {
        return Err(SynthError::InvalidConfig(format!("instance id {} is not a mask id", object.instance_id)));
    }
    Ok(())
}

struct ObjectBuffers {
    normals: Vec<[Vector3<f32>; 3]>,
}

/// Thickness of the table top's edge, metres.
const TABLE_EDGE_M: f64 = 0.04;

/// The table: its top as a grid (small triangles keep f32 interpolation accurate far from the
/// objects) and a vertical edge band around it; with the outward normal of every triangle.
fn table_mesh(scene: &Scene) -> Result<(TriMesh, Vec<[f32; 3]>), SynthError> {
    let cells = 12u32;
    let half = scene.table.half_size_m;
    let (cx, cz) = (scene.table.centre_x_m, scene.table.centre_z_m);
    let mut positions = Vec::new();
    for i in 0..=cells {
        for j in 0..=cells {
            let x = cx - half + 2.0 * half * f64::from(j) / f64::from(cells);
            let z = cz - half + 2.0 * half * f64::from(i) / f64::from(cells);
            positions.push(Point3::new(x, 0.0, z));
        }
    }
    let id = |i: u32, j: u32| i * (cells + 1) + j;
    let mut triangles = Vec::new();
    for i in 0..cells {
        for j in 0..cells {
            // Counter-clockwise seen from above (+y): the normal points up.
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let mut normals = vec![[0.0, 1.0, 0.0]; triangles.len()];
    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    for k in 0..4 {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        let base = positions.len() as u32;
        for (sx, sz) in [a, b] {
            for y in [0.0, -TABLE_EDGE_M] {
                positions.push(Point3::new(cx + sx * half, y, cz + sz * half));
            }
        }
        triangles.push([base, base + 1, base + 3]);
        triangles.push([base, base + 3, base + 2]);
        let outward = [(a.0 + b.0) as f32 / 2.0, 0.0, (a.1 + b.1) as f32 / 2.0];
        normals.extend([outward, outward]);
    }
    Ok((TriMesh::new(positions, triangles)?, normals))
}

/// A depth map of the objects seen from a directional light, for shadow tests.
pub(crate) struct ShadowMap {
    light_from_world: Isometry3<f64>,
    intrinsics: Intrinsics,
    depth_m: Vec<f32>,
    side: u32,
}

impl ShadowMap {
    /// The shadow map of a light in direction `towards` (unit, from the scene to the light);
    /// `None` when `side` is 0 or the scene has no objects.
    pub(crate) fn new(scene: &Scene, towards: Vector3<f64>, side: u32) -> Result<Option<Self>, SynthError> {
        if side == 0 || scene.objects.is_empty() {
            return Ok(None);
        }
        let distance = 4.0 * scene.radius_m + 2.0;
        let eye = scene.centre_in_world + towards * distance;
        let forward = -towards;
        let right = forward.cross(&Vector3::y()).normalize();
        let down = forward.cross(&right);
        let world_from_light = Isometry3::from_parts(
            Translation3::from(eye.coords),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[right, down, forward])),
        );
        let light_from_world = world_from_light.inverse();
        let half = f64::from(side) / 2.0;
        let focal = half * distance / (scene.radius_m * 1.05);
        let size = ImageSize::new(side, side);
        let intrinsics = Intrinsics::new(focal, focal, half - 0.5, half - 0.5, Some(size))?;
        let mut buffer = RasterBuffer::new(size);
        let config = RasterConfig::default();
        for (k, object) in scene.objects.iter().enumerate() {
            let light_from_object = Similarity3::from_isometry(light_from_world, 1.0) * object.world_from_object;
            buffer.draw(&object.shape.mesh, &light_from_object, &intrinsics, mesh_id_of(k)?, &config)?;
        }
        Ok(Some(Self { light_from_world, intrinsics, depth_m: buffer.depth_m().to_vec(), side }))
    }

    /// Fraction of light reaching a world point (3×3 percentage-closer filtering).
    pub(crate) fn lit(&self, point_in_world: &Point3<f64>, bias_m: f32) -> f32 {
        let q = self.light_from_world * point_in_world;
        let Some(uv) = self.intrinsics.project(&q) else { return 1.0 };
        let (c0, r0) = (uv.x.round() as i64, uv.y.round() as i64);
        let side = i64::from(self.side);
        let depth = q.z as f32 - bias_m;
        let mut lit = 0u32;
        for dr in -1..=1 {
            for dc in -1..=1 {
                let (c, r) = (c0 + dc, r0 + dr);
                if c < 0 || r < 0 || c >= side || r >= side || self.depth_m[(r * side + c) as usize] >= depth {
                    lit += 1;
                }
            }
        }
        lit as f32 / 9.0
    }

    /// Fraction of light reaching a world point, filtered over a 3×3 grid of taps `spread_px`
    /// shadow-map texels apart: 1 gives hard shadows, larger values a soft penumbra (an area
    /// light's). The grid is rotated by `rotation` (sin, cos), a per-pixel hash, which turns
    /// banding into noise.
    pub(crate) fn lit_soft(&self, point_in_world: &Point3<f64>, bias_m: f32, spread_px: f32, rotation: (f32, f32)) -> f32 {
        let q = self.light_from_world * point_in_world;
        let Some(uv) = self.intrinsics.project(&q) else { return 1.0 };
        let side = i64::from(self.side);
        let depth = q.z as f32 - bias_m;
        let (s, c) = rotation;
        let (u0, v0) = (uv.x as f32, uv.y as f32);
        // Round to the nearest texel without a libm call: shift into positive range first.
        let nearest = |x: f32| (x + 0.5 + 65536.0) as i64 - 65536;
        let mut lit = 0u32;
        for a in -1..=1 {
            for b in -1..=1 {
                let (du, dv) = (a as f32 * spread_px, b as f32 * spread_px);
                let (col, row) = (nearest(u0 + c * du - s * dv), nearest(v0 + s * du + c * dv));
                if col < 0 || row < 0 || col >= side || row >= side || self.depth_m[(row * side + col) as usize] >= depth {
                    lit += 1;
                }
            }
        }
        lit as f32 / 9.0
    }
}

/// Where a pixel's ray ends, as [`trace`] hands it to a shading function.
pub(crate) enum Surface {
    /// Nothing hit: the background along this world-frame direction (unit length).
    Background { ray_in_world: Vector3<f64> },
    /// The table (mesh 0), with its outward face normal in the world frame.
    Table { normal: [f32; 3], point_in_world: Point3<f64>, view: Vector3<f64> },
    /// `scene.objects[k]`: triangle `triangle` at barycentric `w`, made of `part`.
    Object { k: usize, triangle: usize, w: [f32; 3], part: Part, point_in_world: Point3<f64>, view: Vector3<f64> },
}

/// A rastered view: the table is mesh 0, `scene.objects[k]` mesh `k + 1`.
pub(crate) struct ViewRaster {
    pub buffer: RasterBuffer,
    pub table_normals: Vec<[f32; 3]>,
    pub camera_from_object: Vec<Similarity3<f64>>,
}

/// Rasters the table and every object of `scene` into one buffer.
pub(crate) fn raster_view(
    scene: &Scene,
    camera_from_world: &Isometry3<f64>,
    intrinsics: &Intrinsics,
) -> Result<ViewRaster, SynthError> {
    let size = intrinsics.size().ok_or_else(|| SynthError::InvalidConfig("intrinsics need an image size".into()))?;
    let camera_from_world_sim = Similarity3::from_isometry(*camera_from_world, 1.0);
    let raster = RasterConfig::default();
    let mut buffer = RasterBuffer::new(size);
    let (table, table_normals) = table_mesh(scene)?;
    buffer.draw(&table, &camera_from_world_sim, intrinsics, 0, &raster)?;
    let mut camera_from_object = Vec::with_capacity(scene.objects.len());
    for (k, object) in scene.objects.iter().enumerate() {
        check_object(object)?;
        let pose = camera_from_world_sim * object.world_from_object;
        buffer.draw(&object.shape.mesh, &pose, intrinsics, mesh_id_of(k)?, &raster)?;
        camera_from_object.push(pose);
    }
    Ok(ViewRaster { buffer, table_normals, camera_from_object })
}

/// Every image of a view but colour, and the per-instance records: the ground truth.
pub(crate) struct Traced {
    pub coord: Vec<u8>,
    pub depth_mm: Vec<u16>,
    pub mask: Vec<u8>,
    pub exact_nocs: Vec<[f32; 3]>,
    pub instances: Vec<RenderedInstance>,
}

/// Walks every pixel of a rastered view once: writes its ground truth (depth, mask, NOCS coord,
/// the instances' pixel counts, boxes and handle visibility) and calls `shade(i, surface, rng)`
/// for its colour. The RNG draws one dither value per pixel before `shade` is called, so a
/// shading function that draws from the same RNG interleaves with it deterministically.
///
/// How [`trace`] encodes the ground truth.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TraceOptions {
    /// Dither the coord and depth quantisation ([`RenderConfig::dither`]).
    pub dither: bool,
    /// Renormalise the raster's interpolation weights (see [`trace`]).
    pub convex_weights: bool,
}

/// `options.convex_weights`: the raster decides coverage on snapped vertices but interpolates with the
/// exact ones and clamps each weight to [0, 1], so at a pixel of a sliver triangle seen edge-on
/// (under 1/256 px wide) the weights can sum to more than 1 and put the NOCS point outside the
/// object's box (seen in v2's distant, oblique views: −0.536 on a bowl rim). Renormalising them
/// keeps every NOCS point on its triangle. v1 keeps the raster's weights (its bytes are fixed).
pub(crate) fn trace<R: Rng + ?Sized>(
    scene: &Scene,
    view: &ViewRaster,
    camera_from_world: &Isometry3<f64>,
    intrinsics: &Intrinsics,
    options: TraceOptions,
    rng: &mut R,
    mut shade: impl FnMut(usize, &Surface, &mut R),
) -> Result<Traced, SynthError> {
    let size = intrinsics.size().ok_or_else(|| SynthError::InvalidConfig("intrinsics need an image size".into()))?;
    let world_from_camera = camera_from_world.inverse();
    let buffer = &view.buffer;
    let n = size.area();
    let width = size.width as usize;
    let mut coord = vec![0u8; 3 * n];
    let mut depth_mm = vec![0u16; n];
    let mut mask = vec![MASK_BACKGROUND; n];
    let mut exact_nocs = vec![[f32::NAN; 3]; n];
    let mut pixel_count = vec![0usize; scene.objects.len()];
    let mut bbox = vec![[u32::MAX, u32::MAX, 0, 0]; scene.objects.len()];
    let mut handle_seen = vec![false; scene.objects.len()];
    let eye = world_from_camera * Point3::origin();

    for i in 0..n {
        let (col, row) = ((i % width) as u32, (i / width) as u32);
        let mesh_id = buffer.mesh_id()[i];
        let depth = buffer.depth_m()[i];
        let u = uniforms8(rng);
        let dither = if options.dither { [u[0], u[1], u[2], u[3]] } else { [0.5; 4] };
        let surface = if mesh_id == NO_HIT {
            let ray = intrinsics.back_project(&Point2::new(f64::from(col), f64::from(row)), 1.0);
            Surface::Background { ray_in_world: (world_from_camera.rotation * ray.coords).normalize() }
        } else {
            depth_mm[i] = (f64::from(depth) * 1000.0 + f64::from(dither[3])).floor().clamp(1.0, 65535.0) as u16;
            let triangle = buffer.triangle_id()[i] as usize;
            let w = buffer.barycentric()[i];
            let sum = w[0] + w[1] + w[2];
            let w = if options.convex_weights && (sum - 1.0).abs() > 1e-6 { w.map(|x| x / sum.max(1e-12)) } else { w };
            let ray_point = intrinsics.back_project(&Point2::new(f64::from(col), f64::from(row)), f64::from(depth));
            let point_in_world = world_from_camera * ray_point;
            let view_dir = (eye - point_in_world).normalize();
            if mesh_id == 0 {
                Surface::Table { normal: view.table_normals[triangle], point_in_world, view: view_dir }
            } else {
                let k = mesh_id as usize - 1;
                let object = &scene.objects[k];
                let tri = object.shape.mesh.triangles()[triangle];
                let positions = object.shape.mesh.positions();
                let mut p = [0.0f32; 3];
                for (c, &v) in tri.iter().enumerate() {
                    let q = positions[v as usize];
                    for a in 0..3 {
                        p[a] += w[c] * q[a] as f32;
                    }
                }
                let part = object.shape.parts[triangle];
                mask[i] = object.instance_id;
                exact_nocs[i] = p;
                if object.shape.category.is_some() {
                    coord[3 * i..3 * i + 3].copy_from_slice(&encode_nocs(p, [dither[0], dither[1], dither[2]]));
                }
                pixel_count[k] += 1;
                let b = &mut bbox[k];
                *b = [b[0].min(row), b[1].min(col), b[2].max(row + 1), b[3].max(col + 1)];
                if part == Part::Handle {
                    handle_seen[k] = true;
                }
                Surface::Object { k, triangle, w, part, point_in_world, view: view_dir }
            }
        };
        shade(i, &surface, rng);
    }

    let instances = scene
        .objects
        .iter()
        .enumerate()
        .map(|(k, o)| RenderedInstance {
            instance_id: o.instance_id,
            category: o.shape.category,
            model: o.model.clone(),
            camera_from_object: view.camera_from_object[k],
            extents: o.shape.extents,
            pixel_count: pixel_count[k],
            bbox: (pixel_count[k] > 0).then_some(bbox[k]),
            handle_visible: o.shape.category != Some(Category::Mug) || handle_seen[k],
        })
        .collect();
    Ok(Traced { coord, depth_mm, mask, exact_nocs, instances })
}

/// The shading normal (world frame, unit) and texture coordinates of an object hit.
pub(crate) fn object_normal_uv(
    object: &super::scene::SceneObject,
    corner_normals: &[[Vector3<f32>; 3]],
    triangle: usize,
    w: [f32; 3],
) -> (Vector3<f64>, [f32; 2]) {
    let nrm = corner_normals[triangle];
    let n_obj = nrm[0] * w[0] + nrm[1] * w[1] + nrm[2] * w[2];
    let n_world = object.world_from_object.isometry.rotation * n_obj.cast::<f64>();
    let n_world = n_world.try_normalize(1e-12).unwrap_or_else(Vector3::y);
    let uv = object.shape.corner_uv[triangle];
    let uv = [
        uv[0][0] * w[0] + uv[1][0] * w[1] + uv[2][0] * w[2],
        uv[0][1] * w[0] + uv[1][1] * w[1] + uv[2][1] * w[2],
    ];
    (n_world, uv)
}

/// Packs the images of a traced view and its colour into a frame.
pub(crate) fn assemble(
    intrinsics: &Intrinsics,
    size: ImageSize,
    color: RgbImage,
    traced: Traced,
    exact_depth_m: Vec<f32>,
) -> Result<RenderedFrame, SynthError> {
    let image_error = || SynthError::InvalidConfig("image buffer size mismatch".into());
    Ok(RenderedFrame {
        color,
        coord: RgbImage::from_raw(size.width, size.height, traced.coord).ok_or_else(image_error)?,
        depth_mm: Depth16Image::from_raw(size.width, size.height, traced.depth_mm).ok_or_else(image_error)?,
        mask: GrayImage::from_raw(size.width, size.height, traced.mask).ok_or_else(image_error)?,
        instances: traced.instances,
        exact_depth_m,
        exact_nocs: traced.exact_nocs,
        intrinsics: intrinsics.with_size(size)?,
    })
}

/// Renders one view of `scene` in the v1 look (`camera_from_world`: OpenCV camera axes).
/// `intrinsics` must carry the image size. The RNG only drives the sensor noise and the dither.
pub fn render_frame<R: Rng + ?Sized>(
    scene: &Scene,
    camera_from_world: &Isometry3<f64>,
    intrinsics: &Intrinsics,
    config: &RenderConfig,
    rng: &mut R,
) -> Result<RenderedFrame, SynthError> {
    let size = intrinsics.size().ok_or_else(|| SynthError::InvalidConfig("intrinsics need an image size".into()))?;
    let view = raster_view(scene, camera_from_world, intrinsics)?;
    let prepared: Vec<ObjectBuffers> =
        scene.objects.iter().map(|o| ObjectBuffers { normals: o.shape.corner_normals(config.crease_deg) }).collect();
    let shadow = ShadowMap::new(scene, scene.light.towards_light_in_world.into_inner(), config.shadow_map_px)?;

    let n = size.area();
    let mut color = vec![0u8; 3 * n];
    let sigma = if config.noise_sigma.1 > config.noise_sigma.0 {
        rng.random_range(config.noise_sigma.0..=config.noise_sigma.1)
    } else {
        config.noise_sigma.0.max(0.0)
    };
    let light = &scene.light;
    let to_light = light.towards_light_in_world.into_inner();
    let to_light_f = [to_light.x as f32, to_light.y as f32, to_light.z as f32];

    let options = TraceOptions { dither: config.dither, convex_weights: false };
    let traced = trace(scene, &view, camera_from_world, intrinsics, options, rng, |i, surface, rng| {
        let rgb: texture::Rgb = match *surface {
            Surface::Background { ray_in_world: dir } => scene.wall.color([dir.x as f32, dir.y as f32, dir.z as f32]),
            Surface::Table { normal, point_in_world, view } => {
                let view_f = [view.x as f32, view.y as f32, view.z as f32];
                let (x, z) = (point_in_world.x as f32, point_in_world.z as f32);
                let y = point_in_world.y as f32;
                let albedo = scene.table.style.albedo(x + normal[0] * y, z + normal[2] * y);
                let lit = shadow.as_ref().map_or(1.0, |s| s.lit(&point_in_world, 0.004));
                shade(albedo, normal, view_f, to_light_f, lit, 0.15, 12.0, light)
            }
            Surface::Object { k, triangle, w, part, point_in_world, view } => {
                let view_f = [view.x as f32, view.y as f32, view.z as f32];
                let object = &scene.objects[k];
                let (n_world, uv) = object_normal_uv(object, &prepared[k].normals, triangle, w);
                let material = object.style.material(part);
                let albedo = material.albedo(uv);
                let ndl = n_world.dot(&to_light) as f32;
                let bias = 0.002 + 0.006 * (1.0 - ndl.clamp(0.0, 1.0));
                let lit = if ndl > 0.0 { shadow.as_ref().map_or(1.0, |s| s.lit(&point_in_world, bias)) } else { 0.0 };
                let nf = [n_world.x as f32, n_world.y as f32, n_world.z as f32];
                shade(albedo, nf, view_f, to_light_f, lit, material.specular, material.shininess, light)
            }
        };
        let v = uniforms8(rng);
        for c in 0..3 {
            // Irwin–Hall of two uniforms: triangular, variance 1/6, scaled to σ.
            let noise = (v[2 * c] + v[2 * c + 1] - 1.0) * sigma * 6f32.sqrt();
            color[3 * i + c] = ((rgb[c] + noise).clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    })?;
    let color = RgbImage::from_raw(size.width, size.height, color)
        .ok_or_else(|| SynthError::InvalidConfig("image buffer size mismatch".into()))?;
    assemble(intrinsics, size, color, traced, view.buffer.depth_m().to_vec())
}

/// Ambient + shadowed Lambertian + Blinn–Phong, with a two-sided normal.
#[allow(clippy::too_many_arguments)]
fn shade(
    albedo: texture::Rgb,
    normal: [f32; 3],
    view: [f32; 3],
    to_light: [f32; 3],
    lit: f32,
    specular: f32,
    shininess: f32,
    light: &super::scene::Light,
) -> texture::Rgb {
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut n = normal;
    let nv = dot(n, view);
    if nv < 0.0 {
        // Interpolated normals can turn slightly away at silhouettes: fold them into view.
        n = [n[0] - nv * view[0], n[1] - nv * view[1], n[2] - nv * view[2]];
        let len = dot(n, n).sqrt().max(1e-6);
        n = [n[0] / len, n[1] / len, n[2] / len];
    }
    let ndl = dot(n, to_light).max(0.0) * lit;
    let half = [view[0] + to_light[0], view[1] + to_light[1], view[2] + to_light[2]];
    let half_len = dot(half, half).sqrt().max(1e-6);
    let ndh = (dot(n, half) / half_len).max(0.0);
    let spec = if ndl > 0.0 { specular * ndh.powf(shininess) * lit } else { 0.0 };
    let diffuse = light.ambient + light.diffuse * ndl;
    let c = scale(albedo, diffuse);
    [
        c[0] * light.tint[0] + spec * light.tint[0],
        c[1] * light.tint[1] + spec * light.tint[1],
        c[2] * light.tint[2] + spec * light.tint[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::frame::decode_nocs;
    use crate::synth::scene::{SceneConfig, ViewConfig, sample_scene, sample_view};
    use rand::SeedableRng;

    #[test]
    fn nocs_encoding_flips_z_and_rounds_or_dithers_within_a_step() {
        assert_eq!(encode_nocs([0.5, -0.5, 0.5], [0.5; 3]), [255, 0, 0]);
        assert_eq!(encode_nocs([-0.5, 0.5, -0.5], [0.5; 3]), [0, 255, 255]);
        for i in 0..100 {
            let p = [i as f32 / 100.0 - 0.5, 0.31 - i as f32 / 250.0, (i as f32 * 0.37).sin() / 2.1];
            for (dither, tolerance) in [([0.5; 3], 0.5), ([0.01, 0.99, 0.5], 1.0)] {
                let q = decode_nocs(encode_nocs(p, dither));
                for a in 0..3 {
                    assert!((q[a] - f64::from(p[a])).abs() <= tolerance / 255.0 + 1e-6, "{p:?} -> {q}");
                }
            }
        }
    }

    #[test]
    fn the_four_images_agree_pixel_by_pixel() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let k = Intrinsics::new(150.0, 150.0, 79.5, 59.5, Some(ImageSize::new(160, 120))).unwrap();
        let config = SceneConfig { distractor_probability: 1.0, ..SceneConfig::default() };
        let scene = sample_scene(&config, "t_00000", &mut rng).unwrap();
        let camera_from_world = sample_view(&scene, &k, &ViewConfig::default(), &mut rng).unwrap();
        let frame = render_frame(&scene, &camera_from_world, &k, &RenderConfig::default(), &mut rng).unwrap();
        let mut counts = vec![0usize; scene.objects.len()];
        for i in 0..k.size().unwrap().area() {
            let (m, d) = (frame.mask.as_raw()[i], frame.depth_mm.as_raw()[i]);
            let coord = &frame.coord.as_raw()[3 * i..3 * i + 3];
            if m == MASK_BACKGROUND {
                assert_eq!(coord, [0, 0, 0]);
                assert!(frame.exact_nocs[i][0].is_nan());
                // Table or nothing: depth exactly where the raster hit something.
                assert_eq!(d == 0, frame.exact_depth_m[i].is_infinite());
                continue;
            }
            let object = &scene.objects[m as usize - 1];
            counts[m as usize - 1] += 1;
            assert!(d > 0);
            assert!((f32::from(d) / 1000.0 - frame.exact_depth_m[i]).abs() <= 1e-3 + 1e-5);
            if object.shape.category.is_none() {
                assert_eq!(coord, [0, 0, 0], "distractors have no NOCS colour");
            }
            // The NOCS point maps through the pose onto the pixel's ray at the pixel's depth.
            let p = frame.exact_nocs[i];
            let pose = frame.instances[m as usize - 1].camera_from_object;
            let q = pose * Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
            let uv = k.project(&q).unwrap();
            let (col, row) = ((i % 160) as f64, (i / 160) as f64);
            assert!((uv.x - col).abs() < 1e-2 && (uv.y - row).abs() < 1e-2, "{uv} vs ({col}, {row})");
            assert!((q.z - f64::from(frame.exact_depth_m[i])).abs() < 1e-5);
        }
        assert!(scene.objects.iter().any(|o| o.shape.category.is_none()));
        for (inst, &n) in frame.instances.iter().zip(&counts) {
            assert_eq!(inst.pixel_count, n);
            assert_eq!(inst.bbox.is_some(), n > 0);
            if inst.category != Some(Category::Mug) {
                assert!(inst.handle_visible);
            }
        }
    }
}
