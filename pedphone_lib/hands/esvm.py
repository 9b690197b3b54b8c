"""An ensemble of exemplar SVMs on HOG hand patches (paper section IV-B).

Every hand (right and left) of every training pedestrian becomes one *exemplar*: a
rigid HOG template learnt by a linear SVM whose positives are the exemplar patch and a
few jittered copies of it, and whose negatives are mined from windows around other
pedestrians' hands that hold a *different* object and from background windows.  Each
exemplar's raw score is mapped to a probability by its own sigmoid (Platt) fitted on
held-out hand windows, so that scores of different exemplars can be compared.  At test
time each exemplar scans a few shifted and rescaled sub-windows of the hand window,
keeps those whose overlap (IoU) with the window exceeds ``ESVM_MIN_OVERLAP`` (0.4) and
reports its best calibrated score ``p``; the object label of the best-scoring exemplar
is transferred to the hand.

Everything is batched over exemplars:

* **SVM training** -- each exemplar solves the L2-regularised squared-hinge SVM on its
  working set (P positives + a bounded cache of K hard negatives)::

      min_w,b  (lam / 2) ||[w, b / s]||^2 + sum_i C_i max(0, 1 - y_i (w.x_i + b))^2

  (``s`` = ``bias_scale``: the bias is an extra constant feature, as in liblinear).  By
  the representer theorem ``w = sum_i beta_i x_i``; with the active set A of margin
  violators fixed, the optimum solves ``(K_AA + lam / (2 C_A)) beta_A = y_A`` with
  ``K = X X^T + s^2``.  This primal Newton method (Chapelle, 2007) runs for all
  exemplars at once as batched Cholesky solves of (n x n) systems, n = P + K ~ 100,
  with a backtracking line search, until no active set changes.
* **Hard-negative mining** -- every round scores the whole negative pool with all
  templates in one matrix product; each exemplar's cache becomes its ``cache_size``
  highest-scoring admissible negatives (old support vectors stay because they still
  score high; the cache never grows beyond its bound).
* **Calibration** -- Platt's two-parameter logistic fit (with his prior-corrected
  targets) for all exemplars at once by batched Newton steps.
* **Scoring** -- HOG of all candidate sub-windows of all hands at once, times the
  (D, E) weight matrix of the selected exemplars, max over candidates, sigmoid.

Exemplar ``e`` is hand ``e % 2`` (0 right, 1 left) of training pedestrian ``e // 2``.
"""
from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass

import numpy as np

from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from ..constants import ESVM_MIN_OVERLAP, HAND_RATIO_R, OBJECTS, WINDOW_ALPHA
from .hog import HOG_DEFAULTS, hog_dim, hog_features
from .window import box_iou, clip_windows, crop_patches, hand_centres, hand_windows

# Per-profile training settings (the ensemble's constructor arguments).
SETTINGS = {
    "smoke": {"cache_size": 40, "new_per_round": 30, "rounds": 2, "n_background": 3, "n_jitter": 4},
    "class": {"cache_size": 48, "new_per_round": 32, "rounds": 2, "n_background": 3, "n_jitter": 4},
    "full": {"cache_size": 64, "new_per_round": 32, "rounds": 3, "n_background": 3, "n_jitter": 6},
}

# What :meth:`ExemplarSVMEnsemble.load` restores (stored without the underscore; the
# per-exemplar arrays first, then the calibration pedestrians and the mining log).
FITTED_ATTRIBUTES = ("weights_", "bias_", "platt_a_", "platt_b_", "exemplar_ped_", "exemplar_hand_",
                     "exemplar_object_", "exemplar_window_", "muted_", "mute_reason_",
                     "calibration_peds_", "mining_log_")
# Arrays a caller may store beside them: the exemplars' pedestrian ids and the key of the
# pose estimates the ensemble was fitted on.
EXTRA_KEYS = ("exemplar_ids", "made_from")

# The constructor's parameters (``device`` aside) and the type each is saved with.
_float, _int = float, int


def _floats(v) -> tuple:
    return tuple(float(s) for s in v)


_floats.__name__ = "tuple of floats"
_PARAM_TYPES = {
    "alpha": _float, "r": _float, "patch_size": _int, "pixels_per_cell": _int, "cells_per_block": _int,
    "orientations": _int, "scales": _floats, "shift": _float, "min_overlap": _float, "pool_scales": _floats,
    "n_jitter": _int, "jitter_shift": _float, "jitter_scale": _float, "n_background": _int,
    "cache_size": _int, "new_per_round": _int, "rounds": _int, "lam": _float, "C_pos": _float,
    "C_neg": _float, "bias_scale": _float, "calib_fraction": _float, "seed": _int, "chunk": _int,
    "max_newton": _int,
}

MUTE_REASONS = ("", "missing hand window", "no negatives found by mining",
                "no calibration positives", "no calibration negatives",
                "calibration slope not positive", "calibration did not converge")


@contextlib.contextmanager
def _few_threads(torch, dev, n: int = 1):
    """Run a stretch of small tensor operations on ``n`` CPU threads, then restore."""
    if dev.type != "cpu":
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(max(1, min(n, old)))
    try:
        yield
    finally:
        torch.set_num_threads(old)


class ESVMError(ValueError):
    """Bad input to the exemplar-SVM ensemble; the message says what and where."""


# ------------------------------------------------------------------ candidate windows
def scan_offsets(scales=(0.8, 1.0, 1.25), shift: float = 0.25, min_overlap: float = ESVM_MIN_OVERLAP,
                 diagonals: bool = False) -> np.ndarray:
    """Relative sub-windows scanned inside a hand window, as rows (dx, dy, scale).

    Centres move by ``dx * w, dy * h`` and sides scale by ``scale``; only offsets whose
    IoU with the unmoved window exceeds ``min_overlap`` are kept.  The first row is
    always the window itself (0, 0, 1).
    """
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
    return off[box_iou(cand, unit) > min_overlap]


