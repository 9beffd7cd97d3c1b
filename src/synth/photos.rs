//! Real photographs as textures of synthetic scenes (`msos synth --photos DIR`): the bank of
//! photos a data set draws from, and crops of them mapped onto backdrops, tables, labels, prints
//! and screens.
//!
//! A bank is every JPEG/PNG under a folder (recursively), in byte order of their relative paths,
//! each decoded once and kept in linear RGB at three resolutions (longest side ≤
//! [`PhotoBankConfig::max_side_px`], then halved twice) so that distant or small surfaces are
//! sampled from a coarser level instead of aliasing. The bank's fingerprint (FNV-1a over every
//! file's relative path and bytes) goes into `synth.json`: the same folder and seed give the same
//! data set, whatever the thread count.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::RgbImage;
use image::imageops::FilterType;
use rand::Rng;
use rayon::prelude::*;

use super::SynthError;
use super::texture::Rgb;
use crate::io::photo::is_photo_file_name;
use crate::io::IoError;

/// sRGB transfer function: encoded 0..1 → linear 0..1.
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 { v / 12.92 } else { ((v + 0.055) / 1.055).powf(2.4) }
}

/// Linear 0..1 → sRGB-encoded 0..1.
pub fn linear_to_srgb(v: f32) -> f32 {
    let v = v.clamp(0.0, 1.0);
    if v <= 0.003_130_8 { v * 12.92 } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 }
}

fn srgb_lut() -> &'static [f32; 256] {
    static LUT: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// One level of a photo: 8-bit sRGB, row-major (linearised per sample through a table: a bank
/// of a few hundred photos stays a few hundred MB).
#[derive(Clone)]
struct Level {
    width: u32,
    height: u32,
    pixels: Vec<[u8; 3]>,
}

impl Level {
    fn from_rgb8(image: &RgbImage) -> Self {
        Self { width: image.width(), height: image.height(), pixels: image.pixels().map(|p| p.0).collect() }
    }

    /// The next level: 2×2 box means (sRGB values, rounded), odd last rows and columns dropped.
    fn halved(&self) -> Self {
        let (w, h) = (self.width / 2, self.height / 2);
        let src = |x: u32, y: u32| self.pixels[(y * self.width + x) as usize];
        let mut pixels = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                let (a, b, c, d) = (src(2 * x, 2 * y), src(2 * x + 1, 2 * y), src(2 * x, 2 * y + 1), src(2 * x + 1, 2 * y + 1));
                pixels.push(std::array::from_fn(|k| {
                    ((u16::from(a[k]) + u16::from(b[k]) + u16::from(c[k]) + u16::from(d[k]) + 2) / 4) as u8
                }));
            }
        }
        Self { width: w, height: h, pixels }
    }

    fn linear_at(&self, index: usize) -> [f32; 3] {
        let lut = srgb_lut();
        let p = self.pixels[index];
        [lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]]
    }

    /// Bilinear sample (linear RGB) at continuous pixel coordinates (pixel centres at integers),
    /// clamped to the edge.
    fn bilinear(&self, x: f32, y: f32) -> Rgb {
        let (w, h) = (self.width as i64, self.height as i64);
        // Floor without a libm call (coordinates stay far above -65536).
        let (x0, y0) = ((x + 65536.0) as i64 - 65536, (y + 65536.0) as i64 - 65536);
        let (tx, ty) = (x - x0 as f32, y - y0 as f32);
        let at = |xi: i64, yi: i64| self.linear_at((yi.clamp(0, h - 1) * w + xi.clamp(0, w - 1)) as usize);
        let (a, b, c, d) = (at(x0, y0), at(x0 + 1, y0), at(x0, y0 + 1), at(x0 + 1, y0 + 1));
        std::array::from_fn(|k| {
            let top = a[k] + (b[k] - a[k]) * tx;
            let bottom = c[k] + (d[k] - c[k]) * tx;
            top + (bottom - top) * ty
        })
    }
}

/// A decoded photograph of the bank.
pub struct Photo {
    /// Path relative to the bank folder.
    pub name: String,
    levels: Vec<Level>,
    /// Mean linear colour of the whole photo, and of its top and bottom thirds (an environment's
    /// sky and ground light).
    pub mean: Rgb,
    pub mean_top: Rgb,
    pub mean_bottom: Rgb,
}

impl std::fmt::Debug for Photo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (w, h) = self.size();
        write!(f, "Photo({}, {w}x{h})", self.name)
    }
}

