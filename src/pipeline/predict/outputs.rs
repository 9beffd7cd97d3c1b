//! The output files of `msos predict` for one image, encoded in memory so the caller can write
//! them all or none ([`crate::io::atomic::write_all_atomic`]):
//!
//! * `<stem>.json`: the records ([`crate::io::prediction`] documents the schema);
//! * `<stem>_obj<i>.glb`: the metric mesh of ok object `i` (detection index) in the camera frame;
//! * `<stem>_scene.glb`: all ok objects in one scene (empty when none is ok);
//! * `<stem>_depth.png`: uint16 millimetres of all ok meshes rendered together (0 = no object);
//! * `<stem>_overlay.png`: masks, projected 3D boxes and axes ([`crate::io::overlay`]);
//! * `<stem>.html` (with [`OutputOptions::html`]): the page to look at it all in a browser
//!   ([`crate::io::html`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::RgbImage;
use nalgebra::Similarity3;

use super::{ImagePrediction, ObjectPrediction, ObjectStatus, RgbOdOutcome};
use crate::dataset::Category;
use crate::geometry::raster::{DepthBuffer, RasterConfig};
use crate::geometry::similarity::similarity_to_matrix4;
use crate::io::glb::{write_glb, GlbMesh};
use crate::io::html::{scene_page_html, ScenePage};
use crate::io::overlay::{draw_overlay, OverlayObject, OverlayPose};
use crate::io::png::{encode_depth_png, encode_rgb_png, Depth16Image};
use crate::io::prediction::{
    prediction_json, IntrinsicsRecord, ObjectRecord, OutputsRecord, PredictionFile, RgbOdRecord, SimilarityRecord, StatusRecord, SCHEMA,
};
use crate::pipeline::PipelineError;

/// The display colour of a category (overlay and `.glb` materials).
pub fn category_color(category: Category) -> [u8; 3] {
    match category {
        Category::Bottle => [31, 119, 180],
        Category::Bowl => [255, 127, 14],
        Category::Camera => [44, 160, 44],
        Category::Can => [214, 39, 40],
        Category::Laptop => [148, 103, 189],
        Category::Mug => [227, 119, 194],
    }
}

/// What the record says about the run besides the pipeline's results.
#[derive(Debug, Clone, PartialEq)]
pub struct RunInfo {
    /// The image path as given.
    pub image: String,
    /// Where the intrinsics came from ([`crate::io::intrinsics::IntrinsicsSource::name`], or
    /// `"dataset"` in a batch run).
    pub intrinsics_source: String,
    /// What the user must know about this run's outputs (a guessed focal length).
    pub warnings: Vec<String>,
    /// `"detector"`, `"detector:FILE"` (another detector file) or the detections file.
    pub detections: String,
    pub sparse_depth: Option<String>,
    /// The observed depth file (recorded with [`super::DepthMode::Observed`]).
    pub observed_depth: Option<String>,
    /// The GT coordinate file (recorded with [`super::NocsMode::Gt`]).
    pub gt_nocs: Option<String>,
    pub seed: u64,
    /// Image-level stage timings measured by the caller (reading inputs, detection, total);
    /// the pipeline's own are added.
    pub timings_ms: BTreeMap<String, f64>,
}

/// File names of the outputs for an image stem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputNames {
    pub stem: String,
}

impl OutputNames {
    pub fn json(&self) -> String {
        format!("{}.json", self.stem)
    }
    pub fn object_glb(&self, index: usize) -> String {
        format!("{}_obj{index}.glb", self.stem)
    }
    pub fn scene_glb(&self) -> String {
        format!("{}_scene.glb", self.stem)
    }
    pub fn depth_png(&self) -> String {
        format!("{}_depth.png", self.stem)
    }
    pub fn overlay_png(&self) -> String {
        format!("{}_overlay.png", self.stem)
    }
    pub fn html(&self) -> String {
        format!("{}.html", self.stem)
    }
}

/// How the outputs are made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputOptions {
    /// The depth PNG's rasterisation.
    pub raster: RasterConfig,
    /// Also write `<stem>.html`.
    pub html: bool,
}

