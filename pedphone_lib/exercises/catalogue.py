"""The notebooks' things to try: each :class:`Exercise` (task, tried values, the table cell
it reads as a :class:`Metric`, the :class:`Prediction` asked for), in :data:`EXERCISES`."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..claims import MissingTable, SeedTables
from ..constants import HAND_RATIO_R, K_VALUES

MEASURED_PROFILE = "class"
# The outcomes a direction prediction is judged on: the tried run's value against the default's.
OUTCOMES = ("higher", "lower", "about the same")
THREE_WAY = tuple((o, (o,)) for o in OUTCOMES)
# Two-way choices for a change whose direction the seeds do not agree on, but that never goes
# the other way.
NOT_LOWER = (("lower", ("lower",)), ("not lower", ("higher", "about the same")))
NOT_HIGHER = (("higher", ("higher",)), ("not higher", ("lower", "about the same")))
# Output MIME type of a PredictionVerdict: the verdict as JSON, beside its text.
PREDICTION_MIME = "application/vnd.pedphone.prediction+json"
# Set to 1 where an autograder scores a cell by whether it raises (nbgrader): a prediction
# check then raises AssertionError unless the prediction was judged right.
STRICT_ENV = "PEDPHONE_STRICT_PREDICTIONS"


@dataclass(frozen=True)
class Metric:
    """One number of a run's tables: the first row of ``table`` matching ``match`` (the last
    one with ``last``), column ``column``.  ``tol``: the half-width of the expected range
    (absolute, in the column's units); ``rel``: if set, the range is value / rel to
    value * rel instead (timings)."""

    table: str
    match: dict
    column: str
    tol: float = 0.05
    rel: float | None = None
    last: bool = False
    numbered: bool = False    # ``column`` is a prefix completed by a number (e.g. "ESVM every 50")

    def read(self, tables_dir: Path | str) -> float:
        t = SeedTables(tables_dir)
        if not self.last:
            row = t.row(self.table, **self.match)
            return float(row[self._column(row)])
        columns, rows = t.table(self.table)
        hits = [dict(zip(columns, r)) for r in rows
                if all(str(dict(zip(columns, r)).get(k)) == str(v) for k, v in self.match.items())]
        if not hits:
            raise MissingTable(f"{t.dir / (self.table + '.csv')} has no row {self.match}")
        return float(hits[-1][self._column(hits[-1])])

    def _column(self, row: dict) -> str:
        if not self.numbered:
            return self.column
        found = [c for c in row if c.startswith(self.column) and c[len(self.column):].isdigit()]
        if not found:
            raise MissingTable(f"table {self.table} has no column {self.column!r}<number>")
        return found[0]

    def band(self, value: float) -> tuple[float, float]:
        if self.rel:
            return value / self.rel, value * self.rel
        return value - self.tol, value + self.tol


@dataclass(frozen=True)
class Prediction:
    """What the student predicts before running an exercise, and how it is judged.

    ``kind`` "direction": the student writes one of the names of ``options``, pairs (name,
    outcomes it covers), an outcome being one of :data:`OUTCOMES`: the tried run's value above,
    below or within ``same_within`` (default: the metric's band, :meth:`Metric.band`) of the
    default run's measured value.  ``kind`` "number": the student writes the value itself, right
    when it lies in the metric's band around the value measured.  ``question``: what is
    predicted, in words (a noun phrase); ``answer``: the option the committed measurement gives
    (the teacher's key; None for a number)."""

    question: str
    answer: str | None = None
    kind: str = "direction"
    options: tuple[tuple[str, tuple[str, ...]], ...] = THREE_WAY
    same_within: float | None = None

    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.options)

    def hint(self) -> str:
        """The comment beside ``prediction = None``: what may be written."""
        if self.kind == "number":
            return "a number"
        return "one of " + ", ".join(f'"{n}"' for n in self.names())


def _direction(question: str, answer: str, same_within: float | None = None) -> Prediction:
    return Prediction(question, answer, same_within=same_within)


@dataclass(frozen=True)
class Exercise:
    """A thing to try: set ``tried`` (parameter: value) in notebook ``notebook``'s parameters
    cell, rerun, and read ``metric``; ``expect`` says in words what the student should see
    against the default run; ``defaults`` are the notebook's default values of those
    parameters as they stand when the check cell runs (a notebook may resolve None to the
    paper's value first): how a check tells a default run from the tried one."""

    key: str
    notebook: str
    task: str
    tried: dict
    defaults: dict
    metric: Metric
    expect: str
    predict: Prediction
    also_rerun: tuple[str, ...] = field(default=())


def _k_sweep(method: str, K: int) -> Metric:
    return Metric("k_sweep", {"K": K, "method": method}, "overall", tol=0.05)


def _ablation(cues: str, column: str = "overall") -> Metric:
    return Metric("table4_cue_ablation", {"cues": cues}, column, tol=0.06)


EXERCISES: dict[str, Exercise] = {e.key: e for e in (
    Exercise("00.constant", "00", "Set `constant_answer = \"phone_call\"`: the classifier that calls every pedestrian "
             "a phone call, whatever the picture shows.",
             {"constant_answer": "phone_call"}, {"constant_answer": "none"},
             Metric("fig2_constant_answer", {"split": "test"}, "accuracy", tol=0.02),
             "its accuracy on the test split is the phone calls' share of it, a fifth, where answering 'none' "
             "scores 0.60; its balanced accuracy stays at one third, as for every answer given to everyone: one "
             "activity found always, the two others never",
             predict=Prediction("the accuracy on the test split of answering 'phone_call' for everyone, between 0 "
                                "and 1 (the table 'A classifier that answers ... for everyone')", kind="number")),
    Exercise("01.scales", "01", "Set `test_scales = [0.7]`: at test time, frame each person with 70 % of the "
             "padding the network was trained with (the networks are reused, only the estimates are redone).",
             {"test_scales": [0.7]}, {"test_scales": None},
             Metric("table2_pose_pck", {"model": "after_finetuning"}, "r_wrist", tol=0.05),
             "the right wrist's PCK@0.2 falls by about a tenth: in the tighter crop every person is larger than "
             "any the network was trained on, and a hand held out or swinging away from the body comes close to "
             "the crop's edge or leaves it (the table 'What testing at several scales adds' shows the gentler "
             "framings the full profile averages)",
             predict=_direction("the fine-tuned network's right-wrist PCK@0.2 (Table II)", "lower")),
    Exercise("02.r_wrist", "02", "Set `r = 1.0`: eq. 1 then puts the hand on the wrist itself.",
             {"r": 1.0}, {"r": HAND_RATIO_R},
             Metric("table3_hand_windows", {"alpha": 0.05}, "hand_centred_gt_joints", tol=0.05),
             "the hand-centred columns of Table III fall to the wrist-centred ones at every alpha (the two "
             "windows are the same): at alpha 0.05, placed by the annotated joints, nine hands in ten lie inside "
             "the paper's window and about one in five inside a window on the wrist",
             predict=_direction("the share of hands inside the hand-centred windows placed by the annotated joints "
                                "at alpha 0.05 (Table III, column hand_centred_gt_joints)", "lower")),
    Exercise("02.r_far", "02", "Set `r = 0.55`: the hand centre far beyond the wrist, where the paper's 5/6 "
             "puts it just past it.",
             {"r": 0.55}, {"r": HAND_RATIO_R},
             Metric("table3_hand_windows", {"alpha": 0.05}, "hand_centred_test", tol=0.05),
             "the small windows (alpha 0.05) hold far fewer hands than with r = 5/6: the centre overshoots the "
             "hand by most of a forearm",
             predict=_direction("the share of hands inside the hand-centred windows at alpha 0.05 (Table III)",
                                "lower")),
    Exercise("03.rounds", "03", "Set `rounds = 0`: no hard-negative mining; each exemplar keeps the SVM fitted on "
             "the negatives its first template found hardest.",
             {"rounds": 0}, {"rounds": None},
             Metric("esvm_mining", {"step": "final SVMs"}, "violators_per_exemplar", rel=1.5),
             "the final SVMs leave about thirty times as many margin violators in the negative pool (windows of "
             "other objects and of the background scoring above -1): the cache of the first round holds the negatives "
             "that were hard for the plain template, not for the SVM; each mining round rescans the whole pool "
             "with the current SVMs and caches what they still get wrong (compare the object table: on the class "
             "profile's windows the accuracy moves far less than the violators do)",
             predict=_direction("the final SVMs' margin violators in the negative pool per exemplar (the mining "
                                "table's last row)", "higher")),
    Exercise("04.frame", "04", "Set `frame_scale = 2.0`: the gaze frame twice as wide as the person box, so the head "
             "covers a quarter of the pixels it had in the network's input.",
             {"frame_scale": 2.0}, {"frame_scale": None},
             Metric("gaze_quality", {"data": "pedestrians, test (estimated joints)",
                                     "method": "mean target map (train pedestrians)"}, "mean_cell_dist", tol=0.4),
             "the mean target map, a baseline that never looks at the picture, lands about twice as close to the "
             "true gaze cell: every cell of the 13 x 13 grid now covers twice the width, so the same miss in pixels "
             "spans half as many cells (and more of them fall within one cell); a distance in cells compares two "
             "runs only at one frame scale. The network's own rows move the same way for the same reason, while "
             "its features tell the activities apart less well on some seeds (the nearest-centroid table)",
             predict=_direction("the mean cell distance of the mean target map on the test pedestrians (the gaze "
                                "quality table)", "lower")),
    Exercise("05.K_large", "05", "Set `K_values = [25, 800]`: a neighbourhood of 800 of the 900 training "
             "pedestrians, against the paper's largest K of 200.",
             {"K_values": [25, 800]}, {"K_values": list(K_VALUES)},
             Metric("k_sweep", {"method": "map"}, "none", tol=0.03, last=True),
             "MAP calls every test pedestrian 'none' at K = 800: the prior of eq. 9 becomes the class shares of "
             "almost the whole training split and outvotes the hand and gaze terms; at K = 200 a few texters and "
             "callers are still found (read the texting and phone-call columns of the K sweep)",
             predict=_direction("the share of 'none' pedestrians MAP calls 'none' at the largest K (the K sweep's "
                                "last MAP row; the default run's largest K is 200)", "higher", same_within=0.02)),
    Exercise("06.K25", "06", "Set `K = 25` (notebook 05 saved a classifier for every K of its sweep).",
             {"K": 25}, {"K": 100},
             Metric("timing_ms_per_pedestrian", {"part": "classify_plain_loop"}, "single_ms", rel=1.5),
             "the plain loop's time per pedestrian falls to about a quarter: it runs each of the K neighbours' "
             "exemplars on both hands one by one, so its cost grows with K; the batched path, which scores them "
             "in one matrix product, stays under a millisecond at either K",
             predict=_direction("the plain loop's time per pedestrian (the timing table's classify_plain_loop row)",
                                "lower")),
    Exercise("07.noise", "07", "Set `cmu_noise = 0.09`: the CMU check's simulated detector three times as noisy "
             "(Gaussian errors of 9 % of the box height per joint instead of 3 %, and the same gross errors).",
             {"cmu_noise": 0.09}, {"cmu_noise": 0.03},
             Metric("table5b_cmu_tracking_pck", {"measurement (viewpoint)": "tracked 30 Hz (all viewpoints)"},
                    "mean PCK@0.05", tol=0.05),
             "the strict PCK@0.05 of the tracked walks falls from nearly all joints to under half, while their "
             "PCK@0.2, the paper's measure, stays at 1.00: the filter keeps every joint near its person but "
             "cannot place it more precisely than its measurements allow (its mean error triples with the noise); "
             "a threshold of a fifth of the box hides a threefold loss of precision",
             predict=_direction("the strict mean PCK@0.05 of the tracked CMU walks (all viewpoints)", "lower")),
    Exercise("08.esvm_every", "08", "Set `esvm_every = 300`: the exemplar SVMs run once per sequence, at its first "
             "frame, instead of every 50 frames.",
             {"esvm_every": 300}, {"esvm_every": 50},
             Metric("sequence_cost_ms", {"mode": "tracked_speedup"}, "esvm_frame_share", tol=0.004),
             "the share of frames with an exemplar-SVM run falls to one per sequence (three in about 240 "
             "frames) from one in fifty; the ESVM milliseconds per frame fall with it, and the activity is then "
             "read from hand evidence up to 300 frames old (compare the sequential accuracy columns)",
             predict=Prediction("the share of frames on which sequential mode runs the exemplar SVMs, between 0 "
                                "and 1 (the cost table's esvm_frame_share, tracked_speedup row)", kind="number")),
    Exercise("08.overlap", "08", "Set `refresh_overlap = 0.95`: the adaptive mode reruns the exemplar SVMs whenever "
             "under 95 % of the pose neighbours are the same as at the last run.",
             {"refresh_overlap": 0.95}, {"refresh_overlap": 0.5},
             Metric("sequence_cost_ms", {"mode": "tracked_adaptive"}, "esvm_frame_share", tol=0.05),
             "the adaptive mode runs the exemplar SVMs on about half of the frames instead of about one in ten: "
             "from frame to frame the tracked pose moves enough to swap a few of the K neighbours, so a strict "
             "overlap asks for nearly as many runs as the ESVM-every-frame mode (compare the cost table's ESVM "
             "milliseconds and the accuracy of the adaptive column)",
             predict=_direction("the share of frames on which the adaptive mode runs the exemplar SVMs (the cost "
                                "table's esvm_frame_share)", "higher")),
    Exercise("09.level", "09", "Set `level = 0.5`: judge the claims with 50 % intervals instead of 95 %.",
             {"level": 0.5}, {"level": 0.95},
             Metric("claims_intervals", {}, "mean_width", tol=0.01),
             "the intervals shrink to about a third of their width (the normal quantile 0.674 against 1.960) and "
             "more claims 'hold': nothing was measured again, only the risk of calling chance an effect was "
             "raised, from one claim in twenty to one in two",
             predict=Prediction("the mean width of the claims' intervals at level 0.5 (the table of the claims' "
                                "intervals)", kind="number")),
    Exercise("10.epochs", "10", "Set `finetune_epochs = 40`: ten times the class profile's four epochs of "
             "fine-tuning the pose network on each half of the photos.",
             {"finetune_epochs": 40}, {"finetune_epochs": None},
             Metric("real_pose_pck", {"network": "fine-tuned, on the half it trained on", "threshold": 0.2}, "mean",
                    tol=0.03),
             "the network follows the automatic keypoints of the photos it was fine-tuned on far more closely "
             "(mean PCK@0.2 up by about a tenth) and those of the other half by about half as much: four epochs "
             "left it short of what these photos can teach, and the widening gap between the two halves is what "
             "it learns about these particular people rather than about people (compare the table's 'after' and "
             "'on the half it trained on' rows, at both thresholds)",
             predict=_direction("the fine-tuned network's mean PCK@0.2 on the half of the photos it trained on (the "
                                "real-photo pose table)", "higher")),
    Exercise("11.budget1", "11", "Set `budget = 1`: one pose-network run per frame for all the scene's tracks.",
             {"budget": 1}, {"budget": 3},
             Metric("apply_scene_tracks", {"pedestrian": "all"}, "found (IoU >= 0.5)", tol=0.08),
             "a few percent fewer person-frames are found: the search around a track's box, which keeps it on "
             "its person between whole-frame detector runs, runs only for the tracks the budget measures in that "
             "frame, so with one run per frame the other tracks' boxes coast on their velocity for longer (the "
             "per-frame activity of the tracks found moves too, but by as much between seeds)",
             predict=_direction("the share of person-frames found (IoU >= 0.5)", "lower", same_within=0.02)),
    Exercise("11.detect30", "11", "Set `detect_every = 30`: the whole-frame detector a third as often.",
             {"detect_every": 30}, {"detect_every": 10},
             Metric("apply_scene_tracks", {"pedestrian": "all"}, "found (IoU >= 0.5)", tol=0.08),
             "fewer person-frames are found (on the class profile about a quarter fewer): a pedestrian the "
             "detector missed, or one who enters, waits up to 30 frames for the next whole-frame run, while the "
             "search around each measured track's box keeps the tracks already found on their people",
             predict=_direction("the share of person-frames found (IoU >= 0.5)", "lower")),
)}


def tasks(notebook: str) -> list[Exercise]:
    """The exercises of ``notebook`` (its two-digit prefix), in order."""
    return [e for e in EXERCISES.values() if e.notebook == notebook]


__all__ = ["EXERCISES", "Exercise", "MEASURED_PROFILE", "Metric", "OUTCOMES", "PREDICTION_MIME", "Prediction",
           "STRICT_ENV", "THREE_WAY", "tasks"]
