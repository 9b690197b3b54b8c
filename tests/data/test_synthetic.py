"""The synthetic generator: determinism, split stratification, ground-truth consistency."""
import hashlib
from pathlib import Path

import numpy as np
import pytest

from pedphone_lib.constants import CELLPHONE, HAND_ARM, HAND_RATIO_R
from pedphone_lib.data import load_dataset
from pedphone_lib.data import synthetic as syn
from pedphone_lib.data.render import Camera, Placement, draw_parts
from pedphone_lib.data.scenarios import make_person

TINY = {"n_singles": 24, "n_sequences": 2, "sequence_train": 1, "sequence_frames": 8,
        "n_pose_pretrain": 4, "n_gaze_pretrain": 4}


def _digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    base = tmp_path_factory.mktemp("syn")
    a = syn.generate_all("smoke", 3, out=base / "a", workers=1, settings=TINY, progress=False)
    return base, a


def test_all_corpora_load(tiny):
    _, root = tiny
    for c in syn.CORPORA:
        ds = load_dataset(root / c)
        assert len(ds) > 0
    seq = load_dataset(root / "sequences")
    assert seq.kind == "sequences" and len(seq.sequences()) == 2
    assert {s["split"] for s in seq.manifest["sequences"]} == {"train", "test"}
    assert all(s["fps"] == 30.0 for s in seq.manifest["sequences"])
    for rows in seq.sequences().values():
        assert seq.frame[rows].tolist() == list(range(len(rows)))      # contiguous frames
        assert len(set(seq.activity[rows].tolist())) >= 2               # the activity changes
        assert (seq.image_size[rows] == seq.image_size[rows[0]]).all()  # fixed scene size
        assert (seq.heights[rows] > 120).all() and (seq.heights[rows] < 400).all()
    gz = load_dataset(root / "gaze_pretrain")
    assert np.isfinite(gz.gaze_target).all()
    assert (load_dataset(root / "pose_pretrain").joint_vis > 0).all()


def test_same_seed_same_bytes_other_seed_other_bytes(tiny):
    base, a = tiny
    b = syn.generate_all("smoke", 3, out=base / "b", workers=2, settings=TINY, progress=False)
    c = syn.generate_all("smoke", 4, out=base / "c", workers=1, settings=TINY, progress=False, corpora=("singles",))
    da, db, dc = _digest(a), _digest(b), _digest(c)
    assert da == db                          # also independent of the number of workers
    singles = {k: v for k, v in da.items() if k.startswith("singles/images")}
    other = {k: v for k, v in dc.items() if k.startswith("singles/images")}
    assert singles.keys() == other.keys()
    assert all(singles[k] != other[k] for k in singles)
    assert da["singles/records.jsonl"] != dc["singles/records.jsonl"]


def test_split_is_stratified_by_activity():
    acts, split = syn._plan_singles(0, 1586, (0.6, 0.2, 0.2), 0.25)
    assert len(acts) == 1586
    counts = np.bincount(acts)
    assert counts.tolist() == [952, 317, 317]
    for a in range(3):
        frac = np.mean(split[acts == a] == "test")
        assert abs(frac - 0.25) <= 1.0 / counts[a] + 1e-9
    assert abs(np.mean(split == "test") - 0.25) < 0.005


def test_joints_and_hands_inside_image_where_labelled(tiny):
    _, root = tiny
    for c in syn.CORPORA:
        ds = load_dataset(root / c)
        w, h = ds.image_size[:, 0:1], ds.image_size[:, 1:2]
        for pts, vis in ((ds.joints, ds.joint_vis), (ds.hands, ds.hand_vis)):
            lab = vis > 0
            assert ((pts[..., 0] >= 0) & (pts[..., 0] <= w) & (pts[..., 1] >= 0) & (pts[..., 1] <= h))[lab].all(), c
        # the image on disk has the size the record states
        img = ds.image(0)
        assert (img.shape[1], img.shape[0]) == tuple(ds.image_size[0])


