//! The detector/2 input: the image scaled by one factor on both axes (never stretched), placed
//! at the canvas's top-left corner, the rest padded with the normalisation mean (so the padding
//! is 0 in the network's input). Written once, for `msos crops` (training canvases) and
//! inference.
//!
//! Coordinates are continuous pixel coordinates (pixel `k` spans `[k, k + 1)`), in the image and
//! in the canvas alike; `canvas = image · scale`.

use image::imageops::FilterType;
use image::RgbImage;

use crate::pipeline::crop::{RGB_MEAN, RGB_STD};

/// The padding colour: the normalisation mean, rounded to bytes.
pub const PAD_RGB: [u8; 3] = [
    (RGB_MEAN[0] * 255.0 + 0.5) as u8,
    (RGB_MEAN[1] * 255.0 + 0.5) as u8,
    (RGB_MEAN[2] * 255.0 + 0.5) as u8,
];

/// Where an image sits in a detector canvas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    /// The image size, pixels.
    pub image_w: u32,
    pub image_h: u32,
    /// The scaled image inside the canvas (top-left), pixels.
    pub content_w: usize,
    pub content_h: usize,
    /// The canvas (the network input), pixels.
    pub canvas_w: usize,
    pub canvas_h: usize,
}

impl Letterbox {
    /// The longer image side scaled to `long_side`, the canvas padded up to multiples of
    /// `multiple` (inference: any size and aspect ratio).
    pub fn fit_long_side(image_w: u32, image_h: u32, long_side: usize, multiple: usize) -> Self {
        let scale = long_side as f64 / f64::from(image_w.max(image_h).max(1));
        Self::with_scale(image_w, image_h, scale, multiple)
    }

    /// The largest scale that fits the image in a `canvas_w × canvas_h` canvas (training).
    pub fn fit_canvas(image_w: u32, image_h: u32, canvas_w: usize, canvas_h: usize) -> Self {
        let scale = (canvas_w as f64 / f64::from(image_w.max(1))).min(canvas_h as f64 / f64::from(image_h.max(1)));
        let mut lb = Self::with_scale(image_w, image_h, scale, 1);
        lb.content_w = lb.content_w.min(canvas_w);
        lb.content_h = lb.content_h.min(canvas_h);
        lb.canvas_w = canvas_w;
        lb.canvas_h = canvas_h;
        lb
    }

    fn with_scale(image_w: u32, image_h: u32, scale: f64, multiple: usize) -> Self {
        let content = |side: u32| ((f64::from(side) * scale).round() as usize).max(1);
        let (content_w, content_h) = (content(image_w), content(image_h));
        let up = |n: usize| n.div_ceil(multiple.max(1)) * multiple.max(1);
        Self { image_w, image_h, content_w, content_h, canvas_w: up(content_w), canvas_h: up(content_h) }
    }

    /// Canvas pixels per image pixel, `(x, y)` (equal up to the rounding of the content size).
    pub fn scale(&self) -> (f64, f64) {
        (self.content_w as f64 / f64::from(self.image_w), self.content_h as f64 / f64::from(self.image_h))
    }

    /// The canvas RGB (row-major, 3 bytes a pixel): the image resized with a triangle filter
    /// whose support widens with the reduction (no aliasing when a 12-megapixel photo becomes
    /// 320 pixels wide), then padded with [`PAD_RGB`].
    pub fn canvas_rgb(&self, rgb: &[u8]) -> Vec<u8> {
        let (w, h) = (self.image_w, self.image_h);
        assert_eq!(rgb.len(), 3 * w as usize * h as usize, "RGB buffer does not match the letterbox's image size");
        let resized = if (self.content_w, self.content_h) == (w as usize, h as usize) {
            rgb.to_vec()
        } else {
            let image = RgbImage::from_raw(w, h, rgb.to_vec()).expect("buffer size checked above");
            image::imageops::resize(&image, self.content_w as u32, self.content_h as u32, FilterType::Triangle).into_raw()
        };
        let mut canvas: Vec<u8> = std::iter::repeat_n(PAD_RGB, self.canvas_w * self.canvas_h).flatten().collect();
        for row in 0..self.content_h {
            let src = &resized[3 * row * self.content_w..3 * (row + 1) * self.content_w];
            canvas[3 * row * self.canvas_w..3 * (row * self.canvas_w + self.content_w)].copy_from_slice(src);
        }
        canvas
    }

