"""The windows an exemplar looks at: the scanned sub-windows of a hand window and, in
training, background windows away from both hands."""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from ...constants import ESVM_MIN_OVERLAP
from ..window import box_iou


# ------------------------------------------------------------------ candidate windows
def scan_offsets(scales=(0.8, 1.0, 1.25), shift: float = 0.25, min_overlap: float = ESVM_MIN_OVERLAP,
                 diagonals: bool = False) -> np.ndarray:
    """Relative sub-windows scanned inside a hand window, as rows (dx, dy, scale).

    Centres move by ``dx * w, dy * h`` and sides scale by ``scale``; only offsets whose
    IoU with the unmoved window exceeds ``min_overlap`` are kept.  The first row is
    always the window itself (0, 0, 1).
    """
    return _scan_offsets(tuple(float(s) for s in scales), float(shift), float(min_overlap), bool(diagonals)).copy()


@lru_cache(maxsize=32)
def _scan_offsets(scales: tuple, shift: float, min_overlap: float, diagonals: bool) -> np.ndarray:
    """:func:`scan_offsets`, computed once per setting (read-only: every pedestrian shares it)."""
    rows = [(0.0, 0.0, 1.0)]
    steps = [(-shift, 0.0), (shift, 0.0), (0.0, -shift), (0.0, shift)]
    if diagonals:
        steps += [(-shift, -shift), (-shift, shift), (shift, -shift), (shift, shift)]
    for s in scales:
        for dx, dy in [(0.0, 0.0)] + steps:
            if (dx, dy, float(s)) != (0.0, 0.0, 1.0):
                rows.append((dx, dy, float(s)))
    off = np.array(rows)
    unit = np.array([-0.5, -0.5, 1.0, 1.0])
    cand = np.stack([off[:, 0] - off[:, 2] / 2, off[:, 1] - off[:, 2] / 2, off[:, 2], off[:, 2]], -1)
    out = off[box_iou(cand, unit) > min_overlap]
    out.setflags(write=False)
    return out


def candidate_windows(windows, offsets) -> np.ndarray:
    """Sub-windows (..., C, 4) of windows (..., 4) for offsets (C, 3) from :func:`scan_offsets`."""
    w = np.asarray(windows, dtype=np.float64)[..., None, :]
    off = np.asarray(offsets, dtype=np.float64)
    cx = w[..., 0] + w[..., 2] / 2 + off[:, 0] * w[..., 2]
    cy = w[..., 1] + w[..., 3] / 2 + off[:, 1] * w[..., 3]
    sw, sh = off[:, 2] * w[..., 2], off[:, 2] * w[..., 3]
    return np.stack([cx - sw / 2, cy - sh / 2, sw, sh], axis=-1)


def background_windows(rng, win, box, W: int, H: int, n_background: int, alpha: float) -> np.ndarray:
    """Square windows of about the hand-window size anywhere in the image, away from
    both hand windows (IoU < 0.1); NaN rows where none could be placed."""
    out = np.full((n_background, 4), np.nan)
    side0 = alpha * box[3]
    for b in range(n_background):
        for _ in range(25):
            side = side0 * np.exp(rng.uniform(-0.25, 0.25))
            if side < 2 or side >= min(W, H):
                break
            x, y = rng.uniform(0, W - side), rng.uniform(0, H - side)
            cand = np.array([x, y, side, side])
            if np.all(box_iou(cand[None], np.nan_to_num(win, nan=-1e9)) < 0.1):
                out[b] = cand
                break
    return out
