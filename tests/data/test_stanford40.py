"""The Stanford 40 adapter: layout, class mapping, keypoint mapping, plausibility, errors."""
from __future__ import annotations

import os
import pickle
import shutil
import warnings

import numpy as np
import pytest

from pedphone_lib import paths
from pedphone_lib.constants import ACTIVITY_ID, J, OBJECT_ID
from pedphone_lib.data.stanford40 import (DEFAULT_CLASSES, Stanford40Error, Stanford40Set, available_classes,
                                     coco_to_paper, derive_gaze_targets, derive_objects, load_keypoints,
                                     load_stanford40, parse_classes, skeleton_plausibility, folds_by_label,
                                     write_fake_stanford40)


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    return write_fake_stanford40(tmp_path_factory.mktemp("s40") / "root", n_train=4, n_test=2, seed=1)


def copy_root(fake, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(fake, dst)
    return dst


def test_loads_train_split_with_activity_mapping(fake):
    ds = load_stanford40(fake)
    assert isinstance(ds, Stanford40Set) and len(ds) == 12
    assert set(ds.split) == {"train"}
    by_class = {c: set(ds.activity[ds.class_names == c]) for c in set(ds.class_names)}
    assert by_class == {"texting_message": {ACTIVITY_ID["texting"]}, "phoning": {ACTIVITY_ID["phone_call"]},
                        "drinking": {ACTIVITY_ID["none"]}}
    # Boxes are [x, y, w, h] inside the image; paths are absolute and point into the root.
    assert (ds.boxes[:, 2:] > 0).all()
    assert (ds.boxes[:, 0] + ds.boxes[:, 2] <= ds.image_size[:, 0] + 1e-9).all()
    assert all(os.path.isabs(p) and p.startswith(str(fake.resolve())) for p in ds.image_paths)
    # Unknown fields are NaN / defaults; test split reads the other lists.
    assert np.isnan(ds.hands).all() and (ds.hand_vis == 0).all() and np.isnan(ds.viewpoint).all()
    test = load_stanford40(fake, split="test")
    assert len(test) == 6 and set(test.split) == {"test"}
    assert not set(test.ids) & set(ds.ids)
    sub = ds.subset([0, 5])
    assert isinstance(sub, Stanford40Set) and list(sub.class_names) == [ds.class_names[0], ds.class_names[5]]


def test_class_selection_and_custom_mapping(fake):
    ds = load_stanford40(fake, classes=["phoning", "drinking=texting"])
    assert sorted(set(ds.class_names)) == ["drinking", "phoning"]
    assert set(ds.activity[ds.class_names == "drinking"]) == {ACTIVITY_ID["texting"]}
    with pytest.raises(ValueError, match="activity"):
        parse_classes(["phoning=calling"])
    with pytest.raises(Stanford40Error, match="no train list for class 'jumping'"):
        load_stanford40(fake, classes=["jumping"])
    assert available_classes(fake) == ["drinking", "phoning", "texting_message"]


def test_all_classes_of_a_root_the_unmapped_ones_as_none(tmp_path):
    root = write_fake_stanford40(tmp_path / "r", classes=("phoning", "drinking", "applauding"), n_train=2, seed=4)
    # the default selection keeps the phone-question classes; "all" takes every class of the root
    assert sorted(set(load_stanford40(root).class_names)) == ["drinking", "phoning"]
    ds = load_stanford40(root, classes=["all"])
    assert sorted(set(ds.class_names)) == ["applauding", "drinking", "phoning"]
    assert set(ds.activity[ds.class_names == "applauding"]) == {ACTIVITY_ID["none"]}
    assert set(ds.activity[ds.class_names == "phoning"]) == {ACTIVITY_ID["phone_call"]}
    # a mapping named beside "all" is kept, and its class is not read twice
    ds = load_stanford40(root, classes=["all", "applauding=texting"])
    assert len(ds) == 6 and set(ds.activity[ds.class_names == "applauding"]) == {ACTIVITY_ID["texting"]}


def test_fallback_split_for_a_test_only_root(fake, tmp_path):
    root = copy_root(fake, tmp_path)
    for p in (root / "ImageSplits").glob("*_train.txt"):
        p.unlink()
    with pytest.raises(Stanford40Error, match="no .*train"):
        load_stanford40(root)
    ds = load_stanford40(root, split="train", fallback_split="test")
    assert len(ds) == 6 and set(ds.split) == {"test"}


def test_max_per_class_is_seeded(fake):
    a = load_stanford40(fake, max_per_class=2, seed=3)
    b = load_stanford40(fake, max_per_class=2, seed=3)
    assert len(a) == 6 and list(a.ids) == list(b.ids)


def test_coco_mapping_head_neck_and_clamped_points():
    kp = np.zeros((17, 2))
    kp[:5] = [[50, 30], [54, 26], [46, 26], [58, 28], [42, 28]]      # face
    kp[5], kp[6] = [70, 60], [30, 60]                               # l, r shoulder
    kp[7], kp[8] = [75, 90], [25, 90]
    kp[9], kp[10] = [78, 120], [100, 140]                           # r wrist clamped on the box edge
    kp[11:] = [50, 130]
    box = np.array([10, 10, 90, 130])                               # x1 = 100, y1 = 140
    j, v = coco_to_paper(kp, box)
    np.testing.assert_allclose(j[J["head"]], kp[:5].mean(0))
    np.testing.assert_allclose(j[J["neck"]], [50, 60])
    np.testing.assert_allclose(j[J["r_shoulder"]], [30, 60])
    np.testing.assert_allclose(j[J["l_elbow"]], [75, 90])
    assert np.isnan(j[J["r_wrist"]]).all() and v[J["r_wrist"]] == 0
    assert v.sum() == 2 * 7
    # A clamped face point leaves the head as the mean of the others.
    kp2 = kp.copy()
    kp2[3] = [100, 28]
    j2, _ = coco_to_paper(kp2, box)
    np.testing.assert_allclose(j2[J["head"]], kp[[0, 1, 2, 4]].mean(0))


def good_skeleton():
    j = np.zeros((8, 2))
    j[J["head"]], j[J["neck"]] = [50, 20], [50, 40]
    j[J["r_shoulder"]], j[J["l_shoulder"]] = [35, 42], [65, 42]
    j[J["r_elbow"]], j[J["l_elbow"]] = [32, 65], [68, 65]
    j[J["r_wrist"]], j[J["l_wrist"]] = [34, 85], [66, 85]
    return j


def test_plausibility_flags():
    g = good_skeleton()
    box = np.array([20, 5, 60, 120])
    bad_limb = g.copy()
    bad_limb[J["r_wrist"]] = [34, 200]
    upside = g.copy()
    upside[J["head"]] = [50, 70]
    missing = g.copy()
    missing[J["neck"]] = np.nan
    ok, reasons = skeleton_plausibility(np.stack([g, bad_limb, upside, missing]),
                                        boxes=np.tile(box, (4, 1)))
    assert ok.tolist() == [True, False, False, False]
    assert "long_limb" in reasons[1] and "upside_down" in reasons[2] and reasons[3] == ["missing"]
    spread = np.zeros((1, 17, 2))
    spread[0, :5] = [[50, 20], [52, 18], [48, 18], [140, 20], [46, 20]]   # an ear on someone else
    ok2, r2 = skeleton_plausibility(g[None], spread, boxes=box[None])
    assert not ok2[0] and "face_spread" in r2[0]
    no_face = np.full((1, 17, 2), np.nan)                                  # the detector saw no face
    with warnings.catch_warnings():
        warnings.simplefilter("error")                                     # and says so without a warning
        ok3, r3 = skeleton_plausibility(g[None], no_face, boxes=box[None])
    assert ok3[0] and r3[0] == []
    ok4, r4 = skeleton_plausibility(np.zeros((0, 8, 2)), np.zeros((0, 17, 2)), boxes=np.zeros((0, 4)))
    assert ok4.shape == (0,) and r4 == []                                  # no photos, no error


def test_derived_hand_objects_and_gaze():
    g = good_skeleton()
    call = g.copy()
    call[J["l_wrist"]] = [60, 22]                    # left hand at the head
    text = g.copy()
    text[J["r_wrist"]], text[J["l_wrist"]] = [47, 70], [53, 70]   # both hands together in front
    drink = g.copy()
    drink[J["r_wrist"]] = [45, 28]
    umbrella = g.copy()
    umbrella[J["l_wrist"]] = [66, 50]
    obj, holder = derive_objects(np.stack([call, text, drink, umbrella, g]),
                                 ["phoning", "texting_message", "drinking", "holding_an_umbrella", "jumping"])
    ph, dr, other = OBJECT_ID["cellphone"], OBJECT_ID["drink"], OBJECT_ID["other"]
    assert obj.tolist() == [[0, ph], [ph, ph], [dr, 0], [0, other], [0, 0]]
    gaze = derive_gaze_targets(np.stack([call, text]), ["phoning", "texting_message"], holder[:2])
    assert np.isnan(gaze[0]).all()
    np.testing.assert_allclose(gaze[1], [50, 70])


def test_stratified_folds():
    y = np.array([0] * 10 + [1] * 5 + [2] * 5)
    f = folds_by_label(y, 5, seed=0)
    for k in range(5):
        assert np.bincount(y[f == k], minlength=3).tolist() == [2, 1, 1]
    assert (folds_by_label(y, 5, seed=0) == f).all()
    with pytest.raises(ValueError, match="fewer than 5 folds"):
        folds_by_label(np.array([0] * 10 + [1] * 3), 5)


def test_errors_name_what_and_where(fake, tmp_path):
    with pytest.raises(Stanford40Error, match="does not exist"):
        load_stanford40(tmp_path / "nowhere")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "JPEGImages").mkdir()
    with pytest.raises(Stanford40Error, match="lacks XMLAnnotations/, ImageSplits/"):
        load_stanford40(tmp_path / "half")
    root = copy_root(fake, tmp_path)
    (root / "XMLAnnotations" / "phoning_002.xml").unlink()
    with pytest.raises(Stanford40Error, match="phoning_002.xml is missing"):
        load_stanford40(root)
    root2 = tmp_path / "c2"
    shutil.copytree(fake, root2)
    (root2 / "JPEGImages" / "drinking_003.jpg").write_bytes(b"not a jpeg at all")
    with pytest.raises(Stanford40Error, match="drinking_003.jpg is corrupt"):
        load_stanford40(root2)
    (root2 / "JPEGImages" / "drinking_003.jpg").unlink()
    with pytest.raises(Stanford40Error, match="drinking_003.jpg .* is missing"):
        load_stanford40(root2)
    root3 = tmp_path / "c3"
    shutil.copytree(fake, root3)
    (root3 / "XMLAnnotations" / "phoning_001.xml").write_text("<annotation><object>")
    with pytest.raises(Stanford40Error, match="phoning_001.xml is not valid XML"):
        load_stanford40(root3)


