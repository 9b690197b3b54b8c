"""The three profiles, each described once: what every stage runs with on ``full``, and
what ``class`` and ``smoke`` change.

``full`` is the paper's scale and states every setting.  ``class`` (a lab session: every
notebook in minutes on two cores, the paper's trends visible) states only what it changes
from ``full``, and ``smoke`` (does every step run: seconds a notebook, numbers meaningless,
for the tests) only what it changes from ``class``.  A profile's settings are its base's with its changes
laid over them, a nested block (a training phase, the augmentation) key by key.

Every stage reads its section through :func:`settings` (or the module table
``SETTINGS = profiles.by_profile(section)`` that it consults), and a notebook parameter
left at ``None`` takes the profile's value; :func:`provenance` says which profile set each
value, so a notebook can show where its settings come from.  ``python -m
pedphone_lib.profiles`` prints the three side by side.

Why a value is what it is lives in the notebook of its stage ("Why these settings"), where
the measurements behind it are; the comments below only say what a block is for.
"""
from __future__ import annotations

import copy
from typing import Any

PROFILES = ("smoke", "class", "full")
BASE = {"full": None, "class": "full", "smoke": "class"}

FULL: dict[str, dict[str, Any]] = {
    # the synthetic pedestrians (data/synthetic.py): corpora sizes, activity shares, framing
    "data": {"n_singles": 1586, "n_sequences": 7, "sequence_train": 3, "sequence_frames": 300,
             "n_pose_pretrain": 2800, "n_gaze_pretrain": 3600, "activity_mix": (0.6, 0.2, 0.2),
             "height_px": (80, 500), "test_fraction": 0.25, "scene_size": (640, 480), "gaze_size": 224},
    # the street scene filmed by one vehicle camera (data/scene.py), notebook 11's video
    "scene": {"n_people": 6, "n_frames": 150, "size": (640, 480), "fps": 30.0, "depth_m": (3.5, 14.0),
              "focal_px": 520.0, "camera": 1},
    # the pose network, its training phases and augmentation (pose/settings.py says what each key means)
    "pose": dict(
        input_size=(96, 48), stages=3, width=32, feat=64, stage_width=48, centre_sigma=3.0,
        sigma=2.0, limb_sigma=0.0, pad=1.15, upper=0.75, context=0.25, context_dim=16, context_pool="meanmax",
        flip_test=False,
        test_scales=(0.87, 1.0, 1.13), batch_size=16,
        aug=dict(scale=(0.8, 1.2), rotation=20.0, shift=0.06, flip=0.5,
                 brightness=0.3, contrast=0.3, saturation=0.4, hue_gain=0.1, gray=0.05,
                 blur=0.2, noise=0.03),
        pretrain=dict(epochs=4, lr=1e-3, min_iters=0, loss="mse", trim=0.0, view_weight=0.1),
        finetune=dict(epochs=48, lr=3e-3, min_iters=0, loss="ohkm", hard_k=4, easy_weight=0.5, trim=0.0,
                      view_weight=0.1,
                      aug=dict(flip=0.0, erase=0.5)),
    ),
    # the exemplar-SVM ensemble's constructor arguments (hands/esvm/ensemble.py)
    "esvm": {"cache_size": 64, "new_per_round": 32, "rounds": 3, "n_background": 3, "n_jitter": 6},
    # the gaze pathway network and its training (gaze/train.py)
    "gaze": dict(crop_px=32, width=16, fc=(256, 128), dropout=0.1, batchnorm=True, epochs=6, batch_size=32,
                 lr=3e-3, weight_decay=1e-4, sigma=1.0, views=2, joint_jitter=0.2,
                 flip=True, holdout_fraction=0.2, frame_scale=1.0, head_scale=2.0),
    # the HOG + SVM whole-body baseline of the ablation (baseline.py)
    "baseline": {"size": (64, 128), "Cs": (0.1, 0.3, 1.0, 3.0, 10.0), "inner_folds": 3},
    # the GPDMs, their training runs and the particle filter (tracking/models.py); "cmu_walks"
    # is notebook 07's real-gait check
    "tracking": {"max_iter": 100, "min_run": 10, "min_frames": 40, "max_frames": 300, "n_particles": 200,
                 "mirror": True,
                 "cmu_walks": {"viewpoints": (0.0, 90.0, 180.0, 270.0), "max_train_frames": 240, "max_iter": 100,
                               "max_test_walks": 5}},
    # notebook 06: pedestrians timed batched and one at a time, timed by the plain loop, drawn
    "timing": {"n_timing": 100, "n_loop": 10, "n_examples": 16},
    # the real-photo pipeline (realphoto/pipeline.py): K, the pose fine-tuning on photos, fusion
    "realphoto": {"K": 100, "finetune_epochs": 16, "lr": 3e-3, "trim": 0.2, "crossfit": 2, "max_finetune": None,
                  "fusion_kernel": "linear"},
    # notebook 10's photos: per class evaluated (None: all), the other classes added as "none"
    "photos": {"max_per_class": None, "other_classes": False, "n_other_photos": 800},
    # the pose network's pre-training on the people of the other classes (realphoto/pretrain.py)
    "pretrain": {"epochs": 8, "lr": 3e-3, "trim": 0.2, "max_photos": None, "synthetic_share": 0.0,
                 "input_size": None, "flip": 0.0},
    # the hand-object patch classifier (realphoto/hand_object.py)
    "hand_object": {"alpha": 0.20, "patch_size": 36, "C": 0.05, "max_iter": 100},
    # the landmark cue's classifier and the folds of its cross-fitted scores (realphoto/landmark_cues.py)
    "landmark_cues": {"classifier": {"model": "hgb", "labels": "source", "max_iter": 200}, "folds": 5},
}

