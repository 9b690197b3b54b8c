"""A cue from real-people landmarks (beyond the paper): where the hands are and what shape they make.

From :class:`~pedphone_lib.realphoto.landmarks.Landmarks` (BlazePose's 33 points, up to two
hands of 21 points) :func:`landmark_features` makes one fixed-length vector per box: the
upper-body points relative to the nose in shoulder widths and their visibilities, each
wrist's distance to the ears, the mouth and the nose, and per hand its place (centre, distance
to the mouth and the nearer ear), its shape (size, openness, each finger's curl, the gap
between thumb and index tips, its direction) and the two hands' distance.  Missing is NaN.

:class:`LandmarkCueClassifier` learns from these vectors either the photos' source classes
(``labels="source"``: e.g. the 8 Stanford 40 classes, or all 40, so that drinking, smoking,
reading and taking photos each get their own label) or the 3 activities directly
(``labels="activity"``).  Source-class probabilities are summed into none / texting / phone
call and divided by each activity's share of the training weight (the prior the class
counts imply: 6 of the 8 classes are "none"), then renormalised, so that the decision is the
one a classifier trained with equal activity priors would make.

This module needs no mediapipe: it reads arrays.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import sklearn
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.impute import SimpleImputer
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from .. import profiles
from ..constants import ACTIVITIES, N_CLASSES
from .landmarks import (FINGER_BASES, FINGER_TIPS, HAND_WRIST, Landmarks, N_HAND, N_POSE, P, PALM_POINTS, POSE_POINTS,
                        detect)

# BlazePose's upper-body points (face, shoulders, elbows, wrists, the three hand points):
# the first 23 of its 33, the rest being hips, legs and feet.
UPPER_POINTS = tuple(range(23))
# The floor of the length unit, as a share of the box's geometric-mean side: a person seen
# side-on has shoulders a few px apart, which would blow the relative coordinates up.
MIN_SCALE_SHARE = 0.15
MIDDLE_BASE = 9

# Classifier settings: "hgb" a histogram gradient-boosting classifier (missing values taken
# as they are), "logreg" a balanced logistic regression on median-imputed, standardised
# features with missing-value indicators.
MODELS = ("hgb", "logreg")
LABELS = ("source", "activity")
# Bins per feature for the boosted trees.  The edges are cut here, from the training rows
# without their class weights: scikit-learn (1.6 and later) cuts weighted quantiles one at a
# time in Python, about two thirds of a fit's time on a few hundred photos; the weights still
# decide every split.
N_BINS = 255

# The profiles' settings (profiles.py) of the cue where the real-photo pipeline uses it: the classifier's
# parameters and the folds of its cross-fitted training scores (what the fusion trains on).
SETTINGS = profiles.by_profile("landmark_cues")


class LandmarkCueError(ValueError):
    """Bad input to the landmark cue; the message names what and where."""


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(a - b, axis=-1)


def feature_names() -> list[str]:
    """Names of :func:`landmark_features`' columns, in order."""
    names = []
    for i in UPPER_POINTS:
        names += [f"{POSE_POINTS[i]}_x", f"{POSE_POINTS[i]}_y"]
    names += [f"{POSE_POINTS[i]}_vis" for i in UPPER_POINTS]
    for side in ("right", "left"):
        names += [f"{side}_wrist_to_ear", f"{side}_wrist_to_mouth", f"{side}_wrist_to_nose"]
    for side in ("right", "left"):
        names += [f"{side}_hand_{k}" for k in ("found", "score", "x", "y", "size", "openness", "curl_thumb",
                                                  "curl_index", "curl_middle", "curl_ring", "curl_pinky",
                                                  "thumb_index_gap", "to_mouth", "to_ear", "to_pose_wrist",
                                                  "dir_x", "dir_y")]
    names += ["hands_distance", "wrists_distance", "pose_found", "n_hands", "scale_to_box", "box_aspect"]
    return names


