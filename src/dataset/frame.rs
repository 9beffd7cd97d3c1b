//! Reading one frame of a NOCS-layout data set (CAMERA25, REAL275 or `msos synth` output) into
//! one [`Frame`] type, with every consistency check naming the file at fault.
//!
//! Decoding follows docs/architecture.md §4: colour as 3-channel RGB; coord `x = R/255, y = G/255,
//! z = 1 − B/255` (then −0.5 for object coordinates); depth uint16 mm or CAMERA's `G·256 + R`
//! (or the composed depth when asked for and present); the mask's channel 0 holds instance ids
//! with 255 for background; the meta file gives each id a class, and class 0 (distractors) is
//! skipped. GT instances are the non-distractor ids present in the mask, in increasing order.

use image::{GrayImage, RgbImage};
use nalgebra::{Point2, Point3};
use std::path::Path;

use super::gt::{AnyGtFile, GtPose, read_gt_file};
use super::layout::{DatasetSpec, FrameId, FramePaths};
use super::meta::{MetaLine, read_meta};
use super::{Category, DatasetError};
use crate::geometry::{ImageSize, Intrinsics};
use crate::io::intrinsics::read_intrinsics_json;
use crate::io::png::{Depth16Image, DepthEncoding, read_depth_png, read_mask_png, read_rgb_png};

/// Mask value of background pixels.
pub const MASK_BACKGROUND: u8 = 255;

/// Which depth image to load.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthChoice {
    Skip,
    /// The frame's own `_depth.png`.
    Raw,
    /// The composed depth when the set has one (CAMERA25), else the raw depth.
    PreferComposed,
    /// The composed depth; an error when there is none.
    Composed,
}

/// Whether to load ground-truth poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GtChoice {
    Skip,
    /// Poses when the GT file exists.
    IfPresent,
    /// An error when the GT file is missing.
    Required,
}

/// What [`read_frame`] loads besides colour, mask and meta (always read).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    pub coord: bool,
    pub depth: DepthChoice,
    pub gt: GtChoice,
}

impl Default for ReadOptions {
    /// Everything: coord, composed-or-raw depth, poses if present.
    fn default() -> Self {
        Self { coord: true, depth: DepthChoice::PreferComposed, gt: GtChoice::IfPresent }
    }
}

/// A loaded depth image.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameDepth {
    /// Millimetres, 0 = no measurement.
    pub depth_mm: Depth16Image,
    pub encoding: DepthEncoding,
    pub composed: bool,
}

/// A category instance of a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameInstance {
    pub instance_id: u8,
    pub category: Category,
    pub model: String,
    pub synset: Option<String>,
    pub pixel_count: usize,
    pub gt: Option<GtPose>,
}

/// One frame, decoded and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub id: FrameId,
    pub paths: FramePaths,
    pub intrinsics: Intrinsics,
    pub color: RgbImage,
    /// Instance ids, [`MASK_BACKGROUND`] elsewhere.
    pub mask: GrayImage,
    /// The coord image as stored; decode with [`decode_nocs`].
    pub coord: Option<RgbImage>,
    pub depth: Option<FrameDepth>,
    /// Every meta line, distractors included.
    pub meta: Vec<MetaLine>,
    /// Non-distractor instances present in the mask, by increasing id.
    pub instances: Vec<FrameInstance>,
}

/// The object-frame NOCS coordinate (−0.5..0.5) of a coord pixel.
pub fn decode_nocs(rgb: [u8; 3]) -> Point3<f64> {
    let c = |v: u8| f64::from(v) / 255.0;
    Point3::new(c(rgb[0]) - 0.5, c(rgb[1]) - 0.5, (1.0 - c(rgb[2])) - 0.5)
}

/// Per-pixel correspondences of one instance: NOCS coordinates and back-projected depth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Correspondences {
    pub nocs: Vec<Point3<f64>>,
    pub points_in_camera: Vec<Point3<f64>>,
    /// `(col, row)` of each pair.
    pub pixels: Vec<(u32, u32)>,
}

impl Frame {
    pub fn size(&self) -> ImageSize {
        ImageSize::new(self.color.width(), self.color.height())
    }