/// Longest side of the photo embedded in the page as the 3D view's backdrop, pixels.
const BACKDROP_LONG_SIDE: u32 = 1024;
/// Longest side of the overlay shown in the page (the PNG beside it is full size), pixels.
const PAGE_OVERLAY_LONG_SIDE: u32 = 1600;

/// A JPEG of `image` reduced (never enlarged) to at most `long_side` pixels on its longer side.
fn page_jpeg(image: &RgbImage, long_side: u32) -> Result<Vec<u8>, String> {
    let (w, h) = image.dimensions();
    let factor = f64::from(long_side) / f64::from(w.max(h));
    let reduced;
    let shown = if factor < 1.0 {
        let size = |v: u32| ((f64::from(v) * factor).round() as u32).max(1);
        reduced = image::imageops::resize(image, size(w), size(h), image::imageops::FilterType::Triangle);
        &reduced
    } else {
        image
    };
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 88).encode_image(shown).map_err(|err| err.to_string())?;
    Ok(bytes)
}

/// The JSON record of a prediction.
pub fn prediction_record(prediction: &ImagePrediction, names: &OutputNames, info: &RunInfo) -> PredictionFile {
    let k = &prediction.intrinsics;
    let mut timings_ms = info.timings_ms.clone();
    timings_ms.insert("crop".into(), prediction.timings.crop_ms);
    timings_ms.insert("msos_network".into(), prediction.timings.msos_network_ms);
    timings_ms.insert("nocs_network".into(), prediction.timings.nocs_network_ms);
    timings_ms.insert("objects".into(), prediction.timings.objects_ms);
    PredictionFile {
        schema: SCHEMA.to_owned(),
        image: info.image.clone(),
        image_size: [prediction.size.width, prediction.size.height],
        intrinsics: IntrinsicsRecord { fx: k.fx(), fy: k.fy(), cx: k.cx(), cy: k.cy() },
        intrinsics_source: info.intrinsics_source.clone(),
        warnings: info.warnings.clone(),
        detections: info.detections.clone(),
        sparse_depth: info.sparse_depth.clone(),
        depth_source: prediction.depth_mode.name().to_owned(),
        observed_depth: info.observed_depth.clone(),
        nocs_source: prediction.nocs_mode.name().to_owned(),
        gt_nocs: info.gt_nocs.clone(),
        seed: info.seed,
        outputs: OutputsRecord {
            json: names.json(),
            scene_glb: names.scene_glb(),
            depth_png: names.depth_png(),
            overlay_png: names.overlay_png(),
            object_glbs: prediction.objects.iter().filter(|o| o.is_ok()).map(|o| names.object_glb(o.index)).collect(),
            html: None,
        },
        timings_ms,
        objects: prediction.objects.iter().map(|o| object_record(o, names)).collect(),
    }
}

