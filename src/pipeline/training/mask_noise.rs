//! Detector-like errors on the GT masks of training crops (`msos crops --mask-noise P`).
//!
//! The MSOS network reads the mask as its fourth input channel and the crop window is cut
//! around the mask's box, whose side sets `τ` and so `Z = z_noce · f / τ`. Trained on GT masks
//! alone, it takes the mask's extent for the object's: a detector mask 10 % too wide gives a
//! depth 10 % too near, and the 3D IoU is lost (the shipped detectors' boxes are within ±5 % of
//! the GT box for half of the objects, and off by 10–25 % for a fifth). Mesh R-CNN and the
//! paper train their heads on detected regions for the same reason. Here the errors are made
//! on the GT mask, so the samples need no detector and keep every GT instance:
//!
//! 1. a box filter of half-width `k` (3–20 % of the box side) over the mask, then a threshold
//!    `t` in `[0.1, 0.6]`: below ½ the mask grows, above ½ it shrinks, by about `k·|1 − 2t|`
//!    pixels, and its outline is smoothed as a network's is (thin parts may vanish, as they do
//!    in a detector's mask). The range leans to growth, as the detectors' errors do;
//! 2. the filtered field sampled on a grid of 1, 2, 4 or 8 pixels (random phase) and
//!    interpolated back bilinearly before the threshold: the blocky edges of a detector that
//!    decides at a coarser stride (detector/2 at 640×480: 8 pixels);
//! 3. a shift of up to ±3 % of the box side along each axis.
//!
//! On 503 instances of a v1 set with REAL275 intrinsics, all perturbed, the window side over the
//! GT mask's is 0.87 / 0.96 / 1.02 / 1.08 / 1.14 at the 10th / 25th / 50th / 75th / 90th
//! percentiles; the shipped detectors' matched masks give 0.91 / 0.96 / 0.99 / 1.04 / 1.25
//! (detector/1) and 0.86 / 0.94 / 1.02 / 1.10 / 1.21 (detector/2, foreground margin 3).
//!
//! Each instance draws its own errors from a generator seeded by the noise seed, the frame id
//! and the instance id, so a set cut twice gives the same samples. With probability
//! `1 − probability` an instance keeps its GT mask; a noisy mask that ends up empty does too
//! ([`super::shards::ShardsSummary::perturbed_masks`] counts only the perturbed ones). The targets follow the window the noisy mask
//! gives (`z_noce` from its `τ`, ray-frame voxels from its centre), so they stay exact; the NOCS
//! target keeps the GT instance pixels.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::dataset::layout::FrameId;
use crate::pipeline::batch::fnv1a;
use crate::pipeline::crop::PixelBox;

/// `msos crops --mask-noise`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaskNoise {
    /// Share of the instances whose mask is perturbed, in `[0, 1]`.
    pub probability: f64,
    pub seed: u64,
}

/// The perturbed mask of one instance (row-major, `width × height`), or `None` when the
/// instance keeps its GT mask (not drawn, or the perturbed mask is empty).
pub fn noisy_mask(mask: &[bool], width: u32, height: u32, bbox: &PixelBox, noise: &MaskNoise, frame: &FrameId, instance_id: u8) -> Option<Vec<bool>> {
    let mut rng = ChaCha8Rng::seed_from_u64(instance_seed(noise.seed, frame, instance_id));
    if rng.random::<f64>() >= noise.probability {
        return None;
    }
    let side = bbox.width().max(bbox.height());
    let k = ((rng.random_range(0.03..0.2) * side).round() as usize).max(1);
    let threshold = rng.random_range(0.1..0.6) as f32;
    let cell = [1usize, 2, 4, 8][rng.random_range(0..4)];
    let phase = (rng.random_range(0..cell), rng.random_range(0..cell));
    let shift = |rng: &mut ChaCha8Rng| (rng.random_range(-0.03..=0.03) * side).round() as i64;
    let (dx, dy) = (shift(&mut rng), shift(&mut rng));
    let out = perturb(mask, width as usize, height as usize, k, threshold, cell, phase, (dx, dy));
    out.iter().any(|&m| m).then_some(out)
}