    /// The network input `[3, canvas_h, canvas_w]`: [`Letterbox::canvas_rgb`] normalised.
    pub fn input(&self, rgb: &[u8]) -> Vec<f32> {
        normalise_planar(&self.canvas_rgb(rgb), self.canvas_w, self.canvas_h)
    }

    /// The instance map of the canvas from an image-size map (nearest image pixel to each canvas
    /// pixel centre); `fill` outside the content.
    pub fn canvas_map(&self, map: &[u8], fill: u8) -> Vec<u8> {
        let (w, h) = (self.image_w as usize, self.image_h as usize);
        assert_eq!(map.len(), w * h, "map does not match the letterbox's image size");
        let (sx, sy) = self.scale();
        let mut out = vec![fill; self.canvas_w * self.canvas_h];
        let cols: Vec<usize> = (0..self.content_w).map(|i| nearest((i as f64 + 0.5) / sx, w)).collect();
        for j in 0..self.content_h {
            let row = nearest((j as f64 + 0.5) / sy, h);
            for (i, &col) in cols.iter().enumerate() {
                out[j * self.canvas_w + i] = map[row * w + col];
            }
        }
        out
    }
}

/// The pixel whose area holds the continuous coordinate `x` (clamped to `0..n`).
fn nearest(x: f64, n: usize) -> usize {
    (x.floor().max(0.0) as usize).min(n - 1)
}

/// Row-major RGB bytes to the normalised planar input `[3, h, w]`.
pub fn normalise_planar(rgb: &[u8], w: usize, h: usize) -> Vec<f32> {
    let plane = w * h;
    let mut out = vec![0.0f32; 3 * plane];
    for (k, px) in rgb.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * plane + k] = (f32::from(px[c]) / 255.0 - RGB_MEAN[c]) / RGB_STD[c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_side_fit_keeps_the_aspect_ratio_and_pads_to_the_multiple() {
        let lb = Letterbox::fit_long_side(640, 480, 320, 16);
        assert_eq!((lb.content_w, lb.content_h, lb.canvas_w, lb.canvas_h), (320, 240, 320, 240));
        let portrait = Letterbox::fit_long_side(3024, 4032, 320, 16);
        assert_eq!((portrait.content_w, portrait.content_h, portrait.canvas_w, portrait.canvas_h), (240, 320, 240, 320));
        let wide = Letterbox::fit_long_side(1920, 1080, 320, 16);
        assert_eq!((wide.content_w, wide.content_h, wide.canvas_w, wide.canvas_h), (320, 180, 320, 192));
        let (sx, sy) = wide.scale();
        assert!((sx - 320.0 / 1920.0).abs() < 1e-12 && (sy - 180.0 / 1080.0).abs() < 1e-12);
    }

    #[test]
    fn canvas_fit_never_exceeds_the_canvas() {
        let lb = Letterbox::fit_canvas(1024, 512, 320, 240);
        assert_eq!((lb.content_w, lb.content_h, lb.canvas_w, lb.canvas_h), (320, 160, 320, 240));
        let tall = Letterbox::fit_canvas(100, 1000, 320, 240);
        assert_eq!((tall.content_w, tall.content_h), (24, 240));
    }

    #[test]
    fn padding_is_zero_in_the_input_and_content_is_resized() {
        // A 4x2 white image into an 8x8 canvas: content 8x4, the lower half padding.
        let lb = Letterbox::fit_canvas(4, 2, 8, 8);
        let input = lb.input(&[255u8; 24]);
        let plane = 64;
        for c in 0..3 {
            let white = (1.0 - RGB_MEAN[c]) / RGB_STD[c];
            assert!((input[c * plane + 3 * 8 + 7] - white).abs() < 1e-5);
            // PAD_RGB is the mean rounded to bytes: within half a grey level of zero.
            assert!(input[c * plane + 4 * 8].abs() < 0.5 / 255.0 / RGB_STD[c] + 1e-6, "{}", input[c * plane + 32]);
        }
    }

    #[test]
    fn maps_are_sampled_at_the_nearest_pixel() {
        // 4x2 ids into a 2x1 content: canvas pixel centres 0.5, 1.5 map to image x 1.0, 3.0 and
        // the row centre 0.5 to image y 1.0 (pixels hold their left/top edge).
        let lb = Letterbox::fit_canvas(4, 2, 2, 2);
        let map = [1, 2, 3, 4, 5, 6, 7, 8];
        assert_eq!(lb.canvas_map(&map, 0), vec![6, 8, 0, 0]);
    }
}
