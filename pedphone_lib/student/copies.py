"""The teacher's notebooks and the student copies made from them.

A teacher's notebook marks its cells by tag (cell ``metadata.tags``), the exercise cells also
by ``metadata.pedphone.exercise`` (the key in :data:`pedphone_lib.exercises.EXERCISES`):

- ``solution``: an answer (a questionnaire's, a worked solution), with nbgrader metadata
  (:func:`nbgrader_meta`); in the student copy a markdown answer becomes :data:`TEXT_STUB`,
  a code answer has each ``### BEGIN SOLUTION`` ... ``### END SOLUTION`` region (or, without
  one, the whole cell) replaced by :data:`CODE_STUB`, as nbgrader's generate_assignment does;
- per exercise, four cells in order: ``exercise`` (the task and what to look for), ``prediction``
  (``prediction = None``: the student writes it before the run), ``exercise-check`` (the range
  check) and ``prediction-check`` (:func:`pedphone_lib.exercises.check_prediction`; an nbgrader
  autograded cell, locked, 1 point); the student copy keeps the task without what to look for,
  an empty prediction and checks that do not print the expectation;
- ``exercise-result``: a markdown cell whose prose states an exercise's result, each such passage
  between ``<!-- BEGIN RESULT <key> -->`` and ``<!-- END RESULT -->``; the copy points to the
  exercise instead;
- ``exercises-intro``, ``questionnaire``: the "Things to try" cell (its sentences on the checks
  tell of the predictions) and the questionnaire's header (the copy's says where to answer).

:func:`prepare_teacher_notebook` adds what of this is missing (tags, the prediction cells, the
nbgrader metadata); the committed notebooks are its output, and a student copy is made from
the prepared notebook, so a notebook that lacks them still gets them in its copy.  The copy's
parameters cell sets the lab profile (:data:`LAB_PROFILE`).
"""
from __future__ import annotations

import copy
import json
import re
import textwrap
from pathlib import Path

import ast
import nbformat

from .. import exercises, paths
from ..io import OutputDirError, write_text
from ..keys import file_digest
from ..runner import notebooks as numbered

LAB_PROFILE = "class"
SOLUTION_TAG = "solution"
EXERCISE_TAG = "exercise"
PREDICTION_TAG = "prediction"
CHECK_TAG = "exercise-check"
PREDICTION_CHECK_TAG = "prediction-check"
RESULT_TAG = "exercise-result"
INTRO_TAG = "exercises-intro"
QUESTIONNAIRE_TAG = "questionnaire"
# nbgrader's default stubs and delimiters (its ClearSolutions preprocessor)
CODE_STUB = "# YOUR CODE HERE\nraise NotImplementedError()"
TEXT_STUB = "YOUR ANSWER HERE"
BEGIN_SOLUTION = "### BEGIN SOLUTION"
END_SOLUTION = "### END SOLUTION"
NBGRADER_SCHEMA = 3
GRADE_ID = re.compile(r"^[A-Za-z0-9_-]+$")   # nbgrader's rule for grade ids
RESULT_REGION = re.compile(r"<!-- BEGIN RESULT (\S+) -->(.*?)<!-- END RESULT -->", re.S)
DEFAULT_OUT = paths.REPO_ROOT / "build" / "student"

# The sentences of a "## Things to try" cell about its checks, before and with the predictions.
INTRO_CHECKS_BEFORE = (
    "The check cell under the exercise reads this run's tables and says whether the number lies in the range "
    "measured for the same values on the `class` profile (`pedphone_lib/exercise_ranges.csv`, made by "
    "`tools/measure_exercises.py`). With the defaults it checks the default run.")
INTRO_CHECKS = (
    "Before you run it, write your prediction in the prediction cell under the exercise. The check cell after it "
    "reads this run's tables and says whether the number lies in the range measured for the same values on the "
    "`class` profile (`pedphone_lib/exercise_ranges.csv`, made by `tools/measure_exercises.py`); the last cell "
    "says whether your prediction was right, this run's value against the default run's (a judged prediction is "
    "kept in `predictions.json` beside the tables, so that the default run shows it too). With the defaults they "
    "check the default run.")
QUESTIONNAIRE_TEACHER = ("## Questionnaire\n\nAnswer in a sentence or two, then compare with the answer below each "
                         "question (the student copies, `make student`, leave it out).")
