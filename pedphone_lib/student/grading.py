"""Scores of filled-in, executed student copies: ``python -m pedphone_lib grade`` (``make grade``).

The graded cells are those whose nbgrader metadata says ``grade: true`` (the metadata
:mod:`.copies` writes; nbgrader itself is not needed).  A prediction check scores its points
when the verdict in its output (:data:`pedphone_lib.exercises.PREDICTION_MIME`) says the
prediction was right; a written answer (``solution: true``) counts as written or empty, its
points left to the teacher; any other graded cell (an nbgrader test cell a course adds) scores
when it ran without an error, as nbgrader's autograder scores it.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..exercises import PREDICTION_MIME
from ..io import write_json
from .copies import (CODE_STUB, GRADE_ID, NBGRADER_SCHEMA, PREDICTION_CHECK_TAG, TEXT_STUB, NotebookFormatError,
                     exercise_of, has_tag)


@dataclass
class GradedCell:
    """One graded cell: ``status`` one of right, wrong, no prediction, not judged (a
    prediction check), written, empty (an answer), passed, failed (another graded cell), not
    run, error; ``earned`` None while a written answer awaits the teacher."""

    grade_id: str
    what: str
    status: str
    points: float
    earned: float | None
    prediction: str | float | None = None
    value: float | None = None
    default: float | None = None
    detail: str = ""


@dataclass
class NotebookGrade:
    """The graded cells of one notebook, in its order."""

    name: str
    cells: list[GradedCell] = field(default_factory=list)

    def _sum(self, hand: bool, what: str) -> float:
        rows = [c for c in self.cells if (c.status in ("written", "empty")) == hand]
        return sum((c.points if what == "points" else (c.earned or 0.0)) for c in rows)

    @property
    def auto_points(self) -> float:
        return self._sum(False, "points")

    @property
    def auto_earned(self) -> float:
        return self._sum(False, "earned")

    @property
    def hand_points(self) -> float:
        return self._sum(True, "points")

    @property
    def written(self) -> tuple[int, int]:
        """(answers written, answers asked)."""
        answers = [c for c in self.cells if c.status in ("written", "empty")]
        return sum(c.status == "written" for c in answers), len(answers)

    def to_json(self) -> dict:
        return {"notebook": self.name, "auto_points": self.auto_points, "auto_earned": self.auto_earned,
                "hand_points": self.hand_points, "written": list(self.written),
                "cells": [asdict(c) for c in self.cells]}


def _text(cell: dict) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else str(src)


def read_notebook(path: Path | str) -> dict:
    """A notebook file's JSON; :class:`NotebookFormatError` naming the file if it is none."""
    path = Path(path)
    try:
        nb = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise NotebookFormatError(f"{path}: cannot read a notebook: {e}") from None
    if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
        raise NotebookFormatError(f"{path}: not a notebook (no list of cells)")
    return nb


def nbgrader_cells(nb: dict, name: str = "notebook") -> list[tuple[int, dict, dict]]:
    """(index, cell, nbgrader metadata) of every cell with nbgrader metadata, each checked
    against nbgrader's schema 3: booleans ``grade``, ``solution``, ``locked``; a ``grade_id`` of
    letters, digits, ``_`` and ``-``, unique in the notebook; ``points`` a finite number >= 0
    on a graded cell; no locked solution.  Raises :class:`NotebookFormatError` naming the cell."""
    found, ids = [], {}
    for i, c in enumerate(nb.get("cells", [])):
        meta = c.get("metadata", {}).get("nbgrader")
        if meta is None:
            continue
        where = f"{name}, cell {i + 1}"
        if not isinstance(meta, dict):
            raise NotebookFormatError(f"{where}: nbgrader metadata is not an object")
        for k in ("grade", "solution", "locked"):
            if not isinstance(meta.get(k), bool):
                raise NotebookFormatError(f"{where}: nbgrader {k!r} must be true or false, got {meta.get(k)!r}")
        if meta.get("schema_version") != NBGRADER_SCHEMA:
            raise NotebookFormatError(f"{where}: nbgrader schema_version must be {NBGRADER_SCHEMA}, "
                                      f"got {meta.get('schema_version')!r}")
        gid = meta.get("grade_id")
        if not isinstance(gid, str) or not GRADE_ID.match(gid):
            raise NotebookFormatError(f"{where}: nbgrader grade_id {gid!r} must be letters, digits, '_' or '-'")
        if gid in ids:
            raise NotebookFormatError(f"{where}: nbgrader grade_id {gid!r} is also that of cell {ids[gid] + 1}")
        ids[gid] = i
        if meta["grade"]:
            pts = meta.get("points")
            if isinstance(pts, bool) or not isinstance(pts, (int, float)) or not math.isfinite(pts) or pts < 0:
                raise NotebookFormatError(f"{where}: nbgrader points must be a number >= 0, got {pts!r}")
        if meta["solution"] and meta["locked"]:
            raise NotebookFormatError(f"{where}: a solution cell cannot be locked")
        found.append((i, c, meta))
    return found


def _error(cell: dict) -> str | None:
    for o in cell.get("outputs", []):
        if o.get("output_type") == "error":
            return f"{o.get('ename', 'error')}: {o.get('evalue', '')}".strip()
    return None


