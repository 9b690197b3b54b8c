"""HOG of the hand windows of a set of pedestrians: :class:`HandFeatures`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..window import box_iou, clip_windows, crop_patches, hand_centres, hand_windows
from .errors import ESVMError
from .windows import background_windows, candidate_windows


# pedestrians whose windows are placed together (their images are held meanwhile)
_GEOMETRY_CHUNK = 64


def _read_image(get, i: int) -> np.ndarray:
    """Pedestrian row ``i``'s image, checked to be (H, W, 3) uint8."""
    try:
        img = get(i)
    except Exception as e:  # name the pedestrian whose image failed
        raise ESVMError(f"pedestrian row {i}: could not read its image ({e})") from e
    if not (isinstance(img, np.ndarray) and img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8):
        raise ESVMError(f"pedestrian row {i}: image must be an (H, W, 3) uint8 array, got "
                        f"{type(img).__name__} {getattr(img, 'shape', '')}")
    return img


def image_getter(images):
    if hasattr(images, "image") and callable(images.image):
        return images.image
    if callable(images):
        return images
    return lambda i: images[i]


@dataclass
class HandFeatures:
    """HOG of the windows around each pedestrian's two hands.

    cand (N, 2, C, D) float32: the scanned candidate sub-windows of each hand window;
    cand_valid (N, 2, C) bool: candidate kept (finite window, IoU with it > min overlap);
    windows (N, 2, 4) px: the hand windows (NaN = missing hand).
    For training sets also: pos (N, 2, P, D) the window and P - 1 jittered copies;
    bg (N, B, D) background windows away from both hands, bg_valid (N, B).
    """

    cand: np.ndarray
    cand_valid: np.ndarray
    windows: np.ndarray
    pos: np.ndarray | None = None
    bg: np.ndarray | None = None
    bg_valid: np.ndarray | None = None
    pos_windows: np.ndarray | None = None
    bg_windows: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.cand)

    def subset(self, index) -> "HandFeatures":
        pick = lambda a: None if a is None else a[index]
        return HandFeatures(self.cand[index], self.cand_valid[index], self.windows[index],
                            pick(self.pos), pick(self.bg), pick(self.bg_valid),
                            pick(self.pos_windows), pick(self.bg_windows))


def hand_features(ens, images, joints, boxes, training: bool = False, rows=None,
                  progress=None) -> "HandFeatures":
    """:meth:`~.ensemble.ExemplarSVMEnsemble.features` with the windows, HOG and jitter of the
    ensemble ``ens`` (its arguments are described there)."""
    joints = np.asarray(joints, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (8, 2):
        raise ESVMError(f"joints must have shape (N, 8, 2), got {joints.shape}")
    if boxes.shape != (len(joints), 4):
        raise ESVMError(f"boxes must have shape (N, 4) = ({len(joints)}, 4), got {boxes.shape}")
    rows = np.arange(len(joints)) if rows is None else np.asarray(rows)
    ens._check_params()
    offsets, D = ens.offsets, ens.D
    get = image_getter(images)
    n, C, S, P, B = len(rows), len(offsets), ens.patch_size, ens.n_jitter + 1, ens.n_background
    windows = np.full((n, 2, 4), np.nan)
    cand_w = np.full((n, 2, C, 4), np.nan)
    cand_valid = np.zeros((n, 2, C), bool)
    per = 2 * C + (2 * P + B if training else 0)
    pos_w = np.full((n, 2, P, 4), np.nan) if training else None
    bg_w = np.full((n, B, 4), np.nan) if training else None
    feats = np.empty((n, per, D), dtype=np.float32)
    batch, batch_rows = [], []

    def flush():
        if batch:
            f = ens._hog(np.concatenate(batch))
            feats[batch_rows] = f.reshape(len(batch_rows), per, D)
            batch.clear()
            batch_rows.clear()

    centres = hand_centres(joints[rows], ens.r)
    for start in range(0, n, _GEOMETRY_CHUNK):
        ks = np.arange(start, min(start + _GEOMETRY_CHUNK, n))
        imgs = [_read_image(get, int(rows[k])) for k in ks]
        # the windows of a chunk of pedestrians at once: the same arithmetic as one by one
        sizes = np.array([im.shape[1::-1] for im in imgs], dtype=np.float64)   # (n, 2) width, height
        win = hand_windows(centres[ks], boxes[rows[ks]], ens.alpha, sizes)       # (n, 2, 4)
        cw = candidate_windows(win, offsets)                                     # (n, 2, C, 4)
        windows[ks], cand_w[ks] = win, cw
        cand_valid[ks] = box_iou(clip_windows(cw, sizes[:, None, None, :]), win[:, :, None, :]) > ens.min_overlap
        for j, k in enumerate(ks):
            i, img = rows[k], imgs[j]
            H, W = img.shape[:2]
            wins = [cw[j].reshape(-1, 4)]
            if training:
                rng = np.random.default_rng([ens.seed, int(i), 1])
                jit = np.column_stack([rng.uniform(-ens.jitter_shift, ens.jitter_shift, (2 * ens.n_jitter, 2)),
                                       np.exp(rng.uniform(-ens.jitter_scale, ens.jitter_scale, 2 * ens.n_jitter))])
                jit = np.concatenate([np.zeros((2, 1, 3)) + [0, 0, 1], jit.reshape(2, ens.n_jitter, 3)], axis=1)
                pw = np.stack([candidate_windows(win[j, h], jit[h]) for h in range(2)])
                pos_w[k] = pw
                bw = background_windows(rng, win[j], boxes[i], W, H, ens.n_background, ens.alpha)
                bg_w[k] = bw
                wins += [pw.reshape(-1, 4), bw]
            batch.append(crop_patches(img, np.concatenate(wins), S))
            batch_rows.append(k)
            if len(batch_rows) * per >= 2048:
                flush()
            if progress is not None:
                progress(k + 1, n)
    flush()
    out = HandFeatures(cand=feats[:, :2 * C].reshape(n, 2, C, D), cand_valid=cand_valid, windows=windows)
    if training:
        out.pos = feats[:, 2 * C:2 * C + 2 * P].reshape(n, 2, P, D)
        out.bg = feats[:, 2 * C + 2 * P:]
        out.bg_valid = np.isfinite(bg_w).all(-1)
        out.pos_windows, out.bg_windows = pos_w, bg_w
    return out
