"""The one-vs-all SVM late fusion of section IV-E: :class:`LateFusionSVM` on (a subset of) the
9-d score vectors, its kernel and class-weight choice by cross-validation, Platt
probabilities, a vectorised decision over every class's support vectors, and its state as
plain arrays (what :meth:`~pedphone_lib.classify.ActivityClassifier.save` stores)."""
from __future__ import annotations

import warnings

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import StratifiedKFold, cross_val_predict
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted

from ..constants import ACTIVITIES, N_CLASSES
from ..metrics import balanced_accuracy, overall_accuracy
from .fusion import cue_columns

# The kernels LateFusionSVM(kernel="cv") chooses between, by cross-validation on the train
# score vectors (ties: the first).
KERNEL_CHOICES = ("rbf", "linear")


def plain_param(v):
    """An estimator parameter as a JSON value (tuples as lists); other objects are refused."""
    if isinstance(v, np.generic):
        v = v.item()
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, (tuple, list)) and all(isinstance(x, str) for x in v):
        return list(v)
    raise TypeError(f"parameter value {v!r} ({type(v).__name__}) cannot be stored; "
                    "use a number, a string, None or a tuple of strings")


class LateFusionSVM(ClassifierMixin, BaseEstimator):
    """One-vs-all SVMs on (a subset of) the 9-d score vectors.

    One binary ``sklearn.svm.SVC`` per class (that class against the rest) on
    standardised scores; the class with the largest decision value wins.  Each
    one-vs-rest problem is imbalanced by construction (one class against two, and the
    street's classes are themselves unequal).  ``class_weight`` is None (the plain SVM),
    "balanced" (both sides of each problem weighted equally) or "cv" (default): the one
    of the two with the higher stratified 5-fold cross-validated accuracy on the train
    score vectors themselves (ties: None); the choice is kept in ``class_weight_``.
    ``kernel`` is an ``SVC`` kernel name ("rbf" by default, "linear", ...) or "cv": the
    one of :data:`KERNEL_CHOICES` chosen the same way, jointly with the class weight, and
    kept in ``kernel_`` (every candidate's score in ``cv_score_``, keyed "kernel/weight"; a
    small, noisy training set can fit the RBF kernel's extra freedom to noise, where a
    linear boundary generalises better).  ``cv_scoring`` is what
    those choices maximise: "accuracy", or "balanced" (the mean of the per-class recalls).
    ``predict_proba`` normalises each class's Platt-scaled probability (a sigmoid fitted
    on out-of-fold decision values) over classes.
    ``extra_columns`` k > 0: the score vectors are (N, 9 + k), the last k columns cues from
    beyond the paper that every fit uses beside the ``cues`` subset (e.g. the real photos'
    hand-object scores, :mod:`pedphone_lib.realphoto.hand_object`).
    A class with no train pedestrian (or all of them) gets no SVM: its decision value
    is -inf (never predicted) and a warning says so (kept in ``notes_`` either way;
    ``quiet=True`` keeps it there only).

    Prediction uses a vectorised kernel evaluation over all classes' support vectors at
    once, equal to sklearn's ``decision_function`` (tested), so one pedestrian costs
    microseconds rather than one sklearn call per class.
    """

    def __init__(self, cues="pose_hands_gaze", C: float = 1.0, kernel: str = "rbf", gamma="scale",
                 class_weight="cv", probability: bool = True, seed: int = 0, cv_scoring: str = "accuracy",
                 extra_columns: int = 0, quiet: bool = False):
        self.cues, self.C, self.kernel, self.gamma = cues, C, kernel, gamma
        self.class_weight, self.cv_scoring = class_weight, cv_scoring
        self.probability, self.seed, self.quiet = probability, seed, quiet
        # columns after the 9 evidence terms (cues beyond the paper's), always used
        self.extra_columns = extra_columns

    def fit(self, S, y) -> "LateFusionSVM":
        """Fit on score vectors ``S`` (n, 9) and classes ``y`` (n,) in 0..C-1."""
        if self.cv_scoring not in ("accuracy", "balanced"):
            raise ValueError(f"LateFusionSVM: cv_scoring must be 'accuracy' or 'balanced', got {self.cv_scoring!r}")
        S = np.asarray(S, dtype=np.float64)
        y = np.asarray(y, dtype=np.int64)
        width = 3 * N_CLASSES + self.extra_columns
        if S.ndim != 2 or S.shape[1] != width or len(S) != len(y):
            raise ValueError(f"fusion needs score vectors (n, {width}) and labels (n,), got {S.shape} and {y.shape}")
        self.classes_ = np.arange(N_CLASSES)
        extra = 3 * N_CLASSES + np.arange(self.extra_columns)
        self.columns_ = np.concatenate([cue_columns(self.cues), extra]).astype(np.int64)
        Z = S[:, self.columns_]
        self.mean_ = Z.mean(axis=0)
        sd = Z.std(axis=0)
        self.scale_ = np.where(sd > 1e-12, sd, 1.0)
        Z = (Z - self.mean_) / self.scale_
        if self.gamma == "scale":
            var = Z.var()
            self.gamma_value_ = 1.0 / (Z.shape[1] * var) if var > 0 else 1.0
        elif self.gamma == "auto":
            self.gamma_value_ = 1.0 / Z.shape[1]
        else:
            self.gamma_value_ = float(self.gamma)
        if self.kernel == "cv" or self.class_weight == "cv":
            self.kernel_, self.class_weight_ = self._choose(Z, y)
        else:
            self.kernel_, self.class_weight_ = self.kernel, self.class_weight
        self.svms_: list[SVC | None] = []
        self.notes_: list[str] = []
        self._platt: dict[int, tuple[float, float]] = {}
        self._constant: dict[int, bool] = {}
        for c in range(N_CLASSES):
            pos = y == c
            if pos.all() or not pos.any():
                msg = (f"fusion SVM: class {ACTIVITIES[c]} has {int(pos.sum())} of {len(y)} train "
                       "pedestrians, so no one-vs-all SVM is fitted for it "
                       f"({'always' if pos.all() else 'never'} predicted)")
                self.notes_.append(msg)
                if not self.quiet:
                    warnings.warn(msg, stacklevel=2)
                self.svms_.append(None)
                self._constant[c] = bool(pos.all())
                continue
            svm = SVC(C=self.C, kernel=self.kernel_, gamma=self.gamma_value_, class_weight=self.class_weight_)
            svm.fit(Z, pos)
            self.svms_.append(svm)
            if self.probability:
                self._platt[c] = self._fit_platt(Z, pos)
        self._compile()
        return self

    def _choose(self, Z, y) -> tuple[str, str | None]:
        """(kernel, class weight) with the best stratified 5-fold CV score (``cv_scoring``)
        of the one-vs-all argmax over the candidates that ``kernel`` and ``class_weight`` leave
        open ("cv": every choice; otherwise the given one).  Ties keep the earlier
        candidate (kernels in :data:`KERNEL_CHOICES` order, then None before "balanced")."""
        kernels = KERNEL_CHOICES if self.kernel == "cv" else (self.kernel,)
        weights = (None, "balanced") if self.class_weight == "cv" else (self.class_weight,)
        counts = np.bincount(y, minlength=N_CLASSES)
        n_splits = int(min(5, counts[counts > 0].min())) if (counts > 0).sum() > 1 else 0
        if n_splits < 2:
            return kernels[0], weights[0]
        cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=self.seed)
        splits = list(cv.split(Z, y))
        score = overall_accuracy if self.cv_scoring == "accuracy" else balanced_accuracy
        acc = {}
        for kern in kernels:
            for cw in weights:
                pred = np.empty(len(y), np.int64)
                for a, b in splits:
                    dec = np.full((len(b), N_CLASSES), -np.inf)
                    for c in range(N_CLASSES):
                        pos = y[a] == c
                        if pos.any() and not pos.all():
                            dec[:, c] = SVC(C=self.C, kernel=kern, gamma=self.gamma_value_,
                                            class_weight=cw).fit(Z[a], pos).decision_function(Z[b])
                    pred[b] = dec.argmax(axis=1)
                acc[(kern, cw)] = float(score(y, pred))
        best = max(acc, key=lambda k: (acc[k], -list(acc).index(k)))
        self.cv_score_ = {f"{k}/{w}": v for (k, w), v in acc.items()}
        return best

    def _fit_platt(self, Z, pos) -> tuple[float, float]:
        """Platt scaling of one class's SVM: a logistic fit ``P = sigmoid(a f + b)`` of the
        label on out-of-fold decision values ``f`` (stratified 5-fold, seeded)."""
        n_splits = int(min(5, pos.sum(), (~pos).sum()))
        if n_splits < 2:
            return 1.0, 0.0
        cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=self.seed)
        f = cross_val_predict(SVC(C=self.C, kernel=self.kernel_, gamma=self.gamma_value_,
                                  class_weight=self.class_weight_), Z, pos, cv=cv,
                              method="decision_function")
        lr = LogisticRegression(C=1e4).fit(f[:, None], pos)
        return float(lr.coef_[0, 0]), float(lr.intercept_[0])

    def _compile(self) -> None:
        """Stack every class's support vectors for one vectorised kernel evaluation."""
        sv, coef, owner = [], [], []
        self.intercept_ = np.full(N_CLASSES, -np.inf)
        self.gamma_ = np.zeros(N_CLASSES)
        self.prob_ab_ = np.zeros((N_CLASSES, 2))
        const = self._constant
        for c, svm in enumerate(self.svms_):
            if svm is None:
                self.intercept_[c] = np.inf if const.get(c) else -np.inf
                continue
            sv.append(svm.support_vectors_)
            coef.append(svm.dual_coef_[0])
            owner.append(np.full(len(svm.support_vectors_), c))
            self.intercept_[c] = svm.intercept_[0]
            self.gamma_[c] = self.gamma_value_
            if self.probability:
                self.prob_ab_[c] = self._platt[c]
        d = len(self.columns_)
        self.sv_ = np.concatenate(sv) if sv else np.zeros((0, d))
        owner = np.concatenate(owner) if owner else np.zeros(0, int)
        self.coef_ = np.zeros((len(self.sv_), N_CLASSES))
        if len(self.sv_):
            self.coef_[np.arange(len(self.sv_)), owner] = np.concatenate(coef)
        self.sv_gamma_ = self.gamma_[owner] if len(owner) else np.zeros(0)
        self.sv_sq_ = (self.sv_ ** 2).sum(1)

    # The compiled arrays are the whole fitted model: prediction never calls the SVC objects
    # for the kernels that can be stored, so a stored model holds numbers only.
    STATE_ARRAYS = ("classes_", "columns_", "mean_", "scale_", "intercept_", "gamma_", "prob_ab_", "sv_", "coef_",
                    "sv_gamma_", "sv_sq_")
    STORABLE_KERNELS = KERNEL_CHOICES

    def state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """(plain-valued meta, arrays) of the fitted model, for a file without pickles."""
        check_is_fitted(self, "sv_", msg="LateFusionSVM is not fitted: call fit() first")
        if self.kernel_ not in self.STORABLE_KERNELS:
            raise ValueError(f"LateFusionSVM: a model with kernel {self.kernel_!r} cannot be stored; "
                             f"storable kernels are {self.STORABLE_KERNELS}")
        meta = {"params": {k: plain_param(v) for k, v in self.get_params(deep=False).items()},
                "kernel_": self.kernel_, "class_weight_": self.class_weight_,
                "gamma_value_": float(self.gamma_value_), "notes_": list(self.notes_),
                "cv_score_": getattr(self, "cv_score_", None)}
        return meta, {k: np.asarray(getattr(self, k)) for k in self.STATE_ARRAYS}

    @classmethod
    def from_state(cls, meta: dict, arrays: dict, where: str) -> "LateFusionSVM":
        """The model of :meth:`state`; ``where`` names the file in errors."""
        if set(arrays) != set(cls.STATE_ARRAYS):
            raise ValueError(f"{where}: fusion arrays {sorted(arrays)}, expected {sorted(cls.STATE_ARRAYS)}")
        params = dict(meta["params"])
        if isinstance(params.get("cues"), list):
            params["cues"] = tuple(params["cues"])
        obj = cls(**params)
        if meta["kernel_"] not in cls.STORABLE_KERNELS or meta["class_weight_"] not in (None, "balanced"):
            raise ValueError(f"{where}: fusion kernel {meta['kernel_']!r} / class weight {meta['class_weight_']!r} "
                             "are not ones this version fits")
        obj.kernel_, obj.class_weight_ = meta["kernel_"], meta["class_weight_"]
        obj.gamma_value_ = float(meta["gamma_value_"])
        obj.notes_ = [str(n) for n in meta["notes_"]]
        if meta.get("cv_score_") is not None:
            obj.cv_score_ = {str(k): float(v) for k, v in meta["cv_score_"].items()}
        for k in cls.STATE_ARRAYS:
            setattr(obj, k, np.asarray(arrays[k]))
        obj.svms_ = None    # the compiled arrays above replace them (see decision_function)
        n_sv, d = obj.sv_.shape if obj.sv_.ndim == 2 else (-1, -1)
        shapes = {"classes_": (N_CLASSES,), "mean_": (d,), "scale_": (d,), "columns_": (d,), "intercept_": (N_CLASSES,),
                  "gamma_": (N_CLASSES,), "prob_ab_": (N_CLASSES, 2), "coef_": (n_sv, N_CLASSES),
                  "sv_gamma_": (n_sv,), "sv_sq_": (n_sv,)}
        bad = [f"{k} {getattr(obj, k).shape}" for k, s in shapes.items() if getattr(obj, k).shape != s]
        if n_sv < 0 or bad or not all(np.issubdtype(getattr(obj, k).dtype, np.number) for k in cls.STATE_ARRAYS):
            raise ValueError(f"{where}: fusion arrays of inconsistent shapes or types "
                             f"(support vectors {obj.sv_.shape}; {', '.join(bad) or 'non-numeric values'})")
        width = 3 * N_CLASSES + int(obj.extra_columns)
        if len(obj.columns_) and (obj.columns_.min() < 0 or obj.columns_.max() >= width):
            raise ValueError(f"{where}: fusion columns outside the {width} score columns")
        return obj

    def _z(self, S) -> np.ndarray:
        check_is_fitted(self, "sv_", msg="LateFusionSVM is not fitted: call fit() first")
        S = np.asarray(S, dtype=np.float64)
        if S.ndim == 1:
            S = S[None]
        width = 3 * N_CLASSES + getattr(self, "extra_columns", 0)
        if S.shape[1] != width:
            raise ValueError(f"score vectors must be (N, {width}), got {S.shape}")
        return (S[:, self.columns_] - self.mean_) / self.scale_

    def decision_function(self, S) -> np.ndarray:
        """One-vs-all decision values (N, C) (+-inf for a class without an SVM)."""
        Z = self._z(S)
        kernel = getattr(self, "kernel_", self.kernel)  # fitted before kernel choice existed
        if kernel == "rbf":
            d2 = (Z ** 2).sum(1)[:, None] + self.sv_sq_[None] - 2.0 * Z @ self.sv_.T
            Kz = np.exp(-self.sv_gamma_[None] * np.maximum(d2, 0.0))
        elif kernel == "linear":
            Kz = Z @ self.sv_.T
        else:
            return np.stack([svm.decision_function(Z) if svm is not None else np.full(len(Z), self.intercept_[c])
                             for c, svm in enumerate(self.svms_)], axis=1)
        out = Kz @ self.coef_
        b = self.intercept_[None]
        return np.where(np.isfinite(b), out + np.where(np.isfinite(b), b, 0.0), b)

    def predict(self, S) -> np.ndarray:
        return self.decision_function(S).argmax(axis=1)

    def predict_proba(self, S) -> np.ndarray:
        """(N, C): per-class Platt probabilities of the one-vs-all SVMs, normalised."""
        dec = self.decision_function(S)
        if not self.probability:
            raise AttributeError("predict_proba needs LateFusionSVM(probability=True)")
        a, b = self.prob_ab_[:, 0], self.prob_ab_[:, 1]
        with np.errstate(over="ignore", invalid="ignore"):
            pr = 1.0 / (1.0 + np.exp(-np.clip(a * dec + b, -700, 700)))
        pr = np.where(np.isposinf(dec), 1.0, np.where(np.isneginf(dec), 0.0, pr))
        s = pr.sum(axis=1, keepdims=True)
        return np.divide(pr, s, out=np.full_like(pr, 1.0 / N_CLASSES), where=s > 0)