impl Photo {
    /// Builds the levels from a decoded image (already within the bank's size limit).
    pub fn from_image(name: &str, image: &RgbImage) -> Self {
        let mut levels = vec![Level::from_rgb8(image)];
        for _ in 0..2 {
            let last = &levels[levels.len() - 1];
            if last.width < 8 || last.height < 8 {
                break;
            }
            let half = last.halved();
            levels.push(half);
        }
        // Means from the coarsest level: the same to a fraction of a percent, 16× fewer pixels.
        let base = &levels[levels.len() - 1];
        let mean_of = |rows: std::ops::Range<u32>| {
            let mut sum = [0.0f64; 3];
            let mut n = 0u64;
            for y in rows {
                for x in 0..base.width {
                    let p = base.linear_at((y * base.width + x) as usize);
                    for k in 0..3 {
                        sum[k] += f64::from(p[k]);
                    }
                    n += 1;
                }
            }
            sum.map(|s| (s / n.max(1) as f64) as f32)
        };
        let third = (base.height / 3).max(1);
        let (mean, mean_top, mean_bottom) =
            (mean_of(0..base.height), mean_of(0..third), mean_of(base.height - third..base.height));
        Self { name: name.to_owned(), levels, mean, mean_top, mean_bottom }
    }

    /// Width and height of the full-resolution level.
    pub fn size(&self) -> (u32, u32) {
        (self.levels[0].width, self.levels[0].height)
    }

    /// Linear colour at normalised coordinates `(s, t)` ∈ [0, 1]² of the full photo (t down),
    /// from the level whose texels are closest to `texels_per_sample` full-resolution texels.
    pub fn sample(&self, s: f32, t: f32, texels_per_sample: f32) -> Rgb {
        let level = if texels_per_sample >= 4.0 {
            2
        } else if texels_per_sample >= 2.0 {
            1
        } else {
            0
        }
        .min(self.levels.len() - 1);
        let l = &self.levels[level];
        l.bilinear(s * l.width as f32 - 0.5, t * l.height as f32 - 0.5)
    }
}

/// Options of [`PhotoBank::load`].
#[derive(Debug, Clone, PartialEq)]
pub struct PhotoBankConfig {
    /// Photos are downscaled (never upscaled) so their longer side is at most this. Default 1024.
    pub max_side_px: u32,
    /// Photos whose shorter side is below this are refused as too small. Default 64.
    pub min_side_px: u32,
}

impl Default for PhotoBankConfig {
    fn default() -> Self {
        Self { max_side_px: 1024, min_side_px: 64 }
    }
}

/// The photographs a data set draws textures from.
#[derive(Debug, Clone)]
pub struct PhotoBank {
    /// The folder they came from.
    pub root: PathBuf,
    photos: Vec<Arc<Photo>>,
    /// FNV-1a 64 over every file's relative path and bytes, in bank order.
    pub fingerprint: u64,
}

impl PartialEq for PhotoBank {
    fn eq(&self, other: &Self) -> bool {
        self.fingerprint == other.fingerprint && self.photos.len() == other.photos.len()
    }
}

fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn collect_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), IoError> {
    let err = |source| IoError::Read { path: dir.to_path_buf(), source };
    for entry in std::fs::read_dir(dir).map_err(err)? {
        let entry = entry.map_err(err)?;
        let path = entry.path();
        let kind = entry.file_type().map_err(err)?;
        if kind.is_dir() {
            collect_files(&path, out)?;
        } else if (kind.is_file() || kind.is_symlink()) && is_photo_file_name(&path) {
            out.push(path);
        }
    }
    Ok(())
}

impl PhotoBank {
    /// Loads every `.jpg`, `.jpeg` and `.png` under `root` (recursively). A folder without
    /// photos, or a file that cannot be decoded, is an error naming it: a bank never silently
    /// shrinks.
    pub fn load(root: &Path, config: &PhotoBankConfig) -> Result<Self, SynthError> {
        if !root.is_dir() {
            return Err(SynthError::Io(IoError::Invalid {
                path: root.to_path_buf(),
                message: "is not a folder of photographs".into(),
            }));
        }
        let mut files = Vec::new();
        collect_files(root, &mut files)?;
        let mut named: Vec<(String, PathBuf)> = files
            .into_iter()
            .map(|p| (p.strip_prefix(root).unwrap_or(&p).to_string_lossy().replace('\\', "/"), p))
            .collect();
        named.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
        if named.is_empty() {
            return Err(SynthError::Io(IoError::Invalid {
                path: root.to_path_buf(),
                message: "holds no .jpg, .jpeg or .png files".into(),
            }));
        }
        let loaded: Vec<(Arc<Photo>, u64)> = named
            .par_iter()
            .map(|(name, path)| load_one(name, path, config))
            .collect::<Result<_, _>>()?;
        let mut fingerprint = FNV_OFFSET;
        for ((name, _), (_, file_hash)) in named.iter().zip(&loaded) {
            fingerprint = fnv1a(fingerprint, name.as_bytes());
            fingerprint = fnv1a(fingerprint, &file_hash.to_le_bytes());
        }
        Ok(Self { root: root.to_path_buf(), photos: loaded.into_iter().map(|(p, _)| p).collect(), fingerprint })
    }

