"""The other Stanford 40 classes as more variety of "none".

The phone question's eight classes hold 600 "none" photos, all of them confusers (drinking,
smoking, reading, ...).  The 32 other classes show people doing everything else.  Adding them
to the training set as "none" asks whether the classifier learns "none" better from that
variety, measured on the same eight-class photos as before.

Their joints must be estimates, as every training photo's are (a classifier trained on
keypoint geometry for "none" and estimated geometry for the phone classes would learn the
difference between the two), and held out: each added photo's joints come from a network
pre-trained on real people that never saw that photo's keypoints (:func:`held_out_joints`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .. import profiles
from ..data.stanford40 import available_classes, concat_sets
from ..metrics import accuracy_summary, bootstrap_balanced_difference
from .crossval import cross_validate
from .pipeline import read_set_images
from .pretrain import PRETRAIN_SETTINGS, PretrainError, pretrain_on_photos, pretraining_photos

# Photos of the other classes added per profile by default (profiles.py, "photos"; a seeded choice, as even across
# the classes as their counts allow); None = all of them.
N_OTHERS = {p: st["n_other_photos"] for p, st in profiles.by_profile("photos").items()}


def choose_others(pool, n: int | None, seed: int = 0) -> np.ndarray:
    """Rows (sorted) of ``pool`` (a Stanford 40 set): ``n`` photos spread evenly over its
    classes (a class with fewer photos gives all it has, the rest go to the others), seeded;
    all rows when ``n`` is None or not below the pool's size."""
    names = np.asarray(pool.class_names).astype(str)
    if n is None or n >= len(names):
        return np.arange(len(names))
    if n < 1:
        raise ValueError(f"choose_others: n must be >= 1, got {n}")
    rng = np.random.default_rng(seed)
    queues = {c: list(rng.permutation(np.flatnonzero(names == c))) for c in sorted(set(names.tolist()))}
    out = []
    while len(out) < n:      # one photo per class per round, classes in a seeded order
        for c in rng.permutation(sorted(k for k, q in queues.items() if q)):
            if len(out) < n:
                out.append(queues[c].pop())
    return np.sort(np.asarray(out, np.int64))


def held_out_joints(pipe, root: str | Path, photos, images: Sequence[np.ndarray], exclude_ids: Sequence[str],
                    n_splits: int = 1, cache_dir: str | Path | None = None, log=print) -> np.ndarray:
    """Estimated joints (N, 8, 2) px of ``photos`` (a Stanford 40 set of ``root``), each from
    a network pre-trained on real people without that photo's keypoints.

    ``photos`` is cut into ``n_splits`` seeded parts; for each part the synthetic-trained
    network of ``pipe`` is pre-trained (the profile's :data:`PRETRAIN_SETTINGS`) on the root's
    photos outside ``exclude_ids`` and outside that part, then estimates the part's joints.
    ``n_splits`` 1 suits a part of a larger pool (pre-train on the rest); 2 or more a set that
    is the whole pool.  The networks are cached in ``cache_dir`` by their content hash.
    """
    pipe._need_upstream()
    pst = PRETRAIN_SETTINGS[pipe.profile]
    ids = np.asarray(photos.ids).astype(str)
    n_splits = max(int(n_splits), 1)
    split = np.random.default_rng(pipe.seed).permutation(len(ids)) % n_splits
    joints = np.full((len(ids), 8, 2), np.nan)
    boxes = np.asarray(photos.boxes, float)
    for s in range(n_splits):
        part = np.flatnonzero(split == s)
        try:
            pool = pretraining_photos(root, exclude_ids=np.concatenate([np.asarray(exclude_ids, str), ids[part]]),
                                      max_photos=pst["max_photos"], seed=pipe.seed)
        except PretrainError as e:
            raise PretrainError(f"held-out joints of part {s + 1} of {n_splits}: {e}") from None
        cache = None if cache_dir is None else Path(cache_dir) / f"cpm_real_pretrained_others_{s}of{n_splits}.pt"
        net = pretrain_on_photos(pipe.pose_synthetic_, pool, epochs=pst["epochs"], lr=pst["lr"], trim=pst["trim"],
                                 seed=pipe.seed, cache=cache, device=pipe.device, log=log)
        joints[part] = net.predict([images[i] for i in part], boxes[part])["joints"]
        log(f"other classes: joints of {len(part)} photos from a network pre-trained on {len(pool)} others")
    return joints


