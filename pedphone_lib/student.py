"""Student copies of the notebooks: the teacher's notebooks with the solution cells removed.

A cell whose metadata tags include :data:`SOLUTION_TAG` (the answers of a notebook's
questionnaire, a worked solution) is left out of the student copy; where a solution cell
answered a question, the copy has an empty answer cell in its place (markdown
:data:`ANSWER_PROMPT`), so the student writes beside the question.  Everything else,
parameters cell and check cells included, is copied unchanged, so a student copy runs like the
teacher's.  ``python -m pedphone_lib student`` (``make student``) writes them to
``build/student/``.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

from . import paths
from .io import write_text

SOLUTION_TAG = "solution"
ANSWER_PROMPT = "*Your answer:*"
DEFAULT_OUT = paths.REPO_ROOT / "build" / "student"


def is_solution(cell: dict) -> bool:
    return SOLUTION_TAG in cell.get("metadata", {}).get("tags", [])


def student_notebook(nb: dict) -> dict:
    """A copy of notebook ``nb`` (nbformat JSON as a dict) without its solution cells; a
    markdown solution becomes an empty answer cell, a code solution an empty code cell."""
    out = copy.deepcopy(nb)
    cells = []
    for c in out["cells"]:
        if not is_solution(c):
            cells.append(c)
        elif c["cell_type"] == "markdown":
            cells.append({"cell_type": "markdown", "metadata": {}, "source": [ANSWER_PROMPT]})
        else:
            cells.append({"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
                          "source": ["# your code here"]})
    out["cells"] = cells
    return out


def write_student_copies(notebooks: list[Path] | None = None, out: Path | str = DEFAULT_OUT) -> list[Path]:
    """Write the student copy of each notebook (default: the numbered notebooks) into ``out``
    under the same file name, validated against the notebook schema; returns the paths."""
    import nbformat

    from .runner import notebooks as numbered

    out = Path(out)
    written = []
    for nb_path in notebooks if notebooks is not None else numbered():
        nb = json.loads(Path(nb_path).read_text())
        student = student_notebook(nb)
        nbformat.validate(nbformat.from_dict(student))
        written.append(write_text(out / Path(nb_path).name, json.dumps(student, indent=1, ensure_ascii=False) + "\n"))
    return written


__all__ = ["ANSWER_PROMPT", "DEFAULT_OUT", "SOLUTION_TAG", "is_solution", "student_notebook", "write_student_copies"]
