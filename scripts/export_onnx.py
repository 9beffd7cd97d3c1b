"""Exports a trained msos network to ONNX with its contract metadata, then checks the export
with onnxruntime against torch on sample inputs (max abs difference must be <= 1e-4).

    .venv/bin/python scripts/export_onnx.py --checkpoint runs/msos/last.pt --out models/msos.onnx

The I/O contract of each model (names, dtypes, shapes, units) is in models/README.md and is
checked at load by the Rust wrappers (src/pipeline/models/). Exports use the legacy exporter
(dynamo=False) at opset 17, which docs/architecture.md §6 measured to be exact with ONNX Runtime.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

import numpy as np
import onnx
import onnxruntime as ort
import torch

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import msos_nets as nets  # noqa: E402
import onnx_rewrite  # noqa: E402

# Exported name and contract of each trained model (`train.py --model`).
CONTRACTS = {"msos": "msos/1", "msos2": "msos/2", "nocs": "nocs/1", "refine": "refine/1", "detector": "detector/1", "detector2": "detector/2"}
# detector/2's default score threshold (models/README.md gives the calibration it was read from).
DETECTOR2_SCORE_THRESHOLD = 0.3
CLASS_NAMES = "bottle,bowl,camera,can,laptop,mug"
TOLERANCE = 1e-4


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


class MsosExport(torch.nn.Module):
    """The first three outputs of `MsosNet` (voxel logits, z_noce, r_norm: msos/1) or
    `MsosNetV2` (voxel logits, z_noce, r_crop: msos/2). The fourth is left out: msos/1's
    features, and msos/2's NOCS head, which the separate nocs/1 model beats so far
    (models/README.md)."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, crop):
        voxels, z_noce, radius, _fourth = self.net(crop)
        return voxels, z_noce, radius


