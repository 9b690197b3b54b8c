"""The dataset format: loader/validator (good and bad records) and the atomic writer."""
import json
import math

import numpy as np
import pytest

from pedphone_lib.data import DatasetError, DatasetWriter, load_dataset, read_image

from fake_datasets import _img, _record, _write


def test_good_dataset_round_trip(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1, split="test", activity=0, objects=["none", "bag"])])
    ds = load_dataset(root)
    assert len(ds) == 2 and ds.kind == "singles"
    assert ds.joints.shape == (2, 8, 2) and ds.hands.shape == (2, 2, 2)
    assert ds.activity.tolist() == [1, 0]
    assert ds.objects.tolist() == [[1, 0], [0, 2]]
    assert ds.where("test").ids.tolist() == ["p001"]
    assert ds.hand_vis[0].tolist() == [2, 1]
    assert ds.image(0).shape == (200, 100, 3)
    assert np.array_equal(read_image(ds.image_paths[0]), _img())   # PNG is lossless
    assert ds.meta[0]["note"] == "test"
    assert ds.heights.tolist() == [180.0, 180.0]


def test_missing_joint_may_be_null(tmp_path):
    r = _record(0)
    r["joints"][7] = [None, None, 0]
    ds = load_dataset(_write(tmp_path / "ds", [r]))
    assert math.isnan(ds.joints[0, 7, 0]) and ds.joint_vis[0, 7] == 0


BAD = [
    ("box", lambda r: r.update(box=[50, 10, 80, 180]), "outside"),
    ("box", lambda r: r.update(box=[20, 10, -5, 180]), "positive"),
    ("joints", lambda r: r.update(joints=r["joints"][:7]), "8"),
    ("joints[4] (r_wrist)", lambda r: r["joints"][4].__setitem__(0, 500.0), "outside the box"),
    ("joints[2] (r_shoulder)", lambda r: r["joints"][2].__setitem__(2, 3), "visibility"),
    ("joints[1] (neck)", lambda r: r["joints"][1].__setitem__(1, "a"), "number"),
    ("hands", lambda r: r.update(hands=[[1, 2, 2]]), "2"),
    ("objects[0]", lambda r: r.update(objects=["phone", "none"]), "not one of"),
    ("activity", lambda r: r.update(activity=3), "texting"),
    ("gaze_target", lambda r: r.update(gaze_target=[1, 2, 3]), "[x, y]"),
    ("split", lambda r: r.update(split="dev"), "one of"),
    ("viewpoint", lambda r: r.update(viewpoint="front"), "number"),
    ("image_size", lambda r: r.update(image_size=[100]), "width"),
    ("activity", lambda r: r.pop("activity"), "missing"),
]


