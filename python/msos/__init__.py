"""msos: metric-scale object shape and pose from one RGB image (MSOS, RA-L 2021), from Python.

The same pipeline as the ``msos`` command-line tool (the Rust library, called through PyO3):
for every bottle, bowl, camera, can, laptop and mug in an image, its metric mesh, 6D pose and
size, from RGB alone or with one depth reading per object (RGB-OD).

    >>> import msos, numpy as np
    >>> predictor = msos.Predictor()                 # ONNX Runtime and the shipped models, once
    >>> result = predictor.predict(rgb, K)           # rgb: H x W x 3 uint8, K: 3 x 3
    >>> for obj in result.objects:
    ...     print(obj.class_name, obj.status, obj.RT, obj.size_m)

Units and frames are the CLI's: metres, the OpenCV camera frame (x right, y down, z forward),
``RT`` = camera_from_object ``[[s R, t], [0, 0, 0, 1]]`` as the NOCS benchmark takes it.
Errors of the library raise :class:`MsosError` with the whole cause chain; bad arguments raise
``TypeError`` or ``ValueError`` naming the argument.
"""

from __future__ import annotations

import importlib.util
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _msos
from ._msos import MsosError, __version__

__all__ = [
    "MsosError",
    "Predictor",
    "Prediction",
    "PredictedObject",
    "evaluate",
    "read_image",
    "read_frame",
    "list_frames",
    "default_models_dir",
    "__version__",
]

PathLike = Union[str, "os.PathLike[str]"]

#: The environment variable that names a models folder (as for the CLI).
MODELS_ENV_VAR = "MSOS_MODELS"


def default_models_dir() -> Path:
    """The models folder a :class:`Predictor` loads without ``models_dir``.

    ``$MSOS_MODELS`` when set, else the models shipped inside this package (``msos/models``).
    """
    value = os.environ.get(MODELS_ENV_VAR)
    if value:
        return Path(value)
    packaged = Path(__file__).resolve().parent / "models"
    if (packaged / "msos.onnx").is_file():
        return packaged
    raise MsosError(
        f"no models folder: {packaged} holds no msos.onnx (a build without the models?) and "
        f"${MODELS_ENV_VAR} is not set; pass models_dir= or set {MODELS_ENV_VAR}"
    )


def _onnxruntime_library() -> Optional[str]:
    """The capi folder of the installed ``onnxruntime`` package (its shared library), found
    without importing it; ``None`` when ``ORT_DYLIB_PATH`` is set or the package is missing
    (the Rust side then searches as the CLI does, and says where it looked)."""
    if os.environ.get("ORT_DYLIB_PATH"):
        return None
    spec = importlib.util.find_spec("onnxruntime")
    if spec is None or not spec.submodule_search_locations:
        return None
    for location in spec.submodule_search_locations:
        capi = Path(location) / "capi"
        if any(capi.glob("libonnxruntime.so*")) or any(capi.glob("libonnxruntime*.dylib")):
            return str(capi)
    return None


