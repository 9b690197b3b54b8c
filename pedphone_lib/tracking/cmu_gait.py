"""Real-gait check of the GPDM tracker on the CMU motion-capture walks.

The 3-D walks (:mod:`pedphone_lib.data.cmu`) are viewed from several body yaws
(orthographic projection, 30 Hz), placed in an image at a chosen pedestrian height, and
given a box around the whole body.  Measurements are simulated: each joint is detected
with Gaussian noise and occasional gross errors, and a Gaussian heatmap is drawn around
the detection (:func:`pedphone_lib.tracking.particle_filter.simulate_measurements`).
Subjects are split into train and test, so the tracker is tested on people whose gait it
has never seen.  One GPDM per viewpoint is fitted on the train subjects' walks.
"""
from __future__ import annotations

import time

import numpy as np

from .. import metrics
from ..data import cmu
from .gpdm import GPDM
from .models import SETTINGS
from .particle_filter import GPDMParticleFilter, simulate_measurements, track_sequence, tracking_features

HEIGHT_PX = 200.0
MEASUREMENT = {"noise": 0.03, "outlier_rate": 0.05, "outlier_scale": 0.25}


def walker_views(path, viewpoints, fps: float = 30.0, height_px: float = HEIGHT_PX, origin=(320.0, 80.0)):
    """Image-plane joints and boxes of one CMU walk seen from each viewpoint.

    Returns {viewpoint: (joints (T, 8, 2) px, boxes (T, 4) px)}.  The box encloses every
    joint of the full body (feet included) with a 5 % margin; the scale makes the walker's
    mean projected height ``height_px``.
    """
    bvh = cmu.load_bvh(path)
    full = cmu.resample(bvh.positions(), bvh.fps, fps)
    upper = cmu.upper_body_positions(path, fps, bvh=bvh)
    facing = cmu.facing_direction(upper)
    out = {}
    for vp in viewpoints:
        f2 = cmu.project(full, vp, facing=facing)
        u2 = cmu.project(upper, vp, facing=facing)
        lo, hi = f2.min(1), f2.max(1)
        s = height_px / float(np.mean(hi[:, 1] - lo[:, 1]))
        shift = np.asarray(origin) - s * np.array([lo[0, 0], lo[:, 1].min()])
        f2, u2 = f2 * s + shift, u2 * s + shift
        lo, hi = f2.min(1), f2.max(1)
        m = 0.05 * (hi - lo)
        out[float(vp)] = (u2, np.concatenate([lo - m, hi - lo + 2 * m], axis=1))
    return out


def split_subjects(files, seed: int = 0, test_fraction: float = 1 / 3):
    """Train and test file lists with no subject in both (a seeded shuffle of subjects)."""
    subjects = sorted({cmu.subject_of(f) for f in files})
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(subjects))
    n_test = max(1, int(round(test_fraction * len(subjects))))
    test_s = {subjects[i] for i in order[:n_test]}
    train = [f for f in files if cmu.subject_of(f) not in test_s]
    test = [f for f in files if cmu.subject_of(f) in test_s]
    return train, test, sorted(test_s)


