"""The teacher's handout: student copies of the notebooks (``make student``, :mod:`.copies`)
and the score table of filled-in, executed copies (``make grade``, :mod:`.grading`)."""
from .copies import (CHECK_TAG, CODE_STUB, DEFAULT_OUT, EXERCISE_TAG, LAB_PROFILE, PREDICTION_CHECK_TAG,
                     PREDICTION_TAG, RESULT_TAG, SOLUTION_TAG, TEXT_STUB, NotebookFormatError, clear_solution,
                     exercise_of, has_tag, hide_expectation, is_solution, prepare_teacher_notebook, student_notebook,
                     student_readme, sync_exercises, write_student_copies)
from .grading import GradedCell, NotebookGrade, grade, grade_notebook, nbgrader_cells, score_table

__all__ = ["CHECK_TAG", "CODE_STUB", "DEFAULT_OUT", "EXERCISE_TAG", "GradedCell", "LAB_PROFILE", "NotebookFormatError",
           "NotebookGrade", "PREDICTION_CHECK_TAG", "PREDICTION_TAG", "RESULT_TAG", "SOLUTION_TAG", "TEXT_STUB",
           "clear_solution", "exercise_of", "grade", "grade_notebook", "has_tag", "hide_expectation", "is_solution",
           "nbgrader_cells", "prepare_teacher_notebook", "score_table", "student_notebook", "student_readme",
           "sync_exercises", "write_student_copies"]
