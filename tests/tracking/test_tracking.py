"""GPDM particle filter (paper V-A, eq. 13) on a synthetic swinging-arm walker."""
import numpy as np
import pytest

from pedphone_lib.classify.features import pose_features
from pedphone_lib.tracking.gpdm import GPDM
from pedphone_lib.tracking.particle_filter import (GPDMParticleFilter, features_to_joints, log_likelihood,
                                                   tracking_features,
                                                    simulate_measurements, systematic_resample, track_sequence)

PERIOD = 24


def walker(T, phase, x0=100.0, speed=2.0, height=200.0):
    """Joints (T, 8, 2) and boxes (T, 4) of a stick figure walking right with swinging arms."""
    t = np.arange(T)
    th = 2 * np.pi * t / PERIOD + phase
    cx = x0 + speed * t
    top = 50.0 + 3.0 * np.abs(np.sin(th))  # bobbing
    s = height
    head = np.stack([cx, top + 0.08 * s], -1)
    neck = np.stack([cx, top + 0.18 * s], -1)
    rs, ls = neck + [-0.12 * s, 0.03 * s], neck + [0.12 * s, 0.03 * s]
    swing = 0.5 * np.sin(th)[:, None]
    arm = lambda sh, a: sh + 0.17 * s * np.stack([np.sin(a), np.cos(a)], -1)[:, 0]
    re = arm(rs, swing)
    rw = re + 0.15 * s * np.stack([np.sin(1.4 * swing), np.cos(1.4 * swing)], -1)[:, 0]
    le = arm(ls, -swing)
    lw = le + 0.15 * s * np.stack([np.sin(-1.4 * swing), np.cos(-1.4 * swing)], -1)[:, 0]
    joints = np.stack([head, neck, rs, re, rw, ls, le, lw], 1)
    boxes = np.stack([cx - 0.2 * s, top, np.full(T, 0.4 * s), np.full(T, s)], -1)
    return joints, boxes


@pytest.fixture(scope="module")
def model():
    seqs = [tracking_features(*walker(50, p)) for p in (0.0, 1.5)]
    return GPDM(max_iter=60, seed=0, device="cpu").fit(seqs)


def test_features_to_joints_inverts_pose_features():
    j, b = walker(5, 0.3)
    np.testing.assert_allclose(features_to_joints(pose_features(j, b), b), j, atol=1e-9)


def test_systematic_resampling_follows_weights():
    rng = np.random.default_rng(0)
    w = np.array([0.0, 0.5, 0.25, 0.25])
    idx = systematic_resample(w, rng)
    assert np.bincount(idx, minlength=4).tolist() == [0, 2, 1, 1]


def test_filter_tracks_walker_from_heatmaps(model):
    joints, boxes = walker(60, 0.8, x0=140.0)
    meas = simulate_measurements(joints, boxes, np.random.default_rng(1), noise=0.03, outlier_rate=0.05)
    pf = GPDMParticleFilter([model], n_particles=150, seed=0)
    h = boxes[:, 3:4]
    det_err = np.linalg.norm(meas["detections"] - joints, axis=-1) / h
    for every, bound in ((1, 0.02), (6, 0.07)):
        est = track_sequence(pf, meas["heatmaps"], meas["crop_affine"], boxes, every)
        assert np.isfinite(est).all()
        err = np.linalg.norm(est - joints, axis=-1) / h
        assert err.mean() < bound, (every, err.mean())
        if every == 1:
            # the dynamics prior removes the detections' outliers
            assert np.percentile(err, 99) < np.percentile(det_err, 99)
    assert pf.n_resamples > 0


