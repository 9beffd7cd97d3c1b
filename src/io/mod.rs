//! File formats: intrinsics JSON, glTF binary meshes, depth PNGs, detections (ours and COCO's),
//! and atomic writes.
//!
//! Everything that touches the file system for a format lives here, so the geometry core stays
//! free of I/O and every reader names the file it failed on.

pub mod atomic;
pub mod coco;
pub mod decode;
pub mod detections;
pub mod error;
pub mod exif;
pub mod glb;
pub mod html;
pub mod shards;
pub mod sparse_depth;
pub mod intrinsics;
pub mod overlay;
pub mod photo;
pub mod png;
pub mod prediction;

pub use error::IoError;
