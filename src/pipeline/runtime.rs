//! Finding and loading ONNX Runtime at run time.
//!
//! msos builds `ort` with `load-dynamic`: nothing is downloaded at build time, and the
//! `libonnxruntime.so` that the PyPI `onnxruntime` wheel ships (`onnxruntime/capi/`) is opened
//! when the first model is needed. The library is looked for in this order, and the first place
//! that is *named* wins — a path you give explicitly is never silently replaced by another:
//!
//! 1. `--ort-lib PATH` (a file, or a folder holding `libonnxruntime.so*`);
//! 2. the `ORT_DYLIB_PATH` environment variable (same forms);
//! 3. the project-local install made by `scripts/setup.sh`: `.ort/onnxruntime/capi/` in the
//!    checkout msos was built from, then in the current folder and its parents, then beside the
//!    executable and its parents;
//! 4. an `onnxruntime` Python package importable by `python3` (located without importing it).
//!
//! With `--device cuda[:N]` ([`Device`]) the GPU build made by `scripts/setup.sh --gpu`
//! (`.ort-gpu/`, the `onnxruntime-gpu` wheel) is looked for before step 3's `.ort/`; the library
//! found must have the CUDA execution provider, and every session is created on it or fails with
//! what is missing (the provider, the driver, a CUDA library) — never a silent fall-back to the
//! CPU.
//!
//! One ONNX Runtime environment exists per process (an `ort` rule). It owns a single global
//! intra-op thread pool with spinning disabled, shared by every session: chained sessions with a
//! pool each fight over the cores (measured 2.8× slower on 2 cores, docs/architecture.md §6).

use std::path::{Path, PathBuf};

use ort::ep::ExecutionProvider;
use std::sync::{Mutex, OnceLock};

use super::error::error_chain;
use super::PipelineError;

/// The pinned ONNX Runtime version that `scripts/setup.sh` installs.
pub const PINNED_VERSION: &str = "1.32.0";

/// What to do when no usable library is found.
pub const INSTALL_HINT: &str = "Fix: run `bash scripts/setup.sh` in the msos checkout (installs \
onnxruntime==1.32.0 from PyPI into .ort/), or point ORT_DYLIB_PATH (or --ort-lib) at a \
libonnxruntime.so of version 1.31 or newer, e.g. from `pip install onnxruntime`.";

/// Environment variable naming the library file or its folder.
pub const ENV_VAR: &str = "ORT_DYLIB_PATH";

/// How to find and configure ONNX Runtime.
#[derive(Debug, Clone, Default)]
pub struct RuntimeConfig {
    /// An explicit library file or folder (the `--ort-lib` flag). Overrides everything else.
    pub library_path: Option<PathBuf>,
    /// Intra-op threads of the global pool; `None` = the number of available cores.
    pub threads: Option<usize>,
    /// Where every session runs.
    pub device: Device,
}

/// Where the networks run (`--device`): the CPU (the default), or a CUDA GPU through ONNX
/// Runtime's CUDA execution provider.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Device {
    #[default]
    Cpu,
    /// CUDA device `id` (`cuda` = `cuda:0`).
    Cuda { id: u32 },
}

impl std::str::FromStr for Device {
    type Err = String;

    /// `cpu`, `cuda` or `cuda:N`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text.trim() {
            "cpu" => Ok(Self::Cpu),
            "cuda" => Ok(Self::Cuda { id: 0 }),
            other => match other.strip_prefix("cuda:").map(str::parse::<u32>) {
                Some(Ok(id)) => Ok(Self::Cuda { id }),
                _ => Err(format!("unknown device {other:?}: expected cpu, cuda or cuda:N (N = the GPU's index, 0, 1, ...)")),
            },
        }
    }
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Cpu => f.write_str("cpu"),
            Self::Cuda { id } => write!(f, "cuda:{id}"),
        }
    }
}

/// What a CUDA run needs besides the GPU build of ONNX Runtime.
const CUDA_HINT: &str = "the CUDA execution provider needs the NVIDIA driver and the CUDA and cuDNN libraries \
its build was made for (libcudart, libcublas, libcublasLt, libcufft, libcurand, libcudnn; the message names a missing \
one) on the library path (LD_LIBRARY_PATH); use --device cpu to run on the CPU";

/// Where the library was found, and how.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LibraryLocation {
    pub path: PathBuf,
    /// Which rule of the search order found it, for `msos doctor`.
    pub source: &'static str,
}

/// A loaded ONNX Runtime: the process-wide environment and where it came from.
pub struct Runtime {
    environment: ort::environment::Environment,
    location: LibraryLocation,
    version: String,
    threads: usize,
    device: Device,
}

