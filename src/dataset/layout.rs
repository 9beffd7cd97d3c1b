//! Where the files of a NOCS-layout data set live (docs/architecture.md §4), for CAMERA25, REAL275 and
//! `msos synth` output, and the enumeration of a split's frames.
//!
//! | | frames | GT JSON | composed depth | intrinsics |
//! |---|---|---|---|---|
//! | CAMERA25 (`data/`) | `CAMERA/<split>/<scene>/<frame>_*` | `gts/<split>/results_<split>_<scene>_<frame>.json` | `camera_full_depths/<split>/<scene>/<frame>_composed.png` | preset `camera` |
//! | REAL275 (`data/`) | `Real/<split>/scene_N/<frame>_*` | `gts/real_<split>/results_real_<split>_scene_N_<frame>.json` | — | preset `real` |
//! | synth (`DIR/`) | `<split>/<scene:05>/<frame:04>_*` | `gts/<split>/<scene>_<frame>.json` | — | `DIR/intrinsics.json` |
//!
//! Frame files: `_color.png`, `_coord.png`, `_depth.png`, `_mask.png`, `_meta.txt`.

use std::path::{Path, PathBuf};

use super::DatasetError;
use crate::geometry::Intrinsics;
use crate::io::intrinsics::read_intrinsics_json;

/// Which data set a split belongs to: decides the intrinsics preset, the GT file names and the
/// meshes' conventions. Serialised lowercase (`"camera25"`, `"real275"`, `"synth"`), as
/// `msos batch` records it in `batch.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DatasetKind {
    Camera25,
    Real275,
    Synth,
}

/// The layout of the data set at `root`, from what it holds: `msos synth` output (`intrinsics.json`
/// and `<split>/`), the NOCS `data/` folder with `CAMERA/<split>/` (CAMERA25) or `Real/<split>/`
/// (REAL275). An error names the folders looked for.
pub fn detect_kind(root: &Path, split: &str) -> Result<DatasetKind, DatasetError> {
    if root.join("intrinsics.json").is_file() && root.join(split).is_dir() {
        return Ok(DatasetKind::Synth);
    }
    if root.join("CAMERA").join(split).is_dir() {
        return Ok(DatasetKind::Camera25);
    }
    if root.join("Real").join(split).is_dir() {
        return Ok(DatasetKind::Real275);
    }
    Err(DatasetError::Inconsistent {
        path: root.to_path_buf(),
        message: format!(
            "cannot tell the layout of the data set: none of {synth} (with intrinsics.json), {camera}, {real} is a folder; give --layout and check --split",
            synth = root.join(split).display(),
            camera = root.join("CAMERA").join(split).display(),
            real = root.join("Real").join(split).display(),
        ),
    })
}

/// A frame of a split: its scene folder name and frame number as the files spell them.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameId {
    pub scene: String,
    pub frame: String,
}

impl FrameId {
    /// The id `msos synth` gives frame `frame` of scene `scene`.
    pub fn synth(scene: u32, frame: u32) -> Self {
        Self { scene: format!("{scene:05}"), frame: format!("{frame:04}") }
    }
}

impl std::fmt::Display for FrameId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.scene, self.frame)
    }
}

/// How the per-frame GT files are named inside [`DatasetSpec::gts_dir`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GtNaming {
    /// `<scene>_<frame>.json` (ours).
    SceneFrame,
    /// `<prefix><scene>_<frame>.json` (converted NOCS pickles, e.g. prefix `results_val_`).
    Prefixed(String),
}

/// The files of one frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePaths {
    pub color: PathBuf,
    pub coord: PathBuf,
    pub depth: PathBuf,
    pub mask: PathBuf,
    pub meta: PathBuf,
    /// CAMERA25's composed (object + real background) depth, when the set has that folder.
    pub composed_depth: Option<PathBuf>,
    pub gt: Option<PathBuf>,
    /// Synth sets: the frame's own camera (`<frame>_intrinsics.json`), which replaces the set's
    /// `intrinsics.json` where the file exists (`msos synth --focal-px`).
    pub intrinsics: Option<PathBuf>,
}