    /// For every mask pixel of `instance_id` with a depth reading: its decoded NOCS coordinate
    /// and the camera-frame point its depth back-projects to (how the NOCS GT poses were fitted).
    /// Needs coord and depth to be loaded.
    pub fn correspondences(&self, instance_id: u8) -> Result<Correspondences, DatasetError> {
        let (Some(coord), Some(depth)) = (&self.coord, &self.depth) else {
            return Err(DatasetError::Missing {
                path: self.paths.coord.clone(),
                what: "coord and depth (read the frame with both)".into(),
            });
        };
        let mut out = Correspondences::default();
        let width = self.mask.width() as usize;
        for (i, &id) in self.mask.as_raw().iter().enumerate() {
            let d_mm = depth.depth_mm.as_raw()[i];
            if id != instance_id || d_mm == 0 {
                continue;
            }
            let (col, row) = ((i % width) as u32, (i / width) as u32);
            let rgb = [coord.as_raw()[3 * i], coord.as_raw()[3 * i + 1], coord.as_raw()[3 * i + 2]];
            out.nocs.push(decode_nocs(rgb));
            let pixel = Point2::new(f64::from(col), f64::from(row));
            out.points_in_camera.push(self.intrinsics.back_project(&pixel, f64::from(d_mm) / 1000.0));
            out.pixels.push((col, row));
        }
        Ok(out)
    }
}

fn check_size(path: &Path, got: (u32, u32), want: ImageSize, against: &str) -> Result<(), DatasetError> {
    if got != (want.width, want.height) {
        return Err(DatasetError::Inconsistent {
            path: path.to_path_buf(),
            message: format!("image is {}x{} but {against} is {}x{}", got.0, got.1, want.width, want.height),
        });
    }
    Ok(())
}

fn require(path: &Path, what: &str) -> Result<(), DatasetError> {
    if path.is_file() { Ok(()) } else { Err(DatasetError::Missing { path: path.to_path_buf(), what: what.into() }) }
}

/// Reads and checks one frame.
pub fn read_frame(spec: &DatasetSpec, id: &FrameId, options: &ReadOptions) -> Result<Frame, DatasetError> {
    let paths = spec.frame_paths(id);
    require(&paths.color, "the colour image")?;
    require(&paths.mask, "the mask")?;
    require(&paths.meta, "the meta file")?;
    let color = read_rgb_png(&paths.color)?;
    let size = ImageSize::new(color.width(), color.height());
    let own = match paths.intrinsics.as_ref().filter(|p| p.is_file()) {
        Some(path) => Some(read_intrinsics_json(path)?),
        None => None,
    };
    let camera = own.unwrap_or(spec.intrinsics);
    if let Some(k_size) = camera.size() {
        check_size(&paths.color, color.dimensions(), k_size, if own.is_some() { "the frame's intrinsics" } else { "the data set's intrinsics" })?;
    }
    let intrinsics = camera
        .with_size(size)
        .map_err(|source| DatasetError::Geometry { path: paths.color.clone(), source })?;
    let mask = read_mask_png(&paths.mask)?;
    check_size(&paths.mask, mask.dimensions(), size, "the colour image")?;
    let meta = read_meta(&paths.meta)?;

    let coord = if options.coord {
        require(&paths.coord, "the coord image")?;
        let coord = read_rgb_png(&paths.coord)?;
        check_size(&paths.coord, coord.dimensions(), size, "the colour image")?;
        Some(coord)
    } else {
        None
    };
    let depth_path = match (options.depth, &paths.composed_depth) {
        (DepthChoice::Skip, _) => None,
        (DepthChoice::Raw, _) => Some((paths.depth.clone(), false)),
        (DepthChoice::PreferComposed, Some(c)) if c.is_file() => Some((c.clone(), true)),
        (DepthChoice::PreferComposed, _) => Some((paths.depth.clone(), false)),
        (DepthChoice::Composed, Some(c)) => Some((c.clone(), true)),
        (DepthChoice::Composed, None) => {
            return Err(DatasetError::Missing {
                path: spec.split_dir.clone(),
                what: "a composed-depth folder for this split".into(),
            });
        }
    };
    let depth = match depth_path {
        None => None,
        Some((path, composed)) => {
            require(&path, if composed { "the composed depth" } else { "the depth image" })?;
            let (depth_mm, encoding) = read_depth_png(&path)?;
            check_size(&path, depth_mm.dimensions(), size, "the colour image")?;
            Some(FrameDepth { depth_mm, encoding, composed })
        }
    };

    let mut counts = [0usize; 256];
    for &v in mask.as_raw() {
        counts[v as usize] += 1;
    }
    let mut instances = Vec::new();
    for id in 0..=254u8 {
        if counts[id as usize] == 0 {
            continue;
        }
        let line = meta.iter().find(|l| l.instance_id == id).ok_or_else(|| DatasetError::Inconsistent {
            path: paths.mask.clone(),
            message: format!(
                "{} pixels of instance {id} have no line in {}",
                counts[id as usize],
                paths.meta.display()
            ),
        })?;
        if line.class_id == 0 {
            continue;
        }
        let category = Category::from_class_id(line.class_id).ok_or_else(|| DatasetError::Inconsistent {
            path: paths.meta.clone(),
            message: format!("instance {id} has class id {}, not 0..=6", line.class_id),
        })?;
        instances.push(FrameInstance {
            instance_id: id,
            category,
            model: line.model.clone(),
            synset: line.synset.clone(),
            pixel_count: counts[id as usize],
            gt: None,
        });
    }

    let gt_path = match options.gt {
        GtChoice::Skip => None,
        GtChoice::IfPresent => paths.gt.clone().filter(|p| p.is_file()),
        GtChoice::Required => {
            let p = paths.gt.clone().ok_or_else(|| DatasetError::Missing {
                path: spec.split_dir.clone(),
                what: "a GT folder for this split".into(),
            })?;
            require(&p, "the ground-truth poses")?;
            Some(p)
        }
    };
    if let Some(gt_path) = gt_path {
        attach_gt(&mut instances, &read_gt_file(&gt_path)?, &gt_path)?;
    }
    Ok(Frame { id: id.clone(), paths, intrinsics, color, mask, coord, depth, meta, instances })
}

