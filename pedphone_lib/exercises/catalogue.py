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
    Exercise("00.seed", "00", "Set `seed = 1`: another synthetic world with the same statistics.",
             {"seed": 1}, {"seed": 0}, Metric("fig2_activity_counts", {"split": "test"}, "phone_call", tol=8),
             "the test split holds about the same number of phone calls (the mix is fixed, the people are new)",
             predict=Prediction("the number of phone calls in the test split (Fig. 2's activity counts)",
                                kind="number")),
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
    Exercise("03.rounds", "03", "Set `rounds = 0`: no hard-negative mining after the first SVM fit.",
             {"rounds": 0}, {"rounds": None},
             Metric("table_esvm_objects", {"object": "cellphone"}, "f1", tol=0.06),
             "the phone exemplars' F1 does not fall without mining (on some seeds it even rises): on the class "
             "profile's few hundred windows the first fit already meets the hard negatives that matter, and the "
             "seeds move F1 by more than the mining does",
             predict=Prediction("the phone exemplars' F1 (the object table)", "not lower", options=NOT_LOWER)),
    Exercise("04.views", "04", "Set `views = 1`: train the gaze network only on crops from the exact annotated "
             "joints.", {"views": 1}, {"views": None},
             Metric("gaze_quality", {"data": "gaze corpus, held out", "method": "gaze pathway"}, "within1",
                    tol=0.06),
             "held-out gaze accuracy (within one cell) falls well below the default run's: the crops from "
             "jittered joints also teach the network heads cut slightly off-centre, which is how every crop "
             "from estimated joints is cut",
             predict=_direction("held-out gaze accuracy within one cell (the gaze quality table)",
                                "lower", same_within=0.03)),
    Exercise("05.folds", "05", "Set `n_folds = 2`: the training score vectors come from two folds instead of five.",
             {"n_folds": 2}, {"n_folds": 5}, _k_sweep("fusion", 100),
             "fusion at K = 100 stays within a few hundredths: the SVM sees noisier score vectors but the same "
             "kind of them",
             predict=_direction("fusion's overall accuracy at K = 100 (the K sweep)", "about the same")),
    Exercise("05.K_large", "05", "Set `K_values = (25, 400)`: a much larger neighbourhood than the paper's.",
             {"K_values": [25, 400]}, {"K_values": list(K_VALUES)},
             Metric("k_sweep", {"method": "map"}, "overall", tol=0.05, last=True),
             "MAP at the largest K (400) lands on the share of 'none' pedestrians in the test split: the prior "
             "of eq. 9 approaches the class frequencies and outvotes the hand and gaze terms, so nearly everyone "
             "is called 'none' (read the texting and phone-call columns of the K sweep)",
             predict=Prediction("MAP's overall accuracy at K = 400, between 0 and 1 (the K sweep)", kind="number")),
    Exercise("06.K25", "06", "Set `K = 25` (notebook 05 saved a classifier for every K of its sweep).",
             {"K": 25}, {"K": 100}, _ablation("pose_hands_gaze"),
             "all cues stay about as accurate as at K = 100; compare the ablation's order of cue sets",
             predict=_direction("the overall accuracy of all cues together (Table IV)", "about the same")),
    Exercise("06.threads", "06", "Set `threads = None` (the default thread pools) and compare the timing.",
             {"threads": None}, {"threads": 1},
             Metric("timing_ms_per_pedestrian", {"part": "total"}, "single_ms", rel=2.5),
             "the time per pedestrian changes by well under the factor of two either way: one pedestrian's "
             "small arrays leave little for more threads to share, and on a machine whose cores are busy with "
             "other work more threads make it slower",
             predict=_direction("the time per pedestrian (the timing table)", "about the same")),
    Exercise("07.particles", "07", "Set `n_particles = 2`: two particles per filter (the class profile runs "
             "100, the full profile 200).",
             {"n_particles": 2}, {"n_particles": None},
             Metric("table5_tracking_pck", {"measurement": "5Hz", "source": "ours"}, "mean", tol=0.03),
             "mean PCK at 5 Hz does not fall (on some seeds it rises): the belief-map refinement at each "
             "measurement does most of the work, so even two particles carry the pose between measurements",
             predict=Prediction("mean PCK of the tracked poses at 5 Hz (Table V)", "not lower", options=NOT_LOWER)),
    Exercise("07.noise", "07", "Set `process_noise = 0.0`: no extra latent noise in the particles' dynamics.",
             {"process_noise": 0.0}, {"process_noise": 0.5},
             Metric("table5_tracking_pck", {"measurement": "5Hz", "source": "ours"}, "mean", tol=0.03),
             "mean PCK at 5 Hz stays within about a hundredth: the belief-map refinement at each measurement "
             "corrects most of what the dynamics alone lose between measurements (set 2.0 to see the other side)",
             predict=_direction("mean PCK of the tracked poses at 5 Hz (Table V)", "about the same")),
    Exercise("08.esvm_every", "08", "Set `esvm_every = 300`: run the exemplar SVMs only once per sequence.",
             {"esvm_every": 300}, {"esvm_every": 50},
             Metric("sequence_accuracy", {"sequence": "all"}, "tracked, ESVM every ", tol=0.06, numbered=True),
             "sequential accuracy does not rise, and on some seeds falls by a tenth: compare the sequential column "
             "(now 'ESVM every 300') with 'ESVM every frame' and with the default run's, and the cost table's ESVM "
             "share of frames; the reading under section 3 says how much of the gap to per-frame classification "
             "is stale hand evidence; look at Fig. 9 just after an activity change",
             predict=Prediction("sequential accuracy over all sequences (its 'ESVM every' column)", "not higher",
                                options=NOT_HIGHER)),
    Exercise("08.K25", "08", "Set `K = 25` (notebook 05 saved a classifier for every K of its sweep).",
             {"K": 25}, {"K": 100},
             Metric("sequence_cost_ms", {"mode": "tracked_speedup"}, "ratio_to_single_frame", rel=2.0),
             "the cost ratio of sequential to single-frame mode stays small (read each mode's milliseconds in the cost "
             "table: fewer neighbours mean fewer exemplar SVMs per frame)",
             predict=_direction("the cost of sequential mode against single-frame mode", "about the same")),
    Exercise("10.no_pretrain", "10", "Set `real_pretrain = False`: fine-tune the synthetic-trained network on the "
             "photos directly, without first pre-training it on the real people of the other classes.",
             {"real_pretrain": False}, {"real_pretrain": True},
             Metric("real_pose_pck", {"network": "fine-tuned on the other half (after)", "threshold": 0.2},
                    "r_wrist", tol=0.08),
             "after fine-tuning, the held-out right wrist (PCK@0.2 against the automatic keypoints) hardly "
             "moves on the class profile, whose pre-training is one epoch on 400 people, although that epoch "
             "alone lifts the network well above the synthetic-trained one (the 'pre-trained on real people, "
             "not fine-tuned' row of the default run); on the full profile eight epochs on 3,200 people raised "
             "the fine-tuned right wrist by about 0.07 when they were chosen (with an earlier, narrower pose "
             "network: pedphone_lib.realphoto.pretrain)",
             predict=_direction("the fine-tuned network's held-out right-wrist PCK@0.2 on the real photos",
                                "about the same")),
    Exercise("10.K25", "10", "Set `K = 25`: a quarter of the pose neighbours of the full profile.",
             {"K": 25}, {"K": None},
             Metric("real_vs_baseline", {"method": "multi-cue fusion (pose+hands+gaze)"}, "balanced", tol=0.08),
             "the fusion's balanced accuracy does not fall, and on some seeds rises by a tenth: with so few photos "
             "per fold a hundred neighbours reach into the other classes, and the seeds move the number by as much "
             "(notebook 10's diagnosis says what limits the method on real photos)",
             predict=Prediction("the fusion's balanced accuracy on the real photos", "not lower", options=NOT_LOWER)),
    Exercise("11.budget1", "11", "Set `budget = 1`: one pose-network run per frame for all the scene's tracks.",
             {"budget": 1}, {"budget": 3},
             Metric("apply_scene_tracks", {"pedestrian": "all"}, "accuracy where found", tol=0.08),
             "the per-frame accuracy of the found pedestrians does not fall: the GPDM filters carry the poses "
             "between measurements (on the class profile's short scene it moves by up to a tenth between runs, "
             "either way; the benchmark measures the same for up to 32 people)",
             predict=Prediction("the per-frame accuracy of the pedestrians found", "not lower",
                                options=NOT_LOWER)),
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
