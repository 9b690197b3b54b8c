"""The student's prediction of an exercise, read, judged against the tried run's value and the
default run's, and kept beside the tables (:class:`PredictionVerdict`, ``predictions.json``)."""
from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path

from ..claims import MissingTable
from ..io import write_json
from .catalogue import EXERCISES, MEASURED_PROFILE, PREDICTION_MIME, STRICT_ENV, Exercise
from .ranges import exercise_for, expected_range, tried_setting, which_run


def read_prediction(key: str, prediction) -> str | float | None:
    """``prediction`` as it is judged: for a direction, the name of one of the exercise's
    options (case and spaces aside); for a number, a finite float; None (or an empty string)
    when none was written.  A value of the wrong type raises TypeError, a name that is not an
    option or a non-finite number ValueError, each naming the exercise and what it takes."""
    ex = exercise_for(key, {})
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
            f"with {tried_setting(ex)}{against}{tail}.")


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
    ex = exercise_for(key, params)
    pred = read_prediction(key, prediction)
    run = which_run(ex, params) or "other"
    setting = tried_setting(ex)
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
    setting = tried_setting(ex)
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


__all__ = ["PredictionVerdict", "check_prediction", "judge", "margin", "outcome", "predictions_path",
           "read_prediction"]