QUESTIONNAIRE_STUDENT = ("## Questionnaire\n\nAnswer each question in a sentence or two, in the cell below it "
                         f"(where it says {TEXT_STUB}).")


class NotebookFormatError(ValueError):
    """A teacher's notebook a student copy cannot be made from; the message names the cell."""


def _text(cell: dict) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def _lines(text: str) -> list[str]:
    return text.splitlines(keepends=True)


def _tags(cell: dict) -> list[str]:
    return cell.get("metadata", {}).get("tags", [])


def has_tag(cell: dict, tag: str) -> bool:
    return tag in _tags(cell)


def is_solution(cell: dict) -> bool:
    """A cell tagged :data:`SOLUTION_TAG` (the teacher's answer)."""
    return has_tag(cell, SOLUTION_TAG)


def exercise_of(cell: dict) -> str | None:
    """The exercise key a cell belongs to (``metadata.pedphone.exercise``), or None."""
    return cell.get("metadata", {}).get("pedphone", {}).get("exercise")


def _tag(cell: dict, tag: str, key: str | None = None) -> dict:
    meta = cell.setdefault("metadata", {})
    if tag not in meta.setdefault("tags", []):
        meta["tags"].append(tag)
    if key is not None:
        meta.setdefault("pedphone", {})["exercise"] = key
    return cell


def nbgrader_meta(grade_id: str, grade: bool, solution: bool, locked: bool, points: float | None = None) -> dict:
    """nbgrader's cell metadata (schema 3): ``points`` only for a graded cell."""
    meta = {"grade": grade, "grade_id": grade_id, "locked": locked, "schema_version": NBGRADER_SCHEMA,
            "solution": solution}
    if grade:
        meta["points"] = 1 if points is None else points
    return meta


def grade_id(key: str, prefix: str) -> str:
    """An nbgrader grade id from an exercise key: ``prediction-08-overlap``."""
    return f"{prefix}-" + re.sub(r"[^A-Za-z0-9_-]", "-", key)


# --- the generated cells of an exercise --------------------------------------------------


def task_text(key: str, student: bool = False) -> str:
    """The exercise's markdown cell: the task and what to look for (the teacher's) or the task
    and where to write the prediction (the student's)."""
    ex = exercises.EXERCISES[key]
    if student:
        return f"### Exercise {key}\n\n{ex.task} Before you run it, write your prediction in the cell below."
    return f"### Exercise {key}\n\n{ex.task} What to look for: {ex.expect}."


def _params(ex: exercises.Exercise) -> str:
    return ", ".join(f"{k}={k}" for k in ex.defaults)


def prediction_source(key: str) -> str:
    """The prediction cell: what to predict, as comments, and ``prediction = None``."""
    ex = exercises.EXERCISES[key]
    p = ex.predict
    setting = ", ".join(f"{k} = {v!r}" for k, v in ex.tried.items())
    if p.kind == "number":
        what = f"{p.question}: the number you expect (right within {exercises.margin(key)} of the value measured)."
    else:
        what = (f"{p.question}, against the default run's: {p.hint()} (\"about the same\": within "
                f"{exercises.margin(key)} of it).")
    comment = textwrap.wrap(f"Exercise {key}, your prediction before you run it with {setting}: {what}", 96)
    return "\n".join(f"# {line}" for line in comment) + f"\nprediction = None  # {p.hint()}"


def prediction_check_source(key: str) -> str:
    ex = exercises.EXERCISES[key]
    return (f'exercises.check_prediction("{key}", prediction, profile, paths.tables_dir(profile), '
            f"{_params(ex)})")


def _code(source: str, metadata: dict) -> dict:
    return {"cell_type": "code", "execution_count": None, "metadata": metadata, "outputs": [],
            "source": _lines(source)}


def _is_cell_of(cell: dict, tag: str, key: str) -> bool:
    return has_tag(cell, tag) and exercise_of(cell) == key


def _calls_check(cell: dict, key: str) -> bool:
    return cell.get("cell_type") == "code" and f'exercises.check("{key}"' in _text(cell)


# --- the teacher's notebook --------------------------------------------------------------


