//! The v2 look of a scene: what makes a synthetic frame look like a photograph rather than a
//! procedural drawing — photographs as the backdrop, the table, labels, prints and screens;
//! several lights with colour temperatures and soft or hard shadows; ambient light taken from the
//! backdrop; surface finishes (glossy ceramic, brushed metal, plastic, glass).
//!
//! Everything here is drawn once per scene, so all frames of a scene share it. Colours are
//! linear RGB; the procedural palettes of [`super::texture`] and [`super::material`] are sRGB
//! and converted where they are used.

use nalgebra::Vector3;
use rand::Rng;

use super::builder::Part;
use super::material::{Material, ObjectStyle};
use super::photos::{PhotoBank, PhotoCrop, srgb_to_linear};
use super::texture::{Pattern, Rgb, TableStyle, WallStyle, hsv, mix, random_color, scale};
use crate::dataset::Category;

/// The colour of a black body at `kelvin` (1000–40000 K), linear RGB with luminance 1 (Tanner
/// Helland's fit of the Planckian locus in sRGB).
pub fn kelvin_rgb(kelvin: f32) -> Rgb {
    let t = kelvin.clamp(1000.0, 40000.0) / 100.0;
    let r = if t <= 66.0 { 255.0 } else { 329.698_73 * (t - 60.0).powf(-0.133_204_76) };
    let g = if t <= 66.0 { 99.470_8 * t.ln() - 161.119_57 } else { 288.122_16 * (t - 60.0).powf(-0.075_514_85) };
    let b = if t >= 66.0 {
        255.0
    } else if t <= 19.0 {
        0.0
    } else {
        138.517_73 * (t - 10.0).ln() - 305.044_8
    };
    let c = [r, g, b].map(|v: f32| srgb_to_linear(v.clamp(0.0, 255.0) / 255.0));
    let y = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    c.map(|v| v / y.max(1e-6))
}

/// Converts an sRGB colour of the procedural palettes to linear RGB (through a 4096-entry table,
/// linearly interpolated: within 2e-5 of the exact curve).
pub fn linear(c: Rgb) -> Rgb {
    const STEPS: usize = 4096;
    static LUT: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    let lut = LUT.get_or_init(|| (0..=STEPS + 1).map(|i| srgb_to_linear((i as f32 / STEPS as f32).min(1.0))).collect());
    c.map(|v| {
        let x = v.clamp(0.0, 1.0) * STEPS as f32;
        let i = x as usize;
        let t = x - i as f32;
        lut[i] + (lut[i + 1] - lut[i]) * t
    })
}

/// A directional light of the v2 look.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionalLight {
    /// Unit vector from the scene towards the light.
    pub towards_light_in_world: Vector3<f64>,
    /// Linear RGB radiance (colour temperature × intensity).
    pub radiance: Rgb,
    pub kelvin: f32,
    /// Shadow softness: the spread of the shadow-map filter in texels (1: hard, 6: very soft).
    pub softness_px: f32,
}

/// All the light of a v2 scene: directional lights and a hemisphere of ambient light whose sky
/// and ground colours come from the backdrop photo (or the wall) and the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Lighting {
    pub lights: Vec<DirectionalLight>,
    pub sky: Rgb,
    pub ground: Rgb,
}

/// The background beyond the table.
#[derive(Debug, Clone)]
pub enum Backdrop {
    /// The v1 wall (sRGB palette).
    Wall(WallStyle),
    /// A photograph seen as a cylindrical panorama: `span_rad` of azimuth from `azimuth0_rad`
    /// across the crop's width, centred on `elevation0_rad`, the crop's aspect kept.
    Photo { crop: PhotoCrop, azimuth0_rad: f32, span_rad: f32, elevation0_rad: f32, brightness: f32 },
}

