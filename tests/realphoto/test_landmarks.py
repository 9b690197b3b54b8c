"""The landmark step (realphoto/landmarks.py) and its cue (realphoto/landmark_cues.py).

Most tests run without mediapipe (the mapping, the hand slots, the cache with stand-in
models, the features, the classifier and its prior correction); the ones that run the models
skip with the reason where mediapipe is not installed (Python 3.13 has no wheel)."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from pedphone_lib import paths
from pedphone_lib.constants import J, JOINTS
from pedphone_lib.realphoto import landmark_cues as cues
from pedphone_lib.realphoto import landmarks as L

from fake_landmarks import _FakeModels, untrained_upstream

AVAILABLE, WHY = L.available()
needs_mediapipe = pytest.mark.skipif(not AVAILABLE, reason=f"landmark models unavailable: {WHY}")


def _pose(n=1):
    """A frontal upper body (px): nose at (100, 50), shoulders 40 px apart, visible."""
    pose = np.full((n, L.N_POSE, 2), np.nan)
    pts = {"nose": (100, 50), "left_eye": (106, 44), "right_eye": (94, 44), "left_ear": (112, 48),
           "right_ear": (88, 48), "mouth_left": (104, 58), "mouth_right": (96, 58),
           "left_shoulder": (120, 80), "right_shoulder": (80, 80), "left_elbow": (125, 110),
           "right_elbow": (75, 110), "left_wrist": (125, 140), "right_wrist": (90, 60)}
    for k, v in pts.items():
        pose[:, L.P[k]] = v
    vis = np.where(np.isfinite(pose).all(-1), 0.9, np.nan)
    return pose, vis


# ------------------------------------------------------------------ joint mapping, hand slots
def test_joint_mapping_makes_head_and_neck_and_takes_the_sides_as_they_are():
    pose, vis = _pose()
    joints, jvis = L.to_paper_joints(pose, vis)
    assert joints.shape == (1, len(JOINTS), 2) and jvis.shape == (1, len(JOINTS))
    face = pose[0, [L.P[k] for k in L.HEAD_POINTS]]
    np.testing.assert_allclose(joints[0, J["head"]], face.mean(0))
    np.testing.assert_allclose(joints[0, J["neck"]], (100, 80))
    np.testing.assert_allclose(joints[0, J["r_wrist"]], (90, 60))      # the person's right: BlazePose's right
    np.testing.assert_allclose(joints[0, J["l_elbow"]], (125, 110))
    assert np.all(jvis == 0.9)


def test_joint_mapping_drops_unseen_points_as_nan():
    pose, vis = _pose()
    vis[0, L.P["left_shoulder"]] = 0.2          # below min_visibility: missing, so is the neck
    vis[0, [L.P["nose"], L.P["left_eye"], L.P["right_eye"]]] = 0.1
    joints, jvis = L.to_paper_joints(pose[0], vis[0], min_visibility=0.5)   # one row in, one row out
    assert joints.shape == (8, 2)
    assert np.isnan(joints[J["l_shoulder"]]).all() and np.isnan(joints[J["neck"]]).all()
    assert np.isnan(jvis[J["neck"]]) and np.isfinite(jvis[J["r_shoulder"]])
    np.testing.assert_allclose(joints[J["head"]], pose[0, [L.P["left_ear"], L.P["right_ear"]]].mean(0))
    # no pose at all: every joint NaN
    none, nvis = L.to_paper_joints(np.full((2, 33, 2), np.nan), np.full((2, 33), np.nan))
    assert np.isnan(none).all() and np.isnan(nvis).all()
    with pytest.raises(L.LandmarkError, match=r"pose must be \(N, 33, 2\)"):
        L.to_paper_joints(np.zeros((1, 17, 2)), np.zeros((1, 17)))


def test_hands_go_to_the_nearer_pose_wrist_else_to_the_mirrored_label():
    wrists = np.array([[10.0, 10.0], [100.0, 10.0]])              # right, left
    assert L.assign_hands(np.array([[98, 12]]), ["Right"], wrists) == [1]
    assert L.assign_hands(np.array([[98, 12], [12, 9]]), ["Left", "Left"], wrists) == [1, 0]
    # no pose: the label, which assumes a mirrored photo ("Left" = the person's right); a clash takes the free slot
    assert L.assign_hands(np.array([[0, 0]]), ["Left"], None) == [0]
    assert L.assign_hands(np.array([[0, 0], [5, 5]]), ["Right", "Right"], np.full((2, 2), np.nan)) == [1, 0]
    assert L.assign_hands(np.zeros((0, 2)), [], wrists) == []


def test_crop_region_adds_the_margin_and_stays_in_the_image():
    assert L.crop_region([10, 20, 100, 50], (200, 300, 3), 0.1) == (0, 15, 120, 75)
    assert L.crop_region([250, 150, 100, 100], (200, 300, 3), 0.15) == (235, 135, 300, 200)


def test_settings_refuse_what_would_download_or_is_unknown():
    assert L.check_settings(None) == L.SETTINGS
    with pytest.raises(L.LandmarkError, match="pose_model_complexity must be 1.*download"):
        L.check_settings({"pose_model_complexity": 2})
    with pytest.raises(L.LandmarkError, match=r"unknown fields \['marg'\]"):
        L.check_settings({"marg": 0.1})
    with pytest.raises(L.LandmarkError, match="margin"):
        L.check_settings({"margin": -1})


# ------------------------------------------------------------------ keys and the cache
def test_keys_follow_the_photo_bytes_the_box_and_the_settings(tmp_path):
    a, b = tmp_path / "a.jpg", tmp_path / "b.jpg"
    a.write_bytes(b"one")
    b.write_bytes(b"two")
    st = L.check_settings(None)
    ka, kb = L.photo_key(a), L.photo_key(b)
    assert ka != kb and ka == L.photo_key(a)
    img = np.zeros((4, 5, 3), np.uint8)
    assert L.photo_key(img) == L.photo_key(img.copy()) != L.photo_key(img[:, :4])
    box = [1, 2, 30, 40]
    assert L.row_key(ka, box, st) == L.row_key(ka, [1.001, 2, 30, 40], st)   # boxes to 0.01 px
    assert L.row_key(ka, box, st) != L.row_key(ka, [1, 2, 31, 40], st)
    assert L.row_key(ka, box, st) != L.row_key(ka, box, {**st, "margin": 0.2})
    with pytest.raises(L.LandmarkError, match="does not exist"):
        L.photo_key(tmp_path / "missing.jpg")


def test_cache_reuses_rows_whose_key_is_unchanged_and_recomputes_the_rest(tmp_path, monkeypatch):
    monkeypatch.setattr(L, "_Models", _FakeModels)
    rng = np.random.default_rng(0)
    images = [rng.integers(0, 255, (60, 80, 3), dtype=np.uint8) for _ in range(3)]
    boxes = np.array([[10, 10, 30, 40], [0, 0, 80, 60], [5, 5, 20, 20]], float)
    cache = tmp_path / "lm.npz"
    said = []
    _FakeModels.runs = 0
    first = L.detect(images, boxes, cache=cache, log=said.append)
    assert _FakeModels.runs == 3 and cache.is_file()
    assert first.pose.shape == (3, 33, 2) and first.hands.shape == (3, 2, 21, 2) and first.crop.shape == (3, 4)
    assert np.isnan(first.hands[:, 1]).all() and np.isnan(first.hand_score[:, 1]).all()
    again = L.detect(images, boxes, cache=cache, log=said.append)
    assert _FakeModels.runs == 3 and "3 of 3 boxes unchanged" in said[-1]
    for k, v in first.arrays().items():
        if k != "seconds":
            np.testing.assert_array_equal(v, getattr(again, k))
    boxes2 = boxes.copy()
    boxes2[1, 2] = 70
    L.detect(images, boxes2, cache=cache, log=said.append)
    assert _FakeModels.runs == 4                               # only the changed box
    L.detect(images, boxes2, settings={"margin": 0.3}, cache=cache, log=said.append)
    assert _FakeModels.runs == 7                               # other settings: every row
    cache.write_bytes(b"damaged")
    L.detect(images, boxes2, settings={"margin": 0.3}, cache=cache, log=said.append)
    assert _FakeModels.runs == 10 and L.detect(images, boxes2, settings={"margin": 0.3}, cache=cache).pose.shape
    assert _FakeModels.runs == 10
    with np.load(cache, allow_pickle=False) as z:               # npz without pickles
        assert "keys" in z.files and z["keys"].dtype.kind == "U"


def test_detect_names_bad_boxes():
    with pytest.raises(L.LandmarkError, match=r"boxes must be \(2, 4\)"):
        L.detect([np.zeros((5, 5, 3), np.uint8)] * 2, np.zeros((3, 4)))
    with pytest.raises(L.LandmarkError, match="box 0"):
        L.detect([np.zeros((5, 5, 3), np.uint8)], np.array([[0, 0, 0, 4.0]]))


def test_available_gives_a_reason_when_false():
    ok, why = L.available()
    assert isinstance(ok, bool) and (ok or "mediapipe" in why)
    err = ModuleNotFoundError("No module named 'mediapipe'")
    assert "not available here" in L.unavailable_reason(err, (3, 13, 0))
    assert "no wheel for Python 3.13" in L.unavailable_reason(err, (3, 13, 0))
    assert "environment-landmarks.lock" in L.unavailable_reason(err, (3, 12, 1))


def test_require_raises_with_the_reason(monkeypatch):
    monkeypatch.setattr(L, "available", lambda: (False, "no wheel here"))
    with pytest.raises(L.LandmarksUnavailable, match="no wheel here"):
        L.require()
    with pytest.raises(L.LandmarksUnavailable, match="no wheel here"):      # a row to compute needs the models
        L.detect([np.zeros((8, 8, 3), np.uint8)], np.array([[0, 0, 4, 4.0]]))


# ------------------------------------------------------------------ the models themselves
@needs_mediapipe
def test_models_find_nothing_on_a_blank_image_and_say_so_with_nan():
    lm = L.detect([np.full((120, 80, 3), 127, np.uint8)], np.array([[10, 10, 60, 100.0]]))
    assert not lm.pose_found[0] and not lm.hand_found.any()
    assert np.isnan(lm.pose).all() and np.isnan(lm.hands).all() and np.isnan(lm.joints()[0]).all()


STANFORD = paths.stanford40_dir()


@needs_mediapipe
@pytest.mark.skipif(not (STANFORD / "JPEGImages").is_dir(), reason="Stanford 40 photos not present")
def test_models_on_real_photos_are_deterministic_and_cached(tmp_path):
    from pedphone_lib.data.stanford40 import load_stanford40

    ds = load_stanford40(STANFORD, classes=["phoning", "texting_message"], check_images=False, max_per_class=2)
    lm = L.detect(list(ds.image_paths), ds.boxes, cache=tmp_path / "lm.npz", log=lambda s: None)
    assert lm.pose_found.mean() >= 0.5                # people photos: the body model finds most
    joints, jvis = lm.joints()
    found = lm.pose_found
    assert np.isfinite(joints[found][:, J["neck"]]).all()
    assert np.isnan(lm.pose[~found]).all()
    # hands lie near the crop, points in image pixels
    h = lm.hands[lm.hand_found]
    x, y, w, ht = lm.crop[np.nonzero(lm.hand_found)[0]].T
    assert np.all(np.nanmedian(h[..., 0], 1) > x - w) and np.all(np.nanmedian(h[..., 1], 1) > y - ht)
    again = L.detect(list(ds.image_paths), ds.boxes, log=lambda s: None)    # no cache: computed afresh
    for k in ("pose", "pose_vis", "hands", "hand_score", "hand_found", "hand_from", "crop", "keys"):
        np.testing.assert_array_equal(getattr(lm, k), getattr(again, k))


# ------------------------------------------------------------------ features and the classifier
def _landmarks(n=2):
    lm = L.empty(n)
    pose, vis = _pose(n)
    lm.pose[0], lm.pose_vis[0], lm.pose_found[0] = pose[0], vis[0], True
    hand = np.stack([np.linspace(0, 20, L.N_HAND) + 90, np.linspace(0, 30, L.N_HAND) + 40], 1)
    for i in range(n):                                # a hand in every row, a pose in row 0 only
        lm.hands[i, 0], lm.hand_found[i, 0], lm.hand_score[i, 0] = hand, True, 0.9
    return lm


def test_hand_centres_are_the_palm_means_and_nan_where_no_hand():
    lm = _landmarks(2)
    c = lm.hand_centres()
    assert c.shape == (2, 2, 2) and np.isnan(c[:, 1]).all()
    np.testing.assert_allclose(c[0, 0], lm.hands[0, 0, list(L.PALM_POINTS)].mean(0))


def test_features_have_their_names_and_nan_where_there_is_no_pose():
    lm = _landmarks(2)
    boxes = np.array([[50, 20, 100, 200], [50, 20, 100, 200]], float)
    X = cues.landmark_features(lm, boxes)
    names = cues.feature_names()
    assert X.shape == (2, len(names)) and len(set(names)) == len(names)
    col = {n: i for i, n in enumerate(names)}
    assert X[0, col["nose_x"]] == 0 and X[0, col["right_wrist_x"]] == pytest.approx(-10 / 40)
    assert X[0, col["right_wrist_to_mouth"]] == pytest.approx(np.hypot(10, 2) / 40)
    assert np.isnan(X[1, col["nose_x"]]) and np.isnan(X[1, col["right_hand_x"]])       # no pose: no place
    for k in ("right_hand_openness", "right_hand_curl_index", "right_hand_thumb_index_gap", "right_hand_dir_y"):
        assert np.isfinite(X[:, col[k]]).all()                                         # the shape needs no pose
    assert np.isnan(X[:, col["left_hand_openness"]]).all() and (X[:, col["left_hand_found"]] == 0).all()
    assert X[0, col["right_hand_curl_index"]] == pytest.approx(1.0)                    # points on a line: straight
    with pytest.raises(cues.LandmarkCueError, match=r"boxes must be \(2, 4\)"):
        cues.landmark_features(lm, boxes[:1])


def test_prior_correction_on_a_hand_made_case():
    # classes: drinking (none), phoning (call), reading (none), texting (texting); trained with
    # none holding half the weight, so its summed probability is divided by 0.5, the others by 0.25
    p = np.array([[0.2, 0.3, 0.2, 0.3], [0.7, 0.1, 0.1, 0.1]])
    out = cues.to_activities(p, [0, 2, 0, 1], [0.5, 0.25, 0.25])
    np.testing.assert_allclose(out[0], np.array([0.8, 1.2, 1.2]) / 3.2)
    np.testing.assert_allclose(out[1], np.array([1.6, 0.4, 0.4]) / 2.4)
    np.testing.assert_allclose(cues.activity_prior([0, 0, 0, 0, 0, 0, 1, 2]), [0.75, 0.125, 0.125])
    with pytest.raises(cues.LandmarkCueError, match="expected"):
        cues.to_activities(p, [0, 1], [0.5, 0.25, 0.25])


def _toy(seed=0, per_class=30):
    classes = ["texting_message", "phoning", "drinking", "reading", "walking_the_dog", "smoking",
               "taking_photos", "holding_an_umbrella"]
    act = {"texting_message": 1, "phoning": 2}
    rng = np.random.default_rng(seed)
    source = np.repeat(classes, per_class)
    X = rng.normal(size=(len(source), 6)) + np.repeat(np.eye(8, 6) * 3, per_class, axis=0)
    X[rng.random(X.shape) < 0.1] = np.nan
    return X, source, np.array([act.get(c, 0) for c in source])


@pytest.mark.parametrize("model", cues.MODELS)
def test_classifier_learns_source_classes_sums_them_and_is_deterministic(model):
    X, source, y = _toy()
    clf = cues.LandmarkCueClassifier(model=model, labels="source", seed=3, max_iter=30).fit(X, source, y)
    assert len(clf.classes_) == 8 and list(clf.prior_) == pytest.approx([0.75, 0.125, 0.125])
    p = clf.predict_proba(X)
    assert p.shape == (len(X), 3) and np.allclose(p.sum(1), 1)
    assert (clf.predict(X) == y).mean() > 0.6
    again = clone(clf).fit(X, source, y)
    np.testing.assert_array_equal(again.predict_proba(X), p)
    three = cues.LandmarkCueClassifier(model=model, labels="activity", max_iter=30).fit(X, source, y)
    assert len(three.classes_) == 3 and list(three.prior_) == pytest.approx([1 / 3] * 3)
    X[:, 2] = np.nan                  # a column never seen in training is held constant, not refused
    assert clone(clf).fit(X, source, y).predict_proba(X).shape == (len(X), 3)


def test_classifier_refuses_a_source_class_of_two_activities_and_bad_settings():
    X, source, y = _toy(per_class=5)
    y = y.copy()
    y[0] = 2
    with pytest.raises(cues.LandmarkCueError, match="'texting_message' has rows of several activities"):
        cues.LandmarkCueClassifier().fit(X, source, y)
    with pytest.raises(cues.LandmarkCueError, match="model 'svm'"):
        cues.LandmarkCueClassifier(model="svm").fit(*_toy(per_class=5))


def test_cross_validation_scores_every_fold_row_once_and_never_the_train_only_rows():
    from pedphone_lib.data.stanford40 import folds_by_label

    X, source, y = _toy(per_class=10)
    folds = folds_by_label(source, 5, 0)
    extra = np.zeros(len(X), bool)
    extra[::7] = True
    folds[extra] = -1
    cv = cues.cross_validated(X, source, y, folds, train_only=extra, max_iter=10)
    assert (cv["pred"][extra] == -1).all() and (cv["pred"][~extra] >= 0).all()
    assert np.isnan(cv["proba"][extra]).all()
    shares = cues.confuser_shares(source, cv["pred"], ["drinking", "phoning"])
    assert set(shares) == {"drinking", "phoning"} and all(0 <= v <= 1 for v in shares.values())


def test_nested_scores_are_held_out_at_both_levels():
    from pedphone_lib.data.stanford40 import folds_by_label

    X, source, y = _toy(per_class=10)
    folds = folds_by_label(source, 3, 0)
    out = cues.nested_scores(X, source, y, folds, extra=(X[:8], source[:8], y[:8]), max_iter=5)
    assert out["test"].shape == (len(X), 3) and np.allclose(out["test"].sum(1), 1)
    for f, sc in out["train"].items():
        assert np.isnan(sc[folds == f]).all() and np.allclose(sc[folds != f].sum(1), 1)
    # the outer test scores are those of a classifier fitted without the fold (and with the extra rows)
    te = folds == 0
    clf = cues.LandmarkCueClassifier(max_iter=5).fit(np.vstack([X[~te], X[:8]]), np.r_[source[~te], source[:8]],
                                                     np.r_[y[~te], y[:8]])
    np.testing.assert_allclose(out["test"][te], clf.predict_proba(X[te]))


# ------------------------------------------------------------------ behind the pipeline's flag
@pytest.fixture
def tiny_pipeline(tmp_path, monkeypatch):
    """A smoke RealPhotoPipeline on untrained pose and gaze networks, with stand-in landmark
    models (what is tested is the plumbing of the flag), and 27 drawn photos of 3 classes."""
    from pedphone_lib.realphoto import pipeline as rp
    from pedphone_lib.data.stanford40 import load_stanford40, write_fake_stanford40

    untrained_upstream(tmp_path, monkeypatch)
    monkeypatch.setattr(L, "_Models", _FakeModels)
    monkeypatch.setattr(L, "available", lambda: (True, ""))
    ds = load_stanford40(write_fake_stanford40(tmp_path / "s40", n_train=9), check_images=False)
    pipe = rp.RealPhotoPipeline(profile="smoke", seed=0, K=5, finetune_pose=False, device="cpu", log=lambda *a: None,
                                landmark_cues=True, landmark_cache=tmp_path / "lm")
    return pipe, ds


def test_landmark_flag_adds_fusion_columns_in_fit_predict_and_cross_validation(tiny_pipeline, monkeypatch):
    from pedphone_lib.realphoto import cross_validate, read_set_images

    pipe, ds = tiny_pipeline
    images = read_set_images(ds)
    pipe.fit(ds, images)
    assert pipe.landmark_fusion_.extra_columns == 3 and set(pipe.landmark_classifier_.classes_) == set(ds.class_names)
    res = pipe.predict_set(ds, images)
    assert res["pred"].shape == res["pred_paper"].shape == (len(ds),) and res["landmark_proba"].shape == (len(ds), 3)
    assert (pipe.landmark_cache / "landmarks_fit.npz").is_file()
    cv = cross_validate(pipe, ds, images, res["joints"], n_folds=3, methods=("fusion",),
                        cue_sets=("pose_hands_gaze",), unbalanced=False)
    assert (cv["pred"]["fusion/pose_hands_gaze+landmarks"] >= 0).all()
    assert (cv["pred"]["fusion/landmarks_only"] >= 0).all()
    assert cv["extra_scores"]["landmarks"].shape == (len(ds), 3)          # the cue alone, held out
    assert np.allclose(cv["extra_scores"]["landmarks"].sum(1), 1)
    # the cue's cross-fitted scores are cached beside the landmarks and read back unchanged
    assert (pipe.landmark_cache / "landmark_scores_cv.npz").is_file()
    calls = []
    orig = cues.nested_scores
    monkeypatch.setattr(cues, "nested_scores", lambda *a, **k: calls.append(1) or orig(*a, **k))
    again = pipe.landmark_scores_cv(ds, images, cv["folds"])
    assert calls == []
    np.testing.assert_array_equal(again["test"], cv["extra_scores"]["landmarks"])
    pipe.landmark_scores_cv(ds, images, (cv["folds"] + 1) % 3)     # other folds: refitted
    assert calls == [1]
    plain = cross_validate(pipe, ds, images, res["joints"], n_folds=3, methods=("fusion",),
                           cue_sets=("pose_hands_gaze",), unbalanced=False, landmarks=False)
    assert "fusion/pose_hands_gaze+landmarks" not in plain["pred"] and plain["extra_scores"] == {}
    np.testing.assert_array_equal(plain["pred"]["fusion/pose_hands_gaze"], cv["pred"]["fusion/pose_hands_gaze"])
    assert res["proba"].shape == res["proba_paper"].shape == (len(ds), 3)
    with pytest.raises(ValueError, match="landmark"):
        cross_validate(pipe, ds, images, res["joints"], n_folds=3, train_only=np.zeros(len(ds), bool))


def test_cross_validation_cache_returns_the_same_results_and_follows_its_inputs(tiny_pipeline, tmp_path,
                                                                               monkeypatch):
    """A second run with the same inputs reads the held-out results back (the same arrays, no
    fold refitted); another K, other joints, other code or a damaged file recompute them."""
    from pedphone_lib.realphoto import cross_validate, fold_cue_auc, read_set_images

    pipe, ds = tiny_pipeline
    images = read_set_images(ds)
    pipe.load_upstream()
    joints = pipe.pose_synthetic_.predict(images, ds.boxes)["joints"]
    kw = dict(n_folds=3, methods=("fusion", "map"), cue_sets=("pose_only", "pose_hands_gaze"), landmarks=False,
              cache=tmp_path / "cv.npz")
    first = cross_validate(pipe, ds, images, joints, **kw)
    assert (tmp_path / "cv.npz").is_file()
    fits = []
    orig = pipe.fit_classifier
    pipe.fit_classifier = lambda *a, **k: fits.append(1) or orig(*a, **k)
    again = cross_validate(pipe, ds, images, joints, **kw)
    assert fits == []                                  # read back, nothing refitted
    for group in ("pred", "terms"):
        assert set(again[group]) == set(first[group])
        for k in first[group]:
            np.testing.assert_array_equal(again[group][k], first[group][k])
    for k in ("folds", "proba", "idx", "best_exemplar", "best_exemplar_hand", "best_p"):
        np.testing.assert_array_equal(again[k], first[k])
    np.testing.assert_array_equal(again["cues"].gaze, first["cues"].gaze)
    pipe.K = 4                                         # another setting: refitted
    cross_validate(pipe, ds, images, joints, **kw)
    assert len(fits) == 3
    cross_validate(pipe, ds, images, joints + 1.0, **kw)    # other joints: refitted
    assert len(fits) == 6
    (tmp_path / "cv.npz").write_bytes(b"half a file")  # damaged: rebuilt, not used
    cross_validate(pipe, ds, images, joints + 1.0, **kw)
    assert len(fits) == 9
    import pedphone_lib.realphoto.crossval as crossval   # an edit of the code that computed them: refitted
    monkeypatch.setattr(crossval, "code_key", lambda *parts: "edited")
    cross_validate(pipe, ds, images, joints + 1.0, **kw)
    assert len(fits) == 12
    monkeypatch.undo()
    cross_validate(pipe, ds, images, joints + 1.0, **kw)   # the file now holds the edited code's results
    assert len(fits) == 15
    # windows placed by other joints: refitted, the pose neighbours' joints kept
    moved = cross_validate(pipe, ds, images, joints + 1.0, hand_joints=joints + 6.0, **kw)
    assert len(fits) == 18
    np.testing.assert_array_equal(moved["cues"].joints, joints + 1.0)
    assert not np.array_equal(moved["cues"].hand.windows, again["cues"].hand.windows)
    # other gaze maps (e.g. from the face points) replace the network's: refitted, and they are the cue
    maps = np.eye(169, dtype=np.float32)[:len(ds)]
    swapped = cross_validate(pipe, ds, images, joints + 1.0, gaze=(maps, np.ones(len(ds), bool)), **kw)
    assert len(fits) == 21
    np.testing.assert_array_equal(swapped["cues"].gaze, maps)
    with pytest.raises(ValueError, match="gaze features"):
        cross_validate(pipe, ds, images, joints, gaze=(maps[:, :13], np.ones(len(ds), bool)), **kw)
    # one fold's cue AUC: the same result read back, nothing refitted
    diag = fold_cue_auc(pipe, ds, images, joints, n_folds=3, cache=tmp_path / "auc.npz")
    n = len(fits)
    back = fold_cue_auc(pipe, ds, images, joints, n_folds=3, cache=tmp_path / "auc.npz")
    assert len(fits) == n
    np.testing.assert_equal(back["auc"], diag["auc"])            # NaN (a class absent) equal to NaN
    np.testing.assert_equal(back["summary"], diag["summary"])
    np.testing.assert_array_equal(back["rows"], diag["rows"])
    fold_cue_auc(pipe, ds, images, joints, fold=1, n_folds=3, cache=tmp_path / "auc.npz")   # another fold
    assert len(fits) == n + 1


def test_landmark_flag_is_off_by_default():
    from pedphone_lib.realphoto import RealPhotoPipeline

    assert RealPhotoPipeline(profile="smoke").landmark_cues is False


def test_classifier_state_rebuilds_the_same_predictions_without_pickles(tmp_path):
    import json

    from pedphone_lib.io import load_npz, save_npz

    X, source, y = _toy(per_class=10)
    clf = cues.LandmarkCueClassifier(max_iter=10, seed=2).fit(X, source, y)
    meta, arrays = clf.state()
    save_npz(tmp_path / "cue.npz", **arrays)
    (tmp_path / "cue.json").write_text(json.dumps(meta))
    back = cues.LandmarkCueClassifier.from_state(json.loads((tmp_path / "cue.json").read_text()),
                                                 load_npz(tmp_path / "cue.npz"), where="cue.npz")
    np.testing.assert_array_equal(back.predict_proba(X), clf.predict_proba(X))
    with pytest.raises(cues.LandmarkCueError, match="cue.npz: format"):
        cues.LandmarkCueClassifier.from_state({**meta, "format": "other"}, arrays, where="cue.npz")
    with pytest.raises(cues.LandmarkCueError, match="not fitted"):
        cues.LandmarkCueClassifier().state()


# ------------------------------------------------------------------ notebook 10's rows (realphoto/landmark_report.py)
def _report_case():
    """12 photos of 4 classes with hand-made predictions and what the models 'found'."""
    from pedphone_lib.realphoto import landmark_report as lr

    names = np.repeat(["texting_message", "phoning", "drinking", "reading"], 3)
    y = np.array([1, 1, 1, 2, 2, 2, 0, 0, 0, 0, 0, 0])
    preds = {lr.PAPER: np.array([1, 1, 0, 2, 0, 0, 2, 2, 0, 1, 1, 0]),
             lr.WITH_CUE: np.array([1, 1, 1, 2, 2, 0, 2, 0, 0, 1, 0, 0]),
             "fusion/pose_only+landmarks": np.zeros(12, int),
             "landmark_cue": np.array([1, 0, 0, 2, 2, 2, 0, 0, 0, 0, 0, 0])}
    lm = L.empty(12)
    lm.pose_found[:10] = True
    lm.hand_found[:8, 0] = True
    lm.hand_found[:4, 1] = True
    return lr, names, y, preds, lm


def test_report_rows_on_hand_made_predictions():
    lr, names, y, preds, lm = _report_case()
    rows = {r[0]: r for r in lr.accuracy_rows(y, preds, n_boot=50)}
    paper, cue = rows[lr.METHODS[lr.PAPER]], rows[lr.METHODS[lr.WITH_CUE]]
    assert paper[1:4] == pytest.approx([1 / 3, 2 / 3, 1 / 3]) and np.isnan(paper[6])
    assert cue[1:4] == pytest.approx([2 / 3, 1.0, 2 / 3]) and cue[5] == pytest.approx((2 / 3 + 1 + 2 / 3) / 3)
    assert cue[6] == pytest.approx(cue[5] - paper[5]) and cue[7] <= cue[6] <= cue[8]
    shares = {r[0]: r for r in lr.phone_share_rows(names, y, preds)}
    assert list(shares) == ["texting_message", "phoning", "drinking", "reading"]
    assert shares["drinking"][1:] == ["none", 3, pytest.approx(2 / 3), pytest.approx(1 / 3), 0.0]
    assert shares["reading"][3:] == [pytest.approx(2 / 3), pytest.approx(1 / 3), 0.0]
    det = {r[0]: r for r in lr.detection_rows(lm, y, preds)}
    assert det["all photos"][1:3] == [12, 1.0] and det["no body was found"][1] == 2
    assert det["a hand was found"][1] == 8 and det["no hand was found"][1] == 4 and det["both hands were found"][1] == 4
    # the 4 photos without a hand are all "none" (reading): balanced = their none recall
    assert det["no hand was found"][4] == pytest.approx(3 / 4)


def test_report_names_what_does_not_fit():
    lr, names, y, preds, lm = _report_case()
    with pytest.raises(lr.LandmarkReportError, match="cross_validate with landmarks=True"):
        lr.predictions({"pred": {lr.PAPER: preds[lr.PAPER]}})
    with pytest.raises(lr.LandmarkReportError, match="predictions 'landmark_cue' have shape"):
        lr.accuracy_rows(y, {**preds, "landmark_cue": np.zeros(3, int)})
    with pytest.raises(lr.LandmarkReportError, match="11 landmark rows for 12 photos"):
        lr.detection_rows(lm.subset(np.arange(11)), y, preds)
    with pytest.raises(lr.LandmarkReportError, match="2 class names for 12 photos"):
        lr.phone_share_rows(names[:2], y, preds)


def test_report_pose_rows_count_a_missing_body_as_wrong():
    lr = pytest.importorskip("pedphone_lib.realphoto.landmark_report")
    pose, vis = _pose(2)
    lm = L.empty(2)
    lm.pose, lm.pose_vis = pose.copy(), vis.copy()
    lm.pose_vis[1] = np.nan
    lm.pose[1] = np.nan                              # no body in the second box
    targets = L.to_paper_joints(pose, vis)[0]
    rows = lr.pose_rows(lm, targets, np.ones((2, 8)), np.array([[50, 20, 100, 200]] * 2, float))
    assert [r[:2] for r in rows] == [[lr.POSE_ROW, 0.1], [lr.POSE_ROW, 0.2]]
    assert rows[1][2:] == pytest.approx([0.5] * 8)


def test_landmark_joints_fill_what_blazepose_missed_from_the_estimates():
    from pedphone_lib.realphoto import landmark_report as lr

    pose, vis = _pose(3)
    lm = L.empty(3)
    lm.pose, lm.pose_vis = pose.copy(), vis.copy()
    lm.pose[2] = np.nan                               # no body in the third box
    lm.pose_vis[2] = np.nan
    lm.pose[1, L.P["right_wrist"]] = np.nan           # one wrist not found
    est = np.full((3, 8, 2), -5.0)
    joints, found = lr.landmark_joints(lm, est)
    np.testing.assert_array_equal(joints[0], L.to_paper_joints(pose[0], vis[0])[0])
    assert found[0].all() and not found[2].any() and (joints[2] == -5.0).all()
    assert not found[1, J["r_wrist"]] and (joints[1, J["r_wrist"]] == -5.0).all() and found[1].sum() == 7
    with pytest.raises(lr.LandmarkReportError, match="differ"):
        lr.landmark_joints(lm, est[:2])


def test_hand_centred_joints_put_eq1_on_the_palm_where_a_hand_was_found():
    from pedphone_lib.constants import HAND_RATIO_R
    from pedphone_lib.hands.window import hand_centres
    from pedphone_lib.realphoto import landmark_report as lr

    pose, vis = _pose(2)
    lm = L.empty(2)
    lm.pose, lm.pose_vis = pose.copy(), vis.copy()
    lm.hands[0, 0] = np.array([70.0, 150.0]) + np.arange(L.N_HAND)[:, None] * 0.0   # a right hand at (70, 150)
    lm.hand_found[0, 0] = True
    joints = L.to_paper_joints(pose, vis)[0]
    out, moved = lr.hand_centred_joints(lm, joints)
    assert moved.tolist() == [[True, False], [False, False]]
    np.testing.assert_allclose(hand_centres(out, HAND_RATIO_R)[0, 0], [70.0, 150.0])
    np.testing.assert_array_equal(out[1], joints[1])                        # no hand: unchanged
    np.testing.assert_array_equal(np.delete(out[0], J["r_wrist"], 0), np.delete(joints[0], J["r_wrist"], 0))
    with pytest.raises(lr.LandmarkReportError, match="differ"):
        lr.hand_centred_joints(lm, joints[:1])


def test_joints_rows_compare_each_method_on_both_joints():
    lr, names, y, preds, lm = _report_case()
    other = {k: v.copy() for k, v in preds.items()}
    other[lr.PAPER] = y.copy()                        # every photo right on the second joints
    rows = lr.joints_rows(y, {"a": preds, "b": other}, n_boot=50)
    # methods missing from the predictions (pose only, hand only, MAP) are left out
    assert [r[:2] for r in rows] == [[lr.JOINT_METHODS[lr.PAPER], "a"], [lr.JOINT_METHODS[lr.PAPER], "b"],
                                     [lr.JOINT_METHODS[lr.WITH_CUE], "a"], [lr.JOINT_METHODS[lr.WITH_CUE], "b"]]
    assert rows[1][6] == pytest.approx(1.0) and rows[1][7] == pytest.approx(1.0 - rows[0][6])
    assert np.isnan(rows[0][7]) and rows[3][7] == pytest.approx(0.0)     # the same predictions: no difference
    assert rows[1][8] <= rows[1][7] <= rows[1][9]
    with pytest.raises(lr.LandmarkReportError, match="shape"):
        lr.joints_rows(y, {"a": preds, "b": {**other, lr.PAPER: y[:3]}})


def test_report_resolve_follows_the_parameter_and_the_installation(monkeypatch):
    from pedphone_lib.realphoto import landmark_report as lr

    assert lr.resolve(False) == (False, "turned off (landmark_cue = False)")
    monkeypatch.setattr(L, "available", lambda: (False, "no wheel for Python 3.13"))
    assert lr.resolve(None) == (False, "no wheel for Python 3.13") and lr.resolve(True)[0] is False
    monkeypatch.setattr(L, "available", lambda: (True, ""))
    assert lr.resolve(None) == (True, "") and lr.resolve(True) == (True, "")


def test_quantile_edges_cut_each_column_and_keep_nan():
    X = np.c_[np.arange(1000.0), np.r_[np.zeros(500), np.ones(500)]]
    X[3, 0] = np.nan
    edges = cues.quantile_edges(X)
    assert len(edges[0]) <= cues.N_BINS - 1 and np.all(np.diff(edges[0]) > 0)
    np.testing.assert_allclose(edges[1], [0.5])                      # two values: their midpoint
    B = cues.apply_edges(X, edges)
    assert np.isnan(B[3, 0]) and np.isfinite(np.delete(B[:, 0], 3)).all()
    assert len(np.unique(B[np.isfinite(B[:, 0]), 0])) <= cues.N_BINS
    assert np.all(np.diff(np.delete(B[:, 0], 3)) >= 0)              # order kept
    np.testing.assert_array_equal(B[:, 1], X[:, 1])                   # 0 -> bin 0, 1 -> bin 1