def other_class_photos(root: str | Path, ds):
    """The photos of ``root``'s classes that ``ds`` (the evaluated set) does not hold: not its
    own classes' unscored photos, which carry their classes' labels, not "none"."""
    evaluated = set(np.asarray(ds.class_names).astype(str).tolist())
    return pretraining_photos(root, exclude_ids=ds.ids,
                              classes=[c for c in available_classes(root) if c not in evaluated])


def cross_validate_with_others(pipe, ds, images: Sequence[np.ndarray], joints: np.ndarray, root: str | Path,
                               n_others: int | None = None, n_folds: int = 5, baseline=None,
                               cache_dir: str | Path | None = None, log=print) -> dict:
    """The cross-validation of :func:`~.crossval.cross_validate` over the evaluated photos
    ``ds`` (with their cross-fitted ``joints``), with ``n_others`` photos of the root's classes
    that ``ds`` does not hold (None: the profile's :data:`N_OTHERS`) in every fold's training
    set, with their classes' activities ("none" for every class without a phone mapping).

    The scored photos fall into the same folds as without the others, so the predictions
    pair row by row with those of a plain run.  Only the fusion of the pose-only and full
    cue sets (and the ``baseline``, trained on the same photos) are predicted.

    Returns dict: ``pred`` {"fusion/pose_only", "fusion/pose_hands_gaze"[, "baseline"]: (N,)}
    for the rows of ``ds``; ``folds`` (N,); ``n_others``; ``classes`` of the added photos.
    """
    pool = other_class_photos(root, ds)
    rows = choose_others(pool, N_OTHERS[pipe.profile] if n_others is None else n_others, pipe.seed)
    others = pool.subset(rows)
    o_img = read_set_images(others)
    o_joints = held_out_joints(pipe, root, others, o_img, ds.ids, n_splits=1 if len(rows) < len(pool) else 2,
                               cache_dir=cache_dir, log=log)
    n = len(ds)
    cv = cross_validate(pipe, concat_sets(ds, others), list(images) + o_img, np.concatenate([joints, o_joints]),
                        n_folds=n_folds, cue_sets=("pose_only", "pose_hands_gaze"), methods=("fusion",),
                        baseline=baseline, unbalanced=False, train_only=np.arange(n + len(others)) >= n)
    return {"pred": {k: v[:n] for k, v in cv["pred"].items()}, "folds": cv["folds"][:n], "n_others": len(others),
            "classes": sorted(set(others.class_names.tolist()))}


def comparison_rows(y: np.ndarray, plain: dict, wider: dict, n_others: int, n_boot: int = 2000,
                    seed: int = 0) -> list[list]:
    """Rows of the table "does a wider none help": for each of fusion, pose-only fusion and
    the baseline present in both ``plain`` and ``wider`` ({name: (N,) predictions}), the
    per-class recall and balanced accuracy trained without and with the other classes, and
    the paired bootstrap interval of the difference (with - without)."""
    names = (("fusion/pose_hands_gaze", "multi-cue fusion"), ("fusion/pose_only", "pose only (fusion)"),
             ("baseline", "baseline: person HOG + linear SVM"))
    out = []
    for key, label in names:
        if key not in plain or key not in wider:
            continue
        b = bootstrap_balanced_difference(y, wider[key], plain[key], n_boot=n_boot, seed=seed)
        for training, p in (("eight classes", plain[key]), (f"+ {n_others} other-class photos as none", wider[key])):
            s = accuracy_summary(y, p)
            out.append([label, training, *s["per_class_accuracy"].values(), s["balanced_accuracy"],
                        *((b["diff"], b["ci"][0], b["ci"][1]) if p is wider[key] else ("", "", ""))])
    return out


COMPARISON_COLUMNS = ["method", "training set", "none", "texting", "phone_call", "balanced",
                      "difference", "ci low", "ci high"]


__all__ = ["COMPARISON_COLUMNS", "N_OTHERS", "choose_others", "comparison_rows", "cross_validate_with_others",
           "held_out_joints", "other_class_photos"]
