//! The detection crop, written once and used by training (`msos crops`) and inference alike.
//!
//! A crop is a square window centred on the detection's 2D box, of side
//! `H_o = max(w, h) · (1 + CROP_MARGIN)` pixels, resampled to `P × P`. The window is **never
//! shifted** to stay inside the image: its centre carries geometry (the ray of the object
//! centre) and its side carries scale (`τ = H_o / P`, from which `Z = z_noce · f / τ`). Where the
//! window leaves the image it is padded with black pixels and an empty mask.
//!
//! Coordinates follow [`crate::geometry::camera`]: integer pixel coordinates are pixel centres.
//! A box covering columns `c0..=c1` spans `u ∈ [c0 − ½, c1 + ½]`, so its width is `c1 − c0 + 1`.
//! Crop pixel `(i, j)` (column, row) has its centre at image coordinates
//! `u = u_c − H_o/2 + (i + ½)·τ`, `v = v_c − H_o/2 + (j + ½)·τ`.
//!
//! The network input is float32 `[4, P, P]` (channels first): RGB in `[0, 1]` normalised by
//! [`RGB_MEAN`] / [`RGB_STD`] (ImageNet statistics), then the mask channel (0 or 1, not
//! normalised). Colour is sampled bilinearly, masks and label maps by nearest pixel.

use nalgebra::Point2;

/// Relative margin added around the box: `H_o = max(w, h) · (1 + CROP_MARGIN)`.
pub const CROP_MARGIN: f64 = 0.15;
/// Per-channel mean of RGB in `[0, 1]` subtracted before the network (ImageNet).
pub const RGB_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// Per-channel standard deviation of RGB in `[0, 1]` divided out before the network (ImageNet).
pub const RGB_STD: [f32; 3] = [0.229, 0.224, 0.225];
/// Channels of the network input: R, G, B, mask.
pub const INPUT_CHANNELS: usize = 4;

/// An axis-aligned 2D box in pixels, inclusive of the pixels at both ends:
/// columns `x_min..=x_max`, rows `y_min..=y_max`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PixelBox {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

impl PixelBox {
    /// Width in pixels (`x_max − x_min + 1`).
    pub fn width(&self) -> f64 {
        self.x_max - self.x_min + 1.0
    }
    /// Height in pixels (`y_max − y_min + 1`).
    pub fn height(&self) -> f64 {
        self.y_max - self.y_min + 1.0
    }
    /// Centre in image coordinates.
    pub fn center(&self) -> Point2<f64> {
        Point2::new((self.x_min + self.x_max) / 2.0, (self.y_min + self.y_max) / 2.0)
    }

    /// The tight box of the `true` pixels of a row-major mask, or `None` if it is empty.
    pub fn of_mask(mask: &[bool], width: u32) -> Option<Self> {
        let w = width as usize;
        if w == 0 {
            return None;
        }
        let mut bounds: Option<(usize, usize, usize, usize)> = None;
        for (index, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
            let (col, row) = (index % w, index / w);
            bounds = Some(match bounds {
                None => (col, row, col, row),
                Some((x0, y0, x1, y1)) => (x0.min(col), y0.min(row), x1.max(col), y1.max(row)),
            });
        }
        bounds.map(|(x0, y0, x1, y1)| Self { x_min: x0 as f64, y_min: y0 as f64, x_max: x1 as f64, y_max: y1 as f64 })
    }
}

/// Settings of the crop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropConfig {
    /// Side `P` of the square network input, in pixels.
    pub size_px: usize,
    /// Relative margin around the box (default [`CROP_MARGIN`]).
    pub margin: f64,
}

impl CropConfig {
    pub fn new(size_px: usize) -> Self {
        Self { size_px, margin: CROP_MARGIN }
    }
}

/// The square window of one crop in the image: where it is and how it maps pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropWindow {
    /// Window centre in image coordinates (the box centre).
    pub center_px: Point2<f64>,
    /// Window side `H_o` in image pixels.
    pub side_px: f64,
    /// Output side `P`.
    pub size_px: usize,
}

impl CropWindow {
    /// The window for a detection box. `None` for an empty or non-finite box.
    pub fn for_box(bbox: &PixelBox, config: &CropConfig) -> Option<Self> {
        let side_px = bbox.width().max(bbox.height()) * (1.0 + config.margin);
        let finite = [bbox.x_min, bbox.y_min, bbox.x_max, bbox.y_max].iter().all(|v| v.is_finite());
        (finite && side_px > 0.0 && config.size_px > 0).then(|| Self { center_px: bbox.center(), side_px, size_px: config.size_px })
    }

