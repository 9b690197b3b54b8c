"""GPDM particle filter for upper-body pose tracking (paper V-A, eq. 13).

State: each particle is a latent point ``l`` of one of several GPDMs (one per activity
and viewpoint group) plus the index of its model.  One filter step:

1. **propagate** every particle through its model's dynamics GP (eq. 12): sample
   ``l' ~ N(mu_X(l), (sigma_X^2(l) + s^2) I)``, with ``s`` an extra process noise of
   ``process_noise`` times the model's typical latent step;
2. **map** each particle to a 23-d pose feature with the latent-to-pose GP mean (eq. 11)
   and from it to joint image positions through the pedestrian box (the first 16
   feature entries are box-normalised coordinates, eq. 2);
3. at a measurement frame, **weight** each particle by the product over the 8 joints of
   the pose network's heatmap value at that joint (eq. 13), computed as a sum of logs;
   a per-joint floor (``floor`` times the map's peak) keeps a single empty map from
   vetoing every particle.  If every particle still scores zero, the weights are reset
   to uniform (a prediction-only step) instead of producing NaN;
4. **resample** (systematic) when the effective sample size drops below
   ``ess_fraction`` of the particle count.

Between measurements the filter only predicts.  The filter starts from the latent point,
over all models, whose mapped pose best matches the first measurement; at every later
measurement a small fraction of particles (``reseed_fraction``) is redrawn around the
best-matching latent points of all models, so that the filter can move to another model
when the pedestrian's activity or heading changes.

The box: the pose network is run on a pedestrian box, so at a measurement frame the box
is known; between measurements it is extrapolated at constant velocity from the last
two measured boxes (:class:`BoxTracker`).

One module, past 500 lines, because the filter is one concept: propagation, the measurement
weights, resampling and re-seeding share the particle state and are read as one algorithm
(eqs. 12 and 13); the GPDMs it runs on are in :mod:`.gpdm`, the model bank in :mod:`.models`.
"""
from __future__ import annotations

import functools
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter
from threadpoolctl import ThreadpoolController

from ..classify.features import pose_features
from ..constants import N_JOINTS
from ..pose.heatmaps import apply_affine, box_to_crop, compose, crop_to_heatmap, gaussian_maps
from .gpdm import GPDM

MAX_RESIDUAL = 0.5  # the carried per-joint correction never exceeds half the box size


