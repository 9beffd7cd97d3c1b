"""The PyTorch networks of msos, sized to train on 2 CPU cores.

Every network here is exported to ONNX by `export_onnx.py`; the I/O contract of each export is
written in `models/README.md` and checked by the Rust wrappers in `src/pipeline/models/`.
Inputs are produced by the Rust crop code (`msos crops`), never re-implemented here.

* `MsosNet`   crop [N,4,P,P] -> voxel logits [N,V,V,V] (normalised view frame, grid over
              [-0.5,0.5]^3, index [z][y][x]), z_noce [N], r_norm [N], features [N,C,P/8,P/8]
* `RefineNet` one graph-conv refinement stage of the cubified mesh (Mesh R-CNN style), with
              image features sampled at the vertices' projections
* `NocsNet`   crop [N,4,P,P] -> NOCS coordinates in [0,1] for each of the 6 classes [N,18,P,P]
* `DetectorNet` image [N,3,H,W] -> per-pixel class logits (7) + instance-boundary logit [N,8,H,W]
"""
from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

NUM_CLASSES = 6  # bottle, bowl, camera, can, laptop, mug (ids 1..6; 0 = background)
SYMMETRIC_CLASS_IDS = (1, 2, 4)  # bottle, bowl, can: symmetric about the object y axis

# z_noce and r_norm are predicted in log space around these constants, so the heads start near
# typical values; the exported graph outputs the plain values (exp applied inside).
Z_NOCE_REF = 0.003
R_NORM_REF = 0.1


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.skip = None
        if stride != 1 or cin != cout:
            self.skip = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + (x if self.skip is None else self.skip(x)))


class Encoder(nn.Module):
    """ResNet-18 layout at a reduced width: stride 2 stem, four stages of two blocks."""

    def __init__(self, in_channels: int = 4, width: int = 24):
        super().__init__()
        w = width
        self.stem = nn.Sequential(nn.Conv2d(in_channels, w, 3, 2, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True))
        self.stage1 = nn.Sequential(BasicBlock(w, w, 1), BasicBlock(w, w, 1))
        self.stage2 = nn.Sequential(BasicBlock(w, 2 * w, 2), BasicBlock(2 * w, 2 * w, 1))
        self.stage3 = nn.Sequential(BasicBlock(2 * w, 4 * w, 2), BasicBlock(4 * w, 4 * w, 1))
        self.stage4 = nn.Sequential(BasicBlock(4 * w, 8 * w, 2), BasicBlock(8 * w, 8 * w, 1))
        self.out_channels = 8 * w
        self.mid_channels = 4 * w

    def forward(self, x):
        x = self.stem(x)
        x = self.stage1(x)
        x = self.stage2(x)
        mid = self.stage3(x)  # stride 8
        return mid, self.stage4(mid)  # stride 16


class MsosNet(nn.Module):
    """Shared encoder, voxel head (FC -> 48x4^3 -> 3 transposed 3-D convs -> V^3) and Z head."""

    def __init__(self, crop_size: int = 96, voxel_size: int = 32, width: int = 24):
        super().__init__()
        assert voxel_size == 32, "the voxel head upsamples 4 -> 32"
        self.crop_size = crop_size
        self.voxel_size = voxel_size
        self.encoder = Encoder(4, width)
        c = self.encoder.out_channels
        s = crop_size // 16
        self.reduce = nn.Sequential(nn.Conv2d(c, 64, 1, bias=False), nn.BatchNorm2d(64), nn.ReLU(inplace=True))
        self.voxel_fc = nn.Sequential(nn.Linear(64 * s * s, 256), nn.ReLU(inplace=True), nn.Linear(256, 48 * 4 * 4 * 4), nn.ReLU(inplace=True))
        self.voxel_up = nn.Sequential(
            nn.ConvTranspose3d(48, 32, 4, 2, 1), nn.BatchNorm3d(32), nn.ReLU(inplace=True),
            nn.ConvTranspose3d(32, 16, 4, 2, 1), nn.BatchNorm3d(16), nn.ReLU(inplace=True),
            nn.ConvTranspose3d(16, 1, 4, 2, 1),
        )
        self.z_head = nn.Sequential(
            nn.Conv2d(c, 64, 3, 1, 1, bias=False), nn.BatchNorm2d(64), nn.ReLU(inplace=True), nn.Flatten(),
            nn.Linear(64 * s * s, 128), nn.ReLU(inplace=True), nn.Linear(128, 2),
        )

    def forward_raw(self, x):
        mid, top = self.encoder(x)
        r = self.reduce(top).flatten(1)
        v = self.voxel_fc(r).view(-1, 48, 4, 4, 4)
        voxels = self.voxel_up(v)[:, 0]
        z = self.z_head(top)
        return voxels, z[:, 0], z[:, 1], mid

    def forward(self, x):
        voxels, log_z, log_r, mid = self.forward_raw(x)
        z_noce = Z_NOCE_REF * torch.exp(log_z)
        r_norm = R_NORM_REF * torch.exp(log_r)
        return voxels, z_noce, r_norm, mid


