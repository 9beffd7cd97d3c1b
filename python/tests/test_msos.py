"""Tests of the Python package against the CLI it wraps (run by scripts/test_python.sh).

The CLI binary comes from $MSOS_BIN (default: target/debug/msos of this checkout); the example
scene and the evaluation fixtures from the checkout. Pillow reads the CLI's PNGs and trimesh its
.glb files: readers independent of msos.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

import msos

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "scene"
EVAL_DATA = REPO / "tests" / "data" / "eval"
# OpenCV camera axes (the meshes) → glTF's (the .glb's root node turns them).
GLTF_FROM_CAMERA = np.diag([1.0, -1.0, -1.0])


def msos_bin() -> Path:
    path = Path(os.environ.get("MSOS_BIN", REPO / "target" / "debug" / "msos"))
    if not path.is_file():
        pytest.fail(f"the msos CLI is not at {path}; build it (cargo build) or set MSOS_BIN")
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    done = subprocess.run([str(msos_bin()), *args], capture_output=True, text=True)
    assert done.returncode == 0, f"msos {' '.join(args)} failed ({done.returncode}):\n{done.stderr}"
    return done


def example_k() -> np.ndarray:
    k = json.loads((EXAMPLE / "K.json").read_text())
    return np.array([[k["fx"], 0.0, k["cx"]], [0.0, k["fy"], k["cy"]], [0.0, 0.0, 1.0]])


def example_detections() -> list:
    detections = []
    for d in json.loads((EXAMPLE / "detections.json").read_text())["detections"]:
        mask = np.asarray(Image.open(EXAMPLE / d["mask"]))
        mask = mask[..., 0] if mask.ndim == 3 else mask
        detections.append({"category": d["category"], "score": d["score"], "bbox": d["bbox"], "mask": mask > 0})
    return detections


def example_points() -> list:
    return json.loads((EXAMPLE / "sparse_depth.json").read_text())["points"]


@pytest.fixture(scope="session")
def predictor() -> msos.Predictor:
    return msos.Predictor()


@pytest.fixture(scope="session")
def image() -> np.ndarray:
    return msos.read_image(EXAMPLE / "color.png")


@pytest.fixture(scope="session")
def cli_rgbod(tmp_path_factory) -> Path:
    """The README's example run: given detections, RGB-OD."""
    out = tmp_path_factory.mktemp("cli_rgbod")
    run_cli("predict", str(EXAMPLE / "color.png"), "--intrinsics", str(EXAMPLE / "K.json"),
            "--detections", str(EXAMPLE / "detections.json"), "--sparse-depth", str(EXAMPLE / "sparse_depth.json"),
            "--out", str(out), "--no-html")
    return out


@pytest.fixture(scope="session")
def cli_detector(tmp_path_factory) -> Path:
    """The shipped detector, RGB only."""
    out = tmp_path_factory.mktemp("cli_detector")
    run_cli("predict", str(EXAMPLE / "color.png"), "--intrinsics", str(EXAMPLE / "K.json"), "--out", str(out), "--no-html")
    return out


POSE_KEYS = ["RT", "scales", "size_m", "depth_m", "radius_m", "center_m", "network_depth_m", "network_radius_m", "z_noce", "r_norm"]


def assert_same_objects(prediction: msos.Prediction, cli_json: dict) -> None:
    assert len(prediction.objects) == len(cli_json["objects"]) > 0
    for ours, theirs in zip(prediction.objects, cli_json["objects"]):
        assert (ours.index, ours.class_name, ours.class_id, ours.status) == (theirs["index"], theirs["category"], theirs["class_id"], theirs["status"])
        assert ours.box == tuple(theirs["bbox"]) and ours.mask_area_px == theirs["mask_area_px"]
        for key in POSE_KEYS:
            if theirs[key] is None:
                assert ours.record[key] is None, key
            else:
                np.testing.assert_allclose(ours.record[key], theirs[key], rtol=0, atol=1e-9, err_msg=f"object {ours.index} {key}")
        rotation = theirs["camera_from_object"]
        if rotation is not None:
            np.testing.assert_allclose(ours.record["camera_from_object"]["rotation"], rotation["rotation"], rtol=0, atol=1e-9)
        assert ours.rgb_od == theirs["rgb_od"]
    # The typed fields are the record's.
    for obj in prediction.objects:
        if obj.ok:
            np.testing.assert_array_equal(obj.RT, np.array(obj.record["RT"]))
            assert obj.RT.shape == (4, 4) and obj.size_m.shape == (3,) and obj.scales.shape == (3,)
            assert (obj.Z_m, obj.R_m) == (obj.record["depth_m"], obj.record["radius_m"])


