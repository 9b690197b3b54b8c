"""The header line of what each notebook costs per profile, in words, and its cell, made once and then updated."""
import importlib.util
import json

import pytest

from pedphone_lib import paths

_spec = importlib.util.spec_from_file_location("notebook_times", paths.REPO_ROOT / "tools" / "notebook_times.py")
notebook_times = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(notebook_times)


@pytest.mark.parametrize("seconds, words", [(6.1, "a few seconds"), (17.1, "a few seconds"), (33.1, "under a minute"),
                                            (69.1, "about a minute"), (108.1, "about 2 minutes"),
                                            (617.5, "about 10 minutes"), (1508.8, "about 25 minutes")])
def test_in_words(seconds, words):
    assert notebook_times.in_words(seconds) == words


def test_timing_line_and_cell(tmp_path):
    records = {"full": {"commit": "abc1234", "notebooks": {"01_pose": {"status": "ok", "seconds": 617.5}}},
               "class": {"commit": "abc1234", "notebooks": {"01_pose": {"status": "ok", "seconds": 108.1},
                                                            "02_hands": {"status": "failed"}}},
               "smoke": {"commit": "def5678-dirty", "notebooks": {"01_pose": {"status": "ok", "seconds": 21.0}}}}
    line = notebook_times.timing_line("01_pose", records)
    # the lab profile first, in words a student plans with; no commits, no seconds
    assert line.startswith("*Time on 2 CPU cores: about 2 minutes on the lab (class) profile, about 10 minutes on "
                           "the full profile, under a minute on smoke (")
    assert "abc1234" not in line and "def5678" not in line and " s," not in line and "reports/run.json" in line
    assert notebook_times.timing_line("02_hands", records) == ""     # no successful run, no line
    nb = tmp_path / "01_pose.ipynb"
    nb.write_text(json.dumps({"cells": [{"cell_type": "markdown", "metadata": {}, "source": ["# t"]}],
                              "metadata": {}, "nbformat": 4, "nbformat_minor": 4}, indent=1) + "\n")
    assert notebook_times.set_timing_cell(nb, line)
    assert not notebook_times.set_timing_cell(nb, line)              # unchanged: not rewritten
    assert notebook_times.set_timing_cell(nb, "other")
    cells = json.loads(nb.read_text())["cells"]
    assert len(cells) == 2 and cells[1]["source"] == ["other"] and cells[1]["metadata"]["tags"] == ["timing"]


def test_timing_line_says_equal_times_once():
    records = {p: {"notebooks": {"02_hands": {"status": "ok", "seconds": s}}}
               for p, s in (("smoke", 9.0), ("class", 6.1), ("full", 40.1))}
    line = notebook_times.timing_line("02_hands", records)
    assert line.startswith("*Time on 2 CPU cores: a few seconds on the lab (class) profile and smoke, "
                           "under a minute on the full profile (")
    records["full"]["notebooks"]["02_hands"]["seconds"] = 6.0
    assert notebook_times.timing_line("02_hands", records).startswith("*Time on 2 CPU cores: a few seconds on "
                                                                      "every profile (")
