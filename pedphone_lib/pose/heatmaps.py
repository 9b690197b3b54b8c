"""Crop geometry, belief-map targets and peak decoding for the pose stage (paper IV-A).

Coordinate conventions (shared by every function here):

- image pixels: x right, y down, pixel centres at integer coordinates (OpenCV's convention);
- crop pixels: the network input, ``(H_in, W_in)``, same convention;
- heatmap pixels: the belief maps, ``(Hh, Wh) = (H_in / stride, W_in / stride)``; heatmap cell
  ``(i, j)`` summarises crop pixels ``stride*j .. stride*j + stride - 1``, so its centre lies at
  crop coordinate ``stride*j + (stride - 1) / 2``.

Every mapping between these frames is a 2x3 affine matrix ``A`` acting on ``[x, y, 1]``.
``crop_affine`` in the stage's artefacts maps image pixels to heatmap pixels.
"""
from __future__ import annotations

import numpy as np

from ..constants import N_JOINTS, SKELETON_EDGES

BORDER_VALUE = (114, 114, 114)  # grey used where a crop reaches past the image border


# ----------------------------------------------------------------------------- affines
def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 2x3 affine ``a o b`` (first ``b``, then ``a``)."""
    a3 = np.vstack([np.asarray(a, float), [0.0, 0.0, 1.0]])
    b3 = np.vstack([np.asarray(b, float), [0.0, 0.0, 1.0]])
    return (a3 @ b3)[:2]


def invert(a: np.ndarray) -> np.ndarray:
    """Inverse of a 2x3 affine (raises ``ValueError`` if it is singular)."""
    a = np.asarray(a, float)
    m = a[:, :2]
    det = np.linalg.det(m)
    if abs(det) < 1e-12:
        raise ValueError(f"affine {a.tolist()} is singular")
    mi = np.linalg.inv(m)
    return np.hstack([mi, -mi @ a[:, 2:3]])


def apply_affine(a: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Map points ``(..., 2)`` by the affine ``a`` (2, 3) or a batch ``a`` (N, 2, 3) with
    ``pts`` (N, ..., 2).  NaN points stay NaN."""
    a = np.asarray(a, float)
    pts = np.asarray(pts, float)
    if a.ndim == 2:
        return pts @ a[:, :2].T + a[:, 2]
    n = a.shape[0]
    flat = pts.reshape(n, -1, 2)
    out = np.einsum("nij,nkj->nki", a[:, :, :2], flat) + a[:, None, :, 2]
    return out.reshape(pts.shape)


def crop_to_heatmap(stride: int) -> np.ndarray:
    """Affine from crop pixels to heatmap pixels for a given output stride."""
    s = float(stride)
    return np.array([[1.0 / s, 0.0, -(s - 1.0) / (2.0 * s)], [0.0, 1.0 / s, -(s - 1.0) / (2.0 * s)]])


def box_to_crop(box, input_size: tuple[int, int], pad: float = 1.0, scale: float = 1.0,
                rotation_deg: float = 0.0, shift=(0.0, 0.0)) -> np.ndarray:
    """Affine from image pixels to an ``input_size = (H_in, W_in)`` crop of a person box.

    The box ``[x, y, w, h]`` is scaled uniformly (aspect kept) so that the box enlarged by
    ``pad`` just fits the crop, and centred; the rest of the crop is filled with image
    context (or grey beyond the image).  ``scale`` (>1 zooms in), ``rotation_deg``
    (counter-clockwise as seen on screen) and ``shift`` (fraction of the box size) perturb
    the crop for augmentation.
    """
    x, y, w, h = (float(v) for v in box)
    if not (w > 0 and h > 0):
        raise ValueError(f"box {list(box)} has no area")
    hin, win = input_size
    k = min(win / (w * pad), hin / (h * pad)) * float(scale)
    cx = x + w / 2.0 + float(shift[0]) * w
    cy = y + h / 2.0 + float(shift[1]) * h
    t = np.deg2rad(rotation_deg)
    c, s = np.cos(t), np.sin(t)
    # rotation by -t in image coordinates (y down) shows the person rotated by +t on screen
    r = k * np.array([[c, s], [-s, c]])
    centre = np.array([(win - 1) / 2.0, (hin - 1) / 2.0])
    return np.hstack([r, (centre - r @ np.array([cx, cy]))[:, None]])


def flip_affine(width: int) -> np.ndarray:
    """Affine of a horizontal flip of an image ``width`` pixels wide."""
    return np.array([[-1.0, 0.0, width - 1.0], [0.0, 1.0, 0.0]])