def test_predict_rgbod_equals_the_cli(predictor, image, cli_rgbod):
    result = predictor.predict(image, example_k(), example_detections(), example_points())
    cli_json = json.loads((cli_rgbod / "color.json").read_text())
    assert_same_objects(result, cli_json)
    assert all(o.ok for o in result.objects) and all(o.rgb_od["applied"] for o in result.objects)
    depth_png = np.asarray(Image.open(cli_rgbod / "color_depth.png")).astype(np.uint16)
    assert result.depth_mm.dtype == np.uint16 and result.depth_mm.shape == image.shape[:2]
    np.testing.assert_array_equal(result.depth_mm, depth_png)
    assert result.record["schema"] == cli_json["schema"] and "outputs" not in result.record


def test_predict_with_the_detector_equals_the_cli(predictor, image, cli_detector):
    result = predictor.predict(image, example_k())
    assert_same_objects(result, json.loads((cli_detector / "color.json").read_text()))
    assert result.record["detections"] == "detector"


def test_a_score_threshold_keeps_the_detections_above_it(predictor, image):
    default = predictor.predict(image, example_k())
    scores = sorted(o.score for o in default.objects)
    assert len(scores) >= 2, scores
    # Halfway between two of the default run's scores: the objects above it, no other.
    cut = (scores[0] + scores[1]) / 2
    strict = predictor.predict(image, example_k(), score_threshold=cut)
    assert sorted(o.score for o in strict.objects) == scores[1:]
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="score threshold must be in"):
            predictor.predict(image, example_k(), score_threshold=bad)
    with pytest.raises(ValueError, match="give it with detections=None"):
        predictor.predict(image, example_k(), example_detections(), score_threshold=0.5)


def test_detections_as_coco_rle_equal_bool_masks(predictor, image):
    detections = example_detections()
    as_rle = []
    for d in detections:
        runs, value, count = [], False, 0
        for pixel in d["mask"].flatten(order="F"):  # COCO RLE runs go down the columns
            if pixel != value:
                runs.append(count)
                value, count = pixel, 0
            count += 1
        runs.append(count)
        as_rle.append({**d, "mask": {"size": list(d["mask"].shape), "counts": runs}})
    a = predictor.predict(image, example_k(), detections, seed=3)
    b = predictor.predict(image, example_k(), as_rle, seed=3)
    for x, y in zip(a.objects, b.objects):
        np.testing.assert_array_equal(x.RT, y.RT)


def test_meshes_match_the_cli_glb_and_round_trip_into_trimesh(predictor, image, cli_rgbod):
    result = predictor.predict(image, example_k(), example_detections(), example_points())
    for obj in result.objects:
        assert obj.vertices.dtype == np.float64 and obj.vertices.shape[1] == 3
        assert obj.faces.dtype == np.uint32 and obj.faces.shape[1] == 3 and obj.faces.max() < len(obj.vertices)
        # The CLI's .glb of the same object, read by trimesh (float32, glTF axes).
        glb = trimesh.load(cli_rgbod / f"color_obj{obj.index}.glb", force="mesh")
        np.testing.assert_allclose(glb.vertices, obj.vertices @ GLTF_FROM_CAMERA, atol=1e-6)
        np.testing.assert_array_equal(glb.faces, obj.faces)
        # Into trimesh and back out through a file format.
        mesh = trimesh.Trimesh(obj.vertices, obj.faces, process=False)
        assert mesh.volume > 0, f"object {obj.index}: faces wound inwards"
        back = trimesh.load(trimesh.util.wrap_as_stream(mesh.export(file_type="ply")), file_type="ply", process=False)
        np.testing.assert_array_equal(back.faces, obj.faces)
        np.testing.assert_allclose(back.vertices, obj.vertices, atol=1e-12)
        # The mesh sits where the pose says: its centre near RT's translation, its extent ~ the size.
        centre = (mesh.bounds[0] + mesh.bounds[1]) / 2
        assert np.linalg.norm(centre - obj.RT[:3, 3]) < 0.25 * obj.R_m * 2


