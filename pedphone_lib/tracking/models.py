"""A bank of GPDMs, one per activity and viewpoint group (paper V-A), and the tracking
experiment of Table V.

Training data: the train sequences' ground-truth upper-body poses as 23-d features
(:func:`pedphone_lib.classify.features.pose_features`, normalised by the smoothed box the
tracker uses, :func:`pedphone_lib.tracking.particle_filter.smooth_boxes`), cut into *runs* of consecutive
frames that share one activity and one viewpoint bin (:data:`VIEW_BINS`).  Every run is
also mirrored left-right (x flipped about the box centre, left and right joints swapped,
viewpoint ``v -> 360 - v``): a walker seen from its right side mirrors into one seen from
its left, so three training walkers cover all four viewpoints.  Each (activity, viewpoint)
group with enough frames gets one GPDM fitted to all its runs (several sequences per model).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import io, paths, profiles
from ..classify.features import pose_features
from ..constants import ACTIVITIES, FLIP_PAIRS
from .gpdm import GPDM
from .particle_filter import GPDMParticleFilter, smooth_boxes, track_sequence

# Viewpoint = body yaw relative to the camera (dataset convention; 90 = the camera sees the
# walker's left side).  Four bins of 90 degrees centred on these directions.
VIEW_BINS = ("towards", "left", "away", "right")
VIEW_CENTRES = (0.0, 90.0, 180.0, 270.0)

# The tracking stage's settings (profiles.py) for notebooks 07 and 08: GPDM fits (max_iter L-BFGS
# iterations), training runs and the particle filter; "cmu_walks" is the real-gait check of
# notebook 07 (tracking.cmu_gait), which fits fewer frames per viewpoint.
SETTINGS = profiles.by_profile("tracking")
RATES_HZ = (30, 15, 10, 5)


def view_bin(viewpoint_deg) -> np.ndarray:
    """Index into :data:`VIEW_BINS` of each viewpoint (degrees), (N,) int."""
    v = np.asarray(viewpoint_deg, float) % 360.0
    return (np.floor((v + 45.0) / 90.0).astype(int)) % 4


def mirror_joints(joints, boxes) -> np.ndarray:
    """Left-right mirror of joints (N, 8, 2) about each box's vertical centre line, with the
    person's left and right joints swapped (the box itself is unchanged)."""
    j = np.array(joints, float, copy=True)
    b = np.asarray(boxes, float)
    cx = b[:, 0] + 0.5 * b[:, 2]
    j[..., 0] = 2 * cx[:, None] - j[..., 0]
    for a, c in FLIP_PAIRS:
        j[:, [a, c]] = j[:, [c, a]]
    return j


@dataclass
class Run:
    group: str
    sequence: str
    mirrored: bool
    frames: np.ndarray      # row indices into the dataset, in frame order
    features: np.ndarray    # (T, 23)


def group_name(activity: int, vbin: int) -> str:
    return f"{ACTIVITIES[int(activity)]}/{VIEW_BINS[int(vbin)]}"


def training_runs(ds, split: str = "train", min_run: int = 6, mirror: bool = True) -> list[Run]:
    """Cut the ``split`` sequences of a sequence dataset into single-group runs.

    A frame with an unlabelled joint ends a run (the feature needs all 8 joints).
    Returns the runs in a deterministic order (sequence, mirrored, start frame).
    """
    runs: list[Run] = []
    for sid, rows in ds.sequences().items():
        if ds.split[rows[0]] != split:
            continue
        J = ds.joints[rows]
        B = smooth_boxes(ds.boxes[rows])  # the tracker's box (see particle_filter.BoxTracker)
        ok = np.isfinite(J).all(axis=(1, 2)) & (ds.joint_vis[rows] > 0).all(1)
        for mirrored in ((False, True) if mirror else (False,)):
            joints = mirror_joints(J, B) if mirrored else J
            vp = (360.0 - ds.viewpoint[rows]) % 360.0 if mirrored else ds.viewpoint[rows]
            key = np.where(ok, ds.activity[rows] * 4 + view_bin(vp), -1)
            start = 0
            for t in range(1, len(rows) + 1):
                if t == len(rows) or key[t] != key[start]:
                    if key[start] >= 0 and t - start >= min_run:
                        sl = slice(start, t)
                        runs.append(Run(group_name(key[start] // 4, key[start] % 4), sid, mirrored,
                                        rows[sl], pose_features(joints[sl], B[sl])))
                    start = t
    return runs


def chosen_runs(runs: list[Run], max_frames: int = 300) -> dict[str, list[tuple[Run, int]]]:
    """The runs each group's GPDM is fitted on: longest first, until ``max_frames`` frames.

    Returns {group name: [(run, frames used from its start), ...]}: what :func:`fit_bank`
    fits, and so which walkers (and mirror images) a model has seen.
    """
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.group, []).append(r)
    out = {}
    for name, rs in groups.items():
        rs = sorted(rs, key=lambda r: (-len(r.features), r.sequence, r.mirrored, int(r.frames[0])))
        chosen, n = [], 0
        for r in rs:
            if n >= max_frames:
                break
            k = min(len(r.features), max_frames - n)
            chosen.append((r, k))
            n += k
        out[name] = chosen
    return out