impl Backdrop {
    /// Linear radiance along a world-frame direction (`y` up, unit length); `px_per_rad` is the
    /// camera's focal length (for the photo's level of detail).
    pub fn radiance(&self, dir: [f32; 3], px_per_rad: f32) -> Rgb {
        match self {
            Self::Wall(wall) => linear(wall.color(dir)),
            Self::Photo { crop, azimuth0_rad, span_rad, elevation0_rad, brightness } => {
                let azimuth = dir[2].atan2(dir[0]);
                let elevation = dir[1].clamp(-1.0, 1.0).asin();
                let da = (azimuth - azimuth0_rad + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI;
                let (w, h) = crop.photo.size();
                let aspect = (crop.rect[2] * w as f32) / (crop.rect[3] * h as f32).max(1e-3);
                let s = 0.5 + da / span_rad;
                let t = 0.5 - (elevation - elevation0_rad) / (span_rad / aspect);
                scale(crop.sample_at(s, t, span_rad * px_per_rad), *brightness)
            }
        }
    }

    /// Mean colour of the top and the bottom of the backdrop (linear), for the ambient light.
    fn sky_and_ground(&self) -> (Rgb, Rgb) {
        match self {
            Self::Wall(wall) => (linear(wall.top), linear(wall.bottom)),
            Self::Photo { crop, brightness, .. } => {
                (scale(crop.photo.mean_top, *brightness), scale(crop.photo.mean_bottom, *brightness))
            }
        }
    }
}

/// The table's top.
#[derive(Debug, Clone)]
pub enum TableSurface {
    /// A v1 procedural style (sRGB palette).
    Procedural(TableStyle),
    /// A photograph laid on the table: `metres_per_unit` of table per crop width, rotated by
    /// `angle_rad`, mirror-tiled.
    Photo { crop: PhotoCrop, metres_per_unit: f32, angle_rad: f32, offset: [f32; 2] },
}

impl TableSurface {
    /// Linear albedo at world `(x, z)` on the table; `px_per_m` is how many image pixels a
    /// metre of table spans there (for the photo's level of detail).
    pub fn albedo(&self, x: f32, z: f32, px_per_m: f32) -> Rgb {
        match self {
            Self::Procedural(style) => linear(style.albedo(x, z)),
            Self::Photo { crop, metres_per_unit, angle_rad, offset } => {
                let (s, c) = angle_rad.sin_cos();
                let (u, v) = (c * x + s * z, -s * x + c * z);
                crop.sample_at(u / metres_per_unit + offset[0], v / metres_per_unit + offset[1], px_per_m * metres_per_unit)
            }
        }
    }

    /// Mean albedo (linear), for the ambient light bounced off the table.
    fn mean(&self) -> Rgb {
        match self {
            Self::Procedural(style) => {
                let mut sum = [0.0f32; 3];
                for i in 0..16 {
                    let c = linear(style.albedo(i as f32 * 0.137, i as f32 * 0.071));
                    for k in 0..3 {
                        sum[k] += c[k] / 16.0;
                    }
                }
                sum
            }
            Self::Photo { crop, .. } => crop.photo.mean,
        }
    }
}

/// How a surface reflects, beyond its albedo (the v2 shading model: Lambert + normalised
/// Blinn–Phong + a Fresnel-weighted reflection of the backdrop, optionally metallic, brushed,
/// see-through or self-lit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finish {
    pub specular: f32,
    pub shininess: f32,
    /// Reflectance of the environment at normal incidence (Schlick's F0).
    pub reflect: f32,
    /// Metal: highlights and reflections take the albedo's colour, little diffuse light.
    pub metal: bool,
    /// 0..1: highlights streaked along the texture's `u` (brushed metal).
    pub brushed: f32,
    /// 0..1: how much of the backdrop shows through (glass, clear plastic).
    pub transmit: f32,
    /// Self-lit radiance factor (screens).
    pub emissive: f32,
}

impl Finish {
    pub const MATTE: Self =
        Self { specular: 0.05, shininess: 8.0, reflect: 0.0, metal: false, brushed: 0.0, transmit: 0.0, emissive: 0.0 };

    fn plastic<R: Rng + ?Sized>(rng: &mut R) -> Self {
        Self { specular: rng.random_range(0.15..0.45), shininess: rng.random_range(20.0..80.0), reflect: 0.04, ..Self::MATTE }
    }