def landmark_features(lm: Landmarks, boxes: np.ndarray) -> np.ndarray:
    """One feature vector per box, (N, F) float, NaN where missing (``F = len(feature_names())``).

    Lengths are in units of the shoulder width (floored at :data:`MIN_SCALE_SHARE` of the
    box's geometric-mean side), positions relative to the nose; a hand's shape is measured
    in its own size (wrist to the middle finger's base), so it is known without a pose.

    Args:
        lm: the landmarks of N boxes.
        boxes: (N, 4) the person boxes ``[x, y, w, h]`` px.
    """
    boxes = np.asarray(boxes, float)
    n = len(lm)
    if boxes.shape != (n, 4):
        raise LandmarkCueError(f"landmark_features: boxes must be ({n}, 4) for {n} landmark rows, got {boxes.shape}")
    pose = np.asarray(lm.pose, float)
    hands = np.asarray(lm.hands, float)
    if pose.shape != (n, N_POSE, 2) or hands.shape != (n, 2, N_HAND, 2):
        raise LandmarkCueError(f"landmark_features: pose {pose.shape} / hands {hands.shape}, expected "
                               f"({n}, {N_POSE}, 2) / ({n}, 2, {N_HAND}, 2)")
    nose = pose[:, P["nose"]]
    rs, ls = pose[:, P["right_shoulder"]], pose[:, P["left_shoulder"]]
    floor = MIN_SCALE_SHARE * np.sqrt(boxes[:, 2] * boxes[:, 3])
    scale = np.fmax(_dist(rs, ls), floor)         # fmax: the floor where a shoulder is missing
    scale = np.where(np.isfinite(nose).all(-1), scale, np.nan)
    s = scale[:, None]
    cols = []
    rel = (pose[:, list(UPPER_POINTS)] - nose[:, None]) / s[..., None]
    cols.append(rel.reshape(n, -1))
    cols.append(np.asarray(lm.pose_vis, float)[:, list(UPPER_POINTS)])
    ears = pose[:, [P["right_ear"], P["left_ear"]]]
    mouth = 0.5 * (pose[:, P["mouth_left"]] + pose[:, P["mouth_right"]])
    pose_wrists = pose[:, [P["right_wrist"], P["left_wrist"]]]
    for k in range(2):
        w = pose_wrists[:, k]
        cols.append(np.stack([np.fmin(_dist(w, ears[:, 0]), _dist(w, ears[:, 1])) / scale,
                              _dist(w, mouth) / scale, _dist(w, nose) / scale], 1))
    centres = np.full((n, 2, 2), np.nan)
    for k in range(2):
        h = hands[:, k]
        found = np.asarray(lm.hand_found, bool)[:, k]
        wrist, mid = h[:, HAND_WRIST], h[:, MIDDLE_BASE]
        size = _dist(wrist, mid)
        size = np.where(size > 0, size, np.nan)
        centre = h[:, list(PALM_POINTS)].mean(1)
        centres[:, k] = centre
        openness = _dist(h[:, list(FINGER_TIPS)], wrist[:, None]).mean(1) / size
        curls = []
        for base, tip in zip(FINGER_BASES, FINGER_TIPS):
            chain = h[:, base:tip + 1]
            length = _dist(chain[:, 1:], chain[:, :-1]).sum(1)
            curls.append(_dist(h[:, tip], h[:, base]) / np.where(length > 0, length, np.nan))   # 1 straight, < 1 bent
        gap = _dist(h[:, FINGER_TIPS[0]], h[:, FINGER_TIPS[1]]) / size      # thumb tip to index tip
        direction = (mid - wrist) / size[:, None]
        cols.append(np.column_stack([found.astype(float), np.asarray(lm.hand_score, float)[:, k],
                                     (centre - nose) / s, size / scale, openness, np.stack(curls, 1), gap,
                                     _dist(centre, mouth) / scale,
                                     np.fmin(_dist(centre, ears[:, 0]), _dist(centre, ears[:, 1])) / scale,
                                     _dist(wrist, pose_wrists[:, k]) / scale, direction]))
    # without a pose the hands' distance is measured in their mean size instead
    sizes = _dist(hands[:, :, HAND_WRIST], hands[:, :, MIDDLE_BASE])                 # (N, 2)
    hands_scale = np.where(np.isfinite(scale), scale, 0.5 * (sizes[:, 0] + sizes[:, 1]))
    cols.append(np.column_stack([_dist(centres[:, 0], centres[:, 1]) / hands_scale,
                                 _dist(pose_wrists[:, 0], pose_wrists[:, 1]) / scale,
                                 np.asarray(lm.pose_found, float), np.asarray(lm.hand_found, float).sum(1),
                                 scale / boxes[:, 3], boxes[:, 3] / boxes[:, 2]]))
    X = np.hstack(cols)
    X[~np.isfinite(X)] = np.nan
    return X