def fit_bank(runs: list[Run], min_frames: int = 40, max_frames: int = 300, max_iter: int = 150,
             seed: int = 0, device: str | None = None, log=print) -> dict[str, GPDM]:
    """One GPDM per group with at least ``min_frames`` frames (longest runs first, up to
    ``max_frames`` frames per model).  Returns {group name: fitted GPDM}, sorted by name."""
    groups = chosen_runs(runs, max_frames)
    bank = {}
    for name in sorted(groups):
        chosen = [r.features[:k] for r, k in groups[name]]
        n = sum(len(c) for c in chosen)
        if n < min_frames:
            log(f"  {name:22s} {n:4d} frames: too few (< {min_frames}), no model")
            continue
        t0 = time.perf_counter()
        m = GPDM(max_iter=max_iter, seed=seed, device=device).fit([c for c in chosen if len(c) >= 2])
        log(f"  {name:22s} {n:4d} frames in {len(chosen)} runs: fitted in {time.perf_counter() - t0:.1f} s, "
            f"-log posterior {m.loss_history_[0]:.0f} -> {m.loss_history_[-1]:.0f}")
        bank[name] = m
    if not bank:
        raise ValueError(f"no group has {min_frames} training frames: nothing to fit")
    return bank


def save_bank(path, bank: dict[str, GPDM], made_from: str | None = None) -> Path:
    """Write every model's state into one .npz (``<i>/<key>`` members plus the names), with
    ``made_from`` (the content key of the sequences it was fitted on) when given."""
    arrays = {"names": np.array(list(bank))}
    for i, m in enumerate(bank.values()):
        for k, v in m.state().items():
            arrays[f"m{i}_{k}"] = v
    if made_from is not None:
        arrays["made_from"] = np.array(str(made_from))
    return io.save_npz(path, **arrays)


def load_bank(path, made_from: str | None = None) -> dict[str, GPDM]:
    """The bank :func:`save_bank` wrote; with ``made_from`` (the content key of the current
    sequences) raise :class:`~pedphone_lib.paths.StaleStageOutput`, naming notebook 07,
    when it was fitted on other data or is damaged."""
    if made_from is None:
        z = io.load_npz(path)
    else:
        z = paths.load_stage_npz(path, paths.stage_notebook("07"), "the GPDM bank", made_from=str(made_from),
                                 inputs="sequences (dataset sequences)")
    bank = {}
    for i, name in enumerate(z["names"].tolist()):
        pre = f"m{i}_"
        bank[name] = GPDM.from_state({k[len(pre):]: v for k, v in z.items() if k.startswith(pre)})
    return bank


def measure_every(rate_hz: float, fps: float) -> int:
    """Frames between measurements for a measurement rate on a video of ``fps``."""
    n = fps / float(rate_hz)
    if n < 1 - 1e-9 or abs(n - round(n)) > 1e-6:
        raise ValueError(f"measurement rate {rate_hz} Hz does not divide the video rate {fps} Hz")
    return int(round(n))


def track_rates(bank: dict[str, GPDM], heatmaps, crop_affine, boxes, fps: float, rates=RATES_HZ,
                n_particles: int = 200, seed: int = 0, filter_kw: dict | None = None):
    """Track one sequence at every measurement rate.

    heatmaps (T, 8, Hh, Wh), crop_affine (T, 2, 3), boxes (T, 4) (measured frames only are
    used).  Returns {rate: joints (T, 8, 2)} and {rate: ms per frame}.
    """
    out, ms = {}, {}
    for r in rates:
        pf = GPDMParticleFilter(list(bank.values()), n_particles=n_particles, seed=seed, **(filter_kw or {}))
        t0 = time.perf_counter()
        out[r] = track_sequence(pf, heatmaps, crop_affine, boxes, measure_every(r, fps))
        ms[r] = 1e3 * (time.perf_counter() - t0) / max(len(heatmaps), 1)
    return out, ms


__all__ = ["VIEW_BINS", "VIEW_CENTRES", "SETTINGS", "RATES_HZ", "view_bin", "mirror_joints", "Run",
           "training_runs", "chosen_runs", "fit_bank", "save_bank", "load_bank", "measure_every", "track_rates",
           "group_name"]
