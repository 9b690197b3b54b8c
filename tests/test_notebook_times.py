"""The header line of measured times per profile, and its cell, made once and then updated."""
import importlib.util
import json

from pedphone_lib import paths

_spec = importlib.util.spec_from_file_location("notebook_times", paths.REPO_ROOT / "tools" / "notebook_times.py")
notebook_times = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(notebook_times)


def test_timing_line_and_cell(tmp_path):
    records = {"full": {"commit": "abc", "notebooks": {"01_pose": {"status": "ok", "seconds": 1010.2}}},
               "class": {"commit": "abc", "notebooks": {"01_pose": {"status": "ok", "seconds": 64.4},
                                                        "02_hands": {"status": "failed"}}}}
    line = notebook_times.timing_line("01_pose", records, note="loaded")
    assert line.endswith("class 64 s, full 1010 s.") and "abc; loaded" in line
    assert notebook_times.timing_line("02_hands", records) == ""     # no successful run, no line
    nb = tmp_path / "01_pose.ipynb"
    nb.write_text(json.dumps({"cells": [{"cell_type": "markdown", "metadata": {}, "source": ["# t"]}],
                              "metadata": {}, "nbformat": 4, "nbformat_minor": 4}, indent=1) + "\n")
    assert notebook_times.set_timing_cell(nb, line)
    assert not notebook_times.set_timing_cell(nb, line)              # unchanged: not rewritten
    assert notebook_times.set_timing_cell(nb, "other")
    cells = json.loads(nb.read_text())["cells"]
    assert len(cells) == 2 and cells[1]["source"] == ["other"] and cells[1]["metadata"]["tags"] == ["timing"]
