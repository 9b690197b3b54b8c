"""Student copies and grading: the lab profile, no solution text, empty predictions, valid nbgrader
metadata, and a score table read from a filled-in, executed copy."""
import copy
import json

import nbformat
import pytest

from pedphone_lib import exercises, runner
from pedphone_lib.__main__ import main
from pedphone_lib.io import OutputDirError
from pedphone_lib.student import copies, grading


def _nb(cells):
    return {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 4}


def _md(text, tags=None):
    return {"cell_type": "markdown", "metadata": {"tags": tags} if tags else {}, "source": copies._lines(text)}


def _code(text, tags=None, outputs=None, count=None):
    return {"cell_type": "code", "execution_count": count, "metadata": {"tags": tags} if tags else {},
            "outputs": outputs or [], "source": copies._lines(text)}


def _src(cell):
    return "".join(cell["source"])


def _teacher():
    """A small teacher's notebook with one exercise (05.folds), a result region and two answers."""
    return _nb([
        _md("# 05 - a stage"),
        _md("*Time on 2 CPU cores: a few seconds on every profile (exact times in `reports/run.json`).*", ["timing"]),
        _code('profile = "full"\nseed = 0\nn_folds = 5', ["parameters"]),
        _md("Two folds <!-- BEGIN RESULT 05.folds -->change little<!-- END RESULT -->.", [copies.RESULT_TAG]),
        _md(f"## Things to try\n\nSet it in the parameters cell. {copies.INTRO_CHECKS_BEFORE} Put it back."),
        _md(copies.task_text("05.folds")),
        _code('from pedphone_lib import exercises, paths\n'
              'print(exercises.check("05.folds", profile, paths.tables_dir(profile), n_folds=n_folds))'),
        _md(copies.QUESTIONNAIRE_TEACHER),
        _md("**1.** Why?"),
        _md("*Answer.* Because.", ["solution"]),
        _code("def f(x):\n    ### BEGIN SOLUTION\n    return 2 * x\n    ### END SOLUTION\nprint(f(1))", ["solution"]),
    ])


def test_solution_regions_are_cleared_as_nbgrader_clears_them():
    code = "def f(x):\n    ### BEGIN SOLUTION\n    return 2 * x\n    ### END SOLUTION\nprint(f(1))"
    assert copies.clear_solution(code, "code") == ("def f(x):\n    # YOUR CODE HERE\n    raise NotImplementedError()\n"
                                                   "print(f(1))")
    assert copies.clear_solution("x = 42", "code") == copies.CODE_STUB            # no region: the whole cell
    assert copies.clear_solution("Because.", "markdown") == copies.TEXT_STUB
    assert copies.clear_solution("A\n### BEGIN SOLUTION\nB\n### END SOLUTION\nC", "markdown") == \
        f"A\n{copies.TEXT_STUB}\nC"
    for bad, what in (("### BEGIN SOLUTION\nx", "without"), ("### END SOLUTION", "without"),
                      ("### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION", "inside")):
        with pytest.raises(copies.NotebookFormatError, match=what):
            copies.clear_solution(bad, "code", "nb, cell 3")


