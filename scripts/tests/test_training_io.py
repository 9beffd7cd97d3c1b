"""train.py's data and checkpoint plumbing (issue 12 item 3): memory-mapped shards, mid-epoch
resumption, and `--init` from a shipped ONNX export, each with a known answer.

Needs the training venv (torch, onnx), so it is not part of scripts/test.sh (CI installs no torch);
scripts/tests/release_layouts_e2e.sh runs it:

    .venv/bin/python -m unittest scripts/tests/test_training_io.py
"""
from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import torch
from safetensors.numpy import load_file, save_file

SCRIPTS = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(SCRIPTS))
import msos_nets as nets  # noqa: E402
import train  # noqa: E402

CROP = 32  # the smallest crop the encoder's stride of 16 allows with a 2x2 top


def write_crop_shards(folder: pathlib.Path, rows: list[int], seed: int = 0) -> dict[str, np.ndarray]:
    """Shards of random msos-style crops (`rows` per shard) and a meta.json; returns the rows
    concatenated, as the old loader would have."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    parts = []
    for i, n in enumerate(rows):
        part = {
            "input": rng.normal(size=(n, 4, CROP, CROP)).astype(np.float32),
            "voxels": (rng.random((n, 32, 32, 32)) < 0.2).astype(np.uint8),
            "z_noce": rng.uniform(0.002, 0.004, n).astype(np.float32),
            "r_norm": rng.uniform(0.05, 0.15, n).astype(np.float32),
            "tau": rng.uniform(0.5, 2.0, n).astype(np.float32),
            "focal_px": rng.uniform(400, 1600, n).astype(np.float32),
            "class_id": rng.integers(1, 7, n).astype(np.int64),
        }
        save_file(part, str(folder / f"crops_{i:04d}.safetensors"))
        parts.append(part)
    (folder / "meta.json").write_text(json.dumps({"crop_size": CROP, "voxel_size": 32, "data_seed": seed, "frames": sum(rows)}))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


class MemoryMappedShards(unittest.TestCase):
    def test_rows_across_shards_equal_the_concatenation(self):
        with tempfile.TemporaryDirectory() as tmp:
            want = write_crop_shards(pathlib.Path(tmp), [5, 1, 7])
            data, meta = train.load_shards(pathlib.Path(tmp), "crops")
            self.assertEqual(meta["crop_size"], CROP)
            self.assertEqual(sorted(data), sorted(want))
            rng = np.random.default_rng(1)
            for _ in range(20):
                idx = np.sort(rng.choice(13, size=rng.integers(1, 13), replace=False))
                for k in want:
                    got = data[k][idx]
                    self.assertEqual(got.dtype, want[k].dtype)
                    np.testing.assert_array_equal(got, want[k][idx])
            self.assertEqual(len(data["input"]), 13)
            with self.assertRaises(IndexError):
                data["z_noce"][np.array([13])]

    def test_float16_inputs_train_as_float32_and_mix_with_float32_shards(self):
        # `msos crops --input-f16` shards beside float32 ones: rows come out in float32, a
        # float32 shard's values exactly, a float16 shard's as their float16 values.
        with tempfile.TemporaryDirectory() as tmp:
            folder = pathlib.Path(tmp)
            want = write_crop_shards(folder, [4, 3])
            half = dict(want)
            second = load_file(str(folder / "crops_0001.safetensors"))
            second["input"] = second["input"].astype(np.float16)
            save_file(second, str(folder / "crops_0001.safetensors"))
            half["input"] = np.concatenate([want["input"][:4], want["input"][4:].astype(np.float16).astype(np.float32)])
            data, _ = train.load_shards(folder, "crops")
            self.assertEqual(data["input"].dtype, np.float32)
            idx = np.array([0, 3, 4, 6])
            batch = train.to_batch(data, ["input", "z_noce"], idx)
            self.assertEqual(batch["input"].dtype, torch.float32)
            np.testing.assert_array_equal(batch["input"].numpy(), half["input"][idx])
            self.assertFalse(np.array_equal(half["input"][4:], want["input"][4:]))  # the half shard was rounded
            only_half = folder / "only_half"
            only_half.mkdir()
            save_file(second, str(only_half / "crops_0000.safetensors"))
            (only_half / "meta.json").write_text((folder / "meta.json").read_text())
            data, _ = train.load_shards(only_half, "crops")
            batch = train.to_batch(data, ["input"], np.array([0, 2]))
            self.assertEqual(batch["input"].dtype, torch.float32)
            np.testing.assert_array_equal(batch["input"].numpy(), half["input"][[4, 6]])

    def test_a_shard_with_another_crop_size_or_a_missing_tensor_is_refused(self):
        with tempfile.TemporaryDirectory() as tmp:
            folder = pathlib.Path(tmp)
            write_crop_shards(folder, [3])
            save_file({"input": np.zeros((2, 4, 16, 16), np.float32), "voxels": np.zeros((2, 32, 32, 32), np.uint8),
                       "z_noce": np.zeros(2, np.float32), "r_norm": np.zeros(2, np.float32), "tau": np.zeros(2, np.float32),
                       "focal_px": np.zeros(2, np.float32), "class_id": np.zeros(2, np.int64)},
                      str(folder / "crops_0001.safetensors"))
            with self.assertRaisesRegex(SystemExit, "crops_0001.safetensors: input has rows of shape"):
                train.load_shards(folder, "crops")
            save_file({"input": np.zeros((2, 4, CROP, CROP), np.float32)}, str(folder / "crops_0001.safetensors"))
            with self.assertRaisesRegex(SystemExit, "crops_0001.safetensors: no tensor"):
                train.load_shards(folder, "crops")


def run_train(*args: str) -> str:
    out = subprocess.run([sys.executable, str(SCRIPTS / "train.py"), *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise AssertionError(f"train.py {' '.join(args)} failed:\n{out.stdout}\n{out.stderr}")
    return out.stdout


class MidEpochResumption(unittest.TestCase):
    def test_a_run_stopped_after_every_step_ends_bit_identical_to_one_run(self):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = pathlib.Path(tmp)
            write_crop_shards(tmp / "data", [10, 6])
            common = ["--model", "msos", "--data", str(tmp / "data"), "--epochs", "2", "--batch", "4",
                      "--lr", "1e-3", "--threads", "1", "--seed", "3"]
            run_train(*common, "--out", str(tmp / "whole"))
            # --max-minutes 1e-9: every run stops (resumably) after its first step.
            stops = 0
            while True:
                log = run_train(*common, "--out", str(tmp / "pieces"), "--max-minutes", "1e-9")
                if "rerun the same command" not in log:
                    break
                stops += 1
                ckpt = torch.load(tmp / "pieces" / "last.pt", weights_only=False)
                if ckpt["epoch"] >= 2:
                    break
                self.assertLess(stops, 20)
            self.assertGreaterEqual(stops, 6)  # 2 epochs x 4 steps, stopped inside each epoch too
            whole = torch.load(tmp / "whole" / "last.pt", weights_only=False)
            pieces = torch.load(tmp / "pieces" / "last.pt", weights_only=False)
            self.assertEqual(whole["epoch"], pieces["epoch"])
            for k, v in whole["model"].items():
                self.assertTrue(torch.equal(v, pieces["model"][k]), k)
            logs = [(tmp / d / "log.jsonl").read_text().splitlines() for d in ("whole", "pieces")]
            strip = lambda line: {k: v for k, v in json.loads(line).items() if k != "samples_per_s"}  # noqa: E731
            self.assertEqual([strip(x) for x in logs[0]], [strip(x) for x in logs[1]])


class FlipAugment(unittest.TestCase):
    def test_a_flipped_sample_is_its_crop_and_voxels_mirrored_and_nothing_else(self):
        rng = np.random.default_rng(5)
        batch = {"input": torch.from_numpy(rng.normal(size=(64, 4, CROP, CROP)).astype(np.float32)),
                 "voxels": torch.from_numpy((rng.random((64, 32, 32, 32)) < 0.3).astype(np.uint8)),
                 "z_noce": torch.from_numpy(rng.uniform(0.002, 0.004, 64).astype(np.float32))}
        torch.manual_seed(0)
        out = train.flip_augment(batch, 0.5)
        flipped = [i for i in range(64) if not torch.equal(out["input"][i], batch["input"][i])]
        self.assertTrue(10 < len(flipped) < 54, len(flipped))  # about half, seeded
        for i in range(64):
            mirrored = i in flipped
            # Crop columns reversed (image x), voxels along their last index (x of [z][y][x]).
            want_in = batch["input"][i].flip(-1) if mirrored else batch["input"][i]
            want_vox = batch["voxels"][i].flip(-1) if mirrored else batch["voxels"][i]
            self.assertTrue(torch.equal(out["input"][i], want_in), i)
            self.assertTrue(torch.equal(out["voxels"][i], want_vox), i)
        self.assertTrue(out["z_noce"] is batch["z_noce"])
        # A voxel at x index 3 of a flipped sample moves to x index 28, its y and z kept.
        one = {"input": torch.zeros(1, 4, CROP, CROP), "voxels": torch.zeros(1, 32, 32, 32, dtype=torch.uint8)}
        one["voxels"][0, 7, 11, 3] = 1
        one["input"][0, 3, 5, 2] = 1.0
        got = train.flip_augment(one, 1.0)
        self.assertEqual(torch.nonzero(got["voxels"][0]).tolist(), [[7, 11, 28]])
        self.assertEqual(torch.nonzero(got["input"][0]).tolist(), [[3, 5, CROP - 3]])
        self.assertTrue(train.flip_augment(one, 0.0) is one)
        # The same torch seed flips the same samples (the run's RNG state is checkpointed).
        torch.manual_seed(0)
        again = train.flip_augment(batch, 0.5)
        self.assertTrue(torch.equal(again["input"], out["input"]))

    def test_flipping_is_refused_with_the_nocs_term(self):
        with tempfile.TemporaryDirectory() as tmp:
            write_crop_shards(pathlib.Path(tmp) / "data", [4])
            out = subprocess.run([sys.executable, str(SCRIPTS / "train.py"), "--model", "msos2", "--data", str(pathlib.Path(tmp) / "data"),
                                  "--out", str(pathlib.Path(tmp) / "run"), "--epochs", "1", "--batch", "2", "--flip-augment", "0.5"],
                                 capture_output=True, text=True)
            self.assertNotEqual(out.returncode, 0)
            self.assertIn("--flip-augment: only for --model msos, or msos2 with --nocs-weight 0", out.stderr)


def export(tmp: pathlib.Path, name: str, net, model_name: str, meta: dict, check: bool = True) -> subprocess.CompletedProcess:
    """Saves `net` as a train.py checkpoint `tmp/NAME.pt` and exports it to `tmp/NAME.onnx`."""
    torch.save({"model": net.state_dict(), "meta": meta, "model_name": model_name, "seed": 0, "epoch": 1}, tmp / f"{name}.pt")
    return subprocess.run([sys.executable, str(SCRIPTS / "export_onnx.py"), "--checkpoint", str(tmp / f"{name}.pt"),
                           "--out", str(tmp / f"{name}.onnx")], check=check, capture_output=True, text=True)


def perturb_batchnorms(net) -> None:
    """Batch statistics and affine maps far from a fresh network's, so a lost BatchNorm fold shows."""
    for m in net.modules():
        if isinstance(m, (torch.nn.BatchNorm2d, torch.nn.BatchNorm3d)):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.2, 3.0)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.3, 0.3)


