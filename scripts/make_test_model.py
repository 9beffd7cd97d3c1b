"""Writes the tiny models the Rust tests run, into tests/data/onnx/:

* `tiny_affine_relu.onnx`: y = relu(x @ W + b), x: float32 [batch, 3], y: float32 [batch, 2],
  with fixed W and b (below), opset 17, and the metadata convention of msos models
  (`msos.contract = "test/1"`). The test recomputes y in Rust from the same W and b and compares.
* `tiny_msos_v2.onnx`, `tiny_msos_v1.onnx`: the `msos/2` and `msos/1` contracts (crops of
  P = 16, voxels of V = 4) with outputs known in closed form from the crop's mean m over all its
  values: voxel logits m everywhere, z_noce = 0.002 + 0.001 m, r_crop (v2) or r_norm (v1)
  = 0.4 + 0.1 m. The tests check the wrapper's conversion r_crop -> r_norm against these.
* `tiny_msos_v3.onnx`: the `msos/3` contract (the outputs of `tiny_msos_v2.onnx`; its voxels
  are read in the ray frame).
* `tiny_msos_v0.onnx`: `tiny_msos_v2.onnx` claiming the contract `msos/0`, which no msos reads.

Needs only the `onnx` package (no torch):
    python3 -m pip install --target /tmp/pyonnx onnx numpy
    PYTHONPATH=/tmp/pyonnx python3 scripts/make_test_model.py
"""
import pathlib

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

W = np.array([[0.5, -1.0], [0.25, 2.0], [-0.75, 0.125]], dtype=np.float32)
B = np.array([0.1, -0.2], dtype=np.float32)


TINY_CROP = 16
TINY_VOXELS = 4
# The metadata every msos crop model carries (the preprocessing must equal the binary's).
CROP_METADATA = {
    "msos.crop_size": str(TINY_CROP),
    "msos.voxel_size": str(TINY_VOXELS),
    "msos.crop_margin": "0.15",
    "msos.rgb_mean": "[0.48500001430511475, 0.4560000002384186, 0.4059999883174896]",
    "msos.rgb_std": "[0.2290000021457672, 0.2240000069141388, 0.22499999403953552]",
    "msos.classes": "bottle,bowl,camera,can,laptop,mug",
}


def tiny_msos(version: int) -> onnx.ModelProto:
    """The tiny msos/1, msos/2 or msos/3 model described in the module docs."""
    p, v = TINY_CROP, TINY_VOXELS
    f = TensorProto.FLOAT
    crop = helper.make_tensor_value_info("crop", f, ["batch", 4, p, p])
    radius = "r_crop" if version >= 2 else "r_norm"
    outputs = [
        helper.make_tensor_value_info("voxel_logits", f, ["batch", v, v, v]),
        helper.make_tensor_value_info("z_noce", f, ["batch"]),
        helper.make_tensor_value_info(radius, f, ["batch"]),
    ]
    consts = {
        "ones_v": np.ones((1, v, v, v), np.float32),
        "z_a": np.array(0.002, np.float32), "z_b": np.array(0.001, np.float32),
        "r_a": np.array(0.4, np.float32), "r_b": np.array(0.1, np.float32),
        "axes": np.array([1, 2, 3], np.int64),
    }
    nodes = [
        helper.make_node("ReduceMean", ["crop", "axes"], ["mean4"], keepdims=1),  # [b,1,1,1]
        helper.make_node("Mul", ["mean4", "ones_v"], ["voxel_logits"]),
        helper.make_node("ReduceMean", ["crop", "axes"], ["mean"], keepdims=0),  # [b]
        helper.make_node("Mul", ["mean", "z_b"], ["zm"]),
        helper.make_node("Add", ["zm", "z_a"], ["z_noce"]),
        helper.make_node("Mul", ["mean", "r_b"], ["rm"]),
        helper.make_node("Add", ["rm", "r_a"], [radius]),
    ]
    graph = helper.make_graph(nodes, f"tiny_msos_v{version}", [crop], outputs,
                              initializer=[numpy_helper.from_array(a, n) for n, a in consts.items()])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], producer_name="msos/scripts/make_test_model.py")
    model.ir_version = 8
    helper.set_model_props(model, {"msos.contract": f"msos/{version}", **CROP_METADATA,
                                   "msos.description": "outputs in closed form, see scripts/make_test_model.py"})
    onnx.checker.check_model(model)
    return model


def main() -> None:
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", 3])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, ["batch", 2])
    nodes = [
        helper.make_node("MatMul", ["x", "W"], ["xw"]),
        helper.make_node("Add", ["xw", "b"], ["pre"]),
        helper.make_node("Relu", ["pre"], ["y"]),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny_affine_relu",
        [x],
        [y],
        initializer=[numpy_helper.from_array(W, "W"), numpy_helper.from_array(B, "b")],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="msos/scripts/make_test_model.py")
    model.ir_version = 8
    helper.set_model_props(model, {"msos.contract": "test/1", "msos.description": "y = relu(x W + b), see scripts/make_test_model.py"})
    onnx.checker.check_model(model)
    folder = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "onnx"
    folder.mkdir(parents=True, exist_ok=True)
    v0 = tiny_msos(2)
    helper.set_model_props(v0, {"msos.contract": "msos/0", **CROP_METADATA})
    for name, m in [("tiny_affine_relu", model), ("tiny_msos_v2", tiny_msos(2)), ("tiny_msos_v1", tiny_msos(1)),
                    ("tiny_msos_v3", tiny_msos(3)), ("tiny_msos_v0", v0)]:
        out = folder / f"{name}.onnx"
        onnx.save(m, out)
        print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
