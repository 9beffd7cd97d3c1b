//! Rasterizer tests against analytic answers: ray–plane depth, ray–triangle weights, exact
//! coverage of shared edges, near-plane clipping, scenes.

use nalgebra::{Matrix3, Point3, Similarity3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

fn identity() -> Similarity3<f64> {
    Similarity3::identity()
}

/// Direction (z = 1) of the ray through pixel centre `(col, row)`.
fn ray(k: &Intrinsics, col: u32, row: u32) -> Vector3<f64> {
    Vector3::new((f64::from(col) - k.cx()) / k.fx(), (f64::from(row) - k.cy()) / k.fy(), 1.0)
}

/// Ray–triangle intersection in the camera frame: (depth, barycentric weights), with weights
/// possibly outside [0, 1] (the caller decides on margins). `None` when parallel.
fn cast(dir: &Vector3<f64>, t: &[Point3<f64>; 3]) -> Option<(f64, [f64; 3])> {
    let m = Matrix3::from_columns(&[t[1] - t[0], t[2] - t[0], -dir]);
    let x = m.try_inverse()? * (-t[0].coords);
    Some((x[2], [1.0 - x[0] - x[1], x[0], x[1]]))
}

fn mesh(points: &[[f64; 3]], triangles: &[[u32; 3]]) -> TriMesh {
    TriMesh::new(points.iter().map(|p| Point3::from(*p)).collect(), triangles.to_vec()).unwrap()
}

/// Axis-aligned box, outward counter-clockwise triangles.
fn box_mesh(min: [f64; 3], max: [f64; 3]) -> TriMesh {
    let corner = |i: usize| [[min[0], max[0]][i & 1], [min[1], max[1]][(i >> 1) & 1], [min[2], max[2]][(i >> 2) & 1]];
    let points: Vec<[f64; 3]> = (0..8).map(corner).collect();
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    let triangles: Vec<[u32; 3]> = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    mesh(&points, &triangles)
}

fn small_intrinsics() -> Intrinsics {
    Intrinsics::new(90.0, 85.0, 47.3, 35.6, Some(ImageSize::new(96, 72))).unwrap()
}

#[test]
fn tilted_plane_depth_matches_ray_plane() {
    let k = Intrinsics::camera25();
    let size = ImageSize::new(640, 480);
    // Plane z = 1 + 0.5 x + 0.3 y (strongly tilted), corners on rays well outside the image.
    let normal = Vector3::new(-0.5, -0.3, 1.0);
    let on_plane = |u: f64, v: f64| {
        let d = Vector3::new((u - k.cx()) / k.fx(), (v - k.cy()) / k.fy(), 1.0);
        Point3::from(d * (1.0 / normal.dot(&d)))
    };
    let corners_in_camera = [on_plane(-90.0, -70.0), on_plane(735.0, -60.0), on_plane(725.0, 555.0), on_plane(-80.0, 545.0)];
    // The same quad given in an object frame, to exercise the transform.
    let camera_from_object = Similarity3::from_parts(
        Translation3::new(0.1, -0.05, 0.3),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
        1.7,
    );
    let object: Vec<Point3<f64>> = corners_in_camera.iter().map(|p| camera_from_object.inverse_transform_point(p)).collect();
    let quad = TriMesh::new(object, vec![[0, 1, 2], [0, 2, 3]]).unwrap();
    let buffer = rasterize(&quad, &camera_from_object, &k, size, &RasterConfig::default()).unwrap();
    let mut worst = 0.0_f64;
    for row in 0..size.height {
        for col in 0..size.width {
            let hit = buffer.hit(col, row).expect("the quad covers the whole image");
            let d = ray(&k, col, row);
            let expected = 1.0 / normal.dot(&d);
            worst = worst.max((f64::from(hit.depth_m) - expected).abs() / expected);
        }
    }
    assert!(worst <= 1e-5, "worst relative depth error {worst}");
}

#[test]
fn cube_front_face_has_analytic_depth_and_coverage() {
    let k = Intrinsics::camera25();
    let size = ImageSize::new(640, 480);
    let (cx, cy, half) = (0.0137, -0.021, 0.1);
    let cube = box_mesh([cx - half, cy - half, 0.9], [cx + half, cy + half, 1.1]);
    // Front face z = 0.9 projects to [u0, u1) x [v0, v1); its edges stay clear of pixel centres.
    let u0 = k.fx() * (cx - half) / 0.9 + k.cx();
    let u1 = k.fx() * (cx + half) / 0.9 + k.cx();
    let v0 = k.fy() * (cy - half) / 0.9 + k.cy();
    let v1 = k.fy() * (cy + half) / 0.9 + k.cy();
    for e in [u0, u1, v0, v1] {
        assert!((e - e.round()).abs() > 0.01);
    }
    let count = |a: f64, b: f64| (b.ceil() - a.ceil()) as usize;
    let expected = count(u0, u1) * count(v0, v1);
    for cull in [false, true] {
        let config = RasterConfig { cull_back_faces: cull, ..RasterConfig::default() };
        let buffer = rasterize(&cube, &identity(), &k, size, &config).unwrap();
        let covered: Vec<usize> = (0..size.area()).filter(|&i| buffer.mesh_id()[i] != NO_HIT).collect();
        assert_eq!(covered.len(), expected, "cull = {cull}");
        for &i in &covered {
            let (col, row) = ((i % 640) as f64, (i / 640) as f64);
            assert!(col >= u0 && col < u1 && row >= v0 && row < v1);
            assert!((buffer.depth_m()[i] - 0.9).abs() <= 0.9 * 1e-6, "depth {}", buffer.depth_m()[i]);
            // Front face = quad 4 of `box_mesh` = triangles 8 and 9.
            assert!([8, 9].contains(&buffer.triangle_id()[i]));
        }
    }
}

#[test]
fn barycentrics_interpolate_object_coordinates_exactly() {
    let k = Intrinsics::camera25();
    let size = ImageSize::new(640, 480);
    let triangle_in_object = [Point3::new(-0.4, -0.3, 0.1), Point3::new(0.5, -0.2, -0.3), Point3::new(0.0, 0.45, 0.35)];
    let camera_from_object = Similarity3::from_parts(
        Translation3::new(0.02, 0.01, 1.2),
        UnitQuaternion::from_euler_angles(0.5, -0.3, 0.4),
        0.8,
    );
    let tri = TriMesh::new(triangle_in_object.to_vec(), vec![[0, 1, 2]]).unwrap();
    let buffer = rasterize(&tri, &camera_from_object, &k, size, &RasterConfig::default()).unwrap();
    let in_camera = triangle_in_object.map(|p| camera_from_object.transform_point(&p));
    let mut checked = 0;
    for row in 0..size.height {
        for col in 0..size.width {
            let Some(hit) = buffer.hit(col, row) else { continue };
            let (depth, w) = cast(&ray(&k, col, row), &in_camera).unwrap();
            let seen_in_object = camera_from_object.inverse_transform_point(&Point3::from(ray(&k, col, row) * depth));
            let interpolated: Point3<f64> =
                Point3::from((0..3).map(|i| triangle_in_object[i].coords * f64::from(hit.barycentric[i])).sum::<Vector3<f64>>());
            let sum: f32 = hit.barycentric.iter().sum();
            assert!((sum - 1.0).abs() < 1e-6);
            if w.iter().all(|&x| x >= 0.0) {
                // Object x (and y, z) at the pixel, perspective-correct.
                assert!((interpolated - seen_in_object).norm() < 1e-5, "{interpolated} vs {seen_in_object}");
                for (got, want) in hit.barycentric.iter().zip(w) {
                    assert!((f64::from(*got) - want).abs() < 1e-5);
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 10_000, "only {checked} pixels checked of {}", buffer.mesh_id().iter().filter(|&&m| m != NO_HIT).count());
}

/// Draws each triangle alone and compares every pixel with ray casting: pixels clearly inside
/// (weights > margin, depth clearly beyond near) must be drawn with the analytic depth and
/// weights; pixels clearly outside must not be drawn.
fn check_against_ray_casting(triangle: [Point3<f64>; 3], k: &Intrinsics, near_m: f64) -> usize {
    let size = k.size().unwrap();
    let tri = TriMesh::new(triangle.to_vec(), vec![[0, 1, 2]]).unwrap();
    let config = RasterConfig { near_m, cull_back_faces: false };
    let buffer = rasterize(&tri, &identity(), k, size, &config).unwrap();
    let mut inside = 0;
    for row in 0..size.height {
        for col in 0..size.width {
            let hit = buffer.hit(col, row);
            let Some((depth, w)) = cast(&ray(k, col, row), &triangle) else {
                continue;
            };
            let min_w = w.iter().cloned().fold(f64::INFINITY, f64::min);
            let clearly_in = min_w > 1e-3 && depth > near_m * (1.0 + 1e-6);
            let clearly_out = min_w < -1e-3 || depth < near_m * (1.0 - 1e-6);
            if clearly_in {
                let hit = hit.unwrap_or_else(|| panic!("pixel ({col}, {row}) should be drawn, depth {depth}, w {w:?}"));
                assert!((f64::from(hit.depth_m) - depth).abs() <= 1e-4 * depth, "depth {} vs {depth}", hit.depth_m);
                for i in 0..3 {
                    assert!((f64::from(hit.barycentric[i]) - w[i]).abs() < 1e-3, "w {:?} vs {w:?}", hit.barycentric);
                }
                inside += 1;
            }
            if clearly_out {
                assert!(hit.is_none(), "pixel ({col}, {row}) should be empty: depth {depth}, w {w:?}");
            }
            if let Some(hit) = hit {
                assert!(f64::from(hit.depth_m) >= near_m * (1.0 - 1e-6));
            }
        }
    }
    inside
}

#[test]
fn near_plane_cuts_crossing_triangles_and_drops_those_behind() {
    let k = small_intrinsics();
    // Crosses z = 0.5: drawn partly.
    let crossing = [Point3::new(-0.3, -0.2, -0.5), Point3::new(0.4, -0.1, 1.0), Point3::new(0.0, 0.4, 2.0)];
    let drawn = check_against_ray_casting(crossing, &k, 0.5);
    let full = check_against_ray_casting(crossing, &k, 1e-3);
    assert!(drawn > 50 && drawn < full, "drawn {drawn}, unclipped {full}");
    // Entirely behind the near plane (and partly behind the camera): nothing.
    let behind = [Point3::new(-0.3, -0.2, -0.5), Point3::new(0.4, -0.1, 0.2), Point3::new(0.0, 0.4, 0.4)];
    let tri = TriMesh::new(behind.to_vec(), vec![[0, 1, 2]]).unwrap();
    let config = RasterConfig { near_m: 0.5, cull_back_faces: false };
    let buffer = rasterize(&tri, &identity(), &k, k.size().unwrap(), &config).unwrap();
    assert!(buffer.mesh_id().iter().all(|&m| m == NO_HIT));
    // A vertex exactly at z = 0 (on the camera centre plane): no panic, the rest is drawn.
    let at_zero = [Point3::new(0.3, 0.2, 0.0), Point3::new(0.4, -0.1, 1.0), Point3::new(-0.2, 0.4, 1.5)];
    assert!(check_against_ray_casting(at_zero, &k, 1e-3) > 50);
}

#[test]
fn seeded_random_triangles_match_ray_casting() {
    let k = small_intrinsics();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut total = 0;
    for _ in 0..40 {
        let triangle = [0; 3].map(|_| {
            Point3::new(rng.random_range(-0.8..0.8), rng.random_range(-0.6..0.6), rng.random_range(-0.5..2.5))
        });
        total += check_against_ray_casting(triangle, &k, 0.05);
    }
    assert!(total > 5_000, "only {total} inside pixels");
    // Vertices close to a tiny near plane project millions of pixels away: the guard band
    // clips them and the visible part is still exact.
    let huge = [Point3::new(5.0, -3.0, 2e-6), Point3::new(0.4, -0.1, 1.0), Point3::new(-0.2, 0.4, 1.5)];
    assert!(check_against_ray_casting(huge, &k, 1e-6) > 100);
}

/// Per-pixel hit counts when every triangle is drawn on its own.
fn coverage_counts(m: &TriMesh, k: &Intrinsics) -> Vec<u32> {
    let size = k.size().unwrap();
    let mut counts = vec![0; size.area()];
    let (positions, triangles) = m.clone().into_parts();
    for tri in triangles {
        let single = TriMesh::new(positions.clone(), vec![tri]).unwrap();
        let buffer = rasterize(&single, &identity(), k, size, &RasterConfig::default()).unwrap();
        for (c, &id) in counts.iter_mut().zip(buffer.mesh_id()) {
            *c += u32::from(id != NO_HIT);
        }
    }
    counts
}

#[test]
fn shared_edges_are_drawn_exactly_once() {
    let k = Intrinsics::new(100.0, 100.0, 40.0, 30.0, Some(ImageSize::new(80, 60))).unwrap();
    let size = k.size().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    // A grid of quads in a tilted plane whose outer corners sit between pixel centres and whose
    // inner vertices sit exactly on pixel centres (edge and vertex ties everywhere) or are
    // jittered; triangles alternate diagonals and winding.
    for jitter in [0.0, 0.37] {
        let (n, pitch, origin) = (6usize, 10.0, (5.5, 3.5));
        let mut pixels = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let border = i == 0 || j == 0 || i == n || j == n;
                let (du, dv) = if border { (0.0, 0.0) } else { (rng.random_range(-jitter..=jitter), rng.random_range(-jitter..=jitter)) };
                let base = (origin.0 + pitch * i as f64, origin.1 + pitch * j as f64);
                let (u, v) = if border { base } else { ((base.0 + 0.5).round() + du, (base.1 + 0.5).round() + dv) };
                pixels.push((u, v));
            }
        }
        let points: Vec<Point3<f64>> = pixels
            .iter()
            .map(|&(u, v)| {
                let d = Vector3::new((u - k.cx()) / k.fx(), (v - k.cy()) / k.fy(), 1.0);
                Point3::from(d * (1.0 / (1.0 - 0.2 * d.x + 0.1 * d.y)))
            })
            .collect();
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let at = |di: usize, dj: usize| ((j + dj) * (n + 1) + i + di) as u32;
                let (a, b, c, d) = (at(0, 0), at(1, 0), at(1, 1), at(0, 1));
                let pair = if (i + j) % 2 == 0 { [[a, b, c], [a, c, d]] } else { [[a, b, d], [d, c, b]] };
                triangles.extend(pair);
            }
        }
        let grid = TriMesh::new(points, triangles).unwrap();
        let counts = coverage_counts(&grid, &k);
        let (u_end, v_end) = (origin.0 + pitch * n as f64, origin.1 + pitch * n as f64);
        for row in 0..size.height {
            for col in 0..size.width {
                let inside = (f64::from(col) > origin.0 && f64::from(col) < u_end) && (f64::from(row) > origin.1 && f64::from(row) < v_end);
                let c = counts[(row * size.width + col) as usize];
                assert_eq!(c, u32::from(inside), "pixel ({col}, {row}), jitter {jitter}");
            }
        }
    }
}