class RefineExport(torch.nn.Module):
    """One mesh per run: the padded neighbour list replaces the training's edge list (same sums)."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, crop, verts, nbr, proj):
        outputs = self.net(crop, verts.unsqueeze(0), proj, lambda h: nets.gather_neighbours(h, nbr))
        return outputs[-1][0]


def sample_mesh_graph() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """An icosahedron (radius 0.3): vertices [12,3], its edges [30,2], and the neighbour list
    [12,5] padded with V as src/pipeline/refine.rs builds it."""
    g = (1 + 5 ** 0.5) / 2
    v = torch.tensor([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g], [0, -1, -g], [0, 1, -g],
                      [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], dtype=torch.float32)
    v = 0.3 * v / v.norm(dim=1, keepdim=True)
    d = torch.cdist(v, v)
    edges = torch.nonzero((d > 1e-6) & (d < d[d > 1e-6].min() * 1.01))
    edges = edges[edges[:, 0] < edges[:, 1]]
    rows = [sorted(int(b) for a, b in torch.cat([edges, edges.flip(1)]).tolist() if a == i) for i in range(len(v))]
    k = max(len(r) for r in rows)
    nbr = torch.tensor([r + [len(v)] * (k - len(r)) for r in rows], dtype=torch.int64)
    return v, edges, nbr


def build(name: str, meta: dict):
    crop = meta.get("crop_size", 96)
    if name == "msos":
        net = nets.MsosNet(crop, meta.get("voxel_size", 32))
        spec = dict(inputs=["crop"], outputs=["voxel_logits", "z_noce", "r_norm"],
                    dynamic={"crop": {0: "batch"}, "voxel_logits": {0: "batch"}, "z_noce": {0: "batch"},
                             "r_norm": {0: "batch"}},
                    sample=(torch.randn(2, 4, crop, crop),))
        return net, MsosExport(net), spec
    if name == "msos2":
        net = nets.MsosNetV2(crop, meta.get("voxel_size", 32))
        outputs = ["voxel_logits", "z_noce", "r_crop"]
        spec = dict(inputs=["crop"], outputs=outputs, dynamic={n: {0: "batch"} for n in ["crop", *outputs]},
                    sample=(torch.randn(2, 4, crop, crop),))
        return net, MsosExport(net), spec
    if name == "nocs":
        net = nets.NocsNet(bins=meta.get("nocs_bins", 0), decode=meta.get("nocs_decode", "peak"))
        spec = dict(inputs=["crop"], outputs=["nocs"], dynamic={"crop": {0: "batch"}, "nocs": {0: "batch"}},
                    sample=(torch.randn(2, 4, crop, crop),))
        return net, net, spec
    if name == "refine":
        net = nets.RefineNet(hidden=meta.get("hidden", 64))
        verts, _edges, nbr = sample_mesh_graph()
        proj = torch.tensor([[0.05, -0.1, 0.25, 8.0, 8.0]])
        spec = dict(inputs=["crop", "verts", "nbr", "proj"], outputs=["verts_refined"],
                    dynamic={"verts": {0: "vertices"}, "nbr": {0: "vertices", 1: "degree"}, "verts_refined": {0: "vertices"}},
                    sample=(torch.randn(1, 4, crop, crop), verts, nbr, proj))
        return net, RefineExport(net), spec
    if name == "detector":
        net = nets.DetectorNet()
        h, w = meta["image_height"], meta["image_width"]
        spec = dict(inputs=["image"], outputs=["logits"],
                    dynamic={"image": {0: "batch", 2: "height", 3: "width"}, "logits": {0: "batch", 2: "height", 3: "width"}},
                    sample=(torch.randn(1, 3, h, w),))
        return net, net, spec
    if name == "detector2":
        net = nets.DetectorNetV2(meta["width"])
        dyn = {0: "batch", 2: "height", 3: "width"}
        grid = {0: "batch", 2: "height/4", 3: "width/4"}
        # A letterboxed 4:3 image and a portrait one: the check covers both aspect ratios.
        spec = dict(inputs=["image"], outputs=["semantic", "center", "offset"],
                    dynamic={"image": dyn, "semantic": grid, "center": grid, "offset": grid},
                    sample=(torch.randn(1, 3, 240, 320),), extra_samples=[(torch.randn(1, 3, 320, 240),)])
        return net, net, spec
    raise SystemExit(f"unknown model {name}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", type=pathlib.Path, required=True)
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--nocs-decode", choices=nets.NocsNet.DECODINGS, default="peak",
                    help="a binned NOCS head's decoding (msos_nets.decode_bins); ignored for other models")
    ap.add_argument("--data-seed", help="the `msos synth --seed` of the training data (default: what the shards record)")
    ap.add_argument("--foreground-margin", type=float,
                    help="detector2: `msos.foreground_margin`, the logit margin of the foreground test (models/README.md: "
                         "calibrate it with scripts/calibrate_detector2.sh; not written when left out, which msos reads as 0)")
    ap.add_argument("--data-frames", type=int,
                    help="the training data's frame count (default: what the shards' meta.json recorded; a folder mixing "
                         "several sets made before train_all.sh summed them records the last set's alone)")
    args = ap.parse_args()

    torch.manual_seed(0)  # the sample inputs of the export check
    ckpt = torch.load(args.checkpoint, weights_only=False, map_location="cpu")
    name, meta = ckpt["model_name"], ckpt["meta"]
    if name == "nocs":
        meta = {**meta, "nocs_decode": args.nocs_decode}
    net, wrapper, spec = build(name, meta)
    net.load_state_dict(ckpt["model"])
    wrapper.eval()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp.onnx")
    torch.onnx.export(wrapper, spec["sample"], str(tmp), input_names=spec["inputs"], output_names=spec["outputs"],
                      dynamic_axes=spec["dynamic"], opset_version=17, dynamo=False, do_constant_folding=True)

    model = onnx.load(str(tmp))
    # Exact: `x[..., 0]` on a unit dimension becomes a Squeeze (onnx_rewrite.py says why).
    onnx_rewrite.squeeze_unit_gathers(model)
    if name == "detector":
        # Shape inference loses the channel count through the final Resize; state it, so the
        # graph says what the contract requires (8 = 7 classes + boundary).
        out_dims = model.graph.output[0].type.tensor_type.shape.dim
        out_dims[1].ClearField("dim_param")
        out_dims[1].dim_value = nets.NUM_CLASSES + 2
    contract = CONTRACTS[name]
    if meta.get("voxel_frame", "camera") == "ray" and name in ("msos", "msos2"):
        # Voxel targets in the ray frame (`msos crops --voxel-frame ray`): msos/3, the msos/2
        # network whose voxels msos turns from the crop's ray into camera axes. msos/1 has no
        # way to say so. The other networks learn no voxels (the NOCS map is object coordinates,
        # the refinement rows stay in camera axes), so the frame does not concern them.
        if name != "msos2":
            raise SystemExit(f"{args.checkpoint}: ray-frame voxels are a msos/3 (--model msos2) contract, not {name}'s")
        contract = "msos/3"
    props = {
        "msos.contract": contract,
        "msos.classes": CLASS_NAMES,
        "msos.train_seed": str(ckpt.get("seed", "")),
        "msos.train_epochs": str(ckpt.get("epoch", "")),
        # An explicit --data-seed wins (e.g. "1,2" for a model fine-tuned on a second set).
        "msos.data_seed": str(args.data_seed or (meta["data_seed"] if meta.get("data_seed") is not None else "unknown")),
        "msos.data_frames": str(args.data_frames if args.data_frames is not None else meta.get("frames", "")),
        "msos.commit": git_commit(),
    }
    if meta.get("init"):
        # A fine-tune: the weights it started from (a checkpoint, or an ONNX export, train.py --init).
        props["msos.init"] = str(meta["init"])
    if name == "refine":
        props["msos.refine_stages"] = str(net.stages)
        props["msos.refine_hidden"] = str(meta.get("hidden", 64))
        # What the training's coarse meshes were cubified from: the GT voxels, or an MSOS model's
        # predictions (`msos crops --coarse-from`, the file it named).
        props["msos.refine_coarse_from"] = str(meta.get("coarse_from") or "gt voxels")
    if name == "nocs":
        # For the record (msos reads the colours either way): how the head predicts them.
        props["msos.nocs_head"] = f"bins{net.bins}, {net.decode} decoding" if net.bins else "regression"
    if name == "detector2":
        props["msos.image_long_side"] = str(max(meta["image_width"], meta["image_height"]))
        props["msos.size_multiple"] = str(nets.DetectorNetV2.SIZE_MULTIPLE)
        props["msos.output_stride"] = str(nets.DetectorNetV2.STRIDE)
        props["msos.score_threshold"] = str(DETECTOR2_SCORE_THRESHOLD)
        if args.foreground_margin is not None:
            props["msos.foreground_margin"] = str(args.foreground_margin)
        props["msos.negatives"] = str(meta.get("negatives"))
    keys = ("rgb_mean", "rgb_std") if name == "detector2" else ("crop_size", "crop_margin", "voxel_size", "rgb_mean", "rgb_std", "image_height", "image_width")
    for key in keys:
        if key in meta:
            value = meta[key]
            props[f"msos.{key}"] = json.dumps(value) if isinstance(value, (list, dict)) else str(value)
    onnx.helper.set_model_props(model, props)
    onnx.checker.check_model(model)
    onnx.save(model, str(tmp))

    session = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"])
    worst = 0.0
    # A binned NOCS head decodes around the arg-max bin: where two bins' logits tie to float
    # precision, onnxruntime and torch may pick different ones and the value moves by up to a bin.
    # Such pixels are allowed (at most 1 in 10^4, each within two bins); every other must agree.
    ties_allowed = name == "nocs" and net.bins > 0
    ties = 0
    for sample in [spec["sample"], *spec.get("extra_samples", [])]:
        feeds = {n: t.numpy() for n, t in zip(spec["inputs"], sample)}
        got = session.run(spec["outputs"], feeds)
        with torch.no_grad():
            want = wrapper(*sample)
        want = want if isinstance(want, tuple) else (want,)
        for g, w in zip(got, want):
            diff = np.abs(g - w.numpy())
            if ties_allowed:
                tied = diff > TOLERANCE
                if tied.sum() > 1e-4 * diff.size or diff.max() > 2.0 / net.bins:
                    tmp.unlink()
                    raise SystemExit(f"export check failed: {int(tied.sum())} of {diff.size} NOCS values differ, "
                                     f"by up to {diff.max():.3g}")
                ties += int(tied.sum())
                diff = np.where(tied, 0.0, diff)
            worst = max(worst, float(np.max(diff)))
    if ties:
        print(f"{ties} NOCS values decoded from a tied arg-max bin (allowed: within two bins)")
    if name == "refine":
        # The export aggregates with the padded neighbour list, training with index_add over
        # edges: check the two give the same vertices.
        crop_in, verts, _nbr, proj = spec["sample"]
        _v, edges, _n = sample_mesh_graph()
        with torch.no_grad():
            trained = net(crop_in, verts.unsqueeze(0), proj, nets.edge_aggregator(edges, len(verts)))[-1][0]
        worst = max(worst, float(np.max(np.abs(got[0] - trained.numpy()))))
    if not worst <= TOLERANCE:
        tmp.unlink()
        raise SystemExit(f"export check failed: max |onnxruntime - torch| = {worst:.3g} > {TOLERANCE}")
    tmp.replace(args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.1f} MB), contract {props['msos.contract']}, "
          f"max |onnxruntime - torch| = {worst:.2e}")


if __name__ == "__main__":
    main()
