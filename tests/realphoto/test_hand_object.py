"""The hand-object classifier beside the paper's cues: labels, patch features, a classifier
that learns the drawn photos' phone from their cup, cross-fitting that never scores a photo
with a classifier that saw it, and the fusion with extra columns."""
from __future__ import annotations

import numpy as np
import pytest

from pedphone_lib.classify.late_fusion import LateFusionSVM
from pedphone_lib.realphoto import hand_object as ho
from pedphone_lib.data.stanford40 import folds_by_label, load_stanford40, write_fake_stanford40

PHONE = ho.HAND_OBJECT_LABELS.index("phone")


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    root = write_fake_stanford40(tmp_path_factory.mktemp("s40h") / "root", n_train=10, seed=3,
                                 classes=("texting_message", "phoning", "drinking", "applauding"))
    return load_stanford40(root)


def test_hand_labels_follow_the_class_and_the_holding_hand(fake):
    lab = ho.hand_labels(fake.joints, fake.class_names)
    assert lab.shape == (len(fake), 2)
    for c, want in (("texting_message", "phone"), ("phoning", "phone"), ("drinking", "cup")):
        m = fake.class_names == c
        held = lab[m]
        # every photo of a class with an object has it in at least one hand, nothing else
        assert (held == ho.HAND_OBJECT_LABELS.index(want)).any(1).all(), c
        assert np.isin(held, [0, ho.HAND_OBJECT_LABELS.index(want)]).all(), c
    assert (lab[fake.class_names == "applauding"] == 0).all()


def test_colour_histogram_bins_and_norm():
    red = np.zeros((1, 8, 8, 3), np.uint8)
    red[..., 0] = 255
    dark = np.full((1, 8, 8, 3), 10, np.uint8)
    h = ho.colour_histogram(np.concatenate([red, dark]))
    assert h.shape == (2, ho.HUE_BINS * ho.SAT_BINS + 1)
    np.testing.assert_allclose((h ** 2).sum(1), 1.0, atol=1e-6)
    assert h[0, -1] == 0 and np.count_nonzero(h[0]) == 1       # one saturated hue bin
    assert h[1, -1] == pytest.approx(1.0)                       # all dark


def test_patch_features_shapes_and_missing_hands(fake):
    images = [fake.image(i) for i in range(4)]
    joints = np.array(fake.joints[:4], float)
    joints[1, 4] = np.nan                                        # right wrist missing
    F, V = ho.patch_features(images, joints, fake.boxes[:4])
    assert F.shape[:2] == (4, 2) and F.dtype == np.float32
    assert not V[1, 0] and V[0].all()
    assert (F[1, 0] == 0).all() and (F[0, 0] != 0).any()
    with pytest.raises(ValueError, match="differ"):
        ho.patch_features(images[:3], joints, fake.boxes[:4])


def test_classifier_tells_the_drawn_phone_from_the_cup(fake):
    """Cross-fitted on 4 folds: held-out phone photos score higher than cup photos."""
    F, V = ho.set_patch_features(fake, np.asarray(fake.joints, float), chunk=7)
    lab = ho.hand_labels(fake.joints, fake.class_names)
    folds = folds_by_label(fake.class_names, 4, 0)
    sc = ho.nested_scores(F, V, lab, folds, C=0.05)
    assert sc["test"].shape == (len(fake), len(ho.HAND_OBJECT_LABELS))
    (row,) = ho.object_auc(sc["test"], fake.class_names, pairs=(("phoning", "drinking"),))
    assert row[:2] == ["phoning", "drinking"] and row[-1] == 20
    assert row[2] > 0.8 and row[3] > 0.8
    for f, tr in sc["train"].items():
        assert np.isnan(tr[folds == f]).all() and np.isfinite(tr[folds != f]).all()
    again = ho.nested_scores(F, V, lab, folds, C=0.05)
    np.testing.assert_array_equal(sc["test"], again["test"])


