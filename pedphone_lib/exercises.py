"""Exercises that check themselves: each "thing to try" of a notebook, its measured outcome.

An :class:`Exercise` names a notebook, the parameter values it asks the student to set
(``tried``), the number it looks at (a :class:`Metric`: one cell of a table the notebook
writes) and what the student should see.  The expected ranges are not written by hand: a
measurement (``tools/measure_exercises.py``) runs every exercise's tried values, and the
notebook's defaults, on the ``class`` profile and writes the value each gave to
:data:`RANGES_PATH`; the range is that value plus or minus the metric's tolerance (the spread
one expects between machines and nearby settings, see :class:`Metric`).

In a notebook, the check cell at the end calls::

    exercises.check("05.folds", profile, tables, n_folds=n_folds)

with the notebook's current parameter values.  It says whether the run was the default or
the exercise's tried values, reads the metric from this run's tables and tells the student
whether it lies in the range measured for those values (:class:`Verdict`).

Before the run the student writes a prediction (:class:`Prediction`: a direction against the
default run, or the number itself) in a cell of its own, and after the run::

    exercises.check_prediction("05.folds", prediction, profile, tables, n_folds=n_folds)

says whether it was right, showing this run's value against the default's measured value
(:class:`PredictionVerdict`; its output carries the verdict as JSON that
``python -m pedphone_lib grade`` reads).
"""
from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numbers

from .claims import MissingTable, SeedTables
from .constants import HAND_RATIO_R, K_VALUES
from .io import write_json

RANGES_PATH = Path(__file__).resolve().parent / "exercise_ranges.csv"
RANGE_COLUMNS = ("exercise", "profile", "run", "params", "value", "low", "high")
MEASURED_PROFILE = "class"
# The outcomes a direction prediction is judged on: the tried run's value against the default's.
OUTCOMES = ("higher", "lower", "about the same")
THREE_WAY = tuple((o, (o,)) for o in OUTCOMES)
# Output MIME type of a PredictionVerdict: the verdict as JSON, beside its text.
PREDICTION_MIME = "application/vnd.pedphone.prediction+json"
# Set to 1 where an autograder scores a cell by whether it raises (nbgrader): a prediction
# check then raises AssertionError unless the prediction was judged right.
STRICT_ENV = "PEDPHONE_STRICT_PREDICTIONS"


@dataclass(frozen=True)
class Metric:
    """One number of a run's tables: the first row of ``table`` matching ``match`` (the last
    one with ``last``), column ``column``.  ``tol``: the half-width of the expected range
    (absolute, in the column's units); ``rel``: if set, the range is value / rel to
    value * rel instead (timings)."""

    table: str
    match: dict
    column: str
    tol: float = 0.05
    rel: float | None = None
    last: bool = False
    numbered: bool = False    # ``column`` is a prefix completed by a number (e.g. "ESVM every 50")

    def read(self, tables_dir: Path | str) -> float:
        t = SeedTables(tables_dir)
        if not self.last:
            row = t.row(self.table, **self.match)
            return float(row[self._column(row)])
        columns, rows = t.table(self.table)
        hits = [dict(zip(columns, r)) for r in rows
                if all(str(dict(zip(columns, r)).get(k)) == str(v) for k, v in self.match.items())]
        if not hits:
            raise MissingTable(f"{t.dir / (self.table + '.csv')} has no row {self.match}")
        return float(hits[-1][self._column(hits[-1])])

    def _column(self, row: dict) -> str:
        if not self.numbered:
            return self.column
        found = [c for c in row if c.startswith(self.column) and c[len(self.column):].isdigit()]
        if not found:
            raise MissingTable(f"table {self.table} has no column {self.column!r}<number>")
        return found[0]

    def band(self, value: float) -> tuple[float, float]:
        if self.rel:
            return value / self.rel, value * self.rel
        return value - self.tol, value + self.tol