    fn glossy_ceramic<R: Rng + ?Sized>(rng: &mut R) -> Self {
        if rng.random_bool(0.2) {
            // Stoneware, unglazed.
            return Self { specular: 0.08, shininess: 10.0, ..Self::MATTE };
        }
        Self {
            specular: rng.random_range(0.4..0.9),
            shininess: rng.random_range(60.0..300.0),
            reflect: rng.random_range(0.04..0.1),
            ..Self::MATTE
        }
    }

    fn metal<R: Rng + ?Sized>(rng: &mut R, brushed: bool) -> Self {
        Self {
            specular: rng.random_range(0.6..1.0),
            shininess: if brushed { rng.random_range(20.0..60.0) } else { rng.random_range(80.0..300.0) },
            reflect: rng.random_range(0.4..0.8),
            metal: true,
            brushed: if brushed { rng.random_range(0.5..1.0) } else { 0.0 },
            ..Self::MATTE
        }
    }

    fn glass<R: Rng + ?Sized>(rng: &mut R, clear: bool) -> Self {
        Self {
            specular: rng.random_range(0.6..1.0),
            shininess: rng.random_range(100.0..400.0),
            reflect: rng.random_range(0.05..0.12),
            transmit: if clear { rng.random_range(0.55..0.85) } else { rng.random_range(0.2..0.5) },
            ..Self::MATTE
        }
    }

    fn screen<R: Rng + ?Sized>(rng: &mut R) -> Self {
        Self { specular: 0.5, shininess: 150.0, reflect: 0.05, emissive: rng.random_range(0.6..2.0), ..Self::MATTE }
    }
}

/// A photograph printed on one part: the crop, and the band of the part's `v` texture
/// coordinate it covers (`u` runs once or twice around).
#[derive(Debug, Clone)]
pub struct Print {
    pub crop: PhotoCrop,
    pub v_range: (f32, f32),
    pub u_repeat: f32,
    /// Screens: the photo fills the display inside its bezel (uv of the unit square).
    pub screen: bool,
}

impl Print {
    /// Linear colour of the print at texture coordinates `uv`, or `None` outside it (a screen's
    /// bezel).
    pub fn albedo(&self, uv: [f32; 2], px_per_unit: f32) -> Option<Rgb> {
        let [u, v] = uv;
        if self.screen {
            if !((0.04..0.96).contains(&u) && (0.06..0.94).contains(&v)) {
                return None;
            }
            return Some(self.crop.sample_at((u - 0.04) / 0.92, 1.0 - (v - 0.06) / 0.88, px_per_unit));
        }
        let (v0, v1) = self.v_range;
        let t = (v1 - v) / (v1 - v0).max(1e-6);
        Some(self.crop.sample_at(u * self.u_repeat, t, px_per_unit / self.u_repeat.max(1e-3)))
    }
}

/// The v2 look of one object, per part.
#[derive(Debug, Clone)]
pub struct ObjectLook {
    pub finishes: [Finish; Part::COUNT],
    pub prints: [Option<Print>; Part::COUNT],
}

impl ObjectLook {
    pub fn finish(&self, part: Part) -> &Finish {
        &self.finishes[part.index()]
    }

    pub fn print(&self, part: Part) -> Option<&Print> {
        self.prints[part.index()].as_ref()
    }
}

/// The v2 look of a scene: backdrop, table, light and every object's finish and prints (in the
/// order of `scene.objects`).
#[derive(Debug, Clone)]
pub struct SceneLook {
    pub backdrop: Backdrop,
    pub table: TableSurface,
    pub table_finish: Finish,
    pub lighting: Lighting,
    pub objects: Vec<ObjectLook>,
}

/// The `v` range of a part's texture coordinates on a mesh (`None` if the part is absent).
pub fn part_v_range(corner_uv: &[[[f32; 2]; 3]], parts: &[Part], part: Part) -> Option<(f32, f32)> {
    let mut range: Option<(f32, f32)> = None;
    for (uv, p) in corner_uv.iter().zip(parts) {
        if *p == part {
            for c in uv {
                let r = range.get_or_insert((c[1], c[1]));
                *r = (r.0.min(c[1]), r.1.max(c[1]));
            }
        }
    }
    range.filter(|r| r.1 > r.0)
}

