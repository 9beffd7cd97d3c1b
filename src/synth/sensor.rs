//! The camera and sensor of a v2 frame: what turns the rendered scene radiance (linear RGB) into
//! the 8-bit photo a phone, webcam or RGB-D sensor would have written — auto-exposure with an
//! exposure error, white-balance error, vignetting, defocus (whole-frame or depth of field),
//! motion blur, Poisson–Gaussian sensor noise, the sRGB curve and JPEG compression.
//!
//! Only the colour image passes through here: coord, depth and mask are the exact ground truth
//! of the same render and never change. Every parameter is drawn from the RNG passed in, so a
//! frame's look is fixed by its seed.

use image::RgbImage;
use rand::Rng;

use super::SynthError;
use super::photos::linear_to_srgb;
use super::render::uniforms8;
use super::texture::Rgb;
use crate::geometry::ImageSize;

/// The ranges the per-frame sensor parameters are drawn from.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Exposure error around auto-exposure, EV (stops). Default ±0.7.
    pub exposure_ev: f32,
    /// Mean linear luminance auto-exposure aims at. Default 0.2.
    pub target_luminance: f32,
    /// Largest white-balance gain error of red and blue against green. Default 0.12.
    pub white_balance: f32,
    /// Largest vignetting: relative light loss in the image corners. Default 0.45.
    pub vignetting: f32,
    /// Chance of a defocused frame (whole frame, or depth of field around a focus distance).
    /// Default 0.35.
    pub defocus_probability: f64,
    /// Defocus blur σ, pixels. Default 0.6..2.0.
    pub defocus_sigma_px: (f32, f32),
    /// Chance of camera-shake motion blur. Default 0.2.
    pub motion_blur_probability: f64,
    /// Length of the motion-blur streak, pixels. Default 1.5..7.
    pub motion_blur_px: (f32, f32),
    /// Shot-noise gain `a` (noise variance `a·x` on a linear signal `x`). Default 2e-4..4e-3.
    pub shot_noise: (f32, f32),
    /// Read-noise σ, linear units. Default 1e-3..6e-3.
    pub read_noise: (f32, f32),
    /// Chance the colour image went through JPEG. Default 0.6.
    pub jpeg_probability: f64,
    /// JPEG quality range. Default 55..=95.
    pub jpeg_quality: (u8, u8),
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            exposure_ev: 0.7,
            target_luminance: 0.2,
            white_balance: 0.12,
            vignetting: 0.45,
            defocus_probability: 0.35,
            defocus_sigma_px: (0.6, 2.0),
            motion_blur_probability: 0.2,
            motion_blur_px: (1.5, 7.0),
            shot_noise: (2e-4, 4e-3),
            read_noise: (1e-3, 6e-3),
            jpeg_probability: 0.6,
            jpeg_quality: (55, 95),
        }
    }
}

impl SensorConfig {
    /// No effect at all: exposure fixed at gain 1, no noise, blur, vignetting or JPEG (tests,
    /// galleries).
    pub fn clean() -> Self {
        Self {
            exposure_ev: 0.0,
            target_luminance: 0.0,
            white_balance: 0.0,
            vignetting: 0.0,
            defocus_probability: 0.0,
            defocus_sigma_px: (0.0, 0.0),
            motion_blur_probability: 0.0,
            motion_blur_px: (0.0, 0.0),
            shot_noise: (0.0, 0.0),
            read_noise: (0.0, 0.0),
            jpeg_probability: 0.0,
            jpeg_quality: (90, 90),
        }
    }

