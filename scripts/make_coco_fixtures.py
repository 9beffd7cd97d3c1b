#!/usr/bin/env python3
"""Writes tests/data/coco/: COCO masks encoded and rasterised by the real pycocotools, for the
Rust tests of src/io/coco.rs and src/io/detections.rs (tests/integration/coco.rs).

    .venv/bin/pip install pycocotools   # from PyPI; brings numpy
    .venv/bin/python scripts/make_coco_fixtures.py

Needs pycocotools, numpy and Pillow (all in the project venv); nothing else, no network.
Deterministic (fixed seed): rerunning with the same pycocotools gives the same files.

Files (see tests/data/coco/README.md):
  rle.json, rle_masks.png          masks → pycocotools.mask.encode (compressed counts) and the
                                   uncompressed counts of the same mask, checked by pycocotools
  polygons.json, polygon_masks.png polygons → pycocotools frPyObjects + merge (the mask COCO
                                   annotations get), decoded by pycocotools
  example_results.json             examples/scene's six GT masks as a COCO results file
                                   (Detectron2 style: compressed RLE, pycocotools toBbox boxes,
                                   NOCS class ids), to compare with examples/scene/detections.json

The *_masks.png files are atlases: every case's mask (as pycocotools decodes it, 0/255) stacked
top to bottom at the case's "row" offset, left-aligned, zero-padded to the widest case.
"""

import json
import os
import sys

import numpy as np
from PIL import Image
from pycocotools import mask as mask_util
from importlib.metadata import version as installed_version

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "tests", "data", "coco")
SEED = 20210601


def counts_text(rle):
    counts = rle["counts"]
    return counts.decode("ascii") if isinstance(counts, bytes) else counts


def uncompressed_counts(mask):
    """Column-major runs of a 0/1 mask, starting with a run of 0s (numpy only)."""
    flat = mask.flatten(order="F").astype(np.int8)
    change = np.flatnonzero(np.diff(flat)) + 1
    bounds = np.concatenate(([0], change, [flat.size]))
    runs = np.diff(bounds).tolist()
    if flat.size and flat[0] == 1:
        runs = [0] + runs
    return [int(r) for r in runs]


def random_masks(rng):
    """(name, mask) pairs: edge cases, then random blobs and shapes of random sizes."""
    cases = [
        ("single_pixel_1x1", np.ones((1, 1), np.uint8)),
        ("empty_1x1", np.zeros((1, 1), np.uint8)),
        ("empty_5x7", np.zeros((5, 7), np.uint8)),
        ("full_6x4", np.ones((6, 4), np.uint8)),
    ]
    first = np.zeros((9, 11), np.uint8)
    first[0, 0] = 1
    cases.append(("first_pixel_9x11", first))
    last = np.zeros((9, 11), np.uint8)
    last[-1, -1] = 1
    cases.append(("last_pixel_9x11", last))
    stripes = np.zeros((16, 40), np.uint8)
    stripes[:, ::2] = 1
    cases.append(("column_stripes_16x40", stripes))
    rows = np.zeros((40, 16), np.uint8)
    rows[::3, :] = 1
    cases.append(("row_stripes_40x16", rows))
    # Long runs (counts needing several 5-bit groups) and a full-size image.
    big = np.zeros((480, 640), np.uint8)
    yy, xx = np.mgrid[0:480, 0:640]
    big[((xx - 300) / 180.0) ** 2 + ((yy - 260) / 120.0) ** 2 < 1] = 1
    big[200:230, 250:600] = 0
    cases.append(("ellipse_with_gap_480x640", big))
    for i in range(40):
        h, w = int(rng.integers(2, 49)), int(rng.integers(2, 65))
        kind = i % 3
        if kind == 0:  # salt and pepper
            m = (rng.random((h, w)) < rng.uniform(0.05, 0.95)).astype(np.uint8)
        elif kind == 1:  # a blob: smoothed noise, thresholded
            noise = rng.random((h, w))
            for _ in range(3):
                noise = (noise + np.roll(noise, 1, 0) + np.roll(noise, -1, 0) + np.roll(noise, 1, 1) + np.roll(noise, -1, 1)) / 5
            m = (noise > np.median(noise)).astype(np.uint8)
        else:  # rectangles
            m = np.zeros((h, w), np.uint8)
            for _ in range(int(rng.integers(1, 4))):
                y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
                m[y0 : y0 + int(rng.integers(1, h + 1)), x0 : x0 + int(rng.integers(1, w + 1))] = 1
        cases.append((f"random_{i:02d}_{h}x{w}", m))
    return cases