class Exports(unittest.TestCase):
    """A msos/2 network (torch seed 5) exported, in a temporary folder."""

    def setUp(self):
        self._dir = tempfile.TemporaryDirectory()
        torch.manual_seed(5)
        self.tmp, self.net = pathlib.Path(self._dir.name), nets.MsosNetV2(CROP, 32)

    def tearDown(self):
        self._dir.cleanup()

    def test_a_folded_export_imports_to_the_same_function_and_a_wrong_one_is_refused(self):
        tmp, net = self.tmp, self.net
        perturb_batchnorms(net)
        export(tmp, "msos", net, "msos2", {"crop_size": CROP, "voxel_size": 32, "data_seed": 0})
        onnx_path = tmp / "msos.onnx"

        torch.manual_seed(6)
        fresh = nets.MsosNetV2(CROP, 32)
        rows = {"input": torch.randn(64, 4, CROP, CROP)}
        check = train.init_from_onnx(fresh, "msos2", onnx_path, lambda idx: {"input": rows["input"][idx]}, 64)
        # 20 encoder convolutions, the voxel head's reduce and the depth head's first layer.
        self.assertEqual(check["folded_pairs"], 22)
        x = torch.randn(8, 4, CROP, CROP)
        net.eval()
        fresh.eval()
        with torch.no_grad():
            want, got = net(x)[:3], fresh(x)[:3]
        for w, g in zip(want, got):
            self.assertLess(float((w - g).abs().max() / w.abs().max()), 1e-4)

        # A NOCS network's export does not line up with msos/2's convolutions.
        export(tmp, "nocs", nets.NocsNet(), "nocs", {"crop_size": CROP})
        with self.assertRaises(SystemExit):
            train.init_from_onnx(nets.MsosNetV2(CROP, 32), "msos2", tmp / "nocs.onnx",
                                 lambda idx: {"input": rows["input"][idx]}, 64)

    def test_a_nocs_export_imports_to_the_same_function(self):
        # nocs/1 has one output: the check once compared its first row with the whole batch.
        nocs = nets.NocsNet()
        perturb_batchnorms(nocs)
        export(self.tmp, "nocs", nocs, "nocs", {"crop_size": CROP})
        torch.manual_seed(6)
        fresh, rows = nets.NocsNet(), torch.randn(64, 4, CROP, CROP)
        check = train.init_from_onnx(fresh, "nocs", self.tmp / "nocs.onnx", lambda idx: {"input": rows[idx]}, 64)
        self.assertEqual(check["folded_pairs"], 10)
        self.assertLess(check["max_rel_diff_nocs"], 1e-4)
        x = torch.randn(8, 4, CROP, CROP)
        nocs.eval()
        fresh.eval()
        with torch.no_grad():
            want, got = nocs(x), fresh(x)
        self.assertLess(float((want - got).abs().max()), 1e-4)

    def test_a_detector2_export_imports_to_the_same_function(self):
        # Three outputs, a global-pool branch whose BatchNorm sees 1x1 maps, depthwise convolutions.
        det = nets.DetectorNetV2(12)
        perturb_batchnorms(det)
        export(self.tmp, "detector", det, "detector2", {"width": 12, "image_width": 320, "image_height": 240})
        torch.manual_seed(6)
        fresh, rows = nets.DetectorNetV2(12), torch.randn(64, 3, 96, 128)
        check = train.init_from_onnx(fresh, "detector2", self.tmp / "detector.onnx", lambda idx: {"image": rows[idx]}, 64)
        self.assertGreater(check["folded_pairs"], 5)
        for name in ("semantic", "center", "offset"):
            self.assertLess(check[f"max_rel_diff_{name}"], 1e-4)
        x = torch.randn(2, 3, 128, 96)  # another aspect ratio than the calibration batch
        det.eval()
        fresh.eval()
        with torch.no_grad():
            for w, g in zip(det(x), fresh(x)):
                self.assertLess(float((w - g).abs().max() / w.abs().max()), 1e-4)

    def test_ray_frame_targets_export_as_msos_3_and_are_refused_by_msos_1(self):
        import onnx
        tmp, net = self.tmp, self.net
        contracts = {}
        for frame in ["camera", "ray"]:
            export(tmp, frame, net, "msos2", {"crop_size": CROP, "voxel_size": 32, "data_seed": 0, "voxel_frame": frame})
            props = {p.key: p.value for p in onnx.load(str(tmp / f"{frame}.onnx")).metadata_props}
            contracts[frame] = props["msos.contract"]
        self.assertEqual(contracts, {"camera": "msos/2", "ray": "msos/3"})
        # msos/1 cannot say its voxels are in the ray frame: refused.
        out = export(tmp, "v1", nets.MsosNet(CROP, 32), "msos", {"crop_size": CROP, "voxel_size": 32, "voxel_frame": "ray"}, check=False)
        self.assertNotEqual(out.returncode, 0)
        self.assertIn("ray-frame voxels are a msos/3 (--model msos2) contract, not msos's", out.stderr)
        # A NOCS network learns no voxels: trained on ray-frame crops it is still nocs/1.
        export(tmp, "nocs", nets.NocsNet(), "nocs", {"crop_size": CROP, "voxel_frame": "ray"})
        props = {p.key: p.value for p in onnx.load(str(tmp / "nocs.onnx")).metadata_props}
        self.assertEqual(props["msos.contract"], "nocs/1")


