//! `msos synth`: a synthetic data set in the NOCS layout, with exact ground truth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use crate::io::intrinsics::resolve_intrinsics;
use crate::synth::generate::{SynthConfig, generate};

/// Generate a synthetic data set of tabletop scenes in the NOCS (CAMERA25) layout
///
/// Each scene holds 2–6 procedural objects of the six categories (bottle, bowl, camera, can,
/// laptop, mug), sometimes distractors, on a textured table; each frame views it from a random
/// camera (20–70° elevation, 0.4–1.5 m). Writes, under OUT:
///
///   <split>/<scene:05>/<frame:04>_{color,coord,depth,mask}.png and _meta.txt
///   gts/<split>/<scene>_<frame>.json     poses (RT, scales, handle visibility, 2D boxes)
///   obj_models/<split>/<model>.obj       the meshes, in the NOCS object frame
///   intrinsics.json                      the camera used (read back by the data-set reader)
///   synth.json                           per split: the seed, scene and frame counts that made it
///
/// Depth is uint16 millimetres; masks hold instance ids (255 = background); coord holds NOCS
/// colours with B = (1 − z)·255. The same seed gives the same bytes, whatever the thread count.
///
/// Example:
///   msos synth --out data/synth --scenes 100 --frames-per-scene 10 --seed 1
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct SynthArgs {
    /// Output folder (created; existing frames with the same names are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of scenes.
    #[arg(long, default_value_t = 10)]
    pub scenes: u32,
    /// Views rendered per scene.
    #[arg(long, default_value_t = 10)]
    pub frames_per_scene: u32,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Split folder name.
    #[arg(long, default_value = "val")]
    pub split: String,
    /// Camera: a preset (`camera` = CAMERA25, `real` = REAL275, both 640x480) or a K.json path
    /// (which must give width and height).
    #[arg(long, default_value = "camera", value_name = "camera|real|K.json")]
    pub intrinsics: String,
}

pub fn run(args: SynthArgs) -> anyhow::Result<super::ExitCode> {
    let intrinsics = resolve_intrinsics(&args.intrinsics).context("cannot resolve --intrinsics")?;
    if intrinsics.size().is_none() {
        anyhow::bail!("--intrinsics {} gives no image size: add \"width\" and \"height\" to it", args.intrinsics);
    }
    let config = SynthConfig::new(args.scenes, args.frames_per_scene, args.seed, &args.split, intrinsics);
    let total = u64::from(args.scenes) * u64::from(args.frames_per_scene);
    let progress = super::progress::progress_bar(total, "frames");
    let start = Instant::now();
    let result = generate(&config, &args.out, &|| progress.inc(1))
        .with_context(|| format!("synthetic data set into {}", args.out.display()))?;
    progress.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "wrote {} frames ({} GT instances, {} meshes) to {} in {:.1} s ({:.1} frames/s)",
        result.frames,
        result.instances,
        result.models,
        args.out.display(),
        seconds,
        result.frames as f64 / seconds.max(1e-9)
    );
    Ok(super::ExitCode::Success)
}