@pytest.mark.parametrize("field,mutate,words", BAD, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD)])
def test_bad_record_names_file_record_and_field(tmp_path, field, mutate, words):
    root = _write(tmp_path / "ds", [_record(0), _record(1), _record(2)])
    lines = (root / "records.jsonl").read_text().splitlines()
    rec = json.loads(lines[1])
    mutate(rec)
    lines[1] = json.dumps(rec)
    (root / "records.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError) as e:
        load_dataset(root)
    msg = str(e.value)
    assert "records.jsonl" in msg and "record 2" in msg and "p001" in msg, msg
    assert f"field '{field}'" in msg, msg
    assert words in msg, msg


def test_nan_coordinate_rejected(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    text = (root / "records.jsonl").read_text().replace("[38.0,100.0,2]", "[NaN,100.0,2]", 1)
    (root / "records.jsonl").write_text(text)
    with pytest.raises(DatasetError, match=r"record 1 .*joints\[4\] \(r_wrist\).*finite"):
        load_dataset(root)


def test_corrupt_json_line_missing_image_duplicate_id(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    good = (root / "records.jsonl").read_text()
    (root / "records.jsonl").write_text(good + "{not json\n")
    with pytest.raises(DatasetError, match=r"records.jsonl: record 3: not valid JSON"):
        load_dataset(root)
    (root / "records.jsonl").write_text(good)
    (root / "images" / "p001.png").unlink()
    with pytest.raises(DatasetError, match=r"record 2 \(id 'p001'\): field 'image': .*does not exist"):
        load_dataset(root)
    assert len(load_dataset(root, check_images=False)) == 2
    lines = good.splitlines()
    (root / "records.jsonl").write_text(lines[0] + "\n" + lines[0] + "\n")
    with pytest.raises(DatasetError, match=r"record 2 .*field 'id': duplicate of record 1"):
        load_dataset(root)


def test_corrupt_image_is_named(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    (root / "images" / "p000.png").write_bytes(b"not an image")
    ds = load_dataset(root)
    with pytest.raises(DatasetError, match="p000.png is corrupt"):
        ds.image(0)


def test_manifest_problems(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    with pytest.raises(DatasetError, match="no manifest.json"):
        load_dataset(tmp_path / "nowhere")
    m = json.loads((root / "manifest.json").read_text())
    (root / "manifest.json").write_text(json.dumps({**m, "kind": "videos"}))
    with pytest.raises(DatasetError, match="field 'kind'"):
        load_dataset(root)


def test_sequences_need_frame_fields_and_listed_sequence(tmp_path):
    recs = [_record(i, sequence="walk", frame=i) for i in range(3)]
    with DatasetWriter(tmp_path / "seq", "sequences") as w:
        w.add_sequence("walk", 30, "test")
        for r in recs:
            w.add(r, _img())
    ds = load_dataset(tmp_path / "seq")
    assert ds.kind == "sequences" and ds.fps("walk") == 30.0
    assert ds.sequences()["walk"].tolist() == [0, 1, 2]
    lines = (tmp_path / "seq" / "records.jsonl").read_text().splitlines()
    r = json.loads(lines[2])
    r["sequence"] = "other"
    lines[2] = json.dumps(r)
    (tmp_path / "seq" / "records.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match="field 'sequence'.*not listed"):
        load_dataset(tmp_path / "seq")
    with pytest.raises(DatasetError, match="field 'frame'"):
        with DatasetWriter(tmp_path / "seq2", "sequences") as w:
            w.add(_record(0, sequence="walk", frame=-1), _img())


def test_writer_rejects_bad_records_and_duplicates(tmp_path):
    with pytest.raises(DatasetError, match="field 'activity'"):
        with DatasetWriter(tmp_path / "ds", "singles") as w:
            w.add(_record(0, activity=7), _img())
    with pytest.raises(DatasetError, match="duplicate id"):
        with DatasetWriter(tmp_path / "ds", "singles") as w:
            w.add(_record(0), _img())
            w.add(_record(0), _img())


def test_writer_is_atomic(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    before = (root / "records.jsonl").read_bytes()
    with pytest.raises(RuntimeError):
        with DatasetWriter(root, "singles", overwrite=True) as w:
            w.add(_record(5), _img())
            raise RuntimeError("interrupted")
    # the old dataset is intact and no staging folder is left behind
    assert (root / "records.jsonl").read_bytes() == before
    assert len(load_dataset(root)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]
    # a completed write replaces the folder in one go (no stale images survive)
    _write(root, [_record(7)], overwrite=True)
    ds = load_dataset(root)
    assert ds.ids.tolist() == ["p007"] and not (root / "images" / "p000.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


def test_the_writer_replaces_only_a_dataset_it_could_have_written(tmp_path):
    """An existing folder is replaced only when empty or a dataset; a generator's writer
    replaces only its own datasets (or any with overwrite=True); a folder holding anything
    else is refused before any work."""
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "precious.txt").write_text("x")
    with pytest.raises(DatasetError, match="mine exists and is not a dataset folder .precious.txt"):
        DatasetWriter(mine, "singles")
    assert (mine / "precious.txt").read_text() == "x"
    gen = _write(tmp_path / "gen", [_record(0)], manifest={"generator": "pedphone.test"})
    _write(gen, [_record(0), _record(1)], manifest={"generator": "pedphone.test"})      # same generator: replaced
    assert len(load_dataset(gen)) == 2
    with pytest.raises(DatasetError, match="already holds a dataset .pedphone.test. that this writer did not"):
        DatasetWriter(gen, "singles", {"generator": "someone.else"})
    with DatasetWriter(gen, "singles", {"generator": "someone.else"}, overwrite=True) as w:
        w.add(_record(3), _img())
    assert load_dataset(gen).ids.tolist() == ["p003"]
    _write(gen, [_record(4)])                       # a writer of its own dataset (no generator) replaces it
    assert load_dataset(gen).ids.tolist() == ["p004"]
    (tmp_path / "empty").mkdir()
    _write(tmp_path / "empty", [_record(0)])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
