//! The one integration test binary of msos. Each submodule tests one area end to end, through
//! the library's public API or the built `msos` binary. Fixtures live in `tests/data/<area>/`,
//! each folder with a README saying where its files came from.

mod accuracy;
mod batch;
mod batch_faults;
mod coco;
mod detect;
mod common;
mod convert_nocs;
mod gltf_validator;
mod hostile;
mod html;
mod meshes;
mod models;
mod msos_versions;
mod modes;
mod nocs_layouts;
mod eval;
mod exif;
mod predict;
mod predict_cli;
mod predict_inputs;
mod properties;
mod runtime;
mod synth;
mod training_cli;
