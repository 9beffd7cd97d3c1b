"""Per-call overhead of the Python layer against the Rust call it wraps (issue 17).

For each call of ``msos.Predictor.predict`` on the example scene this prints three medians:
  rust_ms     the pipeline as the Rust side times it inside the call (the record's
              timings_ms.total: argument conversion, detection, every stage);
  raw_ms      the wall time of the compiled ``_msos.Predictor.predict`` (adds the record's JSON
              text and the numpy arrays of the meshes and depth);
  python_ms   the wall time of ``msos.Predictor.predict`` (adds json.loads and the dataclasses).
overhead = python_ms - rust_ms is what the Python layer costs per call.

    python python/bench/overhead.py [--runs 30]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

import msos

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "scene"


def example_inputs():
    image = msos.read_image(EXAMPLE / "color.png")
    k = json.loads((EXAMPLE / "K.json").read_text())
    K = np.array([[k["fx"], 0.0, k["cx"]], [0.0, k["fy"], k["cy"]], [0.0, 0.0, 1.0]])
    detections = []
    for d in json.loads((EXAMPLE / "detections.json").read_text())["detections"]:
        detections.append({"category": d["category"], "bbox": d["bbox"], "mask": msos.read_image(EXAMPLE / d["mask"])[..., 0] > 0})
    points = json.loads((EXAMPLE / "sparse_depth.json").read_text())["points"]
    return image, K, detections, points



def measure(predictor, runs, args):
    rust, raw, wrapped = [], [], []
    sparse = msos._sparse_depth_argument(args[3]) if len(args) > 3 else None
    for _ in range(runs):
        start = time.perf_counter()
        text, _, _ = predictor._inner.predict(args[0], args[1], args[2] if len(args) > 2 else None, sparse, None, seed=0)
        raw.append((time.perf_counter() - start) * 1e3)
        start = time.perf_counter()
        result = predictor.predict(*args)
        wrapped.append((time.perf_counter() - start) * 1e3)
        rust.append(result.record["timings_ms"]["total"])
    return statistics.median(rust), statistics.median(raw), statistics.median(wrapped), len(result.objects)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=30)
    options = parser.parse_args()
    image, K, detections, points = example_inputs()
    predictor = msos.Predictor()
    for _ in range(3):  # warm-up: first runs of every session
        predictor.predict(image, K, detections, points)
        predictor.predict(image, K)
    print(f"msos {msos.__version__}, ONNX Runtime {predictor.runtime[1]}, {options.runs} runs each, medians")
    print(f"{'case':<34} {'objects':>7} {'rust_ms':>9} {'raw_ms':>9} {'python_ms':>10} {'overhead_ms':>12}")
    for name, args in [("given detections + RGB-OD", (image, K, detections, points)), ("detector, RGB", (image, K))]:
        rust, raw, wrapped, count = measure(predictor, options.runs, args)
        print(f"{name:<34} {count:>7} {rust:>9.2f} {raw:>9.2f} {wrapped:>10.2f} {wrapped - rust:>12.2f}")


if __name__ == "__main__":
    main()
