//! Where the pose stage takes its two inputs from (issue 6 item 4): the depth it back-projects
//! and the NOCS coordinates it fits them to. Study and oracle runs swap either for a given map,
//! so the pipeline can be checked against ground truth one piece at a time.
//!
//! | | [`DepthSource`] | [`NocsSource`] |
//! |---|---|---|
//! | default | `Rendered`: `D_r`, the lifted MSOS mesh rendered alone (the paper's RGB pipeline) | `Model`: the NOCS network on the crop, sampled at the crop pixel nearest each image pixel |
//! | given | `Observed(&DepthMap)`: a measured depth map (the RGB-D NOCS pipeline) | `Gt(&NocsMap)`: a per-image coordinate map (a data set's coord PNG), read at the image pixel itself |
//!
//! The pose is fitted on the detection's mask ∩ pixels with a valid depth ∩ pixels with a valid
//! coordinate. With an observed depth the pose no longer depends on the MSOS mesh: the mesh is
//! still made, lifted and written (its placement is the network's), but the pose is solved
//! against the measured surface, as NOCS does. With `--nocs gt` the NOCS network is not run.
//!
//! Both maps are per image pixel, row-major, of the image's size; a map of another size is an
//! error of the run ([`crate::pipeline::predict::predict_image`] checks it).

use image::RgbImage;

use crate::geometry::ImageSize;
use crate::io::png::Depth16Image;
use crate::pipeline::PipelineError;

/// A depth map in metres, one value per pixel; `0`, negative or non-finite = no measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthMap {
    size: ImageSize,
    depth_m: Vec<f32>,
}

impl DepthMap {
    /// A map of `size` from row-major depths in metres. Errors when the length is not the
    /// image's pixel count.
    pub fn new(size: ImageSize, depth_m: Vec<f32>) -> Result<Self, PipelineError> {
        if depth_m.len() != size.area() {
            return Err(PipelineError::Predict(format!(
                "a depth map of {} values for a {}x{} image ({} pixels)",
                depth_m.len(),
                size.width,
                size.height,
                size.area()
            )));
        }
        Ok(Self { size, depth_m })
    }

    /// A uint16 millimetre depth image (as the data sets and `msos predict` write them; 0 = no
    /// measurement).
    pub fn from_depth_mm(image: &Depth16Image) -> Self {
        Self {
            size: ImageSize::new(image.width(), image.height()),
            depth_m: image.as_raw().iter().map(|&mm| f32::from(mm) / 1000.0).collect(),
        }
    }

    pub fn size(&self) -> ImageSize {
        self.size
    }

    /// Row-major depths in metres, invalid values as given.
    pub fn depth_m(&self) -> &[f32] {
        &self.depth_m
    }

    /// The depth at `(col, row)` when it is a measurement (finite, > 0).
    pub fn at(&self, col: u32, row: u32) -> Option<f64> {
        if col >= self.size.width || row >= self.size.height {
            return None;
        }
        let d = self.depth_m[row as usize * self.size.width as usize + col as usize];
        is_valid_depth(d).then_some(f64::from(d))
    }
}

/// Whether a depth value is a measurement.
pub fn is_valid_depth(depth_m: f32) -> bool {
    depth_m.is_finite() && depth_m > 0.0
}

/// A per-pixel NOCS coordinate map: NOCS colours in `[0, 1]³` (object coordinate + ½, object
/// frame of docs/architecture.md §3, z **not** flipped: the network's convention); pixels without a
/// coordinate hold NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct NocsMap {
    size: ImageSize,
    colors: Vec<[f32; 3]>,
}

impl NocsMap {
    /// A map of `size` from row-major colours (NaN in any channel = no coordinate). Errors when
    /// the length is not the image's pixel count.
    pub fn new(size: ImageSize, colors: Vec<[f32; 3]>) -> Result<Self, PipelineError> {
        if colors.len() != size.area() {
            return Err(PipelineError::Predict(format!(
                "a NOCS map of {} values for a {}x{} image ({} pixels)",
                colors.len(),
                size.width,
                size.height,
                size.area()
            )));
        }
        Ok(Self { size, colors })
    }

    /// A data set's coord image (docs/architecture.md §4: `x = R/255`, `y = G/255`, `z = 1 − B/255`). Black
    /// pixels `(0, 0, 0)` are the files' "no object" value and get no coordinate: they would
    /// decode to the corner `(−½, −½, +½)`, which no unit-diagonal object reaches.
    pub fn from_coord_png(coord: &RgbImage) -> Self {
        let colors = coord
            .pixels()
            .map(|p| {
                let [r, g, b] = p.0;
                if (r, g, b) == (0, 0, 0) {
                    [f32::NAN; 3]
                } else {
                    [f32::from(r) / 255.0, f32::from(g) / 255.0, 1.0 - f32::from(b) / 255.0]
                }
            })
            .collect();
        Self { size: ImageSize::new(coord.width(), coord.height()), colors }
    }