def run_check(files, profile: str = "full", seed: int = 0, log=print, n_particles: int | None = None,
              filter_kw: dict | None = None, measurement: dict | None = None) -> dict:
    """Fit one GPDM per viewpoint on the train subjects, track the test subjects' walks at
    30 Hz from simulated heatmaps.  ``n_particles`` (None: the profile's) and ``filter_kw``
    (:class:`GPDMParticleFilter`'s keywords: process_noise, reseed_fraction, refine, ...) set
    the filter, as for the synthetic sequences; ``measurement`` overrides keys of
    :data:`MEASUREMENT` (the simulated detector's noise and gross errors, in box heights).
    Returns per-viewpoint arrays for the table:
    {"viewpoints", "test_subjects", "train_files", "test_files", "models",
     "per_view": {vp: {"pred_untracked", "pred_tracked", "true", "boxes"}}, "fit_s", "track_ms" (the
    filter's wall-clock ms per tracked frame), "frames", "n_particles"}.
    """
    unknown = set(measurement or {}) - set(MEASUREMENT)
    if unknown:
        raise ValueError(f"run_check: measurement keys {sorted(unknown)} are not among {sorted(MEASUREMENT)}")
    detector = {**MEASUREMENT, **(measurement or {})}
    st = {**SETTINGS[profile]["cmu_walks"],
          "n_particles": SETTINGS[profile]["n_particles"] if n_particles is None else int(n_particles)}
    train, test, test_subjects = split_subjects(files, seed)
    test = test[: st["max_test_walks"]]
    vps = tuple(float(v) for v in st["viewpoints"])
    train_views = [walker_views(f, vps) for f in train]
    test_views = [walker_views(f, vps) for f in test]
    bank, t_fit = {}, 0.0
    for vp in vps:
        seqs, n = [], 0
        for tv in train_views:  # walks in file order until the frame budget is used
            j, b = tv[vp]
            take = min(len(j), st["max_train_frames"] - n)
            if take < 10:
                break
            seqs.append(tracking_features(j[:take], b[:take]))
            n += take
        t0 = time.perf_counter()
        bank[vp] = GPDM(max_iter=st["max_iter"], seed=seed).fit(seqs)
        t_fit += time.perf_counter() - t0
        log(f"  viewpoint {vp:5.0f}: GPDM on {n} frames of {len(seqs)} walks")
    rng = np.random.default_rng(seed + 7)
    per_view, ms, frames = {}, 0.0, 0
    for vp in vps:
        P, U, T, B = [], [], [], []
        for k, tv in enumerate(test_views):
            j, b = tv[vp]
            meas = simulate_measurements(j, b, rng, **detector)
            pf = GPDMParticleFilter(list(bank.values()), n_particles=st["n_particles"], seed=seed + k,
                                    **(filter_kw or {}))
            t0 = time.perf_counter()
            P.append(track_sequence(pf, meas["heatmaps"], meas["crop_affine"], b, 1))
            ms += time.perf_counter() - t0
            frames += len(j)
            U.append(meas["detections"])
            T.append(j)
            B.append(b)
        per_view[vp] = {"pred_tracked": np.concatenate(P), "pred_untracked": np.concatenate(U),
                        "true": np.concatenate(T), "boxes": np.concatenate(B)}
    return {"viewpoints": vps, "test_subjects": test_subjects, "train_files": [f.name for f in train],
            "test_files": [f.name for f in test], "models": bank, "per_view": per_view,
            "fit_s": t_fit, "track_ms": 1e3 * ms / max(frames, 1), "frames": frames,
            "n_particles": st["n_particles"]}


def table_rows(result: dict, view_names=None, thr: float = 0.2):
    """Rows (label, 8 per-joint PCK, mean PCK, mean PCK@0.05, mean error / box size) for
    untracked and tracked, per viewpoint and over all viewpoints."""
    rows = []
    pv = result["per_view"]
    keys = list(pv) + ["all"]
    for key in keys:
        if key == "all":
            d = {k: np.concatenate([pv[v][k] for v in pv]) for k in pv[next(iter(pv))]}
            name = "all viewpoints"
        else:
            d = pv[key]
            name = view_names.get(key, f"{key:.0f} deg") if view_names else f"{key:.0f} deg"
        vis = np.ones(d["true"].shape[:2])
        size = metrics.pck_sizes(d["boxes"])
        for mode in ("untracked", "tracked"):
            p = d[f"pred_{mode}"]
            pck = metrics.pck(p, d["true"], vis, d["boxes"], thr)
            strict = metrics.pck(p, d["true"], vis, d["boxes"], 0.05)
            err = np.linalg.norm(p - d["true"], axis=-1) / size[:, None]
            label = "untracked" if mode == "untracked" else "tracked 30 Hz"
            rows.append([f"{label} ({name})", *pck.tolist(), float(pck.mean()), float(strict.mean()),
                         float(err.mean())])
    return rows


__all__ = ["walker_views", "split_subjects", "run_check", "table_rows", "MEASUREMENT", "HEIGHT_PX"]
