"""Bad input is refused with a message naming what and where: image paths confined to their
dataset folder, geometry checked against the image, no traceback from the loader, output
folders checked before any work."""
import json
import os

import pytest

from pedphone_lib.__main__ import main
from pedphone_lib.data import DatasetError, DatasetWriter, load_dataset

from fake_datasets import _img, _record, _write


def _rewrite(root, n, **over):
    """Replace fields of record line ``n`` (0-based) of ``root/records.jsonl``."""
    lines = (root / "records.jsonl").read_text().splitlines()
    r = json.loads(lines[n])
    r.update(over)
    lines[n] = json.dumps(r)
    (root / "records.jsonl").write_text("\n".join(lines) + "\n")


def _raw_line(root, n, text):
    lines = (root / "records.jsonl").read_text().splitlines()
    lines[n] = text
    (root / "records.jsonl").write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------ image paths stay inside
@pytest.mark.parametrize("image", ["ABSOLUTE", "../x.png", "images/../../x.png"])
def test_writer_refuses_image_paths_outside_the_dataset(tmp_path, image):
    victim = tmp_path / "x.png"
    victim.write_bytes(b"keep me")
    root = _write(tmp_path / "ds", [_record(0)])
    before = (root / "records.jsonl").read_bytes()
    path = str(victim) if image == "ABSOLUTE" else image
    with pytest.raises(DatasetError, match="field 'image'.*inside the dataset folder"):
        with DatasetWriter(root, "singles") as w:
            w.add(_record(1), _img())
            w.add(_record(2, image=path), _img())
    # nothing outside was touched, and the aborted write left the old dataset as it was
    assert victim.read_bytes() == b"keep me"
    assert (root / "records.jsonl").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "x.png"]


@pytest.mark.parametrize("image", ["../../etc/passwd", "ABSOLUTE", "../other/images/p000.png"])
def test_loader_refuses_image_paths_outside_the_dataset(tmp_path, image):
    other = _write(tmp_path / "other", [_record(0)])
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    path = str(other / "images" / "p000.png") if image == "ABSOLUTE" else image
    _rewrite(root, 1, image=path)
    with pytest.raises(DatasetError, match=r"record 2 \(id 'p001'\): field 'image'.*inside the dataset folder"):
        load_dataset(root)