@dataclass(frozen=True)
class Prediction:
    """What the student predicts before running an exercise, and how it is judged.

    ``kind`` "direction": the student writes one of the names of ``options``, pairs (name,
    outcomes it covers), an outcome being one of :data:`OUTCOMES`: the tried run's value above,
    below or within ``same_within`` (default: the metric's band, :meth:`Metric.band`) of the
    default run's measured value.  ``kind`` "number": the student writes the value itself, right
    when it lies in the metric's band around the value measured.  ``question``: what is
    predicted, in words (a noun phrase); ``answer``: the option the committed measurement gives
    (the teacher's key; None for a number)."""

    question: str
    answer: str | None = None
    kind: str = "direction"
    options: tuple[tuple[str, tuple[str, ...]], ...] = THREE_WAY
    same_within: float | None = None

    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.options)

    def hint(self) -> str:
        """The comment beside ``prediction = None``: what may be written."""
        if self.kind == "number":
            return "a number"
        return "one of " + ", ".join(f'"{n}"' for n in self.names())


def _direction(question: str, answer: str, same_within: float | None = None) -> Prediction:
    return Prediction(question, answer, same_within=same_within)


@dataclass(frozen=True)
class Exercise:
    """A thing to try: set ``tried`` (parameter: value) in notebook ``notebook``'s parameters
    cell, rerun, and read ``metric``; ``expect`` says in words what the student should see
    against the default run; ``defaults`` are the notebook's default values of those
    parameters as they stand when the check cell runs (a notebook may resolve None to the
    paper's value first): how a check tells a default run from the tried one."""

    key: str
    notebook: str
    task: str
    tried: dict
    defaults: dict
    metric: Metric
    expect: str
    predict: Prediction
    also_rerun: tuple[str, ...] = field(default=())


def _k_sweep(method: str, K: int) -> Metric:
    return Metric("k_sweep", {"K": K, "method": method}, "overall", tol=0.05)


def _ablation(cues: str, column: str = "overall") -> Metric:
    return Metric("table4_cue_ablation", {"cues": cues}, column, tol=0.06)