impl std::fmt::Debug for Runtime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime")
            .field("location", &self.location)
            .field("version", &self.version)
            .field("threads", &self.threads)
            .finish_non_exhaustive()
    }
}

static RUNTIME: OnceLock<Runtime> = OnceLock::new();
static INIT_LOCK: Mutex<()> = Mutex::new(());

impl Runtime {
    /// The process-wide runtime, loaded on first use with `config`. Later calls return the same
    /// runtime whatever their config (ONNX Runtime allows one environment per process); a failed
    /// load is not remembered, so a later call may try again with another config.
    pub fn global(config: &RuntimeConfig) -> Result<&'static Runtime, PipelineError> {
        if let Some(runtime) = RUNTIME.get() {
            return Ok(runtime);
        }
        let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(runtime) = RUNTIME.get() {
            return Ok(runtime);
        }
        let runtime = Self::load(config)?;
        Ok(RUNTIME.get_or_init(|| runtime))
    }

    fn load(config: &RuntimeConfig) -> Result<Self, PipelineError> {
        let location = locate_library(config)?;
        let builder = ort::init_from(&location.path).map_err(|err| PipelineError::RuntimeLoad {
            path: location.path.clone(),
            reason: error_chain(&err),
        })?;
        let threads = config
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1))
            .max(1);
        let pool = ort::environment::GlobalThreadPoolOptions::default()
            .with_intra_threads(threads)
            .and_then(|pool| pool.with_inter_threads(1))
            .and_then(|pool| pool.with_spin_control(false))
            .map_err(|err| PipelineError::ort("configuring the global thread pool", err))?;
        let environment = builder
            .with_name("msos")
            .with_telemetry(false)
            .with_global_thread_pool(pool)
            .build()
            .map_err(|err| PipelineError::ort("creating the environment", err))?;
        let version = library_version(&location.path)?;
        if let Device::Cuda { .. } = config.device {
            let available = ort::ep::CUDA::is_available().map_err(|err| PipelineError::ort("listing the execution providers", err))?;
            if !available {
                return Err(PipelineError::Device {
                    device: config.device.to_string(),
                    problem: format!(
                        "the ONNX Runtime {version} at {} ({}) has no CUDA execution provider (a CPU build); install the GPU build with `bash scripts/setup.sh --gpu` (onnxruntime-gpu=={PINNED_VERSION} into .ort-gpu/; from Python: pip install onnxruntime-gpu) or point --ort-lib at one",
                        location.path.display(),
                        location.source
                    ),
                });
            }
        }
        Ok(Self { environment, location, version, threads, device: config.device })
    }

    /// Where the sessions of this runtime run.
    pub fn device(&self) -> Device {
        self.device
    }

    /// A session builder for this runtime's device: on CUDA, the CUDA execution provider is
    /// registered and a failure to register it is an error (ONNX Runtime would otherwise fall
    /// back to the CPU without a word). `what` names the model in messages.
    pub fn session_builder(&self, what: &Path) -> Result<ort::session::builder::SessionBuilder, PipelineError> {
        let context = |step: &str| format!("{step} for {}", what.display());
        let builder = ort::session::Session::builder(&self.environment).map_err(|err| PipelineError::ort(context("creating a session builder"), err))?;
        match self.device {
            Device::Cpu => Ok(builder),
            Device::Cuda { id } => {
                let provider = ort::ep::CUDA::default().with_device_id(id as i32).build().error_on_failure();
                builder.with_execution_providers([provider]).map_err(|err| PipelineError::Device {
                    device: self.device.to_string(),
                    problem: format!("cannot run {} on CUDA device {id}: {}; {CUDA_HINT}", what.display(), err.to_string().trim_end()),
                })
            }
        }
    }

    pub fn environment(&self) -> &ort::environment::Environment {
        &self.environment
    }

    pub fn location(&self) -> &LibraryLocation {
        &self.location
    }

    /// The library's version as its build info states it (e.g. `1.32.0`).
    pub fn version(&self) -> &str {
        &self.version
    }

    /// Threads in the global intra-op pool.
    pub fn threads(&self) -> usize {
        self.threads
    }
}

