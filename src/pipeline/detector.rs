//! The detector's input tensor, its training labels, and the post-processing that turns its
//! per-pixel output into detections — each written once, for training (`msos crops`) and
//! inference alike.
//!
//! The detector is a semantic segmenter (see `scripts/msos_nets.py::DetectorNet`): per pixel, 7
//! class logits (0 = background, 1..6 = categories) and one instance-boundary logit. Instances
//! are the connected components (4-connected) of the foreground (pixels whose most likely class
//! is not background) after boundary pixels are removed; the removed foreground pixels then join
//! the component they touch. Each instance takes the category with the highest mean probability
//! over its pixels, and that mean is its score. Components are formed over the foreground rather
//! than per class because a segmenter often labels parts of one object with different classes
//! (a bowl's rim as mug): per-class components would split such an object into several wrong
//! detections. Touching objects are separated where the boundary between them is predicted.
//!
//! Input: float32 `[3, H', W']`, the image resized (bilinear, pixel-centre aligned) to the
//! detector's working size and normalised like the crops ([`super::crop::RGB_MEAN`] /
//! [`super::crop::RGB_STD`]).

pub mod centers;
pub mod letterbox;

use std::collections::VecDeque;

use rayon::prelude::*;

use super::PipelineError;
use super::crop::{PixelBox, RGB_MEAN, RGB_STD};
use crate::dataset::Category;

/// Logit channels of the detector output: 7 classes, then the boundary.
pub const OUTPUT_CHANNELS: usize = 8;
const BOUNDARY_CHANNEL: usize = 7;

/// Post-processing settings (both detector contracts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Instances smaller than this many image pixels are dropped as noise.
    pub min_area_px: usize,
    /// detector/1: a pixel is a boundary pixel when its boundary probability exceeds this.
    pub boundary_threshold: f32,
    /// Detections scoring below this are dropped; `None` = the model's default
    /// (detector/2's `msos.score_threshold`; detector/1 keeps all).
    pub score_threshold: Option<f32>,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self { min_area_px: 64, boundary_threshold: 0.5, score_threshold: None }
    }
}

/// A score threshold given by a user (`--score-threshold`, the Python `score_threshold`):
/// scores are in `[0, 1]`, so anything else (or NaN) is an error that says so.
pub fn check_score_threshold(threshold: f32) -> Result<f32, String> {
    if (0.0..=1.0).contains(&threshold) {
        Ok(threshold)
    } else {
        Err(format!("a score threshold must be in [0, 1], got {threshold}"))
    }
}

/// One detected object.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub category: Category,
    /// Mean class probability over the mask, in `[0, 1]`.
    pub score: f32,
    pub bbox: PixelBox,
    /// Row-major, image size.
    pub mask: Vec<bool>,
}

impl From<crate::io::detections::DetectionInput> for Detection {
    /// A detection read from a file (its category resolved, its mask checked by the reader).
    fn from(input: crate::io::detections::DetectionInput) -> Self {
        let [x_min, y_min, x_max, y_max] = input.bbox;
        Self { category: input.category, score: input.score, bbox: PixelBox { x_min, y_min, x_max, y_max }, mask: input.mask }
    }
}

/// The detections of a file as the pipeline takes them (any format of
/// [`crate::io::detections::read_detections`]), and what the reader found (format, image id,
/// skipped detections of other COCO classes, mask files). `msos predict --detections` and
/// `msos batch --detections DIR` read files through this.
pub fn read_file_detections(
    path: &std::path::Path,
    size: crate::geometry::ImageSize,
    options: &crate::io::detections::DetectionOptions,
) -> Result<(Vec<Detection>, crate::io::detections::DetectionsRead), crate::io::IoError> {
    let mut read = crate::io::detections::read_detections(path, size.width, size.height, options)?;
    // The masks move into the detections; the record keeps the rest (format, ids, mask files).
    let detections = read
        .detections
        .iter_mut()
        .map(|input| {
            let mask = std::mem::take(&mut input.mask);
            Detection::from(crate::io::detections::DetectionInput { mask, ..input.clone() })
        })
        .collect();
    Ok((detections, read))
}

