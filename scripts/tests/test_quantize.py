"""scripts/quantize_onnx.py on a small convolutional model with known float outputs: the int8
copy keeps the I/O and metadata, says how it was made, stays close to the float model, and the
script refuses what it cannot calibrate. Needs numpy, onnx, onnxruntime and safetensors (the
training venv); run by scripts/tests/release_layouts_e2e.sh:

    .venv/bin/python -m unittest scripts/tests/test_quantize.py
"""
from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from safetensors.numpy import save_file

SCRIPTS = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(SCRIPTS))
import quantize_onnx  # noqa: E402

CROP = 16


def conv_model(contract: str) -> onnx.ModelProto:
    """crop [N,4,P,P] -> Conv 3x3 (8 channels) -> Relu -> Conv 1x1 (18) -> Sigmoid -> nocs."""
    rng = np.random.default_rng(5)
    w1 = numpy_helper.from_array(rng.normal(0, 0.3, (8, 4, 3, 3)).astype(np.float32), "w1")
    b1 = numpy_helper.from_array(rng.normal(0, 0.1, 8).astype(np.float32), "b1")
    w2 = numpy_helper.from_array(rng.normal(0, 0.3, (18, 8, 1, 1)).astype(np.float32), "w2")
    nodes = [
        helper.make_node("Conv", ["crop", "w1", "b1"], ["h"], pads=[1, 1, 1, 1]),
        helper.make_node("Relu", ["h"], ["r"]),
        helper.make_node("Conv", ["r", "w2"], ["logits"]),
        helper.make_node("Sigmoid", ["logits"], ["nocs"]),
    ]
    graph = helper.make_graph(
        nodes, "tiny", [helper.make_tensor_value_info("crop", TensorProto.FLOAT, ["batch", 4, CROP, CROP])],
        [helper.make_tensor_value_info("nocs", TensorProto.FLOAT, ["batch", 18, CROP, CROP])], [w1, b1, w2])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    helper.set_model_props(model, {"msos.contract": contract, "msos.crop_size": str(CROP), "msos.data_seed": "3",
                                   "other.key": "dropped"})
    return model


def write_shards(folder: pathlib.Path, rows: int, crop: int = CROP) -> np.ndarray:
    folder.mkdir(parents=True)
    x = np.random.default_rng(9).normal(0, 1, (rows, 4, crop, crop)).astype(np.float32)
    half = rows // 2
    save_file({"input": x[:half]}, str(folder / "crops_0000.safetensors"))
    save_file({"input": x[half:]}, str(folder / "crops_0001.safetensors"))
    (folder / "meta.json").write_text(json.dumps({"data_seed": 21}))
    return x


def run_script(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPTS / "quantize_onnx.py"), *args], capture_output=True, text=True)


class QuantizeTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = pathlib.Path(self.tmp.name)

    def tearDown(self):
        self.tmp.cleanup()

    def test_int8_copy_keeps_the_contract_and_stays_close(self):
        float_path = self.dir / "nocs.onnx"
        onnx.save(conv_model("nocs/1"), str(float_path))
        x = write_shards(self.dir / "shards", 40)
        out = self.dir / "int8" / "nocs.onnx"
        done = run_script("--model", str(float_path), "--out", str(out), "--calibration", str(self.dir / "shards"),
                          "--samples", "24", "--check", "8", "--seed", "1")
        self.assertEqual(done.returncode, 0, done.stderr)
        model = onnx.load(str(out))
        ops = {n.op_type for n in model.graph.node}
        self.assertIn("QuantizeLinear", ops)
        self.assertIn("DequantizeLinear", ops)
        self.assertTrue(any(i.data_type == TensorProto.INT8 for i in model.graph.initializer), "weights are int8")
        props = {p.key: p.value for p in model.metadata_props}
        self.assertEqual(props["msos.contract"], "nocs/1")
        self.assertEqual(props["msos.crop_size"], str(CROP))
        self.assertNotIn("other.key", props)
        self.assertIn("over 24 rows (seed 1) of data seeds 21", props["msos.quantization"])
        check = json.loads(props["msos.quantization_check"])
        self.assertEqual(check["rows"], 8)
        # I/O unchanged: float32 in and out, same names and shapes.
        session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
        self.assertEqual([(i.name, i.type) for i in session.get_inputs()], [("crop", "tensor(float)")])
        self.assertEqual([(o.name, o.type) for o in session.get_outputs()], [("nocs", "tensor(float)")])
        want = ort.InferenceSession(str(float_path), providers=["CPUExecutionProvider"]).run(None, {"crop": x})[0]
        got = session.run(None, {"crop": x})[0]
        self.assertEqual(got.shape, want.shape)
        # Sigmoid outputs in (0, 1): 8-bit activations keep them within a few hundredths.
        self.assertLess(float(np.abs(got - want).mean()), 0.01)
        self.assertLess(float(np.abs(got - want).max()), 0.1)
        self.assertGreater(float(np.abs(got - want).max()), 0.0, "the copy is quantized, not the float model")
        # The stored check figure is the mean difference over the check rows: rows 24..31 of the
        # seed's permutation of the 40 rows (the shards hold them in this order).
        rows = sorted(np.random.default_rng(1).permutation(40)[24:32])
        self.assertAlmostEqual(check["nocs"]["mean_abs"], float(np.abs(got[rows] - want[rows]).mean()), delta=1e-6)

    def test_calibration_and_check_rows_are_disjoint_draws(self):
        onnx.save(conv_model("nocs/1"), str(self.dir / "nocs.onnx"))
        write_shards(self.dir / "shards", 40)
        feeds = quantize_onnx.Feeds("nocs/1", {"msos.crop_size": str(CROP)}, [self.dir / "shards"])
        self.assertEqual(len(feeds.rows), 40)
        self.assertEqual(feeds.rows[20], (self.dir / "shards" / "crops_0001.safetensors", 0))
        batches = list(feeds.batches(feeds.rows[:10]))
        self.assertEqual([b["crop"].shape[0] for b in batches], [8, 2])

    def test_refuses_what_it_cannot_calibrate(self):
        write_shards(self.dir / "shards", 12)
        for contract, wanted in [("detector/2", "no calibration inputs for contract detector/2")]:
            path = self.dir / "m.onnx"
            onnx.save(conv_model(contract), str(path))
            done = run_script("--model", str(path), "--out", str(self.dir / "q.onnx"), "--calibration", str(self.dir / "shards"))
            self.assertNotEqual(done.returncode, 0)
            self.assertIn(wanted, done.stderr)
        path = self.dir / "nocs.onnx"
        onnx.save(conv_model("nocs/1"), str(path))
        done = run_script("--model", str(path), "--out", str(self.dir / "q.onnx"), "--calibration", str(self.dir / "shards"),
                          "--samples", "10", "--check", "5")
        self.assertNotEqual(done.returncode, 0)
        self.assertIn("12 rows in the calibration folders, 15 needed", done.stderr)
        write_shards(self.dir / "big", 12, crop=2 * CROP)
        done = run_script("--model", str(path), "--out", str(self.dir / "q.onnx"), "--calibration", str(self.dir / "big"))
        self.assertNotEqual(done.returncode, 0)
        self.assertIn(f"the shards hold {2 * CROP} px crops, the model takes {CROP} px", done.stderr)
        self.assertFalse((self.dir / "q.onnx").exists(), "nothing written on failure")

    def test_neighbour_list_pads_with_the_vertex_count(self):
        edges = np.array([[0, 1], [1, 2], [2, 0]])
        got = quantize_onnx.neighbour_list(edges, 4)
        np.testing.assert_array_equal(got, [[1, 2], [0, 2], [0, 1], [4, 4]])
        self.assertEqual(got.dtype, np.int64)


if __name__ == "__main__":
    unittest.main()