EXERCISES: dict[str, Exercise] = {e.key: e for e in (
    Exercise("00.seed", "00", "Set `seed = 1`: another synthetic world with the same statistics.",
             {"seed": 1}, {"seed": 0}, Metric("fig2_activity_counts", {"split": "test"}, "phone_call", tol=8),
             "the test split holds about the same number of phone calls (the mix is fixed, the people are new)",
             predict=Prediction("the number of phone calls in the test split (Fig. 2's activity counts)",
                                kind="number")),
    Exercise("01.scales", "01", "Set `test_scales = [0.87, 1.0, 1.13]`: average three framings of each person "
             "at test time (the networks are reused, only the estimates are redone).",
             {"test_scales": [0.87, 1.0, 1.13]}, {"test_scales": None},
             Metric("table2_pose_pck", {"model": "after_finetuning"}, "r_wrist", tol=0.05),
             "the wrists move by a few hundredths at most, for three forward passes per person (see the table "
             "'What testing at several scales adds')",
             predict=_direction("the fine-tuned network's right-wrist PCK@0.2 (Table II)", "about the same")),
    Exercise("02.r_wrist", "02", "Set `r = 1.0`: eq. 1 then puts the hand on the wrist itself.",
             {"r": 1.0}, {"r": HAND_RATIO_R},
             Metric("table3_hand_windows", {"alpha": 0.05}, "hand_centred_test", tol=0.05),
             "the hand-centred column of Table III falls to the wrist-centred one at every alpha (the two "
             "windows are the same): at alpha 0.05 most hands lie outside a window on the wrist",
             predict=_direction("the share of hands inside the hand-centred windows at alpha 0.05 (Table III)",
                                "lower")),
    Exercise("02.r_far", "02", "Set `r = 0.7`: the hand further beyond the wrist than the paper's 5/6.",
             {"r": 0.7}, {"r": HAND_RATIO_R},
             Metric("table3_hand_windows", {"alpha": 0.05}, "hand_centred_test", tol=0.05),
             "the small windows (alpha 0.05) hold fewer hands than with r = 5/6: the centre overshoots the hand",
             predict=_direction("the share of hands inside the hand-centred windows at alpha 0.05 (Table III)",
                                "lower")),
    Exercise("03.rounds", "03", "Set `rounds = 0`: no hard-negative mining after the first SVM fit.",
             {"rounds": 0}, {"rounds": None},
             Metric("table_esvm_objects", {"object": "cellphone"}, "f1", tol=0.06),
             "the phone exemplars' F1 moves by a few hundredths at most: most of the hard negatives are found "
             "in the first round",
             predict=_direction("the phone exemplars' F1 (the object table)", "about the same")),
    Exercise("04.views", "04", "Set `views = 1`: train the gaze network only on crops from the exact annotated "
             "joints.", {"views": 1}, {"views": None},
             Metric("gaze_quality", {"data": "gaze corpus, held out", "method": "gaze pathway"}, "within1",
                    tol=0.06),
             "held-out gaze accuracy (within one cell) falls well below the default run's: the crops from "
             "jittered joints also teach the network heads cut slightly off-centre, which is how every crop "
             "from estimated joints is cut",
             predict=_direction("held-out gaze accuracy within one cell (the gaze quality table)",
                                "lower", same_within=0.03)),
    Exercise("05.folds", "05", "Set `n_folds = 2`: the training score vectors come from two folds instead of five.",
             {"n_folds": 2}, {"n_folds": 5}, _k_sweep("fusion", 100),
             "fusion at K = 100 stays within a few hundredths: the SVM sees noisier score vectors but the same "
             "kind of them",
             predict=_direction("fusion's overall accuracy at K = 100 (the K sweep)", "about the same")),
    Exercise("05.K_large", "05", "Set `K_values = (25, 400)`: a much larger neighbourhood than the paper's.",
             {"K_values": [25, 400]}, {"K_values": list(K_VALUES)},
             Metric("k_sweep", {"method": "map"}, "overall", tol=0.05, last=True),
             "MAP at the largest K (400) lands on the share of 'none' pedestrians in the test split: the prior "
             "of eq. 9 approaches the class frequencies and outvotes the hand and gaze terms, so nearly everyone "
             "is called 'none' (read the texting and phone-call columns of the K sweep)",
             predict=Prediction("MAP's overall accuracy at K = 400, between 0 and 1 (the K sweep)", kind="number")),
    Exercise("06.K25", "06", "Set `K = 25` (notebook 05 saved a classifier for every K of its sweep).",
             {"K": 25}, {"K": 100}, _ablation("pose_hands_gaze"),
             "all cues stay about as accurate as at K = 100; compare the ablation's order of cue sets",
             predict=_direction("the overall accuracy of all cues together (Table IV)", "about the same")),
    Exercise("06.threads", "06", "Set `threads = None` (the default thread pools) and compare the timing.",
             {"threads": None}, {"threads": 1},
             Metric("timing_ms_per_pedestrian", {"part": "total"}, "single_ms", rel=2.5),
             "the time per pedestrian changes by well under the factor of two either way: one pedestrian's "
             "small arrays leave little for more threads to share, and on a machine whose cores are busy with "
             "other work more threads make it slower",
             predict=_direction("the time per pedestrian (the timing table)", "about the same")),
    Exercise("07.particles", "07", "Set `n_particles = 25`: a quarter of the particles.",
             {"n_particles": 25}, {"n_particles": None},
             Metric("table5_tracking_pck", {"measurement": "5Hz", "source": "ours"}, "mean", tol=0.03),
             "mean PCK at 5 Hz stays within about a hundredth: with the belief-map refinement few particles suffice",
             predict=_direction("mean PCK of the tracked poses at 5 Hz (Table V)", "about the same")),
    Exercise("07.noise", "07", "Set `process_noise = 0.0`: no extra latent noise in the particles' dynamics.",
             {"process_noise": 0.0}, {"process_noise": 0.5},
             Metric("table5_tracking_pck", {"measurement": "5Hz", "source": "ours"}, "mean", tol=0.03),
             "mean PCK at 5 Hz stays within about a hundredth: the belief-map refinement at each measurement "
             "corrects most of what the dynamics alone lose between measurements (set 2.0 to see the other side)",
             predict=_direction("mean PCK of the tracked poses at 5 Hz (Table V)", "about the same")),
    Exercise("08.esvm_every", "08", "Set `esvm_every = 300`: run the exemplar SVMs only once per sequence.",
             {"esvm_every": 300}, {"esvm_every": 50},
             Metric("sequence_accuracy", {"sequence": "all"}, "tracked, ESVM every ", tol=0.06, numbered=True),
             "compare the sequential column (now 'ESVM every 300') with 'ESVM every frame' and with the default "
             "run's, and the cost table's ESVM share of frames; the reading under section 3 says how much of the "
             "gap to per-frame classification is stale hand evidence; look at Fig. 9 just after an activity change",
             predict=_direction("sequential accuracy over all sequences (its 'ESVM every' column)", "about the same")),
    Exercise("08.K25", "08", "Set `K = 25` (notebook 05 saved a classifier for every K of its sweep).",
             {"K": 25}, {"K": 100},
             Metric("sequence_cost_ms", {"mode": "tracked_speedup"}, "ratio_to_single_frame", rel=2.0),
             "the cost ratio of sequential to single-frame mode stays small (read each mode's milliseconds in the cost "
             "table: fewer neighbours mean fewer exemplar SVMs per frame)",
             predict=_direction("the cost of sequential mode against single-frame mode", "about the same")),
    Exercise("10.no_pretrain", "10", "Set `real_pretrain = False`: fine-tune the synthetic-trained network on the "
             "photos directly, without first pre-training it on the real people of the other classes.",
             {"real_pretrain": False}, {"real_pretrain": True},
             Metric("real_pose_pck", {"network": "fine-tuned on the other half (after)", "threshold": 0.2},
                    "r_wrist", tol=0.08),
             "after fine-tuning, the held-out right wrist (PCK@0.2 against the automatic keypoints) hardly "
             "moves on the class profile, whose pre-training is one epoch on 400 people, although that epoch "
             "alone lifts the network well above the synthetic-trained one (the 'pre-trained on real people, "
             "not fine-tuned' row of the default run); on the full profile eight epochs on 3,200 people raised "
             "the fine-tuned right wrist by about 0.07 when they were chosen (with an earlier, narrower pose "
             "network: pedphone_lib.realphoto.pretrain)",
             predict=_direction("the fine-tuned network's held-out right-wrist PCK@0.2 on the real photos",
                                "about the same")),
    Exercise("10.K25", "10", "Set `K = 25`: a quarter of the pose neighbours of the full profile.",
             {"K": 25}, {"K": None},
             Metric("real_vs_baseline", {"method": "multi-cue fusion (pose+hands+gaze)"}, "balanced", tol=0.08),
             "the fusion's balanced accuracy moves within the noise of so few photos: on real photos the "
             "neighbourhood size is not what limits the method (notebook 10's diagnosis says what does)",
             predict=_direction("the fusion's balanced accuracy on the real photos", "about the same")),
    Exercise("11.budget1", "11", "Set `budget = 1`: one pose-network run per frame for all the scene's tracks.",
             {"budget": 1}, {"budget": 3},
             Metric("apply_scene_tracks", {"pedestrian": "all"}, "accuracy where found", tol=0.08),
             "the per-frame accuracy of the found pedestrians does not fall: the GPDM filters carry the poses "
             "between measurements (on the class profile's short scene it moves by up to a tenth between runs, "
             "either way; the benchmark measures the same for up to 32 people)",
             predict=Prediction("the per-frame accuracy of the pedestrians found", "not lower",
                                options=(("lower", ("lower",)), ("not lower", ("higher", "about the same"))))),
    Exercise("11.detect30", "11", "Set `detect_every = 30`: the whole-frame detector a third as often.",
             {"detect_every": 30}, {"detect_every": 10},
             Metric("apply_scene_tracks", {"pedestrian": "all"}, "found (IoU >= 0.5)", tol=0.08),
             "fewer person-frames are found (on the class profile about a quarter fewer): a pedestrian the "
             "detector missed, or one who enters, waits up to 30 frames for the next whole-frame run, while the "
             "search around each measured track's box keeps the tracks already found on their people",
             predict=_direction("the share of person-frames found (IoU >= 0.5)", "lower")),
)}


