"""Training batches of the detector/2 (scripts/msos_nets.py::DetectorNetV2).

Inputs come from `msos crops --no-instances` (`detector2_*.safetensors`): synthetic frames
letterboxed into the training canvas by the Rust code inference uses, with their instance maps.
This module only augments them and makes the targets; it never re-implements the letterbox.

* **Augmentation** (seeded by the trainer's RNGs): random scale (0.55-1.6, log-uniform),
  translation and horizontal flip as one affine warp of image and instance map (the area warped
  in from outside the canvas is padding, as inference pads); colour (brightness, contrast,
  saturation, per-channel gain, gamma), Gaussian blur and noise.
* **Real negatives**: photographs with none of the six classes (the photo bank,
  scripts/photo_bank/), a random crop each, resized into the canvas; no object, so every target
  is background. They teach the network what is not an object.
* **Targets** at the output stride 4 (cell centres at canvas (4i + 2, 4j + 2)): the class of the
  pixel at each cell centre (instances under MIN_INSTANCE_PX canvas pixels are ignored); the
  centre heat map, a Gaussian per instance around its centre of mass (sigma from the instance's
  box, CenterNet-style, 1 at the cell nearest the centre); and at each cell of an instance the
  vector from the cell centre to the instance's centre, in canvas pixels.
"""
from __future__ import annotations

import json
import pathlib

import numpy as np
import torch
from safetensors.numpy import load_file
from torch.nn import functional as F

STRIDE = 4
MIN_INSTANCE_PX = 24  # canvas pixels; smaller instances are ignored (neither object nor background)
IGNORE = 255
# The scale augmentation's range (log-uniform) unless `train.py --scale-range` says otherwise: the
# canvases are 320×240 frames; 1.5 shows objects as large as the shipped 480-pixel letterbox does.
SCALE_RANGE = (0.55, 1.6)


def normalise(images, mean, std):
    """The network input from canvases `[N,3,H,W]` of values 0..255 (torch or numpy): per
    channel `(x / 255 - mean) / std`, with the shards' `rgb_mean` / `rgb_std` shaped `[1,3,1,1]`
    (the contract's `msos.rgb_mean` / `msos.rgb_std`, which the Rust side applies at inference)."""
    return (images / 255.0 - mean) / std


class DetectorV2Data:
    def __init__(self, folder: pathlib.Path, negatives: pathlib.Path | None, negative_fraction: float,
                 object_class_weight: float = 2.0, device: str = "cpu",
                 scale_range: tuple[float, float] = SCALE_RANGE):
        files = sorted(folder.glob("detector2_*.safetensors"))
        if not files:
            raise SystemExit(f"no detector2_*.safetensors in {folder} (run `msos crops --no-instances`)")
        parts = [load_file(str(f)) for f in files]
        self.images = np.concatenate([p["image"] for p in parts])  # [N,H,W,3] u8
        self.instances = np.concatenate([p["instances"] for p in parts])  # [N,H,W] u8
        self.classes = np.concatenate([p["classes"] for p in parts])  # [N,65] u8
        self.meta = json.loads((folder / "meta.json").read_text())
        self.height, self.width = self.images.shape[1:3]
        self.pad = np.round(np.array(self.meta["rgb_mean"]) * 255.0).astype(np.float32)
        self.mean = torch.tensor(self.meta["rgb_mean"], dtype=torch.float32).view(1, 3, 1, 1)
        self.std = torch.tensor(self.meta["rgb_std"], dtype=torch.float32).view(1, 3, 1, 1)
        self.negatives = load_negatives(negatives) if negatives else []
        self.negative_fraction = negative_fraction if self.negatives else 0.0
        self.object_class_weight = object_class_weight
        if not 0.0 < scale_range[0] <= scale_range[1]:
            raise SystemExit(f"--scale-range {scale_range[0]} {scale_range[1]}: need 0 < LO <= HI")
        self.scale_range = (float(scale_range[0]), float(scale_range[1]))
        # Augmentation and targets run where the network trains (a GPU makes them cheap).
        self.device = torch.device(device)
        self.mean, self.std = self.mean.to(self.device), self.std.to(self.device)

    def __len__(self):
        return len(self.images)

    def batch(self, idx: np.ndarray) -> dict:
        n_neg = int(round(len(idx) * self.negative_fraction))
        idx = idx[: len(idx) - n_neg]
        dev = self.device
        images = torch.from_numpy(self.images[idx]).to(dev).permute(0, 3, 1, 2).float()
        inst = torch.from_numpy(self.instances[idx]).to(dev).float().unsqueeze(1)
        classes = torch.from_numpy(self.classes[idx].astype(np.int64)).to(dev)
        images, inst = random_affine(images, inst, torch.from_numpy(self.pad).to(dev), self.scale_range)
        if n_neg:
            neg = torch.from_numpy(np.stack([self.negative_crop() for _ in range(n_neg)])).to(dev).permute(0, 3, 1, 2).float()
            images = torch.cat([images, neg])
            inst = torch.cat([inst, torch.zeros(n_neg, 1, self.height, self.width, device=dev)])
            classes = torch.cat([classes, torch.zeros(n_neg, classes.shape[1], dtype=torch.int64, device=dev)])
        images = colour_jitter(images)
        x = normalise(images, self.mean, self.std)
        targets = make_targets(inst[:, 0].round().long(), classes)
        return {"image": x.contiguous(memory_format=torch.channels_last), **targets,
                "object_class_weight": self.object_class_weight}

    def negative_crop(self) -> np.ndarray:
        """A random crop of a random negative photo, resized to fill the canvas."""
        from PIL import Image

        photo = self.negatives[np.random.randint(len(self.negatives))]
        ph, pw = photo.shape[:2]
        aspect = self.width / self.height * np.exp(np.random.uniform(-0.2, 0.2))
        area = np.random.uniform(0.15, 1.0) * pw * ph
        cw = int(min(pw, np.sqrt(area * aspect)))
        ch = int(min(ph, cw / aspect))
        x0 = np.random.randint(0, pw - cw + 1)
        y0 = np.random.randint(0, ph - ch + 1)
        crop = Image.fromarray(photo[y0:y0 + ch, x0:x0 + cw])
        out = np.asarray(crop.resize((self.width, self.height), Image.BILINEAR))
        return out[:, ::-1].copy() if np.random.rand() < 0.5 else out