/// A 64-bit seed from the noise seed, the frame id and the instance id ([`fnv1a`] over their
/// bytes).
fn instance_seed(seed: u64, frame: &FrameId, instance_id: u8) -> u64 {
    fnv1a(seed.to_le_bytes().into_iter().chain(frame.scene.bytes()).chain([b'/']).chain(frame.frame.bytes()).chain([b'#', instance_id]))
}

/// Box filter of half-width `k`, sampled every `cell` pixels from `phase` and interpolated
/// bilinearly, thresholded, then shifted by `(dx, dy)` pixels.
#[allow(clippy::too_many_arguments)]
fn perturb(mask: &[bool], w: usize, h: usize, k: usize, threshold: f32, cell: usize, phase: (usize, usize), (dx, dy): (i64, i64)) -> Vec<bool> {
    // Summed-area table, (w + 1) × (h + 1); the outside of the image counts as background.
    let mut sat = vec![0u32; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0u32;
        for x in 0..w {
            row += u32::from(mask[y * w + x]);
            sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
        }
    }
    let window = ((2 * k + 1) * (2 * k + 1)) as f32;
    let field = |x: usize, y: usize| -> f32 {
        let (x0, x1) = (x.saturating_sub(k), (x + k + 1).min(w));
        let (y0, y1) = (y.saturating_sub(k), (y + k + 1).min(h));
        let s = sat[y1 * (w + 1) + x1] + sat[y0 * (w + 1) + x0] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0];
        s as f32 / window
    };
    // The field on the sampling grid: nodes at phase + i·cell, clamped to the image.
    let nodes = |n: usize, p: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (0..).map(|i| p + i * cell).take_while(|&c| c < n).collect();
        if v.is_empty() || v[0] > 0 {
            v.insert(0, 0);
        }
        if *v.last().unwrap_or(&0) < n - 1 {
            v.push(n - 1);
        }
        v
    };
    let (gx, gy) = (nodes(w, phase.0), nodes(h, phase.1));
    let grid: Vec<f32> = gy.iter().flat_map(|&y| gx.iter().map(move |&x| (x, y))).map(|(x, y)| field(x, y)).collect();
    // For each pixel along an axis: the grid interval it lies in and its weight.
    let taps = |nodes: &[usize], n: usize| -> Vec<(usize, f32)> {
        let mut out = Vec::with_capacity(n);
        let mut i = 0;
        for p in 0..n {
            while i + 2 < nodes.len() && nodes[i + 1] <= p {
                i += 1;
            }
            let (a, b) = (nodes[i], nodes[(i + 1).min(nodes.len() - 1)]);
            let t = if b > a { (p as f32 - a as f32) / (b - a) as f32 } else { 0.0 };
            out.push((i, t.clamp(0.0, 1.0)));
        }
        out
    };
    let (tx, ty) = (taps(&gx, w), taps(&gy, h));
    let nx = gx.len();
    let at = |i: usize, j: usize| grid[j.min(gy.len() - 1) * nx + i.min(nx - 1)];
    let mut out = vec![false; w * h];
    for y in 0..h {
        let sy = y as i64 - dy;
        if sy < 0 || sy >= h as i64 {
            continue;
        }
        let (j, fy) = ty[sy as usize];
        for x in 0..w {
            let sx = x as i64 - dx;
            if sx < 0 || sx >= w as i64 {
                continue;
            }
            let (i, fx) = tx[sx as usize];
            let top = at(i, j) * (1.0 - fx) + at(i + 1, j) * fx;
            let bottom = at(i, j + 1) * (1.0 - fx) + at(i + 1, j + 1) * fx;
            out[y * w + x] = top * (1.0 - fy) + bottom * fy > threshold;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(w: usize, h: usize, x0: usize, x1: usize, y0: usize, y1: usize) -> Vec<bool> {
        (0..h).flat_map(|y| (0..w).map(move |x| (x0..x1).contains(&x) && (y0..y1).contains(&y))).collect()
    }

    fn box_of(mask: &[bool], w: usize) -> (usize, usize, usize, usize) {
        let on: Vec<(usize, usize)> = mask.iter().enumerate().filter(|&(_, &m)| m).map(|(i, _)| (i % w, i / w)).collect();
        let xs = on.iter().map(|p| p.0);
        let ys = on.iter().map(|p| p.1);
        (xs.clone().min().unwrap(), xs.max().unwrap(), ys.clone().min().unwrap(), ys.max().unwrap())
    }

    #[test]
    fn a_threshold_below_one_half_grows_the_mask_and_above_shrinks_it() {
        // A 20x20 square in a 60x60 image, box filter half-width 4 (window 9 px): along an
        // edge the field is the covered fraction of the window's columns, (k + 1 − d)/(2k + 1)
        // at distance d outside. 0.3 keeps d ≤ 2 outside; 0.7 drops 2 pixels inside.
        let (w, h) = (60, 60);
        let mask = square(w, h, 20, 40, 20, 40);
        let grown = perturb(&mask, w, h, 4, 0.3, 1, (0, 0), (0, 0));
        assert_eq!(box_of(&grown, w), (18, 41, 18, 41));
        let shrunk = perturb(&mask, w, h, 4, 0.7, 1, (0, 0), (0, 0));
        assert_eq!(box_of(&shrunk, w), (22, 37, 22, 37));
        // Threshold ½ on a fine grid leaves a straight edge where it was (corners round off).
        let same = perturb(&mask, w, h, 4, 0.5, 1, (0, 0), (0, 0));
        assert_eq!(box_of(&same, w), (20, 39, 20, 39));
    }

    #[test]
    fn a_shift_moves_the_mask() {
        let (w, h) = (60, 60);
        let mask = square(w, h, 20, 40, 20, 40);
        let moved = perturb(&mask, w, h, 1, 0.5, 1, (0, 0), (3, -2));
        assert_eq!(box_of(&moved, w), (23, 42, 18, 37));
    }

    #[test]
    fn a_coarse_grid_keeps_the_mask_near_its_box() {
        let (w, h) = (64, 48);
        let mask = square(w, h, 17, 45, 9, 35);
        for cell in [2, 4, 8] {
            for phase in [0, 1, cell - 1] {
                let coarse = perturb(&mask, w, h, 2, 0.5, cell, (phase, phase), (0, 0));
                let (x0, x1, y0, y1) = box_of(&coarse, w);
                for (got, want) in [(x0, 17), (x1, 44), (y0, 9), (y1, 34)] {
                    assert!(got.abs_diff(want) <= cell / 2 + 1, "cell {cell} phase {phase}: {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn the_noise_is_seeded_per_frame_and_instance_and_honours_the_probability() {
        let (w, h) = (80u32, 60u32);
        let mask = square(80, 60, 20, 50, 15, 45);
        let bbox = PixelBox { x_min: 20.0, y_min: 15.0, x_max: 49.0, y_max: 44.0 };
        let frame = FrameId::synth(3, 1);
        let always = MaskNoise { probability: 1.0, seed: 7 };
        let a = noisy_mask(&mask, w, h, &bbox, &always, &frame, 2).unwrap();
        assert_eq!(Some(a.clone()), noisy_mask(&mask, w, h, &bbox, &always, &frame, 2));
        let others = [
            noisy_mask(&mask, w, h, &bbox, &MaskNoise { seed: 8, ..always }, &frame, 2),
            noisy_mask(&mask, w, h, &bbox, &always, &FrameId::synth(3, 2), 2),
            noisy_mask(&mask, w, h, &bbox, &always, &frame, 3),
        ];
        assert!(others.iter().all(|o| o.as_ref().is_some_and(|o| *o != a)), "each of seed, frame and instance changes the draw");
        let never = MaskNoise { probability: 0.0, seed: 7 };
        assert!((0..50).all(|i| noisy_mask(&mask, w, h, &bbox, &never, &FrameId::synth(i, 0), 1).is_none()));
        let half = MaskNoise { probability: 0.5, seed: 7 };
        let drawn = (0..400).filter(|&i| noisy_mask(&mask, w, h, &bbox, &half, &FrameId::synth(i, 0), 1).is_some()).count();
        assert!((150..250).contains(&drawn), "{drawn} of 400 drawn at p = 0.5");
    }
}
