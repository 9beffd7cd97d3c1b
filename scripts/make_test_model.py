"""Writes tests/data/onnx/tiny_affine_relu.onnx, the tiny model the runtime tests run.

    y = relu(x @ W + b),  x: float32 [batch, 3],  y: float32 [batch, 2]

with fixed W and b (below), opset 17, and the metadata convention of msos models
(`msos.contract = "test/1"`). The test recomputes y in Rust from the same W and b and compares.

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
    out = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "onnx" / "tiny_affine_relu.onnx"
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, out)
    print(f"wrote {out} ({out.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
