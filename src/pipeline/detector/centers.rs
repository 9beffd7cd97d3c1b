//! Detections from the detector/2 outputs (`scripts/msos_nets.py::DetectorNetV2`): class
//! logits, an instance-centre heat map and per-cell offsets to the instance centre, all at
//! stride 4 of the letterboxed canvas ([`super::letterbox`]).
//!
//! Grouping (Panoptic-DeepLab's): the instance centres are the local maxima (3×3) of the heat
//! map at or above [`CenterConfig::peak_threshold`], at most [`CenterConfig::max_instances`]
//! of them. Every pixel of the *full-resolution* image is mapped into the canvas; it is
//! foreground when the bilinearly sampled largest object logit exceeds the background logit by
//! more than [`CenterConfig::foreground_margin`], and a foreground pixel joins the centre nearest to where its (bilinearly sampled) offset
//! points. Each instance takes the class with the highest mean probability over its pixels, and
//! its score is its centre's heat-map value (CenterNet's score; calibration in
//! `models/README.md`). Instances under [`CenterConfig::min_area_px`] image pixels or under
//! [`CenterConfig::score_threshold`] are dropped *after* the grouping: a weak centre still
//! keeps its pixels out of its neighbours' masks (grouping with the strong centres alone gave
//! them the pixels of every object nearby whose centre scored lower). A peak whose own cell's
//! offset points nearer a stronger centre than itself is not a centre ([`self_voting`]): it is a
//! second peak on that centre's instance.

use rayon::prelude::*;

use super::letterbox::Letterbox;
use super::{bilinear_taps, Detection, PixelBox, Taps};
use crate::dataset::Category;
use crate::pipeline::PipelineError;

/// Output stride of every detector/2 head, canvas pixels.
pub const STRIDE: usize = 4;
/// Class logits: background, then the six categories.
pub const CLASS_CHANNELS: usize = 7;

/// Post-processing settings of detector/2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CenterConfig {
    /// Detections scoring below this are dropped (the model's `msos.score_threshold` by default).
    pub score_threshold: f32,
    /// Heat-map peaks below this are not centres; those between it and `score_threshold` take
    /// part in the grouping and are then dropped.
    pub peak_threshold: f32,
    /// At most this many centres, the highest first.
    pub max_instances: usize,
    /// Instances with fewer image pixels are dropped.
    pub min_area_px: usize,
    /// A pixel is foreground when its largest object logit exceeds the background logit by more
    /// than this (the model's `msos.foreground_margin`, 0 when it has none). A training loss
    /// that weights object cells above background ones moves the decision boundary outwards;
    /// this moves it back, by a margin calibrated on training frames (`models/README.md`).
    pub foreground_margin: f32,
}

impl Default for CenterConfig {
    fn default() -> Self {
        Self { score_threshold: 0.3, peak_threshold: 0.05, max_instances: 64, min_area_px: 64, foreground_margin: 0.0 }
    }
}

/// One image's detector/2 outputs, each `[channels, grid_h, grid_w]` row-major.
#[derive(Debug, Clone, Copy)]
pub struct CenterOutputs<'a> {
    pub semantic: &'a [f32],
    pub center: &'a [f32],
    pub offset: &'a [f32],
    pub grid_w: usize,
    pub grid_h: usize,
}

impl CenterOutputs<'_> {
    fn check(&self) -> Result<(), String> {
        let plane = self.grid_w * self.grid_h;
        if plane == 0 {
            return Err("empty output grid".to_owned());
        }
        for (name, got, channels) in [("semantic", self.semantic.len(), CLASS_CHANNELS), ("center", self.center.len(), 1), ("offset", self.offset.len(), 2)] {
            if got != channels * plane {
                return Err(format!("`{name}` has {got} values, a {}x{} grid of {channels} channels has {}", self.grid_w, self.grid_h, channels * plane));
            }
        }
        Ok(())
    }
}

/// A centre: its canvas position (its cell's centre), grid cell and heat-map value.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Peak {
    x: f32,
    y: f32,
    cell: usize,
    score: f32,
}

impl Peak {
    /// Squared distance, canvas pixels², from the centre to where an offset points.
    fn squared_distance(&self, x: f32, y: f32) -> f32 {
        (self.x - x).powi(2) + (self.y - y).powi(2)
    }
}

