#!/usr/bin/env python3
"""Tests of scripts/convert_nocs_pkl.py on pickles the tests write themselves
(nocs_pickle_fixtures.py): the three conversions, with plain lists (the converter must work
with the standard library only) and with numpy arrays; its RLE against pycocotools (numpy and
pycocotools are skipped when missing here, but tests/integration/convert_nocs.rs runs this file
in scripts/test.sh's .venv-test/, which has both, and fails on any skip); and bad pickles -> exit code 1, a message naming the file, no output.

    python3 scripts/tests/test_convert_nocs_pkl.py

tests/integration/convert_nocs.rs runs this file and then reads the converted files with msos.
"""

import contextlib
import io
import json
import os
import pickle
import random
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

import convert_nocs_pkl as convert  # noqa: E402
import nocs_pickle_fixtures as fixtures  # noqa: E402

try:
    import numpy as np
except ImportError:
    np = None
try:
    from pycocotools import mask as mask_util
except ImportError:
    mask_util = None


def decode_counts(text):
    """Runs of a compressed RLE string (the decoder of pycocotools, written out for the test)."""
    runs, p = [], 0
    while p < len(text):
        x, k, more = 0, 0, True
        while more:
            c = ord(text[p]) - 48
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and (c & 0x10):
                x |= -1 << (5 * k)
        if len(runs) > 2:
            x += runs[-2]
        runs.append(x)
    return runs


def mask_indices(runs, h, w):
    """Row-major indices of the set pixels of column-major runs."""
    out, k = [], 0
    for i, run in enumerate(runs):
        if i % 2:
            out.extend((j % h) * w + j // h for j in range(k, k + run))
        k += run
    return sorted(out)


def run_main(args):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = convert.main(args)
    return code, err.getvalue()


class Conversions(unittest.TestCase):
    def check(self, plain):
        with tempfile.TemporaryDirectory() as tmp:
            expected = fixtures.write(tmp, plain=plain)
            out = os.path.join(tmp, "out")
            self.assertEqual(run_main(["detections", os.path.join(tmp, "mrcnn"), os.path.join(out, "det")])[0], 0)
            self.assertEqual(run_main(["gts", os.path.join(tmp, "gts"), os.path.join(out, "gts")])[0], 0)
            self.assertEqual(run_main(["records", os.path.join(tmp, "results"), os.path.join(out, "rec.jsonl")])[0], 0)
            for image_id, dets in expected["detections"].items():
                scene, frame = image_id.split("/")
                with open(os.path.join(out, "det", scene, f"{frame}.json")) as f:
                    got = json.load(f)
                self.assertEqual(len(got), len(dets))
                for g, e in zip(got, dets):
                    self.assertEqual((g["image_id"], g["category"], g["score"]), (image_id, e["category"], e["score"]))
                    h, w = g["segmentation"]["size"]
                    self.assertEqual((w, h), tuple(expected["image_size"]))
                    self.assertEqual(mask_indices(decode_counts(g["segmentation"]["counts"]), h, w), e["mask"])
                    if "bbox" in g:  # COCO [x, y, w, h] -> msos's inclusive box
                        x, y, bw, bh = g["bbox"]
                        self.assertEqual([x, y, x + bw - 1, y + bh - 1], e["bbox"])
                    else:
                        self.assertEqual(e["category"], "bottle")  # the empty roi
            for name, gt in expected["gts"].items():
                with open(os.path.join(out, "gts", name)) as f:
                    got = json.load(f)
                for key, value in gt.items():
                    self.assertEqual(got[key], value, key)
            with open(os.path.join(out, "rec.jsonl")) as f:
                lines = [json.loads(line) for line in f if line.strip()]
            self.assertEqual(lines, expected["records"])

    def test_plain_lists(self):
        self.check(plain=True)

    @unittest.skipUnless(np is not None, "numpy is not installed")
    def test_numpy_arrays(self):
        self.check(plain=False)


class Rle(unittest.TestCase):
    def test_pure_and_numpy_runs_agree_and_round_trip(self):
        rng = random.Random(3)
        for _ in range(200):
            h, w = rng.randint(1, 12), rng.randint(1, 12)
            bits = [[rng.random() < 0.4 for _ in range(w)] for _ in range(h)]
            runs = convert.runs_of_column_major(bits[y][x] for x in range(w) for y in range(h))
            self.assertEqual(sum(runs), h * w)
            self.assertEqual(decode_counts(convert.encode_counts(runs)), runs)
            if np is not None:
                self.assertEqual(convert.runs_numpy(np.array(bits)), runs)

    @unittest.skipUnless(mask_util is not None and np is not None, "pycocotools is not installed")
    def test_strings_are_pycocotools_strings(self):
        rng = np.random.default_rng(5)
        for _ in range(200):
            h, w = int(rng.integers(1, 60)), int(rng.integers(1, 60))
            m = (rng.random((h, w)) < rng.uniform(0.02, 0.98)).astype(np.uint8)
            ours = convert.encode_counts(convert.runs_numpy(m))
            theirs = mask_util.encode(np.asfortranarray(m))["counts"].decode("ascii")
            self.assertEqual(ours, theirs)


class BadInputs(unittest.TestCase):
    def expect_error(self, command, data, needle, name="results_val_00000_0001.pkl"):
        with tempfile.TemporaryDirectory() as tmp:
            folder = os.path.join(tmp, "in")
            os.makedirs(folder)
            path = os.path.join(folder, name)
            with open(path, "wb") as f:
                if isinstance(data, bytes):
                    f.write(data)
                else:
                    pickle.dump(data, f)
            out = os.path.join(tmp, "out.jsonl" if command == "records" else "out")
            code, err = run_main([command, folder, out])
            self.assertEqual(code, 1, err)
            self.assertIn(name, err)
            self.assertIn(needle, err)
            self.assertFalse(os.path.exists(out) and (os.path.isfile(out) or os.listdir(out)), "output written")

    def test_bad_pickles_name_the_file(self):
        gt = dict(fixtures.GT, gt_handle_visibility=[0, 1])
        masks = fixtures.masks_hwn([fixtures.MUG])
        self.expect_error("gts", {"gt_class_ids": [1]}, "'gt_RTs'")
        self.expect_error("gts", dict(gt, gt_class_ids=[7, 2]), "gt_class_ids[0] = 7")
        self.expect_error("gts", dict(gt, gt_class_ids=[6]), "different lengths")
        bad_rt = [row[:] for row in fixtures.GT_RTS[0]]
        bad_rt[3] = [0.0, 0.0, 1.0, 1.0]
        self.expect_error("gts", dict(gt, gt_RTs=[bad_rt, fixtures.GT_RTS[1]]), "not [0, 0, 0, 1]")
        self.expect_error("gts", dict(gt, gt_handle_visibility=[2, 1]), "not 0 or 1")
        self.expect_error("records", gt, "'pred_class_ids'")
        self.expect_error("detections", {"class_ids": [6], "rois": [[5, 4, 15, 20]], "scores": [0.5], "masks": [[0] * 3] * 3}, "masks are not an [H, W, N] array")
        self.expect_error("detections", {"class_ids": [6, 1], "rois": [[5, 4, 15, 20]], "scores": [0.5, 0.4], "masks": masks}, "different lengths")
        self.expect_error("detections", {"class_ids": [6], "rois": [[5, 4, 15, 20]], "scores": [0.5], "masks": masks}, "not named results_", name="results_bad.pkl")
        self.expect_error("detections", [1, 2], "not a dict")
        self.expect_error("detections", b"\x80\x04not a pickle", "cannot read the pickle")


if __name__ == "__main__":
    unittest.main(verbosity=2)
