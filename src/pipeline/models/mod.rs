//! ONNX model wrappers: the only code in msos that touches `ort`.
//!
//! Every model msos loads has an I/O contract ([`ModelContract`]): input and output names,
//! element types and shapes, and the metadata keys its export must carry. The contract is
//! written once, in the wrapper's module docs and in `models/README.md`, and checked against the
//! session's own metadata when the model is loaded, so a model that breaks it fails at load with
//! a message naming the file and the mismatch, not later with a shape error deep in a run.
//!
//! Metadata convention: every export carries `msos.contract = "<kind>/<version>"` (e.g.
//! `msos/1`), which names the contract it was exported against.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ndarray::ArrayD;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::TensorElementType;

use super::PipelineError;
use super::runtime::Runtime;

/// Metadata key naming the contract a model was exported against.
pub const CONTRACT_KEY: &str = "msos.contract";

/// One dimension of a tensor in a contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    /// Must be exactly this size in the model.
    Fixed(i64),
    /// Must be dynamic (`-1`) in the model; the name is for messages (e.g. `"batch"`).
    Dynamic(&'static str),
    /// Must be fixed in the model and equal to the integer value of this metadata key (e.g.
    /// `msos.crop_size`), so the graph and its metadata cannot disagree.
    Metadata(&'static str),
}

/// Name, element type and shape of one model input or output.
#[derive(Debug, Clone, Copy)]
pub struct TensorSpec {
    pub name: &'static str,
    pub element_type: TensorElementType,
    pub shape: &'static [Dim],
}

/// The I/O contract of one kind of model.
#[derive(Debug, Clone, Copy)]
pub struct ModelContract {
    /// `<kind>/<version>`, the value of [`CONTRACT_KEY`] that the model must carry.
    pub id: &'static str,
    pub inputs: &'static [TensorSpec],
    pub outputs: &'static [TensorSpec],
    /// Further metadata keys the export must carry (their values are read by the wrapper).
    pub required_metadata: &'static [&'static str],
}

/// A loaded ONNX model whose contract has been checked.
///
/// `ort` sessions need `&mut` to run; each session sits behind a mutex so one model can be shared
/// by the threads of a batch run (the global thread pool parallelises inside each run). A model
/// that runs once per object can hold several sessions ([`OnnxModel::load_sessions`]).
pub struct OnnxModel {
    /// One session, or several ([`OnnxModel::load_sessions`]) that threads can run at once.
    sessions: Vec<Mutex<Session>>,
    path: PathBuf,
    metadata: BTreeMap<String, String>,
    contract: ModelContract,
}

impl std::fmt::Debug for OnnxModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxModel")
            .field("path", &self.path)
            .field("contract", &self.contract.id)
            .field("metadata", &self.metadata)
            .finish_non_exhaustive()
    }
}

impl OnnxModel {
    /// Loads `path` in the runtime's environment and checks it against `contract`.
    pub fn load(runtime: &Runtime, path: &Path, contract: &ModelContract) -> Result<Self, PipelineError> {
        Self::load_with(runtime, path, contract, SessionThreads::Shared)
    }

    /// [`OnnxModel::load`] with one session whose operators run where `threads` says.
    fn load_with(runtime: &Runtime, path: &Path, contract: &ModelContract, threads: SessionThreads) -> Result<Self, PipelineError> {
        let session = open_session_with(runtime, path, threads)?;
        let metadata = read_metadata(&session, path)?;
        check_contract(&session, &metadata, contract).map_err(|problem| PipelineError::Contract {
            path: path.to_path_buf(),
            problem,
        })?;
        Ok(Self { sessions: vec![Mutex::new(session)], path: path.to_path_buf(), metadata, contract: *contract })
    }

    /// Loads `path` against whichever of `contracts` its `msos.contract` names (a model kind
    /// with several versions msos can read); a model naming none of them is an error that lists
    /// the versions this msos reads.
    pub fn load_one_of(runtime: &Runtime, path: &Path, contracts: &[&ModelContract]) -> Result<Self, PipelineError> {
        let session = open_session(runtime, path)?;
        let metadata = read_metadata(&session, path)?;
        let ids: Vec<&str> = contracts.iter().map(|c| c.id).collect();
        let broken = |problem: String| PipelineError::Contract { path: path.to_path_buf(), problem };
        let claimed = metadata
            .get(CONTRACT_KEY)
            .ok_or_else(|| broken(format!("metadata key `{CONTRACT_KEY}` is missing (this msos reads {})", ids.join(" or "))))?;
        let contract = contracts.iter().find(|c| c.id == claimed).ok_or_else(|| {
            broken(format!("`{CONTRACT_KEY}` is `{claimed}`, but this msos reads {} (re-export the model, or use the msos version it was made for)", ids.join(" or ")))
        })?;
        check_contract(&session, &metadata, contract).map_err(broken)?;
        Ok(Self { sessions: vec![Mutex::new(session)], path: path.to_path_buf(), metadata, contract: **contract })
    }

