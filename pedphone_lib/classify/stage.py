"""What notebook 05 and the later stages read and write of the single-frame classifier:
the cues of the earlier stages joined by pedestrian id (:func:`load_stage_cues`), the
fitted upstream models (:func:`load_stage_models`), the stage's fitted classifier
(:func:`classifier_path`, :func:`load_stage_classifier`) and a classifier fitted from
them (:func:`classifier_from_stages`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import paths
from ..data import load_dataset
from ..gaze import GazeFeatureExtractor
from ..hands import ExemplarSVMEnsemble
from ..io import stored_key
from ..paths import join_by_ids, stage_notebook
from ..pose import PoseEstimator
from ..pose.stage import load_estimates
from .pipeline import ActivityClassifier


def classifier_from_stages(profile: str, seed: int = 0, load_models: bool = True, **params) -> ActivityClassifier:
    """An :class:`ActivityClassifier` fitted on the train split of the synthetic singles
    from the stage files.

    Reads the dataset, ``01_pose/estimates_singles.npz`` (estimated joints),
    ``03_esvm/ensemble.npz`` + ``scores_singles.npz`` and
    ``04_gaze/features_singles.npz``, joined by pedestrian id; with ``load_models``
    also loads the pose network, the ensemble and the gaze network so that
    ``predict`` works from images.  ``params`` go to the constructor.
    """
    models = load_stage_models(profile, seed) if load_models else {}
    return ActivityClassifier(seed=params.pop("seed", seed), **params, **models).fit_stage_cues(
        load_stage_cues(profile, seed))


def load_stage_cues(profile: str, seed: int = 0) -> dict:
    """The singles' labels and every upstream cue, joined by pedestrian id.

    Returns (N over all singles, in dataset order): ``ids``, ``split``, ``boxes``,
    ``activity``, ``objects``, ``heights``, ``meta`` (list), ``image_paths``, ``joints``
    (estimated, (N, 8, 2)), ``gaze`` (N, 169), ``p`` (N, 2, E), ``exemplars`` (dict of
    the ensemble's per-exemplar arrays, ``exemplar_ped`` re-indexed to the train rows in
    dataset order), ``dataset`` (the ``PedestrianSet``) and ``estimates_key`` (the key of
    the pose estimates every cue was made from).  Raises naming the notebook to rerun when
    an artefact is missing, damaged or made from other estimates than the current ones.
    """
    ds = load_dataset(paths.require(paths.dataset_dir(profile, seed) / "singles", stage_notebook("00"),
                                    "the singles dataset"))

    pose = load_estimates(profile, seed, "singles", dataset=ds)    # checked against the dataset
    # each later artefact was made from these estimates and stores their key
    made = {"made_from": stored_key(pose),
            "inputs": f"pose estimates ({paths.artefact_label('pose_estimates_singles')})"}
    ens = paths.load_stage_npz(paths.artefact(profile, seed, "esvm_ensemble"), stage_notebook("03"),
                               "the ESVM ensemble", **made)
    sc = paths.load_stage_npz(paths.artefact(profile, seed, "esvm_scores"), stage_notebook("03"), "ESVM scores",
                              **made)
    gz = paths.load_stage_npz(paths.artefact(profile, seed, "gaze_features_singles"), stage_notebook("04"),
                              "gaze features", **made)
    ids = ds.ids
    joints = pose["joints"][join_by_ids(ids, pose["ids"], paths.artefact_label("pose_estimates_singles"))]
    p = sc["p"][join_by_ids(ids, sc["ids"], paths.artefact_label("esvm_scores"))]
    gaze = gz["features"][join_by_ids(ids, gz["ids"], "04_gaze/features_singles.npz")]
    exemplars = {k: ens[k] for k in ("exemplar_ped", "exemplar_hand", "exemplar_object", "muted") if k in ens}
    if "exemplar_ids" in ens:  # join exemplars to train pedestrians by id, not by position
        train_ids = ids[ds.split == "train"]
        exemplars["exemplar_ped"] = join_by_ids(ens["exemplar_ids"], train_ids, "03_esvm/ensemble.npz exemplar_ids "
                                                "(train split)")
    if p.shape[2] != len(exemplars["exemplar_ped"]):
        raise ValueError(f"scores_singles.npz has {p.shape[2]} exemplars, "
                         f"ensemble.npz {len(exemplars['exemplar_ped'])}: "
                         f"re-run {stage_notebook('03')}")
    return {"ids": ids, "split": ds.split, "boxes": ds.boxes, "activity": ds.activity, "objects": ds.objects,
            "heights": ds.heights, "meta": ds.meta, "image_paths": ds.image_paths, "joints": joints,
            "gaze": gaze, "p": p, "exemplars": exemplars, "dataset": ds, "estimates_key": stored_key(pose)}


def classifier_path(profile: str, seed: int, K: int) -> Path:
    """Where notebook 05 writes its fitted classifier of ``K`` pose neighbours."""
    return paths.work_dir(profile, seed, "05_fusion") / f"classifier_K{int(K)}.npz"


def load_stage_classifier(profile: str, seed: int, K: int, made_from: str | None = None,
                          train_ids: np.ndarray | None = None) -> ActivityClassifier:
    """Notebook 05's fitted classifier of ``K`` neighbours, refused (naming notebook 05) when
    it is missing, fitted on other pose estimates than ``made_from`` (their key), or fitted on
    another train split than ``train_ids`` (the pedestrian ids, in order)."""
    path = paths.require(classifier_path(profile, seed, K), stage_notebook("05"), f"the fitted K = {K} classifier")
    clf = ActivityClassifier.load(path, made_from=made_from)
    if train_ids is not None and (clf.train_ids_ is None or not np.array_equal(clf.train_ids_, train_ids)):
        raise paths.StaleStageOutput(f"{path} was fitted on another train split: re-run {stage_notebook('05')}")
    return clf


def load_stage_models(profile: str, seed: int = 0,
                      which=("pose_estimator", "ensemble", "gaze_extractor")) -> dict:
    """The fitted upstream models named in ``which``: ``pose_estimator`` (01),
    ``ensemble`` (03), ``gaze_extractor`` (04)."""
    out = {}
    if "pose_estimator" in which:
        out["pose_estimator"] = PoseEstimator.load(paths.require_artefact(profile, seed, "pose_finetuned",
                                                                          "the pose network"))
    if "ensemble" in which:
        out["ensemble"] = ExemplarSVMEnsemble.load(paths.require_artefact(profile, seed, "esvm_ensemble",
                                                                          "the ESVM ensemble"))
    if "gaze_extractor" in which:
        out["gaze_extractor"] = GazeFeatureExtractor.load(paths.require_artefact(profile, seed, "gaze_net",
                                                                                 "the gaze network"))
    return out
