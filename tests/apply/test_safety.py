"""``fit`` and ``predict`` with files nobody vouches for: no code runs from a bundle, no
folder is replaced that the command did not write, one bad input is skipped and named
while every other input's results are written, and videos say how much of them was read."""
from __future__ import annotations

import argparse
import json
import os
import shutil

import cv2
import numpy as np
import pytest

from pedphone_lib.apply import ModelBundleError, PedestrianActivityModel
from pedphone_lib.apply.model import fit_cli, training_data_hash
from pedphone_lib.apply.predict import EXIT_OK, EXIT_SHORT, EXIT_SKIPPED, PredictError, read_boxes, run_predict
from pedphone_lib.io import OutputDirError
from payloads import Payload, copy_bundle, edit_manifest, reseal, swap_npz_member


@pytest.fixture
def marker(tmp_path):
    Payload.marker = tmp_path / "payload_ran"
    yield Payload.marker
    assert not Payload.marker.exists(), "a payload in a file ran"





# ------------------------------------------------------------------ a bundle runs no code
def test_a_pickle_in_place_of_a_bundle_file_is_refused_unread(bundle, tmp_path, marker):
    import pickle

    import torch

    for name, write in (("classifier.npz", lambda f: f.write_bytes(pickle.dumps(Payload()))),
                        ("pose.pt", lambda f: torch.save(Payload(), f)),
                        ("gaze.pt", lambda f: torch.save({"format": "pedphone-gaze/1", "x": Payload()}, f)),
                        ("ensemble.npz", lambda f: f.write_bytes(pickle.dumps(Payload())))):
        m = copy_bundle(bundle, tmp_path, name)
        write(m / name)
        reseal(m, name)
        with pytest.raises(ModelBundleError, match=f"{name} passed its checksum but cannot be read"):
            PedestrianActivityModel.load(m)


def test_one_value_swapped_for_a_payload_is_refused(bundle, tmp_path, marker):
    import torch

    m = copy_bundle(bundle, tmp_path, "pose")
    ck = torch.load(m / "pose.pt", weights_only=True)
    ck["settings"]["sigma"] = Payload()
    torch.save(ck, m / "pose.pt")
    reseal(m, "pose.pt")
    with pytest.raises(ModelBundleError, match="pose.pt passed its checksum but cannot be read"):
        PedestrianActivityModel.load(m)
    m = copy_bundle(bundle, tmp_path, "clf")
    swap_npz_member(m / "classifier.npz", m / "classifier.npz", "X_.npy")
    reseal(m, "classifier.npz")
    with pytest.raises(ModelBundleError, match="classifier.npz passed its checksum but cannot be read"):
        PedestrianActivityModel.load(m)


