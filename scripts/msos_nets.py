"""The PyTorch networks of msos, sized to train on 2 CPU cores.

Every network here is exported to ONNX by `export_onnx.py`; the I/O contract of each export is
written in `models/README.md` and checked by the Rust wrappers in `src/pipeline/models/`.
Inputs are produced by the Rust crop code (`msos crops`), never re-implemented here.

* `MsosNet`   crop [N,4,P,P] -> voxel logits [N,V,V,V] (normalised view frame, grid over
              [-0.5,0.5]^3, index [z][y][x]), z_noce [N], r_norm [N], features [N,C,P/8,P/8]
              (contract msos/1)
* `MsosNetV2` crop [N,4,P,P] -> voxel logits, z_noce, r_crop [N] (the radius's projection over
              the crop window's side, observable from the crop whatever the focal length) and
              NOCS [N,18,P,P], from one shared encoder (contract msos/2)
* `RefineNet` crop [1,4,P,P], cubified mesh vertices [V,3] (normalised view frame), neighbour
              list [V,K], crop projection [1,5] -> refined vertices [V,3]: graph-conv stages
              with image features sampled at the vertices' projections (Mesh R-CNN)
* `NocsNet`   crop [N,4,P,P] -> NOCS coordinates in [0,1] for each of the 6 classes [N,18,P,P],
              regressed, or classified into bins and decoded (contract nocs/1 either way)
* `DetectorNet` image [N,3,H,W] -> per-pixel class logits (7) + instance-boundary logit [N,8,H,W]
              (contract detector/1)
* `DetectorNetV2` letterboxed image [N,3,H,W] (H, W multiples of 16) -> at stride 4: class
              logits [N,7,H/4,W/4], instance-centre heat map [N,1,H/4,W/4] (sigmoid), offsets to
              the instance centre [N,2,H/4,W/4] (x, y, canvas pixels) (contract detector/2)
"""
from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

NUM_CLASSES = 6  # bottle, bowl, camera, can, laptop, mug (ids 1..6; 0 = background)
SYMMETRIC_CLASS_IDS = (1, 2, 4)  # bottle, bowl, can: symmetric about the object y axis
MUG_CLASS_ID = 6  # symmetric too when its handle is hidden (the benchmark's handle_visibility)

# z_noce and r_norm are predicted in log space around these constants, so the heads start near
# typical values; the exported graph outputs the plain values (exp applied inside).
Z_NOCE_REF = 0.003
R_NORM_REF = 0.1
# msos/2's radius, r_crop = R·f / (Z·H_o), is about 1 / (2 · 1.15) for an object that fills its box.
R_CROP_REF = 0.45


def r_crop_from_r_norm(r_norm, tau, focal_px, crop_size: int):
    """r_crop = r_norm · f / H_o, with H_o = τ·P the crop window's side in image pixels
    (src/pipeline/targets.rs has the Rust twin)."""
    return r_norm * focal_px / (tau * crop_size)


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

    def pyramid(self, x):
        """Every stage's output: strides 2 (stage 1), 4, 8 and 16, widths w, 2w, 4w, 8w."""
        s1 = self.stage1(self.stem(x))
        s2 = self.stage2(s1)
        s3 = self.stage3(s2)
        return s1, s2, s3, self.stage4(s3)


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

    def heads(self, top):
        """The encoder's stride-16 features -> voxel logits, log z head, log radius head."""
        v = self.voxel_fc(self.reduce(top).flatten(1)).view(-1, 48, 4, 4, 4)
        z = self.z_head(top)
        return self.voxel_up(v)[:, 0], z[:, 0], z[:, 1]

    def forward_raw(self, x):
        mid, top = self.encoder(x)
        return (*self.heads(top), mid)

    def forward(self, x):
        voxels, log_z, log_r, mid = self.forward_raw(x)
        z_noce = Z_NOCE_REF * torch.exp(log_z)
        r_norm = R_NORM_REF * torch.exp(log_r)
        return voxels, z_noce, r_norm, mid


