"""Hand localization (paper section IV-B, eq. 1) and hand-window crops.

The hand is taken to lie on the line through the elbow and the wrist, a little beyond
the wrist::

    x_h = x_e + (x_w - x_e) / r,        y_h = y_e + (y_w - y_e) / r

with ``r = 5/6`` in the paper (``r = 1`` gives the wrist itself).  Around each hand a
square window of side ``alpha * h`` is cut out, ``h`` being the pedestrian box height.

All coordinates are image pixels (x right, y down); windows and boxes are
``[x, y, w, h]`` with ``(x, y)`` the top-left corner.  A hand whose elbow or wrist is
missing (NaN) gets a NaN centre and a NaN window; nothing here raises on missing or
out-of-image joints.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from ..constants import HAND_ARM, HAND_RATIO_R, WINDOW_ALPHA


def _as_joints(joints) -> np.ndarray:
    j = np.asarray(joints, dtype=np.float64)
    if j.ndim == 2:
        j = j[None]
    if j.ndim != 3 or j.shape[1:] != (8, 2):
        raise ValueError(f"joints must have shape (N, 8, 2), got {np.shape(joints)}")
    return j


def hand_centres(joints, r: float = HAND_RATIO_R) -> np.ndarray:
    """Eq. 1: hand centres from elbows and wrists.

    Args:
        joints: (N, 8, 2) image px in the paper's joint order (NaN = missing).
        r: ratio of the elbow-wrist to the elbow-hand distance (> 0); 1 gives the wrist.
    Returns:
        (N, 2, 2) px, hands [right, left], NaN where the elbow or the wrist is missing.
    """
    if not np.isfinite(r) or r <= 0:
        raise ValueError(f"hand ratio r must be a positive number, got {r!r}")
    j = _as_joints(joints)
    out = np.empty((len(j), 2, 2))
    for h, (e, w) in enumerate(HAND_ARM):
        out[:, h] = j[:, e] + (j[:, w] - j[:, e]) / r
    out[~np.isfinite(out).all(axis=-1)] = np.nan
    return out


def wrist_centres(joints) -> np.ndarray:
    """The wrists as (N, 2, 2) px [right, left]: the window centres the paper compares with."""
    j = _as_joints(joints)
    return np.stack([j[:, HAND_ARM[0][1]], j[:, HAND_ARM[1][1]]], axis=1).copy()


def _image_size(image_size, n: int) -> np.ndarray | None:
    if image_size is None:
        return None
    s = np.asarray(image_size, dtype=np.float64)
    if s.ndim == 1:
        s = np.broadcast_to(s, (n, 2))
    if s.shape != (n, 2):
        raise ValueError(f"image_size must be (2,) or (N, 2) = ({n}, 2) as (width, height), got {s.shape}")
    return s


def clip_windows(windows, image_size) -> np.ndarray:
    """Intersect windows (..., 4) with the image; empty intersections become NaN.

    ``image_size`` is (width, height), broadcastable to the windows' leading shape.
    """
    w = np.array(windows, dtype=np.float64)
    size = np.asarray(image_size, dtype=np.float64)
    W, H = size[..., 0], size[..., 1]
    while np.ndim(W) < w.ndim - 1:
        W, H = W[..., None], H[..., None]
    x0 = np.maximum(w[..., 0], 0.0)
    y0 = np.maximum(w[..., 1], 0.0)
    x1 = np.minimum(w[..., 0] + w[..., 2], W)
    y1 = np.minimum(w[..., 1] + w[..., 3], H)
    out = np.stack([x0, y0, x1 - x0, y1 - y0], axis=-1)
    with np.errstate(invalid="ignore"):
        bad = ~(np.isfinite(out).all(axis=-1) & (out[..., 2] >= 1.0) & (out[..., 3] >= 1.0))
    out[bad] = np.nan
    return out


def hand_windows(centres, boxes, alpha: float = WINDOW_ALPHA, image_size=None) -> np.ndarray:
    """Square windows of side ``alpha * h`` centred on each hand.

    Args:
        centres: (N, 2, 2) px, e.g. from :func:`hand_centres` (NaN = missing hand).
        boxes: (N, 4) pedestrian boxes [x, y, w, h] px.
        alpha: window side as a fraction of the box height (> 0).
        image_size: None, (2,) or (N, 2) (width, height): if given the windows are
            clipped to the image (a window wholly outside it becomes NaN).
    Returns:
        (N, 2, 4) windows [x, y, w, h] px; NaN rows for missing hands or bad boxes.
    """
    if not np.isfinite(alpha) or alpha <= 0:
        raise ValueError(f"window scale alpha must be a positive number, got {alpha!r}")
    c = np.asarray(centres, dtype=np.float64)
    b = np.asarray(boxes, dtype=np.float64)
    if c.ndim != 3 or c.shape[1:] != (2, 2):
        raise ValueError(f"centres must have shape (N, 2, 2), got {c.shape}")
    if b.shape != (len(c), 4):
        raise ValueError(f"boxes must have shape (N, 4) = ({len(c)}, 4), got {b.shape}")
    with np.errstate(invalid="ignore"):
        side = np.where(b[:, 3] > 0, alpha * b[:, 3], np.nan)
    side = np.broadcast_to(side[:, None], c.shape[:2])
    win = np.stack([c[..., 0] - side / 2, c[..., 1] - side / 2, side, side], axis=-1)
    win[~np.isfinite(win).all(axis=-1)] = np.nan
    size = _image_size(image_size, len(c))
    if size is not None:
        win = clip_windows(win, size[:, None, :])
    return win


def points_in_windows(points, windows) -> np.ndarray:
    """Whether each point (..., 2) lies inside its window (..., 4); False where either is NaN."""
    p = np.asarray(points, dtype=np.float64)
    w = np.asarray(windows, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        inside = ((p[..., 0] >= w[..., 0]) & (p[..., 0] <= w[..., 0] + w[..., 2])
                  & (p[..., 1] >= w[..., 1]) & (p[..., 1] <= w[..., 1] + w[..., 3]))
    return inside & np.isfinite(p).all(axis=-1) & np.isfinite(w).all(axis=-1)


def box_iou(a, b) -> np.ndarray:
    """Intersection over union of boxes [x, y, w, h] (broadcasting); NaN boxes give 0."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ix = np.minimum(a[..., 0] + a[..., 2], b[..., 0] + b[..., 2]) - np.maximum(a[..., 0], b[..., 0])
    iy = np.minimum(a[..., 1] + a[..., 3], b[..., 1] + b[..., 3]) - np.maximum(a[..., 1], b[..., 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
        union = a[..., 2] * a[..., 3] + b[..., 2] * b[..., 3] - inter
        iou = inter / union
    return np.where(np.isfinite(iou), iou, 0.0)


def _replicated_crop(img: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """Pixels [y0, y1) x [x0, x1) of ``img``, rows and columns outside it repeating the
    nearest border pixel (a slice plus ``copyMakeBorder`` instead of an index gather)."""
    H, W = img.shape[:2]
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
    if cx1 <= cx0 or cy1 <= cy0:      # wholly outside: every pixel repeats a border pixel
        rows = np.clip(np.arange(y0, y1), 0, H - 1)
        cols = np.clip(np.arange(x0, x1), 0, W - 1)
        return np.ascontiguousarray(img[rows[:, None], cols[None, :]])
    part = img[cy0:cy1, cx0:cx1]
    pad = (cy0 - y0, y1 - cy1, cx0 - x0, x1 - cx1)
    if not any(pad):
        return part
    return cv2.copyMakeBorder(part, *pad, cv2.BORDER_REPLICATE)


def crop_patches(image: np.ndarray, windows, size: int) -> np.ndarray:
    """Cut windows out of an image and resample each to ``size x size`` pixels.

    Sub-pixel windows are resampled bilinearly (area-averaged first when shrinking by
    more than 1.5x, so small HOG cells do not alias); parts of a window outside the
    image repeat the border pixels.  A NaN or empty window gives an all-zero patch.

    Args:
        image: (H, W, 3) uint8 RGB.
        windows: (K, 4) [x, y, w, h] px (the two hands of one pedestrian: K = 2).
        size: output side in pixels.
    Returns:
        (K, size, size, 3) uint8.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"image must be an (H, W, 3) uint8 array, got {img.shape} {img.dtype}")
    win = np.asarray(windows, dtype=np.float64).reshape(-1, 4)
    size = int(size)
    out = np.zeros((len(win), size, size, 3), dtype=np.uint8)
    ok = np.isfinite(win).all(1) & (win[:, 2] > 0) & (win[:, 3] > 0)
    for k in np.flatnonzero(ok):
        x, y, w, h = win[k].tolist()
        src, sx, sy, ox, oy = img, size / w, size / h, x, y
        shrink = 1.0 / min(sx, sy)
        if shrink > 1.5:
            # area-average a generous integer crop (border pixels repeated) to ~1 px per output px
            m = math.ceil(shrink) + 1
            x0, y0 = math.floor(x) - m, math.floor(y) - m
            crop = _replicated_crop(img, x0, y0, math.ceil(x + w) + m, math.ceil(y + h) + m)
            tw = max(int(round(crop.shape[1] / shrink)), 1)
            th = max(int(round(crop.shape[0] / shrink)), 1)
            src = cv2.resize(crop, (tw, th), interpolation=cv2.INTER_AREA)
            fx, fy = tw / crop.shape[1], th / crop.shape[0]
            ox, oy = (x - x0) * fx, (y - y0) * fy
            sx, sy = size / (w * fx), size / (h * fy)
        # forward map source -> patch with pixel centres at integers: u = s * X + s * (0.5 - o) - 0.5
        M = np.array([[sx, 0.0, sx * (0.5 - ox) - 0.5], [0.0, sy, sy * (0.5 - oy) - 0.5]])
        cv2.warpAffine(src, M, (size, size), dst=out[k], flags=cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE)
    return out


def hand_hit_rates(joints, true_hands, boxes, alphas, r: float = HAND_RATIO_R, image_size=None,
                   labelled=None) -> np.ndarray:
    """Table III: fraction of true hands inside the window centred on the eq. 1 hand
    estimate (``r``; ``r = 1`` is the wrist-centred window) for each ``alpha``.

    Args:
        joints: (N, 8, 2) px (estimated or annotated); a missing elbow or wrist counts as a miss.
        true_hands: (N, 2, 2) annotated hand centres px.
        boxes: (N, 4); image_size: None, (2,) or (N, 2) to clip windows to the image.
        alphas: window sides as fractions of the box height.
        labelled: optional (N, 2) bool: hands to count (default: those with finite truth).
    Returns:
        (len(alphas),) hit rates.
    """
    true_hands = np.asarray(true_hands, dtype=np.float64)
    use = np.isfinite(true_hands).all(-1) if labelled is None else np.asarray(labelled, bool)
    if not use.any():
        raise ValueError("hand_hit_rates: no labelled hands to count")
    centres = hand_centres(joints, r)
    out = []
    for a in alphas:
        hit = points_in_windows(true_hands, hand_windows(centres, boxes, a, image_size))
        out.append(hit[use].mean())
    return np.array(out)