def load_negatives(folder: pathlib.Path) -> list[np.ndarray]:
    """Every JPEG/PNG under the folder, shrunk so its longer side is at most 640 px."""
    from PIL import Image

    photos = []
    for path in sorted(folder.rglob("*")):
        if path.suffix.lower() not in (".jpg", ".jpeg", ".png"):
            continue
        with Image.open(path) as im:
            im = im.convert("RGB")
            im.thumbnail((640, 640))
            photos.append(np.asarray(im))
    if not photos:
        raise SystemExit(f"no photographs in {folder}")
    print(f"negatives: {len(photos)} photographs from {folder}")
    return photos


def random_affine(images: torch.Tensor, inst: torch.Tensor, pad: torch.Tensor,
                  scale_range: tuple[float, float] = SCALE_RANGE) -> tuple[torch.Tensor, torch.Tensor]:
    """Scale (log-uniform in `scale_range`), translate and flip each sample (one warp for image
    and instance map)."""
    b = images.shape[0]
    scale = torch.from_numpy(np.exp(np.random.uniform(np.log(scale_range[0]), np.log(scale_range[1]), b))).float()
    flip = torch.from_numpy(np.where(np.random.rand(b) < 0.5, -1.0, 1.0)).float()
    # Output point p maps to input (p - t) / s (normalised coordinates); shifts keep some of the
    # image in view.
    span = (1.0 - 1.0 / scale).abs() + 0.3
    tx = torch.from_numpy(np.random.uniform(-1.0, 1.0, b)).float() * span
    ty = torch.from_numpy(np.random.uniform(-1.0, 1.0, b)).float() * span
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0] = flip / scale
    theta[:, 1, 1] = 1.0 / scale
    theta[:, 0, 2] = tx
    theta[:, 1, 2] = ty
    grid = F.affine_grid(theta.to(images.device), list(images.shape), align_corners=False)
    pad = pad.view(1, 3, 1, 1)
    images = F.grid_sample(images - pad, grid, mode="bilinear", padding_mode="zeros", align_corners=False) + pad
    inst = F.grid_sample(inst, grid, mode="nearest", padding_mode="zeros", align_corners=False)
    return images, inst


def colour_jitter(images: torch.Tensor) -> torch.Tensor:
    b = images.shape[0]

    def u(lo, hi, *shape):
        return torch.from_numpy(np.random.uniform(lo, hi, (b, *shape))).float().to(images.device)

    x = images / 255.0
    x = x * u(0.6, 1.4, 1, 1, 1) * u(0.85, 1.15, 3, 1, 1)  # brightness, channel gains
    mean = x.mean(dim=(1, 2, 3), keepdim=True)
    x = (x - mean) * u(0.6, 1.4, 1, 1, 1) + mean  # contrast
    grey = x.mean(dim=1, keepdim=True)
    x = (x - grey) * u(0.5, 1.5, 1, 1, 1) + grey  # saturation
    x = x.clamp(0, 1) ** u(0.7, 1.4, 1, 1, 1)  # gamma
    sigma = np.random.uniform(0.0, 1.6, b) * (np.random.rand(b) < 0.4)
    for k in np.nonzero(sigma > 0.3)[0]:
        x[k:k + 1] = gaussian_blur(x[k:k + 1], float(sigma[k]))
    x = x + torch.randn_like(x) * u(0.0, 0.03, 1, 1, 1)
    return (x.clamp(0, 1) * 255.0)


