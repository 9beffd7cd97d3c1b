//! Procedural textures: hashed value noise, and the table, wall and object surface patterns
//! built from it. Everything is a pure function of a position and a style drawn once per scene,
//! so a surface looks the same from every frame of a scene.

use rand::Rng;

pub type Rgb = [f32; 3];

/// A well-mixed 32-bit hash of two lattice coordinates and a seed.
fn hash(ix: i32, iy: i32, seed: u32) -> u32 {
    let mut h =
        (ix as u32).wrapping_mul(0x27d4_eb2d) ^ (iy as u32).wrapping_mul(0x1656_67b1) ^ seed.wrapping_mul(0x9e37_79b9);
    h ^= h >> 15;
    h = h.wrapping_mul(0x85eb_ca6b);
    h ^= h >> 13;
    h = h.wrapping_mul(0xc2b2_ae35);
    h ^ (h >> 16)
}

fn lattice(ix: i32, iy: i32, seed: u32) -> f32 {
    (hash(ix, iy, seed) >> 8) as f32 / (1u32 << 24) as f32
}

/// Smooth value noise in [0, 1), unit lattice spacing.
pub fn value_noise(x: f32, y: f32, seed: u32) -> f32 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i32, fy as i32);
    let (tx, ty) = (x - fx, y - fy);
    let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
    let a = lattice(ix, iy, seed);
    let b = lattice(ix + 1, iy, seed);
    let c = lattice(ix, iy + 1, seed);
    let d = lattice(ix + 1, iy + 1, seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Fractal sum of `octaves` noise layers, normalised to [0, 1).
pub fn fbm(x: f32, y: f32, octaves: u32, seed: u32) -> f32 {
    let (mut sum, mut amp, mut norm, mut freq) = (0.0, 1.0, 0.0, 1.0);
    for o in 0..octaves {
        sum += amp * value_noise(x * freq, y * freq, seed.wrapping_add(o * 7919));
        norm += amp;
        amp *= 0.5;
        freq *= 2.03;
    }
    sum / norm
}

pub fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

pub fn scale(c: Rgb, k: f32) -> Rgb {
    [c[0] * k, c[1] * k, c[2] * k]
}

/// A colour from hue (turns), saturation and value.
pub fn hsv(h: f32, s: f32, v: f32) -> Rgb {
    let h6 = h.rem_euclid(1.0) * 6.0;
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// A random colour with saturation and value in the given ranges.
pub fn random_color<R: Rng + ?Sized>(rng: &mut R, sat: (f32, f32), val: (f32, f32)) -> Rgb {
    hsv(rng.random(), rng.random_range(sat.0..=sat.1), rng.random_range(val.0..=val.1))
}

/// The table top's look, a function of the world position on the table (metres).
#[derive(Debug, Clone)]
pub enum TableStyle {
    Wood { light: Rgb, dark: Rgb, angle: f32, ring_freq: f32, seed: u32 },
    Tiles { a: Rgb, b: Rgb, grout: Rgb, size_m: f32, seed: u32 },
    Cloth { color: Rgb, weave_m: f32, seed: u32 },
    Marble { base: Rgb, vein: Rgb, seed: u32 },
    Plain { color: Rgb, seed: u32 },
}

impl TableStyle {
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let seed = rng.random();
        match rng.random_range(0..5) {
            0 | 1 => {
                let hue = rng.random_range(0.04..0.11);
                let light = hsv(hue, rng.random_range(0.35..0.65), rng.random_range(0.55..0.85));
                Self::Wood {
                    light,
                    dark: scale(light, rng.random_range(0.55..0.75)),
                    angle: rng.random_range(0.0..std::f32::consts::PI),
                    ring_freq: rng.random_range(25.0..70.0),
                    seed,
                }
            }
            2 => {
                let a = random_color(rng, (0.0, 0.4), (0.5, 0.95));
                let b = if rng.random_bool(0.5) { a } else { random_color(rng, (0.0, 0.4), (0.3, 0.9)) };
                Self::Tiles {
                    a,
                    b,
                    grout: random_color(rng, (0.0, 0.1), (0.3, 0.8)),
                    size_m: rng.random_range(0.08..0.3),
                    seed,
                }
            }
            3 => Self::Cloth {
                color: random_color(rng, (0.2, 0.8), (0.3, 0.85)),
                weave_m: rng.random_range(0.004..0.01),
                seed,
            },
            _ if rng.random_bool(0.5) => Self::Marble {
                base: random_color(rng, (0.0, 0.15), (0.75, 0.95)),
                vein: random_color(rng, (0.0, 0.2), (0.25, 0.5)),
                seed,
            },
            _ => Self::Plain { color: random_color(rng, (0.0, 0.6), (0.25, 0.9)), seed },
        }
    }

    /// Albedo at world `(x, z)` on the table.
    pub fn albedo(&self, x: f32, z: f32) -> Rgb {
        match *self {
            Self::Wood { light, dark, angle, ring_freq, seed } => {
                let (s, c) = angle.sin_cos();
                let (u, v) = (c * x + s * z, -s * x + c * z);
                let warp = fbm(u * 3.0, v * 40.0, 3, seed) * 4.0;
                let grain = (0.5 + 0.5 * ((v * ring_freq + warp) * std::f32::consts::TAU).sin()).powf(1.5);
                let plank = value_noise(v * 6.0, 0.5, seed ^ 0x55) * 0.15;
                scale(mix(light, dark, grain * 0.8), 1.0 - plank)
            }
            Self::Tiles { a, b, grout, size_m, seed } => {
                let (tu, tv) = (x / size_m, z / size_m);
                let (fu, fv) = (tu - tu.floor(), tv - tv.floor());
                let line = 0.04;
                if fu < line || fv < line {
                    return grout;
                }
                let checker = ((tu.floor() as i32 + tv.floor() as i32) & 1) == 0;
                let base = if checker { a } else { b };
                scale(base, 0.9 + 0.15 * fbm(x * 30.0, z * 30.0, 2, seed))
            }
            Self::Cloth { color, weave_m, seed } => {
                let w = ((x / weave_m).sin() * (z / weave_m).sin()).abs();
                let mottle = fbm(x * 8.0, z * 8.0, 3, seed);
                // Faint weave: a strong one aliases into moiré at table distances.
                scale(color, 0.78 + 0.06 * w + 0.22 * mottle)
            }
            Self::Marble { base, vein, seed } => {
                let t = fbm(x * 4.0, z * 4.0, 4, seed);
                let v = (((x + z) * 6.0 + t * 9.0).sin()).abs().powf(0.25);
                mix(vein, base, v)
            }
            Self::Plain { color, seed } => scale(color, 0.9 + 0.15 * fbm(x * 5.0, z * 5.0, 3, seed)),
        }
    }
}

/// The background behind the table, a function of the viewing ray's direction in the world
/// (so it stays put across the frames of a scene).
#[derive(Debug, Clone)]
pub struct WallStyle {
    pub top: Rgb,
    pub bottom: Rgb,
    pub stripes: Option<(Rgb, f32)>,
    pub seed: u32,
}

impl WallStyle {
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let top = random_color(rng, (0.0, 0.35), (0.45, 0.95));
        let bottom = scale(mix(top, random_color(rng, (0.0, 0.5), (0.3, 0.9)), 0.4), 0.8);
        let stripes =
            rng.random_bool(0.3).then(|| (random_color(rng, (0.0, 0.4), (0.4, 0.9)), rng.random_range(20.0..80.0)));
        Self { top, bottom, stripes, seed: rng.random() }
    }

    /// Colour along the world-frame direction (`y` up), unit length.
    pub fn color(&self, dir: [f32; 3]) -> Rgb {
        let elevation = dir[1].clamp(-1.0, 1.0).asin();
        let azimuth = dir[2].atan2(dir[0]);
        let t = (elevation / 0.6 + 0.5).clamp(0.0, 1.0);
        let mut c = mix(self.bottom, self.top, t);
        if let Some((color, freq)) = self.stripes
            && (azimuth * freq).sin() > 0.6
        {
            c = mix(c, color, 0.5);
        }
        scale(c, 0.85 + 0.2 * fbm(azimuth * 6.0, elevation * 6.0, 3, self.seed))
    }
}

