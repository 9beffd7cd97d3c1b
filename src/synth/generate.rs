//! A whole synthetic data set: scenes and frames drawn from per-(seed, scene, frame) RNGs,
//! rendered in parallel and written in the NOCS layout (what `msos synth` runs).
//!
//! Frame `f` of scene `s` depends only on `(seed, s, f)`: its scene is redrawn from the scene
//! RNG (cheap next to rendering), so frames can be made in any order, on any thread, and the same
//! seed gives the same bytes.

use std::path::Path;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::SynthError;
use super::photos::PhotoBank;
use super::render::{RenderConfig, RenderedFrame, render_frame};
use super::render_v2::render_frame_v2;
use super::scene::{Scene, SceneConfig, ViewConfig, sample_scene, sample_view};
use super::scene_v2::{SceneConfigV2, ViewConfigV2, sample_intrinsics, sample_scene_v2, sample_view_v2};
use super::sensor::SensorConfig;
use crate::dataset::gt::{GtFile, GtRecord, rows_from_matrix};
use crate::dataset::layout::FrameId;
use crate::dataset::meta::MetaLine;
use crate::dataset::writer::{FrameFiles, write_obj_model, write_synth_frame};
use crate::geometry::Intrinsics;
use crate::io::atomic::write_atomic;
use crate::io::intrinsics::write_intrinsics_json;

/// Synset written in the meta lines of distractors (no ShapeNet category).
pub const DISTRACTOR_SYNSET: &str = "00000000";

/// Which generator makes the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SynthStyle {
    /// The first procedural look: one light, procedural textures, the v1 shapes. Kept
    /// byte-for-byte: a seed gives the files it always gave.
    V1,
    /// Photographs as backdrops, tables, labels, prints and screens; shape families and clutter;
    /// several lights and finishes; the camera and sensor model.
    #[default]
    V2,
}

impl SynthStyle {
    pub fn name(self) -> &'static str {
        match self {
            Self::V1 => "v1",
            Self::V2 => "v2",
        }
    }
}

/// Everything that decides a synthetic data set.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    pub scenes: u32,
    pub frames_per_scene: u32,
    pub seed: u64,
    /// Split folder name (`val` by default in the CLI).
    pub split: String,
    /// Must carry the image size. The data set's nominal camera (`intrinsics.json`); v2 frames
    /// with [`SynthConfig::focal_px`] have their own, written beside them.
    pub intrinsics: Intrinsics,
    pub style: SynthStyle,
    /// v1 scenes and views.
    pub scene: SceneConfig,
    pub view: ViewConfig,
    /// Both styles: dither, shadow map, creases. `noise_sigma` is v1's only (v2: `sensor`).
    pub render: RenderConfig,
    /// v2 scenes (shapes, clutter, look), views and sensor.
    pub scene_v2: SceneConfigV2,
    pub view_v2: ViewConfigV2,
    pub sensor: SensorConfig,
    /// v2: draw each frame's focal length (pixels, fx = fy) log-uniformly in this range and write
    /// the frame's `<frame>_intrinsics.json`. `None`: every frame has `intrinsics`.
    pub focal_px: Option<(f64, f64)>,
    /// v2: the photographs textures are cut from (`None`: procedural textures only).
    pub photos: Option<Arc<PhotoBank>>,
}

/// What [`generate`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SynthResult {
    pub frames: usize,
    /// GT instances over all frames (visible category objects).
    pub instances: usize,
    /// OBJ models written (one per scene object).
    pub models: usize,
}