    /// `τ = H_o / P`: image pixels per crop pixel.
    pub fn tau(&self) -> f64 {
        self.side_px / self.size_px as f64
    }

    /// Image coordinates of the centre of crop pixel `(i, j)` (column, row).
    pub fn image_from_crop(&self, i: f64, j: f64) -> Point2<f64> {
        let tau = self.tau();
        let half = self.side_px / 2.0;
        Point2::new(self.center_px.x - half + (i + 0.5) * tau, self.center_px.y - half + (j + 0.5) * tau)
    }

    /// Crop coordinates (column, row, in crop pixels, centres at integers) of image point `(u, v)`.
    pub fn crop_from_image(&self, image_point: &Point2<f64>) -> Point2<f64> {
        let tau = self.tau();
        let half = self.side_px / 2.0;
        Point2::new(
            (image_point.x - self.center_px.x + half) / tau - 0.5,
            (image_point.y - self.center_px.y + half) / tau - 0.5,
        )
    }

    /// Resamples a row-major single-value map by nearest pixel; `outside` beyond the image.
    pub fn sample_nearest<T: Copy>(&self, map: &[T], width: u32, height: u32, outside: T) -> Vec<T> {
        let (columns, rows) = self.axis_taps(width, height);
        let w = width as usize;
        let mut out = Vec::with_capacity(self.size_px * self.size_px);
        for row in &rows {
            for column in &columns {
                out.push(match (column.nearest, row.nearest) {
                    (Some(x), Some(y)) => map[y * w + x],
                    _ => outside,
                });
            }
        }
        out
    }

    /// Where the crop's columns and rows sample an image of `width`×`height` pixels.
    /// `image_from_crop` is separable (column i samples at the same x in every row, row j at
    /// the same y in every column), so each axis's taps are computed once per crop.
    fn axis_taps(&self, width: u32, height: u32) -> (Vec<AxisTaps>, Vec<AxisTaps>) {
        let p = self.size_px;
        let columns = (0..p).map(|i| AxisTaps::new(self.image_from_crop(i as f64, 0.0).x, width)).collect();
        let rows = (0..p).map(|j| AxisTaps::new(self.image_from_crop(0.0, j as f64).y, height)).collect();
        (columns, rows)
    }
}

/// A cut crop: the network input and its window.
#[derive(Debug, Clone, PartialEq)]
pub struct Crop {
    pub window: CropWindow,
    /// `[4, P, P]` float32, channels first (see the module docs).
    pub input: Vec<f32>,
}

/// Cuts the crop of one detection from a row-major RGB image (`rgb.len() == 3·w·h`) and its
/// row-major mask (`mask.len() == w·h`). `None` for an empty box or inconsistent buffer sizes.
pub fn crop_detection(rgb: &[u8], mask: &[bool], width: u32, height: u32, bbox: &PixelBox, config: &CropConfig) -> Option<Crop> {
    let pixels = width as usize * height as usize;
    if rgb.len() != 3 * pixels || mask.len() != pixels {
        return None;
    }
    let window = CropWindow::for_box(bbox, config)?;
    let p = config.size_px;
    let plane = p * p;
    let (columns, rows) = window.axis_taps(width, height);
    let w = width as usize;
    let mut input = vec![0.0f32; INPUT_CHANNELS * plane];
    let (colour_planes, mask_plane) = input.split_at_mut(3 * plane);
    for (j, row) in rows.iter().enumerate() {
        for (i, column) in columns.iter().enumerate() {
            let colour = bilinear_rgb(rgb, w, column, row);
            let k = j * p + i;
            for c in 0..3 {
                colour_planes[c * plane + k] = (colour[c] / 255.0 - RGB_MEAN[c]) / RGB_STD[c];
            }
            let inside = matches!((column.nearest, row.nearest), (Some(x), Some(y)) if mask[y * w + x]);
            mask_plane[k] = if inside { 1.0 } else { 0.0 };
        }
    }
    Some(Crop { window, input })
}

/// Where one crop column (or row) samples the image along its axis: the two bilinear taps, the
/// weight of the second, and the nearest pixel (the mask's sample); `None` beyond the image.
#[derive(Debug, Clone, Copy)]
struct AxisTaps {
    low: Option<usize>,
    high: Option<usize>,
    high_weight: f32,
    nearest: Option<usize>,
}