/// Finds the library by the documented search order, without loading it.
pub fn locate_library(config: &RuntimeConfig) -> Result<LibraryLocation, PipelineError> {
    if let Some(path) = &config.library_path {
        return explicit_location(path, "--ort-lib");
    }
    if let Some(value) = std::env::var_os(ENV_VAR).filter(|v| !v.is_empty()) {
        return explicit_location(Path::new(&value), "ORT_DYLIB_PATH");
    }
    let mut tried = vec![format!("  - {ENV_VAR}: not set"), "  - --ort-lib: not given".to_owned()];

    let folders = local_folders(config.device);
    for (dir, folder) in project_local_candidates().iter().flat_map(|dir| folders.iter().map(move |f| (dir, *f))) {
        let capi = dir.join(folder).join("onnxruntime").join("capi");
        match library_in_dir(&capi) {
            Some(path) => {
                let source = if folder == ".ort-gpu" { "project-local GPU install (.ort-gpu/)" } else { "project-local install (.ort/)" };
                return Ok(LibraryLocation { path, source });
            }
            None => tried.push(format!("  - {}: no libonnxruntime.so*", capi.display())),
        }
    }

    match python_package_dir() {
        Ok(package) => {
            let capi = package.join("capi");
            match library_in_dir(&capi) {
                Some(path) => return Ok(LibraryLocation { path, source: "python3 onnxruntime package" }),
                None => tried.push(format!("  - python3 onnxruntime package at {}: no libonnxruntime.so*", capi.display())),
            }
        }
        Err(reason) => tried.push(format!("  - python3 onnxruntime package: {reason}")),
    }
    Err(PipelineError::RuntimeNotFound { tried })
}

fn explicit_location(path: &Path, source: &'static str) -> Result<LibraryLocation, PipelineError> {
    if path.is_dir() {
        return library_in_dir(path).map(|path| LibraryLocation { path, source }).ok_or_else(|| {
            PipelineError::RuntimeNotFound {
                tried: vec![format!("  - {source}: folder {} holds no libonnxruntime.so*", path.display())],
            }
        });
    }
    if path.is_file() {
        return Ok(LibraryLocation { path: path.to_path_buf(), source });
    }
    Err(PipelineError::RuntimeNotFound {
        tried: vec![format!("  - {source}: {} does not exist", path.display())],
    })
}

/// The project-local install folders for `device`, in the order they are looked in: a CUDA run
/// takes the GPU build of `scripts/setup.sh --gpu` before the CPU one.
fn local_folders(device: Device) -> &'static [&'static str] {
    match device {
        Device::Cpu => &[".ort"],
        Device::Cuda { .. } => &[".ort-gpu", ".ort"],
    }
}

/// Folders that may hold a project-local `.ort/`, most specific first, without duplicates.
fn project_local_candidates() -> Vec<PathBuf> {
    let mut dirs = vec![PathBuf::from(env!("CARGO_MANIFEST_DIR"))];
    if let Ok(cwd) = std::env::current_dir() {
        dirs.extend(cwd.ancestors().map(Path::to_path_buf));
    }
    if let Some(exe_dir) = std::env::current_exe().ok().and_then(|exe| exe.parent().map(Path::to_path_buf)) {
        dirs.extend(exe_dir.ancestors().map(Path::to_path_buf));
    }
    let mut unique = Vec::new();
    for dir in dirs {
        if !unique.contains(&dir) {
            unique.push(dir);
        }
    }
    unique
}

/// The ONNX Runtime library in `dir`: the highest versioned `libonnxruntime.so.X.Y.Z`, else a
/// plain `libonnxruntime.so` (or `.dylib`). The wheel ships only the versioned name.
pub fn library_in_dir(dir: &Path) -> Option<PathBuf> {
    let entries = std::fs::read_dir(dir).ok()?;
    let mut best: Option<(Vec<u32>, PathBuf)> = None;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let version = if let Some(rest) = name.strip_prefix("libonnxruntime.so.") {
            rest.split('.').map(|p| p.parse::<u32>()).collect::<Result<Vec<_>, _>>().ok()
        } else if name == "libonnxruntime.so" || name == "libonnxruntime.dylib" {
            Some(Vec::new())
        } else {
            None
        };
        if let Some(version) = version
            && best.as_ref().is_none_or(|(v, _)| version > *v)
        {
            best = Some((version, entry.path()));
        }
    }
    best.map(|(_, path)| path)
}

