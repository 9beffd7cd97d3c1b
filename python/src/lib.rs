//! `msos._msos`: the PyO3 layer between the Python package (`python/msos/__init__.py`) and the
//! msos library, which it calls unchanged.
//!
//! This layer converts and checks: numpy arrays in (dtype and shape checked here, with
//! `TypeError` / `ValueError` that name the argument), the library's results out (the record as
//! the CLI's JSON text, meshes and depth as numpy arrays). Library errors become
//! `msos.MsosError` with the whole cause chain. The GIL is released while the networks run.
//! Defaults (where the models and ONNX Runtime are) are the Python package's business.

use std::path::PathBuf;
use std::time::Instant;

use msos::dataset::frame::{read_frame as read_dataset_frame, ReadOptions};
use msos::dataset::layout::{list_frames as list_dataset_frames, DatasetKind, DatasetSpec, FrameId};
use msos::dataset::Category;
use msos::eval::record::{read_records, records_of_texts};
use msos::eval::report::to_json;
use msos::eval::{evaluate as evaluate_records, EvalConfig};
use msos::geometry::boxes::IouMode;
use msos::geometry::{ImageSize, Intrinsics};
use msos::io::coco::{category_of_name, decode_counts_string, mask_from_runs, NamedCategory};
use msos::io::photo::read_photo_file;
use msos::io::sparse_depth::{SparseDepth, SparseDepthPoint};
use msos::pipeline::crop::PixelBox;
use msos::pipeline::detector::{check_score_threshold, Detection, DetectorConfig};
use msos::pipeline::predict::outputs::{prediction_record, scene_depth_mm, OutputNames, RunInfo};
use msos::pipeline::predict::photo::{predict_photo, PhotoInputs, SparseDepthInput};
use msos::pipeline::predict::{DepthMap, DetectorChoice, LoadedModels, ModelsRequest, PredictModes};
use msos::pipeline::error::error_chain;
use msos::pipeline::runtime::{library_in_dir, Device, RuntimeConfig};
use numpy::ndarray::{Array2, Array3};
use numpy::{Element, IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

create_exception!(
    msos,
    MsosError,
    PyRuntimeError,
    "An error of the msos library (a model that breaks its contract, a data-set file that cannot be read, ...); the message holds the whole cause chain."
);

/// The error and its sources, `outer: inner: ...`, as `msos.MsosError`.
fn msos_error(err: &dyn std::error::Error) -> PyErr {
    MsosError::new_err(error_chain(err))
}

/// A numpy array's shape and elements (row-major, whatever its strides), or a `TypeError` that
/// names the argument when it is not an array of `T`s.
fn read_array<T: Element + Copy>(value: &Bound<'_, PyAny>, what: &str, expected: &str) -> PyResult<(Vec<usize>, Vec<T>)> {
    let py = value.py();
    let untyped = value.cast::<PyUntypedArray>().map_err(|_| {
        let type_name = value.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".to_owned());
        PyTypeError::new_err(format!("{what} must be a numpy array ({expected}), got a {type_name}"))
    })?;
    let wanted = numpy::dtype::<T>(py);
    if !untyped.dtype().is_equiv_to(&wanted) {
        return Err(PyTypeError::new_err(format!("{what} must be a numpy array of dtype {wanted} ({expected}), got dtype {}", untyped.dtype())));
    }
    let typed = untyped.cast::<PyArrayDyn<T>>()?;
    let readonly = typed.readonly();
    let view = readonly.as_array();
    Ok((view.shape().to_vec(), view.iter().copied().collect()))
}

/// Whether `value` is a numpy array of dtype `T`.
fn is_array_of<T: Element>(value: &Bound<'_, PyAny>) -> bool {
    value.cast::<PyUntypedArray>().is_ok_and(|a| a.dtype().is_equiv_to(&numpy::dtype::<T>(value.py())))
}

fn shape_text(shape: &[usize]) -> String {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) }
}

