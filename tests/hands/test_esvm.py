"""Exemplar-SVM ensemble: own jitters beat unrelated patches, batched = loop, the solver
matches liblinear on the same working set, calibration, muting, persistence."""
import numpy as np
import pytest
from sklearn.exceptions import NotFittedError

from pedphone_lib import paths
from pedphone_lib.hands import esvm as esvm_mod
from pedphone_lib.hands.esvm import ESVMError, ExemplarSVMEnsemble, platt_fit
from pedphone_lib.hands.window import hand_centres


def _toys(n, seed, H=120, W=110):
    """Textured images; each hand holds one of six drawn objects (0 = bare hand)."""
    import cv2

    rng = np.random.default_rng(seed)
    images, joints = [], np.zeros((n, 8, 2))
    boxes, objects = np.zeros((n, 4)), rng.integers(0, 6, (n, 2))
    for i in range(n):
        img = cv2.resize(np.clip(rng.normal(128, 30, (H // 8, W // 8, 3)), 0, 255).astype(np.uint8), (W, H))
        h = rng.uniform(100, 115)
        bx = rng.uniform(5, W - 65)
        boxes[i] = [bx, 2, 60, h]
        j = joints[i]
        j[0], j[1], j[2], j[5] = [bx + 30, 10], [bx + 30, 20], [bx + 15, 22], [bx + 45, 22]
        for (s, e, w), sgn in (((2, 3, 4), -1), ((5, 6, 7), 1)):
            j[e] = j[s] + [sgn * rng.uniform(0, 6), 0.18 * h]
            ang = rng.uniform(-1.0, 1.0)
            j[w] = j[e] + 0.15 * h * np.array([np.sin(ang), np.cos(ang)])
        for k, (x, y) in enumerate(hand_centres(j[None])[0]):
            s, o = 0.1 * h, objects[i, k]
            col = tuple(int(v) for v in rng.integers(0, 255, 3))
            if o == 0:
                cv2.circle(img, (int(x), int(y)), int(s * 0.2), (200, 150, 120), -1)
            elif o == 1:
                cv2.rectangle(img, (int(x - s * .12), int(y - s * .25)), (int(x + s * .12), int(y + s * .25)),
                              (20, 20, 30), -1)
            elif o == 2:
                cv2.rectangle(img, (int(x - s * .4), int(y)), (int(x + s * .4), int(y + s * .45)), col, -1)
            elif o == 3:
                cv2.rectangle(img, (int(x - s * .12), int(y - s * .3)), (int(x + s * .12), int(y + s * .3)),
                              (240, 240, 240), -1)
            elif o == 4:
                cv2.circle(img, (int(x), int(y)), int(s * .3), (180, 120, 40), -1)
            else:
                pts = np.array([[x, y - s * .35], [x - s * .3, y + s * .25], [x + s * .3, y + s * .25]], np.int32)
                cv2.fillPoly(img, [pts], col)
        images.append(img)
    return images, joints, boxes, objects


@pytest.fixture(scope="module")
def trained():
    imgs, J, B, O = _toys(36, 0)
    ens = ExemplarSVMEnsemble(cache_size=40, new_per_round=20, rounds=2, n_background=3, device="cpu")
    ens.fit(imgs, J, B, O)
    return ens, (imgs, J, B, O)


def test_exemplar_scores_its_own_jitters_above_unrelated_patches(trained):
    ens, (imgs, J, B, O) = trained
    F = ens.train_features_
    ok = []
    for e in np.flatnonzero(~ens.muted_)[:30]:
        i, h = ens.exemplar_ped_[e], ens.exemplar_hand_[e]
        w, b = ens.weights_[e].astype(float), ens.bias_[e]
        own = F.pos[i, h, 1:] @ w + b                       # jittered copies (not the exact patch)
        others = [j for j in range(len(O)) if j != i]
        unrelated = np.concatenate([F.cand[others][F.cand_valid[others] & (O[others] != O[i, h])[:, :, None]] @ w + b,
                                    F.bg[F.bg_valid] @ w + b])
        ok.append(np.median(own) > np.percentile(unrelated, 95))
    assert np.mean(ok) >= 0.9


def test_batched_scoring_equals_per_exemplar_loop(trained):
    ens, (imgs, J, B, O) = trained
    f = ens.features(imgs[:4], J[:4], B[:4])
    sel = np.arange(0, len(ens.weights_), 5)
    np.testing.assert_allclose(ens.score_features(f, sel), ens.score_features_loop(f, sel), atol=1e-6)
    full = ens.score_features(f)
    np.testing.assert_allclose(full[:, :, sel], ens.score_features(f, sel), atol=1e-12)


def test_solver_matches_liblinear_on_the_same_working_set(trained):
    from sklearn.svm import LinearSVC

    ens, _ = trained
    F = ens.train_features_
    pos = F.pos.reshape(len(ens.weights_), -1, ens.D)
    pool = _pool(ens, F)
    for e in np.flatnonzero(~ens.muted_)[:3]:
        negs = pool[ens.cache_[e][ens.cache_[e] >= 0]]
        X = np.concatenate([pos[e], negs]).astype(np.float64)
        y = np.r_[np.ones(len(pos[e])), -np.ones(len(negs))]
        sw = np.where(y > 0, ens.C_pos, ens.C_neg)
        svc = LinearSVC(C=1.0 / ens.lam, loss="squared_hinge", intercept_scaling=ens.bias_scale,
                        tol=1e-10, max_iter=200000, dual=True).fit(X, y, sample_weight=sw)
        np.testing.assert_allclose(ens.weights_[e], svc.coef_[0], atol=2e-3)
        assert ens.bias_[e] == pytest.approx(svc.intercept_[0], abs=2e-2)


def _pool(ens, F):
    """The negative pool exactly as fit_features builds it."""
    is_cal = np.zeros(len(F), bool)
    is_cal[ens.calibration_peds_] = True
    return ens.negative_pool(F, ens.exemplar_object_.reshape(-1, 2), is_cal)[0]


def test_calibration_maps_scores_into_unit_interval_monotonically(trained):
    ens, _ = trained
    e = np.flatnonzero(~ens.muted_)[0]
    raw = np.linspace(-5, 5, 201)
    p = ens.calibrate(np.tile(raw[:, None], (1, 1)), exemplars=[e])[:, 0]
    assert (p > 0).all() and (p < 1).all() and (np.diff(p) > 0).all()
    assert (ens.platt_a_[~ens.muted_] > 0).all()
    # platt_fit on its own: separable-ish scores give a positive slope and sensible centre
    rng = np.random.default_rng(0)
    s = np.r_[rng.normal(1, 0.5, 50), rng.normal(-1, 0.5, 200)][None]
    lab = np.r_[np.ones(50, bool), np.zeros(200, bool)][None]
    a, b, conv = platt_fit(s, lab, np.ones_like(lab))
    assert conv[0] and a[0] > 0 and 0 < -b[0] / a[0] < 1.0


def test_muting_is_reported_and_muted_exemplars_never_win(trained):
    ens, (imgs, J, B, O) = trained
    assert ens.muted_.dtype == bool and ens.muted_.shape == ens.exemplar_object_.shape
    assert all((r == "") == (not m) for r, m in zip(ens.mute_reason_, ens.muted_))
    f = ens.features(imgs[:6], J[:6], B[:6])
    ens2 = _copy(ens)
    ens2.muted_ = ens.muted_.copy()
    ens2.muted_[::2] = True                                   # mute all right-hand exemplars
    p = ens2.score_features(f)
    assert (p[:, :, ens2.muted_] == 0).all()
    best, pb, obj = ens2.best_match(p)
    assert not ens2.muted_[best[best >= 0]].any()


def test_unfittable_exemplars_are_muted_with_a_reason():
    # a hand with no joints, an object nobody else holds (no calibration positives) and
    # a pedestrian whose only admissible negatives would be others' hands of the same object
    imgs, J, B, O = _toys(14, 3)
    O[:] = 1
    O[0, 0] = 4                     # unique object: calibration has no positives
    J[1, 6:8] = np.nan              # left elbow and wrist missing
    ens = ExemplarSVMEnsemble(cache_size=20, new_per_round=10, rounds=1, n_background=0, device="cpu")
    ens.fit(imgs, J, B, O)
    assert ens.muted_[3] and ens.mute_reason_[3] == "missing hand window"
    assert ens.muted_[0] and ens.mute_reason_[0] in ("no calibration positives",)
    # every other exemplar holds a cellphone and there is no background: nothing to mine
    assert (ens.mute_reason_[2:] != "").all()
    assert "no negatives found by mining" in set(ens.mute_reason_)


def test_save_load_roundtrip(trained, tmp_path):
    ens, (imgs, J, B, O) = trained
    path = ens.save(tmp_path / "ens.npz")
    back = ExemplarSVMEnsemble.load(path)
    f = ens.features(imgs[:3], J[:3], B[:3])
    np.testing.assert_array_equal(back.score_features(f), ens.score_features(f))
    for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted"):
        np.testing.assert_array_equal(getattr(back, k + "_"), getattr(ens, k + "_"))
    np.savez(tmp_path / "bad.npz", weights=np.zeros(3))
    with pytest.raises(ESVMError, match="not an exemplar-SVM"):
        ExemplarSVMEnsemble.load(tmp_path / "bad.npz")


def test_bad_input_is_named(trained):
    ens, (imgs, J, B, O) = trained
    with pytest.raises(ESVMError, match="joints"):
        ens.features(imgs, J[:, :5], B)
    with pytest.raises(ESVMError, match="pedestrian row 1"):
        ens.features([imgs[0], None], J[:2], B[:2])
    with pytest.raises(ESVMError, match="exemplar indices"):
        ens.score_features(ens.features(imgs[:1], J[:1], B[:1]), exemplars=[10 ** 6])
    with pytest.raises(NotFittedError, match="not fitted"):
        ExemplarSVMEnsemble().score_features(ens.features(imgs[:1], J[:1], B[:1]))


def _copy(ens):
    import copy

    return copy.copy(ens)


def test_profiles_exist():
    assert set(esvm_mod.SETTINGS) == set(paths.PROFILES)
    assert ExemplarSVMEnsemble.for_profile("smoke").cache_size == esvm_mod.SETTINGS["smoke"]["cache_size"]


def test_training_scores_reuse_calibration_scores_exactly(trained):
    ens, _ = trained
    np.testing.assert_allclose(ens.training_scores(), ens.score_features(ens.train_features_), atol=1e-12)


def test_joints_outside_the_image_or_missing_never_crash(trained):
    ens, (imgs, J, B, O) = trained
    J2 = J[:3].copy()
    J2[0, 4] = [-500.0, -500.0]          # right wrist far outside the image
    J2[1, 6:8] = np.nan                  # left elbow and wrist missing
    f = ens.features(imgs[:3], J2, B[:3])
    assert np.isnan(f.windows[0, 0]).all() and not f.cand_valid[0, 0].any()
    assert np.isnan(f.windows[1, 1]).all() and not f.cand_valid[1, 1].any()
    p = ens.score_features(f)
    assert (p[0, 0] == 0).all() and (p[1, 1] == 0).all() and (p[2] > 0).any()
    best, _, obj = ens.best_match(p)
    assert best[0, 0] == -1 and obj[1, 1] == -1


def test_ensemble_follows_the_estimator_conventions(trained):
    from sklearn.base import clone

    ens, (imgs, J, B, O) = trained
    odd = ExemplarSVMEnsemble(patch_size="big", scales=[0.8, 1.0])      # the constructor only stores
    assert odd.patch_size == "big" and odd.scales == [0.8, 1.0]
    with pytest.raises(ESVMError, match="patch_size"):
        odd.fit(imgs[:4], J[:4], B[:4], O[:4])
    with pytest.raises(ESVMError, match="calib_fraction"):
        ExemplarSVMEnsemble(calib_fraction=1.5).fit_features(ens.train_features_, O)
    other = clone(ens).set_params(rounds=1, seed=3)
    assert other.rounds == 1 and other.seed == 3 and other.cache_size == ens.cache_size
    assert not hasattr(other, "weights_") and not hasattr(other, "train_features_")
    with pytest.raises(NotFittedError, match="not fitted"):
        other.training_scores(ens.train_features_)
    # a clone with the same parameters fits the same ensemble
    same = clone(ens).fit_features(ens.train_features_, O)
    np.testing.assert_array_equal(same.weights_, ens.weights_)
    np.testing.assert_array_equal(same.platt_a_, ens.platt_a_)


def test_ensemble_file_holds_exactly_the_fitted_attributes(trained, tmp_path):
    ens, (imgs, J, B, O) = trained
    path = ens.save(tmp_path / "ens.npz", made_from=np.array("key"))
    back = ExemplarSVMEnsemble.load(path)
    assert back.get_params() == {**ens.get_params(), "scales": list(ens.scales), "pool_scales": list(ens.pool_scales),
                                 "device": None}
    for a in esvm_mod.FITTED_ATTRIBUTES:
        assert hasattr(back, a), a
    assert not hasattr(back, "made_from") and not hasattr(back, "made_from_")
    f = ens.features(imgs[:4], J[:4], B[:4])
    np.testing.assert_array_equal(back.score_features(f), ens.score_features(f))
    with pytest.raises(ESVMError, match="cannot store"):
        ens.save(tmp_path / "x.npz", notes=np.zeros(2))
    z = dict(np.load(path))
    np.savez(tmp_path / "extra.npz", **z, stray=np.zeros(2))
    with pytest.raises(ESVMError, match=r"extra\.npz: unknown keys \['stray'\]"):
        ExemplarSVMEnsemble.load(tmp_path / "extra.npz")
    del z["platt_b"]
    np.savez(tmp_path / "short.npz", **z)
    with pytest.raises(ESVMError, match=r"short\.npz.*missing \['platt_b'\]"):
        ExemplarSVMEnsemble.load(tmp_path / "short.npz")


def test_features_do_not_depend_on_how_pedestrians_are_grouped(trained, monkeypatch):
    """The windows of a chunk of pedestrians are placed together; the features must be those of
    each pedestrian alone, whatever the chunk size (training windows and jitters included)."""
    from pedphone_lib.hands.esvm import features as feat_mod

    ens, (imgs, J, B, _) = trained
    J = J.copy()
    J[3, 7] = np.nan                                 # a missing wrist inside a chunk
    J[4] += 500                                      # joints far outside the image
    whole = ens.features(imgs[:9], J[:9], B[:9], training=True)
    monkeypatch.setattr(feat_mod, "_GEOMETRY_CHUNK", 2)
    chunked = ens.features(imgs[:9], J[:9], B[:9], training=True)
    for name in ("cand", "cand_valid", "windows", "pos", "bg", "bg_valid", "pos_windows", "bg_windows"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name), err_msg=name)
    # one pedestrian per call (the training jitters are seeded by the row, so test-time features)
    singles = [ens.features(imgs[i:i + 1], J[i:i + 1], B[i:i + 1]) for i in range(9)]
    for name in ("cand", "cand_valid", "windows"):
        np.testing.assert_array_equal(np.concatenate([getattr(s, name) for s in singles]), getattr(whole, name),
                                      err_msg=name)


def test_mining_rounds_leave_fewer_margin_violators_in_the_pool(trained):
    """The final SVMs' violators (pool windows above -1) are recorded; without mining rounds they
    are those of the first fit, which round 1 of a mined ensemble starts from, and more."""
    from pedphone_lib.hands.stage import ESVM_MINING_COLUMNS, esvm_mining_rows

    ens, (imgs, J, B, O) = trained
    log = ens.mining_log_
    plain = ExemplarSVMEnsemble(cache_size=40, new_per_round=20, rounds=0, n_background=3, device="cpu")
    plain.fit(imgs, J, B, O)
    left = plain.mining_log_[-1]["mean_violators_after"]
    assert len(plain.mining_log_) == 1 and left == pytest.approx(log[1]["mean_violators_in_pool"])
    assert left > log[-1]["mean_violators_after"]
    rows = esvm_mining_rows(log)
    assert [r[0] for r in rows] == [f"round {k}" for k in range(len(log))] + ["final SVMs"]
    assert rows[-1][3] == log[-1]["mean_violators_after"] and len(rows[0]) == len(ESVM_MINING_COLUMNS)
    with pytest.raises(ValueError, match="empty"):
        esvm_mining_rows([])
    with pytest.raises(ValueError, match="older code"):
        esvm_mining_rows([{k: v for k, v in log[-1].items() if k != "mean_violators_after"}])
