"""The fitted :class:`~pedphone_lib.classify.ActivityClassifier` as a file: an .npz of numbers
and text with JSON metadata (:func:`pedphone_lib.io.save_state`), never a pickle.  Its
parameters, the fitted arrays as they are and the fusion SVMs' compiled arrays are stored;
the neighbour tree is rebuilt from ``X_`` on load.  A file missing a key, holding another,
or with values of the wrong kind is refused naming it."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import paths
from ..io import StateFileError, load_state, save_state
from ..paths import stage_notebook
from .fusion import ExemplarIndex, NeighbourEvidence
from .late_fusion import LateFusionSVM, plain_param

# The file format of save / load, and the fitted arrays stored as they are.
CLASSIFIER_FORMAT = "pedphone-activity-classifier/2"
_CLASSIFIER_ARRAYS = ("mean_rel_joints_", "X_", "y_", "H_", "folds_", "train_scores_", "train_idx_")


def _check_stored_params(clf) -> None:
    """The parameters a stored classifier may hold (``_check_params`` checks the others)."""
    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)

    if not (number(clf.C) and clf.C > 0):
        raise ValueError(f"C must be a positive number, got {clf.C!r}")
    if not (clf.gamma in ("scale", "auto") or (number(clf.gamma) and clf.gamma > 0)):
        raise ValueError(f"gamma must be 'scale', 'auto' or a positive number, got {clf.gamma!r}")
    if clf.class_weight not in (None, "balanced", "cv"):
        raise ValueError(f"class_weight must be None, 'balanced' or 'cv', got {clf.class_weight!r}")
    if not isinstance(clf.kernel, str):
        raise ValueError(f"kernel must be a name, got {clf.kernel!r}")
    for name in ("probability", "quiet"):
        if not isinstance(getattr(clf, name), bool):
            raise ValueError(f"{name} must be true or false, got {getattr(clf, name)!r}")


def save_classifier(clf, path, made_from: str | None = None) -> Path:
    """Write the fitted classifier atomically as an .npz without pickles
    (:func:`~pedphone_lib.io.save_state`): its parameters (upstream models not stored),
    :data:`FITTED_ATTRIBUTES` (the neighbour tree is rebuilt from ``X_`` on load) and,
    when given, ``made_from_`` (the key of the pose estimates its cues came from)."""
    clf._check_fitted()
    params = {k: plain_param(getattr(clf, k)) for k in clf._saved_params()}
    ex = clf.exemplars_
    arrays = {"exemplars_ped_exemplar": ex.ped_exemplar, "exemplars_is_phone": ex.is_phone,
              **{k: getattr(clf, k) for k in _CLASSIFIER_ARRAYS}}
    if clf.train_ids_ is not None:
        arrays["train_ids_"] = np.asarray(clf.train_ids_).astype(str)
    meta = {"format": CLASSIFIER_FORMAT, "params": params, "K_": int(clf.K_),
            "fit_notes_": [str(n) for n in clf.fit_notes_], "fusion": None}
    if made_from is not None:
        meta["made_from_"] = str(made_from)
    if clf.fusion_ is not None:
        meta["fusion"], fusion_arrays = clf.fusion_.state()
        arrays.update({f"fusion.{k}": v for k, v in fusion_arrays.items()})
    save_state(path, meta, arrays)
    return Path(path)


def load_classifier(cls, path, pose_estimator=None, gaze_extractor=None, ensemble=None,
                    made_from: str | None = None):
    """The ``cls`` (an ``ActivityClassifier``) written by :func:`save_classifier`: its
    parameters, exactly its ``FITTED_ATTRIBUTES`` and ``made_from_`` if stored; a file missing one of them,
    holding another key, or not such a file (a pickle is refused unread) raises
    ``ValueError`` naming it.  With ``made_from`` (the key of the current pose estimates)
    raise :class:`~pedphone_lib.paths.StaleStageOutput`, naming notebook 05, unless it
    was fitted on cues from those estimates."""
    rerun = f"fit and save it again (notebook 05 writes the stage's, {stage_notebook('05')})"
    try:
        meta, arrays = load_state(path, CLASSIFIER_FORMAT, "ActivityClassifier")
    except StateFileError as e:
        raise ValueError(f"{e}; {rerun}") from None
    obj = cls(pose_estimator=pose_estimator, gaze_extractor=gaze_extractor, ensemble=ensemble)
    want = {"exemplars_ped_exemplar", "exemplars_is_phone", *_CLASSIFIER_ARRAYS}
    fusion_keys = {k for k in arrays if k.startswith("fusion.")}
    missing = sorted(want - set(arrays)) + sorted({"params", "K_", "fit_notes_", "fusion"} - set(meta))
    if missing:
        raise ValueError(f"{path}: ActivityClassifier file lacks key(s) {missing}; {rerun}")
    unknown = sorted(set(arrays) - want - fusion_keys - {"train_ids_"}) + sorted(
        set(meta) - {"format", "params", "K_", "fit_notes_", "fusion", "made_from_"})
    params = meta["params"]
    if not isinstance(params, dict):
        raise ValueError(f"{path}: ActivityClassifier parameters are not a mapping; {rerun}")
    unknown += sorted(set(params) - set(obj._saved_params()))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in an ActivityClassifier file; {rerun}")
    if made_from is not None:
        paths.require_made_from(meta.get("made_from_"), str(made_from), path, stage_notebook("05"),
                                "pose estimates (01_pose/estimates_singles.npz)")
    try:
        params = {k: tuple(v) if k == "cues" and isinstance(v, list) else v for k, v in params.items()}
        obj.set_params(**params)
        obj._check_params()
        _check_stored_params(obj)
        obj.exemplars_ = ExemplarIndex(ped_exemplar=arrays["exemplars_ped_exemplar"].astype(np.int64),
                                       is_phone=arrays["exemplars_is_phone"].astype(bool))
        for k in _CLASSIFIER_ARRAYS:
            if not np.issubdtype(arrays[k].dtype, np.number):
                raise ValueError(f"{k} holds {arrays[k].dtype} values, not numbers")
            setattr(obj, k, arrays[k])
        obj.y_ = obj.y_.astype(np.int64)
        obj.K_ = int(meta["K_"])
        obj.train_ids_ = arrays["train_ids_"] if "train_ids_" in arrays else None
        obj.fit_notes_ = tuple(str(n) for n in meta["fit_notes_"])
        obj.evidence_ = NeighbourEvidence(obj.X_, obj.y_, obj.H_, obj.exemplars_)
        obj.fusion_ = None
        if meta["fusion"] is not None:
            obj.fusion_ = LateFusionSVM.from_state(meta["fusion"], {k[len("fusion."):]: arrays[k]
                                                                    for k in fusion_keys}, str(path))
        elif fusion_keys:
            raise ValueError("fusion arrays without fusion settings")
        n = len(obj.y_)
        if obj.X_.shape != (n, obj.X_.shape[1]) or len(obj.train_scores_) != n or len(obj.folds_) != n:
            raise ValueError(f"train arrays of different lengths (y {n}, X {obj.X_.shape}, "
                             f"scores {obj.train_scores_.shape}, folds {obj.folds_.shape})")
    except (TypeError, ValueError, KeyError, AttributeError) as e:
        raise ValueError(f"{path}: ActivityClassifier file with bad contents ({e}); {rerun}") from None
    if "made_from_" in meta:
        obj.made_from_ = str(meta["made_from_"])
    return obj