    /// The id of the contract the model was checked against (e.g. `detector/2`).
    pub fn contract_id(&self) -> &'static str {
        self.contract.id
    }

    /// A model that is run once per object from several threads: `count` sessions, so that
    /// runs do not queue on one session's lock, and each run on the thread that calls it
    /// ([`SessionThreads::Caller`]) when there are several, because the objects already keep
    /// the cores busy: a small graph's operators split over the shared pool cost more in
    /// hand-offs than they gain, while another object's run waits for the same threads.
    pub fn load_sessions(runtime: &Runtime, path: &Path, contract: &ModelContract, count: usize) -> Result<Self, PipelineError> {
        let threads = if count > 1 { SessionThreads::Caller } else { SessionThreads::Shared };
        let mut model = Self::load_with(runtime, path, contract, threads)?;
        for _ in 1..count {
            model.sessions.push(Mutex::new(open_session_with(runtime, path, threads)?));
        }
        Ok(model)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The model's custom metadata (`msos.*` keys and whatever else the export wrote).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// A required metadata value (present by contract).
    pub fn metadata_value(&self, key: &str) -> Result<&str, PipelineError> {
        self.metadata.get(key).map(String::as_str).ok_or_else(|| PipelineError::Contract {
            path: self.path.clone(),
            problem: format!("metadata key `{key}` is missing"),
        })
    }

    /// Runs the model on float32 inputs given in contract order; returns the outputs in contract
    /// order. Input ranks and fixed dimensions are checked first, output shapes after.
    pub fn run_f32(&self, inputs: Vec<ArrayD<f32>>) -> Result<Vec<ArrayD<f32>>, PipelineError> {
        self.run(inputs.into_iter().map(ModelInput::F32).collect())
    }

    /// [`OnnxModel::run_f32`] for inputs of several element types (each must be the contract's).
    /// Outputs are float32.
    pub fn run(&self, inputs: Vec<ModelInput>) -> Result<Vec<ArrayD<f32>>, PipelineError> {
        let model = self.contract.id;
        if inputs.len() != self.contract.inputs.len() {
            return Err(PipelineError::InvalidInput {
                model: model.to_owned(),
                problem: format!("{} inputs given, the contract has {}", inputs.len(), self.contract.inputs.len()),
            });
        }
        let mut values = Vec::with_capacity(inputs.len());
        for (spec, input) in self.contract.inputs.iter().zip(inputs) {
            if !shape_fits(input.shape(), spec.shape, &self.metadata) {
                return Err(PipelineError::InvalidInput {
                    model: model.to_owned(),
                    problem: format!("input `{}` has shape {:?}, expected {}", spec.name, input.shape(), describe_shape(spec.shape)),
                });
            }
            if input.element_type() != spec.element_type {
                return Err(PipelineError::InvalidInput {
                    model: model.to_owned(),
                    problem: format!("input `{}` is {:?}, the contract says {:?}", spec.name, input.element_type(), spec.element_type),
                });
            }
            let building = |err| PipelineError::ort(format!("building input `{}`", spec.name), err);
            let value = match input {
                ModelInput::F32(array) => ort::session::SessionInputValue::from(ort::value::Tensor::from_array(array).map_err(building)?),
                ModelInput::I64(array) => ort::session::SessionInputValue::from(ort::value::Tensor::from_array(array).map_err(building)?),
            };
            values.push((std::borrow::Cow::Borrowed(spec.name), value));
        }
        // A free session if there is one, else wait for the first.
        let mut session = self
            .sessions
            .iter()
            .find_map(|s| match s.try_lock() {
                Ok(guard) => Some(guard),
                Err(std::sync::TryLockError::Poisoned(poisoned)) => Some(poisoned.into_inner()),
                Err(std::sync::TryLockError::WouldBlock) => None,
            })
            .unwrap_or_else(|| self.sessions[0].lock().unwrap_or_else(|poisoned| poisoned.into_inner()));
        let outputs = session
            .run(values)
            .map_err(|err| PipelineError::ort(format!("running {}", self.path.display()), err))?;
        let mut results = Vec::with_capacity(self.contract.outputs.len());
        for spec in self.contract.outputs {
            let value = outputs.get(spec.name).ok_or_else(|| PipelineError::Contract {
                path: self.path.clone(),
                problem: format!("output `{}` missing from the run's results", spec.name),
            })?;
            let array = value
                .try_extract_array::<f32>()
                .map_err(|err| PipelineError::ort(format!("reading output `{}`", spec.name), err))?
                .to_owned();
            if !shape_fits(array.shape(), spec.shape, &self.metadata) {
                return Err(PipelineError::Contract {
                    path: self.path.clone(),
                    problem: format!("output `{}` has shape {:?}, expected {}", spec.name, array.shape(), describe_shape(spec.shape)),
                });
            }
            // A NaN or an infinity is never a prediction: the model is broken (or was given
            // input it cannot handle), and nothing downstream may treat it as a value.
            if let Some(bad) = array.iter().find(|v| !v.is_finite()) {
                return Err(PipelineError::Contract {
                    path: self.path.clone(),
                    problem: format!("output `{}` holds a non-finite value ({bad}): the model is broken", spec.name),
                });
            }
            results.push(array);
        }
        Ok(results)
    }
}

