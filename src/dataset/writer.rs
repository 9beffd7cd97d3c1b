//! Writing frames in the NOCS layout as `msos synth` does: CAMERA-style meta, uint16 depth in
//! millimetres, our GT JSON and OBJ meshes. Every file is written atomically.

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};

use super::DatasetError;
use super::gt::GtFile;
use super::layout::FrameId;
use super::meta::{MetaLine, format_meta};
use crate::geometry::{Intrinsics, TriMesh};
use crate::geometry::obj::write_obj;
use crate::io::atomic::write_atomic;
use crate::io::png::{Depth16Image, write_depth_png, write_gray_png, write_rgb_png};

/// The images and records of one frame, as they go to disk.
#[derive(Debug, Clone, Copy)]
pub struct FrameFiles<'a> {
    pub color: &'a RgbImage,
    pub coord: &'a RgbImage,
    pub depth_mm: &'a Depth16Image,
    pub mask: &'a GrayImage,
    pub meta: &'a [MetaLine],
    pub gt: &'a GtFile,
    /// The frame's own camera, when it differs from the data set's `intrinsics.json`
    /// (written as `<frame>_intrinsics.json`).
    pub intrinsics: Option<&'a Intrinsics>,
}

fn write_text(path: &Path, text: &str) -> Result<(), DatasetError> {
    write_atomic(path, text.as_bytes()).map_err(|source| DatasetError::Write { path: path.to_path_buf(), source })
}

fn create_dir(dir: &Path) -> Result<(), DatasetError> {
    std::fs::create_dir_all(dir).map_err(|source| DatasetError::Write { path: dir.to_path_buf(), source })
}

/// Writes a frame under a synth root: `<root>/<split>/<scene>/<frame>_{color,coord,depth,mask}.png`,
/// `_meta.txt`, and `<root>/gts/<split>/<scene>_<frame>.json`. Creates the folders.
pub fn write_synth_frame(root: &Path, split: &str, id: &FrameId, files: &FrameFiles<'_>) -> Result<(), DatasetError> {
    let scene_dir = root.join(split).join(&id.scene);
    let gts_dir = root.join("gts").join(split);
    create_dir(&scene_dir)?;
    create_dir(&gts_dir)?;
    let file = |suffix: &str| scene_dir.join(format!("{}_{suffix}", id.frame));
    write_rgb_png(&file("color.png"), files.color)?;
    write_rgb_png(&file("coord.png"), files.coord)?;
    write_depth_png(&file("depth.png"), files.depth_mm)?;
    write_gray_png(&file("mask.png"), files.mask)?;
    write_text(&file("meta.txt"), &format_meta(files.meta))?;
    let k_path = file("intrinsics.json");
    match files.intrinsics {
        Some(k) => write_text(&k_path, &crate::io::intrinsics::write_intrinsics_json(k))?,
        // A frame rewritten without its own camera must not keep a stale one.
        None => match std::fs::remove_file(&k_path) {
            Ok(()) => {}
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(DatasetError::Write { path: k_path, source }),
        },
    }
    let gt_path = gts_dir.join(format!("{}_{}.json", id.scene, id.frame));
    let json = gt_json(files.gt).map_err(|source| DatasetError::Json { path: gt_path.clone(), source })?;
    write_text(&gt_path, &json)
}

/// GT JSON with one instance per line: diff-able and readable without a 4×4 matrix filling
/// twenty lines.
pub fn gt_json(gt: &GtFile) -> Result<String, serde_json::Error> {
    let mut out = format!(
        "{{\"scene\": {}, \"frame\": {}, \"instances\": [",
        serde_json::to_string(&gt.scene)?,
        serde_json::to_string(&gt.frame)?
    );
    for (k, record) in gt.instances.iter().enumerate() {
        out.push_str(if k == 0 { "\n  " } else { ",\n  " });
        out.push_str(&serde_json::to_string(record)?);
    }
    out.push_str(if gt.instances.is_empty() { "]}\n" } else { "\n]}\n" });
    Ok(out)
}

/// The path of a synth model's mesh: `<root>/obj_models/<split>/<model>.obj`.
pub fn obj_model_path(root: &Path, split: &str, model: &str) -> PathBuf {
    root.join("obj_models").join(split).join(format!("{model}.obj"))
}

/// Reads a synth model's mesh (in the NOCS frame) from [`obj_model_path`].
pub fn read_obj_model(root: &Path, split: &str, model: &str) -> Result<TriMesh, DatasetError> {
    super::obj_models::read_obj_file(&obj_model_path(root, split, model))
}

/// Writes a mesh (in the NOCS frame) as OBJ to [`obj_model_path`], creating the folder.
pub fn write_obj_model(root: &Path, split: &str, model: &str, mesh: &TriMesh) -> Result<PathBuf, DatasetError> {
    let path = obj_model_path(root, split, model);
    if let Some(dir) = path.parent() {
        create_dir(dir)?;
    }
    write_text(&path, &write_obj(mesh))?;
    Ok(path)
}