    /// A bank of already decoded images (tests, examples), named `0`, `1`, …
    pub fn from_images(images: &[RgbImage]) -> Result<Self, SynthError> {
        if images.is_empty() {
            return Err(SynthError::InvalidConfig("a photo bank needs at least one photo".into()));
        }
        let mut fingerprint = FNV_OFFSET;
        let photos = images
            .iter()
            .enumerate()
            .map(|(i, image)| {
                fingerprint = fnv1a(fingerprint, image.as_raw());
                Arc::new(Photo::from_image(&i.to_string(), image))
            })
            .collect();
        Ok(Self { root: PathBuf::new(), photos, fingerprint })
    }

    pub fn len(&self) -> usize {
        self.photos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.photos.is_empty()
    }

    /// A photo drawn uniformly.
    pub fn pick<R: Rng + ?Sized>(&self, rng: &mut R) -> Arc<Photo> {
        Arc::clone(&self.photos[rng.random_range(0..self.photos.len())])
    }
}

fn load_one(name: &str, path: &Path, config: &PhotoBankConfig) -> Result<(Arc<Photo>, u64), SynthError> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let invalid = |message: String| SynthError::Io(IoError::Invalid { path: path.to_path_buf(), message });
    let format = crate::io::decode::photo_format(&bytes, path).map_err(SynthError::Io)?;
    let image = crate::io::decode::decode_image(&bytes, format, path).map_err(SynthError::Io)?;
    let image = image.to_rgb8();
    let (w, h) = image.dimensions();
    if w.min(h) < config.min_side_px {
        return Err(invalid(format!("{w}x{h} is too small for a photo texture (shorter side < {})", config.min_side_px)));
    }
    let long = w.max(h);
    let image = if long > config.max_side_px {
        let k = f64::from(config.max_side_px) / f64::from(long);
        let (nw, nh) = (((f64::from(w) * k).round() as u32).max(1), ((f64::from(h) * k).round() as u32).max(1));
        image::imageops::resize(&image, nw, nh, FilterType::Triangle)
    } else {
        image
    };
    Ok((Arc::new(Photo::from_image(name, &image)), fnv1a(FNV_OFFSET, &bytes)))
}

/// A rectangle of a photo, in normalised coordinates (`x0, y0, w, h` ∈ [0, 1]), optionally
/// mirrored, seen through a colour gain (prints and screens are rarely the photo's exact colours).
#[derive(Debug, Clone)]
pub struct PhotoCrop {
    pub photo: Arc<Photo>,
    pub rect: [f32; 4],
    pub mirror: bool,
    pub gain: Rgb,
}

impl PhotoCrop {
    /// A random crop covering 25–100 % of the photo's width with the given aspect (width /
    /// height, in the photo's pixels) where it fits.
    pub fn sample<R: Rng + ?Sized>(photo: Arc<Photo>, aspect: f32, rng: &mut R) -> Self {
        let (w, h) = photo.size();
        let photo_aspect = w as f32 / h as f32;
        let mut cw = rng.random_range(0.25f32..1.0);
        let mut ch = cw * photo_aspect / aspect.max(1e-3);
        if ch > 1.0 {
            cw /= ch;
            ch = 1.0;
        }
        let x0 = rng.random_range(0.0..=(1.0 - cw).max(0.0));
        let y0 = rng.random_range(0.0..=(1.0 - ch).max(0.0));
        let mirror = rng.random_bool(0.3);
        let g = rng.random_range(0.85f32..1.1);
        let gain = [g * rng.random_range(0.93..1.07), g, g * rng.random_range(0.93..1.07)];
        Self { photo, rect: [x0, y0, cw, ch], mirror, gain }
    }