/// An `H × W × 3` uint8 array → the RGB image.
fn image_argument(value: &Bound<'_, PyAny>) -> PyResult<image::RgbImage> {
    let (shape, data) = read_array::<u8>(value, "image", "H x W x 3 uint8 RGB")?;
    if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("image must have shape (H, W, 3) with H, W > 0 (RGB), got {}", shape_text(&shape))));
    }
    let (Ok(height), Ok(width)) = (u32::try_from(shape[0]), u32::try_from(shape[1])) else {
        return Err(PyValueError::new_err(format!("image of shape {} is too large", shape_text(&shape))));
    };
    image::RgbImage::from_raw(width, height, data).ok_or_else(|| PyValueError::new_err("image buffer does not match its shape"))
}

/// A 3 × 3 float64 pinhole matrix `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` → intrinsics.
fn read_k(value: &Bound<'_, PyAny>) -> PyResult<Intrinsics> {
    let (shape, k) = read_array::<f64>(value, "K", "3 x 3 float64 [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]")?;
    if shape != [3, 3] {
        return Err(PyValueError::new_err(format!("K must have shape (3, 3), got {}", shape_text(&shape))));
    }
    if let Some(i) = k.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("K[{}, {}] is {}; every entry must be finite", i / 3, i % 3, k[i])));
    }
    let zero = [(0, 1), (1, 0), (2, 0), (2, 1)];
    if let Some((r, c)) = zero.into_iter().find(|&(r, c)| k[r * 3 + c] != 0.0) {
        return Err(PyValueError::new_err(format!("K[{r}, {c}] is {}; msos takes a pinhole K without skew: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]", k[r * 3 + c])));
    }
    if k[8] != 1.0 {
        return Err(PyValueError::new_err(format!("K[2, 2] is {}; it must be 1", k[8])));
    }
    Intrinsics::new(k[0], k[4], k[2], k[5], None).map_err(|err| PyValueError::new_err(format!("K: {err}")))
}

