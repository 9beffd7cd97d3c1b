"""The binned NOCS head (issue 12 item 2): its decoding and its loss, with known answers.

Needs the training venv (torch), so it is not part of scripts/test.sh (CI installs no torch);
scripts/tests/release_layouts_e2e.sh runs it:

    .venv/bin/python -m unittest scripts/tests/test_nocs_bins.py
"""
from __future__ import annotations

import math
import pathlib
import sys
import unittest

import torch

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
import msos_nets as nets  # noqa: E402
import train  # noqa: E402

BINS = 32


def one_hot_logits(values: torch.Tensor, bins: int = BINS, peak: float = 30.0) -> torch.Tensor:
    """[..., H, W] values in [0, 1] -> [..., bins, H, W] logits peaked at each value's bin."""
    idx = (values * bins).floor().clamp(0, bins - 1).long()
    logits = torch.zeros(*values.shape[:-2], bins, *values.shape[-2:])
    return logits.scatter(-3, idx.unsqueeze(-3), peak)


def sym(class_id: torch.Tensor, handle_visible: torch.Tensor | None = None) -> torch.Tensor:
    batch = {"class_id": class_id}
    if handle_visible is not None:
        batch["handle_visible"] = handle_visible
    return train.symmetric_instances(batch)


class Symmetry(unittest.TestCase):
    def test_symmetric_classes_and_mugs_with_a_hidden_handle(self):
        classes = torch.tensor([1, 2, 3, 4, 5, 6, 6])
        self.assertEqual(sym(classes).tolist(), [True, True, False, True, False, False, False])
        hidden = torch.tensor([1, 1, 1, 1, 1, 1, 0], dtype=torch.uint8)
        self.assertEqual(sym(classes, hidden).tolist(), [True, True, False, True, False, False, True])
        # Only a mug's handle counts: a camera flagged hidden stays asymmetric.
        self.assertEqual(sym(torch.tensor([3]), torch.tensor([0], dtype=torch.uint8)).tolist(), [False])


class DecodeBins(unittest.TestCase):
    def test_a_peaked_distribution_decodes_to_its_bin_centre(self):
        values = torch.rand(2, 3, 5, 7)
        got = nets.decode_bins(one_hot_logits(values))
        want = ((values * BINS).floor() + 0.5) / BINS
        self.assertLess(float((got - want).abs().max()), 1e-6)

    def test_two_equal_neighbour_bins_decode_to_their_boundary(self):
        logits = torch.full((BINS, 1, 1), -20.0)
        logits[10] = logits[11] = 5.0
        self.assertAlmostEqual(float(nets.decode_bins(logits)), 11 / BINS, places=5)

    def test_two_distant_peaks_decode_to_the_larger_not_between(self):
        logits = torch.full((BINS, 1, 1), -20.0)
        logits[4], logits[27] = 6.0, 5.0
        self.assertAlmostEqual(float(nets.decode_bins(logits)), 4.5 / BINS, places=4)
        # The expectation decodes between them, weighted by their probabilities.
        p4 = math.exp(6.0) / (math.exp(6.0) + math.exp(5.0))
        want = (p4 * 4.5 + (1 - p4) * 27.5) / BINS
        self.assertAlmostEqual(float(nets.decode_bins(logits, "mean")), want, places=4)
        with self.assertRaises(ValueError):
            nets.decode_bins(logits, "median")


class BinsHead(unittest.TestCase):
    def test_forward_is_the_decoded_logits_repeated_over_each_2x2_block(self):
        torch.manual_seed(0)
        net = nets.NocsNet(bins=BINS).eval()
        x = torch.randn(2, 4, 32, 32)
        with torch.no_grad():
            colours = net(x)
            logits = net.forward_raw(x)
        self.assertEqual(tuple(colours.shape), (2, 3 * nets.NUM_CLASSES, 32, 32))
        decoded = nets.decode_bins(logits.view(2, 3 * nets.NUM_CLASSES, BINS, 16, 16))
        self.assertLess(float((colours[:, :, 1::2, ::2] - decoded).abs().max()), 1e-6)
        self.assertLess(float((colours[:, :, ::2, 1::2] - decoded).abs().max()), 1e-6)

    def test_one_class_logits_are_the_full_heads_channels(self):
        torch.manual_seed(1)
        net = nets.NocsNet(bins=BINS).eval()
        x = torch.randn(3, 4, 32, 32)
        classes = torch.tensor([5, 0, 2])
        with torch.no_grad():
            full = net.forward_raw(x)
            chosen = net.forward_raw(x, classes)
        per_class = 3 * BINS
        for i, c in enumerate(classes.tolist()):
            self.assertLess(float((full[i, c * per_class:(c + 1) * per_class] - chosen[i]).abs().max()), 1e-5)


class BinsLoss(unittest.TestCase):
    def setUp(self):
        torch.manual_seed(2)
        # A target constant over each 2x2 block, so the block average is exact.
        self.target = torch.rand(2, 3, 4, 4).repeat_interleave(2, 2).repeat_interleave(2, 3)
        self.valid = torch.ones(2, 8, 8)

    def test_logits_peaked_at_the_targets_bins_give_almost_no_loss_and_uniform_ones_log_bins(self):
        half = self.target[:, :, ::2, ::2]
        peaked = one_hot_logits(half).view(2, 3 * BINS, 4, 4)
        cameras = torch.tensor([3, 3])  # not symmetric
        self.assertLess(float(train.nocs_bins_loss(peaked, self.target, self.valid, sym(cameras), BINS)), 1e-6)
        uniform = torch.zeros(2, 3 * BINS, 4, 4)
        self.assertAlmostEqual(float(train.nocs_bins_loss(uniform, self.target, self.valid, sym(cameras), BINS)), math.log(BINS), places=5)

    def test_a_symmetric_class_forgives_a_rotation_about_y_and_others_do_not(self):
        # Points on a circle about the y axis: rotated by a twelfth of a turn they are the same
        # object, so a bottle's prediction of the rotated target costs nothing; a camera's does.
        angle = torch.linspace(0, 2 * math.pi, 17)[:16].view(1, 4, 4)
        centred = torch.stack([0.3 * torch.cos(angle), torch.full_like(angle, 0.1), 0.3 * torch.sin(angle)], 1)
        target = (centred + 0.5).repeat_interleave(2, 2).repeat_interleave(2, 3)
        rotated = train.symmetric_targets(target[:, :, ::2, ::2])[1]
        logits = one_hot_logits(rotated).view(1, 3 * BINS, 4, 4)
        valid = torch.ones(1, 8, 8)
        bottle = train.nocs_bins_loss(logits, target, valid, sym(torch.tensor([1])), BINS)
        camera = train.nocs_bins_loss(logits, target, valid, sym(torch.tensor([3])), BINS)
        self.assertLess(float(bottle), 1e-6)
        self.assertGreater(float(camera), 1.0)

    def test_blocks_with_fewer_than_two_valid_pixels_are_left_out(self):
        half = self.target[:, :, ::2, ::2]
        logits = one_hot_logits(half).view(2, 3 * BINS, 4, 4)
        logits[:, :, 0, 0] = 0.0  # uniform (loss log BINS) on block (0, 0) ...
        valid = self.valid.clone()
        valid[:, 0:2, 0:2] = 0.0
        valid[:, 0, 0] = 1.0  # ... which holds one valid pixel
        self.assertLess(float(train.nocs_bins_loss(logits, self.target, valid, sym(torch.tensor([3, 6])), BINS)), 1e-6)


if __name__ == "__main__":
    unittest.main()
