#!/usr/bin/env python3
"""Converts the NOCS / SPD benchmark pickles into msos's JSON formats, so the Rust side never
reads a pickle.

    convert_nocs_pkl.py detections MRCNN_DIR OUT_DIR [--box-from-mask]
        SPD's Mask R-CNN results, one pickle per frame (results_{split}_{scene}_{frame}.pkl)
        -> OUT_DIR/<scene>/<frame>.json, a COCO results file per frame: what
        `msos batch --detections OUT_DIR` and `msos predict --detections FILE` read.
    convert_nocs_pkl.py gts GTS_DIR OUT_DIR
        NOCS's ground-truth pickles (gts/{val,real_test}/results_*.pkl)
        -> OUT_DIR/<same stem>.json in the "converted" GT format of src/dataset/gt.rs, which the
        data-set reader of `msos batch` finds at data/gts/<split>/ (so OUT_DIR is usually the
        folder the pickles are in).
    convert_nocs_pkl.py records RESULTS_DIR OUT.jsonl
        NOCS's or SPD's per-frame evaluation pickles (ground truth and predicted poses:
        results_*.pkl of their output folders) -> benchmark records, one line per frame, in the
        format of src/eval/record.rs: `msos eval OUT.jsonl` evaluates a published method's own
        results with msos's metrics.

Input keys, and where they come from (checked in the public code):
  * SPD Mask R-CNN results (mentian/object-deformnet, evaluate.py, which loads
    results/mrcnn_results/{val,real_test}/results_{val|test}_{scene}_{frame}.pkl): 'class_ids'
    (NOCS ids 1..6), 'rois' ([N, 4], y1, x1, y2, x2, maxima exclusive as matterport's Mask R-CNN
    writes boxes), 'scores', 'masks' ([H, W, N] bool). The NOCS-style names 'pred_class_ids',
    'pred_bboxes', 'pred_scores', 'pred_masks' (used by derived repositories' segmentation
    results) are accepted for the same fields.
  * NOCS ground truth (hughw19/NOCS_CVPR2019, detect_eval.py, which loads
    data/gts/{val,real_test}/results_{data}_{scene}_{frame}.pkl): 'gt_RTs' ([N, 4, 4], the
    camera_from_object [s*R | t] in metres) and 'handle_visibility'; besides those this
    converter needs 'gt_class_ids' and 'gt_scales' ([N, 3], unit-diagonal extents) in the
    pickle (docs/architecture.md §4: the released gts pickles hold them) and takes handle visibility from
    'gt_handle_visibility' or 'handle_visibility'; without either, every instance counts as
    visible (1), as NOCS's own loader does, and a warning says so.
  * Evaluation pickles (NOCS detect_eval.py and SPD evaluate.py write the same keys):
    'gt_class_ids', 'gt_RTs', 'gt_scales', 'gt_handle_visibility', 'pred_class_ids',
    'pred_scores', 'pred_RTs', 'pred_scales' (and 'gt_bboxes', 'pred_bboxes', unused).

Outputs:
  * detections: a JSON array, one entry per detection: {"image_id": "<scene>/<frame>",
    "category": "<name>" (never a bare number, so no id table can be mistaken),
    "bbox": [x, y, w, h] (COCO's convention: x1, y1, x2 - x1, y2 - y1 of the roi, which msos
    reads as the inclusive pixel box x1..x2-1, y1..y2-1; with --box-from-mask, or for an empty
    roi, no bbox, and msos takes the mask's tight box), "score",
    "segmentation": {"size": [H, W], "counts": "<compressed RLE>"}} — the RLE is pycocotools'
    column-major compressed string (src/io/coco.rs describes it). Detections with an empty mask
    are left out (msos cannot use them), with a warning.
  * gts: {"image_id", "gt_class_ids", "gt_RTs", "gt_scales", "gt_handle_visibility"}.
  * records: {"image_id", gt_* as above, "pred_class_ids", "pred_scores", "pred_RTs",
    "pred_scales"}, one line per frame, frames in file-name order.
Frame ids: the scene and frame parsed from the file name, image_id "<scene>/<frame>"
(e.g. "00000/0003", "scene_1/0000").

Every problem (a missing key, lists of different lengths, a class id outside 1..6, an RT whose
last row is not 0 0 0 1, a mask of another shape, a file name that is not results_*_*.pkl) stops
the run with exit code 1 and a message naming the file; files are written atomically (each
per-frame file complete, or the JSONL not at all). Pickles can run code when loaded: convert
only files you trust (the official releases).

Python 3 standard library; numpy is imported only when available (the real pickles hold numpy
arrays, so unpickling them needs it; it also makes the RLE fast). Pickles of plain lists, as the
tests write, convert without numpy. No network.
"""

