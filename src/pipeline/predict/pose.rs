//! The pose stage: NOCS coordinates of the crop against the back-projected rendered depth `D_r`,
//! on the pixels of the detection mask that the lifted mesh covers → `camera_from_object` and
//! the object's size. (Study and oracle runs swap either input for a given map:
//! [`super::modes`], [`correspondences_from`].)
//!
//! For each such image pixel `(col, row)`, the source point is the NOCS network's value at the
//! crop pixel nearest to it ([`CropWindow::crop_from_image`], rounded), minus ½ (object frame,
//! unit box diagonal); the target point is [`Intrinsics::back_project`] of the pixel at `D_r`.
//! RANSAC + Umeyama ([`ransac_similarity`]) fits `target ≈ s·R·source + t`, which is
//! `camera_from_object` itself: `s` = metric diagonal, `R` object → camera, `t` the centre.
//!
//! **Extents** (the NOCS record's `scales`) are `2·max|nocs|` per axis over the *inlier* source
//! points, and the metric size is `s · extents`. The NOCS code takes the same bound over all
//! mask points; with predicted coordinates an outlier would set the bound, so only the points
//! the similarity agrees with count here. For a partly visible object this underestimates the
//! hidden side, as in NOCS.

use nalgebra::{Point2, Point3, Similarity3, Vector3};
use rand::Rng;

use crate::geometry::similarity::{ransac_similarity, RansacConfig};
use crate::geometry::{ImageSize, Intrinsics};
use super::modes::{is_valid_depth, NocsMap};
use crate::pipeline::crop::CropWindow;

/// Settings of the pose stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseConfig {
    pub ransac: RansacConfig,
    /// Fewer correspondences than this are a failure (too little of the object is seen).
    pub min_correspondences: usize,
}

impl Default for PoseConfig {
    fn default() -> Self {
        Self { ransac: RansacConfig::default(), min_correspondences: 32 }
    }
}

/// Source and target points of the pose fit, one pair per pixel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Correspondences {
    /// NOCS coordinates − ½ (object frame, unit box diagonal).
    pub nocs: Vec<Point3<f64>>,
    /// Back-projected rendered depth, camera frame, metres.
    pub points_in_camera: Vec<Point3<f64>>,
    /// `(col, row)` of each pair.
    pub pixels: Vec<(u32, u32)>,
}

/// The solved pose of one object.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseResult {
    /// NOCS object frame → camera frame; the scale is the metric box diagonal.
    pub camera_from_object: Similarity3<f64>,
    /// Unit-diagonal extents along the object axes (the NOCS `scales`).
    pub extents: Vector3<f64>,
    /// `s · extents`, metres.
    pub size_m: Vector3<f64>,
    pub correspondences: usize,
    pub inliers: usize,
    pub ransac_iterations: usize,
}

/// Where the source (NOCS) point of a pixel comes from.
#[derive(Debug, Clone, Copy)]
pub enum NocsSamples<'a> {
    /// The NOCS network's output for the crop `window`: `[3, P, P]` colours in `[0, 1]`, read at
    /// the crop pixel nearest the image pixel.
    Crop { window: &'a CropWindow, map: &'a [f32] },
    /// A per-image map, read at the image pixel itself.
    Image(&'a NocsMap),
}

/// The pairs of the pixels where `mask` is set and `rendered_depth_m` is finite and positive.
/// `nocs_map` is the NOCS network's output for the crop `window`: `[3, P, P]` colours in
/// `[0, 1]`. Pixels whose crop position falls outside the crop, or whose NOCS value is not
/// finite, are skipped. `mask` and `rendered_depth_m` are row-major of `size`.
pub fn correspondences(
    mask: &[bool],
    rendered_depth_m: &[f32],
    size: ImageSize,
    intrinsics: &Intrinsics,
    window: &CropWindow,
    nocs_map: &[f32],
) -> Correspondences {
    correspondences_from(mask, rendered_depth_m, size, intrinsics, NocsSamples::Crop { window, map: nocs_map })
}

/// The pairs of the pixels where `mask` is set, `depth_m` is a measurement (finite, > 0: the
/// rendered `D_r` or an observed map, see [`super::modes`]) and `nocs` has a finite
/// coordinate. `mask` and `depth_m` are row-major of `size`; inputs of other sizes give no pairs.
pub fn correspondences_from(
    mask: &[bool],
    depth_m: &[f32],
    size: ImageSize,
    intrinsics: &Intrinsics,
    nocs: NocsSamples<'_>,
) -> Correspondences {
    let mut out = Correspondences::default();
    if mask.len() != size.area() || depth_m.len() != size.area() {
        return out;
    }
    match nocs {
        NocsSamples::Crop { window, map } if map.len() != 3 * window.size_px * window.size_px => return out,
        NocsSamples::Image(map) if map.size() != size => return out,
        _ => {}
    }
    let width = size.width as usize;
    for (k, (&inside, &depth)) in mask.iter().zip(depth_m).enumerate() {
        if !inside || !is_valid_depth(depth) {
            continue;
        }
        let (col, row) = (k % width, k / width);
        let pixel = Point2::new(col as f64, row as f64);
        let color = match nocs {
            NocsSamples::Crop { window, map } => {
                let p = window.size_px;
                let plane = p * p;
                let at = window.crop_from_image(&pixel);
                let (i, j) = (at.x.round(), at.y.round());
                if !(i >= 0.0 && j >= 0.0 && i < p as f64 && j < p as f64) {
                    continue;
                }
                let c = j as usize * p + i as usize;
                [map[c], map[plane + c], map[2 * plane + c]]
            }
            NocsSamples::Image(map) => match map.color(k) {
                Some(color) => color,
                None => continue,
            },
        };
        if !color.iter().all(|v| v.is_finite()) {
            continue;
        }
        out.nocs.push(Point3::new(f64::from(color[0]) - 0.5, f64::from(color[1]) - 0.5, f64::from(color[2]) - 0.5));
        out.points_in_camera.push(intrinsics.back_project(&pixel, f64::from(depth)));
        out.pixels.push((col as u32, row as u32));
    }
    out
}