def test_keypoint_pickles_are_loaded_safely(tmp_path):
    good = tmp_path / "good.pkl"
    with open(good, "wb") as f:
        pickle.dump(np.ones((17, 2), np.float32), f)
    assert load_keypoints(good).shape == (17, 2)
    wrong = tmp_path / "wrong.pkl"
    with open(wrong, "wb") as f:
        pickle.dump(np.ones((16, 2), np.float32), f)
    with pytest.raises(Stanford40Error, match=r"wrong.pkl: expected a \(17, 2\)"):
        load_keypoints(wrong)
    nobody = tmp_path / "nobody.pkl"           # the detector found no person in the box
    with open(nobody, "wb") as f:
        pickle.dump(np.zeros((0, 2), np.float32), f)
    kp = load_keypoints(nobody)
    assert kp.shape == (17, 2) and np.isnan(kp).all()

    class Evil:
        def __reduce__(self):
            return (os.system, ("echo should-not-run",))

    evil = tmp_path / "evil.pkl"
    with open(evil, "wb") as f:
        pickle.dump(Evil(), f)
    with pytest.raises(Stanford40Error, match="only numpy arrays"):
        load_keypoints(evil)


@pytest.mark.skipif(not (paths.stanford40_dir() / "JPEGImages").is_dir(), reason="Stanford 40 subset not present")
def test_real_root():
    ds = load_stanford40(paths.stanford40_dir(), check_images=False)
    assert len(ds) == 800
    assert [int((ds.class_names == c).sum()) for c in DEFAULT_CLASSES] == [100] * 8
    assert np.bincount(ds.activity).tolist() == [600, 100, 100]
    assert ds.plausible.mean() > 0.9
    assert np.isfinite(ds.joints[ds.plausible][:, [J["head"], J["neck"]]]).all()