def test_the_same_seed_gives_the_same_result_and_failed_objects_have_no_pose(predictor, image):
    detections = example_detections()
    tiny = np.zeros(image.shape[:2], dtype=bool)
    tiny[10:12, 10:12] = True
    detections.append({"category": "mug", "mask": tiny})
    a = predictor.predict(image, example_k(), detections, seed=7)
    b = predictor.predict(image, example_k(), detections, seed=7)
    for x, y in zip(a.objects[:-1], b.objects[:-1]):
        np.testing.assert_array_equal(x.RT, y.RT)
    failed = a.objects[-1]
    assert failed.status == "failed" and failed.failed_stage == "input" and "pixels" in failed.reason
    assert failed.RT is None and failed.vertices is None and failed.size_m is None


def test_mirror_tta_runs_the_msos_network_on_the_mirrored_crops_too(predictor, image):
    detections = example_detections()
    plain = predictor.predict(image, example_k(), detections, seed=7)
    tta = predictor.predict(image, example_k(), detections, seed=7, mirror_tta=True)
    assert len(tta.objects) == len(plain.objects)
    for p, t in zip(plain.objects, tta.objects):
        assert t.status == "ok" and np.all(np.isfinite(t.RT))
        # The network's depth is the geometric mean with the mirrored crop's: close, not equal.
        zp, zt = p.record["network_depth_m"], t.record["network_depth_m"]
        assert zp != zt and abs(zt / zp - 1) < 0.3
    again = predictor.predict(image, example_k(), detections, seed=7, mirror_tta=True)
    for a, t in zip(again.objects, tta.objects):
        np.testing.assert_array_equal(a.RT, t.RT)


def test_observed_depth_mode(predictor, image, cli_rgbod):
    depth = np.asarray(Image.open(cli_rgbod / "color_depth.png")).astype(np.uint16)
    result = predictor.predict(image, example_k(), example_detections(), depth=depth)
    assert result.record["depth_source"] == "observed"
    as_metres = predictor.predict(image, example_k(), example_detections(), depth=depth.astype(np.float32) / 1000)
    for x, y in zip(result.objects, as_metres.objects):
        assert x.ok and y.ok
        np.testing.assert_allclose(x.RT, y.RT, atol=1e-6)


def test_sparse_depth_as_a_map_and_as_an_array(predictor, image):
    points = example_points()
    as_array = np.array([[p["u"], p["v"], p["depth_m"]] for p in points])
    a = predictor.predict(image, example_k(), example_detections(), points)
    b = predictor.predict(image, example_k(), example_detections(), as_array)
    for x, y in zip(a.objects, b.objects):
        np.testing.assert_array_equal(x.RT, y.RT)
    depth_map = np.zeros(image.shape[:2], dtype=np.uint16)
    depth_map[points[0]["v"], points[0]["u"]] = round(points[0]["depth_m"] * 1000)
    c = predictor.predict(image, example_k(), example_detections(), depth_map)
    assert c.objects[0].rgb_od["applied"]
    assert [o.rgb_od["requested"] for o in c.objects[1:]] == [True] * 5
    assert all("no pixel of the mask has a depth reading" in o.rgb_od["reason"] for o in c.objects[1:])


# --- bad inputs -------------------------------------------------------------------------------


def test_bad_images_raise(predictor, image):
    K = example_k()
    with pytest.raises(TypeError, match=r"image must be a numpy array of dtype uint8 .* got dtype float64"):
        predictor.predict(image.astype(np.float64), K)
    with pytest.raises(ValueError, match=r"image must have shape \(H, W, 3\).*got \(480, 640\)"):
        predictor.predict(image[..., 0], K)
    with pytest.raises(ValueError, match=r"got \(480, 640, 4\)"):
        predictor.predict(np.zeros((480, 640, 4), dtype=np.uint8), K)
    with pytest.raises(TypeError, match="image must be a numpy array .* got a list"):
        predictor.predict([[1, 2, 3]], K)
    # A non-contiguous view is read as what it shows.
    flipped = image[:, ::-1]
    result = predictor.predict(np.ascontiguousarray(flipped), K, seed=1)
    assert len(predictor.predict(flipped, K, seed=1).objects) == len(result.objects)


