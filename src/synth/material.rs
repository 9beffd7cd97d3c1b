//! Per-object materials: a colour, a procedural pattern and a specular response per [`Part`],
//! drawn per category so mugs look like ceramics, cans like printed aluminium, laptops like
//! laptops.

use rand::Rng;

use super::builder::Part;
use super::texture::{Pattern, Rgb, hsv, mix, random_color};
use crate::dataset::Category;

/// How one part of an object reflects light.
#[derive(Debug, Clone, Copy)]
pub struct Material {
    pub color: Rgb,
    pub pattern: Pattern,
    /// Blinn–Phong specular weight and exponent.
    pub specular: f32,
    pub shininess: f32,
}

impl Material {
    fn plain(color: Rgb, specular: f32, shininess: f32) -> Self {
        Self { color, pattern: Pattern::Plain, specular, shininess }
    }

    /// Albedo at texture coordinates `uv`.
    pub fn albedo(&self, uv: [f32; 2]) -> Rgb {
        self.pattern.apply(self.color, uv)
    }
}

/// The materials of one object, one per [`Part`].
#[derive(Debug, Clone)]
pub struct ObjectStyle {
    materials: [Material; Part::COUNT],
}

impl Part {
    /// Number of part kinds.
    pub const COUNT: usize = 10;

    /// Dense index of the part, for per-part tables.
    pub const fn index(self) -> usize {
        self as usize
    }
}

const ALUMINIUM: Rgb = [0.78, 0.78, 0.8];
const BLACK: Rgb = [0.06, 0.06, 0.07];

fn ceramic<R: Rng + ?Sized>(rng: &mut R) -> Rgb {
    if rng.random_bool(0.35) {
        let w = rng.random_range(0.82..0.95);
        [w, w, w * rng.random_range(0.95..1.0)]
    } else {
        random_color(rng, (0.3, 0.9), (0.25, 0.9))
    }
}

fn decoration<R: Rng + ?Sized>(rng: &mut R, base: Rgb) -> Pattern {
    let color =
        if rng.random_bool(0.5) { random_color(rng, (0.4, 1.0), (0.2, 0.95)) } else { mix(base, [1.0; 3], 0.7) };
    match rng.random_range(0..10) {
        0..=4 => Pattern::Plain,
        5 | 6 => Pattern::Bands { freq: rng.random_range(3.0..12.0), width: rng.random_range(0.1..0.4), color },
        7 => Pattern::Stripes { freq: rng.random_range(8.0..30.0f32).floor(), color },
        _ => Pattern::Dots {
            freq_u: rng.random_range(10.0..30.0f32).floor(),
            freq_v: rng.random_range(6.0..16.0),
            radius: rng.random_range(0.15..0.35),
            color,
        },
    }
}

fn label<R: Rng + ?Sized>(rng: &mut R) -> Pattern {
    let color = random_color(rng, (0.3, 1.0), (0.4, 1.0));
    let ink = if rng.random_bool(0.5) { random_color(rng, (0.5, 1.0), (0.1, 0.6)) } else { [0.95, 0.95, 0.95] };
    Pattern::Label { color, ink, seed: rng.random() }
}