@dataclass(frozen=True)
class PredictedObject:
    """One detection and what the pipeline found for it.

    ``status`` is ``"ok"`` or ``"failed"``; a failed object has ``failed_stage`` and ``reason``
    and no pose (``RT``, ``size_m``, the mesh are ``None``), never a made-up one.
    """

    #: Position in the detections (given or detected).
    index: int
    #: ``bottle``, ``bowl``, ``camera``, ``can``, ``laptop`` or ``mug``.
    class_name: str
    #: NOCS class id 1..6 (the order above).
    class_id: int
    score: float
    #: Inclusive pixel box ``[x_min, y_min, x_max, y_max]`` (pixel centres at integers).
    box: tuple
    mask_area_px: int
    status: str
    failed_stage: Optional[str]
    reason: Optional[str]
    #: 4 x 4 camera_from_object ``[[s R, t], [0, 0, 0, 1]]`` (metres), the benchmark's ``RT``.
    RT: Optional[np.ndarray]
    #: Box extents in the normalised object frame (metric box = ``scale_m * scales``).
    scales: Optional[np.ndarray]
    #: Metric box extents (x, y, z), metres.
    size_m: Optional[np.ndarray]
    #: Centre depth Z, metres (after RGB-OD when it was applied).
    Z_m: Optional[float]
    #: Radius R (half the metric box diagonal), metres.
    R_m: Optional[float]
    #: Mesh vertices in the camera frame, metres, ``(N, 3)`` float64.
    vertices: Optional[np.ndarray]
    #: Triangles, ``(M, 3)`` uint32 indices into ``vertices``, counter-clockwise seen from outside.
    faces: Optional[np.ndarray]
    #: What RGB-OD did (``requested``, ``applied``, ``reason``, depths before/after, ...).
    rgb_od: dict
    #: The object's entry of the CLI's ``STEM.json`` (every key; schema ``msos.prediction/1``).
    record: dict

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass(frozen=True)
class Prediction:
    """The result for one image."""

    objects: list
    #: The ok objects' meshes rendered together, ``(H, W)`` uint16 millimetres, 0 = no object
    #: (the CLI's ``STEM_depth.png``).
    depth_mm: np.ndarray
    #: The CLI's ``STEM.json`` record, less its file names (``outputs``, ``mesh_glb``).
    record: dict


def _optional_array(value: Any, shape: Optional[tuple] = None) -> Optional[np.ndarray]:
    if value is None:
        return None
    array = np.asarray(value, dtype=np.float64)
    return array.reshape(shape) if shape else array


def _object(record: dict, mesh: Optional[tuple]) -> PredictedObject:
    vertices, faces = mesh if mesh is not None else (None, None)
    return PredictedObject(
        index=record["index"],
        class_name=record["category"],
        class_id=record["class_id"],
        score=record["score"],
        box=tuple(record["bbox"]),
        mask_area_px=record["mask_area_px"],
        status=record["status"],
        failed_stage=record["failed_stage"],
        reason=record["reason"],
        RT=_optional_array(record["RT"]),
        scales=_optional_array(record["scales"]),
        size_m=_optional_array(record["size_m"]),
        Z_m=record["depth_m"],
        R_m=record["radius_m"],
        vertices=vertices,
        faces=faces,
        rgb_od=record["rgb_od"],
        record=record,
    )


def _sparse_depth_argument(sparse_depth: Any) -> Optional[np.ndarray]:
    """Points (a list of ``{"u", "v", "depth_m"}`` dicts or ``(u, v, depth_m)`` rows) → an
    ``(N, 3)`` float64 array; an array is passed on as it is (checked by the Rust side)."""
    if sparse_depth is None or isinstance(sparse_depth, np.ndarray):
        return sparse_depth
    rows = []
    for i, point in enumerate(sparse_depth):
        if isinstance(point, Mapping):
            try:
                rows.append((point["u"], point["v"], point["depth_m"]))
            except KeyError as missing:
                raise ValueError(f"sparse_depth[{i}] has no {missing} (points are {{'u', 'v', 'depth_m'}})") from None
        else:
            rows.append(tuple(point))
    try:
        return np.asarray(rows, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError) as err:
        raise TypeError(f"sparse_depth points must be (u, v, depth_m) numbers: {err}") from None


