//! The one error type of the geometry module.

/// Everything that can go wrong in pure geometry: invalid inputs, degenerate configurations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
}
