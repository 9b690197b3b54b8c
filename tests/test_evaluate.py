"""The evaluate command's plumbing, the no-pose baseline, and (when the synthetic-trained
networks exist) the whole real-photo pipeline on a tiny drawn Stanford 40 layout."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from pedphone_lib import paths
from pedphone_lib.baseline import HogSvmBaseline, person_hog, square_crop
from pedphone_lib.constants import ACTIVITIES
from pedphone_lib.data.schema import DatasetWriter, make_record
from pedphone_lib.evaluate import EvaluateError, evaluate_cli, load_spec, parse_spec, write_results
from pedphone_lib.metrics import accuracy_summary
from pedphone_lib.realphoto import balance_fusion, balanced_rows, read_set_images, upstream_files
from pedphone_lib.io import read_table
from pedphone_lib.data.stanford40 import DEFAULT_CLASSES, load_stanford40, write_fake_stanford40


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    return write_fake_stanford40(tmp_path_factory.mktemp("s40e") / "root", n_train=8, n_test=4, seed=2,
                                 classes=("texting_message", "phoning", "drinking", "applauding"))


def test_parse_spec():
    assert parse_spec("stanford40:/a/b") == ("stanford40", paths.Path("/a/b"))
    assert parse_spec("pedphone:rel/dir")[0] == "pedphone"
    for bad in ("/a/b", "coco:/x", "stanford40:"):
        with pytest.raises(EvaluateError, match="expected 'stanford40:ROOT'"):
            parse_spec(bad)


def test_accuracy_summary_and_written_files(tmp_path):
    y = np.array([0, 0, 0, 1, 1, 2, 2, 2])
    p = np.array([0, 1, 0, 1, 1, 2, 0, 2])
    s = accuracy_summary(y, p)
    assert s["confusion"] == [[2, 1, 0], [0, 2, 0], [1, 0, 2]]
    assert s["per_class_accuracy"] == pytest.approx({"none": 2 / 3, "texting": 1.0, "phone_call": 2 / 3})
    assert s["overall_accuracy"] == pytest.approx(6 / 8)
    assert s["balanced_accuracy"] == pytest.approx((2 / 3 + 1 + 2 / 3) / 3)
    result = {"train": "a", "test": "b", "methods": {"m1": s, "m2": accuracy_summary(y, y)}}
    files = write_results(tmp_path, result, {"m1": p, "m2": y}, [f"id{i}" for i in range(8)], y)
    got = json.loads((tmp_path / "evaluate.json").read_text())
    assert got["methods"]["m1"]["confusion"] == s["confusion"]
    cols, rows = read_table(tmp_path / "accuracy.csv")
    assert cols == ["method", *ACTIVITIES, "overall", "balanced"] and rows[1][0] == "m2"
    assert float(rows[0][4]) == pytest.approx(0.75)
    cols, rows = read_table(tmp_path / "confusion_m1.csv")
    assert [r[1:] for r in rows] == [["2", "1", "0"], ["0", "2", "0"], ["1", "0", "2"]]
    cols, rows = read_table(files["predictions"])
    assert cols == ["id", "true", "pred_m1", "pred_m2"] and rows[1] == ["id1", "none", "texting", "none"]
    assert (tmp_path / "accuracy.md").is_file()


def test_balanced_rows():
    y = np.array([0] * 7 + [1] * 2 + [2] * 3)
    r = balanced_rows(y)
    assert np.bincount(y[r]).tolist() == [7, 7, 7]
    assert set(r[y[r] == 1]) == {7, 8}
    assert (balanced_rows(y) == r).all()


def test_balance_fusion_chooses_the_kernel_on_distinct_rows():
    from types import SimpleNamespace

    from pedphone_lib.classify import LateFusionSVM

    rng = np.random.default_rng(3)
    S = rng.random((160, 9))
    z = S[:, :6].sum(1) + rng.normal(0, 0.5, 160)
    y = np.digitize(z, np.percentile(z, [70, 85]))
    clf = SimpleNamespace(cues="pose_hands_gaze", C=1.0, kernel="cv", gamma="scale", seed=0,
                          train_scores_=S, y_=y)
    balance_fusion(clf, probability=False)
    want = LateFusionSVM(kernel="cv", class_weight="balanced", cv_scoring="balanced",
                         probability=False).fit(S, y)
    assert clf.fusion_.kernel_ == want.kernel_ == "linear"
    # chosen on the repeated rows, copies of a row on both sides of a split reward memorising
    rows = balanced_rows(y)
    assert LateFusionSVM(kernel="cv", probability=False).fit(S[rows], y[rows]).kernel_ == "rbf"
    # the scoring is used: on these unequal classes accuracy and balanced accuracy differ
    plain = LateFusionSVM(kernel="cv", class_weight="balanced", probability=False).fit(S, y)
    assert plain.cv_score_["linear/balanced"] != pytest.approx(want.cv_score_["linear/balanced"], abs=0.01)
    fixed = LateFusionSVM(kernel=want.kernel_, probability=False).fit(S[rows], y[rows])
    Q = rng.random((8, 9))
    np.testing.assert_allclose(clf.fusion_.decision_function(Q), fixed.decision_function(Q))


def test_keypoint_joints_swaps_in_the_named_joints_where_they_exist():
    from pedphone_lib.realphoto import keypoint_joints

    est = np.zeros((2, 8, 2))
    kp = np.ones((2, 8, 2))
    kp[1, 4] = np.nan  # photo 1 has no right-wrist keypoint
    out = keypoint_joints(est, kp, ("r_wrist", "head"))
    assert (out[0, [0, 4]] == 1).all() and (out[0, [1, 2, 3, 5, 6, 7]] == 0).all()
    assert (out[1, 4] == 0).all() and (out[1, 0] == 1).all()
    assert (keypoint_joints(est, kp)[0] == 1).all() and (keypoint_joints(est, kp)[1, 4] == 0).all()
    with pytest.raises(ValueError, match="unknown joints"):
        keypoint_joints(est, kp, ("nose",))


def test_square_crop_keeps_aspect():
    img = np.zeros((100, 200, 3), np.uint8)
    img[40:60, 90:110] = 255                      # a white square at the box centre
    crop = square_crop(img, [80, 30, 40, 40], (64, 128))
    assert crop.shape == (128, 64, 3)
    # The square stays square: 20 px of a 40-px-wide (extended to 40x80) box -> 32 x 32 px.
    ys, xs = np.nonzero(crop[..., 0] > 128)
    assert abs((ys.max() - ys.min()) - (xs.max() - xs.min())) <= 2
    with pytest.raises(ValueError, match="empty"):
        square_crop(img, [0, 0, 0, 10], (64, 128))


def test_baseline_learns_drawn_classes(fake):
    tr, te = load_stanford40(fake, split="train"), load_stanford40(fake, split="test")
    F = person_hog(read_set_images(tr), tr.boxes, (64, 96))
    assert F.shape == (len(tr), 7 * 11 * 36) and np.isfinite(F).all()
    m = HogSvmBaseline(size=(64, 96), Cs=(0.3, 3.0), inner_folds=2).fit(read_set_images(tr), tr.boxes, tr.activity)
    assert m.C_ in (0.3, 3.0) and set(m.inner_scores_) == {0.3, 3.0}
    acc = np.mean(m.predict(read_set_images(te), te.boxes) == te.activity)
    assert acc >= 0.75, acc
    with pytest.raises(ValueError, match="at least two classes"):
        HogSvmBaseline().fit_features(F[:3], np.zeros(3, int))


def _pedphone_dir(tmp_path):
    root = tmp_path / "ped"
    rng = np.random.default_rng(0)
    with DatasetWriter(root, "singles") as w:
        for i in range(6):
            j = np.array([[40, 20], [40, 35], [30, 37], [28, 55], [30, 70], [50, 37], [52, 55], [50, 70]], float)
            w.add(make_record(id=f"p{i}", image=f"images/p{i}.jpg", image_size=(80, 120), box=[10, 5, 60, 110],
                              joints=j, joint_vis=[2] * 8, hands=[[30, 75], [50, 75]], hand_vis=[2, 2],
                              objects=["none", "cellphone"], activity=i % 3, gaze_target=None, viewpoint=0.0,
                              split="train" if i < 4 else "test"),
                  rng.integers(0, 255, (120, 80, 3)).astype(np.uint8))
    return root


def test_load_spec_both_kinds(fake, tmp_path):
    tr = load_spec(f"stanford40:{fake}", "train")
    te = load_spec(f"stanford40:{fake}", "test", classes=["phoning", "drinking"])
    assert len(tr) == 24 and len(te) == 8 and set(te.split) == {"test"}
    ped = _pedphone_dir(tmp_path)
    assert len(load_spec(f"pedphone:{ped}", "train")) == 4
    assert len(load_spec(f"pedphone:{ped}", "test")) == 2
    assert set(load_spec(f"pedphone:{ped}", "train", classes=["texting"]).activity) == {1}
    with pytest.raises(EvaluateError, match="activity names"):
        load_spec(f"pedphone:{ped}", "train", classes=["phoning"])


def test_cli_reports_bad_input(tmp_path, capsys):
    args = argparse.Namespace(train=f"stanford40:{tmp_path / 'missing'}", test=f"stanford40:{tmp_path}",
                              classes=None, out=str(tmp_path / "out"), seed=0)
    assert evaluate_cli(args) == 2
    assert "does not exist" in capsys.readouterr().err
    args.train = "nonsense"
    assert evaluate_cli(args) == 2
    assert "expected 'stanford40:ROOT'" in capsys.readouterr().err


def _have_upstream() -> bool:
    try:
        upstream_files("smoke", 0)
        return True
    except (FileNotFoundError, ImportError):
        return False


_orig = upstream_files

# The two whole-pipeline checks need the smoke profile's pose and gaze networks.  The smoke run
# in test_notebooks.py calls them right after its notebooks have trained those networks (so a
# clean clone runs them too); the tests below run them on networks already in data/.
SKIP_NO_UPSTREAM = pytest.mark.skipif(not _have_upstream(),
                                      reason="smoke pose/gaze networks not trained (notebooks 01, 04)")


def check_whole_pipeline(root, out):
    """The command end to end: pose fine-tuning, ESVMs, gaze, fusion, pose-only fusion,
    baseline, files, on the drawn layout ``root`` (8 train / 4 test photos per class)."""
    from pedphone_lib.realphoto import pipeline

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pipeline, "upstream_files", lambda profile=None, seed=0: _orig("smoke", seed))
        mp.setitem(pipeline.SETTINGS, "smoke",
                   {**pipeline.SETTINGS["smoke"], "finetune_epochs": 2, "crossfit": 2, "K": 10})
        args = argparse.Namespace(train=f"stanford40:{root}", test=f"stanford40:{root}", classes=None,
                                  out=str(out), seed=0)
        assert evaluate_cli(args) == 0
    res = json.loads((out / "evaluate.json").read_text())
    assert res["n_train"] == 24 and res["n_test"] == 12 and res["overlap"] == 0
    # the root's photos of a class that is not evaluated pre-train the pose network
    extra = sorted({p.name.rsplit("_", 1)[0] for p in (root / "JPEGImages").glob("*.jpg")} - set(DEFAULT_CLASSES))
    if extra:
        assert res["pose_pretrained"]["classes"] == extra and res["pose_pretrained"]["n_photos"] > 0
    else:
        assert res["pose_pretrained"] is None
    from pedphone_lib.realphoto.landmarks import available

    paper = {"multi_cue_fusion", "pose_only_fusion", "baseline_hog_svm"}
    assert res["landmark_cues"] == available()[0]
    assert set(res["methods"]) == (paper | {"paper_fusion", "landmark_cue"} if res["landmark_cues"] else paper)
    for s in res["methods"].values():
        assert np.sum(s["confusion"]) == 12
    assert set(res["phone_share_by_class"]) == set(res["methods"])
    shares = res["phone_share_by_class"]["multi_cue_fusion"]
    assert shares and set(shares) <= set(DEFAULT_CLASSES) and all(0 <= v <= 1 for v in shares.values())
    cols, rows = read_table(out / "predictions.csv")
    assert len(rows) == 12 and cols[-1] == "class"
    assert {"pred_multi_cue_fusion", "pred_pose_only_fusion", "pred_baseline_hog_svm"} <= set(cols)


def check_other_classes_train_the_classifier(root, out):
    """``--classes all --test-classes default`` on a layout with a class outside the eight:
    its photos train the classifier and the baseline (held-out joints), the test set is the
    eight classes'; and the cross-validation with those photos keeps the scored photos' folds
    and never scores an added one."""
    from pedphone_lib.realphoto import RealPhotoPipeline, cross_validate, pipeline
    from pedphone_lib.realphoto import other_classes as oc

    extra = sorted({p.name.rsplit("_", 1)[0] for p in (root / "JPEGImages").glob("*.jpg")} - set(DEFAULT_CLASSES))
    assert extra, "the layout needs a class outside the eight"
    n_extra = len(load_stanford40(root, classes=extra, split="train"))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pipeline, "upstream_files", lambda profile=None, seed=0: _orig("smoke", seed))
        mp.setitem(pipeline.SETTINGS, "smoke",
                   {**pipeline.SETTINGS["smoke"], "finetune_epochs": 2, "crossfit": 2, "K": 10})
        args = argparse.Namespace(train=f"stanford40:{root}", test=f"stanford40:{root}", classes=["all"],
                                  test_classes=["default"], max_others=None, out=str(out), seed=0)
        assert evaluate_cli(args) == 0
    res = json.loads((out / "evaluate.json").read_text())
    assert res["n_other_class_photos"] == n_extra and res["n_train"] == 24 + n_extra and res["n_test"] == 12
    assert res["pose_pretrained"]["classes"] == extra    # Q's pose pre-trained on the others' people
    for s in res["methods"].values():
        assert np.sum(s["confusion"]) == 12

    ds = load_stanford40(root, split="train")
    images = read_set_images(ds)
    pipe = RealPhotoPipeline(profile="smoke", K=5, upstream_profile="smoke", log=lambda *a: None).load_upstream()
    joints = pipe.pose_synthetic_.predict(images, ds.boxes)["joints"]
    plain = cross_validate(pipe, ds, images, joints, n_folds=4, methods=("fusion",), unbalanced=False)
    wide = oc.cross_validate_with_others(pipe, ds, images, joints, root, n_others=3, n_folds=4,
                                         cache_dir=out / "work", log=lambda *a: None)
    assert wide["n_others"] == 3 and wide["classes"] == extra
    np.testing.assert_array_equal(wide["folds"], plain["folds"])
    for k in ("fusion/pose_only", "fusion/pose_hands_gaze"):
        assert wide["pred"][k].shape == (len(ds),) and ((wide["pred"][k] >= 0) & (wide["pred"][k] < 3)).all()
    rows = oc.comparison_rows(ds.activity, plain["pred"], wide["pred"], 3, n_boot=50)
    assert [r[0] for r in rows] == ["multi-cue fusion"] * 2 + ["pose only (fusion)"] * 2
    assert rows[0][6] == "" and rows[1][6] == pytest.approx(rows[1][5] - rows[0][5])


def test_cross_validate_refuses_extra_scores_with_train_only_rows(fake):
    from pedphone_lib.realphoto import cross_validate

    ds = load_stanford40(fake, split="train", check_images=False)
    with pytest.raises(ValueError, match="give extra or train_only"):
        cross_validate(None, ds, [], np.zeros((len(ds), 8, 2)), extra={"x": {}}, train_only=np.ones(len(ds), bool))


def test_other_class_photos_are_of_the_classes_not_evaluated(fake):
    from pedphone_lib.realphoto.other_classes import other_class_photos

    ds = load_stanford40(fake, split="train", max_per_class=3)     # the eight's unscored photos stay out
    others = other_class_photos(fake, ds)
    assert set(others.class_names.tolist()) == {"applauding"} and len(others) == 8
    assert (others.activity == 0).all() and not set(others.ids.tolist()) & set(ds.ids.tolist())


def test_choose_others_spreads_over_the_classes():
    from types import SimpleNamespace

    from pedphone_lib.realphoto.other_classes import choose_others

    pool = SimpleNamespace(class_names=np.array(["a"] * 10 + ["b"] * 2 + ["c"] * 6))
    rows = choose_others(pool, 7, seed=1)
    names = pool.class_names[rows]
    assert len(set(rows.tolist())) == 7 and (np.diff(rows) > 0).all()
    assert sorted(np.unique(names, return_counts=True)[1].tolist()) == [2, 2, 3]   # b gives its 2, a and c the rest
    np.testing.assert_array_equal(rows, choose_others(pool, 7, seed=1))
    assert len(choose_others(pool, None)) == 18 and len(choose_others(pool, 50)) == 18
    with pytest.raises(ValueError):
        choose_others(pool, 0)


def check_cross_validation_keeps_each_fold_out(root):
    """Neighbours and best-matching exemplars of a held-out row always come from other folds,
    every cue set and method predicts every row, and the baseline runs on the same folds."""
    from pedphone_lib.realphoto import RealPhotoPipeline, cross_validate

    ds = load_stanford40(root, split="train")
    images = read_set_images(ds)
    pipe = RealPhotoPipeline(profile="smoke", K=5, upstream_profile="smoke", log=lambda *a: None).load_upstream()
    pipe.pose_ = pipe.pose_synthetic_
    joints = pipe.pose_.predict(images, ds.boxes)["joints"]
    cv = cross_validate(pipe, ds, images, joints, n_folds=4,
                        baseline=HogSvmBaseline(size=(64, 96), Cs=(1.0,), inner_folds=2))
    f = cv["folds"]
    assert np.bincount(f).tolist() == [6] * 4
    for i in range(len(ds)):
        assert (f[cv["idx"][i]] != f[i]).all()
        used = cv["best_exemplar"][i][cv["best_exemplar"][i] >= 0]
        assert (f[used] != f[i]).all()
    assert {"fusion/pose_only", "map/pose_hands_gaze", "baseline",
            "fusion/pose_hands_gaze/unbalanced"} <= set(cv["pred"])
    for k, p in cv["pred"].items():
        assert ((p >= 0) & (p < 3)).all(), k
    np.testing.assert_allclose(cv["proba"].sum(1), 1.0, atol=1e-6)


@SKIP_NO_UPSTREAM
def test_whole_pipeline_on_a_drawn_layout(fake, tmp_path):
    check_whole_pipeline(fake, tmp_path / "out")


@SKIP_NO_UPSTREAM
def test_other_classes_train_the_classifier(fake, tmp_path):
    check_other_classes_train_the_classifier(fake, tmp_path / "out")


@SKIP_NO_UPSTREAM
def test_cross_validation_keeps_each_fold_out(fake):
    check_cross_validation_keeps_each_fold_out(fake)


def test_phone_shares_count_the_photos_sent_to_a_phone_class():
    from pedphone_lib.evaluate import phone_shares

    names = ["drinking", "drinking", "drinking", "drinking", "reading", "phoning"]
    pred = [0, 1, 2, 0, 0, 2]
    assert phone_shares(names, pred) == {"drinking": 0.5, "phoning": 1.0, "reading": 0.0}

