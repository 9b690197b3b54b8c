"""Pose settings per profile and what is derived from them: the network's configuration,
the context margin of training crops, a stable hash of settings.

Nothing here imports the training loop or the estimator, so both can import it.
"""
from __future__ import annotations

import copy
from typing import Any

from .. import profiles
from ..constants import N_JOINTS, SKELETON_EDGES

# The profiles' pose settings (described in profiles.py).  input_size (H, W) is the network
# input (the person box enlarged by `pad` fits inside, aspect kept); `context` is the extra
# fraction of the input kept around each training crop so that scale/rotation augmentation
# sees real image content; sigma is the std of the target Gaussians in heatmap pixels
# (heatmaps are input_size / 4); `upper` is the fraction of the box height, from its top,
# that is cropped: the upper-body joints of a standing person lie in its top ~55%, so
# cropping that part alone gives the arms more pixels at the same cost (use 1.0 for boxes
# that hold only an upper body); `limb_sigma` > 0 adds one supervised limb map per skeleton
# edge (see heatmaps.limb_maps); `context_pool` is how the global-context vector pools the
# trunk (see cpm.CPM); a phase's `balance` > 0 draws rare poses more often (see
# train.pose_balance_weights); `test_scales` are the framings averaged at test time (factors
# of `pad`, see PoseEstimator.predict); `aug` the augmentation strengths (see
# augment.augment_batch), a phase's `aug` laid over them.  Why the full profile's values
# (the schedule, hard-keypoint mining, three test framings, occlusion, the network's width):
# notebook 01, "Why these settings".
SETTINGS: dict[str, dict[str, Any]] = profiles.by_profile("pose")

PHASES = ("pretrain", "finetune")
MODEL_KEYS = ("input_size", "stages", "width", "feat", "stage_width", "centre_sigma", "context_dim", "context_pool")


def resolve_settings(settings: str | dict | None = "full", **overrides) -> dict:
    """A complete settings dict: a profile name, or a dict laid over the profile named by its
    ``"profile"`` key (default ``"full"``); keyword overrides are applied last (a phase
    block, e.g. ``finetune=dict(epochs=3)``, is merged key by key)."""
    if settings is None:
        settings = "full"
    if isinstance(settings, str):
        if settings not in SETTINGS:
            raise ValueError(f"unknown pose settings {settings!r}: expected one of {tuple(SETTINGS)}")
        base, extra = copy.deepcopy(SETTINGS[settings]), {}
    elif isinstance(settings, dict):
        name = settings.get("profile", "full")
        if name not in SETTINGS:
            raise ValueError(f"settings['profile'] = {name!r}: expected one of {tuple(SETTINGS)}")
        base, extra = copy.deepcopy(SETTINGS[name]), copy.deepcopy(settings)
    else:
        raise TypeError(f"settings must be a profile name or a dict, got {type(settings).__name__}")
    for src in (extra, overrides):
        for k, v in src.items():
            if k == "profile":
                continue
            if k in PHASES + ("aug",) and isinstance(v, dict) and isinstance(base.get(k), dict):
                base[k] = {**base[k], **v}
            else:
                base[k] = v
    base["input_size"] = tuple(int(v) for v in base["input_size"])
    return base


def margin_of(st: dict) -> tuple[int, int]:
    """Context margin (my, mx) in input pixels."""
    h, w = st["input_size"]
    return int(round(st["context"] * h)), int(round(st["context"] * w))


def model_config(st: dict) -> dict:
    cfg = {k: st.get(k, 0) for k in MODEL_KEYS if k not in ("context_dim", "context_pool")}
    cfg = cfg | {"n_joints": N_JOINTS, "context": int(st.get("context_dim", 0))}
    if st.get("context_pool", "mean") != "mean":
        cfg["pool"] = st["context_pool"]
    if float(st.get("limb_sigma", 0.0)) > 0:
        cfg["limbs"] = len(SKELETON_EDGES)
    return cfg


