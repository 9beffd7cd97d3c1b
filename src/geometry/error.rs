//! The one error type of the geometry module.

/// Everything that can go wrong in pure geometry: invalid inputs, degenerate configurations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    // geometry-A: similarity estimation, RANSAC, OBJ text, surface sampling, shape metrics.
    #[error("need at least {needed} points, got {got}")]
    TooFewPoints { needed: usize, got: usize },
    #[error("point sets differ in length: {source_len} source points, {target_len} target points")]
    LengthMismatch { source_len: usize, target_len: usize },
    #[error("non-finite input: {0}")]
    NonFinite(String),
    #[error("degenerate point configuration: {0}")]
    DegeneratePoints(String),
    #[error("no consensus: the best model has {best} inliers, {needed} are required")]
    NoConsensus { best: usize, needed: usize },
    #[error("invalid transform: {0}")]
    InvalidTransform(String),
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    #[error("OBJ line {line}: {message}")]
    ObjParse { line: usize, message: String },
    // geometry-B: rasterization, voxel grids, cubify.
    #[error("raster: {0}")]
    InvalidRaster(String),
    #[error("invalid voxel grid: {0}")]
    InvalidVoxelGrid(String),
}