def test_bad_intrinsics_raise(predictor, image):
    K = example_k()
    nan = K.copy()
    nan[0, 0] = np.nan
    with pytest.raises(ValueError, match=r"K\[0, 0\] is NaN; every entry must be finite"):
        predictor.predict(image, nan)
    with pytest.raises(ValueError, match=r"K must have shape \(3, 3\), got \(2, 3\)"):
        predictor.predict(image, K[:2])
    skew = K.copy()
    skew[0, 1] = 0.5
    with pytest.raises(ValueError, match=r"K\[0, 1\] is 0.5; msos takes a pinhole K without skew"):
        predictor.predict(image, skew)
    negative = K.copy()
    negative[0, 0] = -1
    with pytest.raises(ValueError, match="K:"):
        predictor.predict(image, negative)
    with pytest.raises(TypeError, match="K must be a 3 x 3 array of numbers"):
        predictor.predict(image, [["a", "b", "c"]] * 3)


def test_bad_detections_raise(predictor, image):
    K = example_k()
    good = example_detections()[0]
    cases = [
        ([{**good, "mask": good["mask"][:10]}], ValueError, r"detections\[0\]: mask has shape \(10, 640\) but the image is \(480, 640\)"),
        ([{**good, "mask": good["mask"].astype(np.uint8)}], TypeError, r"detections\[0\]: mask must be a numpy array of dtype bool"),
        ([{**good, "category": "person"}], ValueError, r"category 'person'|category \"person\" is not one of"),
        ([{**good, "category": 9}], ValueError, r"class id 9 is not a NOCS class id 1..6"),
        ([{**good, "score": 2.0}], ValueError, r"score 2 is not in \[0, 1\]"),
        ([{**good, "bbox": [5, 5, 1, 1]}], ValueError, r"bbox .* is not \[x_min, y_min, x_max, y_max\]"),
        ([{**good, "colour": 1}], ValueError, r"unknown key \"colour\""),
        ([{"category": "mug"}], ValueError, r"detections\[0\] has no \"mask\""),
        ([{**good, "mask": {"size": [10, 10], "counts": [100]}}], ValueError, r"the RLE is of size \[10, 10\] but the image is \[480, 640\]"),
        ([{**good, "mask": {"size": [480, 640], "counts": "!!"}}], ValueError, r"RLE counts"),
        ("mug", TypeError, r"detections must be a list of dicts"),
        ({"category": "mug"}, TypeError, r"detections must be a list of dicts"),
    ]
    for detections, error, message in cases:
        with pytest.raises(error, match=message):
            predictor.predict(image, K, detections)


def test_bad_sparse_depth_raises(predictor, image):
    K, detections = example_k(), example_detections()
    with pytest.raises(msos.MsosError, match=r"sparse depth sparse_depth: .*point 0 \(u = 2, v = 2, depth_m = 1\) lies in no detection's mask"):
        predictor.predict(image, K, detections, [{"u": 2, "v": 2, "depth_m": 1.0}])
    with pytest.raises(ValueError, match=r"sparse_depth point 0: depth_m -1 must be finite and > 0"):
        predictor.predict(image, K, detections, [(471, 206, -1.0)])
    with pytest.raises(ValueError, match=r"sparse_depth\[0\] has no 'depth_m'"):
        predictor.predict(image, K, detections, [{"u": 1, "v": 2}])
    with pytest.raises(ValueError, match=r"sparse_depth map has shape \(10, 10\)"):
        predictor.predict(image, K, detections, np.zeros((10, 10), dtype=np.uint16))
    with pytest.raises(ValueError, match=r"depth has shape \(10, 10\)"):
        predictor.predict(image, K, detections, depth=np.zeros((10, 10), dtype=np.float32))


def test_bad_models_and_devices_raise(tmp_path):
    with pytest.raises(msos.MsosError, match=str(tmp_path / "msos.onnx")):
        msos.Predictor(tmp_path)
    with pytest.raises(ValueError, match=r"device: unknown device \"tpu\": expected cpu, cuda or cuda:N"):
        msos.Predictor(device="tpu")
    not_onnx = tmp_path / "not_onnx"
    not_onnx.mkdir()
    for name in ["msos.onnx", "nocs.onnx", "refine.onnx", "detector.onnx"]:
        (not_onnx / name).write_bytes(b"not a model")
    with pytest.raises(msos.MsosError, match="msos.onnx"):
        msos.Predictor(not_onnx)