/// Turns one image's detector/2 outputs into detections on the letterboxed image.
pub fn detections_from_centers(out: &CenterOutputs, letterbox: &Letterbox, config: &CenterConfig) -> Result<Vec<Detection>, PipelineError> {
    out.check().map_err(|problem| PipelineError::InvalidInput { model: "detector/2".to_owned(), problem })?;
    let (gw, gh) = (out.grid_w, out.grid_h);
    let plane = gw * gh;
    let peaks = self_voting(find_peaks(out.center, gw, gh, letterbox, config), out.offset, plane);
    if peaks.is_empty() {
        return Ok(Vec::new());
    }
    // Per cell: foreground margin (largest object logit − background logit) and the class
    // probabilities (softmax over the object classes' logits and background).
    let mut margin = vec![0.0f32; plane];
    let mut probs = vec![[0.0f32; CLASS_CHANNELS]; plane];
    for k in 0..plane {
        let logit = |c: usize| out.semantic[c * plane + k];
        let best = (1..CLASS_CHANNELS).map(logit).fold(f32::NEG_INFINITY, f32::max);
        margin[k] = best - logit(0);
        let max = best.max(logit(0));
        let mut sum = 0.0;
        for (c, p) in probs[k].iter_mut().enumerate() {
            *p = (logit(c) - max).exp();
            sum += *p;
        }
        probs[k].iter_mut().for_each(|p| *p /= sum);
    }
    let (w, h) = (letterbox.image_w as usize, letterbox.image_h as usize);
    let (sx, sy) = letterbox.scale();
    // Grid coordinate of an image pixel centre along one axis (cell i's centre is canvas
    // (i + 0.5)·STRIDE), clamped to the grid.
    let to_grid = |image_px: usize, scale: f64, n: usize| (((image_px as f64 + 0.5) * scale) / STRIDE as f64 - 0.5).clamp(0.0, n as f64 - 1.0);
    let columns: Vec<(f64, Taps)> = (0..w)
        .map(|x| {
            let canvas = (x as f64 + 0.5) * sx;
            (canvas, Taps::new(to_grid(x, sx, gw), gw))
        })
        .collect();
    // Per image pixel: the instance it joins (u16::MAX = none), rows in parallel.
    const NONE: u16 = u16::MAX;
    let mut owner = vec![NONE; w * h];
    owner.par_chunks_mut(w).enumerate().for_each(|(row, owner)| {
        let canvas_y = (row as f64 + 0.5) * sy;
        let ty = Taps::new(to_grid(row, sy, gh), gh);
        for (col, (canvas_x, tx)) in columns.iter().enumerate() {
            if bilinear(&margin, gw, tx, &ty) <= config.foreground_margin {
                continue;
            }
            let vx = *canvas_x as f32 + bilinear(&out.offset[..plane], gw, tx, &ty);
            let vy = canvas_y as f32 + bilinear(&out.offset[plane..], gw, tx, &ty);
            let mut best = (f32::INFINITY, NONE);
            for (i, p) in peaks.iter().enumerate() {
                let d = p.squared_distance(vx, vy);
                if d < best.0 {
                    best = (d, i as u16);
                }
            }
            owner[col] = best.1;
        }
    });
    // Class means over each instance's pixels, from the cell nearest each pixel.
    let nearest_cell = |px: usize, scale: f64, n: usize| ((((px as f64 + 0.5) * scale) / STRIDE as f64).floor() as usize).min(n - 1);
    let cell_x: Vec<usize> = (0..w).map(|x| nearest_cell(x, sx, gw)).collect();
    let mut sums = vec![[0.0f64; CLASS_CHANNELS]; peaks.len()];
    let mut areas = vec![0usize; peaks.len()];
    for row in 0..h {
        let cy = nearest_cell(row, sy, gh);
        for col in 0..w {
            let o = owner[row * w + col];
            if o == NONE {
                continue;
            }
            areas[o as usize] += 1;
            let p = &probs[cy * gw + cell_x[col]];
            for c in 1..CLASS_CHANNELS {
                sums[o as usize][c] += f64::from(p[c]);
            }
        }
    }
    let mut detections = Vec::new();
    for (i, peak) in peaks.iter().enumerate() {
        if areas[i] < config.min_area_px.max(1) || peak.score < config.score_threshold {
            continue;
        }
        let best = (1..CLASS_CHANNELS).max_by(|&a, &b| sums[i][a].total_cmp(&sums[i][b])).unwrap_or(1);
        let Some(category) = Category::from_class_id(best as u8) else { continue };
        let mask: Vec<bool> = owner.iter().map(|&o| o == i as u16).collect();
        let Some(bbox) = PixelBox::of_mask(&mask, letterbox.image_w) else { continue };
        detections.push(Detection { category, score: peak.score, bbox, mask });
    }
    detections.sort_by(|a, b| b.score.total_cmp(&a.score));
    Ok(detections)
}

