#!/usr/bin/env python3
"""Small pickles in the layouts of SPD's Mask R-CNN results, NOCS's gts and the NOCS/SPD
evaluation results, for the tests of scripts/convert_nocs_pkl.py (the Python unittest beside
this file and tests/integration/convert_nocs.rs).

    python3 scripts/tests/nocs_pickle_fixtures.py DIR [--plain]

writes DIR/mrcnn/*.pkl, DIR/gts/*.pkl, DIR/results/*.pkl and DIR/expected.json (what msos must
read back from the converted files). The arrays are numpy arrays when numpy is installed (as in
the real files) and plain nested lists otherwise or with --plain. Standard library otherwise.
"""

import json
import os
import pickle
import sys

H, W = 24, 32  # [rows, columns] of the fixture images


def rect(x0, y0, x1, y1):
    """Row-major pixel indices of columns x0..x1-1, rows y0..y1-1."""
    return [y * W + x for y in range(y0, y1) for x in range(x0, x1)]


# Per mrcnn detection: class id, roi (y1, x1, y2, x2, maxima exclusive), score, mask pixels.
HOLE = set(rect(8, 8, 10, 10))
MUG = [k for k in rect(4, 5, 20, 15) if k not in HOLE]
BOWL = [y * W + x for y in range(2, 10) for x in range(20, 30) if x - 20 >= y - 2]
LAST = [H * W - 1]  # the last pixel: the mask's RLE ends on a run of 1s
DETECTIONS = [
    (6, [5, 4, 15, 20], 0.875, MUG),
    (2, [2, 20, 10, 30], 0.75, BOWL),
    (1, [0, 0, 0, 0], 0.5, LAST),  # an empty roi: the converter leaves the box out
    (4, [1, 1, 3, 3], 0.25, []),  # an empty mask: left out
]

# Values exact in float32, as the real pickles store them, so expected.json compares exactly.
S = 0.25
GT_RTS = [
    [[S, 0.0, 0.0, 0.0625], [0.0, S, 0.0, -0.03125], [0.0, 0.0, S, 0.875], [0.0, 0.0, 0.0, 1.0]],
    [[0.0, -0.5, 0.0, -0.125], [0.5, 0.0, 0.0, 0.125], [0.0, 0.0, 0.5, 1.25], [0.0, 0.0, 0.0, 1.0]],
]
GT = {"gt_class_ids": [6, 2], "gt_RTs": GT_RTS, "gt_scales": [[0.5, 0.625, 0.375], [0.75, 0.375, 0.75]]}
PRED = {
    "pred_class_ids": [6, 2, 1],
    "pred_scores": [0.875, 0.75, 0.5],
    "pred_RTs": GT_RTS + [[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]],
    "pred_scales": [[0.5, 0.625, 0.375], [0.75, 0.375, 0.75], [0.25, 0.5, 0.25]],
}


def masks_hwn(pixel_lists):
    """[H, W, N] 0/1 nested lists."""
    sets = [set(p) for p in pixel_lists]
    return [[[1 if (y * W + x) in s else 0 for s in sets] for x in range(W)] for y in range(H)]


def write(dir_, plain=False):
    try:
        import numpy as np
    except ImportError:
        np = None
    use_numpy = np is not None and not plain

    def arr(value, dtype=None):
        return np.array(value, dtype=dtype) if use_numpy else value

    def dump(path, data):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "wb") as f:
            pickle.dump(data, f)

    # SPD's Mask R-CNN results: CAMERA-style and REAL-style names; one frame without detections.
    ids, rois, scores, pixels = zip(*DETECTIONS)
    dump(os.path.join(dir_, "mrcnn", "results_val_00000_0003.pkl"), {
        "class_ids": arr(list(ids), "int32"), "rois": arr([list(r) for r in rois], "int32"),
        "scores": arr(list(scores), "float32"), "masks": arr(masks_hwn(pixels), "bool"),
    })
    dump(os.path.join(dir_, "mrcnn", "results_test_scene_1_0000.pkl"), {
        "class_ids": arr([], "int32"), "rois": arr([], "int32"), "scores": arr([], "float32"),
        "masks": np.zeros((H, W, 0), bool) if use_numpy else [[[] for _ in range(W)] for _ in range(H)],
    })
    # NOCS gts: 'handle_visibility' as NOCS's files name it, and SPD's 'gt_handle_visibility'.
    gt = {k: arr(v, "float32" if k != "gt_class_ids" else "int32") for k, v in GT.items()}
    dump(os.path.join(dir_, "gts", "results_val_00000_0003.pkl"), dict(gt, handle_visibility=arr([0, 1], "int32")))
    dump(os.path.join(dir_, "gts", "results_real_test_scene_1_0000.pkl"), dict(gt, gt_handle_visibility=arr([1, 1], "int32"), gt_bboxes=arr([[0, 0, 1, 1]] * 2)))
    # An evaluation pickle: ground truth and predictions.
    pred = {k: arr(v, "float32" if k != "pred_class_ids" else "int32") for k, v in PRED.items()}
    dump(os.path.join(dir_, "results", "results_val_00000_0003.pkl"), dict(gt, gt_handle_visibility=arr([0, 1], "int32"), **pred))

    expected = {
        "image_size": [W, H],
        "detections": {
            "00000/0003": [
                {"category": "mug", "score": 0.875, "bbox": [4.0, 5.0, 19.0, 14.0], "mask": sorted(MUG)},
                {"category": "bowl", "score": 0.75, "bbox": [20.0, 2.0, 29.0, 9.0], "mask": sorted(BOWL)},
                {"category": "bottle", "score": 0.5, "bbox": [31.0, 23.0, 31.0, 23.0], "mask": LAST},
            ],
            "scene_1/0000": [],
        },
        "gts": {
            "results_val_00000_0003.json": dict(GT, gt_handle_visibility=[0, 1]),
            "results_real_test_scene_1_0000.json": dict(GT, gt_handle_visibility=[1, 1]),
        },
        "records": [dict(GT, gt_handle_visibility=[0, 1], image_id="00000/0003", **PRED)],
        "numpy": use_numpy,
    }
    with open(os.path.join(dir_, "expected.json"), "w") as f:
        json.dump(expected, f)
    return expected


if __name__ == "__main__":
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    result = write(sys.argv[1], plain="--plain" in sys.argv[2:])
    print(f"nocs_pickle_fixtures.py: wrote {sys.argv[1]} ({'numpy arrays' if result['numpy'] else 'plain lists'})")