def test_a_second_predictor_cannot_change_the_runtime(predictor, tmp_path):
    library, version, threads = predictor.runtime
    assert Path(library).is_file() and version.count(".") == 2 and threads >= 1
    with pytest.raises(msos.MsosError, match=rf"threads={threads + 1}: ONNX Runtime is already loaded in this process with {threads} threads"):
        msos.Predictor(threads=threads + 1)
    with pytest.raises(msos.MsosError, match=r"ort_lib=.*: ONNX Runtime is already loaded in this process from"):
        msos.Predictor(ort_lib=tmp_path)
    # The tests' onnxruntime is the CPU build: CUDA is an error naming what is missing, never a CPU run.
    with pytest.raises(msos.MsosError, match=r"device=cuda:0: ONNX Runtime is already loaded in this process for cpu"):
        msos.Predictor(device="cuda")
    assert predictor.device == "cpu"
    fresh = subprocess.run([sys.executable, "-c", "import msos; msos.Predictor(device='cuda:0')"], capture_output=True, text=True)
    assert fresh.returncode != 0 and "msos.MsosError: device cuda:0: the ONNX Runtime 1." in fresh.stderr, fresh.stderr
    assert "has no CUDA execution provider (a CPU build)" in fresh.stderr, fresh.stderr
    # The same settings are fine: a second Predictor shares the runtime.
    assert msos.Predictor(threads=threads).runtime == predictor.runtime


def test_the_gil_is_released_during_predict(predictor, image):
    K, detections = example_k(), example_detections()

    def work():
        # Predictions for at least half a second, however fast this machine is (three once took
        # under the 0.2 s the assertion below needs).
        began = time.perf_counter()
        while time.perf_counter() - began < 0.5:
            predictor.predict(image, K, detections)

    worker = threading.Thread(target=work)
    ticks = 0
    worker.start()
    start = time.perf_counter()
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.perf_counter() - start
    worker.join()
    # With the GIL held for the whole call this thread could not run at all while it lasts.
    assert elapsed > 0.2 and ticks > 0.3 * elapsed / 0.001, f"{ticks} ticks in {elapsed:.2f} s"


# --- evaluate -------------------------------------------------------------------------------


def assert_close_json(actual, expected, path="", tol=1e-9):
    if isinstance(expected, dict):
        for key, value in expected.items():
            if key in ("case", "reference", "variant", "nocs_reference"):
                continue
            assert key in actual, f"{path}.{key} missing"
            assert_close_json(actual[key], value, f"{path}.{key}", tol)
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), f"{path}: length"
        for i, (a, e) in enumerate(zip(actual, expected)):
            assert_close_json(a, e, f"{path}[{i}]", tol)
    elif isinstance(expected, float) and not isinstance(expected, bool):
        assert actual is not None and abs(actual - expected) <= tol, f"{path}: {actual} vs {expected}"
    else:
        assert actual == expected, f"{path}: {actual} vs {expected}"


@pytest.mark.parametrize("case", ["small", "edge_missing_class"])
@pytest.mark.parametrize("iou, suffix", [("legacy", ""), ("aabb", "_aabb"), ("oriented", "_oriented")])
def test_evaluate_equals_the_reference_fixtures(case, iou, suffix):
    expected = json.loads((EVAL_DATA / f"{case}.expected{suffix}.json").read_text())
    from_file = msos.evaluate(EVAL_DATA / f"{case}.jsonl", iou=iou)
    assert_close_json(from_file, expected)
    records = [json.loads(line) for line in (EVAL_DATA / f"{case}.jsonl").read_text().splitlines() if line.strip()]
    # Records as dicts holding numpy arrays, as a Python user builds them.
    with_arrays = [{k: np.asarray(v) if k.endswith(("RTs", "scales")) else v for k, v in r.items()} for r in records]
    assert msos.evaluate(with_arrays, iou=iou) == from_file


def test_evaluate_equals_the_cli(tmp_path):
    out = tmp_path / "metrics.json"
    run_cli("eval", str(EVAL_DATA / "small.jsonl"), "--iou", "legacy", "--json", str(out))
    assert msos.evaluate(EVAL_DATA / "small.jsonl") == json.loads(out.read_text())


def test_evaluate_rejects_bad_records():
    record = json.loads((EVAL_DATA / "small.jsonl").read_text().splitlines()[0])
    with pytest.raises(msos.MsosError, match=r"^records:1: malformed record: invalid type: string \"nope\""):
        msos.evaluate([{**record, "gt_RTs": "nope"}])
    with pytest.raises(ValueError, match="iou must be"):
        msos.evaluate([record], iou="3d")
    with pytest.raises(TypeError, match=r"records\[0\] must be a dict"):
        msos.evaluate([42])
    with pytest.raises(msos.MsosError, match=r"records:2: image .* already appeared at records:1"):
        msos.evaluate([record, record])
    with pytest.raises(msos.MsosError, match=r"no image records in records"):
        msos.evaluate([])
    with pytest.raises(msos.MsosError, match=r"small.jsonl:1: image \"scene_1/0000\" already appeared at .*small.jsonl:1"):
        msos.evaluate([EVAL_DATA / "small.jsonl", EVAL_DATA / "edge_missing_class.jsonl", EVAL_DATA / "small.jsonl"])
    with pytest.raises(msos.MsosError, match=r"nothing.jsonl"):
        msos.evaluate(EVAL_DATA / "nothing.jsonl")