@dataclass
class Verdict:
    """The outcome of :func:`check`: ``ok`` True / False (in range or not), None when there is
    no measured range for this run (another profile or other values); ``message`` says it."""

    exercise: str
    run: str
    value: float | None
    low: float | None
    high: float | None
    ok: bool | None
    message: str

    def __str__(self) -> str:
        return self.message


def _same_value(a, b) -> bool:
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return a is not None and b is not None and [float(x) for x in a] == [float(x) for x in b]
    if a is None or b is None:
        return a is b
    if isinstance(a, str) or isinstance(b, str):
        return str(a) == str(b)
    return math.isclose(float(a), float(b), rel_tol=0, abs_tol=1e-12)


def which_run(ex: Exercise, params: dict) -> str | None:
    """"default" or "tried" when ``params`` (parameter: value) equal those of the defaults or
    of the exercise's tried values, else None."""
    for run, want in (("tried", ex.tried), ("default", ex.defaults)):
        if all(_same_value(params.get(k, ex.defaults.get(k)), v) for k, v in want.items()):
            return run
    return None


def read_ranges(path: Path | str = RANGES_PATH) -> list[dict]:
    """The measured ranges (rows of :data:`RANGE_COLUMNS`); [] when the file is absent."""
    path = Path(path)
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("value", "low", "high"):
            r[k] = float(r[k])
        r["params"] = json.loads(r["params"])
    return rows