def test_cross_fitting_never_scores_a_photo_with_a_classifier_that_saw_it():
    """Each photo's features are a column of its own: a classifier that saw the photo could
    memorise its label, one that did not sees a constant column, so held-out scores are the
    same for every photo of a fold."""
    rng = np.random.default_rng(0)
    n = 40
    F = np.zeros((n, 2, 2 * n), np.float32)
    F[np.arange(n), 0, np.arange(n)] = 1.0
    F[np.arange(n), 1, n + np.arange(n)] = 1.0
    V = np.ones((n, 2), bool)
    lab = np.zeros((n, 2), int)
    lab[rng.permutation(n)[: n // 2], 0] = PHONE
    folds = np.arange(n) % 4
    sc = ho.nested_scores(F, V, lab, folds, C=10.0)
    for f in range(4):
        held = sc["test"][folds == f, PHONE]
        assert np.ptp(held) < 1e-9
        inner = sc["train"][f]
        for g in set(range(4)) - {f}:
            assert np.ptp(inner[folds == g, PHONE]) < 1e-9
    # in-sample, the same classifier does memorise: the check above can fail
    clf = ho.HandObjectClassifier(C=10.0).fit(F[:, 0], lab[:, 0])
    assert np.ptp(clf.predict_proba(F[:, 0])[:, PHONE]) > 0.5


def test_classifier_refuses_one_label():
    with pytest.raises(ValueError, match="two labels"):
        ho.HandObjectClassifier().fit(np.zeros((5, 3)), np.zeros(5, int))


def test_fusion_uses_the_extra_columns():
    """Noise in the 9 paper columns, the class in one extra column: only a fusion that reads
    the extra column can learn it."""
    rng = np.random.default_rng(1)
    y = np.repeat([0, 1, 2], 40)
    S = rng.normal(size=(len(y), 9))
    extra = (y[:, None] == np.arange(3)).astype(float) + 0.1 * rng.normal(size=(len(y), 3))
    wide = LateFusionSVM(cues="pose_hands_gaze", kernel="linear", extra_columns=3, probability=False)
    wide.fit(np.hstack([S, extra]), y)
    assert (wide.predict(np.hstack([S, extra])) == y).mean() > 0.95
    alone = LateFusionSVM(cues=(), kernel="linear", extra_columns=3, probability=False).fit(np.hstack([S, extra]), y)
    assert len(alone.columns_) == 3
    with pytest.raises(ValueError, match=r"\(n, 12\)"):
        wide.fit(S, y)
    with pytest.raises(ValueError, match=r"\(N, 12\)"):
        wide.predict(S)


def test_photo_scores_are_cached_by_content(fake, tmp_path):
    ev = fake.subset(np.flatnonzero(fake.class_names != "applauding"))
    others = fake.subset(np.flatnonzero(fake.class_names == "applauding"))
    folds = folds_by_label(ev.class_names, 3, 0)
    cache = tmp_path / "scores.npz"
    logs = []
    a = ho.photo_scores_cv(ev, ev.joints, folds, others, others.joints, profile="smoke", cache=cache,
                           log=logs.append)
    assert cache.is_file() and not logs and a["n_other_hands"] == 2 * len(others)
    b = ho.photo_scores_cv(ev, ev.joints, folds, others, others.joints, profile="smoke", cache=cache,
                           log=logs.append)
    assert len(logs) == 1 and "reusing" in logs[0]
    np.testing.assert_array_equal(a["test"], b["test"])
    np.testing.assert_array_equal(a["train"][1], b["train"][1])
    moved = np.array(ev.joints, float)
    moved[:, 4] += 5.0                                           # other joints: recomputed
    ho.photo_scores_cv(ev, moved, folds, others, others.joints, profile="smoke", cache=cache, log=logs.append)
    assert len(logs) == 1


def _have_upstream() -> bool:
    from pedphone_lib.realphoto import upstream_files

    try:
        upstream_files("smoke")
        return True
    except (FileNotFoundError, ImportError):
        return False


@pytest.mark.skipif(not _have_upstream(), reason="smoke pose/gaze networks not trained (notebooks 01, 04)")
def test_cross_validation_adds_the_hand_object_fusions(fake):
    """The '+ hand object' predictions come beside the paper's, every row predicted, and the
    paper's own predictions do not change when the extra cue is added."""
    from pedphone_lib.realphoto import RealPhotoPipeline, cross_validate, read_set_images

    ds = fake.subset(np.flatnonzero(fake.class_names != "applauding"))
    others = fake.subset(np.flatnonzero(fake.class_names == "applauding"))
    images = read_set_images(ds)
    pipe = RealPhotoPipeline(profile="smoke", K=5, upstream_profile="smoke", log=lambda *a: None).load_upstream()
    joints = pipe.pose_synthetic_.predict(images, ds.boxes)["joints"]
    folds = folds_by_label(ds.class_names, 3, pipe.seed)
    sc = ho.photo_scores_cv(ds, joints, folds, others, others.joints, profile="smoke")
    kw = dict(n_folds=3, methods=("fusion",), unbalanced=False, cue_sets=("pose_only", "pose_hands_gaze"))
    cols = ho.fusion_columns(sc)
    assert cols["test"].shape == (len(ds), len(ho.FUSION_LABELS))
    np.testing.assert_array_equal(cols["test"][:, 0], sc["test"][:, PHONE])
    with_extra = cross_validate(pipe, ds, images, joints, extra={"hand_object": cols}, **kw)
    without = cross_validate(pipe, ds, images, joints, **kw)
    assert {"fusion/pose_hands_gaze+hand_object", "fusion/pose_only+hand_object",
            "fusion/hand_object_only"} <= set(with_extra["pred"])
    for k, p in with_extra["pred"].items():
        assert ((p >= 0) & (p < 3)).all(), k
    for k, p in without["pred"].items():
        np.testing.assert_array_equal(p, with_extra["pred"][k])


def test_a_fit_at_the_iteration_cap_is_counted_not_warned():
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    rng = np.random.default_rng(0)
    F = rng.normal(size=(40, 2, 12))
    V = np.ones((40, 2), bool)
    lab = np.tile(np.arange(2), (40, 1)) * (rng.random((40, 2)) < 0.5)
    folds = np.repeat(np.arange(4), 10)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)   # a per-fit warning would fail here
        capped = ho.nested_scores(F, V, lab, folds, C=10.0, max_iter=1)
    assert capped["fits"] == 4 + 6 and capped["capped"] == capped["fits"]
    free = ho.nested_scores(F, V, lab, folds, C=0.05, max_iter=1000)
    assert free["fits"] == 10 and free["capped"] == 0
    assert ho.HandObjectClassifier(C=10.0, max_iter=1).fit(F[:, 1], lab[:, 1]).capped_