class RefineNet(nn.Module):
    """One graph-conv refinement stage (Mesh R-CNN): vertex features = image features sampled at
    the vertex projections (bilinear) ++ positions; three graph convolutions; tanh offsets.

    Aggregation over neighbours uses a padded neighbour list `nbr [V, K]` whose padding index is V
    (an appended zero row), computed by Gather + ReduceSum: exact and fast in ONNX Runtime, unlike
    the scatter ops that `index_add` exports to (DESIGN §6). Training uses the same formula.
    """

    def __init__(self, feat_channels: int, hidden: int = 96):
        super().__init__()
        self.inp = nn.Linear(feat_channels + 3, hidden)
        self.w0 = nn.ModuleList([nn.Linear(hidden, hidden) for _ in range(3)])
        self.w1 = nn.ModuleList([nn.Linear(hidden, hidden, bias=False) for _ in range(3)])
        self.out = nn.Linear(hidden, 3)

    @staticmethod
    def aggregate(h, nbr):
        # h [B, V, C]; nbr [B, V, K] with padding index V -> zero row
        b, v, c = h.shape
        padded = torch.cat([h, torch.zeros(b, 1, c, dtype=h.dtype)], dim=1)
        k = nbr.shape[2]
        idx = nbr.reshape(b, v * k, 1).expand(b, v * k, c)
        gathered = torch.gather(padded, 1, idx).reshape(b, v, k, c)
        return gathered.sum(dim=2)

    def forward(self, features, verts, verts_uv, nbr):
        # features [B,C,h,w]; verts [B,V,3] (normalised view frame); verts_uv [B,V,2] in [-1,1]
        # (grid_sample convention, align_corners=False); nbr [B,V,K] int64.
        sampled = F.grid_sample(features, verts_uv.unsqueeze(2), mode="bilinear", padding_mode="zeros", align_corners=False)
        sampled = sampled[..., 0].transpose(1, 2)  # [B, V, C]
        h = F.relu(self.inp(torch.cat([sampled, verts], dim=2)))
        for w0, w1 in zip(self.w0, self.w1):
            h = F.relu(w0(h) + w1(self.aggregate(h, nbr)))
        return verts + 0.1 * torch.tanh(self.out(h))


class ConvBnRelu(nn.Sequential):
    def __init__(self, cin, cout, stride=1):
        super().__init__(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class NocsNet(nn.Module):
    """A light U-Net: stride-2 stem, single-conv blocks; 18 sigmoid outputs (xyz per class)."""

    def __init__(self, width: int = 16):
        super().__init__()
        w = width
        self.stem = ConvBnRelu(4, w, 2)  # /2
        self.d1 = nn.Sequential(ConvBnRelu(w, 2 * w, 2), ConvBnRelu(2 * w, 2 * w))  # /4
        self.d2 = nn.Sequential(ConvBnRelu(2 * w, 4 * w, 2), ConvBnRelu(4 * w, 4 * w))  # /8
        self.d3 = nn.Sequential(ConvBnRelu(4 * w, 8 * w, 2), ConvBnRelu(8 * w, 8 * w))  # /16
        self.u2 = ConvBnRelu(8 * w + 4 * w, 4 * w)
        self.u1 = ConvBnRelu(4 * w + 2 * w, 2 * w)
        self.u0 = ConvBnRelu(2 * w + w, w)
        self.head = nn.Conv2d(w + 4, 3 * NUM_CLASSES, 3, 1, 1)

    def forward(self, x):
        s = self.stem(x)
        a = self.d1(s)
        b = self.d2(a)
        c = self.d3(b)
        y = self.u2(torch.cat([F.interpolate(c, scale_factor=2.0, mode="nearest"), b], 1))
        y = self.u1(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), a], 1))
        y = self.u0(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), s], 1))
        y = F.interpolate(y, scale_factor=2.0, mode="nearest")
        return torch.sigmoid(self.head(torch.cat([y, x], 1)))


class DetectorNet(nn.Module):
    """A Fast-SCNN-style segmenter: learning-to-downsample to 1/8, a context branch at 1/16 with
    pooling, fusion, and a head upsampled to the input size. Outputs 7 class logits
    (0 = background/table, 1..6 = categories) and one instance-boundary logit per pixel.
    Instances are the connected components of each class once boundary pixels are removed
    (post-processing in Rust)."""

    def __init__(self, width: int = 24):
        super().__init__()
        w = width
        self.down = nn.Sequential(ConvBnRelu(3, w, 2), ConvBnRelu(w, 2 * w, 2), ConvBnRelu(2 * w, 2 * w))  # /4
        self.down8 = nn.Sequential(ConvBnRelu(2 * w, 3 * w, 2), BasicBlock(3 * w, 3 * w, 1))  # /8
        self.context = nn.Sequential(BasicBlock(3 * w, 4 * w, 2), BasicBlock(4 * w, 4 * w, 1), BasicBlock(4 * w, 4 * w, 1))  # /16
        self.fuse8 = ConvBnRelu(4 * w + 3 * w, 3 * w)
        self.fuse4 = ConvBnRelu(3 * w + 2 * w, 2 * w)
        self.head = nn.Conv2d(2 * w, NUM_CLASSES + 2, 1)

    def forward(self, x):
        h, wd = x.shape[2], x.shape[3]
        d4 = self.down(x)
        d8 = self.down8(d4)
        c = self.context(d8)
        y = self.fuse8(torch.cat([F.interpolate(c, size=d8.shape[2:], mode="bilinear", align_corners=False), d8], 1))
        y = self.fuse4(torch.cat([F.interpolate(y, size=d4.shape[2:], mode="bilinear", align_corners=False), d4], 1))
        return F.interpolate(self.head(y), size=(h, wd), mode="bilinear", align_corners=False)


def rotation_about_y(angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
