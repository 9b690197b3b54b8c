"""Applying a trained model: the bundle's save/load, predict on good and bad files, box
association, the pose-network scheduler, the detector's helpers and the street scene."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pedphone_lib.apply import (ModelBundleError, MultiPedestrianTracker, PedestrianActivityModel, associate,
                                iou_matrix, nms, recall_by_height, schedule)
from pedphone_lib.apply.predict import PredictError, read_boxes, run_predict
from pedphone_lib.constants import ACTIVITIES, JOINTS


# ------------------------------------------------------------------ association, scheduling
def test_iou_and_nms_on_hand_made_boxes():
    a = np.array([[0, 0, 10, 10], [20, 0, 10, 10]])
    b = np.array([[5, 0, 10, 10], [0, 0, 10, 10], [100, 100, 5, 5]])
    m = iou_matrix(a, b)
    assert m.shape == (2, 3)
    assert m[0, 1] == pytest.approx(1.0) and m[0, 0] == pytest.approx(50 / 150) and m[1, 2] == 0
    keep = nms(np.array([[0, 0, 10, 10], [1, 0, 10, 10], [50, 50, 10, 10]]), np.array([0.5, 0.9, 0.1]), 0.5)
    assert keep.tolist() == [1, 2]


def test_association_is_optimal_not_greedy():
    # track 0 overlaps both detections; greedy on track 0 would steal track 1's only match
    tracks = np.array([[0, 0, 10, 20], [6, 0, 10, 20]])
    dets = np.array([[5, 0, 10, 20], [1, 0, 10, 20], [200, 0, 10, 20]])
    matches, lost, new = associate(tracks, dets, min_iou=0.3)
    assert sorted(map(tuple, matches.tolist())) == [(0, 1), (1, 0)]
    assert lost.tolist() == [] and new.tolist() == [2]
    m, lost, new = associate(tracks, np.zeros((0, 4)))
    assert len(m) == 0 and lost.tolist() == [0, 1] and new.tolist() == []
    # below the overlap threshold nothing is matched
    m, lost, new = associate(np.array([[0, 0, 10, 10]]), np.array([[8, 8, 10, 10]]), min_iou=0.3)
    assert len(m) == 0 and lost.tolist() == [0] and new.tolist() == [0]


def test_scheduler_gives_the_budget_to_the_least_recently_measured():
    last = {3: 10, 1: 7, 5: None, 2: 7, 4: 12}
    assert schedule(last, 2) == [5, 1]          # never measured first, then the oldest (ties by id)
    assert schedule(last, 3) == [5, 1, 2]
    assert schedule(last, None) == [5, 1, 2, 3, 4]
    assert schedule(last, 0) == []
    # round robin: with budget B every track is measured once every ceil(N / B) frames
    last = {k: None for k in range(5)}
    seen = []
    for t in range(6):
        chosen = schedule(last, 2)
        seen.append(chosen)
        for k in chosen:
            last[k] = t
    assert seen[:3] == [[0, 1], [2, 3], [4, 0]]
    gaps = {k: np.diff([t for t, c in enumerate(seen) if k in c]) for k in range(5)}
    assert all((g <= 3).all() for g in gaps.values())


def test_recall_by_height_counts_matched_boxes_per_bin():
    truth = np.array([[0, 0, 30, 60], [100, 0, 50, 150], [0, 0, 30, 60]])
    frames = np.array([0, 0, 1])
    dets = np.array([[1, 0, 30, 60], [300, 0, 50, 150]])
    r = recall_by_height(truth, frames, dets, np.array([0, 0]), bins=(0, 100, 1e9))
    assert r[0]["n"] == 2 and r[0]["recall"] == pytest.approx(0.5)
    assert r[1]["n"] == 1 and r[1]["recall"] == 0.0


def test_read_boxes_json_and_csv(tmp_path):
    j = tmp_path / "b.json"
    j.write_text(json.dumps({"a.jpg": [[1, 2, 3, 4]], "v.mp4": {"0": [[0, 0, 5, 5], [1, 1, 5, 5]]}}))
    b = read_boxes(j)
    assert b["a.jpg"].shape == (1, 4) and b["v.mp4"][0].shape == (2, 4)
    c = tmp_path / "b.csv"
    c.write_text("file,frame,x,y,w,h\na.jpg,,1,2,3,4\nv.mp4,3,0,0,5,5\n")
    b = read_boxes(c)
    assert b["a.jpg"].tolist() == [[1, 2, 3, 4]] and b["v.mp4"][3].shape == (1, 4)
    c.write_text("file,frame,x,y,w,h\na.jpg,,1,2,0,4\n")
    with pytest.raises(PredictError, match="positive size"):
        read_boxes(c)


def test_model_is_a_scikit_learn_estimator():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    m = PedestrianActivityModel(profile="smoke", seed=3, K=7, finetune_pose=False)
    p = m.get_params()
    assert p["K"] == 7 and p["seed"] == 3 and p["finetune_pose"] is False and "pipeline_params" not in p
    c = clone(m).set_params(K=9)
    assert c.K == 9 and m.K == 7
    with pytest.raises(NotFittedError, match="not fitted"):
        m.predict(np.zeros((10, 10, 3), np.uint8), [[0, 0, 5, 5]])
    with pytest.raises(ValueError, match="profile"):
        PedestrianActivityModel(profile="huge").fit("pedphone:/nowhere")
    with pytest.raises(ValueError, match="K must be at least 1"):
        PedestrianActivityModel(K=0).fit("pedphone:/nowhere")


# ------------------------------------------------------------------ the street scene
def test_scene_writes_video_and_ground_truth(scene):
    import cv2

    from pedphone_lib.data.scene import generate_scene, load_scene

    meta, ds, video = load_scene(scene)
    cap = cv2.VideoCapture(str(video))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert n == 4 and meta["n_frames"] == 4
    assert ds.kind == "sequences" and set(ds.sequence) <= {"p00", "p01", "p02"}
    assert set(ds.frame) == {0, 1, 2, 3} and len(ds) == meta["n_records"]
    assert all(m["height_px"] > 0 for m in ds.meta)
    # same seed, same ground truth
    again = generate_scene("smoke", 5, scene.parent / "S2", n_frames=4, n_people=3, progress=False)
    records = "ground_truth/records.jsonl"
    assert (scene / records).read_bytes() == (again / records).read_bytes()


# ------------------------------------------------------------------ a small fitted bundle (conftest.py)
def test_save_load_round_trip_gives_identical_predictions(bundle):
    from pedphone_lib.data.schema import load_dataset

    ds = load_dataset(bundle["data"]).where("test")
    images = [ds.image(i) for i in range(len(ds))]
    a = bundle["model"].predict_details(images, ds.boxes)
    loaded = PedestrianActivityModel.load(bundle["path"], device="cpu")
    b = loaded.predict_details(images, ds.boxes)
    assert np.array_equal(a["pred"], b["pred"])
    np.testing.assert_array_equal(a["proba"], b["proba"])
    np.testing.assert_array_equal(a["joints"], b["joints"])
    assert loaded.predict_proba(images, ds.boxes).shape == (len(ds), 3)
    assert loaded.K == 5 and loaded.finetune_pose is False and list(loaded.classes_) == list(bundle["model"].classes_)
    man = json.loads((bundle["path"] / "manifest.json").read_text())
    assert man["training_data"]["n"] == int((load_dataset(bundle["data"]).split == "train").sum())
    assert len(man["training_data"]["sha256"]) == 64 and man["library_version"]
    assert set(man["files"]) >= {"pose.pt", "gaze.pt", "ensemble.npz", "classifier.npz"}


def test_a_damaged_or_foreign_bundle_is_refused(bundle, tmp_path):
    bad = tmp_path / "M"
    shutil.copytree(bundle["path"], bad)
    f = bad / "ensemble.npz"
    data = bytearray(f.read_bytes())
    data[len(data) // 2] ^= 0xFF
    f.write_bytes(bytes(data))
    with pytest.raises(ModelBundleError, match="ensemble.npz is damaged"):
        PedestrianActivityModel.load(bad)
    shutil.rmtree(bad)
    shutil.copytree(bundle["path"], bad)
    (bad / "pose.pt").unlink()
    with pytest.raises(ModelBundleError, match="pose.pt is missing"):
        PedestrianActivityModel.load(bad)
    shutil.rmtree(bad)
    shutil.copytree(bundle["path"], bad)
    man = json.loads((bad / "manifest.json").read_text())
    man["library_version"] = "0.0.0-other"
    (bad / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ModelBundleError, match="made by pedphone_lib '0.0.0-other'"):
        PedestrianActivityModel.load(bad)
    with pytest.raises(ModelBundleError, match="does not exist"):
        PedestrianActivityModel.load(tmp_path / "nothing")


def test_predict_on_good_and_bad_files_writes_the_good_ones(bundle, scene, tmp_path):
    from pedphone_lib.data.schema import load_dataset

    ds = load_dataset(bundle["data"])
    good = tmp_path / "in" / "good.jpg"
    good.parent.mkdir()
    shutil.copyfile(ds.image_paths[0], good)
    (tmp_path / "in" / "broken.jpg").write_bytes(b"not an image")
    (tmp_path / "in" / "broken.mp4").write_bytes(b"not a video")
    boxes = tmp_path / "boxes.json"
    boxes.write_text(json.dumps({"good.jpg": [list(map(float, ds.boxes[0]))]}))
    out = tmp_path / "P"
    res = run_predict(bundle["path"], [tmp_path / "in", scene], out, boxes_file=boxes, progress=False,
                      log=lambda *a: None)
    assert set(res["failed"]) == {str(tmp_path / "in" / "broken.jpg"), str(tmp_path / "in" / "broken.mp4")}
    assert str(good) in res["ok"] and len(res["ok"]) == 2
    lines = [json.loads(s) for s in (out / "predictions.jsonl").read_text().splitlines()]
    img_recs = [r for r in lines if r["file"] == str(good)]
    assert len(img_recs) == 1 and img_recs[0]["box"] == [round(float(v), 1) for v in ds.boxes[0]]
    r = img_recs[0]
    assert list(r["joints"]) == ["head", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist"]
    assert r["activity"] in ("none", "texting", "phone_call")
    assert sum(r["probabilities"].values()) == pytest.approx(1.0, abs=1e-3)
    assert set(r["cues"]) == {"gaze", "hand", "prior"}
    assert (out / "good_annotated.jpg").is_file() and (out / "scene_annotated.mp4").is_file()
    assert not list(out.glob(".*partial*"))
    # a file that is not a folder given as --out is refused before any work
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="not a folder"):
        run_predict(bundle["path"], [good], tmp_path / "afile", progress=False)


def test_tracker_with_given_boxes_and_budget(bundle, scene):
    """With ids given, each person is one track; a budget of 1 measures one track per frame,
    round robin, and the exemplar SVMs run once per track in ``esvm_every`` frames."""
    from pedphone_lib.data.scene import load_scene

    _, ds, _ = load_scene(scene)
    model = PedestrianActivityModel.load(bundle["path"], device="cpu")
    tr = MultiPedestrianTracker(model, None, budget=1, esvm_every=3, use_tracker=False)
    measured, esvm = [], []
    for t in range(4):
        rows = np.flatnonzero(ds.frame == t)
        res = tr.step(t, ds.image(int(rows[0])), ds.boxes[rows], ids=[int(s[1:]) for s in ds.sequence[rows]])
        assert len(res) == len(rows)
        measured.append(sum(r["measured"] for r in res))
        esvm.append(sum(r["esvm"] for r in res))
        for r in res:
            assert r["proba"].shape == (3,) and np.isfinite(r["joints"]).all()
    assert measured[1:] == [1, 1, 1]
    n0 = len(np.flatnonzero(ds.frame == 0))
    assert esvm[0] == n0 and esvm[1] == esvm[2] == 0 and esvm[3] == n0


def test_match_to_truth_pairs_tracks_and_people_frame_by_frame():
    from types import SimpleNamespace

    from pedphone_lib.apply.tracks import match_to_truth

    recs = [{"frame": 0, "track": 7, "box": [51, 0, 10, 20], "activity": "texting"},
            {"frame": 0, "track": 3, "box": [0, 0, 10, 20], "activity": "phone_call"},
            {"frame": 0, "track": 9, "box": [300, 0, 10, 20], "activity": "none"},
            {"frame": 2, "track": 3, "box": [0, 0, 10, 20], "activity": "none"}]

    class Truth(SimpleNamespace):
        def __len__(self):
            return 3

    truth = Truth(frame=np.array([0, 0, 1]), boxes=np.array([[0, 0, 10, 20], [50, 0, 10, 20], [1, 0, 10, 20]]),
                  activity=np.array([0, 1, 0]))
    m = match_to_truth(recs, truth)
    assert m["track"].tolist() == [3, 7, -1] and m["pred"].tolist() == [2, 1, -1]
    assert m["iou"][0] == pytest.approx(1.0) and m["n_unmatched_predictions"] == 2


def test_tracks_start_tentative_and_end_after_misses():
    """Detector boxes -> tracks: a box seen at one detector run only is dropped, a matched
    track moves with its detections and ends after ``max_misses`` unmatched runs."""
    a, b, c = [100, 100, 40, 100], [300, 100, 40, 100], [500, 100, 40, 100]
    script = {0: [a, b], 1: [a], 2: [[104, 100, 40, 100], c], 3: [c], 4: [c], 5: [c]}
    calls = []

    def detector(image):
        calls.append(1)
        return np.array(script[len(calls) - 1], float), None

    tr = MultiPedestrianTracker(None, detector, detect_every=1, max_misses=2, min_hits=2)
    img = np.zeros((480, 640, 3), np.uint8)
    seen = []
    for f in range(6):
        tr.update_boxes(f, img)
        seen.append({tid: (t.hits, t.box[0]) for tid, t in tr.tracks.items()})
    assert set(seen[0]) == {0, 1}                   # two tentative tracks
    assert set(seen[1]) == {0}                      # b missed once while tentative: dropped
    assert seen[2][0] == (3, 104.0) and 2 in seen[2]
    assert 0 in seen[4] and 0 not in seen[5]        # a: missed at frames 3, 4, 5 -> gone after the third
    assert seen[5][2][0] == 4                      # c: matched at frames 2-5


def test_tracks_between_detector_runs_are_confirmed_and_refreshed_by_a_local_search():
    """A tentative track is confirmed (or dropped) by a search around its box two frames
    later, not by another whole-frame run; whole-frame runs come every ``detect_every``."""
    a, b = np.array([100, 100, 40, 100.0]), np.array([400, 100, 40, 100.0])

    class Detector:
        def __init__(self):
            self.full, self.near = [], []

        def __call__(self, image):
            self.full.append(1)
            return np.array([a, b]), np.ones(2)

        def detect_near(self, image, boxes):
            self.near.append(len(boxes))
            # the person of track a has walked 6 px right; b was a false box: nothing there
            out = np.array([a + [6, 0, 0, 0] if abs(bx[0] - a[0]) < 50 else [np.nan] * 4 for bx in boxes])
            return out, np.where(np.isfinite(out[:, 0]), 1.0, -np.inf)

    det = Detector()
    tr = MultiPedestrianTracker(None, det, detect_every=10, confirm_gap=2)
    img = np.zeros((480, 640, 3), np.uint8)
    for f in range(10):
        tr.update_boxes(f, img)
        if f == 1:
            assert set(tr.tracks) == {0, 1} and all(t.hits == 1 for t in tr.tracks.values())
    assert len(det.full) == 1 and det.near == [2]        # one local search of both tentative boxes
    assert set(tr.tracks) == {0} and tr.tracks[0].hits == 2 and tr.tracks[0].det_frame == 2
    assert tr.tracks[0].velocity[0] > 0                    # moving right, carried between runs
    assert tr.tracks[0].box[0] > a[0] + 6
    tr.update_boxes(10, img)
    assert len(det.full) == 2


def test_a_detector_in_a_second_thread_is_matched_a_fixed_number_of_frames_later():
    """With ``detector_lag`` the run started at frame t is matched at t + lag against the
    tracks' boxes of frame t, whatever the thread's speed: the same tracks every time."""
    import time as _time

    def detector(image):
        _time.sleep(0.01)
        x = 100 + 3 * image[0, 0, 0]                   # the person walks 3 px per frame
        return np.array([[x, 100, 40, 100.0]]), np.ones(1)

    def run():
        tr = MultiPedestrianTracker(None, detector, detect_every=4, detector_lag=2, min_hits=2)
        seen = []
        for f in range(12):
            tr.update_boxes(f, np.full((480, 640, 3), f, np.uint8))
            seen.append({t: (k.hits, round(float(k.box[0]), 3)) for t, k in tr.tracks.items()})
        tr.close()
        return seen, tr.counts["detector_runs"]

    seen, runs = run()
    assert runs == 3                                     # started at frames 0, 4, 8
    assert seen[1] == {} and set(seen[2]) == {0}         # frame 0's boxes arrive at frame 2
    assert seen[6][0][0] == 2                            # frame 4's run confirms the track at frame 6
    assert seen[6][0][1] > 100 + 3 * 4                   # carried on from where frame 4 saw it
    assert run() == (seen, runs)


def _frame_records(k: int) -> list[dict]:
    joints = {n: [40.0 + 3 * i + k, 30.0 + 12 * i, 0.9] for i, n in enumerate(JOINTS)}
    return [{"activity": ACTIVITIES[k % 3], "box": [20.0 + k, 15.0, 60.0, 140.0], "joints": joints, "track": 0,
             "probabilities": {a: 1.0 / 3 for a in ACTIVITIES}}]


def test_annotated_frames_written_by_the_helper_thread_match_the_frame_loop(tmp_path):
    import cv2

    from pedphone_lib.apply.predict import AnnotatedVideoWriter, annotate
    from pedphone_lib.data.scene import open_video_writer

    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 255, (176, 144, 3), dtype=np.uint8) for _ in range(7)]
    inline, inline_path = open_video_writer(tmp_path / "inline", 30.0, (144, 176))
    for k, f in enumerate(frames):
        inline.write(cv2.cvtColor(annotate(f, _frame_records(k)), cv2.COLOR_RGB2BGR))
    inline.release()
    cv_writer, helper_path = open_video_writer(tmp_path / "helper", 30.0, (144, 176))
    helper = AnnotatedVideoWriter(cv_writer, depth=2)
    for k, f in enumerate(frames):
        helper.write(f, _frame_records(k))
    helper.close()
    # the same frames in the same order: the same encoded bytes
    assert helper_path.read_bytes() == inline_path.read_bytes()


def test_labels_of_overlapping_people_do_not_cover_each_other_and_stay_in_the_image():
    from pedphone_lib.apply.predict import annotate, place_labels

    def overlap(a, b):
        return not (a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1])

    # three people side by side, one at the right edge, one at the top
    boxes = [(100, 60, 40, 120), (110, 62, 40, 118), (125, 58, 45, 125), (300, 40, 30, 90), (50, 0, 30, 80)]
    sizes = [(80, 14)] * len(boxes)
    rects = place_labels(boxes, sizes, (320, 240))
    assert rects[0] == (100, 46, 180, 60)                   # the first: just above its box
    for i, a in enumerate(rects):
        assert 0 <= a[0] and a[2] <= 320 and 0 <= a[1] and a[3] <= 240 and (a[2] - a[0], a[3] - a[1]) == (80, 14)
        assert not any(overlap(a, b) for b in rects[:i])
    assert rects[3][2] == 320 and rects[4][1] == 0            # moved inside the image
    recs = [dict(_frame_records(0)[0], box=[float(v) for v in b]) for b in boxes[:3]]
    img = annotate(np.zeros((240, 320, 3), np.uint8), recs)
    assert img.shape == (240, 320, 3) and img.any()


def test_an_error_in_the_drawing_thread_reaches_the_frame_loop(tmp_path):
    from pedphone_lib.apply.predict import AnnotatedVideoWriter
    from pedphone_lib.data.scene import open_video_writer

    cv_writer, _ = open_video_writer(tmp_path / "bad", 30.0, (64, 48))
    w = AnnotatedVideoWriter(cv_writer, depth=1)
    w.write(np.zeros((48, 64, 3), np.uint8), [{"activity": "dancing"}])   # not an activity
    with pytest.raises(ValueError, match="not in tuple"):
        w.write(np.zeros((48, 64, 3), np.uint8), [])
    w.close()
