//! Atomic file writes: write to a temporary sibling, then rename over the target.
//!
//! A crash or an error never leaves a half-written output: either the old file (or none) or the
//! complete new one is there.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically (temporary file in the same folder, fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_sibling(path);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        // Best effort: the temporary file is ours, and the original error is the one to report.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes several files as one output: every file goes to a temporary sibling first (written
/// and fsynced), and only when all of them are written are they renamed over their targets. An
/// error while writing leaves no new file behind (the temporaries are removed); should a rename
/// fail after that (rare: the temporaries are already complete), the files renamed so far by this
/// call are removed too, so a caller never sees part of a new output set. The error names the
/// file that failed.
pub fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> Result<(), super::IoError> {
    let temps: Vec<PathBuf> = files.iter().map(|(path, _)| temp_sibling(path)).collect();
    let remove_all = |paths: &[PathBuf]| {
        for p in paths {
            // Best effort: these files are ours, and the error to report is the first one.
            let _ = std::fs::remove_file(p);
        }
    };
    for (k, ((path, bytes), tmp)) in files.iter().zip(&temps).enumerate() {
        let written = (|| {
            let mut file = std::fs::File::create(tmp)?;
            file.write_all(bytes)?;
            file.sync_all()
        })();
        if let Err(source) = written {
            remove_all(&temps[..=k]);
            return Err(super::IoError::Write { path: path.clone(), source });
        }
    }
    for (k, ((path, _), tmp)) in files.iter().zip(&temps).enumerate() {
        if let Err(source) = std::fs::rename(tmp, path) {
            remove_all(&temps[k..]);
            let renamed: Vec<PathBuf> = files[..k].iter().map(|(p, _)| p.clone()).collect();
            remove_all(&renamed);
            return Err(super::IoError::Write { path: path.clone(), source });
        }
    }
    Ok(())
}

fn temp_sibling(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp.{}", std::process::id()))
}

/// The process id of the writer that owns a temporary file of this module, by its file name
/// (`.<target>.tmp.<pid>`); `None` for any other name. A process killed between writing and
/// renaming leaves its temporary behind (the target is untouched); a later run can remove it.
pub fn temporary_owner(file_name: &str) -> Option<u32> {
    let (stem, pid) = file_name.rsplit_once(".tmp.")?;
    if !stem.starts_with('.') || stem.len() < 2 {
        return None;
    }
    pid.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporaries_are_told_by_name_with_their_owner() {
        let tmp = temp_sibling(Path::new("dir/0001.json"));
        let name = tmp.file_name().unwrap().to_str().unwrap();
        assert_eq!(temporary_owner(name), Some(std::process::id()));
        for other in ["0001.json", ".0001.json", ".tmp.12", "a.tmp.12", ".x.tmp.twelve"] {
            assert_eq!(temporary_owner(other), None, "{other}");
        }
    }

    #[test]
    fn writes_whole_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.json");
        write_atomic(&target, b"first").unwrap();
        write_atomic(&target, b"second").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"second");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "temporary left behind: {names:?}");
    }

    #[test]
    fn all_or_nothing_for_a_set_of_files() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.json"), dir.path().join("b.png"));
        write_all_atomic(&[(a.clone(), b"A".to_vec()), (b.clone(), b"B".to_vec())]).unwrap();
        assert_eq!((std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap()), (b"A".to_vec(), b"B".to_vec()));
        // The second file cannot be written: nothing new appears, no temporary is left.
        let c = dir.path().join("c.json");
        let bad = dir.path().join("missing_dir").join("d.png");
        let err = write_all_atomic(&[(c.clone(), b"C".to_vec()), (bad.clone(), b"D".to_vec())]).unwrap_err();
        assert!(err.to_string().contains("d.png"), "{err}");
        assert!(!c.exists());
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }

    #[test]
    fn failed_write_leaves_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no_such_dir").join("out.json");
        assert!(write_atomic(&missing, b"x").is_err());
        assert!(!missing.exists());
    }
}