# ------------------------------------------------------------------------------ targets
def gaussian_maps(points: np.ndarray, shape: tuple[int, int], sigma: float) -> np.ndarray:
    """Render one Gaussian belief map per point.

    Args:
        points: (..., J, 2) heatmap pixels; NaN rows give all-zero maps.
        shape: (Hh, Wh).
        sigma: standard deviation in heatmap pixels.
    Returns:
        float32 (..., J, Hh, Wh), peak value 1 at the point.
    """
    pts = np.asarray(points, float)
    hh, wh = shape
    ys = np.arange(hh, dtype=float)
    xs = np.arange(wh, dtype=float)
    px = pts[..., 0][..., None]
    py = pts[..., 1][..., None]
    with np.errstate(invalid="ignore"):
        gx = np.exp(-((xs - px) ** 2) / (2 * sigma * sigma))
        gy = np.exp(-((ys - py) ** 2) / (2 * sigma * sigma))
    out = gy[..., :, None] * gx[..., None, :]
    out = np.nan_to_num(out, nan=0.0)
    return out.astype(np.float32)


def limb_maps(points: np.ndarray, shape: tuple[int, int], sigma: float,
              edges=SKELETON_EDGES) -> tuple[np.ndarray, np.ndarray]:
    """One map per skeleton edge (a, b): ``exp(-d^2 / 2 sigma^2)`` with d the distance of each
    pixel to the segment from joint a to joint b.

    A joint's belief map says where *a* wrist is; the forearm map says which elbow that wrist
    hangs from, which is what tells the person's right wrist from the left one.

    Args:
        points: (N, J, 2) heatmap pixels, NaN = joint not labelled.
        edges: (L,) pairs of joint indices.
    Returns:
        maps float32 (N, L, Hh, Wh); labelled bool (N, L), both ends labelled.
    """
    pts = np.asarray(points, float)
    hh, wh = shape
    e = np.asarray(edges, int).reshape(-1, 2)
    a, b = pts[:, e[:, 0]], pts[:, e[:, 1]]                       # (N, L, 2)
    labelled = np.all(np.isfinite(a), -1) & np.all(np.isfinite(b), -1)
    a, b = np.nan_to_num(a), np.nan_to_num(b)
    ys, xs = np.mgrid[0:hh, 0:wh].astype(float)
    grid = np.stack([xs, ys], -1).reshape(1, 1, -1, 2)            # (1, 1, P, 2)
    ab = (b - a)[:, :, None, :]
    den = np.maximum((ab ** 2).sum(-1), 1e-9)
    t = np.clip(((grid - a[:, :, None, :]) * ab).sum(-1) / den, 0.0, 1.0)
    near = a[:, :, None, :] + t[..., None] * ab
    d2 = ((grid - near) ** 2).sum(-1)
    maps = np.exp(-d2 / (2.0 * sigma * sigma)).reshape(len(pts), len(e), hh, wh)
    maps[~labelled] = 0.0
    return maps.astype(np.float32), labelled