def prepare_teacher_notebook(nb: dict, name: str = "notebook") -> dict:
    """A copy of notebook ``nb`` (nbformat 4 JSON as a dict) with the tags, exercise cells and
    nbgrader metadata of the module docstring: each exercise's markdown cell
    (``### Exercise <key>``) followed by its prediction cell, its check cell (which must be
    there: ``exercises.check("<key>", ...)``) and its prediction check; every solution cell
    with nbgrader metadata (``answer-<n>``, 1 point, unless it has its own).  The generated
    cells' source is rewritten from :mod:`pedphone_lib.exercises`; running it again changes
    nothing.  ``name`` names the notebook in errors (:class:`NotebookFormatError`)."""
    out = copy.deepcopy(nb)
    cells = out.get("cells")
    if not isinstance(cells, list):
        raise NotebookFormatError(f"{name}: not a notebook (no list of cells)")
    result, i, n_answer = [], 0, 0
    while i < len(cells):
        c = cells[i]
        text = _text(c)
        if c.get("cell_type") == "markdown" and text.startswith("### Exercise "):
            key = text.split("\n", 1)[0][len("### Exercise "):].strip()
            if key not in exercises.EXERCISES:
                raise NotebookFormatError(f"{name}, cell {i + 1}: exercise {key!r} is not in pedphone_lib.exercises")
            result.append(_tag(c, EXERCISE_TAG, key))
            j = i + 1
            pred = cells[j] if j < len(cells) and _is_cell_of(cells[j], PREDICTION_TAG, key) else None
            j += pred is not None
            if j >= len(cells) or not _calls_check(cells[j], key):
                raise NotebookFormatError(f"{name}, cell {j + 1}: exercise {key} needs its check cell "
                                          f'(exercises.check("{key}", ...)) after its task and prediction')
            check = _tag(cells[j], CHECK_TAG, key)
            j += 1
            done = cells[j] if j < len(cells) and _is_cell_of(cells[j], PREDICTION_CHECK_TAG, key) else None
            j += done is not None
            pred = pred or _code("", {})
            pred["source"] = _lines(prediction_source(key))
            done = done or _code("", {})
            done["source"] = _lines(prediction_check_source(key))
            done["metadata"].setdefault("nbgrader", nbgrader_meta(grade_id(key, "prediction"), grade=True,
                                                                  solution=False, locked=True, points=1))
            result += [_tag(pred, PREDICTION_TAG, key), check,
                       _tag(done, PREDICTION_CHECK_TAG, key)]
            i = j
            continue
        if c.get("cell_type") == "markdown" and text.startswith("## Things to try") and (
                INTRO_CHECKS_BEFORE in text or INTRO_CHECKS in text):
            c["source"] = _lines(text.replace(INTRO_CHECKS_BEFORE, INTRO_CHECKS))
            _tag(c, INTRO_TAG)
        elif c.get("cell_type") == "markdown" and text == QUESTIONNAIRE_TEACHER:
            _tag(c, QUESTIONNAIRE_TAG)
        if is_solution(c):
            n_answer += 1
            c["metadata"].setdefault("nbgrader", nbgrader_meta(f"answer-{n_answer}", grade=True, solution=True,
                                                               locked=False, points=1))
        result.append(c)
        i += 1
    out["cells"] = result
    return out


IMPORT_LINE = "from pedphone_lib import exercises, paths\n"     # the first check cell's


def sync_exercises(nb: dict, prefix: str, name: str = "notebook") -> dict:
    """A copy of teacher's notebook ``nb`` whose exercise blocks are those of the catalogue for
    notebook ``prefix`` (its two digits, :func:`pedphone_lib.exercises.tasks`), in catalogue
    order after the cell tagged ``exercises-intro``: each block's task text from
    :func:`task_text`, its check cell kept where it already checks that exercise, the other
    cells as :func:`prepare_teacher_notebook` writes them.  Blocks of exercises no longer in the
    catalogue go.  Running it again changes nothing; run it after editing the catalogue."""
    cells = [c for c in copy.deepcopy(nb.get("cells", [])) if not exercise_of(c)]
    old_checks = {exercise_of(c): _text(c) for c in nb.get("cells", []) if has_tag(c, CHECK_TAG)}
    tasks = exercises.tasks(prefix)
    if not tasks:
        return prepare_teacher_notebook({**nb, "cells": cells}, name)
    intro = [i for i, c in enumerate(cells) if has_tag(c, INTRO_TAG)]
    if len(intro) != 1:
        raise NotebookFormatError(f"{name}: needs one cell tagged {INTRO_TAG!r} ('## Things to try') for its "
                                  f"exercises, found {len(intro)}")
    block = []
    for k, ex in enumerate(tasks):
        check = old_checks.get(ex.key, "")
        if f'exercises.check("{ex.key}"' not in check:
            params = ", ".join(f"{p}={p}" for p in ex.defaults)
            check = f'print(exercises.check("{ex.key}", profile, paths.tables_dir(profile), {params}))'
        check = check.replace(IMPORT_LINE, "")
        block += [{"cell_type": "markdown", "metadata": {}, "source": _lines(task_text(ex.key))},
                  _code((IMPORT_LINE if k == 0 else "") + check, {})]
    cells[intro[0] + 1:intro[0] + 1] = block
    return prepare_teacher_notebook({**nb, "cells": cells}, name)