@pytest.mark.usefixtures("mechanics_exercises")
def test_prepare_adds_the_prediction_cells_and_nbgrader_metadata_once():
    teacher = _teacher()
    prepared = copies.prepare_teacher_notebook(teacher, "t.ipynb")
    assert copies.prepare_teacher_notebook(prepared, "t.ipynb") == prepared      # running it again changes nothing
    assert len(teacher["cells"]) == 11 and len(prepared["cells"]) == 13          # the argument is untouched
    tags = [copies._tags(c) for c in prepared["cells"][5:9]]
    assert tags == [["exercise"], ["prediction"], ["exercise-check"], ["prediction-check"]]
    assert all(copies.exercise_of(c) == "05.folds" for c in prepared["cells"][5:9])
    assert _src(prepared["cells"][6]).endswith('prediction = None  # one of "higher", "lower", "about the same"')
    found = {meta["grade_id"]: meta for _, _, meta in grading.nbgrader_cells(prepared)}
    assert set(found) == {"prediction-05-folds", "answer-1", "answer-2"}
    assert found["prediction-05-folds"]["locked"] and not found["prediction-05-folds"]["solution"]
    assert found["answer-1"]["solution"] and found["answer-1"]["points"] == 1
    assert copies.has_tag(prepared["cells"][4], copies.INTRO_TAG)
    intro = f"## Things to try\n\nSet it in the parameters cell. {copies.INTRO_CHECKS} Put it back."
    assert _src(prepared["cells"][4]) == intro
    # an exercise without its check cell cannot be prepared
    with pytest.raises(copies.NotebookFormatError, match="check cell"):
        copies.prepare_teacher_notebook(_nb([_md(copies.task_text("05.folds")), _md("text")]), "t.ipynb")


@pytest.mark.usefixtures("mechanics_exercises")
def test_the_student_copy_has_the_lab_profile_and_no_answers():
    teacher = _teacher()
    student = copies.student_notebook(teacher, "t.ipynb")
    nbformat.validate(nbformat.from_dict(student))
    text = [_src(c) for c in student["cells"]]
    whole = "\n".join(text)
    assert text[2].startswith('profile = "class"\n')
    assert "Because." not in whole and "return 2 * x" not in whole and copies.BEGIN_SOLUTION not in whole
    assert "What to look for" not in whole and exercises.EXERCISES["05.folds"].expect not in whole
    assert "change little" not in whole and "exercise 05.folds below" in text[3]
    assert text[5] == copies.task_text("05.folds", student=True)
    assert "reveal=False" in text[7] and text[7].endswith("n_folds=n_folds, reveal=False))")
    assert text[6].endswith("prediction = None  # one of \"higher\", \"lower\", \"about the same\"")
    assert text[9] == copies.QUESTIONNAIRE_STUDENT and text[11] == copies.TEXT_STUB
    assert text[12] == "def f(x):\n    # YOUR CODE HERE\n    raise NotImplementedError()\nprint(f(1))"
    assert not any(copies.is_solution(c) for c in student["cells"])
    assert student["cells"][11]["metadata"]["nbgrader"]["solution"]        # where the student answers
    # what could leak is refused, naming the cell
    leaky = _teacher()
    leaky["cells"][8]["source"] = ["### BEGIN SOLUTION\n", "x\n", "### END SOLUTION"]
    with pytest.raises(copies.NotebookFormatError, match="cell 11: solution delimiters"):
        copies.student_notebook(leaky, "t.ipynb")
    untagged = _teacher()
    untagged["cells"][3]["metadata"] = {}
    with pytest.raises(copies.NotebookFormatError, match="not tagged"):
        copies.student_notebook(untagged, "t.ipynb")
    edited = _teacher()
    edited["cells"][5]["source"] = ["### Exercise 05.folds\n", "\n", "Set `n_folds = 2`. It changes little."]
    with pytest.raises(copies.NotebookFormatError, match="differs from pedphone_lib.exercises"):
        copies.student_notebook(edited, "t.ipynb")