import argparse
import json
import math
import os
import pickle
import re
import sys

try:  # Optional: unpickling real files needs it, converting plain lists does not.
    import numpy as np
except ImportError:  # pragma: no cover - depends on the environment
    np = None

CATEGORIES = {1: "bottle", 2: "bowl", 3: "camera", 4: "can", 5: "laptop", 6: "mug"}
NAME = re.compile(r"^results_(?:real_test|real_train|val|train|test)_(?P<scene>.+)_(?P<frame>\d+)\.pkl$")


class ConvertError(Exception):
    """A problem with one input file; the message names it."""


# ---- values ----------------------------------------------------------------------------------

def plain(value):
    """numpy arrays and scalars → Python lists and numbers; other values as they are."""
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def get(data, path, *keys, default=KeyError):
    """The first of `keys` in the pickle's dict, as plain Python values."""
    for key in keys:
        if key in data:
            return data[key]
    if default is KeyError:
        raise ConvertError(f"{path}: no key {' or '.join(repr(k) for k in keys)} (keys: {sorted(map(str, data))})")
    return default


def class_ids(values, path, field):
    out = []
    for i, v in enumerate(plain(values)):
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        if not isinstance(v, int) or isinstance(v, bool) or v not in CATEGORIES:
            raise ConvertError(f"{path}: {field}[{i}] = {v!r} is not a NOCS class id (1 bottle .. 6 mug)")
        out.append(v)
    return out


def finite(v, path, field):
    v = float(v)
    if not math.isfinite(v):
        raise ConvertError(f"{path}: {field} = {v} is not finite")
    return v


def matrices(values, path, field):
    out = []
    for i, m in enumerate(plain(values)):
        if m is None or len(m) != 4 or any(len(row) != 4 for row in m):
            raise ConvertError(f"{path}: {field}[{i}] is not a 4x4 matrix")
        m = [[finite(x, path, f"{field}[{i}]") for x in row] for row in m]
        if m[3] != [0.0, 0.0, 0.0, 1.0]:
            raise ConvertError(f"{path}: {field}[{i}] has last row {m[3]}, not [0, 0, 0, 1]")
        out.append(m)
    return out


def triples(values, path, field):
    out = []
    for i, s in enumerate(plain(values)):
        if s is None or len(s) != 3:
            raise ConvertError(f"{path}: {field}[{i}] is not 3 numbers")
        out.append([finite(x, path, f"{field}[{i}]") for x in s])
    return out


def numbers(values, path, field):
    return [finite(v, path, f"{field}[{i}]") for i, v in enumerate(plain(values))]


def same_length(path, **lists):
    lengths = {name: len(v) for name, v in lists.items()}
    if len(set(lengths.values())) > 1:
        raise ConvertError(f"{path}: lists of different lengths: {lengths}")


def handle_visibility(data, path, n):
    flags = get(data, path, "gt_handle_visibility", "handle_visibility", default=None)
    if flags is None:
        print(f"convert_nocs_pkl.py: warning: {path}: no handle visibility; every instance counts as visible (as NOCS does)", file=sys.stderr)
        return [1] * n
    out = []
    for i, v in enumerate(plain(flags)):
        if v not in (0, 1):  # also True/False, 0.0/1.0
            raise ConvertError(f"{path}: handle visibility [{i}] = {v!r} is not 0 or 1")
        out.append(int(v))
    return out


def ground_truth(data, path):
    ids = class_ids(get(data, path, "gt_class_ids"), path, "gt_class_ids")
    rts = matrices(get(data, path, "gt_RTs"), path, "gt_RTs")
    scales = triples(get(data, path, "gt_scales"), path, "gt_scales")
    visible = handle_visibility(data, path, len(ids))
    same_length(path, gt_class_ids=ids, gt_RTs=rts, gt_scales=scales, gt_handle_visibility=visible)
    return {"gt_class_ids": ids, "gt_RTs": rts, "gt_scales": scales, "gt_handle_visibility": visible}


