//! The command line: raw clap structs here, one file per subcommand, each turning its raw
//! flags into a validated config before doing any work.
//!
//! Errors are `anyhow` with context only in this module; [`main`] prints the whole chain and
//! maps the outcome to an [`ExitCode`].

use clap::{Parser, Subcommand};

mod batch;
mod check_models;
mod crops;
mod detect;
mod doctor;
mod eval;
mod predict;
mod progress;
mod synth;

/// Process exit codes. Stable: scripts may rely on them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ExitCode {
    /// Everything asked for was done.
    Success = 0,
    /// An error stopped the command (bad input, missing file, broken model, ...).
    Failure = 1,
    /// The command line itself was wrong (clap reports these).
    Usage = 2,
    /// The command finished, but some items (objects, frames) failed; the outputs say which.
    PartialFailure = 3,
}

impl From<ExitCode> for std::process::ExitCode {
    fn from(code: ExitCode) -> Self {
        std::process::ExitCode::from(code as u8)
    }
}

/// Category-level metric-scale object shape and pose estimation from a single RGB image.
///
/// For every bottle, bowl, camera, can, laptop and mug in a photo, msos estimates a metric 3D
/// mesh, a 6D pose and a 3D size (the MSOS method, RA-L 2021), from RGB alone or with one depth
/// reading per object.
#[derive(Debug, Parser)]
#[command(name = "msos", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    // Help text: the doc comment of `BatchArgs`.
    Batch(batch::BatchArgs),
    /// Check the installation: ONNX Runtime library, shipped models and their contracts,
    /// intrinsics presets.
    Doctor(doctor::DoctorArgs),
    /// Measure the networks' accuracy on a synthetic validation set.
    CheckModels(check_models::CheckModelsArgs),
    /// Write training shards (safetensors) for scripts/train.py from a synthetic data set.
    Crops(crops::CropsArgs),
    // Help text: the doc comment of `DetectArgs`.
    Detect(detect::DetectArgs),
    /// Evaluate pose and size results with the NOCS benchmark (3D IoU AP, pose AP; legacy,
    /// aabb or oriented IoU), as a table, JSON and plots.
    Eval(eval::EvalArgs),
    // Help text: the doc comment of `PredictArgs`.
    Predict(predict::PredictArgs),
    // Help text: the doc comment of `SynthArgs`.
    Synth(synth::SynthArgs),
}

/// `--score-threshold SCORE` (detect, predict, batch): a number in `[0, 1]`, checked as the
/// detector's settings check it, so a bad one is a usage error before anything runs.
fn parse_score_threshold(text: &str) -> Result<f32, String> {
    let t: f32 = text.trim().parse().map_err(|_| format!("{text:?} is not a number"))?;
    crate::pipeline::detector::check_score_threshold(t)
}

/// Parses the command line, runs the command and returns the exit code. Errors are printed to
/// stderr with their whole cause chain.
pub fn main() -> std::process::ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => {
            // clap prints help/version to stdout and usage errors to stderr itself.
            let code = if err.use_stderr() { ExitCode::Usage } else { ExitCode::Success };
            let _ = err.print();
            return code.into();
        }
    };
    match run(cli) {
        Ok(code) => code.into(),
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::Failure.into()
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Doctor(args) => doctor::run(args),
        Command::Batch(args) => batch::run(args),
        Command::CheckModels(args) => check_models::run(args),
        Command::Crops(args) => crops::run(args),
        Command::Detect(args) => detect::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Predict(args) => predict::run(args),
        Command::Synth(args) => synth::run(args),
    }
}