def activity_prior(activity: np.ndarray, weight: np.ndarray | None = None) -> np.ndarray:
    """(3,) each activity's share of the training weight (of the rows, when ``weight`` is None)."""
    a = np.asarray(activity, int)
    w = np.ones(len(a)) if weight is None else np.asarray(weight, float)
    tot = np.bincount(a, weights=w, minlength=N_CLASSES)[:N_CLASSES]
    return tot / tot.sum()


def to_activities(proba: np.ndarray, class_activity: Sequence[int], prior: Sequence[float]) -> np.ndarray:
    """Sum class probabilities into the 3 activities, divided by the prior each activity had
    in training, renormalised.

    Args:
        proba: (N, C) probabilities over C classes.
        class_activity: (C,) the activity of each class.
        prior: (3,) each activity's training share (:func:`activity_prior`); an activity with
            no training class keeps probability 0.
    Returns:
        (N, 3) rows summing to 1.
    """
    proba = np.asarray(proba, float)
    ca = np.asarray(class_activity, int)
    prior = np.asarray(prior, float)
    if proba.ndim != 2 or proba.shape[1] != len(ca):
        raise LandmarkCueError(f"to_activities: proba is {proba.shape}, expected (N, {len(ca)}) for the classes")
    if prior.shape != (N_CLASSES,) or np.any(prior < 0):
        raise LandmarkCueError(f"to_activities: prior must be {N_CLASSES} non-negative shares, got {prior.tolist()}")
    out = np.zeros((len(proba), N_CLASSES))
    for c, a in enumerate(ca):
        out[:, a] += proba[:, c]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(prior > 0, out / prior, 0.0)
        out = out / out.sum(1, keepdims=True)
    return np.nan_to_num(out, nan=1.0 / N_CLASSES)


def quantile_edges(X: np.ndarray, n_bins: int = N_BINS) -> list[np.ndarray]:
    """Per column of ``X`` (N, F), the increasing edges that cut its finite values into at
    most ``n_bins`` bins: the midpoints between distinct values where there are few enough,
    else the unweighted quantiles at equal steps (as gradient boosting bins a column without
    sample weights).  NaN is ignored."""
    X = np.asarray(X, float)
    steps = np.linspace(0, 100, n_bins + 1)[1:-1]
    edges = []
    for col in X.T:
        v = np.unique(col[np.isfinite(col)])
        if len(v) <= n_bins:
            edges.append((v[:-1] + v[1:]) / 2)
        else:
            edges.append(np.unique(np.percentile(col[np.isfinite(col)], steps,
                                                 method="averaged_inverted_cdf")))
    return edges


def apply_edges(X: np.ndarray, edges: Sequence[np.ndarray]) -> np.ndarray:
    """``X`` (N, F) with each finite value replaced by its bin's index under ``edges`` (value
    x goes to bin i when edges[i-1] < x <= edges[i]); NaN stays NaN.  The boosted trees then
    see at most :data:`N_BINS` distinct values per column and keep these bins as they are."""
    X = np.asarray(X, float)
    out = np.full_like(X, np.nan)
    for j, e in enumerate(edges):
        ok = np.isfinite(X[:, j])
        out[ok, j] = np.searchsorted(e, X[ok, j], side="left")
    return out