def test_make_student_writes_a_handout_of_every_notebook(tmp_path):
    written = copies.write_student_copies(out=tmp_path)
    assert [p.name for p in written] == [p.name for p in runner.notebooks()]
    readme = (tmp_path / "README.md").read_text()
    assert 'profile = "class"' in readme and "pedphone" in readme and "make grade" in readme
    n_answers, seen = 0, set()
    for teacher_path, copy_path in zip(runner.notebooks(), written):
        name = copy_path.name
        assert f"`{name}`" in readme
        teacher, student = json.loads(teacher_path.read_text()), json.loads(copy_path.read_text())
        nbformat.validate(nbformat.from_dict(student))
        cells, whole = student["cells"], copy_path.read_text()
        assert not any(copies.is_solution(c) for c in cells), name
        assert copies.BEGIN_SOLUTION not in whole and copies.END_SOLUTION not in whole, name
        assert "What to look for" not in whole, name
        params = [c for c in cells if "parameters" in copies._tags(c)]
        assert len(params) == 1 and 'profile = "class"' in _src(params[0]), name
        assert all(not c.get("outputs") for c in cells if c["cell_type"] == "code"), name
        for c in teacher["cells"]:
            if copies.is_solution(c):
                n_answers += 1
                assert _src(c).strip() not in whole, (name, _src(c)[:60])
        ids = [meta["grade_id"] for _, _, meta in grading.nbgrader_cells(student, name)]   # checks the schema
        assert len(ids) == len(set(ids)), name
        for i, c in enumerate(cells):
            if copies.has_tag(c, copies.EXERCISE_TAG):
                key = copies.exercise_of(c)
                ex = exercises.EXERCISES[key]
                assert ex.expect not in whole, (name, key)
                roles = [copies._tags(x) for x in cells[i:i + 4]]
                assert roles == [["exercise"], ["prediction"], ["exercise-check"], ["prediction-check"]], (name, key)
                assert _src(cells[i + 1]).splitlines()[-1].startswith("prediction = None  #"), (name, key)
                assert "reveal=False" in _src(cells[i + 2]), (name, key)
                meta = cells[i + 3]["metadata"]["nbgrader"]
                assert meta["grade"] and meta["locked"] and isinstance(meta["points"], (int, float)), (name, key)
                seen.add(key)
    assert seen == set(exercises.EXERCISES), "every exercise has its prediction cells in the student copies"
    assert n_answers >= 5 * 10, "every notebook's questionnaire carries its answers as solution cells"


@pytest.mark.usefixtures("mechanics_exercises")
def test_make_student_keeps_a_students_work_unless_told(tmp_path):
    teacher = tmp_path / "05_t.ipynb"
    teacher.write_text(json.dumps(_teacher()))
    out = tmp_path / "student"
    [copy_path] = copies.write_student_copies([teacher], out)
    assert copies.write_student_copies([teacher], out) == [copy_path]        # unchanged since written: rewritten
    copy_path.write_text(copy_path.read_text().replace("prediction = None", 'prediction = \\"lower\\"'))
    edited = copy_path.read_text()
    with pytest.raises(OutputDirError, match="05_t.ipynb.*--overwrite"):
        copies.write_student_copies([teacher], out)
    assert copy_path.read_text() == edited
    assert main(["student", "--out", str(out)]) == 0 and copy_path.read_text() == edited   # not one of its files
    (out / "00_dataset.ipynb").write_text("{}")
    assert main(["student", "--out", str(out)]) == 2 and (out / "00_dataset.ipynb").read_text() == "{}"
    copies.write_student_copies([teacher], out, overwrite=True)
    assert "prediction = None" in copy_path.read_text()


def test_the_committed_teacher_notebooks_are_prepared():
    """A notebook that carries prediction cells carries them as prepare_teacher_notebook writes them."""
    prepared = 0
    for path in runner.notebooks():
        nb = json.loads(path.read_text())
        if any(copies.has_tag(c, copies.PREDICTION_TAG) for c in nb["cells"]):
            assert copies.prepare_teacher_notebook(nb, path.name) == nb, f"{path.name}: run prepare_teacher_notebook"
            prepared += 1
    assert prepared >= 9


def _verdict_output(key, prediction, value, **params):
    """The output a prediction check leaves in an executed notebook."""
    v = exercises.check_prediction(key, prediction, "class", "unused", value=value, record=False, **params)
    return {"output_type": "execute_result", "execution_count": 1, "metadata": {}, "data": v._repr_mimebundle_()}


