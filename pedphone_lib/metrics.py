"""Evaluation metrics: classification (VI) here; pose PCK (IV-A) below."""
from __future__ import annotations

import numpy as np
from scipy.stats import binom, norm
from sklearn.metrics import roc_auc_score

from .constants import ACTIVITIES, N_CLASSES


def confusion_matrix(y_true, y_pred, n_classes: int = N_CLASSES) -> np.ndarray:
    """Counts (n_classes, n_classes): row = true class, column = predicted class."""
    y_true, y_pred = np.asarray(y_true, int), np.asarray(y_pred, int)
    if y_true.shape != y_pred.shape:
        raise ValueError(f"y_true {y_true.shape} and y_pred {y_pred.shape} differ in shape")
    cm = np.zeros((n_classes, n_classes), dtype=np.int64)
    np.add.at(cm, (y_true, y_pred), 1)
    return cm


def per_class_accuracy(y_true, y_pred, n_classes: int = N_CLASSES) -> np.ndarray:
    """Fraction of each true class predicted correctly (the paper's per-class accuracy,
    i.e. recall), (n_classes,); NaN for a class with no samples."""
    cm = confusion_matrix(y_true, y_pred, n_classes)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.diag(cm) / cm.sum(axis=1)


def overall_accuracy(y_true, y_pred) -> float:
    y_true, y_pred = np.asarray(y_true), np.asarray(y_pred)
    return float(np.mean(y_true == y_pred)) if y_true.size else float("nan")