class LandmarkCueClassifier(ClassifierMixin, BaseEstimator):
    """Landmark features -> none / texting / phone call, trained on source classes or activities.

    Args:
        model: one of :data:`MODELS`.
        labels: "source" (learn each source class, sum into activities with the prior
            correction of :func:`to_activities`) or "activity" (learn the 3 activities).
        seed: the gradient boosting's random state.
        max_iter, learning_rate, max_leaf_nodes, l2: gradient-boosting settings.
        C: the logistic regression's inverse regularisation.
    Every source class's rows are weighted equally in total (balanced), so the prior of an
    activity is its share of the classes seen (with ``labels="activity"``: a third each, no
    correction).
    """

    def __init__(self, model: str = "hgb", labels: str = "source", seed: int = 0, max_iter: int = 200,
                 learning_rate: float = 0.05, max_leaf_nodes: int = 15, l2: float = 1.0, C: float = 0.1):
        self.model = model
        self.labels = labels
        self.seed = seed
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.l2 = l2
        self.C = C

    def _make(self):
        if self.model == "hgb":
            return HistGradientBoostingClassifier(max_iter=self.max_iter, learning_rate=self.learning_rate,
                                                  max_leaf_nodes=self.max_leaf_nodes, l2_regularization=self.l2,
                                                  early_stopping=False, random_state=self.seed)

        return make_pipeline(SimpleImputer(strategy="median", add_indicator=True, keep_empty_features=True),
                             StandardScaler(), LogisticRegression(C=self.C, max_iter=5000))

    def fit(self, X: np.ndarray, source: Sequence[str], activity: Sequence[int]) -> "LandmarkCueClassifier":
        """Fit on features ``X`` (N, F), the rows' source class names (N,) and activities (N,)."""
        if self.model not in MODELS:
            raise LandmarkCueError(f"LandmarkCueClassifier: model {self.model!r} is not one of {MODELS}")
        if self.labels not in LABELS:
            raise LandmarkCueError(f"LandmarkCueClassifier: labels {self.labels!r} is not one of {LABELS}")
        X = X0 = np.asarray(X, float)
        source = np.asarray(source).astype(str)
        activity = np.asarray(activity, int)
        if X.ndim != 2 or len(source) != len(X) or len(activity) != len(X):
            raise LandmarkCueError(f"LandmarkCueClassifier.fit: X {X.shape}, source ({len(source)},) and "
                                   f"activity ({len(activity)},) must have one row each")
        if len(X) and (activity.min() < 0 or activity.max() >= N_CLASSES):
            raise LandmarkCueError(f"LandmarkCueClassifier.fit: activities must be in 0..{N_CLASSES - 1}")
        classes = np.unique(source)
        class_activity = []
        for c in classes:
            acts = np.unique(activity[source == c])
            if len(acts) != 1:
                raise LandmarkCueError(f"LandmarkCueClassifier.fit: source class {str(c)!r} has rows of several "
                                       f"activities {[ACTIVITIES[a] for a in acts]}")
            class_activity.append(int(acts[0]))
        if self.labels == "source":
            y = np.searchsorted(classes, source)
            self.classes_ = classes
            self.class_activity_ = np.asarray(class_activity, np.int64)
        else:
            y = activity
            self.classes_ = np.array([ACTIVITIES[a] for a in np.unique(activity)])
            self.class_activity_ = np.unique(activity).astype(np.int64)
            y = np.searchsorted(self.class_activity_, activity)
        if len(np.unique(y)) < 2:
            raise LandmarkCueError("LandmarkCueClassifier.fit: needs rows of at least 2 labels")
        counts = np.bincount(y, minlength=len(self.classes_)).astype(float)
        weight = (len(y) / (len(self.classes_) * counts))[y]        # balanced over the learned labels
        self.prior_ = activity_prior(self.class_activity_[y], weight)
        # a column with no value in training (e.g. the two hands' distance when no row shows both)
        # is held constant: scikit-learn's gradient boosting cannot bin an all-missing column
        self.empty_columns_ = ~np.isfinite(X).any(0)
        X = self._filled(X)
        self.bin_edges_ = quantile_edges(X) if self.model == "hgb" else None
        X = self._binned(X)
        self.model_ = self._make()
        if self.model == "hgb":
            self.model_.fit(X, y, sample_weight=weight)
        else:
            self.model_.fit(X, y, logisticregression__sample_weight=weight)
        self.n_features_in_ = X.shape[1]
        self.train_X_, self.train_source_, self.train_activity_ = np.asarray(X0, float), source, activity
        return self

    STATE_FORMAT = "pedphone-landmark-cue-classifier"

    def state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """(plain-valued meta, arrays) from which :meth:`from_state` rebuilds this classifier
        without pickles: its parameters and its training rows (features, source classes,
        activities), refitted on load -- the fit is deterministic for a seed, so the rebuilt
        classifier predicts the same with the same scikit-learn version."""
        if not hasattr(self, "train_X_"):
            raise LandmarkCueError("LandmarkCueClassifier is not fitted: call fit() first")

        meta = {"format": self.STATE_FORMAT, "params": self.get_params(deep=False), "sklearn": sklearn.__version__}
        return meta, {"X": self.train_X_, "source": self.train_source_, "activity": self.train_activity_}

    @classmethod
    def from_state(cls, meta: dict, arrays: dict, where: str = "landmark cue classifier") -> "LandmarkCueClassifier":
        """The classifier of :meth:`state`; ``where`` names the file in errors."""
        if meta.get("format") != cls.STATE_FORMAT:
            raise LandmarkCueError(f"{where}: format {meta.get('format')!r}, expected {cls.STATE_FORMAT!r}")
        if set(arrays) != {"X", "source", "activity"}:
            raise LandmarkCueError(f"{where}: arrays {sorted(arrays)}, expected ['X', 'activity', 'source']")
        params = meta.get("params", {})
        if not isinstance(params, dict):
            raise LandmarkCueError(f"{where}: classifier parameters must be an object")
        unknown = sorted(set(params) - set(cls().get_params()))
        if unknown:
            raise LandmarkCueError(f"{where}: unknown classifier parameters {unknown}")
        for k, v in params.items():
            # numbers are numbers (not text or lists); model and labels are checked by fit
            if k not in ("model", "labels") and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise LandmarkCueError(f"{where}: classifier parameter {k!r} is {v!r}, expected a number")
        X, source, activity = (np.asarray(arrays[k]) for k in ("X", "source", "activity"))
        if X.ndim != 2 or X.dtype.kind != "f":
            raise LandmarkCueError(f"{where}: training features {X.dtype} {X.shape}, expected float (N, F)")
        if source.shape != (len(X),) or source.dtype.kind != "U" or activity.shape != (len(X),) \
                or activity.dtype.kind not in "iu":
            raise LandmarkCueError(f"{where}: source classes {source.dtype} {source.shape} and activities "
                                   f"{activity.dtype} {activity.shape} must be text and integers, one per row")
        return cls(**params).fit(X, source, activity)

    def class_proba(self, X: np.ndarray) -> np.ndarray:
        """(N, C) probabilities over the learned labels ``classes_``."""
        X = np.asarray(X, float)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise LandmarkCueError(f"LandmarkCueClassifier: X has shape {X.shape}, expected (N, {self.n_features_in_})")
        return self.model_.predict_proba(self._binned(self._filled(X)))

    def _binned(self, X: np.ndarray) -> np.ndarray:
        return X if self.bin_edges_ is None else apply_edges(X, self.bin_edges_)

    def _filled(self, X: np.ndarray) -> np.ndarray:
        if not self.empty_columns_.any():
            return X
        X = X.copy()
        X[:, self.empty_columns_] = 0.0
        return X

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        """(N, 3) activity probabilities, prior-corrected (:func:`to_activities`)."""
        return to_activities(self.class_proba(X), self.class_activity_, self.prior_)

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.predict_proba(X).argmax(1)


