"""Beyond the paper: what the hand holds, learnt from the hand patches of every photo.

The paper's hand cue (eq. 8) asks whether a query's hand window looks like the hand of
a training pedestrian with a phone, one exemplar at a time.  On real photos the confusers
are chosen so that geometry cannot decide (a cup or cigarette at the mouth where a phone
would be at the ear; a book held in front like a phone): what separates them is the object.
This module adds, *beside* the paper's cues and never in their place, one pooled linear
classifier of the object in a hand window:

- features: HOG of the window (the exemplars' descriptor) and a hue-saturation colour
  histogram (a phone's dark glass, a cup's or cigarette's white, skin);
- labels: the object the photo's class implies for the hand that holds it
  (:data:`CLASS_HAND_OBJECT`, hands from :func:`~pedphone_lib.data.stanford40.derive_objects`),
  "other" for every other hand, including both hands of the classes not evaluated (people
  brushing teeth, applauding, fixing a bike: the variety of what else a hand does);
- scores: for each label the largest probability over a photo's two hands.

The classifier is cross-fitted like the pose: a photo's score comes from a classifier that
never saw that photo's patches, and the training rows of a fold get scores from classifiers
that saw neither their own fold nor the held-out one (:func:`nested_scores`), so the fusion
SVM that reads them is trained on scores as noisy as the held-out ones.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from threadpoolctl import threadpool_limits

from .. import profiles
from ..data.schema import content_key
from ..data.stanford40 import derive_objects
from ..hands.hog import hog_features
from ..hands.window import crop_patches, hand_centres, hand_windows
from ..keys import array_key, code_key, json_key
from .fusion_variants import read_fold_scores, save_fold_scores

# Per-hand object labels; index 0 is every hand without one of the listed objects.
HAND_OBJECT_LABELS = ("other", "phone", "cup", "cigarette", "book", "camera", "umbrella", "leash")
CLASS_HAND_OBJECT = {
    "texting_message": "phone", "phoning": "phone", "drinking": "cup", "smoking": "cigarette",
    "reading": "book", "taking_photos": "camera", "holding_an_umbrella": "umbrella",
    "walking_the_dog": "leash",
}
# Window side as a fraction of the box height: larger than the paper's alpha = 0.10, since an
# object reaches beyond the hand (a phone at the ear, a book held in both hands); 0.2 and 0.3
# separate the objects about equally (barely), a window over the head no better.  Only
# :data:`FUSION_LABELS` go to the fusion: the phone column moves it within noise, while all
# the label columns together lower it (noisy columns cost the linear SVMs more than they
# tell).  The measurements behind both: notebook 10, "Why these settings".
# One setting for every profile (the classifier is cheap), described in profiles.py.
SETTINGS = profiles.by_profile("hand_object")
HUE_BINS, SAT_BINS = 12, 4
# The labels whose photo scores the fusion reads (the others are for the diagnosis).
FUSION_LABELS = ("phone",)


def hand_labels(joints: np.ndarray, class_names: Sequence[str]) -> np.ndarray:
    """Object label (N, 2) int, [right, left] hand, indices into :data:`HAND_OBJECT_LABELS`:
    the class's object in the hand(s) that :func:`~pedphone_lib.data.stanford40.derive_objects`
    says hold it (from ``joints`` (N, 8, 2) px), 0 ("other") elsewhere."""
    names = np.asarray(class_names).astype(str)
    holder = derive_objects(np.asarray(joints, float), names)[1]
    obj = np.array([HAND_OBJECT_LABELS.index(CLASS_HAND_OBJECT[c]) if c in CLASS_HAND_OBJECT else 0
                    for c in names], np.int64)
    return np.where(holder, obj[:, None], 0)


def colour_histogram(patches: np.ndarray, hue_bins: int = HUE_BINS, sat_bins: int = SAT_BINS) -> np.ndarray:
    """Hue x saturation histogram (M, hue_bins * sat_bins + 1) of RGB patches (M, s, s, 3)
    uint8, plus one bin for the dark pixels (value < 0.2, whose hue means nothing); square
    roots of the shares, so that two patches compare by the Hellinger distance."""
    p = np.asarray(patches, np.uint8)
    out = np.zeros((len(p), hue_bins * sat_bins + 1), np.float32)
    for k, patch in enumerate(p):
        hsv = cv2.cvtColor(np.ascontiguousarray(patch), cv2.COLOR_RGB2HSV).reshape(-1, 3).astype(float)
        dark = hsv[:, 2] < 0.2 * 255
        h = np.minimum((hsv[~dark, 0] / 180.0 * hue_bins).astype(int), hue_bins - 1)
        s = np.minimum((hsv[~dark, 1] / 256.0 * sat_bins).astype(int), sat_bins - 1)
        out[k, :-1] = np.bincount(h * sat_bins + s, minlength=hue_bins * sat_bins)
        out[k, -1] = dark.sum()
    return np.sqrt(out / np.maximum(out.sum(1, keepdims=True), 1.0))


def patch_features(images: Sequence[np.ndarray], joints: np.ndarray, boxes: np.ndarray, alpha: float = 0.20,
                   patch_size: int = 36) -> tuple[np.ndarray, np.ndarray]:
    """HOG and colour features of both hand windows of every photo.

    The window is the paper's (eq. 1 centre beyond the wrist) with side ``alpha`` times the
    box height, cut from the image and resampled to ``patch_size`` px.

    Returns features (N, 2, D) float32 ([right, left]; D = HOG dim + colour bins) and
    valid (N, 2) bool (False where the elbow or wrist is missing: zero features).
    """
    joints, boxes = np.asarray(joints, float), np.asarray(boxes, float)
    if len(images) != len(joints) or len(boxes) != len(joints):
        raise ValueError(f"patch_features: {len(images)} images, {len(joints)} joints and {len(boxes)} boxes differ")
    size = np.array([[im.shape[1], im.shape[0]] for im in images], float)
    win = hand_windows(hand_centres(joints), boxes, alpha, image_size=size)
    valid = np.isfinite(win).all(-1)
    patches = np.concatenate([crop_patches(im, w, patch_size) for im, w in zip(images, win)]) if len(images) \
        else np.zeros((0, patch_size, patch_size, 3), np.uint8)
    feats = np.concatenate([hog_features(patches), colour_histogram(patches)], axis=1)
    feats = feats.reshape(len(joints), 2, -1)
    feats[~valid] = 0.0
    return feats, valid


def set_patch_features(ds, joints: np.ndarray, alpha: float = 0.20, patch_size: int = 36,
                       chunk: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """:func:`patch_features` of every photo of a set, reading ``chunk`` images at a time
    (a set of thousands of photos never sits in memory at once)."""
    parts = []
    for a in range(0, len(ds), chunk):
        rows = np.arange(a, min(a + chunk, len(ds)))
        parts.append(patch_features([ds.image(int(i)) for i in rows], joints[rows], np.asarray(ds.boxes)[rows],
                                    alpha, patch_size))
    if not parts:
        return patch_features([], np.zeros((0, 8, 2)), np.zeros((0, 4)), alpha, patch_size)
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


class HandObjectClassifier(BaseEstimator, ClassifierMixin):
    """Pooled linear classifier of the object in a hand window: standardised features,
    multinomial logistic regression with class-balanced weights (the phone hands are a few
    hundred among thousands of "other" hands).

    Args:
        C: inverse L2 strength of the logistic regression.
        max_iter: its solver's iteration cap.
        seed: the solver's random state (lbfgs is deterministic; kept for sklearn's API).
    """

    def __init__(self, C: float = 0.05, max_iter: int = 300, seed: int = 0):
        self.C, self.max_iter, self.seed = C, max_iter, seed

    def fit(self, X, y) -> "HandObjectClassifier":
        """X (M, D) features of M hand windows, y (M,) labels in range(len(HAND_OBJECT_LABELS))."""
        X, y = np.asarray(X, np.float64), np.asarray(y, np.int64)
        if X.ndim != 2 or len(X) != len(y):
            raise ValueError(f"HandObjectClassifier.fit: X (M, D) and y (M,) expected, got {X.shape} and {y.shape}")
        if len(np.unique(y)) < 2:
            raise ValueError(f"HandObjectClassifier.fit: needs at least two labels, got {np.unique(y).tolist()}")

        # one BLAS thread: lbfgs's small matrix products only spin against each other on a
        # busy machine (measured: a fit 5 times slower with the default threads on 2 cores)
        with threadpool_limits(limits=1, user_api="blas"), warnings.catch_warnings():
            # the iteration cap is a setting of the profile (it bounds the time); a fit that
            # reaches it is flagged in ``capped_`` and counted by nested_scores, not warned of
            # once per fit
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.model_ = make_pipeline(StandardScaler(), LogisticRegression(
                C=self.C, max_iter=self.max_iter, class_weight="balanced", random_state=self.seed)).fit(X, y)
        self.classes_ = self.model_.classes_
        self.capped_ = bool(np.max(self.model_[-1].n_iter_) >= self.max_iter)
        return self

    def predict_proba(self, X) -> np.ndarray:
        """(M, len(HAND_OBJECT_LABELS)) probabilities; a label absent from training gets 0."""
        out = np.zeros((len(X), len(HAND_OBJECT_LABELS)))

        with threadpool_limits(limits=1, user_api="blas"):
            out[:, self.classes_] = self.model_.predict_proba(np.asarray(X, np.float64))
        return out

    def predict(self, X) -> np.ndarray:
        return self.predict_proba(X).argmax(1)

    def photo_scores(self, feats: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """(N, L) per photo: for each label, the largest probability over its valid hands
        (0 for a photo with no valid hand)."""
        feats, valid = np.asarray(feats), np.asarray(valid, bool)
        p = np.zeros(valid.shape + (len(HAND_OBJECT_LABELS),))
        if valid.any():
            p[valid] = self.predict_proba(feats[valid])
        return p.max(1)


def _fit_on(feats, valid, labels, rows, extra, params) -> HandObjectClassifier:
    X = [feats[rows][valid[rows]]]
    y = [labels[rows][valid[rows]]]
    if extra is not None:
        fx, vx, lx = extra
        X.append(fx[vx])
        y.append(lx[vx])
    return HandObjectClassifier(**params).fit(np.concatenate(X), np.concatenate(y))


def nested_scores(feats: np.ndarray, valid: np.ndarray, labels: np.ndarray, folds: np.ndarray,
                  extra: tuple | None = None, C: float = 0.05, max_iter: int = 300, seed: int = 0) -> dict:
    """Cross-fitted photo scores for a k-fold evaluation.

    Args:
        feats, valid, labels: (N, 2, D), (N, 2), (N, 2) of the evaluated photos.
        folds: (N,) fold of each photo (the evaluation's split).
        extra: (feats, valid, labels) of hands that are never evaluated (other classes),
            added to every training set.
    Returns dict: ``test`` (N, L), each photo scored by the classifier trained without its
    fold; ``train`` {fold f: (N, L)}, for the photos outside fold f, scores from classifiers
    trained without fold f and without the photo's own fold (rows of fold f: NaN); ``fits``
    and ``capped``: how many classifiers were fitted, and how many of them stopped at
    ``max_iter``.
    """
    feats, valid, labels, folds = np.asarray(feats), np.asarray(valid, bool), np.asarray(labels), np.asarray(folds)
    params = {"C": C, "max_iter": max_iter, "seed": seed}
    ids = np.unique(folds)
    test = np.zeros((len(feats), len(HAND_OBJECT_LABELS)))
    train = {int(f): np.full_like(test, np.nan) for f in ids}
    fits = capped = 0
    for f in ids:
        te = np.flatnonzero(folds == f)
        clf = _fit_on(feats, valid, labels, np.flatnonzero(folds != f), extra, params)
        fits, capped = fits + 1, capped + clf.capped_
        test[te] = clf.photo_scores(feats[te], valid[te])
    # the classifier without folds f and g scores fold g for outer fold f and fold f for
    # outer fold g: one fit per pair
    for a, f in enumerate(ids):
        for g in ids[a + 1:]:
            clf = _fit_on(feats, valid, labels, np.flatnonzero((folds != f) & (folds != g)), extra, params)
            fits, capped = fits + 1, capped + clf.capped_
            sf, sg = np.flatnonzero(folds == f), np.flatnonzero(folds == g)
            train[int(f)][sg] = clf.photo_scores(feats[sg], valid[sg])
            train[int(g)][sf] = clf.photo_scores(feats[sf], valid[sf])
    return {"test": test, "train": train, "fits": fits, "capped": int(capped)}


def fusion_columns(scores: dict, labels: Sequence[str] = FUSION_LABELS) -> dict:
    """The :func:`nested_scores` dict cut to the columns of ``labels`` (what the fusion reads)."""
    cols = [HAND_OBJECT_LABELS.index(k) for k in labels]
    return {"test": np.asarray(scores["test"])[:, cols],
            "train": {f: np.asarray(v)[:, cols] for f, v in scores["train"].items()}}


def object_auc(scores: np.ndarray, class_names: Sequence[str], pairs=(("texting_message", "reading"),
               ("texting_message", "taking_photos"), ("phoning", "drinking"), ("phoning", "smoking"))) -> list:
    """How well the photo scores separate each (phone class, confuser) pair: rows [phone
    class, confuser, ROC AUC of the "phone" score, ROC AUC of "phone" minus the confuser's
    own object (cup, cigarette, book, camera ...), photos]."""
    names = np.asarray(class_names).astype(str)
    scores = np.asarray(scores)
    phone = scores[:, HAND_OBJECT_LABELS.index("phone")]
    out = []
    for a, b in pairs:
        m = (names == a) | (names == b)
        if (names == a).any() and (names == b).any():
            other = scores[:, HAND_OBJECT_LABELS.index(CLASS_HAND_OBJECT.get(b, "other"))]
            out.append([a, b, float(roc_auc_score(names[m] == a, phone[m])),
                        float(roc_auc_score(names[m] == a, (phone - other)[m])), int(m.sum())])
    return out


def photo_scores_cv(ds, joints: np.ndarray, folds: np.ndarray, others=None, others_joints: np.ndarray | None = None,
                    profile: str = "full", seed: int = 0, cache=None, log=print) -> dict:
    """The whole step for a cross-validation: hand-window features of the evaluated photos
    ``ds`` (at their estimated ``joints``) and of the ``others`` (photos never evaluated, all
    "other", at ``others_joints``), labels by :func:`hand_labels`, and :func:`nested_scores`
    on ``folds`` with the profile's :data:`SETTINGS`.

    ``cache``: an .npz path; its key hashes both sets (ids, boxes, keypoints, image bytes),
    the joints, the folds, the settings, the seed and this module's and the hands' code, so a
    re-run with nothing changed reads the scores instead of recomputing them.  Returns
    :func:`nested_scores`' dict plus ``n_hands`` (evaluated windows) and ``n_other_hands``.
    """
    st = SETTINGS[profile]
    folds = np.asarray(folds)
    key = None
    if cache is not None:
        key = json_key({"what": "hand-object scores", "labels": HAND_OBJECT_LABELS, "settings": st,
                            "seed": int(seed), "photos": content_key(ds), "joints": array_key(joints),
                            "folds": folds.tolist(), "others": None if others is None else content_key(others),
                            "others_joints": None if others is None else array_key(others_joints),
                            "code": code_key("realphoto.hand_object", "hands")})
        stored = read_fold_scores(cache, key)
        if stored is not None:
            log(f"hand-object scores: photos, joints and settings unchanged; reusing {Path(cache).name}")
            scores, z = stored
            return {**scores, "n_hands": int(z["n_hands"]), "n_other_hands": int(z["n_other_hands"]),
                    "fits": int(z["fits"]), "capped": int(z["capped"])}
    feats, valid = set_patch_features(ds, np.asarray(joints, float), st["alpha"], st["patch_size"])
    extra = None
    if others is not None and len(others):
        fo, vo = set_patch_features(others, np.asarray(others_joints, float), st["alpha"], st["patch_size"])
        extra = (fo, vo, np.zeros(vo.shape, np.int64))
    out = nested_scores(feats, valid, hand_labels(joints, ds.class_names), folds, extra=extra, C=st["C"],
                        max_iter=st["max_iter"], seed=seed)
    out["n_hands"] = int(valid.sum())
    out["n_other_hands"] = 0 if extra is None else int(extra[1].sum())
    if out["capped"]:
        log(f"hand-object classifier: {out['capped']} of {out['fits']} fits stopped at the profile's cap of "
            f"{st['max_iter']} solver iterations (hand_object.SETTINGS)")
    if cache is not None:
        save_fold_scores(cache, key, out, n_hands=np.array(out["n_hands"]),
                         n_other_hands=np.array(out["n_other_hands"]), fits=np.array(out["fits"]),
                         capped=np.array(out["capped"]))
    return out