/// The detector input for an RGB image (row-major, 3 bytes a pixel), resized to `out_w × out_h`.
pub fn detector_input(rgb: &[u8], width: u32, height: u32, out_w: usize, out_h: usize) -> Vec<f32> {
    let plane = out_w * out_h;
    let mut input = vec![0.0f32; 3 * plane];
    let (sx, sy) = (width as f64 / out_w as f64, height as f64 / out_h as f64);
    for j in 0..out_h {
        let v = ((j as f64 + 0.5) * sy - 0.5).clamp(0.0, height as f64 - 1.0);
        for i in 0..out_w {
            let u = ((i as f64 + 0.5) * sx - 0.5).clamp(0.0, width as f64 - 1.0);
            let colour = bilinear(rgb, width, height, u, v);
            for c in 0..3 {
                input[c * plane + j * out_w + i] = (colour[c] / 255.0 - RGB_MEAN[c]) / RGB_STD[c];
            }
        }
    }
    input
}

/// Training labels at the detector's working size from an instance map (row-major, image size):
/// the class of each pixel (0 = background) and the boundary flag (1 where a 4-neighbour belongs
/// to another object instance). `class_of` gives the class id of an instance id (0 for
/// background, distractors and unknown ids).
pub fn detector_labels(
    instance_ids: &[u8],
    width: u32,
    height: u32,
    out_w: usize,
    out_h: usize,
    class_of: impl Fn(u8) -> u8,
) -> (Vec<u8>, Vec<u8>) {
    let (sx, sy) = (width as f64 / out_w as f64, height as f64 / out_h as f64);
    let mut instance = vec![0u8; out_w * out_h];
    for j in 0..out_h {
        let row = (((j as f64 + 0.5) * sy - 0.5).round().clamp(0.0, height as f64 - 1.0)) as usize;
        for i in 0..out_w {
            let col = (((i as f64 + 0.5) * sx - 0.5).round().clamp(0.0, width as f64 - 1.0)) as usize;
            let id = instance_ids[row * width as usize + col];
            // 255 is the NOCS background value; distractors (class 0) count as background.
            instance[j * out_w + i] = if id != 255 && class_of(id) != 0 { id } else { 0 };
        }
    }
    let classes: Vec<u8> = instance.iter().map(|&id| if id == 0 { 0 } else { class_of(id) }).collect();
    let mut boundary = vec![0u8; out_w * out_h];
    for j in 0..out_h {
        for i in 0..out_w {
            let id = instance[j * out_w + i];
            if id == 0 {
                continue;
            }
            let differs = neighbours(i, j, out_w, out_h).any(|(a, b)| {
                let other = instance[b * out_w + a];
                other != 0 && other != id
            });
            boundary[j * out_w + i] = u8::from(differs);
        }
    }
    (classes, boundary)
}