def expected_range(key: str, profile: str, run: str,
                   ranges: list[dict] | None = None) -> tuple[float, float, float] | None:
    """(measured value, low, high) of exercise ``key``'s ``run`` on ``profile``, or None."""
    for r in read_ranges() if ranges is None else ranges:
        if r["exercise"] == key and r["profile"] == profile and r["run"] == run:
            return r["value"], r["low"], r["high"]
    return None


def _exercise(key: str, params: dict) -> Exercise:
    if key not in EXERCISES:
        raise KeyError(f"unknown exercise {key!r}: expected one of {sorted(EXERCISES)}")
    ex = EXERCISES[key]
    unknown = set(params) - set(ex.defaults)
    if unknown:
        raise TypeError(f"exercise {key}: parameters {sorted(unknown)} are not its own ({sorted(ex.defaults)})")
    return ex


def _setting(ex: Exercise) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in ex.tried.items())


def check(key: str, profile: str, tables_dir: Path | str, value: float | None = None,
          ranges: list[dict] | None = None, reveal: bool = True, **params) -> Verdict:
    """Judge this run of exercise ``key``: ``params`` are the notebook's current values of the
    exercise's parameters; ``value`` overrides reading the metric from ``tables_dir``;
    ``reveal`` False leaves out what the exercise expects (the student copies' checks, where the
    prediction check says what came out)."""
    ex = _exercise(key, params)
    what = f"{ex.metric.table} {ex.metric.column}"
    if value is None:
        try:
            value = ex.metric.read(tables_dir)
        except MissingTable as e:
            return Verdict(key, "", None, None, None, False, f"[{key}] cannot check: {e.args[0]}")
    run = which_run(ex, params)
    setting = _setting(ex)
    if run is None:
        return Verdict(key, "other", value, None, None, None,
                       f"[{key}] {what} = {value:.3f}; no range was measured for these values: the exercise "
                       f"sets {setting}.")
    rng = expected_range(key, profile, run, ranges)
    if rng is None:
        why = (f"ranges are measured on the {MEASURED_PROFILE!r} profile only, this run is {profile!r}"
               if profile != MEASURED_PROFILE else "no range was measured for it yet (tools/measure_exercises.py)")
        return Verdict(key, run, value, None, None, None, f"[{key}] {what} = {value:.3f} ({run} values); {why}.")
    measured, low, high = rng
    ok = low <= value <= high
    head = (f"[{key}] this is the default run: set {setting} in the parameters cell and rerun to do the "
            "exercise. " if run == "default" else f"[{key}] with {setting}: ")
    verdict = "in the expected range" if ok else "OUTSIDE the expected range"
    tail = "" if ok else (" Check that the parameters cell holds these values and that every notebook it reads "
                          "from ran with the same profile and seed" +
                          (f" (rerun notebook(s) {', '.join(ex.also_rerun)} first)" if ex.also_rerun else "") + ".")
    return Verdict(key, run, value, low, high, ok,
                   f"{head}{what} = {value:.3f}, {verdict} [{low:.3f}, {high:.3f}] (measured {measured:.3f})."
                   f"{tail}" + (f" Expect: {ex.expect}." if run == "tried" and reveal else ""))


