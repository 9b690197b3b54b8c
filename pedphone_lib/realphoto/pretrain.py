"""Pose pre-training on real people: the paper's MPII step, done on photos that are not evaluated.

The paper's CPM saw tens of thousands of real people before it was fine-tuned on
pedestrians.  Ours starts from synthetic people; this module gives it real ones first: the
people of every Stanford 40 photo that the evaluation does not score (for the workbook's
cross-validation over the 8 phone-question classes, the 3,200 photos of the 32 other
classes), with their automatic COCO-17 keypoints mapped to the paper's joints by
:func:`~pedphone_lib.data.stanford40.coco_to_paper` as targets.  No evaluated photo's keypoints
reach this network, so the per-fold, cross-fitted fine-tuning that follows keeps every
evaluated estimate held-out.

The targets are treated like the fine-tuning's (implausible skeletons dropped, the trimmed
loss ignoring the worst-fitting joints of every batch), with the photo fine-tuning's
settings (whole box, same augmentation), starting from the synthetic-trained network.
Optionally a share of crops from the synthetic pose pre-training corpus is mixed in.

The trained network is cached as a checkpoint (written atomically) whose key hashes the
photos' bytes, boxes and keypoints, the synthetic rows mixed in, the settings, the seed and
the starting network: a re-run with nothing changed reuses it, any change retrains.
"""
from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import paths, profiles
from ..constants import JOINTS
from ..data import load_dataset
from ..data.schema import content_key
from ..data.stanford40 import available_classes, load_stanford40
from ..keys import json_key
from ..metrics import accuracy_summary, pck
from ..pose.cpm import build
from ..pose.estimator import PoseEstimator
from ..pose.settings import model_config
from ..pose.stage import train_or_load
from ..pose.train import PoseSamples, TRAIN_VERSION, prepare_samples
from .crossval import cross_validate
from .pipeline import pose_targets

# The profiles' settings of the real-people pre-training (profiles.py, "pretrain").  ``max_photos`` caps the photos
# used (a seeded choice; None = all); ``synthetic_share`` adds that many synthetic crops
# per real one from the pose pre-training corpus (0 = real people only); ``input_size``
# (None: the starting network's 96 x 48) gives the photo network a larger input, the
# synthetic network's weights carried over (every layer is a convolution or a global
# pooling); ``flip`` > 0 mirrors that share of the photo crops in training (joints swapped
# right <-> left) and averages each prediction with its mirror image.
# Why the full profile's values: 8 epochs on real people raise the held-out joints and the
# fusion, and mixing synthetic people in did worse on every count at more cost, so real
# people alone; a larger input or flips sharpen the joints but hardly move PCK@0.2 or the
# fusion, and a larger input would take the full profile past its time, so the defaults keep
# the synthetic network's input, unmirrored.  The measurements behind each choice: notebook
# 10, "Why these settings".
PRETRAIN_SETTINGS = profiles.by_profile("pretrain")


class PretrainError(ValueError):
    """Unusable pre-training photos or settings; the message says which."""


def pretraining_photos(root: str | Path, exclude_ids: Sequence[str] = (), classes: Sequence[str] | None = None,
                       split: str = "train", max_photos: int | None = None, seed: int = 0):
    """The Stanford 40 photos of ``root`` available for pose pre-training.

    Args:
        root: a Stanford 40 root (official layout).
        exclude_ids: photo ids (file stems) that are evaluated and must not be trained on.
        classes: classes to draw from (None: every class with a ``<class>_<split>.txt`` list).
        split: which lists to read.
        max_photos: keep at most this many (a seeded choice, stratified by nothing: uniform).
    Returns:
        a :class:`~pedphone_lib.data.stanford40.Stanford40Set` of the remaining photos.
    """
    names = list(classes) if classes is not None else available_classes(root, split)
    ds = load_stanford40(root, classes=names, split=split, check_images=False)
    keep = ~np.isin(np.asarray(ds.ids).astype(str), np.asarray(list(exclude_ids), dtype=str))
    rows = np.flatnonzero(keep)
    if max_photos is not None and len(rows) > int(max_photos):
        rows = np.sort(np.random.default_rng(seed).choice(rows, int(max_photos), replace=False))
    if len(rows) == 0:
        raise PretrainError(f"{root}: no photos left for pose pre-training once the evaluated ones are excluded")
    return ds.subset(rows)


def pretraining_targets(ds) -> tuple[np.ndarray, np.ndarray]:
    """(joints (N, 8, 2) px with NaN where unusable, usable (N,) bool) of a photo set: the
    same targets as the photo fine-tuning's (:func:`~pedphone_lib.realphoto.pose_targets`)."""
    return pose_targets(ds)


