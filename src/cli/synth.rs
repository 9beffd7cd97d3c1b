//! `msos synth`: a synthetic data set in the NOCS layout, with exact ground truth.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;

use crate::io::intrinsics::resolve_intrinsics;
use crate::synth::generate::{SynthConfig, SynthStyle, generate};
use crate::synth::photos::{PhotoBank, PhotoBankConfig};

/// Generate a synthetic data set of tabletop scenes in the NOCS (CAMERA25) layout
///
/// Style v2 (the default): each scene holds 1–6 objects of the six categories (bottle, bowl,
/// camera, can, laptop, mug) drawn from several shape families each (espresso cups on saucers,
/// travel mugs, wine and PET bottles, soda and tall cans, DSLRs, instant cameras, laptops open
/// 40–150°, …) at real sizes, and 0–6 clutter objects that are none of them (plates, spoons,
/// books, phones, keyboards, fruit, glasses, cables, plants, …), packed so they occlude each
/// other; 1–3 lights of 2700–6500 K with soft or hard shadows, ambient light from the backdrop,
/// glossy, metallic, plastic and glass finishes; views from 10–80° elevation that come close
/// enough to cut objects at the border; then a camera model: exposure, white balance,
/// vignetting, defocus, motion blur, Poisson–Gaussian noise, JPEG. With --photos, real
/// photographs become the backdrop, the table top, bottle and can labels, mug prints and laptop
/// and phone screens. Style v1 is the first procedural look, kept byte-for-byte.
///
/// Writes, under OUT:
///
///   <split>/<scene:05>/<frame:04>_{color,coord,depth,mask}.png and _meta.txt
///   <split>/<scene:05>/<frame:04>_intrinsics.json   the frame's camera (with --focal-px only)
///   gts/<split>/<scene>_<frame>.json     poses (RT, scales, handle visibility, 2D boxes)
///   obj_models/<split>/<model>.obj       the meshes, in the NOCS object frame
///   intrinsics.json                      the camera used (read back by the data-set reader)
///   synth.json                           per split: seed, counts, style, options, photo bank
///
/// Depth is uint16 millimetres; masks hold instance ids (255 = background); coord holds NOCS
/// colours with B = (1 − z)·255. Every colour effect leaves coord, depth and mask exact. The
/// same seed (and photo folder) gives the same bytes, whatever the thread count.
///
/// Examples:
///   msos synth --out data/synth --scenes 100 --frames-per-scene 10 --seed 1
///   msos synth --out data/synth --photos work/photos --focal-px 400:1600 --split train
///   msos synth --out data/val --intrinsics real --seed 1001 --photos work/photos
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
    /// Generator: v2 (photographic look, shape families, clutter, sensor model) or v1 (the
    /// first procedural look, unchanged bytes for its seeds).
    #[arg(long, value_enum, default_value_t = StyleArg::V2)]
    pub style: StyleArg,
    /// A folder of JPEG/PNG photographs (searched recursively) to cut backdrops, table tops,
    /// labels, prints and screens from (v2). `scripts/photo_bank/build.sh` makes the default
    /// bank from Debian and PyPI packages. Without it, v2 uses procedural textures.
    #[arg(long, value_name = "DIR")]
    pub photos: Option<PathBuf>,
    /// Draw each frame's focal length (pixels, fx = fy, log-uniform) in MIN:MAX, e.g. 400:1600
    /// for phones, webcams and RGB-D sensors at 640x480 (v2). Each frame then gets its own
    /// `_intrinsics.json`, which the data-set reader prefers over `intrinsics.json`.
    #[arg(long, value_name = "MIN:MAX", value_parser = parse_focal_range)]
    pub focal_px: Option<(f64, f64)>,
}

/// `--style`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StyleArg {
    V1,
    V2,
}

impl From<StyleArg> for SynthStyle {
    fn from(style: StyleArg) -> Self {
        match style {
            StyleArg::V1 => SynthStyle::V1,
            StyleArg::V2 => SynthStyle::V2,
        }
    }
}

fn parse_focal_range(text: &str) -> Result<(f64, f64), String> {
    let (a, b) = text.split_once(':').ok_or_else(|| format!("{text:?} is not MIN:MAX (e.g. 400:1600)"))?;
    let parse = |v: &str| v.trim().parse::<f64>().map_err(|_| format!("{v:?} is not a number of pixels"));
    let (lo, hi) = (parse(a)?, parse(b)?);
    if !(lo.is_finite() && hi.is_finite() && 10.0 <= lo && lo <= hi) {
        return Err(format!("{text}: need 10 <= MIN <= MAX"));
    }
    Ok((lo, hi))
}

pub fn run(args: SynthArgs) -> anyhow::Result<super::ExitCode> {
    let intrinsics = resolve_intrinsics(&args.intrinsics).context("cannot resolve --intrinsics")?;
    if intrinsics.size().is_none() {
        anyhow::bail!("--intrinsics {} gives no image size: add \"width\" and \"height\" to it", args.intrinsics);
    }
    let style = SynthStyle::from(args.style);
    if style == SynthStyle::V1 && (args.photos.is_some() || args.focal_px.is_some()) {
        anyhow::bail!("--photos and --focal-px are options of --style v2");
    }
    let photos = match &args.photos {
        Some(dir) => {
            let start = Instant::now();
            let bank = PhotoBank::load(dir, &PhotoBankConfig::default())
                .with_context(|| format!("cannot load the photo bank --photos {}", dir.display()))?;
            eprintln!("loaded {} photos from {} in {:.1} s", bank.len(), dir.display(), start.elapsed().as_secs_f64());
            Some(Arc::new(bank))
        }
        None => None,
    };
    let config = SynthConfig {
        style,
        photos,
        focal_px: args.focal_px,
        ..SynthConfig::new(args.scenes, args.frames_per_scene, args.seed, &args.split, intrinsics)
    };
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
