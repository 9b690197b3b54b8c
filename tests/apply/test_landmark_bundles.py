"""A model bundle with the landmark cue (beyond the paper): fit -> save -> load -> predict on
photos, the fallback to the paper's fusion where the landmark models are missing, and the
refusal of a bundle whose cue file or manifest record is not what ``fit`` wrote.

The plumbing runs everywhere with stand-in landmark models; the round trip on real photos
with MediaPipe itself skips with the reason where mediapipe (or the photos) is missing."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pedphone_lib import paths
from pedphone_lib.apply import ModelBundleError, PedestrianActivityModel
from pedphone_lib.apply.bundle import LANDMARK_FILE
from pedphone_lib.apply.predict import run_predict
from pedphone_lib.realphoto import landmarks as L
from payloads import Payload, copy_bundle, edit_manifest, reseal, swap_npz_member
from fake_landmarks import _FakeModels, untrained_upstream

AVAILABLE, WHY = L.available()
STANFORD = paths.stanford40_dir()



def _fit(ds, root):
    model = PedestrianActivityModel(profile="smoke", seed=0, device="cpu", log=lambda *a: None, K=5,
                                    finetune_pose=False, landmark_cues=True).fit(ds)
    model.save(root / "M")
    return model


@pytest.fixture(scope="module")
def cue_bundle(tmp_path_factory):
    """A bundle with the landmark cue fitted on 18 drawn photos of 3 Stanford 40 classes, with
    stand-in landmark models."""
    from pedphone_lib.data.stanford40 import load_stanford40, write_fake_stanford40

    root = tmp_path_factory.mktemp("cue_bundle")
    mp = pytest.MonkeyPatch()
    try:
        untrained_upstream(root, mp)
        mp.setattr(L, "_Models", _FakeModels)
        mp.setattr(L, "available", lambda: (True, ""))
        ds = load_stanford40(write_fake_stanford40(root / "s40", n_train=6, seed=1), check_images=False)
        model = _fit(ds, root)
    finally:
        mp.undo()
    return {"model": model, "path": root / "M", "data": ds, "root": root}


@pytest.fixture
def marker(tmp_path):
    Payload.marker = tmp_path / "payload_ran"
    yield Payload.marker
    assert not Payload.marker.exists(), "a payload in a file ran"


@pytest.fixture
def fake_landmarks(monkeypatch):
    monkeypatch.setattr(L, "_Models", _FakeModels)
    monkeypatch.setattr(L, "available", lambda: (True, ""))





def _images(ds, rows):
    from pedphone_lib.data.schema import read_image

    return [read_image(ds.image_paths[i]) for i in rows]


def test_the_manifest_records_the_cue_and_load_gives_the_same_predictions(cue_bundle, fake_landmarks):
    man = json.loads((cue_bundle["path"] / "manifest.json").read_text())
    assert man["settings"]["landmark_cues"] is True and LANDMARK_FILE in man["files"]
    assert man["landmark_cue"]["in"] is True and man["landmark_cue"]["mediapipe"] == L.MEDIAPIPE_VERSION
    ds = cue_bundle["data"]
    rows = [0, 7, 13]
    images, boxes = _images(ds, rows), ds.boxes[rows]
    loaded = PedestrianActivityModel.load(cue_bundle["path"], device="cpu", log=lambda *a: None)
    assert loaded.landmark_status() == {"in_bundle": True, "used": True}
    for img, box in zip(images, boxes):
        a = cue_bundle["model"].predict_details(img, box[None])
        b = loaded.predict_details(img, box[None])
        assert {"landmark", "pred_paper", "proba_paper"} <= set(b)
        np.testing.assert_array_equal(a["pred"], b["pred"])
        np.testing.assert_allclose(a["proba"], b["proba"])
        np.testing.assert_allclose(a["landmark"], b["landmark"])
        rec = loaded.records(b, box[None])[0]
        assert set(rec["landmark_cue"]) == {"none", "texting", "phone_call"} and rec["activity_paper_cues"]
        assert rec["probabilities"][rec["activity"]] == max(rec["probabilities"].values())


def test_without_the_landmark_models_photos_fall_back_to_the_paper_fusion_with_a_warning(cue_bundle, tmp_path,
                                                                                         monkeypatch, capsys):
    import cv2

    monkeypatch.setattr(L, "available", lambda: (False, "mediapipe is not installed here"))
    loaded = PedestrianActivityModel.load(cue_bundle["path"], device="cpu", log=lambda *a: None)
    st = loaded.landmark_status()
    assert st["in_bundle"] and not st["used"] and "mediapipe is not installed here" in st["reason"]
    ds = cue_bundle["data"]
    img = _images(ds, [2])[0]
    det = loaded.predict_details(img, ds.boxes[[2]])
    assert "landmark" not in det
    np.testing.assert_array_equal(det["pred"], loaded.terms(img, ds.boxes[[2]], det["joints"])["pred"])
    # predict goes on, says so on stderr and in predictions.meta.json
    photo = tmp_path / "in" / "p.jpg"
    photo.parent.mkdir()
    cv2.imwrite(str(photo), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps({"p.jpg": [ds.boxes[2].tolist()]}))
    res = run_predict(cue_bundle["path"], [photo], tmp_path / "P", boxes_file=boxes, progress=False)
    assert res["exit_code"] == 0 and res["n_records"] == 1
    assert "warning: the bundle holds the landmark cue but mediapipe is not installed here" in capsys.readouterr().err
    meta = json.loads((tmp_path / "P" / "predictions.meta.json").read_text())
    assert meta["landmark_cue"]["used"] is False and "paper's fusion" in meta["landmark_cue"]["reason"]
    rec = json.loads((tmp_path / "P" / "predictions.jsonl").read_text().splitlines()[0])
    assert "landmark_cue" not in rec


def test_a_tampered_cue_file_is_refused(cue_bundle, tmp_path, fake_landmarks, marker):
    m = copy_bundle(cue_bundle, tmp_path, "damaged")
    data = bytearray((m / LANDMARK_FILE).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (m / LANDMARK_FILE).write_bytes(bytes(data))
    with pytest.raises(ModelBundleError, match=f"{LANDMARK_FILE} is damaged"):
        PedestrianActivityModel.load(m)
    # resealed by whoever changed it: the checksum passes, the content is still checked
    m = copy_bundle(cue_bundle, tmp_path, "cut")
    data = (m / LANDMARK_FILE).read_bytes()
    (m / LANDMARK_FILE).write_bytes(data[: len(data) // 2])
    reseal(m, LANDMARK_FILE)
    with pytest.raises(ModelBundleError, match=f"{LANDMARK_FILE} passed its checksum but cannot be read"):
        PedestrianActivityModel.load(m)
    m = copy_bundle(cue_bundle, tmp_path, "swapped")
    swap_npz_member(m / LANDMARK_FILE, m / LANDMARK_FILE, "classifier.X.npy")
    reseal(m, LANDMARK_FILE)
    with pytest.raises(ModelBundleError, match=f"{LANDMARK_FILE} passed its checksum but cannot be read"):
        PedestrianActivityModel.load(m)


def test_a_pickle_in_place_of_the_cue_file_never_runs(cue_bundle, tmp_path, fake_landmarks, marker):
    import pickle

    m = copy_bundle(cue_bundle, tmp_path)
    (m / LANDMARK_FILE).write_bytes(pickle.dumps(Payload()))
    reseal(m, LANDMARK_FILE)
    with pytest.raises(ModelBundleError, match=f"{LANDMARK_FILE} passed its checksum but cannot be read"):
        PedestrianActivityModel.load(m)


def test_a_manifest_whose_cue_record_disagrees_is_refused(cue_bundle, tmp_path):
    cases = [
        (lambda man: man["landmark_cue"].update({"in": False}), "'landmark_cue' says in = false but the setting"),
        (lambda man: man["landmark_cue"].update({"mediapipe": "0.10.9"}), "landmarks of mediapipe '0.10.9'.*refit"),
        (lambda man: man["landmark_cue"].update({"extra": 1}), r"unknown field\(s\) \['extra'\] in 'landmark_cue'"),
        (lambda man: man.update(landmark_cue="yes"), "field 'landmark_cue' must be an object"),
        (lambda man: man["settings"].update(landmark_cues="yes"), "setting 'landmark_cues' is \"yes\""),
    ]
    for k, (change, match) in enumerate(cases):
        m = copy_bundle(cue_bundle, tmp_path, f"M{k}")
        edit_manifest(m, change)
        with pytest.raises(ModelBundleError, match=match):
            PedestrianActivityModel.load(m)
    # the cue said to be in, its file not listed (and gone): refused before any file is read
    m = copy_bundle(cue_bundle, tmp_path, "unlisted")
    edit_manifest(m, lambda man: man["files"].pop(LANDMARK_FILE))
    (m / LANDMARK_FILE).unlink()
    with pytest.raises(ModelBundleError, match=f"{LANDMARK_FILE} is not listed"):
        PedestrianActivityModel.load(m)


def test_a_bundle_without_the_cue_says_so_and_predicts_as_before(bundle):
    man = json.loads((bundle["path"] / "manifest.json").read_text())
    assert man["landmark_cue"] == {"in": False} and LANDMARK_FILE not in man["files"]
    loaded = PedestrianActivityModel.load(bundle["path"], device="cpu")
    assert loaded.landmark_status() == {"in_bundle": False, "used": False} and loaded.landmark_fusion_ is None


def test_fitting_with_the_cue_where_the_models_are_missing_says_why_before_any_work(monkeypatch):
    monkeypatch.setattr(L, "available", lambda: (False, "no wheel for this Python"))
    with pytest.raises(L.LandmarksUnavailable, match="no wheel for this Python"):
        PedestrianActivityModel(landmark_cues=True).fit("pedphone:/nowhere")
    from pedphone_lib.apply.model import _want_landmarks

    assert _want_landmarks(None) is False and _want_landmarks(False) is False


@pytest.mark.skipif(not AVAILABLE, reason=f"landmark models unavailable: {WHY}")
@pytest.mark.skipif(not (STANFORD / "JPEGImages").is_dir(), reason=f"Stanford 40 photos not present at {STANFORD}")
def test_fit_predict_round_trip_with_mediapipe_on_real_photos(tmp_path, monkeypatch):
    """MediaPipe itself, on 15 real photos (5 each of texting, phoning, drinking): the bundle
    holds the cue, a loaded bundle predicts what the fitted model does, and predict writes the
    cue's probabilities into each image record."""
    from pedphone_lib.data.stanford40 import load_stanford40

    untrained_upstream(tmp_path, monkeypatch)
    ds = load_stanford40(STANFORD, classes=["texting_message", "phoning", "drinking"], max_per_class=5, seed=0)
    model = _fit(ds, tmp_path)
    assert model.manifest_["landmark_cue"]["in"] and (tmp_path / "M" / LANDMARK_FILE).is_file()
    rows = [0, 5, 10]
    photos = [Path(ds.image_paths[i]) for i in rows]
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps({p.name: [ds.boxes[i].tolist()] for p, i in zip(photos, rows)}))
    res = run_predict(tmp_path / "M", photos, tmp_path / "P", boxes_file=boxes, progress=False)
    assert res["exit_code"] == 0 and res["n_records"] == 3 and res["landmark_cue"] == {"in_bundle": True, "used": True}
    recs = [json.loads(line) for line in (tmp_path / "P" / "predictions.jsonl").read_text().splitlines()]
    for r, i in zip(recs, rows):
        direct = model.predict_details(ds.image_paths[i], ds.boxes[[i]])
        assert r["activity"] == ["none", "texting", "phone_call"][int(direct["pred"][0])]
        assert r["landmark_cue"] == pytest.approx(dict(zip(["none", "texting", "phone_call"],
                                                           direct["landmark"][0].round(4))), abs=1e-4)