class DetectorScaleAugmentation(unittest.TestCase):
    def test_the_warp_scales_by_a_draw_from_the_given_range(self):
        import detector2_data

        # A horizontal ramp (value = column): after a warp by scale s the centre's columns step by
        # 1/s (the flip only changes the sign), whatever the shift, which keeps the centre inside.
        h, w = 48, 64
        ramp = torch.arange(w, dtype=torch.float32).view(1, 1, 1, w).expand(8, 3, h, w).contiguous()
        inst = torch.zeros(8, 1, h, w)
        pad = torch.zeros(3)
        for lo, hi in [(2.0, 2.0), (0.8, 0.8), (0.9, 2.2)]:
            np.random.seed(3)
            out, _ = detector2_data.random_affine(ramp, inst, pad, (lo, hi))
            step = (out[:, 0, h // 2, w // 2 + 1] - out[:, 0, h // 2, w // 2 - 1]).abs() / 2.0
            scales = 1.0 / step
            self.assertTrue(bool(((scales > lo - 1e-3) & (scales < hi + 1e-3)).all()), (lo, hi, scales.tolist()))
        # The default range is the one the shipped detector/2 was trained with.
        self.assertEqual(detector2_data.SCALE_RANGE, (0.55, 1.6))


if __name__ == "__main__":
    unittest.main()
