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
    with pytest.raises(runner.NotebookFailed, match=r"01_bad.ipynb failed in cell 3 \(.raise ValueError.*ValueError: broken stage"):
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
