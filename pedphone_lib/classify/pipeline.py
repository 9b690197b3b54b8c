"""``ActivityClassifier``: the whole single-frame pipeline of section IV as one estimator.

From raw images and person boxes: pose (the CPM of ``pedphone_lib.pose``) -> 23-d pose
feature -> K nearest train pedestrians (k-d tree) -> the exemplar SVMs of those K
neighbours' hands only, on the query's hand windows -> gaze feature -> evidence terms
(eqs. 7-9) -> MAP (eq. 10) or the one-vs-all SVM late fusion of the 9-d score vectors.

Typical use::

    clf = classifier_from_stages("full", 0)                 # classify.stage: fitted on the train split
    y = clf.predict(images, boxes)                           # images: N RGB arrays
    y = clf.predict_from_cues(joints, boxes, gaze, p)        # when the cues are at hand
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.utils.validation import check_is_fitted

from ..constants import N_CLASSES
from ..data import read_image
from . import evidence as ev
from .features import fill_missing_joints, mean_relative_joints, pose_features
from .fusion import (CUE_SETS, ExemplarIndex, HandScores, NeighbourEvidence, cv_score_vectors, score_vectors,
                     stratified_folds)
from .late_fusion import LateFusionSVM
from .storage import load_classifier, save_classifier

METHODS = ("fusion", "map")


def ensemble_hand_scores(ensemble, images, joints, boxes, chunk: int = 64, features=None):
    """A hand-score function (see :data:`HandScores`) that runs only the neighbours' exemplars.

    With an ``ExemplarSVMEnsemble`` (``features``, ``weights_``, ``bias_``, ``platt_a_``,
    ``platt_b_``, ``muted_``): the HOG of each query's scanned hand sub-windows is computed
    once (or taken from ``features``, a ``HandFeatures``), then every query's own 2K
    exemplar templates are gathered and applied in one batched matrix product per chunk
    of queries -- never the whole ensemble, never a loop over neighbours.  The score is
    the ensemble's: best raw score over the valid sub-windows, Platt sigmoid, 0 for a
    muted exemplar or a hand without a valid window.

    Any other object with ``score(images, joints, boxes, exemplars=sel) -> (N, 2, |sel|)``
    is called on the union of each chunk's neighbour exemplars instead.
    """
    joints = np.asarray(joints, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64)
    fast = all(hasattr(ensemble, a) for a in ("features", "weights_", "bias_", "platt_a_", "platt_b_", "muted_"))

    def fn_fast(ex: np.ndarray) -> np.ndarray:
        feats = features if features is not None else ensemble.features(images, joints, boxes)
        N, _, C, D = feats.cand.shape
        if N != ex.shape[0]:
            raise ValueError(f"hand features cover {N} pedestrians, neighbour exemplars {ex.shape[0]}")
        W = np.asarray(ensemble.weights_, dtype=np.float32)
        muted = np.asarray(ensemble.muted_, bool)
        out = np.zeros(ex.shape, dtype=np.float64)
        for s in range(0, N, chunk):
            for h in range(2):
                e = ex[s:s + chunk, :, h]                          # (n, K)
                live = (e >= 0) & ~muted[np.maximum(e, 0)]
                valid = feats.cand_valid[s:s + chunk, h]           # (n, C)
                live &= valid.any(axis=1, keepdims=True)
                # run only live exemplars: move them to the front of each row, cut the rest
                order = np.argsort(~live, axis=1, kind="stable")
                k = int(live.sum(axis=1).max()) if live.size else 0
                if k == 0:
                    continue
                order = order[:, :k]
                eh = np.maximum(np.take_along_axis(e, order, axis=1), 0)   # (n, k)
                F = feats.cand[s:s + chunk, h]                     # (n, C, D)
                raw = np.matmul(W[eh], F.transpose(0, 2, 1))       # (n, k, C)
                raw = np.where(valid[:, None, :], raw, -np.inf).max(axis=2) + ensemble.bias_[eh]
                with np.errstate(over="ignore", invalid="ignore"):
                    p = 1.0 / (1.0 + np.exp(-(ensemble.platt_a_[eh] * raw + ensemble.platt_b_[eh])))
                ok = np.take_along_axis(live, order, axis=1) & np.isfinite(raw)
                np.put_along_axis(out[s:s + chunk, :, h], order, np.where(ok, p, 0.0), axis=1)
        return out

    def fn_union(ex: np.ndarray) -> np.ndarray:
        N = ex.shape[0]
        out = np.zeros(ex.shape, dtype=np.float64)
        for s in range(0, N, chunk):
            e = ex[s:s + chunk]
            uniq = np.unique(e[e >= 0])
            if uniq.size == 0:
                continue
            sub = slice(s, s + chunk)
            p = np.asarray(ensemble.score(images[sub], joints[sub], boxes[sub], exemplars=uniq),
                           dtype=np.float64)
            pos = np.searchsorted(uniq, np.maximum(e, 0))
            n = np.arange(len(e))[:, None]
            got = np.stack([p[n, 0, pos[..., 0]], p[n, 1, pos[..., 1]]], axis=-1)
            out[sub] = np.where(e >= 0, np.nan_to_num(got, nan=0.0), 0.0)
        return out

    return fn_fast if fast else fn_union


def as_image_list(images, n: int) -> list:
    """N RGB arrays from: one image (H, W, 3) shared by all n boxes, a sequence of arrays,
    or image file paths (read once each)."""
    if isinstance(images, np.ndarray) and images.ndim == 3:
        return [images] * n
    if isinstance(images, (str, Path)):
        return [read_image(images)] * n
    cache: dict[str, np.ndarray] = {}
    out = []
    for im in images:
        if isinstance(im, (str, Path)):
            key = str(im)
            if key not in cache:
                cache[key] = read_image(key)
            im = cache[key]
        out.append(np.asarray(im))
    if len(out) != n:
        raise ValueError(f"{len(out)} images for {n} boxes: give one image per box, or one image for all")
    return out


def exemplar_index_from(exemplars, n_train: int) -> ExemplarIndex:
    """An :class:`ExemplarIndex` from a fitted ensemble (its ``exemplar_ped_``, ...), a dict
    of its arrays as stored (``exemplar_ped``, ...), or itself."""
    if isinstance(exemplars, ExemplarIndex):
        return exemplars
    if isinstance(exemplars, dict):
        get = exemplars.get
    else:
        def get(k):
            return getattr(exemplars, k + "_", None)
    need = ("exemplar_ped", "exemplar_hand", "exemplar_object")
    missing = [k for k in need if get(k) is None]
    if missing:
        raise ValueError(f"exemplars: missing {missing} (need a fitted ExemplarSVMEnsemble or its arrays)")
    return ExemplarIndex.from_arrays(get("exemplar_ped"), get("exemplar_hand"), get("exemplar_object"),
                                     n_train, muted=get("muted"))


# The upstream models an ActivityClassifier runs in predict (shared, never saved with it).
UPSTREAM_MODELS = ("pose_estimator", "gaze_extractor", "ensemble")
# Parameters that change only the decision from the train score vectors, not the vectors.
DECISION_PARAMS = ("method", "cues", "C", "kernel", "gamma", "class_weight", "probability", "quiet")
# What fit learns and load restores: the train split's neighbour evidence and its
# cross-validated score vectors, then the fusion SVMs (None after a MAP refit_fusion).
EVIDENCE_ATTRIBUTES = ("exemplars_", "mean_rel_joints_", "X_", "y_", "H_", "K_", "evidence_", "folds_",
                       "train_scores_", "train_idx_", "train_ids_", "fit_notes_")
FITTED_ATTRIBUTES = EVIDENCE_ATTRIBUTES + ("fusion_",)
class ActivityClassifier(BaseEstimator):
    """Single-frame activity classifier (none / texting / phone call).

    A scikit-learn style estimator: the constructor only stores its arguments (``fit``
    checks them), ``get_params``/``set_params``/``clone`` work, and the fitted state is
    :data:`FITTED_ATTRIBUTES`.

    Args:
        K: neighbourhood size (clamped to the train split, with a warning).
        method: "fusion" (one-vs-all SVM on the 9-d scores) or "map" (eq. 10).
        cues: a :data:`CUE_SETS` name ("hand_only", "pose_only", "pose_hands",
            "pose_hands_gaze") or a tuple of terms; the fusion SVM sees only their
            columns and MAP multiplies only those terms.
        n_folds, seed: the stratified cross-validation behind the train score vectors.
        C, kernel, gamma, class_weight: the fusion SVMs (sklearn ``SVC``, see
            :class:`LateFusionSVM`).
        probability: fit the fusion SVMs' Platt sigmoids (False: no ``decide_proba``).
        quiet: keep the caveats of a fit (K cut to the split, classes too small for the
            folds or missing, joints filled in) in ``fit_notes_`` only, and fill in missing
            query joints without a warning; False (default) also warns them.
        pose_estimator, gaze_extractor, ensemble: the upstream models ``predict`` runs
            (``PoseEstimator``, ``GazeFeatureExtractor``, ``ExemplarSVMEnsemble``).
    """

    def __init__(self, K: int = 100, method: str = "fusion", cues="pose_hands_gaze", n_folds: int = 5,
                 seed: int = 0, C: float = 1.0, kernel: str = "rbf", gamma="scale",
                 class_weight="cv", probability: bool = True, quiet: bool = False, pose_estimator=None,
                 gaze_extractor=None, ensemble=None):
        self.K, self.method, self.cues, self.n_folds, self.seed = K, method, cues, n_folds, seed
        self.C, self.kernel, self.gamma, self.class_weight = C, kernel, gamma, class_weight
        self.probability, self.quiet = probability, quiet
        self.pose_estimator, self.gaze_extractor, self.ensemble = pose_estimator, gaze_extractor, ensemble

    def __sklearn_clone__(self) -> "ActivityClassifier":
        """``sklearn.base.clone``: the same parameters, unfitted.  The upstream models are
        fitted inputs that ``fit`` never changes, so a clone shares them (as sklearn's
        ``FrozenEstimator`` is shared) instead of copying them or resetting the ensemble."""
        params = self.get_params(deep=False)
        upstream = {k: params.pop(k) for k in UPSTREAM_MODELS}
        return type(self)(**{k: clone(v, safe=False) for k, v in params.items()}, **upstream)

    def _check_params(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"ActivityClassifier: method must be one of {METHODS}, got {self.method!r}")
        if isinstance(self.cues, str) and self.cues not in CUE_SETS:
            raise ValueError(f"ActivityClassifier: cues must be one of {tuple(CUE_SETS)} or a tuple of terms, "
                             f"got {self.cues!r}")
        for name in ("K", "n_folds", "seed"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool):
                raise ValueError(f"ActivityClassifier: {name} must be an integer, got {v!r}")
        if self.K < 1:
            raise ValueError(f"ActivityClassifier: K must be at least 1, got {self.K}")

    @property
    def terms_used(self) -> tuple[str, ...]:
        return CUE_SETS[self.cues] if isinstance(self.cues, str) else tuple(self.cues)

    # ------------------------------------------------------------------ fitting
    def fit(self, boxes, y, *, joints, gaze_features, hand_scores, exemplars=None,
            folds=None, ids=None) -> "ActivityClassifier":
        """Fit on the train split.

        Args:
            boxes: (n, 4) px person boxes [x, y, w, h] of the train pedestrians.
            y: (n,) their activities (0..2).
            joints: (n, 8, 2) px estimated joints of those pedestrians, same order.
            gaze_features: (n, D) gaze features, same order.
            hand_scores: (n, 2, E) calibrated score of every exemplar on each train
                pedestrian's [right, left] hand window.
            exemplars: the fitted ``ExemplarSVMEnsemble`` (or a dict of its stored
                ``exemplar_ped``, ``exemplar_hand``, ``exemplar_object``, ``muted``
                arrays, or an :class:`ExemplarIndex`); ``exemplar_ped`` indexes these n
                pedestrians.  Defaults to ``self.ensemble``.
            folds: optional (n,) fold ids overriding the seeded stratified folds.
            ids: optional (n,) pedestrian ids, kept as ``train_ids_``.
        """
        self._check_params()
        boxes = np.asarray(boxes, float)
        y = np.asarray(y, dtype=np.int64)
        n = len(y)
        joints, H, p = np.asarray(joints, float), np.asarray(gaze_features, float), np.asarray(hand_scores)
        for name, a in (("boxes", boxes), ("joints", joints), ("gaze_features", H), ("hand_scores", p)):
            if len(a) != n:
                raise ValueError(f"ActivityClassifier.fit: {name} has {len(a)} rows for {n} train pedestrians")
        if y.min() < 0 or y.max() >= N_CLASSES:
            raise ValueError(f"ActivityClassifier.fit: activities must lie in 0..{N_CLASSES - 1}")
        exemplars = self.ensemble if exemplars is None else exemplars
        if exemplars is None:
            raise ValueError("ActivityClassifier.fit: give exemplars (the ESVM ensemble or its arrays)")
        K, seed = int(self.K), int(self.seed)
        notes: list[str] = []
        self.exemplars_ = exemplar_index_from(exemplars, n)
        self.mean_rel_joints_ = mean_relative_joints(joints, boxes)
        self.X_ = pose_features(self._fill(joints, boxes, "train", notes), boxes)
        self.y_, self.H_ = y, H
        self.K_ = min(K, n)
        self.evidence_ = NeighbourEvidence(self.X_, y, H, self.exemplars_)
        self.folds_ = stratified_folds(y, int(self.n_folds), seed, notes) if folds is None else np.asarray(folds)
        cv = cv_score_vectors(self.X_, y, H, self.exemplars_, p, K, folds=self.folds_, notes=notes)
        self.train_scores_, self.train_idx_ = cv["scores"], cv["idx"]
        self.train_ids_ = None if ids is None else np.asarray(ids).astype(str)
        if not self.quiet:
            for note in notes:
                warnings.warn(note, stacklevel=2)
        self.fusion_ = self.fit_fusion(self.train_scores_, y)    # warns its own caveats unless quiet
        self.fit_notes_ = tuple(notes) + tuple(self.fusion_.notes_)
        return self

    def fit_fusion(self, S, y) -> LateFusionSVM:
        """A :class:`LateFusionSVM` with this classifier's cues and SVM parameters, fitted on
        score vectors ``S`` (n, 9) and classes ``y`` (n,)."""
        return LateFusionSVM(cues=self.cues, C=self.C, kernel=self.kernel, gamma=self.gamma,
                             class_weight=self.class_weight, probability=self.probability,
                             seed=int(self.seed), quiet=self.quiet).fit(S, y)

    def with_evidence_of(self, fitted: "ActivityClassifier") -> "ActivityClassifier":
        """Take the neighbour evidence and cross-validated train score vectors of the fitted
        classifier ``fitted`` (shared, not copied) as this one's; the fusion SVMs are left
        unfitted (``fusion_`` None).  Its K, n_folds and seed must equal this one's."""
        fitted._check_fitted()
        differ = [k for k in ("K", "n_folds", "seed") if getattr(self, k) != getattr(fitted, k)]
        if differ:
            raise ValueError(f"with_evidence_of: {differ} differ from the fitted classifier's, so its train "
                             "score vectors do not apply; fit() this classifier instead")
        for a in EVIDENCE_ATTRIBUTES:
            setattr(self, a, getattr(fitted, a))
        self.fusion_ = None
        return self

    def refit_fusion(self, **params) -> "ActivityClassifier":
        """``clone(self).set_params(**params)`` fitted on this classifier's train score
        vectors (no new kNN, no new cross-validation), sharing its upstream models.

        ``params`` are among :data:`DECISION_PARAMS` (e.g. ``cues=``, ``method="map"``,
        ``probability=False`` to skip the Platt fits); the fusion SVMs are refit when
        the method is "fusion" (MAP needs none: ``fusion_`` is then None)."""
        bad = sorted(set(params) - set(DECISION_PARAMS))
        if bad:
            raise ValueError(f"refit_fusion: {bad} change the train score vectors; only {DECISION_PARAMS} "
                             "can be refit on them (fit a clone for the others)")
        self._check_fitted()
        other = clone(self).set_params(**params).with_evidence_of(self)
        if other.method == "fusion":
            other.fusion_ = other.fit_fusion(other.train_scores_, other.y_)
            other.fit_notes_ += tuple(n for n in other.fusion_.notes_ if n not in other.fit_notes_)
        return other

    def _fill(self, joints, boxes, where: str, notes: list | None = None) -> np.ndarray:
        """Missing estimated joints -> the train split's mean position in the box (a caveat
        appended to ``notes`` when given, else warned unless ``quiet``)."""
        filled, miss = fill_missing_joints(joints, boxes, self.mean_rel_joints_)
        if miss.any():
            msg = (f"{where}: {int(miss.any(1).sum())} pedestrian(s) have {int(miss.sum())} missing "
                   "estimated joints; they are placed at the train split's mean position in the box")
            if notes is not None:
                notes.append(msg)
            elif not self.quiet:
                warnings.warn(msg, stacklevel=3)
        return filled

    def _check_fitted(self):
        check_is_fitted(self, "evidence_", msg="ActivityClassifier is not fitted: call fit(), load() or "
                                              "classify.stage.classifier_from_stages() first")

    # ------------------------------------------------------------------ from cues
    def cue_terms(self, joints, boxes, gaze_features, hand_scores: HandScores | None = None,
                  images=None, hand_term=None) -> dict[str, np.ndarray]:
        """Everything after pose for N query pedestrians.

        ``joints`` (N, 8, 2) px, ``boxes`` (N, 4), ``gaze_features`` (N, D);
        ``hand_scores``: (N, 2, E) scores of every exemplar, or a function of the
        neighbours' exemplars (:data:`HandScores`), or None to run ``self.ensemble`` on
        ``images`` for the K neighbours' exemplars only.  Returns the evidence terms
        ``gaze``, ``hand``, ``prior`` (N, 3), ``scores`` (N, 9), ``idx``/``dist`` (N, K)
        neighbour train rows and pose distances, ``sim`` (N, K) gaze similarities.
        ``hand_term`` (N, 3): reuse this hand evidence (e.g. from an earlier frame of
        the same pedestrian) instead of running exemplars.
        """
        self._check_fitted()
        joints, boxes = np.asarray(joints, float), np.asarray(boxes, float)
        if joints.ndim == 2:
            joints, boxes = joints[None], boxes.reshape(1, 4)
        X = pose_features(self._fill(joints, boxes, "query"), boxes)
        H = np.asarray(gaze_features, float).reshape(len(X), -1)
        if hand_scores is None and hand_term is None:
            if self.ensemble is None or images is None:
                raise ValueError("cue_terms: give hand_scores, or images with an ensemble attached")
            hand_scores = ensemble_hand_scores(self.ensemble, images, joints, boxes)
        t = self.evidence_.terms(X, H, hand_scores, self.K_, hand_term=hand_term)
        t["scores"] = score_vectors(t)
        return t

    def decide(self, terms: dict[str, np.ndarray]) -> np.ndarray:
        """Class (N,) from the evidence terms, by this classifier's method and cues."""
        self._check_fitted()
        if self.method == "map":
            return ev.map_decision(terms, self.terms_used)
        return self._fusion().predict(terms["scores"])

    def decide_proba(self, terms: dict[str, np.ndarray]) -> np.ndarray:
        self._check_fitted()
        if self.method == "map":
            return ev.map_posterior(terms, self.terms_used)
        return self._fusion().predict_proba(terms["scores"])

    def _fusion(self) -> LateFusionSVM:
        if self.fusion_ is None:
            raise ValueError("ActivityClassifier: method is 'fusion' but its fusion SVMs were never fitted "
                             "(use refit_fusion(method='fusion'))")
        return self.fusion_

    def predict_from_cues(self, joints, boxes, gaze_features, hand_scores: HandScores | None = None,
                          images=None, hand_term=None) -> np.ndarray:
        """Classes (N,) from estimated joints, boxes, gaze features and hand scores
        (arguments as :meth:`cue_terms`)."""
        return self.decide(self.cue_terms(joints, boxes, gaze_features, hand_scores, images, hand_term))

    def predict_proba_from_cues(self, joints, boxes, gaze_features, hand_scores: HandScores | None = None,
                                images=None, hand_term=None) -> np.ndarray:
        """Class probabilities (N, 3) from the cues (see :meth:`predict_from_cues`)."""
        return self.decide_proba(self.cue_terms(joints, boxes, gaze_features, hand_scores, images, hand_term))

    # ------------------------------------------------------------------ from images
    def _cues_from_images(self, images: Sequence[np.ndarray], boxes):
        if self.pose_estimator is None or self.gaze_extractor is None or self.ensemble is None:
            raise RuntimeError("predict from images needs pose_estimator, gaze_extractor and ensemble "
                               "(classify.stage.classifier_from_stages attaches them)")
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        images = as_image_list(images, len(boxes))
        joints = np.asarray(self.pose_estimator.predict(images, boxes)["joints"], float)
        gaze = np.asarray(self.gaze_extractor.transform(images, joints, boxes), float)
        return images, joints, boxes, gaze

    def predict(self, images: Sequence[np.ndarray], boxes) -> np.ndarray:
        """Classes (N,) of the pedestrians in ``boxes`` (N, 4) [x, y, w, h] px.

        ``images``: one RGB uint8 image per box (the same one may repeat), one image for
        all boxes, or image paths.  Only pixels and boxes are used: pose, hand windows,
        exemplar scores and gaze are all estimated here.
        """
        return self.decide(self.terms_from_images(images, boxes))

    def predict_proba(self, images: Sequence[np.ndarray], boxes) -> np.ndarray:
        """Class probabilities (N, 3) from images and boxes (see :meth:`predict`)."""
        return self.decide_proba(self.terms_from_images(images, boxes))

    def terms_from_images(self, images, boxes) -> dict[str, np.ndarray]:
        """The evidence terms (as :meth:`cue_terms`) plus the estimated ``joints``."""
        images, joints, boxes, gaze = self._cues_from_images(images, boxes)
        t = self.cue_terms(joints, boxes, gaze, None, images=images)
        t["joints"] = joints
        return t

    # ------------------------------------------------------------------ persistence
    def _saved_params(self) -> tuple[str, ...]:
        return tuple(k for k in self.get_params(deep=False) if k not in UPSTREAM_MODELS)

    def save(self, path, made_from: str | None = None) -> Path:
        """Write the fitted classifier atomically as an .npz without pickles (see
        :mod:`.storage`): its parameters (upstream models not stored),
        :data:`FITTED_ATTRIBUTES` and, when given, ``made_from_`` (the key of the pose
        estimates its cues came from)."""
        return save_classifier(self, path, made_from)

    @classmethod
    def load(cls, path, pose_estimator=None, gaze_extractor=None, ensemble=None,
             made_from: str | None = None) -> "ActivityClassifier":
        """A classifier written by :meth:`save` (:func:`.storage.load_classifier`): a file
        missing a key, holding another, or not such a file (a pickle is refused unread)
        raises ``ValueError`` naming it; with ``made_from`` (the key of the current pose
        estimates) :class:`~pedphone_lib.paths.StaleStageOutput`, naming notebook 05, unless
        it was fitted on cues from those estimates."""
        return load_classifier(cls, path, pose_estimator, gaze_extractor, ensemble, made_from)

    def fit_stage_cues(self, cues: dict, joints=None, gaze_features=None, hand_scores=None) -> "ActivityClassifier":
        """Fit on the train split of the stage cues of :func:`load_stage_cues`.

        ``joints`` (N, 8, 2), ``gaze_features`` (N, D), ``hand_scores`` (N, 2, E) replace the
        stored cues of all N pedestrians (e.g. annotated instead of estimated joints); the
        train rows are taken from them here.
        """
        tr = np.asarray(cues["split"]) == "train"
        joints = cues["joints"] if joints is None else joints
        gaze_features = cues["gaze"] if gaze_features is None else gaze_features
        hand_scores = cues["p"] if hand_scores is None else hand_scores
        return self.fit(cues["boxes"][tr], cues["activity"][tr], joints=joints[tr], gaze_features=gaze_features[tr],
                        hand_scores=hand_scores[tr], exemplars=cues["exemplars"], ids=cues["ids"][tr])