/// One split of a data set: where its frames, GT files and composed depths are, and its camera.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSpec {
    pub kind: DatasetKind,
    /// The folder holding the scene folders.
    pub split_dir: PathBuf,
    pub gts_dir: Option<PathBuf>,
    pub gt_naming: GtNaming,
    pub composed_depth_dir: Option<PathBuf>,
    pub intrinsics: Intrinsics,
    /// Where the instances' GT meshes are ([`super::obj_models`] reads them): `obj_models/<split>`
    /// (synth, CAMERA25) or `obj_models/real_<split>` (REAL275) under the root.
    pub models_dir: PathBuf,
}

impl DatasetSpec {
    /// `msos synth` output under `root` (the `--out` folder): intrinsics from
    /// `root/intrinsics.json` (an error if it is missing: the images' camera is unknown without it).
    pub fn synth(root: &Path, split: &str) -> Result<Self, DatasetError> {
        let k_path = root.join("intrinsics.json");
        if !k_path.is_file() {
            return Err(DatasetError::Missing { path: k_path, what: "the intrinsics msos synth writes".into() });
        }
        Ok(Self {
            kind: DatasetKind::Synth,
            split_dir: root.join(split),
            gts_dir: Some(root.join("gts").join(split)),
            gt_naming: GtNaming::SceneFrame,
            composed_depth_dir: None,
            intrinsics: read_intrinsics_json(&k_path)?,
            models_dir: root.join("obj_models").join(split),
        })
    }

    /// CAMERA25 under the NOCS `data/` folder.
    pub fn camera25(data_root: &Path, split: &str) -> Self {
        let composed = data_root.join("camera_full_depths").join(split);
        Self {
            kind: DatasetKind::Camera25,
            split_dir: data_root.join("CAMERA").join(split),
            gts_dir: Some(data_root.join("gts").join(split)),
            gt_naming: GtNaming::Prefixed(format!("results_{split}_")),
            composed_depth_dir: composed.is_dir().then_some(composed),
            intrinsics: Intrinsics::camera25(),
            models_dir: data_root.join("obj_models").join(split),
        }
    }

    /// REAL275 under the NOCS `data/` folder (`split` = `test` or `train`).
    pub fn real275(data_root: &Path, split: &str) -> Self {
        Self {
            kind: DatasetKind::Real275,
            split_dir: data_root.join("Real").join(split),
            gts_dir: Some(data_root.join("gts").join(format!("real_{split}"))),
            gt_naming: GtNaming::Prefixed(format!("results_real_{split}_")),
            composed_depth_dir: None,
            intrinsics: Intrinsics::real275(),
            models_dir: data_root.join("obj_models").join(format!("real_{split}")),
        }
    }

    /// The split `split` of the data set at `root` in `kind`'s layout ([`DatasetSpec::synth`],
    /// [`DatasetSpec::camera25`], [`DatasetSpec::real275`]); `None`: found from what `root`
    /// holds ([`detect_kind`]).
    pub fn open(root: &Path, split: &str, kind: Option<DatasetKind>) -> Result<Self, DatasetError> {
        Ok(match kind.map_or_else(|| detect_kind(root, split), Ok)? {
            DatasetKind::Synth => Self::synth(root, split)?,
            DatasetKind::Camera25 => Self::camera25(root, split),
            DatasetKind::Real275 => Self::real275(root, split),
        })
    }

    /// The paths of a frame's files (whether or not they exist).
    pub fn frame_paths(&self, id: &FrameId) -> FramePaths {
        let dir = self.split_dir.join(&id.scene);
        let file = |suffix: &str| dir.join(format!("{}_{suffix}", id.frame));
        let gt_name = match &self.gt_naming {
            GtNaming::SceneFrame => format!("{}_{}.json", id.scene, id.frame),
            GtNaming::Prefixed(prefix) => format!("{prefix}{}_{}.json", id.scene, id.frame),
        };
        FramePaths {
            color: file("color.png"),
            coord: file("coord.png"),
            depth: file("depth.png"),
            mask: file("mask.png"),
            meta: file("meta.txt"),
            composed_depth: self
                .composed_depth_dir
                .as_ref()
                .map(|d| d.join(&id.scene).join(format!("{}_composed.png", id.frame))),
            gt: self.gts_dir.as_ref().map(|d| d.join(gt_name)),
            intrinsics: (self.kind == DatasetKind::Synth).then(|| file("intrinsics.json")),
        }
    }
}