/// A detection's class: a name (`"mug"`, COCO's `"cup"`) or a NOCS class id 1..6.
fn read_category(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Category> {
    if let Ok(name) = value.extract::<String>() {
        return match category_of_name(&name) {
            NamedCategory::Ours(category) => Ok(category),
            _ => Err(PyValueError::new_err(format!("{what}: category {name:?} is not one of bottle, bowl, camera, can, laptop, mug (or cup)"))),
        };
    }
    if let Ok(id) = value.extract::<i64>() {
        return u8::try_from(id)
            .ok()
            .and_then(Category::from_class_id)
            .ok_or_else(|| PyValueError::new_err(format!("{what}: class id {id} is not a NOCS class id 1..6")));
    }
    Err(PyTypeError::new_err(format!("{what}: category must be a class name or a NOCS class id 1..6")))
}

/// A mask: an `H × W` bool array, or a COCO RLE `{"size": [H, W], "counts": str | list[int]}`.
fn read_mask(value: &Bound<'_, PyAny>, size: ImageSize, what: &str) -> PyResult<Vec<bool>> {
    let (h, w) = (size.height as usize, size.width as usize);
    if let Ok(rle) = value.cast::<PyDict>() {
        let rle_size: Vec<usize> = rle
            .get_item("size")?
            .ok_or_else(|| PyValueError::new_err(format!("{what}: an RLE mask needs \"size\": [H, W]")))?
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{what}: the RLE's \"size\" must be [H, W]")))?;
        if rle_size != [h, w] {
            return Err(PyValueError::new_err(format!("{what}: the RLE is of size {rle_size:?} but the image is [{h}, {w}] (H, W)")));
        }
        let counts = rle.get_item("counts")?.ok_or_else(|| PyValueError::new_err(format!("{what}: an RLE mask needs \"counts\"")))?;
        let runs = if let Ok(text) = counts.extract::<String>() {
            decode_counts_string(&text).map_err(|err| PyValueError::new_err(format!("{what}: RLE counts: {err}")))?
        } else {
            counts.extract::<Vec<u64>>().map_err(|_| PyTypeError::new_err(format!("{what}: RLE \"counts\" must be a string or a list of non-negative ints")))?
        };
        return mask_from_runs(&runs, size.height, size.width).map_err(|err| PyValueError::new_err(format!("{what}: RLE: {err}")));
    }
    let (shape, mask) = read_array::<bool>(value, &format!("{what}: mask"), "H x W bool, or a COCO RLE dict")?;
    if shape != [h, w] {
        return Err(PyValueError::new_err(format!("{what}: mask has shape {} but the image is ({h}, {w})", shape_text(&shape))));
    }
    Ok(mask)
}

/// One detection dict: `category`, `mask`, optional `score` (default 1) and `bbox` (inclusive
/// `[x_min, y_min, x_max, y_max]` pixels; default the mask's tight box).
fn read_detection(value: &Bound<'_, PyAny>, size: ImageSize, index: usize) -> PyResult<Detection> {
    let what = format!("detections[{index}]");
    let dict = value.cast::<PyDict>().map_err(|_| PyTypeError::new_err(format!("{what} must be a dict with \"category\" and \"mask\"")))?;
    for key in dict.keys() {
        let key: String = key.extract().map_err(|_| PyTypeError::new_err(format!("{what}: keys must be strings")))?;
        if !["category", "mask", "score", "bbox"].contains(&key.as_str()) {
            return Err(PyValueError::new_err(format!("{what}: unknown key {key:?} (known: category, mask, score, bbox)")));
        }
    }
    let get = |key: &str| dict.get_item(key);
    let category = read_category(&get("category")?.ok_or_else(|| PyValueError::new_err(format!("{what} has no \"category\"")))?, &what)?;
    let mask = read_mask(&get("mask")?.ok_or_else(|| PyValueError::new_err(format!("{what} has no \"mask\"")))?, size, &what)?;
    let score = match get("score")? {
        Some(score) => score.extract::<f64>().map_err(|_| PyTypeError::new_err(format!("{what}: score must be a number")))?,
        None => 1.0,
    };
    if !(0.0..=1.0).contains(&score) {
        return Err(PyValueError::new_err(format!("{what}: score {score} is not in [0, 1]")));
    }
    let bbox = match get("bbox")? {
        Some(bbox) => {
            let b: [f64; 4] = bbox.extract().map_err(|_| PyTypeError::new_err(format!("{what}: bbox must be 4 numbers [x_min, y_min, x_max, y_max]")))?;
            if !(b.iter().all(|v| v.is_finite()) && b[0] <= b[2] && b[1] <= b[3]) {
                return Err(PyValueError::new_err(format!("{what}: bbox {b:?} is not [x_min, y_min, x_max, y_max] with finite min <= max")));
            }
            PixelBox { x_min: b[0], y_min: b[1], x_max: b[2], y_max: b[3] }
        }
        None => PixelBox::of_mask(&mask, size.width).ok_or_else(|| PyValueError::new_err(format!("{what}: the mask is empty and no bbox is given")))?,
    };
    Ok(Detection { category, score: score as f32, bbox, mask })
}

/// Sparse depth: an `N × 3` float64 array of `(u, v, depth_m)` points, or an `H × W` uint16
/// map in millimetres (0 = no reading).
fn read_sparse_depth(value: &Bound<'_, PyAny>, size: ImageSize) -> PyResult<SparseDepth> {
    let expected = "N x 3 float64 (u, v, depth_m) points, or H x W uint16 millimetres";
    if is_array_of::<u16>(value) {
        let (shape, mm) = read_array::<u16>(value, "sparse_depth", expected)?;
        if shape != [size.height as usize, size.width as usize] {
            return Err(PyValueError::new_err(format!("sparse_depth map has shape {} but the image is ({}, {})", shape_text(&shape), size.height, size.width)));
        }
        let map = image::ImageBuffer::from_raw(size.width, size.height, mm).ok_or_else(|| PyValueError::new_err("sparse_depth buffer does not match its shape"))?;
        return Ok(SparseDepth::MapMm(map));
    }
    let (shape, values) = read_array::<f64>(value, "sparse_depth", expected)?;
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!("sparse_depth points must have shape (N, 3): u, v, depth_m; got {}", shape_text(&shape))));
    }
    let points: Vec<SparseDepthPoint> = values.chunks_exact(3).map(|p| SparseDepthPoint { u: p[0], v: p[1], depth_m: p[2] }).collect();
    if let Some((i, p)) = points.iter().enumerate().find(|(_, p)| !(p.depth_m.is_finite() && p.depth_m > 0.0)) {
        return Err(PyValueError::new_err(format!("sparse_depth point {i}: depth_m {} must be finite and > 0", p.depth_m)));
    }
    Ok(SparseDepth::Points(points))
}