class MsosNetV2(MsosNet):
    """msos/2: the paper's shared encoder. The encoder feeds `MsosNet`'s voxel and depth/radius
    heads and a U-Net decoder to the NOCS map (as `NocsNet`'s output: 18 sigmoid channels, xyz per
    class, predicted at stride 2 and upsampled to the crop). The radius head predicts `r_crop`
    (R·f / (Z·H_o)), which a crop shows whatever the camera's focal length, where msos/1's
    `r_norm = R / Z` does not."""

    def __init__(self, crop_size: int = 128, voxel_size: int = 32, width: int = 24):
        assert crop_size % 16 == 0, "the encoder's stride is 16"
        super().__init__(crop_size, voxel_size, width)
        w = width
        self.u8 = ConvBnRelu(8 * w + 4 * w, 4 * w)
        self.u4 = ConvBnRelu(4 * w + 2 * w, 2 * w)
        self.u2 = ConvBnRelu(2 * w + w, w)
        # The NOCS map at stride 2, upsampled bilinearly to P: a full-resolution layer would be a
        # sixth of the whole network's cost.
        self.nocs_head = nn.Conv2d(w, 3 * NUM_CLASSES, 3, 1, 1)

    def forward_raw(self, x):
        s1, s2, s3, top = self.encoder.pyramid(x)
        up = lambda t: F.interpolate(t, scale_factor=2.0, mode="nearest")  # noqa: E731
        y = self.u8(torch.cat([up(top), s3], 1))
        y = self.u4(torch.cat([up(y), s2], 1))
        y = self.u2(torch.cat([up(y), s1], 1))
        nocs = F.interpolate(self.nocs_head(y), scale_factor=2.0, mode="bilinear", align_corners=False)
        return (*self.heads(top), torch.sigmoid(nocs))

    def forward(self, x):
        voxels, log_z, log_r, nocs = self.forward_raw(x)
        return voxels, Z_NOCE_REF * torch.exp(log_z), R_CROP_REF * torch.exp(log_r), nocs


def project_to_crop(verts: torch.Tensor, proj: torch.Tensor) -> torch.Tensor:
    """Vertices of the normalised view frame [B,V,3] -> crop coordinates [B,V,2] in grid_sample's
    convention (align_corners=False). `proj` [B,5] = (ray_x, ray_y, a, gain_x, gain_y) from the
    Rust `CropProjection` (src/pipeline/refine.rs documents the formula; its tests pin it to the
    camera projection)."""
    ray_x, ray_y, a, gain_x, gain_y = (proj[:, i:i + 1] for i in range(5))
    z = (1.0 + a * verts[..., 2]).clamp(min=1e-3)
    gx = gain_x * ((ray_x + a * verts[..., 0]) / z - ray_x)
    gy = gain_y * ((ray_y + a * verts[..., 1]) / z - ray_y)
    return torch.stack([gx, gy], dim=-1)


