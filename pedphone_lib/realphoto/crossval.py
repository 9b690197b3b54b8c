"""Cross-validation of the real-photo method over photos, and the pose diagnosis's
"what if these joints were the detector's"."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from ..classify.diagnosis import annotated_or_estimated
from ..classify.fusion import CUE_SETS
from ..constants import JOINTS, N_CLASSES
from ..data.schema import PedestrianSet, content_key
from ..hands import ExemplarSVMEnsemble
from ..io import plain, read_npz_cache, save_npz
from ..keys import array_key, code_key, file_digest, images_key, json_key
from ..data.stanford40 import folds_by_label
from ..metrics import accuracy_summary, cue_auc
from .fusion_variants import classifier_variant, extended_fusion
from .pipeline import Cues, RealPhotoPipeline, derived_objects


def cross_validate(pipe: RealPhotoPipeline, ds: PedestrianSet, images: Sequence[np.ndarray],
                   joints: np.ndarray, n_folds: int = 5, cue_sets: Sequence[str] | None = None,
                   methods: Sequence[str] = ("fusion", "map"), baseline=None, unbalanced: bool = True,
                   progress=None, extra: dict | None = None, train_only: np.ndarray | None = None,
                   landmarks: bool | None = None, cache: str | Path | None = None,
                   hand_joints: np.ndarray | None = None, gaze: tuple | None = None) -> dict:
    """K-fold cross-validated predictions of every cue set and decision method.

    Folds are stratified by the Stanford 40 class (so every fold has each "none" class) or
    by activity.  In each fold the ESVM ensemble, the pose kNN and the fusion SVMs see only
    the training folds; ``joints`` are the (cross-fitted) estimated joints of all rows.

    Returns dict: ``folds`` (N,); ``pred`` {"method/cues": (N,)} (plus
    "fusion/pose_hands_gaze/unbalanced" with ``unbalanced``, and "baseline" with a
    ``baseline`` estimator that has ``fit_features``/``predict_features``); ``terms`` the
    held-out evidence terms of the full model (gaze, hand, prior (N, 3)); ``idx`` (N, K)
    the pose neighbours as global rows; ``proba`` (N, 3) of the full model;
    ``best_exemplar`` (N, 2) global row of the pedestrian whose hand exemplar matched each
    hand best (-1 none), ``best_exemplar_hand`` (N, 2) which of its hands, ``best_p`` (N, 2)
    the calibrated score; ``objects``
    (N, 2) derived labels; ``cues`` the :class:`Cues`.

    ``extra`` {name: cross-fitted scores of a cue beyond the paper's, as
    :func:`.hand_object.nested_scores` returns them for these ``folds``} adds the predictions
    "fusion/pose_hands_gaze+<name>", "fusion/pose_only+<name>" and "fusion/<name>_only": the
    fusion SVMs of the same kind with those columns beside the paper's.

    With ``landmarks`` (None: ``pipe.landmark_cues``) the landmark cue's cross-fitted scores
    join ``extra`` as ``"landmarks"`` (the predictions "fusion/pose_hands_gaze+landmarks", ...).
    ``extra_scores`` {name: (N, 3)} holds each extra cue's own held-out scores (for the
    landmark cue: its classifier's activity probabilities, the cue alone).

    ``train_only`` (N,) bool marks rows that join every fold's training set and are never
    scored (their ``folds`` entry is -1 and their predictions stay -1): e.g. photos of other
    classes added as more variety of "none".  The folds are drawn over the other rows alone,
    so the scored rows fall into the same folds with and without them.

    ``hand_joints`` (N, 8, 2) px place the hand windows instead of ``joints`` (which still
    give the pose neighbours, the head crops and the objects' hands).

    ``gaze`` (features (N, 169), valid (N,)) replaces the gaze network's features in every
    fold (e.g. maps from the face points, :func:`.face_gaze.face_gaze_maps`).

    ``cache`` (an .npz path): the held-out results are stored there with a key of every input
    (the photos' content and pixels, the joints, the folds, the pipeline's settings and the
    gaze network's file, the ESVM settings, the baseline's parameters, the extra scores) and
    read back while that key is unchanged; the cues are recomputed (a few seconds), the folds'
    fits are not.
    """
    cue_sets = list(CUE_SETS) if cue_sets is None else list(cue_sets)
    y = np.asarray(ds.activity, int)
    boxes = np.asarray(ds.boxes, float)
    strat = ds.class_names if hasattr(ds, "class_names") else y
    n = len(ds)
    if train_only is not None and extra:
        raise ValueError("cross_validate: extra cue scores cover the scored rows only; give extra or train_only")
    landmarks = bool(getattr(pipe, "landmark_cues", False)) if landmarks is None else bool(landmarks)
    if landmarks and train_only is not None:
        raise ValueError("cross_validate: the landmark cue's scores cover the scored rows only; "
                         "turn landmark_cues off or give no train_only")
    scored = np.ones(n, bool) if train_only is None else ~np.asarray(train_only, bool)
    if scored.shape != (n,):
        raise ValueError(f"cross_validate: train_only has shape {np.shape(train_only)}, expected ({n},)")
    folds = np.full(n, -1, np.int64)
    folds[scored] = folds_by_label(np.asarray(strat)[scored], n_folds, pipe.seed)
    if landmarks:    # beyond the paper: 3 more fusion columns (see RealPhotoPipeline)
        extra = {**(extra or {}), "landmarks": pipe.landmark_scores_cv(ds, images, folds)}
    cues = pipe.compute_cues(images, boxes, joints, training=True, hand_joints=hand_joints)
    if gaze is not None:
        g, v = np.asarray(gaze[0], float), np.asarray(gaze[1], bool)
        if g.shape != cues.gaze.shape or v.shape != (n,):
            raise ValueError(f"cross_validate: gaze features {g.shape} / valid {v.shape}, expected "
                             f"{cues.gaze.shape} / ({n},)")
        cues = Cues(cues.joints, cues.hand, g, v)
    objects = derived_objects(ds, joints)
    result_key = None
    if cache is not None:
        result_key = _result_key(pipe, ds, images, joints, folds, {
            "what": "real-photo cross-validation", "cue_sets": list(cue_sets), "methods": list(methods),
            "unbalanced": bool(unbalanced),
            "baseline": None if baseline is None else [type(baseline).__name__, _init_params(baseline)],
            "hand_joints": None if hand_joints is None else array_key(hand_joints),
            "extra": {name: [array_key(sc["test"]), {str(f): array_key(v) for f, v in sc["train"].items()}]
                      for name, sc in (extra or {}).items()},
            # only when given, so that the keys of runs with the network's gaze stay as they were
            **({} if gaze is None else {"gaze": [array_key(cues.gaze), array_key(cues.gaze_valid)]})})
        stored = _read_result(cache, result_key)
        if stored is not None:
            pipe.log(f"cross-validation: photos, joints, folds and settings unchanged; reusing {Path(cache).name}")
            return {**stored, "objects": objects, "cues": cues}
    pred = {f"{m}/{c}": np.full(n, -1) for m in methods for c in cue_sets}
    if unbalanced:
        pred["fusion/pose_hands_gaze/unbalanced"] = np.full(n, -1)
    proba = np.zeros((n, N_CLASSES))
    terms = {k: np.zeros((n, N_CLASSES)) for k in ("gaze", "hand", "prior")}
    idx = np.zeros((n, pipe.K), np.int64)
    best = np.full((n, 2), -1, np.int64)
    best_hand = np.full((n, 2), -1, np.int64)
    best_p = np.zeros((n, 2))
    base_feats = None
    if baseline is not None:
        base_feats = baseline.features(images, boxes)
        base_flip = baseline.features(images, boxes, flip=True) if getattr(baseline, "flip", False) else None
        pred["baseline"] = np.full(n, -1)
    for f in range(n_folds):
        tr, te = np.flatnonzero(folds != f), np.flatnonzero(folds == f)
        ens, clf = pipe.fit_classifier(boxes[tr], y[tr], objects[tr], cues.subset(tr))
        t = pipe.terms(clf, ens, cues.subset(te), boxes[te])
        for m in methods:
            for c in cue_sets:
                same = m == clf.method and c == clf.cues
                pred[f"{m}/{c}"][te] = (clf if same else classifier_variant(clf, c, m, pipe.balance)).decide(t)
        for name, sc in (extra or {}).items():
            for c, key in (("pose_hands_gaze", f"pose_hands_gaze+{name}"), ("pose_only", f"pose_only+{name}"),
                           ((), f"{name}_only")):
                fu = extended_fusion(clf, sc["train"][f][tr], c, pipe.balance)
                pred.setdefault(f"fusion/{key}", np.full(n, -1))[te] = fu.predict(
                    np.hstack([t["scores"], sc["test"][te]]))
        if unbalanced:
            pred["fusion/pose_hands_gaze/unbalanced"][te] = classifier_variant(
                clf, "pose_hands_gaze", "fusion", balance=False).decide(t)
        proba[te] = clf.decide_proba(t)
        for k in terms:
            terms[k][te] = t[k]
        kk = t["idx"].shape[1]
        idx[te, :kk] = tr[t["idx"]]
        p = ens.score_features(cues.hand.subset(te))
        ex, pb, _ = ens.best_match(p)
        exs = np.maximum(ex, 0)
        best[te] = np.where(ex >= 0, tr[ens.exemplar_ped_[exs]], -1)
        best_hand[te] = np.where(ex >= 0, ens.exemplar_hand_[exs], -1)
        best_p[te] = pb
        if baseline is not None:
            bl = baseline.fit_features(base_feats[tr], y[tr], None if base_flip is None else base_flip[tr])
            pred["baseline"][te] = bl.predict_features(base_feats[te])
        if progress is not None:
            progress(f + 1, n_folds)
    out = {"folds": folds, "pred": pred, "proba": proba, "terms": terms, "idx": idx,
           "best_exemplar": best, "best_exemplar_hand": best_hand, "best_p": best_p,
           "extra_scores": {name: np.asarray(sc["test"], float) for name, sc in (extra or {}).items()}}
    if result_key is not None:
        _write_result(cache, result_key, out)
    return {**out, "objects": objects, "cues": cues}


# The result's arrays by name; "pred", "terms" and "extra_scores" are {name: array}.
_PLAIN = ("folds", "proba", "idx", "best_exemplar", "best_exemplar_hand", "best_p")
_NESTED = ("pred", "terms", "extra_scores")


# The modules whose code computes a cross-validation's held-out results: the cues, the
# exemplar SVMs, the gaze features, the fusion and the scores.  An edit of any of them
# makes the stored results stale.
CV_CODE = ("realphoto", "hands", "classify", "gaze", "baseline", "metrics")


def _result_key(pipe, ds, images, joints, folds, call: dict) -> str:
    """Key of everything held-out results on these photos depend on: the pipeline's settings,
    its gaze network's file, the ESVM settings, the photos, their pixels, the joints, the
    folds, the code of :data:`CV_CODE`, and ``call`` (what the caller adds: its own arguments)."""
    fields = {f.name: getattr(pipe, f.name) for f in dataclasses.fields(pipe)
              if f.name not in ("landmark_cache", "device", "log", "timings")}
    gaze = getattr(pipe, "upstream_", {}).get("gaze")
    return json_key({
        "pipeline": fields, "gaze_network": file_digest(gaze).hex() if gaze else None,
        "esvm": ExemplarSVMEnsemble.for_profile(pipe.profile, seed=pipe.seed).config(),
        "photos": content_key(ds), "images": images_key(images), "joints": array_key(joints),
        "shape": list(np.shape(joints)), "folds": np.asarray(folds).tolist(), "code": code_key(*CV_CODE), **call})


def _init_params(obj) -> dict | str:
    """A dataclass's constructor arguments (its fitted state aside), else its repr."""
    if dataclasses.is_dataclass(obj):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}
    return repr(obj)