/// An observed depth map: `H × W` float32 metres, or uint16 millimetres (0 = no reading).
fn read_depth(value: &Bound<'_, PyAny>, size: ImageSize) -> PyResult<DepthMap> {
    let expected = "H x W float32 metres or uint16 millimetres";
    let (shape, depth_m) = if is_array_of::<u16>(value) {
        let (shape, mm) = read_array::<u16>(value, "depth", expected)?;
        (shape, mm.into_iter().map(|v| f32::from(v) / 1000.0).collect())
    } else {
        read_array::<f32>(value, "depth", expected)?
    };
    if shape != [size.height as usize, size.width as usize] {
        return Err(PyValueError::new_err(format!("depth has shape {} but the image is ({}, {})", shape_text(&shape), size.height, size.width)));
    }
    DepthMap::new(size, depth_m).map_err(|err| msos_error(&err))
}

/// ONNX Runtime and the networks, loaded once (see `msos.Predictor`).
#[pyclass(module = "msos._msos", name = "Predictor", frozen)]
struct Predictor {
    models: LoadedModels,
    detector_source: String,
}

/// What `Predictor.predict` hands back to the Python layer: the record's JSON text, per object
/// its mesh `(vertices, faces)` when it has a pose, and the rendered depth in millimetres.
type PredictOutput<'py> = (String, Vec<Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>>, Bound<'py, PyAny>);

#[pymethods]
impl Predictor {
    #[new]
    #[pyo3(signature = (models_dir, ort_lib=None, refine=true, detector=None, threads=None, device="cpu"))]
    fn new(
        py: Python<'_>,
        models_dir: PathBuf,
        ort_lib: Option<PathBuf>,
        refine: bool,
        detector: Option<PathBuf>,
        threads: Option<usize>,
        device: &str,
    ) -> PyResult<Self> {
        if threads == Some(0) {
            return Err(PyValueError::new_err("threads must be at least 1 (None: every core)"));
        }
        let device: Device = device.parse().map_err(|err: String| PyValueError::new_err(format!("device: {err}")))?;
        let asked_library = ort_lib.clone();
        let models = py
            .detach(|| {
                LoadedModels::load(&ModelsRequest {
                    runtime: &RuntimeConfig { library_path: ort_lib, threads, device },
                    dir: &models_dir,
                    refine,
                    detector: DetectorChoice::new(true, detector.as_deref()),
                })
            })
            .map_err(|err| msos_error(&err))?;
        // ONNX Runtime is loaded once per process: a later Predictor cannot change it, and says so
        // rather than run with other settings than it was asked for.
        let runtime = models.runtime;
        if let Some(threads) = threads.filter(|&t| t != runtime.threads()) {
            return Err(MsosError::new_err(format!(
                "threads={threads}: ONNX Runtime is already loaded in this process with {} threads, and one process has one runtime; leave threads=None or start another process",
                runtime.threads()
            )));
        }
        if runtime.device() != device {
            return Err(MsosError::new_err(format!(
                "device={device}: ONNX Runtime is already loaded in this process for {}, and one process has one runtime",
                runtime.device()
            )));
        }
        if let Some(wanted) = &asked_library {
            let wanted_file = if wanted.is_dir() { library_in_dir(wanted) } else { Some(wanted.clone()) };
            let same = |a: &PathBuf, b: &PathBuf| std::fs::canonicalize(a).ok() == std::fs::canonicalize(b).ok();
            if !wanted_file.as_ref().is_some_and(|file| same(file, &runtime.location().path)) {
                return Err(MsosError::new_err(format!(
                    "ort_lib={}: ONNX Runtime is already loaded in this process from {}, and one process has one runtime",
                    wanted.display(),
                    runtime.location().path.display()
                )));
            }
        }
        let detector_source = detector.map_or_else(|| "detector".to_owned(), |path| format!("detector:{}", path.display()));
        Ok(Self { models, detector_source })
    }