def photo_settings(init: PoseEstimator, lr: float, epochs: int, upper: float | None = 1.0) -> dict:
    """The starting network's settings with the photo schedule: fine-tuning block at ``lr``
    for ``epochs`` (no minimum iteration count) and the whole box (``upper``) in view."""
    st = copy.deepcopy(init.settings)
    st["finetune"] = {**st["finetune"], "min_iters": 0, "lr": float(lr), "epochs": int(epochs)}
    if upper is not None:
        st["upper"] = float(upper)
    return st


def photo_network(init: PoseEstimator, input_size: Sequence[int] | None = None, flip: float = 0.0) -> PoseEstimator:
    """A copy of ``init`` set up for photos: input ``input_size`` (H, W) px, multiples of 4
    (None: ``init``'s), its weights carried over, and ``flip`` the share of mirrored crops in
    training, with mirrored test predictions averaged in when ``flip`` > 0.  ``init`` is not
    modified; with neither change the copy is ``init`` itself."""
    if not 0.0 <= float(flip) <= 1.0:
        raise PretrainError(f"flip must be a share in [0, 1], got {flip}")
    size = tuple(init.settings["input_size"]) if input_size is None else tuple(int(v) for v in input_size)
    if len(size) != 2 or min(size) < 4 or any(v % 4 for v in size):
        raise PretrainError(f"input_size must be (H, W) px, positive multiples of 4, got {input_size}")
    if size == tuple(init.settings["input_size"]) and float(flip) == 0.0:
        return init
    st = copy.deepcopy(init.settings)
    st["input_size"] = size
    st["finetune"] = {**st["finetune"], "aug": {**st["finetune"].get("aug", {}), "flip": float(flip)}}
    st["flip_test"] = bool(st.get("flip_test", False) or flip > 0)
    model = build(model_config(st))
    model.load_state_dict(init.model.state_dict())     # same layers: only the maps' size changes
    key = None if init.key is None else json_key({"photo network of": init.key, "input_size": list(size),
                                                      "flip": float(flip)})
    return PoseEstimator(model, settings=st, device=init.device, key=key)


def synthetic_corpus(profile: str, seed: int = 0):
    """The synthetic pose pre-training corpus (``pose_pretrain``) of a profile, for mixing in."""
    return load_dataset(paths.dataset_dir(profile, seed) / "pose_pretrain")


def synthetic_rows(corpus, n: int, seed: int = 0):
    """``n`` seeded rows (all when fewer) of the synthetic corpus's non-test rows."""
    pool = np.flatnonzero(np.asarray(corpus.split) != "test")
    if len(pool) == 0:
        pool = np.arange(len(corpus))
    if n < len(pool):
        pool = np.sort(np.random.default_rng(seed + 1).choice(pool, n, replace=False))
    return corpus.subset(pool)


def concat_samples(parts: Sequence[PoseSamples]) -> PoseSamples:
    """One :class:`PoseSamples` of several (crops must share one size)."""
    views = [p.views if p.views is not None else np.full(len(p), np.nan) for p in parts]
    return PoseSamples(crops=np.concatenate([p.crops for p in parts]),
                       joints=np.concatenate([p.joints for p in parts]),
                       affines=np.concatenate([p.affines for p in parts]),
                       ids=np.concatenate([np.asarray(p.ids).astype(str) for p in parts]),
                       views=np.concatenate(views))


def pretrain_key(ds, st: dict, init_key: str | None, seed: int, trim: float, synthetic_fp: str | None) -> str:
    """Content hash of a pre-training run: photo bytes, ids, boxes, keypoints (via
    :func:`~pedphone_lib.data.schema.content_key`), the usable mask, the synthetic rows, the settings that
    shape training, the seed, the starting network and the training code's version."""
    _, usable = pretraining_targets(ds)
    training = {k: st.get(k) for k in ("sigma", "limb_sigma", "pad", "upper", "context", "batch_size", "aug",
                                       "finetune", "input_size", "stages", "width", "feat", "stage_width")}
    return json_key({"what": "real-people pose pre-training", "version": TRAIN_VERSION,
                         "photos": content_key(ds), "usable": np.flatnonzero(usable).tolist(),
                         "synthetic": synthetic_fp, "settings": training, "trim": float(trim),
                         "seed": int(seed), "init": init_key})


