"""Head crops, the 13x13 gaze grid and its image frame (paper IV-C).

The gaze pathway needs three things per person, all derived here from the person box and
the head and neck joints (image px, NaN when missing):

* the **head crop**: a square centred on the head joint whose side is
  ``head_scale * |head - neck|`` (the head-to-neck distance measures head size and does
  not depend on how tall the box is); when the neck is missing or coincides with the head
  the side falls back to ``fallback_frac * box height``; the side is always clamped to
  ``[min_frac, max_frac] * box height`` so a wild joint estimate cannot ask for a crop of
  the whole street.  Parts of the crop outside the image are filled with mid grey (127),
  which is zero after the network's input normalisation;
* the **gaze frame**: the square image region the 13x13 grid covers.  For a pedestrian it
  is the person box made square: side ``frame_scale * max(w, h)`` (default 1.0, i.e. the box
  height for an upright person) around the box centre, so the grid moves and scales with the
  person (a 80 px and a 500 px pedestrian get the same grid) and the frame is
  mirror-symmetric about the box centre (so a horizontal flip maps cell column c to 12 - c).
  The same frame is used to make training targets and to read features, so a cell means the
  same place on the body at train and use time.
  Gaze targets outside the frame are clamped onto its border: the border cell then says
  "in that direction, further away";
* the **head position**: the head joint's cell in that frame, one-hot over 169 cells.

A head joint that is missing, not finite or outside the image makes the row invalid
(``valid`` False); callers turn that into a uniform map, never a crash or a NaN.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from .network import GRID, N_CELLS

HEAD, NECK = 0, 1
PAD_VALUE = 127


@dataclass(frozen=True)
class HeadGeometry:
    """How head crops and the gaze frame are cut (all fractions are of the box height)."""

    crop_px: int = 40
    head_scale: float = 2.0
    fallback_frac: float = 0.16
    min_frac: float = 0.05
    max_frac: float = 0.40
    frame_scale: float = 1.0

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "HeadGeometry":
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


def _check_boxes(boxes, n: int | None = None) -> np.ndarray:
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"boxes must be (N, 4) [x, y, w, h], got shape {boxes.shape}")
    if n is not None and len(boxes) != n:
        raise ValueError(f"boxes has {len(boxes)} rows, expected {n}")
    bad = ~np.isfinite(boxes).all(axis=1) | (boxes[:, 2] <= 0) | (boxes[:, 3] <= 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"box {i} is {boxes[i].tolist()}: boxes need finite x, y and positive w, h")
    return boxes


def _check_joints(joints, n: int | None = None) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1] < 2 or joints.shape[2] != 2:
        raise ValueError(f"joints must be (N, 8, 2) image px, got shape {joints.shape}")
    if n is not None and len(joints) != n:
        raise ValueError(f"joints has {len(joints)} rows, expected {n}")
    return joints


def gaze_frames(boxes, frame_scale: float = 1.0) -> np.ndarray:
    """The square each pedestrian's 13x13 grid covers: (N, 3) ``[x0, y0, side]`` px."""
    b = _check_boxes(boxes)
    side = frame_scale * np.maximum(b[:, 2], b[:, 3])
    cx, cy = b[:, 0] + b[:, 2] / 2, b[:, 1] + b[:, 3] / 2
    return np.stack([cx - side / 2, cy - side / 2, side], axis=1)


def to_frame_uv(points, frames) -> np.ndarray:
    """Image px (N, 2) -> frame coordinates (N, 2) in [0, 1] inside the frame (may lie outside)."""
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(frames, dtype=np.float64)
    return (p - f[:, :2]) / f[:, 2:3]


def uv_to_cell(uv) -> np.ndarray:
    """Frame coordinates (N, 2) -> integer cells (N, 2) ``(col, row)``, clamped onto the grid.
    NaN rows give cell (-1, -1)."""
    uv = np.asarray(uv, dtype=np.float64)
    ok = np.isfinite(uv).all(axis=1)
    cell = np.full(uv.shape, -1, dtype=np.int64)
    cell[ok] = np.clip(np.floor(uv[ok] * GRID), 0, GRID - 1).astype(np.int64)
    return cell


def cell_index(cells) -> np.ndarray:
    """Cells (N, 2) ``(col, row)`` -> flat index row * 13 + col (N,), -1 where a cell is -1."""
    cells = np.asarray(cells, dtype=np.int64)
    idx = cells[:, 1] * GRID + cells[:, 0]
    return np.where((cells < 0).any(axis=1), -1, idx)


def head_cells(joints, boxes, frame_scale: float = 1.0) -> np.ndarray:
    """Flat cell index (N,) of the head joint in the gaze frame, -1 when the head is missing."""
    joints = _check_joints(joints)
    frames = gaze_frames(_check_boxes(boxes, len(joints)), frame_scale)
    return cell_index(uv_to_cell(to_frame_uv(joints[:, HEAD], frames)))


def one_hot(cells, n: int = N_CELLS) -> np.ndarray:
    """Flat cell indices (N,) -> (N, 169) float32 one-hot rows (all zero where the index is -1)."""
    cells = np.asarray(cells, dtype=np.int64)
    out = np.zeros((len(cells), n), dtype=np.float32)
    ok = cells >= 0
    out[np.flatnonzero(ok), cells[ok]] = 1.0
    return out