impl ObjectStyle {
    /// Materials for an object of `category` (`None`: a distractor).
    pub fn sample<R: Rng + ?Sized>(category: Option<Category>, rng: &mut R) -> Self {
        let body = random_color(rng, (0.2, 0.9), (0.2, 0.9));
        let mut m = [Material::plain(body, 0.2, 20.0); Part::COUNT];
        let set = |m: &mut [Material; Part::COUNT], part: Part, material: Material| m[part.index()] = material;
        match category {
            Some(Category::Bottle) => {
                let glass = match rng.random_range(0..4) {
                    0 => [0.12, 0.32, 0.14],
                    1 => [0.32, 0.18, 0.07],
                    2 => [0.55, 0.7, 0.75],
                    _ => random_color(rng, (0.3, 0.9), (0.3, 0.9)),
                };
                set(&mut m, Part::Body, Material::plain(glass, 0.7, 60.0));
                set(
                    &mut m,
                    Part::Label,
                    Material { color: [1.0; 3], pattern: label(rng), specular: 0.15, shininess: 10.0 },
                );
                let cap =
                    if rng.random_bool(0.4) { [0.8, 0.68, 0.3] } else { random_color(rng, (0.3, 1.0), (0.2, 0.9)) };
                set(&mut m, Part::Accent, Material::plain(cap, 0.5, 30.0));
            }
            Some(Category::Can) => {
                let print = if rng.random_bool(0.6) {
                    label(rng)
                } else {
                    let c = random_color(rng, (0.5, 1.0), (0.5, 1.0));
                    decoration(rng, c)
                };
                let base = random_color(rng, (0.4, 1.0), (0.3, 1.0));
                set(&mut m, Part::Label, Material { color: base, pattern: print, specular: 0.5, shininess: 25.0 });
                set(&mut m, Part::Accent, Material::plain(ALUMINIUM, 0.8, 40.0));
            }
            Some(Category::Bowl) | Some(Category::Mug) => {
                let c = ceramic(rng);
                let pattern = decoration(rng, c);
                set(&mut m, Part::Body, Material { color: c, pattern, specular: 0.4, shininess: 35.0 });
                set(&mut m, Part::Handle, Material::plain(c, 0.4, 35.0));
                // Often a different glaze inside; always darker towards the bottom, which is
                // what tells a bowl seen from above from a dome.
                let inner = if rng.random_bool(0.35) { ceramic(rng) } else { c };
                set(
                    &mut m,
                    Part::Inner,
                    Material { color: inner, pattern: Pattern::Cavity, specular: 0.3, shininess: 35.0 },
                );
            }
            Some(Category::Laptop) => {
                let shell = match rng.random_range(0..4) {
                    0 => [0.75, 0.76, 0.78],
                    1 => [0.33, 0.34, 0.36],
                    2 => [0.1, 0.1, 0.11],
                    _ => mix(random_color(rng, (0.2, 0.5), (0.3, 0.7)), [0.5; 3], 0.5),
                };
                let keys = if rng.random_bool(0.7) { BLACK } else { mix(shell, [1.0; 3], 0.3) };
                set(&mut m, Part::Body, Material::plain(shell, 0.45, 30.0));
                set(
                    &mut m,
                    Part::Keyboard,
                    Material { color: shell, pattern: Pattern::Keyboard { keys }, specular: 0.3, shininess: 20.0 },
                );
                let content = hsv(rng.random(), rng.random_range(0.3..0.8), rng.random_range(0.3..0.8));
                set(
                    &mut m,
                    Part::Screen,
                    Material {
                        color: BLACK,
                        pattern: Pattern::Display { bezel: BLACK, content, seed: rng.random() },
                        specular: 0.6,
                        shininess: 60.0,
                    },
                );
            }
            Some(Category::Camera) => {
                let shell = match rng.random_range(0..10) {
                    0..=6 => [0.07, 0.07, 0.08],
                    7 | 8 => [0.7, 0.7, 0.72],
                    _ => random_color(rng, (0.4, 0.8), (0.3, 0.7)),
                };
                set(
                    &mut m,
                    Part::Body,
                    Material {
                        color: shell,
                        pattern: Pattern::Grain { seed: rng.random(), amount: 0.35 },
                        specular: 0.25,
                        shininess: 20.0,
                    },
                );
                set(
                    &mut m,
                    Part::Lens,
                    Material {
                        color: [0.09, 0.09, 0.1],
                        pattern: Pattern::Ridges { freq: rng.random_range(30.0..80.0) },
                        specular: 0.3,
                        shininess: 25.0,
                    },
                );
                let ring = if rng.random_bool(0.5) { [0.72, 0.72, 0.74] } else { [0.15, 0.15, 0.16] };
                set(&mut m, Part::Accent, Material::plain(ring, 0.7, 40.0));
                set(&mut m, Part::Glass, Material::plain([0.05, 0.06, 0.12], 1.0, 90.0));
                let detail = if rng.random_bool(0.5) { [0.85, 0.85, 0.85] } else { [0.7, 0.1, 0.08] };
                set(&mut m, Part::Detail, Material::plain(detail, 0.5, 40.0));
                set(
                    &mut m,
                    Part::Screen,
                    Material {
                        color: BLACK,
                        pattern: Pattern::Display {
                            bezel: shell,
                            content: random_color(rng, (0.2, 0.6), (0.2, 0.6)),
                            seed: rng.random(),
                        },
                        specular: 0.6,
                        shininess: 60.0,
                    },
                );
            }
            None => {
                let pattern = decoration(rng, body);
                set(
                    &mut m,
                    Part::Body,
                    Material { color: body, pattern, specular: rng.random_range(0.0..0.6), shininess: 20.0 },
                );
                set(&mut m, Part::Accent, Material::plain(random_color(rng, (0.2, 0.9), (0.2, 0.9)), 0.3, 20.0));
            }
        }
        Self { materials: m }
    }

    /// A style from explicit per-part materials (v2 clutter palettes).
    pub fn from_materials(materials: [Material; Part::COUNT]) -> Self {
        Self { materials }
    }

    pub fn material(&self, part: Part) -> &Material {
        &self.materials[part.index()]
    }
}
