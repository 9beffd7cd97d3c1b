//! The one error type of the synth module.

use std::path::PathBuf;

use crate::dataset::DatasetError;
use crate::geometry::GeometryError;
use crate::io::IoError;

#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("invalid synth configuration: {0}")]
    InvalidConfig(String),
    #[error("invalid shape profile: {0}")]
    InvalidProfile(String),
    #[error("cannot create folder {path}")]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
