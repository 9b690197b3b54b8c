"""Real-people pose pre-training: which photos, the content-hash cache, the training itself."""
from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch

from pedphone_lib.pose import PoseEstimator
from pedphone_lib.pose.train import PoseSamples
from pedphone_lib.realphoto.pretrain import (PretrainError, concat_samples, pretrain_key, pretrain_on_photos,
                                             pretraining_photos, pretraining_targets, photo_settings)
from pedphone_lib.data.stanford40 import load_stanford40, write_fake_stanford40

CLASSES = ("texting_message", "phoning", "drinking", "smoking")


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return write_fake_stanford40(tmp_path_factory.mktemp("s40p") / "root", classes=CLASSES, n_train=6, seed=4)


def _untrained():
    torch.manual_seed(0)
    return PoseEstimator(settings="smoke", device="cpu")


def test_pretraining_photos_leave_out_the_evaluated_ones(root):
    evaluated = load_stanford40(root, classes=("texting_message", "phoning"), check_images=False)
    pre = pretraining_photos(root, exclude_ids=evaluated.ids)
    assert len(pre) == 12 and set(pre.class_names) == {"drinking", "smoking"}
    assert not set(pre.ids) & set(evaluated.ids)
    a = pretraining_photos(root, exclude_ids=evaluated.ids, max_photos=5, seed=1)
    b = pretraining_photos(root, exclude_ids=evaluated.ids, max_photos=5, seed=1)
    assert len(a) == 5 and list(a.ids) == list(b.ids) and set(a.ids) <= set(pre.ids)
    everything = load_stanford40(root, classes=CLASSES, check_images=False).ids
    with pytest.raises(PretrainError, match="no photos left"):
        pretraining_photos(root, exclude_ids=everything)


def test_targets_drop_implausible_skeletons(root):
    pre = pretraining_photos(root)
    pre.plausible[0] = False
    j, usable = pretraining_targets(pre)
    assert not usable[0] and np.isnan(j[0]).all() and usable[1:].all() and np.isfinite(j[1:]).all()


def test_concat_samples():
    def s(n, v):
        return PoseSamples(np.zeros((n, 4, 2, 3), np.uint8), np.zeros((n, 8, 2)), np.zeros((n, 2, 3)),
                           np.arange(n).astype(str), v)

    c = concat_samples([s(2, None), s(3, np.ones(3))])
    assert len(c) == 5 and c.crops.shape == (5, 4, 2, 3) and np.isnan(c.views[:2]).all() and (c.views[2:] == 1).all()


def test_pretraining_learns_and_is_cached_by_content(root, tmp_path):
    init = _untrained()
    before = {k: v.clone() for k, v in init.model.state_dict().items()}
    pre = pretraining_photos(root, exclude_ids=load_stanford40(root, classes=CLASSES[:2], check_images=False).ids)
    ck = tmp_path / "pre.pt"
    logs = []
    est = pretrain_on_photos(init, pre, epochs=6, lr=2e-3, seed=0, cache=ck, log=logs.append)
    assert ck.is_file() and est.history["n_photos"] == 12
    loss = est.history["epoch_loss"]
    assert loss[-1] < loss[0]                       # it learns the photos' keypoints
    # the starting network is left as it was
    assert all(torch.equal(before[k], v) for k, v in init.model.state_dict().items())
    assert est.settings["upper"] == 1.0 and est.settings["finetune"]["epochs"] == 6
    # same photos, keypoints and settings: reused, not retrained
    again = pretrain_on_photos(init, pre, epochs=6, lr=2e-3, seed=0, cache=ck, log=logs.append)
    assert again.key == est.key and any("unchanged" in m for m in logs)
    assert all(torch.equal(a, b) for a, b in zip(est.model.state_dict().values(), again.model.state_dict().values()))
    # a changed keypoint file or setting changes the key
    st = photo_settings(init, 2e-3, 6)
    moved = pretraining_photos(root, exclude_ids=load_stanford40(root, classes=CLASSES[:2], check_images=False).ids)
    moved.joints[3, 4] += 5.0
    assert pretrain_key(moved, st, init.key, 0, 0.2, None) != est.key
    assert pretrain_key(pre, photo_settings(init, 1e-3, 6), init.key, 0, 0.2, None) != est.key
    assert pretrain_key(pre, st, init.key, 0, 0.2, None) == est.key