# --- the student copy --------------------------------------------------------------------


def clear_solution(text: str, cell_type: str, where: str = "cell") -> str:
    """``text`` with every ``### BEGIN SOLUTION`` ... ``### END SOLUTION`` region (delimiters
    included) replaced by the stub of ``cell_type`` (:data:`CODE_STUB`, indented as the
    delimiter, or :data:`TEXT_STUB`), or, without a region, the stub alone, as nbgrader does."""
    stub = CODE_STUB if cell_type == "code" else TEXT_STUB
    out, inside, found = [], False, False
    for n, line in enumerate(text.splitlines(keepends=True), 1):
        mark = line.strip()
        if mark.startswith(BEGIN_SOLUTION):
            if inside:
                raise NotebookFormatError(f"{where}, line {n}: {BEGIN_SOLUTION} inside another solution region")
            inside = found = True
            indent = line[:len(line) - len(line.lstrip())]
            out += [indent + s + "\n" for s in stub.split("\n")]
        elif mark.startswith(END_SOLUTION):
            if not inside:
                raise NotebookFormatError(f"{where}, line {n}: {END_SOLUTION} without {BEGIN_SOLUTION}")
            inside = False
        elif not inside:
            out.append(line)
    if inside:
        raise NotebookFormatError(f"{where}: {BEGIN_SOLUTION} without {END_SOLUTION}")
    return "".join(out).rstrip("\n") if found else stub


def hide_expectation(source: str, key: str, where: str = "cell") -> str:
    """The check cell ``source`` with ``reveal=False`` added to its ``exercises.check("<key>", ...)``
    call, so that the student's run does not print what the exercise expects."""
    tree = ast.parse(source)
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
             and n.func.attr == "check" and isinstance(n.func.value, ast.Name) and n.func.value.id == "exercises"
             and n.args and isinstance(n.args[0], ast.Constant) and n.args[0].value == key]
    if len(calls) != 1:
        raise NotebookFormatError(f'{where}: expected one exercises.check("{key}", ...) call, found {len(calls)}')
    call = calls[0]
    if any(k.arg == "reveal" for k in call.keywords):
        return source
    # ast offsets count UTF-8 bytes; the call's last byte is its closing parenthesis
    raw = source.encode("utf-8")
    starts = [0]
    for line in raw.splitlines(keepends=True):
        starts.append(starts[-1] + len(line))
    end = starts[call.end_lineno - 1] + call.end_col_offset - 1
    return (raw[:end] + b", reveal=False" + raw[end:]).decode("utf-8")


def hide_results(text: str, where: str = "cell") -> str:
    """Markdown ``text`` with each result region replaced by a pointer to its exercise."""
    def pointer(m: re.Match) -> str:
        key = m.group(1)
        if key not in exercises.EXERCISES:
            raise NotebookFormatError(f"{where}: result region of unknown exercise {key!r}")
        return f"*what this changes is exercise {key} below: predict it there*"

    new = RESULT_REGION.sub(pointer, text)
    if new == text:
        raise NotebookFormatError(f"{where}: tagged {RESULT_TAG!r} but holds no <!-- BEGIN RESULT key --> region")
    return new


def set_profile(text: str, profile: str, where: str = "parameters cell") -> str:
    new, n = re.subn(r'^profile = "[a-z]+"', f'profile = "{paths.check_profile(profile)}"', text, count=1,
                     flags=re.M)
    if not n:
        raise NotebookFormatError(f'{where}: no line `profile = "..."` to set the lab profile in')
    return new


