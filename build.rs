//! Records the git commit the binary was built from (`MSOS_GIT_COMMIT`, "unknown" outside a git
//! checkout), so `msos synth` can write which generator made a data set into `synth.json`.

use std::path::Path;
use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_owned());
    println!("cargo:rustc-env=MSOS_GIT_COMMIT={commit}");
    // Re-run when HEAD moves; only watch files that exist (a missing one re-runs every build).
    let head = Path::new(".git/HEAD");
    if head.is_file() {
        println!("cargo:rerun-if-changed=.git/HEAD");
        if let Ok(text) = std::fs::read_to_string(head)
            && let Some(reference) = text.strip_prefix("ref: ")
        {
            let path = Path::new(".git").join(reference.trim());
            if path.is_file() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
        if Path::new(".git/packed-refs").is_file() {
            println!("cargo:rerun-if-changed=.git/packed-refs");
        }
    } else {
        println!("cargo:rerun-if-changed=build.rs");
    }
}
