"""Speed of the GPDM tracker (paper V-A): one GPDM fit on ~300 frames (goal < 15 s) and
one particle-filter step with 200 particles (goal < 2 ms).

    .venv/bin/python benchmarks/gpdm.py [--profile full] [--frames 300] [--particles 200]

Training frames: CMU walks seen from the side when the folder is there, else the train
sequences of the synthetic dataset of ``--profile``.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from pedphone_lib import paths
from pedphone_lib.data import cmu
from pedphone_lib.tracking.gpdm import GPDM
from pedphone_lib.tracking.particle_filter import (GPDMParticleFilter, blas_threads, simulate_measurements,
                                                  tracking_features)


def training_sequences(n_frames: int, profile: str, seed: int):
    files = cmu.walk_files()
    if files:
        from pedphone_lib.tracking.cmu_gait import walker_views
        seqs, test, n = [], None, 0
        for f in files:
            j, b = walker_views(f, (90.0,))[90.0]
            if n >= n_frames:
                test = (j, b)
                break
            take = min(len(j), n_frames - n)
            seqs.append(tracking_features(j[:take], b[:take]))
            n += take
        return seqs, test, "CMU walks (side view)"
    from pedphone_lib import paths
    from pedphone_lib.data import load_dataset
    from pedphone_lib.tracking.models import training_runs
    ds = load_dataset(paths.dataset_dir(profile, seed) / "sequences")
    runs = training_runs(ds, mirror=True)
    seqs, n = [], 0
    for r in runs:
        take = min(len(r.features), n_frames - n)
        if take >= 2:
            seqs.append(r.features[:take])
            n += take
    rows = next(iter(ds.sequences().values()))
    return seqs, (ds.joints[rows], ds.boxes[rows]), f"synthetic {profile} train runs"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="full", choices=paths.PROFILES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--particles", type=int, default=200)
    ap.add_argument("--max-iter", type=int, default=150)
    ap.add_argument("--steps", type=int, default=300)
    a = ap.parse_args()
    torch.set_num_threads(2)
    seqs, test, source = training_sequences(a.frames, a.profile, a.seed)
    n = sum(len(s) for s in seqs)
    t0 = time.perf_counter()
    m = GPDM(max_iter=a.max_iter, seed=a.seed).fit(seqs)
    fit_s = time.perf_counter() - t0
    print(f"GPDM fit: {n} frames of {source}, {len(m.loss_history_)} objective evaluations, "
          f"{fit_s:.2f} s (goal < 15 s, ratio {fit_s / 15:.2f})")

    j, b = test
    meas = simulate_measurements(j, b, np.random.default_rng(a.seed))
    with blas_threads(1):  # as in track_sequence: small matrices, one BLAS thread
        plain_ms, pred_ms = time_steps(m, j, b, meas, a, refine=False, reseed_fraction=0.0)
        full_ms, _ = time_steps(m, j, b, meas, a)
    print(f"filter step, {a.particles} particles, model of {n} frames: measurement step of the paper's filter "
          f"(propagate, map, weigh by eq. 13, resample) {plain_ms:.3f} ms (goal < 2 ms, ratio {plain_ms / 2:.2f}); "
          f"with the model-switch reseeding and per-joint refinement {full_ms:.3f} ms; "
          f"prediction-only step {pred_ms:.3f} ms")


def time_steps(m, j, b, meas, a, **filter_kw):
    """Median ms of a measurement step and of a prediction-only step."""
    pf = GPDMParticleFilter([m], n_particles=a.particles, seed=a.seed, **filter_kw)
    T = len(j)
    for t in range(6):  # initialise and warm up
        pf.step(t, b[t], meas["heatmaps"][t], meas["crop_affine"][t])
    times = []
    for k in range(a.steps):
        t = 6 + k
        i = t % T
        t0 = time.perf_counter()
        pf.step(t, b[i], meas["heatmaps"][i], meas["crop_affine"][i])
        times.append(time.perf_counter() - t0)
    pred = []
    for k in range(a.steps):
        t0 = time.perf_counter()
        pf.step(6 + a.steps + k)
        pred.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), 1e3 * float(np.median(pred))


if __name__ == "__main__":
    main()
