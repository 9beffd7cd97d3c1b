//! The one error type of the pipeline module.

use std::path::PathBuf;

/// Everything that can go wrong while loading ONNX Runtime, loading models or running them.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// No ONNX Runtime library was found anywhere msos looks; the message lists every place tried
    /// and the command that fixes it.
    #[error("ONNX Runtime library not found. Tried:\n{tried}\n{hint}", tried = .tried.join("\n"), hint = crate::pipeline::runtime::INSTALL_HINT)]
    RuntimeNotFound { tried: Vec<String> },
    /// A library was found but could not be loaded (wrong file, wrong architecture, too old).
    #[error("cannot load ONNX Runtime from {path}: {reason}\n{hint}", hint = crate::pipeline::runtime::INSTALL_HINT)]
    RuntimeLoad { path: PathBuf, reason: String },
    /// The device asked for (`--device cuda:N`) cannot run the networks: no CUDA provider in the
    /// library, no driver, a missing CUDA library. Never answered by running on the CPU instead.
    #[error("device {device}: {problem}")]
    Device { device: String, problem: String },
    /// ONNX Runtime itself reported an error.
    #[error("ONNX Runtime: {context}: {message}")]
    Ort { context: String, message: String },
    /// A model file is missing or unreadable.
    #[error("model {path}: {message}")]
    ModelFile { path: PathBuf, message: String },
    /// A model does not match the I/O contract msos expects of it.
    #[error("model {path} breaks its contract: {problem}")]
    Contract { path: PathBuf, problem: String },
    /// Inputs given to a model wrapper have the wrong shape or values.
    #[error("invalid input for {model}: {problem}")]
    InvalidInput { model: String, problem: String },
    /// `msos predict` inputs that do not fit together (image, intrinsics, detections, depth
    /// points, network outputs), or an output that cannot be encoded.
    #[error("predict: {0}")]
    Predict(String),
    /// Sparse depth (a file, or the Python bindings' argument) that does not fit the detections.
    #[error("sparse depth {name}")]
    SparseDepth {
        name: String,
        #[source]
        source: Box<PipelineError>,
    },
    /// `msos batch`: a data set, output folder or frame that cannot be read, written or run; the
    /// message names the file or flag (and carries the cause's sources).
    #[error("{0}")]
    Batch(String),
    /// The real-photograph check (`msos check-models --positives`): an annotation file or photo
    /// that cannot be read or used; the message names the file.
    #[error("{0}")]
    Annotated(String),
    /// `msos check-models`: a validation set, frame or real photograph that cannot be read or
    /// used; the message names the file or flag.
    #[error("{0}")]
    Check(String),
    /// `msos crops`: a frame, GT mesh or shard that cannot be read, cut or written; the message
    /// names the file or frame.
    #[error("{0}")]
    Shards(String),
    /// The disk (or quota) that holds the outputs is full: a batch run stops rather than fail
    /// every frame after it; the message says what was written and how to go on.
    #[error("{0}")]
    StorageFull(String),
}

/// An error and all its sources on one line, `outer: inner: ...` (`ort`'s dlopen failures, for
/// one, keep the reason in `source()`).
pub fn error_chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

/// A `map_err` closure that wraps an error, with what was being done and all its sources on one
/// line (`what: error: source…`), into one of the message variants (`PipelineError::Batch`,
/// `PipelineError::Check`, `PipelineError::Shards`).
pub(crate) fn with_context<E: std::error::Error>(variant: fn(String) -> PipelineError, what: impl std::fmt::Display) -> impl FnOnce(E) -> PipelineError {
    move |err| variant(format!("{what}: {}", error_chain(&err)))
}

impl PipelineError {
    /// Wraps an `ort` error with what msos was doing when it happened.
    pub(crate) fn ort(context: impl Into<String>, err: impl std::fmt::Display) -> Self {
        Self::Ort { context: context.into(), message: err.to_string() }
    }
}
