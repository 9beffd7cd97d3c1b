"""Int8 copies of exported msos models (ONNX Runtime static quantization), calibrated on the
networks' own inputs as `msos crops` cuts them.

    .venv/bin/python scripts/quantize_onnx.py --model models/msos.onnx --out models/int8/msos.onnx \
        --calibration work/crops128_v1 work/crops128_v2

The calibration inputs are the rows of `msos crops` shards, cut by the crop code inference uses
(no second preprocessing here): `crops_*` for msos/1, msos/2 and nocs/1 (the shards' crop size
must be the model's), `crops_*` with `refine_*` for refine/1 (crop, coarse mesh, neighbour list,
projection), `detector_*` (`msos crops --no-instances --detector v1`) for detector/1, `detector2_*`
(`msos crops --no-instances --detector v2 --detector-size WxH`, the canvas inference letterboxes
into: 480x368 for a 640x480 image and the shipped model) for detector/2, normalised with the
shards' own `rgb_mean` / `rgb_std` as the training data reader does. `--samples` rows are drawn
with `--seed` from all shards of all folders; `--check` further rows, disjoint from them, compare
the int8 model with the float one, and the figures are printed and stored in the metadata.

The quantization (onnxruntime.quantization.quantize_static): the graph is first pre-processed
(ONNX shape inference, the float graph's optimisations), then every operator of `--op-types` (default
Conv and ConvTranspose, where the networks spend their time; the fully connected heads stay
float) gets int8 weights per output channel and uint8 activations (QDQ format; ONNX Runtime fuses
each DequantizeLinear -> op -> QuantizeLinear into an integer kernel), activation ranges from
the 99.999th percentile over the calibration rows. Inputs, outputs and every `msos.*` metadata key stay the
float model's, so msos reads the copy under the same contract; `msos.quantization` records how
it was made. Integer kernels are fast where the CPU has 8-bit dot products (AVX-512 VNNI,
AVX-VNNI, ARM dot product); elsewhere the float model may be faster.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import sys
import tempfile

import numpy as np
import onnx
import onnxruntime as ort
from onnxruntime.quantization import CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process
from safetensors import safe_open

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from detector2_data import normalise  # noqa: E402  (detector/2's input normalisation, written once)

CALIBRATION_BATCH = 8
# The activation ranges: this percentile of |activation| over the calibration rows (onnxruntime's
# default), not the extremes. On the shipped MSOS model it halved the z_noce and r_crop
# differences against MinMax (models/README.md, "Int8 copies").
PERCENTILE = 99.999


def contract_of(model: onnx.ModelProto) -> tuple[str, dict[str, str]]:
    props = {p.key: p.value for p in model.metadata_props}
    contract = props.get("msos.contract")
    if contract is None:
        raise SystemExit("the model has no msos.contract metadata: export it with scripts/export_onnx.py")
    return contract, props


def shard_rows(folders: list[pathlib.Path], prefix: str) -> list[tuple[pathlib.Path, int]]:
    """(shard, row) of every row of every `<prefix>_*.safetensors` in the folders, in file order."""
    rows = []
    for folder in folders:
        files = sorted(folder.glob(f"{prefix}_*.safetensors"))
        if not files:
            raise SystemExit(f"{folder}: no {prefix}_*.safetensors (make them with `msos crops`)")
        for f in files:
            with safe_open(str(f), "np") as handle:
                key = "input" if prefix == "crops" else "image" if prefix.startswith("detector") else "projection"
                n = handle.get_slice(key).get_shape()[0]
            rows += [(f, i) for i in range(n)]
    return rows


def neighbour_list(edges: np.ndarray, count: int) -> np.ndarray:
    """[V,K] int64: each vertex's neighbours (both directions of the undirected edges), sorted,
    padded with V (src/pipeline/refine.rs::neighbour_list's layout; the network sums over them, so
    only the set matters)."""
    rows = [[] for _ in range(count)]
    for a, b in edges:
        rows[int(a)].append(int(b))
        rows[int(b)].append(int(a))
    k = max(1, max(len(r) for r in rows))
    return np.array([sorted(r) + [count] * (k - len(r)) for r in rows], dtype=np.int64)


class Feeds:
    """The model's input feeds for chosen shard rows."""

    def __init__(self, contract: str, props: dict[str, str], folders: list[pathlib.Path]):
        self.kind = contract.split("/")[0]
        if self.kind not in ("msos", "nocs", "refine", "detector"):
            raise SystemExit(f"quantize_onnx: no calibration inputs for contract {contract}")
        self.prefix = {"detector/1": "detector", "detector/2": "detector2"}.get(contract, "crops")
        self.rows = shard_rows(folders, "refine" if self.kind == "refine" else self.prefix)
        if self.kind != "detector":
            size = int(props["msos.crop_size"])
            first = self.rows[0][0]
            first = first.with_name(first.name.replace("refine_", "crops_"))
            with safe_open(str(first), "np") as handle:
                got = handle.get_slice("input").get_shape()[-1]
            if got != size:
                raise SystemExit(f"the shards hold {got} px crops, the model takes {size} px (`msos crops --size {size}`)")
        metas = [json.loads((f / "meta.json").read_text()) for f in folders]
        self.sources = sorted({str(m.get("data_seed")) for m in metas})
        if self.prefix == "detector2":
            # u8 NHWC canvases, normalised as the training reader does (detector2_data.normalise).
            norms = {(tuple(m["rgb_mean"]), tuple(m["rgb_std"])) for m in metas}
            if len(norms) != 1:
                raise SystemExit("the calibration folders' shards were normalised differently (rgb_mean / rgb_std)")
            mean, std = norms.pop()
            self.mean = np.array(mean, dtype=np.float32).reshape(1, 3, 1, 1)
            self.std = np.array(std, dtype=np.float32).reshape(1, 3, 1, 1)

    def batches(self, picked: list[tuple[pathlib.Path, int]]):
        """Feeds of CALIBRATION_BATCH rows each (one mesh per feed for refine/1)."""
        if self.kind == "refine":
            for shard, i in picked:
                yield self.refine_feed(shard, i)
            return
        key, name = ("image", "image") if self.kind == "detector" else ("input", "crop")
        for start in range(0, len(picked), CALIBRATION_BATCH):
            part = picked[start:start + CALIBRATION_BATCH]
            rows = []
            for shard, i in part:
                with safe_open(str(shard), "np") as handle:
                    rows.append(handle.get_slice(key)[i:i + 1])
            batch = np.concatenate(rows).astype(np.float32)
            if self.prefix == "detector2":
                batch = normalise(batch.transpose(0, 3, 1, 2), self.mean, self.std)
            yield {name: batch.astype(np.float32)}

    @staticmethod
    def refine_feed(refine_shard: pathlib.Path, i: int) -> dict[str, np.ndarray]:
        crops_shard = refine_shard.with_name(refine_shard.name.replace("refine_", "crops_"))
        with safe_open(str(crops_shard), "np") as c, safe_open(str(refine_shard), "np") as r:
            crop = c.get_slice("input")[i:i + 1]
            vo, eo = r.get_tensor("vertex_offsets"), r.get_tensor("edge_offsets")
            verts = r.get_slice("coarse_vertices")[int(vo[i]):int(vo[i + 1])]
            edges = r.get_slice("coarse_edges")[int(eo[i]):int(eo[i + 1])]
            proj = r.get_slice("projection")[i:i + 1]
        return {"crop": crop.astype(np.float32), "verts": verts.astype(np.float32),
                "nbr": neighbour_list(edges, len(verts)), "proj": proj.astype(np.float32)}