# --- data sets ------------------------------------------------------------------------------


def test_read_frame_over_a_synth_set(tmp_path):
    run_cli("synth", "--out", str(tmp_path), "--scenes", "1", "--frames-per-scene", "2", "--seed", "5", "--split", "val")
    assert msos.list_frames(tmp_path, "val") == ["00000/0000", "00000/0001"]
    frame = msos.read_frame(tmp_path, "val", "00000/0001")
    files = tmp_path / "val" / "00000"
    assert frame["id"] == "00000/0001" and frame["layout"] == "synth"
    np.testing.assert_array_equal(frame["color"], np.asarray(Image.open(files / "0001_color.png").convert("RGB")))
    np.testing.assert_array_equal(frame["mask"], np.asarray(Image.open(files / "0001_mask.png")))
    np.testing.assert_array_equal(frame["coord"], np.asarray(Image.open(files / "0001_coord.png").convert("RGB")))
    np.testing.assert_array_equal(frame["depth_mm"], np.asarray(Image.open(files / "0001_depth.png")).astype(np.uint16))
    k = json.loads((tmp_path / "intrinsics.json").read_text())
    np.testing.assert_array_equal(frame["K"], [[k["fx"], 0, k["cx"]], [0, k["fy"], k["cy"]], [0, 0, 1]])
    gt = json.loads((tmp_path / "gts" / "val" / "00000_0001.json").read_text())
    by_id = {i["instance_id"]: i for i in gt["instances"]}
    assert [i["instance_id"] for i in frame["instances"]] == sorted(by_id)
    for instance in frame["instances"]:
        truth = by_id[instance["instance_id"]]
        assert (instance["class_id"], instance["model"], instance["pixel_count"]) == (truth["class_id"], truth["model"], truth["pixels"])
        np.testing.assert_array_equal(instance["RT"], truth["RT"])
        np.testing.assert_array_equal(instance["scales"], truth["scales"])
    with pytest.raises(ValueError, match="frame_id must be"):
        msos.read_frame(tmp_path, "val", "0001")
    with pytest.raises(msos.MsosError, match="0009_color.png"):
        msos.read_frame(tmp_path, "val", "00000/0009")
    with pytest.raises(ValueError, match="layout must be"):
        msos.read_frame(tmp_path, "val", "00000/0001", layout="nocs")


@pytest.mark.parametrize("layout, frame_id", [("camera25", "00000/0001"), ("real275", "scene_1/0001")])
def test_read_frame_over_the_release_layouts(tmp_path, layout, frame_id):
    """The same frames rewritten in the NOCS release's layouts (scripts/tests/synth_to_nocs_release.py,
    written from the release's conventions) read back as the synth frame."""
    synth, data = tmp_path / "synth", tmp_path / "DATA"
    run_cli("synth", "--out", str(synth), "--scenes", "1", "--frames-per-scene", "2", "--seed", "5", "--split", "val")
    converter = REPO / "scripts" / "tests" / "synth_to_nocs_release.py"
    subprocess.run(["python3", str(converter), str(synth), "val", str(data), "--layout", layout], check=True, capture_output=True)
    assert msos.list_frames(data, "val")[-1] == frame_id
    ours, theirs = msos.read_frame(synth, "val", "00000/0001"), msos.read_frame(data, "val", frame_id)
    assert theirs["layout"] == layout and theirs["id"] == frame_id
    for key in ["color", "mask", "coord", "depth_mm"]:
        np.testing.assert_array_equal(theirs[key], ours[key], err_msg=key)
    assert [(i["instance_id"], i["class_id"], i["pixel_count"]) for i in theirs["instances"]] == [
        (i["instance_id"], i["class_id"], i["pixel_count"]) for i in ours["instances"]
    ]
    for a, b in zip(theirs["instances"], ours["instances"]):
        np.testing.assert_allclose(a["RT"], b["RT"], atol=1e-12)