#[test]
fn two_triangles_sharing_a_diagonal_tile_a_quad() {
    // The diagonal runs exactly through pixel centres (10,10), (11,11), ...
    let k = Intrinsics::new(100.0, 100.0, 30.0, 30.0, Some(ImageSize::new(60, 60))).unwrap();
    let p = |u: f64, v: f64| [(u - 30.0) / 100.0 * 2.0, (v - 30.0) / 100.0 * 2.0, 2.0];
    let quad = mesh(&[p(10.0, 10.0), p(50.0, 10.0), p(50.0, 50.0), p(10.0, 50.0)], &[[0, 1, 2], [0, 2, 3]]);
    let counts = coverage_counts(&quad, &k);
    for row in 0..60u32 {
        for col in 0..60u32 {
            // Top-left rule: left column and top row in, right column and bottom row out.
            let inside = (10..50).contains(&col) && (10..50).contains(&row);
            assert_eq!(counts[(row * 60 + col) as usize], u32::from(inside), "pixel ({col}, {row})");
        }
    }
}

#[test]
fn nearer_mesh_wins_in_a_scene() {
    let k = small_intrinsics();
    let size = k.size().unwrap();
    let near = box_mesh([-0.3, -0.3, 1.0], [0.1, 0.1, 1.2]);
    let far = box_mesh([-0.1, -0.1, 2.0], [0.5, 0.5, 2.3]);
    let only = |m: &TriMesh| rasterize(m, &identity(), &k, size, &RasterConfig::default()).unwrap();
    let (near_alone, far_alone) = (only(&near), only(&far));
    for order in [[0, 1], [1, 0]] {
        let mut scene = RasterBuffer::new(size);
        for id in order {
            let m = if id == 0 { &near } else { &far };
            scene.draw(m, &identity(), &k, id + 10, &RasterConfig::default()).unwrap();
        }
        let mut overlap = 0;
        for i in 0..size.area() {
            let (n, f) = (near_alone.mesh_id()[i] != NO_HIT, far_alone.mesh_id()[i] != NO_HIT);
            let expected = if n { 10 } else if f { 11 } else { NO_HIT };
            assert_eq!(scene.mesh_id()[i], expected);
            let depth = if n { near_alone.depth_m()[i] } else { far_alone.depth_m()[i] };
            assert_eq!(scene.depth_m()[i], depth);
            overlap += usize::from(n && f);
        }
        assert!(overlap > 100);
    }
}