/// Local maxima (3×3, ties to the first in raster order) of the heat map inside the image part
/// of the canvas, at or above the peak threshold (or the score threshold, when lower), highest
/// first.
fn find_peaks(center: &[f32], gw: usize, gh: usize, letterbox: &Letterbox, config: &CenterConfig) -> Vec<Peak> {
    let threshold = config.peak_threshold.min(config.score_threshold);
    let inside_w = letterbox.content_w.div_ceil(STRIDE).min(gw);
    let inside_h = letterbox.content_h.div_ceil(STRIDE).min(gh);
    let mut peaks = Vec::new();
    for j in 0..inside_h {
        for i in 0..inside_w {
            let v = center[j * gw + i];
            // NaN scores are never centres.
            if v.is_nan() || v < threshold {
                continue;
            }
            let mut is_max = true;
            for b in j.saturating_sub(1)..(j + 2).min(gh) {
                for a in i.saturating_sub(1)..(i + 2).min(gw) {
                    let u = center[b * gw + a];
                    // Strictly greater neighbours win; of equal ones, the earlier in raster order.
                    if u > v || (u == v && (b, a) < (j, i)) {
                        is_max = false;
                    }
                }
            }
            if is_max {
                peaks.push(Peak { x: ((i as f64 + 0.5) * STRIDE as f64) as f32, y: ((j as f64 + 0.5) * STRIDE as f64) as f32, cell: j * gw + i, score: v });
            }
        }
    }
    peaks.sort_by(|a, b| b.score.total_cmp(&a.score));
    peaks.truncate(config.max_instances);
    peaks
}

/// The centres that vote for themselves, highest first: a peak is kept when its own cell's
/// offset points nearer to it than to every stronger centre already kept. A peak whose cell the
/// network itself assigns to a stronger instance is a second peak on that instance (a long
/// bottle, a large close object), not an object: taking part in the grouping it would cut the
/// instance's mask in pieces. `peaks` must be sorted by decreasing score.
fn self_voting(peaks: Vec<Peak>, offset: &[f32], plane: usize) -> Vec<Peak> {
    let mut kept: Vec<Peak> = Vec::with_capacity(peaks.len());
    for peak in peaks {
        let vx = peak.x + offset[peak.cell];
        let vy = peak.y + offset[plane + peak.cell];
        let own = peak.squared_distance(vx, vy);
        if kept.iter().all(|k| k.squared_distance(vx, vy) > own) {
            kept.push(peak);
        }
    }
    kept
}