def wilson_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (e.g. an accuracy over ``n`` test
    pedestrians): (low, high) in [0, 1]; (nan, nan) for ``n = 0``.  Unlike the normal
    approximation it stays inside [0, 1] and behaves near 0 and 1."""
    k, n = int(k), int(n)
    if not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n, got k = {k}, n = {n}")
    if not 0 < level < 1:
        raise ValueError(f"wilson_interval: level must lie in (0, 1), got {level}")
    if n == 0:
        return float("nan"), float("nan")
    z = float(norm.ppf(0.5 + level / 2))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def mcnemar_exact(y_true, pred_a, pred_b) -> dict:
    """Exact McNemar test of two classifiers on the same test pedestrians.

    Only the pedestrians on which they disagree in correctness count: ``a_only`` (a right,
    b wrong) and ``b_only``.  Under "equally accurate" each of these is a fair coin, so the
    two-sided p-value is ``min(1, 2 P[Binomial(a_only + b_only, 1/2) <= min(a_only, b_only)])``
    (1 when they never disagree).  Returns ``a_only``, ``b_only``, ``p_value`` and the
    accuracy difference ``diff`` = acc(a) - acc(b).
    """
    y_true, pred_a, pred_b = (np.asarray(v) for v in (y_true, pred_a, pred_b))
    if not (y_true.shape == pred_a.shape == pred_b.shape) or y_true.ndim != 1:
        raise ValueError(f"mcnemar_exact: y_true {y_true.shape}, pred_a {pred_a.shape} and pred_b {pred_b.shape} "
                         "must be equal 1-d shapes")
    ra, rb = pred_a == y_true, pred_b == y_true
    a_only, b_only = int((ra & ~rb).sum()), int((rb & ~ra).sum())
    m = a_only + b_only
    p = 1.0 if m == 0 else float(min(1.0, 2.0 * binom.cdf(min(a_only, b_only), m, 0.5)))
    diff = float(ra.mean() - rb.mean()) if len(y_true) else float("nan")
    return {"a_only": a_only, "b_only": b_only, "p_value": p, "diff": diff}


def paired_comparison(y_true, pred_a, pred_b, level: float = 0.95) -> dict:
    """Two classifiers on the same test pedestrians: each accuracy with its Wilson interval
    (:func:`wilson_interval`) and the exact McNemar test between them (:func:`mcnemar_exact`).

    Returns ``acc_a``, ``ci_a`` (low, high), ``acc_b``, ``ci_b``, and ``a_only``, ``b_only``,
    ``p_value``, ``diff`` as :func:`mcnemar_exact`.
    """
    out = mcnemar_exact(y_true, pred_a, pred_b)
    y_true = np.asarray(y_true)
    for name, pred in (("a", pred_a), ("b", pred_b)):
        right = np.asarray(pred) == y_true
        out[f"acc_{name}"] = overall_accuracy(y_true, pred)
        out[f"ci_{name}"] = wilson_interval(int(right.sum()), len(y_true), level)
    return out


def balanced_accuracy(y_true, y_pred, n_classes: int = N_CLASSES) -> float:
    """Mean of the per-class accuracies (recalls) over the classes present in ``y_true``."""
    pc = per_class_accuracy(y_true, y_pred, n_classes)
    return float(np.nanmean(pc)) if np.isfinite(pc).any() else float("nan")


def accuracy_summary(y_true, y_pred) -> dict:
    """Per-class accuracy (recall), overall accuracy, balanced accuracy and confusion matrix."""
    y_true, y_pred = np.asarray(y_true, int), np.asarray(y_pred, int)
    pc = per_class_accuracy(y_true, y_pred, N_CLASSES)
    return {"n": int(len(y_true)),
            "per_class_accuracy": {a: (None if np.isnan(v) else float(v)) for a, v in zip(ACTIVITIES, pc)},
            "overall_accuracy": overall_accuracy(y_true, y_pred),
            "balanced_accuracy": balanced_accuracy(y_true, y_pred, N_CLASSES),
            "confusion": confusion_matrix(y_true, y_pred, N_CLASSES).tolist()}


def cue_auc(terms: dict[str, np.ndarray], y) -> dict[str, list[float]]:
    """How well each evidence term separates its own class from the rest: for every term
    (gaze, hand, prior) and class c, the ROC AUC of column c against ``y == c``
    (0.5 = no information, 1 = perfect); NaN where a class is absent or all present."""
    y = np.asarray(y, int)
    out = {}
    for term, v in terms.items():
        row = []
        for c in range(N_CLASSES):
            pos = y == c
            row.append(float(roc_auc_score(pos, v[:, c])) if 0 < pos.sum() < len(y) else float("nan"))
        out[term] = row
    return out


def bootstrap_balanced_difference(y_true, pred_a, pred_b, n_boot: int = 2000, level: float = 0.95,
                                  seed: int = 0, n_classes: int = N_CLASSES) -> dict:
    """Paired, class-stratified bootstrap of balanced accuracy(a) - balanced accuracy(b).

    Every resample draws, within each true class, as many pedestrians as it has (with
    replacement), the same rows for both classifiers, so the interval reflects which
    pedestrians happened to be in the test set, not a difference in class mix.

    Returns ``diff`` (on the data itself), ``ci`` (low, high) percentile interval at
    ``level``, and ``share_not_better``: the fraction of resamples with diff <= 0 (a
    one-sided bootstrap p-value for "a is better").
    """
    y_true, pred_a, pred_b = (np.asarray(v, int) for v in (y_true, pred_a, pred_b))
    if not (y_true.shape == pred_a.shape == pred_b.shape) or y_true.ndim != 1 or not len(y_true):
        raise ValueError(f"bootstrap_balanced_difference: y_true {y_true.shape}, pred_a {pred_a.shape} and "
                         f"pred_b {pred_b.shape} must be equal non-empty 1-d shapes")
    if int(n_boot) < 1 or not 0 < level < 1:
        raise ValueError(f"bootstrap_balanced_difference: need n_boot >= 1 and 0 < level < 1, "
                         f"got {n_boot}, {level}")
    rng = np.random.default_rng(seed)
    ra, rb = (pred_a == y_true).astype(float), (pred_b == y_true).astype(float)
    diffs = []
    for c in range(n_classes):
        rows = np.flatnonzero(y_true == c)
        if not len(rows):
            continue
        pick = rows[rng.integers(0, len(rows), size=(int(n_boot), len(rows)))]
        diffs.append(ra[pick].mean(1) - rb[pick].mean(1))
    boot = np.mean(diffs, axis=0)
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return {"diff": balanced_accuracy(y_true, pred_a, n_classes) - balanced_accuracy(y_true, pred_b, n_classes),
            "ci": (float(lo), float(hi)), "share_not_better": float(np.mean(boot <= 0))}


# ------------------------------------------------------------------------- pose (IV-A)
PCK_THRESHOLDS = tuple(np.round(np.arange(0.05, 0.5001, 0.025), 3))


def pck_sizes(boxes, norm: str = "box") -> np.ndarray:
    """The per-person length PCK thresholds are a fraction of, (N,).

    ``norm="box"`` (the default, as in Yang & Ramanan's PCK that the paper cites):
    ``max(w, h)`` of the person box ``[x, y, w, h]``; ``"height"``: the box height ``h``;
    ``"width"``: the box width ``w``.
    """
    b = np.asarray(boxes, float)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"boxes must be (N, 4) [x, y, w, h], got {b.shape}")
    if norm == "box":
        s = np.maximum(b[:, 2], b[:, 3])
    elif norm == "height":
        s = b[:, 3].copy()
    elif norm == "width":
        s = b[:, 2].copy()
    else:
        raise ValueError(f"unknown PCK normalisation {norm!r}: expected 'box', 'height' or 'width'")
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        bad = int(np.flatnonzero(~(np.isfinite(s) & (s > 0)))[0])
        raise ValueError(f"box {bad} {b[bad].tolist()} has no positive size for PCK")
    return s


def _pck_inputs(pred, true, vis, boxes, norm):
    pred, true = np.asarray(pred, float), np.asarray(true, float)
    if pred.shape != true.shape or pred.ndim != 3 or pred.shape[-1] != 2:
        raise ValueError(f"pred {pred.shape} and true {true.shape} must both be (N, J, 2)")
    vis = np.asarray(vis)
    if vis.shape != pred.shape[:2]:
        raise ValueError(f"vis must be (N, J) = {pred.shape[:2]}, got {vis.shape}")
    sizes = pck_sizes(boxes, norm)
    if len(sizes) != len(pred):
        raise ValueError(f"{len(sizes)} boxes for {len(pred)} poses")
    counted = (vis > 0) & np.all(np.isfinite(true), axis=-1)
    with np.errstate(invalid="ignore"):
        d = np.linalg.norm(pred - true, axis=-1) / sizes[:, None]
    d = np.where(np.isfinite(d), d, np.inf)  # a missing prediction is never correct
    return d, counted


def pck(pred, true, vis, boxes, thr: float = 0.2, norm: str = "box") -> np.ndarray:
    """Percentage of Correct Keypoints per joint, (J,) in [0, 1].

    A labelled joint counts as correct when the predicted point lies within
    ``thr * size`` pixels of the truth (distance <= the threshold, so a point exactly on
    the boundary is correct), where ``size`` is ``max(w, h)`` of the person box by
    default (see :func:`pck_sizes`).  Joints with ``vis == 0`` or NaN truth are left out
    of the count; a NaN prediction for a labelled joint counts as wrong.  A joint that is
    never labelled gets NaN.

    Args:
        pred, true: (N, J, 2) image px; vis: (N, J), > 0 where labelled (0/1/2 or bool);
        boxes: (N, 4) [x, y, w, h] person boxes; thr: fraction of the size.
    """
    d, counted = _pck_inputs(pred, true, vis, boxes, norm)
    ok = (d <= float(thr)) & counted
    with np.errstate(invalid="ignore", divide="ignore"):
        return ok.sum(axis=0) / counted.sum(axis=0)


def pck_curve(pred, true, vis, boxes, thresholds=PCK_THRESHOLDS, norm: str = "box") -> np.ndarray:
    """PCK per joint at each threshold, (T, J) for ``thresholds`` (T,) (default 0.05..0.5)."""
    d, counted = _pck_inputs(pred, true, vis, boxes, norm)
    thr = np.asarray(thresholds, float).reshape(-1, 1, 1)
    ok = (d[None] <= thr) & counted[None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return ok.sum(axis=1) / counted.sum(axis=0)[None]


def facing_accuracy(pred_deg, true_deg, margin: float = 0.5) -> dict:
    """How well predicted body yaws tell which way people face.

    pred_deg, true_deg: (N,) body yaw in degrees (0 = facing the camera, 90 / 270 =
    sideways); NaN entries are skipped.  Returns a dict:
    ``front_back``: share of the people with |cos(true)| > ``margin`` whose cos has the
    right sign (toward vs away from the camera); ``left_right``: the same for sin on people
    with |sin(true)| > ``margin`` (which side they face); ``median_error_deg``: median
    absolute angle between prediction and truth; ``n_front_back``, ``n_left_right``.
    """
    p = np.deg2rad(np.asarray(pred_deg, float))
    t = np.deg2rad(np.asarray(true_deg, float))
    if p.shape != t.shape:
        raise ValueError(f"facing_accuracy: {p.shape} predictions for {t.shape} truths")
    ok = np.isfinite(p) & np.isfinite(t)
    p, t = p[ok], t[ok]
    fb = np.abs(np.cos(t)) > margin
    lr = np.abs(np.sin(t)) > margin
    err = np.abs(np.angle(np.exp(1j * (p - t))))
    nan = float("nan")
    return {"front_back": float(np.mean(np.sign(np.cos(p[fb])) == np.sign(np.cos(t[fb])))) if fb.any() else nan,
            "left_right": float(np.mean(np.sign(np.sin(p[lr])) == np.sign(np.sin(t[lr])))) if lr.any() else nan,
            "median_error_deg": float(np.degrees(np.median(err))) if err.size else nan,
            "n_front_back": int(fb.sum()), "n_left_right": int(lr.sum())}


def facing_kind(yaw_deg) -> np.ndarray:
    """(N,) str: "front" for |yaw| < 45 deg (toward the camera), "back" for |yaw - 180| <
    45 deg, "side" otherwise (NaN yaws are "side")."""
    y = np.asarray(yaw_deg, float) % 360.0
    off = np.abs(((y + 180.0) % 360.0) - 180.0)           # angle from facing the camera
    return np.where(off < 45.0, "front", np.where(off > 135.0, "back", "side"))
