//! `msos batch` under faults, through the binary: a full disk in the middle of a run (a small
//! tmpfs), `kill -9` at 20 random points, two runs into one folder at once, and an output folder
//! that is a file, read-only or removed under the run. Each ends in a clear error or a complete
//! run, never a corrupt record, and every resume gives `results.jsonl` byte-identical to a run
//! that was never disturbed.
//!
//! The tmpfs cases mount file systems, so they need root (the CI machine runs as root); without
//! it they fail with that reason rather than skip. Needs ONNX Runtime and the shipped models.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use msos::eval::record::parse_line;
use rand::{Rng, SeedableRng};

use crate::batch::{batch, batch_command, synth_set, text};

/// Per-frame outputs as JSON only (the records are what must survive; the other outputs are
/// written in the same all-or-nothing set).
const MODE: [&str; 4] = ["--detections", "gt", "--outputs", "json"];

/// A tmpfs mounted for the test, unmounted when dropped (also when the test fails).
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(at: &Path, options: &str) -> Self {
        std::fs::create_dir_all(at).unwrap();
        let status = Command::new("mount").args(["-t", "tmpfs", "-o", options, "tmpfs"]).arg(at).status().unwrap();
        assert!(status.success(), "mounting a tmpfs at {} failed: these tests need root (the CI machine runs as root)", at.display());
        Self(at.to_path_buf())
    }

    fn remount(&self, options: &str) {
        let status = Command::new("mount").args(["-o", &format!("remount,{options}")]).arg(&self.0).status().unwrap();
        assert!(status.success(), "remounting {} failed", self.0.display());
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        // Lazy: a process still holding a file there must not keep the mount alive.
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Every record file under `out/records` parses (temporaries aside); with `settled`, no temporary file is left
/// anywhere in `out` (a killed run may leave its temporaries: the next run removes them).
fn assert_no_corrupt_record(out: &Path, settled: bool) {
    fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, files);
            } else {
                files.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(out, &mut files);
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy();
        let temporary = name.contains(".tmp.");
        assert!(!settled || !temporary, "a temporary file was left: {}", path.display());
        // A killed run's temporary may be half-written: that is what it is for. Records proper
        // are only ever renamed into place whole.
        if !temporary && path.parent().and_then(Path::parent).is_some_and(|p| p.ends_with("records")) {
            let line = std::fs::read_to_string(path).unwrap();
            parse_line(line.trim(), path, 1).unwrap_or_else(|e| panic!("a corrupt record: {e}"));
        }
    }
}

/// Waits until `out/records` holds a record (the run is past loading and holds its locks).
fn wait_for_first_record(out: &Path, child: &mut Child) {
    let start = Instant::now();
    loop {
        let any = std::fs::read_dir(out.join("records")).into_iter().flatten().flatten().any(|scene| std::fs::read_dir(scene.path()).into_iter().flatten().next().is_some());
        if any {
            return;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before writing a record");
        assert!(start.elapsed() < Duration::from_secs(120), "no record after 120 s");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn spawn(root: &Path, out: &Path, extra: &[&str]) -> Child {
    batch_command(root, out, extra).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
}

fn finish(child: Child) -> Output {
    child.wait_with_output().unwrap()
}

/// An undisturbed run of `extra` into `out`: its `results.jsonl`, what every resume must give.
fn reference_results(root: &Path, out: &Path, extra: &[&str]) -> Vec<u8> {
    let run = batch(root, out, extra);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run));
    std::fs::read(out.join("results.jsonl")).unwrap()
}

/// `extra` with `--resume` into `out` completes, leaves no corrupt record or temporary, and
/// gives `expected` byte for byte; `what` names the case in failures.
fn assert_resume_gives(root: &Path, out: &Path, extra: &[&str], expected: &[u8], what: &str) {
    let resumed = batch(root, out, &[extra, &["--resume"]].concat());
    assert_eq!(resumed.status.code(), Some(0), "{what}: {}", text(&resumed));
    assert_no_corrupt_record(out, true);
    assert!(std::fs::read(out.join("results.jsonl")).unwrap() == expected, "{what}: results.jsonl after the resume differs");
}

fn folder_size(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| if e.path().is_dir() { folder_size(&e.path()) } else { e.metadata().map_or(0, |m| m.len()) })
        .sum()
}

