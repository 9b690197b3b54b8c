"""What the landmark cue (beyond the paper) does in notebook 10's cross-validation, as table rows.

The cross-validation itself is :func:`~.crossval.cross_validate` with ``landmarks=True``: the
same folds, the paper's fusion and the fusion with the landmark columns side by side, and the
cue's own held-out probabilities in ``extra_scores["landmarks"]``.  This module turns those
predictions and the :class:`~.landmarks.Landmarks` of the photos into rows:

- :func:`pose_rows`: MediaPipe's joints against the automatic keypoints (PCK), a row of the
  notebook's pose table beside the CPM's;
- :func:`accuracy_rows`: recall per activity, overall and balanced accuracy of the fusion
  with and without the cue and of the cue alone, with the paired bootstrap of each against
  the paper's fusion;
- :func:`phone_share_rows`: per source class the share of photos sent to a phone class;
- :func:`detection_rows`: the same accuracies on the photos where the landmark models found a
  body, a hand, both hands, or not;
- :func:`landmark_joints` and :func:`joints_rows`: the paper's own method (pose neighbours,
  hand windows, exemplar SVMs, gaze crop, MAP and fusion) on BlazePose's joints instead of the
  CPM's, on the same folds; :func:`hand_centred_joints` the wrists that put eq. 1's windows on
  the detected hands (Table III's hand-centred windows).

``TARGET_BALANCED`` and ``TARGET_CONFUSER_SHARE`` are the goals the reading
(:func:`pedphone_lib.interpret.landmark_cue`) checks the rows against.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..constants import ACTIVITIES, HAND_ARM, HAND_RATIO_R, JOINTS
from ..metrics import accuracy_summary, balanced_accuracy, bootstrap_balanced_difference, pck
from .landmark_cues import confuser_shares
from . import landmarks as landmark_models

# The goals: balanced accuracy of the fusion with the cue, and at most this share of each
# confuser class's photos sent to a phone class.
TARGET_BALANCED = 0.70
TARGET_CONFUSER_SHARE = 0.30
# The source classes that look like phone use without it: a hand at the face (drinking,
# smoking), something held in front (reading, taking photos).
CONFUSERS = ("drinking", "smoking", "reading", "taking_photos")
POSE_ROW = "MediaPipe landmarks"

# The predictions compared, by their key in cross_validate's ``pred`` (the cue alone is its
# classifier's argmax, as ``evaluate``'s ``landmark_cue``), and the row names of the tables.
PAPER = "fusion/pose_hands_gaze"
WITH_CUE = "fusion/pose_hands_gaze+landmarks"
METHODS = {PAPER: "the paper's cues (fusion)",
           WITH_CUE: "the paper's cues + landmark cue (fusion)",
           "fusion/pose_only+landmarks": "pose only + landmark cue (fusion)",
           "landmark_cue": "landmark cue alone (its classifier)"}
ACCURACY_COLUMNS = ["method", *ACTIVITIES, "overall", "balanced", "difference", "ci low", "ci high"]
SHARE_COLUMNS = ["class", "activity", "photos", "phone share without the cue", "phone share with the cue",
                 "phone share, cue alone"]
# The paper's method run twice on the same folds, on the CPM's joints and on BlazePose's: the
# methods compared (cross_validate's keys) and the table's columns.
JOINT_METHODS = {PAPER: "fusion, pose+hands+gaze", "fusion/pose_only": "fusion, pose only",
                 "fusion/hand_only": "fusion, hand only", "map/pose_hands_gaze": "MAP, pose+hands+gaze",
                 WITH_CUE: "fusion, pose+hands+gaze + landmark cue"}
CPM_JOINTS, LANDMARK_JOINTS = "CPM (fine-tuned, cross-fitted)", "BlazePose (CPM where missing)"
HAND_CENTRED = "BlazePose, hand windows at the hand landmarks"
FACE_GAZE = "BlazePose, gaze maps from the face points"
FACE_GAZE_HANDS = "BlazePose, face-point gaze and hand-centred windows"
JOINTS_COLUMNS = ["method", "joints", *ACTIVITIES, "overall", "balanced", "difference", "ci low", "ci high"]
DETECTION_COLUMNS = ["photos where", "photos", "share of photos", "balanced without the cue",
                     "balanced with the cue", "balanced, cue alone"]


class LandmarkReportError(ValueError):
    """Predictions or landmarks that do not fit together; the message names which."""


def predictions(cv: dict) -> dict[str, np.ndarray]:
    """The predictions of :data:`METHODS` from a :func:`~.crossval.cross_validate` result run
    with ``landmarks=True`` ({key: (N,)}); LandmarkReportError naming what is missing."""
    pred = dict(cv.get("pred", {}))
    scores = cv.get("extra_scores", {}).get("landmarks")
    missing = [k for k in METHODS if k != "landmark_cue" and k not in pred]
    if scores is None or missing:
        raise LandmarkReportError(f"the cross-validation holds no landmark-cue predictions ({missing or 'scores'} "
                                  "missing): run cross_validate with landmarks=True")
    pred["landmark_cue"] = np.asarray(scores, float).argmax(1)
    return {k: np.asarray(pred[k], int) for k in METHODS}


def pose_rows(lm, targets: np.ndarray, vis: np.ndarray, boxes: np.ndarray,
              thresholds: Sequence[float] = (0.1, 0.2)) -> list[list]:
    """Rows ``[POSE_ROW, threshold, PCK per joint...]`` of MediaPipe's joints (every point of a
    found body kept, :meth:`~.landmarks.Landmarks.joints`) against ``targets`` (N, 8, 2) px
    where ``vis`` (N, 8) > 0; a box without a body counts as wrong at every labelled joint."""
    joints = lm.joints()[0]
    if joints.shape != np.shape(targets):
        raise LandmarkReportError(f"pose_rows: landmark joints {joints.shape} and targets {np.shape(targets)} differ")
    return [[POSE_ROW, float(thr)] + [float(v) for v in pck(joints, targets, vis, boxes, thr)]
            for thr in thresholds]


def _check(y, preds: dict) -> np.ndarray:
    y = np.asarray(y, int)
    for k, p in preds.items():
        if np.shape(p) != y.shape:
            raise LandmarkReportError(f"predictions {k!r} have shape {np.shape(p)}, the labels {y.shape}")
    return y


def accuracy_rows(y: np.ndarray, preds: dict[str, np.ndarray], n_boot: int = 2000, seed: int = 0) -> list[list]:
    """One row per method of :data:`METHODS` (:data:`ACCURACY_COLUMNS`): recall of each
    activity, overall and balanced accuracy, and the balanced accuracy minus the paper's
    fusion with its paired class-stratified bootstrap interval (NaN on the paper's row)."""
    y = _check(y, preds)
    rows = []
    for key, name in METHODS.items():
        s = accuracy_summary(y, preds[key])
        pc = [np.nan if s["per_class_accuracy"][a] is None else s["per_class_accuracy"][a] for a in ACTIVITIES]
        if key == PAPER:
            diff = [np.nan] * 3
        else:
            b = bootstrap_balanced_difference(y, preds[key], preds[PAPER], n_boot=n_boot, seed=seed)
            diff = [b["diff"], b["ci"][0], b["ci"][1]]
        rows.append([name, *pc, s["overall_accuracy"], s["balanced_accuracy"], *diff])
    return rows


def phone_share_rows(class_names: Sequence[str], y: np.ndarray, preds: dict[str, np.ndarray]) -> list[list]:
    """Per source class (in first-seen order, :data:`SHARE_COLUMNS`): its activity, photo
    count and the share of its photos predicted texting or phone call by the paper's fusion,
    the fusion with the cue and the cue alone (:func:`~.landmark_cues.confuser_shares`)."""
    names = np.asarray(class_names).astype(str)
    y = _check(y, preds)
    if names.shape != y.shape:
        raise LandmarkReportError(f"phone_share_rows: {len(names)} class names for {len(y)} photos")
    order = list(dict.fromkeys(names.tolist()))
    shares = [confuser_shares(names, preds[k], order) for k in (PAPER, WITH_CUE, "landmark_cue")]
    return [[c, ACTIVITIES[int(y[names == c][0])], int((names == c).sum())] + [s[c] for s in shares] for c in order]


def detection_rows(lm, y: np.ndarray, preds: dict[str, np.ndarray]) -> list[list]:
    """Balanced accuracy of the paper's fusion, the fusion with the cue and the cue alone on
    the photos grouped by what the landmark models found (:data:`DETECTION_COLUMNS`): all, a
    body / none, at least one hand / none, both hands.  A group with no photo is left out."""
    y = _check(y, preds)
    if len(lm) != len(y):
        raise LandmarkReportError(f"detection_rows: {len(lm)} landmark rows for {len(y)} photos")
    body = np.asarray(lm.pose_found, bool)
    hands = np.asarray(lm.hand_found, bool).sum(1)
    groups = [("all photos", np.ones(len(y), bool)), ("a body was found", body), ("no body was found", ~body),
              ("a hand was found", hands > 0), ("no hand was found", hands == 0), ("both hands were found", hands == 2)]
    rows = []
    for name, m in groups:
        if not m.any():
            continue
        rows.append([name, int(m.sum()), float(m.mean())]
                    + [balanced_accuracy(y[m], preds[k][m]) for k in (PAPER, WITH_CUE, "landmark_cue")])
    return rows


def landmark_joints(lm, estimated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's 8 joints from BlazePose (:meth:`~.landmarks.Landmarks.joints`), each joint it
    did not find (no body, or a point below its visibility floor) taken from ``estimated``
    (N, 8, 2) px (the CPM's): (joints (N, 8, 2) px, from_landmarks (N, 8) bool)."""
    est = np.asarray(estimated, float)
    joints = lm.joints()[0]
    if joints.shape != est.shape:
        raise LandmarkReportError(f"landmark_joints: landmark joints {joints.shape} and estimates {est.shape} differ")
    found = np.isfinite(joints).all(-1)
    return np.where(found[..., None], joints, est), found


def hand_centred_joints(lm, joints: np.ndarray, r: float = HAND_RATIO_R) -> tuple[np.ndarray, np.ndarray]:
    """``joints`` (N, 8, 2) px with each wrist moved so that eq. 1's hand centre (elbow +
    (wrist - elbow) / r) falls on the palm centre of the hand the landmarker found in that
    slot (:meth:`~.landmarks.Landmarks.hand_centres`): the joints that place hand-centred
    windows, as Table III's "hand-centred" column places them at the true hands.  Where no
    hand (or no elbow) was found the joints stay.  Returns (joints, moved (N, 2) bool)."""
    out = np.array(joints, float)
    centres = lm.hand_centres()
    if centres.shape != (len(out), 2, 2) or out.shape[1:] != (len(JOINTS), 2):
        raise LandmarkReportError(f"hand_centred_joints: hand centres {centres.shape} and joints {out.shape} differ")
    moved = np.zeros((len(out), 2), bool)
    for h, (e, w) in enumerate(HAND_ARM):
        ok = np.isfinite(centres[:, h]).all(-1) & np.isfinite(out[:, e]).all(-1)
        out[ok, w] = out[ok, e] + r * (centres[ok, h] - out[ok, e])
        moved[:, h] = ok
    return out, moved


def joints_rows(y: np.ndarray, by_joints: dict[str, dict[str, np.ndarray]], n_boot: int = 2000,
                seed: int = 0) -> list[list]:
    """Rows of :data:`JOINTS_COLUMNS`: for each method of :data:`JOINT_METHODS` present in every
    ``by_joints`` entry ({joints name: cross_validate's ``pred``}, the first entry the
    reference), one row per joints: recall per activity, overall and balanced accuracy and,
    on the later entries' rows, the balanced accuracy minus the reference's with its paired
    class-stratified bootstrap interval."""
    names = list(by_joints)
    if not names:
        raise LandmarkReportError("joints_rows: no predictions given")
    y = np.asarray(y, int)
    rows = []
    for key, label in JOINT_METHODS.items():
        if not all(key in by_joints[n] for n in names):
            continue
        ref = np.asarray(by_joints[names[0]][key], int)
        for n in names:
            p = np.asarray(by_joints[n][key], int)
            if p.shape != y.shape:
                raise LandmarkReportError(f"joints_rows: {n!r} {key!r} has shape {p.shape}, the labels {y.shape}")
            s = accuracy_summary(y, p)
            pc = [np.nan if s["per_class_accuracy"][a] is None else s["per_class_accuracy"][a] for a in ACTIVITIES]
            if n == names[0]:
                diff = [np.nan] * 3
            else:
                b = bootstrap_balanced_difference(y, p, ref, n_boot=n_boot, seed=seed)
                diff = [b["diff"], b["ci"][0], b["ci"][1]]
            rows.append([label, n, *pc, s["overall_accuracy"], s["balanced_accuracy"], *diff])
    return rows


def resolve(wanted: bool | None) -> tuple[bool, str]:
    """(use the landmark cue, why not): ``wanted`` None = where the landmark models are
    installed; False = off; True = on where installed (else off, with the reason)."""
    if wanted is False:
        return False, "turned off (landmark_cue = False)"
    ok, why = landmark_models.available()
    return (True, "") if ok else (False, why)


__all__ = ["ACCURACY_COLUMNS", "CONFUSERS", "CPM_JOINTS", "DETECTION_COLUMNS", "FACE_GAZE", "FACE_GAZE_HANDS",
           "HAND_CENTRED", "JOINTS_COLUMNS", "JOINT_METHODS", "LANDMARK_JOINTS", "LandmarkReportError", "METHODS",
           "POSE_ROW", "SHARE_COLUMNS", "TARGET_BALANCED", "TARGET_CONFUSER_SHARE", "accuracy_rows",
           "detection_rows", "hand_centred_joints", "joints_rows", "landmark_joints", "phone_share_rows",
           "pose_rows", "predictions", "resolve"]
