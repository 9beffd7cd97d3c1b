"""Type stubs of ``msos._msos``, the compiled layer (python/src/lib.rs).

Use the public API in ``msos`` (``msos.Predictor``, ``msos.evaluate``, ``msos.read_frame``, ...):
it finds the models and ONNX Runtime and turns these raw results into typed objects. Every
function here checks its arguments (``TypeError`` for a wrong type or dtype, ``ValueError`` for
a wrong shape or value, both naming the argument) and raises :class:`MsosError` for errors of
the library, with the whole cause chain in the message.
"""

from typing import Optional

import numpy as np
import numpy.typing as npt

__version__: str

class MsosError(RuntimeError):
    """An error of the msos library (a model that breaks its contract, a file that cannot be
    read, sparse depth that fits no object, ...); the message holds the whole cause chain."""

class Predictor:
    """ONNX Runtime and the networks of a models folder, loaded once; every contract is
    checked at load."""

    def __new__(
        cls,
        models_dir: str,
        ort_lib: Optional[str] = None,
        refine: bool = True,
        detector: Optional[str] = None,
        threads: Optional[int] = None,
        device: str = "cpu",
    ) -> "Predictor":
        """Loads ONNX Runtime (``ort_lib``: a library file or folder; ``None``: ``ORT_DYLIB_PATH``,
        a project ``.ort/``, a python3 ``onnxruntime`` package) and ``models_dir``'s
        ``msos.onnx``, ``nocs.onnx``, ``refine.onnx`` (when ``refine``) and ``detector.onnx``
        (or the file ``detector``). ``threads``: ONNX Runtime's intra-op threads. The runtime is
        process-wide: once loaded, asking for other ``threads`` or another ``ort_lib`` raises
        :class:`MsosError` (never runs with other settings than asked). ``device``: ``"cpu"``,
        ``"cuda"`` or ``"cuda:N"`` (``ValueError`` otherwise; :class:`MsosError` when ONNX
        Runtime cannot run CUDA, naming the missing provider or library). The GIL is released
        while loading."""

    @property
    def device(self) -> str:
        """``"cpu"`` or ``"cuda:N"``."""

    @property
    def runtime(self) -> tuple[str, str, int]:
        """``(library file, version, intra-op threads)`` of the loaded ONNX Runtime."""

    def predict(
        self,
        image: npt.NDArray[np.uint8],
        k: npt.NDArray[np.float64],
        detections: Optional[list[dict]] = None,
        sparse_depth: Optional[np.ndarray] = None,
        depth: Optional[np.ndarray] = None,
        seed: int = 0,
        mirror_tta: bool = False,
        score_threshold: Optional[float] = None,
    ) -> tuple[str, list[Optional[tuple[npt.NDArray[np.float64], npt.NDArray[np.uint32]]]], npt.NDArray[np.uint16]]:
        """Runs the pipeline on one image, with the GIL released.

        ``image``: ``(H, W, 3)`` uint8 RGB (any strides). ``k``: ``(3, 3)`` float64
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, finite. ``detections``: ``None`` (run the
        detector) or dicts with ``category`` (name or NOCS id), ``mask`` (``(H, W)`` bool or a COCO
        RLE dict), optional ``score`` in [0, 1] and ``bbox`` (inclusive pixels). ``sparse_depth``:
        ``(N, 3)`` float64 ``(u, v, depth_m)`` points or an ``(H, W)`` uint16 map in mm.
        ``depth``: an observed ``(H, W)`` float32 (metres) or uint16 (mm) map.

        Returns the record as JSON text (``STEM.json``'s schema, less ``outputs`` and
        ``mesh_glb``), per object ``(vertices (N, 3) float64 metres in the camera frame, faces
        (M, 3) uint32)`` or ``None`` when it has no pose, and the ok objects' rendered depth
        ``(H, W)`` uint16 mm."""

def evaluate_files(paths: list[str], iou: str = "legacy") -> str:
    """``msos eval --iou IOU --json``'s output (JSON text) for these JSON Lines files, merged.
    ``iou``: ``"legacy"``, ``"aabb"`` or ``"oriented"``."""

def evaluate_lines(lines: list[str], iou: str = "legacy") -> str:
    """As :func:`evaluate_files` for records given as JSON texts, one image each; errors say
    ``records:N`` for ``lines[N - 1]``."""

def read_image(path: str) -> npt.NDArray[np.uint8]:
    """A PNG or JPEG file as ``msos predict`` reads it: ``(H, W, 3)`` uint8, EXIF orientation
    applied."""

def list_frames(root: str, split: str, layout: Optional[str] = None) -> list[str]:
    """The ``"scene/frame"`` ids of a split; ``layout``: ``"synth"``, ``"camera25"``,
    ``"real275"`` or ``None`` (told by the folder)."""

def read_frame(root: str, split: str, frame_id: str, layout: Optional[str] = None) -> dict:
    """One frame of a split: ``id``, ``layout``, ``K`` (rows), ``color``, ``mask``, ``coord``,
    ``depth_mm`` (numpy arrays; ``coord`` and ``depth_mm`` may be ``None``) and ``instances``
    (``instance_id``, ``class_name``, ``class_id``, ``model``, ``pixel_count``, ``RT``,
    ``scales``, ``handle_visible``; the last three ``None`` without GT)."""