# A lab session: about three quarters of the pedestrians, fewer training sequences, the
# narrow pose network at the full input size with one test framing, shorter schedules.
CLASS: dict[str, dict[str, Any]] = {
    "data": {"n_singles": 1200, "n_sequences": 5, "sequence_train": 2, "sequence_frames": 80,
             "n_pose_pretrain": 400, "n_gaze_pretrain": 500},
    "scene": {"n_people": 4, "n_frames": 60, "depth_m": (3.5, 12.0)},
    "pose": dict(width=16, feat=32, stage_width=32, test_scales=(1.0,),
                 pretrain=dict(lr=2e-3), finetune=dict(epochs=32)),
    "esvm": {"cache_size": 48, "rounds": 2, "n_jitter": 4},
    "gaze": dict(width=12, fc=(128, 64), epochs=8),
    "baseline": {"size": (64, 96), "Cs": (0.3, 3.0), "inner_folds": 2},
    "tracking": {"max_iter": 60, "min_run": 8, "min_frames": 30, "max_frames": 100, "n_particles": 100,
                 "cmu_walks": {"viewpoints": (0.0, 90.0), "max_train_frames": 100, "max_iter": 50,
                               "max_test_walks": 2}},
    "timing": {"n_timing": 40, "n_loop": 3, "n_examples": 8},
    "realphoto": {"K": 50, "finetune_epochs": 4},
    "photos": {"max_per_class": 24, "other_classes": True, "n_other_photos": 96},
    "pretrain": {"epochs": 1, "max_photos": 400},
}

# Every notebook in seconds: the lab session cut down, a smaller pose input over the whole box.
SMOKE: dict[str, dict[str, Any]] = {
    "data": {"n_singles": 150, "n_sequences": 3, "sequence_train": 1, "sequence_frames": 60,
             "n_pose_pretrain": 200, "n_gaze_pretrain": 200},
    "pose": dict(input_size=(64, 32), upper=1.0,
                 pretrain=dict(epochs=6, min_iters=40),
                 finetune=dict(epochs=6, lr=1e-3, min_iters=30, aug=dict(erase=0.0))),
    "esvm": {"cache_size": 40, "new_per_round": 30},
    "gaze": dict(epochs=12, batch_size=16, views=1),
    "tracking": {"min_run": 6, "min_frames": 20, "max_frames": 120},
    "timing": {"n_timing": 20},
    "realphoto": {"K": 25, "finetune_epochs": 2, "lr": 1e-3, "max_finetune": 120},
    "photos": {"max_per_class": 6, "n_other_photos": 16},
    "pretrain": {"lr": 1e-3, "max_photos": 40},
    "landmark_cues": {"classifier": {"max_iter": 20}, "folds": 3},
}