    pub fn size(&self) -> ImageSize {
        self.size
    }

    /// The colour at row-major pixel index `k` when it has one.
    pub fn color(&self, k: usize) -> Option<[f32; 3]> {
        self.colors.get(k).copied().filter(|c| c.iter().all(|v| v.is_finite()))
    }
}

/// The depth the pose stage back-projects.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum DepthSource<'a> {
    /// `D_r`, the rendered depth of the lifted MSOS mesh.
    #[default]
    Rendered,
    /// A measured depth map of the image.
    Observed(&'a DepthMap),
}

/// Which kind of [`DepthSource`] ran (what the results record).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthMode {
    #[default]
    Rendered,
    Observed,
}

impl DepthMode {
    /// `"rendered"` or `"observed"`, as in the JSON output and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rendered => "rendered",
            Self::Observed => "observed",
        }
    }
}

impl DepthSource<'_> {
    pub fn mode(&self) -> DepthMode {
        match self {
            Self::Rendered => DepthMode::Rendered,
            Self::Observed(_) => DepthMode::Observed,
        }
    }
}

/// The NOCS coordinates the pose stage fits the depth to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum NocsSource<'a> {
    /// The NOCS network on the crop.
    #[default]
    Model,
    /// A given per-image coordinate map.
    Gt(&'a NocsMap),
}

/// Which kind of [`NocsSource`] ran (what the results record).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NocsMode {
    #[default]
    Model,
    Gt,
}

impl NocsMode {
    /// `"model"` or `"gt"`, as in the JSON output and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Model => "model",
            Self::Gt => "gt",
        }
    }
}

impl NocsSource<'_> {
    pub fn mode(&self) -> NocsMode {
        match self {
            Self::Model => NocsMode::Model,
            Self::Gt(_) => NocsMode::Gt,
        }
    }
}

/// The pose stage's sources for one image; the default is the paper's RGB pipeline
/// (`rendered` depth, `model` NOCS).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PredictModes<'a> {
    pub depth: DepthSource<'a>,
    pub nocs: NocsSource<'a>,
}

impl<'a> PredictModes<'a> {
    /// The modes of the given maps: an observed depth map, else the rendered depth; a GT NOCS
    /// map, else the NOCS network. The one place `msos predict` and `msos batch` build them.
    pub fn from_maps(observed_depth: Option<&'a DepthMap>, gt_nocs: Option<&'a NocsMap>) -> Self {
        Self {
            depth: observed_depth.map_or(DepthSource::Rendered, DepthSource::Observed),
            nocs: gt_nocs.map_or(NocsSource::Model, NocsSource::Gt),
        }
    }

    /// Checks that the given maps are of the image's size.
    pub fn check_size(&self, size: ImageSize) -> Result<(), PipelineError> {
        let wrong = |what: &str, got: ImageSize| {
            PipelineError::Predict(format!("the {what} is {}x{} but the image is {}x{}", got.width, got.height, size.width, size.height))
        };
        if let DepthSource::Observed(map) = self.depth
            && map.size() != size
        {
            return Err(wrong("observed depth map", map.size()));
        }
        if let NocsSource::Gt(map) = self.nocs
            && map.size() != size
        {
            return Err(wrong("GT NOCS map", map.size()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_decode_the_file_conventions_and_check_sizes() {
        let depth = Depth16Image::from_raw(2, 1, vec![0, 1250]).unwrap();
        let map = DepthMap::from_depth_mm(&depth);
        assert_eq!((map.at(0, 0), map.at(1, 0), map.at(2, 0)), (None, Some(f64::from(1.25f32)), None));
        assert!(DepthMap::new(ImageSize::new(2, 2), vec![1.0; 3]).is_err());

        let coord = RgbImage::from_raw(2, 1, vec![0, 0, 0, 255, 0, 255]).unwrap();
        let nocs = NocsMap::from_coord_png(&coord);
        assert_eq!(nocs.color(0), None);
        assert_eq!(nocs.color(1), Some([1.0, 0.0, 0.0]));
        assert!(NocsMap::new(ImageSize::new(1, 1), vec![]).is_err());

        let modes = PredictModes { depth: DepthSource::Observed(&map), nocs: NocsSource::Gt(&nocs) };
        assert!(modes.check_size(ImageSize::new(2, 1)).is_ok());
        let err = modes.check_size(ImageSize::new(3, 1)).unwrap_err().to_string();
        assert!(err.contains("observed depth map is 2x1"), "{err}");
        assert_eq!((modes.depth.mode().name(), modes.nocs.mode().name()), ("observed", "gt"));
        assert_eq!(PredictModes::default().depth.mode(), DepthMode::Rendered);
    }
}
