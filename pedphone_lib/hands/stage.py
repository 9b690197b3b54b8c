"""Stage 03 (notebook 03): the exemplar-SVM ensemble's artefacts and its object-transfer table.

What the notebook writes under ``paths.work_dir(profile, seed, "03_esvm")``:
``ensemble.npz``, ``scores_singles.npz`` (``ids (N,)``, ``p (N, 2, E)``: every exemplar's
calibrated best score on each hand window of every single pedestrian, windows from the
estimated joints) and ``scores_singles_annotated.npz`` (the same on the windows the
annotated joints place; a diagnostic that notebook 06 reads, not used by the method).
Each stores ``made_from``, the key of the pose estimates its windows came from, which
``classify.stage.load_stage_cues`` checks.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from sklearn.metrics import precision_recall_fscore_support

from .. import paths
from ..constants import OBJECTS
from ..io import save_npz
from ..metrics import confusion_matrix
from ..pose.stage import annotated_or_estimated, estimates_key, load_estimates

STAGE = "03_esvm"


def stage_dir(profile: str, seed: int) -> Path:
    return paths.work_dir(profile, seed, STAGE)


def estimated_joints(profile: str, seed: int, ids) -> np.ndarray:
    """Notebook 01's estimated joints (N, 8, 2) image px of the pedestrians ``ids``, in that order."""
    est = load_estimates(profile, seed, "singles")
    return est["joints"][paths.join_by_ids(ids, est["ids"], "01_pose/estimates_singles.npz")]


def write_scores(profile: str, seed: int, ds, ens, joints: np.ndarray, train: np.ndarray, test: np.ndarray,
                 train_features, p_test: np.ndarray, exemplar_joints: str) -> dict:
    """Score every single pedestrian with every exemplar and write the stage's three files.

    ``joints`` (N, 8, 2) are the estimated joints of all of ``ds``; ``train_features`` the
    training ``HandFeatures`` the ensemble was fitted on (windows from the ``exemplar_joints``,
    "estimated" or "annotated"); ``p_test`` (N_test, 2, E) the test rows' scores.  The
    annotated-window scores fill a missing annotation with the estimate.

    Returns dict: ``p`` (N, 2, E) float32, ``p_annotated`` (N, 2, E), ``train_seconds`` the
    time to score the train rows, ``files`` the paths written.
    """
    work = stage_dir(profile, seed)
    made_from = np.array(estimates_key(profile, seed, "singles", dataset=ds))   # what later stages check
    t0 = time.perf_counter()
    if exemplar_joints == "estimated":
        p_train = ens.training_scores(train_features)      # reuses the calibration part's raw scores
    else:
        p_train = ens.score_features(ens.features(ds, joints, ds.boxes, rows=train))
    train_seconds = time.perf_counter() - t0
    p_all = np.zeros((len(ds), 2, len(ens.muted_)), dtype=np.float32)
    p_all[train] = p_train
    p_all[test] = p_test
    files = {"scores": save_npz(work / "scores_singles.npz", ids=ds.ids, p=p_all, made_from=made_from)}
    # the training windows already hold those of the train split when the exemplars were
    # fitted on annotated joints
    joints_ann, _ = annotated_or_estimated(ds.joints, joints)
    p_ann = np.zeros_like(p_all)
    if exemplar_joints == "annotated" and np.isfinite(ds.joints[train]).all():
        p_ann[train] = ens.training_scores(train_features)
    else:
        p_ann[train] = ens.score_features(ens.features(ds, joints_ann, ds.boxes, rows=train))
    p_ann[test] = ens.score_features(ens.features(ds, joints_ann, ds.boxes, rows=test))
    files["scores_annotated"] = save_npz(work / "scores_singles_annotated.npz", ids=ds.ids, p=p_ann,
                                          made_from=made_from)
    files["ensemble"] = ens.save(work / "ensemble.npz", exemplar_ids=ds.ids[train][ens.exemplar_ped_],
                                  made_from=made_from)
    return {"p": p_all, "p_annotated": p_ann, "train_seconds": train_seconds, "files": files}


