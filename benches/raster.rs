//! Rasterizer, voxelizer and cubify speed on 640×480 CAMERA25 intrinsics.
//!
//! The main case is a 5,120-triangle icosphere filling about half the image (what one lifted
//! object mesh costs per render); 500- and 20,000-triangle UV spheres of the same size and a
//! bare buffer clear are the baselines in the same run; each is drawn into the full buffer (depth,
//! ids, weights) and into a depth-only one (what the pipeline renders).

use std::collections::HashMap;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use msos::geometry::cubify::cubify;
use msos::geometry::raster::{DepthBuffer, NO_HIT, RasterBuffer, RasterConfig, rasterize};
use msos::geometry::voxel::{VoxelGrid, voxelize};
use msos::geometry::{ImageSize, Intrinsics, TriMesh};
use nalgebra::{Point3, Similarity3, Translation3, UnitQuaternion, Vector3};

/// Icosphere of radius 1: 20 · 4^subdivisions triangles, outward counter-clockwise.
fn icosphere(subdivisions: usize) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<Vector3<f64>> = [
        [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0],
        [0.0, -1.0, t], [0.0, 1.0, t], [0.0, -1.0, -t], [0.0, 1.0, -t],
        [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vector3::from(*p).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
        [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
        [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<Vector3<f64>>| {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push((positions[a as usize] + positions[b as usize]).normalize());
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let (ab, bc, ca) = (mid(a, b, &mut positions), mid(b, c, &mut positions), mid(c, a, &mut positions));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    TriMesh::new(positions.into_iter().map(Point3::from).collect(), triangles).unwrap()
}

/// UV sphere of radius 1 with 2 · slices · (stacks − 1) triangles.
fn uv_sphere(slices: u32, stacks: u32) -> TriMesh {
    msos::geometry::mesh::uv_sphere(Point3::origin(), 1.0, stacks, slices).unwrap()
}

/// Radius 0.36 m at 1 m: the silhouette covers about half of a 640×480 CAMERA25 image.
fn pose() -> Similarity3<f64> {
    Similarity3::from_parts(Translation3::new(0.0, 0.0, 1.0), UnitQuaternion::from_euler_angles(0.3, 0.5, 0.1), 0.36)
}

fn bench_raster(c: &mut Criterion) {
    let k = Intrinsics::camera25();
    let size = ImageSize::new(640, 480);
    let meshes = [("uv_sphere_500", uv_sphere(25, 11)), ("icosphere_5120", icosphere(4)), ("uv_sphere_20000", uv_sphere(100, 101))];
    let camera_from_object = pose();
    for (name, mesh) in &meshes {
        let b = rasterize(mesh, &camera_from_object, &k, size, &RasterConfig::default()).unwrap();
        let covered = b.mesh_id().iter().filter(|&&m| m != NO_HIT).count();
        eprintln!("{name}: {} triangles, {:.1} % of the image covered", mesh.triangles().len(), 100.0 * covered as f64 / size.area() as f64);
    }

    let mut group = c.benchmark_group("raster_640x480");
    // Baseline: what a fresh buffer costs (allocation and first touch of 7.4 MB).
    group.bench_function("new_buffer", |b| b.iter(|| RasterBuffer::new(black_box(size))));
    let mut buffer = RasterBuffer::new(size);
    for (name, mesh) in &meshes {
        for cull in [false, true] {
            let config = RasterConfig { cull_back_faces: cull, ..RasterConfig::default() };
            let label = format!("{name}/clear_and_draw{}", if cull { "_culled" } else { "" });
            group.bench_function(label, |b| {
                b.iter(|| {
                    buffer.clear();
                    buffer.draw(black_box(mesh), &camera_from_object, &k, 0, &config).unwrap();
                })
            });
        }
    }
    // The depth alone (what the pipeline renders: `DepthBuffer`, the same depth bit for bit),
    // beside the full buffer's cases above in the same run.
    let mut depth = DepthBuffer::new(size);
    for (name, mesh) in &meshes {
        for cull in [false, true] {
            let config = RasterConfig { cull_back_faces: cull, ..RasterConfig::default() };
            let label = format!("{name}/clear_and_draw_depth_only{}", if cull { "_culled" } else { "" });
            group.bench_function(label, |b| {
                b.iter(|| {
                    depth.clear();
                    depth.draw(black_box(mesh), &camera_from_object, &k, &config).unwrap();
                })
            });
        }
    }
    let ico = &meshes[1].1;
    group.bench_function("icosphere_5120/rasterize_new_buffer", |b| {
        b.iter(|| rasterize(black_box(ico), &camera_from_object, &k, size, &RasterConfig::default()).unwrap())
    });
    group.finish();

    let mut group = c.benchmark_group("voxel_32");
    let ico_in_unit_cube = ico.map_positions(|p| Point3::from(p.coords * 0.45)).unwrap();
    group.bench_function("voxelize_icosphere_5120", |b| {
        b.iter(|| voxelize(black_box(&ico_in_unit_cube), VoxelGrid::unit_cube(32).unwrap()).unwrap())
    });
    let grid = voxelize(&ico_in_unit_cube, VoxelGrid::unit_cube(32).unwrap()).unwrap();
    group.bench_function("cubify_ball", |b| b.iter(|| cubify(black_box(&grid)).unwrap()));
    group.finish();
}

criterion_group!(benches, bench_raster);
criterion_main!(benches);