def candidate_windows(windows, offsets) -> np.ndarray:
    """Sub-windows (..., C, 4) of windows (..., 4) for offsets (C, 3) from :func:`scan_offsets`."""
    w = np.asarray(windows, dtype=np.float64)[..., None, :]
    off = np.asarray(offsets, dtype=np.float64)
    cx = w[..., 0] + w[..., 2] / 2 + off[:, 0] * w[..., 2]
    cy = w[..., 1] + w[..., 3] / 2 + off[:, 1] * w[..., 3]
    sw, sh = off[:, 2] * w[..., 2], off[:, 2] * w[..., 3]
    return np.stack([cx - sw / 2, cy - sh / 2, sw, sh], axis=-1)


def _image_getter(images):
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


# ------------------------------------------------------------------------ the ensemble
class ExemplarSVMEnsemble(BaseEstimator):
    """One calibrated linear HOG-template SVM per training hand.

    A scikit-learn style estimator: the constructor only stores its arguments, ``fit``
    checks them and learns the attributes below (trailing underscore), ``clone`` and
    ``set_params`` work, and :meth:`load` restores exactly :data:`FITTED_ATTRIBUTES`.

    Args:
        alpha, r: hand window side ``alpha * h`` around the eq. 1 hand centre.
        patch_size, pixels_per_cell, cells_per_block, orientations: the HOG template.
        scales, shift: the sub-windows each exemplar scans (see :func:`scan_offsets`).
        min_overlap: keep sub-windows whose IoU with the hand window exceeds this.
        pool_scales: centred rescalings of other pedestrians' hand windows in the
            negative pool (each must be one of ``scales`` or 1).
        n_jitter: positives per exemplar besides the exemplar patch itself (random
            shifts up to ``jitter_shift`` of the side and rescalings up to
            ``jitter_scale``).
        n_background: background windows sampled per training image.
        cache_size: bounded hard-negative cache of each exemplar.
        new_per_round: at most this many new hard negatives enter a cache per round.
        rounds: hard-negative mining rounds after the initial one.
        lam, C_pos, C_neg, bias_scale: the SVM objective (module docstring).
        calib_fraction: fraction of the training pedestrians held out from mining whose
            hand windows fit the Platt calibration.
        seed: every random choice (split, jitter, background windows).
        device: torch device for the matrix work ("cuda" if available, else "cpu").
        chunk: exemplars solved together (bounds memory).
        max_newton: Newton steps per SVM solve at most.

    Fitted attributes (E = 2 N exemplars of N training pedestrians):
        weights_ (E, D) float32 and bias_ (E,): the linear templates; platt_a_, platt_b_
        (E,): their sigmoids; exemplar_ped_, exemplar_hand_, exemplar_object_ (E,): whose
        hand, which hand, what object; exemplar_window_ (E, 4) px; muted_ (E,) bool and
        mute_reason_ (E,) str (:data:`MUTE_REASONS`); calibration_peds_: the pedestrians
        held out for calibration; mining_log_: one dict per mining round.  Only after
        ``fit`` (not stored): train_features_, calibration_scores_ ((E, M) scores, labels
        and mask), cache_ (hard-negative cache), pool_size_, fit_seconds_.
    """

    def __init__(self, alpha: float = WINDOW_ALPHA, r: float = HAND_RATIO_R,
                 patch_size: int = HOG_DEFAULTS["patch_size"],
                 pixels_per_cell: int = HOG_DEFAULTS["pixels_per_cell"],
                 cells_per_block: int = HOG_DEFAULTS["cells_per_block"],
                 orientations: int = HOG_DEFAULTS["orientations"],
                 scales=(0.8, 1.0, 1.25), shift: float = 0.25, min_overlap: float = ESVM_MIN_OVERLAP,
                 pool_scales=(1.0, 0.8), n_jitter: int = 6, jitter_shift: float = 0.08, jitter_scale: float = 0.08,
                 n_background: int = 4, cache_size: int = 100, new_per_round: int = 50, rounds: int = 4,
                 lam: float = 1.0, C_pos: float = 0.5, C_neg: float = 0.5, bias_scale: float = 10.0,
                 calib_fraction: float = 0.3, seed: int = 0, device: str | None = None,
                 chunk: int = 512, max_newton: int = 12):
        self.alpha, self.r = alpha, r
        self.patch_size, self.pixels_per_cell = patch_size, pixels_per_cell
        self.cells_per_block, self.orientations = cells_per_block, orientations
        self.scales, self.shift, self.min_overlap = scales, shift, min_overlap
        self.pool_scales = pool_scales
        self.n_jitter, self.jitter_shift, self.jitter_scale = n_jitter, jitter_shift, jitter_scale
        self.n_background, self.cache_size, self.rounds = n_background, cache_size, rounds
        self.new_per_round = new_per_round
        self.lam, self.C_pos, self.C_neg, self.bias_scale = lam, C_pos, C_neg, bias_scale
        self.calib_fraction, self.seed = calib_fraction, seed
        self.device, self.chunk, self.max_newton = device, chunk, max_newton

    # the sub-windows scanned and the HOG length follow from the parameters alone, so
    # features() works before fit()
    @property
    def offsets(self) -> np.ndarray:
        """(C, 3) relative sub-windows (dx, dy, scale) each hand window is scanned at."""
        return scan_offsets(tuple(float(s) for s in self.scales), float(self.shift), float(self.min_overlap))

    @property
    def D(self) -> int:
        """Length of one HOG descriptor."""
        return hog_dim(patch_size=int(self.patch_size), pixels_per_cell=int(self.pixels_per_cell),
                       cells_per_block=int(self.cells_per_block), orientations=int(self.orientations))

    # ------------------------------------------------------------------- settings
    @classmethod
    def for_profile(cls, profile: str, **kw) -> "ExemplarSVMEnsemble":
        if profile not in SETTINGS:
            raise ESVMError(f"unknown profile {profile!r}: expected one of {tuple(SETTINGS)}")
        return cls(**{**SETTINGS[profile], **kw})

    def config(self) -> dict:
        """The parameters (``device`` aside) with their canonical types, as saved."""
        self._check_params()
        return {k: _PARAM_TYPES[k](getattr(self, k)) for k in _PARAM_TYPES}

    def _check_params(self) -> None:
        """Raise :class:`ESVMError` naming the first parameter out of its range."""
        for k, kind in _PARAM_TYPES.items():
            v = getattr(self, k)
            try:
                kind(v)
            except (TypeError, ValueError) as e:
                raise ESVMError(f"ExemplarSVMEnsemble: {k} = {v!r} is not a valid {kind.__name__}") from e
        positive = ("alpha", "r", "patch_size", "pixels_per_cell", "cells_per_block", "orientations",
                    "cache_size", "new_per_round", "lam", "C_pos", "C_neg", "bias_scale", "chunk", "max_newton")
        for k in positive:
            if not float(getattr(self, k)) > 0:
                raise ESVMError(f"ExemplarSVMEnsemble: {k} must be positive, got {getattr(self, k)!r}")
        for k in ("n_jitter", "n_background", "rounds"):
            if int(getattr(self, k)) < 0:
                raise ESVMError(f"ExemplarSVMEnsemble: {k} must be >= 0, got {getattr(self, k)!r}")
        if not 0.0 < float(self.calib_fraction) < 1.0:
            raise ESVMError(f"ExemplarSVMEnsemble: calib_fraction must lie in (0, 1), got {self.calib_fraction!r}")
        if not 0.0 <= float(self.min_overlap) < 1.0:
            raise ESVMError(f"ExemplarSVMEnsemble: min_overlap must lie in [0, 1), got {self.min_overlap!r}")

    def _torch(self):
        import torch

        dev = self.device or ("cuda" if torch.cuda.is_available() else "cpu")
        return torch, torch.device(dev)

    def _hog(self, patches):
        return hog_features(patches, self.pixels_per_cell, self.cells_per_block, self.orientations)

    # ------------------------------------------------------------------- features
    def hand_windows_for(self, joints, boxes, image_size=None) -> np.ndarray:
        """(N, 2, 4) hand windows of eq. 1 centres with side alpha * h (NaN = missing)."""
        return hand_windows(hand_centres(joints, self.r), boxes, self.alpha, image_size)

    def features(self, images, joints, boxes, training: bool = False, rows=None,
                 progress=None) -> HandFeatures:
        """HOG of every hand's scanned sub-windows (and, with ``training``, of its
        jittered positives and of background windows) for pedestrians ``rows``.

        Args:
            images: a ``PedestrianSet`` (its ``.image(i)``), a callable ``i -> image`` or
                a sequence of (H, W, 3) uint8 arrays, indexed like ``joints``.
            joints: (N, 8, 2) px (estimated or annotated; NaN = missing).
            boxes: (N, 4) pedestrian boxes [x, y, w, h] px.
            rows: indices into ``images``/``joints`` to process (default all).
        """
        joints = np.asarray(joints, dtype=np.float64)
        boxes = np.asarray(boxes, dtype=np.float64)
        if joints.ndim != 3 or joints.shape[1:] != (8, 2):
            raise ESVMError(f"joints must have shape (N, 8, 2), got {joints.shape}")
        if boxes.shape != (len(joints), 4):
            raise ESVMError(f"boxes must have shape (N, 4) = ({len(joints)}, 4), got {boxes.shape}")
        rows = np.arange(len(joints)) if rows is None else np.asarray(rows)
        self._check_params()
        offsets, D = self.offsets, self.D
        get = _image_getter(images)
        n, C, S, P, B = len(rows), len(offsets), self.patch_size, self.n_jitter + 1, self.n_background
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
                f = self._hog(np.concatenate(batch))
                feats[batch_rows] = f.reshape(len(batch_rows), per, D)
                batch.clear()
                batch_rows.clear()

        centres = hand_centres(joints[rows], self.r)
        for k, i in enumerate(rows):
            try:
                img = get(int(i))
            except Exception as e:  # name the pedestrian whose image failed
                raise ESVMError(f"pedestrian row {int(i)}: could not read its image ({e})") from e
            if not (isinstance(img, np.ndarray) and img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8):
                raise ESVMError(f"pedestrian row {int(i)}: image must be an (H, W, 3) uint8 array, got "
                                f"{type(img).__name__} {getattr(img, 'shape', '')}")
            H, W = img.shape[:2]
            win = hand_windows(centres[k:k + 1], boxes[i:i + 1], self.alpha, (W, H))[0]
            windows[k] = win
            cw = candidate_windows(win, offsets)                     # (2, C, 4)
            cand_w[k] = cw
            cand_valid[k] = box_iou(clip_windows(cw, (W, H)), win[:, None, :]) > self.min_overlap
            wins = [cw.reshape(-1, 4)]
            if training:
                rng = np.random.default_rng([self.seed, int(i), 1])
                jit = np.column_stack([rng.uniform(-self.jitter_shift, self.jitter_shift, (2 * self.n_jitter, 2)),
                                       np.exp(rng.uniform(-self.jitter_scale, self.jitter_scale, 2 * self.n_jitter))])
                jit = np.concatenate([np.zeros((2, 1, 3)) + [0, 0, 1], jit.reshape(2, self.n_jitter, 3)], axis=1)
                pw = np.stack([candidate_windows(win[h], jit[h]) for h in range(2)])
                pos_w[k] = pw
                bw = self._background_windows(rng, win, boxes[i], W, H)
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

    def _background_windows(self, rng, win, box, W, H) -> np.ndarray:
        """Square windows of about the hand-window size anywhere in the image, away from
        both hand windows (IoU < 0.1); NaN rows where none could be placed."""
        out = np.full((self.n_background, 4), np.nan)
        side0 = self.alpha * box[3]
        for b in range(self.n_background):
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

    # ------------------------------------------------------------------- training
    def fit(self, images, joints, boxes, objects, progress=None) -> "ExemplarSVMEnsemble":
        """Train on all pedestrians given (the training split): one exemplar per hand.

        Args:
            images, joints, boxes: as in :meth:`features`.
            objects: (N, 2) object ids [right, left] (indices into ``constants.OBJECTS``).
        After fitting, ``self.train_features_`` holds the HOG computed on the way, so the
        training pedestrians can be scored with :meth:`score_features` without another
        pass over their images.
        """
        t0 = time.perf_counter()
        feats = self.features(images, joints, boxes, training=True, progress=progress)
        t_feat = time.perf_counter() - t0
        self.fit_features(feats, objects)
        self.fit_seconds_["features"] = t_feat
        return self

    def fit_features(self, feats: HandFeatures, objects) -> "ExemplarSVMEnsemble":
        """Train from precomputed :class:`HandFeatures` (``training=True``) and objects (N, 2)."""
        self._check_params()
        torch, dev = self._torch()
        objects = np.asarray(objects)
        N = len(feats)
        if feats.pos is None:
            raise ESVMError("fit_features needs training features: features(..., training=True)")
        if objects.shape != (N, 2):
            raise ESVMError(f"objects must have shape (N, 2) = ({N}, 2), got {objects.shape}")
        if N < 2:
            raise ESVMError(f"need at least 2 training pedestrians, got {N}")
        if np.any((objects < 0) | (objects >= len(OBJECTS))):
            raise ESVMError(f"objects must be ids in 0..{len(OBJECTS) - 1}, got {np.unique(objects)}")
        t_start, c_start = time.perf_counter(), time.process_time()
        self.fit_seconds_ = {}
        self.train_features_ = feats
        E = 2 * N
        self.exemplar_ped_ = np.repeat(np.arange(N), 2)
        self.exemplar_hand_ = np.tile(np.arange(2), N)
        self.exemplar_object_ = objects.reshape(-1).astype(np.int64)
        self.exemplar_window_ = feats.windows.reshape(E, 4)
        reason = np.zeros(E, dtype=np.int64)
        has_window = np.isfinite(self.exemplar_window_).all(-1)
        reason[~has_window] = 1

        # split: pedestrians whose hands are mined for negatives / used for calibration
        rng = np.random.default_rng([self.seed, 7])
        perm = rng.permutation(N)
        n_cal = int(np.clip(round(self.calib_fraction * N), 1, N - 1))
        is_cal = np.zeros(N, bool)
        is_cal[perm[:n_cal]] = True
        self.calibration_peds_ = np.flatnonzero(is_cal)

        pool, pool_label, pool_owner, pool_is_hand = self.negative_pool(feats, objects, is_cal)
        self.pool_size_ = len(pool)
        if len(pool) == 0:
            raise ESVMError("the negative pool is empty: no hand or background windows could be cut "
                            "from the training images")

        Pt = torch.from_numpy(pool).to(dev)
        pos = feats.pos.reshape(E, -1, self.D)
        P = pos.shape[1]
        Kc = int(min(self.cache_size, len(pool)))
        Kn = int(max(1, min(self.new_per_round, Kc)))
        lab_t = torch.from_numpy(pool_label).to(dev)
        own_t = torch.from_numpy(pool_owner).to(dev)
        hand_t = torch.from_numpy(pool_is_hand).to(dev)

        def admissible(es):
            """(len(es), Npool) bool: negatives exemplar es may use."""
            o = torch.from_numpy(self.exemplar_object_[es]).to(dev)[:, None]
            p = torch.from_numpy(self.exemplar_ped_[es]).to(dev)[:, None]
            return (~hand_t[None]) | ((lab_t[None] != o) & (own_t[None] != p))

        n_adm = np.zeros(E, dtype=np.int64)
        for s in range(0, E, self.chunk):
            es = np.arange(s, min(s + self.chunk, E))
            n_adm[es] = admissible(es).sum(1).cpu().numpy()
        reason[(reason == 0) & (n_adm == 0)] = 2

        W = np.zeros((E, self.D), dtype=np.float32)
        bias = np.zeros(E, dtype=np.float64)
        # round 0 template: the exemplar minus the pool mean (a plain matching template)
        W0 = (pos[:, 0] - pool.mean(0)).astype(np.float32)
        cache = np.full((E, Kc), -1, dtype=np.int64)
        beta = np.zeros((E, P + Kc))
        self.mining_log_ = []
        for rnd in range(self.rounds + 1):
            t_r = time.perf_counter()
            Wr, br = (W0, np.zeros(E)) if rnd == 0 else (W, bias)
            new_cache = np.full_like(cache, -1)
            n_viol = np.zeros(E, dtype=np.int64)
            n_new = np.zeros(E, dtype=np.int64)
            ninf = torch.tensor(-np.inf, device=dev)
            for s in range(0, E, self.chunk):
                es = np.arange(s, min(s + self.chunk, E))
                sc = torch.from_numpy(Wr[es]).to(dev) @ Pt.T + torch.from_numpy(br[es]).to(dev)[:, None].float()
                sc = torch.where(admissible(es), sc, ninf)
                n_viol[es] = (sc > -1).sum(1).cpu().numpy()
                old = torch.from_numpy(cache[es]).to(dev)
                old_sc = torch.where(old >= 0, torch.gather(sc, 1, old.clamp(min=0)), ninf)
                if rnd > 0:  # keep support vectors (margin violators) of the old cache
                    old_sc = torch.where(old_sc > -1, old_sc, ninf)
                # the hardest pool windows not yet cached; after round 0 only violators
                if rnd > 0:   # padding slots (-1) point at an extra dummy column
                    ext = torch.cat([sc, torch.full_like(sc[:, :1], -np.inf)], 1)
                    slot = torch.where(old >= 0, old, torch.full_like(old, sc.shape[1]))
                    fresh = ext.scatter(1, slot, float("-inf"))[:, :-1]
                else:
                    fresh = sc
                top = torch.topk(fresh, min(Kn, fresh.shape[1]), dim=1)
                new_sc = top.values if rnd == 0 else torch.where(top.values > -1, top.values, ninf)
                both_i = torch.cat([old, top.indices], 1)
                both_s = torch.cat([old_sc, new_sc], 1)
                keep = torch.topk(both_s, Kc, dim=1)
                idx = torch.gather(both_i, 1, keep.indices)
                idx = torch.where(torch.isfinite(keep.values), idx, torch.full_like(idx, -1))
                new_cache[es] = idx.cpu().numpy()
                n_new[es] = ((keep.indices >= Kc) & torch.isfinite(keep.values)).sum(1).cpu().numpy()
            new_cache[reason > 0] = -1
            n_new[reason > 0] = 0
            # warm start: keep the coefficients of negatives that stay in the cache
            new_beta = np.zeros_like(beta)
            if rnd > 0:
                new_beta[:, :P] = beta[:, :P]
                same = (cache[:, :, None] == new_cache[:, None, :]) & (cache[:, :, None] >= 0)
                e_i, old_j, new_j = np.nonzero(same)
                new_beta[e_i, P + new_j] = beta[e_i, P + old_j]
            cache, beta = new_cache, new_beta
            W, bias, beta, obj, n_newton = self._solve(pos, pool, cache, beta, reason == 0)
            live = reason == 0
            self.mining_log_.append({
                "round": rnd, "seconds": time.perf_counter() - t_r,
                "mean_new_negatives": float(n_new[live].mean()) if live.any() else 0.0,
                "exemplars_with_new": int((n_new[live] > 0).sum()),
                "mean_violators_in_pool": float(n_viol[live].mean()) if live.any() else 0.0,
                "mean_objective": float(obj[live].mean()) if live.any() else 0.0,
                "newton_steps": int(n_newton),
            })
            if rnd > 0 and not (n_new[live] > 0).any():
                break
        self.cache_ = cache
        self.weights_ = W.astype(np.float32)
        self.bias_ = bias
        t_cal = time.perf_counter()
        self.platt_a_ = np.zeros(E)
        self.platt_b_ = np.zeros(E)
        self.muted_ = reason > 0
        reason = self._calibrate(feats, objects, is_cal, reason)
        self.mute_reason_ = np.array([MUTE_REASONS[k] for k in reason])
        self.muted_ = reason > 0
        self.fit_seconds_.update({"mining_and_svm": t_cal - t_start, "calibration": time.perf_counter() - t_cal,
                                 "train_total": time.perf_counter() - t_start,
                                 "train_cpu": time.process_time() - c_start})
        return self

    def negative_pool(self, feats: HandFeatures, objects, is_cal):
        """The windows hard negatives are mined from.

        Hand windows (the window and its centred rescalings by ``pool_scales``) of the pedestrians outside the
        calibration part, and every valid background window.  Returns (pool (M, D) float32,
        label (M,) object id or -1 for background, owner (M,) pedestrian, is_hand (M,)).
        A pool window is an admissible negative of exemplar e when it is background, or a
        hand of another pedestrian holding a different object than e's.
        """
        objects = np.asarray(objects)
        N = len(feats)
        off = self.offsets
        pool_off = np.flatnonzero((off[:, 0] == 0) & (off[:, 1] == 0) & np.isin(off[:, 2], _floats(self.pool_scales)))
        mine = np.flatnonzero(~np.asarray(is_cal, bool))
        hv = feats.cand_valid[mine][:, :, pool_off]                         # (Nm, 2, c)
        hf = feats.cand[mine][:, :, pool_off]                               # (Nm, 2, c, D)
        hand_owner = np.broadcast_to(mine[:, None, None], hv.shape)[hv]
        hand_label = np.broadcast_to(objects[mine][:, :, None], hv.shape)[hv]
        bgv = feats.bg_valid
        pool = np.concatenate([hf[hv], feats.bg[bgv]]).astype(np.float32)
        label = np.concatenate([hand_label, np.full(bgv.sum(), -1)]).astype(np.int64)
        owner = np.concatenate([hand_owner, np.broadcast_to(np.arange(N)[:, None], bgv.shape)[bgv]])
        is_hand = np.concatenate([np.ones(len(hand_label), bool), np.zeros(bgv.sum(), bool)])
        return pool, label, owner, is_hand

    def _solve(self, pos, pool, cache, beta0, live):
        """Batched squared-hinge SVMs on each exemplar's positives + cached negatives.

        Returns W (E, D), b (E,), beta (E, n), objective (E,), Newton steps taken."""
        torch, dev = self._torch()
        E, P, D = pos.shape
        Kc = cache.shape[1]
        n = P + Kc
        lam, s2 = self.lam, self.bias_scale ** 2
        W = np.zeros((E, D), dtype=np.float32)
        b = np.zeros(E)
        beta_out = np.zeros((E, n))
        obj_out = np.zeros(E)
        steps_max = 0
        f64 = torch.float64
        Pt = torch.from_numpy(pool).to(dev)
        y = torch.cat([torch.ones(P), -torch.ones(Kc)]).to(dev, f64)
        Cv = torch.cat([torch.full((P,), self.C_pos), torch.full((Kc,), self.C_neg)]).to(dev, f64)
        ts = torch.tensor([1.0, 0.5, 0.25, 0.125, 0.0], device=dev, dtype=f64)
        for s in range(0, E, self.chunk):
            es = np.arange(s, min(s + self.chunk, E))
            m = len(es)
            idx = torch.from_numpy(cache[es]).to(dev)
            present = torch.cat([torch.from_numpy(live[es]).to(dev)[:, None].expand(m, P),
                                 (idx >= 0) & torch.from_numpy(live[es]).to(dev)[:, None]], 1)
            Xp = torch.from_numpy(pos[es]).to(dev)                                   # (m, P, D)
            Xn = torch.index_select(Pt, 0, idx.clamp(min=0).reshape(-1)).view(m, Kc, D)   # (m, Kc, D)
            K = torch.empty((m, n, n), dtype=f64, device=dev)
            Kpn = torch.bmm(Xp, Xn.transpose(1, 2))
            K[:, :P, :P] = torch.bmm(Xp, Xp.transpose(1, 2))
            K[:, :P, P:] = Kpn
            K[:, P:, :P] = Kpn.transpose(1, 2)
            K[:, P:, P:] = torch.bmm(Xn, Xn.transpose(1, 2))
            K += s2
            K *= present[:, :, None] & present[:, None, :]
            with _few_threads(torch, dev):   # many small ops: thread wake-ups cost more than they save
                beta = torch.from_numpy(beta0[es]).to(dev, f64) * present
                reg = lam / (2.0 * Cv)

                def objective(bt, f):
                    viol = torch.clamp(1 - y * f, min=0) * present  # noqa: B023 - called in this iteration only
                    return 0.5 * lam * (bt * f).sum(-1) + (Cv * viol ** 2).sum(-1)

                f = (K * beta[:, None, :]).sum(2)
                J = objective(beta, f)
                act = present & (y * f < 1)
                rows = torch.arange(m, device=dev)[:, None]
                for it in range(self.max_newton):
                    # solve on the active set only: move active entries first, cut at the
                    # largest active count of the chunk (the rest of each row is padding)
                    order = torch.argsort((~act).to(torch.int8), dim=1, stable=True)
                    nA = max(int(act.sum(1).max()), 1)
                    sel = order[:, :nA]
                    a = torch.gather(act, 1, sel).to(f64)
                    Ks = K[rows[:, :, None], sel[:, :, None], sel[:, None, :]]
                    M = Ks * (a[:, :, None] * a[:, None, :])
                    M.diagonal(dim1=1, dim2=2).add_(a * reg[sel] + (1 - a))
                    L, info = torch.linalg.cholesky_ex(M)
                    if bool((info > 0).any()):
                        M.diagonal(dim1=1, dim2=2).add_(1e-8)
                        L, _ = torch.linalg.cholesky_ex(M)
                    bs = torch.cholesky_solve((y[sel] * a)[..., None], L)[..., 0]
                    bn = torch.zeros_like(beta).scatter_(1, sel, bs * a)
                    d = bn - beta
                    Kd = (K * d[:, None, :]).sum(2)
                    # backtracking: the best of a few step lengths, per exemplar (f is linear in t)
                    Js = torch.stack([objective(beta + t * d, f + t * Kd) for t in ts], 1)
                    t_best = ts[Js.argmin(1)][:, None]
                    beta = beta + t_best * d
                    f = f + t_best * Kd
                    J = Js.min(1).values
                    new_act = present & (y * f < 1)
                    steps_max = max(steps_max, it + 1)
                    if bool((new_act == act).all()):
                        break
                    act = new_act
            bf = beta.float()
            Wc = torch.bmm(bf[:, None, :P], Xp)[:, 0] + torch.bmm(bf[:, None, P:], Xn)[:, 0]
            W[es] = Wc.cpu().numpy()
            b[es] = (s2 * beta.sum(1)).cpu().numpy()
            beta_out[es] = beta.cpu().numpy()
            obj_out[es] = J.cpu().numpy()
        return W, b, beta_out, obj_out, steps_max

    def _calibrate(self, feats: HandFeatures, objects, is_cal, reason: np.ndarray) -> np.ndarray:
        """Platt sigmoid per exemplar on the best scores over held-out hand windows.

        ``reason`` (E,) are the mute reasons before calibration (0 = live); returns them
        after it, with the exemplars whose sigmoid cannot be fitted marked (a new array)."""
        reason = np.array(reason, copy=True)
        cal = np.flatnonzero(is_cal)
        raw = self.score_features(feats.subset(cal), raw=True)     # (Nc, 2, E)
        S = raw.reshape(-1, raw.shape[-1]).T                                           # (E, M)
        win_obj = objects[cal].reshape(-1)
        win_owner = np.repeat(cal, 2)
        ok = np.isfinite(S) & (win_owner[None, :] != self.exemplar_ped_[:, None])
        lab = (win_obj[None, :] == self.exemplar_object_[:, None])
        npos = (ok & lab).sum(1)
        nneg = (ok & ~lab).sum(1)
        live = reason == 0
        reason[live & (npos == 0)] = 3
        reason[(reason == 0) & (nneg == 0)] = 4
        fit = reason == 0
        a, b, conv = platt_fit(np.where(ok, S, 0.0)[fit], lab[fit], ok[fit])
        self.platt_a_[fit], self.platt_b_[fit] = a, b
        bad_fit = ~np.isfinite(a) | ~np.isfinite(b) | ~conv
        idx = np.flatnonzero(fit)
        reason[idx[bad_fit]] = 6
        reason[idx[~bad_fit & (a <= 0)]] = 5
        self.calibration_scores_ = (S, lab, ok)
        self._calibration_raw = raw
        return reason

    # ------------------------------------------------------------------- scoring
    def _check_fitted(self):
        check_is_fitted(self, "weights_", msg="the exemplar-SVM ensemble is not fitted: call fit() or load() first")

    def _select(self, exemplars):
        E = len(self.weights_)
        if exemplars is None:
            return np.arange(E)
        ex = np.asarray(exemplars, dtype=np.int64).reshape(-1)
        if ex.size and (ex.min() < 0 or ex.max() >= E):
            raise ESVMError(f"exemplar indices must lie in 0..{E - 1}, got {ex.min()}..{ex.max()}")
        return ex

    def calibrate(self, raw, exemplars=None) -> np.ndarray:
        """Map raw scores (..., E') of the selected exemplars to Platt probabilities;
        muted exemplars and NaN (no valid window) give 0."""
        self._check_fitted()
        ex = self._select(exemplars)
        raw = np.asarray(raw, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):
            p = 1.0 / (1.0 + np.exp(-(self.platt_a_[ex] * raw + self.platt_b_[ex])))
        p = np.where(np.isfinite(raw), p, 0.0)
        p[..., self.muted_[ex]] = 0.0
        return p

    def score_features(self, feats: HandFeatures, exemplars=None, raw: bool = False,
                       peds_per_chunk: int = 64) -> np.ndarray:
        """Scores of the selected exemplars on precomputed hand features.

        Returns (N, 2, E'): ``raw`` the best raw SVM score over each hand's valid
        sub-windows (NaN where a hand has none), else the calibrated probability p
        (0 for muted exemplars and missing hands).
        """
        self._check_fitted()
        torch, dev = self._torch()
        ex = self._select(exemplars)
        Wt = torch.from_numpy(self.weights_[ex]).to(dev)
        bt = torch.from_numpy(self.bias_[ex].astype(np.float32)).to(dev)
        N, _, C, D = feats.cand.shape
        out = np.empty((N, 2, len(ex)))
        for s in range(0, N, peds_per_chunk):
            F = torch.from_numpy(np.ascontiguousarray(feats.cand[s:s + peds_per_chunk])).to(dev)
            V = torch.from_numpy(feats.cand_valid[s:s + peds_per_chunk]).to(dev)
            sc = (F.reshape(-1, D) @ Wt.T + bt).reshape(F.shape[0], 2, C, len(ex))
            sc = torch.where(V[..., None], sc, torch.tensor(-np.inf, device=dev))
            out[s:s + peds_per_chunk] = sc.max(2).values.double().cpu().numpy()
        out[~np.isfinite(out)] = np.nan
        if raw:
            return out
        return self.calibrate(out, ex)

    def score_features_loop(self, feats: HandFeatures, exemplars=None) -> np.ndarray:
        """Reference implementation of :meth:`score_features` (calibrated p): a plain loop
        over exemplars, pedestrians and hands with float64 dot products."""
        self._check_fitted()
        ex = self._select(exemplars)
        N = len(feats)
        p = np.zeros((N, 2, len(ex)))
        for k, e in enumerate(ex):
            if self.muted_[e]:
                continue
            w, b = self.weights_[e].astype(np.float64), float(self.bias_[e])
            for i in range(N):
                for h in range(2):
                    v = feats.cand_valid[i, h]
                    if not v.any():
                        continue
                    best = max(float(np.dot(feats.cand[i, h, c].astype(np.float64), w)) + b
                               for c in np.flatnonzero(v))
                    p[i, h, k] = 1.0 / (1.0 + np.exp(-(self.platt_a_[e] * best + self.platt_b_[e])))
        return p

    def training_scores(self, feats: HandFeatures | None = None) -> np.ndarray:
        """p (N_train, 2, E) of every exemplar on the training pedestrians' own hands.

        Uses the features the ensemble was fitted on (``self.train_features_`` unless given)
        and reuses the raw scores already computed for the calibration pedestrians.
        """
        self._check_fitted()
        feats = getattr(self, "train_features_", None) if feats is None else feats
        if feats is None:
            raise ESVMError("no training features: pass the HandFeatures the ensemble was fitted on")
        raw = np.empty((len(feats), 2, len(self.weights_)))
        cal = getattr(self, "_calibration_raw", None)
        done = np.zeros(len(feats), bool)
        if (cal is not None and len(cal) == len(self.calibration_peds_)
                and self.calibration_peds_.max(initial=-1) < len(feats)):
            raw[self.calibration_peds_] = cal
            done[self.calibration_peds_] = True
        rest = np.flatnonzero(~done)
        if len(rest):
            raw[rest] = self.score_features(feats.subset(rest), raw=True)
        return self.calibrate(raw)

    def score(self, images, joints, boxes, exemplars=None, rows=None, progress=None) -> np.ndarray:
        """p (N, 2, E'): calibrated best score of each selected exemplar on each hand of
        each pedestrian (scanned sub-windows with IoU > min_overlap with the hand window)."""
        self._check_fitted()
        return self.score_features(self.features(images, joints, boxes, rows=rows, progress=progress), exemplars)

    def best_match(self, p, exemplars=None, exclude_ped=None):
        """The best-scoring exemplar of each hand and its transferred object label.

        Args:
            p: (N, 2, E') scores from :meth:`score` for ``exemplars`` (default all).
            exclude_ped: optional (N,) training-pedestrian index of each row (-1 for
                none) whose own exemplars are skipped (scoring training pedestrians).
        Returns:
            (exemplar (N, 2) global indices, -1 where no exemplar scored above 0;
            p_best (N, 2); object (N, 2) transferred object ids, -1 likewise).
        """
        self._check_fitted()
        ex = self._select(exemplars)
        p = np.array(p, dtype=np.float64)
        if p.ndim != 3 or p.shape[1:] != (2, len(ex)):
            raise ESVMError(f"p must have shape (N, 2, {len(ex)}), got {p.shape}")
        if exclude_ped is not None:
            own = np.asarray(exclude_ped)[:, None] == self.exemplar_ped_[ex][None, :]
            p[np.broadcast_to(own[:, None, :], p.shape)] = -1.0
        k = p.argmax(-1)
        pb = np.take_along_axis(p, k[..., None], -1)[..., 0]
        best = np.where(pb > 0, ex[k], -1)
        obj = np.where(best >= 0, self.exemplar_object_[np.maximum(best, 0)], -1)
        return best, np.maximum(pb, 0.0), obj

    # ------------------------------------------------------------------- persistence
    def save(self, path, **extra):
        """Write the fitted ensemble to an .npz (atomically): :data:`FITTED_ATTRIBUTES` under
        their names without the underscore, the ``config``, and the optional ``extra``
        arrays named in :data:`EXTRA_KEYS`."""
        from ..io import save_npz

        self._check_fitted()
        unknown = sorted(set(extra) - set(EXTRA_KEYS))
        if unknown:
            raise ESVMError(f"{path}: cannot store {unknown} with the ensemble: extra arrays must be among "
                            f"{EXTRA_KEYS}")
        fitted = {a.rstrip("_"): getattr(self, a) for a in FITTED_ATTRIBUTES if a != "mining_log_"}
        fitted["mute_reason"] = fitted["mute_reason"].astype(str)
        return save_npz(path, **fitted, config=np.array(json.dumps(self.config(), sort_keys=True)),
                        mining_log=np.array(json.dumps(self.mining_log_, sort_keys=True)), **extra)

    @classmethod
    def load(cls, path) -> "ExemplarSVMEnsemble":
        """An ensemble written by :meth:`save`: its parameters from the stored ``config`` and
        exactly :data:`FITTED_ATTRIBUTES` (the ``extra`` arrays are not attributes); a file
        that lacks one of those keys or holds a key of neither kind is refused."""
        from ..io import load_npz

        z = load_npz(path)
        keys = [a.rstrip("_") for a in FITTED_ATTRIBUTES] + ["config"]
        miss = [k for k in keys if k not in z]
        if miss:
            raise ESVMError(f"{path}: not an exemplar-SVM ensemble file (missing {miss})")
        unknown = sorted(set(z) - set(keys) - set(EXTRA_KEYS))
        if unknown:
            raise ESVMError(f"{path}: unknown keys {unknown} in an exemplar-SVM ensemble file "
                            f"(expected {keys} and optionally {list(EXTRA_KEYS)})")
        try:
            ens = cls(**json.loads(str(z["config"])))
        except TypeError as e:
            raise ESVMError(f"{path}: key 'config' does not hold the ensemble's parameters ({e})") from e
        for a in FITTED_ATTRIBUTES:
            v = z[a.rstrip("_")]
            setattr(ens, a, json.loads(str(v)) if a == "mining_log_" else v)
        if ens.weights_.ndim != 2 or ens.weights_.shape[1] != ens.D:
            raise ESVMError(f"{path}: key 'weights' has shape {ens.weights_.shape}, config implies (E, {ens.D})")
        E = len(ens.weights_)
        for a in FITTED_ATTRIBUTES[1:-2]:
            if len(getattr(ens, a)) != E:
                raise ESVMError(f"{path}: key {a.rstrip('_')!r} has {len(getattr(ens, a))} rows for {E} exemplars")
        return ens