class Predictor:
    """ONNX Runtime and the networks, loaded once; :meth:`predict` runs the pipeline on an image.

    Args:
        models_dir: folder with ``msos.onnx``, ``nocs.onnx``, ``refine.onnx`` and
            ``detector.onnx`` (default: :func:`default_models_dir`). Every model's I/O contract
            is checked at load; a model of another contract version raises :class:`MsosError`
            naming it.
        device: ``"cpu"`` (default), or ``"cuda"`` / ``"cuda:N"``: ONNX Runtime's CUDA
            execution provider, which needs the ``onnxruntime-gpu`` package (instead of
            ``onnxruntime``) and the NVIDIA driver with the CUDA and cuDNN libraries it was built
            for. A device that cannot run the networks raises :class:`MsosError` naming what is
            missing; msos never falls back to the CPU silently.
        refine: run the graph-conv refinement of the meshes (``refine.onnx``), as the CLI does.
        detector: a detector file instead of the folder's ``detector.onnx`` (e.g.
            ``models/detector1/detector.onnx``, the first detector).
        ort_lib: the ONNX Runtime library file or folder (default: the installed
            ``onnxruntime`` package's, or ``ORT_DYLIB_PATH``).
        threads: ONNX Runtime's intra-op threads (default: every core). The runtime is
            process-wide: once a Predictor has loaded it, asking for other ``threads`` or
            another ``ort_lib`` raises :class:`MsosError` instead of being ignored.
    """

    def __init__(
        self,
        models_dir: Optional[PathLike] = None,
        device: str = "cpu",
        *,
        refine: bool = True,
        detector: Optional[PathLike] = None,
        ort_lib: Optional[PathLike] = None,
        threads: Optional[int] = None,
    ) -> None:
        if not isinstance(device, str):
            raise TypeError(f"device must be a string such as 'cpu' or 'cuda:0', got {type(device).__name__}")
        self.models_dir = Path(models_dir) if models_dir is not None else default_models_dir()
        library = str(ort_lib) if ort_lib is not None else _onnxruntime_library()
        self._inner = _msos.Predictor(
            str(self.models_dir),
            ort_lib=library,
            refine=bool(refine),
            detector=None if detector is None else str(detector),
            threads=threads,
            device=device,
        )
        #: ``"cpu"`` or ``"cuda:N"``.
        self.device = self._inner.device

    @property
    def runtime(self) -> tuple:
        """``(library file, version, intra-op threads)`` of the ONNX Runtime in use."""
        return self._inner.runtime

    def predict(
        self,
        image: np.ndarray,
        K: Any,
        detections: Optional[Sequence[Mapping[str, Any]]] = None,
        sparse_depth: Any = None,
        depth: Optional[np.ndarray] = None,
        *,
        seed: int = 0,
        mirror_tta: bool = False,
        score_threshold: Optional[float] = None,
    ) -> Prediction:
        """Runs the pipeline on one image. The GIL is released while it runs.

        Args:
            image: ``(H, W, 3)`` uint8 RGB.
            K: 3 x 3 pinhole matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, pixels, for this
                image's size (metric sizes and depths follow the focal length).
            detections: ``None`` runs the detector; else a list of dicts with ``category``
                (a name, ``"cup"``, or a NOCS class id 1..6), ``mask`` (``(H, W)`` bool, or a
                COCO RLE ``{"size": [H, W], "counts": str | list}``), optional ``score``
                (default 1) and ``bbox`` (inclusive ``[x_min, y_min, x_max, y_max]``; default
                the mask's box).
            sparse_depth: RGB-OD: points as ``[{"u", "v", "depth_m"}, ...]``, ``(u, v, depth_m)``
                rows or an ``(N, 3)`` float64 array (each goes to the mask that holds its pixel;
                one in no mask is an error), or an ``(H, W)`` uint16 depth map in millimetres
                (0 = no reading; each object takes the reading nearest its mask's centroid).
            depth: an observed ``(H, W)`` depth map (float32 metres or uint16 millimetres): the
                pose is solved against it instead of the rendered mesh depth (RGB-D NOCS).
            seed: seed of the RANSAC draws (same seed, same result).
            mirror_tta: run the MSOS network on each crop and its mirror image and average the
                two answers (``msos predict --mirror-tta``; the network runs on twice the crops).
            score_threshold: with ``detections=None``, keep the detector's objects scoring at
                least this (0..1; ``None``: the model's own threshold, 0.45 for the shipped
                detector; ``msos predict --score-threshold``). Outside ``[0, 1]``, or given with
                ``detections``: ValueError.
        """
        if not isinstance(K, np.ndarray) or K.dtype != np.float64:
            try:
                K = np.asarray(K, dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise TypeError(f"K must be a 3 x 3 array of numbers: {err}") from None
        if detections is not None and score_threshold is not None:
            raise ValueError("score_threshold applies to the detector's objects: give it with detections=None")
        if isinstance(detections, tuple):
            detections = list(detections)
        if isinstance(depth, np.ndarray) and depth.dtype in (np.float64, np.float16):
            depth = depth.astype(np.float32)
        text, meshes, depth_mm = self._inner.predict(
            image, K, detections, _sparse_depth_argument(sparse_depth), depth, seed=int(seed), mirror_tta=bool(mirror_tta),
            score_threshold=None if score_threshold is None else float(score_threshold),
        )
        record = json.loads(text)
        objects = [_object(o, mesh) for o, mesh in zip(record["objects"], meshes)]
        return Prediction(objects=objects, depth_mm=depth_mm, record=record)


def _record_lines(records: Iterable[Any]) -> list:
    lines = []
    for i, record in enumerate(records):
        if isinstance(record, str):
            lines.append(record)
        elif isinstance(record, Mapping):
            lines.append(json.dumps(record, default=_json_default))
        else:
            raise TypeError(f"records[{i}] must be a dict (one image's record) or its JSON text, got {type(record).__name__}")
    return lines


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def evaluate(records: Union[PathLike, Iterable[Union[Mapping[str, Any], str]]], iou: str = "legacy") -> dict:
    """The NOCS pose and size benchmark, the same numbers as ``msos eval --json``.

    Args:
        records: one image per record, ``msos eval``'s input (``image_id``, ``gt_class_ids``,
            ``gt_RTs``, ``gt_scales``, ``gt_handle_visibility``, ``pred_class_ids``,
            ``pred_scores``, ``pred_RTs``, ``pred_scales``; numpy arrays allowed): dicts or
            their JSON texts (errors name ``records:N`` for ``records[N - 1]``); or the path
            of a JSON Lines file (``str`` or ``Path``), or a list of ``Path`` objects (shards,
            merged as ``msos eval a.jsonl b.jsonl``). An image id given twice is an error.
        iou: ``"legacy"`` (the published NOCS/SPD code, for comparing with papers of
            2019-2021), ``"aabb"`` or ``"oriented"``.

    Returns:
        The APs per class and their mean at every threshold, as ``msos eval --json`` writes them.
    """
    if isinstance(records, (str, os.PathLike)):
        return json.loads(_msos.evaluate_files([str(records)], iou))
    if isinstance(records, (list, tuple)) and records and all(isinstance(r, os.PathLike) for r in records):
        return json.loads(_msos.evaluate_files([str(r) for r in records], iou))
    return json.loads(_msos.evaluate_lines(_record_lines(records), iou))


def read_image(path: PathLike) -> np.ndarray:
    """An image file (PNG or JPEG) as ``msos predict`` reads it: ``(H, W, 3)`` uint8 RGB,
    upright (a phone photo's EXIF orientation applied)."""
    return _msos.read_image(str(path))


def list_frames(root: PathLike, split: str, layout: Optional[str] = None) -> list:
    """The frame ids (``"scene/frame"``) of a split of a NOCS-layout data set, in order.

    ``layout``: ``"synth"`` (``msos synth`` output), ``"camera25"``, ``"real275"``, or ``None``
    to tell it from the folder (as ``msos batch`` does).
    """
    return _msos.list_frames(str(root), split, layout)


def read_frame(root: PathLike, split: str, frame_id: str, layout: Optional[str] = None) -> dict:
    """One frame of a NOCS-layout split (``msos synth`` output, CAMERA25 or REAL275).

    Returns a dict: ``id``, ``layout``, ``K`` (3 x 3), ``color`` (H x W x 3 uint8), ``mask``
    (H x W uint8 instance ids, 255 = background), ``coord`` (H x W x 3 uint8 NOCS colours, or
    ``None``), ``depth_mm`` (H x W uint16, or ``None``), ``instances`` (per instance in the mask:
    ``instance_id``, ``class_name``, ``class_id``, ``model``, ``pixel_count``, and with GT poses
    ``RT`` (4 x 4), ``scales`` (3,), ``handle_visible``).
    """
    frame = _msos.read_frame(str(root), split, frame_id, layout)
    frame["K"] = np.asarray(frame["K"], dtype=np.float64)
    for instance in frame["instances"]:
        instance["RT"] = _optional_array(instance["RT"])
        instance["scales"] = _optional_array(instance["scales"])
    return frame
