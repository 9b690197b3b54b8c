"""Stage artefacts and caches: keyed by what they were made from, the key checked on read
with a message naming the notebook to rerun, damaged files rebuilt rather than crashing or
being half-used, and a stage killed mid-write leaving the earlier artefacts intact."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from pedphone_lib import io, paths
from pedphone_lib.classify.stage import load_stage_cues
from pedphone_lib.data import DatasetWriter, load_dataset, make_record
from pedphone_lib.pose import stage

from fake_pose import FakePose

TESTS = Path(__file__).resolve().parent


# ------------------------------------------------------------------ the keyed npz cache
def _damage(path, how):
    data = path.read_bytes()
    path.write_bytes(b"" if how == "zero-byte" else data[: len(data) // 2])


@pytest.mark.parametrize("how", ["zero-byte", "truncated"])
def test_damaged_npz_is_a_missing_cache(tmp_path, how):
    p = tmp_path / "c.npz"
    io.save_npz(p, key=np.array("K1"), x=np.arange(5000.0))
    assert io.read_npz_cache(p, "K1")["x"].shape == (5000,)
    assert io.read_npz_cache(p, "K2") is None
    assert io.read_npz_cache(tmp_path / "nowhere.npz", "K1") is None
    _damage(p, how)
    assert io.read_npz_cache(p, "K1") is None


# ------------------------------------------------------------------ pose estimates (01)
def _write_set(root, name, kind, n, seed, shift=0):
    rng = np.random.default_rng(seed)
    with DatasetWriter(root / name, kind=kind) as w:
        if kind == "sequences":
            w.add_sequence("q0", 30, "test")
        for i in range(n):
            img = rng.integers(0, 255, (120, 80, 3), dtype=np.uint8)
            joints = np.column_stack([20 + 5 * np.arange(8) % 40, 10 + 12 * np.arange(8)]).astype(float) + shift
            w.add(make_record(id=f"{name}{i}", image=f"images/{i}.png", image_size=(80, 120), box=(10, 5, 60, 110),
                              joints=joints, joint_vis=[2] * 8, hands=joints[[4, 7]], hand_vis=[2, 2],
                              objects=["none", "none"], activity=i % 3, gaze_target=None, viewpoint=0.0,
                              split="test" if i % 3 == 0 else "train",
                              sequence="q0" if kind == "sequences" else None,
                              frame=i if kind == "sequences" else None), img)


@pytest.fixture()
def data_root(tmp_path, monkeypatch):
    monkeypatch.setenv("PEDPHONE_DATA", str(tmp_path / "data"))
    root = paths.dataset_dir("smoke", 0)
    _write_set(root, "singles", "singles", 9, 2)
    _write_set(root, "sequences", "sequences", 4, 3)
    return root


@pytest.mark.parametrize("how", ["zero-byte", "truncated"])
def test_write_estimates_rebuilds_a_damaged_file(data_root, how):
    fin, pre = FakePose("fin"), FakePose("pre")
    files = stage.write_estimates("smoke", 0, fin, pre, log=lambda *a: None)
    good = stage.load_estimates("smoke", 0, "singles")
    _damage(files["singles"], how)
    logs = []
    stage.write_estimates("smoke", 0, fin, pre, log=logs.append)
    again = stage.load_estimates("smoke", 0, "singles")
    assert any("wrote" in m and "singles" in m for m in logs)
    assert set(again) == set(good) and all(np.array_equal(again[k], good[k]) for k in good)


def test_estimates_of_an_older_dataset_are_refused(data_root):
    fin, pre = FakePose("fin"), FakePose("pre")
    files = stage.write_estimates("smoke", 0, fin, pre, log=lambda *a: None)
    z = io.load_npz(files["singles"])
    io.save_npz(files["singles"], **{**z, "data_key": np.array("KEY-OF-AN-OLDER-DATASET")})
    with pytest.raises(paths.StaleStageOutput, match="estimates_singles.npz.*rerun 01_pose_finetuning.ipynb"):
        stage.load_estimates("smoke", 0, "singles")
    with pytest.raises(paths.StaleStageOutput, match="estimates_singles.npz.*rerun 01_pose_finetuning.ipynb"):
        stage.estimates_key("smoke", 0, "singles")
    stage.write_estimates("smoke", 0, fin, pre, log=lambda *a: None)      # rebuilt: current again
    assert stage.estimates_key("smoke", 0, "singles") == str(stage.load_estimates("smoke", 0, "singles")["key"])


def test_dataset_regenerated_with_the_same_ids_makes_estimates_stale(data_root):
    fin, pre = FakePose("fin"), FakePose("pre")
    stage.write_estimates("smoke", 0, fin, pre, log=lambda *a: None)
    old = stage.load_estimates("smoke", 0, "sequences")
    _write_set(data_root, "sequences", "sequences", 4, 99)          # same ids, other images
    with pytest.raises(paths.StaleStageOutput, match="estimates_sequences.npz.*01_pose_finetuning"):
        stage.load_estimates("smoke", 0, "sequences")
    stage.write_estimates("smoke", 0, fin, pre, log=lambda *a: None)
    new = stage.load_estimates("smoke", 0, "sequences")
    assert new["ids"].tolist() == old["ids"].tolist() and not np.allclose(new["joints"], old["joints"])


# ------------------------------------------------------------ what notebook 05 reads (03, 04)
def _stage_artefacts(root, made_from=None):
    ds = load_dataset(root / "singles")
    est = stage.load_estimates("smoke", 0, "singles")
    key = est["key"] if made_from is None else made_from
    train = np.flatnonzero(ds.split == "train")
    E = len(train)
    work3 = paths.work_dir("smoke", 0, "03_esvm")
    io.save_npz(work3 / "scores_singles.npz", ids=ds.ids, p=np.full((len(ds), 2, E), 0.5), made_from=key)
    io.save_npz(work3 / "ensemble.npz", exemplar_ped=np.arange(E), exemplar_hand=np.zeros(E, int),
                exemplar_object=np.zeros(E, int), muted=np.zeros(E, bool), exemplar_ids=ds.ids[train], made_from=key)
    io.save_npz(paths.work_dir("smoke", 0, "04_gaze") / "features_singles.npz", ids=ds.ids,
                features=np.zeros((len(ds), 169), np.float32), valid=np.ones(len(ds), bool), made_from=key)


def test_stage_cues_check_what_their_inputs_were_made_from(data_root):
    stage.write_estimates("smoke", 0, FakePose("fin"), FakePose("pre"), log=lambda *a: None)
    _stage_artefacts(data_root)
    cues = load_stage_cues("smoke", 0)
    assert cues["p"].shape[0] == 9 and cues["gaze"].shape == (9, 169)
    work3 = paths.work_dir("smoke", 0, "03_esvm")
    z = io.load_npz(work3 / "scores_singles.npz")
    io.save_npz(work3 / "scores_singles.npz", **{**z, "made_from": np.array("OLDER-ESTIMATES")})
    with pytest.raises(paths.StaleStageOutput, match="scores_singles.npz.*rerun 03_exemplar_svms.ipynb"):
        load_stage_cues("smoke", 0)
    _stage_artefacts(data_root)
    gz = paths.work_dir("smoke", 0, "04_gaze") / "features_singles.npz"
    z = io.load_npz(gz)
    del z["made_from"]                                    # written before artefacts carried keys
    io.save_npz(gz, **z)
    with pytest.raises(paths.StaleStageOutput, match="features_singles.npz.*rerun 04_gaze_pathway.ipynb"):
        load_stage_cues("smoke", 0)
    # new estimates (here: another pose network) make every later artefact stale
    _stage_artefacts(data_root)
    stage.write_estimates("smoke", 0, FakePose("fin2"), FakePose("pre"), log=lambda *a: None)
    with pytest.raises(paths.StaleStageOutput, match="rerun 03_exemplar_svms.ipynb"):
        load_stage_cues("smoke", 0)


class _FakeEnsemble:
    """The parts of an ExemplarSVMEnsemble that the stage-03 writer calls (three exemplars)."""

    muted_, exemplar_ped_ = np.zeros(3, bool), np.arange(3)

    def training_scores(self, rows):
        return np.full((len(rows), 2, 3), 0.25, np.float32)

    def features(self, ds, joints, boxes, rows):
        return rows

    def score_features(self, rows):
        return np.full((len(rows), 2, 3), 0.75, np.float32)

    def save(self, path, **extra):
        return io.save_npz(path, weights=np.zeros((3, 4)), **extra)


def test_esvm_stage_files_record_the_estimates_they_were_made_from(data_root):
    from pedphone_lib.hands import stage as hands_stage

    stage.write_estimates("smoke", 0, FakePose("fin"), FakePose("pre"), log=lambda *a: None)
    ds = load_dataset(data_root / "singles")
    train, test = np.flatnonzero(ds.split == "train"), np.flatnonzero(ds.split == "test")
    joints = hands_stage.estimated_joints("smoke", 0, ds.ids)
    out = hands_stage.write_scores("smoke", 0, ds, _FakeEnsemble(), joints, train, test, train,
                                   np.full((len(test), 2, 3), 0.5, np.float32), "estimated")
    key = stage.estimates_key("smoke", 0, "singles")
    assert sorted(out["files"]) == ["ensemble", "scores", "scores_annotated"]
    for f in out["files"].values():
        assert str(io.load_npz(f)["made_from"]) == key


def test_classifier_records_the_estimates_it_was_fitted_on(tmp_path):
    from pedphone_lib.classify import ActivityClassifier
    from pedphone_lib.classify.standin import standin_cues

    d = standin_cues(60, 0, seed=0)
    ex = {k: d[k] for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted")}
    clf = ActivityClassifier(K=10, quiet=True).fit(d["boxes"], d["y"], joints=d["joints"], gaze_features=d["gaze"],
                                                   hand_scores=d["p"], exemplars=ex)
    clf.save(tmp_path / "keyed.npz", made_from="EST-A")
    clf.save(tmp_path / "older.npz")
    assert isinstance(ActivityClassifier.load(tmp_path / "keyed.npz", made_from="EST-A"), ActivityClassifier)
    assert isinstance(ActivityClassifier.load(tmp_path / "older.npz"), ActivityClassifier)
    for name in ("keyed.npz", "older.npz"):
        with pytest.raises(paths.StaleStageOutput, match=f"{name}.*rerun 05_pose_neighbours_fusion.ipynb"):
            ActivityClassifier.load(tmp_path / name, made_from="EST-B")


def test_stage_classifier_is_refused_when_missing_stale_or_from_another_split(data_root):
    from pedphone_lib.classify import ActivityClassifier
    from pedphone_lib.classify.stage import classifier_path, load_stage_classifier
    from pedphone_lib.classify.standin import standin_cues

    with pytest.raises(paths.MissingStageOutput, match="K = 10 classifier.*05_pose_neighbours_fusion"):
        load_stage_classifier("smoke", 0, 10)
    d = standin_cues(60, 0, seed=0)
    ex = {k: d[k] for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted")}
    ids = np.array([f"p{i:03d}" for i in range(60)])
    ActivityClassifier(K=10, quiet=True).fit(d["boxes"], d["y"], joints=d["joints"], gaze_features=d["gaze"],
                                             hand_scores=d["p"], exemplars=ex, ids=ids).save(
        classifier_path("smoke", 0, 10), made_from="EST-A")
    clf = load_stage_classifier("smoke", 0, 10, made_from="EST-A", train_ids=ids)
    assert clf.K_ == 10 and list(clf.train_ids_) == list(ids)
    with pytest.raises(paths.StaleStageOutput, match="rerun 05_pose_neighbours_fusion"):
        load_stage_classifier("smoke", 0, 10, made_from="EST-B")
    with pytest.raises(paths.StaleStageOutput, match="another train split"):
        load_stage_classifier("smoke", 0, 10, made_from="EST-A", train_ids=ids[::-1])


def test_gaze_stage_features_record_their_estimates():
    from pedphone_lib.gaze.features import stage_features

    class Ext:
        def transform_dataset(self, ds, joints, progress=False, desc=""):
            return np.zeros((len(joints), 169), np.float32), np.ones(len(joints), bool)

    class DS:
        ids = np.array(["a", "b"])

    art = stage_features(Ext(), DS(), {"ids": np.array(["b", "a"]), "joints": np.zeros((2, 8, 2)),
                                       "key": np.array("EST-KEY")}, "x", progress=False)
    assert str(art["made_from"]) == "EST-KEY"


# ------------------------------------------------------------------ real-photo pose cache (10)
class _FakeCPM:
    key = "synthetic-cpm"
    history = {"iterations": 1, "seconds": 0.0, "loss": [1.0], "epoch_loss": [1.0]}

    def test_scales(self):
        return (1.0,)

    def predict(self, images, boxes):
        return {"joints": np.stack([np.full((8, 2), float(im.mean())) for im in images])}


def _photo_pipeline(calls):
    from pedphone_lib.realphoto import RealPhotoPipeline

    pipe = RealPhotoPipeline(profile="smoke", seed=0, log=lambda *a: None)
    pipe.pose_synthetic_ = _FakeCPM()

    def finetune(images, boxes, targets, rows=None, desc=""):
        calls.append(desc)
        net = _FakeCPM()
        if desc.startswith("fold "):       # fold f's network answers f + 1 px off the synthetic one
            base, off = net.predict, int(desc.split()[-1]) + 1
            net.predict = lambda images, boxes: {"joints": base(images, boxes)["joints"] + off}
        return net

    pipe.finetune = finetune
    return pipe


def test_crossfit_pose_cache_is_keyed_by_the_image_bytes(tmp_path):
    _write_set(tmp_path, "photos", "singles", 8, 5)
    ds = load_dataset(tmp_path / "photos")
    images = [ds.image(i) for i in range(len(ds))]
    cache = tmp_path / "pose_crossfit.npz"
    calls = []
    first = _photo_pipeline(calls).estimate_joints(ds, images, final=False, cache=cache)
    n = len(calls)
    assert n >= 2 and cache.is_file()
    again = _photo_pipeline(calls).estimate_joints(ds, images, final=False, cache=cache)
    assert len(calls) == n and np.array_equal(again["joints"], first["joints"])
    assert first["joints_seen"].shape == (8, 8, 2) and np.isfinite(first["joints_seen"]).all()
    assert np.array_equal(again["joints_seen"], first["joints_seen"])      # stored beside the held-out joints
    # a photo's held-out joints come from the other half's network, its "seen" ones from its own half's
    gap = (first["joints_seen"] - first["joints"])[:, 0, 0]
    np.testing.assert_allclose(gap, np.where(first["fold"] == 0, 1.0, -1.0), atol=1e-9)
    # the same starting network read from another folder (a moved data folder): still reused
    moved = _photo_pipeline(calls)
    moved.upstream_ = {"pose": str(tmp_path / "elsewhere" / "cpm_finetuned.pt")}
    moved.estimate_joints(ds, images, final=False, cache=cache)
    assert len(calls) == n
    # the same ids, boxes and keypoints, one photo's pixels changed: recomputed
    changed = [im.copy() for im in images]
    changed[3][0, 0] ^= 1
    _photo_pipeline(calls).estimate_joints(ds, changed, final=False, cache=cache)
    assert len(calls) == 2 * n
    for how in ("zero-byte", "truncated"):
        _damage(cache, how)
        out = _photo_pipeline(calls).estimate_joints(ds, images, final=False, cache=cache)
        assert np.array_equal(out["joints"], first["joints"])
    assert len(calls) == 4 * n


# ------------------------------------------------------------------ a stage killed mid-write
KILLED_WRITER = textwrap.dedent("""
    import os, sys, time
    sys.path.insert(0, {tests!r})
    from pedphone_lib import io
    from pedphone_lib.pose import stage
    from fake_pose import FakePose

    real_replace = os.replace

    def slow_replace(src, dst):
        # the new file is being written; the parent kills us before it lands
        open({ready!r}, "w").close()
        time.sleep(60)
        real_replace(src, dst)

    io.os.replace = slow_replace
    stage.write_estimates("smoke", 0, FakePose("fin-new"), FakePose("pre"), log=print)
