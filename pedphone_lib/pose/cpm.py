"""A Convolutional Pose Machine (Wei et al. 2016) sized for a 2-core CPU (paper IV-A).

Structure::

    crop (B, 3, H, W) --trunk--> features F (B, C, H/4, W/4)
    stage 1:  b_1 = g_1(F)
    stage t:  b_t = g_t(F, b_{t-1}, centre map)          t = 2 .. T

Each ``b_t`` holds one belief map per upper-body joint plus one background map
(``J + 1`` channels).  Later stages see the previous beliefs together with the image
features, and their stacked dilated convolutions give them a receptive field covering
the whole crop, so they can correct a joint from the position of the others (the
"implicit spatial model" of CPMs).  Training supervises every stage (intermediate
supervision), which keeps gradients alive in the early stages.
"""
from __future__ import annotations

import torch
from torch import nn

from ..constants import N_JOINTS
from .heatmaps import centre_map

STRIDE = 4


def _conv(cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    pad = dilation * (k - 1) // 2
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride=stride, padding=pad, dilation=dilation, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class Trunk(nn.Module):
    """Image features at stride 4: (B, 3, H, W) -> (B, feat, H/4, W/4)."""

    def __init__(self, width: int = 32, feat: int = 64):
        super().__init__()
        self.net = nn.Sequential(
            _conv(3, width // 2, 3, stride=2),        # H/2
            _conv(width // 2, width, 3),
            nn.MaxPool2d(2),                          # H/4
            _conv(width, feat, 3),
            _conv(feat, feat, 3),
            _conv(feat, feat, 3, dilation=2),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class Stage(nn.Module):
    """One CPM stage: a stack of 3x3 convolutions with growing dilation, then 1x1 to beliefs."""

    def __init__(self, cin: int, width: int, n_out: int, dilations=(1, 2, 4)):
        super().__init__()
        layers = []
        c = cin
        for d in dilations:
            layers.append(_conv(c, width, 3, dilation=d))
            c = width
        self.body = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Conv2d(width, width, 1), nn.ReLU(inplace=True), nn.Conv2d(width, n_out, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))


class CPM(nn.Module):
    """Multi-stage belief-map refinement network.

    Args:
        input_size: (H, W) of the crops, multiples of 4.
        stages: number of stages T (>= 1).
        n_joints: joint maps per stage (a background map is added).
        width, feat: trunk widths; stage_width: channels inside every stage.
        centre_sigma: std of the centre map, in heatmap pixels.
        context: size of the pooled global-context vector (0 = none).
        pool: how trunk features are pooled into it: "mean", or "meanmax" (mean and max side
            by side: a small, strong feature such as a face a few pixels wide survives the
            max where the mean over the whole crop dilutes it).
        limbs: number of limb maps after the background (0 = none, or len(SKELETON_EDGES)).
    forward(x (B, 3, H, W) float, normalised) -> list of T tensors (B, J+1+limbs, H/4, W/4).
    """

    def __init__(self, input_size=(128, 64), stages: int = 3, n_joints: int = N_JOINTS, width: int = 32,
                 feat: int = 64, stage_width: int = 64, centre_sigma: float = 3.0, context: int = 0, limbs: int = 0,
                 pool: str = "mean"):
        super().__init__()
        h, w = (int(v) for v in input_size)
        if h % STRIDE or w % STRIDE or h <= 0 or w <= 0:
            raise ValueError(f"input_size {input_size} must be positive multiples of {STRIDE}")
        if stages < 1:
            raise ValueError(f"stages must be >= 1, got {stages}")
        self.input_size = (h, w)
        self.n_joints = n_joints
        self.n_stages = stages
        self.heatmap_size = (h // STRIDE, w // STRIDE)
        self.config = dict(input_size=(h, w), stages=stages, n_joints=n_joints, width=width, feat=feat,
                           stage_width=stage_width, centre_sigma=centre_sigma, context=context)
        # optional limb maps (one per skeleton edge) after the background: supervised like
        # the joints, they carry which elbow a wrist belongs to into the next stage
        self.n_limbs = int(limbs)
        if self.n_limbs:
            self.config["limbs"] = self.n_limbs
        n_out = n_joints + 1 + self.n_limbs
        self.trunk = Trunk(width, feat)
        # optional global context: pooled trunk features -> a short vector broadcast to every
        # stage, with an auxiliary head that reads the body's facing direction from it (which
        # arm is the person's right depends on whether they face the camera)
        self.context = int(context)
        if pool not in ("mean", "meanmax"):
            raise ValueError(f"pool must be 'mean' or 'meanmax', got {pool!r}")
        self.pool = pool
        if pool != "mean":
            self.config["pool"] = pool
        if self.context:
            n_in = feat * (2 if pool == "meanmax" else 1)
            self.ctx = nn.Sequential(nn.Linear(n_in, self.context), nn.ReLU(inplace=True))
            self.view_head = nn.Linear(self.context, 2)
        self.stage1 = Stage(feat + self.context, stage_width, n_out, dilations=(1, 2))
        # later stages: image features + previous beliefs + centre map, large receptive field
        self.refine = nn.ModuleList(
            Stage(feat + self.context + n_out + 1, stage_width, n_out, dilations=(1, 2, 4, 8))
            for _ in range(stages - 1))
        cm = torch.from_numpy(centre_map(self.heatmap_size, centre_sigma))
        self.register_buffer("centre", cm[None, None], persistent=False)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        return self.forward_all(x)[0]

    def forward_all(self, x: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor | None]:
        """(beliefs of every stage, facing (B, 2) ~ (cos, sin) of the body yaw or None)."""
        if x.shape[-2:] != self.input_size:
            raise ValueError(f"CPM expects crops of size {self.input_size}, got {tuple(x.shape[-2:])}")
        f = self.trunk(x)
        view = None
        if self.context:
            g = f.mean(dim=(2, 3))
            if self.pool == "meanmax":
                g = torch.cat([g, f.amax(dim=(2, 3))], dim=1)
            z = self.ctx(g)
            view = self.view_head(z)
            f = torch.cat([f, z[:, :, None, None].expand(-1, -1, *f.shape[2:])], dim=1)
        b = self.stage1(f)
        out = [b]
        c = self.centre.expand(x.shape[0], 1, *self.heatmap_size)
        for st in self.refine:
            b = st(torch.cat([f, b, c], dim=1))
            out.append(b)
        return out, view


def normalise(batch_uint8: torch.Tensor) -> torch.Tensor:
    """(B, H, W, 3) uint8 RGB -> (B, 3, H, W) float in about [-1, 1]."""
    return batch_uint8.permute(0, 3, 1, 2).float().div_(127.5).sub_(1.0)


def build(config: dict) -> CPM:
    """A CPM from the ``config`` dict stored in checkpoints."""
    return CPM(**config)