/// One input tensor of [`OnnxModel::run`].
#[derive(Debug, Clone)]
pub enum ModelInput {
    F32(ArrayD<f32>),
    I64(ArrayD<i64>),
}

impl ModelInput {
    fn shape(&self) -> &[usize] {
        match self {
            Self::F32(a) => a.shape(),
            Self::I64(a) => a.shape(),
        }
    }
    fn element_type(&self) -> TensorElementType {
        match self {
            Self::F32(_) => TensorElementType::Float32,
            Self::I64(_) => TensorElementType::Int64,
        }
    }
}

/// What `msos doctor` reports about one model file, without needing its contract.
#[derive(Debug, Clone)]
pub struct ModelInfo {
    pub path: PathBuf,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub metadata: BTreeMap<String, String>,
}

/// Opens a model and describes its inputs, outputs and metadata.
pub fn inspect(runtime: &Runtime, path: &Path) -> Result<ModelInfo, PipelineError> {
    let session = open_session(runtime, path)?;
    let metadata = read_metadata(&session, path)?;
    let describe = |outlets: &[ort::value::Outlet]| {
        outlets
            .iter()
            .map(|o| {
                let dtype = o.dtype();
                let shape = dtype.tensor_shape().map(|s| format!("{:?}", &**s)).unwrap_or_else(|| "?".to_owned());
                let ty = dtype.tensor_type().map(|t| format!("{t:?}")).unwrap_or_else(|| "non-tensor".to_owned());
                format!("{} {ty} {shape}", o.name())
            })
            .collect()
    };
    Ok(ModelInfo { path: path.to_path_buf(), inputs: describe(session.inputs()), outputs: describe(session.outputs()), metadata })
}

/// Checks `contract` against a model file (for `msos doctor` and tests).
pub fn check_file(runtime: &Runtime, path: &Path, contract: &ModelContract) -> Result<(), PipelineError> {
    OnnxModel::load(runtime, path, contract).map(|_| ())
}

/// Where a session's operators run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SessionThreads {
    /// On the runtime's global intra-op pool, shared by every such session.
    Shared,
    /// On the thread that calls `run`, with no pool of its own (an independent pool of one
    /// thread: ONNX Runtime then starts no thread).
    Caller,
}

fn open_session(runtime: &Runtime, path: &Path) -> Result<Session, PipelineError> {
    open_session_with(runtime, path, SessionThreads::Shared)
}

fn open_session_with(runtime: &Runtime, path: &Path, threads: SessionThreads) -> Result<Session, PipelineError> {
    if !path.is_file() {
        return Err(PipelineError::ModelFile { path: path.to_path_buf(), message: "no such file".to_owned() });
    }
    let context = |what: &str| format!("{what} for {}", path.display());
    // The builder's error type carries the builder back; only its message is of use here.
    let mut builder = runtime
        .session_builder(path)?
        .with_optimization_level(GraphOptimizationLevel::All)
        .map_err(|err| PipelineError::ort(context("setting the optimisation level"), err))?;
    if threads == SessionThreads::Caller {
        let setting = |err| PipelineError::ort(context("setting the session's threads"), err);
        builder = builder.with_independent_thread_pool().map_err(setting)?;
        builder = builder.with_intra_threads(1).map_err(setting)?;
        builder = builder.with_inter_threads(1).map_err(setting)?;
    }
    builder
        .commit_from_file(path)
        .map_err(|err| PipelineError::ModelFile { path: path.to_path_buf(), message: err.to_string() })
}