    /// Linear colour at `(s, t)` ∈ [0, 1]² of the crop (t down); outside, mirror-repeated.
    /// `pixels_per_unit` is how many image pixels one unit of `s` spans on screen (for the level).
    pub fn sample_at(&self, s: f32, t: f32, screen_px_per_unit: f32) -> Rgb {
        let fold = |v: f32| {
            let m = v.rem_euclid(2.0);
            if m > 1.0 { 2.0 - m } else { m }
        };
        let (mut s, t) = (fold(s), fold(t));
        if self.mirror {
            s = 1.0 - s;
        }
        let [x0, y0, cw, ch] = self.rect;
        let texels_per_unit = cw * self.photo.size().0 as f32;
        let texels_per_sample = texels_per_unit / screen_px_per_unit.max(1e-3);
        let c = self.photo.sample(x0 + s * cw, y0 + t * ch, texels_per_sample);
        [c[0] * self.gain[0], c[1] * self.gain[1], c[2] * self.gain[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn gradient(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 255 / (w - 1)) as u8, (y * 255 / (h - 1)) as u8, 128]))
    }

    #[test]
    fn srgb_round_trips_and_the_lut_matches() {
        for i in 0..=255u32 {
            let v = i as f32 / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(v)) - v).abs() < 1e-5);
            assert_eq!(srgb_lut()[i as usize], srgb_to_linear(v));
        }
    }

    #[test]
    fn bank_loads_in_path_order_downscales_and_fingerprints_the_bytes() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        gradient(300, 200).save(dir.path().join("b.png")).unwrap();
        gradient(100, 80).save(dir.path().join("sub/a.jpg")).unwrap();
        std::fs::write(dir.path().join("notes.txt"), "not a photo").unwrap();
        let config = PhotoBankConfig { max_side_px: 150, min_side_px: 16 };
        let bank = PhotoBank::load(dir.path(), &config).unwrap();
        assert_eq!(bank.len(), 2);
        assert_eq!(bank.photos[0].name, "b.png");
        assert_eq!(bank.photos[1].name, "sub/a.jpg");
        assert_eq!(bank.photos[0].size(), (150, 100));
        assert_eq!(bank.photos[1].size(), (100, 80));
        let again = PhotoBank::load(dir.path(), &config).unwrap();
        assert_eq!(bank.fingerprint, again.fingerprint);
        // One changed byte changes the fingerprint.
        gradient(100, 81).save(dir.path().join("sub/a.jpg")).unwrap();
        assert_ne!(PhotoBank::load(dir.path(), &config).unwrap().fingerprint, bank.fingerprint);
    }

    #[test]
    fn bank_errors_name_the_folder_or_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let err = PhotoBank::load(dir.path(), &PhotoBankConfig::default()).unwrap_err().to_string();
        assert!(err.contains("no .jpg") && err.contains(&dir.path().display().to_string()), "{err}");
        std::fs::write(dir.path().join("broken.jpg"), b"\xff\xd8\xffnot really").unwrap();
        let err = PhotoBank::load(dir.path(), &PhotoBankConfig::default()).unwrap_err().to_string();
        assert!(err.contains("broken.jpg") && err.contains("not a readable JPEG"), "{err}");
        std::fs::remove_file(dir.path().join("broken.jpg")).unwrap();
        gradient(20, 20).save(dir.path().join("tiny.png")).unwrap();
        let err = PhotoBank::load(dir.path(), &PhotoBankConfig::default()).unwrap_err().to_string();
        assert!(err.contains("tiny.png") && err.contains("too small"), "{err}");
        let missing = dir.path().join("nowhere");
        assert!(PhotoBank::load(&missing, &PhotoBankConfig::default()).unwrap_err().to_string().contains("nowhere"));
    }

    #[test]
    fn crops_sample_the_photo_and_mirror_outside() {
        let photo = Arc::new(Photo::from_image("g", &gradient(256, 128)));
        let crop = PhotoCrop { photo: Arc::clone(&photo), rect: [0.0, 0.0, 1.0, 1.0], mirror: false, gain: [1.0; 3] };
        let left = crop.sample_at(0.02, 0.5, 256.0);
        let right = crop.sample_at(0.98, 0.5, 256.0);
        assert!(left[0] < 0.01 && right[0] > 0.9, "{left:?} {right:?}");
        // Mirror-repeat: just past the right edge looks like just inside it.
        let past = crop.sample_at(1.02, 0.5, 256.0);
        assert!((past[0] - right[0]).abs() < 1e-4);
        // Green follows t (down the photo).
        assert!(crop.sample_at(0.5, 0.9, 256.0)[1] > crop.sample_at(0.5, 0.1, 256.0)[1]);
        // Coarser levels for minified samples keep the mean.
        let coarse = crop.sample_at(0.5, 0.5, 32.0);
        let fine = crop.sample_at(0.5, 0.5, 256.0);
        assert!((coarse[0] - fine[0]).abs() < 0.05, "{coarse:?} {fine:?}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..50 {
            let c = PhotoCrop::sample(Arc::clone(&photo), rng.random_range(0.3..4.0), &mut rng);
            let [x0, y0, w, h] = c.rect;
            assert!(x0 >= 0.0 && y0 >= 0.0 && x0 + w <= 1.0 + 1e-6 && y0 + h <= 1.0 + 1e-6 && w > 0.0 && h > 0.0);
        }
    }
}