def platt_fit(scores, labels, mask, iters: int = 50, tol: float = 1e-9):
    """Platt's sigmoid p = 1 / (1 + exp(-(a s + b))) for many score sets at once.

    Args:
        scores, labels, mask: (E, M) raw scores, bool labels, bool entries to use.
    Returns:
        a (E,), b (E,), converged (E,) bool.  Targets are Platt's prior-corrected
        ``(N+ + 1) / (N+ + 2)`` and ``1 / (N- + 2)``; Newton steps with step halving,
        iterating only on the score sets that have not converged yet.
    """
    s_all = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, bool)
    m_all = np.asarray(mask, bool).astype(np.float64)
    npos = (y * m_all).sum(1)
    nneg = ((~y) * m_all).sum(1)
    t_all = np.where(y, ((npos + 1) / (npos + 2))[:, None], (1 / (nneg + 2))[:, None])
    E = len(s_all)
    a = np.zeros(E)
    b = np.log((npos + 1) / (nneg + 1))
    conv = np.zeros(E, bool)

    def nll(idx, a_, b_):
        z = a_[:, None] * s_all[idx] + b_[:, None]
        return (m_all[idx] * (np.logaddexp(0, z) - t_all[idx] * z)).sum(1)

    todo = np.arange(E)
    L = nll(todo, a, b)
    for _ in range(iters):
        if not len(todo):
            break
        s, m, t = s_all[todo], m_all[todo], t_all[todo]
        z = a[todo, None] * s + b[todo, None]
        p = 0.5 * (1 + np.tanh(0.5 * z))
        g = m * (p - t)
        ga, gb = (g * s).sum(1), g.sum(1)
        w = m * p * (1 - p)
        haa, hab, hbb = (w * s * s).sum(1) + 1e-12, (w * s).sum(1), w.sum(1) + 1e-12
        det = np.maximum(haa * hbb - hab ** 2, 1e-18)
        da = -(hbb * ga - hab * gb) / det
        db = -(-hab * ga + haa * gb) / det
        step = np.ones(len(todo))
        La = a[todo] + da
        Lb = b[todo] + db
        Ln = nll(todo, La, Lb)
        for _ in range(30):                       # halve the step where the loss went up
            worse = ~(Ln <= L[todo] + 1e-12)
            if not worse.any():
                break
            wi = np.flatnonzero(worse)
            step[wi] /= 2
            La[wi] = a[todo[wi]] + step[wi] * da[wi]
            Lb[wi] = b[todo[wi]] + step[wi] * db[wi]
            Ln[wi] = nll(todo[wi], La[wi], Lb[wi])
        ok = Ln <= L[todo] + 1e-12
        gain = L[todo] - Ln
        a[todo[ok]], b[todo[ok]], L[todo[ok]] = La[ok], Lb[ok], Ln[ok]
        small = (np.abs(ga) + np.abs(gb) < 1e-6 * (1 + m.sum(1))) | (ok & (gain < tol * (1 + np.abs(Ln))))
        conv[todo[small]] = True
        todo = todo[~small]
    return a, b, conv
