//! Mesh R-CNN's cubify: an occupancy grid → the triangle mesh of its boundary.
//!
//! Every occupied voxel contributes the faces it shares with an empty voxel or with the grid
//! border (faces between two occupied voxels are internal and dropped), two triangles per face,
//! counter-clockwise seen from outside (the right-hand normal points out of the solid).
//! Vertices are merged by grid corner index, so the mesh is watertight: every directed edge is
//! matched by its reverse.
//!
//! Voxels that touch only along an edge (or only at a corner) share that edge's (or corner's)
//! vertices, which makes the edge non-manifold (four triangles) or the vertex a pinch point.
//! [`cubify`] leaves these as they are (as Mesh R-CNN does): the mesh stays watertight and
//! consistently oriented, and [`crate::geometry::voxel::voxelize`] of it returns the grid.
//! [`close_non_manifold`] first fills the fewest voxels that remove every such contact, after
//! which cubify's mesh is a closed 2-manifold: every edge in exactly two triangles (of opposite
//! direction), every vertex's triangles one fan — what collision checkers and grasp planners
//! need (trimesh's `is_watertight` and `is_winding_consistent`).

use nalgebra::{Point3, Vector3};

use super::voxel::VoxelGrid;
use super::{GeometryError, TriMesh};

/// Corners of a face in the two tangent axes, counter-clockwise around +axis
/// (for the tangent axes `(axis+1) % 3, (axis+2) % 3`, whose cross product is +axis).
const CCW_POSITIVE: [(usize, usize); 4] = [(0, 0), (1, 0), (1, 1), (0, 1)];
/// The same face seen from −axis.
const CCW_NEGATIVE: [(usize, usize); 4] = [(0, 0), (0, 1), (1, 1), (1, 0)];

/// The boundary mesh of the occupied voxels, in the grid's frame (`min + corner · voxel_size`).
/// An empty grid gives an empty mesh.
pub fn cubify(grid: &VoxelGrid) -> Result<TriMesh, GeometryError> {
    let n = grid.resolution();
    let m = n + 1;
    // (n+1)³ ≤ 1025³ < u32::MAX, so corner ids and vertex ids fit u32.
    let mut vertex_of_corner = vec![u32::MAX; m * m * m];
    let mut positions: Vec<Point3<f64>> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let (min, s) = (grid.min(), grid.voxel_size());

    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                if !grid.get(x, y, z) {
                    continue;
                }
                let voxel = [x, y, z];
                for axis in 0..3 {
                    for positive in [false, true] {
                        let mut neighbour = voxel;
                        let open = if positive {
                            neighbour[axis] += 1;
                            !grid.get(neighbour[0], neighbour[1], neighbour[2])
                        } else if voxel[axis] == 0 {
                            true
                        } else {
                            neighbour[axis] -= 1;
                            !grid.get(neighbour[0], neighbour[1], neighbour[2])
                        };
                        if !open {
                            continue;
                        }
                        let (u_axis, v_axis) = ((axis + 1) % 3, (axis + 2) % 3);
                        let pattern = if positive { &CCW_POSITIVE } else { &CCW_NEGATIVE };
                        let quad = pattern.map(|(du, dv)| {
                            let mut corner = voxel;
                            corner[axis] += usize::from(positive);
                            corner[u_axis] += du;
                            corner[v_axis] += dv;
                            let id = &mut vertex_of_corner[(corner[2] * m + corner[1]) * m + corner[0]];
                            if *id == u32::MAX {
                                *id = positions.len() as u32;
                                let offset = Vector3::new(corner[0] as f64, corner[1] as f64, corner[2] as f64) * s;
                                positions.push(min + offset);
                            }
                            *id
                        });
                        triangles.push([quad[0], quad[1], quad[2]]);
                        triangles.push([quad[0], quad[2], quad[3]]);
                    }
                }
            }
        }
    }
    TriMesh::new(positions, triangles)
}

