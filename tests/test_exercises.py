"""Self-checking exercises: a run is told default from tried, and in range from out of range."""
import json

import pytest

from pedphone_lib import exercises, runner
from pedphone_lib.io import write_table


def _ranges(key, default, tried):
    ex = exercises.EXERCISES[key]
    cols = list(exercises.RANGE_COLUMNS)
    rows = [exercises.range_rows(key, "class", "default", ex.defaults, default),
            exercises.range_rows(key, "class", "tried", ex.tried, tried)]
    out = []
    for r in rows:
        rec = dict(zip(cols, r))
        rec["params"] = json.loads(rec["params"])
        out.append(rec)
    return out


def _k_sweep(d, fusion100):
    write_table("k_sweep", [[100, "map", 0.8, 0.5, 0.5, 0.70], [100, "fusion", 0.8, 0.5, 0.5, fusion100]],
                ["K", "method", "none", "texting", "phone_call", "overall"], d)


def test_check_tells_default_from_tried_and_judges_the_range(tmp_path):
    ranges = _ranges("05.folds", default=0.73, tried=0.70)
    _k_sweep(tmp_path, 0.72)
    v = exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=5)
    assert v.run == "default" and v.ok and "this is the default run" in v.message and "n_folds = 2" in v.message
    v = exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=2)
    assert v.run == "tried" and v.ok and "Expect:" in v.message
    _k_sweep(tmp_path, 0.55)
    v = exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=2)
    assert v.ok is False and "OUTSIDE" in v.message and v.value == pytest.approx(0.55)
    # values no range was measured for, another profile: no verdict, said so
    assert exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=3).ok is None
    assert exercises.check("05.folds", "full", tmp_path, ranges=ranges, n_folds=2).ok is None


def test_check_reads_a_value_given_and_rejects_foreign_parameters(tmp_path):
    ranges = _ranges("06.threads", default=5.0, tried=6.0)
    # timings: a relative band (x / 2.5 to x * 2.5)
    assert exercises.check("06.threads", "class", tmp_path, value=14.0, ranges=ranges, threads=None).ok
    assert not exercises.check("06.threads", "class", tmp_path, value=16.0, ranges=ranges, threads=None).ok
    with pytest.raises(TypeError, match="not its own"):
        exercises.check("06.threads", "class", tmp_path, ranges=ranges, K=25)
    with pytest.raises(KeyError, match="unknown exercise"):
        exercises.check("99.nothing", "class", tmp_path)
    v = exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=2)   # no k_sweep table here
    assert v.ok is False and "cannot check" in v.message


def test_which_run_compares_sequences_and_none():
    ex = exercises.EXERCISES["05.K_large"]
    assert exercises.which_run(ex, {"K_values": (25, 400)}) == "tried"
    assert exercises.which_run(ex, {"K_values": (25, 50, 100, 200)}) == "default"   # as notebook 05 resolves None
    assert exercises.which_run(ex, {"K_values": (25, 50)}) is None


def test_every_exercise_belongs_to_a_notebook_and_names_its_parameters():
    prefixes = {p.name[:2] for p in runner.notebooks()}
    for key, ex in exercises.EXERCISES.items():
        assert key.startswith(ex.notebook + ".") and ex.notebook in prefixes
        assert set(ex.tried) <= set(ex.defaults) and ex.tried != ex.defaults


def test_the_committed_ranges_cover_every_exercise_on_the_class_profile():
    rows = exercises.read_ranges()
    have = {(r["exercise"], r["run"]) for r in rows if r["profile"] == exercises.MEASURED_PROFILE}
    missing = [(k, run) for k in exercises.EXERCISES for run in ("default", "tried") if (k, run) not in have]
    assert not missing, f"run tools/measure_exercises.py: no measured range for {missing}"
    assert all(r["low"] <= r["value"] <= r["high"] for r in rows)


def test_a_metric_can_read_the_last_matching_row(tmp_path):
    write_table("k_sweep", [[25, "map", 0.8, 0.5, 0.5, 0.71], [200, "map", 0.8, 0.5, 0.5, 0.62],
                            [200, "fusion", 0.8, 0.5, 0.5, 0.7]],
                ["K", "method", "none", "texting", "phone_call", "overall"], tmp_path)
    assert exercises.EXERCISES["05.K_large"].metric.read(tmp_path) == 0.62
    with pytest.raises(KeyError, match="no row"):          # fusion at K = 100: not in this table
        exercises.EXERCISES["05.folds"].metric.read(tmp_path)


def test_each_notebook_states_its_exercises_as_exercises_py_does_and_checks_them():
    """The task and what to look for are written once, in exercises.py: a notebook's exercise cell
    says the same (so a re-measured expectation reaches the student) and is followed by its check."""
    import json

    seen = set()
    for nb in runner.notebooks():
        cells = json.loads(nb.read_text())["cells"]
        for i, c in enumerate(cells):
            src = "".join(c["source"])
            if c["cell_type"] != "markdown" or not src.startswith("### Exercise "):
                continue
            key = src.split("\n")[0][len("### Exercise "):].strip()
            ex = exercises.EXERCISES[key]
            assert src == f"### Exercise {key}\n\n{ex.task} What to look for: {ex.expect}.", (nb.name, key)
            assert f'exercises.check("{key}"' in "".join(cells[i + 1]["source"]), (nb.name, key)
            seen.add(key)
    assert seen == set(exercises.EXERCISES)