def _filled_in():
    """An executed student copy: 02.r_wrist predicted right, 02.r_far wrong, 05.folds without a
    prediction, 05.K_large not run; one answer written, one left; a course's own test cell that failed."""
    cells = []
    runs = [("02.r_wrist", "lower", 0.17, {"r": 1.0}), ("02.r_far", "about the same", 0.04, {"r": 0.55}),
            ("05.folds", None, 0.62, {"n_folds": 2})]
    for key, pred, value, params in runs:
        cells.append(_code(copies.prediction_check_source(key), ["prediction-check"],
                           [_verdict_output(key, pred, value, **params)], 1))
    cells.append(_code(copies.prediction_check_source("05.K_large"), ["prediction-check"]))
    cells += [_md("Because the window moves with the hand."), _md(copies.TEXT_STUB),
              _code("assert f(2) == 4", outputs=[{"output_type": "error", "ename": "AssertionError", "evalue": "",
                                                  "traceback": []}], count=3)]
    ids = ["prediction-02-r_wrist", "prediction-02-r_far", "prediction-05-folds", "prediction-05-K_large",
           "answer-1", "answer-2", "test-f"]
    for c, gid in zip(cells, ids):
        solution = gid.startswith("answer")
        c["metadata"]["nbgrader"] = copies.nbgrader_meta(gid, grade=True, solution=solution, locked=not solution,
                                                         points=2 if gid == "test-f" else 1)
        if gid.startswith("prediction"):
            c["metadata"]["pedphone"] = {"exercise": gid[len("prediction-"):].replace("-", ".", 1)}
    return _nb(cells)


@pytest.mark.usefixtures("mechanics_exercises")
def test_grade_reads_the_predictions_and_answers_of_an_executed_copy(tmp_path, capsys):
    g = grading.grade_notebook(_filled_in(), "02_filled.ipynb")
    by_id = {c.grade_id: c for c in g.cells}
    assert [by_id[k].status for k in ("prediction-02-r_wrist", "prediction-02-r_far", "prediction-05-folds",
                                      "prediction-05-K_large", "answer-1", "answer-2", "test-f")] == \
        ["right", "wrong", "no prediction", "not run", "written", "empty", "failed"]
    assert by_id["prediction-02-r_wrist"].earned == 1 and by_id["prediction-02-r_far"].earned == 0
    assert by_id["prediction-02-r_wrist"].value == pytest.approx(0.17)
    assert by_id["prediction-02-r_wrist"].default == pytest.approx(exercises.expected_range("02.r_wrist", "class",
                                                                                            "default")[0])
    assert by_id["answer-1"].earned is None and by_id["test-f"].detail.startswith("AssertionError")
    assert (g.auto_earned, g.auto_points, g.hand_points, g.written) == (1, 6, 2, (1, 2))
    table = grading.score_table([g])
    assert "| prediction-02-r_wrist | 02.r_wrist | right | \"lower\" | 0.170 / 0.913 | 1 / 1 |" in table
    assert "| answer-1 | written answer | written |  |  | by hand / 1 |" in table
    assert "checked: 1 of 6 points; written answers: 1 of 2 written (2 points, graded by hand)" in table
    # the command: a folder of notebooks, a JSON copy of the scores; bad input exits 2, naming it
    (tmp_path / "nb").mkdir()
    (tmp_path / "nb" / "02_filled.ipynb").write_text(json.dumps(_filled_in()))
    (tmp_path / "nb" / "03_empty.ipynb").write_text(json.dumps(_nb([])))
    assert main(["grade", str(tmp_path / "nb"), "--json", str(tmp_path / "scores.json")]) == 0
    out = capsys.readouterr().out
    assert "## 02_filled.ipynb" in out and "## 03_empty.ipynb" in out and "**All 2 notebooks**" in out
    scores = json.loads((tmp_path / "scores.json").read_text())
    assert scores[0]["auto_earned"] == 1 and scores[0]["cells"][0]["status"] == "right"
    (tmp_path / "broken.ipynb").write_text("{not json")
    assert main(["grade", str(tmp_path / "broken.ipynb")]) == 2
    assert "broken.ipynb" in capsys.readouterr().err
    assert main(["grade", str(tmp_path / "missing")]) == 2


