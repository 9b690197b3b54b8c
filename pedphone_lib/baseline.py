"""A baseline that uses no pose: HOG of the whole person crop and a linear SVM.

Each person box is widened (or heightened) about its centre to a fixed aspect ratio, cut
out of the image with replicated borders, resized to ``size`` and described by one HOG
vector (OpenCV, 8x8-px cells, 16x16 blocks, 9 orientation bins, L2-Hys).  A one-vs-rest
linear SVM (scikit-learn ``SVC`` with a linear kernel on unit-length vectors) on them predicts the activity; its ``C``
is chosen by an inner stratified cross-validation on the training rows only.

It answers: how far does plain appearance of the whole person get, without joints, hand
windows or gaze?  The multi-cue method has to beat it to be worth its parts.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np
from sklearn.model_selection import StratifiedKFold
from sklearn.svm import SVC

from . import profiles
from .constants import N_CLASSES

SETTINGS = profiles.by_profile("baseline")


def square_crop(image: np.ndarray, box, size: tuple[int, int]) -> np.ndarray:
    """Cut ``box`` = [x, y, w, h] px out of ``image`` (H, W, 3) uint8, extended about its
    centre to the aspect of ``size`` = (width, height) with replicated borders, resized to
    ``size``; returns (height, width, 3) uint8."""
    x, y, w, h = (float(v) for v in box)
    if not (w > 0 and h > 0) or not np.isfinite([x, y, w, h]).all():
        raise ValueError(f"person box {list(box)} is empty or not finite")
    tw, th = size
    aspect = tw / th
    cx, cy = x + w / 2, y + h / 2
    if w / h < aspect:
        w = h * aspect
    else:
        h = w / aspect
    # Affine map from the (extended) box to the output window.
    sx, sy = tw / w, th / h
    M = np.array([[sx, 0, tw / 2 - sx * cx], [0, sy, th / 2 - sy * cy]], np.float64)
    interp = cv2.INTER_AREA if sx < 1 else cv2.INTER_LINEAR
    return cv2.warpAffine(np.ascontiguousarray(image), M, (tw, th), flags=interp,
                          borderMode=cv2.BORDER_REPLICATE)


def person_hog(images: Sequence[np.ndarray], boxes: np.ndarray, size: tuple[int, int] = (64, 128),
               flip: bool = False) -> np.ndarray:
    """HOG vectors (N, D) float32 of the person crops (``flip``: of their mirror images)."""
    tw, th = size
    if tw % 8 or th % 8 or tw < 16 or th < 16:
        raise ValueError(f"HOG window {size} must be a multiple of 8 px and at least 16x16")
    hog = cv2.HOGDescriptor((tw, th), (16, 16), (8, 8), (8, 8), 9)
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    if len(images) != len(boxes):
        raise ValueError(f"{len(images)} images but {len(boxes)} boxes")
    out = []
    for img, box in zip(images, boxes):
        crop = square_crop(img, box, size)
        if flip:
            crop = crop[:, ::-1]
        gray = cv2.cvtColor(np.ascontiguousarray(crop), cv2.COLOR_RGB2GRAY)
        out.append(hog.compute(gray).ravel())
    return np.asarray(out, np.float32).reshape(len(boxes), -1)


@dataclass
class HogSvmBaseline:
    """Whole-person HOG + one-vs-rest linear SVM.

    Args:
        size: (width, height) of the HOG window, multiples of 8 px.
        Cs: candidate SVM costs; the best by inner CV accuracy is kept (one value = fixed).
        inner_folds: folds of that inner CV (on the training rows only).
        flip: also train on mirrored crops (an activity does not depend on left/right).
        class_weight: passed to each binary ``SVC`` (None or "balanced"; balanced by default,
            since with 3 "none" photos for each phone photo an unweighted SVM predicts "none"
            for everything).
        seed: seeds the inner CV split and the solver.
    """

    size: tuple[int, int] = (64, 128)
    Cs: Sequence[float] = (0.1, 0.3, 1.0, 3.0, 10.0)
    inner_folds: int = 3
    flip: bool = False
    class_weight: str | None = "balanced"
    seed: int = 0
    C_: float = field(default=float("nan"), init=False)
    inner_scores_: dict = field(default_factory=dict, init=False)

    @classmethod
    def for_profile(cls, profile: str, **kw) -> "HogSvmBaseline":
        return cls(**{**SETTINGS[profile], **kw})

    def features(self, images, boxes, flip: bool = False) -> np.ndarray:
        return person_hog(images, boxes, tuple(self.size), flip=flip)

    def fit(self, images, boxes, y) -> "HogSvmBaseline":
        """Fit on RGB images (list of (H, W, 3) uint8), boxes (N, 4) px, labels y (N,) in 0..2."""
        F = self.features(images, boxes)
        Ff = self.features(images, boxes, flip=True) if self.flip else None
        return self.fit_features(F, y, Ff)

    @staticmethod
    def _normalise(F: np.ndarray) -> np.ndarray:
        F = np.asarray(F, np.float64)
        n = np.linalg.norm(F, axis=1, keepdims=True)
        return F / np.maximum(n, 1e-12)

    def _fit_ovr(self, K: np.ndarray, y: np.ndarray, C: float) -> list:
        """One binary linear SVM per class on the Gram matrix K of the training rows."""
        models = []
        for c in range(N_CLASSES):
            t = (y == c).astype(int)
            if t.min() == t.max():
                models.append(None)
                continue
            models.append(SVC(C=C, kernel="precomputed", class_weight=self.class_weight,
                              tol=1e-4).fit(K, t))
        return models

    @staticmethod
    def _decide(models: list, K: np.ndarray) -> np.ndarray:
        out = np.full((len(K), N_CLASSES), -np.inf)
        for c, m in enumerate(models):
            if m is not None:
                out[:, c] = m.decision_function(K)
        return out

    def fit_features(self, F: np.ndarray, y, F_flip: np.ndarray | None = None) -> "HogSvmBaseline":
        """Fit on precomputed HOG vectors (N, D) (and, with ``flip``, those of the mirrored
        crops).  Vectors are scaled to unit length; the SVMs are linear, solved in the dual on
        the (N, N) Gram matrix, which is exact and fast when N is below D."""
        y = np.asarray(y, int)
        if len(F) != len(y):
            raise ValueError(f"{len(F)} feature rows but {len(y)} labels")
        present = np.unique(y)
        if len(present) < 2:
            raise ValueError(f"the baseline needs at least two classes to train, got only {present.tolist()}")
        X = self._normalise(F)
        if self.flip and F_flip is not None:
            X = np.concatenate([X, self._normalise(F_flip)])
            yy = np.concatenate([y, y])
            pair = np.concatenate([np.arange(len(y))] * 2)
        else:
            yy, pair = y, np.arange(len(y))
        G = X @ X.T
        Cs = [float(c) for c in self.Cs]
        self.inner_scores_ = {}
        best = Cs[0]
        if len(Cs) > 1:
            k = int(min(self.inner_folds, np.bincount(y)[present].min()))
            if k >= 2:
                skf = StratifiedKFold(n_splits=k, shuffle=True, random_state=self.seed)
                splits = list(skf.split(np.zeros(len(y)), y))
                for C in Cs:
                    acc = []
                    for tr, va in splits:
                        rows = np.flatnonzero(np.isin(pair, tr))
                        ms = self._fit_ovr(G[np.ix_(rows, rows)], yy[rows], C)
                        pred = np.argmax(self._decide(ms, G[np.ix_(va, rows)]), 1)
                        acc.append(np.mean(pred == y[va]))
                    self.inner_scores_[C] = float(np.mean(acc))
                best = max(self.inner_scores_.items(), key=lambda kv: (kv[1], -kv[0]))[0]
            else:
                best = float(np.median(Cs))
        self.C_ = float(best)
        self.X_train_ = X
        self.models_ = self._fit_ovr(G, yy, self.C_)
        return self

    def decision_features(self, F: np.ndarray) -> np.ndarray:
        """One-vs-rest SVM scores (N, N_CLASSES); a class absent from training gets -inf."""
        K = self._normalise(F) @ self.X_train_.T
        return self._decide(self.models_, K)

    def predict_features(self, F: np.ndarray) -> np.ndarray:
        return np.argmax(self.decision_features(F), axis=1)

    def predict(self, images, boxes) -> np.ndarray:
        """Activity (N,) for RGB images and boxes (N, 4) px."""
        return self.predict_features(self.features(images, boxes))
