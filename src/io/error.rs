//! The one error type of the io module. Every variant that concerns a file names it.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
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
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// A file another file points to (a detections file's mask PNG) could not be used: names the
    /// file that points to it and what it is, with the error of the file itself as the source.
    #[error("{path}: {what}")]
    Referenced {
        path: PathBuf,
        what: String,
        #[source]
        source: Box<IoError>,
    },
    /// Building a glTF binary in memory (no file involved yet).
    #[error("glTF: {0}")]
    Gltf(String),
}

/// An error's message with its source, for tests that check what a user is told.
#[cfg(test)]
pub(crate) fn error_text(err: &IoError) -> String {
    format!("{err} {:?}", std::error::Error::source(err).map(|s| s.to_string()))
}