    /// The ONNX Runtime in use: `(library file, version, intra-op threads)`.
    #[getter]
    fn runtime(&self) -> (String, String, usize) {
        let runtime = self.models.runtime;
        (runtime.location().path.display().to_string(), runtime.version().to_owned(), runtime.threads())
    }

    /// Where the networks run: `cpu` or `cuda:N`.
    #[getter]
    fn device(&self) -> String {
        self.models.runtime.device().to_string()
    }

    #[pyo3(signature = (image, k, detections=None, sparse_depth=None, depth=None, seed=0, mirror_tta=false, score_threshold=None))]
    #[allow(clippy::too_many_arguments, reason = "one per keyword argument of the Python method")]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        detections: Option<&Bound<'py, PyAny>>,
        sparse_depth: Option<&Bound<'py, PyAny>>,
        depth: Option<&Bound<'py, PyAny>>,
        seed: u64,
        mirror_tta: bool,
        score_threshold: Option<f32>,
    ) -> PyResult<PredictOutput<'py>> {
        let total = Instant::now();
        if let Some(t) = score_threshold {
            check_score_threshold(t).map_err(PyValueError::new_err)?;
        }
        let rgb = image_argument(image)?;
        let size = ImageSize::new(rgb.width(), rgb.height());
        let intrinsics = read_k(k)?;
        let detections = match detections {
            None => None,
            Some(list) => {
                let list = list.cast::<PyList>().map_err(|_| PyTypeError::new_err("detections must be a list of dicts (or None: run the detector)"))?;
                Some(list.iter().enumerate().map(|(i, d)| read_detection(&d, size, i)).collect::<PyResult<Vec<_>>>()?)
            }
        };
        let given = detections.is_some();
        let sparse = sparse_depth.map(|s| read_sparse_depth(s, size)).transpose()?;
        let observed = depth.map(|d| read_depth(d, size)).transpose()?;
        let read_ms = total.elapsed().as_secs_f64() * 1e3;

        let run = py
            .detach(|| {
                predict_photo(
                    &self.models,
                    PhotoInputs {
                        rgb: &rgb,
                        intrinsics: &intrinsics,
                        detections,
                        sparse_depth: sparse.as_ref().map(|depth| SparseDepthInput { depth, name: "sparse_depth" }),
                        modes: PredictModes::from_maps(observed.as_ref(), None),
                        seed,
                        mirror_tta,
                        detector: DetectorConfig { score_threshold, ..DetectorConfig::default() },
                    },
                )
                .and_then(|run| {
                    let config = self.models.predict_config(seed);
                    scene_depth_mm(&run.prediction, &config.raster).map(|depth| (run, depth))
                })
            })
            .map_err(|err| msos_error(&err))?;
        let (run, depth_mm) = run;

        let info = RunInfo {
            image: "<array>".to_owned(),
            intrinsics_source: "given".to_owned(),
            warnings: Vec::new(),
            detections: if given { "given".to_owned() } else { self.detector_source.clone() },
            sparse_depth: sparse.as_ref().map(|_| "sparse_depth".to_owned()),
            observed_depth: observed.as_ref().map(|_| "depth".to_owned()),
            gt_nocs: None,
            seed,
            timings_ms: [("read_inputs", read_ms), ("detect", run.detect_ms), ("total", total.elapsed().as_secs_f64() * 1e3)]
                .into_iter()
                .map(|(k, v)| (k.to_owned(), v))
                .collect(),
        };
        let record = prediction_record(&run.prediction, &OutputNames { stem: "image".to_owned() }, &info);
        let mut value = serde_json::to_value(&record).map_err(|err| msos_error(&err))?;
        // No files were written: drop the record's file names.
        if let Some(map) = value.as_object_mut() {
            map.remove("outputs");
            for object in map.get_mut("objects").and_then(|o| o.as_array_mut()).into_iter().flatten() {
                object.as_object_mut().map(|o| o.remove("mesh_glb"));
            }
        }
        let meshes = run
            .prediction
            .objects
            .iter()
            .map(|object| match (&object.lift, object.is_ok()) {
                (Some(lift), true) => {
                    let mesh = &lift.mesh_in_camera;
                    let vertices: Vec<f64> = mesh.positions().iter().flat_map(|p| [p.x, p.y, p.z]).collect();
                    let faces: Vec<u32> = mesh.triangles().iter().flatten().copied().collect();
                    let vertices = Array2::from_shape_vec((mesh.positions().len(), 3), vertices).expect("3 coordinates per vertex");
                    let faces = Array2::from_shape_vec((mesh.triangles().len(), 3), faces).expect("3 indices per face");
                    Some((vertices.into_pyarray(py).into_any(), faces.into_pyarray(py).into_any()))
                }
                _ => None,
            })
            .collect();
        let depth = Array2::from_shape_vec((size.height as usize, size.width as usize), depth_mm.into_raw()).expect("depth of the image's size");
        Ok((value.to_string(), meshes, depth.into_pyarray(py).into_any()))
    }
}