fn object_record(object: &ObjectPrediction, names: &OutputNames) -> ObjectRecord {
    let (status, failed_stage, reason) = match &object.status {
        ObjectStatus::Ok => (StatusRecord::Ok, None, None),
        ObjectStatus::Failed { stage, reason } => (StatusRecord::Failed, Some(stage.name().to_owned()), Some(reason.clone())),
    };
    let ok = object.is_ok();
    // Lifted values are reported for failed objects too (they help to see why a pose failed);
    // pose fields only for ok ones.
    let lift = object.lift.as_ref();
    let pose = object.pose.as_ref().filter(|_| ok);
    let b = object.bbox;
    ObjectRecord {
        index: object.index,
        status,
        failed_stage,
        reason,
        category: object.category.name().to_owned(),
        class_id: object.category.class_id(),
        score: object.score,
        bbox: [b.x_min, b.y_min, b.x_max, b.y_max],
        mask_area_px: object.mask_area_px,
        z_noce: object.network.map(|n| n.z_noce),
        r_norm: object.network.map(|n| n.r_norm),
        tau: object.network.map(|n| n.tau),
        network_depth_m: object.network.map(|n| n.depth_m),
        network_radius_m: object.network.map(|n| n.radius_m),
        mesh_refined: object.shape.as_ref().map(|s| s.refined),
        depth_m: lift.map(|l| l.depth_m()),
        radius_m: lift.map(|l| l.radius_m()),
        center_m: lift.map(|l| l.center_in_camera.coords.into()),
        camera_from_object: pose.map(|p| similarity_record(&p.camera_from_object)),
        size_m: pose.map(|p| p.size_m.into()),
        rt: pose.map(|p| {
            let m = similarity_to_matrix4(&p.camera_from_object);
            std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
        }),
        scales: pose.map(|p| p.extents.into()),
        correspondences: object.pose.as_ref().map(|p| p.correspondences),
        inliers: pose.map(|p| p.inliers),
        rgb_od: rgb_od_record(&object.rgb_od),
        mesh_glb: ok.then(|| names.object_glb(object.index)),
        timings_ms: BTreeMap::from([
            ("shape".to_owned(), object.timings.shape_ms),
            ("refine".to_owned(), object.timings.refine_ms),
            ("lift".to_owned(), object.timings.lift_ms),
            ("render".to_owned(), object.timings.render_ms),
            ("pose".to_owned(), object.timings.pose_ms),
            ("rgb_od".to_owned(), object.timings.rgb_od_ms),
        ]),
    }
}

fn similarity_record(similarity: &Similarity3<f64>) -> SimilarityRecord {
    let rotation = similarity.isometry.rotation.to_rotation_matrix();
    let m = rotation.matrix();
    SimilarityRecord {
        rotation: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
        translation_m: similarity.isometry.translation.vector.into(),
        scale_m: similarity.scaling(),
    }
}

fn rgb_od_record(outcome: &RgbOdOutcome) -> RgbOdRecord {
    match outcome {
        RgbOdOutcome::NotRequested => RgbOdRecord::default(),
        RgbOdOutcome::Applied { point, correction } => RgbOdRecord {
            requested: true,
            applied: true,
            reason: None,
            pixel: Some([point.pixel.0, point.pixel.1]),
            observed_depth_m: Some(point.depth_m),
            rendered_depth_m: Some(correction.rendered_depth_m),
            depth_before_m: Some(correction.depth_before_m),
            depth_after_m: Some(correction.depth_after_m),
            radius_before_m: Some(correction.radius_before_m),
            radius_after_m: Some(correction.radius_after_m),
        },
        RgbOdOutcome::NoPoint { reason } => RgbOdRecord { requested: true, applied: false, reason: Some(reason.clone()), ..RgbOdRecord::default() },
        RgbOdOutcome::NotApplied { point, rendered_depth_m, reason } => RgbOdRecord {
            requested: true,
            applied: false,
            reason: Some(reason.clone()),
            pixel: Some([point.pixel.0, point.pixel.1]),
            observed_depth_m: Some(point.depth_m),
            rendered_depth_m: *rendered_depth_m,
            ..RgbOdRecord::default()
        },
    }
}

/// The ok objects' meshes rendered together: depth in millimetres (rounded, at most 65535),
/// 0 where no mesh is seen.
pub fn scene_depth_mm(prediction: &ImagePrediction, raster: &RasterConfig) -> Result<Depth16Image, PipelineError> {
    let mut buffer = DepthBuffer::new(prediction.size);
    for object in prediction.objects.iter().filter(|o| o.is_ok()) {
        if let Some(lift) = &object.lift {
            buffer
                .draw(&lift.mesh_in_camera, &Similarity3::identity(), &prediction.intrinsics, raster)
                .map_err(|err| PipelineError::Predict(format!("rendering the scene depth: {err}")))?;
        }
    }
    let values: Vec<u16> = buffer
        .depth_m()
        .iter()
        .map(|&d| if d.is_finite() && d > 0.0 { (f64::from(d) * 1000.0).round().clamp(1.0, 65535.0) as u16 } else { 0 })
        .collect();
    Depth16Image::from_raw(prediction.size.width, prediction.size.height, values)
        .ok_or_else(|| PipelineError::Predict("scene depth buffer has the wrong size".to_owned()))
}