fn photo_print<R: Rng + ?Sized>(
    bank: &PhotoBank,
    mesh_uv: (&[[[f32; 2]; 3]], &[Part]),
    part: Part,
    aspect: f32,
    rng: &mut R,
) -> Option<Print> {
    let v_range = part_v_range(mesh_uv.0, mesh_uv.1, part)?;
    let u_repeat = if rng.random_bool(0.5) { 1.0 } else { 2.0 };
    let crop = PhotoCrop::sample(bank.pick(rng), aspect / u_repeat, rng);
    Some(Print { crop, v_range, u_repeat, screen: false })
}

fn screen_print<R: Rng + ?Sized>(bank: &PhotoBank, aspect: f32, rng: &mut R) -> Print {
    Print { crop: PhotoCrop::sample(bank.pick(rng), aspect, rng), v_range: (0.0, 1.0), u_repeat: 1.0, screen: true }
}

/// Base materials (albedo patterns, sRGB) for a clutter object of `kind`.
pub fn clutter_style<R: Rng + ?Sized>(kind: &str, rng: &mut R) -> ObjectStyle {
    let body = match kind {
        "fruit" => match rng.random_range(0..5) {
            0 => hsv(rng.random_range(0.97..1.03), rng.random_range(0.6..0.9), rng.random_range(0.45..0.8)),
            1 => hsv(rng.random_range(0.07..0.1), 0.85, rng.random_range(0.75..0.95)),
            2 => hsv(rng.random_range(0.13..0.17), 0.8, rng.random_range(0.75..0.95)),
            3 => hsv(rng.random_range(0.22..0.3), 0.7, rng.random_range(0.45..0.8)),
            _ => random_color(rng, (0.5, 0.9), (0.3, 0.8)),
        },
        "plant" => hsv(rng.random_range(0.02..0.1), rng.random_range(0.3..0.7), rng.random_range(0.35..0.75)),
        "plate" | "saucer" => {
            if rng.random_bool(0.6) {
                let w = rng.random_range(0.85..0.97);
                [w, w, w * rng.random_range(0.96..1.0)]
            } else {
                random_color(rng, (0.1, 0.7), (0.4, 0.9))
            }
        }
        "spoon" | "fork" => [0.72, 0.72, 0.74],
        "phone" | "remote" | "keyboard" => {
            if rng.random_bool(0.6) { [0.06, 0.06, 0.07] } else { random_color(rng, (0.0, 0.4), (0.2, 0.9)) }
        }
        "glass" => [0.85, 0.88, 0.9],
        "cable" => if rng.random_bool(0.6) { [0.05, 0.05, 0.05] } else { [0.9, 0.9, 0.9] },
        _ => random_color(rng, (0.1, 0.9), (0.2, 0.9)),
    };
    let accent = match kind {
        "plant" => hsv(rng.random_range(0.22..0.4), rng.random_range(0.5..0.9), rng.random_range(0.25..0.6)),
        "book" => mix(body, [1.0; 3], 0.6),
        _ => random_color(rng, (0.1, 0.8), (0.2, 0.9)),
    };
    let pattern = match kind {
        "fruit" => Pattern::Grain { seed: rng.random(), amount: 0.25 },
        "box" | "book" if rng.random_bool(0.5) => Pattern::Label { color: body, ink: accent, seed: rng.random() },
        _ => Pattern::Plain,
    };
    let mut materials: [Material; Part::COUNT] =
        std::array::from_fn(|_| Material { color: body, pattern, specular: 0.2, shininess: 20.0 });
    let keys = if rng.random_bool(0.7) { [0.08, 0.08, 0.09] } else { mix(body, [1.0; 3], 0.5) };
    materials[Part::Accent.index()] = Material { color: accent, pattern: Pattern::Plain, specular: 0.2, shininess: 20.0 };
    materials[Part::Keyboard.index()] =
        Material { color: body, pattern: Pattern::Keyboard { keys }, specular: 0.2, shininess: 20.0 };
    materials[Part::Screen.index()] = Material {
        color: [0.02; 3],
        pattern: Pattern::Display { bezel: [0.02; 3], content: [0.02; 3], seed: 0 },
        specular: 0.6,
        shininess: 60.0,
    };
    ObjectStyle::from_materials(materials)
}

