"""The classifier's neighbour-only exemplar scoring agrees with the ESVM ensemble's own scorer."""
import numpy as np

from pedphone_lib.classify.pipeline import ensemble_hand_scores
from pedphone_lib.classify.standin import standin_cues
from pedphone_lib.hands import ExemplarSVMEnsemble


def _random_ensemble(E, rng):
    ens = ExemplarSVMEnsemble()
    ens.weights_ = rng.normal(0, 0.05, (E, ens.D)).astype(np.float32)
    ens.bias_ = rng.normal(0, 1, E)
    ens.platt_a_ = rng.uniform(0.5, 2, E)
    ens.platt_b_ = rng.normal(0, 1, E)
    ens.muted_ = rng.random(E) < 0.2
    return ens


def test_neighbour_scores_equal_ensemble_score():
    rng = np.random.default_rng(0)
    d = standin_cues(6, 0, seed=1)
    d = standin_cues(6, 0, seed=1)
    images = []
    for x, y, w, h in d["boxes"]:
        images.append((rng.random((int(y + h) + 3, int(x + w) + 3, 3)) * 255).astype(np.uint8))
    ens = _random_ensemble(40, rng)
    ex = rng.integers(-1, 40, (6, 7, 2))
    fast = ensemble_hand_scores(ens, images, d["joints"], d["boxes"], chunk=4)(ex)
    full = ens.score(images, d["joints"], d["boxes"])  # (N, 2, E) every exemplar
    n = np.arange(6)[:, None]
    ref = np.stack([full[n, 0, np.maximum(ex[..., 0], 0)], full[n, 1, np.maximum(ex[..., 1], 0)]], axis=-1)
    ref = np.where(ex >= 0, ref, 0.0)
    np.testing.assert_allclose(fast, ref, atol=1e-5)
    assert (fast[ex < 0] == 0).all()
    assert (fast[(ex >= 0) & ens.muted_[np.maximum(ex, 0)]] == 0).all()


class _Pose:
    """Stands in for PoseEstimator: returns fixed joints for the boxes it is given."""

    def __init__(self, joints):
        self.joints = joints

    def predict(self, images, boxes):
        assert len(images) == len(boxes)
        return {"joints": self.joints[: len(boxes)]}


class _Gaze:
    def __init__(self, feats):
        self.feats = feats

    def transform(self, images, joints, boxes):
        return self.feats[: len(boxes)]


def test_predict_from_images_runs_the_whole_pipeline():
    from pedphone_lib.classify import ActivityClassifier

    rng = np.random.default_rng(2)
    n, nt = 60, 6
    d = standin_cues(n, nt, seed=3)
    ens = _random_ensemble(2 * n, rng)
    ens.exemplar_ped_, ens.exemplar_hand_, ens.exemplar_object_ = (d["exemplar_ped"], d["exemplar_hand"],
                                                                d["exemplar_object"])
    te = slice(n, n + nt)
    images = [(rng.random((int(y + h) + 3, int(x + w) + 3, 3)) * 255).astype(np.uint8) for x, y, w, h in d["boxes"][te]]
    clf = ActivityClassifier(K=20, pose_estimator=_Pose(d["joints"][te]), gaze_extractor=_Gaze(d["gaze"][te]),
                             ensemble=ens)
    clf.fit(d["boxes"][:n], d["y"][:n], joints=d["joints"][:n], gaze_features=d["gaze"][:n],
            hand_scores=d["p"][:n], exemplars=ens)
    y_img = clf.predict(images, d["boxes"][te])
    pr = clf.predict_proba(images, d["boxes"][te])
    y_cue = clf.predict_from_cues(d["joints"][te], d["boxes"][te], d["gaze"][te],
                                  ensemble_hand_scores(ens, images, d["joints"][te], d["boxes"][te]))
    np.testing.assert_array_equal(y_img, y_cue)
    assert pr.shape == (nt, 3) and np.allclose(pr.sum(1), 1)