    pub fn validate(&self) -> Result<(), SynthError> {
        let ranges = [self.defocus_sigma_px, self.motion_blur_px, self.shot_noise, self.read_noise];
        let ok = ranges.iter().all(|&(a, b)| a.is_finite() && b.is_finite() && 0.0 <= a && a <= b)
            && [self.exposure_ev, self.target_luminance, self.white_balance, self.vignetting]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
            && self.white_balance < 1.0
            && self.vignetting < 1.0
            && self.defocus_sigma_px.1 <= 8.0
            && self.motion_blur_px.1 <= 32.0
            && [self.defocus_probability, self.motion_blur_probability, self.jpeg_probability]
                .iter()
                .all(|p| (0.0..=1.0).contains(p))
            && (1..=100).contains(&self.jpeg_quality.0)
            && self.jpeg_quality.0 <= self.jpeg_quality.1
            && self.jpeg_quality.1 <= 100;
        if ok { Ok(()) } else { Err(SynthError::InvalidConfig(format!("sensor settings out of range: {self:?}"))) }
    }
}

/// What [`develop`] drew for a frame (recorded so a frame's look can be told).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensorDraw {
    pub exposure_gain: f32,
    pub white_balance: [f32; 3],
    pub vignetting: f32,
    /// Defocus σ (pixels) and, for depth of field, the focus distance (metres).
    pub defocus_sigma_px: f32,
    pub focus_m: Option<f32>,
    pub motion_blur_px: f32,
    pub shot_noise: f32,
    pub read_noise: f32,
    pub jpeg_quality: Option<u8>,
}

fn range<R: Rng + ?Sized>(rng: &mut R, (a, b): (f32, f32)) -> f32 {
    if b > a { rng.random_range(a..=b) } else { a }
}

/// Separable Gaussian blur of a linear image, edges clamped.
fn gaussian_blur(image: &[Rgb], size: ImageSize, sigma: f32) -> Vec<Rgb> {
    if sigma <= 0.05 {
        return image.to_vec();
    }
    let radius = (sigma * 3.0).ceil() as i64;
    let mut kernel: Vec<f32> = (-radius..=radius).map(|d| (-(d * d) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    let (w, h) = (size.width as i64, size.height as i64);
    let pass = |src: &[Rgb], horizontal: bool| -> Vec<Rgb> {
        let mut out = vec![[0.0f32; 3]; src.len()];
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0.0f32; 3];
                for (j, k) in kernel.iter().enumerate() {
                    let d = j as i64 - radius;
                    let (sx, sy) = if horizontal { ((x + d).clamp(0, w - 1), y) } else { (x, (y + d).clamp(0, h - 1)) };
                    let p = src[(sy * w + sx) as usize];
                    for c in 0..3 {
                        acc[c] += k * p[c];
                    }
                }
                out[(y * w + x) as usize] = acc;
            }
        }
        out
    };
    pass(&pass(image, true), false)
}

/// A straight streak of `length` pixels at angle `angle` (radians): the mean of samples along it.
fn motion_blur(image: &[Rgb], size: ImageSize, length: f32, angle: f32) -> Vec<Rgb> {
    let taps = (length.ceil() as usize).max(1) + 1;
    let (dx, dy) = (angle.cos() * length, angle.sin() * length);
    let (w, h) = (size.width as i64, size.height as i64);
    let mut out = vec![[0.0f32; 3]; image.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f32; 3];
            for t in 0..taps {
                let f = t as f32 / (taps - 1) as f32 - 0.5;
                // Nearest pixel without a libm call (shifted into positive range first).
                let sx = (x as f32 + f * dx + 65536.5) as i64 - 65536;
                let sy = (y as f32 + f * dy + 65536.5) as i64 - 65536;
                let p = image[(sy.clamp(0, h - 1) * w + sx.clamp(0, w - 1)) as usize];
                for c in 0..3 {
                    acc[c] += p[c];
                }
            }
            out[(y * w + x) as usize] = acc.map(|v| v / taps as f32);
        }
    }
    out
}

/// Approximately standard normal from four uniforms (Irwin–Hall, rescaled).
fn normal4(u: &[f32]) -> f32 {
    (u[0] + u[1] + u[2] + u[3] - 2.0) * 3f32.sqrt()
}