# ---- masks and RLE ---------------------------------------------------------------------------

def runs_of_column_major(bits):
    """Run lengths of a 0/1 sequence, starting with a run of 0s (pure Python)."""
    runs, current, length = [], 0, 0
    for b in bits:
        b = 1 if b else 0
        if b != current:
            runs.append(length)
            current, length = b, 0
        length += 1
    runs.append(length)
    return runs


def runs_numpy(mask):
    """The same runs for a 2-D numpy mask, vectorised."""
    flat = np.asarray(mask, dtype=bool).flatten(order="F")
    if flat.size == 0:
        return [0]
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    bounds = np.concatenate(([0], change, [flat.size]))
    runs = np.diff(bounds).tolist()
    return ([0] + runs) if flat[0] else runs


def encode_counts(runs):
    """pycocotools' compressed RLE string of run lengths (rleToString)."""
    out = []
    for i, run in enumerate(runs):
        x = int(run) - (int(runs[i - 2]) if i > 2 else 0)
        more = True
        while more:
            c = x & 0x1F
            x >>= 5
            more = (x != -1) if (c & 0x10) else (x != 0)
            if more:
                c |= 0x20
            out.append(chr(c + 48))
    return "".join(out)


def instance_masks(masks, n, path):
    """[H, W, N] masks → (H, W, a list of N per-instance masks as run lengths)."""
    if np is not None and hasattr(masks, "shape"):
        if masks.ndim != 3:
            raise ConvertError(f"{path}: masks have shape {masks.shape}, not [H, W, N]")
        if masks.shape[2] != n and masks.shape[0] == n:  # [N, H, W], as some tools write
            masks = np.moveaxis(masks, 0, 2)
        if masks.shape[2] != n:
            raise ConvertError(f"{path}: masks have shape {masks.shape} for {n} detections (expected [H, W, {n}])")
        h, w = int(masks.shape[0]), int(masks.shape[1])
        return h, w, [runs_numpy(masks[:, :, i]) for i in range(n)]
    rows = plain(masks)
    if not isinstance(rows, list) or not rows or not isinstance(rows[0], list) or not rows[0] or not isinstance(rows[0][0], list):
        if n == 0:
            return 0, 0, []
        raise ConvertError(f"{path}: masks are not an [H, W, N] array")
    h, w = len(rows), len(rows[0])
    if any(len(r) != w or any(len(px) != n for px in r) for r in rows):
        raise ConvertError(f"{path}: masks are not an [H, W, {n}] array (ragged, or another N)")
    return h, w, [runs_of_column_major(rows[y][x][i] for x in range(w) for y in range(h)) for i in range(n)]


# ---- files -----------------------------------------------------------------------------------

def frame_of(path):
    match = NAME.match(os.path.basename(path))
    if not match:
        raise ConvertError(f"{path}: not named results_<split>_<scene>_<frame>.pkl")
    return match.group("scene"), match.group("frame")


def load(path):
    try:
        with open(path, "rb") as f:
            data = pickle.load(f, encoding="latin1")
    except ModuleNotFoundError as err:
        raise ConvertError(f"{path}: needs the Python package {err.name!r} to unpickle (pip install {err.name})") from err
    except (OSError, pickle.UnpicklingError, EOFError, ValueError) as err:
        raise ConvertError(f"{path}: cannot read the pickle ({err})") from err
    if not isinstance(data, dict):
        raise ConvertError(f"{path}: holds a {type(data).__name__}, not a dict")
    return data


def pickles(folder):
    if not os.path.isdir(folder):
        raise ConvertError(f"{folder}: not a folder")
    names = sorted(n for n in os.listdir(folder) if n.startswith("results_") and n.endswith(".pkl"))
    if not names:
        raise ConvertError(f"{folder}: no results_*.pkl files")
    return [os.path.join(folder, n) for n in names]


def write_atomic(path, text):
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def dumps(value):
    return json.dumps(value, allow_nan=False, separators=(",", ":"))


