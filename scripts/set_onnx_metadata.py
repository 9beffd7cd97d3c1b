"""Sets `msos.*` metadata keys of an ONNX model and writes it (atomically) to a new path; the graph
and its weights are copied unchanged. For values calibrated after the export, such as detector/2's
`msos.foreground_margin` (scripts/calibrate_detector2.sh):

    .venv/bin/python scripts/set_onnx_metadata.py models/detector.onnx OUT.onnx msos.foreground_margin=3.0
"""
from __future__ import annotations

import argparse
import os
import pathlib

import onnx


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", type=pathlib.Path)
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("pairs", nargs="+", metavar="KEY=VALUE")
    args = ap.parse_args()
    model = onnx.load(str(args.model))
    props = {p.key: p for p in model.metadata_props}
    for pair in args.pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.startswith("msos."):
            raise SystemExit(f"{pair!r}: expected msos.KEY=VALUE")
        if key == "msos.contract":
            raise SystemExit("the contract is the exporter's to set, not this script's")
        if key not in props:
            props[key] = model.metadata_props.add()
            props[key].key = key
        props[key].value = value
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    onnx.save(model, str(tmp))
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
