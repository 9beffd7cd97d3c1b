//! Synthetic data in the NOCS layout: procedural meshes of the six categories, tabletop scenes,
//! and their rendering into colour, depth, mask and NOCS coordinate images with exact ground
//! truth (what `msos synth` writes).
//!
//! Everything random is drawn from an RNG the caller passes in, so a seed fixes the output.

pub mod builder;
pub mod clutter;
pub mod devices;
pub mod error;
pub mod families;
pub mod generate;
pub mod lathe;
pub mod look;
pub mod material;
pub mod photos;
pub mod render;
pub mod render_v2;
pub mod scene;
pub mod scene_v2;
pub mod sensor;
pub mod texture;
pub mod vessels;

pub use builder::{Part, SynthMesh};
pub use devices::shape;
pub use error::SynthError;