def student_notebook(nb: dict, name: str = "notebook", profile: str = LAB_PROFILE) -> dict:
    """The student copy of teacher's notebook ``nb`` (nbformat 4 JSON as a dict; the argument
    is left unchanged): prepared (:func:`prepare_teacher_notebook`), its parameters cell set to
    ``profile``, the solutions replaced by nbgrader's stubs, the exercises' tasks without what
    to look for, the predictions empty, the checks not printing the expectation, result regions
    replaced, no outputs.  Raises :class:`NotebookFormatError` naming the cell where an answer
    could leak (solution delimiters outside a solution cell, a task cell that is not
    pedphone_lib.exercises', a result region in an untagged cell)."""
    out = prepare_teacher_notebook(nb, name)
    for i, c in enumerate(out["cells"]):
        where = f"{name}, cell {i + 1}"
        text, kind, tags = _text(c), c.get("cell_type"), _tags(c)
        if kind == "code":
            c["outputs"], c["execution_count"] = [], None
        key = exercise_of(c)
        if "parameters" in tags:
            text = set_profile(text, profile, where)
        solution = SOLUTION_TAG in tags or c.get("metadata", {}).get("nbgrader", {}).get("solution") is True
        if solution:
            text = clear_solution(text, kind, where)
            c["metadata"]["tags"] = [t for t in tags if t != SOLUTION_TAG]
            if not c["metadata"]["tags"]:
                del c["metadata"]["tags"]
        elif BEGIN_SOLUTION in text or END_SOLUTION in text:
            raise NotebookFormatError(f"{where}: solution delimiters in a cell that is not a solution cell")
        if EXERCISE_TAG in tags:
            if text != task_text(key):
                raise NotebookFormatError(f"{where}: exercise {key}'s cell differs from pedphone_lib.exercises "
                                          "(the student copy writes it from there): make them agree")
            text = task_text(key, student=True)
        elif PREDICTION_TAG in tags:
            text = prediction_source(key)
        elif CHECK_TAG in tags:
            text = hide_expectation(text, key, where)
        elif QUESTIONNAIRE_TAG in tags:
            text = QUESTIONNAIRE_STUDENT
        if RESULT_TAG in tags:
            text = hide_results(text, where)
        elif kind == "markdown" and RESULT_REGION.search(text):
            raise NotebookFormatError(f"{where}: a result region in a cell not tagged {RESULT_TAG!r}")
        c["source"] = _lines(text)
    return out


# --- the folder a teacher hands out -------------------------------------------------------


def _time_on_lab_profile(nb: dict) -> str:
    """The lab profile's time of a notebook, in words, from its timing cell ("" when none)."""
    for c in nb["cells"]:
        if "timing" in _tags(c):
            m = re.search(r"Time on 2 CPU cores: (.*?) \(exact", _text(c))
            for part in re.split(r", ", m.group(1)) if m else []:
                if "lab (class) profile" in part or "every profile" in part:
                    return part.split(" on ")[0]
    return ""


def _title(nb: dict) -> str:
    first = _text(nb["cells"][0]).split("\n", 1)[0] if nb["cells"] else ""
    return re.sub(r"^#+\s*", "", first).strip()


