"""Dataset statistics for notebook 00 (paper Fig. 2) and the gait check against CMU walks."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import metrics
from ..constants import ACTIVITIES, HAND_ARM, HAND_RATIO_R, OBJECTS
from .cmu import upper_body_positions, walk_files
from .gait import gait_statistics, walk_upper_body
from .scenarios import NONE_VARIANTS, VARIANT_EVIDENCE
from .schema import PedestrianSet

GAIT_MEASURES = (
    ("stride_hz", "stride frequency (Hz)"),
    ("arm_swing_deg", "arm swing, shoulder-wrist angle p-p (deg)"),
    ("arm_swing_m", "arm swing, wrist fore-aft p-p (m)"),
    ("elbow_deg", "mean elbow flexion (deg)"),
    ("head_bob_m", "head bob, vertical p-p (m)"),
    ("bob_hz", "head bob frequency (Hz)"),
)


def activity_table(ds: PedestrianSet) -> list[list]:
    """Rows [split, none, texting, phone_call, total] for each split and all."""
    rows = []
    for sp in [s for s in ("train", "val", "test") if (ds.split == s).any()] + ["all"]:
        m = np.ones(len(ds), bool) if sp == "all" else ds.split == sp
        c = np.bincount(ds.activity[m], minlength=len(ACTIVITIES))
        rows.append([sp, *map(int, c), int(m.sum())])
    return rows


CONSTANT_ANSWER_COLUMNS = ["split", "answer", "accuracy", "balanced_accuracy", *[f"recall_{a}" for a in ACTIVITIES]]


def constant_answer_table(ds: PedestrianSet, answer: str = "none") -> list[list]:
    """Rows of :data:`CONSTANT_ANSWER_COLUMNS`, one per split: how a classifier that answers
    ``answer`` (one of ``ACTIVITIES``) for every pedestrian scores: its accuracy, its balanced
    accuracy (the mean of the per-activity recalls) and each activity's recall."""
    if answer not in ACTIVITIES:
        raise ValueError(f"constant_answer_table: answer must be one of {list(ACTIVITIES)}, got {answer!r}")
    k = ACTIVITIES.index(answer)
    rows = []
    for sp in [s for s in ("train", "val", "test") if (ds.split == s).any()]:
        y = ds.activity[ds.split == sp]
        pred = np.full(len(y), k)
        rows.append([sp, answer, metrics.overall_accuracy(y, pred), metrics.balanced_accuracy(y, pred),
                     *metrics.per_class_accuracy(y, pred).tolist()])
    return rows


def object_table(ds: PedestrianSet) -> list[list]:
    """Rows [object, right hand, left hand, total] over all pedestrians."""
    rows = []
    for k, name in enumerate(OBJECTS):
        r, l_ = int((ds.objects[:, 0] == k).sum()), int((ds.objects[:, 1] == k).sum())
        rows.append([name, r, l_, r + l_])
    return rows


def variant_table(ds: PedestrianSet) -> list[list]:
    """Rows [variant, count, of which occluded] from the synthetic ``meta``."""
    names = [m.get("variant", "?") for m in ds.meta]
    occ = np.array([bool(m.get("occluded", False)) for m in ds.meta])
    rows = []
    for v in dict.fromkeys(sorted(names)):
        sel = np.array([n == v for n in names])
        rows.append([v, int(sel.sum()), int((sel & occ).sum())])
    return rows


def variant_evidence_table(ds: PedestrianSet) -> list[list]:
    """Rows [variants, share of the "none" pedestrians in ``ds``, generator weight, observed
    share of pedestrians, source] for every confuser whose weight an observational study
    sets (:data:`~pedphone_lib.data.scenarios.VARIANT_EVIDENCE`); shares are fractions."""
    names = np.array([m.get("variant", "?") for m in ds.meta])
    none = np.asarray(ds.activity) == 0
    total = sum(NONE_VARIANTS.values())
    rows = []
    for variants, observed, source in VARIANT_EVIDENCE:
        share = float(np.isin(names[none], variants).mean()) if none.any() else float("nan")
        rows.append([" + ".join(variants), share, sum(NONE_VARIANTS[v] for v in variants) / total,
                     float(observed), source])
    return rows


def sample_rows(ds: PedestrianSet, split: str, per_activity=(3, 3, 2), seed: int = 0,
                min_height: float = 0.0) -> np.ndarray:
    """Random pedestrians of a split, a fixed number per activity (taller than ``min_height``
    when enough are), ordered by activity."""
    rng = np.random.default_rng(seed)
    out = []
    for a, n in enumerate(per_activity):
        idx = np.flatnonzero((ds.split == split) & (ds.activity == a))
        tall = idx[ds.heights[idx] >= min_height]
        pool = tall if len(tall) >= n else idx
        out += list(rng.choice(pool, size=min(n, len(pool)), replace=False))
    return np.array(out, int)


def eq1_errors(ds: PedestrianSet, r: float = HAND_RATIO_R) -> dict:
    """Distance between the true hand centre and eq. 1's estimate from the labelled elbow
    and wrist, as a fraction of the box height: (N*2,) arrays for eq. 1 and the wrist."""
    e = ds.joints[:, [a for a, _ in HAND_ARM]]
    w = ds.joints[:, [b for _, b in HAND_ARM]]
    est = e + (w - e) / r
    ok = (ds.hand_vis > 0) & np.isfinite(est).all(2) & np.isfinite(ds.hands).all(2)
    h = ds.heights[:, None]
    return {"eq1": (np.linalg.norm(est - ds.hands, axis=2) / h)[ok],
            "wrist": (np.linalg.norm(w - ds.hands, axis=2) / h)[ok]}


def inside_window(err_frac: np.ndarray, alpha: float) -> float:
    """Fraction of hands whose (Euclidean) offset lies within half a window of side alpha*h
    (an upper bound of the square-window test used in Table III)."""
    return float(np.mean(err_frac <= alpha / 2))


def gait_comparison(files: list[Path] | None = None, n_synthetic: int = 24, seed: int = 0, fps: float = 30.0) -> dict:
    """Gait statistics of the CMU walks and of synthetic walkers.

    Returns ``{"cmu": {measure: (n,) array}, "synthetic": {...}, "files": [...]}``; the
    synthetic walkers last 4 s each (about a CMU trial's length).
    """
    files = walk_files() if files is None else list(files)
    cmu = [gait_statistics(upper_body_positions(p, fps=fps), fps) for p in files]
    syn = [gait_statistics(walk_upper_body(int(4 * fps), fps, np.random.default_rng([seed, 77, i])), fps)
           for i in range(n_synthetic)]
    pack = lambda rows: {k: np.array([r[k] for r in rows]) for k, _ in GAIT_MEASURES}  # noqa: E731
    return {"cmu": pack(cmu) if cmu else {}, "synthetic": pack(syn), "files": [Path(f).name for f in files]}


def gait_rows(cmp: dict) -> list[list]:
    """Table rows [measure, CMU mean, CMU std, synthetic mean, synthetic std, ratio]."""
    rows = []
    for k, label in GAIT_MEASURES:
        c = cmp["cmu"].get(k, np.array([np.nan]))
        s = cmp["synthetic"][k]
        rows.append([label, float(np.mean(c)), float(np.std(c)), float(np.mean(s)), float(np.std(s)),
                     float(np.mean(s) / np.mean(c)) if np.mean(c) else float("nan")])
    return rows