/// Orders names with digit runs compared as numbers (`scene_2` before `scene_10`).
fn natural_key(name: &str) -> Vec<(u8, u64, String)> {
    let mut key = Vec::new();
    let mut rest = name;
    while !rest.is_empty() {
        let digits = rest.len() - rest.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        if digits > 0 {
            let (d, r) = rest.split_at(digits);
            key.push((0, d.parse::<u64>().unwrap_or(u64::MAX), d.to_string()));
            rest = r;
        } else {
            let text = rest.len() - rest.trim_start_matches(|c: char| !c.is_ascii_digit()).len();
            let (t, r) = rest.split_at(text);
            key.push((1, 0, t.to_string()));
            rest = r;
        }
    }
    key
}

fn read_dir_names(dir: &Path) -> Result<Vec<(String, bool)>, DatasetError> {
    let err = |source| DatasetError::Read { path: dir.to_path_buf(), source };
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(err)? {
        let entry = entry.map_err(err)?;
        let is_dir = entry.file_type().map_err(err)?.is_dir();
        if let Some(name) = entry.file_name().to_str() {
            names.push((name.to_string(), is_dir));
        }
    }
    Ok(names)
}

/// Every frame of a split: each scene folder's `<frame>_color.png` files, scenes and frames in
/// natural order. A split folder that is missing or has no frames is an error.
pub fn list_frames(spec: &DatasetSpec) -> Result<Vec<FrameId>, DatasetError> {
    if !spec.split_dir.is_dir() {
        return Err(DatasetError::Missing { path: spec.split_dir.clone(), what: "the split folder".into() });
    }
    let mut scenes: Vec<String> =
        read_dir_names(&spec.split_dir)?.into_iter().filter(|(_, d)| *d).map(|(n, _)| n).collect();
    scenes.sort_by_cached_key(|s| natural_key(s));
    let mut frames = Vec::new();
    for scene in scenes {
        let mut in_scene: Vec<String> = read_dir_names(&spec.split_dir.join(&scene))?
            .into_iter()
            .filter(|(_, d)| !*d)
            .filter_map(|(n, _)| n.strip_suffix("_color.png").map(str::to_string))
            .collect();
        in_scene.sort_by_cached_key(|s| natural_key(s));
        frames.extend(in_scene.into_iter().map(|frame| FrameId { scene: scene.clone(), frame }));
    }
    if frames.is_empty() {
        return Err(DatasetError::Missing {
            path: spec.split_dir.clone(),
            what: "any <scene>/<frame>_color.png".into(),
        });
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_follow_the_nocs_layout() {
        let data = Path::new("/data");
        let camera = DatasetSpec::camera25(data, "val");
        let id = FrameId { scene: "00012".into(), frame: "0003".into() };
        let p = camera.frame_paths(&id);
        assert_eq!(p.color, Path::new("/data/CAMERA/val/00012/0003_color.png"));
        assert_eq!(p.meta, Path::new("/data/CAMERA/val/00012/0003_meta.txt"));
        assert_eq!(p.gt.unwrap(), Path::new("/data/gts/val/results_val_00012_0003.json"));
        let real = DatasetSpec::real275(data, "test");
        let id = FrameId { scene: "scene_2".into(), frame: "0000".into() };
        assert_eq!(
            real.frame_paths(&id).gt.unwrap(),
            Path::new("/data/gts/real_test/results_real_test_scene_2_0000.json")
        );
        assert_eq!(real.frame_paths(&id).depth, Path::new("/data/Real/test/scene_2/0000_depth.png"));
        assert_eq!(FrameId::synth(7, 12).to_string(), "00007/0012");
    }

    #[test]
    fn frames_enumerate_in_natural_order() {
        let dir = tempfile::tempdir().unwrap();
        let spec = DatasetSpec { split_dir: dir.path().join("test"), ..DatasetSpec::real275(dir.path(), "test") };
        assert!(matches!(list_frames(&spec), Err(DatasetError::Missing { .. })));
        for (scene, frame) in [("scene_10", "0000"), ("scene_2", "0001"), ("scene_2", "0000")] {
            let d = spec.split_dir.join(scene);
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join(format!("{frame}_color.png")), b"").unwrap();
            std::fs::write(d.join(format!("{frame}_mask.png")), b"").unwrap();
        }
        let ids: Vec<String> = list_frames(&spec).unwrap().iter().map(|f| f.to_string()).collect();
        assert_eq!(ids, ["scene_2/0000", "scene_2/0001", "scene_10/0000"]);
    }
}