def pretrain_on_photos(init: PoseEstimator, ds, *, epochs: int, lr: float, trim: float = 0.2, seed: int = 0,
                       upper: float | None = 1.0, synthetic=None, synthetic_share: float = 0.0,
                       input_size: Sequence[int] | None = None, flip: float = 0.0,
                       cache: str | Path | None = None, device=None, log=print) -> PoseEstimator:
    """A copy of ``init`` trained on the keypoints of the photos ``ds`` (trimmed loss).

    Args:
        init: the starting network (the synthetic-trained CPM); not modified.
        input_size, flip: the photo network's input and mirrored share (see
            :func:`photo_network`; None and 0: as ``init``).
        ds: the pre-training photos (:func:`pretraining_photos`).
        epochs, lr, trim: schedule and the trimmed share of joints per batch.
        upper: the fraction of the box the network looks at (1.0: whole box, as the photo
            fine-tuning).
        synthetic: a synthetic PedestrianSet (the pose pre-training corpus) to mix in, with
            ``synthetic_share`` synthetic crops per usable photo (0 = none).
        cache: checkpoint path; reused when its key (:func:`pretrain_key`) matches.
    Returns:
        the trained :class:`PoseEstimator` (its ``key`` is the content hash, its
        ``history`` the training log plus ``n_photos`` / ``n_synthetic``).
    """
    if epochs < 1:
        raise PretrainError(f"pre-training epochs must be >= 1, got {epochs}")
    if not 0.0 <= trim < 1.0:
        raise PretrainError(f"trim must be in [0, 1), got {trim}")
    if synthetic_share < 0:
        raise PretrainError(f"synthetic_share must be >= 0, got {synthetic_share}")
    init = photo_network(init, input_size, flip)
    st = photo_settings(init, lr, epochs, upper)
    targets, usable = pretraining_targets(ds)
    rows = np.flatnonzero(usable)
    if len(rows) < 2:
        raise PretrainError(f"pose pre-training needs at least 2 photos with usable keypoints, got {len(rows)}")
    syn = None
    if synthetic is not None and synthetic_share > 0:
        syn = synthetic_rows(synthetic, int(round(synthetic_share * len(rows))), seed)
    key = pretrain_key(ds, st, init.key, seed, trim, content_key(syn) if syn is not None else None)

    def train() -> PoseEstimator:
        t0 = time.perf_counter()
        parts = [prepare_samples({"image_paths": list(np.asarray(ds.image_paths)[rows]),
                                  "boxes": np.asarray(ds.boxes, float)[rows], "joints": targets[rows],
                                  "ids": np.asarray(ds.ids)[rows]}, st)]
        if syn is not None:
            parts.append(prepare_samples(syn, st))
        samples = concat_samples(parts)
        log(f"pose pre-training on {len(rows)} real people" + (f" and {len(syn)} synthetic" if syn is not None else "")
            + f": {epochs} epochs at lr {lr:g}, trimmed loss (trim {trim}); crops in {time.perf_counter() - t0:.0f} s")
        est = PoseEstimator(copy.deepcopy(init.model), settings=st, device=device)
        est.fit(samples, phase="finetune", loss="trimmed" if trim > 0 else "mse", trim=trim, seed=seed,
                progress=False, desc="real pre-train")
        est.history = {**est.history, "n_photos": int(len(rows)), "n_synthetic": 0 if syn is None else int(len(syn)),
                       "seconds": time.perf_counter() - t0}
        return est

    if cache is None:
        est = train()
        est.key = key
    else:
        est = train_or_load(Path(cache), key, train, device=device, log=log)
    # prediction-time settings follow the photo network's (they never retrain)
    est.settings = {**est.settings, **{k: init.settings[k] for k in ("flip_test", "test_scales") if k in init.settings}}
    return est


def pretrain_pipeline(pipe, root: str | Path, exclude_ids: Sequence[str], *, epochs: int | None = None,
                      synthetic_share: float | None = None, max_photos: int | None | str = "profile",
                      input_size: Sequence[int] | None | str = "profile", flip: float | None = None,
                      seed: int | None = None, cache: str | Path | None = None, log=print):
    """Pre-train the starting network of a :class:`~pedphone_lib.evaluate.RealPhotoPipeline`
    on the photos of ``root`` that are not in ``exclude_ids`` and set ``pipe.pose_pretrained_``.

    ``epochs``, ``synthetic_share``, ``max_photos`` and ``input_size`` ("profile": the
    profile's), ``flip`` default to :data:`PRETRAIN_SETTINGS` of ``pipe.profile``; ``seed`` to
    the pipeline's.  The fine-tuning that follows starts from the returned network, so it
    keeps its input size and flips.
    Returns (the pre-trained :class:`PoseEstimator`, the pre-training photos).
    """
    pst = PRETRAIN_SETTINGS[pipe.profile]
    seed = pipe.seed if seed is None else int(seed)
    share = pst["synthetic_share"] if synthetic_share is None else float(synthetic_share)
    photos = pretraining_photos(root, exclude_ids=exclude_ids, seed=seed,
                                max_photos=pst["max_photos"] if max_photos == "profile" else max_photos)
    pipe._need_upstream()
    synthetic = synthetic_corpus(pipe.upstream_["profile"], pipe.upstream_["seed"]) if share > 0 else None
    est = pretrain_on_photos(pipe.pose_synthetic_, photos, epochs=pst["epochs"] if epochs is None else int(epochs),
                             lr=pst["lr"], trim=pst["trim"], seed=seed, synthetic=synthetic,
                             synthetic_share=share, cache=cache, device=pipe.device, log=log,
                             input_size=pst["input_size"] if input_size == "profile" else input_size,
                             flip=float(pst["flip"] if flip is None else flip))
    pipe.pose_pretrained_ = est
    return est, photos


