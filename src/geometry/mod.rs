//! Pure geometry: cameras, similarity transforms, meshes, rasterization, voxels, 3D boxes and
//! shape metrics. Depends on nalgebra only and does no I/O; text formats (OBJ) are parsed from
//! and written to strings, and the callers in [`crate::io`] own the files.
//!
//! Frames and units: see [`camera`]. Transforms are named `<to>_from_<from>`; positions are
//! `Point3`, directions `Vector3`, lengths in metres unless a name says otherwise.

pub mod boxes;
pub mod camera;
pub mod cubify;
pub mod error;
pub mod knn;
pub mod mesh;
pub mod obj;
pub mod raster;
pub mod shape;
pub mod similarity;
pub mod voxel;

pub use camera::{ImageSize, Intrinsics};
pub use error::GeometryError;
pub use mesh::{SurfaceSamples, TriMesh};