# --- predictions -------------------------------------------------------------------------


def read_prediction(key: str, prediction) -> str | float | None:
    """``prediction`` as it is judged: for a direction, the name of one of the exercise's
    options (case and spaces aside); for a number, a finite float; None (or an empty string)
    when none was written.  A value of the wrong type raises TypeError, a name that is not an
    option or a non-finite number ValueError, each naming the exercise and what it takes."""
    ex = _exercise(key, {})
    p = ex.predict
    if prediction is None or (isinstance(prediction, str) and not prediction.strip()):
        return None
    if p.kind == "number":
        if isinstance(prediction, bool) or not isinstance(prediction, numbers.Real):
            raise TypeError(f"exercise {key}: the prediction is a number, got {prediction!r} "
                            f"({type(prediction).__name__})")
        if not math.isfinite(float(prediction)):
            raise ValueError(f"exercise {key}: the prediction must be a finite number, got {prediction!r}")
        return float(prediction)
    if not isinstance(prediction, str):
        raise TypeError(f"exercise {key}: the prediction is {p.hint()} (a string), got {prediction!r} "
                        f"({type(prediction).__name__})")
    name = " ".join(prediction.lower().split())
    if name not in p.names():
        raise ValueError(f"exercise {key}: prediction {prediction!r} is not {p.hint()}")
    return name


def _same_band(ex: Exercise, default: float) -> tuple[float, float]:
    w = ex.predict.same_within
    return (default - w, default + w) if w is not None else ex.metric.band(default)


def margin(key: str) -> str:
    """How far from the default's value "about the same" reaches (a direction), or how close a
    number must come to the value measured (a number), in words: "0.05", "a factor of 2.5"."""
    ex = EXERCISES[key]
    if ex.predict.kind == "direction" and ex.predict.same_within is not None:
        return f"{ex.predict.same_within:g}"
    return f"a factor of {ex.metric.rel:g}" if ex.metric.rel else f"{ex.metric.tol:g}"


def outcome(key: str, value: float, default: float) -> str:
    """One of :data:`OUTCOMES`: ``value`` (the tried run) against ``default`` (the default
    run's), "about the same" within the exercise's :func:`margin`."""
    low, high = _same_band(EXERCISES[key], default)
    return "higher" if value > high else "lower" if value < low else "about the same"


def judge(key: str, prediction: str | float, value: float, default: float | None) -> tuple[str | None, bool]:
    """(outcome, right) of a prediction as :func:`read_prediction` returns it, for the tried
    run's ``value`` and the default run's ``default`` (needed for a direction only)."""
    ex = EXERCISES[key]
    if ex.predict.kind == "number":
        low, high = ex.metric.band(value)
        return (outcome(key, value, default) if default is not None else None), bool(low <= prediction <= high)
    if default is None:
        raise ValueError(f"exercise {key}: a direction is judged against the default run's value, none given")
    found = outcome(key, value, default)
    return found, found in dict(ex.predict.options)[prediction]