def cross_validated(X: np.ndarray, source: Sequence[str], activity: Sequence[int], folds: np.ndarray,
                    train_only: np.ndarray | None = None, **params) -> dict:
    """Held-out predictions of :class:`LandmarkCueClassifier` (``params``) over ``folds``.

    Rows with ``folds == f`` are scored by a classifier fitted on the others; ``train_only``
    (N,) bool rows (fold -1: e.g. photos of other classes) join every training set and are
    never scored.  Returns ``pred`` (N,) (-1 where not scored) and ``proba`` (N, 3).
    """
    X = np.asarray(X, float)
    source = np.asarray(source).astype(str)
    activity = np.asarray(activity, int)
    folds = np.asarray(folds, int)
    extra = np.zeros(len(X), bool) if train_only is None else np.asarray(train_only, bool)
    pred = np.full(len(X), -1, np.int64)
    proba = np.full((len(X), N_CLASSES), np.nan)
    for f in np.unique(folds[~extra]):
        te = (folds == f) & ~extra
        tr = ~te
        clf = LandmarkCueClassifier(**params).fit(X[tr], source[tr], activity[tr])
        proba[te] = clf.predict_proba(X[te])
        pred[te] = proba[te].argmax(1)
    return {"pred": pred, "proba": proba}


def confuser_shares(source: Sequence[str], pred: np.ndarray, classes: Sequence[str] | None = None) -> dict[str, float]:
    """Per source class, the share of its scored rows (``pred`` >= 0) predicted as a phone
    class (texting or phone call)."""
    source = np.asarray(source).astype(str)
    pred = np.asarray(pred, int)
    names = sorted(set(source.tolist())) if classes is None else list(classes)
    out = {}
    for c in names:
        rows = (source == c) & (pred >= 0)
        out[c] = float(np.mean(pred[rows] > 0)) if rows.any() else float("nan")
    return out