/// Turns detector logits `[8, H', W']` into detections on a `width × height` image.
pub fn detections_from_logits(
    logits: &[f32],
    out_w: usize,
    out_h: usize,
    width: u32,
    height: u32,
    config: &DetectorConfig,
) -> Result<Vec<Detection>, PipelineError> {
    let (w, h) = (width as usize, height as usize);
    let plane = out_w * out_h;
    if logits.len() != OUTPUT_CHANNELS * plane || plane == 0 || w == 0 || h == 0 {
        return Err(PipelineError::InvalidInput {
            model: "detector".to_owned(),
            problem: format!(
                "{} logits for a {out_w}x{out_h} output ({OUTPUT_CHANNELS} channels) and a {width}x{height} image",
                logits.len()
            ),
        });
    }
    // Per image pixel: foreground flag and, on the foreground, class probabilities and the
    // boundary flag.
    let mut foreground = vec![false; w * h];
    let mut probs = vec![[0.0f32; BOUNDARY_CHANNEL]; w * h];
    let mut edge = vec![false; w * h];
    let (sx, sy) = (out_w as f64 / w as f64, out_h as f64 / h as f64);
    // The sample position, and so the bilinear taps and weights, depend on the column alone:
    // computed once per column instead of once per pixel and channel.
    let columns: Vec<Taps> = (0..w).map(|col| Taps::new(((col as f64 + 0.5) * sx - 0.5).clamp(0.0, out_w as f64 - 1.0), out_w)).collect();
    // Rows are independent: in parallel, with the same arithmetic per pixel as one at a time.
    foreground
        .par_chunks_mut(w)
        .zip(probs.par_chunks_mut(w))
        .zip(edge.par_chunks_mut(w))
        .enumerate()
        .for_each(|(row, ((foreground, probs), edge))| {
            let y = Taps::new(((row as f64 + 0.5) * sy - 0.5).clamp(0.0, out_h as f64 - 1.0), out_h);
            let sample = |c: usize, x: &Taps| {
                let logits = &logits[c * plane..(c + 1) * plane];
                bilinear_taps(x, &y, |a, b| logits[b * out_w + a])
            };
            let mut channel = [0.0f32; BOUNDARY_CHANNEL];
            for (col, x) in columns.iter().enumerate() {
                for (c, value) in channel.iter_mut().enumerate() {
                    *value = sample(c, x);
                }
                let max = channel.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                foreground[col] = channel[0] < max;
                // Probabilities and the boundary flag are only ever read on foreground pixels
                // (component labelling and class means); the exponentials are most of the cost.
                if !foreground[col] {
                    continue;
                }
                let mut sum = 0.0f32;
                for c in 0..BOUNDARY_CHANNEL {
                    probs[col][c] = (channel[c] - max).exp();
                    sum += probs[col][c];
                }
                probs[col].iter_mut().for_each(|p| *p /= sum);
                edge[col] = sigmoid(sample(BOUNDARY_CHANNEL, x)) > config.boundary_threshold;
            }
        });
    let components = label_components(&foreground, &edge, w, h);
    let mut detections = Vec::new();
    for pixels in &components {
        if pixels.len() < config.min_area_px {
            continue;
        }
        let mut mean = [0.0f64; BOUNDARY_CHANNEL];
        for &k in pixels {
            for c in 1..BOUNDARY_CHANNEL {
                mean[c] += f64::from(probs[k][c]);
            }
        }
        let (best, total) = (1..BOUNDARY_CHANNEL).fold((1, f64::NEG_INFINITY), |acc, c| if mean[c] > acc.1 { (c, mean[c]) } else { acc });
        let Some(category) = Category::from_class_id(best as u8) else { continue };
        let mut mask = vec![false; w * h];
        for &k in pixels {
            mask[k] = true;
        }
        let Some(bbox) = PixelBox::of_mask(&mask, width) else { continue };
        detections.push(Detection { category, score: (total / pixels.len() as f64) as f32, bbox, mask });
    }
    detections.sort_by(|a, b| b.score.total_cmp(&a.score));
    Ok(detections)
}

/// 4-connected components of the foreground over the non-boundary pixels; foreground boundary
/// pixels are then given to an adjacent component (breadth-first).
fn label_components(foreground: &[bool], edge: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    const NONE: usize = usize::MAX;
    let mut label = vec![NONE; w * h];
    let mut components: Vec<Vec<usize>> = Vec::new();
    let mut queue = VecDeque::new();
    for start in 0..w * h {
        if !foreground[start] || edge[start] || label[start] != NONE {
            continue;
        }
        let id = components.len();
        let mut pixels = vec![start];
        label[start] = id;
        queue.push_back(start);
        while let Some(k) = queue.pop_front() {
            for (a, b) in neighbours(k % w, k / w, w, h) {
                let n = b * w + a;
                if label[n] == NONE && !edge[n] && foreground[n] {
                    label[n] = id;
                    pixels.push(n);
                    queue.push_back(n);
                }
            }
        }
        components.push(pixels);
    }
    // Grow components into the foreground boundary pixels.
    let mut frontier: VecDeque<usize> = (0..w * h).filter(|&k| label[k] != NONE).collect();
    while let Some(k) = frontier.pop_front() {
        for (a, b) in neighbours(k % w, k / w, w, h) {
            let n = b * w + a;
            if label[n] == NONE && edge[n] && foreground[n] {
                label[n] = label[k];
                components[label[k]].push(n);
                frontier.push_back(n);
            }
        }
    }
    components
}

