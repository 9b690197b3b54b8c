"""The pose stage of the workbook (notebook 01): pre-train, fine-tune, estimate, save.

Artefacts under ``paths.work_dir(profile, seed, "01_pose")``:

- ``cpm_pretrained.pt``  trained on the MPII stand-in corpus (``pose_pretrain``);
- ``cpm_finetuned.pt``   the pre-trained model fine-tuned on the ``train`` split of ``singles``;
- ``estimates_singles.npz``   every single pedestrian (train and test): ``ids``, ``split``,
  ``joints`` (N, 8, 2) image px, ``scores`` (N, 8), ``heatmaps`` (N, 8, Hh, Wh) float16,
  ``crop_affine`` (N, 2, 3) image px -> heatmap px, and ``joints_pretrained`` /
  ``scores_pretrained`` from the pre-trained-only model;
- ``estimates_sequences.npz`` every sequence frame: the same keys (without the pre-trained
  ones) plus ``sequence`` and ``frame``.

Each estimates file stores ``key`` (models, data and settings: it is rewritten when any
changes) and ``data_key`` (:func:`~pedphone_lib.data.schema.content_key` of the dataset it
was made from); :func:`load_estimates` checks ``data_key`` against the current dataset, so
a dataset regenerated with the same ids is not matched to old estimates.

Each checkpoint stores a ``key``: a hash of the training data (ids, boxes, joints and image
bytes), the settings that shape training, the seed and :data:`~.train.TRAIN_VERSION`.  A
stored checkpoint is reused only when its key matches; any change retrains.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import checkpoints, paths
from ..data import load_dataset
from ..data.schema import content_key
from ..keys import json_key
from ..display import short_path
from ..io import read_npz_cache, save_npz, stored_key
from .estimator import PoseEstimator
from .settings import model_config, resolve_settings
from .train import TRAIN_VERSION

STAGE = "01_pose"
NOTEBOOK = "01_pose_finetuning.ipynb"
TRAINING_KEYS = ("sigma", "limb_sigma", "pad", "upper", "context", "batch_size", "aug")
# settings used only when predicting: a stored network takes the current ones, so changing
# them never retrains
TEST_KEYS = ("flip_test", "test_scales")


def stage_dir(profile: str, seed: int) -> Path:
    return paths.work_dir(profile, seed, STAGE)


# Hash of a PedestrianSet's ids, boxes, joints, visibility and image file bytes.


def _key(st: dict, phase: str, data_fp: str, seed: int, init_key: str | None = None) -> str:
    return json_key({"version": TRAIN_VERSION, "phase": phase, "model": model_config(st),
                         "training": {k: st[k] for k in TRAINING_KEYS}, "schedule": st[phase],
                         "data": data_fp, "seed": int(seed), "init": init_key})


def annotated_or_estimated(annotated, estimated) -> tuple[np.ndarray, int]:
    """``annotated`` joints (N, J, 2) px with every joint that lacks an annotation (a NaN
    coordinate) taken from ``estimated`` (same shape); and how many joints were filled."""
    gt = np.asarray(annotated, dtype=np.float64)
    est = np.asarray(estimated, dtype=np.float64)
    if gt.shape != est.shape:
        raise ValueError(f"annotated joints {gt.shape} and estimated joints {est.shape} differ in shape")
    miss = ~np.isfinite(gt).all(-1)
    return np.where(miss[..., None], est, gt), int(miss.sum())


def with_test_settings(est: PoseEstimator, st: dict) -> PoseEstimator:
    """``est`` predicting with the test-time settings (:data:`TEST_KEYS`) of ``st``."""
    est.settings = {**est.settings, **{k: st[k] for k in TEST_KEYS if k in st}}
    return est


def train_or_load(path: Path, key: str, train, device=None, force: bool = False, log=print) -> PoseEstimator:
    """The checkpoint at ``path`` if its key equals ``key``; otherwise ``train()``'s fitted
    PoseEstimator, with the key stored, saved atomically (:func:`pedphone_lib.checkpoints.train_or_load`)."""
    def save(est, p):
        est.key = key
        est.save(p)

    est, _ = checkpoints.train_or_load(path, key, lambda p: PoseEstimator.load(p, device=device),
                                       lambda e: e.key, train, save, force=force, log=log)
    return est


def _pretrain_rows(ds):
    """The MPII stand-in's rows used for pre-training: every row not marked ``test``."""
    keep = ds.split != "test"
    return ds.subset(keep) if keep.any() else ds


def pretrain(profile: str, seed: int = 0, settings=None, force: bool = False, progress: bool = True,
             device=None, log=print) -> PoseEstimator:
    """Pre-train the CPM on ``pose_pretrain`` (or reuse ``cpm_pretrained.pt``)."""
    st = resolve_settings(settings if settings is not None else profile)
    ds = _pretrain_rows(load_dataset(paths.dataset_dir(profile, seed) / "pose_pretrain"))
    key = _key(st, "pretrain", content_key(ds), seed)

    def train():
        log(f"pre-training on {len(ds)} pose_pretrain people")
        return PoseEstimator(settings=st, device=device).fit(
            ds, phase="pretrain", from_scratch=True, seed=seed, progress=progress, desc="pre-train")

    return with_test_settings(train_or_load(stage_dir(profile, seed) / "cpm_pretrained.pt", key, train, device,
                                            force, log), st)