fn iou_mode(iou: &str) -> PyResult<IouMode> {
    match iou {
        "legacy" => Ok(IouMode::Legacy),
        "aabb" => Ok(IouMode::Aabb),
        "oriented" => Ok(IouMode::Oriented),
        other => Err(PyValueError::new_err(format!("iou must be \"legacy\", \"aabb\" or \"oriented\", got {other:?}"))),
    }
}

/// The benchmark on result files (JSON Lines, merged as `msos eval FILE...` merges them):
/// `msos eval --json`'s output as JSON text.
#[pyfunction]
#[pyo3(signature = (paths, iou="legacy"))]
fn evaluate_files(py: Python<'_>, paths: Vec<PathBuf>, iou: &str) -> PyResult<String> {
    let mode = iou_mode(iou)?;
    py.detach(|| {
        let records = read_records(&paths)?;
        to_json(&evaluate_records(&records.records, &EvalConfig::with_mode(mode))?)
    })
    .map_err(|err| msos_error(&err))
}

/// The benchmark on records given as JSON texts, one image each (`msos eval`'s lines); errors
/// name `records:N` for `lines[N - 1]`.
#[pyfunction]
#[pyo3(signature = (lines, iou="legacy"))]
fn evaluate_lines(py: Python<'_>, lines: Vec<String>, iou: &str) -> PyResult<String> {
    let mode = iou_mode(iou)?;
    if let Some(i) = lines.iter().position(|line| line.trim().contains('\n')) {
        return Err(PyValueError::new_err(format!("records[{i}] holds a line break; give one record per string")));
    }
    py.detach(|| {
        let records = records_of_texts(&[(PathBuf::from("records"), lines.join("\n"))])?;
        to_json(&evaluate_records(&records.records, &EvalConfig::with_mode(mode))?)
    })
    .map_err(|err| msos_error(&err))
}

fn dataset_kind(layout: Option<&str>) -> PyResult<Option<DatasetKind>> {
    match layout {
        None => Ok(None),
        Some("synth") => Ok(Some(DatasetKind::Synth)),
        Some("camera25") => Ok(Some(DatasetKind::Camera25)),
        Some("real275") => Ok(Some(DatasetKind::Real275)),
        Some(other) => Err(PyValueError::new_err(format!("layout must be \"synth\", \"camera25\", \"real275\" or None (told by the folder), got {other:?}"))),
    }
}

/// An image file (PNG or JPEG) as `msos predict` reads it: upright (the EXIF orientation
/// applied), RGB, `H × W × 3` uint8.
#[pyfunction]
fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let photo = py.detach(|| read_photo_file(&path)).map_err(|err| msos_error(&err))?;
    let (w, h) = photo.rgb.dimensions();
    let rgb = Array3::from_shape_vec((h as usize, w as usize, 3), photo.rgb.into_raw()).expect("RGB of its size");
    Ok(rgb.into_pyarray(py).into_any())
}

