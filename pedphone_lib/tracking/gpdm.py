"""Gaussian Process Dynamical Model (paper V-A, eqs. 11-12; Wang, Fleet & Hertzmann 2005).

A GPDM explains a set of pose sequences ``y_t`` (D-dimensional, here the 23-d pose
feature) by a low-dimensional latent trajectory ``x_t`` (here 2-d) and two Gaussian
processes, with both mappings' weights marginalised out:

* observation (GPLVM) mapping, eq. 11:  ``y_t = f(x_t) + n_y``, kernel
  ``k_Y(x, x') = b1 exp(-b2/2 |x - x'|^2) + delta / b3``;
* first-order latent dynamics, eq. 12:  ``x_t = g(x_{t-1}) + n_x``, kernel
  ``k_X(x, x') = a1 exp(-a2/2 |x - x'|^2) + a3 x.x' + delta / a4`` (RBF + linear).

Learning maximises the joint log posterior over the latent points and the kernel
hyperparameters; its negative (up to constants) is::

    L = D/2 ln|K_Y| + 1/2 tr(K_Y^-1 Y Y^T)                       (GPLVM term)
      + lam * [ d/2 ln|K_X| + 1/2 tr(K_X^-1 X_out X_out^T) ]        (dynamics term)
      + 1/2 sum_s |x_s,0|^2                                         (first latent point of each sequence)
      + sum_i ln b_i + sum_i ln a_i                                 (the 1/theta hyperpriors)

``X_out`` holds every latent point that has a predecessor in its own sequence and
``K_X`` is built on those predecessors (``X_in``), so several sequences share one model
without being chained together.  ``lam = D / d`` is the *balanced* GPDM weighting
(Urtasun et al. 2006): with D = 23 pose dimensions against d = 2 latent ones, the plain
objective lets the GPLVM term dominate and the latent trajectory becomes jagged or
collapses; balancing restores smooth loops.  As in the balanced GPDM, the dynamics
hyperparameters are fixed by default (``dynamics_hyper = (a1, a2, a3, a4)``: a smooth
dynamics kernel of unit latent length scale and small process noise), which stops the
dynamics GP from shrinking its length scale to explain latent jumps; ``dynamics_hyper=None``
learns them too (with their 1/a priors).  The pose dimensions are standardised before
fitting (a fixed per-dimension scale, in place of the learned scale ``W`` of the original
model).  The latent points start from PCA and all parameters are optimised jointly with
L-BFGS in float64.

One module, past 500 lines, because the model is one concept: its kernels, the joint
objective, the fit and the mapping and dynamics predictions share the fitted hyperparameters
and latent points.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch

from ..device import default_device

JITTER_START = 1e-8
JITTER_MAX = 1e-2
LOG_BOUND = 12.0  # hyperparameters live in [e^-12, e^12] ...
MAX_INV_NOISE = 1e4  # ... except the inverse noise variances: noise std >= 1 % of a unit


class GPDMError(RuntimeError):
    """Fitting or evaluating a GPDM failed (e.g. a kernel matrix that is not positive definite)."""


# ---------------------------------------------------------------------------- kernels
def rbf_kernel(a: torch.Tensor, b: torch.Tensor, amp, inv_width) -> torch.Tensor:
    """``amp * exp(-inv_width / 2 * |a_i - b_j|^2)``, (Na, Nb)."""
    d2 = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return amp * torch.exp(-0.5 * inv_width * d2.clamp_min(0.0))


def pose_kernel(a, b, beta) -> torch.Tensor:
    """Latent -> pose kernel without the noise term (beta = (b1, b2, b3))."""
    return rbf_kernel(a, b, beta[0], beta[1])


def dynamics_kernel(a, b, alpha) -> torch.Tensor:
    """Dynamics kernel RBF + linear, without the noise term (alpha = (a1, a2, a3, a4))."""
    return rbf_kernel(a, b, alpha[0], alpha[1]) + alpha[2] * (a @ b.T)


def safe_cholesky(K: torch.Tensor, what: str, jitter: float = JITTER_START,
                  max_jitter: float = JITTER_MAX) -> tuple[torch.Tensor, float]:
    """Cholesky factor of a symmetric matrix, adding growing jitter to the diagonal.

    The jitter is relative to the mean diagonal and grows tenfold from ``jitter`` up to
    ``max_jitter``.  Returns (L, jitter used).  Raises :class:`GPDMError` naming ``what``
    when even the largest jitter does not make the matrix positive definite.
    """
    if not torch.isfinite(K).all():
        raise GPDMError(f"{what} kernel matrix holds non-finite values (NaN/inf latent points "
                        f"or hyperparameters)")
    K = 0.5 * (K + K.T)
    scale = float(K.diagonal().abs().mean().detach()) or 1.0
    eye = torch.eye(K.shape[0], dtype=K.dtype, device=K.device)
    j = 0.0
    while True:
        L, info = torch.linalg.cholesky_ex(K + (j * scale) * eye)
        if int(info) == 0:
            return L, j
        j = jitter if j == 0.0 else j * 10.0
        if j > max_jitter:
            raise GPDMError(
                f"{what} kernel matrix ({K.shape[0]}x{K.shape[0]}) is not positive definite even "
                f"with jitter {max_jitter:g} x mean diagonal: latent points coincide or the "
                f"hyperparameters degenerated; try more distinct training frames or a larger noise term")


class _GaussianNLL(torch.autograd.Function):
    """``D/2 ln|K| + 1/2 tr(K^-1 Y Y^T)`` for a zero-mean GP with kernel matrix K.

    The gradient is the closed form ``dL/dK = 1/2 (D K^-1 - K^-1 Y Y^T K^-1)``, which is
    much cheaper than differentiating through the Cholesky factorisation.
    """

    @staticmethod
    def forward(ctx, K, Y, what):
        L, jit = safe_cholesky(K, what)
        Kinv = torch.cholesky_inverse(L)
        A = Kinv @ Y
        D = Y.shape[1]
        ctx.save_for_backward(Kinv, A)
        ctx.D = D
        ctx.jitter = jit
        return D * torch.log(L.diagonal()).sum() + 0.5 * (A * Y).sum()

    @staticmethod
    def backward(ctx, g):
        Kinv, A = ctx.saved_tensors
        gK = 0.5 * (ctx.D * Kinv - A @ A.T)
        gY = A
        return g * gK, g * gY, None


def gaussian_nll(K: torch.Tensor, Y: torch.Tensor, what: str) -> torch.Tensor:
    """Negative log marginal likelihood (without the constant) of Y (N, D) under K (N, N)."""
    return _GaussianNLL.apply(K, Y, what)


def _rbf_fast(a: np.ndarray, b: np.ndarray, inv_width) -> np.ndarray:
    """``exp(-inv_width / 2 |a_i - b_j|^2)`` (unit amplitude), float32 (Na, Nb).

    From coordinate differences, one latent dimension at a time (no ``|a|^2 + |b|^2 -
    2 a.b`` cancellation, so float32 is enough), with torch's vectorised exponential
    (numpy's float32 ``exp`` is scalar code on many CPUs)."""
    a32 = np.asarray(a, np.float32)
    bt = np.ascontiguousarray(np.asarray(b, np.float32).T)
    g = a32[:, 0:1] - bt[0:1]
    g *= g
    for k in range(1, a32.shape[1]):
        d = a32[:, k:k + 1] - bt[k:k + 1]
        d *= d
        g += d
    g *= np.float32(-0.5 * float(inv_width))
    # in slices of at most torch's grain size (32768 elements), so the exponential never
    # fans out to other threads: on a loaded machine that hand-off costs more than the work
    t = torch.from_numpy(g).view(-1)
    for s in range(0, t.numel(), 32768):
        t[s:s + 32768].exp_()
    return g


def _bilinear(grid: np.ndarray, lo: np.ndarray, hi: np.ndarray, L: np.ndarray):
    """Values of a tabulated function at 2-d points: grid (n, n, ...) over the box [lo, hi],
    L (M, 2).  Returns (values (M, ...) float64 with NaN outside the box, inside (M,) bool)."""
    n = grid.shape[0]
    flat = grid.reshape(n * n, -1)
    u = (L - lo) * ((n - 1) / (hi - lo))
    inside = np.all((u >= 0) & (u <= n - 1), axis=1)
    ui = u if inside.all() else u[inside]
    i0 = np.minimum(ui.astype(np.int64), n - 2)       # u >= 0 here, so truncation = floor
    f = ui - i0
    fx, fy = f[:, :1], f[:, 1:]
    k = i0[:, 0] * n + i0[:, 1]
    v = ((flat[k] * (1 - fx) + flat[k + n] * fx) * (1 - fy)
         + (flat[k + 1] * (1 - fx) + flat[k + n + 1] * fx) * fy)
    if inside.all():
        out = v.astype(np.float64, copy=False)
    else:
        out = np.full((len(L), flat.shape[1]), np.nan)
        out[inside] = v
    return out.reshape((len(L),) + grid.shape[2:]), inside


# ---------------------------------------------------------------------------- model
@dataclass
class GPDM:
    """A GPDM with a ``latent_dim``-d latent space, fitted to one or more sequences.

    Use: ``GPDM().fit([Y_1, Y_2, ...])`` with ``Y_s`` (T_s, D); then
    :meth:`predict_pose` (latent -> pose mean and variance), :meth:`predict_dynamics`
    (latent -> next latent mean and variance), :meth:`simulate`.

    ``dynamics_hyper``: fixed (a1, a2, a3, a4) of the dynamics kernel, or None to learn
    them.  Fitted attributes (numpy float64): ``X_`` (N, d) latent points of all training frames
    (sequences concatenated), ``seq_starts_`` (S+1,) offsets of each sequence in ``X_``,
    ``beta_`` (3,) = (b1, b2, b3) of the pose kernel, ``alpha_`` (4,) = (a1, a2, a3, a4)
    of the dynamics kernel, ``mean_``/``scale_`` (D,) the standardisation,
    ``loss_history_`` (one negative log posterior per L-BFGS iteration).
    """

    latent_dim: int = 2
    balanced: bool = True
    max_iter: int = 300
    seed: int = 0
    device: str | None = None
    min_scale: float = 1e-3
    tolerance: float = 1e-9
    dynamics_hyper: tuple | None = (0.2, 0.5, 0.1, 1000.0)

    X_: np.ndarray = field(default=None, repr=False)
    seq_starts_: np.ndarray = field(default=None, repr=False)
    beta_: np.ndarray = field(default=None, repr=False)
    alpha_: np.ndarray = field(default=None, repr=False)
    mean_: np.ndarray = field(default=None, repr=False)
    scale_: np.ndarray = field(default=None, repr=False)
    Y_: np.ndarray = field(default=None, repr=False)
    loss_history_: list = field(default_factory=list, repr=False)
    jitter_: float = 0.0

    # ------------------------------------------------------------------ fitting
    def _prepare(self, sequences) -> list[np.ndarray]:
        if isinstance(sequences, np.ndarray) and sequences.ndim == 2:
            sequences = [sequences]
        seqs = [np.asarray(s, dtype=np.float64) for s in sequences]
        if not seqs:
            raise ValueError("GPDM.fit: no training sequences")
        D = seqs[0].shape[1] if seqs[0].ndim == 2 else -1
        for i, s in enumerate(seqs):
            if s.ndim != 2 or s.shape[1] != D:
                raise ValueError(f"GPDM.fit: sequence {i} has shape {s.shape}, expected (T, {D})")
            if s.shape[0] < 2:
                raise ValueError(f"GPDM.fit: sequence {i} has {s.shape[0]} frame(s); dynamics need at least 2")
            if not np.isfinite(s).all():
                r = int(np.flatnonzero(~np.isfinite(s).all(1))[0])
                raise ValueError(f"GPDM.fit: sequence {i} frame {r} holds NaN/inf")
        return seqs

    def fit(self, sequences: Sequence[np.ndarray]) -> "GPDM":
        """Learn latent trajectories and hyperparameters from ``sequences`` [(T_s, D)]."""
        seqs = self._prepare(sequences)
        dev = default_device(self.device)
        Y = np.concatenate(seqs, axis=0)
        self.mean_ = Y.mean(0)
        std = Y.std(0)
        self.scale_ = np.maximum(std, max(self.min_scale, 0.05 * float(np.median(std)) if std.size else 0.0))
        Ys = (Y - self.mean_) / self.scale_
        N, D = Ys.shape
        d = int(self.latent_dim)
        starts = np.cumsum([0] + [len(s) for s in seqs])
        self.seq_starts_ = starts
        is_first = np.zeros(N, bool)
        is_first[starts[:-1]] = True
        idx_out = np.flatnonzero(~is_first)
        idx_in = idx_out - 1

        # PCA initialisation, scaled so the leading latent coordinate has unit variance
        U, S, Vt = np.linalg.svd(Ys - Ys.mean(0), full_matrices=False)
        X0 = U[:, :d] * S[:d]
        if X0.shape[1] < d:
            X0 = np.pad(X0, ((0, 0), (0, d - X0.shape[1])))
        sd = X0[:, 0].std()
        X0 = X0 / (sd if sd > 1e-12 else 1.0)
        rng = np.random.default_rng(self.seed)
        X0 = X0 + 1e-3 * rng.standard_normal(X0.shape)  # break exact ties (repeated frames)

        t = lambda a: torch.as_tensor(a, dtype=torch.float64, device=dev)
        Yt = t(Ys)
        X = t(X0).requires_grad_(True)
        # log hyperparameters: beta (amp, inv width, inv noise), alpha (amp, inv width, linear, inv noise)
        log_beta = t(np.log([1.0, 1.0, 100.0])).requires_grad_(True)
        fixed_alpha = self.dynamics_hyper is not None
        a0 = self.dynamics_hyper if fixed_alpha else (1.0, 1.0, 0.1, 100.0)
        if len(a0) != 4 or min(a0) <= 0:
            raise ValueError(f"dynamics_hyper must be 4 positive numbers (a1, a2, a3, a4), got {a0}")
        log_alpha = t(np.log(a0)).requires_grad_(not fixed_alpha)
        lam = D / d if self.balanced else 1.0
        i_in = torch.as_tensor(idx_in, device=dev)
        i_out = torch.as_tensor(idx_out, device=dev)
        i_first = torch.as_tensor(starts[:-1], device=dev)
        eyeN = torch.eye(N, dtype=torch.float64, device=dev)
        eyeM = torch.eye(len(idx_out), dtype=torch.float64, device=dev)

        hi_b = t([LOG_BOUND, LOG_BOUND, math.log(MAX_INV_NOISE)])
        hi_a = t([LOG_BOUND, LOG_BOUND, LOG_BOUND, math.log(MAX_INV_NOISE)])

        def objective():
            beta = torch.exp(torch.minimum(log_beta.clamp_min(-LOG_BOUND), hi_b))
            alpha = torch.exp(torch.minimum(log_alpha.clamp_min(-LOG_BOUND), hi_a))
            KY = pose_kernel(X, X, beta) + eyeN / beta[2]
            lossY = gaussian_nll(KY, Yt, "latent-to-pose (K_Y)")
            Xin, Xout = X[i_in], X[i_out]
            KX = dynamics_kernel(Xin, Xin, alpha) + eyeM / alpha[3]
            lossX = gaussian_nll(KX, Xout, "dynamics (K_X)")
            prior = 0.5 * (X[i_first] ** 2).sum() + log_beta.sum() + (0 if fixed_alpha else log_alpha.sum())
            return lossY + lam * lossX + prior

        params = [X, log_beta] + ([] if fixed_alpha else [log_alpha])
        opt = torch.optim.LBFGS(params, lr=1.0, max_iter=int(self.max_iter),
                                history_size=20, line_search_fn="strong_wolfe",
                                tolerance_grad=1e-7, tolerance_change=self.tolerance)
        history: list[float] = []

        def closure():
            opt.zero_grad()
            loss = objective()
            if not torch.isfinite(loss):
                raise GPDMError("GPDM negative log posterior became non-finite during L-BFGS")
            loss.backward()
            history.append(float(loss.detach()))
            return loss

        torch.manual_seed(self.seed)
        threads = torch.get_num_threads()
        if dev.type == "cpu":
            torch.set_num_threads(1)  # small dense algebra: one thread beats a contended pool
        try:
            opt.step(closure)
            with torch.no_grad():
                final = float(objective())
        finally:
            torch.set_num_threads(threads)
        self.loss_history_ = history + [final]
        self.X_ = X.detach().cpu().numpy().copy()
        self.beta_ = np.exp(np.clip(log_beta.detach().cpu().numpy(), -LOG_BOUND, hi_b.cpu().numpy()))
        self.alpha_ = np.exp(np.clip(log_alpha.detach().cpu().numpy(), -LOG_BOUND, hi_a.cpu().numpy()))
        self.Y_ = Ys
        spread = self.X_.std(0)
        if not np.all(spread > 1e-6):
            raise GPDMError(f"GPDM latent space collapsed (latent std {spread.tolist()}); "
                            f"the training frames may be constant")
        self._precompute()
        return self

    # ------------------------------------------------------------------ prediction
    def _check_fitted(self):
        if self.X_ is None:
            raise GPDMError("GPDM is not fitted: call fit() or load() first")

    def _precompute(self) -> None:
        """Cache K^-1 and K^-1 Y for both GPs (numpy float64) for fast prediction."""
        X = torch.as_tensor(self.X_, dtype=torch.float64)
        beta = torch.as_tensor(self.beta_, dtype=torch.float64)
        alpha = torch.as_tensor(self.alpha_, dtype=torch.float64)
        N = len(X)
        KY = pose_kernel(X, X, beta) + torch.eye(N, dtype=torch.float64) / beta[2]
        LY, jy = safe_cholesky(KY, "latent-to-pose (K_Y)")
        eye = torch.eye(N, dtype=torch.float64)
        self._KYinv = torch.cholesky_solve(eye, LY).numpy()
        self._alphaY = torch.cholesky_solve(torch.as_tensor(self.Y_), LY).numpy()
        is_first = np.zeros(N, bool)
        is_first[self.seq_starts_[:-1]] = True
        idx_out = np.flatnonzero(~is_first)
        self.X_in_ = self.X_[idx_out - 1]
        self.X_out_ = self.X_[idx_out]
        Xin = torch.as_tensor(self.X_in_)
        M = len(Xin)
        KX = dynamics_kernel(Xin, Xin, alpha) + torch.eye(M, dtype=torch.float64) / alpha[3]
        LX, jx = safe_cholesky(KX, "dynamics (K_X)")
        self.jitter_ = max(jy, jx)
        self._KXinv = torch.cholesky_solve(torch.eye(M, dtype=torch.float64), LX).numpy()
        self._alphaX = torch.cholesky_solve(torch.as_tensor(self.X_out_), LX).numpy()
        self._vgrid = None
        self._mgrid = None
        # weights for the filter's fast paths: amplitudes folded in, and the linear
        # dynamics kernel's contribution collapsed to a d x d matrix: a3 X_in^T K_X^-1 X_out
        self._fast = {"X": self.X_,
                      "alphaY_b1": self.beta_[0] * self._alphaY, "b2": self.beta_[1],
                      "Xin": self.X_in_,
                      "alphaX_a1": self.alpha_[0] * self._alphaX, "a2": self.alpha_[1],
                      "lin": self.alpha_[2] * self.X_in_.T @ self._alphaX}

    @staticmethod
    def _rbf_np(a, b, amp, inv_width, bb=None):
        bb = (b * b).sum(1) if bb is None else bb
        d2 = (a * a).sum(1)[:, None] + bb[None, :] - 2 * a @ b.T
        return amp * np.exp(-0.5 * inv_width * np.maximum(d2, 0))

    def pose_mean(self, L) -> np.ndarray:
        """Latent -> pose GP mean only (M, D), original units: the fast path of the filter.

        With 2-d latents the mean is read bilinearly from a table over the latent region of
        the data (:meth:`_mean_grid`, spacing a small fraction of the kernel width; errors
        well below 1e-3 of the data's spread); elsewhere, and for other latent sizes, it is
        computed with a float32 kernel (:meth:`pose_mean_exact`)."""
        L = np.atleast_2d(np.asarray(L, np.float64))
        if L.shape[1] != 2:
            return self.pose_mean_exact(L)
        lo, hi, P, _ = self._mean_grid()
        out, inside = _bilinear(P, lo, hi, L)
        if not inside.all():
            out[~inside] = self.pose_mean_exact(L[~inside])
        return out

    def pose_mean_exact(self, L) -> np.ndarray:
        """Latent -> pose GP mean (M, D) from the kernel (exponential in float32)."""
        f = self._fast
        L = np.atleast_2d(np.asarray(L, np.float64))
        k = _rbf_fast(L, f["X"], f["b2"])
        return (k.astype(np.float64) @ f["alphaY_b1"]) * self.scale_ + self.mean_

    def _grid_box(self):
        """The latent box tabulated for the filter: the training points' bounding box
        enlarged by half its size on every side."""
        lo, hi = self.X_.min(0), self.X_.max(0)
        pad = 0.5 * (hi - lo) + 1e-6
        return lo - pad, hi + pad

    def _grid_points(self, n: int):
        """(lo, hi, G): the n x n nodes G (n*n, 2) over :meth:`_grid_box`, x index first,
        in the layout :func:`_bilinear` reads."""
        lo, hi = self._grid_box()
        gx, gy = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
        return lo, hi, np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)

    def _mean_grid(self, n: int = 256):
        """Pose mean (n, n, D) and the kernel part of the dynamics mean (n, n, d) on an
        n x n grid over :meth:`_grid_box` (2-d latents), computed once per model."""
        if getattr(self, "_mgrid", None) is None:
            lo, hi, G = self._grid_points(n)
            f = self._fast
            P = np.concatenate([self.pose_mean_exact(G[i:i + 2048]) for i in range(0, len(G), 2048)])
            D = np.concatenate([_rbf_fast(G[i:i + 2048], f["Xin"], f["a2"]).astype(np.float64) @ f["alphaX_a1"]
                                for i in range(0, len(G), 2048)])
            # float32 tables (6 MB a model at n = 256); interpolation error ~1e-3 of the data spread
            self._mgrid = (lo, hi, P.reshape(n, n, -1).astype(np.float32), D.reshape(n, n, -1).astype(np.float32))
        return self._mgrid

    def predict_pose(self, L, include_noise: bool = False, standardised: bool = False):
        """Latent -> pose GP (eq. 11).

        Args:
            L: (M, d) latent points.
        Returns:
            mean (M, D) pose features (original units unless ``standardised``), and
            var (M, D) predictive variance per dimension (the GP variance times each
            dimension's scale squared; plus the noise 1/b3 if ``include_noise``).
        """
        self._check_fitted()
        L = np.atleast_2d(np.asarray(L, np.float64))
        b = self.beta_
        k = self._rbf_np(L, self.X_, b[0], b[1])
        mean = k @ self._alphaY
        v = b[0] - np.einsum("ij,jk,ik->i", k, self._KYinv, k, optimize=True)
        v = np.maximum(v, 1e-12) + (1.0 / b[2] if include_noise else 0.0)
        if standardised:
            return mean, np.repeat(v[:, None], mean.shape[1], 1)
        return mean * self.scale_ + self.mean_, v[:, None] * self.scale_ ** 2

    def pose_variance(self, L) -> np.ndarray:
        """Standardised latent->pose predictive variance (M,) (one number per point; the
        same for every standardised dimension), the background of the paper's Fig. 6."""
        return self.predict_pose(L, standardised=True)[1][:, 0]

    def predict_dynamics(self, L, include_noise: bool = True):
        """Latent dynamics GP (eq. 12): mean (M, d) of the next latent point and variance
        (M,) (isotropic; including the process noise 1/a4 if ``include_noise``)."""
        self._check_fitted()
        L = np.atleast_2d(np.asarray(L, np.float64))
        a = self.alpha_
        k = self._rbf_np(L, self.X_in_, a[0], a[1]) + a[2] * (L @ self.X_in_.T)
        mean = k @ self._alphaX
        kss = a[0] + a[2] * (L * L).sum(1)
        v = kss - np.einsum("ij,jk,ik->i", k, self._KXinv, k, optimize=True)
        v = np.maximum(v, 1e-12) + (1.0 / a[3] if include_noise else 0.0)
        return mean, v

    def _variance_grid(self, n: int = 48):
        """Dynamics predictive variance (without noise) tabulated on an n x n grid over the
        training latent points' bounding box enlarged by half its size (2-d latents)."""
        if getattr(self, "_vgrid", None) is None:
            lo, hi, G = self._grid_points(n)
            v = np.concatenate([self.predict_dynamics(G[i:i + 512], include_noise=False)[1]
                                for i in range(0, len(G), 512)])
            self._vgrid = (lo, hi, v.reshape(n, n))
        return self._vgrid

    def dynamics_fast(self, L):
        """Like :meth:`predict_dynamics` (noise included) for the particle filter: the
        kernel part of the mean and the variance are read bilinearly from tables over
        :meth:`_grid_box` (2-d latents only; the linear kernel's part of the mean is exact).
        Outside the box the mean is computed from the kernel and the variance is the
        kernel's prior variance (an upper bound).  Cost O(M) per call instead of O(M N^2)."""
        L = np.atleast_2d(np.asarray(L, np.float64))
        if L.shape[1] != 2:
            return self.predict_dynamics(L)
        a = self.alpha_
        f = self._fast
        glo, ghi, _, Dg = self._mean_grid()
        kern, kin = _bilinear(Dg, glo, ghi, L)
        if not kin.all():
            kern[~kin] = _rbf_fast(L[~kin], f["Xin"], f["a2"]).astype(np.float64) @ f["alphaX_a1"]
        mean = kern + L @ f["lin"]
        lo, hi, V = self._variance_grid()
        var, inside = _bilinear(V, lo, hi, L)
        if (~inside).any():
            # far from the data: the prior variance of the kernel (an upper bound)
            var[~inside] = a[0] + a[2] * (L[~inside] ** 2).sum(1)
        return mean, var + 1.0 / a[3]

    def simulate(self, x0, steps: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """Roll the dynamics forward from ``x0`` (d,): (steps + 1, d) latent points.
        Mean prediction when ``rng`` is None, else sampled with the predictive variance."""
        out = [np.asarray(x0, np.float64).reshape(-1)]
        for _ in range(int(steps)):
            m, v = self.predict_dynamics(out[-1][None])
            x = m[0]
            if rng is not None:
                x = x + np.sqrt(v[0]) * rng.standard_normal(x.shape)
            out.append(x)
        return np.stack(out)

    def sequences(self) -> list[np.ndarray]:
        """The learned latent trajectory of each training sequence, [(T_s, d)]."""
        self._check_fitted()
        s = self.seq_starts_
        return [self.X_[s[i]:s[i + 1]] for i in range(len(s) - 1)]

    def kernel_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(K_Y, K_X) at the fitted latent points, noise included (for inspection and tests)."""
        self._check_fitted()
        b, a = self.beta_, self.alpha_
        KY = self._rbf_np(self.X_, self.X_, b[0], b[1]) + np.eye(len(self.X_)) / b[2]
        Xi = self.X_in_
        KX = self._rbf_np(Xi, Xi, a[0], a[1]) + a[2] * Xi @ Xi.T + np.eye(len(Xi)) / a[3]
        return KY, KX

    # ------------------------------------------------------------------ persistence
    def state(self) -> dict:
        self._check_fitted()
        return {"X": self.X_, "seq_starts": self.seq_starts_, "beta": self.beta_, "alpha": self.alpha_,
                "mean": self.mean_, "scale": self.scale_, "Y": self.Y_,
                "config": np.array([self.latent_dim, int(self.balanced), self.max_iter, self.seed]),
                "loss_history": np.asarray(self.loss_history_)}

    @classmethod
    def from_state(cls, st: dict) -> "GPDM":
        cfg = np.asarray(st["config"]).astype(int)
        m = cls(latent_dim=int(cfg[0]), balanced=bool(cfg[1]), max_iter=int(cfg[2]), seed=int(cfg[3]))
        m.X_, m.seq_starts_ = np.asarray(st["X"], float), np.asarray(st["seq_starts"], int)
        m.beta_, m.alpha_ = np.asarray(st["beta"], float), np.asarray(st["alpha"], float)
        m.mean_, m.scale_, m.Y_ = (np.asarray(st[k], float) for k in ("mean", "scale", "Y"))
        m.loss_history_ = list(np.asarray(st.get("loss_history", [])))
        m._precompute()
        return m

    def _invalidate(self):
        self._vgrid = None


__all__ = ["GPDM", "GPDMError", "rbf_kernel", "pose_kernel", "dynamics_kernel", "safe_cholesky"]