def gather_neighbours(h: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """Sum of neighbour features for one mesh: h [V,C], nbr [V,K] padded with V (the appended
    zero row). Gather + ReduceSum in ONNX: exact and fast (docs/architecture.md §6)."""
    padded = torch.cat([h, torch.zeros(1, h.shape[1], dtype=h.dtype)], dim=0)
    return padded[nbr].sum(dim=1)


def edge_aggregator(edges: torch.Tensor, count: int):
    """The same sum for a packed batch in training: edges [E,2] (global vertex indices, each
    undirected edge once) -> h [count,C] -> [count,C], by index_add both ways."""
    src = torch.cat([edges[:, 1], edges[:, 0]])
    dst = torch.cat([edges[:, 0], edges[:, 1]])

    def aggregate(h):
        return torch.zeros(count, h.shape[1], dtype=h.dtype).index_add(0, dst, h[src])
    return aggregate


class RefineNet(nn.Module):
    """The graph-conv refinement of the cubified mesh (Mesh R-CNN's mesh head after cubify).

    A light CNN encodes the crop (features at strides 4 and 8). Each of `stages` stages samples
    them bilinearly at the vertices' crop projections (vert-align), concatenates positions and the
    previous stage's vertex features, runs three graph convolutions
    h' = ReLU(W0 h + W1 sum_{j in N(i)} h_j) and moves every vertex by 0.05 tanh(W h) (at most
    0.05 of the object's diagonal per stage, ~1.6 voxels of 32^3). Returns the vertices after
    every stage (the loss applies to each, as in Mesh R-CNN).

    `aggregate(h [N,C]) -> [N,C]` is the neighbour sum over the flattened [B*V] vertices
    (edge_aggregator in training, gather_neighbours in the export: same weights, same sums).
    """

    OFFSET_SCALE = 0.05

    def __init__(self, stages: int = 2, hidden: int = 64, width: int = 16):
        super().__init__()
        w = width
        self.enc4 = nn.Sequential(ConvBnRelu(4, w, 2), ConvBnRelu(w, 2 * w, 2), ConvBnRelu(2 * w, 2 * w))  # /4
        self.enc8 = nn.Sequential(ConvBnRelu(2 * w, 4 * w, 2), ConvBnRelu(4 * w, 4 * w))  # /8
        feat = 2 * w + 4 * w
        self.stages = stages
        self.inp = nn.ModuleList([nn.Linear(feat + 3 + (hidden if i else 0), hidden) for i in range(stages)])
        self.w0 = nn.ModuleList([nn.ModuleList([nn.Linear(hidden, hidden) for _ in range(3)]) for _ in range(stages)])
        self.w1 = nn.ModuleList([nn.ModuleList([nn.Linear(hidden, hidden, bias=False) for _ in range(3)]) for _ in range(stages)])
        self.out = nn.ModuleList([nn.Linear(hidden, 3) for _ in range(stages)])
        for out in self.out:
            nn.init.zeros_(out.weight)
            nn.init.zeros_(out.bias)

    def forward(self, crop, verts, proj, aggregate):
        # crop [B,4,P,P]; verts [B,V,3]; proj [B,5]
        f4 = self.enc4(crop)
        f8 = self.enc8(f4)
        b, v, _ = verts.shape
        h = None
        outputs = []
        for i in range(self.stages):
            grid = project_to_crop(verts, proj).unsqueeze(2)  # [B,V,1,2]
            sampled = torch.cat([F.grid_sample(f, grid, mode="bilinear", padding_mode="zeros", align_corners=False)[..., 0]
                                 for f in (f4, f8)], dim=1).transpose(1, 2)  # [B,V,C]
            x = torch.cat([sampled, verts] + ([h.view(b, v, -1)] if h is not None else []), dim=2).reshape(b * v, -1)
            h = F.relu(self.inp[i](x))
            for w0, w1 in zip(self.w0[i], self.w1[i]):
                h = F.relu(w0(h) + w1(aggregate(h)))
            verts = verts + self.OFFSET_SCALE * torch.tanh(self.out[i](h)).view(b, v, 3)
            outputs.append(verts)
        return outputs


class ConvBnRelu(nn.Sequential):
    def __init__(self, cin, cout, stride=1):
        super().__init__(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class NocsNet(nn.Module):
    """A light U-Net: stride-2 stem, single-conv blocks, skips at /2, /4, /8; two heads.

    * regression (`bins=0`, nocs/1's first head): 18 sigmoid outputs (xyz per class) at the crop's
      resolution, from the decoder upsampled to full size and the input.
    * classification (`bins=B`, the NOCS paper's): per class and coordinate, B logits over bins of
      [0, 1], at half the crop's resolution (the decoder's last level). `forward` decodes them to the
      same [N,18,P,P] colours (`decode_bins`, then each value repeated over its 2x2 pixels), so the
      ONNX contract is nocs/1's either way; `forward_raw` gives the logits for the training's
      cross-entropy, for one class per crop when `class_index` is given (3·B channels instead of 18·B).
    """

    # How `forward` decodes bin logits (`decode_bins`): "peak" or "mean". Not a trained
    # parameter: the export chooses it (export_onnx.py --nocs-decode).
    DECODINGS = ("peak", "mean")

    def __init__(self, width: int = 16, bins: int = 0, decode: str = "peak"):
        super().__init__()
        w = width
        self.bins = bins
        self.decode = decode
        self.stem = ConvBnRelu(4, w, 2)  # /2
        self.d1 = nn.Sequential(ConvBnRelu(w, 2 * w, 2), ConvBnRelu(2 * w, 2 * w))  # /4
        self.d2 = nn.Sequential(ConvBnRelu(2 * w, 4 * w, 2), ConvBnRelu(4 * w, 4 * w))  # /8
        self.d3 = nn.Sequential(ConvBnRelu(4 * w, 8 * w, 2), ConvBnRelu(8 * w, 8 * w))  # /16
        self.u2 = ConvBnRelu(8 * w + 4 * w, 4 * w)
        self.u1 = ConvBnRelu(4 * w + 2 * w, 2 * w)
        self.u0 = ConvBnRelu(2 * w + w, w)
        if bins:
            self.bin_hidden = ConvBnRelu(w, 2 * w)
            self.bin_out = nn.Conv2d(2 * w, 3 * NUM_CLASSES * bins, 1)
        else:
            self.head = nn.Conv2d(w + 4, 3 * NUM_CLASSES, 3, 1, 1)

    def decoder(self, x):
        """The decoder's last level, [N, width, P/2, P/2]."""
        s = self.stem(x)
        a = self.d1(s)
        b = self.d2(a)
        c = self.d3(b)
        y = self.u2(torch.cat([F.interpolate(c, scale_factor=2.0, mode="nearest"), b], 1))
        y = self.u1(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), a], 1))
        return self.u0(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), s], 1))

    def forward_raw(self, x, class_index: torch.Tensor | None = None):
        """Regression: colours [N,18,P,P]. Bins: logits [N,18·B,P/2,P/2] (channel
        `(3·class + coordinate)·B + bin`), or [N,3·B,P/2,P/2] for `class_index` [N] (0-based)."""
        y = self.decoder(x)
        if not self.bins:
            y = F.interpolate(y, scale_factor=2.0, mode="nearest")
            return torch.sigmoid(self.head(torch.cat([y, x], 1)))
        h = self.bin_hidden(y)
        if class_index is None:
            return self.bin_out(h)
        per_class = 3 * self.bins
        weight = self.bin_out.weight.view(NUM_CLASSES, per_class, -1)[class_index]  # [N, 3B, C]
        bias = self.bin_out.bias.view(NUM_CLASSES, per_class)[class_index]
        return torch.einsum("nchw,nkc->nkhw", h, weight) + bias[:, :, None, None]

    def forward(self, x):
        out = self.forward_raw(x)
        if not self.bins:
            return out
        n, _, h, w = out.shape
        colours = decode_bins(out.view(n, 3 * NUM_CLASSES, self.bins, h, w), self.decode)
        return F.interpolate(colours, scale_factor=2.0, mode="nearest")