fn read_metadata(session: &Session, path: &Path) -> Result<BTreeMap<String, String>, PipelineError> {
    let context = || format!("reading metadata of {}", path.display());
    let metadata = session.metadata().map_err(|err| PipelineError::ort(context(), err))?;
    let keys = metadata.custom_keys().map_err(|err| PipelineError::ort(context(), err))?;
    Ok(keys
        .into_iter()
        .filter_map(|key| metadata.custom(&key).map(|value| (key, value)))
        .collect())
}

/// Compares a session's inputs, outputs and metadata with a contract; `Err` says what differs.
fn check_contract(session: &Session, metadata: &BTreeMap<String, String>, contract: &ModelContract) -> Result<(), String> {
    match metadata.get(CONTRACT_KEY) {
        Some(id) if id == contract.id => {}
        Some(id) => return Err(format!("`{CONTRACT_KEY}` is `{id}`, expected `{}`", contract.id)),
        None => return Err(format!("metadata key `{CONTRACT_KEY}` is missing (expected `{}`)", contract.id)),
    }
    if let Some(key) = contract.required_metadata.iter().find(|k| !metadata.contains_key(**k)) {
        return Err(format!("metadata key `{key}` is missing"));
    }
    check_outlets("input", session.inputs(), contract.inputs, metadata)?;
    check_outlets("output", session.outputs(), contract.outputs, metadata)
}

/// The integer value of a metadata key.
fn metadata_int(metadata: &BTreeMap<String, String>, key: &str) -> Result<i64, String> {
    let value = metadata.get(key).ok_or_else(|| format!("metadata key `{key}` is missing"))?;
    value.trim().parse::<i64>().map_err(|_| format!("metadata `{key}` = `{value}` is not an integer"))
}

fn check_outlets(
    kind: &str,
    outlets: &[ort::value::Outlet],
    specs: &[TensorSpec],
    metadata: &BTreeMap<String, String>,
) -> Result<(), String> {
    let names: Vec<&str> = outlets.iter().map(|o| o.name()).collect();
    let expected: Vec<&str> = specs.iter().map(|s| s.name).collect();
    if names != expected {
        return Err(format!("{kind}s are {names:?}, expected {expected:?}"));
    }
    for (outlet, spec) in outlets.iter().zip(specs) {
        let dtype = outlet.dtype();
        let element_type = dtype.tensor_type().ok_or_else(|| format!("{kind} `{}` is not a tensor", spec.name))?;
        if element_type != spec.element_type {
            return Err(format!("{kind} `{}` has element type {element_type:?}, expected {:?}", spec.name, spec.element_type));
        }
        let shape = dtype.tensor_shape().map(|s| s.to_vec()).unwrap_or_default();
        let mut fits = shape.len() == spec.shape.len();
        for (&d, want) in shape.iter().zip(spec.shape) {
            fits &= match want {
                Dim::Fixed(n) => d == *n,
                Dim::Dynamic(_) => d < 0,
                Dim::Metadata(key) => d == metadata_int(metadata, key)?,
            };
        }
        if !fits {
            return Err(format!("{kind} `{}` has shape {shape:?}, expected {}", spec.name, describe_shape(spec.shape)));
        }
    }
    Ok(())
}

fn shape_fits(shape: &[usize], spec: &[Dim], metadata: &BTreeMap<String, String>) -> bool {
    shape.len() == spec.len()
        && shape.iter().zip(spec).all(|(&d, want)| match want {
            Dim::Fixed(n) => i64::try_from(d).is_ok_and(|d| d == *n),
            Dim::Dynamic(_) => true,
            // Checked against the graph at load; a run must match the same value.
            Dim::Metadata(key) => metadata_int(metadata, key).is_ok_and(|n| i64::try_from(d).is_ok_and(|d| d == n)),
        })
}

fn describe_shape(spec: &[Dim]) -> String {
    let dims: Vec<String> = spec
        .iter()
        .map(|d| match d {
            Dim::Fixed(n) => n.to_string(),
            Dim::Dynamic(name) => (*name).to_owned(),
            Dim::Metadata(key) => format!("{{{key}}}"),
        })
        .collect();
    format!("[{}]", dims.join(", "))
}