/// The finishes and prints of one object: by category, or for clutter by kind.
pub fn object_look<R: Rng + ?Sized>(
    category: Option<Category>,
    kind: &str,
    mesh_uv: (&[[[f32; 2]; 3]], &[Part]),
    bank: Option<&PhotoBank>,
    rng: &mut R,
) -> ObjectLook {
    let mut finishes = [Finish::MATTE; Part::COUNT];
    let mut prints: [Option<Print>; Part::COUNT] = std::array::from_fn(|_| None);
    let set_all = |finishes: &mut [Finish; Part::COUNT], f: Finish| *finishes = [f; Part::COUNT];
    match category {
        Some(Category::Mug) | Some(Category::Bowl) => {
            set_all(&mut finishes, Finish::glossy_ceramic(rng));
            if let Some(bank) = bank.filter(|_| rng.random_bool(0.6)) {
                prints[Part::Label.index()] = photo_print(bank, mesh_uv, Part::Label, 2.5, rng);
                if category == Some(Category::Bowl) && rng.random_bool(0.4) {
                    prints[Part::Body.index()] = photo_print(bank, mesh_uv, Part::Body, 3.0, rng);
                }
            }
        }
        Some(Category::Can) => {
            set_all(&mut finishes, Finish::metal(rng, true));
            finishes[Part::Label.index()] = if rng.random_bool(0.7) { Finish::metal(rng, false) } else { Finish::plastic(rng) };
            if let Some(bank) = bank.filter(|_| rng.random_bool(0.75)) {
                prints[Part::Label.index()] = photo_print(bank, mesh_uv, Part::Label, 2.0, rng);
            }
        }
        Some(Category::Bottle) => {
            let clear = rng.random_bool(0.5);
            set_all(&mut finishes, Finish::glass(rng, clear));
            finishes[Part::Label.index()] = Finish::plastic(rng);
            finishes[Part::Accent.index()] = if rng.random_bool(0.4) { Finish::metal(rng, false) } else { Finish::plastic(rng) };
            if let Some(bank) = bank.filter(|_| rng.random_bool(0.75)) {
                prints[Part::Label.index()] = photo_print(bank, mesh_uv, Part::Label, 2.5, rng);
            }
        }
        Some(Category::Laptop) => {
            let shell = if rng.random_bool(0.5) { Finish::metal(rng, true) } else { Finish::plastic(rng) };
            set_all(&mut finishes, shell);
            finishes[Part::Keyboard.index()] = Finish { specular: 0.1, ..Finish::MATTE };
            finishes[Part::Screen.index()] = Finish::screen(rng);
            if let Some(bank) = bank.filter(|_| rng.random_bool(0.85)) {
                prints[Part::Screen.index()] = Some(screen_print(bank, 1.6, rng));
            }
        }
        Some(Category::Camera) => {
            set_all(&mut finishes, Finish::plastic(rng));
            finishes[Part::Body.index()] = Finish { specular: 0.1, shininess: 15.0, ..Finish::MATTE };
            let brushed = rng.random_bool(0.5);
            finishes[Part::Accent.index()] = Finish::metal(rng, brushed);
            finishes[Part::Glass.index()] = Finish { transmit: 0.0, ..Finish::glass(rng, false) };
            finishes[Part::Screen.index()] = Finish::screen(rng);
            if let Some(bank) = bank.filter(|_| rng.random_bool(0.5)) {
                prints[Part::Screen.index()] = Some(screen_print(bank, 1.4, rng));
            }
        }
        None => {
            let base = match kind {
                "spoon" | "fork" => {
                    let brushed = rng.random_bool(0.3);
                    Finish::metal(rng, brushed)
                }
                "plate" | "saucer" => Finish::glossy_ceramic(rng),
                "glass" => Finish::glass(rng, true),
                "fruit" => Finish { specular: 0.3, shininess: 40.0, ..Finish::MATTE },
                "plant" | "cable" => Finish { specular: 0.15, shininess: 20.0, ..Finish::MATTE },
                "book" | "box" => Finish { specular: 0.1, shininess: 15.0, ..Finish::MATTE },
                _ => Finish::plastic(rng),
            };
            set_all(&mut finishes, base);
            finishes[Part::Screen.index()] = Finish::screen(rng);
            if let Some(bank) = bank {
                if matches!(kind, "phone") && rng.random_bool(0.7) {
                    prints[Part::Screen.index()] = Some(screen_print(bank, 0.5, rng));
                }
                if matches!(kind, "book" | "box" | "plate") && rng.random_bool(0.6) {
                    prints[Part::Body.index()] = photo_print(bank, mesh_uv, Part::Body, 1.0, rng);
                }
            }
        }
    }
    ObjectLook { finishes, prints }
}