def test_all_zero_likelihoods_reset_weights_without_nan(model):
    joints, boxes = walker(12, 0.0)
    meas = simulate_measurements(joints, boxes, np.random.default_rng(2))
    pf = GPDMParticleFilter([model], n_particles=50, floor=0.0, reseed_fraction=0.0, seed=0)
    pf.step(0, boxes[0], meas["heatmaps"][0], meas["crop_affine"][0])
    zero = np.zeros_like(meas["heatmaps"][1])
    assert np.all(log_likelihood(zero, meas["crop_affine"][1], pf.particle_joints(boxes[1]), floor=0.0) == -np.inf)
    for t in range(1, 6):
        est = pf.step(t, boxes[t], zero, meas["crop_affine"][t])
        assert np.isfinite(est).all() and np.isfinite(pf.weights).all()
        np.testing.assert_allclose(pf.weights, 1.0 / pf.P)
    assert pf.n_resets == 5
    # measurements far outside the heatmap grid also give zero likelihood everywhere
    est = pf.step(6, boxes[6] + [5000, 0, 0, 0], meas["heatmaps"][6], meas["crop_affine"][6])
    assert np.isfinite(est).all() and pf.n_resets == 6
    # and the filter recovers once real measurements return
    for t in range(7, 12):
        est = pf.step(t, boxes[t], meas["heatmaps"][t], meas["crop_affine"][t])
    assert np.linalg.norm(est - joints[11], axis=-1).mean() / boxes[11, 3] < 0.06


def test_measurement_lookup_matches_pose_stage_lookup():
    from pedphone_lib.pose.heatmaps import heatmap_lookup
    from pedphone_lib.tracking.particle_filter import Measurement

    joints, boxes = walker(3, 0.4)
    meas = simulate_measurements(joints, boxes, np.random.default_rng(3))
    rng = np.random.default_rng(4)
    pts = joints[1][None] + 40 * rng.standard_normal((50, 8, 2))
    pts[0, 0] = [1e5, 0]  # far outside the grid
    pts[1, 2] = np.nan
    m = Measurement(meas["heatmaps"][1], meas["crop_affine"][1])
    ref = heatmap_lookup(meas["heatmaps"][1], meas["crop_affine"][1], pts)
    np.testing.assert_allclose(m.lookup(pts), ref, atol=1e-6)
    assert m.lookup(pts)[0, 0] == 0 and m.lookup(pts)[1, 2] == 0


def test_filters_advanced_together_follow_their_own_paths(model, monkeypatch):
    """advance_together (one batch per model for many pedestrians' filters) gives each filter
    the particles it would get advancing alone, and the same estimates afterwards, in one latent
    step a frame for all three filters (not one each)."""
    import copy

    from pedphone_lib.tracking import particle_filter as pf_module
    from pedphone_lib.tracking.particle_filter import advance_together

    calls = []
    step = pf_module._latent_step
    monkeypatch.setattr(pf_module, "_latent_step", lambda *a: calls.append(len(a[2])) or step(*a))

    template = GPDMParticleFilter([model, model], n_particles=60, seed=0)
    runs = []
    for batched in (False, True):
        filters = []
        for k, phase in enumerate((0.0, 0.7, 2.1)):
            joints, boxes = walker(12, phase, x0=100.0 + 80 * k)
            meas = simulate_measurements(joints, boxes, np.random.default_rng(k), noise=0.03)
            pf = copy.copy(template)
            pf.seed = 10 + k
            pf.reset()
            pf.step(0, boxes[0], meas["heatmaps"][0], meas["crop_affine"][0])
            filters.append((pf, boxes, meas))
        est = []
        calls.clear()
        for t in range(1, 12):
            if batched:
                advance_together([pf for pf, _, _ in filters], t)
            for pf, boxes, meas in filters:
                m = t % 4 == 0
                est.append(pf.step(t, boxes[t], meas["heatmaps"][t], meas["crop_affine"][t]) if m else pf.step(t))
        runs.append((np.array(est), [pf.latent.copy() for pf, _, _ in filters]))
        # batched: one step of all 3 x 60 particles a frame; alone: one step of 60 per filter and frame
        assert calls == ([180] * 11 if batched else [60] * 33)
    (e0, l0), (e1, l1) = runs
    np.testing.assert_allclose(e1, e0, rtol=0, atol=1e-9)
    for a, b in zip(l0, l1):
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9)
    assert len({round(float(x.mean()), 6) for x in l1}) == 3   # three filters, three paths


def test_column_nanmedian_matches_numpy():
    from pedphone_lib.tracking.particle_filter import _column_nanmedian

    rng = np.random.default_rng(3)
    for rows in range(1, 10):
        a = rng.random((rows, 8)) * 3
        a[rng.random((rows, 8)) < 0.3] = np.nan
        a[:, 0] = np.nan                      # an all-NaN column
        with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):
            want = np.nanmedian(a, axis=0)
        np.testing.assert_array_equal(_column_nanmedian(a), want)
