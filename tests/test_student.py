"""Student copies: solution cells gone (an answer cell in their place), the rest unchanged, valid."""
import json

import nbformat

from pedphone_lib import runner, student


def _nb(cells):
    return {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 4}


def test_solution_cells_are_replaced_and_the_rest_kept():
    q = {"cell_type": "markdown", "metadata": {}, "source": ["1. Why?"]}
    a = {"cell_type": "markdown", "metadata": {"tags": ["solution"]}, "source": ["Because."]}
    c = {"cell_type": "code", "execution_count": None, "metadata": {"tags": ["solution"]}, "outputs": [],
         "source": ["x = 42"]}
    keep = {"cell_type": "code", "execution_count": None, "metadata": {"tags": ["parameters"]}, "outputs": [],
            "source": ["profile = 'full'"]}
    nb = _nb([keep, q, a, c])
    out = student.student_notebook(nb)
    assert [x["source"] for x in out["cells"]] == [["profile = 'full'"], ["1. Why?"], [student.ANSWER_PROMPT],
                                                     ["# your code here"]]
    assert nb["cells"][2]["source"] == ["Because."]          # the teacher's copy is untouched
    nbformat.validate(nbformat.from_dict(out))


def test_make_student_writes_valid_copies_of_every_notebook(tmp_path):
    written = student.write_student_copies(out=tmp_path)
    assert [p.name for p in written] == [p.name for p in runner.notebooks()]
    n_solutions = 0
    for teacher, copy in zip(runner.notebooks(), written):
        t, s = json.loads(teacher.read_text()), json.loads(copy.read_text())
        nbformat.validate(nbformat.from_dict(s))
        assert len(s["cells"]) == len(t["cells"]) and not any(student.is_solution(c) for c in s["cells"])
        kept = [c for c in t["cells"] if not student.is_solution(c)]
        assert [c for c in s["cells"] if c["source"] not in ([student.ANSWER_PROMPT], ["# your code here"])] == kept
        n_solutions += sum(student.is_solution(c) for c in t["cells"])
    assert n_solutions >= 5 * 10, "every notebook's questionnaire carries its answers as solution cells"