#[test]
fn culling_skips_only_faces_turned_away() {
    let k = small_intrinsics();
    // Counter-clockwise seen from the camera (normal towards it): front-facing.
    let front = mesh(&[[0.0, 0.0, 1.0], [0.0, 0.3, 1.0], [0.3, 0.0, 1.0]], &[[0, 1, 2]]);
    let back = mesh(&[[0.0, 0.0, 1.0], [0.3, 0.0, 1.0], [0.0, 0.3, 1.0]], &[[0, 1, 2]]);
    let culled = RasterConfig { cull_back_faces: true, ..RasterConfig::default() };
    let drawn = |m: &TriMesh, c: &RasterConfig| {
        rasterize(m, &identity(), &k, k.size().unwrap(), c).unwrap().mesh_id().iter().filter(|&&x| x != NO_HIT).count()
    };
    let n = drawn(&front, &RasterConfig::default());
    assert!(n > 100);
    assert_eq!(drawn(&front, &culled), n);
    assert_eq!(drawn(&back, &RasterConfig::default()), n);
    assert_eq!(drawn(&back, &culled), 0);
}

#[test]
fn rejects_bad_inputs() {
    let k = small_intrinsics();
    let size = k.size().unwrap();
    let cube = box_mesh([-0.1, -0.1, 1.0], [0.1, 0.1, 1.2]);
    for near_m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let config = RasterConfig { near_m, cull_back_faces: false };
        assert!(rasterize(&cube, &identity(), &k, size, &config).is_err());
    }
    assert!(rasterize(&cube, &identity(), &k, ImageSize::new(95, 72), &RasterConfig::default()).is_err());
    let mut buffer = RasterBuffer::new(size);
    assert!(buffer.draw(&cube, &identity(), &k, NO_HIT, &RasterConfig::default()).is_err());
    let huge = Similarity3::from_scaling(1e308) * Similarity3::from_scaling(1e308);
    assert!(buffer.draw(&cube, &huge, &k, 0, &RasterConfig::default()).is_err());
    assert!(buffer.mesh_id().iter().all(|&m| m == NO_HIT));
    assert!(buffer.hit(96, 0).is_none());
}