def finetune(profile: str, seed: int = 0, pre: PoseEstimator | None = None, settings=None,
             force: bool = False, progress: bool = True, device=None, log=print) -> PoseEstimator:
    """Fine-tune the pre-trained CPM on the ``train`` split of ``singles`` (or reuse ``cpm_finetuned.pt``)."""
    st = resolve_settings(settings if settings is not None else profile)
    if pre is None:
        pre = PoseEstimator.load(paths.require(stage_dir(profile, seed) / "cpm_pretrained.pt", NOTEBOOK),
                                 device=device)
    ds = load_dataset(paths.dataset_dir(profile, seed) / "singles").where("train")
    if len(ds) == 0:
        raise ValueError(f"{paths.dataset_dir(profile, seed) / 'singles'} has no train split to fine-tune on")
    key = _key(st, "finetune", content_key(ds), seed, init_key=pre.key)

    def train():
        log(f"fine-tuning on {len(ds)} train pedestrians")
        est = PoseEstimator(pre.model, settings=st, device=device)
        return est.fit(ds, phase="finetune", seed=seed, progress=progress, desc="fine-tune")

    return with_test_settings(train_or_load(stage_dir(profile, seed) / "cpm_finetuned.pt", key, train, device,
                                            force, log), st)


def write_estimates(profile: str, seed: int, fin: PoseEstimator, pre: PoseEstimator,
                    force: bool = False, log=print) -> dict[str, Path]:
    """Run the fine-tuned model on every single pedestrian and every sequence frame (and the
    pre-trained model on the singles) and write the two estimates files.  Files whose key
    (models + data) is unchanged are kept."""
    root = paths.dataset_dir(profile, seed)
    out = {}
    for which in ("singles", "sequences"):
        ds = load_dataset(root / which)
        data_key = content_key(ds)
        key = json_key({"fin": fin.key, "pre": pre.key if which == "singles" else None,
                            "data": data_key, "settings": fin.settings})
        path = stage_dir(profile, seed) / f"estimates_{which}.npz"
        out[which] = path
        old = None if force else read_npz_cache(path, key)   # damaged or stale: None, rebuilt
        if old is not None and stored_key(old, "data_key") == data_key:
            log(f"{path.name}: models and data unchanged, keeping it")
            continue
        r = fin.predict_set(ds)
        arrays = dict(ids=r["ids"], split=np.asarray(ds.split).astype(str), joints=r["joints"],
                      scores=r["scores"], heatmaps=r["heatmaps"].astype(np.float16),
                      crop_affine=r["crop_affine"], key=np.array(key), data_key=np.array(data_key))
        if which == "singles":
            rp = pre.predict_set(ds)
            arrays.update(joints_pretrained=rp["joints"], scores_pretrained=rp["scores"])
        else:
            arrays.update(sequence=np.asarray(ds.sequence).astype(str), frame=np.asarray(ds.frame))
        save_npz(path, **arrays)
        log(f"wrote {short_path(path)} ({len(ds)} {which})")
    return out


def load_estimates(profile: str, seed: int, which: str = "singles", dataset=None) -> dict[str, np.ndarray]:
    """Read ``estimates_<which>.npz`` written by notebook 01, checked against the current
    dataset ``<which>`` (loaded when ``dataset`` is None): :class:`~pedphone_lib.paths.
    MissingStageOutput` when missing, :class:`~pedphone_lib.paths.StaleStageOutput` when it
    was made from another version of the dataset or is damaged; both name notebook 01."""
    if which not in ("singles", "sequences"):
        raise ValueError(f"which must be 'singles' or 'sequences', got {which!r}")
    p = stage_dir(profile, seed) / f"estimates_{which}.npz"
    est = paths.load_stage_npz(p, NOTEBOOK, "pose estimates")    # missing or damaged: names notebook 01
    _check_data_key(p, stored_key(est, "data_key"), profile, seed, which, dataset)
    return est


def estimates_key(profile: str, seed: int, which: str = "singles", dataset=None) -> str:
    """The ``key`` of ``estimates_<which>.npz``, checked as :func:`load_estimates` checks it,
    without reading its arrays (what a later artefact stores as ``made_from``)."""
    p = paths.require(stage_dir(profile, seed) / f"estimates_{which}.npz", NOTEBOOK, "pose estimates")
    try:
        with np.load(p, allow_pickle=False) as z:
            key = str(z["key"])
            data_key = str(z["data_key"]) if "data_key" in z.files else None
    except Exception:  # noqa: BLE001 -- any read error: the file is damaged
        raise paths.StaleStageOutput(f"{p} is damaged (empty, truncated or not an .npz): rerun {NOTEBOOK}") from None
    _check_data_key(p, data_key, profile, seed, which, dataset)
    return key


def _check_data_key(path, data_key, profile, seed, which, dataset) -> None:
    if dataset is None:
        dataset = load_dataset(paths.dataset_dir(profile, seed) / which)
    paths.require_made_from(data_key, content_key(dataset), path, NOTEBOOK, f"pedestrians (dataset {which})")
