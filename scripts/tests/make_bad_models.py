"""Makes the broken NOCS models of tests/data/hostile/: each keeps the shipped nocs.onnx's
metadata, input and output names (so it passes for a nocs/1 model as far as the file goes) but is
a single 1x1 convolution from the 4-channel crop:

- nan_nocs.onnx: the right shape, every weight NaN, so every output value is NaN;
- short_nocs.onnx: 17 output channels where the contract has 18.

    python scripts/tests/make_bad_models.py models/nocs.onnx tests/data/hostile   (needs onnx)
"""
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

source = onnx.load(sys.argv[1])
out = Path(sys.argv[2])
crop = int({p.key: p.value for p in source.metadata_props}["msos.crop_size"])


def conv_model(channels: int, weight_value: float) -> onnx.ModelProto:
    weight = numpy_helper.from_array(np.full((channels, 4, 1, 1), weight_value, dtype=np.float32), "w")
    node = helper.make_node("Conv", ["crop", "w"], ["nocs"], kernel_shape=[1, 1])
    graph = helper.make_graph(
        [node],
        "broken_nocs",
        [helper.make_tensor_value_info("crop", TensorProto.FLOAT, ["batch", 4, crop, crop])],
        [helper.make_tensor_value_info("nocs", TensorProto.FLOAT, ["batch", channels, crop, crop])],
        [weight],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="msos-tests")
    model.ir_version = source.ir_version
    for prop in source.metadata_props:
        model.metadata_props.add(key=prop.key, value=prop.value)
    onnx.checker.check_model(model)
    return model


onnx.save(conv_model(18, float("nan")), out / "nan_nocs.onnx")
onnx.save(conv_model(17, 0.0), out / "short_nocs.onnx")
