"""Lab packs: a run's files in one zip, the same bytes back, a damaged or hostile pack refused
whole, nothing of the student's replaced unless asked."""
from __future__ import annotations

import json
import zipfile

import pytest

from pedphone_lib import labpack, paths
from pedphone_lib.__main__ import main


@pytest.fixture
def run(tmp_path, monkeypatch):
    """A data root holding the artefacts of a smoke run (their bytes stand in for the real ones)."""
    root = tmp_path / "teacher"
    monkeypatch.setenv("PEDPHONE_DATA", str(root))
    for k, name in enumerate(paths.ARTEFACTS):
        p = paths.artefact("smoke", 0, name)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(bytes([k]) * (100 + k))
    work = paths.work_dir("smoke", 0)
    (work / "10_real" / "landmarks").mkdir(parents=True)
    (work / "10_real" / "landmarks" / "landmarks_cv.npz").write_bytes(b"cv" * 50)
    (work / "11_apply" / "scene.mp4").parent.mkdir(parents=True)
    (work / "11_apply" / "scene.mp4").write_bytes(b"\x00video" * 10)
    (work / "01_pose" / ".cpm.pt.123.tmp.pt").write_bytes(b"half-written")      # left out
    data = paths.dataset_dir("smoke", 0) / "singles"
    (data / "images").mkdir(parents=True)
    (data / "images" / "000.jpg").write_bytes(b"\xff\xd8jpeg")
    (data / "manifest.json").write_text('{"n": 1}')
    (root / "work" / "landmarks").mkdir(parents=True)
    (root / "work" / "landmarks" / "stanford40_train_8.npz").write_bytes(b"lm" * 20)
    (root / "work" / "class-s0").mkdir()            # another run: not packed
    (root / "work" / "class-s0" / "x.npz").write_bytes(b"x")
    return root


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_a_pack_round_trips_byte_for_byte_and_is_deterministic(run, tmp_path, monkeypatch):
    pack = tmp_path / "lab.zip"
    man = labpack.write_pack(pack, "smoke", 0)
    names = [f["path"] for f in man["files"]]
    assert "work/smoke-s0/01_pose/cpm_finetuned.pt" in names and "synthetic/smoke-s0/singles/images/000.jpg" in names
    assert "work/landmarks/stanford40_train_8.npz" in names
    assert not any("class-s0" in n or ".tmp" in n for n in names)
    first = pack.read_bytes()
    with pytest.raises(labpack.LabPackError, match="exists; pass --overwrite"):
        labpack.write_pack(pack, "smoke", 0)
    labpack.write_pack(pack, "smoke", 0, overwrite=True)
    assert pack.read_bytes() == first                       # the same files give the same bytes
    student = tmp_path / "student"
    monkeypatch.setenv("PEDPHONE_DATA", str(student))
    done = labpack.unpack(pack)
    assert sorted(done.placed) == sorted(names) and done.stale_sections == []
    teacher = {k: v for k, v in _files(run).items() if k in names}
    assert _files(student) == teacher
    again = labpack.unpack(pack)                            # a second unpacking places nothing new
    assert again.placed == [] and sorted(again.same) == sorted(names)


def test_without_data_and_without_a_trained_run(run, tmp_path):
    man = labpack.write_pack(tmp_path / "nodata.zip", "smoke", 0, data=False)
    assert not any(f["path"].startswith("synthetic/") for f in man["files"])
    paths.artefact("smoke", 0, "gaze_net").unlink()
    with pytest.raises(paths.MissingStageOutput, match="04_gaze_pathway"):
        labpack.write_pack(tmp_path / "x.zip", "smoke", 0)
    assert not (tmp_path / "x.zip").exists()


def test_a_file_of_another_kind_is_refused(run, tmp_path):
    (paths.work_dir("smoke", 0, "01_pose") / "notes.pkl").write_bytes(b"\x80\x04")
    with pytest.raises(labpack.LabPackError, match="notes.pkl: a pack holds only"):
        labpack.write_pack(tmp_path / "x.zip", "smoke", 0)