CHANGES = {"full": FULL, "class": CLASS, "smoke": SMOKE}
SECTIONS = tuple(FULL)


def check_profile(profile: str) -> str:
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}: expected one of {PROFILES}")
    return profile


def check_section(section: str) -> str:
    if section not in FULL:
        raise KeyError(f"unknown settings section {section!r}: known are {SECTIONS}")
    return section


def lineage(profile: str) -> list[str]:
    """The profiles whose descriptions make ``profile``, its root first (``["full", "class"]``)."""
    chain, p = [], check_profile(profile)
    while p is not None:
        chain.append(p)
        p = BASE[p]
    return chain[::-1]


def _laid_over(base: dict, changes: dict, where: str, skip_none: bool = False) -> dict:
    """``base`` with ``changes`` laid over it: a dict over a dict key by key, anything else
    replaces.  A key the base lacks is refused (a misspelt setting would be ignored)."""
    out = dict(base)
    for k, v in changes.items():
        if v is None and skip_none:
            continue
        if k not in out:
            raise KeyError(f"unknown setting {where}.{k}: known are {sorted(out)}")
        if isinstance(v, dict) and isinstance(out[k], dict):
            out[k] = _laid_over(out[k], v, f"{where}.{k}", skip_none)
        else:
            out[k] = tuple(v) if isinstance(v, list) and isinstance(out[k], tuple) else v
    return out


def settings(profile: str, section: str, **changes) -> dict:
    """A fresh copy of the ``section`` settings of ``profile``, with ``changes`` laid over
    them (``None`` leaves the profile's value: a notebook parameter left at ``None``)."""
    out = copy.deepcopy(FULL[check_section(section)])
    for p in lineage(profile)[1:]:
        out = _laid_over(out, copy.deepcopy(CHANGES[p].get(section, {})), f"{p}.{section}")
    return _laid_over(out, changes, section, skip_none=True)


def by_profile(section: str) -> dict[str, dict]:
    """``{profile: settings(profile, section)}`` for every profile: a stage module's table."""
    return {p: settings(p, section) for p in PROFILES}


def _flat(d: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def provenance(profile: str, section: str, **changes) -> list[list]:
    """Rows ``[setting, value, set by]`` of ``settings(profile, section, **changes)``: the
    profile whose description sets each value, or ``"this notebook"`` for a change."""
    given = [k for k, v in _flat(changes).items() if v is not None]
    source = {k: "full" for k in _flat(FULL[check_section(section)])}
    for p in lineage(profile)[1:]:
        source.update({k: p for k in _flat(CHANGES[p].get(section, {}))})
    values = _flat(settings(profile, section, **changes))
    return [[k, v, "this notebook" if any(k == g or k.startswith(g + ".") for g in given) else source[k]]
            for k, v in values.items()]


def side_by_side() -> list[list]:
    """Rows ``[section, setting, full, class, smoke]`` of every setting, a blank where a
    profile keeps its base's value."""
    rows = []
    for section in SECTIONS:
        flat = {p: _flat(CHANGES[p].get(section, {})) for p in ("class", "smoke")}
        for k, v in _flat(FULL[section]).items():
            rows.append([section, k, v] + ["" if k not in flat[p] else flat[p][k] for p in ("class", "smoke")])
    return rows


def markdown() -> str:
    """The Markdown page of :func:`side_by_side` (``docs/profiles.md`` is this text)."""
    lines = ["# The profiles, side by side", "",
             "Generated from `pedphone_lib/profiles.py` by `python -m pedphone_lib.profiles > docs/profiles.md`",
             "(a test checks that the two agree). `full` states every setting; `class` only what it",
             "changes from `full`, `smoke` only what it changes from `class` (a blank keeps the value",
             "to its left). Why a value is what it is: its notebook's \"Why these settings\".", "",
             "| section | setting | full | class | smoke |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(f"`{c}`" if k < 2 else str(c) for k, c in enumerate(r)) + " |"
              for r in side_by_side()]
    return "\n".join(lines) + "\n"


__all__ = ["BASE", "CHANGES", "CLASS", "FULL", "PROFILES", "SECTIONS", "SMOKE", "by_profile", "check_profile",
           "lineage", "markdown", "provenance", "settings", "side_by_side"]

if __name__ == "__main__":
    print(markdown(), end="")