fn neighbours(i: usize, j: usize, w: usize, h: usize) -> impl Iterator<Item = (usize, usize)> {
    let candidates = [(i.wrapping_sub(1), j), (i + 1, j), (i, j.wrapping_sub(1)), (i, j + 1)];
    candidates.into_iter().filter(move |&(a, b)| a < w && b < h)
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

fn bilinear(rgb: &[u8], width: u32, height: u32, u: f64, v: f64) -> [f32; 3] {
    let w = width as usize;
    let mut out = [0.0f32; 3];
    for (c, value) in out.iter_mut().enumerate() {
        *value = bilinear_clamped(w, height as usize, u, v, |x, y| rgb[3 * (y * w + x) + c] as f32);
    }
    out
}

/// Bilinear interpolation of `at(col, row)` on a `w × h` grid at an in-range point `(x, y)`;
/// the far neighbours are clamped to the last column / row.
fn bilinear_clamped(w: usize, h: usize, x: f64, y: f64, at: impl Fn(usize, usize) -> f32) -> f32 {
    bilinear_taps(&Taps::new(x, w), &Taps::new(y, h), at)
}

/// The two grid lines around an in-range coordinate along one axis (the far one clamped to the
/// last line), and the weight of the far one.
pub(super) struct Taps {
    near: usize,
    far: usize,
    weight: f32,
}

impl Taps {
    pub(super) fn new(x: f64, n: usize) -> Self {
        let near = x.floor() as usize;
        Self { near, far: (near + 1).min(n - 1), weight: (x - near as f64) as f32 }
    }
}

pub(super) fn bilinear_taps(x: &Taps, y: &Taps, at: impl Fn(usize, usize) -> f32) -> f32 {
    let (fx, fy) = (x.weight, y.weight);
    (1.0 - fy) * ((1.0 - fx) * at(x.near, y.near) + fx * at(x.far, y.near)) + fy * ((1.0 - fx) * at(x.near, y.far) + fx * at(x.far, y.far))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Logits that say "class c with certainty" on given pixels and background elsewhere.
    fn logits_for(classes: &[u8], edges: &[bool], w: usize, h: usize) -> Vec<f32> {
        let plane = w * h;
        let mut logits = vec![-10.0f32; OUTPUT_CHANNELS * plane];
        for k in 0..plane {
            logits[classes[k] as usize * plane + k] = 10.0;
            logits[BOUNDARY_CHANNEL * plane + k] = if edges[k] { 10.0 } else { -10.0 };
        }
        logits
    }

    #[test]
    fn touching_instances_of_one_class_are_split_by_the_boundary() {
        // Two mugs side by side (columns 2..=5 and 6..=9), boundary on columns 5 and 6.
        let (w, h) = (12usize, 6usize);
        let mut classes = vec![0u8; w * h];
        let mut edges = vec![false; w * h];
        for j in 1..5 {
            for i in 2..10 {
                classes[j * w + i] = Category::Mug.class_id();
                edges[j * w + i] = i == 5 || i == 6;
            }
        }
        let logits = logits_for(&classes, &edges, w, h);
        let config = DetectorConfig { min_area_px: 1, boundary_threshold: 0.5, score_threshold: None };
        let dets = detections_from_logits(&logits, w, h, w as u32, h as u32, &config).unwrap();
        assert_eq!(dets.len(), 2, "{dets:?}");
        let mut boxes: Vec<(f64, f64)> = dets.iter().map(|d| (d.bbox.x_min, d.bbox.x_max)).collect();
        boxes.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert_eq!(boxes, vec![(2.0, 5.0), (6.0, 9.0)]);
        assert!(dets.iter().all(|d| d.category == Category::Mug && d.score > 0.99));
        assert_eq!(dets.iter().map(|d| d.mask.iter().filter(|m| **m).count()).sum::<usize>(), 32);
    }

    #[test]
    fn an_object_labelled_with_two_classes_is_one_detection_of_the_majority_class() {
        // A 6x4 bowl whose top row the segmenter calls mug.
        let (w, h) = (8usize, 6usize);
        let mut classes = vec![0u8; w * h];
        for j in 1..5 {
            for i in 1..7 {
                classes[j * w + i] = if j == 1 { Category::Mug.class_id() } else { Category::Bowl.class_id() };
            }
        }
        let logits = logits_for(&classes, &vec![false; w * h], w, h);
        let config = DetectorConfig { min_area_px: 1, boundary_threshold: 0.5, score_threshold: None };
        let dets = detections_from_logits(&logits, w, h, w as u32, h as u32, &config).unwrap();
        assert_eq!(dets.len(), 1, "{dets:?}");
        assert_eq!(dets[0].category, Category::Bowl);
        assert_eq!(dets[0].mask.iter().filter(|m| **m).count(), 24);
        // 18 of 24 pixels say bowl with certainty: the score is the mean bowl probability.
        assert!((dets[0].score - 0.75).abs() < 1e-3, "{}", dets[0].score);
    }

    #[test]
    fn small_components_are_dropped_and_upsampling_keeps_geometry() {
        // Logits at half resolution; a 2x2 laptop block becomes a 4x4 block in the image.
        let (w, h) = (8usize, 8usize);
        let mut classes = vec![0u8; w * h];
        for j in 2..4 {
            for i in 4..6 {
                classes[j * w + i] = Category::Laptop.class_id();
            }
        }
        classes[7 * w] = Category::Can.class_id(); // one stray pixel
        let logits = logits_for(&classes, &vec![false; w * h], w, h);
        let dets = detections_from_logits(&logits, w, h, 16, 16, &DetectorConfig { min_area_px: 8, boundary_threshold: 0.5, score_threshold: None }).unwrap();
        assert_eq!(dets.len(), 1);
        assert_eq!(dets[0].category, Category::Laptop);
        let b = dets[0].bbox;
        assert_eq!((b.x_min, b.y_min, b.x_max, b.y_max), (8.0, 4.0, 11.0, 7.0));
    }

    #[test]
    fn labels_mark_boundaries_between_instances_only() {
        // Instances 1 and 2 touch; instance 3 is a distractor; 255 is background.
        let (w, h) = (6u32, 2u32);
        let ids = [1, 1, 2, 2, 255, 3, 1, 1, 2, 2, 255, 3];
        let class_of = |id: u8| match id {
            1 => 6,
            2 => 6,
            _ => 0,
        };
        let (classes, boundary) = detector_labels(&ids, w, h, 6, 2, class_of);
        assert_eq!(classes, vec![6, 6, 6, 6, 0, 0, 6, 6, 6, 6, 0, 0]);
        assert_eq!(boundary, vec![0, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0]);
    }

    #[test]
    fn input_is_normalised_and_resized() {
        let (w, h) = (4u32, 2u32);
        let rgb: Vec<u8> = std::iter::repeat_n([255u8, 0, 128], 8).flatten().collect();
        let input = detector_input(&rgb, w, h, 2, 1);
        assert_eq!(input.len(), 6);
        assert!((input[0] - (1.0 - RGB_MEAN[0]) / RGB_STD[0]).abs() < 1e-6);
        assert!((input[2] - (0.0 - RGB_MEAN[1]) / RGB_STD[1]).abs() < 1e-6);
        assert!((input[4] - (128.0 / 255.0 - RGB_MEAN[2]) / RGB_STD[2]).abs() < 1e-6);
    }

    #[test]
    fn wrong_logit_length_is_an_error() {
        let err = detections_from_logits(&[0.0; 10], 2, 2, 4, 4, &DetectorConfig::default()).unwrap_err();
        assert!(err.to_string().contains("10 logits for a 2x2 output"), "{err}");
    }
}
