"""Platt calibration of every exemplar at once: a sigmoid per exemplar on its best raw
scores over the held-out hand windows, so that scores of different exemplars compare."""
from __future__ import annotations

import numpy as np

from .errors import MuteReason
from .features import HandFeatures


def calibrate_exemplars(ens, feats: HandFeatures, objects, is_cal, reason: np.ndarray) -> np.ndarray:
    """Platt sigmoid per exemplar on the best scores over held-out hand windows.

    ``reason`` (E,) are the mute reasons before calibration (0 = live); returns them
    after it, with the exemplars whose sigmoid cannot be fitted marked (a new array)."""
    reason = np.array(reason, copy=True)
    cal = np.flatnonzero(is_cal)
    raw = ens.score_features(feats.subset(cal), raw=True)     # (Nc, 2, E)
    S = raw.reshape(-1, raw.shape[-1]).T                                           # (E, M)
    win_obj = objects[cal].reshape(-1)
    win_owner = np.repeat(cal, 2)
    ok = np.isfinite(S) & (win_owner[None, :] != ens.exemplar_ped_[:, None])
    lab = (win_obj[None, :] == ens.exemplar_object_[:, None])
    npos = (ok & lab).sum(1)
    nneg = (ok & ~lab).sum(1)
    live = reason == 0
    reason[live & (npos == 0)] = MuteReason.NO_CALIBRATION_POSITIVES
    reason[(reason == 0) & (nneg == 0)] = MuteReason.NO_CALIBRATION_NEGATIVES
    fit = reason == 0
    a, b, conv = platt_fit(np.where(ok, S, 0.0)[fit], lab[fit], ok[fit])
    ens.platt_a_[fit], ens.platt_b_[fit] = a, b
    bad_fit = ~np.isfinite(a) | ~np.isfinite(b) | ~conv
    idx = np.flatnonzero(fit)
    reason[idx[bad_fit]] = MuteReason.NOT_CONVERGED
    reason[idx[~bad_fit & (a <= 0)]] = MuteReason.SLOPE_NOT_POSITIVE
    ens.calibration_scores_ = (S, lab, ok)
    ens._calibration_raw = raw
    return reason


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