def random_polygons(rng):
    """(name, h, w, polygons) with float, integer and half-integer vertices, vertices beyond
    the image, repeated vertices, self-intersections and several polygons per object."""
    cases = [
        ("square_half_pixels", 10, 10, [[2.5, 2.5, 7.5, 2.5, 7.5, 7.5, 2.5, 7.5]]),
        ("square_integer_corners", 10, 10, [[1, 1, 4, 1, 4, 3, 1, 3]]),
        ("repeated_vertex", 20, 20, [[5, 5, 5, 5, 10, 5, 10, 10]]),
        ("all_one_point", 10, 10, [[3, 3, 3, 3, 3, 3]]),
        ("collinear", 10, 30, [[0, 0, 10, 0, 20, 0]]),
        ("beyond_the_image", 12, 16, [[-10, -10, 30, -10, 30, 25, -10, 25]]),
        ("star_self_intersecting", 40, 40, [[20, 2, 31, 36, 2, 14, 38, 14, 9, 36]]),
        ("two_overlapping", 30, 30, [[2, 2, 20, 2, 20, 20, 2, 20], [10, 10, 28, 10, 28, 28, 10, 28]]),
        ("full_image_480x640", 480, 640, [[0, 0, 640, 0, 640, 480, 0, 480]]),
        ("mug_like_480x640", 480, 640, [[300.2, 200.7, 380.9, 201.3, 383.4, 290.1, 355.5, 301.8, 310.0, 299.2, 296.4, 250.0],
                                         [380.0, 220.0, 410.5, 225.5, 412.0, 265.0, 381.0, 270.25]]),
    ]
    for i in range(300):
        h, w = int(rng.integers(1, 49)), int(rng.integers(1, 49))
        polygons = []
        for _ in range(1 if i % 5 else int(rng.integers(2, 4))):
            k = int(rng.integers(3, 13))
            xs = rng.uniform(-0.2 * w, 1.2 * w, k)
            ys = rng.uniform(-0.2 * h, 1.2 * h, k)
            if i % 4 == 1:
                xs, ys = np.round(xs), np.round(ys)
            elif i % 4 == 2:
                xs, ys = np.round(xs * 2) / 2, np.round(ys * 2) / 2
            if i % 7 == 3 and k > 3:  # a repeated vertex
                xs[1], ys[1] = xs[0], ys[0]
            polygons.append([float(v) for pair in zip(xs, ys) for v in pair])
        cases.append((f"random_{i:03d}_{h}x{w}", h, w, polygons))
    return cases


def write_atlas(path, masks):
    """Stacks 0/1 masks top to bottom; returns each one's row offset."""
    width = max(m.shape[1] for m in masks)
    height = sum(m.shape[0] for m in masks)
    atlas = np.zeros((height, width), np.uint8)
    rows, row = [], 0
    for m in masks:
        atlas[row : row + m.shape[0], : m.shape[1]] = m * 255
        rows.append(row)
        row += m.shape[0]
    Image.fromarray(atlas, mode="L").save(path, optimize=True)
    return rows


def main():
    rng = np.random.default_rng(SEED)
    os.makedirs(OUT, exist_ok=True)
    version = installed_version("pycocotools")

    # RLE: our masks → pycocotools' encoding; the uncompressed runs checked against it.
    rle_cases, rle_masks = [], []
    for name, m in random_masks(rng):
        h, w = m.shape
        rle = mask_util.encode(np.asfortranarray(m))
        decoded = mask_util.decode(rle)
        assert (decoded == m).all(), name
        runs = uncompressed_counts(m)
        back = mask_util.frPyObjects({"counts": runs, "size": [h, w]}, h, w)
        assert counts_text(back) == counts_text(rle), name
        rle_cases.append({"name": name, "size": [h, w], "counts": counts_text(rle), "uncompressed_counts": runs,
                          "area": int(mask_util.area(rle))})
        rle_masks.append(decoded)
    for case, row in zip(rle_cases, write_atlas(os.path.join(OUT, "rle_masks.png"), rle_masks)):
        case["row"] = row

    # Polygons: pycocotools' rasterisation (frPyObjects + merge, as COCO.annToRLE does).
    poly_cases, poly_masks = [], []
    for name, h, w, polygons in random_polygons(rng):
        rles = mask_util.frPyObjects(polygons, h, w)
        rle = mask_util.merge(rles)
        decoded = mask_util.decode(rle)
        poly_cases.append({"name": name, "size": [h, w], "polygons": polygons, "counts": counts_text(rle),
                           "area": int(mask_util.area(rle))})
        poly_masks.append(decoded)
    for case, row in zip(poly_cases, write_atlas(os.path.join(OUT, "polygon_masks.png"), poly_masks)):
        case["row"] = row

    meta = {"pycocotools": version, "numpy": np.__version__, "seed": SEED, "script": "scripts/make_coco_fixtures.py"}
    with open(os.path.join(OUT, "rle.json"), "w") as f:
        json.dump({"made_by": meta, "cases": rle_cases}, f, separators=(",", ":"))
        f.write("\n")
    with open(os.path.join(OUT, "polygons.json"), "w") as f:
        json.dump({"made_by": meta, "cases": poly_cases}, f, separators=(",", ":"))
        f.write("\n")

    # The example scene as Detectron2 would write it (NOCS class ids 1..6).
    with open(os.path.join(ROOT, "examples", "scene", "detections.json")) as f:
        ours = json.load(f)["detections"]
    names = ["bottle", "bowl", "camera", "can", "laptop", "mug"]
    results = []
    for d in ours:
        m = np.array(Image.open(os.path.join(ROOT, "examples", "scene", d["mask"])))
        m = ((m[..., 0] if m.ndim == 3 else m) > 0).astype(np.uint8)  # channel 0, as msos reads masks
        rle = mask_util.encode(np.asfortranarray(m))
        bbox = [float(v) for v in mask_util.toBbox(rle)]
        results.append({"image_id": 5, "category_id": names.index(d["category"]) + 1, "bbox": bbox,
                        "score": float(d["score"]), "segmentation": {"size": [int(v) for v in rle["size"]], "counts": counts_text(rle)}})
    with open(os.path.join(OUT, "example_results.json"), "w") as f:
        json.dump(results, f, indent=1)
        f.write("\n")

    print(f"wrote {OUT}: {len(rle_cases)} RLE cases, {len(poly_cases)} polygon cases, "
          f"{len(results)} example detections (pycocotools {version})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
