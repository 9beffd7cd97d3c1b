//! The NOCS data-set layout (CAMERA25, REAL275 and `msos synth` output): where the files are
//! ([`layout`]), reading one frame into a checked [`Frame`] ([`frame`]), the meta and
//! ground-truth formats ([`meta`], [`gt`]), the instances' GT meshes ([`obj_models`]), and
//! writing frames ([`writer`]).
//!
//! ```no_run
//! # fn main() -> Result<(), msos::dataset::DatasetError> {
//! use msos::dataset::{DatasetSpec, ReadOptions, list_frames, read_frame};
//! let spec = DatasetSpec::synth(std::path::Path::new("out"), "val")?;
//! for id in list_frames(&spec)? {
//!     let frame = read_frame(&spec, &id, &ReadOptions::default())?;
//!     for instance in &frame.instances {
//!         println!("{id}: {} {:?}", instance.category, instance.gt.map(|g| g.scales));
//!     }
//! }
//! # Ok(()) }
//! ```

pub mod category;
pub mod error;
pub mod frame;
pub mod gt;
pub mod layout;
pub mod meta;
pub mod obj_models;
pub mod writer;

pub use category::Category;
pub use error::DatasetError;
pub use frame::{
    Correspondences, DepthChoice, Frame, FrameDepth, FrameInstance, GtChoice, ReadOptions, decode_nocs, read_frame,
};
pub use gt::{AnyGtFile, ConvertedGtFile, GtFile, GtPose, GtRecord};
pub use layout::{DatasetKind, DatasetSpec, FrameId, FramePaths, GtNaming, detect_kind, list_frames};
pub use meta::MetaLine;