def _rewrite(pack, out, change):
    """Copy ``pack`` to ``out`` with ``change(name, data) -> (name, data) or None`` per member."""
    with zipfile.ZipFile(pack) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            got = change(name, src.read(name))
            if got is not None:
                dst.writestr(got[0], got[1])
    return out


def test_a_damaged_or_hostile_pack_is_refused_and_nothing_placed(run, tmp_path, monkeypatch):
    pack = tmp_path / "lab.zip"
    labpack.write_pack(pack, "smoke", 0)
    monkeypatch.setenv("PEDPHONE_DATA", str(tmp_path / "student"))
    flipped = _rewrite(pack, tmp_path / "flipped.zip",
                       lambda n, d: (n, d[:-1] + b"?") if n.endswith("ensemble.npz") else (n, d))
    with pytest.raises(labpack.LabPackError, match="ensemble.npz does not match its manifest"):
        labpack.unpack(flipped)
    assert not (tmp_path / "student").exists() or _files(tmp_path / "student") == {}
    extra = _rewrite(pack, tmp_path / "extra.zip", lambda n, d: (n, d))
    with zipfile.ZipFile(extra, "a") as z:
        z.writestr("work/smoke-s0/01_pose/more.npz", b"unlisted")
    with pytest.raises(labpack.LabPackError, match="stored and listed differ"):
        labpack.unpack(extra)

    def escape(n, d):
        if n != labpack.MANIFEST:
            return n, d
        man = json.loads(d)
        man["files"][0]["path"] = "work/../../outside.npz"
        return n, json.dumps(man).encode()
    with pytest.raises(labpack.LabPackError, match="not a plain relative path"):
        labpack.unpack(_rewrite(pack, tmp_path / "escape.zip", escape))
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(labpack.LabPackError, match="not a readable zip file"):
        labpack.unpack(tmp_path / "junk.zip")
    assert not (tmp_path / "outside.npz").exists()


def test_unpacking_never_replaces_a_different_file_unless_asked(run, tmp_path, monkeypatch):
    pack = tmp_path / "lab.zip"
    labpack.write_pack(pack, "smoke", 0)
    student = tmp_path / "student"
    monkeypatch.setenv("PEDPHONE_DATA", str(student))
    mine = student / "work" / "smoke-s0" / "04_gaze" / "gaze_net.pt"
    mine.parent.mkdir(parents=True)
    mine.write_bytes(b"a network the student trained")
    with pytest.raises(labpack.LabPackError, match="differ from the pack's.*nothing was placed"):
        labpack.unpack(pack)
    assert _files(student) == {"work/smoke-s0/04_gaze/gaze_net.pt": b"a network the student trained"}
    done = labpack.unpack(pack, overwrite=True)
    assert "work/smoke-s0/04_gaze/gaze_net.pt" in done.placed
    assert mine.read_bytes() == paths.artefact("smoke", 0, "gaze_net").read_bytes()


def test_the_commands_and_a_settings_change(run, tmp_path, monkeypatch, capsys):
    pack = tmp_path / "lab.zip"
    assert main(["lab-pack", "--profile", "smoke", "--out", str(pack)]) == 0
    assert "profile smoke, seed 0" in capsys.readouterr().out
    monkeypatch.setenv("PEDPHONE_DATA", str(tmp_path / "student"))
    monkeypatch.setitem(labpack.profiles.SMOKE, "esvm", {**labpack.profiles.SMOKE["esvm"], "rounds": 9})
    assert main(["lab-unpack", str(pack)]) == 0
    out = capsys.readouterr().out
    assert "files placed" in out and "differ from the pack's in esvm" in out
    assert main(["lab-unpack", str(tmp_path / "missing.zip")]) == 1
