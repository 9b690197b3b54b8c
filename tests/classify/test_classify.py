"""Pose feature, evidence terms (eqs. 7-10), cross-validated scores, late fusion."""
import json

import numpy as np
import pytest

from pedphone_lib import metrics
from pedphone_lib.classify import (ActivityClassifier, ExemplarIndex, LateFusionSVM, PoseNeighbours,
                                   cv_score_vectors, ensemble_hand_scores, gaze_evidence, gaze_similarity,
                                   hand_evidence, map_decision, pose_features, prior_evidence,
                                   stratified_folds)
from pedphone_lib.classify.evidence import evidence_loop
from pedphone_lib.classify.features import ANGLE_TRIPLETS, UNDEFINED_ANGLE
from pedphone_lib.classify.standin import standin_cues
from pedphone_lib.constants import CELLPHONE
from pedphone_lib.paths import join_by_ids


# ------------------------------------------------------------------------- pose feature
def hand_made_pose():
    box = np.array([10.0, 20.0, 100.0, 200.0])
    j = np.array([[60, 40], [60, 60], [40, 60], [40, 100], [40, 140],   # right arm straight down
                  [80, 60], [80, 100], [100, 100]], float)              # left forearm sideways
    return j, box


def test_pose_feature_values_on_hand_made_pose():
    j, box = hand_made_pose()
    f = pose_features(j[None], box[None])[0]
    assert f.shape == (23,)
    np.testing.assert_allclose(f[:2], [0.5, 0.1])          # head
    np.testing.assert_allclose(f[14:16], [0.9, 0.4])       # left wrist
    np.testing.assert_allclose(f[:16].reshape(8, 2), (j - box[:2]) / box[2:])
    # head-neck-rsh, head-neck-lsh, rsh-neck-lsh, neck-rsh-relb, rsh-relb-rwr, neck-lsh-lelb, lsh-lelb-lwr
    np.testing.assert_allclose(f[16:], [0.5, 0.5, 1.0, 0.5, 1.0, 0.5, 0.5], atol=1e-12)
    assert len(ANGLE_TRIPLETS) == 7


def test_pose_feature_invariant_to_box_translation_and_scale():
    j, box = hand_made_pose()
    j2 = (j - box[:2]) * 2.5 + [300, 7]
    box2 = np.array([300, 7, box[2] * 2.5, box[3] * 2.5])
    np.testing.assert_allclose(pose_features(j2[None], box2[None]), pose_features(j[None], box[None]), atol=1e-12)


def test_coincident_joints_give_defined_angle():
    j, box = hand_made_pose()
    j[4] = j[3]  # wrist on the elbow: the elbow angle is undefined
    f = pose_features(j[None], box[None])[0]
    assert np.isfinite(f).all()
    assert f[16 + 4] == UNDEFINED_ANGLE
    allsame = np.tile([[50.0, 50.0]], (8, 1))
    g = pose_features(allsame[None], box[None])[0]
    assert np.isfinite(g).all() and (g[16:] == UNDEFINED_ANGLE).all()


def test_pose_feature_rejects_missing_joints_and_bad_boxes():
    j, box = hand_made_pose()
    j[7] = np.nan
    with pytest.raises(ValueError, match="l_wrist"):
        pose_features(j[None], box[None])
    j, box = hand_made_pose()
    with pytest.raises(ValueError, match="positive"):
        pose_features(j[None], np.array([[0, 0, 0, 10.0]]))


# ------------------------------------------------------------------------- evidence
def test_gaze_evidence_hand_made():
    y_nb = np.array([[0, 1, 1, 0]])
    sim = np.array([[0.2, 0.9, 0.5, 0.7]])
    np.testing.assert_allclose(gaze_evidence(sim, y_nb), [[0.7, 0.9, 0.0]])  # class 2 absent -> 0
    # literal eq. 7: a negative same-class similarity cannot beat the other classes' zeros
    np.testing.assert_allclose(gaze_evidence(np.array([[-0.5, 0.3]]), np.array([[1, 0]])), [[0.3, 0.0, 0.0]])
    np.testing.assert_allclose(gaze_evidence(np.array([[-0.5, -0.2]]), np.array([[1, 1]])), [[0.0, -0.2, 0.0]])


