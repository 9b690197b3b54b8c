"""What a perfect pose estimate would give: the cues recomputed from the annotated joints.

A diagnostic of the synthetic data's results, never part of the method (which sees only
estimated joints at test time).  Three things downstream of the pose network depend on
the joints: the 23-d pose feature (its neighbours), the hand windows the exemplar SVMs
score (placed by elbow and wrist, eq. 1) and the head crop the gaze pathway reads.  Each
can be fed the annotated joints on its own, for train and test pedestrians alike, and
the fusion classifier refitted: the accuracy each swap recovers is the accuracy that
pose errors cost through that cue.

Typical use (the arrays of :func:`~pedphone_lib.classify.load_stage_cues`)::

    alt = annotated_cues(cues, ensemble, gaze_extractor)
    rows, fitted = cue_source_rows(cues, alt, K=100)
"""
from __future__ import annotations

import numpy as np

from .. import metrics, paths
from ..io import read_npz_cache, stored_key
from ..paths import join_by_ids
from ..pose.stage import annotated_or_estimated
from .pipeline import ActivityClassifier

# The three uses of the joints, in the order of the rows' columns.
CUE_SOURCES = ("pose", "hand", "gaze")
# The swaps reported: none (the method), each cue alone, all three.
SWAPS = ((), ("pose",), ("hand",), ("gaze",), ("pose", "hand", "gaze"))


def annotated_joints(cues: dict) -> tuple[np.ndarray, int]:
    """The annotated joints (N, 8, 2) px of ``cues["dataset"]``, missing ones filled with
    the estimates (:func:`annotated_or_estimated`); and how many were filled."""
    return annotated_or_estimated(cues["dataset"].joints, cues["joints"])


def load_annotated_scores(profile: str, seed: int, ids, made_from: str | None = None) -> np.ndarray | None:
    """The exemplar scores on annotated-joint windows that notebook 03 stores
    (``03_esvm/scores_singles_annotated.npz``), in the order of ``ids``; None when that
    file is absent, damaged or, with ``made_from`` (the key of the current pose estimates,
    ``load_stage_cues(...)["estimates_key"]``), made from others (then
    :func:`annotated_cues` computes them)."""
    z = read_npz_cache(paths.artefact(profile, seed, "esvm_scores_annotated"))
    if z is None or (made_from is not None and stored_key(z, "made_from") != made_from):
        return None
    return z["p"][join_by_ids(ids, z["ids"], paths.artefact_label("esvm_scores_annotated"))]


def annotated_cues(cues: dict, ensemble, gaze_extractor, p=None) -> dict:
    """The joint-dependent cues of every pedestrian of ``cues`` from the annotated joints.

    Args:
        cues: the dict of :func:`~pedphone_lib.classify.load_stage_cues` (its
            ``dataset``, ``boxes`` and estimated ``joints``).
        ensemble: the fitted ``ExemplarSVMEnsemble`` of notebook 03.
        gaze_extractor: the ``GazeFeatureExtractor`` of notebook 04.
        p: the exemplar scores on the annotated windows when already at hand (N, 2, E),
            e.g. from :func:`load_annotated_scores`; None computes them.
    Returns:
        ``joints`` (N, 8, 2) px, ``p`` (N, 2, E) calibrated exemplar scores on the hand
        windows those joints place, ``gaze`` (N, 169) features of the head they place,
        and ``n_filled``, the annotated joints that were missing (estimate used).
    """
    ds = cues["dataset"]
    joints, n_filled = annotated_joints(cues)
    if p is None:
        p = ensemble.score_features(ensemble.features(ds, joints, ds.boxes))
    p = np.asarray(p, dtype=np.float32)
    if p.shape != np.shape(cues["p"]):
        raise ValueError(f"scores from the annotated windows have shape {p.shape}, the stage's {np.shape(cues['p'])}: "
                         "the ensemble is not the one that scored the stage's cues")
    gaze, _ = gaze_extractor.transform_dataset(ds, joints)
    return {"joints": joints, "p": p, "gaze": gaze, "n_filled": n_filled}


def cue_source_rows(cues: dict, alt: dict, K: int = 100, n_folds: int = 5, seed: int = 0,
                    swaps=SWAPS, cue_set: str = "pose_hands_gaze", known: dict | None = None
                    ) -> tuple[list[list], dict]:
    """Fusion test accuracy with each cue's joints taken from ``alt`` (annotated) or
    ``cues`` (estimated).

    For each swap (a tuple of names from :data:`CUE_SOURCES`) the whole classifier is
    refitted on the train split (kNN, cross-validated score vectors, fusion SVMs on
    ``cue_set``) with the swapped cues on both splits, then tested.  Returns one row per
    swap: ``[pose_joints, hand_joints, gaze_joints, acc_none, acc_texting,
    acc_phone_call, overall]``, each source "estimated" or "annotated"; and a dict
    from each swap to its fitted classifier and test evidence terms ``(clf, terms)``
    (to refit the fusion on other cue sets without a new kNN).  ``known`` maps a swap to
    an already fitted ``(clf, terms)`` (e.g. ``{(): ...}`` for the method's own
    classifier), which is used instead of a refit.
    """
    te = cues["split"] == "test"
    y = cues["activity"]
    names = {"pose": "joints", "hand": "p", "gaze": "gaze"}
    rows, fitted = [], {}
    for swap in swaps:
        bad = set(swap) - set(CUE_SOURCES)
        if bad:
            raise ValueError(f"unknown cue source(s) {sorted(bad)}: expected a subset of {CUE_SOURCES}")
        if known and tuple(swap) in known:
            clf, terms = known[tuple(swap)]
        else:
            src = {c: (alt if c in swap else cues)[names[c]] for c in CUE_SOURCES}
            # quiet: K beyond a small train split is cut (clf.K_ and clf.fit_notes_ say so)
            clf = ActivityClassifier(K=K, n_folds=n_folds, seed=seed, cues=cue_set, quiet=True).fit_stage_cues(
                cues, joints=src["pose"], gaze_features=src["gaze"], hand_scores=src["hand"])
            terms = clf.cue_terms(src["pose"][te], cues["boxes"][te], src["gaze"][te], src["hand"][te])
        fitted[tuple(swap)] = (clf, terms)
        pred = clf.decide(terms)
        rows.append([*("annotated" if c in swap else "estimated" for c in CUE_SOURCES),
                     *metrics.per_class_accuracy(y[te], pred), metrics.overall_accuracy(y[te], pred)])
    return rows, fitted
