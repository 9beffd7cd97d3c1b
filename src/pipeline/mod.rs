//! The MSOS pipeline: crops, ONNX model wrappers, the MSOS and NOCS branches, lifting, pose and
//! RGB-OD refinement.
//!
//! [`runtime`] finds and loads ONNX Runtime; [`models`] holds the model wrappers, which are the
//! only code in msos that touches `ort`.
//! [`predict`] is one image's pipeline; [`batch`] turns data-set frames into its inputs and its
//! results into benchmark records (`msos batch`); [`check`] measures the networks on a validation
//! set (`msos check-models`).

pub mod batch;
pub mod check;
pub mod crop;
pub mod detect;
pub mod detector;
pub mod error;
pub mod models;
pub mod predict;
pub mod real_photos;
pub mod refine;
pub mod runtime;
pub mod targets;
pub mod training;

pub use error::PipelineError;