/// SplitMix64 finaliser: decorrelates nearby seeds before they key ChaCha.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn derived_rng(seed: u64, parts: &[u64]) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    let mut h = mix64(seed);
    for (k, chunk) in key.chunks_exact_mut(8).enumerate() {
        for &p in parts {
            h = mix64(h ^ p.wrapping_add(k as u64));
        }
        chunk.copy_from_slice(&h.to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// The RNG that draws scene `scene` of a data set with seed `seed`.
pub fn scene_rng(seed: u64, scene: u32) -> ChaCha8Rng {
    derived_rng(seed, &[1, u64::from(scene)])
}

/// The RNG that draws the view and noise of frame `frame` of scene `scene`.
pub fn frame_rng(seed: u64, scene: u32, frame: u32) -> ChaCha8Rng {
    derived_rng(seed, &[2, u64::from(scene), u64::from(frame)])
}

impl SynthConfig {
    /// Defaults for everything but the counts, seed, split and camera.
    pub fn new(scenes: u32, frames_per_scene: u32, seed: u64, split: &str, intrinsics: Intrinsics) -> Self {
        Self {
            scenes,
            frames_per_scene,
            seed,
            split: split.to_string(),
            intrinsics,
            style: SynthStyle::default(),
            scene: SceneConfig::default(),
            view: ViewConfig::default(),
            render: RenderConfig::default(),
            scene_v2: SceneConfigV2::default(),
            view_v2: ViewConfigV2::default(),
            sensor: SensorConfig::default(),
            focal_px: None,
            photos: None,
        }
    }

    /// The same configuration in another style.
    pub fn with_style(self, style: SynthStyle) -> Self {
        Self { style, ..self }
    }

    fn validate(&self) -> Result<(), SynthError> {
        if self.scenes == 0 || self.frames_per_scene == 0 {
            return Err(SynthError::InvalidConfig("need at least one scene and one frame per scene".into()));
        }
        if self.scenes > 100_000 || self.frames_per_scene > 10_000 {
            return Err(SynthError::InvalidConfig("scene ids have 5 digits and frame ids 4".into()));
        }
        let split_ok =
            !self.split.is_empty() && self.split.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !split_ok {
            return Err(SynthError::InvalidConfig(format!(
                "split name {:?} must be letters, digits, _ or -",
                self.split
            )));
        }
        if self.intrinsics.size().is_none() {
            return Err(SynthError::InvalidConfig("intrinsics need an image size (width and height)".into()));
        }
        if self.style == SynthStyle::V1 && (self.photos.is_some() || self.focal_px.is_some()) {
            return Err(SynthError::InvalidConfig("photos and focal-length ranges are v2 options (--style v2)".into()));
        }
        if let Some((lo, hi)) = self.focal_px
            && !(lo.is_finite() && hi.is_finite() && 10.0 <= lo && lo <= hi && hi <= 100_000.0)
        {
            return Err(SynthError::InvalidConfig(format!("focal length range {lo}..{hi} px (need 10 ≤ min ≤ max)")));
        }
        self.sensor.validate()
    }
}

/// Scene `scene` of the data set.
pub fn make_scene(config: &SynthConfig, scene: u32) -> Result<Scene, SynthError> {
    let mut rng = scene_rng(config.seed, scene);
    let prefix = format!("{}_{scene:05}", config.split);
    match config.style {
        SynthStyle::V1 => sample_scene(&config.scene, &prefix, &mut rng),
        SynthStyle::V2 => sample_scene_v2(&config.scene_v2, config.photos.as_deref(), &prefix, &mut rng),
    }
}

/// Frame `frame` of an already drawn scene `scene`.
pub fn make_frame(
    config: &SynthConfig,
    scene: &Scene,
    scene_index: u32,
    frame: u32,
) -> Result<RenderedFrame, SynthError> {
    let mut rng = frame_rng(config.seed, scene_index, frame);
    match config.style {
        SynthStyle::V1 => {
            let camera_from_world = sample_view(scene, &config.intrinsics, &config.view, &mut rng)?;
            render_frame(scene, &camera_from_world, &config.intrinsics, &config.render, &mut rng)
        }
        SynthStyle::V2 => {
            let intrinsics = sample_intrinsics(&config.intrinsics, config.focal_px, &mut rng)?;
            let camera_from_world = sample_view_v2(scene, &intrinsics, &config.view_v2, &mut rng)?;
            let (frame, _sensor) = render_frame_v2(scene, &camera_from_world, &intrinsics, &config.render, &config.sensor, &mut rng)?;
            Ok(frame)
        }
    }
}

/// The meta lines (every object) and GT file (visible category objects) of a rendered frame.
pub fn frame_records(id: &FrameId, frame: &RenderedFrame) -> (Vec<MetaLine>, GtFile) {
    let meta = frame
        .instances
        .iter()
        .map(|i| MetaLine {
            instance_id: i.instance_id,
            class_id: i.category.map_or(0, |c| c.class_id()),
            synset: Some(i.category.map_or(DISTRACTOR_SYNSET, |c| c.synset()).to_string()),
            model: i.model.clone(),
        })
        .collect();
    let instances = frame
        .instances
        .iter()
        .filter_map(|i| {
            let (category, bbox) = (i.category?, i.bbox?);
            Some(GtRecord {
                instance_id: i.instance_id,
                class_id: category.class_id(),
                model: i.model.clone(),
                rt: rows_from_matrix(&i.camera_from_object.to_homogeneous()),
                scales: [i.extents.x, i.extents.y, i.extents.z],
                handle_visibility: u8::from(i.handle_visible),
                bbox,
                pixels: i.pixel_count,
            })
        })
        .collect();
    (meta, GtFile { scene: id.scene.clone(), frame: id.frame.clone(), instances })
}

/// Renders and writes frame `frame` of scene `scene` (and, for frame 0, the scene's meshes).
/// Returns the number of GT instances and models written.
fn write_one(config: &SynthConfig, out: &Path, scene_index: u32, frame: u32) -> Result<(usize, usize), SynthError> {
    let scene = make_scene(config, scene_index)?;
    let rendered = make_frame(config, &scene, scene_index, frame)?;
    let id = FrameId::synth(scene_index, frame);
    let (meta, gt) = frame_records(&id, &rendered);
    let files = FrameFiles {
        color: &rendered.color,
        coord: &rendered.coord,
        depth_mm: &rendered.depth_mm,
        mask: &rendered.mask,
        meta: &meta,
        gt: &gt,
        intrinsics: (rendered.intrinsics != config.intrinsics).then_some(&rendered.intrinsics),
    };
    write_synth_frame(out, &config.split, &id, &files)?;
    let mut models = 0;
    if frame == 0 {
        for object in &scene.objects {
            write_obj_model(out, &config.split, &object.model, &object.shape.mesh)?;
            models += 1;
        }
    }
    Ok((gt.instances.len(), models))
}

/// Generates the data set into `out` (created if needed): `out/intrinsics.json`, the frames,
/// GT files and OBJ models. Frames render in parallel on rayon's pool; `on_frame` is called
/// after each frame is written (from any thread). Stops at the first error.
pub fn generate(config: &SynthConfig, out: &Path, on_frame: &(dyn Fn() + Sync)) -> Result<SynthResult, SynthError> {
    config.validate()?;
    std::fs::create_dir_all(out).map_err(|source| SynthError::CreateDir { path: out.to_path_buf(), source })?;
    let k_path = out.join("intrinsics.json");
    write_atomic(&k_path, write_intrinsics_json(&config.intrinsics).as_bytes())
        .map_err(|source| SynthError::Io(crate::io::IoError::Write { path: k_path.clone(), source }))?;
    let jobs: Vec<(u32, u32)> =
        (0..config.scenes).flat_map(|s| (0..config.frames_per_scene).map(move |f| (s, f))).collect();
    let counts = jobs
        .par_iter()
        .map(|&(s, f)| {
            let result = write_one(config, out, s, f);
            on_frame();
            result
        })
        .collect::<Result<Vec<_>, _>>()?;
    write_provenance(config, out)?;
    Ok(SynthResult {
        frames: counts.len(),
        instances: counts.iter().map(|c| c.0).sum(),
        models: counts.iter().map(|c| c.1).sum(),
    })
}

/// Records in `OUT/synth.json` what made each split (`{"splits": {"<split>": {"seed", "scenes",
/// "frames_per_scene", "msos_version"}}}`), so training shards and models can name their
/// data's seed (`msos crops` copies it into `meta.json`). Other splits' entries are kept; an
/// unreadable existing file is an error rather than silently replaced.
fn write_provenance(config: &SynthConfig, out: &Path) -> Result<(), SynthError> {
    let path = out.join(PROVENANCE_FILE);
    let invalid = |message: String| SynthError::Io(crate::io::IoError::Invalid { path: path.clone(), message });
    let mut record = match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str::<serde_json::Value>(&text).map_err(|err| invalid(format!("not JSON ({err}); remove it")))?,
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => serde_json::json!({ "splits": {} }),
        Err(source) => return Err(SynthError::Io(crate::io::IoError::Read { path: path.clone(), source })),
    };
    let splits = record
        .get_mut("splits")
        .and_then(serde_json::Value::as_object_mut)
        .ok_or_else(|| invalid("has no \"splits\" object; remove it".to_owned()))?;
    splits.insert(config.split.clone(), provenance_record(config));
    let text = serde_json::to_string_pretty(&record).map_err(|err| invalid(err.to_string()))?;
    write_atomic(&path, text.as_bytes()).map_err(|source| SynthError::Io(crate::io::IoError::Write { path: path.clone(), source }))
}

/// What `synth.json` records of one split: the seed and counts, the generator (crate version
/// and, where the binary was built from a git checkout, its commit), the style, and for v2 every
/// option that shapes the data (the photo bank by folder, count and fingerprint).
pub fn provenance_record(config: &SynthConfig) -> serde_json::Value {
    let mut record = serde_json::json!({
        "seed": config.seed,
        "scenes": config.scenes,
        "frames_per_scene": config.frames_per_scene,
        "msos_version": env!("CARGO_PKG_VERSION"),
        "generator_commit": option_env!("MSOS_GIT_COMMIT").unwrap_or("unknown"),
        "style": config.style.name(),
        "intrinsics": config.intrinsics,
    });
    if config.style == SynthStyle::V2 {
        let photos = config.photos.as_ref().map(|bank| {
            serde_json::json!({
                "folder": bank.root.display().to_string(),
                "count": bank.len(),
                "fingerprint_fnv1a64": format!("{:016x}", bank.fingerprint),
            })
        });
        record["v2"] = serde_json::json!({
            "photos": photos,
            "focal_px": config.focal_px,
            "scene": format!("{:?}", config.scene_v2),
            "view": format!("{:?}", config.view_v2),
            "sensor": format!("{:?}", config.sensor),
            "render": format!("{:?}", config.render),
        });
    }
    record
}

/// The provenance file [`generate`] writes in the data set root.
pub const PROVENANCE_FILE: &str = "synth.json";

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn derived_rngs_are_distinct_and_reproducible() {
        let draw = |mut r: ChaCha8Rng| r.random::<u64>();
        assert_eq!(draw(frame_rng(1, 2, 3)), draw(frame_rng(1, 2, 3)));
        let all = [
            draw(scene_rng(1, 0)),
            draw(scene_rng(1, 1)),
            draw(scene_rng(2, 0)),
            draw(frame_rng(1, 0, 0)),
            draw(frame_rng(1, 0, 1)),
            draw(frame_rng(1, 1, 0)),
        ];
        for (i, a) in all.iter().enumerate() {
            assert!(all[i + 1..].iter().all(|b| a != b));
        }
    }

    #[test]
    fn records_list_every_object_in_meta_and_visible_category_objects_in_gt() {
        let config = SynthConfig {
            scene: SceneConfig { distractor_probability: 1.0, ..SceneConfig::default() },
            ..SynthConfig::new(1, 1, 3, "val", Intrinsics::camera25())
        };
        let scene = make_scene(&config, 0).unwrap();
        let mut frame = make_frame(&config, &scene, 0, 0).unwrap();
        // Pretend the first object is out of view.
        frame.instances[0].pixel_count = 0;
        frame.instances[0].bbox = None;
        let (meta, gt) = frame_records(&FrameId::synth(0, 0), &frame);
        assert_eq!(meta.len(), scene.objects.len());
        for (line, object) in meta.iter().zip(&scene.objects) {
            assert_eq!(line.instance_id, object.instance_id);
            assert_eq!(line.class_id, object.shape.category.map_or(0, |c| c.class_id()));
            assert_eq!(line.synset.as_deref(), Some(object.shape.category.map_or(DISTRACTOR_SYNSET, |c| c.synset())));
        }
        let expected: Vec<u8> = frame
            .instances
            .iter()
            .filter(|i| i.category.is_some() && i.pixel_count > 0)
            .map(|i| i.instance_id)
            .collect();
        assert_eq!(gt.instances.iter().map(|r| r.instance_id).collect::<Vec<_>>(), expected);
        assert!(!expected.contains(&1));
        for r in &gt.instances {
            let s = (r.scales[0].powi(2) + r.scales[1].powi(2) + r.scales[2].powi(2)).sqrt();
            assert!((s - 1.0).abs() < 1e-12);
            assert!(r.pixels > 0 && r.bbox[0] < r.bbox[2] && r.bbox[1] < r.bbox[3]);
        }
    }

    #[test]
    fn rejects_bad_configs() {
        let ok = SynthConfig::new(1, 1, 0, "val", Intrinsics::camera25());
        assert!(ok.validate().is_ok());
        for bad in [
            SynthConfig { scenes: 0, ..ok.clone() },
            SynthConfig { frames_per_scene: 0, ..ok.clone() },
            SynthConfig { split: "../x".into(), ..ok.clone() },
            SynthConfig { intrinsics: Intrinsics::new(500.0, 500.0, 320.0, 240.0, None).unwrap(), ..ok.clone() },
        ] {
            assert!(bad.validate().is_err());
        }
    }
}
