"""Loads a shipped ONNX export's weights back into its PyTorch network, to fine-tune a model whose
training checkpoint is gone (`train.py --init models/msos.onnx`).

The export (`export_onnx.py`, eval mode, constant folding) keeps most parameters under their
state-dict names (`net.voxel_fc.0.weight`, ...), but folds each BatchNorm that follows a bias-free
convolution into that convolution: `W' = W·γ/σ`, `b' = β − μ·γ/σ`, under anonymous names. Such a
pair is restored so that the network computes the export's function **in training mode** on a
calibration batch: the convolution gets `W'` scaled to unit output variance on that batch, and the
BatchNorm the batch's statistics as running statistics and the affine map that undoes them and
adds `b'` (`_unfold`). `import_onnx_weights` checks the result against ONNX Runtime on the
calibration batch in eval mode and refuses to go on past a stated tolerance.

Parts of the network the export leaves out (msos/2's NOCS decoder) keep their fresh initialisation.
"""
from __future__ import annotations

import pathlib

import numpy as np
import onnx
import onnxruntime as ort
import torch
from onnx import numpy_helper
from torch import nn

# Relative tolerance of the check against ONNX Runtime, on each output's largest magnitude.
CHECK_RTOL = 1e-3


def _named_params(model: onnx.ModelProto, prefix: str) -> dict[str, np.ndarray]:
    out = {}
    for init in model.graph.initializer:
        if init.name.startswith(prefix) and not init.name.startswith("onnx::"):
            out[init.name[len(prefix):]] = numpy_helper.to_array(init)
    return out