impl AxisTaps {
    fn new(at: f64, extent: u32) -> Self {
        let inside = |v: f64| (v >= 0.0 && v < f64::from(extent)).then_some(v as usize);
        let low = at.floor();
        Self { low: inside(low), high: inside(low + 1.0), high_weight: (at - low) as f32, nearest: inside(at.round()) }
    }
}

/// Bilinear RGB of a row-major image `w` pixels wide at one column's and one row's taps, with
/// black beyond the image (the zero padding). Taps of zero weight are skipped.
fn bilinear_rgb(rgb: &[u8], w: usize, column: &AxisTaps, row: &AxisTaps) -> [f32; 3] {
    let (fx, fy) = (column.high_weight, row.high_weight);
    let taps = [
        (column.low, row.low, (1.0 - fx) * (1.0 - fy)),
        (column.high, row.low, fx * (1.0 - fy)),
        (column.low, row.high, (1.0 - fx) * fy),
        (column.high, row.high, fx * fy),
    ];
    let mut out = [0.0f32; 3];
    for (x, y, weight) in taps {
        let (Some(x), Some(y)) = (x, y) else { continue };
        if weight == 0.0 {
            continue;
        }
        let k = 3 * (y * w + x);
        for c in 0..3 {
            out[c] += weight * rgb[k + c] as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bbox(x0: f64, y0: f64, x1: f64, y1: f64) -> PixelBox {
        PixelBox { x_min: x0, y_min: y0, x_max: x1, y_max: y1 }
    }

    /// The nearest pixel's index as the per-pixel code took it.
    fn nearest_index(at: Point2<f64>, width: u32, height: u32) -> Option<usize> {
        let col = at.x.round();
        let row = at.y.round();
        (col >= 0.0 && row >= 0.0 && col < width as f64 && row < height as f64).then(|| row as usize * width as usize + col as usize)
    }

    /// The crop as it was cut before its sampling positions were made separable (2026-12-24):
    /// every pixel's position, taps and weights computed on their own.
    fn reference_crop(rgb: &[u8], mask: &[bool], width: u32, height: u32, window: &CropWindow) -> Vec<f32> {
        let p = window.size_px;
        let plane = p * p;
        let mut input = vec![0.0f32; INPUT_CHANNELS * plane];
        for j in 0..p {
            for i in 0..p {
                let at = window.image_from_crop(i as f64, j as f64);
                let (x0, y0) = (at.x.floor(), at.y.floor());
                let (fx, fy) = ((at.x - x0) as f32, (at.y - y0) as f32);
                let mut colour = [0.0f32; 3];
                for (dx, dy, weight) in [(0.0, 0.0, (1.0 - fx) * (1.0 - fy)), (1.0, 0.0, fx * (1.0 - fy)), (0.0, 1.0, (1.0 - fx) * fy), (1.0, 1.0, fx * fy)] {
                    let (col, row) = (x0 + dx, y0 + dy);
                    if weight == 0.0 || col < 0.0 || row < 0.0 || col >= width as f64 || row >= height as f64 {
                        continue;
                    }
                    let k = 3 * (row as usize * width as usize + col as usize);
                    for c in 0..3 {
                        colour[c] += weight * rgb[k + c] as f32;
                    }
                }
                let k = j * p + i;
                for c in 0..3 {
                    input[c * plane + k] = (colour[c] / 255.0 - RGB_MEAN[c]) / RGB_STD[c];
                }
                input[3 * plane + k] = if nearest_index(at, width, height).is_some_and(|idx| mask[idx]) { 1.0 } else { 0.0 };
            }
        }
        input
    }

    #[test]
    fn separable_sampling_is_bit_identical_to_per_pixel_sampling() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (w, h) = (97u32, 61u32);
        let rgb: Vec<u8> = (0..3 * w * h).map(|_| rng.random()).collect();
        let mask: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.5)).collect();
        for case in 0..200 {
            // Boxes inside, across the border and beyond it; sizes from a few pixels to more than the image.
            let (x0, y0) = (rng.random_range(-40.0..120.0), rng.random_range(-30.0..80.0));
            let (bw, bh) = (rng.random_range(0.0..130.0), rng.random_range(0.0..90.0));
            let bbox = PixelBox { x_min: x0, y_min: y0, x_max: x0 + bw, y_max: y0 + bh };
            let size_px = [1, 7, 32, 96, 128][case % 5];
            let config = CropConfig { size_px, margin: rng.random_range(0.0..0.5) };
            let crop = crop_detection(&rgb, &mask, w, h, &bbox, &config).unwrap();
            let reference = reference_crop(&rgb, &mask, w, h, &crop.window);
            assert!(crop.input.iter().zip(&reference).all(|(a, b)| a.to_bits() == b.to_bits()), "case {case}: {bbox:?} at {size_px} px");
            let ids: Vec<u32> = (0..w * h).collect();
            let nearest: Vec<u32> = (0..size_px * size_px)
                .map(|k| nearest_index(crop.window.image_from_crop((k % size_px) as f64, (k / size_px) as f64), w, h).map_or(u32::MAX, |i| ids[i]))
                .collect();
            assert_eq!(crop.window.sample_nearest(&ids, w, h, u32::MAX), nearest, "case {case}: nearest samples");
        }
    }

    #[test]
    fn window_maps_round_trip_and_tau() {
        let w = CropWindow::for_box(&bbox(100.0, 50.0, 199.0, 109.0), &CropConfig::new(64)).unwrap();
        assert!((w.side_px - 100.0 * 1.15).abs() < 1e-12);
        assert!((w.tau() - 115.0 / 64.0).abs() < 1e-12);
        for (i, j) in [(0.0, 0.0), (31.5, 31.5), (63.0, 10.0)] {
            let q = w.crop_from_image(&w.image_from_crop(i, j));
            assert!((q.x - i).abs() < 1e-9 && (q.y - j).abs() < 1e-9);
        }
        // The crop's centre is the box centre: the middle of the output lands on it.
        let c = w.image_from_crop(31.5, 31.5);
        assert!((c.x - 149.5).abs() < 1e-9 && (c.y - 79.5).abs() < 1e-9);
    }

    #[test]
    fn identity_crop_copies_pixels_and_pads_with_black() {
        // A 4x4 image whose box is the whole image, margin 0, P = 4: tau = 1, pixels copied exactly.
        let (w, h) = (4u32, 4u32);
        let rgb: Vec<u8> = (0..(w * h * 3)).map(|v| (v * 5 % 256) as u8).collect();
        let mask: Vec<bool> = (0..w * h).map(|k| k % 3 == 0).collect();
        let config = CropConfig { size_px: 4, margin: 0.0 };
        let crop = crop_detection(&rgb, &mask, w, h, &bbox(0.0, 0.0, 3.0, 3.0), &config).unwrap();
        for k in 0..16 {
            for c in 0..3 {
                let back = (crop.input[c * 16 + k] * RGB_STD[c] + RGB_MEAN[c]) * 255.0;
                assert!((back - rgb[3 * k + c] as f32).abs() < 1e-3);
            }
            assert_eq!(crop.input[3 * 16 + k], if mask[k] { 1.0 } else { 0.0 });
        }
        // A box at the image corner: the window is not shifted, the part outside is black / no mask.
        let crop = crop_detection(&rgb, &mask, w, h, &bbox(0.0, 0.0, 1.0, 1.0), &CropConfig { size_px: 4, margin: 1.0 }).unwrap();
        let black = (0.0 - RGB_MEAN[0]) / RGB_STD[0];
        assert_eq!(crop.input[0], black);
        assert_eq!(crop.input[3 * 16], 0.0);
        assert!((crop.window.center_px.x - 0.5).abs() < 1e-12);
    }

    #[test]
    fn rejects_inconsistent_buffers_and_empty_boxes() {
        let config = CropConfig::new(8);
        assert!(crop_detection(&[0; 11], &[false; 4], 2, 2, &bbox(0.0, 0.0, 1.0, 1.0), &config).is_none());
        assert!(CropWindow::for_box(&bbox(5.0, 5.0, 3.0, 3.0), &config).is_none());
        assert!(CropWindow::for_box(&bbox(f64::NAN, 0.0, 3.0, 3.0), &config).is_none());
    }

    #[test]
    fn mask_box_is_tight_and_inclusive() {
        let mut mask = vec![false; 20];
        mask[5 + 2] = true; // (2, 1)
        mask[5 * 3 + 4] = true; // (4, 3)
        let b = PixelBox::of_mask(&mask, 5).unwrap();
        assert_eq!((b.x_min, b.y_min, b.x_max, b.y_max), (2.0, 1.0, 4.0, 3.0));
        assert_eq!((b.width(), b.height()), (3.0, 3.0));
        assert!(PixelBox::of_mask(&[false; 4], 2).is_none());
    }
}