/// Options of [`sample_look`].
#[derive(Debug, Clone, PartialEq)]
pub struct LookConfig {
    /// Chance the backdrop is a photo (when there is a bank). Default 0.85.
    pub photo_backdrop: f64,
    /// Chance the table top is a photo (when there is a bank). Default 0.6.
    pub photo_table: f64,
    /// Directional lights per scene, inclusive. Default 1..=3.
    pub lights: (usize, usize),
    /// Colour temperatures, kelvin. Default 2700..6500.
    pub kelvin: (f32, f32),
}

impl Default for LookConfig {
    fn default() -> Self {
        Self { photo_backdrop: 0.85, photo_table: 0.6, lights: (1, 3), kelvin: (2700.0, 6500.0) }
    }
}

/// Draws the backdrop, table and light of a scene (objects' looks are drawn with them).
pub fn sample_look<R: Rng + ?Sized>(
    config: &LookConfig,
    bank: Option<&PhotoBank>,
    objects: Vec<ObjectLook>,
    rng: &mut R,
) -> SceneLook {
    let backdrop = match bank.filter(|_| rng.random_bool(config.photo_backdrop)) {
        Some(bank) => {
            let span = rng.random_range(1.2f32..2.6);
            Backdrop::Photo {
                crop: PhotoCrop::sample(bank.pick(rng), rng.random_range(1.2..1.8), rng),
                azimuth0_rad: rng.random_range(-std::f32::consts::PI..std::f32::consts::PI),
                span_rad: span,
                elevation0_rad: rng.random_range(0.0f32..0.35),
                brightness: rng.random_range(0.5..1.3),
            }
        }
        None => Backdrop::Wall(WallStyle::sample(rng)),
    };
    let table = match bank.filter(|_| rng.random_bool(config.photo_table)) {
        Some(bank) => TableSurface::Photo {
            crop: PhotoCrop::sample(bank.pick(rng), 1.0, rng),
            metres_per_unit: rng.random_range(0.3..1.6),
            angle_rad: rng.random_range(0.0..std::f32::consts::PI),
            offset: [rng.random(), rng.random()],
        },
        None => TableSurface::Procedural(TableStyle::sample(rng)),
    };
    let table_finish = if rng.random_bool(0.3) {
        // Varnish or laminate: a visible but modest sheen.
        Finish { specular: rng.random_range(0.05..0.2), shininess: rng.random_range(20.0..80.0), reflect: 0.02, ..Finish::MATTE }
    } else {
        Finish { specular: rng.random_range(0.02..0.15), shininess: 10.0, ..Finish::MATTE }
    };

    let count = rng.random_range(config.lights.0.max(1)..=config.lights.1.max(config.lights.0.max(1)));
    let mut lights = Vec::with_capacity(count);
    for k in 0..count {
        let elevation = rng.random_range(if k == 0 { 30.0f64..80.0 } else { 15.0..70.0 }).to_radians();
        let azimuth = rng.random_range(0.0..std::f64::consts::TAU);
        let kelvin = rng.random_range(config.kelvin.0..=config.kelvin.1.max(config.kelvin.0));
        let intensity = if k == 0 { rng.random_range(1.2f32..2.5) } else { rng.random_range(0.2f32..0.9) };
        lights.push(DirectionalLight {
            towards_light_in_world: Vector3::new(elevation.cos() * azimuth.cos(), elevation.sin(), elevation.cos() * azimuth.sin()),
            radiance: scale(kelvin_rgb(kelvin), intensity),
            kelvin,
            softness_px: if rng.random_bool(0.4) { rng.random_range(0.7..1.5) } else { rng.random_range(2.0..6.0) },
        });
    }
    let (sky, ground) = backdrop.sky_and_ground();
    let table_mean = table.mean();
    let ambient = rng.random_range(0.25f32..0.7);
    let lighting = Lighting {
        lights,
        sky: scale(sky, ambient),
        ground: scale(mix(ground, table_mean, 0.5), ambient * 0.6),
    };
    SceneLook { backdrop, table, table_finish, lighting, objects }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use std::sync::Arc;

    /// How many distinct photos a look's crops hold.
    fn photos_in_use(look: &SceneLook) -> usize {
        let mut seen: Vec<*const crate::synth::photos::Photo> = Vec::new();
        let mut add = |crop: &PhotoCrop| {
            let p = Arc::as_ptr(&crop.photo);
            if !seen.contains(&p) {
                seen.push(p);
            }
        };
        if let Backdrop::Photo { crop, .. } = &look.backdrop {
            add(crop);
        }
        if let TableSurface::Photo { crop, .. } = &look.table {
            add(crop);
        }
        for object in &look.objects {
            for print in object.prints.iter().flatten() {
                add(&print.crop);
            }
        }
        seen.len()
    }

    #[test]
    fn the_linear_table_follows_the_srgb_curve() {
        for i in 0..=1000 {
            let v = i as f32 / 1000.0;
            let exact = srgb_to_linear(v);
            assert!((linear([v; 3])[0] - exact).abs() < 2e-5, "{v}");
        }
    }

    #[test]
    fn kelvin_is_warm_to_cool_with_unit_luminance() {
        let warm = kelvin_rgb(2700.0);
        let daylight = kelvin_rgb(6500.0);
        let cool = kelvin_rgb(10000.0);
        assert!(warm[0] > warm[2] * 2.0, "{warm:?}");
        assert!((daylight[0] / daylight[2] - 1.0).abs() < 0.15, "{daylight:?}");
        assert!(cool[2] > cool[0], "{cool:?}");
        for c in [warm, daylight, cool] {
            let y = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
            assert!((y - 1.0).abs() < 1e-4);
        }
    }

    #[test]
    fn looks_use_photos_only_with_a_bank_and_ambient_follows_the_backdrop() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let config = LookConfig { photo_backdrop: 1.0, photo_table: 1.0, ..LookConfig::default() };
        let no_bank = sample_look(&config, None, Vec::new(), &mut rng);
        assert!(matches!(no_bank.backdrop, Backdrop::Wall(_)) && matches!(no_bank.table, TableSurface::Procedural(_)));
        assert_eq!(photos_in_use(&no_bank), 0);
        let blue = image::RgbImage::from_pixel(96, 64, image::Rgb([20, 40, 220]));
        let bank = PhotoBank::from_images(&[blue]).unwrap();
        for _ in 0..10 {
            let look = sample_look(&config, Some(&bank), Vec::new(), &mut rng);
            assert!(matches!(look.backdrop, Backdrop::Photo { .. }) && matches!(look.table, TableSurface::Photo { .. }));
            assert!(look.lighting.sky[2] > look.lighting.sky[0] * 5.0, "{:?}", look.lighting.sky);
            assert!((1..=3).contains(&look.lighting.lights.len()));
            for light in &look.lighting.lights {
                assert!((light.towards_light_in_world.norm() - 1.0).abs() < 1e-9 && light.towards_light_in_world.y > 0.2);
            }
            // Any direction of the backdrop is the photo's blue.
            let c = look.backdrop.radiance([0.3, 0.2, (1.0f32 - 0.13).sqrt()], 500.0);
            assert!(c[2] > 5.0 * c[0], "{c:?}");
        }
    }
}