def learning_curve(make_pipeline, ds, images, root: str | Path, sizes: Sequence[int], draws: int = 2,
                   n_folds: int = 5, work: str | Path | None = None, log=print) -> np.ndarray:
    """What more real people buy: for each size in ``sizes`` and each of ``draws`` seeded draws
    of that many pre-training photos (one draw when the size covers them all), pre-train,
    fine-tune cross-fitted on ``ds`` and cross-validate the fusion.

    ``make_pipeline()`` returns a fresh :class:`~pedphone_lib.realphoto.RealPhotoPipeline`
    (upstream loaded); ``work`` is a folder for the cached networks and estimates.
    Returns (P, 6) rows: photos, draw, held-out PCK@0.2 mean, r_wrist, l_wrist, fusion
    balanced accuracy.
    """
    targets, usable = pose_targets(ds)
    vis = np.isfinite(targets).all(-1) & usable[:, None]
    n_pool = len(pretraining_photos(root, exclude_ids=ds.ids))
    wr, wl = JOINTS.index("r_wrist"), JOINTS.index("l_wrist")
    points = []
    for n in sizes:
        for d in range(draws if n < n_pool else 1):
            pipe = make_pipeline()
            name = f"n{min(n, n_pool)}_d{d}"
            pretrain_pipeline(pipe, root, exclude_ids=ds.ids, max_photos=n, seed=pipe.seed + 100 * d,
                              cache=None if work is None else Path(work) / f"cpm_real_pretrained_{name}.pt",
                              log=lambda *a: None)
            est = pipe.estimate_joints(ds, images, final=False,
                                       cache=None if work is None else Path(work) / f"pose_crossfit_{name}.npz")
            p = pck(est["joints"], targets, vis, ds.boxes, 0.2)
            cv = cross_validate(pipe, ds, images, est["joints"], n_folds=n_folds, methods=("fusion",),
                                cue_sets=("pose_hands_gaze",), unbalanced=False)
            s = accuracy_summary(ds.activity, cv["pred"]["fusion/pose_hands_gaze"])
            points.append((min(n, n_pool), d, float(np.mean(p)), float(p[wr]), float(p[wl]), s["balanced_accuracy"]))
            log(f"{points[-1][0]:5d} photos, draw {d}: PCK@0.2 mean {points[-1][2]:.3f} wrists "
                f"{points[-1][3]:.2f} / {points[-1][4]:.2f}, fusion balanced {points[-1][5]:.3f}")
    return np.array(points, float).reshape(-1, 6)


def curve_table(points: np.ndarray) -> list[list[float]]:
    """Per size: [photos, draws, then mean and range (max - min over draws) of PCK mean,
    r_wrist, l_wrist and fusion balanced accuracy] from :func:`learning_curve` rows."""
    rows = []
    for n in dict.fromkeys(points[:, 0].astype(int).tolist()):
        m = points[points[:, 0] == n]
        rows.append([n, len(m)] + [v for c in (2, 3, 4, 5) for v in (m[:, c].mean(), np.ptp(m[:, c]))])
    return rows


CURVE_COLUMNS = ["pre-training photos", "draws", "PCK mean", "PCK mean range", "PCK r_wrist", "r_wrist range",
                 "PCK l_wrist", "l_wrist range", "fusion balanced", "balanced range"]


__all__ = ["CURVE_COLUMNS", "PRETRAIN_SETTINGS", "PretrainError", "concat_samples", "curve_table", "learning_curve",
           "photo_network", "photo_settings", "pretrain_key", "pretrain_on_photos", "pretrain_pipeline",
           "pretraining_photos", "pretraining_targets", "synthetic_corpus", "synthetic_rows"]
