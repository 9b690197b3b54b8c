"""GPDM (paper V-A): learns a closed latent loop from a noisy periodic signal."""
import numpy as np
import pytest
import torch

from pedphone_lib.tracking.gpdm import GPDM, GPDMError, safe_cholesky

PERIOD = 20


def _circle(T, phase, rng, D=12, noise=0.03):
    A = np.random.default_rng(42).standard_normal((3, D))  # one fixed embedding
    th = 2 * np.pi * np.arange(T) / PERIOD + phase
    Z = np.stack([np.cos(th), np.sin(th), 0.3 * np.cos(2 * th)], 1)
    return Z @ A + noise * rng.standard_normal((T, D))


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(0)
    seqs = [_circle(45, 0.0, rng), _circle(45, 2.0, rng)]
    return GPDM(max_iter=80, seed=0, device="cpu").fit(seqs), seqs


def test_latent_trajectory_is_a_closed_loop(fitted):
    m, seqs = fitted
    X = m.sequences()[0]
    size = np.ptp(X, axis=0).max()
    # one period later the learned latent trajectory is back where it started ...
    gaps = np.linalg.norm(X[PERIOD:] - X[:-PERIOD], axis=1)
    assert gaps.mean() < 0.15 * size
    # ... and the dynamics rolled forward from the first point close the loop too
    sim = m.simulate(X[0], 2 * PERIOD)
    assert np.linalg.norm(sim[PERIOD] - sim[0]) < 0.15 * size
    assert np.linalg.norm(sim[PERIOD // 2] - sim[0]) > 0.5 * size  # it did move around the loop


def test_one_step_prediction_error_is_small(fitted):
    m, seqs = fitted
    Y = seqs[1]
    X = m.sequences()[1]
    mu, var = m.predict_dynamics(X[:-1])
    pred, pvar = m.predict_pose(mu)
    rmse = np.sqrt(np.mean((pred - Y[1:]) ** 2))
    assert rmse < 0.15 * Y.std()
    assert var.shape == (len(X) - 1,) and np.all(var > 0)
    assert pvar.shape == pred.shape and np.all(pvar > 0)
    # far from the data the latent->pose variance grows towards the prior
    far = m.pose_variance(np.array([[50.0, 50.0]]))[0]
    near = m.pose_variance(X[:5]).max()
    assert far > 10 * near
    # fast paths agree with the exact predictions
    np.testing.assert_allclose(m.pose_mean(mu), pred, atol=1e-3 * Y.std())
    fm, fv = m.dynamics_fast(X[:-1])
    np.testing.assert_allclose(fm, mu, atol=1e-3 * np.ptp(X))
    np.testing.assert_allclose(fv, var, rtol=0.05)
    # inside the tabulated box and off the table's nodes, and outside it (kernel fallback)
    lo, hi = m._grid_box()
    pts = np.vstack([lo + (hi - lo) * np.random.default_rng(1).random((50, 2)), [[30.0, -30.0], [0.0, 80.0]]])
    np.testing.assert_allclose(m.pose_mean(pts), m.predict_pose(pts)[0], atol=1e-3 * Y.std())
    np.testing.assert_allclose(m.dynamics_fast(pts)[0], m.predict_dynamics(pts)[0], atol=1e-3 * np.ptp(X))


def test_kernel_matrices_spd_and_state_roundtrip(fitted):
    m, _ = fitted
    for K in m.kernel_matrices():
        np.testing.assert_allclose(K, K.T, atol=1e-12)
        assert np.linalg.eigvalsh(K).min() > 0
    m2 = GPDM.from_state(m.state())
    L = np.array([[0.1, -0.2], [1.0, 0.5]])
    np.testing.assert_allclose(m2.predict_pose(L)[0], m.predict_pose(L)[0])
    np.testing.assert_allclose(m2.predict_dynamics(L)[0], m.predict_dynamics(L)[0])


def test_cholesky_jitter_and_clear_failure():
    # rank-deficient but PSD: jitter makes it factorable
    v = torch.ones(5, 1, dtype=torch.float64)
    L, jit = safe_cholesky(v @ v.T, "test")
    assert jit > 0 and torch.isfinite(L).all()
    # indefinite: no jitter helps, and the message names the matrix
    bad = torch.diag(torch.tensor([1.0, -5.0, 1.0], dtype=torch.float64))
    with pytest.raises(GPDMError, match="test kernel matrix .* not positive definite"):
        safe_cholesky(bad, "test")
    with pytest.raises(GPDMError, match="non-finite"):
        safe_cholesky(torch.full((2, 2), float("nan"), dtype=torch.float64), "test")


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="sequence 1 frame 2"):
        y = np.zeros((5, 3))
        y2 = np.ones((4, 3))
        y2[2, 1] = np.nan
        GPDM().fit([y, y2])
    with pytest.raises(ValueError, match="at least 2"):
        GPDM().fit([np.zeros((1, 3))])
    with pytest.raises(GPDMError, match="not fitted"):
        GPDM().predict_pose(np.zeros((1, 2)))
