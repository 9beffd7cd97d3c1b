//! msos — category-level metric-scale object shape and pose estimation from one RGB image.
//!
//! The library behind the `msos` binary. Dependencies run one way:
//! [`geometry`] (pure math, nalgebra only) ← [`dataset`] / [`eval`] / [`synth`] ← [`pipeline`] ← `cli`.
//! [`io`] holds file formats (K.json, glTF binary, PNG depth) used by the layers above geometry.
//!
//! Conventions shared by every module (frames, units, pixel centres) are documented once, in
//! [`geometry::camera`].

pub mod cli;
pub mod dataset;
pub mod eval;
pub mod geometry;
pub mod io;
pub mod pipeline;
pub mod synth;
