import json

import nbformat
import pytest

from pedphone_lib import runner


def _nb(path, code):
    nb = nbformat.v4.new_notebook()
    p = nbformat.v4.new_code_cell('profile = "full"\nseed = 0')
    p.metadata["tags"] = ["parameters"]
    nb.cells = [nbformat.v4.new_markdown_cell("# t"), p, nbformat.v4.new_code_cell(code)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, str(path))


def test_failure_names_notebook_and_cell(tmp_path, monkeypatch, isolated_dirs):
    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    _nb(nbdir / "00_ok.ipynb", "x = 1")
    _nb(nbdir / "01_bad.ipynb", "raise ValueError('broken stage')")
    _nb(nbdir / "02_never.ipynb", "x = 2")
    monkeypatch.setattr(runner, "NOTEBOOK_DIR", nbdir)
    with pytest.raises(runner.NotebookFailed,
                       match=r"01_bad.ipynb failed in cell 3 \(.raise ValueError.*ValueError: broken stage"):
        runner.reproduce(profile="smoke", seed=3, kernel="pedphone")
    _, reports = isolated_dirs
    rec = json.loads((reports / "run.json").read_text())
    assert rec["profile"] == "smoke" and rec["seed"] == 3
    assert rec["notebooks"]["00_ok"]["status"] == "ok" and rec["notebooks"]["01_bad"]["status"] == "failed"
    assert "02_never" not in rec["notebooks"]


def test_parameters_reach_the_notebook(tmp_path, monkeypatch, isolated_dirs):
    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    _nb(nbdir / "00_p.ipynb", "assert profile == 'smoke' and seed == 7, (profile, seed)")
    monkeypatch.setattr(runner, "NOTEBOOK_DIR", nbdir)
    rec = runner.reproduce(profile="smoke", seed=7, kernel="pedphone")
    assert rec["notebooks"]["00_p"]["status"] == "ok"


def test_report_notebook_reads_the_record_of_this_run(tmp_path, monkeypatch, isolated_dirs):
    from pedphone_lib import paths

    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    _nb(nbdir / "00_a.ipynb", "x = 1")
    _nb(nbdir / "09_report.ipynb",
        "import json\nfrom pedphone_lib import paths\n"
        "rec = json.loads((paths.reports_dir(profile) / 'run.json').read_text())\n"
        "assert rec['seed'] == 5 and set(rec['notebooks']) == {'00_a', '10_b'}, rec")
    _nb(nbdir / "10_b.ipynb", "x = 2")
    monkeypatch.setattr(runner, "NOTEBOOK_DIR", nbdir)
    rdir = paths.reports_dir("smoke")
    rdir.mkdir(parents=True, exist_ok=True)
    (rdir / "run.json").write_text(json.dumps({"seed": 1, "notebooks": {"old": {}}}))  # an earlier run's
    rec = runner.reproduce(profile="smoke", seed=5, kernel="pedphone")
    assert list(rec["notebooks"]) == ["00_a", "10_b", "09_report"]
    assert json.loads((rdir / "run.json").read_text())["notebooks"] == rec["notebooks"]


def test_seeds_run_executes_the_synthetic_notebooks_only(monkeypatch, isolated_dirs):
    """A seeds run needs notebooks 00-09; the real photos (10) and the applied model (11) are left out."""
    calls = []
    monkeypatch.setattr(runner, "reproduce", lambda profile, seed, only, kernel, threads: calls.append((seed, only)))
    monkeypatch.setattr(runner, "aggregate_seeds", lambda root: [])
    runner.reproduce_seeds([3, 4], profile="smoke")
    assert [s for s, _ in calls] == [3, 4]
    names = [p.name for p in runner.notebooks(calls[0][1])]
    assert names[0].startswith("00") and names[-1].startswith("09")
    assert not any(n.startswith(("10", "11")) for n in names)
    runner.reproduce_seeds([5], profile="smoke", only=["02"])
    assert calls[-1] == (5, ["02"])