def _write_result(path, key: str, out: dict) -> None:
    names = list(_PLAIN) + [f"{group}/{k}" for group in _NESTED for k in out[group]]
    arrays = {f"a{i}": (out[n] if n in _PLAIN else out[n.split("/", 1)[0]][n.split("/", 1)[1]])
              for i, n in enumerate(names)}
    save_npz(path, key=np.array(key), names=np.array(json.dumps(names)), **arrays)


def _read_result(path, key: str) -> dict | None:
    z = read_npz_cache(path, key)
    if z is None:
        return None
    names = json.loads(str(z["names"]))
    out = {group: {} for group in _NESTED}
    for i, n in enumerate(names):
        if n in _PLAIN:
            out[n] = z[f"a{i}"]
        else:
            group, k = n.split("/", 1)
            out[group][k] = z[f"a{i}"]
    return out


def keypoint_joints(estimated: np.ndarray, keypoints: np.ndarray, names: Sequence[str] | None = None) -> np.ndarray:
    """The estimated joints (N, J, 2) with the joints ``names`` (all when None) taken from
    ``keypoints`` (N, J, 2, NaN where missing) wherever those exist: the pose diagnosis's
    "what if these joints were as good as the detector's"."""
    est = np.asarray(estimated, float)
    kp_all = np.asarray(keypoints, float)
    if est.shape != kp_all.shape:
        raise ValueError(f"keypoint_joints: estimated {est.shape} and keypoints {kp_all.shape} differ")
    unknown = [n for n in (names or ()) if n not in JOINTS]
    if unknown:
        raise ValueError(f"keypoint_joints: unknown joints {unknown}, expected names from {JOINTS}")
    jj = list(range(len(JOINTS))) if names is None else [JOINTS.index(n) for n in names]
    kp = np.full_like(est, np.nan)
    kp[:, jj] = kp_all[:, jj]
    return annotated_or_estimated(kp, est)[0]


