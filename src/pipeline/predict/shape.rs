//! The shape stage: the MSOS network's voxel logits → occupancy → the mesh `M_norm` in the
//! normalised view frame (see [`crate::pipeline::targets`]).
//!
//! A voxel is occupied when its logit exceeds [`ShapeConfig::logit_threshold`] (0 = probability
//! ½; NaN logits count as empty). With [`ShapeConfig::keep_largest_component`] only the largest
//! 6-connected component is kept: a stray voxel far from the object would otherwise widen the
//! mesh's projected bounds, and the lifting fits exactly those bounds to the detected box. The
//! occupancy is then cubified ([`crate::geometry::cubify`]) on the grid over `[-0.5, 0.5]³`, so the
//! mesh is watertight, outward counter-clockwise (back faces can be culled) and in units of the
//! object's box diagonal. The graph-conv refinement of the paper follows in [`crate::pipeline::refine`].

use std::collections::VecDeque;

use crate::geometry::cubify::{close_non_manifold, cubify};
use crate::geometry::voxel::VoxelGrid;
use crate::geometry::TriMesh;

/// Settings of the shape stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeConfig {
    /// A voxel is occupied when its logit is strictly above this (0 = probability ½).
    pub logit_threshold: f32,
    /// Keep only the largest 6-connected component of occupied voxels.
    pub keep_largest_component: bool,
}

impl Default for ShapeConfig {
    fn default() -> Self {
        Self { logit_threshold: 0.0, keep_largest_component: true }
    }
}

/// What the shape stage made of one object's logits.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeResult {
    /// `M_norm` in the normalised view frame: the cubified occupancy, refined when `refined`.
    pub mesh_in_view: TriMesh,
    /// Voxels above the threshold.
    pub occupied_voxels: usize,
    /// Voxels kept after the component filter (= `occupied_voxels` without it).
    pub kept_voxels: usize,
    /// Voxels filled so the mesh is a 2-manifold ([`close_non_manifold`]: edge- and
    /// corner-only contacts removed).
    pub closed_voxels: usize,
    /// Whether `mesh_in_view` is the refinement stage's output (set by the pipeline) rather than
    /// the cubified voxels.
    pub refined: bool,
}

/// `M_norm` from `V³` voxel logits (index `(z·V + y)·V + x`). `Err` says why there is no mesh
/// (wrong length, no voxel above the threshold): a per-object failure, not an error of the run.
pub fn mesh_from_voxel_logits(logits: &[f32], resolution: usize, config: &ShapeConfig) -> Result<ShapeResult, String> {
    if resolution == 0 || logits.len() != resolution.pow(3) {
        return Err(format!("{} voxel logits do not make a {resolution}³ grid", logits.len()));
    }
    let occupancy: Vec<bool> = logits.iter().map(|&l| l > config.logit_threshold).collect();
    if !occupancy.contains(&true) {
        return Err(format!("no voxel logit is above {} (the network predicts an empty shape)", config.logit_threshold));
    }
    mesh_from_occupancy(occupancy, resolution, config.keep_largest_component)
}

/// `M_norm` from a `V³` occupancy (index `(z·V + y)·V + x`), the same way as from logits: the
/// refinement stage's training meshes (`msos crops`) are made from GT occupancy by this function
/// so that they are built exactly as at inference.
pub fn mesh_from_occupancy(mut occupancy: Vec<bool>, resolution: usize, keep_largest_component: bool) -> Result<ShapeResult, String> {
    if resolution == 0 || occupancy.len() != resolution.pow(3) {
        return Err(format!("{} voxels do not make a {resolution}³ grid", occupancy.len()));
    }
    let occupied_voxels = occupancy.iter().filter(|&&o| o).count();
    if occupied_voxels == 0 {
        return Err("the occupancy is empty".to_owned());
    }
    if keep_largest_component {
        occupancy = largest_component(&occupancy, resolution);
    }
    let kept_voxels = occupancy.iter().filter(|&&o| o).count();
    let mut grid = VoxelGrid::from_occupancy(resolution, nalgebra::Point3::new(-0.5, -0.5, -0.5), 1.0 / resolution as f64, occupancy)
        .map_err(|err| format!("voxel grid: {err}"))?;
    // Meshes robots can use: closed 2-manifolds (every edge in two triangles).
    let closed_voxels = close_non_manifold(&mut grid);
    let mesh_in_view = cubify(&grid).map_err(|err| format!("cubify: {err}"))?;
    if mesh_in_view.triangles().is_empty() {
        return Err("cubify gave no faces".to_owned());
    }
    Ok(ShapeResult { mesh_in_view, occupied_voxels, kept_voxels, closed_voxels, refined: false })
}

