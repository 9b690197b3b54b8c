"""The after-pose timing: every part measured, the plain loop agreeing, the floor below the whole."""
import numpy as np
import torch

from pedphone_lib.classify import ActivityClassifier
from pedphone_lib.classify.standin import standin_cues
from pedphone_lib.classify.timing import kernel_floor, limited_threads, time_after_pose
from pedphone_lib.gaze.features import GazeFeatureExtractor
from pedphone_lib.gaze.heads import HeadGeometry
from pedphone_lib.gaze.network import GazeNet

from test_hand_scores import _random_ensemble


def _fitted(n=40, nt=5, seed=4):
    rng = np.random.default_rng(seed)
    d = standin_cues(n, nt, seed=seed)
    ens = _random_ensemble(2 * n, rng)
    ens.exemplar_ped_, ens.exemplar_hand_, ens.exemplar_object_ = (d["exemplar_ped"], d["exemplar_hand"],
                                                                d["exemplar_object"])
    torch.manual_seed(seed)
    gaze = GazeFeatureExtractor(GazeNet(crop_px=16, width=4, fc=(16, 16)), HeadGeometry(crop_px=16), device="cpu")
    clf = ActivityClassifier(K=10, ensemble=ens, gaze_extractor=gaze)
    clf.fit(d["boxes"][:n], d["y"][:n], joints=d["joints"][:n], gaze_features=d["gaze"][:n],
            hand_scores=d["p"][:n], exemplars=ens)
    te = slice(n, n + nt)
    images = [(rng.random((int(y + h) + 3, int(x + w) + 3, 3)) * 255).astype(np.uint8)
              for x, y, w, h in d["boxes"][te]]
    return clf, images, d["joints"][te], d["boxes"][te]


def test_time_after_pose_measures_every_part_and_restores_the_threads():
    clf, images, joints, boxes = _fitted()
    before = torch.get_num_threads()
    r = time_after_pose(clf, images, joints, boxes, n_loop=3, repeats=1, threads=1)
    assert torch.get_num_threads() == before
    for part in ("hand_features", "gaze_features", "classify"):
        for mode in ("batched", "single"):
            assert r[f"{part}_{mode}"] > 0 and r[f"cpu_{part}_{mode}"] >= 0
    assert np.isclose(r["total_single"], r["hand_features_single"] + r["gaze_features_single"]
                      + r["classify_single"])
    assert r["agree"] is True          # the plain loop decides as the batched path does
    assert r["threads"] == 1 and r["n"] == len(boxes) and r["K"] == 10
    assert "classify_loop" not in time_after_pose(clf, images, joints, boxes, n_loop=0, repeats=1)


def test_kernel_floor_is_the_sum_of_its_parts():
    clf, images, joints, boxes = _fitted()
    f = kernel_floor(clf, images, joints, boxes, repeats=1)
    parts = ("resample", "hog", "templates", "gaze_network")
    assert all(f[k] > 0 for k in parts) and f["n"] == len(boxes)
    assert np.isclose(f["floor"], sum(f[k] for k in parts))


def test_limited_threads_sets_and_restores_torch_threads():
    before = torch.get_num_threads()
    with limited_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with limited_threads(None):
        assert torch.get_num_threads() == before
