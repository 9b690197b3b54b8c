"""Exercises that check themselves: each "thing to try" of a notebook, its measured outcome.

An :class:`Exercise` names a notebook, the parameter values it asks the student to set
(``tried``), the number it looks at (a :class:`Metric`: one cell of a table the notebook
writes) and what the student should see.  The expected ranges are not written by hand: a
measurement (``tools/measure_exercises.py``) runs every exercise's tried values, and the
notebook's defaults, on the ``class`` profile and writes the value each gave to
:data:`RANGES_PATH`; the range is that value plus or minus the metric's tolerance (the spread
one expects between machines and nearby settings, see :class:`Metric`).  Measured on three
seeds, every exercise kept moves its metric by at least :data:`SEPARATION` times the seeds'
spread (:func:`separation`), so that what a student sees is the change, not the draw.

In a notebook, the check cell at the end calls::

    exercises.check("08.overlap", profile, tables, refresh_overlap=refresh_overlap)

with the notebook's current parameter values.  It says whether the run was the default or
the exercise's tried values, reads the metric from this run's tables and tells the student
whether it lies in the range measured for those values (:class:`Verdict`).

Before the run the student writes a prediction (:class:`Prediction`: a direction against the
default run, or the number itself) in a cell of its own, and after the run::

    exercises.check_prediction("08.overlap", prediction, profile, tables, refresh_overlap=refresh_overlap)

says whether it was right, showing this run's value against the default's measured value
(:class:`PredictionVerdict`; its output carries the verdict as JSON that
``python -m pedphone_lib grade`` reads).

The catalogue is in :mod:`.catalogue`, the ranges and :func:`check` in :mod:`.ranges`, the
predictions in :mod:`.predictions`.
"""
from __future__ import annotations

from .catalogue import (EXERCISES, MEASURED_PROFILE, OUTCOMES, PREDICTION_MIME, STRICT_ENV, THREE_WAY, Exercise, Metric,
                        Prediction, tasks)
from .predictions import (PredictionVerdict, check_prediction, judge, margin, outcome, predictions_path,
                          read_prediction)
from .ranges import (RANGE_COLUMNS, RANGES_PATH, SEPARATION, SPREAD_COLUMNS, Verdict, check, expected_range,
                     range_rows, read_ranges, separation, which_run)

__all__ = ["EXERCISES", "Exercise", "MEASURED_PROFILE", "Metric", "OUTCOMES", "PREDICTION_MIME", "Prediction",
           "PredictionVerdict", "RANGES_PATH", "RANGE_COLUMNS", "SEPARATION", "SPREAD_COLUMNS", "STRICT_ENV",
           "THREE_WAY", "Verdict", "check", "check_prediction", "expected_range", "judge", "margin", "outcome",
           "predictions_path", "range_rows", "read_prediction", "read_ranges", "separation", "tasks", "which_run"]