#[test]
fn clear_resets_exactly_what_draws_touched() {
    let k = small_intrinsics();
    let size = k.size().unwrap();
    let cube = box_mesh([-0.2, -0.1, 1.0], [0.1, 0.2, 1.3]);
    let fresh = rasterize(&cube, &identity(), &k, size, &RasterConfig::default()).unwrap();
    let mut reused = RasterBuffer::new(size);
    let moved = Similarity3::from_parts(Translation3::new(0.3, 0.1, 0.5), UnitQuaternion::identity(), 1.0);
    reused.draw(&cube, &moved, &k, 3, &RasterConfig::default()).unwrap();
    reused.clear();
    let empty = RasterBuffer::new(size);
    assert_eq!(reused.depth_m(), empty.depth_m());
    assert_eq!(reused.mesh_id(), empty.mesh_id());
    assert_eq!(reused.triangle_id(), empty.triangle_id());
    assert_eq!(reused.barycentric(), empty.barycentric());
    reused.draw(&cube, &identity(), &k, 0, &RasterConfig::default()).unwrap();
    assert_eq!(reused.depth_m(), fresh.depth_m());
    assert_eq!(reused.barycentric(), fresh.barycentric());
    assert_eq!(reused.triangle_id(), fresh.triangle_id());
}

#[test]
fn result_does_not_depend_on_the_thread_count() {
    let k = Intrinsics::camera25();
    let size = ImageSize::new(640, 480);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Overlapping random triangles, some crossing the near plane: order decides depth ties.
    let points: Vec<Point3<f64>> = (0..300)
        .map(|_| Point3::new(rng.random_range(-0.6..0.6), rng.random_range(-0.5..0.5), rng.random_range(-0.2..2.0)))
        .collect();
    let triangles: Vec<[u32; 3]> = (0..100).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
    let soup = TriMesh::new(points, triangles).unwrap();
    let render = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| rasterize(&soup, &identity(), &k, size, &RasterConfig::default()).unwrap())
    };
    let (one, three) = (render(1), render(3));
    assert_eq!(one.depth_m(), three.depth_m());
    assert_eq!(one.triangle_id(), three.triangle_id());
    assert_eq!(one.barycentric(), three.barycentric());
    assert!(one.mesh_id().iter().filter(|&&m| m != NO_HIT).count() > 50_000);
}