def _folded_convs(model: onnx.ModelProto, named: set[str], prefix: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(weight, bias) of every Conv node whose weight has no state-dict name, in graph order."""
    inits = {i.name: i for i in model.graph.initializer}
    convs = []
    for node in model.graph.node:
        if node.op_type != "Conv" or node.input[1] not in inits:
            continue
        name = node.input[1]
        if name.startswith(prefix) and name[len(prefix):] in named:
            continue
        w = numpy_helper.to_array(inits[name])
        b = numpy_helper.to_array(inits[node.input[2]]) if len(node.input) > 2 else np.zeros(w.shape[0], w.dtype)
        convs.append((w, b))
    return convs


def _conv_bn_pairs(wrapper: nn.Module, net: nn.Module, sample: torch.Tensor) -> list[tuple[nn.Conv2d, nn.BatchNorm2d]]:
    """Every bias-free Conv2d whose output feeds a BatchNorm2d directly, in execution order."""
    last_out: dict[int, nn.Conv2d] = {}
    pairs: list[tuple[nn.Conv2d, nn.BatchNorm2d]] = []
    hooks = []
    for m in net.modules():
        if isinstance(m, nn.Conv2d) and m.bias is None:
            hooks.append(m.register_forward_hook(lambda mod, _i, out: last_out.__setitem__(id(out), mod)))
        if isinstance(m, nn.BatchNorm2d):
            def pre(mod, inputs):
                conv = last_out.get(id(inputs[0]))
                if conv is not None:
                    pairs.append((conv, mod))
            hooks.append(m.register_forward_pre_hook(pre))
    was_training = net.training
    net.eval()
    with torch.no_grad():
        wrapper(sample)
    net.train(was_training)
    for h in hooks:
        h.remove()
    return pairs


def _unfold(pairs, folded, calib: torch.Tensor, wrapper: nn.Module, net: nn.Module) -> None:
    """One pass over `calib`: each BatchNorm's input (its convolution run with the
    folded `W'`) is rescaled to unit variance per channel, the convolution's weight with it, and the
    BatchNorm set so that its training-mode output is `W'∗x + b'` on this batch."""
    bias_of = {id(bn): torch.from_numpy(b.copy()) for (_conv, bn), (_w, b) in zip(pairs, folded)}
    conv_of = {id(bn): conv for conv, bn in pairs}
    hooks = []

    def pre(bn, inputs):
        x = inputs[0]
        dims = (0, 2, 3)
        mean, var = x.mean(dim=dims), x.var(dim=dims, unbiased=False)
        sigma = (var + bn.eps).sqrt()
        x_unit = x / sigma.view(1, -1, 1, 1)
        var_unit = x_unit.var(dim=dims, unbiased=False)
        conv = conv_of[id(bn)]
        conv.weight.data.div_(sigma.view(-1, 1, 1, 1))
        bn.weight.data.copy_((var_unit + bn.eps).sqrt() * sigma)
        bn.bias.data.copy_(mean + bias_of[id(bn)])
        bn.running_mean.copy_(mean / sigma)
        bn.running_var.copy_(var_unit)
        return (x_unit,)

    for _conv, bn in pairs:
        hooks.append(bn.register_forward_pre_hook(pre))
    # Eval mode: each BatchNorm normalises with the running statistics the hook has just set to
    # its batch's (so its output is the training-mode one), and the others keep theirs.
    net.eval()
    with torch.no_grad():
        wrapper(calib)
    for h in hooks:
        h.remove()


def import_onnx_weights(net: nn.Module, wrapper: nn.Module, onnx_path: pathlib.Path, calib: torch.Tensor) -> dict:
    """Loads `onnx_path`'s weights into `net` (exported through `wrapper`, whose ONNX inputs are
    `calib`'s one tensor) and returns the check's figures. Raises SystemExit with the reason when
    the export's convolutions do not line up with the network's or the outputs disagree."""
    model = onnx.load(str(onnx_path))
    prefix = "net." if any(i.name.startswith("net.") for i in model.graph.initializer) else ""
    named = _named_params(model, prefix)
    state = net.state_dict()
    unknown = sorted(set(named) - set(state))
    if unknown:
        raise SystemExit(f"{onnx_path}: parameters the network has not: {unknown[:5]}")
    for k, v in named.items():
        if tuple(state[k].shape) != v.shape:
            raise SystemExit(f"{onnx_path}: {k} has shape {v.shape}, the network {tuple(state[k].shape)}")
        state[k].copy_(torch.from_numpy(v.copy()))
    folded = _folded_convs(model, set(named), prefix)
    pairs = _conv_bn_pairs(wrapper, net, calib[:2])
    # The network may run convolutions the export leaves out (msos/2's NOCS decoder): align the
    # export's folded convolutions with the network's by weight shape, in execution order.
    aligned, j = [], 0
    for w, b in folded:
        while j < len(pairs) and tuple(pairs[j][0].weight.shape) != w.shape:
            j += 1
        if j == len(pairs):
            raise SystemExit(f"{onnx_path}: a folded convolution of shape {w.shape} has no BatchNorm-ed "
                             "convolution of that shape in the network, in order")
        aligned.append(pairs[j])
        pairs[j][0].weight.data.copy_(torch.from_numpy(w.copy()))
        j += 1
    _unfold(aligned, folded, calib, wrapper, net)

    net.eval()
    with torch.no_grad():
        out = wrapper(calib)
    # One output (nocs/1) is a tensor, several (msos/2) a tuple: iterating a tensor would walk
    # its batch instead.
    ours = [t.numpy() for t in ((out,) if isinstance(out, torch.Tensor) else out)]
    net.train()
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    theirs = session.run(None, {session.get_inputs()[0].name: calib.contiguous().numpy()})
    check = {"folded_pairs": len(aligned), "named_tensors": len(named), "calibration_rows": int(calib.shape[0])}
    for out, a, b in zip(session.get_outputs(), ours, theirs):
        err = float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-12))
        check[f"max_rel_diff_{out.name}"] = err
        if err > CHECK_RTOL:
            raise SystemExit(f"{onnx_path}: the imported network's {out.name} differs from ONNX Runtime's by "
                             f"{err:.2e} of its largest value (tolerance {CHECK_RTOL})")
    return check