def test_hand_centres_lie_beyond_the_wrist_on_the_forearm_line(tiny):
    _, root = tiny
    ds = load_dataset(root / "singles")
    ts, perp = [], []
    for hand, (e, w) in enumerate(HAND_ARM):
        E, W, H = ds.joints[:, e], ds.joints[:, w], ds.hands[:, hand]
        d = W - E
        L = np.linalg.norm(d, axis=1)
        ok = (L > 0.04 * ds.heights)               # forearm not foreshortened to a point
        t = np.sum((H - E) * d, 1) / np.maximum(L ** 2, 1e-9)
        n = np.abs(d[:, 0] * (H - E)[:, 1] - d[:, 1] * (H - E)[:, 0]) / np.maximum(L, 1e-9)
        ts.append(t[ok])
        perp.append((n / ds.heights)[ok])
    ts, perp = np.concatenate(ts), np.concatenate(perp)
    assert len(ts) > 20
    assert np.mean(ts > 1.0) > 0.85                     # beyond the wrist ...
    assert 1.05 < np.median(ts) < 1.2 / 1.0 + 0.25      # ... near eq. 1's 1/r = 1.2
    assert np.median(perp) < 0.02 and np.mean(perp < 0.05) > 0.9   # close to the line
    # eq. 1 is a good but not perfect estimate of the true centre
    est = ds.joints[:, [3, 6]] + (ds.joints[:, [4, 7]] - ds.joints[:, [3, 6]]) / HAND_RATIO_R
    err = np.linalg.norm(est - ds.hands, axis=2) / ds.heights[:, None]
    assert 0.0 < np.median(err) < 0.03


def test_objects_are_drawn_where_labels_say():
    """Pixels change around the labelled hand when the held object is drawn."""
    hits = 0
    for k in range(12):
        rng = np.random.default_rng(k)
        p = make_person(rng, activity=1 + k % 2, walking=False)
        cam = Camera(f=800.0, cx=0.0, cy=0.0, height=1.4)
        place = Placement(np.array([0.0, 0.0, 6.0]), float(rng.uniform(-40, 40)))
        parts, v = syn.person_parts(p, place, cam)
        ext = syn.parts_extent(parts)
        syn.shift_parts(parts, (20 - ext[0], 20 - ext[1]))
        cam.cx, cam.cy = 20 - ext[0], 20 - ext[1]
        W, H = int(ext[2] - ext[0] + 40), int(ext[3] - ext[1] + 40)
        with_obj = np.full((H, W, 3), 128, np.uint8)
        without = with_obj.copy()
        light = np.array([0.3, -0.9])
        draw_parts(with_obj, parts, light)
        objs = syn.object_names(p)
        hand = objs.index("cellphone")
        assert p.objects[hand] is not None
        draw_parts(without, [q for q in parts if q.tag != f"obj_{'rl'[hand]}"], light)
        diff = np.abs(with_obj.astype(int) - without.astype(int)).sum(2) > 30
        j, jv, hands, hv = syn.annotate(p, v, parts)
        if not diff.any():
            continue   # the phone is hidden behind the body from this side
        ys, xs = np.nonzero(diff)
        centre = np.array([xs.mean(), ys.mean()])
        box_h = ext[3] - ext[1]
        assert np.linalg.norm(centre - hands[hand]) < 0.12 * box_h
        # and nothing changes far from the hand
        far = np.hypot(xs - hands[hand][0], ys - hands[hand][1]) > 0.2 * box_h
        assert far.mean() < 0.02
        hits += 1
    assert hits >= 8


def test_labels_match_activities(tiny):
    _, root = tiny
    ds = load_dataset(root / "singles")
    phone = (ds.objects == CELLPHONE).any(1)
    assert phone[ds.activity > 0].all()              # texting and calls hold a phone
    for i in np.flatnonzero(ds.activity == 1):       # texting looks at the phone
        assert ds.meta[i]["gaze_on_object"]
    assert {m["variant"] for m in ds.meta} - {"texting", "phone_call"} <= set(syn.NONE_VARIANTS)
    assert (ds.heights >= 0.7 * 80).all() and (ds.heights <= 1.3 * 500).all()


def test_ensure_synthetic_regenerates_only_when_stale(isolated_dirs, monkeypatch):
    calls = []
    monkeypatch.setattr(syn, "generate_all", lambda profile, seed, **kw: calls.append((profile, seed)))
    root = syn.ensure_synthetic("smoke", 0, progress=False)
    assert calls == [("smoke", 0)] and root.name == "smoke-s0"
    # pretend it was generated by the current generator
    for c in syn.CORPORA:
        (root / c).mkdir(parents=True, exist_ok=True)
        (root / c / "manifest.json").write_text(
            '{"generator_version": "%s", "settings_hash": "%s"}' % (syn.GENERATOR_VERSION,
                                                                    syn.settings_hash(syn.SETTINGS["smoke"])))
    syn.ensure_synthetic("smoke", 0, progress=False)
    assert len(calls) == 1
    (root / "singles" / "manifest.json").write_text('{"generator_version": "0.0", "settings_hash": "x"}')
    syn.ensure_synthetic("smoke", 0, progress=False)
    assert len(calls) == 2