def convert_detections(path, box_from_mask):
    data = load(path)
    scene, frame = frame_of(path)
    ids = class_ids(get(data, path, "class_ids", "pred_class_ids"), path, "class_ids")
    rois = plain(get(data, path, "rois", "pred_bboxes"))
    scores = numbers(get(data, path, "scores", "pred_scores"), path, "scores")
    same_length(path, class_ids=ids, rois=rois, scores=scores)
    h, w, runs = instance_masks(get(data, path, "masks", "pred_masks"), len(ids), path)
    out, empty = [], 0
    for i, (cid, roi, score, r) in enumerate(zip(ids, rois, scores, runs)):
        if len(r) < 2:  # a single run of 0s: no pixel
            empty += 1
            continue
        entry = {"image_id": f"{scene}/{frame}", "category": CATEGORIES[cid], "score": score,
                 "segmentation": {"size": [h, w], "counts": encode_counts(r)}}
        if not box_from_mask:
            if roi is None or len(roi) != 4:
                raise ConvertError(f"{path}: rois[{i}] is not (y1, x1, y2, x2)")
            y1, x1, y2, x2 = (finite(v, path, f"rois[{i}]") for v in roi)
            if x2 > x1 and y2 > y1:
                entry["bbox"] = [x1, y1, x2 - x1, y2 - y1]
            else:  # a degenerate roi: msos takes the mask's box
                print(f"convert_nocs_pkl.py: warning: {path}: rois[{i}] = {roi} is empty; using the mask's box", file=sys.stderr)
        out.append(entry)
    if empty:
        print(f"convert_nocs_pkl.py: warning: {path}: left out {empty} detections with an empty mask", file=sys.stderr)
    return scene, frame, "[" + ",\n".join(dumps(e) for e in out) + "]\n"


def convert_gts(path):
    data = load(path)
    scene, frame = frame_of(path)
    record = {"image_id": f"{scene}/{frame}"}
    record.update(ground_truth(data, path))
    return dumps(record) + "\n"


def convert_record(path):
    data = load(path)
    scene, frame = frame_of(path)
    record = {"image_id": f"{scene}/{frame}"}
    record.update(ground_truth(data, path))
    ids = class_ids(get(data, path, "pred_class_ids"), path, "pred_class_ids")
    scores = numbers(get(data, path, "pred_scores"), path, "pred_scores")
    rts = matrices(get(data, path, "pred_RTs"), path, "pred_RTs")
    scales = triples(get(data, path, "pred_scales"), path, "pred_scales")
    same_length(path, pred_class_ids=ids, pred_scores=scores, pred_RTs=rts, pred_scales=scales)
    record.update({"pred_class_ids": ids, "pred_scores": scores, "pred_RTs": rts, "pred_scales": scales})
    return dumps(record)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="See the module docstring (head -60 scripts/convert_nocs_pkl.py) for the key names and formats.")
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("detections", help="SPD Mask R-CNN results -> OUT_DIR/<scene>/<frame>.json")
    d.add_argument("mrcnn_dir")
    d.add_argument("out_dir")
    d.add_argument("--box-from-mask", action="store_true", help="leave the roi out: msos uses the mask's tight box")
    g = sub.add_parser("gts", help="NOCS gts pickles -> OUT_DIR/<stem>.json")
    g.add_argument("gts_dir")
    g.add_argument("out_dir")
    r = sub.add_parser("records", help="NOCS/SPD evaluation pickles -> benchmark records (JSON Lines)")
    r.add_argument("results_dir")
    r.add_argument("out_jsonl")
    args = parser.parse_args(argv)
    try:
        if args.command == "detections":
            files = pickles(args.mrcnn_dir)
            for path in files:
                scene, frame, text = convert_detections(path, args.box_from_mask)
                write_atomic(os.path.join(args.out_dir, scene, f"{frame}.json"), text)
            print(f"convert_nocs_pkl.py: {len(files)} frames -> {args.out_dir}/<scene>/<frame>.json")
        elif args.command == "gts":
            files = pickles(args.gts_dir)
            for path in files:
                stem = os.path.splitext(os.path.basename(path))[0]
                write_atomic(os.path.join(args.out_dir, f"{stem}.json"), convert_gts(path))
            print(f"convert_nocs_pkl.py: {len(files)} frames -> {args.out_dir}/results_*.json")
        else:
            files = pickles(args.results_dir)
            lines = [convert_record(path) for path in files]
            write_atomic(args.out_jsonl, "\n".join(lines) + "\n")
            print(f"convert_nocs_pkl.py: {len(files)} frames -> {args.out_jsonl}")
    except ConvertError as err:
        print(f"convert_nocs_pkl.py: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
