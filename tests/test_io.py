import numpy as np
import pytest

from pedphone_lib import io, paths


def test_atomic_path_keeps_old_file_when_writer_fails(tmp_path):
    target = tmp_path / "result.csv"
    target.write_text("good\n")
    with pytest.raises(RuntimeError):
        with io.atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "good\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.csv"]


def test_write_table_csv_and_markdown(tmp_path):
    csv, md = io.write_table("t", [["a", 0.5, 3], ["b", float("nan"), 4]], ["row", "x", "n"], tmp_path,
                             digits=2, title="T", note="n.b.")
    cols, rows = io.read_table(csv)
    assert cols == ["row", "x", "n"]
    assert rows == [["a", "0.5", "3"], ["b", "nan", "4"]]
    text = md.read_text()
    assert "| a | 0.50 | 3 |" in text and "| b |  | 4 |" in text and text.startswith("**T**")
    with pytest.raises(ValueError, match="row 0 has 2 values for 3 columns"):
        io.write_table("bad", [["a", 1]], ["r", "x", "y"], tmp_path)


def test_npz_roundtrip_and_determinism(tmp_path):
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    io.save_npz(tmp_path / "a.npz", x=a, ids=np.array(["p1", "p2", "p3"]))
    io.save_npz(tmp_path / "b.npz", ids=np.array(["p1", "p2", "p3"]), x=a)
    got = io.load_npz(tmp_path / "a.npz")
    np.testing.assert_array_equal(got["x"], a)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()


def test_reports_dir_keeps_smoke_apart(monkeypatch):
    monkeypatch.delenv("PEDPHONE_REPORTS", raising=False)
    monkeypatch.setenv(paths.WRITE_REPORTS_ENV, "1")
    assert paths.reports_dir("full") == paths.REPO_ROOT / "reports"
    assert paths.reports_dir("smoke") == paths.REPO_ROOT / "reports" / "smoke"
    assert paths.reports_dir("class") == paths.REPO_ROOT / "reports" / "class"


def test_a_run_by_hand_never_writes_the_committed_reports(monkeypatch):
    monkeypatch.delenv("PEDPHONE_REPORTS", raising=False)
    monkeypatch.delenv(paths.WRITE_REPORTS_ENV, raising=False)
    assert paths.reports_dir("full") == paths.REPO_ROOT / "reports" / "interactive" / "full"
    assert paths.reports_dir("class") == paths.REPO_ROOT / "reports" / "interactive" / "class"
    monkeypatch.setenv(paths.WRITE_REPORTS_ENV, "0")
    assert paths.reports_dir("full") == paths.REPO_ROOT / "reports" / "interactive" / "full"
    with pytest.raises(ValueError, match="unknown profile"):
        paths.reports_dir("huge")


def test_require_names_the_notebook(tmp_path):
    with pytest.raises(paths.MissingStageOutput, match="run notebooks/01_pose_finetuning.ipynb first"):
        paths.require(tmp_path / "estimates.npz", "01_pose_finetuning.ipynb")


def test_npz_bytes_do_not_depend_on_time(tmp_path, monkeypatch):
    import time as _time

    a = np.ones((2, 2))
    io.save_npz(tmp_path / "a.npz", a=a)
    real = _time.localtime
    monkeypatch.setattr(_time, "localtime", lambda *s: real(0))
    io.save_npz(tmp_path / "b.npz", a=a)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