class Reader(CalibrationDataReader):
    def __init__(self, feeds):
        self.feeds = iter(feeds)

    def get_next(self):
        return next(self.feeds, None)


def compare(float_path: pathlib.Path, int8_path: pathlib.Path, feeds) -> dict[str, dict[str, float]]:
    """Per output: mean |int8 - float|, the same over mean |float|, and the largest difference."""
    options = ort.SessionOptions()
    a = ort.InferenceSession(str(float_path), options, providers=["CPUExecutionProvider"])
    b = ort.InferenceSession(str(int8_path), options, providers=["CPUExecutionProvider"])
    names = [o.name for o in a.get_outputs()]
    diff = {n: [0.0, 0.0, 0.0, 0] for n in names}
    for feed in feeds:
        for n, x, y in zip(names, a.run(names, feed), b.run(names, feed)):
            d = diff[n]
            d[0] += float(np.abs(x - y).sum())
            d[1] += float(np.abs(x).sum())
            d[2] = max(d[2], float(np.abs(x - y).max()))
            d[3] += x.size
    return {n: {"mean_abs": d[0] / d[3], "relative": d[0] / max(d[1], 1e-30), "max_abs": d[2]} for n, d in diff.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=pathlib.Path, required=True, help="a float model exported by scripts/export_onnx.py")
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--calibration", type=pathlib.Path, nargs="+", required=True, help="folders of `msos crops` shards")
    ap.add_argument("--samples", type=int, default=256, help="calibration rows (crops, meshes or images)")
    ap.add_argument("--check", type=int, default=128, help="further rows on which int8 and float are compared")
    ap.add_argument("--seed", type=int, default=0, help="draws the calibration and check rows")
    ap.add_argument("--op-types", default="Conv,ConvTranspose", help="the operators quantized (comma-separated ONNX op types)")
    args = ap.parse_args()

    source = onnx.load(str(args.model))
    contract, props = contract_of(source)
    feeds = Feeds(contract, props, args.calibration)
    total = args.samples + args.check
    if len(feeds.rows) < total:
        raise SystemExit(f"{len(feeds.rows)} rows in the calibration folders, {total} needed (--samples + --check)")
    order = np.random.default_rng(args.seed).permutation(len(feeds.rows))
    calibration = [feeds.rows[i] for i in sorted(order[:args.samples])]
    check = [feeds.rows[i] for i in sorted(order[args.samples:total])]

    args.out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp_dir:
        pre = pathlib.Path(tmp_dir) / "pre.onnx"
        quantized = pathlib.Path(tmp_dir) / "int8.onnx"
        # ONNX's shape inference only: onnxruntime's symbolic one gives up on the NOCS head's
        # Resize ("Incomplete symbolic shape inference"), and the shapes it adds are not needed.
        quant_pre_process(str(args.model), str(pre), skip_symbolic_shape=True)
        quantize_static(str(pre), str(quantized), Reader(feeds.batches(calibration)), quant_format=QuantFormat.QDQ,
                        per_channel=True, activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        op_types_to_quantize=args.op_types.split(","), calibrate_method=CalibrationMethod.Percentile,
                        extra_options={"CalibPercentile": PERCENTILE})
        differences = compare(args.model, quantized, feeds.batches(check))
        model = onnx.load(str(quantized))
        digest = hashlib.sha256(args.model.read_bytes()).hexdigest()[:16]
        new_props = {k: v for k, v in props.items() if k.startswith("msos.")}
        new_props["msos.quantization"] = (
            f"int8 QDQ, onnxruntime {ort.__version__} quantize_static: {args.op_types} with per-channel int8 weights, uint8 activations, "
            f"percentile {PERCENTILE} ranges over {args.samples} rows (seed {args.seed}) of data seeds {','.join(feeds.sources)}; float model sha256 {digest}")
        new_props["msos.quantization_check"] = json.dumps(
            {"rows": args.check, **{n: {k: float(f"{v:.4g}") for k, v in d.items()} for n, d in differences.items()}})
        onnx.helper.set_model_props(model, new_props)
        onnx.checker.check_model(model)
        tmp_out = args.out.with_suffix(".tmp.onnx")
        onnx.save(model, str(tmp_out))
        tmp_out.replace(args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB, from {args.model.stat().st_size / 1e6:.2f} MB), contract {contract}")
    for name, d in differences.items():
        print(f"  {name}: mean |int8 - float| {d['mean_abs']:.3g} ({100 * d['relative']:.2f} % of mean |float|), "
              f"max {d['max_abs']:.3g}, over {args.check} check rows")


if __name__ == "__main__":
    sys.exit(main())