/// A pattern on an object surface, in the part's texture coordinates.
#[derive(Debug, Clone, Copy)]
pub enum Pattern {
    Plain,
    /// Bands along `v` (height for revolved parts).
    Bands {
        freq: f32,
        width: f32,
        color: Rgb,
    },
    /// Stripes along `u` (around for revolved parts).
    Stripes {
        freq: f32,
        color: Rgb,
    },
    Dots {
        freq_u: f32,
        freq_v: f32,
        radius: f32,
        color: Rgb,
    },
    /// A printed label: a background with blocks of "text" and a logo band.
    Label {
        color: Rgb,
        ink: Rgb,
        seed: u32,
    },
    /// Keys and a touch pad on the unit square of a keyboard deck (v from the back).
    Keyboard {
        keys: Rgb,
    },
    /// A display with a bezel on the unit square (v from the hinge).
    Display {
        bezel: Rgb,
        content: Rgb,
        seed: u32,
    },
    /// Fine grooves along `v` (a lens grip ring).
    Ridges {
        freq: f32,
    },
    /// Fine mottled grain (leatherette, plastic).
    Grain {
        seed: u32,
        amount: f32,
    },
    /// A cavity's inside: darker towards the bottom (`v` = height, 0..1), a cheap stand-in
    /// for the ambient occlusion a real renderer would give.
    Cavity,
}

