"""The exemplar-SVM ensemble as a scikit-learn estimator: its parameters, ``fit`` over the
helpers of this package, scoring and the .npz file it is stored in."""
from __future__ import annotations

import json
import time

import numpy as np
import torch
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from ... import profiles
from ...constants import ESVM_MIN_OVERLAP, HAND_RATIO_R, OBJECTS, WINDOW_ALPHA
from ...device import default_device
from ...io import load_npz, save_npz
from ..hog import HOG_DEFAULTS, hog_dim, hog_features
from ..window import hand_centres, hand_windows
from .calibration import calibrate_exemplars
from .errors import ESVMError, MUTE_REASONS, MuteReason
from .features import HandFeatures, hand_features
from .mining import mine_templates, negative_pool
from .windows import _scan_offsets

# The profiles' training settings (profiles.py), the ensemble's constructor arguments.
SETTINGS = profiles.by_profile("esvm")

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
        mute_reason_ (E,) str (a :class:`MuteReason`'s text); calibration_peds_: the pedestrians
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
        return _scan_offsets(tuple(float(s) for s in self.scales), float(self.shift), float(self.min_overlap), False)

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
        return torch, default_device(self.device)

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
        return hand_features(self, images, joints, boxes, training=training, rows=rows, progress=progress)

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
        reason[~has_window] = MuteReason.NO_WINDOW

        # split: pedestrians whose hands are mined for negatives / used for calibration
        rng = np.random.default_rng([self.seed, 7])
        perm = rng.permutation(N)
        n_cal = int(np.clip(round(self.calib_fraction * N), 1, N - 1))
        is_cal = np.zeros(N, bool)
        is_cal[perm[:n_cal]] = True
        self.calibration_peds_ = np.flatnonzero(is_cal)

        W, bias, cache, self.mining_log_, self.pool_size_ = mine_templates(self, feats, objects, is_cal, reason)
        self.cache_ = cache
        self.weights_ = W
        self.bias_ = bias
        t_cal = time.perf_counter()
        self.platt_a_ = np.zeros(E)
        self.platt_b_ = np.zeros(E)
        self.muted_ = reason > 0
        reason = calibrate_exemplars(self, feats, objects, is_cal, reason)
        self.mute_reason_ = np.array([MUTE_REASONS[k] for k in reason])
        self.muted_ = reason > 0
        self.fit_seconds_.update({"mining_and_svm": t_cal - t_start, "calibration": time.perf_counter() - t_cal,
                                 "train_total": time.perf_counter() - t_start,
                                 "train_cpu": time.process_time() - c_start})
        return self

    def negative_pool(self, feats: HandFeatures, objects, is_cal):
        """The windows hard negatives are mined from (see :func:`.mining.negative_pool`)."""
        return negative_pool(self, feats, objects, is_cal)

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