def student_readme(notebooks: list[tuple[str, dict]], profile: str = LAB_PROFILE) -> str:
    """The README.md of the student folder, for ``notebooks`` (file name, teacher's notebook)."""
    # the timing cells give the class profile's times; another profile's come from the pack's run
    rows = "\n".join(f"| `{n}` | {_title(nb).replace('|', '/')} | "
                     f"{(_time_on_lab_profile(nb) if profile == LAB_PROFILE else '') or '-'} |" for n, nb in notebooks)
    pack = "" if profile == LAB_PROFILE else f"""
## First: the teacher's lab pack

The `{profile}` profile trains its networks for longer than a lab lasts. Unpack the lab pack your
teacher hands out before opening the notebooks, in the checkout:

    make lab-unpack PACK=path/to/lab-pack-{profile}-s0.zip

Every file is checked against the pack's manifest before any is placed; the notebooks then find
the trained networks and skip the training (a change an exercise asks for still retrains what it
changes).
"""
    return f"""# pedphone lab: recognising pedestrians with phones

These notebooks rebuild, stage by stage, the method of Rangesh and Trivedi, *When Vehicles See
Pedestrians with Phones*: pose from a Convolutional Pose Machine, exemplar SVMs on the hands, a
gaze network, pose neighbours and late fusion into *none* / *texting* / *phone call*, and a GPDM
particle filter on video. Every stage runs on a synthetic dataset the workbook draws itself.

## Opening them

In the project's checkout, after `make setup` (`make student`, which wrote this folder, runs it):

    .venv/bin/jupyter lab build/student/

and pick the kernel **Python (pedphone)** (`pedphone`) if JupyterLab asks. Run the notebooks in
order, each top to bottom (*Run > Run All Cells*): each reads what the earlier ones wrote. Their
parameters cell is set to the lab's profile, `profile = "{profile}"`.

The notebooks find the data and the reports through the installed `pedphone_lib` (the
checkout), from whatever folder they are opened: a run writes `data/synthetic/{profile}-s0/`,
`data/work/{profile}-s0/` and `reports/interactive/{profile}/` of the checkout.
`PEDPHONE_DATA=DIR` and `PEDPHONE_REPORTS=DIR`, set before JupyterLab starts, put them elsewhere.
Notebook 10 needs the Stanford 40 photos (`../shared/data/stanford40` beside the checkout, or
`PEDPHONE_SHARED`); without them it runs a small demonstration and says so.
{pack}
## Notebooks{" and time on the lab profile (2 CPU cores)" if profile == LAB_PROFILE else ""}

| notebook | what | time |
|---|---|---|
{rows}

## Exercises: predict, run, compare

Each notebook ends with things to try. For each: read the task, write your prediction in the
cell under it (`prediction = "lower"`, or a number), set the task's value in the parameters cell,
run all cells again, and read the two checks: whether the number lies in the range measured for
it, and whether your prediction was right (this run's value against the default run's). Put the
parameter back afterwards. Then answer the questionnaire where it says {TEXT_STUB}.

Your teacher may collect the notebooks, saved with their outputs; `make grade` (or
`.venv/bin/python -m pedphone_lib grade build/student`) shows the score table they get.
"""


MANIFEST = ".student-copies.json"   # sha256 of each file as written: a changed one is a student's work


def _changed_since_written(out: Path, names: list[str]) -> list[str]:
    """The files among ``names`` in ``out`` that differ from what the last run wrote there (or
    that no run wrote): overwriting them could lose a student's answers."""
    try:
        written = json.loads((out / MANIFEST).read_text()).get("files", {})
    except (OSError, ValueError, AttributeError):
        written = {}
    return [n for n in names if (out / n).is_file() and written.get(n) != file_digest(out / n).hex()]


def write_student_copies(notebooks: list[Path] | None = None, out: Path | str = DEFAULT_OUT,
                         profile: str = LAB_PROFILE, overwrite: bool = False) -> list[Path]:
    """Write the student copy of each notebook (default: the numbered notebooks) into ``out``
    under the same file name, validated against the notebook schema, and the folder's
    README.md; returns the notebooks' paths.  A file of ``out`` changed since this function
    wrote it (a student's filled-in copy) is replaced only with ``overwrite``; otherwise
    :class:`~pedphone_lib.io.OutputDirError` names them and nothing is written."""
    out = Path(out)
    texts, seen = {}, []
    for nb_path in notebooks if notebooks is not None else numbered():
        nb_path = Path(nb_path)
        try:
            nb = json.loads(nb_path.read_text())
        except ValueError as e:
            raise NotebookFormatError(f"{nb_path}: not a notebook's JSON: {e}") from None
        student = student_notebook(nb, nb_path.name, profile)
        nbformat.validate(nbformat.from_dict(student))
        texts[nb_path.name] = dumps(student)
        seen.append((nb_path.name, nb))
    texts["README.md"] = student_readme(seen, profile)
    changed = [] if overwrite else _changed_since_written(out, list(texts))
    if changed:
        shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if len(changed) > 4 else "")
        raise OutputDirError(f"{out} holds files changed since `make student` wrote them ({shown}): a student's "
                             "work? Move them away, or pass --overwrite to replace them (nothing was written)")
    paths_written = {name: write_text(out / name, text) for name, text in texts.items()}
    write_text(out / MANIFEST, json.dumps({"files": {n: file_digest(p).hex() for n, p in paths_written.items()}},
                                          indent=1, sort_keys=True) + "\n")
    return [paths_written[n] for n, _ in seen]


def dumps(nb: dict) -> str:
    """A notebook as the repository stores it (nbformat's layout: indent 1, sorted keys)."""
    return json.dumps(nb, indent=1, sort_keys=True, ensure_ascii=False) + "\n"
