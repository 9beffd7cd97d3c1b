//! The one error type of the dataset module. Every variant names the file (or folder) it is
//! about, so a broken data set says where it is broken.

use std::path::PathBuf;

use crate::geometry::GeometryError;
use crate::io::IoError;

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A PNG or other file-format failure; [`IoError`] names the file itself.
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("cannot read {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is missing ({what})")]
    Missing { path: PathBuf, what: String },
    #[error("{path}: invalid JSON")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{path} line {line}: {message}")]
    Meta { path: PathBuf, line: usize, message: String },
    /// Files of one frame that disagree (a mask id without a meta line, images of different
    /// sizes, a GT file that lists other instances than the mask holds, ...).
    #[error("{path}: {message}")]
    Inconsistent { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Geometry {
        path: PathBuf,
        #[source]
        source: GeometryError,
    },
}
