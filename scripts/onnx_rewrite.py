"""Exact rewrites of an exported ONNX graph that make ONNX Runtime faster without changing a bit.

PyTorch exports `x[..., 0]` on a dimension of size 1 (e.g. `grid_sample(...)[..., 0]`, the
refinement's vertex features) as a Gather with a scalar index. ONNX Runtime's Gather then copies
element by element along the last axis: in `refine.onnx` four such Gathers took a quarter of a
run. On a dimension of size 1, that Gather is a Squeeze: the same values in the same order, a
reshape with no copy. `scripts/export_onnx.py` applies the rewrite to every export; this script
applies it to an existing model and checks with onnxruntime that the outputs are bit-identical:

    .venv/bin/python scripts/onnx_rewrite.py models/refine.onnx models/refine.onnx

Weights, metadata and the I/O contract are unchanged.
"""
from __future__ import annotations

import argparse
import pathlib

import numpy as np
import onnx
import onnxruntime as ort
from onnx import helper, numpy_helper, shape_inference


def squeeze_unit_gathers(model: onnx.ModelProto) -> list[str]:
    """Replaces each Gather of scalar index 0 along a dimension that is statically 1 by a Squeeze
    of that axis (opset >= 13 form, axes as an input). Returns the names of the replaced nodes."""
    inferred = shape_inference.infer_shapes(model)
    dims = {}
    for info in [*inferred.graph.value_info, *inferred.graph.input, *inferred.graph.output]:
        shape = info.type.tensor_type.shape
        dims[info.name] = [d.dim_value if d.HasField("dim_value") else None for d in shape.dim]
    initializers = {i.name: i for i in model.graph.initializer}
    constants = {n.output[0]: numpy_helper.to_array(n.attribute[0].t) for n in model.graph.node
                 if n.op_type == "Constant" and len(n.attribute) == 1 and n.attribute[0].name == "value"}

    def scalar(name: str):
        if name in constants:
            return constants[name]
        if name in initializers:
            return numpy_helper.to_array(initializers[name])
        return None

    nodes, axes, replaced = [], [], []
    for node in model.graph.node:
        if node.op_type == "Gather":
            index = scalar(node.input[1])
            shape = dims.get(node.input[0])
            axis = next((a.i for a in node.attribute if a.name == "axis"), 0)
            if index is not None and index.ndim == 0 and int(index) == 0 and shape is not None:
                axis = axis if axis >= 0 else len(shape) + axis
                if 0 <= axis < len(shape) and shape[axis] == 1:
                    axes_name = f"{node.name}_squeeze_axes"
                    axes.append(numpy_helper.from_array(np.array([axis], dtype=np.int64), axes_name))
                    nodes.append(helper.make_node("Squeeze", [node.input[0], axes_name], list(node.output),
                                                  name=f"{node.name}_squeeze"))
                    replaced.append(node.name)
                    continue
        nodes.append(node)
    del model.graph.node[:]
    model.graph.node.extend(nodes)
    model.graph.initializer.extend(axes)
    return replaced


def sample_feeds(session: ort.InferenceSession, seed: int = 1) -> dict[str, np.ndarray]:
    """Random inputs of each input's dtype; symbolic dimensions 2 (a batch) or 1500 (vertices).
    `nbr` (refine) gets valid neighbour indices, `proj` a crop projection near the centre."""
    rng = np.random.default_rng(seed)
    feeds = {}
    for i in session.get_inputs():
        shape = [d if isinstance(d, int) else (2 if "batch" in str(d) else 1500) for d in i.shape]
        if i.name == "nbr":
            feeds[i.name] = rng.integers(0, 1501, (1500, 9)).astype(np.int64)
        elif i.name == "proj":
            feeds[i.name] = np.array([[0.01, 0.02, 0.3, 3.0, 3.0]], np.float32)
        elif i.name == "verts":
            feeds[i.name] = (rng.random(shape, dtype=np.float32) - 0.5) * 0.8
        else:
            feeds[i.name] = rng.random(shape, dtype=np.float32)
    return feeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", type=pathlib.Path)
    ap.add_argument("out", type=pathlib.Path)
    args = ap.parse_args()

    model = onnx.load(str(args.model))
    replaced = squeeze_unit_gathers(model)
    onnx.checker.check_model(model)
    tmp = args.out.with_suffix(".tmp.onnx")
    onnx.save(model, str(tmp))
    original = ort.InferenceSession(str(args.model), providers=["CPUExecutionProvider"])
    feeds = sample_feeds(original)
    before = original.run(None, feeds)
    after = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"]).run(None, feeds)
    if not all(a.dtype == b.dtype and np.array_equal(a, b) for a, b in zip(before, after)):
        tmp.unlink()
        raise SystemExit(f"{args.model}: the rewritten graph's outputs differ; nothing written")
    tmp.replace(args.out)
    print(f"{args.model} -> {args.out}: {len(replaced)} Gather(s) on a unit dimension now Squeeze "
          f"({', '.join(replaced) or 'none'}); outputs bit-identical on sample inputs")


if __name__ == "__main__":
    main()