/// The largest 6-connected component of an `n³` occupancy (the first found on ties, in index
/// order, so the result is deterministic).
fn largest_component(occupancy: &[bool], n: usize) -> Vec<bool> {
    const UNSEEN: u32 = u32::MAX;
    let mut label = vec![UNSEEN; occupancy.len()];
    let (mut best_label, mut best_size) = (UNSEEN, 0usize);
    let mut queue = VecDeque::new();
    let mut next = 0u32;
    for start in 0..occupancy.len() {
        if !occupancy[start] || label[start] != UNSEEN {
            continue;
        }
        label[start] = next;
        queue.push_back(start);
        let mut size = 0usize;
        while let Some(k) = queue.pop_front() {
            size += 1;
            let (x, y, z) = (k % n, (k / n) % n, k / (n * n));
            let neighbours = [
                (x > 0).then(|| k - 1),
                (x + 1 < n).then(|| k + 1),
                (y > 0).then(|| k - n),
                (y + 1 < n).then(|| k + n),
                (z > 0).then(|| k - n * n),
                (z + 1 < n).then(|| k + n * n),
            ];
            for m in neighbours.into_iter().flatten() {
                if occupancy[m] && label[m] == UNSEEN {
                    label[m] = next;
                    queue.push_back(m);
                }
            }
        }
        if size > best_size {
            (best_label, best_size) = (next, size);
        }
        next += 1;
    }
    label.iter().map(|&l| l == best_label && l != UNSEEN).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_becomes_a_closed_mesh_in_the_unit_cube_and_strays_are_dropped() {
        let n = 8;
        let mut logits = vec![-3.0f32; n * n * n];
        // A 4×2×3 block at x 2..6, y 3..5, z 1..4, plus one stray voxel in a corner.
        for z in 1..4 {
            for y in 3..5 {
                for x in 2..6 {
                    logits[(z * n + y) * n + x] = 2.0;
                }
            }
        }
        logits[(7 * n + 7) * n + 7] = 5.0;
        let shape = mesh_from_voxel_logits(&logits, n, &ShapeConfig::default()).unwrap();
        assert_eq!((shape.occupied_voxels, shape.kept_voxels), (25, 24));
        let (lo, hi) = shape.mesh_in_view.bounding_box().unwrap();
        let s = 1.0 / n as f64;
        let expect_lo = [-0.5 + 2.0 * s, -0.5 + 3.0 * s, -0.5 + s];
        let expect_hi = [-0.5 + 6.0 * s, -0.5 + 5.0 * s, -0.5 + 4.0 * s];
        for k in 0..3 {
            assert!((lo[k] - expect_lo[k]).abs() < 1e-12 && (hi[k] - expect_hi[k]).abs() < 1e-12, "{lo} {hi}");
        }
        // Without the filter the stray voxel stays and stretches the bounds to the corner.
        let keep_all = ShapeConfig { keep_largest_component: false, ..ShapeConfig::default() };
        let shape = mesh_from_voxel_logits(&logits, n, &keep_all).unwrap();
        assert_eq!(shape.kept_voxels, 25);
        assert_eq!(shape.mesh_in_view.bounding_box().unwrap().1, nalgebra::Point3::new(0.5, 0.5, 0.5));
    }

    #[test]
    fn empty_or_malformed_logits_are_failures_with_a_reason() {
        let err = mesh_from_voxel_logits(&[-1.0; 27], 3, &ShapeConfig::default()).unwrap_err();
        assert!(err.contains("empty shape"), "{err}");
        let err = mesh_from_voxel_logits(&[f32::NAN; 27], 3, &ShapeConfig::default()).unwrap_err();
        assert!(err.contains("empty shape"), "{err}");
        let err = mesh_from_voxel_logits(&[1.0; 26], 3, &ShapeConfig::default()).unwrap_err();
        assert!(err.contains("26 voxel logits"), "{err}");
    }
}