""")


def test_pose_stage_killed_mid_write_leaves_earlier_artefacts_and_next_run_is_right(data_root, tmp_path):
    stage.write_estimates("smoke", 0, FakePose("fin-old"), FakePose("pre"), log=lambda *a: None)
    sdir = stage.stage_dir("smoke", 0)
    before = {p.name: p.read_bytes() for p in sdir.iterdir()}
    dataset_before = (data_root / "singles" / "records.jsonl").read_bytes()
    ready = tmp_path / "ready"
    env = {**os.environ, "PYTHONPATH": str(TESTS.parent)}
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER.format(tests=str(TESTS), ready=str(ready))],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        t0 = time.time()
        while not ready.exists():
            assert child.poll() is None, child.communicate()
            assert time.time() - t0 < 600, "the writer never reached its write"
            time.sleep(0.05)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    # the earlier artefacts are exactly as they were, and still read as current
    assert {p.name: p.read_bytes() for p in sdir.iterdir() if not p.name.startswith(".")} == before
    assert (data_root / "singles" / "records.jsonl").read_bytes() == dataset_before
    old_key = str(io.load_npz(sdir / "estimates_singles.npz")["key"])
    assert str(stage.load_estimates("smoke", 0, "singles")["key"]) == old_key
    # the next run writes the new estimates (the killed run's hidden temporary file is never read)
    fin = FakePose("fin-new")
    stage.write_estimates("smoke", 0, fin, FakePose("pre"), log=lambda *a: None)
    assert fin.calls == 2
    new = stage.load_estimates("smoke", 0, "singles")
    ref = FakePose("fin-new").predict_set(load_dataset(data_root / "singles"))
    assert np.array_equal(new["joints"], ref["joints"])


def test_gpdm_bank_records_the_sequences_it_was_fitted_on(tmp_path):
    from pedphone_lib.tracking import models as tm

    tm.save_bank(tmp_path / "keyed.npz", {}, made_from="SEQ-A")
    tm.save_bank(tmp_path / "older.npz", {})
    assert tm.load_bank(tmp_path / "keyed.npz", made_from="SEQ-A") == {}
    assert tm.load_bank(tmp_path / "older.npz") == {}
    for name in ("keyed.npz", "older.npz"):
        with pytest.raises(paths.StaleStageOutput, match=f"{name}.*rerun 07_gpdm_tracking.ipynb"):
            tm.load_bank(tmp_path / name, made_from="SEQ-B")
