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


@pytest.mark.usefixtures("mechanics_exercises")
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


@pytest.mark.usefixtures("mechanics_exercises")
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


@pytest.mark.usefixtures("mechanics_exercises")
def test_which_run_compares_sequences_and_none():
    ex = exercises.EXERCISES["05.K_wide"]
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


@pytest.mark.usefixtures("mechanics_exercises")
def test_a_metric_can_read_the_last_matching_row(tmp_path):
    write_table("k_sweep", [[25, "map", 0.8, 0.5, 0.5, 0.71], [200, "map", 0.8, 0.5, 0.5, 0.62],
                            [200, "fusion", 0.8, 0.5, 0.5, 0.7]],
                ["K", "method", "none", "texting", "phone_call", "overall"], tmp_path)
    assert exercises.EXERCISES["05.K_wide"].metric.read(tmp_path) == 0.62
    with pytest.raises(KeyError, match="no row"):          # fusion at K = 100: not in this table
        exercises.EXERCISES["05.folds"].metric.read(tmp_path)


def test_each_notebook_states_its_exercises_as_exercises_py_does_and_checks_them():
    """The task and what to look for are written once, in exercises.py: a notebook's exercise cell
    says the same (so a re-measured expectation reaches the student), then come the prediction
    cell, the check and the prediction check (those two written by the student copies' preparation
    where a notebook lacks them)."""
    import json

    from pedphone_lib.student import copies

    seen = set()
    for nb in runner.notebooks():
        cells = copies.prepare_teacher_notebook(json.loads(nb.read_text()), nb.name)["cells"]
        for i, c in enumerate(cells):
            src = "".join(c["source"])
            if c["cell_type"] != "markdown" or not src.startswith("### Exercise "):
                continue
            key = src.split("\n")[0][len("### Exercise "):].strip()
            ex = exercises.EXERCISES[key]
            assert src == f"### Exercise {key}\n\n{ex.task} What to look for: {ex.expect}.", (nb.name, key)
            following = ["".join(x["source"]) for x in cells[i + 1:i + 4]]
            assert "prediction = None" in following[0], (nb.name, key)
            assert f'exercises.check("{key}"' in following[1], (nb.name, key)
            assert f'exercises.check_prediction("{key}", prediction' in following[2], (nb.name, key)
            seen.add(key)
    assert seen == set(exercises.EXERCISES)


# --- predictions -------------------------------------------------------------------------


@pytest.mark.usefixtures("mechanics_exercises")
def test_check_leaves_the_expectation_out_when_asked(tmp_path):
    ranges = _ranges("05.folds", default=0.73, tried=0.70)
    _k_sweep(tmp_path, 0.72)
    v = exercises.check("05.folds", "class", tmp_path, ranges=ranges, reveal=False, n_folds=2)
    assert v.ok and "Expect:" not in v.message and exercises.EXERCISES["05.folds"].expect not in v.message


@pytest.mark.usefixtures("mechanics_exercises")
def test_a_direction_prediction_is_judged_against_the_default_run(tmp_path):
    tables = tmp_path / "tables"
    ranges = _ranges("05.folds", default=0.73, tried=0.70)            # about the same: within 0.05 of 0.73
    right = exercises.check_prediction("05.folds", "About the same ", "class", tables, value=0.70, ranges=ranges,
                                       n_folds=2)
    assert (right.right, right.status, right.outcome, right.prediction) == (True, "right", "about the same",
                                                                            "about the same")
    assert "RIGHT" in right.message and "0.700" in right.message and "0.730" in right.message
    wrong = exercises.check_prediction("05.folds", "lower", "class", tables, value=0.70, ranges=ranges,
                                       record=False, n_folds=2)
    assert (wrong.right, wrong.status) == (False, "wrong") and "WRONG" in wrong.message
    lower = exercises.check_prediction("05.folds", "lower", "class", tables, value=0.60, ranges=ranges,
                                       record=False, n_folds=2)
    assert lower.right and lower.outcome == "lower"
    # its output: the text and the verdict as JSON (what grading reads)
    bundle = right._repr_mimebundle_()
    assert bundle["text/plain"] == right.message and bundle[exercises.PREDICTION_MIME]["status"] == "right"
    json.dumps(bundle)
    # a two-way choice covers two outcomes
    ranges = _ranges("11.twoway", default=0.49, tried=0.58)
    assert exercises.check_prediction("11.twoway", "not lower", "class", tables, value=0.58, ranges=ranges,
                                      record=False, budget=1).right
    assert not exercises.check_prediction("11.twoway", "lower", "class", tables, value=0.58, ranges=ranges,
                                          record=False, budget=1).right


