//! The detector's part of the model check: recall, precision, mean best mask IoU and score
//! calibration over synthetic frames, and its detections on real photographs (negatives: every
//! one is false; positives: hand-drawn COCO masks).

use std::path::{Path, PathBuf};

use super::{check_error, CalibrationBin, CheckFigures, RealPhotoFigures, LARGE_PX};
use crate::dataset::Frame;
use crate::eval::detection::{match_masks, LabelledMask, MaskMatches};
use crate::io::detections::{read_detections, DetectionOptions};
use crate::io::photo::{is_photo_file_name, read_photo};
use crate::pipeline::batch::instance_mask;
use crate::pipeline::detector::{Detection, DetectorConfig};
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::PipelineError;

/// The lowest score the calibration bins look at.
pub const CALIBRATION_FLOOR: f32 = 0.05;

/// The detector's figures over synthetic frames, added one frame at a time: recall, precision
/// and mean best IoU at the model's default threshold, and the precision per score bin
/// (detections down to [`CALIBRATION_FLOOR`]).
pub(super) struct DetectorTally<'a> {
    detector: &'a DetectorModel,
    threshold: f32,
    gt: usize,
    gt_large: usize,
    found: usize,
    found_large: usize,
    detections: usize,
    hits: usize,
    best_ious: Vec<f64>,
    /// (score, hit) of every detection down to the calibration floor.
    scored: Vec<(f32, bool)>,
}

impl<'a> DetectorTally<'a> {
    pub(super) fn new(detector: &'a DetectorModel) -> Self {
        Self {
            detector,
            threshold: detector.default_score_threshold(),
            gt: 0,
            gt_large: 0,
            found: 0,
            found_large: 0,
            detections: 0,
            hits: 0,
            best_ious: Vec::new(),
            scored: Vec::new(),
        }
    }

    pub(super) fn add(&mut self, frame: &Frame) -> Result<(), PipelineError> {
        let (w, h) = (frame.color.width(), frame.color.height());
        let config = DetectorConfig { score_threshold: Some(CALIBRATION_FLOOR.min(self.threshold)), ..DetectorConfig::default() };
        let all = self.detector.detect(frame.color.as_raw(), w, h, &config)?;
        let gt_masks: Vec<Vec<bool>> = frame.instances.iter().map(|i| instance_mask(frame, i.instance_id)).collect();
        let all_matches = match_frame(frame, &gt_masks, &all);
        self.scored.extend(all.iter().zip(&all_matches.detection_hits).map(|(d, &hit)| (d.score, hit)));
        let kept: Vec<Detection> = all.into_iter().filter(|d| d.score >= self.threshold).collect();
        let matches = match_frame(frame, &gt_masks, &kept);
        self.detections += kept.len();
        self.hits += matches.detection_hits.iter().filter(|h| **h).count();
        for (instance, &best) in frame.instances.iter().zip(&matches.best_iou) {
            self.gt += 1;
            self.best_ious.push(best);
            self.found += usize::from(best >= 0.5);
            if instance.pixel_count >= LARGE_PX {
                self.gt_large += 1;
                self.found_large += usize::from(best >= 0.5);
            }
        }
        Ok(())
    }

    pub(super) fn finish(&self, figures: &mut CheckFigures) {
        figures.gt_instances = self.gt;
        figures.large_gt_instances = self.gt_large;
        figures.detections = self.detections;
        figures.detector_recall_at_iou50 = self.found as f64 / self.gt.max(1) as f64;
        figures.detector_recall_at_iou50_large = self.found_large as f64 / self.gt_large.max(1) as f64;
        figures.detector_precision_at_iou50 = self.hits as f64 / self.detections.max(1) as f64;
        figures.detector_mean_best_mask_iou = mean_or_nan(&self.best_ious);
        figures.detector_score_threshold = self.threshold;
        let edges = [CALIBRATION_FLOOR, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0001];
        figures.detector_calibration = edges
            .windows(2)
            .map(|e| {
                let inside: Vec<bool> = self.scored.iter().filter(|(s, _)| *s >= e[0] && *s < e[1]).map(|(_, hit)| *hit).collect();
                CalibrationBin {
                    score_from: e[0],
                    score_to: e[1].min(1.0),
                    detections: inside.len(),
                    precision_at_iou50: inside.iter().filter(|h| **h).count() as f64 / inside.len().max(1) as f64,
                }
            })
            .collect();
    }
}