/// The `onnxruntime` package folder, found by `importlib.util.find_spec` (which does not run the
/// package's own import, so a broken install cannot hang or crash us here).
fn python_package_dir() -> Result<PathBuf, String> {
    let output = std::process::Command::new("python3")
        .args([
            "-c",
            "import importlib.util as u; s = u.find_spec('onnxruntime'); \
             print(s.submodule_search_locations[0] if s and s.submodule_search_locations else '')",
        ])
        .stdin(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .output()
        .map_err(|err| format!("python3 not runnable ({err})"))?;
    let text = String::from_utf8_lossy(&output.stdout).trim().to_owned();
    if !output.status.success() || text.is_empty() {
        return Err("not installed".to_owned());
    }
    Ok(PathBuf::from(text))
}

/// The version string the library reports (`OrtGetApiBase()->GetVersionString()`, e.g.
/// `1.32.0`). `ort` checks it at load but does not expose it, and the build-info string of the
/// PyPI builds does not contain it, so it is read here from the already loaded library.
fn library_version(path: &Path) -> Result<String, PipelineError> {
    /// The first two members of ONNX Runtime's `OrtApiBase` (a stable C ABI since 1.0).
    #[repr(C)]
    struct OrtApiBase {
        get_api: unsafe extern "C" fn(u32) -> *const std::ffi::c_void,
        get_version_string: unsafe extern "C" fn() -> *const std::ffi::c_char,
    }
    let fail = |reason: String| PipelineError::RuntimeLoad { path: path.to_path_buf(), reason };
    // SAFETY: the same file was just loaded successfully by `ort::init_from`, which checked that it
    // exports `OrtGetApiBase`; opening it again only raises the loader's reference count. The
    // returned base pointer and version string are static data of the library, which stays loaded
    // for the life of the process (ort keeps its handle).
    unsafe {
        let library = libloading::Library::new(path).map_err(|err| fail(err.to_string()))?;
        let get_base: libloading::Symbol<unsafe extern "C" fn() -> *const OrtApiBase> =
            library.get(b"OrtGetApiBase\0").map_err(|err| fail(err.to_string()))?;
        let base = get_base();
        if base.is_null() {
            return Err(fail("OrtGetApiBase returned null".to_owned()));
        }
        let version = ((*base).get_version_string)();
        if version.is_null() {
            return Err(fail("GetVersionString returned null".to_owned()));
        }
        Ok(std::ffi::CStr::from_ptr(version).to_string_lossy().into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_highest_versioned_library() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["libonnxruntime.so.1.9.0", "libonnxruntime.so.1.32.0", "libonnxruntime_providers_shared.so", "other.txt"] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        assert_eq!(library_in_dir(dir.path()).unwrap(), dir.path().join("libonnxruntime.so.1.32.0"));
    }

    #[test]
    fn explicit_missing_path_is_an_error_not_a_fallback() {
        let config = RuntimeConfig { library_path: Some(PathBuf::from("/no/such/libonnxruntime.so")), ..RuntimeConfig::default() };
        let err = locate_library(&config).unwrap_err().to_string();
        assert!(err.contains("/no/such/libonnxruntime.so does not exist"), "{err}");
        assert!(err.contains("scripts/setup.sh"), "{err}");
    }

    #[test]
    fn explicit_folder_without_library_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let config = RuntimeConfig { library_path: Some(dir.path().to_path_buf()), ..RuntimeConfig::default() };
        let err = locate_library(&config).unwrap_err().to_string();
        assert!(err.contains("holds no libonnxruntime.so"), "{err}");
    }

    #[test]
    fn devices_parse_and_print_back() {
        for (text, device) in [("cpu", Device::Cpu), ("cuda", Device::Cuda { id: 0 }), ("cuda:0", Device::Cuda { id: 0 }), ("cuda:3", Device::Cuda { id: 3 })] {
            assert_eq!(text.parse::<Device>().unwrap(), device, "{text}");
            assert_eq!(device.to_string().parse::<Device>().unwrap(), device);
        }
        for bad in ["gpu", "cuda:", "cuda:-1", "cuda:x", "CUDA", "cpu:0", ""] {
            let err = bad.parse::<Device>().unwrap_err();
            assert!(err.contains("expected cpu, cuda or cuda:N"), "{bad}: {err}");
        }
    }

    #[test]
    fn a_cuda_run_looks_for_the_gpu_build_first() {
        let root = tempfile::tempdir().unwrap();
        for folder in [".ort", ".ort-gpu"] {
            let capi = root.path().join(folder).join("onnxruntime").join("capi");
            std::fs::create_dir_all(&capi).unwrap();
            std::fs::write(capi.join("libonnxruntime.so.1.32.0"), b"").unwrap();
        }
        let first = |device| local_folders(device).iter().find_map(|f| library_in_dir(&root.path().join(f).join("onnxruntime").join("capi")));
        assert!(first(Device::Cpu).unwrap().starts_with(root.path().join(".ort/")));
        assert!(first(Device::Cuda { id: 1 }).unwrap().starts_with(root.path().join(".ort-gpu")));
        assert_eq!(local_folders(Device::Cuda { id: 0 }).last(), Some(&".ort"), "the CPU build is still found for a clear error");
    }
}
