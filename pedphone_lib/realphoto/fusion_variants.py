"""Variants of a fitted classifier's fusion on the same cross-validated training score
vectors: class-balanced rows (:func:`balance_fusion`), other cue sets or MAP
(:func:`classifier_variant`), and extra columns from cues beyond the paper
(:func:`extended_fusion`).  No new neighbours, no new cross-validation.  The cross-fitted
scores of such extra cues are cached with :func:`save_fold_scores` / :func:`read_fold_scores`."""
from __future__ import annotations

import numpy as np
from sklearn.base import clone

from ..classify.late_fusion import LateFusionSVM
from ..constants import N_CLASSES
from ..io import read_npz_cache, save_npz


def save_fold_scores(path, key: str, scores: dict, **more) -> None:
    """Store an extra cue's cross-fitted ``scores`` ({"test": (N, C), "train": {fold: (N, C)}},
    as ``nested_scores`` returns them) and ``more`` arrays under ``key``."""
    save_npz(path, key=np.array(key), test=scores["test"],
             **{f"train{int(f)}": v for f, v in scores["train"].items()}, **more)


def read_fold_scores(path, key: str) -> tuple[dict, dict] | None:
    """(scores, the file's arrays) of :func:`save_fold_scores` when ``path`` holds ``key``, else None."""
    z = read_npz_cache(path, key)
    if z is None:
        return None
    train = {int(k[len("train"):]): v for k, v in z.items() if k.startswith("train")}
    return {"test": z["test"], "train": dict(sorted(train.items()))}, z


def balanced_rows(y: np.ndarray) -> np.ndarray:
    """Row indices repeating each class's rows (whole copies plus a seeded remainder)
    until every present class has as many rows as the largest one."""
    y = np.asarray(y, int)
    counts = np.bincount(y, minlength=N_CLASSES)
    top = counts.max()
    rng = np.random.default_rng(0)
    out = []
    for c in np.flatnonzero(counts):
        rows = np.flatnonzero(y == c)
        reps, rem = divmod(top, len(rows))
        out.append(np.tile(rows, reps))
        if rem:
            out.append(np.sort(rng.choice(rows, rem, replace=False)))
    return np.sort(np.concatenate(out))


def balance_fusion(clf, cues=None, probability: bool = True):
    """Refit ``clf``'s fusion SVMs on class-balanced copies of its cross-validated train
    score vectors (the SVC equivalent of class weights inversely proportional to frequency).
    ``probability`` False skips the Platt fits (``decide`` only, no ``decide_proba``)."""
    cues = clf.cues if cues is None else cues
    kernel, quiet = clf.kernel, getattr(clf, "quiet", False)
    if kernel == "cv":
        # repeated rows would fall on both sides of the kernel choice's CV splits and reward
        # memorising them: choose on the distinct rows, class-weighted, by balanced accuracy
        kernel = LateFusionSVM(cues=cues, C=clf.C, kernel="cv", gamma=clf.gamma, class_weight="balanced",
                               seed=clf.seed, probability=False, cv_scoring="balanced", quiet=quiet
                               ).fit(clf.train_scores_, clf.y_).kernel_
    rows = balanced_rows(clf.y_)
    clf.fusion_ = LateFusionSVM(cues=cues, C=clf.C, kernel=kernel, gamma=clf.gamma, seed=clf.seed,
                                probability=probability, quiet=quiet).fit(clf.train_scores_[rows], clf.y_[rows])
    return clf


def extended_fusion(clf, extra_train: np.ndarray, cues: str = "pose_hands_gaze", balance: bool = True,
                    probability: bool = False):
    """A fusion SVM of the fitted ``clf``'s kind (kernel, C) on its cross-validated train score
    vectors with the columns ``extra_train`` (N_train, k) appended (class-balanced rows when
    ``balance``, as :func:`balance_fusion`): the paper's cues with a cue beyond them.
    ``probability``: also fit its Platt sigmoids (``predict_proba``)."""
    S = np.hstack([clf.train_scores_, np.asarray(extra_train, float)])
    rows = balanced_rows(clf.y_) if balance else np.arange(len(clf.y_))
    kernel = "linear" if clf.kernel == "cv" else clf.kernel
    return LateFusionSVM(cues=cues, C=clf.C, kernel=kernel, gamma=clf.gamma, seed=clf.seed, probability=probability,
                         extra_columns=S.shape[1] - 3 * N_CLASSES).fit(S[rows], clf.y_[rows])


def classifier_variant(clf, cues: str, method: str, balance: bool = True, probability: bool = False):
    """``clf`` (fitted) deciding by ``method`` ("fusion"/"map") from the cue set ``cues``:
    ``clone(clf).set_params(...)`` on the same cross-validated train score vectors (see
    ``ActivityClassifier.refit_fusion``), its fusion SVMs fitted on class-balanced rows
    when ``balance`` (:func:`balance_fusion`), with Platt probabilities only when
    ``probability``."""
    if method != "fusion" or not balance:
        return clf.refit_fusion(cues=cues, method=method, probability=probability)
    other = clone(clf).set_params(cues=cues, method=method, probability=probability).with_evidence_of(clf)
    return balance_fusion(other, cues, probability)