def decode_bins(logits: torch.Tensor, decode: str = "peak") -> torch.Tensor:
    """[..., B, H, W] bin logits over [0, 1] -> [..., H, W] values.

    * "peak": the softmax-weighted mean of the bin centres over the most likely bin and its two
      neighbours: sub-bin precision, and a two-peaked distribution (a front/back ambiguity) decodes
      to one of its peaks, not between them.
    * "mean": the softmax-weighted mean over all bins (the expectation): a two-peaked distribution
      decodes between its peaks, as a regression would.
    """
    bins = logits.shape[-3]
    prob = torch.softmax(logits, dim=-3)
    centres = ((torch.arange(bins, dtype=prob.dtype, device=logits.device) + 0.5) / bins).view(bins, 1, 1)
    if decode == "mean":
        return (prob * centres).sum(dim=-3)
    if decode != "peak":
        raise ValueError(f"unknown NOCS bin decoding {decode!r} (one of {NocsNet.DECODINGS})")
    best = torch.argmax(logits, dim=-3, keepdim=True)
    index = torch.arange(bins, dtype=torch.int64, device=logits.device).view(bins, 1, 1)
    near = ((index - best).abs() <= 1).to(prob.dtype)
    weight = prob * near
    return (weight * centres).sum(dim=-3) / weight.sum(dim=-3)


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


class DetectorNetV2(nn.Module):
    """Centre-and-offset instance segmentation (Panoptic-DeepLab's grouping on a Fast-SCNN-style
    trunk): downsample to 1/4 and 1/8, a context branch at 1/16 with image-level pooling, fused
    back to 1/4, where three heads predict per cell the class (7 logits, 0 = background), the
    heat map of instance centres (CenterNet-style peaks, the instance score) and the vector from
    the cell to its instance's centre. Rust groups the foreground pixels of the full-resolution
    image by the centre their vote lands nearest (src/pipeline/detector/centers.rs)."""

    STRIDE = 4
    SIZE_MULTIPLE = 16

    def __init__(self, width: int = 24):
        super().__init__()
        w = width
        self.down = nn.Sequential(ConvBnRelu(3, w, 2), ConvBnRelu(w, 2 * w, 2), ConvBnRelu(2 * w, 2 * w))  # /4
        self.down8 = nn.Sequential(BasicBlock(2 * w, 3 * w, 2), BasicBlock(3 * w, 3 * w, 1))  # /8
        self.context = nn.Sequential(BasicBlock(3 * w, 4 * w, 2), BasicBlock(4 * w, 4 * w, 1), BasicBlock(4 * w, 4 * w, 1))  # /16
        self.image_pool = nn.Sequential(nn.Conv2d(4 * w, 4 * w, 1, bias=False), nn.BatchNorm2d(4 * w), nn.ReLU(inplace=True))
        self.fuse8 = ConvBnRelu(4 * w + 3 * w, 3 * w)
        self.fuse4 = ConvBnRelu(3 * w + 2 * w, 2 * w)
        self.semantic = nn.Sequential(ConvBnRelu(2 * w, w), nn.Conv2d(w, NUM_CLASSES + 1, 1))
        self.instance = ConvBnRelu(2 * w, w)
        self.center = nn.Conv2d(w, 1, 1)
        self.offset = nn.Conv2d(w, 2, 1)
        # CenterNet's prior: the heat map starts near 0.01 everywhere.
        nn.init.constant_(self.center.bias, -4.6)

    def forward(self, x):
        d4 = self.down(x)
        d8 = self.down8(d4)
        c = self.context(d8)
        c = c + self.image_pool(c.mean(dim=(2, 3), keepdim=True))
        y = self.fuse8(torch.cat([F.interpolate(c, size=d8.shape[2:], mode="bilinear", align_corners=False), d8], 1))
        y = self.fuse4(torch.cat([F.interpolate(y, size=d4.shape[2:], mode="bilinear", align_corners=False), d4], 1))
        inst = self.instance(y)
        # Offsets in canvas pixels; the layer predicts them in units of 16 px.
        return self.semantic(y), torch.sigmoid(self.center(inst)), 16.0 * self.offset(inst)


def rotation_about_y(angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