def nested_scores(X: np.ndarray, source: Sequence[str], activity: Sequence[int], folds: np.ndarray,
                  extra: tuple | None = None, **params) -> dict:
    """Cross-fitted activity probabilities of :class:`LandmarkCueClassifier` for a k-fold
    evaluation, in the form :func:`~pedphone_lib.realphoto.cross_validate` reads as ``extra``
    fusion columns (as :func:`~pedphone_lib.realphoto.hand_object.nested_scores`).

    Args:
        X, source, activity: (N, F), (N,), (N,) of the evaluated photos.
        folds: (N,) fold of each photo (the evaluation's split).
        extra: (X, source, activity) of photos never evaluated (other classes), added to every
            training set.
        params: :class:`LandmarkCueClassifier`'s.
    Returns dict: ``test`` (N, 3), each photo scored by the classifier fitted without its
    fold; ``train`` {fold f: (N, 3)}, for the photos outside fold f, scores from classifiers
    fitted without fold f and without the photo's own fold (rows of fold f: NaN), so that a
    fusion trained on fold f's training rows sees held-out scores only.
    """
    X = np.asarray(X, float)
    source = np.asarray(source).astype(str)
    activity = np.asarray(activity, int)
    folds = np.asarray(folds, int)
    if not (len(source) == len(activity) == len(folds) == len(X)):
        raise LandmarkCueError(f"nested_scores: X ({len(X)}), source ({len(source)}), activity ({len(activity)}) "
                               f"and folds ({len(folds)}) must have one row each")
    ex = (np.zeros((0, X.shape[1])), np.zeros(0, str), np.zeros(0, int)) if extra is None else \
        (np.asarray(extra[0], float), np.asarray(extra[1]).astype(str), np.asarray(extra[2], int))

    def fit_on(rows):
        return LandmarkCueClassifier(**params).fit(np.vstack([X[rows], ex[0]]), np.r_[source[rows], ex[1]],
                                                   np.r_[activity[rows], ex[2]])

    ids = np.unique(folds)
    test = np.zeros((len(X), N_CLASSES))
    train = {int(f): np.full_like(test, np.nan) for f in ids}
    for f in ids:
        te = np.flatnonzero(folds == f)
        test[te] = fit_on(np.flatnonzero(folds != f)).predict_proba(X[te])
    # the classifier without folds f and g scores fold g for outer fold f and fold f for outer fold g
    for a, f in enumerate(ids):
        for g in ids[a + 1:]:
            clf = fit_on(np.flatnonzero((folds != f) & (folds != g)))
            sf, sg = np.flatnonzero(folds == f), np.flatnonzero(folds == g)
            train[int(f)][sg] = clf.predict_proba(X[sg])
            train[int(g)][sf] = clf.predict_proba(X[sf])
    return {"test": test, "train": train}


def source_labels(ds) -> np.ndarray:
    """(N,) the rows' source classes: a Stanford 40 set's class names, else the activity names."""
    if getattr(ds, "class_names", None) is not None:
        return np.asarray(ds.class_names).astype(str)
    return np.array([ACTIVITIES[a] for a in np.asarray(ds.activity, int)], dtype=str)


def photo_features(images: Sequence, boxes: np.ndarray, cache=None, log=print) -> tuple[np.ndarray, Landmarks]:
    """(X (N, F), the :class:`Landmarks`) of N person boxes: :func:`~.landmarks.detect` (cached
    in ``cache``, an .npz path) then :func:`landmark_features`."""
    lm = detect(images, boxes, cache=cache, log=log)
    return landmark_features(lm, boxes), lm


def fold_count(source: Sequence[str], wanted: int) -> int:
    """``wanted`` folds, fewer where a source class has fewer rows (at least 2)."""
    _, counts = np.unique(np.asarray(source).astype(str), return_counts=True)
    n = min(int(wanted), int(counts.min()) if len(counts) else 0)
    if n < 2:
        raise LandmarkCueError(f"the landmark cue needs at least 2 rows of every source class, got {counts.min()}")
    return n