def test_the_runner_marks_its_runs_and_a_run_by_hand_is_unmarked(tmp_path, monkeypatch, isolated_dirs):
    import os

    from pedphone_lib import paths

    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    # the kernel sees the mark, so paths.reports_dir gives the committed reports' folder there
    _nb(nbdir / "00_m.ipynb", "import os\nassert os.environ.get('PEDPHONE_WRITE_REPORTS') == '1'")
    monkeypatch.setattr(runner, "NOTEBOOK_DIR", nbdir)
    monkeypatch.delenv(paths.WRITE_REPORTS_ENV, raising=False)
    assert runner.reproduce(profile="smoke", seed=0, kernel="pedphone")["notebooks"]["00_m"]["status"] == "ok"
    assert paths.WRITE_REPORTS_ENV not in os.environ      # the process is unmarked again afterwards


def test_threads_reach_only_the_notebooks_that_take_them(monkeypatch, isolated_dirs):
    """``reproduce(threads=1)`` sets the ``threads`` parameter where a notebook declares it."""
    got = {}

    def run(nb, profile, seed, out_dir, kernel, extra):
        got[nb.name[:2]] = extra
        return 0.0

    monkeypatch.setattr(runner, "run_notebook", run)
    runner.reproduce(profile="smoke", only=["00", "01"], threads=1)
    assert got == {"00": None, "01": {"threads": 1}}


def test_a_seeds_run_writes_the_committed_seeds_folder(monkeypatch, isolated_dirs):
    """Like make reports, a seeds run writes reports/seeds/ (not the interactive folder of a run by
    hand), and its kernels see the mark."""
    import os

    from pedphone_lib import paths

    monkeypatch.delenv(paths.WRITE_REPORTS_ENV, raising=False)
    monkeypatch.delenv("PEDPHONE_REPORTS", raising=False)
    seen = []
    monkeypatch.setattr(runner, "reproduce", lambda profile, seed, only, kernel, threads: seen.append(
        (os.environ.get("PEDPHONE_REPORTS"), os.environ.get(paths.WRITE_REPORTS_ENV))))
    roots = []
    monkeypatch.setattr(runner, "aggregate_seeds", lambda root: roots.append(root) or [])
    runner.reproduce_seeds([3], profile="full")
    assert roots == [paths.REPO_ROOT / "reports" / "seeds"]
    assert seen == [(str(paths.REPO_ROOT / "reports" / "seeds" / "s3"), "1")]
    assert paths.WRITE_REPORTS_ENV not in os.environ and "PEDPHONE_REPORTS" not in os.environ
    assert "interactive" in str(paths.seeds_dir("full"))     # a run by hand is unmarked again


def test_partial_runs_add_to_one_record(tmp_path, monkeypatch, isolated_dirs):
    """A run of some notebooks keeps the entries of the others from earlier partial runs of the
    same profile and seed, each with the commit that ran it; another seed's record is not merged."""
    from pedphone_lib import paths

    nbdir = tmp_path / "notebooks"
    nbdir.mkdir()
    for name in ("00_a", "01_b", "02_c"):
        _nb(nbdir / f"{name}.ipynb", "x = 1")
    monkeypatch.setattr(runner, "NOTEBOOK_DIR", nbdir)
    path = paths.reports_dir("smoke") / "run_partial.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"commit": "old1234", "profile": "smoke", "seed": 2,
                                "notebooks": {"00_a": {"status": "ok", "seconds": 9.0}}}))
    runner.reproduce(profile="smoke", seed=2, only=["01"], kernel="pedphone")
    rec = json.loads(path.read_text())
    assert list(rec["notebooks"]) == ["00_a", "01_b"]
    assert rec["notebooks"]["00_a"] == {"status": "ok", "seconds": 9.0, "commit": "old1234"}
    assert rec["notebooks"]["01_b"]["commit"] == rec["commit"]
    runner.reproduce(profile="smoke", seed=2, only=["00", "02"], kernel="pedphone")     # 00 run again
    rec = json.loads(path.read_text())
    assert set(rec["notebooks"]) == {"00_a", "01_b", "02_c"} and rec["notebooks"]["00_a"]["seconds"] != 9.0
    runner.reproduce(profile="smoke", seed=3, only=["02"], kernel="pedphone")           # another seed
    assert list(json.loads(path.read_text())["notebooks"]) == ["02_c"]
    path.write_text("{half")                                                             # damaged: a fresh record
    runner.reproduce(profile="smoke", seed=3, only=["01"], kernel="pedphone")
    assert list(json.loads(path.read_text())["notebooks"]) == ["01_b"]