/// Linear → sRGB 8-bit through a table (14 bits of linear input).
fn encode_lut() -> &'static [u8] {
    static LUT: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    LUT.get_or_init(|| {
        (0..=ENCODE_STEPS).map(|i| (linear_to_srgb(i as f32 / ENCODE_STEPS as f32) * 255.0).round() as u8).collect()
    })
}

const ENCODE_STEPS: usize = 16383;

/// Develops the rendered radiance (`linear`, row-major, `size`) into the frame's colour image.
/// `depth_m` is the render's depth (`INFINITY` off surfaces), for the depth of field.
pub fn develop<R: Rng + ?Sized>(
    linear: &[Rgb],
    depth_m: &[f32],
    size: ImageSize,
    config: &SensorConfig,
    rng: &mut R,
) -> Result<(RgbImage, SensorDraw), SynthError> {
    config.validate()?;
    let n = size.area();
    if linear.len() != n || depth_m.len() != n {
        return Err(SynthError::InvalidConfig("sensor input buffers do not match the image size".into()));
    }
    // Auto-exposure on the mean luminance, then the exposure error.
    let ev = if config.exposure_ev > 0.0 { rng.random_range(-config.exposure_ev..=config.exposure_ev) } else { 0.0 };
    let exposure_gain = if config.target_luminance > 0.0 {
        let mean: f64 =
            linear.iter().map(|p| f64::from(0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])).sum::<f64>() / n as f64;
        (config.target_luminance / (mean as f32).max(1e-4)).clamp(0.25, 8.0) * 2f32.powf(ev)
    } else {
        2f32.powf(ev)
    };
    let wb = config.white_balance;
    let white_balance = if wb > 0.0 {
        [1.0 + rng.random_range(-wb..=wb), 1.0, 1.0 + rng.random_range(-wb..=wb)]
    } else {
        [1.0; 3]
    };
    let vignetting = if config.vignetting > 0.0 { rng.random_range(0.0..=config.vignetting) } else { 0.0 };

    let mut image: Vec<Rgb> = linear.iter().map(|p| std::array::from_fn(|c| p[c] * exposure_gain * white_balance[c])).collect();

    // Optics: defocus (half the time whole-frame, half depth of field), camera shake.
    let (mut defocus_sigma_px, mut focus_m) = (0.0, None);
    if rng.random_bool(config.defocus_probability) {
        defocus_sigma_px = range(rng, config.defocus_sigma_px);
        let blurred = gaussian_blur(&image, size, defocus_sigma_px);
        if rng.random_bool(0.5) {
            image = blurred;
        } else {
            // Focus on the surface at a random image point near the centre; blur grows with the
            // relative distance from it (background, at infinity, is fully blurred).
            let (w, h) = (size.width as usize, size.height as usize);
            let at = |fx: f32, fy: f32| depth_m[(fy * (h - 1) as f32) as usize * w + (fx * (w - 1) as f32) as usize];
            let focus = (0..8)
                .map(|_| at(rng.random_range(0.3..0.7), rng.random_range(0.3..0.7)))
                .find(|d| d.is_finite())
                .unwrap_or(1.0);
            let sharpness = rng.random_range(1.5f32..4.0);
            for (i, p) in image.iter_mut().enumerate() {
                let d = depth_m[i];
                let t = if d.is_finite() { ((1.0 - focus / d).abs() * sharpness).min(1.0) } else { 1.0 };
                for c in 0..3 {
                    p[c] += (blurred[i][c] - p[c]) * t;
                }
            }
            focus_m = Some(focus);
        }
    }
    let mut motion_blur_px = 0.0;
    if rng.random_bool(config.motion_blur_probability) {
        motion_blur_px = range(rng, config.motion_blur_px);
        let angle = rng.random_range(0.0..std::f32::consts::PI);
        image = motion_blur(&image, size, motion_blur_px, angle);
    }

    // Vignetting, then Poisson–Gaussian noise on the exposed signal, then the sRGB curve.
    let shot_noise = range(rng, config.shot_noise);
    let read_noise = range(rng, config.read_noise);
    let (w, h) = (size.width as f32, size.height as f32);
    let r_max2 = (w * w + h * h) / 4.0;
    let lut = encode_lut();
    let mut rgb = vec![0u8; 3 * n];
    for (i, p) in image.iter().enumerate() {
        let (x, y) = ((i % size.width as usize) as f32 - w / 2.0, (i / size.width as usize) as f32 - h / 2.0);
        let falloff = 1.0 - vignetting * ((x * x + y * y) / r_max2);
        let noisy = shot_noise > 0.0 || read_noise > 0.0;
        let u = if noisy { uniforms8(rng) } else { [0.5; 8] };
        let extra = if noisy { uniforms8(rng) } else { [0.5; 8] };
        let draws = [&u[0..4], &u[4..8], &extra[0..4]];
        for c in 0..3 {
            let signal = (p[c] * falloff).max(0.0);
            let sigma = (shot_noise * signal + read_noise * read_noise).sqrt();
            let v = signal + sigma * normal4(draws[c]);
            let index = (v.clamp(0.0, 1.0) * ENCODE_STEPS as f32 + 0.5) as usize;
            rgb[3 * i + c] = lut[index];
        }
    }
    let mut color = RgbImage::from_raw(size.width, size.height, rgb)
        .ok_or_else(|| SynthError::InvalidConfig("image buffer size mismatch".into()))?;

    let jpeg_quality = rng.random_bool(config.jpeg_probability).then(|| {
        let (a, b) = config.jpeg_quality;
        rng.random_range(a..=b)
    });
    if let Some(quality) = jpeg_quality {
        color = jpeg_round_trip(&color, quality)?;
    }
    let draw = SensorDraw {
        exposure_gain,
        white_balance,
        vignetting,
        defocus_sigma_px,
        focus_m,
        motion_blur_px,
        shot_noise,
        read_noise,
        jpeg_quality,
    };
    Ok((color, draw))
}