impl Pattern {
    /// Colour of a surface with base colour `base` at texture coordinates `uv`.
    pub fn apply(&self, base: Rgb, uv: [f32; 2]) -> Rgb {
        let [u, v] = uv;
        match *self {
            Self::Plain => base,
            Self::Bands { freq, width, color } => {
                if (v * freq).fract() < width {
                    color
                } else {
                    base
                }
            }
            Self::Stripes { freq, color } => {
                if ((u * freq).fract()) < 0.5 {
                    color
                } else {
                    base
                }
            }
            Self::Dots { freq_u, freq_v, radius, color } => {
                let (du, dv) = ((u * freq_u).fract() - 0.5, (v * freq_v).fract() - 0.5);
                if du * du + dv * dv < radius * radius { color } else { base }
            }
            Self::Label { color, ink, seed } => {
                let (cu, cv) = ((u * 24.0).floor() as i32, (v * 60.0).floor() as i32);
                let band = value_noise(0.5, v * 6.0, seed) > 0.62;
                if band {
                    return ink;
                }
                let text = lattice(cu, cv / 2, seed) > 0.72 && (u * 24.0).fract() > 0.15 && cv % 2 == 0;
                if text { mix(color, ink, 0.8) } else { color }
            }
            Self::Keyboard { keys } => {
                if (0.36..0.64).contains(&u) && (0.68..0.93).contains(&v) {
                    return scale(base, 0.85);
                }
                if (0.06..0.94).contains(&u) && (0.08..0.6).contains(&v) {
                    let (ku, kv) = ((u - 0.06) / 0.88 * 15.0, (v - 0.08) / 0.52 * 6.0);
                    if ku.fract() > 0.12 && kv.fract() > 0.15 {
                        return keys;
                    }
                }
                base
            }
            Self::Display { bezel, content, seed } => {
                if !((0.04..0.96).contains(&u) && (0.06..0.94).contains(&v)) {
                    return bezel;
                }
                let glow = 0.7 + 0.3 * fbm(u * 3.0, v * 3.0, 2, seed);
                let window = lattice((u * 4.0) as i32, (v * 3.0) as i32, seed) > 0.6;
                scale(if window { mix(content, [0.9, 0.9, 0.9], 0.6) } else { content }, glow)
            }
            Self::Ridges { freq } => scale(base, 0.7 + 0.3 * ((v * freq * std::f32::consts::TAU).sin() * 0.5 + 0.5)),
            Self::Grain { seed, amount } => scale(base, 1.0 - amount + amount * fbm(u * 80.0, v * 80.0, 2, seed)),
            Self::Cavity => scale(base, 0.4 + 0.6 * v.clamp(0.0, 1.0).powf(0.8)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_deterministic_bounded_and_continuous() {
        for i in 0..200 {
            let (x, y) = (i as f32 * 0.37 - 20.0, i as f32 * 0.11 + 3.0);
            let n = fbm(x, y, 4, 9);
            assert!((0.0..1.0).contains(&n));
            assert_eq!(n, fbm(x, y, 4, 9));
            assert!((value_noise(x, y, 1) - value_noise(x + 1e-4, y, 1)).abs() < 1e-2);
        }
    }

    #[test]
    fn hsv_primaries() {
        assert_eq!(hsv(0.0, 1.0, 1.0), [1.0, 0.0, 0.0]);
        let g = hsv(1.0 / 3.0, 1.0, 1.0);
        assert!((g[1] - 1.0).abs() < 1e-6 && g[0].abs() < 1e-5 && g[2].abs() < 1e-6);
        assert_eq!(hsv(0.5, 0.0, 0.25), [0.25, 0.25, 0.25]);
    }
}