/// Fills voxels until no two occupied voxels touch only along an edge or at a corner (and no
/// two empty ones do), so that [`cubify`] gives a 2-manifold; returns how many were filled.
///
/// The test is per grid corner, on the 2×2×2 voxels around it (voxels outside the grid count
/// as empty and are never filled): the surface around the corner is one disk exactly when the
/// occupied voxels of the block are face-connected among themselves and so are the empty ones
/// (a diagonal pair around an edge breaks one of the two). A corner that fails gets the
/// smallest set of its block's empty in-grid voxels that mends it (fewest first, then lowest
/// index: deterministic). Filling only adds voxels, so repeating the sweep until nothing changes
/// terminates.
pub fn close_non_manifold(grid: &mut VoxelGrid) -> usize {
    let ok = manifold_blocks();
    // Candidate fills in order of size, then value.
    let mut order: Vec<u8> = (0..=255u8).collect();
    order.sort_by_key(|m| (m.count_ones(), *m));
    let n = grid.resolution() as isize;
    let mut filled = 0usize;
    loop {
        let mut changed = false;
        for cz in 0..=n {
            for cy in 0..=n {
                for cx in 0..=n {
                    let (mut mask, mut allowed) = (0u8, 0u8);
                    let cell = |bit: usize| (cx - 1 + (bit & 1) as isize, cy - 1 + ((bit >> 1) & 1) as isize, cz - 1 + ((bit >> 2) & 1) as isize);
                    for bit in 0..8 {
                        let (x, y, z) = cell(bit);
                        if (0..n).contains(&x) && (0..n).contains(&y) && (0..n).contains(&z) {
                            allowed |= 1 << bit;
                            if grid.get(x as usize, y as usize, z as usize) {
                                mask |= 1 << bit;
                            }
                        }
                    }
                    if ok[mask as usize] {
                        continue;
                    }
                    let free = allowed & !mask;
                    let Some(&add) = order.iter().find(|&&a| a & !free == 0 && ok[(mask | a) as usize]) else {
                        // Filling every free voxel of the block makes its in-grid part one
                        // slab or box, which is always a disk; not reachable.
                        continue;
                    };
                    for bit in 0..8 {
                        if add & (1 << bit) != 0 {
                            let (x, y, z) = cell(bit);
                            grid.set(x as usize, y as usize, z as usize, true);
                        }
                    }
                    filled += add.count_ones() as usize;
                    changed = true;
                }
            }
        }
        if !changed {
            return filled;
        }
    }
}