def features_to_joints(features: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Joint image positions (..., 8, 2) px from 23-d pose features (..., 23) and boxes
    (..., 4) ``[x, y, w, h]`` (inverse of eq. 2; the angle entries are not needed)."""
    f = np.asarray(features, float)
    b = np.asarray(boxes, float)
    xy = f[..., : 2 * N_JOINTS].reshape(f.shape[:-1] + (N_JOINTS, 2))
    return b[..., None, :2] + xy * b[..., None, 2:]


class Measurement:
    """One frame's belief maps prepared once for every lookup of a filter step.

    heatmaps (8, Hh, Wh) (any float dtype; negative values count as 0); crop_affine
    (2, 3) image px -> heatmap px.  :meth:`lookup` equals
    :func:`pedphone_lib.pose.heatmaps.heatmap_lookup` (bilinear, 0 outside the grid)
    computed on a flattened float32 copy with one gather per corner.

    ``blur_px`` > 0: the maps used for weighting are convolved with a Gaussian of that
    standard deviation (image px).  This integrates out the latent-to-pose GP's observation
    noise ``n_x`` of eq. 11 (a joint at ``f(l) + n`` with ``n ~ N(0, s^2)`` has likelihood
    ``(h_j * G_s)(f(l))``): a pose of another walker that is slightly off everywhere is then
    not out-scored by one that fits seven joints exactly and misses the eighth.
    """

    def __init__(self, heatmaps, crop_affine, blur_px: float = 0.0):
        hm = np.asarray(heatmaps)
        if hm.ndim != 3 or hm.shape[0] != N_JOINTS:
            raise ValueError(f"heatmaps must be ({N_JOINTS}, Hh, Wh), got {hm.shape}")
        A = np.asarray(crop_affine, float)
        if A.shape != (2, 3) or not np.isfinite(A).all():
            raise ValueError(f"crop_affine must be a finite (2, 3) matrix, got {A.shape}")
        self.shape = hm.shape
        self.maps = np.maximum(np.nan_to_num(hm.astype(np.float32), nan=0.0), 0)
        self.peak = self.maps.reshape(N_JOINTS, -1).max(1).astype(np.float64)
        self.A = A
        self.scale = float(np.sqrt(abs(np.linalg.det(A[:, :2]))))  # heatmap px per image px
        if blur_px > 0:
            w = gaussian_filter(self.maps, sigma=(0, blur_px * self.scale, blur_px * self.scale), mode="constant")
            self.weigh_maps = w.astype(np.float32)
        else:
            self.weigh_maps = self.maps
        self.flat = self.weigh_maps.reshape(-1)
        self.weigh_peak = self.weigh_maps.reshape(N_JOINTS, -1).max(1).astype(np.float64)

    def peaks(self) -> np.ndarray:
        """Image position (8, 2) px of each raw map's arg-max cell."""
        J, Hh, Wh = self.shape
        iy, ix = np.divmod(self.maps.reshape(J, -1).argmax(1), Wh)
        return (np.stack([ix, iy], -1) - self.A[:, 2]) @ np.linalg.inv(self.A[:, :2]).T

    def lookup(self, points) -> np.ndarray:
        """Values of the weighting maps at image points (P, 8, 2) px of joint j in map j,
        (P, 8) float64 (the raw maps when ``blur_px`` is 0)."""
        J, Hh, Wh = self.shape
        q = np.asarray(points, np.float64) @ self.A[:, :2].T + self.A[:, 2]
        x, y = q[..., 0], q[..., 1]
        with np.errstate(invalid="ignore"):
            inside = (x >= 0) & (x <= Wh - 1) & (y >= 0) & (y <= Hh - 1)
        x = np.where(inside, x, 0.0)
        y = np.where(inside, y, 0.0)
        x0 = np.minimum(x.astype(np.int64), max(Wh - 2, 0))
        y0 = np.minimum(y.astype(np.int64), max(Hh - 2, 0))
        fx, fy = x - x0, y - y0
        base = np.arange(J) * (Hh * Wh) + y0 * Wh + x0
        dx = 1 if Wh > 1 else 0
        dy = Wh if Hh > 1 else 0
        f = self.flat
        v = ((f[base] * (1 - fx) + f[base + dx] * fx) * (1 - fy)
             + (f[base + dy] * (1 - fx) + f[base + dy + dx] * fx) * fy)
        return np.where(inside, v, 0.0)

    def log_likelihood(self, joints, floor: float = 1e-3) -> np.ndarray:
        """Log of eq. 13 per joint set (P,): ``sum_j log max(h_j(x_j), floor * max h_j)``;
        ``-inf`` where a value is 0 (always when ``floor`` is 0 or a map is empty)."""
        v = self.lookup(joints)
        if floor > 0:
            v = np.maximum(v, floor * self.weigh_peak)
        with np.errstate(divide="ignore"):
            return np.log(v).sum(-1)


def log_likelihood(heatmaps: np.ndarray, crop_affine: np.ndarray, joints: np.ndarray,
                   floor: float = 1e-3) -> np.ndarray:
    """Log of eq. 13 for every joint set: ``sum_j log max(h_j(x_j), floor * max h_j)``.

    heatmaps (8, Hh, Wh); crop_affine (2, 3) image px -> heatmap px; joints (P, 8, 2)
    image px.  Returns (P,); ``-inf`` where a joint's value is 0 and ``floor`` is 0.
    Negative heatmap values count as 0.
    """
    return Measurement(heatmaps, crop_affine).log_likelihood(joints, floor)


def systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices (P,) drawn by systematic resampling of normalised ``weights`` (P,)."""
    P = len(weights)
    c = np.cumsum(weights)
    c[-1] = 1.0
    u = (rng.random() + np.arange(P)) / P
    return np.minimum(np.searchsorted(c, u, side="left"), P - 1)


class BoxTracker:
    """The pedestrian box seen by the tracker: an alpha-beta filter on ``[x, y, w, h]``.

    A person box hugs the limbs, so its width (and with it every box-normalised x
    coordinate of eq. 2) jitters with each stride.  The tracker therefore normalises poses
    by a smoothed box: each measured box moves the estimate by ``alpha`` of the innovation
    and the velocity by ``beta`` of it per frame; between measurements the box is
    extrapolated at that velocity.  The GPDMs are trained on poses normalised the same way
    (:func:`smooth_boxes`).  ``alpha = 1, beta = 1`` follows the measured boxes exactly.
    A measured box further than ``reset_fraction`` of its height from the prediction
    restarts the filter.
    """

    def __init__(self, alpha: float = 0.35, beta: float = 0.05, reset_fraction: float = 0.5):
        self.alpha, self.beta, self.reset_fraction = float(alpha), float(beta), float(reset_fraction)
        self.last = None      # (frame, filtered box) at the last measurement
        self.velocity = np.zeros(4)

    def update(self, frame: int, box) -> np.ndarray:
        box = np.asarray(box, float)
        if not (np.isfinite(box).all() and box[2] > 0 and box[3] > 0):
            raise ValueError(f"frame {frame}: box {box.tolist()} must be finite with positive size")
        if self.last is None or frame <= self.last[0]:
            self.last = (frame, box.copy())
            return box.copy()
        dt = frame - self.last[0]
        pred = self.last[1] + dt * self.velocity
        r = box - pred
        if np.abs(r).max() > self.reset_fraction * box[3]:
            # the box jumped (a new detection, not jitter): restart from it
            self.last, self.velocity = (frame, box.copy()), np.zeros(4)
            return box.copy()
        est = pred + self.alpha * r
        self.velocity = self.velocity + (self.beta / dt) * r
        est[2:] = np.maximum(est[2:], 0.2 * box[2:])
        self.last = (frame, est)
        return est.copy()

    def predict(self, frame: int) -> np.ndarray:
        if self.last is None:
            raise RuntimeError("BoxTracker.predict before the first measured box")
        f0, b0 = self.last
        b = b0 + (frame - f0) * self.velocity
        b[2:] = np.maximum(b[2:], 0.2 * b0[2:])  # a shrinking box never inverts
        return b


def smooth_boxes(boxes, alpha: float = 0.35, beta: float = 0.05) -> np.ndarray:
    """The :class:`BoxTracker` estimate at every frame of a sequence of boxes (T, 4),
    measured on every frame (causal, as the tracker sees them at 30 Hz)."""
    bt = BoxTracker(alpha, beta)
    return np.stack([bt.update(t, b) for t, b in enumerate(np.asarray(boxes, float))])


def tracking_features(joints, boxes) -> np.ndarray:
    """23-d pose features (eq. 2-3) normalised by the smoothed boxes, (T, 23): the
    GPDMs' training data for one sequence (joints (T, 8, 2), boxes (T, 4) in frame order)."""
    return pose_features(joints, smooth_boxes(boxes))


@dataclass
class _ModelCache:
    model: GPDM
    step: float          # typical latent step length
    cand_latent: np.ndarray   # (N, d) training latent points
    cand_feat: np.ndarray     # (N, 23) their mapped mean pose features


class GPDMParticleFilter:
    """Particle filter over the latent spaces of several GPDMs (see the module docstring).

    Args:
        models: fitted :class:`GPDM` objects on 23-d pose features (one per group).
        n_particles: number of particles.
        process_noise: extra latent noise, in units of each model's median latent step.
        floor: per-joint likelihood floor as a fraction of the map's peak (0 = pure eq. 13).
        obs_sigma: standard deviation of the latent-to-pose observation noise, as a
            fraction of the box height, integrated out of eq. 13 by blurring the maps
            (see :class:`Measurement`; 0 = the raw maps).
        ess_fraction: resample when the effective sample size < this fraction of particles.
        reseed_fraction: fraction of particles redrawn at the best-matching latent points
            of all models at each measurement after the first.
        n_candidates: how many best-matching latent points seed (re)initialisation.
        max_candidates: at most this many training latent points per model (evenly spaced
            along its runs) are scored when looking for the best-matching ones.
        refine: per-joint correction of the estimate at measurement frames (see
            :meth:`refine`); False gives the plain particle-filter estimate.
        refine_sigma: (min, max) model-mismatch spread of the refinement prior, fractions of
            the box height; within it the spread of each joint follows the median distance
            between the map's peak and the filter's estimate over the last
            ``mismatch_window`` measurements (a persistent offset widens the prior so the
            filter follows it, an occasional gross error does not).
        refine_floor: heatmap floor of the refinement, fraction of the map's peak.
        residual_gain: how far a measurement one frame after the previous one moves the
            carried per-joint correction towards the new one (1 = replace it; smaller
            averages detection noise out); after n frames the gain is 1 - (1 - g)^n.
        residual_decay: per-frame decay of the carried per-joint correction between
            measurements.
        seed: random seed.
    """

    def __init__(self, models, n_particles: int = 200, process_noise: float = 0.5, floor: float = 1e-3,
                 obs_sigma: float = 0.04,
                 ess_fraction: float = 0.5, reseed_fraction: float = 0.1, n_candidates: int = 5,
                 max_candidates: int = 40, refine: bool = True, refine_sigma=(0.05, 0.15),
                 mismatch_window: int = 9,
                 refine_floor: float = 0.02, residual_gain: float = 0.4, residual_decay: float = 0.97,
                 seed: int = 0):
        if not models:
            raise ValueError("GPDMParticleFilter needs at least one fitted GPDM")
        self.models = list(models)
        self.P = int(n_particles)
        self.process_noise = float(process_noise)
        self.floor = float(floor)
        self.obs_sigma = float(obs_sigma)
        self.ess_fraction = float(ess_fraction)
        self.reseed_fraction = float(reseed_fraction)
        self.n_candidates = int(n_candidates)
        self.refines = bool(refine)
        lo, hi = (refine_sigma, refine_sigma) if np.isscalar(refine_sigma) else refine_sigma
        self.refine_sigma = (float(lo), float(hi))
        self.mismatch_window = int(mismatch_window)
        self.refine_floor = float(refine_floor)
        self.residual_decay = float(residual_decay)
        self.residual_gain = float(residual_gain)
        self.seed = seed
        self._cache = []
        for m in self.models:
            m._check_fitted()
            steps = np.concatenate([np.linalg.norm(np.diff(x, axis=0), axis=1) for x in m.sequences()])
            feat = m.pose_mean(m.X_)
            m._variance_grid()
            keep = np.unique(np.linspace(0, len(m.X_) - 1, min(len(m.X_), int(max_candidates))).round().astype(int))
            self._cache.append(_ModelCache(m, float(np.median(steps)) if steps.size else 1.0, m.X_[keep].copy(),
                                           feat[keep]))
        self._cand_latent = np.concatenate([c.cand_latent for c in self._cache])
        self._cand_feat = np.concatenate([c.cand_feat for c in self._cache])
        self._cand_model = np.concatenate([np.full(len(c.cand_latent), i) for i, c in enumerate(self._cache)])
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.latent = None          # (P, d)
        self.model_idx = None       # (P,)
        self.weights = None         # (P,)
        self.frame = -1
        self.boxes = BoxTracker()
        self.n_resets = 0
        self.n_resamples = 0
        self._feat = None
        self.last_weighed = None    # (joints (P, 8, 2), log-likelihoods (P,)) of the last weighing
        self.residual = np.zeros((N_JOINTS, 2))  # per-joint correction, box-normalised units
        self._since = 0                           # frames since the last measurement
        self._innov = []                          # recent peak-to-estimate distances / box height

    @property
    def initialised(self) -> bool:
        return self.latent is not None

    def _jitter(self, idx_model: np.ndarray, scale: float) -> np.ndarray:
        steps = np.array([c.step for c in self._cache])[idx_model]
        d = self._cand_latent.shape[1]
        return scale * steps[:, None] * self.rng.standard_normal((len(idx_model), d))

    def _best_candidates(self, meas: Measurement, box, k: int):
        joints = features_to_joints(self._cand_feat, box)
        ll = meas.log_likelihood(joints, self.floor)
        k = min(k, len(ll))
        order = np.argsort(-ll, kind="stable")[:k]
        return order, ll[order]

    def initialise(self, meas: Measurement, box, frame: int = 0) -> None:
        """Start at the latent point (over all models) whose mapped pose best matches the
        measurement (a :class:`Measurement`) in ``box``."""
        box = self.boxes.update(frame, box)
        best, _ = self._best_candidates(meas, box, 1)
        i = np.full(self.P, best[0])
        self.model_idx = self._cand_model[i].copy()
        self.latent = self._cand_latent[i] + self._jitter(self.model_idx, 0.25)
        self.weights = np.full(self.P, 1.0 / self.P)
        self.frame = frame
        self._feat = self._map()

    # ------------------------------------------------------------------ steps
    def _map(self) -> np.ndarray:
        feat = np.empty((self.P, self._cand_feat.shape[1]))
        for m in np.unique(self.model_idx):
            sel = self.model_idx == m
            feat[sel] = self._cache[m].model.pose_mean(self.latent[sel])
        return feat

    def _propagation_noise(self) -> np.ndarray:
        """(P, d) standard normal draws of one propagation, drawn model by model in
        ascending model order (the order :meth:`propagate` has always drawn them in)."""
        z = np.empty_like(self.latent)
        for m in np.unique(self.model_idx):
            sel = np.flatnonzero(self.model_idx == m)
            z[sel] = self.rng.standard_normal((len(sel), self.latent.shape[1]))
        return z

    def propagate(self) -> None:
        """Sample every particle's next latent point from its model's dynamics GP."""
        self.latent, self._feat = _latent_step(self._cache, self.process_noise, self.latent, self.model_idx,
                                               self._propagation_noise(), self._cand_feat.shape[1])

    def advance(self, frame: int) -> None:
        """Propagate to ``frame`` (eq. 12 once a frame) without a measurement; the carried
        per-joint correction decays on the way.  :meth:`step` at ``frame`` then has no
        frames left to propagate."""
        n_steps = max(int(frame) - self.frame, 0)
        for _ in range(n_steps):
            self.propagate()
        self._advanced(frame, n_steps)

    def _advanced(self, frame: int, n_steps: int) -> None:
        self.residual *= self.residual_decay ** n_steps
        self._since += n_steps
        self.frame = int(frame)

    def particle_joints(self, box) -> np.ndarray:
        """Joint image positions of every particle, (P, 8, 2) px, for ``box``."""
        return features_to_joints(self._feat, np.asarray(box, float))

    def weigh(self, meas: Measurement, box) -> np.ndarray:
        """Multiply the weights by eq. 13 (in log space); returns the (P,) log-likelihoods.

        The particles' joints (P, 8, 2) and their log-likelihoods stay in ``last_weighed``
        (for pictures of a filter step)."""
        joints = self.particle_joints(box)
        ll = meas.log_likelihood(joints, self.floor)
        self.last_weighed = (joints, ll)
        logw = np.log(np.maximum(self.weights, 1e-300)) + ll
        top = np.max(logw)
        if not np.isfinite(top):
            # every particle has zero likelihood: keep the prediction, reset the weights
            self.weights = np.full(self.P, 1.0 / self.P)
            self.n_resets += 1
            return ll
        w = np.exp(logw - top)
        self.weights = w / w.sum()
        return ll

    def ess(self) -> float:
        return float(1.0 / np.sum(self.weights ** 2))

    def resample_if_needed(self) -> bool:
        if self.ess() >= self.ess_fraction * self.P:
            return False
        idx = systematic_resample(self.weights, self.rng)
        self.latent = self.latent[idx]
        self.model_idx = self.model_idx[idx]
        self._feat = self._feat[idx]
        self.weights = np.full(self.P, 1.0 / self.P)
        self.n_resamples += 1
        return True

    def reseed(self, meas: Measurement, box) -> None:
        """Redraw a fraction of particles around the best-matching latent points."""
        n = int(round(self.reseed_fraction * self.P))
        if n <= 0:
            return
        cand, _ = self._best_candidates(meas, box, self.n_candidates)
        who = self.rng.choice(self.P, size=n, replace=False)
        pick = cand[self.rng.integers(0, len(cand), size=n)]
        self.model_idx[who] = self._cand_model[pick]
        self.latent[who] = self._cand_latent[pick] + self._jitter(self.model_idx[who], 0.25)
        self.weights[who] = 1.0 / self.P
        self.weights /= self.weights.sum()
        for m in np.unique(self.model_idx[who]):
            sel = who[self.model_idx[who] == m]
            self._feat[sel] = self._cache[m].model.pose_mean(self.latent[sel])

    def step(self, frame: int, box=None, heatmaps=None, crop_affine=None) -> np.ndarray:
        """Advance to ``frame``; with a measurement (``heatmaps``, ``crop_affine``, ``box``)
        update, otherwise predict only.  Returns the estimated joints (8, 2) px."""
        measured = heatmaps is not None
        if not self.initialised:
            if not measured:
                raise RuntimeError("GPDMParticleFilter: the first step needs a measurement")
            meas = Measurement(heatmaps, crop_affine, self.obs_sigma * float(np.asarray(box, float)[3]))
            self.initialise(meas, box, frame)
            return self._corrected(meas, self.boxes.predict(frame))
        self.advance(frame)
        if measured:
            box = self.boxes.update(frame, box)
            meas = Measurement(heatmaps, crop_affine, self.obs_sigma * box[3])
            if self.reseed_fraction > 0:
                self.reseed(meas, box)
            self.weigh(meas, box)
            est = self._corrected(meas, box)
            self.resample_if_needed()
            return est
        box = self.boxes.predict(self.frame)
        return self.estimate(box) + self.residual * box[2:]

    def _corrected(self, meas: Measurement, box) -> np.ndarray:
        """Estimate at a measurement frame, refined per joint when enabled; updates the
        carried residual."""
        est = self.estimate(box)
        if not self.refines:
            return est
        spread = np.sqrt(np.einsum("p,pj->j", self.weights,
                                   ((self.particle_joints(box) - est) ** 2).sum(-1)) / 2.0)
        prior = est + self.residual * box[2:]
        peak = meas.peaks()
        d = np.linalg.norm(peak - est, axis=1) / box[3]
        self._innov = (self._innov + [np.where(meas.peak > 0, d, np.nan)])[-self.mismatch_window:]
        med = _column_nanmedian(np.array(self._innov)) if len(self._innov) else np.zeros(N_JOINTS)
        sig = np.clip(np.nan_to_num(med, nan=self.refine_sigma[0]), *self.refine_sigma)
        out = self.refine(meas, prior, spread, box, sig)
        # the gain is per frame: a correction carried over n frames is trusted (1-g)^n
        gain = 1.0 - (1.0 - self.residual_gain) ** max(self._since, 1)
        self._since = 0
        self.residual += gain * ((out - est) / box[2:] - self.residual)
        np.clip(self.residual, -MAX_RESIDUAL, MAX_RESIDUAL, out=self.residual)
        return est + self.residual * box[2:]

    def refine(self, meas: Measurement, prior, spread, box, mismatch=None) -> np.ndarray:
        """Per-joint correction of the tracked joints by the measurement (an extension of
        the paper's estimator, for poses the GPDMs cannot represent exactly).

        For every joint, the mode of ``max(h_j(x), floor * max h_j) * N(x; prior_j, s_j^2)``
        over the heatmap grid, with ``s_j^2 = spread_j^2 + (m_j * box height)^2``
        (particle spread plus a model-mismatch term, ``mismatch`` (8,) box heights, default
        the smallest ``refine_sigma``), refined to sub-cell precision by a
        posterior-weighted mean over the 3x3 cells around the mode.  The floor makes the
        prior win when the map has no support near the prediction (a gross detection
        error); a joint with an empty map keeps its prior.  Returns (8, 2) px.
        """
        J, Hh, Wh = meas.shape
        A = meas.A
        scale = meas.scale
        p_hm = prior @ A[:, :2].T + A[:, 2]
        m = np.full(J, self.refine_sigma[0]) if mismatch is None else np.asarray(mismatch, float)
        sig2 = 2 * ((spread ** 2 + (m * box[3]) ** 2) * scale ** 2)
        xs = np.arange(Wh, dtype=np.float64)
        ys = np.arange(Hh, dtype=np.float64)
        lx = -((xs[None] - p_hm[:, :1]) ** 2) / sig2[:, None]      # (J, Wh)
        ly = -((ys[None] - p_hm[:, 1:]) ** 2) / sig2[:, None]      # (J, Hh)
        with np.errstate(divide="ignore"):
            lh = np.log(np.maximum(meas.maps, (self.refine_floor * np.maximum(meas.peak, 1e-12))[:, None, None]))
        post = lh + ly[:, :, None] + lx[:, None, :]
        pad = np.pad(post, ((0, 0), (1, 1), (1, 1)), constant_values=-np.inf)
        k = post.reshape(J, -1).argmax(1)
        iy, ix = np.divmod(k, Wh)
        off = np.arange(-1, 2)
        win = pad[np.arange(J)[:, None, None], iy[:, None, None] + 1 + off[None, :, None],
                  ix[:, None, None] + 1 + off[None, None, :]]                       # (J, 3, 3)
        w = np.exp(win - win.max(axis=(1, 2), keepdims=True))
        w /= w.sum(axis=(1, 2), keepdims=True)
        out = np.stack([ix + (w.sum(1) * off).sum(1), iy + (w.sum(2) * off).sum(1)], -1)
        img = (out - A[:, 2]) @ np.linalg.inv(A[:, :2]).T
        # keep the prior where the map is empty, or where the best grid cell is no better
        # than the prior's own centre with a floored map value (the prior off the grid)
        best = post.reshape(J, -1).max(1)
        keep = ~(meas.peak > 0) | ~(best > np.log(self.refine_floor * np.maximum(meas.peak, 1e-12)))
        img[keep] = prior[keep]
        return img

    def estimate(self, box=None) -> np.ndarray:
        """Weighted mean of the particles' joint positions (8, 2) px (box: the last
        measured one extrapolated to the current frame when not given).  This is the plain
        particle-filter estimate, without the per-joint refinement :meth:`step` adds."""
        box = self.boxes.predict(self.frame) if box is None else np.asarray(box, float)
        return np.einsum("p,pjk->jk", self.weights, self.particle_joints(box))

    def estimate_features(self) -> np.ndarray:
        """Weighted mean 23-d pose feature of the particles."""
        return self.weights @ self._feat


def _latent_step(caches, process_noise: float, latent, model_idx, z, n_features: int):
    """One draw of eq. 12 for particles (rows of ``latent``, their models ``model_idx``) with the
    standard normal draws ``z``: the next latent points and their 23-d pose features, each model's
    particles in one call.  Returns (latent (P, d), features (P, n_features))."""
    latent = np.array(latent, float)
    feat = np.empty((len(latent), n_features))
    for m in np.unique(model_idx):
        sel = np.flatnonzero(model_idx == m)
        c = caches[m]
        mu, var = c.model.dynamics_fast(latent[sel])
        sd = np.sqrt(var + (process_noise * c.step) ** 2)
        latent[sel] = mu + sd[:, None] * z[sel]
        feat[sel] = c.model.pose_mean(latent[sel])
    return latent, feat


def _column_nanmedian(a: np.ndarray) -> np.ndarray:
    """``np.nanmedian(a, axis=0)`` of a small (n, J) array, the same values, a tenth of the time
    (numpy takes a masked-array path for small inputs); an all-NaN column gives NaN."""
    s = np.sort(a, axis=0)                      # NaN sorts last
    n = np.count_nonzero(~np.isnan(a), axis=0)
    cols = np.arange(a.shape[1])
    out = (s[np.maximum((n - 1) // 2, 0), cols] + s[n // 2, cols]) / 2
    out[n == 0] = np.nan
    return out


def advance_together(filters, frame: int) -> None:
    """:meth:`GPDMParticleFilter.advance` for many filters at once (one per pedestrian of a
    video).  The filters one frame behind that share their models (shallow copies of one
    filter, as :class:`~pedphone_lib.apply.tracks.MultiPedestrianTracker` makes them) have
    their particles pushed through each model's dynamics and pose mean in one call per model
    instead of one per filter and model: the per-call overhead, not the arithmetic, is most
    of a 200-particle step.  Each filter draws its own noise from its own generator, in the
    order it would alone, so a filter's path does not depend on which others share the batch;
    the rest (other gaps, uninitialised filters) advance one by one."""
    ready = [f for f in filters if f.initialised and int(frame) - f.frame == 1]
    groups: dict[int, list] = {}
    for f in ready:
        groups.setdefault((id(f._cache), f.process_noise), []).append(f)
    batched = set()
    for group in groups.values():
        if len(group) < 2:
            continue
        first = group[0]
        lat, feat = _latent_step(first._cache, first.process_noise, np.concatenate([f.latent for f in group]),
                                 np.concatenate([f.model_idx for f in group]),
                                 np.concatenate([f._propagation_noise() for f in group]), first._cand_feat.shape[1])
        start = 0
        for f in group:
            stop = start + len(f.latent)
            f.latent, f._feat = lat[start:stop], feat[start:stop]
            f._advanced(frame, 1)
            batched.add(id(f))
            start = stop
    for f in filters:
        if f.initialised and id(f) not in batched:
            f.advance(frame)


def track_sequence(pf: GPDMParticleFilter, heatmaps, crop_affine, boxes, measure_every: int = 1,
                   return_boxes: bool = False):
    """Track one sequence: measurements on frames 0, n, 2n, ... (n = ``measure_every``),
    prediction only in between.

    heatmaps (T, 8, Hh, Wh); crop_affine (T, 2, 3); boxes (T, 4) (only the measured
    frames' boxes are used).  Returns joints (T, 8, 2) px (and the boxes used, (T, 4)).
    """
    T = len(heatmaps)
    if len(crop_affine) != T or len(boxes) != T:
        raise ValueError(f"track_sequence: {T} heatmaps, {len(crop_affine)} affines, {len(boxes)} boxes")
    if measure_every < 1:
        raise ValueError(f"measure_every must be >= 1, got {measure_every}")
    pf.reset()
    out = np.empty((T, N_JOINTS, 2))
    used = np.empty((T, 4))
    with blas_threads(1):
        for t in range(T):
            if t % measure_every == 0:
                out[t] = pf.step(t, boxes[t], heatmaps[t], crop_affine[t])
            else:
                out[t] = pf.step(t)
            used[t] = pf.boxes.predict(t)
    return (out, used) if return_boxes else out


@contextmanager
def blas_threads(n: int | None = 1):
    """Limit the BLAS thread pool (small per-frame matrices run faster on one thread); None
    leaves it as it is."""
    if n is None:
        yield
        return
    with _blas_controller().limit(limits=int(n), user_api="blas"):
        yield


@functools.lru_cache(maxsize=1)
def _blas_controller():
    """One ``threadpoolctl.ThreadpoolController`` for the process: building it scans the loaded
    libraries (about 0.6 ms), its ``limit`` context then costs microseconds, cheap enough per frame."""
    return ThreadpoolController()


# ---------------------------------------------------------------------------- simulation
def simulate_measurements(joints, boxes, rng: np.random.Generator, noise: float = 0.03,
                          outlier_rate: float = 0.03, outlier_scale: float = 0.25,
                          shape=(46, 46), sigma: float = 1.5, pad: float = 1.2):
    """Heatmap measurements around noisy joint detections, for tests and the CMU check.

    Each joint's detection is the true position plus Gaussian noise of ``noise`` times
    the box height; with probability ``outlier_rate`` it is displaced by
    ``outlier_scale`` box heights instead (a wrong detection).  The heatmap is a Gaussian
    of ``sigma`` heatmap px at the detection, on a grid covering the box enlarged by
    ``pad``.

    joints (T, 8, 2), boxes (T, 4) px.  Returns dict with ``heatmaps`` (T, 8, Hh, Wh)
    float16, ``crop_affine`` (T, 2, 3) image px -> heatmap px, ``detections`` (T, 8, 2).
    """
    joints = np.asarray(joints, float)
    boxes = np.asarray(boxes, float)
    h = boxes[:, 3][:, None, None]
    det = joints + noise * h * rng.standard_normal(joints.shape)
    out = rng.random(joints.shape[:2]) < outlier_rate
    ang = rng.uniform(0, 2 * np.pi, joints.shape[:2])
    jump = outlier_scale * h * np.stack([np.cos(ang), np.sin(ang)], -1)
    det = np.where(out[..., None], joints + jump, det)
    stride = 8
    hin, win = shape[0] * stride, shape[1] * stride
    aff = np.stack([compose(crop_to_heatmap(stride), box_to_crop(b, (hin, win), pad=pad)) for b in boxes])
    pts = apply_affine(aff, det)
    maps = gaussian_maps(pts, shape, sigma).astype(np.float16)
    return {"heatmaps": maps, "crop_affine": aff, "detections": det}


__all__ = ["blas_threads", "Measurement", "GPDMParticleFilter", "BoxTracker", "smooth_boxes", "tracking_features",
           "features_to_joints", "log_likelihood", "systematic_resample",
           "track_sequence", "simulate_measurements", "pose_features"]
