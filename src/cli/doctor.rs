//! `msos doctor`: what msos finds on this machine, and what to do about what is missing.

use std::path::PathBuf;

use anyhow::Context;

use crate::geometry::Intrinsics;
use crate::pipeline::models::{self, known_contracts, CONTRACT_KEY};
use crate::pipeline::runtime::{Runtime, RuntimeConfig};

/// Check the installation: ONNX Runtime, the models and their contracts, intrinsics presets.
///
/// Exits with 1 when ONNX Runtime cannot be loaded, and with 3 when a model in the folder
/// breaks its contract; the message says what to do.
#[derive(Debug, clap::Args)]
pub struct DoctorArgs {
    /// ONNX Runtime library file or folder (default: ORT_DYLIB_PATH, then the project-local
    /// .ort/ made by scripts/setup.sh, then a python3 `onnxruntime` package).
    #[arg(long, value_name = "PATH")]
    pub ort_lib: Option<PathBuf>,
    /// Folder of ONNX models to check (default: $MSOS_MODELS, ./models, the shipped models/).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
}

pub fn run(args: DoctorArgs) -> anyhow::Result<super::ExitCode> {
    println!("msos {}", env!("CARGO_PKG_VERSION"));
    println!("intrinsics presets (--intrinsics NAME):");
    for name in Intrinsics::PRESET_NAMES {
        if let Some(k) = Intrinsics::preset(name) {
            let size = k.size().map(|s| format!("{}x{}", s.width, s.height)).unwrap_or_else(|| "any".to_owned());
            println!("  {name}: fx={} fy={} cx={} cy={} image {size}", k.fx(), k.fy(), k.cx(), k.cy());
        }
    }

    let config = RuntimeConfig { library_path: args.ort_lib, ..RuntimeConfig::default() };
    let runtime = Runtime::global(&config).context("ONNX Runtime is not usable")?;
    println!(
        "ONNX Runtime {} from {} ({}), {} intra-op threads",
        runtime.version(),
        runtime.location().path.display(),
        runtime.location().source,
        runtime.threads()
    );

    let dir = args.models.unwrap_or_else(models::default_models_dir);
    println!("models in {}:", dir.display());
    let mut files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(entries) => entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "onnx"))
            .collect(),
        Err(err) => {
            println!("  (cannot read the folder: {err})");
            Vec::new()
        }
    };
    files.sort();
    if files.is_empty() {
        println!("  (no .onnx files)");
    }
    let mut broken = 0;
    for path in &files {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let info = match models::inspect(runtime, path) {
            Ok(info) => info,
            Err(err) => {
                broken += 1;
                println!("  {name}: BROKEN: {err}");
                continue;
            }
        };
        let id = info.metadata.get(CONTRACT_KEY).cloned().unwrap_or_else(|| "(no contract)".to_owned());
        let verdict = match known_contracts().iter().find(|c| c.id == id) {
            Some(contract) => match models::check_file(runtime, path, contract) {
                Ok(()) => "contract OK".to_owned(),
                Err(err) => {
                    broken += 1;
                    format!("BROKEN: {err}")
                }
            },
            None => "not a contract this msos uses".to_owned(),
        };
        // An int8 copy (scripts/quantize_onnx.py) says so: it reads as its float model does.
        let int8 = if info.metadata.contains_key("msos.quantization") { " (int8 copy)" } else { "" };
        println!("  {name}: {id}: {verdict}{int8}");
        println!("      inputs:  {}", info.inputs.join("; "));
        println!("      outputs: {}", info.outputs.join("; "));
    }
    Ok(if broken > 0 { super::ExitCode::PartialFailure } else { super::ExitCode::Success })
}
