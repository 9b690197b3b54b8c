"""Notebooks: committed without outputs, a tagged parameters cell, and a smoke run of all."""
import json

import nbformat
import pytest

from pedphone_lib import runner

NOTEBOOKS = runner.notebooks()
# A code cell holds one step of the story (the library holds the logic): about 20 lines.
MAX_CELL_LINES = 27


def test_there_are_notebooks_and_the_report_runs_last():
    names = [p.name for p in NOTEBOOKS]
    assert names and names[-1].startswith(runner.REPORT_PREFIX)
    assert names[0].startswith("00_")
    # the applied model (11) needs the networks, ESVMs and GPDMs of 01-07 and runs after 10
    assert names.index("11_own_photos_video.ipynb") == names.index("10_real_photos.ipynb") + 1


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_clean_and_parametrised(nb):
    data = json.loads(nb.read_text())
    # valid against the notebook schema of its own version (JupyterLab and papermill are
    # lenient, other tools are not: e.g. cell ids are only allowed from nbformat 4.5 on)
    nbformat.validate(nbformat.from_dict(data))
    code = [c for c in data["cells"] if c["cell_type"] == "code"]
    assert all(not c.get("outputs") and not c.get("execution_count") for c in code), f"{nb.name} carries outputs"
    tagged = [c for c in code if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1, f"{nb.name} needs exactly one cell tagged 'parameters'"
    src = "".join(tagged[0]["source"])
    assert 'profile = "full"' in src and "seed = 0" in src
    assert data["cells"][0]["cell_type"] == "markdown", f"{nb.name} should open with what it teaches"
    # the end of every notebook: things to try (with their check cells), then a questionnaire
    # whose answers are solution cells (left out of the student copies)
    text = ["".join(c["source"]) for c in data["cells"]]
    tries = [i for i, t in enumerate(text) if t.startswith("## Things to try")]
    quiz = [i for i, t in enumerate(text) if t.startswith("## Questionnaire")]
    assert tries and quiz and tries[-1] < quiz[-1], f"{nb.name}: needs '## Things to try', then '## Questionnaire'"
    answers = [c for c in data["cells"][quiz[-1]:] if "solution" in c.get("metadata", {}).get("tags", [])]
    assert len(answers) >= 5, f"{nb.name}: 5 or more questions with tagged answers"
    long = [(i, n) for i, c in enumerate(data["cells"]) if c["cell_type"] == "code"
            and (n := len("".join(c["source"]).splitlines())) > MAX_CELL_LINES]
    assert not long, f"{nb.name}: code cells (index, lines) over {MAX_CELL_LINES} lines: {long}"


@pytest.mark.slow
def test_smoke_run_of_every_notebook(isolated_dirs):
    """The whole workbook, smoke profile, top to bottom in fresh kernels under papermill."""
    data, reports = isolated_dirs
    record = runner.reproduce(profile="smoke", seed=0)
    assert all(v["status"] == "ok" for v in record["notebooks"].values())
    assert (reports / "report.md").is_file() and (reports / "run.json").is_file()
    figures = {p.name for p in (reports / "figures").glob("*.png")}
    tables = {p.stem for p in (reports / "tables").glob("*.csv")}
    # One headline output per stage: a notebook that ran but wrote nothing fails here.
    for fig in ("fig2_samples.png", "fig_pose_stages.png", "fig4_hand_windows.png", "fig5_matches.png",
                "fig5_gaze.png", "fig7_confusion.png", "fig8_examples.png", "fig6_latent.png",
                "fig9_sequences.png", "fig11_scene_frames.png", "fig11_track_activity.png"):
        assert fig in figures, f"{fig} was not written by the smoke run"
    for table in ("table2_pose_pck", "table3_hand_windows", "k_sweep", "table4_cue_ablation",
                  "table5_tracking_pck", "sequence_accuracy", "apply_scene_tracks"):
        assert table in tables, f"table {table} was not written by the smoke run"
    # predict() from raw images must reproduce the cues the stage files hold.
    from test_classify_smoke import check_predict_reproduces_stage_cues

    check_predict_reproduces_stage_cues()
    # The real-photo pipeline and the evaluate command on the networks just trained, on a
    # drawn Stanford 40 layout (test_evaluate.py runs them only where data/ has networks).
    from test_evaluate import (check_cross_validation_keeps_each_fold_out, check_other_classes_train_the_classifier,
                               check_whole_pipeline)

    from pedphone_lib.data.stanford40 import write_fake_stanford40

    layout = write_fake_stanford40(data / "drawn_stanford40", n_train=8, n_test=4, seed=2,
                                   classes=("texting_message", "phoning", "drinking", "applauding"))
    check_whole_pipeline(layout, data / "evaluate")
    check_cross_validation_keeps_each_fold_out(layout)
    check_other_classes_train_the_classifier(layout, data / "evaluate_all")
    report = (reports / "report.md").read_text()
    assert "table2_pose_pck" in report and "Not produced in this run: table" not in report
    check_student_copies_run(data.parent / "student", reports)


def check_student_copies_run(out, reports):
    """The student copies (``make student``) run top to bottom too, on the artefacts of the
    smoke run just made (each stage reuses its stored networks and caches)."""
    from pedphone_lib.student import write_student_copies

    for nb in write_student_copies(out=out):
        runner.run_notebook(nb, "smoke", 0, reports / "executed_student")
    assert len(list((reports / "executed_student").glob("*.ipynb"))) == len(NOTEBOOKS)