def object_transfer(truth: np.ndarray, transferred: np.ndarray, transferred_annotated: np.ndarray,
                    majority: int) -> dict:
    """The object-transfer table: each hand takes the object of its best exemplar.

    ``truth`` (N, 2) object ids; ``transferred`` (N, 2) the best exemplar's object (-1 where
    no exemplar scored, which then takes the ``majority`` object); ``transferred_annotated``
    the same on windows the annotated joints place (the table's diagnostic last column).

    Returns dict: ``rows`` (one per object: name, test hands, recall, precision, F1,
    majority-baseline recall, recall on annotated-joint windows; then the overall
    accuracy row), ``cm`` / ``cm_majority`` / ``cm_annotated`` (n_objects, n_objects)
    counts, ``accuracy``, ``accuracy_majority``, ``accuracy_annotated``, ``no_match`` (hands
    without a scoring exemplar).
    """
    n_obj = len(OBJECTS)
    truth = np.asarray(truth).ravel()
    pred = np.where(transferred >= 0, transferred, majority).ravel()
    pred_ann = np.where(transferred_annotated >= 0, transferred_annotated, majority).ravel()
    labels = list(range(n_obj))
    prec, rec, _, support = precision_recall_fscore_support(truth, pred, labels=labels, zero_division=np.nan)
    # F1 is 0 where an object is never true or never transferred (0/0 precision or recall)
    f1 = precision_recall_fscore_support(truth, pred, labels=labels, zero_division=0)[2]
    _, rec_ann, _, _ = precision_recall_fscore_support(truth, pred_ann, labels=labels, zero_division=np.nan)
    cm = confusion_matrix(truth, pred, n_obj)
    cm_base = confusion_matrix(truth, np.full(truth.size, majority), n_obj)
    cm_ann = confusion_matrix(truth, pred_ann, n_obj)
    acc, acc_base, acc_ann = (np.trace(m) / m.sum() for m in (cm, cm_base, cm_ann))
    rows = []
    for o, name in enumerate(OBJECTS):
        rows.append([name, int(support[o]), rec[o], prec[o], f1[o], 1.0 if o == majority else 0.0, rec_ann[o]])
    rows.append(["overall accuracy", int(cm.sum()), acc, np.nan, np.nan, acc_base, acc_ann])
    return {"rows": rows, "cm": cm, "cm_majority": cm_base, "cm_annotated": cm_ann, "accuracy": acc,
            "accuracy_majority": acc_base, "accuracy_annotated": acc_ann,
            "no_match": int((np.asarray(transferred) < 0).sum())}


def reliability_bins(p: np.ndarray, hit: np.ndarray, n_bins: int = 10, min_count: int = 20) -> tuple:
    """Calibration check: the scores ``p`` in [0, 1] cut into ``n_bins`` equal bins; for each
    bin with at least ``min_count`` scores, (mean score, fraction of ``hit``, count)."""
    p, hit = np.asarray(p).ravel(), np.asarray(hit).ravel()
    bins = np.linspace(0, 1, n_bins + 1)
    which = np.clip(np.digitize(p, bins) - 1, 0, n_bins - 1)
    centres, freq, cnt = [], [], []
    for b in range(n_bins):
        m = which == b
        if m.sum() >= min_count:
            centres.append(p[m].mean())
            freq.append(hit[m].mean())
            cnt.append(int(m.sum()))
    return centres, freq, cnt


ESVM_MINING_COLUMNS = ["step", "new_negatives_per_exemplar", "exemplars_with_new", "violators_per_exemplar",
                       "objective"]


def esvm_mining_rows(log: list[dict]) -> list[list]:
    """Rows of :data:`ESVM_MINING_COLUMNS` from an ensemble's ``mining_log_``: one per mining
    round (its violators: pool windows scoring above -1 with the templates it starts from,
    per live exemplar) and a last row "final SVMs" (the violators the last fit leaves)."""
    if not log:
        raise ValueError("esvm_mining_rows: the mining log is empty (fit the ensemble first)")
    rows = [[f"round {r['round']}", r["mean_new_negatives"], r["exemplars_with_new"], r["mean_violators_in_pool"],
             r["mean_objective"]] for r in log]
    after = log[-1].get("mean_violators_after")
    if after is None:
        raise ValueError("esvm_mining_rows: the mining log has no final violators (an ensemble fitted by older code)")
    return rows + [["final SVMs", float("nan"), float("nan"), after, log[-1]["mean_objective"]]]
