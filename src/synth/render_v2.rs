//! Rendering a view in the v2 look ([`super::look`]): the same raster and the same ground truth
//! as v1 (one [`trace`] writes depth, mask and coord for both), shaded in linear light with
//! several shadowed lights, hemisphere ambient from the backdrop, Fresnel reflections of the
//! backdrop, metal, brushed and see-through finishes, photo prints and self-lit screens; then
//! developed by the camera and sensor model ([`super::sensor`]) into the colour image.

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;

use super::SynthError;
use super::builder::Part;
use super::look::{Finish, Lighting, SceneLook, linear};
use super::render::{
    RenderConfig, RenderedFrame, ShadowMap, Surface, TraceOptions, assemble, object_normal_uv, raster_view, trace,
};
use super::scene::Scene;
use super::sensor::{SensorConfig, SensorDraw, develop};
use super::texture::{Rgb, value_noise};
use crate::geometry::Intrinsics;

/// A rotation (sin, cos) of the shadow-filter taps per pixel: one of 64 angles picked by a cheap
/// hash of the pixel index (a table instead of a `sin_cos` per pixel).
fn tap_rotation(i: usize) -> (f32, f32) {
    static TABLE: std::sync::OnceLock<[(f32, f32); 64]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| std::array::from_fn(|k| (k as f32 / 64.0 * std::f32::consts::TAU).sin_cos()));
    let mut h = (i as u32).wrapping_mul(0x9e37_79b9);
    h ^= h >> 16;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 13;
    table[(h >> 26) as usize]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn f3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Everything the shading of one view needs besides the surface.
struct Shader<'a> {
    look: &'a SceneLook,
    shadows: Vec<Option<ShadowMap>>,
    /// Focal length, pixels (for texture levels of detail).
    focal_px: f32,
    eye: Point3<f64>,
    table_half_m: f64,
    table_centre: (f64, f64),
}

impl Shader<'_> {
    fn ambient(lighting: &Lighting, n: [f32; 3]) -> Rgb {
        let t = 0.5 + 0.5 * n[1];
        std::array::from_fn(|c| lighting.ground[c] + (lighting.sky[c] - lighting.ground[c]) * t)
    }

    /// What is seen along `dir` from `from` (world frame): the table where the ray meets it, else
    /// the backdrop. Used for reflections and for what shows through glass.
    fn environment(&self, from: &Point3<f64>, dir: [f32; 3]) -> Rgb {
        if dir[1] < -1e-3 && from.y > -1e-6 {
            let t = -from.y / f64::from(dir[1]);
            let (x, z) = (from.x + t * f64::from(dir[0]), from.z + t * f64::from(dir[2]));
            let (cx, cz) = self.table_centre;
            if (x - cx).abs() <= self.table_half_m && (z - cz).abs() <= self.table_half_m {
                let albedo = self.look.table.albedo(x as f32, z as f32, self.focal_px / (t as f32 + 0.5));
                let mut light = Self::ambient(&self.look.lighting, [0.0, 1.0, 0.0]);
                for l in &self.look.lighting.lights {
                    let ndl = l.towards_light_in_world.y.max(0.0) as f32;
                    for (sum, radiance) in light.iter_mut().zip(l.radiance) {
                        *sum += radiance * ndl;
                    }
                }
                return std::array::from_fn(|c| albedo[c] * light[c]);
            }
        }
        self.look.backdrop.radiance(dir, self.focal_px)
    }

    /// Radiance leaving a surface point towards the eye.
    #[allow(clippy::too_many_arguments)]
    fn shade(
        &self,
        i: usize,
        albedo: Rgb,
        normal: [f32; 3],
        view: [f32; 3],
        point: &Point3<f64>,
        finish: &Finish,
        uv: [f32; 2],
        bias_m: f32,
    ) -> Rgb {
        let mut n = normal;
        let nv = dot(n, view);
        if nv < 0.0 {
            // Interpolated normals can turn slightly away at silhouettes: fold them into view.
            n = [n[0] - nv * view[0], n[1] - nv * view[1], n[2] - nv * view[2]];
            let len = dot(n, n).sqrt().max(1e-6);
            n = n.map(|v| v / len);
        }
        let ndv = dot(n, view).clamp(0.0, 1.0);
        let lighting = &self.look.lighting;
        let mut diffuse = Self::ambient(lighting, n);
        let mut specular = [0.0f32; 3];
        let streak = if finish.brushed > 0.0 {
            1.0 - finish.brushed + 2.0 * finish.brushed * value_noise(uv[0] * 400.0, uv[1] * 3.0, 17)
        } else {
            1.0
        };
        let norm = (finish.shininess + 2.0) / 8.0;
        let rotation = tap_rotation(i);
        for (light, shadow) in lighting.lights.iter().zip(&self.shadows) {
            let l = f3(&light.towards_light_in_world);
            let ndl = dot(n, l);
            if ndl <= 0.0 {
                continue;
            }
            let lit = shadow.as_ref().map_or(1.0, |s| s.lit_soft(point, bias_m + 0.006 * (1.0 - ndl), light.softness_px, rotation));
            if lit <= 0.0 {
                continue;
            }
            for (sum, radiance) in diffuse.iter_mut().zip(light.radiance) {
                *sum += radiance * ndl * lit;
            }
            let h = [view[0] + l[0], view[1] + l[1], view[2] + l[2]];
            let ndh = (dot(n, h) / dot(h, h).sqrt().max(1e-6)).max(0.0);
            // ndhⁿ ≤ exp(−n·(1 − ndh)): below 1.2e-4 there is no highlight worth a powf.
            if finish.specular > 0.0 && finish.shininess * (1.0 - ndh) < 9.0 {
                let s = finish.specular * norm * ndh.powf(finish.shininess) * ndl * lit * streak;
                for (sum, radiance) in specular.iter_mut().zip(light.radiance) {
                    *sum += radiance * s;
                }
            }
        }
        let fresnel = if finish.reflect > 0.0 {
            finish.reflect + (1.0 - finish.reflect) * (1.0 - ndv).powi(5) * 0.5
        } else {
            0.0
        };
        let env = if fresnel > 0.0 {
            let r = [2.0 * ndv * n[0] - view[0], 2.0 * ndv * n[1] - view[1], 2.0 * ndv * n[2] - view[2]];
            self.environment(point, r)
        } else {
            [0.0; 3]
        };
        let through = if finish.transmit > 0.0 { self.environment(point, view.map(|v| -v)) } else { [0.0; 3] };
        let (diffuse_weight, tint) = if finish.metal { (0.15, albedo) } else { (1.0 - fresnel, [1.0; 3]) };
        std::array::from_fn(|c| {
            let body = albedo[c] * diffuse[c] * diffuse_weight * (1.0 - finish.transmit);
            let glass = finish.transmit * through[c] * (0.5 + 0.5 * albedo[c]);
            body + glass + tint[c] * (specular[c] + env[c] * fresnel) + finish.emissive * albedo[c]
        })
    }
}