/// The frame ids (`"scene/frame"`) of a split, in order.
#[pyfunction]
#[pyo3(signature = (root, split, layout=None))]
fn list_frames(root: PathBuf, split: &str, layout: Option<&str>) -> PyResult<Vec<String>> {
    let spec = DatasetSpec::open(&root, split, dataset_kind(layout)?).map_err(|err| msos_error(&err))?;
    let frames = list_dataset_frames(&spec).map_err(|err| msos_error(&err))?;
    Ok(frames.iter().map(FrameId::to_string).collect())
}

/// One frame of a NOCS-layout split as a dict of numpy arrays (see `msos.read_frame`).
#[pyfunction]
#[pyo3(signature = (root, split, frame_id, layout=None))]
fn read_frame<'py>(py: Python<'py>, root: PathBuf, split: &str, frame_id: &str, layout: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let Some((scene, frame)) = frame_id.split_once('/').filter(|(s, f)| !s.is_empty() && !f.is_empty() && !f.contains('/')) else {
        return Err(PyValueError::new_err(format!("frame_id must be \"scene/frame\" (e.g. \"scene_1/0000\" or \"00000/0000\"), got {frame_id:?}")));
    };
    let id = FrameId { scene: scene.to_owned(), frame: frame.to_owned() };
    let kind = dataset_kind(layout)?;
    let frame = py
        .detach(|| {
            let spec = DatasetSpec::open(&root, split, kind)?;
            read_dataset_frame(&spec, &id, &ReadOptions::default()).map(|frame| (spec.kind, frame))
        })
        .map_err(|err| msos_error(&err))?;
    let (kind, frame) = frame;
    let (w, h) = frame.color.dimensions();
    let (w, h) = (w as usize, h as usize);
    let out = PyDict::new(py);
    out.set_item("id", frame.id.to_string())?;
    out.set_item("layout", serde_json::to_value(kind).ok().and_then(|v| v.as_str().map(str::to_owned)))?;
    out.set_item("K", frame.intrinsics.matrix().transpose().as_slice().chunks(3).map(<[f64]>::to_vec).collect::<Vec<_>>())?;
    out.set_item("color", Array3::from_shape_vec((h, w, 3), frame.color.into_raw()).expect("RGB of its size").into_pyarray(py))?;
    out.set_item("mask", Array2::from_shape_vec((h, w), frame.mask.into_raw()).expect("mask of its size").into_pyarray(py))?;
    let coord = frame.coord.map(|c| Array3::from_shape_vec((h, w, 3), c.into_raw()).expect("coord of its size").into_pyarray(py));
    out.set_item("coord", coord)?;
    let depth = frame.depth.map(|d| Array2::from_shape_vec((h, w), d.depth_mm.into_raw()).expect("depth of its size").into_pyarray(py));
    out.set_item("depth_mm", depth)?;
    let instances = PyList::empty(py);
    for instance in &frame.instances {
        let item = PyDict::new(py);
        item.set_item("instance_id", instance.instance_id)?;
        item.set_item("class_name", instance.category.name())?;
        item.set_item("class_id", instance.category.class_id())?;
        item.set_item("model", &instance.model)?;
        item.set_item("pixel_count", instance.pixel_count)?;
        item.set_item("RT", instance.gt.as_ref().map(|g| g.rt.iter().map(|row| row.to_vec()).collect::<Vec<_>>()))?;
        item.set_item("scales", instance.gt.as_ref().map(|g| g.scales.to_vec()))?;
        item.set_item("handle_visible", instance.gt.as_ref().map(|g| g.handle_visible))?;
        instances.append(item)?;
    }
    out.set_item("instances", instances)?;
    Ok(out)
}

#[pymodule]
fn _msos(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add("MsosError", module.py().get_type::<MsosError>())?;
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    module.add_class::<Predictor>()?;
    module.add_function(wrap_pyfunction!(evaluate_files, module)?)?;
    module.add_function(wrap_pyfunction!(evaluate_lines, module)?)?;
    module.add_function(wrap_pyfunction!(read_image, module)?)?;
    module.add_function(wrap_pyfunction!(list_frames, module)?)?;
    module.add_function(wrap_pyfunction!(read_frame, module)?)?;
    Ok(())
}