/// Bilinear interpolation of a row-major grid of width `gw`.
fn bilinear(plane: &[f32], gw: usize, x: &Taps, y: &Taps) -> f32 {
    bilinear_taps(x, y, |a, b| plane[b * gw + a])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Outputs on a `gw × gh` grid: background everywhere but the given cells, which get the
    /// class and an offset pointing at the given centre (canvas pixels); heat 1 at each centre.
    /// An object of the test outputs: class id, centre (canvas pixels), its cells.
    type TestObject = (u8, [f32; 2], Vec<(usize, usize)>);

    fn outputs(gw: usize, gh: usize, objects: &[TestObject]) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let plane = gw * gh;
        let mut semantic = vec![-10.0f32; CLASS_CHANNELS * plane];
        semantic[..plane].iter_mut().for_each(|v| *v = 10.0);
        let mut center = vec![0.0f32; plane];
        let mut offset = vec![0.0f32; 2 * plane];
        for (class, c, cells) in objects {
            let (ci, cj) = ((c[0] / STRIDE as f32) as usize, (c[1] / STRIDE as f32) as usize);
            center[cj * gw + ci] = 0.9;
            for &(i, j) in cells {
                let k = j * gw + i;
                semantic[k] = -10.0;
                semantic[*class as usize * plane + k] = 10.0;
                offset[k] = c[0] - (i as f32 + 0.5) * STRIDE as f32;
                offset[plane + k] = c[1] - (j as f32 + 0.5) * STRIDE as f32;
            }
        }
        (semantic, center, offset)
    }

    fn block(i0: usize, i1: usize, j0: usize, j1: usize) -> Vec<(usize, usize)> {
        (j0..j1).flat_map(|j| (i0..i1).map(move |i| (i, j))).collect()
    }

    #[test]
    fn touching_objects_of_one_class_are_split_by_their_centres() {
        // Two mugs side by side on a 12x8 grid (canvas 48x32 = the image): cells 2..6 and 6..10.
        let (gw, gh) = (12, 8);
        let mug = Category::Mug.class_id();
        let (s, c, o) = outputs(gw, gh, &[(mug, [18.0, 14.0], block(2, 6, 1, 5)), (mug, [34.0, 14.0], block(6, 10, 1, 5))]);
        let out = CenterOutputs { semantic: &s, center: &c, offset: &o, grid_w: gw, grid_h: gh };
        let lb = Letterbox::fit_long_side(48, 32, 48, 16);
        let config = CenterConfig { min_area_px: 1, ..CenterConfig::default() };
        let dets = detections_from_centers(&out, &lb, &config).unwrap();
        assert_eq!(dets.len(), 2, "{dets:?}");
        let mut boxes: Vec<[f64; 4]> = dets.iter().map(|d| [d.bbox.x_min, d.bbox.y_min, d.bbox.x_max, d.bbox.y_max]).collect();
        boxes.sort_by(|a, b| a[0].total_cmp(&b[0]));
        // The margin is +10 on the cells and −10 beside them: it crosses 0 on the cells' outer
        // edges (canvas x 8 and 40).
        assert_eq!(boxes[0][0], 8.0);
        assert_eq!(boxes[1][2], 39.0);
        assert!(boxes[0][2] < boxes[1][0], "{boxes:?}");
        assert!(dets.iter().all(|d| d.category == Category::Mug && (d.score - 0.9).abs() < 1e-6));
    }

    #[test]
    fn masks_are_at_image_resolution_through_the_letterbox() {
        // A 96x48 image letterboxed to a long side of 48: canvas 48x32 (24 rows of content,
        // padded to 32), grid 12x8. A laptop on cells 4..8 x 2..4 = canvas 16..32 x 8..16 =
        // image 32..64 x 16..32.
        let lb = Letterbox::fit_long_side(96, 48, 48, 16);
        assert_eq!((lb.canvas_w, lb.canvas_h, lb.content_h), (48, 32, 24));
        let (gw, gh) = (12, 8);
        let (s, c, o) = outputs(gw, gh, &[(Category::Laptop.class_id(), [24.0, 12.0], block(4, 8, 2, 4))]);
        let out = CenterOutputs { semantic: &s, center: &c, offset: &o, grid_w: gw, grid_h: gh };
        let dets = detections_from_centers(&out, &lb, &CenterConfig { min_area_px: 1, ..CenterConfig::default() }).unwrap();
        assert_eq!(dets.len(), 1);
        assert_eq!(dets[0].mask.len(), 96 * 48);
        assert_eq!(dets[0].category, Category::Laptop);
        let b = dets[0].bbox;
        // The margin is +10 inside and −10 outside: it crosses 0 halfway between cell centres,
        // i.e. on the cells' edges (canvas 16 and 32 → image 32 and 64).
        assert_eq!((b.x_min, b.x_max, b.y_min, b.y_max), (32.0, 63.0, 16.0, 31.0));
    }

    #[test]
    fn the_foreground_margin_moves_the_mask_edge_inwards() {
        // The letterbox case above: the margin is +20 on the laptop's cells and −20 beside them,
        // so the level 10 lies 3/4 of the way from an outside cell centre to an inside one, one
        // canvas pixel (two image pixels) inside each cell edge.
        let lb = Letterbox::fit_long_side(96, 48, 48, 16);
        let (gw, gh) = (12, 8);
        let (s, c, o) = outputs(gw, gh, &[(Category::Laptop.class_id(), [24.0, 12.0], block(4, 8, 2, 4))]);
        let out = CenterOutputs { semantic: &s, center: &c, offset: &o, grid_w: gw, grid_h: gh };
        let config = CenterConfig { min_area_px: 1, foreground_margin: 10.0, ..CenterConfig::default() };
        let dets = detections_from_centers(&out, &lb, &config).unwrap();
        assert_eq!(dets.len(), 1);
        let b = dets[0].bbox;
        assert_eq!((b.x_min, b.x_max, b.y_min, b.y_max), (34.0, 61.0, 18.0, 29.0));
        // Past the largest margin nothing is foreground.
        let none = CenterConfig { foreground_margin: 20.0, ..config };
        assert!(detections_from_centers(&out, &lb, &none).unwrap().is_empty());
    }

    #[test]
    fn weak_peaks_padding_peaks_and_small_instances_are_dropped() {
        let lb = Letterbox::fit_long_side(96, 48, 48, 16);
        let (gw, gh) = (12, 8);
        let (s, mut c, o) = outputs(gw, gh, &[(Category::Can.class_id(), [24.0, 12.0], block(4, 8, 2, 4))]);
        c[6 * gw + 3] = 0.95; // a peak in the padding rows (24..32)
        let out = CenterOutputs { semantic: &s, center: &c, offset: &o, grid_w: gw, grid_h: gh };
        let strict = CenterConfig { score_threshold: 0.95, ..CenterConfig::default() };
        assert!(detections_from_centers(&out, &lb, &strict).unwrap().is_empty());
        let tiny = CenterConfig { min_area_px: 10_000, ..CenterConfig::default() };
        assert!(detections_from_centers(&out, &lb, &tiny).unwrap().is_empty());
        assert_eq!(detections_from_centers(&out, &lb, &CenterConfig::default()).unwrap().len(), 1);
    }

    #[test]
    fn wrong_output_sizes_are_an_error() {
        let lb = Letterbox::fit_long_side(16, 16, 16, 16);
        let out = CenterOutputs { semantic: &[0.0; 7], center: &[0.0; 16], offset: &[0.0; 32], grid_w: 4, grid_h: 4 };
        let err = detections_from_centers(&out, &lb, &CenterConfig::default()).unwrap_err();
        assert!(err.to_string().contains("`semantic` has 7 values"), "{err}");
    }

    #[test]
    fn a_second_peak_that_votes_for_a_stronger_centre_is_not_a_centre() {
        // One bottle, cells 2..10 x 1..7, centre (26, 14); a second heat-map peak on its lower
        // part whose cell's offset points at the bottle's centre. Grouped as a centre it would
        // cut the bottle in two; it is dropped, and the bottle's mask is whole.
        let (gw, gh) = (12, 8);
        let bottle = Category::Bottle.class_id();
        let (s, c, o) = outputs(gw, gh, &[(bottle, [26.0, 14.0], block(2, 10, 1, 7))]);
        let lb = Letterbox::fit_long_side(48, 32, 48, 16);
        let config = CenterConfig { min_area_px: 1, ..CenterConfig::default() };
        let alone = CenterOutputs { semantic: &s, center: &c, offset: &o, grid_w: gw, grid_h: gh };
        let whole = detections_from_centers(&alone, &lb, &config).unwrap();
        assert_eq!(whole.len(), 1, "{whole:?}");
        let mut two_peaks = c.clone();
        two_peaks[5 * gw + 6] = 0.6;
        let out = CenterOutputs { center: &two_peaks, ..alone };
        let dets = detections_from_centers(&out, &lb, &config).unwrap();
        assert_eq!(dets.len(), 1, "{dets:?}");
        assert!(dets[0].mask == whole[0].mask, "the bottle's mask lost pixels to the second peak");
        // The same peak voting for itself is a centre of its own (another object).
        let mut own = o.clone();
        own[5 * gw + 6] = 0.0;
        own[gw * gh + 5 * gw + 6] = 0.0;
        let out = CenterOutputs { offset: &own, ..out };
        assert_eq!(detections_from_centers(&out, &lb, &config).unwrap().len(), 2);
    }

    #[test]
    fn a_weak_centre_keeps_its_pixels_out_of_a_strong_neighbours_mask() {
        // Two mugs side by side; the right one's centre scores under the threshold: it is not
        // reported, and its pixels do not join the left mug.
        let (gw, gh) = (12, 8);
        let mug = Category::Mug.class_id();
        let (s, mut c, o) = outputs(gw, gh, &[(mug, [18.0, 14.0], block(2, 6, 1, 5)), (mug, [34.0, 14.0], block(6, 10, 1, 5))]);
        c[3 * gw + 8] = 0.1;
        let out = CenterOutputs { semantic: &s, center: &c, offset: &o, grid_w: gw, grid_h: gh };
        let lb = Letterbox::fit_long_side(48, 32, 48, 16);
        let dets = detections_from_centers(&out, &lb, &CenterConfig { min_area_px: 1, ..CenterConfig::default() }).unwrap();
        assert_eq!(dets.len(), 1, "{dets:?}");
        assert!(dets[0].bbox.x_max < 26.0, "{:?}", dets[0].bbox);
    }
}
