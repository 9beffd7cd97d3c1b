//! The output folder of a batch run: its locks (who may write into it at once), its settings
//! file (`batch.json`: a later run must match it), the temporaries killed runs left, and the
//! check that it was not removed under the run. [`super::run`] calls these around the frames.

use std::path::Path;

use super::config::{context, Manifest};
use crate::io::atomic::write_atomic;
use crate::pipeline::PipelineError;

/// How [`lock_file`] locks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum LockKind {
    /// Shared with other shared holders; fails at once if an exclusive one holds it.
    SharedNow,
    /// Exclusive; fails at once if anyone holds it.
    ExclusiveNow,
    /// Exclusive; waits for the holders to let go.
    ExclusiveWait,
}

/// Opens (creating) and locks `path` (an advisory `flock`, released when the file is dropped or
/// the process dies, so a killed run leaves no stale lock).
pub(super) fn lock_file(path: &Path, kind: LockKind) -> Result<std::fs::File, PipelineError> {
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map_err(context(format!("the output folder is not writable: cannot create {}", path.display())))?;
    let locked = match kind {
        LockKind::SharedNow => file.try_lock_shared(),
        LockKind::ExclusiveNow => file.try_lock(),
        LockKind::ExclusiveWait => file.lock().map_err(std::fs::TryLockError::Error),
    };
    match locked {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(PipelineError::Batch(format!(
            "another msos batch is writing into {} (it holds {}); wait for it to finish, or choose another --out",
            path.parent().unwrap_or(path).display(),
            path.file_name().unwrap_or_default().to_string_lossy()
        ))),
        Err(std::fs::TryLockError::Error(err)) => Err(context(format!("cannot lock {}", path.display()))(err)),
    }
}

/// Locks the output folder for this run: a whole-split run takes `.msos-batch.lock`
/// exclusively; a shard shares it with the other shards and takes its own
/// `.msos-batch-shard<i>of<n>.lock` exclusively. So shards run side by side, each once, and a
/// whole-split run runs alone. The returned files hold the locks until dropped.
pub(super) fn lock_out_dir(out: &Path, shard: Option<(usize, usize)>) -> Result<Vec<std::fs::File>, PipelineError> {
    let folder = out.join(".msos-batch.lock");
    Ok(match shard {
        None => vec![lock_file(&folder, LockKind::ExclusiveNow)?],
        Some((i, n)) => vec![lock_file(&folder, LockKind::SharedNow)?, lock_file(&out.join(format!(".msos-batch-shard{i}of{n}.lock")), LockKind::ExclusiveNow)?],
    })
}

/// Removes the temporaries ([`crate::io::atomic::temporary_owner`]) that killed runs left in
/// the output folder (`frames/<scene>/`, `records/<scene>/`, `plots/` and the folder itself). A whole-split
/// run holds the folder alone and removes them all; a shard removes only those of processes that
/// are gone (told by `/proc/<pid>`; where there is no `/proc`, none), since other shards may be
/// writing theirs. Best effort: a temporary that cannot be removed is harmless.
pub(super) fn remove_stale_temporaries(out: &Path, alone: bool) {
    let proc_fs = Path::new("/proc/self").exists();
    let stale = |pid: u32| alone || (proc_fs && !Path::new("/proc").join(pid.to_string()).exists());
    // The folder itself (results.jsonl, summaries, index.html), the index's plots, and every
    // scene folder of frames/ and records/.
    let mut folders = vec![out.to_path_buf(), out.join(super::index::PLOTS_DIR)];
    for sub in ["frames", "records"] {
        folders.extend(std::fs::read_dir(out.join(sub)).into_iter().flatten().flatten().map(|e| e.path()).filter(|p| p.is_dir()));
    }
    for folder in folders {
        for entry in std::fs::read_dir(&folder).into_iter().flatten().flatten() {
            let name = entry.file_name();
            if crate::io::atomic::temporary_owner(&name.to_string_lossy()).is_some_and(stale) {
                // Best effort (see above): the error would change nothing.
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// After the frames ran: the folder still holds this run's `batch.json` (it was not removed or
/// replaced under the run, whose records would then be scattered or mixed).
pub(super) fn check_out_dir_unchanged(out: &Path, manifest: &Manifest) -> Result<(), PipelineError> {
    let path = out.join("batch.json");
    if read_manifest(&path).is_ok_and(|m| m == *manifest) {
        Ok(())
    } else {
        Err(PipelineError::Batch(format!(
            "the output folder {} was removed or changed during the run ({} is gone or different); its records cannot be trusted: \
             run again into a fresh --out",
            out.display(),
            path.display()
        )))
    }
}

/// DIR/batch.json, read and parsed; errors name the file.
fn read_manifest(path: &Path) -> Result<Manifest, PipelineError> {
    let text = std::fs::read_to_string(path).map_err(context(format!("cannot read {}", path.display())))?;
    serde_json::from_str(&text).map_err(context(format!("{} is not the settings file of a batch run; choose another --out", path.display())))
}

/// Checks DIR is writable, and writes or checks batch.json.
pub(super) fn prepare_out_dir(out: &Path, manifest: &Manifest) -> Result<(), PipelineError> {
    let path = out.join("batch.json");
    let encode = |m: &Manifest| serde_json::to_value(m).map_err(|err| PipelineError::Batch(format!("cannot encode the settings: {err}")));
    if path.is_file() {
        let existing = read_manifest(&path)?;
        if existing != *manifest {
            let ours = encode(manifest)?;
            let theirs = encode(&existing)?;
            // Every key either side has (a setting left out when off is in one of them only).
            let keys: std::collections::BTreeSet<&String> = [&ours, &theirs].into_iter().filter_map(|v| v.as_object()).flat_map(|o| o.keys()).collect();
            let shown = |v: Option<&serde_json::Value>| v.map_or("missing".to_owned(), |v| v.to_string());
            let differ: Vec<String> = keys
                .into_iter()
                .filter(|k| ours.get(k.as_str()) != theirs.get(k.as_str()))
                .map(|k| format!("{k}: {} here, {} there", shown(ours.get(k.as_str())), shown(theirs.get(k.as_str()))))
                .collect();
            return Err(PipelineError::Batch(format!(
                "{} holds a batch run with other settings ({}); its records would mix with this run's. Choose another --out",
                out.display(),
                differ.join("; ")
            )));
        }
    } else {
        let json = serde_json::to_string_pretty(manifest).map_err(|err| PipelineError::Batch(format!("cannot encode the settings: {err}")))? + "\n";
        write_atomic(&path, json.as_bytes()).map_err(context(format!("the output folder {} is not writable", out.display())))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A killed run can leave a temporary wherever it writes: beside the records, the frames'
    /// outputs, the folder's own files and the index's plots. A run alone removes them all and
    /// nothing else.
    #[test]
    fn stale_temporaries_go_from_every_folder_a_run_writes() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path();
        let places = ["records/00000", "frames/00000", ".", "plots"];
        for place in places {
            std::fs::create_dir_all(out.join(place)).unwrap();
            std::fs::write(out.join(place).join(".a.json.tmp.4242"), b"half").unwrap();
            std::fs::write(out.join(place).join("keep.json"), b"{}").unwrap();
        }
        remove_stale_temporaries(out, true);
        for place in places {
            assert!(!out.join(place).join(".a.json.tmp.4242").exists(), "{place}: the temporary is left");
            assert!(out.join(place).join("keep.json").exists(), "{place}: a file that is not a temporary went");
        }
    }
}