def render_targets(points: np.ndarray, shape: tuple[int, int], sigma: float,
                   limb_sigma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """CPM training targets: J joint maps, one background map and, with ``limb_sigma > 0``,
    one map per skeleton edge (:func:`limb_maps`) after the background.

    Args:
        points: (N, J, 2) heatmap pixels, NaN = joint not labelled.
    Returns:
        targets float32 (N, J+1(+L), Hh, Wh), channel J being ``1 - max_j`` over the labelled
        joints; weights float32 (N, J+1(+L)), 0 for unlabelled joints and limbs (the
        background map is always supervised).
    """
    pts = np.asarray(points, float)
    if pts.ndim != 3 or pts.shape[-1] != 2:
        raise ValueError(f"points must be (N, J, 2), got {pts.shape}")
    maps = gaussian_maps(pts, shape, sigma)
    labelled = np.all(np.isfinite(pts), axis=-1)
    bg = 1.0 - maps.max(axis=1, keepdims=True) if maps.shape[1] else np.ones((len(pts), 1) + shape)
    parts, wts = [maps, bg.astype(np.float32)], [labelled, np.ones((len(pts), 1), bool)]
    if limb_sigma and limb_sigma > 0:
        lm, ll = limb_maps(pts, shape, limb_sigma)
        parts.append(lm)
        wts.append(ll)
    return np.concatenate(parts, axis=1), np.concatenate(wts, axis=1).astype(np.float32)


def centre_map(shape: tuple[int, int], sigma: float) -> np.ndarray:
    """The CPM centre map: a Gaussian at the centre of the heatmap grid, (Hh, Wh) float32.

    Every crop is centred on its person box, so the map marks which person the network
    must describe when several overlap."""
    hh, wh = shape
    c = np.array([[[(wh - 1) / 2.0, (hh - 1) / 2.0]]])
    return gaussian_maps(c, shape, sigma)[0, 0]


# ----------------------------------------------------------------------------- decoding
def decode_peaks(heatmaps: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel peak of every map.

    The integer argmax is refined by fitting a parabola to the logarithm of the map along x
    and along y through the peak and its two neighbours; for a sampled Gaussian this is
    exact.  The offset is clipped to half a cell; peaks on the border stay integer along
    that axis.

    Args:
        heatmaps: (..., Hh, Wh).
    Returns:
        points (..., 2) heatmap pixels (x, y); scores (...,) the map value at the integer peak.
    """
    hm = np.asarray(heatmaps, np.float64)
    if hm.ndim < 2:
        raise ValueError(f"heatmaps must be (..., Hh, Wh), got {hm.shape}")
    lead = hm.shape[:-2]
    hh, wh = hm.shape[-2:]
    flat = hm.reshape(-1, hh, wh)
    idx = flat.reshape(len(flat), -1).argmax(axis=1)
    iy, ix = np.divmod(idx, wh)
    n = np.arange(len(flat))
    score = flat[n, iy, ix]
    lg = np.log(np.maximum(flat, eps))

    def offset(lm, lc, lp):
        den = lm - 2.0 * lc + lp
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(den < -1e-12, 0.5 * (lm - lp) / den, 0.0)
        return np.clip(d, -0.5, 0.5)

    okx = (ix > 0) & (ix < wh - 1)
    oky = (iy > 0) & (iy < hh - 1)
    dx = np.zeros(len(flat))
    dy = np.zeros(len(flat))
    if okx.any():
        a = n[okx]
        dx[okx] = offset(lg[a, iy[a], ix[a] - 1], lg[a, iy[a], ix[a]], lg[a, iy[a], ix[a] + 1])
    if oky.any():
        a = n[oky]
        dy[oky] = offset(lg[a, iy[a] - 1, ix[a]], lg[a, iy[a], ix[a]], lg[a, iy[a] + 1, ix[a]])
    pts = np.stack([ix + dx, iy + dy], axis=-1)
    return pts.reshape(lead + (2,)), score.reshape(lead)


def heatmap_lookup(heatmaps: np.ndarray, crop_affine: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Belief-map values at image positions (the tracker's measurement, paper eq. 13).

    Args:
        heatmaps: (J, Hh, Wh) one pedestrian's joint maps (float16 or float32).
        crop_affine: (2, 3) image px -> heatmap px, as saved beside the maps.
        points: (P, J, 2) image px, e.g. particles' joint sets (also accepts (J, 2)).
    Returns:
        (P, J) float64 bilinear values of map j at point j of each set (or (J,)); 0 where the
        point falls outside the map or is NaN.
    """
    hm = np.asarray(heatmaps, np.float64)
    if hm.ndim != 3:
        raise ValueError(f"heatmaps must be (J, Hh, Wh), got {hm.shape}")
    nj, hh, wh = hm.shape
    pts = np.asarray(points, float)
    single = pts.ndim == 2
    if single:
        pts = pts[None]
    if pts.ndim != 3 or pts.shape[1:] != (nj, 2):
        raise ValueError(f"points must be (P, {nj}, 2) to match heatmaps {hm.shape}, got {np.shape(points)}")
    q = apply_affine(np.asarray(crop_affine, float), pts)
    x, y = q[..., 0], q[..., 1]
    inside = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (x <= wh - 1) & (y >= 0) & (y <= hh - 1)
    xs = np.where(inside, x, 0.0)
    ys = np.where(inside, y, 0.0)
    x0 = np.clip(np.floor(xs).astype(int), 0, max(wh - 2, 0))
    y0 = np.clip(np.floor(ys).astype(int), 0, max(hh - 2, 0))
    fx = xs - x0
    fy = ys - y0
    x1 = np.minimum(x0 + 1, wh - 1)
    y1 = np.minimum(y0 + 1, hh - 1)
    j = np.broadcast_to(np.arange(nj), x0.shape)
    v = (hm[j, y0, x0] * (1 - fx) * (1 - fy) + hm[j, y0, x1] * fx * (1 - fy)
         + hm[j, y1, x0] * (1 - fx) * fy + hm[j, y1, x1] * fx * fy)
    v = np.where(inside, v, 0.0)
    return v[0] if single else v


def heatmap_to_image(points_hm: np.ndarray, crop_affine: np.ndarray) -> np.ndarray:
    """Map heatmap-pixel points (N, J, 2) back to image pixels with per-row affines (N, 2, 3)."""
    inv = np.stack([invert(a) for a in np.asarray(crop_affine, float)])
    return apply_affine(inv, points_hm)


__all__ = ["BORDER_VALUE", "N_JOINTS", "apply_affine", "box_to_crop", "centre_map", "compose",
           "crop_to_heatmap", "decode_peaks", "flip_affine", "gaussian_maps", "heatmap_lookup",
           "heatmap_to_image", "invert", "render_targets"]