@pytest.mark.usefixtures("mechanics_exercises")
def test_a_judged_prediction_is_shown_again_on_the_default_run(tmp_path):
    tables = tmp_path / "tables"
    ranges = _ranges("05.folds", default=0.73, tried=0.70)
    assert exercises.check_prediction("05.folds", "higher", "class", tables, value=0.70, ranges=ranges,
                                      n_folds=2).right is False
    assert exercises.predictions_path(tables).is_file()
    later = exercises.check_prediction("05.folds", "higher", "class", tables, ranges=ranges, n_folds=5)
    assert later.recorded and later.right is False and later.value == pytest.approx(0.70)
    changed = exercises.check_prediction("05.folds", "lower", "class", tables, ranges=ranges, n_folds=5)
    assert changed.prediction == "higher" and "now reads \"lower\"" in changed.message
    # another profile's record is not this one's
    other = exercises.check_prediction("05.folds", "higher", "smoke", tables, ranges=ranges, n_folds=5)
    assert other.right is None and "default run" in other.message
    # a damaged record is read as empty and rewritten
    exercises.predictions_path(tables).write_text("{oops")
    assert exercises.check_prediction("05.folds", "higher", "class", tables, ranges=ranges, n_folds=5).right is None


@pytest.mark.usefixtures("mechanics_exercises")
def test_a_prediction_missing_unjudged_or_of_the_wrong_kind(tmp_path, monkeypatch):
    tables = tmp_path / "tables"
    ranges = _ranges("05.folds", default=0.73, tried=0.70)
    for missing in (None, "", "  "):
        v = exercises.check_prediction("05.folds", missing, "class", tables, value=0.70, ranges=ranges, n_folds=2)
        assert v.right is None and v.status == "no prediction" and "write a prediction first" in v.message
    v = exercises.check_prediction("05.folds", "lower", "class", tables, ranges=ranges, n_folds=5)
    assert v.right is None and v.status == "not judged" and "default run" in v.message
    v = exercises.check_prediction("05.folds", "lower", "smoke", tables, value=0.7, ranges=ranges, n_folds=2)
    assert v.right is None and "measured on the 'class' profile" in v.message
    v = exercises.check_prediction("05.folds", "lower", "class", tables, ranges=ranges, n_folds=2)   # no table
    assert v.right is None and "not judged" in v.message
    assert not exercises.predictions_path(tables).exists()            # nothing judged, nothing kept
    with pytest.raises(TypeError, match="05.folds: the prediction is one of .* got 3 \\(int\\)"):
        exercises.check_prediction("05.folds", 3, "class", tables, n_folds=2)
    with pytest.raises(TypeError, match="got True"):
        exercises.check_prediction("05.folds", True, "class", tables, n_folds=2)
    with pytest.raises(ValueError, match="'up' is not one of"):
        exercises.check_prediction("05.folds", "up", "class", tables, n_folds=2)
    with pytest.raises(TypeError, match="05.K_wide: the prediction is a number"):
        exercises.check_prediction("05.K_wide", "higher", "class", tables)
    with pytest.raises(ValueError, match="finite"):
        exercises.check_prediction("05.K_wide", float("nan"), "class", tables)
    with pytest.raises(TypeError, match="not its own"):
        exercises.check_prediction("05.folds", "lower", "class", tables, K=25)
    # where an autograder scores by exceptions, anything but a right prediction raises
    monkeypatch.setenv(exercises.STRICT_ENV, "1")
    with pytest.raises(AssertionError, match="write a prediction first"):
        exercises.check_prediction("05.folds", None, "class", tables, n_folds=2)
    assert exercises.check_prediction("05.folds", "about the same", "class", tables, value=0.70, ranges=ranges,
                                      record=False, n_folds=2).right


@pytest.mark.usefixtures("mechanics_exercises")
def test_a_number_prediction_is_right_within_the_metric_band(tmp_path):
    ranges = _ranges("05.K_wide", default=0.59, tried=0.60)
    near = exercises.check_prediction("05.K_wide", 0.63, "class", tmp_path, value=0.60, ranges=ranges,
                                      record=False, K_values=(25, 400))
    far = exercises.check_prediction("05.K_wide", 0.70, "class", tmp_path, value=0.60, ranges=ranges,
                                     record=False, K_values=(25, 400))
    assert near.right and not far.right and "within 0.05" in far.message
    # judged on the measured profile only, like a direction
    assert exercises.check_prediction("00.seed", 60, "smoke", tmp_path, value=55, record=False, seed=1).right is None