/// Fits the pose to the correspondences. `Err` says why there is none (too few pairs, no
/// consensus, degenerate points): a per-object failure.
pub fn solve_pose<R: Rng + ?Sized>(pairs: &Correspondences, config: &PoseConfig, rng: &mut R) -> Result<PoseResult, String> {
    let n = pairs.nocs.len();
    if n < config.min_correspondences {
        return Err(format!("{n} correspondences (mask ∩ rendered mesh), fewer than {}", config.min_correspondences));
    }
    let fit = ransac_similarity(&pairs.nocs, &pairs.points_in_camera, &config.ransac, rng).map_err(|err| format!("RANSAC: {err}"))?;
    let extents = fit
        .inliers
        .iter()
        .fold(Vector3::zeros(), |acc: Vector3<f64>, &i| acc.sup(&pairs.nocs[i].coords.abs()))
        * 2.0;
    let camera_from_object = fit.target_from_source;
    Ok(PoseResult {
        camera_from_object,
        extents,
        size_m: extents * camera_from_object.scaling(),
        correspondences: n,
        inliers: fit.inliers.len(),
        ransac_iterations: fit.iterations,
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::pipeline::crop::{CropConfig, PixelBox};

    #[test]
    fn exact_pairs_give_the_similarity_and_inlier_extents() {
        // A flat-ish NOCS patch seen through an identity crop (tau = 1): every pixel is a pair.
        let k = Intrinsics::new(100.0, 100.0, 3.5, 3.5, None).unwrap();
        let size = ImageSize::new(8, 8);
        let bbox = PixelBox { x_min: 0.0, y_min: 0.0, x_max: 7.0, y_max: 7.0 };
        let window = CropWindow::for_box(&bbox, &CropConfig { size_px: 8, margin: 0.0 }).unwrap();
        let truth = Similarity3::from_parts(Translation3::new(0.01, -0.02, 0.8), UnitQuaternion::from_euler_angles(0.2, 0.1, -0.3), 0.3);
        let inverse = truth.inverse();
        let mut nocs_map = vec![0.0f32; 3 * 64];
        let mut depth = vec![0.0f32; 64];
        for k_px in 0..64 {
            let (col, row) = ((k_px % 8) as f64, (k_px / 8) as f64);
            // A tilted plane in the camera frame: z = 0.8 + 0.01·col − 0.005·row.
            let z = 0.8 + 0.01 * col - 0.005 * row;
            let point = k.back_project(&Point2::new(col, row), z);
            let object = inverse.transform_point(&point);
            for c in 0..3 {
                nocs_map[c * 64 + k_px] = (object[c] + 0.5) as f32;
            }
            depth[k_px] = z as f32;
        }
        let mask = vec![true; 64];
        let pairs = correspondences(&mask, &depth, size, &k, &window, &nocs_map);
        assert_eq!(pairs.nocs.len(), 64);
        let config = PoseConfig { min_correspondences: 10, ..PoseConfig::default() };
        let pose = solve_pose(&pairs, &config, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!(pose.inliers, 64);
        // f32 storage of depth and NOCS limits the agreement to ~1e-6 relative.
        assert!((pose.camera_from_object.scaling() - 0.3).abs() < 1e-4, "{}", pose.camera_from_object.scaling());
        assert!((pose.camera_from_object.isometry.translation.vector - truth.isometry.translation.vector).norm() < 1e-4);
        let expected = pairs.nocs.iter().fold(Vector3::zeros(), |a: Vector3<f64>, p| a.sup(&p.coords.abs())) * 2.0;
        assert!((pose.extents - expected).norm() < 1e-12);
        assert!((pose.size_m - expected * pose.camera_from_object.scaling()).norm() < 1e-12);

        // Unmasked and unrendered pixels give no pairs; too few pairs are a failure.
        let none = correspondences(&[false; 64], &depth, size, &k, &window, &nocs_map);
        assert!(none.nocs.is_empty());
        let err = solve_pose(&none, &config, &mut ChaCha8Rng::seed_from_u64(1)).unwrap_err();
        assert!(err.contains("0 correspondences"), "{err}");
        let unrendered = correspondences(&mask, &[f32::INFINITY; 64], size, &k, &window, &nocs_map);
        assert!(unrendered.nocs.is_empty());
    }
}