def head_boxes(joints, boxes, image_sizes, geometry: HeadGeometry = HeadGeometry()):
    """Where to cut each head crop.

    Args:
        joints: (N, 8, 2) image px (only head and neck are used), NaN where missing.
        boxes: (N, 4) person boxes ``[x, y, w, h]`` px.
        image_sizes: (N, 2) ``(width, height)`` px.
    Returns:
        centres (N, 2) px, sides (N,) px, valid (N,) bool: False where the head joint is
        missing, not finite or outside the image (those rows get centre NaN, side NaN).
    """
    joints = _check_joints(joints)
    n = len(joints)
    b = _check_boxes(boxes, n)
    sizes = np.asarray(image_sizes, dtype=np.float64).reshape(n, 2)
    head, neck = joints[:, HEAD], joints[:, NECK]
    h = b[:, 3]
    with np.errstate(invalid="ignore"):
        d = np.linalg.norm(head - neck, axis=1)
        side = np.where(np.isfinite(d) & (d > 1e-6), geometry.head_scale * d, geometry.fallback_frac * h)
        side = np.clip(side, geometry.min_frac * h, geometry.max_frac * h)
        inside = ((head[:, 0] >= 0) & (head[:, 1] >= 0)
                  & (head[:, 0] <= sizes[:, 0]) & (head[:, 1] <= sizes[:, 1]))
    valid = np.isfinite(head).all(axis=1) & inside
    centres = np.where(valid[:, None], head, np.nan)
    return centres, np.where(valid, side, np.nan), valid


def crop_square(image: np.ndarray, centre, side: float, out_px: int) -> np.ndarray:
    """Cut the square of ``side`` px centred at ``centre`` (x, y) from an RGB image, resized
    to (out_px, out_px, 3) uint8 with bilinear sampling; outside the image is mid grey."""
    s = out_px / float(side)
    x0, y0 = centre[0] - side / 2, centre[1] - side / 2
    # pixel centres: source pixel i covers [i, i+1), so i + 0.5 maps to s * (i + 0.5 - x0) - 0.5
    m = np.array([[s, 0, s * (0.5 - x0) - 0.5], [0, s, s * (0.5 - y0) - 0.5]], dtype=np.float64)
    src = image
    if s < 0.5:  # strong downscale: smooth first so the bilinear sample does not alias
        k = int(2 * round(0.5 / s) + 1)
        src = cv2.GaussianBlur(image, (k, k), 0.5 / s)
    return cv2.warpAffine(src, m, (out_px, out_px), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(PAD_VALUE,) * 3)


def _check_image(img, i: int) -> np.ndarray:
    img = np.asarray(img)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8 or min(img.shape[:2]) < 1:
        raise ValueError(f"image {i} must be RGB uint8 (H, W, 3), got {img.dtype} {img.shape}")
    return img


def crop_heads(images, joints, boxes, geometry: HeadGeometry = HeadGeometry()):
    """Head crops of N people.

    Args:
        images: sequence of N RGB uint8 arrays (H, W, 3), one per person (the same array
            may repeat for people sharing a photo).
        joints: (N, 8, 2) px; boxes: (N, 4) px.
    Returns:
        crops (N, S, S, 3) uint8 (mid grey where invalid), valid (N,) bool.
    """
    n = len(images)
    joints = _check_joints(joints, n)
    imgs = [_check_image(im, i) for i, im in enumerate(images)]
    sizes = np.array([[im.shape[1], im.shape[0]] for im in imgs], dtype=np.float64).reshape(n, 2)
    centres, sides, valid = head_boxes(joints, boxes, sizes, geometry)
    S = geometry.crop_px
    crops = np.full((n, S, S, 3), PAD_VALUE, dtype=np.uint8)
    for i in np.flatnonzero(valid):
        crops[i] = crop_square(imgs[i], centres[i], sides[i], S)
    return crops, valid


def target_maps(target_uv, sigma: float = 1.0) -> np.ndarray:
    """Training targets: (N, 2) frame coordinates of the gaze point -> (N, 169) float32 maps
    that sum to one.  The point is clamped into the frame; ``sigma`` (cells) > 0 spreads it
    as a Gaussian around its continuous grid position, ``sigma`` = 0 puts all mass on its cell."""
    uv = np.asarray(target_uv, dtype=np.float64)
    if not np.isfinite(uv).all():
        i = int(np.flatnonzero(~np.isfinite(uv).all(axis=1))[0])
        raise ValueError(f"gaze target {i} is not finite: {uv[i].tolist()}")
    if sigma <= 0:
        return one_hot(cell_index(uv_to_cell(uv)))
    g = np.clip(np.clip(uv, 0.0, 1.0) * GRID - 0.5, 0.0, GRID - 1.0)
    ax = np.arange(GRID, dtype=np.float64)
    wx = np.exp(-0.5 * ((ax[None, :] - g[:, :1]) / sigma) ** 2)
    wy = np.exp(-0.5 * ((ax[None, :] - g[:, 1:2]) / sigma) ** 2)
    m = wy[:, :, None] * wx[:, None, :]
    m /= m.sum(axis=(1, 2), keepdims=True)
    return m.reshape(len(uv), N_CELLS).astype(np.float32)