def test_image_paths_that_stay_inside_are_accepted(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    _rewrite(root, 0, image="images/../images/./p000.png")
    ds = load_dataset(root)
    assert ds.image(0).shape == (200, 100, 3)


# ------------------------------------------------------------------------------ geometry
def test_far_away_hand_and_gaze_target_are_rejected(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    good = json.loads((root / "records.jsonl").read_text().splitlines()[1])
    _rewrite(root, 1, hands=[[1e6, -1e6, 2], good["hands"][1]])
    with pytest.raises(DatasetError, match=r"record 2 .*field 'hands\[0\] \(right\)'.*100x200 image"):
        load_dataset(root)
    _rewrite(root, 1, hands=good["hands"], gaze_target=[-1e7, 1e7])
    with pytest.raises(DatasetError, match=r"record 2 .*field 'gaze_target'.*100x200 image"):
        load_dataset(root)
    # a point a little outside the image (a hand cut by the crop) is within the tolerance
    _rewrite(root, 1, gaze_target=[110.0, -20.0])
    assert load_dataset(root).gaze_target[1].tolist() == [110.0, -20.0]


def test_real_image_size_is_checked_against_the_record(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    # the record claims a 400x400 image and a box in its corner; the file is 100x200, so the
    # box lies wholly off the real image
    _rewrite(root, 1, image_size=[400, 400], box=[300, 300, 60, 80],
             joints=[[330, 340, 2]] * 8, hands=[[330, 370, 2], [340, 370, 2]], gaze_target=None)
    ds = load_dataset(root)
    assert ds.image(0).shape == (200, 100, 3)
    with pytest.raises(DatasetError, match=r"p001\.png.*id 'p001'.*100x200.*image_size.*400x400"):
        ds.image(1)


def _people_off_their_images(root):
    recs = []
    for i in range(6):
        r = _record(i, activity=i % 2, objects=["cellphone" if i % 2 else "none", "none"],
                    split="train" if i < 4 else "test")
        recs.append(r)
    _write(root, recs)
    for i in range(6):
        _rewrite(root, i, image_size=[400, 400], box=[300, 300, 60, 80], joints=[[330, 340, 2]] * 8,
                 hands=[[330, 370, 2], [340, 370, 2]], gaze_target=None)
    return root


def test_evaluate_on_people_off_their_images_fails_with_a_message(tmp_path, isolated_dirs, capsys):
    root = _people_off_their_images(tmp_path / "ds")
    rc = main(["evaluate", "--train", f"pedphone:{root}", "--test", f"pedphone:{root}",
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "image_size" in err and "id 'p000'" in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ messages, not tracebacks
def test_huge_coordinate_is_a_message(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    line = (root / "records.jsonl").read_text().splitlines()[1]
    r = json.loads(line)
    big = "9" * 400
    r["box"] = ["BIG", 10, 60, 180]
    _raw_line(root, 1, json.dumps(r).replace('"BIG"', big))
    with pytest.raises(DatasetError, match=r"record 2 \(id 'p001'\): field 'box'.*too large"):
        load_dataset(root)


def test_objects_of_the_wrong_type_is_a_message(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    _rewrite(root, 0, objects=[["cellphone"], "none"])
    with pytest.raises(DatasetError, match=r"record 1 .*field 'objects\[0\]'.*\['cellphone'\]"):
        load_dataset(root)


def test_manifest_that_is_a_list_is_a_message(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    (root / "manifest.json").write_text(json.dumps([{"format": "pedphone/1", "kind": "singles"}]))
    with pytest.raises(DatasetError, match="manifest.json: expected a JSON object, got a list"):
        load_dataset(root)


def _sequence_dataset(tmp_path, n=3):
    with DatasetWriter(tmp_path / "seq", "sequences") as w:
        w.add_sequence("walk", 30, "test")
        for i in range(n):
            w.add(_record(i, sequence="walk", frame=i), _img())
    return tmp_path / "seq"


def _set_manifest(root, **over):
    m = json.loads((root / "manifest.json").read_text())
    m.update(over)
    (root / "manifest.json").write_text(json.dumps(m))


def test_manifest_sequences_given_as_strings_is_a_message(tmp_path):
    root = _sequence_dataset(tmp_path)
    _set_manifest(root, sequences=["walk"])
    with pytest.raises(DatasetError, match=r"manifest.json: field 'sequences\[0\]': expected an object"):
        load_dataset(root)


@pytest.mark.parametrize("fps", [0, "thirty", -5, None])
def test_bad_fps_is_refused_at_load(tmp_path, fps):
    root = _sequence_dataset(tmp_path)
    _set_manifest(root, sequences=[{"id": "walk", "fps": fps, "split": "test"}])
    with pytest.raises(DatasetError, match=r"manifest.json: field 'sequences\[0\].fps'.*positive"):
        load_dataset(root)


@pytest.mark.parametrize("fps", [0, "thirty"])
def test_writer_refuses_bad_fps(tmp_path, fps):
    with pytest.raises(DatasetError, match="fps"):
        with DatasetWriter(tmp_path / "seq", "sequences") as w:
            w.add_sequence("walk", fps, "test")
    assert not (tmp_path / "seq").exists()


def test_two_records_for_one_frame_are_refused(tmp_path):
    root = _sequence_dataset(tmp_path)
    _rewrite(root, 2, frame=1)
    with pytest.raises(DatasetError,
                       match=r"record 3 \(id 'p002'\): field 'frame'.*frame 1 of sequence 'walk'.*record 2"):
        load_dataset(root)


def test_records_file_that_is_not_utf8_names_file_and_record(tmp_path):
    root = _write(tmp_path / "ds", [_record(0), _record(1)])
    lines = (root / "records.jsonl").read_bytes().splitlines()
    lines[1] = lines[1].replace(b'"test"', b'"t\xe9st"')
    (root / "records.jsonl").write_bytes(b"\n".join(lines) + b"\n")
    with pytest.raises(DatasetError, match=r"records.jsonl: record 2: not UTF-8 text"):
        load_dataset(root)


def test_manifest_that_is_not_utf8_is_a_message(tmp_path):
    root = _write(tmp_path / "ds", [_record(0)])
    (root / "manifest.json").write_bytes(b'{"format": "pedphone/1", "kind": "singles", "note": "\xe9"}')
    with pytest.raises(DatasetError, match="manifest.json: not UTF-8 text"):
        load_dataset(root)


# ------------------------------------------------------------------ --out checked first
def _out_cases(tmp_path):
    a_file = tmp_path / "results.json"
    a_file.write_text("{}")
    return {"a file": (a_file, "is a file"), "under a file": (a_file / "sub", "cannot")}


@pytest.mark.parametrize("case", ["a file", "under a file", "read-only"])
def test_evaluate_checks_out_before_the_work(tmp_path, isolated_dirs, capsys, case, monkeypatch):
    import pedphone_lib.evaluate as ev

    if case == "read-only":
        out, words = tmp_path / "ro" / "results", "not writable"
        (tmp_path / "ro").mkdir()
        real_access = os.access
        monkeypatch.setattr(os, "access", lambda p, m, **k: False if str(p).startswith(str(tmp_path / "ro"))
                            else real_access(p, m, **k))
    else:
        out, words = _out_cases(tmp_path)[case]
    called = []
    monkeypatch.setattr(ev, "load_spec", lambda *a, **k: called.append(a) or (_ for _ in ()).throw(AssertionError))
    rc = main(["evaluate", "--train", "pedphone:nowhere", "--test", "pedphone:nowhere", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and words in err and "Traceback" not in err
    assert called == []


@pytest.mark.parametrize("case", ["a file", "under a file"])
def test_generate_checks_out_first(tmp_path, isolated_dirs, capsys, case):
    out, words = _out_cases(tmp_path)[case]
    rc = main(["generate", "--profile", "smoke", "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err and words in err
    assert (tmp_path / "results.json").read_text() == "{}"