#[test]
fn a_full_disk_stops_the_batch_cleanly_and_resume_finishes_it() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 2, 3, 32);
    let reference = dir.path().join("reference");
    let expected = reference_results(&root, &reference, &["--detections", "gt"]);
    // Room for about two of the six frames' outputs (each frame writes ~1/6 of the folder).
    let room = folder_size(&reference) / 3;
    let disk = Tmpfs::mount(&dir.path().join("small_disk"), &format!("size={}k", room / 1024 + 4));
    let out = disk.0.join("out");
    let full = batch(&root, &out, &["--detections", "gt"]);
    let err = String::from_utf8_lossy(&full.stderr).into_owned();
    assert_eq!(full.status.code(), Some(1), "{}", text(&full));
    assert!(err.contains("is full") && err.contains("--resume") && !err.contains("panicked"), "{err}");
    assert_no_corrupt_record(&out, true);
    // More room, then the same command with --resume finishes the run: the same bytes.
    disk.remount("size=256m");
    assert_resume_gives(&root, &out, &["--detections", "gt"], &expected, "after the full disk");
}

#[test]
fn kill_9_at_20_random_points_then_resume_gives_the_same_results() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 1, 4, 32);
    let reference = dir.path().join("reference");
    let start = Instant::now();
    let expected = reference_results(&root, &reference, &MODE);
    let whole_run = start.elapsed();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    for point in 0..20 {
        let out = dir.path().join(format!("killed{point}"));
        let delay = whole_run.mul_f64(rng.random_range(0.0..1.0));
        let mut child = spawn(&root, &out, &MODE);
        std::thread::sleep(delay);
        child.kill().unwrap(); // SIGKILL
        let _ = child.wait();
        assert_no_corrupt_record(&out, false);
        assert_resume_gives(&root, &out, &MODE, &expected, &format!("point {point} ({delay:?})"));
    }
}

#[test]
fn runs_into_one_folder_at_once_are_refused_or_compose() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 3, 4, 32);
    let out = dir.path().join("out");
    // A whole-split run holds the folder: a second one is refused, and so is a shard.
    let mut first = spawn(&root, &out, &MODE);
    wait_for_first_record(&out, &mut first);
    for extra in [&MODE[..], &[&MODE[..], &["--shard", "0/2"]].concat()] {
        let second = batch(&root, &out, extra);
        assert_eq!(second.status.code(), Some(1), "{}", text(&second));
        assert!(text(&second).contains("another msos batch is writing into"), "{}", text(&second));
    }
    let first = finish(first);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    let expected = std::fs::read(out.join("results.jsonl")).unwrap();

    // Two shards side by side compose to the same results; one shard twice at once is refused.
    let sharded = dir.path().join("sharded");
    let mut shard0 = spawn(&root, &sharded, &[&MODE[..], &["--shard", "0/2"]].concat());
    wait_for_first_record(&sharded, &mut shard0);
    let twice = batch(&root, &sharded, &[&MODE[..], &["--shard", "0/2"]].concat());
    assert_eq!(twice.status.code(), Some(1), "{}", text(&twice));
    assert!(text(&twice).contains(".msos-batch-shard0of2.lock"), "{}", text(&twice));
    let shard1 = spawn(&root, &sharded, &[&MODE[..], &["--shard", "1/2"]].concat());
    let (shard0, shard1) = (finish(shard0), finish(shard1));
    assert_eq!((shard0.status.code(), shard1.status.code()), (Some(0), Some(0)), "{}\n{}", text(&shard0), text(&shard1));
    assert_eq!(std::fs::read(sharded.join("results.jsonl")).unwrap(), expected, "the last shard to finish writes every record");
}

#[test]
fn output_folders_that_are_files_read_only_or_removed_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let root = synth_set(dir.path(), 2, 4, 32);
    // A file where the folder should be.
    let file = dir.path().join("a_file");
    std::fs::write(&file, "keep me").unwrap();
    let run = batch(&root, &file, &MODE);
    assert_eq!(run.status.code(), Some(1), "{}", text(&run));
    assert!(text(&run).contains("a_file"), "{}", text(&run));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    // A read-only file system (root ignores permission bits, not a read-only mount).
    let read_only = Tmpfs::mount(&dir.path().join("ro"), "ro,size=1m");
    let run = batch(&root, &read_only.0.join("out"), &MODE);
    assert_eq!(run.status.code(), Some(1), "{}", text(&run));
    assert!(text(&run).contains("ro/out") && text(&run).contains("Read-only file system"), "{}", text(&run));
    drop(read_only);
    // The folder removed while the run writes into it.
    let out = dir.path().join("removed");
    let mut child = spawn(&root, &out, &MODE);
    wait_for_first_record(&out, &mut child);
    // The run keeps writing while the folder goes: retry until it is gone once.
    while let Err(err) = std::fs::remove_dir_all(&out) {
        assert_eq!(err.kind(), std::io::ErrorKind::DirectoryNotEmpty, "{err}");
    }
    let run = finish(child);
    assert_eq!(run.status.code(), Some(1), "{}", text(&run));
    assert!(text(&run).contains("was removed or changed during the run"), "{}", text(&run));
    assert!(!text(&run).contains("panicked"), "{}", text(&run));
}