/// Renders one view of `scene` in its v2 look (`scene.look` must be set) and develops it through
/// the sensor model. `intrinsics` must carry the image size. The RNG drives the dither, then the
/// sensor.
pub fn render_frame_v2<R: Rng + ?Sized>(
    scene: &Scene,
    camera_from_world: &Isometry3<f64>,
    intrinsics: &Intrinsics,
    config: &RenderConfig,
    sensor: &SensorConfig,
    rng: &mut R,
) -> Result<(RenderedFrame, SensorDraw), SynthError> {
    let look = scene.look.as_ref().ok_or_else(|| SynthError::InvalidConfig("a v2 render needs the scene's v2 look".into()))?;
    if look.objects.len() != scene.objects.len() {
        return Err(SynthError::InvalidConfig(format!(
            "{} object looks for {} objects",
            look.objects.len(),
            scene.objects.len()
        )));
    }
    let size = intrinsics.size().ok_or_else(|| SynthError::InvalidConfig("intrinsics need an image size".into()))?;
    let view = raster_view(scene, camera_from_world, intrinsics)?;
    let normals: Vec<_> = scene.objects.iter().map(|o| o.shape.corner_normals(config.crease_deg)).collect();
    let shadows = look
        .lighting
        .lights
        .iter()
        .map(|l| ShadowMap::new(scene, l.towards_light_in_world, config.shadow_map_px))
        .collect::<Result<Vec<_>, _>>()?;
    let shader = Shader {
        look,
        shadows,
        focal_px: intrinsics.fx() as f32,
        eye: camera_from_world.inverse() * Point3::origin(),
        table_half_m: scene.table.half_size_m,
        table_centre: (scene.table.centre_x_m, scene.table.centre_z_m),
    };
    let mut radiance = vec![[0.0f32; 3]; size.area()];
    let options = TraceOptions { dither: config.dither, convex_weights: true };
    let traced = trace(scene, &view, camera_from_world, intrinsics, options, rng, |i, surface, _| {
        radiance[i] = match *surface {
            Surface::Background { ray_in_world } => look.backdrop.radiance(f3(&ray_in_world), shader.focal_px),
            Surface::Table { normal, point_in_world, view } => {
                let (x, z, y) = (point_in_world.x as f32, point_in_world.z as f32, point_in_world.y as f32);
                let distance = (point_in_world - shader.eye).norm() as f32;
                let albedo = look.table.albedo(x + normal[0] * y, z + normal[2] * y, shader.focal_px / distance.max(1e-3));
                shader.shade(i, albedo, normal, f3(&view), &point_in_world, &look.table_finish, [x, z], 0.004)
            }
            Surface::Object { k, triangle, w, part, point_in_world, view } => {
                let object = &scene.objects[k];
                let (n_world, uv) = object_normal_uv(object, &normals[k], triangle, w);
                let object_look = &look.objects[k];
                let distance = (point_in_world - shader.eye).norm() as f32;
                // Screen pixels per unit of texture: about the object's size on screen.
                let px_per_unit = object.world_from_object.scaling() as f32 * shader.focal_px / distance.max(1e-3) * 2.0;
                // `Some(None)`: a print that does not cover this point (a screen's bezel).
                let printed = object_look.print(part).map(|p| p.albedo(uv, px_per_unit));
                let albedo = printed.flatten().unwrap_or_else(|| linear(object.style.material(part).albedo(uv)));
                let finish = if part == Part::Screen && matches!(printed, Some(None)) {
                    // A screen's bezel is plastic, not self-lit.
                    Finish { emissive: 0.0, ..*object_look.finish(part) }
                } else {
                    *object_look.finish(part)
                };
                shader.shade(i, albedo, f3(&n_world), f3(&view), &point_in_world, &finish, uv, 0.002)
            }
        };
    })?;
    let depth = view.buffer.depth_m().to_vec();
    let (color, draw) = develop(&radiance, &depth, size, sensor, rng)?;
    Ok((assemble(intrinsics, size, color, traced, depth)?, draw))
}
