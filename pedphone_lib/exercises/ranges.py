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


def seed_spread(key: str, profile: str, ranges: list[dict] | None = None) -> dict | None:
    """:func:`separation` of exercise ``key`` from the per-seed values of its default and tried
    rows (``seed_values``), with the tried run's values as ``seed_values``; None where it was
    measured on one seed only."""
    found = {r["run"]: r for r in (read_ranges() if ranges is None else ranges)
             if r["exercise"] == key and r["profile"] == profile and r.get("seed_values")}
    if set(found) != {"default", "tried"}:
        return None
    default, tried = (json.loads(found[run]["seed_values"]) for run in ("default", "tried"))
    return {"seed_values": tried, **separation(default, tried)}


def spread_sentence(key: str, profile: str, ranges: list[dict] | None = None) -> str:
    """What the seeds say about exercise ``key``: "" where its change clears its run-to-run
    spread :data:`SEPARATION` times over or where it was measured on one seed only, else a
    sentence that another seed may show another outcome."""
    sp = seed_spread(key, profile, ranges)
    if sp is None or sp["separates"]:
        return ""
    n = len(sp["seed_values"])
    return (f" Over {n} seeds this change moved the metric by {sp['ratio']:.1f} times its run-to-run spread "
            f"({sp['spread']:.3f}), under the {SEPARATION:g} times that would make it plain: on another seed it may "
            "come out the other way.")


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
                   f"{tail}" + (f" Expect: {ex.expect}." if run == "tried" and reveal else "")
                   + (spread_sentence(key, profile, ranges) if run == "tried" else ""))


# Columns beside RANGE_COLUMNS when the exercises are measured over several seeds: the run's
# value per seed (JSON list), their spread (largest minus smallest), and on the tried row the
# effect (mean over seeds of tried minus default), its ratio to the larger of the two runs'
# spreads and whether the exercise separates (SEPARATION times the spread, the same sign on
# every seed).
SPREAD_COLUMNS = ("seed_values", "spread", "effect", "effect_over_spread", "separates")
SEPARATION = 3.0


def separation(default_values, tried_values, factor: float = SEPARATION) -> dict:
    """How clearly an exercise's change moves its metric over seeds.

    Args:
        default_values, tried_values: the metric of the default and the tried run, one per
            seed, in the same seed order (at least two seeds).
    Returns dict: ``spread`` the larger of the two runs' ranges over the seeds (largest minus
    smallest value); ``effect`` the mean over seeds of tried minus default; ``ratio``
    |effect| / spread (inf for a nonzero effect with no spread, 0 for no effect);
    ``separates`` True when the ratio reaches ``factor`` and every seed's difference has the
    effect's sign.
    """
    d = [float(v) for v in default_values]
    t = [float(v) for v in tried_values]
    if len(d) != len(t) or len(d) < 2:
        raise ValueError(f"separation: need the same two or more seeds for both runs, got {len(d)} and {len(t)}")
    spread = max(max(d) - min(d), max(t) - min(t))
    diffs = [b - a for a, b in zip(d, t)]
    effect = sum(diffs) / len(diffs)
    ratio = abs(effect) / spread if spread > 0 else (math.inf if effect != 0 else 0.0)
    same_sign = all(x > 0 for x in diffs) or all(x < 0 for x in diffs)
    return {"spread": spread, "effect": effect, "ratio": ratio, "separates": bool(ratio >= factor and same_sign)}


def range_rows(key: str, profile: str, run: str, params: dict, value: float) -> list:
    """One row of :data:`RANGE_COLUMNS` for a measured ``value``."""
    low, high = EXERCISES[key].metric.band(value)
    return [key, profile, run, json.dumps(params, sort_keys=True), value, low, high]


__all__ = ["RANGES_PATH", "RANGE_COLUMNS", "SEPARATION", "SPREAD_COLUMNS", "Verdict", "check", "exercise_for",
           "expected_range", "range_rows", "read_ranges", "seed_spread", "separation", "spread_sentence",
           "tried_setting", "which_run"]