def test_a_manifest_that_save_does_not_write_is_refused(bundle, tmp_path):
    cases = [
        (lambda man: man["files"].update({"../../../../etc/hostname": "0" * 64}), "lists '../../../../etc/hostname'"),
        (lambda man: man.pop("settings"), "field 'settings' must be an object"),
        (lambda man: man.update(files=list(man["files"])), "field 'files' must map file names"),
        (lambda man: man["settings"].update(K="abc"), "setting 'K' is \"abc\", it must be None or a whole number"),
        (lambda man: man["settings"].update(surprise=1), r"unknown setting\(s\) \['surprise'\]"),
        (lambda man: man.update(format="pedphone-model/1"), "older bundle .* refit it with this version"),
        (lambda man: man["files"].update({"pose.pt": "not hex"}), "sha256 of pose.pt is not 64 hex digits"),
    ]
    for k, (change, match) in enumerate(cases):
        m = copy_bundle(bundle, tmp_path, f"M{k}")
        edit_manifest(m, change)
        with pytest.raises(ModelBundleError, match=match):
            PedestrianActivityModel.load(m)
    m = copy_bundle(bundle, tmp_path, "extra")
    (m / "notes.txt").write_text("x")
    with pytest.raises(ModelBundleError, match=r"holds \['notes.txt'\], which its manifest does not list"):
        PedestrianActivityModel.load(m)
    m = copy_bundle(bundle, tmp_path, "cut")
    data = (m / "ensemble.npz").read_bytes()
    (m / "ensemble.npz").write_bytes(data[: len(data) // 2])
    reseal(m, "ensemble.npz")
    with pytest.raises(ModelBundleError, match="ensemble.npz passed its checksum but cannot be read"):
        PedestrianActivityModel.load(m)


# ------------------------------------------------------------------ fit --out loses nothing
def _fit_args(train, out, overwrite=False):
    return argparse.Namespace(train=f"pedphone:{train}", out=str(out), overwrite=overwrite, profile="smoke", seed=0)


@pytest.fixture
def no_training(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("the training ran although --out was refused")

    monkeypatch.setattr(PedestrianActivityModel, "fit", fail)


def _tree(path):
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def test_fit_refuses_an_out_that_it_would_lose_before_any_work(bundle, tmp_path, no_training, capsys):
    work = tmp_path / "work"
    (work / "sub").mkdir(parents=True)
    (work / "precious.txt").write_text("mine")
    (work / "sub" / "notes.md").write_text("mine too")
    before = _tree(work)
    assert fit_cli(_fit_args(bundle["data"], work)) == 2
    assert "is not empty and is not a model bundle: it holds precious.txt, sub" in capsys.readouterr().err
    assert _tree(work) == before
    data_before = _tree(bundle["data"])
    for out in (bundle["data"], bundle["data"] / "images", bundle["data"].parent):
        assert fit_cli(_fit_args(bundle["data"], out)) == 2
        assert "input" in capsys.readouterr().err
    assert _tree(bundle["data"]) == data_before
    (tmp_path / "file.txt").write_text("x")
    assert fit_cli(_fit_args(bundle["data"], tmp_path / "file.txt" / "sub")) == 2
    assert "file.txt is a file" in capsys.readouterr().err
    # an earlier bundle is replaced only with --overwrite
    m = copy_bundle(bundle, tmp_path)
    assert fit_cli(_fit_args(bundle["data"], m)) == 2
    assert "already holds a model bundle; add --overwrite" in capsys.readouterr().err


def test_save_replaces_only_a_bundle_and_writes_into_an_empty_working_folder(bundle, tmp_path, monkeypatch):
    model = bundle["model"]
    m = copy_bundle(bundle, tmp_path)
    with pytest.raises(OutputDirError, match="add --overwrite"):
        model.save(m)
    model.save(m, overwrite=True)
    assert PedestrianActivityModel.load(m).K == model.K
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.chdir(empty)
    model.save(".")
    assert PedestrianActivityModel.load(empty).K == model.K
    assert sorted(p.name for p in tmp_path.iterdir() if "partial" in p.name) == []
    (empty / "mine.txt").write_text("x")
    with pytest.raises(OutputDirError, match="not a model bundle: it holds mine.txt"):
        model.save(".", overwrite=True)
    assert (empty / "mine.txt").read_text() == "x"


def test_fit_says_how_many_pedestrians_it_needs_before_the_work(bundle, tmp_path):
    from pedphone_lib.data.schema import load_dataset

    ds = load_dataset(bundle["data"]).where("train")
    three = ds.subset(np.isin(np.arange(len(ds)), [np.flatnonzero(ds.activity == c)[0] for c in range(3)]))
    with pytest.raises(ValueError, match=r"too few training pedestrians of none \(1\), texting \(1\).*at least 5"):
        PedestrianActivityModel(profile="smoke", K=5).fit(three, images=[])


def test_the_training_data_key_covers_joints_boxes_labels_and_images(bundle, tmp_path):
    from pedphone_lib.data.schema import load_dataset

    ds = load_dataset(bundle["data"]).where("train")
    base = training_data_hash(ds)
    assert training_data_hash(ds) == base
    for field, change in (("joints", lambda a: np.full_like(a, np.nan)), ("boxes", lambda a: a + 1),
                          ("activity", lambda a: (a + 1) % 3), ("hands", lambda a: a + 2)):
        other = ds.subset(np.ones(len(ds), bool))
        setattr(other, field, change(getattr(other, field).copy()))
        assert training_data_hash(other) != base, field
    img = tmp_path / "img.jpg"
    shutil.copyfile(ds.image_paths[0], img)
    data = bytearray(img.read_bytes())
    data[-10] ^= 1
    img.write_bytes(bytes(data))
    other = ds.subset(np.ones(len(ds), bool))
    other.image_paths = np.array([str(img)] + list(other.image_paths[1:]))
    assert training_data_hash(other) != base


# ------------------------------------------------------------------ predict: one bad input never costs the run
def _good_image(bundle, folder, name="good.jpg"):
    from pedphone_lib.data.schema import load_dataset

    ds = load_dataset(bundle["data"])
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ds.image_paths[0], folder / name)
    return folder / name, ds.boxes[0], tuple(int(v) for v in ds.image_size[0])


def test_a_mixed_run_skips_and_names_each_bad_input_and_writes_the_others(bundle, scene, tmp_path):
    ins = tmp_path / "in"
    good, box, (W, H) = _good_image(bundle, ins)
    for name in ("outside.jpg", "negative.jpg", "tiny_box.jpg", "huge.jpg", "framed.jpg"):
        shutil.copyfile(good, ins / name)
    cv2.imwrite(str(ins / "small.png"), np.full((60, 30, 3), 128, np.uint8))       # smaller than the detector
    shutil.copyfile(scene / "video.mp4" if (scene / "video.mp4").exists() else next(scene.glob("*.mp4")),
                    ins / "clip[1].mp4")                                             # a name with glob characters
    boxes = {"good.jpg": [list(map(float, box))], "outside.jpg": [[W + 10, 0, 20, 40]],
             "negative.jpg": [[-30, -30, 20, 40]], "tiny_box.jpg": [[1, 1, 0.5, 0.5]],
             "huge.jpg": [[0, 0, 1e9, 1e9]], "framed.jpg": {"0": [[0, 0, 20, 40]]}}
    (tmp_path / "b.json").write_text(json.dumps(boxes))
    out = tmp_path / "P"
    res = run_predict(bundle["path"], [ins], out, boxes_file=tmp_path / "b.json", progress=False, log=lambda *a: None)
    by = {os.path.basename(e["file"]): e for e in res["inputs"]}
    assert by["good.jpg"]["status"] == "ok" and by["clip[1].mp4"]["status"] == "ok"
    reasons = {k: v.get("reason", "") for k, v in by.items()}
    assert f"is not within the {W} x {H} px image" in reasons["outside.jpg"]
    assert "box 1 [-30, -30, 20, 40] is not within" in reasons["negative.jpg"]
    assert "box 1 [1, 1, 0.5, 0.5] is smaller than 4 x 16 px" in reasons["tiny_box.jpg"]
    assert "box 1 [0, 0, 1e+09, 1e+09] is not within" in reasons["huge.jpg"]
    assert "given per frame" in reasons["framed.jpg"]
    assert "small.png: the image is 30 x 60 px, smaller than the 43 x 86 px the detector needs" in reasons["small.png"]
    assert res["exit_code"] == EXIT_SKIPPED and len(res["failed"]) == 6
    recs = [json.loads(s) for s in (out / "predictions.jsonl").read_text().splitlines()]
    assert {os.path.basename(r["file"]) for r in recs} <= {"good.jpg", "clip[1].mp4"}
    assert [r["file"] for r in recs].count(str(good)) == 1
    meta = json.loads((out / "predictions.meta.json").read_text())
    assert meta["inputs"] == res["inputs"] and meta["exit_code"] == EXIT_SKIPPED
    assert by["clip[1].mp4"]["frames_decoded"] == 4 and (out / "clip[1]_annotated.mp4").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_predict_out_rules(bundle, tmp_path):
    ins = tmp_path / "in"
    good, box, _ = _good_image(bundle, ins)
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(OutputDirError, match="file.txt is a file"):
        run_predict(bundle["path"], [good], tmp_path / "file.txt" / "sub", progress=False)
    with pytest.raises(OutputDirError, match="inside the input"):
        run_predict(bundle["path"], [ins], ins / "out", progress=False)
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("x")
    with pytest.raises(OutputDirError, match="holds keep.txt"):
        run_predict(bundle["path"], [good], other, progress=False)
    out = tmp_path / "P"
    (tmp_path / "b.json").write_text(json.dumps({"good.jpg": [list(map(float, box))]}))
    run_predict(bundle["path"], [good], out, boxes_file=tmp_path / "b.json", progress=False, log=lambda *a: None)
    first = (out / "predictions.jsonl").read_bytes()
    with pytest.raises(OutputDirError, match="already holds a predict output.*--overwrite"):
        run_predict(bundle["path"], [good], out, progress=False)
    res = run_predict(bundle["path"], [good], out, boxes_file=tmp_path / "b.json", progress=False,
                      log=lambda *a: None, overwrite=True)
    assert res["exit_code"] == EXIT_OK and (out / "predictions.jsonl").read_bytes() == first


def test_bad_boxes_files_are_named_with_their_line_or_entry(tmp_path):
    cases = [
        ("missing.csv", "file,frame,x,y,w,h\na.jpg,,1,2,3\n", r"missing.csv: line 2: no value for h"),
        ("nan.csv", "file,frame,x,y,w,h\na.jpg,,nan,2,3,4\n", r"nan.csv: line 2: box 1 \[nan, 2, 3, 4\] holds a value"),
        ("frame.csv", "file,frame,x,y,w,h\nv.mp4,x1,1,2,3,4\n", r"frame.csv: line 2: frame 'x1'"),
        ("text.json", json.dumps({"a.jpg": [["1", 2, 3, 4]]}), r"text.json: 'a.jpg': box 1 must be 4 numbers"),
        ("ragged.json", json.dumps({"a.jpg": [[1, 2, 3, 4], [1, 2]]}), r"ragged.json: 'a.jpg': box 2 must be 4"),
        ("flat.json", json.dumps({"a.jpg": [1, 2, 3, 4]}), r"flat.json: 'a.jpg': expected a list of \[x, y, w, h\]"),
        ("frames.json", json.dumps({"v.mp4": {"one": [[1, 2, 3, 4]]}}), r"frames.json: 'v.mp4': frame 'one'"),
        ("zero.json", json.dumps({"a.jpg": [[1, 2, 0, 4]]}), r"zero.json: 'a.jpg': box 1 \[1, 2, 0, 4\]"),
    ]
    for name, text, match in cases:
        (tmp_path / name).write_text(text)
        with pytest.raises(PredictError, match=match) as e:
            read_boxes(tmp_path / name)
        assert "np.float64" not in str(e.value)
    (tmp_path / "latin.csv").write_bytes("file,frame,x,y,w,h\nb\xe9b\xe9.jpg,,1,2,3,4\n".encode("latin-1"))
    with pytest.raises(PredictError, match="latin.csv: not UTF-8 text"):
        read_boxes(tmp_path / "latin.csv")


# ------------------------------------------------------------------ videos say what was read
def _avi(path, n=30, size=(160, 120)):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    rng = np.random.default_rng(0)
    for _ in range(n):
        w.write(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    w.release()
    return path


def test_a_truncated_video_is_reported_short(bundle, tmp_path):
    full = _avi(tmp_path / "full.avi")
    cut = tmp_path / "cut.avi"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    res = run_predict(bundle["path"], [full, cut], tmp_path / "P", progress=False, log=lambda *a: None)
    by = {os.path.basename(e["file"]): e for e in res["inputs"]}
    assert by["full.avi"]["status"] == "ok" and by["full.avi"]["frames_decoded"] == 30
    c = by["cut.avi"]
    assert c["status"] == "short" and 0 < c["frames_decoded"] < c["frames_in_header"] == 30
    assert f"decoded {c['frames_decoded']} of the 30 frames its header announces" in c["reason"]
    assert res["exit_code"] == EXIT_SHORT


def test_a_video_failing_part_way_keeps_no_half_records_unless_asked(bundle, tmp_path, monkeypatch):
    from pedphone_lib.apply import tracks

    video = _avi(tmp_path / "v.avi", n=6)
    step = tracks.MultiPedestrianTracker.step

    def failing(self, frame, image, boxes=None, ids=None):
        if frame == 3:
            raise RuntimeError("decoder gave up")
        return step(self, frame, image, boxes, ids)

    monkeypatch.setattr(tracks.MultiPedestrianTracker, "step", failing)
    boxes = tmp_path / "b.json"
    boxes.write_text(json.dumps({"v.avi": {str(f): [[40, 10, 40, 100]] for f in range(6)}}))
    res = run_predict(bundle["path"], [video], tmp_path / "P", boxes_file=boxes, progress=False, log=lambda *a: None)
    e = res["inputs"][0]
    assert e["status"] == "skipped" and "failed at frame 3: RuntimeError: decoder gave up" in e["reason"]
    assert "dropped" in e["reason"] and res["exit_code"] == EXIT_SKIPPED
    assert (tmp_path / "P" / "predictions.jsonl").read_text() == ""
    assert not list((tmp_path / "P").glob("*.mp4")) and not list((tmp_path / "P").glob("*.avi"))
    res = run_predict(bundle["path"], [video], tmp_path / "K", boxes_file=boxes, progress=False, log=lambda *a: None,
                      keep_partial=True)
    e = res["inputs"][0]
    assert e["status"] == "partial" and e["records"] == 3 and "kept (--keep-partial)" in e["reason"]
    lines = (tmp_path / "K" / "predictions.jsonl").read_text().splitlines()
    assert sorted({json.loads(s)["frame"] for s in lines}) == [0, 1, 2]


def test_the_detector_never_hands_opencv_an_image_smaller_than_its_window():
    """OpenCV's HOG search corrupts memory on images below its window; the detector finds
    nobody there instead (run in a child process, since a crash would end the test run)."""
    import subprocess
    import sys

    code = ("import numpy as np\nfrom pedphone_lib.apply.detector import HogPedestrianDetector\n"
            "d = HogPedestrianDetector()\n"
            "for w, h in ((30, 200), (200, 30), (1, 1), (42, 85)):\n"
            "    assert len(d(np.full((h, w, 3), 90, np.uint8))[0]) == 0\n"
            "print(d.min_image_size())\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "(43, 86)"


def test_every_stored_setting_has_a_check():
    from pedphone_lib.apply.bundle import setting_checks

    assert set(setting_checks()) == {"profile", "seed", *PedestrianActivityModel.PIPELINE_PARAMS}