/// The image as a JPEG of `quality` would give it back.
pub fn jpeg_round_trip(image: &RgbImage, quality: u8) -> Result<RgbImage, SynthError> {
    let mut bytes = Vec::new();
    let encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    image
        .write_with_encoder(encoder)
        .map_err(|e| SynthError::InvalidConfig(format!("JPEG encoding failed: {e}")))?;
    let decoded = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .map_err(|e| SynthError::InvalidConfig(format!("JPEG decoding failed: {e}")))?;
    Ok(decoded.to_rgb8())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn flat(size: ImageSize, v: f32) -> Vec<Rgb> {
        vec![[v; 3]; size.area()]
    }

    #[test]
    fn clean_sensor_is_the_srgb_curve_of_the_input() {
        let size = ImageSize::new(16, 8);
        let linear: Vec<Rgb> = (0..size.area()).map(|i| [i as f32 / 128.0, 0.5, 0.0]).collect();
        let depth = vec![1.0; size.area()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (img, draw) = develop(&linear, &depth, size, &SensorConfig::clean(), &mut rng).unwrap();
        assert_eq!(draw.exposure_gain, 1.0);
        assert_eq!(draw.jpeg_quality, None);
        for (i, p) in img.pixels().enumerate() {
            let expected = (linear_to_srgb(linear[i][0]) * 255.0).round();
            assert!((f32::from(p[0]) - expected).abs() <= 1.0, "{i}: {} vs {expected}", p[0]);
            assert_eq!(p[2], 0);
        }
    }

    #[test]
    fn auto_exposure_brings_dark_and_bright_scenes_to_the_target() {
        let size = ImageSize::new(32, 24);
        let config = SensorConfig { exposure_ev: 0.0, ..SensorConfig::clean() };
        let config = SensorConfig { target_luminance: 0.2, ..config };
        let depth = vec![1.0; size.area()];
        // Within the gain limits (0.25..8): a dim and a bright scene.
        for v in [0.04, 0.6] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
            let (img, draw) = develop(&flat(size, v), &depth, size, &config, &mut rng).unwrap();
            assert!((draw.exposure_gain * v - 0.2).abs() < 1e-4, "{v}: {}", draw.exposure_gain);
            let expected = (linear_to_srgb(0.2) * 255.0).round() as u8;
            assert!(img.pixels().all(|p| p[1].abs_diff(expected) <= 1));
        }
    }

    #[test]
    fn noise_grows_with_the_signal_and_blur_keeps_the_mean() {
        let size = ImageSize::new(64, 64);
        let depth = vec![1.0; size.area()];
        let config = SensorConfig { shot_noise: (4e-3, 4e-3), read_noise: (1e-3, 1e-3), ..SensorConfig::clean() };
        let spread = |v: f32| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            let (img, _) = develop(&flat(size, v), &depth, size, &config, &mut rng).unwrap();
            let values: Vec<f32> = img.pixels().map(|p| linear_from_u8(p[1])).collect();
            let mean = values.iter().sum::<f32>() / values.len() as f32;
            let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / values.len() as f32;
            (mean, var.sqrt())
        };
        let (m_dark, s_dark) = spread(0.02);
        let (m_bright, s_bright) = spread(0.5);
        assert!(s_bright > 2.0 * s_dark, "{s_dark} {s_bright}");
        assert!((m_dark - 0.02).abs() < 0.005 && (m_bright - 0.5).abs() < 0.02, "{m_dark} {m_bright}");
        // Blur of a step keeps its mean and softens the edge.
        let step: Vec<Rgb> = (0..size.area()).map(|i| if i % 64 < 32 { [0.0; 3] } else { [1.0; 3] }).collect();
        for blurred in [gaussian_blur(&step, size, 1.5), motion_blur(&step, size, 6.0, 0.0)] {
            let mean_in: f32 = step.iter().map(|p| p[0]).sum();
            let mean_out: f32 = blurred.iter().map(|p| p[0]).sum();
            assert!((mean_in - mean_out).abs() / mean_in < 0.02);
            assert!(blurred[31][0] > 0.05 && blurred[32][0] < 0.95);
        }
    }

    fn linear_from_u8(v: u8) -> f32 {
        super::super::photos::srgb_to_linear(f32::from(v) / 255.0)
    }

    #[test]
    fn the_same_seed_develops_the_same_bytes_and_jpeg_stays_close() {
        let size = ImageSize::new(48, 32);
        let linear: Vec<Rgb> = (0..size.area()).map(|i| [(i % 48) as f32 / 48.0, (i / 48) as f32 / 32.0, 0.3]).collect();
        let depth: Vec<f32> = (0..size.area()).map(|i| if i % 3 == 0 { f32::INFINITY } else { 0.8 }).collect();
        let config = SensorConfig { defocus_probability: 1.0, motion_blur_probability: 1.0, jpeg_probability: 1.0, ..SensorConfig::default() };
        let run = |seed| develop(&linear, &depth, size, &config, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let (a, da) = run(4);
        let (b, _) = run(4);
        assert_eq!(a, b);
        assert!(da.jpeg_quality.is_some() && da.motion_blur_px > 0.0 && da.defocus_sigma_px > 0.0);
        let (c, _) = run(5);
        assert_ne!(a, c);
        let sharp = RgbImage::from_fn(48, 32, |x, y| image::Rgb([(x * 5) as u8, (y * 7) as u8, 90]));
        let back = jpeg_round_trip(&sharp, 90).unwrap();
        let err: f64 = sharp.as_raw().iter().zip(back.as_raw()).map(|(a, b)| f64::from(a.abs_diff(*b))).sum::<f64>()
            / sharp.as_raw().len() as f64;
        assert!(err < 3.0, "{err}");
        assert!(SensorConfig { jpeg_quality: (0, 50), ..SensorConfig::default() }.validate().is_err());
    }
}