/// The mean, NaN for no values (a figure that was not measured).
pub(super) fn mean_or_nan(values: &[f64]) -> f64 {
    if values.is_empty() {
        f64::NAN
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// GT masks of a frame against its detections.
fn match_frame(frame: &Frame, gt_masks: &[Vec<bool>], detections: &[Detection]) -> MaskMatches {
    let gt: Vec<LabelledMask> = frame.instances.iter().zip(gt_masks).map(|(i, m)| LabelledMask { category: i.category, mask: m }).collect();
    let dets: Vec<LabelledMask> = detections.iter().map(|d| LabelledMask { category: d.category, mask: &d.mask }).collect();
    match_masks(&dets, &gt, 0.5)
}

/// The real photographs the detector is checked on (`--negatives`, `--positives`).
#[derive(Debug, Clone, Copy, Default)]
pub struct RealPhotoSources<'a> {
    /// A folder of photographs (JPEG, PNG) with none of the six classes.
    pub negatives: Option<&'a Path>,
    /// A COCO annotation file of hand-drawn objects, the photos beside it by `file_name`.
    pub positives: Option<&'a Path>,
}

/// The detector at its default threshold on the real photographs (`None` when no source is
/// given): detections per negative photo, and on the positives recall, precision and the mean
/// best mask IoU at mask IoU 0.5. Errors name the folder, file or photo.
pub fn detector_on_real_photos(detector: &DetectorModel, sources: &RealPhotoSources<'_>) -> Result<Option<RealPhotoFigures>, PipelineError> {
    if sources.negatives.is_none() && sources.positives.is_none() {
        return Ok(None);
    }
    let mut fig = RealPhotoFigures::default();
    if let Some(dir) = sources.negatives {
        let entries = std::fs::read_dir(dir).map_err(check_error(format!("reading --negatives {}", dir.display())))?;
        let mut photos: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_photo_file_name(p))
            .collect();
        photos.sort();
        if photos.is_empty() {
            return Err(PipelineError::Check(format!("--negatives {}: no JPEG or PNG files", dir.display())));
        }
        for path in &photos {
            let photo = read_photo(path).map_err(check_error("a negative photo"))?;
            let n = detector.detect(photo.as_raw(), photo.width(), photo.height(), &DetectorConfig::default())?.len();
            fig.negative_photos += 1;
            fig.negative_detections += n;
            if n > 0 {
                fig.negative_photos_with_detections.push((path.file_name().unwrap_or_default().to_string_lossy().into_owned(), n));
            }
        }
        fig.negative_detections_per_photo = fig.negative_detections as f64 / fig.negative_photos as f64;
    }
    if let Some(file) = sources.positives {
        let fail = |problem: &str| PipelineError::Check(format!("--positives {}: {problem}", file.display()));
        let text = std::fs::read_to_string(file).map_err(check_error(format!("reading --positives {}", file.display())))?;
        let value: serde_json::Value = serde_json::from_str(&text).map_err(check_error(format!("--positives {} is not JSON", file.display())))?;
        let images = value.get("images").and_then(|v| v.as_array()).ok_or_else(|| fail("no `images` list (a COCO annotation file is expected)"))?;
        let folder = file.parent().unwrap_or(Path::new("."));
        let (mut found, mut hits, mut ious) = (0usize, 0usize, Vec::new());
        for image in images {
            let name = image.get("file_name").and_then(|v| v.as_str()).ok_or_else(|| fail("an image without file_name"))?;
            let photo = read_photo(&folder.join(name)).map_err(check_error("a positive photo"))?;
            let (w, h) = photo.dimensions();
            let options = DetectionOptions { image_file_name: Some(name.to_owned()), ..DetectionOptions::default() };
            let gt = read_detections(file, w, h, &options).map_err(check_error(format!("annotations of {name}")))?;
            let detections = detector.detect(photo.as_raw(), w, h, &DetectorConfig::default())?;
            let gt_masks: Vec<LabelledMask> = gt.detections.iter().map(|g| LabelledMask { category: g.category, mask: &g.mask }).collect();
            let dets: Vec<LabelledMask> = detections.iter().map(|d| LabelledMask { category: d.category, mask: &d.mask }).collect();
            let m = match_masks(&dets, &gt_masks, 0.5);
            fig.positive_photos += 1;
            fig.positive_objects += gt_masks.len();
            fig.positive_detections += detections.len();
            found += m.found(0.5);
            hits += m.detection_hits.iter().filter(|h| **h).count();
            for (g, &best) in gt.detections.iter().zip(&m.best_iou) {
                ious.push(best);
                fig.positive_objects_best_iou.push((name.to_owned(), g.category.name().to_owned(), best));
            }
        }
        fig.positive_recall_at_iou50 = found as f64 / fig.positive_objects.max(1) as f64;
        fig.positive_precision_at_iou50 = hits as f64 / fig.positive_detections.max(1) as f64;
        fig.positive_mean_best_mask_iou = mean_or_nan(&ious);
    }
    Ok(Some(fig))
}