def gaussian_blur(x: torch.Tensor, sigma: float) -> torch.Tensor:
    r = max(1, int(round(2.5 * sigma)))
    t = torch.arange(-r, r + 1, dtype=torch.float32, device=x.device)
    k = torch.exp(-0.5 * (t / sigma) ** 2)
    k = (k / k.sum()).view(1, 1, 1, -1).repeat(3, 1, 1, 1)
    x = F.conv2d(F.pad(x, (r, r, 0, 0), mode="replicate"), k, groups=3)
    return F.conv2d(F.pad(x, (0, 0, r, r), mode="replicate"), k.transpose(2, 3), groups=3)


def make_targets(inst: torch.Tensor, classes: torch.Tensor) -> dict[str, torch.Tensor]:
    """Targets at stride 4 from canvas instance maps [B,H,W] (0 = none) and class tables [B,K]."""
    b, h, w = inst.shape
    gh, gw = h // STRIDE, w // STRIDE
    cell = inst[:, STRIDE // 2::STRIDE, STRIDE // 2::STRIDE][:, :gh, :gw]  # instance at each cell centre
    dev = inst.device
    cy = (torch.arange(gh, dtype=torch.float32, device=dev) + 0.5) * STRIDE
    cx = (torch.arange(gw, dtype=torch.float32, device=dev) + 0.5) * STRIDE
    heat = torch.zeros(b, gh, gw, device=dev)
    offset = torch.zeros(b, 2, gh, gw, device=dev)
    semantic = torch.zeros(b, gh, gw, dtype=torch.int64, device=dev)
    offset_weight = torch.zeros(b, gh, gw, device=dev)
    ys = torch.arange(h, dtype=torch.float32, device=dev).view(h, 1) + 0.5
    xs = torch.arange(w, dtype=torch.float32, device=dev).view(1, w) + 0.5
    centres = 0
    for k in range(b):
        for i in torch.unique(inst[k]).tolist():
            if i == 0:
                continue
            m = inst[k] == i
            area = int(m.sum())
            here = cell[k] == i
            if area < MIN_INSTANCE_PX or classes[k, i] == 0:
                semantic[k][here] = IGNORE
                continue
            semantic[k][here] = classes[k, i]
            mx = (xs * m).sum() / area
            my = (ys * m).sum() / area
            rows = torch.nonzero(m.any(1))
            cols = torch.nonzero(m.any(0))
            bh = float(rows.max() - rows.min() + 1)
            bw = float(cols.max() - cols.min() + 1)
            sigma = max(2.0, 0.12 * (bw * bh) ** 0.5)
            g = torch.exp(-((cx.view(1, gw) - mx) ** 2 + (cy.view(gh, 1) - my) ** 2) / (2 * sigma * sigma))
            pj = min(gh - 1, max(0, int(my // STRIDE)))
            pi = min(gw - 1, max(0, int(mx // STRIDE)))
            g[pj, pi] = 1.0
            heat[k] = torch.maximum(heat[k], g)
            offset[k, 0][here] = (mx - cx.view(1, gw).expand(gh, gw))[here]
            offset[k, 1][here] = (my - cy.view(gh, 1).expand(gh, gw))[here]
            offset_weight[k][here] = 1.0
            centres += 1
    return {"semantic": semantic, "heat": heat, "offset": offset, "offset_weight": offset_weight,
            "centres": torch.tensor(float(centres), device=dev)}


def detector2_loss(model, batch):
    """Cross-entropy on the classes (over all cells, plus `object_class_weight` times over object
    cells alone), CenterNet's penalty-reduced focal loss on the heat map
    (per centre), L1 on the offsets (over instance cells, in units of 16 canvas pixels)."""
    semantic, heat, offset = model(batch["image"])
    # Object cells are a few per cent of the canvas: their cross-entropy is averaged on its own
    # and added, or the classes drown in the background (a first run learned object vs
    # background but called every object a laptop).
    per_cell = F.cross_entropy(semantic, batch["semantic"], ignore_index=IGNORE, reduction="none")
    valid = batch["semantic"] != IGNORE
    objects = valid & (batch["semantic"] > 0)
    l_cls = per_cell[valid].mean() + batch["object_class_weight"] * per_cell[objects].sum() / objects.sum().clamp(min=1)
    p = heat[:, 0].clamp(1e-4, 1 - 1e-4)
    gt = batch["heat"]
    pos = gt >= 1.0
    pos_loss = -(torch.log(p) * (1 - p) ** 2)[pos].sum()
    neg_loss = -(torch.log(1 - p) * p ** 2 * (1 - gt) ** 4)[~pos].sum()
    l_ctr = (pos_loss + neg_loss) / batch["centres"].clamp(min=1.0)
    wgt = batch["offset_weight"]
    l_off = ((offset - batch["offset"]).abs().sum(1) * wgt).sum() / wgt.sum().clamp(min=1.0) / 16.0
    return l_cls + l_ctr + l_off, {"class": l_cls.item(), "centre": l_ctr.item(), "offset": l_off.item()}