/// Every output file of the image: `(path in out_dir, bytes)`, the JSON first. `masks` are the
/// detections' masks, aligned with `prediction.objects` (for the overlay).
pub fn output_files(
    prediction: &ImagePrediction,
    photo: &RgbImage,
    masks: &[&[bool]],
    names: &OutputNames,
    out_dir: &Path,
    info: &RunInfo,
    options: &OutputOptions,
) -> Result<Vec<(PathBuf, Vec<u8>)>, PipelineError> {
    let encode = |what: &str, err: String| PipelineError::Predict(format!("encoding {what}: {err}"));
    let mut record = prediction_record(prediction, names, info);
    record.outputs.html = options.html.then(|| names.html());
    let json = prediction_json(&record).map_err(|err| encode(&names.json(), err.to_string()))?;
    let mut files = vec![(out_dir.join(names.json()), json.into_bytes())];

    let ok: Vec<(&ObjectPrediction, &crate::geometry::TriMesh)> =
        prediction.objects.iter().filter(|o| o.is_ok()).filter_map(|o| o.lift.as_ref().map(|l| (o, &l.mesh_in_camera))).collect();
    let glb_mesh = |object: &ObjectPrediction, mesh| {
        let [r, g, b] = category_color(object.category).map(|c| f32::from(c) / 255.0);
        GlbMesh { name: format!("obj{}_{}", object.index, object.category.name()), mesh_in_camera: mesh, color_rgba: [r, g, b, 1.0] }
    };
    for (object, mesh) in &ok {
        let bytes = write_glb(&[glb_mesh(object, mesh)]).map_err(|err| encode(&names.object_glb(object.index), err.to_string()))?;
        files.push((out_dir.join(names.object_glb(object.index)), bytes));
    }
    let scene: Vec<GlbMesh<'_>> = ok.iter().map(|(object, mesh)| glb_mesh(object, mesh)).collect();
    let bytes = write_glb(&scene).map_err(|err| encode(&names.scene_glb(), err.to_string()))?;
    let scene_glb_index = files.len();
    files.push((out_dir.join(names.scene_glb()), bytes));

    let depth = scene_depth_mm(prediction, &options.raster)?;
    files.push((out_dir.join(names.depth_png()), encode_depth_png(&depth).map_err(|err| encode(&names.depth_png(), err))?));

    let overlay_objects: Vec<OverlayObject<'_>> = prediction
        .objects
        .iter()
        .zip(masks.iter().copied())
        .map(|(object, mask)| OverlayObject {
            mask,
            color: category_color(object.category),
            bbox: [object.bbox.x_min, object.bbox.y_min, object.bbox.x_max, object.bbox.y_max],
            pose: object
                .pose
                .as_ref()
                .filter(|_| object.is_ok())
                .map(|p| OverlayPose { camera_from_object: p.camera_from_object, extents: p.extents }),
        })
        .collect();
    let overlay = draw_overlay(photo, &prediction.intrinsics, &overlay_objects);
    files.push((out_dir.join(names.overlay_png()), encode_rgb_png(&overlay).map_err(|err| encode(&names.overlay_png(), err))?));
    if options.html {
        // The page embeds the JSON and the scene .glb of `files` as they are.
        let page = ScenePage {
            record: &record,
            record_json: std::str::from_utf8(&files[0].1).map_err(|err| encode(&names.html(), err.to_string()))?,
            scene_glb: &files[scene_glb_index].1,
            backdrop_jpeg: &page_jpeg(photo, BACKDROP_LONG_SIDE).map_err(|err| encode(&names.html(), err))?,
            overlay_jpeg: &page_jpeg(&overlay, PAGE_OVERLAY_LONG_SIDE).map_err(|err| encode(&names.html(), err))?,
        };
        let html = scene_page_html(&page);
        files.push((out_dir.join(names.html()), html.into_bytes()));
    }
    Ok(files)
}