@pytest.mark.usefixtures("mechanics_exercises")
def test_grade_refuses_invalid_nbgrader_metadata():
    nb = _filled_in()
    nb["cells"][1]["metadata"]["nbgrader"]["grade_id"] = "prediction-02-r_wrist"
    with pytest.raises(copies.NotebookFormatError, match="cell 2: .* also that of cell 1"):
        grading.grade_notebook(nb, "x.ipynb")
    for key, bad, what in (("points", "1", "points"), ("points", True, "points"), ("grade_id", "a b", "grade_id"),
                           ("schema_version", 2, "schema_version"), ("locked", "yes", "locked")):
        nb = _filled_in()
        nb["cells"][0]["metadata"]["nbgrader"][key] = bad
        with pytest.raises(copies.NotebookFormatError, match=f"x.ipynb, cell 1: nbgrader .*{what}"):
            grading.grade_notebook(nb, "x.ipynb")


def test_a_handout_of_another_profile_tells_the_students_to_unpack_the_lab_pack():
    teacher = [("01_pose_finetuning.ipynb", json.loads((runner.notebooks()[1]).read_text()))]
    lab = copies.student_readme(teacher, "class")
    full = copies.student_readme(teacher, "full")
    assert "lab pack" not in lab and "time on the lab profile" in lab
    assert 'profile = "full"' in full and "make lab-unpack PACK=path/to/lab-pack-full-s0.zip" in full
    assert "time on the lab profile" not in full and "| - |" in full       # the class profile's times do not apply
    nb = copies.student_notebook(teacher[0][1], teacher[0][0], profile="full")
    params = [c for c in nb["cells"] if "parameters" in copies._tags(c)]
    assert 'profile = "full"' in _src(params[0])


def test_sync_exercises_writes_the_catalogues_blocks_and_drops_stale_ones():
    """The committed notebooks agree with the catalogue (syncing changes nothing); a notebook whose
    block was removed gets it back, the same cells, and a block of a dropped exercise goes."""
    for path in runner.notebooks():
        nb = json.loads(path.read_text())
        assert copies.sync_exercises(nb, path.name[:2], path.name) == nb, f"{path.name}: run tools/sync_exercises.py"
    path = next(p for p in runner.notebooks() if p.name.startswith("05"))
    nb = json.loads(path.read_text())
    edited = copy.deepcopy(nb)
    edited["cells"] = [c for c in edited["cells"] if copies.exercise_of(c) != "05.K_large"]
    intro = next(i for i, c in enumerate(edited["cells"]) if copies.has_tag(c, copies.INTRO_TAG))
    stale = _md("### Exercise 05.gone\n\nSet something.", [copies.EXERCISE_TAG])
    stale["metadata"]["pedphone"] = {"exercise": "05.gone"}
    edited["cells"].insert(intro + 1, stale)
    synced = copies.sync_exercises(edited, "05", path.name)
    assert not any(copies.exercise_of(c) == "05.gone" for c in synced["cells"])
    keys = [copies.exercise_of(c) for c in synced["cells"] if copies.has_tag(c, copies.EXERCISE_TAG)]
    assert keys == [e.key for e in exercises.tasks("05")]
    body = [c for c in synced["cells"] if copies.exercise_of(c) == "05.K_large"]
    assert [copies._text(c) for c in (body[0], body[2])] == [copies.task_text("05.K_large"),
                                                  copies.IMPORT_LINE + 'print(exercises.check("05.K_large", profile, '
                                                  'paths.tables_dir(profile), K_values=K_values))']
    no_intro = {**nb, "cells": [c for c in nb["cells"] if not copies.has_tag(c, copies.INTRO_TAG)]}
    with pytest.raises(copies.NotebookFormatError, match="exercises-intro"):
        copies.sync_exercises(no_intro, "05", "x.ipynb")
