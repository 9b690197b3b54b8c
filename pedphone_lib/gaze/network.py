"""The gaze pathway of the GazeFollow network (paper IV-C), sized for a small CPU.

GazeFollow (Recasens et al. 2015) splits "where is this person looking?" into a saliency
pathway over the whole image and a *gaze pathway* that sees only the person's head.  The
paper keeps the gaze pathway alone: a head crop and the head's position on a 13x13 grid
go in, a 13x13 map of where the person looks comes out, and that map flattened is the
169-d gaze feature.

Layout (``crop_px`` = S, ``width`` = c)::

    head crop (N, 3, S, S) ─ conv1 5x5 c ─ pool ─ conv2 3x3 2c ─ pool ─ conv3 3x3 3c
                           ─ conv4 3x3 3c ─ pool ─ conv5 1x1 2c ─ flatten (2c * (S/8)^2)
    head position (N, 169) one-hot ────────────────────────────────┐
                                               concat ─ fc1 ─ fc2 ─ fc3 ─ logits (N, 169)

Each convolution is followed by batch normalisation (optional) and a ReLU; fc1 and fc2 by a
ReLU and dropout.  GazeFollow started from ImageNet weights; trained from scratch on a few
thousand people, batch normalisation is what makes the network learn in a few epochs.

Output: a **softmax over the 169 cells** (see :func:`maps_from_logits`).  Trained on its
own, without a saliency pathway to multiply with, the map should be a probability
distribution over where the gaze lands: cross-entropy against a (Gaussian-smoothed)
target cell is then the natural loss, and the feature is strictly positive and sums to
one, so its norm is never zero and cosine similarities (paper eq. 7) are always defined.
GazeFollow's own sigmoid "gaze mask" only made sense multiplied into a saliency map.
"""
from __future__ import annotations

import torch
from torch import nn

from ..device import default_device

GRID = 13
N_CELLS = GRID * GRID


class GazeNet(nn.Module):
    """Five convolutions on the head crop, three fully connected layers with the head
    position concatenated in front of them; 169 logits out.

    Args:
        crop_px: side S of the square head crop in pixels (a multiple of 8).
        width: channel count c of the first convolution (later layers use 2c, 3c).
        fc: sizes of the two hidden fully connected layers.
        dropout: dropout before fc2 and fc3 during training.
        batchnorm: batch normalisation after each convolution (trains from scratch in far
            fewer steps; GazeFollow started from ImageNet weights, which we do not have).
    """

    def __init__(self, crop_px: int = 40, width: int = 16, fc: tuple[int, int] = (256, 128),
                 dropout: float = 0.1, batchnorm: bool = True):
        super().__init__()
        if crop_px % 8 or crop_px < 16:
            raise ValueError(f"crop_px must be a multiple of 8 and >= 16, got {crop_px}")
        c = int(width)
        self.crop_px, self.width, self.fc_sizes, self.dropout = int(crop_px), c, tuple(fc), float(dropout)
        bn = nn.BatchNorm2d if batchnorm else (lambda ch: nn.Identity())
        self.batchnorm = bool(batchnorm)
        self.convs = nn.Sequential(
            nn.Conv2d(3, c, 5, padding=2), bn(c), nn.ReLU(inplace=True), nn.MaxPool2d(2),                 # conv1
            nn.Conv2d(c, 2 * c, 3, padding=1), bn(2 * c), nn.ReLU(inplace=True), nn.MaxPool2d(2),         # conv2
            nn.Conv2d(2 * c, 3 * c, 3, padding=1), bn(3 * c), nn.ReLU(inplace=True),                      # conv3
            nn.Conv2d(3 * c, 3 * c, 3, padding=1), bn(3 * c), nn.ReLU(inplace=True), nn.MaxPool2d(2),     # conv4
            nn.Conv2d(3 * c, 2 * c, 1), bn(2 * c), nn.ReLU(inplace=True),                                 # conv5
        )
        n_conv = 2 * c * (self.crop_px // 8) ** 2
        self.fcs = nn.Sequential(
            nn.Linear(n_conv + N_CELLS, fc[0]), nn.ReLU(inplace=True), nn.Dropout(dropout),  # fc1
            nn.Linear(fc[0], fc[1]), nn.ReLU(inplace=True), nn.Dropout(dropout),             # fc2
            nn.Linear(fc[1], N_CELLS),                                                     # fc3
        )

    def config(self) -> dict:
        return {"crop_px": self.crop_px, "width": self.width, "fc": list(self.fc_sizes),
                "dropout": self.dropout, "batchnorm": self.batchnorm}

    def forward(self, crops: torch.Tensor, head_pos: torch.Tensor) -> torch.Tensor:
        """crops (N, 3, S, S) float, about zero-centred; head_pos (N, 169) one-hot.
        Returns logits (N, 169) over the cells of the 13x13 grid, row-major (row = y)."""
        if crops.ndim != 4 or crops.shape[1:] != (3, self.crop_px, self.crop_px):
            raise ValueError(f"crops must be (N, 3, {self.crop_px}, {self.crop_px}), got {tuple(crops.shape)}")
        if head_pos.shape != (crops.shape[0], N_CELLS):
            raise ValueError(f"head_pos must be ({crops.shape[0]}, {N_CELLS}), got {tuple(head_pos.shape)}")
        f = self.convs(crops).flatten(1)
        return self.fcs(torch.cat([f, head_pos], dim=1))


def maps_from_logits(logits: torch.Tensor) -> torch.Tensor:
    """Softmax over the 169 cells: (N, 169) logits -> (N, 13, 13) maps that sum to one."""
    return torch.softmax(logits, dim=1).reshape(-1, GRID, GRID)


def crops_to_tensor(crops, device=None) -> torch.Tensor:
    """uint8 crops (N, S, S, 3) RGB -> float tensor (N, 3, S, S) in [-0.5, 0.5]."""
    t = torch.as_tensor(crops)
    if t.ndim != 4 or t.shape[-1] != 3:
        raise ValueError(f"crops must be (N, S, S, 3) uint8, got {tuple(t.shape)}")
    t = t.to(device=default_device(device) if device is not None else "cpu")
    return t.permute(0, 3, 1, 2).float().div_(255.0).sub_(0.5)