#[test]
fn depth_buffer_draws_the_full_buffers_depth_bit_for_bit() {
    // A scene of random overlapping triangles (some crossing the near plane, so clipped fans
    // with mapped weights too), drawn as several meshes with clears in between, culled and not:
    // the depth-only buffer must hold exactly the full buffer's depth after every step.
    let k = Intrinsics::camera25();
    let size = ImageSize::new(640, 480);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut soup = || {
        let points: Vec<Point3<f64>> = (0..150)
            .map(|_| Point3::new(rng.random_range(-0.6..0.6), rng.random_range(-0.5..0.5), rng.random_range(-0.2..2.0)))
            .collect();
        TriMesh::new(points, (0..50).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect()).unwrap()
    };
    let meshes = [soup(), soup(), soup(), box_mesh([-0.2, -0.1, 0.8], [0.1, 0.2, 1.1])];
    let moved = Similarity3::from_parts(Translation3::new(0.1, -0.05, 0.3), UnitQuaternion::from_euler_angles(0.2, -0.4, 0.1), 1.3);
    let (mut full, mut depth) = (RasterBuffer::new(size), DepthBuffer::new(size));
    let mut checked = 0;
    for cull in [false, true] {
        let config = RasterConfig { cull_back_faces: cull, ..RasterConfig::default() };
        for (i, mesh) in meshes.iter().enumerate() {
            let pose = if i % 2 == 0 { identity() } else { moved };
            full.draw(mesh, &pose, &k, i as u32, &config).unwrap();
            depth.draw(mesh, &pose, &k, &config).unwrap();
            let same = full.depth_m().iter().zip(depth.depth_m()).all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "mesh {i}, culled {cull}");
            checked += full.mesh_id().iter().filter(|&&m| m != NO_HIT).count();
            if i == 1 {
                full.clear();
                depth.clear();
                assert!(depth.depth_m().iter().all(|d| *d == f32::INFINITY));
            }
        }
        full.clear();
        depth.clear();
    }
    assert!(checked > 200_000, "only {checked} drawn pixels compared");
    // depth_at is the full buffer's hit depth, and None where empty or outside.
    full.draw(&meshes[3], &identity(), &k, 0, &RasterConfig::default()).unwrap();
    depth.draw(&meshes[3], &identity(), &k, &RasterConfig::default()).unwrap();
    for (col, row) in [(320, 240), (0, 0), (400, 200), (639, 479)] {
        assert_eq!(depth.depth_at(col, row), full.hit(col, row).map(|h| h.depth_m));
    }
    assert!(depth.depth_at(320, 240).is_some());
    assert!(depth.depth_at(640, 0).is_none());
    // The failures of RasterBuffer::draw (but the mesh id), with nothing drawn.
    let mut fresh = DepthBuffer::new(size);
    let huge = Similarity3::from_scaling(1e308) * Similarity3::from_scaling(1e308);
    assert!(fresh.draw(&meshes[3], &huge, &k, &RasterConfig::default()).is_err());
    assert!(fresh.draw(&meshes[3], &identity(), &k, &RasterConfig { near_m: 0.0, cull_back_faces: false }).is_err());
    assert!(DepthBuffer::new(ImageSize::new(95, 72)).draw(&meshes[3], &identity(), &k, &RasterConfig::default()).is_err());
    assert!(fresh.depth_m().iter().all(|d| *d == f32::INFINITY));
}