/// Gives each instance its pose: by instance id where the file has ids, else by order (checked
/// against the class ids).
fn attach_gt(instances: &mut [FrameInstance], file: &AnyGtFile, path: &Path) -> Result<(), DatasetError> {
    let inconsistent = |message: String| DatasetError::Inconsistent { path: path.to_path_buf(), message };
    let ours: Vec<u8> = instances.iter().map(|i| i.instance_id).collect();
    match file {
        AnyGtFile::Ours(f) => {
            let theirs: Vec<u8> = f.instances.iter().map(|r| r.instance_id).collect();
            if theirs != ours {
                return Err(inconsistent(format!("lists instances {theirs:?}, the mask holds {ours:?}")));
            }
            for (inst, r) in instances.iter_mut().zip(&f.instances) {
                if r.class_id != inst.category.class_id() {
                    return Err(inconsistent(format!(
                        "instance {} has class {} here and {} in the meta file",
                        r.instance_id,
                        r.class_id,
                        inst.category.class_id()
                    )));
                }
                inst.gt = Some(GtPose { rt: r.rt, scales: r.scales, handle_visible: r.handle_visibility != 0 });
            }
        }
        AnyGtFile::Converted(c) => {
            if let Some(ids) = &c.gt_instance_ids
                && *ids != ours
            {
                return Err(inconsistent(format!("lists instances {ids:?}, the mask holds {ours:?}")));
            }
            let classes: Vec<u8> = instances.iter().map(|i| i.category.class_id()).collect();
            if c.gt_class_ids != classes {
                return Err(inconsistent(format!(
                    "class ids {:?} do not match the mask's instances (classes {classes:?})",
                    c.gt_class_ids
                )));
            }
            for (k, inst) in instances.iter_mut().enumerate() {
                inst.gt = Some(GtPose {
                    rt: c.gt_rts[k],
                    scales: c.gt_scales[k],
                    handle_visible: c.gt_handle_visibility[k] != 0,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nocs_decoding_flips_z() {
        let p = decode_nocs([255, 0, 255]);
        assert_eq!((p.x, p.y, p.z), (0.5, -0.5, -0.5));
        let q = decode_nocs([0, 255, 0]);
        assert_eq!((q.x, q.y, q.z), (-0.5, 0.5, 0.5));
    }
}