def test_a_changed_scenario_mix_makes_the_cached_corpus_stale(monkeypatch):
    before = syn.settings_hash(syn.SETTINGS["smoke"])
    monkeypatch.setitem(syn.NONE_VARIANTS, "drink_mouth", syn.NONE_VARIANTS["drink_mouth"] + 0.05)
    assert syn.settings_hash(syn.SETTINGS["smoke"]) != before


def test_confuser_weights_follow_their_observed_shares():
    """Every weight set by an observational study is within a third of what it observed,
    and the evidence table counts the drawn shares among the "none" pedestrians only."""
    from types import SimpleNamespace

    from pedphone_lib.data import scenarios, summary

    total = sum(scenarios.NONE_VARIANTS.values())
    assert abs(total - 1.0) < 1e-9
    for variants, observed, source in scenarios.VARIANT_EVIDENCE:
        weight = sum(scenarios.NONE_VARIANTS[v] for v in variants)
        assert abs(weight - observed) <= observed / 3, variants
        assert all(k.strip() in scenarios.VARIANT_SOURCES for k in source.split(","))
    meta = [{"variant": v} for v in ("plain", "phone_side", "phone_front", "drink_mouth", "texting", "phone_call")]
    ds = SimpleNamespace(meta=meta, activity=np.array([0, 0, 0, 0, 1, 2]))
    rows = {r[0]: r for r in summary.variant_evidence_table(ds)}
    assert rows["phone_side + phone_front"][1] == pytest.approx(0.5)   # 2 of the 4 "none"
    assert rows["drink_mouth"][1] == pytest.approx(0.25)
    assert rows["hand_hair"][1] == 0.0
    assert rows["phone_side + phone_front"][2] == pytest.approx(0.30)


def test_a_constant_answer_scores_its_share_and_a_third_balanced():
    """Answering one activity for everyone: accuracy = that activity's share of the split,
    balanced accuracy = 1/3 whatever the answer, recall 1 for it and 0 for the others."""
    from types import SimpleNamespace

    from pedphone_lib.data import summary

    ds = SimpleNamespace(split=np.array(["train"] * 4 + ["test"] * 5), activity=np.array([0, 0, 1, 2, 0, 0, 0, 1, 2]))
    rows = {r[0]: r for r in summary.constant_answer_table(ds, "phone_call")}
    assert list(rows) == ["train", "test"]
    assert rows["test"][1:] == ["phone_call", pytest.approx(0.2), pytest.approx(1 / 3), 0.0, 0.0, 1.0]
    assert rows["train"][2] == pytest.approx(0.25)
    assert summary.constant_answer_table(ds, "none")[1][2] == pytest.approx(0.6)
    assert len(summary.CONSTANT_ANSWER_COLUMNS) == len(rows["test"])
    with pytest.raises(ValueError, match="answer must be one of"):
        summary.constant_answer_table(ds, "walking")

def test_front_and_back_differ_in_the_cues_real_people_show():
    """A person seen from the front shows skin under the chin (neckline or face), from
    behind hair and no face; straps of a backpack cross the chest only in front."""
    from pedphone_lib.data.body import neckline_depth

    for seed in range(40):
        p = make_person(np.random.default_rng(seed), 0, "plain")
        if p.look.inner is None and neckline_depth(p.look) > 0.5 and p.look.hair_style == "short":
            break
    front, back = syn.turntable(seed=seed, yaws=(0, 180), height_px=300)
    assert front.ndim == 3 and front.dtype == np.uint8 and abs(front.shape[0] - back.shape[0]) < 0.1 * front.shape[0]
    skin = p.look.skin

    def skin_fraction(img, y0, y1):
        band = img[int(y0 * img.shape[0]):int(y1 * img.shape[0])].astype(float)
        return float((np.abs(band - skin * 0.62).max(-1) < 60).mean() + (np.abs(band - skin).max(-1) < 40).mean())

    # head rows (top ~13 %): the face is skin, the back of a short-haired head is mostly hair
    assert skin_fraction(front, 0.02, 0.12) > skin_fraction(back, 0.02, 0.12) + 0.02
    # just under the neck: the neckline shows skin in front only
    assert skin_fraction(front, 0.17, 0.24) > skin_fraction(back, 0.17, 0.24)