def test_photo_bytes_are_in_the_key(root, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(root, copy)
    init = _untrained()
    st = photo_settings(init, 1e-3, 1)
    a = pretrain_key(pretraining_photos(copy), st, None, 0, 0.2, None)
    img = next((copy / "JPEGImages").glob("smoking_*.jpg"))
    img.write_bytes(img.read_bytes() + b"\0")
    assert pretrain_key(pretraining_photos(copy), st, None, 0, 0.2, None) != a


def test_bad_settings_are_refused(root):
    pre = pretraining_photos(root)
    with pytest.raises(PretrainError, match="epochs"):
        pretrain_on_photos(_untrained(), pre, epochs=0, lr=1e-3)
    with pytest.raises(PretrainError, match="trim"):
        pretrain_on_photos(_untrained(), pre, epochs=1, lr=1e-3, trim=1.0)
    pre.plausible[:] = False
    with pytest.raises(PretrainError, match="at least 2 photos"):
        pretrain_on_photos(_untrained(), pre, epochs=1, lr=1e-3)


def test_empty_keypoint_file_is_a_photo_without_keypoints(root, tmp_path):
    import shutil

    copy = tmp_path / "c2"
    shutil.copytree(root, copy)
    with open(copy / "Pose_anno" / "smoking_001.pkl", "wb") as f:
        pickle.dump(np.zeros((0, 2), np.float32), f)
    pre = pretraining_photos(copy, classes=("smoking",))
    i = list(pre.ids).index("smoking_001")
    assert not pre.plausible[i] and not pretraining_targets(pre)[1][i]


def test_learning_curve_figure_labels_the_sizes_tried():
    import matplotlib
    matplotlib.use("Agg")
    from pedphone_lib.realphoto.figures import plot_learning_curve

    pts = np.array([[400, 0, 0.85, 0.7, 0.6, 0.50], [400, 1, 0.86, 0.7, 0.6, 0.48],
                    [3200, 0, 0.87, 0.75, 0.69, 0.49]])
    fig = plot_learning_curve(pts)
    ax_pck, ax_fusion = fig.axes
    assert [t.get_text() for t in ax_pck.get_xticklabels()] == ["400", "3,200"]
    np.testing.assert_allclose(ax_fusion.lines[1].get_ydata(), [0.49, 0.49])    # the mean per size


def test_photo_network_resizes_the_input_and_keeps_the_weights(root, tmp_path):
    from pedphone_lib.realphoto.pretrain import photo_network

    init = _untrained()
    assert photo_network(init) is init                              # nothing asked: the same network
    net = photo_network(init, (96, 48), flip=0.5)
    assert net.heatmap_size == (24, 12) and tuple(net.settings["input_size"]) == (96, 48)
    assert net.settings["flip_test"] and net.settings["finetune"]["aug"]["flip"] == 0.5
    assert all(torch.equal(a, b) for a, b in zip(init.model.state_dict().values(), net.model.state_dict().values()))
    assert tuple(init.settings["input_size"]) == (64, 32) and not init.settings["flip_test"]    # left as it was
    pre = pretraining_photos(root)
    out = net.predict(list(pre.image_paths[:2]), pre.boxes[:2])
    assert out["heatmaps"].shape == (2, 8, 24, 12) and np.isfinite(out["joints"]).all()
    est = pretrain_on_photos(init, pre, epochs=1, lr=1e-3, seed=0, input_size=(96, 48), flip=0.5)
    assert tuple(est.settings["input_size"]) == (96, 48) and est.settings["flip_test"]
    plain = pretrain_on_photos(init, pre, epochs=1, lr=1e-3, seed=0)
    assert est.key != plain.key
    for bad in ((95, 48), (0, 48), (96,)):
        with pytest.raises(PretrainError, match="multiples of 4"):
            photo_network(init, bad)
    with pytest.raises(PretrainError, match="flip"):
        photo_network(init, flip=1.5)