pub mod detector;
pub mod msos;

/// One crop as the per-crop networks ([`msos::MsosModel`], [`nocs::NocsModel`]) take it.
#[derive(Debug, Clone, Copy)]
pub struct CropInput<'a> {
    /// `[4, P, P]` flattened: the crop of [`crate::pipeline::crop`].
    pub input: &'a [f32],
    /// The detection's category: which NOCS channels are its map.
    pub category: crate::dataset::Category,
    /// The focal length `f` of [`crate::pipeline::targets::focal_px`], pixels.
    pub focal_px: f64,
    /// The crop window's side `H_o` in image pixels (`τ·P`).
    pub window_side_px: f64,
}

pub mod nocs;
pub mod refine;

/// Contracts of the models this version of msos can use, by [`ModelContract::id`], so
/// `msos doctor` can check any file against the contract it claims.
pub fn known_contracts() -> &'static [&'static ModelContract] {
    &[&msos::CONTRACT_V3, &msos::CONTRACT, &msos::CONTRACT_V1, &nocs::CONTRACT, &refine::CONTRACT, &detector::CONTRACT, &detector::CONTRACT_V1]
}

/// The integer value of a metadata key of a loaded model.
fn metadata_usize(model: &OnnxModel, key: &str) -> Result<usize, PipelineError> {
    let value = model.metadata_value(key)?;
    value.trim().parse::<usize>().map_err(|_| PipelineError::Contract {
        path: model.path().to_path_buf(),
        problem: format!("metadata `{key}` = `{value}` is not a size"),
    })
}

/// Checks that a model was trained on this binary's preprocessing: the RGB normalisation (all
/// models) and, where present, the crop margin.
fn check_preprocessing(model: &OnnxModel) -> Result<(), PipelineError> {
    use crate::pipeline::crop::{CROP_MARGIN, RGB_MEAN, RGB_STD};
    let broken = |problem: String| PipelineError::Contract { path: model.path().to_path_buf(), problem };
    for (key, expected) in [("msos.rgb_mean", RGB_MEAN), ("msos.rgb_std", RGB_STD)] {
        let text = model.metadata_value(key)?;
        let values: Vec<f32> = serde_json::from_str(text).map_err(|_| broken(format!("metadata `{key}` = `{text}` is not a list of 3 numbers")))?;
        if values.len() != 3 || values.iter().zip(expected).any(|(a, b)| (a - b).abs() > 1e-6) {
            return Err(broken(format!("metadata `{key}` = {values:?}, but this msos normalises with {expected:?}")));
        }
    }
    if let Some(text) = model.metadata().get("msos.crop_margin") {
        let margin: f64 = text.trim().parse().map_err(|_| broken(format!("metadata `msos.crop_margin` = `{text}` is not a number")))?;
        if (margin - CROP_MARGIN).abs() > 1e-9 {
            return Err(broken(format!("trained with crop margin {margin}, but this msos crops with {CROP_MARGIN}")));
        }
    }
    Ok(())
}

/// Stacks `[4, P, P]` crops into a `[N, 4, P, P]` batch.
fn stack_crops(crops: &[&[f32]], p: usize, model: &str) -> Result<ndarray::Array4<f32>, PipelineError> {
    let per = crate::pipeline::crop::INPUT_CHANNELS * p * p;
    if let Some((i, c)) = crops.iter().enumerate().find(|(_, c)| c.len() != per) {
        return Err(PipelineError::InvalidInput {
            model: model.to_owned(),
            problem: format!("crop {i} has {} values, a {p}x{p} crop has {per}", c.len()),
        });
    }
    let data: Vec<f32> = crops.iter().flat_map(|c| c.iter().copied()).collect();
    ndarray::Array4::from_shape_vec((crops.len(), crate::pipeline::crop::INPUT_CHANNELS, p, p), data)
        .map_err(|err| PipelineError::InvalidInput { model: model.to_owned(), problem: err.to_string() })
}

/// Environment variable naming the models folder (overridden by `--models`).
pub const MODELS_ENV_VAR: &str = "MSOS_MODELS";

/// The default models folder: `$MSOS_MODELS`, else `models/` in the current folder, else the
/// `models/` of the checkout msos was built from (where the shipped models live).
pub fn default_models_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(MODELS_ENV_VAR).filter(|v| !v.is_empty()) {
        return PathBuf::from(dir);
    }
    let local = PathBuf::from("models");
    if local.is_dir() {
        return local;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}