@dataclass
class PredictionVerdict:
    """The outcome of :func:`check_prediction`.  ``right``: True / False once judged on a run
    with the exercise's tried values (this one, or an earlier one recorded beside the tables:
    ``recorded``), None when not judged; ``status`` names the case ("right", "wrong", "no
    prediction", "not judged").  In a notebook its output is the text and, as
    :data:`PREDICTION_MIME`, :meth:`to_json` (what ``python -m pedphone_lib grade`` reads)."""

    exercise: str
    prediction: str | float | None
    run: str
    value: float | None
    default: float | None
    outcome: str | None
    right: bool | None
    message: str
    recorded: bool = False

    @property
    def status(self) -> str:
        if self.prediction is None:
            return "no prediction"
        return "not judged" if self.right is None else ("right" if self.right else "wrong")

    def to_json(self) -> dict:
        return {"exercise": self.exercise, "prediction": self.prediction, "run": self.run, "value": self.value,
                "default": self.default, "outcome": self.outcome, "right": self.right, "status": self.status,
                "recorded": self.recorded, "message": self.message}

    def __str__(self) -> str:
        return self.message

    def _repr_mimebundle_(self, include=None, exclude=None) -> dict:
        return {"text/plain": self.message, PREDICTION_MIME: self.to_json()}


def predictions_path(tables_dir: Path | str) -> Path:
    """Where the predictions judged on tried runs are kept: beside the run's tables."""
    return Path(tables_dir).parent / "predictions.json"


def _read_record(path: Path | None) -> dict:
    # a damaged record is treated as empty and rewritten, as the caches are
    if path is None or not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _show(prediction) -> str:
    return f"{prediction:g}" if isinstance(prediction, float) else f'"{prediction}"'


def _judged_message(key: str, ex: Exercise, pred, value: float, default: float | None, found: str | None,
                    right: bool, profile: str, head: str) -> str:
    what = f"{ex.metric.table} {ex.metric.column}"
    against = (f" against the default's {default:.3f} (measured on the {profile!r} profile)"
               if default is not None else "")
    m = margin(key)
    if ex.predict.kind == "number":
        tail = f"; a number within {m} of the value measured counts as right"
    else:
        tail = f": {found} (within {m} of it)" if found == "about the same" else f": {found} (by more than {m})"
    return (f"[{key}] {head}prediction {_show(pred)} is {'RIGHT' if right else 'WRONG'}: {what} = {value:.3f} "
            f"with {_setting(ex)}{against}{tail}.")