def test_the_answer_keys_agree_with_the_committed_measurements():
    """Each exercise's key (the outcome a teacher expects) is what the class profile's measured
    tried run gives against its default run, so a re-measurement that flips one fails here."""
    for key, ex in exercises.EXERCISES.items():
        tried = exercises.expected_range(key, exercises.MEASURED_PROFILE, "tried")[0]
        default = exercises.expected_range(key, exercises.MEASURED_PROFILE, "default")[0]
        if ex.predict.kind == "number":
            assert ex.predict.answer is None and exercises.judge(key, tried, tried, default)[1], key
            continue
        assert ex.predict.answer in ex.predict.names(), key
        found, right = exercises.judge(key, ex.predict.answer, tried, default)
        assert right, f"{key}: the key says {ex.predict.answer!r}, the measurement {found!r}"
        assert {o for _, outs in ex.predict.options for o in outs} == set(exercises.OUTCOMES), key


def test_separation_needs_three_spreads_and_one_sign_on_every_seed():
    sep = exercises.separation([0.60, 0.62, 0.61], [0.50, 0.52, 0.49])
    assert sep["spread"] == pytest.approx(0.03) and sep["effect"] == pytest.approx(-0.1067, abs=1e-4)
    assert sep["ratio"] == pytest.approx(0.10667 / 0.03, rel=1e-3) and sep["separates"]
    # the same mean effect, but one seed moves the other way: not separated
    assert not exercises.separation([0.60, 0.62, 0.61], [0.45, 0.45, 0.63])["separates"]
    # an effect of 2.5 spreads is not enough; the tried run's spread counts when it is the larger
    assert not exercises.separation([0.60, 0.61, 0.60], [0.625, 0.635, 0.625])["separates"]
    assert exercises.separation([0.6, 0.6, 0.6], [0.5, 0.7, 0.6])["spread"] == pytest.approx(0.2)
    # no spread: any consistent change separates, none does not
    assert exercises.separation([60, 60, 60], [61, 61, 61])["separates"]
    assert exercises.separation([60, 60, 60], [60, 60, 60]) == {"spread": 0, "effect": 0.0, "ratio": 0.0,
                                                                 "separates": False}
    with pytest.raises(ValueError, match="two or more seeds"):
        exercises.separation([0.6], [0.5])


@pytest.mark.usefixtures("mechanics_exercises")
def test_a_change_inside_the_seeds_spread_is_said_so_after_the_run(tmp_path):
    ranges = _ranges("05.folds", default=0.73, tried=0.70)
    _k_sweep(tmp_path, 0.70)
    assert "seeds" not in exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=2).message
    # the larger spread, the default run's 0.05 (the tried run's is 0.02), is the one named
    ranges[0]["seed_values"] = json.dumps([0.73, 0.70, 0.75])
    ranges[1]["seed_values"] = json.dumps([0.70, 0.69, 0.71])
    msg = exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=2).message
    assert "Over 3 seeds this change moved the metric by 0.5 times its run-to-run spread (0.050)" in msg
    assert "seeds" not in exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=5).message
    ranges[1]["seed_values"] = json.dumps([0.50, 0.49, 0.51])      # 0.23 below on every seed: plain
    assert "seeds" not in exercises.check("05.folds", "class", tmp_path, ranges=ranges, n_folds=2).message


def test_every_exercise_clears_three_spreads_over_three_seeds_and_every_notebook_has_one():
    """The lab keeps only exercises whose change is plain against the seeds' spread: the committed
    measurement of each, recomputed from its per-seed values, separates (exercises.separation)."""
    rows = {(r["exercise"], r["run"]): r for r in exercises.read_ranges() if r["profile"] == exercises.MEASURED_PROFILE}
    for key in exercises.EXERCISES:
        default, tried = (json.loads(rows[(key, run)]["seed_values"]) for run in ("default", "tried"))
        assert len(default) == len(tried) >= 3, key
        sep = exercises.separation(default, tried)
        assert sep["separates"] and rows[(key, "tried")]["separates"] == "yes", (key, sep)
        assert exercises.ranges.spread_sentence(key, exercises.MEASURED_PROFILE) == "", key
    assert len(exercises.EXERCISES) >= 14
    assert {ex.notebook for ex in exercises.EXERCISES.values()} == {p.name[:2] for p in runner.notebooks()}
