"""Person crops and training augmentation for the pose network.

Two steps turn an image and a person box into a network input:

1. :func:`context_crop` cuts an axis-aligned region around the box and resizes it (area
   averaging when shrinking, so a 500 px pedestrian does not alias) into a *context crop*
   slightly larger than the network input: the input's field of view plus a margin.
   Training keeps these small crops in memory instead of whole images.
2. :func:`augment_batch` warps each context crop into the input with a random scale,
   rotation, shift and horizontal flip (the person's right and left joints are swapped
   with :data:`~pedphone_lib.constants.FLIP_PAIRS`), then jitters the colours.  With no
   augmentation the warp is an exact copy of the crop's centre.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from .. import profiles
from ..constants import EDGE_FLIP_PAIRS, FLIP_PAIRS, N_JOINTS, SKELETON_EDGES
from .heatmaps import BORDER_VALUE, apply_affine, compose, flip_affine

# the full profile's augmentation strengths (profiles.py)
DEFAULT_AUG = dict(profiles.FULL["pose"]["aug"])


def context_crop(image: np.ndarray, box, input_size: tuple[int, int], pad: float,
                 margin: tuple[int, int] = (0, 0)) -> tuple[np.ndarray, np.ndarray]:
    """Crop a person box to ``input_size`` plus ``margin`` pixels on every side.

    Args:
        image: RGB uint8 (H, W, 3).
        box: [x, y, w, h] image px.
        input_size: (H_in, W_in) of the network input.
        pad: the box enlarged by ``pad`` fits the input, aspect kept.
        margin: (my, mx) extra crop pixels above/below and left/right.
    Returns:
        crop uint8 (H_in + 2 my, W_in + 2 mx, 3); affine (2, 3) image px -> crop px.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"image must be RGB uint8 (H, W, 3), got {img.dtype} {img.shape}")
    x, y, w, h = (float(v) for v in box)
    if not (w > 0 and h > 0) or not all(math.isfinite(v) for v in (x, y, w, h)):
        raise ValueError(f"box {list(box)} must be finite with positive width and height")
    hin, win = input_size
    my, mx = margin
    hc, wc = hin + 2 * my, win + 2 * mx
    k = min(win / (w * pad), hin / (h * pad))
    cx, cy = x + w / 2.0, y + h / 2.0
    # the crop's centre pixel (wc-1)/2 sits on the box centre; region [x0, x1) in image px
    rw, rh = max(1, int(round(wc / k))), max(1, int(round(hc / k)))
    x0 = int(round(cx - rw / 2.0))
    y0 = int(round(cy - rh / 2.0))
    ih, iw = img.shape[:2]
    region = np.empty((rh, rw, 3), np.uint8)
    region[:] = BORDER_VALUE
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x0 + rw, iw), min(y0 + rh, ih)
    if sx1 > sx0 and sy1 > sy0:
        region[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = img[sy0:sy1, sx0:sx1]
    interp = cv2.INTER_AREA if k < 1.0 else cv2.INTER_LINEAR
    crop = cv2.resize(region, (wc, hc), interpolation=interp)
    sx, sy = wc / rw, hc / rh
    a = np.array([[sx, 0.0, (0.5 - x0) * sx - 0.5], [0.0, sy, (0.5 - y0) * sy - 0.5]])
    return crop, a


def flip_joints(joints: np.ndarray, width: int) -> np.ndarray:
    """Mirror joints (..., J, 2) in an image ``width`` px wide and swap right/left joints."""
    out = np.array(joints, float, copy=True)
    out[..., 0] = width - 1.0 - out[..., 0]
    for r, l in FLIP_PAIRS:
        out[..., [r, l], :] = out[..., [l, r], :]
    return out


def flip_heatmaps(maps: np.ndarray) -> np.ndarray:
    """Mirror belief maps (..., C, Hh, Wh) and swap right/left channels.

    C is J (joints), J + 1 (with the background) or J + 1 + L (with the limb maps of
    :data:`~pedphone_lib.constants.SKELETON_EDGES` after the background)."""
    out = np.array(maps[..., ::-1], copy=True)
    c = out.shape[-3]
    pairs = list(FLIP_PAIRS)
    if c > N_JOINTS + 1:
        if c != N_JOINTS + 1 + len(SKELETON_EDGES):
            raise ValueError(f"{c} channels: expected {N_JOINTS}, {N_JOINTS + 1} or "
                             f"{N_JOINTS + 1 + len(SKELETON_EDGES)}")
        pairs += [(N_JOINTS + 1 + a, N_JOINTS + 1 + b) for a, b in EDGE_FLIP_PAIRS]
    for r, l in pairs:
        out[..., [r, l], :, :] = out[..., [l, r], :, :]
    return out


def sample_warp(rng: np.random.Generator, input_size: tuple[int, int], margin: tuple[int, int],
                aug: dict | None) -> tuple[np.ndarray, bool]:
    """A random affine from a context crop to the network input, and whether it flips.

    ``aug`` None gives the exact centre crop (a translation by the margin)."""
    hin, win = input_size
    my, mx = margin
    base = np.array([[1.0, 0.0, -mx], [0.0, 1.0, -my]])
    if not aug:
        return base, False
    s = float(rng.uniform(*aug["scale"]))
    r = float(rng.uniform(-aug["rotation"], aug["rotation"]))
    dx, dy = rng.uniform(-aug["shift"], aug["shift"], size=2)
    t = np.deg2rad(r)
    c, si = np.cos(t), np.sin(t)
    m = s * np.array([[c, si], [-si, c]])
    centre = np.array([(win - 1) / 2.0, (hin - 1) / 2.0])
    src_centre = centre + np.array([mx, my]) + np.array([dx * win, dy * hin])
    a = np.hstack([m, (centre - m @ src_centre)[:, None]])
    flip = bool(rng.random() < aug["flip"])
    if flip:
        a = compose(flip_affine(win), a)
    return a, flip


def colour_jitter(batch: np.ndarray, rng: np.random.Generator, aug: dict) -> np.ndarray:
    """Random brightness, contrast, saturation, channel gains, grey-scale, blur and noise.

    Saturation, gains, contrast and brightness are all affine in the RGB values, so they
    are folded into one 3x4 colour matrix per image (applied by ``cv2.transform``): the
    same result as applying them one after the other, in one pass over the pixels.

    ``batch`` uint8 (B, H, W, 3) -> uint8 (B, H, W, 3)."""
    b = batch.astype(np.float32)
    n = len(b)
    sat = 1.0 + rng.uniform(-aug["saturation"], aug["saturation"], n)
    sat = np.where(rng.random(n) < aug["gray"], 0.0, sat)
    gains = 1.0 + rng.uniform(-aug["hue_gain"], aug["hue_gain"], (n, 3))
    con = 1.0 + rng.uniform(-aug["contrast"], aug["contrast"], n)
    bri = 1.0 + rng.uniform(-aug["brightness"], aug["brightness"], n)
    # y = gains * (grey + sat * (x - grey)) with grey the channel mean of x, i.e. y = M1 x;
    # then z = bri * (con * (y - m) + m) with m the image mean of y, known from x's means
    M1 = gains[:, :, None] * (sat[:, None, None] * np.eye(3) + ((1.0 - sat) / 3.0)[:, None, None])
    mu = b.reshape(n, -1, 3).mean(axis=1, dtype=np.float64)
    m = (M1 @ mu[:, :, None])[:, :, 0].mean(axis=1)
    T = np.concatenate([(bri * con)[:, None, None] * M1,
                        np.repeat((bri * (1.0 - con) * m)[:, None, None], 3, axis=1)], axis=2).astype(np.float32)
    for i in range(n):
        b[i] = cv2.transform(b[i], T[i])
    blur = rng.random(n) < aug["blur"]
    for i in np.flatnonzero(blur):
        b[i] = cv2.GaussianBlur(b[i], (0, 0), float(rng.uniform(0.5, 1.2)))
    if aug["noise"] > 0:
        sd = rng.uniform(0, aug["noise"] * 255.0, (n, 1, 1, 1)).astype(np.float32)
        b += rng.standard_normal(b.shape, dtype=np.float32) * sd
    return np.clip(b, 0, 255).astype(np.uint8)


def augment_batch(crops: np.ndarray, joints: np.ndarray, input_size: tuple[int, int],
                  margin: tuple[int, int], rng: np.random.Generator,
                  aug: dict | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Warp context crops into network inputs.

    Args:
        crops: uint8 (B, Hc, Wc, 3) context crops; joints (B, J, 2) in context-crop px.
        aug: augmentation strengths (see :data:`DEFAULT_AUG`; ``erase`` > 0 adds the
            occlusion described in the code), or None for none.
    Returns:
        inputs uint8 (B, H_in, W_in, 3); joints (B, J, 2) input px (right/left swapped
        where flipped); warps (B, 2, 3) context px -> input px.
    """
    hin, win = input_size
    out = np.empty((len(crops), hin, win, 3), np.uint8)
    pts = np.empty(np.shape(joints), float)
    warps = np.empty((len(crops), 2, 3))
    for i in range(len(crops)):
        a, flip = sample_warp(rng, input_size, margin, aug)
        out[i] = cv2.warpAffine(crops[i], a, (win, hin), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=BORDER_VALUE)
        p = apply_affine(a, joints[i])
        if flip:  # the warp already mirrored the pixels; relabel right <-> left
            for r, l in FLIP_PAIRS:
                p[[r, l]] = p[[l, r]]
        pts[i] = p
        warps[i] = a
    if aug and float(aug.get("erase", 0.0)) > 0 and len(out) > 1:
        # occlusion: with probability `erase` a rectangle of 15-40 % of each side is covered
        # by the same rectangle of another crop of the batch (real clutter, not a flat box);
        # the joints under it stay supervised, so the network learns to infer hidden arms
        src = out.copy()
        for i in range(len(out)):
            if rng.random() < float(aug["erase"]):
                fh, fw = rng.uniform(0.15, 0.4, 2)
                h, w = max(1, int(fh * hin)), max(1, int(fw * win))
                y0, x0 = int(rng.integers(0, hin - h + 1)), int(rng.integers(0, win - w + 1))
                j = (i + 1 + int(rng.integers(len(out) - 1))) % len(out)
                out[i, y0:y0 + h, x0:x0 + w] = src[j, y0:y0 + h, x0:x0 + w]
    if aug:
        out = colour_jitter(out, rng, aug)
    return out, pts, warps


__all__ = ["DEFAULT_AUG", "augment_batch", "colour_jitter", "context_crop",
           "flip_heatmaps", "flip_joints", "sample_warp"]