def check_prediction(key: str, prediction, profile: str, tables_dir: Path | str, value: float | None = None,
                     ranges: list[dict] | None = None, record: bool | Path | str = True,
                     **params) -> PredictionVerdict:
    """Judge the student's ``prediction`` for exercise ``key`` on this run: ``params`` are the
    notebook's current values of the exercise's parameters, ``value`` overrides reading the
    metric from ``tables_dir``.  A prediction is judged on a profile whose default run was
    measured (:data:`RANGES_PATH`: the lab's ``class`` profile): a direction against that
    default value, a number against this run's value.  A judged prediction is kept in
    ``record`` (True: :func:`predictions_path`; False: not kept), so that later runs with the
    default values still show it.  Never raises for a missing prediction or an unjudged run
    (it says so), unless :data:`STRICT_ENV` is 1."""
    ex = _exercise(key, params)
    pred = read_prediction(key, prediction)
    run = which_run(ex, params) or "other"
    setting = _setting(ex)
    path = predictions_path(tables_dir) if record is True else (Path(record) if record else None)
    if pred is None:
        verdict = PredictionVerdict(key, None, run, None, None, None, None,
                                    f"[{key}] write a prediction first: in the prediction cell set `prediction` "
                                    f"to {ex.predict.hint()}, then run the exercise ({setting}).")
        return _strict(verdict)
    if run != "tried":
        return _strict(_from_record(key, ex, pred, run, profile, path))
    ref = expected_range(key, profile, "default", ranges)
    default = ref[0] if ref else None
    if default is None:
        return _strict(PredictionVerdict(
            key, pred, run, None, None, None, None,
            f"[{key}] prediction {_show(pred)} not judged: the default run's value is measured on the "
            f"{MEASURED_PROFILE!r} profile, this run is {profile!r} (set profile = {MEASURED_PROFILE!r})."))
    if value is None:
        try:
            value = ex.metric.read(tables_dir)
        except MissingTable as e:
            return _strict(PredictionVerdict(key, pred, run, None, default, None, None,
                                             f"[{key}] prediction {_show(pred)} not judged: {e.args[0]}"))
    found, right = judge(key, pred, value, default)
    verdict = PredictionVerdict(key, pred, run, float(value), default, found, right,
                                _judged_message(key, ex, pred, value, default, found, right, profile, ""))
    if path is not None:
        data = _read_record(path)
        data[key] = {"profile": profile, "params": {k: params.get(k, ex.defaults[k]) for k in ex.defaults},
                     **{k: v for k, v in verdict.to_json().items() if k not in ("run", "message", "recorded")}}
        write_json(path, data)
    return _strict(verdict)


def _from_record(key: str, ex: Exercise, pred, run: str, profile: str, path: Path | None) -> PredictionVerdict:
    """The verdict of an earlier tried run of ``key`` on ``profile``, or what to do to get one."""
    setting = _setting(ex)
    rec = _read_record(path).get(key)
    if isinstance(rec, dict) and rec.get("profile") == profile and rec.get("right") is not None:
        try:
            old = read_prediction(key, rec.get("prediction"))
            value, default = float(rec["value"]), (None if rec.get("default") is None else float(rec["default"]))
        except (KeyError, TypeError, ValueError):
            old = None
        if old is not None:
            found, right = judge(key, old, value, default)
            now = "" if old == pred else (f" Your prediction now reads {_show(pred)}: run the exercise again "
                                          "to judge it.")
            msg = _judged_message(key, ex, old, value, default, found, right, profile,
                                  "on your earlier run with the exercise's values, ") + now
            return PredictionVerdict(key, old, run, value, default, found, right, msg, recorded=True)
    todo = ("this is the default run" if run == "default" else "these are not the exercise's values")
    return PredictionVerdict(key, pred, run, None, None, None, None,
                             f"[{key}] your prediction: {_show(pred)}; {todo}: set {setting} in the parameters "
                             "cell and rerun, and this cell says whether it was right.")


def _strict(verdict: PredictionVerdict) -> PredictionVerdict:
    if os.environ.get(STRICT_ENV, "") == "1" and verdict.right is not True:
        raise AssertionError(verdict.message)
    return verdict


def tasks(notebook: str) -> list[Exercise]:
    """The exercises of ``notebook`` (its two-digit prefix), in order."""
    return [e for e in EXERCISES.values() if e.notebook == notebook]


def range_rows(key: str, profile: str, run: str, params: dict, value: float) -> list:
    """One row of :data:`RANGE_COLUMNS` for a measured ``value``."""
    low, high = EXERCISES[key].metric.band(value)
    return [key, profile, run, json.dumps(params, sort_keys=True), value, low, high]


__all__ = ["EXERCISES", "Exercise", "MEASURED_PROFILE", "Metric", "OUTCOMES", "PREDICTION_MIME", "Prediction",
           "PredictionVerdict", "RANGES_PATH", "RANGE_COLUMNS", "STRICT_ENV", "Verdict", "check", "check_prediction",
           "expected_range", "judge", "margin", "outcome", "predictions_path", "range_rows", "read_prediction",
           "read_ranges", "tasks", "which_run"]