/// For each occupancy of a 2×2×2 block (bit `x + 2y + 4z`): whether the surface around its
/// centre corner is one disk (or absent): occupied and empty voxels each face-connected.
fn manifold_blocks() -> [bool; 256] {
    let connected = |set: u8| {
        if set == 0 {
            return true;
        }
        let start = set.trailing_zeros() as u8;
        let (mut seen, mut stack) = (1u8 << start, vec![start]);
        while let Some(b) = stack.pop() {
            for flip in [1u8, 2, 4] {
                let c = b ^ flip;
                if set & (1 << c) != 0 && seen & (1 << c) == 0 {
                    seen |= 1 << c;
                    stack.push(c);
                }
            }
        }
        seen == set
    };
    let mut ok = [false; 256];
    for (m, entry) in ok.iter_mut().enumerate() {
        *entry = connected(m as u8) && connected(!(m as u8));
    }
    ok
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::geometry::voxel::voxelize;

    /// Undirected edge → (uses a→b with a < b, uses b→a).
    fn edge_uses(mesh: &TriMesh) -> HashMap<(u32, u32), (usize, usize)> {
        let mut uses: HashMap<(u32, u32), (usize, usize)> = HashMap::new();
        for t in mesh.triangles() {
            for i in 0..3 {
                let (a, b) = (t[i], t[(i + 1) % 3]);
                let entry = uses.entry((a.min(b), a.max(b))).or_default();
                if a < b { entry.0 += 1 } else { entry.1 += 1 }
            }
        }
        uses
    }


    /// Closed, oriented 2-manifold of genus 0 with the grid's volume.
    fn assert_closed_sphere_like(mesh: &TriMesh, grid: &VoxelGrid) {
        let uses = edge_uses(mesh);
        assert!(uses.values().all(|&u| u == (1, 1)), "an edge is not in exactly two opposite triangles");
        let (v, e, f) = (mesh.positions().len() as i64, uses.len() as i64, mesh.triangles().len() as i64);
        assert_eq!(v - e + f, 2, "Euler characteristic of V={v} E={e} F={f}");
        let expected = grid.count() as f64 * grid.voxel_size().powi(3);
        assert!((mesh.signed_volume() - expected).abs() < 1e-9 * expected.max(1e-12));
    }

    #[test]
    fn single_voxel_is_a_closed_outward_cube() {
        let mut g = VoxelGrid::new(3, Point3::new(1.0, -2.0, 0.5), 0.25).unwrap();
        g.set(1, 1, 1, true);
        let cube = cubify(&g).unwrap();
        assert_eq!((cube.positions().len(), cube.triangles().len()), (8, 12));
        assert_closed_sphere_like(&cube, &g);
        let (lo, hi) = (Point3::new(1.25, -1.75, 0.75), Point3::new(1.5, -1.5, 1.0));
        for p in cube.positions() {
            assert!((0..3).all(|k| p[k] == lo[k] || p[k] == hi[k]), "{p}");
        }
        assert_eq!(cubify(&VoxelGrid::unit_cube(4).unwrap()).unwrap().triangles().len(), 0);
    }

    #[test]
    fn solid_box_and_voxelized_sphere_are_genus_zero_manifolds() {
        let mut boxed = VoxelGrid::unit_cube(6).unwrap();
        for z in 1..5 {
            for y in 0..3 {
                for x in 2..6 {
                    boxed.set(x, y, z, true);
                }
            }
        }
        let mesh = cubify(&boxed).unwrap();
        assert_closed_sphere_like(&mesh, &boxed);
        // 2(4·3 + 3·4 + 4·4) unit faces, internal faces removed.
        assert_eq!(mesh.triangles().len(), 2 * 2 * (12 + 12 + 16));

        // A digital ball has no edge-only contacts (for any unit square of centres, the two on
        // one diagonal inside imply one on the other inside).
        let mut ball = VoxelGrid::unit_cube(20).unwrap();
        for z in 0..20 {
            for y in 0..20 {
                for x in 0..20 {
                    let c = ball.voxel_center(x, y, z);
                    ball.set(x, y, z, (c - Point3::new(0.01, -0.02, 0.03)).norm() < 0.37);
                }
            }
        }
        let sphere = cubify(&ball).unwrap();
        assert_closed_sphere_like(&sphere, &ball);
        assert_eq!(voxelize(&sphere, VoxelGrid::unit_cube(20).unwrap()).unwrap(), ball);
    }

    /// A connected blob grown from the centre by random face steps.
    fn random_blob(n: usize, steps: usize, rng: &mut ChaCha8Rng) -> VoxelGrid {
        let mut g = VoxelGrid::unit_cube(n).unwrap();
        let mut cells = vec![[n / 2; 3]];
        g.set(n / 2, n / 2, n / 2, true);
        for _ in 0..steps {
            let mut c = cells[rng.random_range(0..cells.len())];
            let axis = rng.random_range(0..3);
            if rng.random_bool(0.5) {
                c[axis] = (c[axis] + 1).min(n - 1);
            } else {
                c[axis] = c[axis].saturating_sub(1);
            }
            if !g.get(c[0], c[1], c[2]) {
                g.set(c[0], c[1], c[2], true);
                cells.push(c);
            }
        }
        g
    }

    #[test]
    fn voxelize_of_cubify_returns_seeded_random_blobs() {
        for seed in 0..8 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let n = [8, 12, 16, 32][seed as usize % 4];
            let blob = random_blob(n, 40 * n, &mut rng);
            let mesh = cubify(&blob).unwrap();
            // Watertight and oriented even where edges are non-manifold: each undirected edge
            // is used equally often in both directions.
            assert!(edge_uses(&mesh).values().all(|&(a, b)| a == b && a > 0), "seed {seed}");
            let expected = blob.count() as f64 * blob.voxel_size().powi(3);
            assert!((mesh.signed_volume() - expected).abs() < 1e-9, "seed {seed}");
            let back = voxelize(&mesh, VoxelGrid::unit_cube(n).unwrap()).unwrap();
            assert_eq!(back, blob, "seed {seed}: {} vs {} voxels", back.count(), blob.count());
        }
    }

    #[test]
    fn edge_contact_is_left_non_manifold_and_still_round_trips() {
        let mut g = VoxelGrid::unit_cube(4).unwrap();
        g.set(1, 1, 1, true);
        g.set(2, 2, 1, true);
        let mesh = cubify(&g).unwrap();
        // 2 cubes share the 2 corner vertices of their common edge: 8 + 8 − 2.
        assert_eq!(mesh.positions().len(), 14);
        let uses = edge_uses(&mesh);
        assert_eq!(uses.values().filter(|&&u| u == (2, 2)).count(), 1);
        assert_eq!(voxelize(&mesh, VoxelGrid::unit_cube(4).unwrap()).unwrap(), g);
    }

    #[test]
    fn closing_makes_edge_and_corner_contacts_manifold() {
        // An edge contact, a corner contact, and a staircase (edge contacts inside one
        // face-connected component).
        let mut g = VoxelGrid::unit_cube(6).unwrap();
        g.set(1, 1, 1, true);
        g.set(2, 2, 1, true);
        g.set(4, 4, 4, true);
        g.set(3, 3, 3, true);
        let before = g.count();
        let filled = close_non_manifold(&mut g);
        assert!(filled >= 2 && g.count() == before + filled, "{filled}");
        let mesh = cubify(&g).unwrap();
        assert!(edge_uses(&mesh).values().all(|&u| u == (1, 1)), "an edge is not in exactly two opposite triangles");
        assert_eq!(close_non_manifold(&mut g), 0, "a closed grid stays as it is");
        // A grid without contacts is left alone.
        let mut single = VoxelGrid::unit_cube(3).unwrap();
        single.set(1, 1, 1, true);
        assert_eq!(close_non_manifold(&mut single), 0);
    }

    #[test]
    fn closed_random_grids_are_two_manifolds_with_every_vertex_one_fan() {
        for seed in 0..12 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let n = [8, 12, 16, 32][seed as usize % 4];
            // Random blobs, and noisy grids (what a network's thresholded logits look like).
            let mut g = if seed % 2 == 0 {
                random_blob(n, 40 * n, &mut rng)
            } else {
                let mut g = VoxelGrid::unit_cube(n).unwrap();
                for z in 0..n {
                    for y in 0..n {
                        for x in 0..n {
                            g.set(x, y, z, rng.random_bool(0.3));
                        }
                    }
                }
                g
            };
            let original = g.clone();
            close_non_manifold(&mut g);
            // Only ever adds voxels.
            assert!(original.occupancy().iter().zip(g.occupancy()).all(|(a, b)| !a || *b), "seed {seed}");
            let mesh = cubify(&g).unwrap();
            let uses = edge_uses(&mesh);
            assert!(uses.values().all(|&u| u == (1, 1)), "seed {seed}: an edge is not in exactly two opposite triangles");
            // Each vertex's triangles form one fan: walking around the vertex through shared
            // edges reaches all of them.
            let mut around: HashMap<u32, Vec<[u32; 3]>> = HashMap::new();
            for t in mesh.triangles() {
                for &v in t {
                    around.entry(v).or_default().push(*t);
                }
            }
            for (v, tris) in &around {
                let others = |t: &[u32; 3]| -> Vec<u32> { t.iter().copied().filter(|u| u != v).collect() };
                let mut seen = vec![false; tris.len()];
                let mut stack = vec![0usize];
                seen[0] = true;
                while let Some(i) = stack.pop() {
                    for (j, t) in tris.iter().enumerate() {
                        if !seen[j] && others(t).iter().any(|u| others(&tris[i]).contains(u)) {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
                assert!(seen.iter().all(|s| *s), "seed {seed}: vertex {v} is a pinch point");
            }
            let expected = g.count() as f64 * g.voxel_size().powi(3);
            assert!((mesh.signed_volume() - expected).abs() < 1e-9, "seed {seed}");
        }
    }
}