def test_zero_norm_gaze_vectors_have_zero_similarity():
    h_train = np.array([[1.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    h_query = np.array([[2.0, 0.0], [0.0, 0.0]])
    idx = np.array([[0, 1, 2], [0, 1, 2]])
    s = gaze_similarity(h_query, h_train, idx)
    np.testing.assert_allclose(s, [[1.0, 0.0, 1 / np.sqrt(2)], [0.0, 0.0, 0.0]])
    assert np.isfinite(s).all()


def test_hand_evidence_hand_made_min_max_cases():
    y_nb = np.array([[0, 1, 1, 0]])
    p_r = np.array([[0.3, 0.8, 0.1, 0.6]])
    p_l = np.array([[0.9, 0.2, 0.7, 0.4]])
    ph_r = np.array([[False, True, False, False]])
    ph_l = np.array([[False, False, True, False]])
    H = hand_evidence(p_r, p_l, ph_r, ph_l, y_nb)
    # y=0: min(max left among class 0 = 0.9, max right among class 0 = 0.6) -> the right side
    # y=1: max(0.8 (right phone), 0.7 (left phone)); y=2: no neighbour -> 0
    np.testing.assert_allclose(H, [[0.6, 0.8, 0.0]])
    # the left side gives the minimum
    H = hand_evidence(np.array([[0.9, 0.1]]), np.array([[0.2, 0.3]]), np.zeros((1, 2), bool),
                      np.zeros((1, 2), bool), np.array([[0, 0]]))
    np.testing.assert_allclose(H, [[0.3, 0.0, 0.0]])
    # both hands hold phones: the scores add; a non-phone hand contributes nothing
    H = hand_evidence(np.array([[0.6, 0.9]]), np.array([[0.7, 0.2]]), np.array([[True, False]]),
                      np.array([[True, False]]), np.array([[2, 2]]))
    np.testing.assert_allclose(H, [[0.0, 0.0, 1.3]])


def test_prior_and_map_hand_made():
    y_nb = np.array([[0, 1, 1, 0, 0], [2, 2, 2, 2, 2]])
    P = prior_evidence(y_nb)
    np.testing.assert_allclose(P, [[0.6, 0.4, 0.0], [0, 0, 1.0]])
    terms = {"gaze": np.array([[0.5, 0.9, 0.0], [0.0, 0.0, 0.0]]),
             "hand": np.array([[0.5, 0.9, 0.0], [0.1, 0.2, 0.3]]), "prior": P}
    # row 0: 0.15 vs 0.324 -> texting; row 1: every product is 0 -> prior's argmax
    np.testing.assert_array_equal(map_decision(terms), [1, 2])
    np.testing.assert_array_equal(map_decision(terms, ("prior",)), [0, 2])


def _loop_reference(sim, y_nb, p_r, p_l, ph_r, ph_l):
    """Per-neighbour Python loops over eqs. 7-9, for comparison."""
    N, K = y_nb.shape
    G, H, P = np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3))
    for n in range(N):
        for c in range(3):
            G[n, c] = max(sim[n, i] * (y_nb[n, i] == c) for i in range(K))
            P[n, c] = sum(y_nb[n, i] == c for i in range(K)) / K
            if c == 0:
                H[n, 0] = min(max(p_l[n, i] * (y_nb[n, i] == 0) for i in range(K)),
                              max(p_r[n, i] * (y_nb[n, i] == 0) for i in range(K)))
            else:
                H[n, c] = max((p_l[n, i] * ph_l[n, i] + p_r[n, i] * ph_r[n, i]) * (y_nb[n, i] == c)
                              for i in range(K))
    return G, H, P


def test_vectorised_evidence_equals_per_neighbour_loop():
    rng = np.random.default_rng(3)
    N, K = 7, 11
    y_nb = rng.integers(0, 3, (N, K))
    sim, p_r, p_l = rng.uniform(-0.2, 1, (N, K)), rng.random((N, K)), rng.random((N, K))
    ph_r, ph_l = rng.random((N, K)) < 0.3, rng.random((N, K)) < 0.3
    G, H, P = _loop_reference(sim, y_nb, p_r, p_l, ph_r, ph_l)
    np.testing.assert_allclose(gaze_evidence(sim, y_nb), G)
    np.testing.assert_allclose(hand_evidence(p_r, p_l, ph_r, ph_l, y_nb), H)
    np.testing.assert_allclose(prior_evidence(y_nb), P)
    # the library's per-neighbour loop (the speed baseline) agrees too, gaze from raw vectors
    hq, hn = rng.normal(size=(N, 5)), rng.normal(size=(N, K, 5))
    hn[0, 0] = 0.0  # a zero-norm neighbour vector
    s = gaze_similarity(hq, hn.reshape(N * K, 5), np.arange(N * K).reshape(N, K))
    Gv = gaze_evidence(s, y_nb)
    for n in range(N):
        g, h, p = evidence_loop(hq[n], hn[n], y_nb[n], p_r[n], p_l[n], ph_r[n], ph_l[n])
        np.testing.assert_allclose(g, Gv[n], atol=1e-12)
        np.testing.assert_allclose(h, H[n], atol=1e-12)
        np.testing.assert_allclose(p, P[n], atol=1e-12)


def test_exemplar_index_gathers_same_side_scores_and_mutes():
    # 3 train pedestrians; exemplars: (ped 0, right, phone), (ped 0, left), (ped 2, left, phone, muted)
    ex = ExemplarIndex.from_arrays([0, 0, 2], [0, 1, 1], [CELLPHONE, 0, CELLPHONE], 3,
                                   muted=[False, False, True])
    np.testing.assert_array_equal(ex.ped_exemplar, [[0, 1], [-1, -1], [-1, -1]])
    p = np.zeros((1, 2, 3))
    p[0, 0] = [0.7, 0.1, 0.9]   # right window
    p[0, 1] = [0.2, 0.8, 0.9]   # left window
    pr, pl, phr, phl = ex.gather(p, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(pr, [[0.7, 0, 0]])
    np.testing.assert_allclose(pl, [[0.8, 0, 0]])
    np.testing.assert_array_equal(phr, [[True, False, False]])
    np.testing.assert_array_equal(phl, [[False, False, False]])


# ------------------------------------------------------------------------- neighbours / CV
def test_k_larger_than_train_split_is_clamped():
    X = np.random.default_rng(0).random((6, 23))
    nb = PoseNeighbours().fit(X)
    with pytest.warns(UserWarning, match="exceeds"):
        d, i = nb.query(X[:2], 50)
    assert i.shape == (2, 6) and (i[:, 0] == [0, 1]).all()
    assert (np.sort(i, axis=1) == np.arange(6)).all()


@pytest.mark.parametrize("K", [1, 25, 100, 300])
def test_scan_of_few_queries_matches_the_kd_tree(K):
    rng = np.random.default_rng(3)
    X, Q = rng.random((300, 23)), rng.random((20, 23))
    nb = PoseNeighbours().fit(X)
    d_tree, i_tree = nb.query(Q, K)            # 20 queries: the tree
    for q in range(0, 20, 4):                  # 4 at a time: the scan
        d, i = nb.query(Q[q:q + 4], K)
        np.testing.assert_array_equal(i, i_tree[q:q + 4])
        np.testing.assert_allclose(d, d_tree[q:q + 4], rtol=1e-12, atol=1e-12)
    # the scan puts the lower row first among equal distances
    Xd = np.repeat(X[:5], 2, axis=0)
    d, i = PoseNeighbours().fit(Xd).query(Xd[:1], 2)
    assert i.tolist() == [[0, 1]] and d[0, 1] == 0


def _standin(n=240, n_test=0, seed=0):
    d = standin_cues(n, n_test, seed=seed)
    ex = ExemplarIndex.from_arrays(d["exemplar_ped"], d["exemplar_hand"], d["exemplar_object"], n, d["muted"])
    return d, ex


def test_cv_scores_never_use_own_fold():
    n = 240
    d, ex = _standin(n)
    X = pose_features(d["joints"][:n], d["boxes"][:n])
    y, H, p = d["y"][:n], d["gaze"][:n], d["p"][:n]
    folds = stratified_folds(y, 5, seed=1)
    cv = cv_score_vectors(X, y, H, ex, p, K=30, folds=folds)
    assert (folds[cv["idx"]] != folds[:, None]).all()
    # scrambling fold 0's labels and its members' exemplar scores (what fold 0 would
    # contribute as neighbours) leaves fold 0's own score vectors unchanged
    f0 = folds == 0
    y2, H2, p2 = y.copy(), H.copy(), p.copy()
    y2[f0] = (y2[f0] + 1) % 3
    own = np.isin(d["exemplar_ped"], np.flatnonzero(f0))
    p2[:, :, own] = np.random.default_rng(6).random(p2[:, :, own].shape)
    cv2 = cv_score_vectors(X, y2, H2, ex, p2, K=30, folds=folds)
    np.testing.assert_array_equal(cv2["scores"][f0], cv["scores"][f0])
    assert not np.allclose(cv2["scores"][~f0], cv["scores"][~f0])


def test_class_absent_from_a_fold_and_from_neighbours():
    n = 200
    d, ex = _standin(n)
    y = d["y"][:n].copy()
    y[y == 2] = 0
    y[:3] = 2  # only 3 phone calls: at least 2 of 5 folds lack the class
    X = pose_features(d["joints"][:n], d["boxes"][:n])
    with pytest.warns(UserWarning, match="fewer than 5"):
        folds = stratified_folds(y, 5, seed=0)
    cv = cv_score_vectors(X, y, d["gaze"][:n], ex, d["p"][:n], K=20, folds=folds)
    S = cv["scores"]
    assert np.isfinite(S).all()
    absent = ~(y[cv["idx"]] == 2).any(axis=1)
    assert absent.any()
    assert (S[absent][:, [2, 5, 8]] == 0).all()   # gaze, hand and prior of phone call are 0
    np.testing.assert_allclose(S[:, 6:].sum(1), 1.0)


def test_class_absent_from_train_split_is_never_predicted():
    rng = np.random.default_rng(0)
    S = rng.random((60, 9))
    y = (S[:, 0] > 0.5).astype(int)  # classes 0 and 1 only
    with pytest.warns(UserWarning, match="phone_call"):
        svm = LateFusionSVM().fit(S, y)
    dec = svm.decision_function(rng.random((20, 9)))
    assert np.isneginf(dec[:, 2]).all() and np.isfinite(dec[:, :2]).all()
    pr = svm.predict_proba(rng.random((20, 9)))
    np.testing.assert_allclose(pr.sum(1), 1.0)
    assert (pr[:, 2] == 0).all()


def test_fast_fusion_decision_equals_sklearn():
    rng = np.random.default_rng(1)
    S = rng.random((150, 9))
    y = rng.integers(0, 3, 150)
    for kernel, cues in (("rbf", "pose_hands_gaze"), ("linear", "pose_hands"), ("rbf", "hand_only")):
        svm = LateFusionSVM(cues=cues, kernel=kernel).fit(S, y)
        Q = rng.random((13, 9))
        Z = svm._z(Q)
        ref = np.stack([m.decision_function(Z) for m in svm.svms_], axis=1)
        np.testing.assert_allclose(svm.decision_function(Q), ref, atol=1e-9)
        pr = svm.predict_proba(Q)
        assert pr.shape == (13, 3) and np.allclose(pr.sum(1), 1) and (pr >= 0).all()


# ------------------------------------------------------------------------- whole classifier
def _fit_standin(n=300, n_test=150, K=40, seed=0, **kw):
    d = standin_cues(n, n_test, seed=seed)
    ex = {k: d[k] for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted")}
    tr = d["split"] == "train"
    clf = ActivityClassifier(K=K, **kw).fit(d["boxes"][tr], d["y"][tr], joints=d["joints"][tr],
                                            gaze_features=d["gaze"][tr], hand_scores=d["p"][tr], exemplars=ex)
    return clf, d, ~tr


def test_pipeline_classifies_structured_cues_well_above_chance():
    clf, d, te = _fit_standin()
    y = d["y"][te]
    pred = clf.predict_from_cues(d["joints"][te], d["boxes"][te], d["gaze"][te], d["p"][te])
    acc = metrics.overall_accuracy(y, pred)
    chance = np.bincount(y).max() / len(y)  # majority baseline
    assert acc > chance + 0.2, (acc, chance)
    assert (metrics.per_class_accuracy(y, pred) > 0.5).all()
    pr = clf.predict_proba_from_cues(d["joints"][te], d["boxes"][te], d["gaze"][te], d["p"][te])
    assert pr.shape == (te.sum(), 3) and np.allclose(pr.sum(1), 1)
    m = clf.refit_fusion(method="map")
    assert metrics.overall_accuracy(y, m.predict_from_cues(d["joints"][te], d["boxes"][te], d["gaze"][te],
                                                           d["p"][te])) > chance


def test_pipeline_is_deterministic_and_round_trips(tmp_path):
    a, d, te = _fit_standin(seed=2)
    b, _, _ = _fit_standin(seed=2)
    np.testing.assert_array_equal(a.train_scores_, b.train_scores_)
    a.save(tmp_path / "clf.pkl")
    c = ActivityClassifier.load(tmp_path / "clf.pkl")
    args = (d["joints"][te], d["boxes"][te], d["gaze"][te], d["p"][te])
    np.testing.assert_array_equal(c.predict_proba_from_cues(*args), a.predict_proba_from_cues(*args))


class _FakeEnsemble:
    """Scores looked up from a fixed (N, 2, E) matrix, the way ExemplarSVMEnsemble.score answers."""

    def __init__(self, p):
        self.p, self.calls = p, []

    def score(self, images, joints, boxes, exemplars=None):
        rows = np.asarray(images)  # the tests pass row numbers as "images"
        sel = np.arange(self.p.shape[2]) if exemplars is None else np.asarray(exemplars)
        self.calls.append(len(sel))
        return self.p[rows][:, :, sel]


def test_hand_scores_from_ensemble_run_only_the_neighbours_exemplars():
    clf, d, te = _fit_standin()
    rows = np.flatnonzero(te)
    fake = _FakeEnsemble(d["p"])
    args = (d["joints"][te], d["boxes"][te], d["gaze"][te])
    t_arr = clf.cue_terms(*args, d["p"][te])
    t_fn = clf.cue_terms(*args, ensemble_hand_scores(fake, rows, d["joints"][te], d["boxes"][te]))
    np.testing.assert_allclose(t_fn["scores"], t_arr["scores"])
    one = clf.cue_terms(d["joints"][rows[:1]], d["boxes"][rows[:1]], d["gaze"][rows[:1]],
                        ensemble_hand_scores(fake, rows[:1], d["joints"][rows[:1]], d["boxes"][rows[:1]]))
    assert fake.calls[-1] <= 2 * clf.K_
    np.testing.assert_allclose(one["scores"], t_arr["scores"][:1])


def test_join_by_ids():
    ids = np.array(["a", "b", "c"])
    art = np.array(["c", "a", "b", "z"])
    np.testing.assert_array_equal(art[join_by_ids(ids, art, "x")], ids)
    with pytest.raises(KeyError, match="'q'"):
        join_by_ids(np.array(["a", "q"]), art, "x")


def test_reused_hand_term_gives_the_same_decision():
    clf, d, te = _fit_standin()
    args = (d["joints"][te], d["boxes"][te], d["gaze"][te])
    t = clf.cue_terms(*args, d["p"][te])
    again = clf.predict_from_cues(*args, hand_term=t["hand"])
    np.testing.assert_array_equal(again, clf.decide(t))


def test_fusion_class_weight_chosen_on_train_scores_only():
    rng = np.random.default_rng(4)
    S = rng.random((120, 9))
    y = np.where(S[:, 0] + 0.3 * rng.random(120) > 0.9, 1, 0)
    y[S[:, 8] > 0.85] = 2
    auto = LateFusionSVM(probability=False).fit(S, y)
    assert auto.class_weight_ in (None, "balanced")
    assert set(auto.cv_score_) == {"rbf/None", "rbf/balanced"}
    assert auto.cv_score_[f"rbf/{auto.class_weight_}"] == max(auto.cv_score_.values())
    fixed = LateFusionSVM(class_weight=auto.class_weight_, probability=False).fit(S, y)
    Q = rng.random((10, 9))
    np.testing.assert_allclose(auto.decision_function(Q), fixed.decision_function(Q))


def test_fusion_kernel_chosen_by_cross_validation():
    rng = np.random.default_rng(1)
    # classes as rings round a centre: no linear boundary separates them
    S = rng.random((150, 9))
    r = np.hypot(S[:, 0] - 0.5, S[:, 1] - 0.5)
    y = np.where(r < 0.2, 1, np.where(r > 0.4, 2, 0))
    ring = LateFusionSVM(kernel="cv", probability=False).fit(S, y)
    assert ring.kernel_ == "rbf"
    assert ring.cv_score_["rbf/None"] > ring.cv_score_["linear/None"] + 0.1
    # a noisy threshold on a sum of six scores: linear, and the RBF kernel fits the noise
    S = rng.random((150, 9))
    z = S[:, :6].sum(1) + rng.normal(0, 0.5, 150)
    y = np.digitize(z, np.percentile(z, [60, 80]))
    lin = LateFusionSVM(kernel="cv", probability=False).fit(S, y)
    assert lin.kernel_ == "linear"
    assert set(lin.cv_score_) == {"rbf/None", "rbf/balanced", "linear/None", "linear/balanced"}
    assert lin.cv_score_[f"linear/{lin.class_weight_}"] == max(lin.cv_score_.values())
    fixed = LateFusionSVM(kernel="linear", class_weight=lin.class_weight_, probability=False).fit(S, y)
    Q = rng.random((10, 9))
    np.testing.assert_allclose(lin.decision_function(Q), fixed.decision_function(Q))
    # a fixed kernel is kept as given
    assert LateFusionSVM(kernel="linear", probability=False).fit(S, y).kernel_ == "linear"


# ------------------------------------------------------------------------- annotated-joint diagnosis
def _diagnosis_cues(n=300, n_test=150, seed=0):
    """Stand-in cues in the layout of ``load_stage_cues``: the clean stand-in poses play the
    annotated joints, and the 'estimated' ones swap the arms of half the pedestrians for
    another pedestrian's (gross pose errors, as a pose network makes them)."""
    from types import SimpleNamespace

    d = standin_cues(n, n_test, seed=seed)
    rng = np.random.default_rng(seed + 1)
    est = d["joints"].copy()
    bad = rng.random(len(est)) < 0.5
    donor = rng.permutation(len(est))
    rel = (d["joints"] - d["boxes"][:, None, :2]) / d["boxes"][:, None, 2:]
    est[bad, 2:] = (d["boxes"][bad, None, :2] + rel[donor[bad], 2:] * d["boxes"][bad, None, 2:])
    cues = {"split": d["split"], "activity": d["y"], "boxes": d["boxes"], "ids": np.arange(len(est)).astype(str),
            "joints": est, "p": d["p"], "gaze": d["gaze"],
            "exemplars": {k: d[k] for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted")},
            "dataset": SimpleNamespace(joints=d["joints"])}
    return cues, d


def test_annotated_joints_fill_missing_annotations_with_estimates():
    from pedphone_lib.classify.diagnosis import annotated_joints

    cues, d = _diagnosis_cues(n=40, n_test=10)
    gt = d["joints"].copy()
    gt[3, 4] = np.nan
    gt[7, :2] = np.nan
    cues["dataset"].joints = gt
    j, n_filled = annotated_joints(cues)
    assert n_filled == 3 and np.isfinite(j).all()
    np.testing.assert_array_equal(j[3, 4], cues["joints"][3, 4])
    np.testing.assert_array_equal(j[7, :2], cues["joints"][7, :2])
    np.testing.assert_array_equal(j[0], d["joints"][0])


def test_cue_source_rows_recover_what_pose_errors_cost():
    from pedphone_lib.classify.diagnosis import cue_source_rows

    cues, d = _diagnosis_cues()
    rng = np.random.default_rng(5)  # hand and gaze cues without information: only the pose decides
    cues["p"], cues["gaze"] = rng.random(cues["p"].shape), rng.random(cues["gaze"].shape)
    alt = {"joints": d["joints"], "p": cues["p"], "gaze": cues["gaze"]}
    rows, fitted = cue_source_rows(cues, alt, K=40, swaps=((), ("pose",)))
    assert [r[:3] for r in rows] == [["estimated"] * 3, ["annotated", "estimated", "estimated"]]
    # the first row is the plain classifier on the estimated cues
    tr, te = cues["split"] == "train", cues["split"] == "test"
    clf = ActivityClassifier(K=40).fit(cues["boxes"][tr], d["y"][tr], joints=cues["joints"][tr],
                                       gaze_features=cues["gaze"][tr], hand_scores=cues["p"][tr],
                                       exemplars=cues["exemplars"], ids=cues["ids"][tr])
    pred = clf.predict_from_cues(cues["joints"][te], cues["boxes"][te], cues["gaze"][te], cues["p"][te])
    assert rows[0][-1] == pytest.approx(metrics.overall_accuracy(d["y"][te], pred))
    # half the arms wrong costs accuracy, and the annotated poses win it back
    assert rows[1][-1] > rows[0][-1] + 0.1, rows
    clf_gt, terms = fitted[("pose",)]
    assert terms["scores"].shape == (te.sum(), 9)
    # a swap given as already fitted is not refitted, and gives the same row
    again, _ = cue_source_rows(cues, alt, K=40, swaps=((), ("pose",)), known={("pose",): fitted[("pose",)]})
    assert again == rows
    with pytest.raises(ValueError, match="unknown cue source"):
        cue_source_rows(cues, alt, K=40, swaps=(("wrists",),))


# ------------------------------------------------------------------------- uncertainty of accuracies
def test_wilson_interval_on_hand_made_counts():
    lo, hi = metrics.wilson_interval(50, 100)
    # textbook value for 50/100 at 95 %: 0.4038 .. 0.5962
    assert lo == pytest.approx(0.40383, abs=1e-4) and hi == pytest.approx(0.59617, abs=1e-4)
    lo, hi = metrics.wilson_interval(0, 20)
    assert lo == 0.0 and 0.0 < hi < 0.2          # stays inside [0, 1] at the edge
    lo, hi = metrics.wilson_interval(20, 20)
    assert hi == 1.0 and 0.8 < lo < 1.0
    a, b = metrics.wilson_interval(79, 100, level=0.5), metrics.wilson_interval(79, 100, level=0.99)
    assert b[0] < a[0] < 0.79 < a[1] < b[1]      # a higher level gives a wider interval
    assert all(np.isnan(metrics.wilson_interval(0, 0)))
    with pytest.raises(ValueError, match="0 <= k <= n"):
        metrics.wilson_interval(5, 3)


def test_mcnemar_exact_counts_only_disagreements():
    y = np.zeros(30, int)
    a = y.copy()
    b = y.copy()
    b[:6] = 1                     # b wrong on 6 pedestrians where a is right
    a[10:12] = 2                  # a wrong on 2 where b is right
    a[20:25] = b[20:25] = 1       # both wrong on 5: they do not count
    r = metrics.mcnemar_exact(y, a, b)
    assert (r["a_only"], r["b_only"]) == (6, 2)
    # 2 * P[Bin(8, 1/2) <= 2] = 2 * (1 + 8 + 28) / 256
    assert r["p_value"] == pytest.approx(2 * 37 / 256)
    assert r["diff"] == pytest.approx((6 - 2) / 30)
    assert metrics.mcnemar_exact(y, a, a)["p_value"] == 1.0
    assert metrics.mcnemar_exact(y, b, a)["p_value"] == pytest.approx(r["p_value"])
    with pytest.raises(ValueError, match="equal 1-d shapes"):
        metrics.mcnemar_exact(y, a[:-1], b)


def test_paired_comparison_joins_the_intervals_and_the_test():
    y = np.zeros(30, int)
    a, b = y.copy(), y.copy()
    b[:6] = 1
    a[10:12] = 2
    r = metrics.paired_comparison(y, a, b)
    assert r["acc_a"] == pytest.approx(28 / 30) and r["acc_b"] == pytest.approx(24 / 30)
    assert r["ci_a"] == metrics.wilson_interval(28, 30) and r["ci_b"] == metrics.wilson_interval(24, 30)
    assert (r["a_only"], r["b_only"]) == (6, 2)
    assert r["p_value"] == pytest.approx(2 * 37 / 256)


def test_balanced_accuracy_is_the_mean_recall_of_present_classes():
    y = np.array([0, 0, 0, 0, 1, 1])
    p = np.array([0, 0, 0, 1, 1, 0])
    assert metrics.balanced_accuracy(y, p) == pytest.approx((3 / 4 + 1 / 2) / 2)


def test_bootstrap_balanced_difference_on_hand_made_predictions():
    y = np.repeat([0, 1, 2], [60, 20, 20])
    same = metrics.bootstrap_balanced_difference(y, y, y, n_boot=200)
    assert same["diff"] == 0 and same["ci"] == (0.0, 0.0) and same["share_not_better"] == 1.0
    rng = np.random.default_rng(3)
    chance = rng.integers(0, 3, len(y))
    r = metrics.bootstrap_balanced_difference(y, y, chance, n_boot=500, seed=1)
    assert r["diff"] == pytest.approx(1 - metrics.balanced_accuracy(y, chance))
    assert 0 < r["ci"][0] < r["diff"] < r["ci"][1] and r["share_not_better"] == 0.0
    # one wrong "texting" out of 20 against perfect: a small difference whose interval holds 0
    a = y.copy()
    a[60] = 0
    r = metrics.bootstrap_balanced_difference(y, a, y, n_boot=500, seed=1)
    assert r["diff"] == pytest.approx(-1 / 60) and r["ci"][0] < 0 <= r["ci"][1] and r["share_not_better"] == 1.0
    assert metrics.bootstrap_balanced_difference(y, y, chance, seed=4) == \
        metrics.bootstrap_balanced_difference(y, y, chance, seed=4)
    with pytest.raises(ValueError, match="equal non-empty"):
        metrics.bootstrap_balanced_difference(y, y[:-1], y)


def test_annotated_or_estimated_takes_the_estimate_only_where_the_annotation_is_missing():
    from pedphone_lib.classify.diagnosis import annotated_or_estimated

    gt = np.arange(2 * 3 * 2, dtype=float).reshape(2, 3, 2)
    est = -np.ones_like(gt)
    gt[0, 1, 1] = np.nan                      # one coordinate missing: the whole joint is filled
    gt[1, 2] = np.nan
    out, n = annotated_or_estimated(gt, est)
    assert n == 2
    assert (out[0, 1] == -1).all() and (out[1, 2] == -1).all()
    assert np.array_equal(out[0, 0], gt[0, 0]) and np.isfinite(out).all()
    with pytest.raises(ValueError, match="differ in shape"):
        annotated_or_estimated(gt, est[:, :2])


# ------------------------------------------------------------------------- scikit-learn conventions
def test_classifier_follows_the_estimator_conventions():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    bad = ActivityClassifier(method="vote", K="many")           # the constructor only stores
    assert bad.get_params()["method"] == "vote" and bad.K == "many"
    with pytest.raises(ValueError, match="method must be one of"):
        _fit_standin(n=60, n_test=0, method="vote")
    with pytest.raises(NotFittedError, match="ActivityClassifier is not fitted"):
        ActivityClassifier().decide({"scores": np.zeros((1, 9))})
    clf, d, te = _fit_standin(n=200, n_test=60, K=20)
    other = clone(clf).set_params(cues="pose_only", C=3.0)
    assert other.get_params()["cues"] == "pose_only" and other.C == 3.0 and other.K == 20
    assert not hasattr(other, "fusion_") and not hasattr(other, "train_scores_")
    assert clf.get_params()["cues"] == "pose_hands_gaze"     # the original is untouched
    with pytest.raises(NotFittedError):
        other.predict_from_cues(d["joints"][te], d["boxes"][te], d["gaze"][te], d["p"][te])


def test_refit_fusion_equals_a_clone_fitted_from_scratch():
    from sklearn.base import clone

    clf, d, te = _fit_standin(n=200, n_test=60, K=20)
    tr = d["split"] == "train"
    ex = {k: d[k] for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted")}
    args = (d["joints"][te], d["boxes"][te], d["gaze"][te], d["p"][te])
    for params in ({"cues": "pose_hands"}, {"method": "map"}, {"cues": "hand_only", "probability": False}):
        quick = clf.refit_fusion(**params)
        full = clone(clf).set_params(**params).fit(d["boxes"][tr], d["y"][tr], joints=d["joints"][tr],
                                                   gaze_features=d["gaze"][tr], hand_scores=d["p"][tr],
                                                   exemplars=ex)
        np.testing.assert_array_equal(quick.train_scores_, full.train_scores_)
        np.testing.assert_array_equal(quick.predict_from_cues(*args), full.predict_from_cues(*args))
        assert quick.get_params() == full.get_params()
    assert clf.refit_fusion(method="map").fusion_ is None
    with pytest.raises(ValueError, match="change the train score vectors"):
        clf.refit_fusion(K=5)


def test_classifier_file_holds_exactly_its_parameters_and_fitted_attributes(tmp_path):
    import zipfile

    from pedphone_lib.classify.pipeline import FITTED_ATTRIBUTES
    from pedphone_lib.classify.storage import CLASSIFIER_FORMAT
    from pedphone_lib.io import load_state, save_state

    clf, d, te = _fit_standin(n=200, n_test=60, K=20, cues="pose_hands")
    path = clf.save(tmp_path / "clf.npz", made_from="abc")
    back = ActivityClassifier.load(path)
    assert back.get_params() == clf.get_params() and back.made_from_ == "abc"
    args = (d["joints"][te], d["boxes"][te], d["gaze"][te], d["p"][te])
    np.testing.assert_array_equal(back.predict_proba_from_cues(*args), clf.predict_proba_from_cues(*args))
    np.testing.assert_array_equal(back.predict_from_cues(*args), clf.predict_from_cues(*args))
    assert all(hasattr(back, k) for k in FITTED_ATTRIBUTES)
    # the file is an .npz of numbers and text only
    with zipfile.ZipFile(path) as z:
        assert all(n.endswith(".npy") for n in z.namelist())
    meta, arrays = load_state(path, CLASSIFIER_FORMAT, "ActivityClassifier")
    for change, match in ((("arrays", "extra_"), "unknown key.*extra_"), (("drop", "y_"), "lacks key.*y_"),
                          (("params", "nonsense"), "unknown key.*nonsense"), (("K", "abc"), "K must be an integer")):
        m, a = json.loads(json.dumps(meta)), dict(arrays)
        if change[0] == "arrays":
            a[change[1]] = np.zeros(3)
        elif change[0] == "drop":
            del a[change[1]]
        elif change[0] == "params":
            m["params"][change[1]] = 1
        else:
            m["params"]["K"] = change[1]
        save_state(tmp_path / "bad.npz", m, a)
        with pytest.raises(ValueError, match=f"bad.npz.*{match}"):
            ActivityClassifier.load(tmp_path / "bad.npz")


def test_classifier_files_that_could_run_code_are_refused_unread(tmp_path):
    """A pickle (the old format, or any payload) and an .npz member holding a pickled
    object are refused without being unpickled: the payload never runs."""
    import pickle

    from payloads import Payload, swap_npz_member

    Payload.marker = tmp_path / "ran"
    clf, _, _ = _fit_standin(n=80, n_test=0, K=10, cues="pose_hands")
    (tmp_path / "old.npz").write_bytes(pickle.dumps({"K": Payload()}))
    with pytest.raises(ValueError, match="old.npz: not a readable ActivityClassifier file .*pickle"):
        ActivityClassifier.load(tmp_path / "old.npz")
    swap_npz_member(clf.save(tmp_path / "good.npz"), tmp_path / "swapped.npz", "y_.npy")
    with pytest.raises(ValueError, match="swapped.npz"):
        ActivityClassifier.load(tmp_path / "swapped.npz")
    assert not Payload.marker.exists()


def test_fit_caveats_are_returned_and_warned_unless_quiet():
    import warnings

    with pytest.warns(UserWarning, match="exceeds the train pedestrians"):
        loud, _, _ = _fit_standin(n=40, n_test=0, K=100)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                                   # nothing is warned
        quiet, _, _ = _fit_standin(n=40, n_test=0, K=100, quiet=True)
    assert any("exceeds the train pedestrians" in n for n in quiet.fit_notes_)
    assert quiet.fit_notes_ == loud.fit_notes_
    np.testing.assert_array_equal(quiet.train_scores_, loud.train_scores_)


def test_late_fusion_svm_is_a_scikit_learn_classifier():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    rng = np.random.default_rng(0)
    S, y = rng.random((90, 9)), rng.integers(0, 3, 90)
    S[np.arange(90), y] += 1.0
    svm = LateFusionSVM(cues="pose_hands_gaze", kernel="linear").fit(S, y)
    assert list(svm.classes_) == [0, 1, 2] and svm.score(S, y) > 0.6
    again = clone(svm).set_params(kernel="rbf")
    with pytest.raises(NotFittedError):
        again.predict(S)
    with pytest.raises(ValueError, match="cv_scoring"):
        LateFusionSVM(cv_scoring="f1").fit(S, y)
