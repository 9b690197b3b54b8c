"""The profiles' descriptions: each stated once, laid over its base, read by every stage."""
from __future__ import annotations

import pytest

from pedphone_lib import profiles
from pedphone_lib.paths import REPO_ROOT
from pedphone_lib.baseline import SETTINGS as BASELINE
from pedphone_lib.data import scene, synthetic
from pedphone_lib.gaze import train as gaze_train
from pedphone_lib.hands.esvm import ensemble
from pedphone_lib.pose import augment, settings as pose_settings
from pedphone_lib.realphoto import hand_object, landmark_cues, other_classes, pipeline, pretrain
from pedphone_lib.tracking import models


def test_a_profile_is_its_base_with_its_changes_laid_over_it():
    assert profiles.lineage("smoke") == ["full", "class", "smoke"]
    assert profiles.lineage("full") == ["full"]
    pose = profiles.settings("smoke", "pose")
    # smoke sets these itself ...
    assert pose["input_size"] == (64, 32) and pose["finetune"]["epochs"] == 6
    # ... keeps the lab profile's narrow network ...
    assert pose["width"] == profiles.CLASS["pose"]["width"] != profiles.FULL["pose"]["width"]
    # ... and the full profile's losses, a phase block merged key by key
    assert pose["finetune"]["loss"] == profiles.FULL["pose"]["finetune"]["loss"]
    assert pose["finetune"]["aug"] == {"flip": 0.0, "erase": 0.0}
    assert pose["aug"] == profiles.FULL["pose"]["aug"] == augment.DEFAULT_AUG


def test_changes_state_only_what_differs_from_the_base():
    def redundant(base, changes, where):
        for k, v in changes.items():
            if isinstance(v, dict):
                yield from redundant(base[k], v, f"{where}.{k}")
            elif base[k] == v and type(base[k]) is type(v):
                yield f"{where}.{k}"

    found = []
    for name in ("class", "smoke"):
        base = profiles.BASE[name]
        for section, changes in profiles.CHANGES[name].items():
            found += redundant(profiles.settings(base, section), changes, f"{name}.{section}")
    assert found == []


def test_a_misspelt_setting_is_refused_and_none_keeps_the_profile_value():
    with pytest.raises(KeyError, match="esvm.cache_sise"):
        profiles.settings("full", "esvm", cache_sise=3)
    with pytest.raises(KeyError, match="unknown settings section 'esvms'"):
        profiles.settings("full", "esvms")
    with pytest.raises(ValueError, match="unknown profile 'tiny'"):
        profiles.settings("tiny", "esvm")
    assert profiles.settings("class", "esvm", rounds=None) == profiles.settings("class", "esvm")
    assert profiles.settings("class", "pose", finetune={"epochs": None, "hard_k": 8})["finetune"]["epochs"] == 32


def test_settings_are_fresh_copies():
    a = profiles.settings("full", "pose")
    a["finetune"]["epochs"] = -1
    a["aug"]["flip"] = -1
    assert profiles.settings("full", "pose")["finetune"]["epochs"] == 48
    assert profiles.FULL["pose"]["aug"]["flip"] == 0.5


def test_every_stage_reads_its_section():
    tables = {"data": synthetic.SETTINGS, "scene": scene.SETTINGS, "pose": pose_settings.SETTINGS,
              "esvm": ensemble.SETTINGS, "gaze": gaze_train.SETTINGS, "baseline": BASELINE,
              "tracking": models.SETTINGS, "realphoto": pipeline.SETTINGS, "pretrain": pretrain.PRETRAIN_SETTINGS,
              "hand_object": hand_object.SETTINGS, "landmark_cues": landmark_cues.SETTINGS}
    assert set(tables) | {"timing", "photos"} == set(profiles.SECTIONS)
    for section, table in tables.items():
        assert table == profiles.by_profile(section), section
    assert other_classes.N_OTHERS == {p: profiles.settings(p, "photos")["n_other_photos"] for p in profiles.PROFILES}


def test_provenance_names_the_profile_that_sets_each_value():
    rows = {k: (v, src) for k, v, src in profiles.provenance("smoke", "esvm", rounds=0)}
    assert rows["cache_size"] == (profiles.SMOKE["esvm"]["cache_size"], "smoke")
    assert rows["n_jitter"] == (profiles.CLASS["esvm"]["n_jitter"], "class")
    assert rows["n_background"] == (profiles.FULL["esvm"]["n_background"], "full")
    assert rows["rounds"] == (0, "this notebook")
    pose = {k: src for k, _, src in profiles.provenance("class", "pose", finetune={"epochs": None, "hard_k": 8})}
    assert pose["finetune.epochs"] == "class" and pose["finetune.hard_k"] == "this notebook"
    assert pose["finetune.aug.erase"] == "full"


def test_the_docs_page_is_the_description():
    assert (REPO_ROOT / "docs" / "profiles.md").read_text() == profiles.markdown(), \
        "docs/profiles.md is stale: python -m pedphone_lib.profiles > docs/profiles.md"
