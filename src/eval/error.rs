//! The one error type of the eval module. Every variant about an input names the file and, where
//! there is one, the line (1-based) and the field.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("cannot read {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The line is not valid JSON, or not a record of the expected shape.
    #[error("{path}:{line}: malformed record: {message}")]
    Malformed { path: PathBuf, line: usize, message: String },
    /// The line parses but a field breaks the schema (lengths, RT last row, class id, non-finite
    /// number, ...).
    #[error("{path}:{line}: field `{field}`: {message}")]
    Field { path: PathBuf, line: usize, field: String, message: String },
    #[error("{path}:{line}: image {image_id:?} already appeared at {first_path}:{first_line}")]
    DuplicateImage { path: PathBuf, line: usize, image_id: String, first_path: PathBuf, first_line: usize },
    #[error("no image records in {0}")]
    NoRecords(String),
    #[error("invalid evaluation config: {0}")]
    InvalidConfig(String),
    #[error("invalid input: {0}")]
    InvalidInput(String),
    #[error("cannot draw {path}: {message}")]
    Plot { path: PathBuf, message: String },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}