def _verdict(cell: dict) -> dict | None:
    for o in reversed(cell.get("outputs", [])):
        data = o.get("data", {}).get(PREDICTION_MIME)
        if isinstance(data, str):        # some front ends keep JSON output as text
            try:
                data = json.loads(data)
            except ValueError:
                data = None
        if isinstance(data, dict):
            return data
    return None


def _grade_cell(cell: dict, meta: dict) -> GradedCell:
    gid, pts = meta["grade_id"], float(meta["points"])
    error = _error(cell)
    if meta["solution"]:
        text = _text(cell).strip()
        empty = text in ("", TEXT_STUB, CODE_STUB)
        return GradedCell(gid, "written answer", "empty" if empty else "written", pts, 0.0 if empty else None)
    if has_tag(cell, PREDICTION_CHECK_TAG) or _verdict(cell) is not None:
        key = exercise_of(cell) or ""
        v = _verdict(cell)
        if error:
            return GradedCell(gid, key, "error", pts, 0.0, detail=error)
        if v is None:
            return GradedCell(gid, key, "not run", pts, 0.0)
        status = v.get("status") if v.get("status") in ("right", "wrong", "no prediction", "not judged") \
            else "not judged"
        return GradedCell(gid, v.get("exercise") or key, status, pts, pts if status == "right" else 0.0,
                          v.get("prediction"), v.get("value"), v.get("default"), v.get("message", ""))
    if error:
        return GradedCell(gid, "test", "failed", pts, 0.0, detail=error)
    if cell.get("cell_type") == "code" and cell.get("execution_count") is None and not cell.get("outputs"):
        return GradedCell(gid, "test", "not run", pts, 0.0)
    return GradedCell(gid, "test", "passed", pts, pts)


def grade_notebook(nb: dict, name: str = "notebook") -> NotebookGrade:
    """The graded cells of notebook ``nb`` (an executed copy, nbformat JSON as a dict)."""
    return NotebookGrade(name, [_grade_cell(c, meta) for _, c, meta in nbgrader_cells(nb, name) if meta["grade"]])


def notebook_files(targets: list[Path | str]) -> list[Path]:
    """The notebooks named by ``targets``: files as given, folders' ``*.ipynb`` (sorted, without
    JupyterLab's checkpoints).  Raises FileNotFoundError for a missing target or none found."""
    files = []
    for t in map(Path, targets):
        if t.is_dir():
            files += sorted(p for p in t.glob("*.ipynb") if p.is_file())
        elif t.is_file():
            files.append(t)
        else:
            raise FileNotFoundError(f"{t}: no such notebook or folder")
    if not files:
        raise FileNotFoundError(f"no notebooks (*.ipynb) in {', '.join(map(str, targets))}")
    return files


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _pts(x: float) -> str:
    return f"{x:g}"


def score_table(grades: list[NotebookGrade]) -> str:
    """Markdown: per notebook a table of its graded cells and a summary line, then the total."""
    out = []
    for g in grades:
        out += [f"## {g.name}", ""]
        if not g.cells:
            out += ["no graded cells (nbgrader metadata with grade: true)", ""]
            continue
        out += ["| cell | exercise | status | prediction | this run / default | points |", "|---|---|---|---|---|---|"]
        for c in g.cells:
            pred = "" if c.prediction is None else (f'"{c.prediction}"' if isinstance(c.prediction, str)
                                                    else f"{c.prediction:g}")
            run = "" if c.value is None else f"{_num(c.value)} / {_num(c.default)}"
            got = "by hand" if c.earned is None else _pts(c.earned)
            out.append(f"| {c.grade_id} | {c.what} | {c.status} | {pred} | {run} | {got} / {_pts(c.points)} |")
        w, n = g.written
        out += ["", f"checked: {_pts(g.auto_earned)} of {_pts(g.auto_points)} points; written answers: {w} of {n} "
                    f"written ({_pts(g.hand_points)} points, graded by hand)", ""]
    if len(grades) > 1:
        earned, points = sum(g.auto_earned for g in grades), sum(g.auto_points for g in grades)
        w, n = sum(g.written[0] for g in grades), sum(g.written[1] for g in grades)
        out += [f"**All {len(grades)} notebooks**: checked {_pts(earned)} of {_pts(points)} points; written "
                f"answers: {w} of {n} written ({_pts(sum(g.hand_points for g in grades))} points, graded by hand)"]
    return "\n".join(out).rstrip() + "\n"


def grade(targets: list[Path | str]) -> list[NotebookGrade]:
    """:func:`grade_notebook` of every notebook of :func:`notebook_files`."""
    return [grade_notebook(read_notebook(p), p.name) for p in notebook_files(targets)]


def grade_cli(args) -> int:
    """``grade PATH ... [--json FILE]``: print the score table; 2 on unreadable input."""
    try:
        grades = grade(args.paths)
    except (FileNotFoundError, NotebookFormatError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(score_table(grades), end="")
    if args.json:
        write_json(args.json, [g.to_json() for g in grades])
    return 0


__all__ = ["GradedCell", "NotebookGrade", "grade", "grade_cli", "grade_notebook", "nbgrader_cells", "notebook_files",
           "read_notebook", "score_table"]
