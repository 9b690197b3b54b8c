"""Exemplar-SVM ensemble: batched training and scoring against a plain per-exemplar loop.

    python benchmarks/esvm.py --profile full [--loop-exemplars 60] [--threads 2]

On the train split of the synthetic singles of the profile (as in notebook 03: training
windows placed by the annotated joints, test windows by the joints estimated by notebook 01
when ``01_pose/estimates_singles.npz`` exists, else by the annotated ones; the script says
which) it

1. computes the HOG of every training window once (shared by both methods, timed apart);
2. trains the whole ensemble with the batched solver (``fit_features``) and times it;
3. trains the same exemplars one at a time with scikit-learn's ``LinearSVC`` (the same
   squared-hinge objective, bias handling, positives, negative pool, cache bound and
   mining schedule) on ``--loop-exemplars`` of them and extrapolates to the whole ensemble;
4. scores the test split with all exemplars: one matrix product vs a loop over exemplars.

It prints the times and the ratios loop / batched.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pedphone_lib import io, paths  # noqa: E402
from pedphone_lib.data import load_dataset  # noqa: E402
from pedphone_lib.hands.esvm import ExemplarSVMEnsemble  # noqa: E402


def loop_train(ens: ExemplarSVMEnsemble, feats, objects, exemplars) -> tuple[float, np.ndarray]:
    """Train ``exemplars`` one by one with LinearSVC; returns seconds and weights (n, D)."""
    from sklearn.svm import LinearSVC

    N = len(feats)
    is_cal = np.zeros(N, bool)
    is_cal[ens.calibration_peds_] = True
    pool, label, owner, is_hand = ens.negative_pool(feats, objects, is_cal)
    pos = feats.pos.reshape(2 * N, -1, ens.D)
    mean = pool.mean(0)
    out = np.zeros((len(exemplars), ens.D), dtype=np.float32)
    t0 = time.perf_counter()
    for k, e in enumerate(exemplars):
        ped, obj = e // 2, objects.reshape(-1)[e]
        adm = np.flatnonzero(~is_hand | ((label != obj) & (owner != ped)))
        if len(adm) == 0:
            continue
        s = (pool @ (pos[e, 0] - mean))[adm]
        cache = adm[np.argsort(-s, kind="stable")[:min(ens.new_per_round, ens.cache_size)]]
        for rnd in range(ens.rounds + 1):
            X = np.concatenate([pos[e], pool[cache]])
            y = np.r_[np.ones(len(pos[e])), -np.ones(len(cache))]
            svc = LinearSVC(C=1.0 / ens.lam, loss="squared_hinge", intercept_scaling=ens.bias_scale,
                            tol=1e-4, max_iter=5000, dual=True)
            svc.fit(X, y, sample_weight=np.where(y > 0, ens.C_pos, ens.C_neg))
            w, b = svc.coef_[0], svc.intercept_[0]
            if rnd == ens.rounds:
                break
            sc = pool @ w + b
            keep = cache[sc[cache] > -1]
            fresh = adm[(sc[adm] > -1) & ~np.isin(adm, cache)]
            fresh = fresh[np.argsort(-sc[fresh], kind="stable")[:ens.new_per_round]]
            if len(fresh) == 0:
                break
            both = np.r_[keep, fresh]
            cache = both[np.argsort(-sc[both], kind="stable")[:ens.cache_size]]
        out[k] = w
    return time.perf_counter() - t0, out


def loop_score(ens: ExemplarSVMEnsemble, feats) -> tuple[float, np.ndarray]:
    """Score every exemplar in turn (its template against all candidate windows)."""
    N, _, C, D = feats.cand.shape
    F = feats.cand.reshape(-1, D)
    valid = feats.cand_valid.reshape(N, 2, C)
    p = np.zeros((N, 2, len(ens.weights_)))
    t0 = time.perf_counter()
    for e in range(len(ens.weights_)):
        if ens.muted_[e]:
            continue
        s = (F @ ens.weights_[e] + ens.bias_[e]).reshape(N, 2, C)
        best = np.where(valid, s, -np.inf).max(-1)
        with np.errstate(over="ignore"):
            p[:, :, e] = np.where(np.isfinite(best), 1 / (1 + np.exp(-(ens.platt_a_[e] * best + ens.platt_b_[e]))), 0)
    return time.perf_counter() - t0, p


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="full", choices=paths.PROFILES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--loop-exemplars", type=int, default=60, help="exemplars the LinearSVC loop trains")
    ap.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args(argv)
    import torch

    if hasattr(os, "getloadavg"):
        print(f"load average before the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
              f"(other processes share them: wall times stretch, CPU times do not)")
    torch.set_num_threads(args.threads)
    ds = load_dataset(paths.require(paths.dataset_dir(args.profile, args.seed) / "singles", "00_dataset.ipynb"))
    est_path = paths.artefact(args.profile, args.seed, "pose_estimates_singles")
    if est_path.exists():
        est = io.load_npz(est_path)
        pos = {k: i for i, k in enumerate(est["ids"].astype(str))}
        joints, source = est["joints"][[pos[i] for i in ds.ids]], "training annotated, test estimated (notebook 01)"
    else:
        joints, source = ds.joints, "annotated (no 01_pose estimates yet)"
    train, test = np.flatnonzero(ds.split == "train"), np.flatnonzero(ds.split == "test")
    ens = ExemplarSVMEnsemble.for_profile(args.profile, seed=args.seed)
    print(f"profile {args.profile}: {len(train)} train pedestrians -> {2 * len(train)} exemplars, "
          f"{len(test)} test; joints {source}; torch threads {args.threads}")
    t0 = time.perf_counter()
    F = ens.features(ds, ds.joints, ds.boxes, training=True, rows=train)
    Ft = ens.features(ds, joints, ds.boxes, rows=test)
    print(f"HOG of all windows (shared by both methods): {time.perf_counter() - t0:.1f} s; D = {ens.D}, "
          f"{F.cand.shape[2]} scanned sub-windows per hand")

    t0 = time.perf_counter()
    ens.fit_features(F, ds.objects[train])
    t_batch = time.perf_counter() - t0
    E = len(ens.muted_)
    print(f"batched training, whole ensemble ({E} exemplars, pool {ens.pool_size_}, "
          f"{len(ens.mining_log_)} mining rounds): {t_batch:.1f} s wall, "
          f"{ens.fit_seconds_['train_cpu']:.1f} s CPU (mining + SVMs {ens.fit_seconds_['mining_and_svm']:.1f} s, "
          f"calibration {ens.fit_seconds_['calibration']:.1f} s)")

    rng = np.random.default_rng(args.seed)
    live = np.flatnonzero(ens.mute_reason_ != "missing hand window")
    sub = np.sort(rng.choice(live, size=min(args.loop_exemplars, len(live)), replace=False))
    c0 = time.process_time()
    t_loop_sub, W_loop = loop_train(ens, F, ds.objects[train], sub)
    c_loop = (time.process_time() - c0) / len(sub) * E
    t_loop = t_loop_sub / len(sub) * E
    cos = np.sum(W_loop * ens.weights_[sub],
                 1) / (np.linalg.norm(W_loop, axis=1) * np.linalg.norm(ens.weights_[sub], axis=1) + 1e-12)
    print(f"LinearSVC loop: {t_loop_sub:.1f} s for {len(sub)} exemplars -> {t_loop:.0f} s extrapolated to {E} "
          f"(SVMs only, no calibration); template cosine loop vs batched: median {np.median(cos):.3f}")
    cpu = ens.fit_seconds_["train_cpu"]
    print(f"TRAINING  batched {t_batch:.1f} s vs loop {t_loop:.0f} s wall: ratio {t_loop / t_batch:.1f}x; CPU time "
          f"{cpu:.1f} s vs {c_loop:.0f} s: ratio {c_loop / cpu:.1f}x "
          f"(target: whole ensemble < 60 s{'; met' if t_batch < 60 else '; NOT met'} on wall time)")

    t0 = time.perf_counter()
    p_b = ens.score_features(Ft)
    t_sb = time.perf_counter() - t0
    t_sl, p_l = loop_score(ens, Ft)
    print(f"SCORING   {len(test)} test pedestrians x {E} exemplars: "
          f"batched {1e3 * t_sb / len(test):.2f} ms/pedestrian, "
          f"loop over exemplars {1e3 * t_sl / len(test):.2f} ms/pedestrian: ratio {t_sl / t_sb:.1f}x; "
          f"max |difference| {np.abs(p_b - p_l).max():.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