def fold_cue_auc(pipe: RealPhotoPipeline, ds: PedestrianSet, images: Sequence[np.ndarray], joints: np.ndarray,
                 fold: int = 0, n_folds: int = 5, cache: str | Path | None = None) -> dict:
    """The evidence terms' held-out ROC AUC (:func:`cue_auc`) and the fusion's accuracy on one
    fold of the same stratified split as :func:`cross_validate`, for given ``joints`` -- a
    cheap way to ask how the cues would do with other joints (e.g. the automatic keypoints).

    ``cache`` (an .npz path): the result is stored there under a key of every input (as
    :func:`cross_validate`'s) and read back while it is unchanged."""
    y = np.asarray(ds.activity, int)
    strat = ds.class_names if hasattr(ds, "class_names") else y
    folds = folds_by_label(strat, n_folds, pipe.seed)
    tr, te = np.flatnonzero(folds != fold), np.flatnonzero(folds == fold)
    key = None
    if cache is not None:
        key = _result_key(pipe, ds, images, joints, folds, {"what": "one fold's cue AUC", "fold": int(fold)})
        z = read_npz_cache(cache, key)
        if z is not None:
            pipe.log(f"fold cue AUC: photos, joints and settings unchanged; reusing {Path(cache).name}")
            return {**json.loads(str(z["result"])), "rows": z["rows"]}
    sub = [images[i] for i in np.concatenate([tr, te])]
    boxes = np.asarray(ds.boxes, float)
    cues = pipe.compute_cues(sub, np.concatenate([boxes[tr], boxes[te]]), np.concatenate([joints[tr], joints[te]]),
                             training=True)
    ctr, cte = cues.subset(np.arange(len(tr))), cues.subset(np.arange(len(tr), len(tr) + len(te)))
    ens, clf = pipe.fit_classifier(boxes[tr], y[tr], derived_objects(ds.subset(tr), joints[tr]), ctr)
    t = pipe.terms(clf, ens, cte, boxes[te])
    out = {"auc": cue_auc({k: t[k] for k in ("gaze", "hand", "prior")}, y[te]),
           "summary": plain(accuracy_summary(y[te], clf.decide(t)))}
    if key is not None:
        save_npz(cache, key=np.array(key), result=np.array(json.dumps(out)), rows=te)
    return {**out, "rows": te}
