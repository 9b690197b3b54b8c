"""A run of an exercise against the range measured for it (``exercise_ranges.csv``, written by
``tools/measure_exercises.py``): which run it is, the range, the :class:`Verdict`."""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..claims import MissingTable
from .catalogue import EXERCISES, MEASURED_PROFILE, Exercise

RANGES_PATH = Path(__file__).resolve().parent.parent / "exercise_ranges.csv"
RANGE_COLUMNS = ("exercise", "profile", "run", "params", "value", "low", "high")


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


def exercise_for(key: str, params: dict) -> Exercise:
    if key not in EXERCISES:
        raise KeyError(f"unknown exercise {key!r}: expected one of {sorted(EXERCISES)}")
    ex = EXERCISES[key]
    unknown = set(params) - set(ex.defaults)
    if unknown:
        raise TypeError(f"exercise {key}: parameters {sorted(unknown)} are not its own ({sorted(ex.defaults)})")
    return ex


def tried_setting(ex: Exercise) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in ex.tried.items())


def check(key: str, profile: str, tables_dir: Path | str, value: float | None = None,
          ranges: list[dict] | None = None, reveal: bool = True, **params) -> Verdict:
    """Judge this run of exercise ``key``: ``params`` are the notebook's current values of the
    exercise's parameters; ``value`` overrides reading the metric from ``tables_dir``;
    ``reveal`` False leaves out what the exercise expects (the student copies' checks, where the
    prediction check says what came out)."""
    ex = exercise_for(key, params)
    what = f"{ex.metric.table} {ex.metric.column}"
    if value is None:
        try:
            value = ex.metric.read(tables_dir)
        except MissingTable as e:
            return Verdict(key, "", None, None, None, False, f"[{key}] cannot check: {e.args[0]}")
    run = which_run(ex, params)
    setting = tried_setting(ex)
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


def range_rows(key: str, profile: str, run: str, params: dict, value: float) -> list:
    """One row of :data:`RANGE_COLUMNS` for a measured ``value``."""
    low, high = EXERCISES[key].metric.band(value)
    return [key, profile, run, json.dumps(params, sort_keys=True), value, low, high]


__all__ = ["RANGES_PATH", "RANGE_COLUMNS", "Verdict", "check", "exercise_for", "expected_range", "range_rows",
           "read_ranges", "tried_setting", "which_run"]
