"""The whole single-frame method on real photos, as one estimator.

:class:`RealPhotoPipeline` is the whole method as one estimator:

1. pose: the synthetic-trained CPM (``01_pose/cpm_finetuned.pt``) fine-tuned on the
   training photos' keypoints (automatic keypoints for Stanford 40: implausible skeletons
   dropped, then a trimmed loss that ignores the worst-fitting fraction of joints in every
   batch, since the keypoints carry no confidence); the joints of every photo, train and
   test, are then *estimated* by a network that did not see that photo's keypoints
   (training photos: two-fold cross-fitting), so that train and test poses are equally noisy;
2. hands: the exemplar-SVM ensemble on hand windows from those estimated joints, with
   object labels derived from the class where the data has none (:func:`stanford40.derive_objects`);
3. gaze: the frozen gaze network (``04_gaze/gaze_net.pt``) on head crops at the estimated head;
4. classification: the pose kNN, evidence terms and late-fusion SVM of
   :class:`~pedphone_lib.classify.ActivityClassifier`, with the fusion SVM trained on
   class-balanced score vectors (each class's rows repeated to the size of the largest).
"""
from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import sklearn

from .. import paths, profiles
from ..classify import ActivityClassifier
from ..data.schema import PedestrianSet, check_image_size, read_image
from ..data.stanford40 import concat_sets, derive_objects, folds_by_label
from ..gaze import GazeFeatureExtractor
from ..hands import ExemplarSVMEnsemble
from ..io import read_npz_cache, save_npz
from ..keys import array_key, code_key, images_key, json_key
from ..pose import PoseEstimator
from ..pose.train import TRAIN_VERSION
from . import landmark_cues as lc
from .fusion_variants import balance_fusion, extended_fusion, read_fold_scores, save_fold_scores
from .landmark_cues import photo_features
from .landmarks import require

# The profiles' settings of the real-photo pipeline (profiles.py, "realphoto").  Why the full profile's values: 16
# fine-tuning epochs at lr 3e-3 (the synthetic fine-tuning's rate) fit the photos that 4 at
# 1e-3 underfit; a trimmed loss (trim 0.2) since the automatic keypoints carry no
# confidence; linear fusion SVMs, since with RBF the weak hand and gaze columns were fitted
# as noise and the fusion fell below pose alone; the paper's K = 100 and alpha (larger hand
# windows raised the hand term's AUC but not the fusion).  The measurements behind each
# choice: notebook 10, "Why these settings".
SETTINGS = profiles.by_profile("realphoto")


class RealPhotoError(ValueError):
    """Photos the real-photo method cannot be trained on; the message says why."""


def read_set_images(ds: PedestrianSet) -> list[np.ndarray]:
    """Every row's RGB image, read once (rows sharing a file share the array); each checked
    against its record's ``image_size`` (:class:`~pedphone_lib.data.DatasetError` naming the
    row otherwise)."""
    cache: dict[str, np.ndarray] = {}
    out = []
    for i, p in enumerate(ds.image_paths):
        if p not in cache:
            cache[p] = read_image(p)
        out.append(check_image_size(cache[p], ds, i))
    return out


def upstream_files(profile: str | None = None, seed: int = 0) -> tuple[str, int, Path, Path]:
    """(profile, seed, pose checkpoint, gaze checkpoint) of the synthetic-trained stages.

    ``profile`` None: the ``full`` artefacts if they exist, else ``smoke``; a missing file
    raises :class:`~pedphone_lib.paths.MissingStageOutput` naming the notebook to run.
    """
    def files(p, s):
        return (paths.work_dir(p, s, "01_pose") / "cpm_finetuned.pt",
                paths.work_dir(p, s, "04_gaze") / "gaze_net.pt")

    if profile is None:
        for p in ("full", "class", "smoke"):
            if all(f.is_file() for f in files(p, seed)):
                profile = p
                break
        else:
            profile = "full"
    pose, gaze = files(profile, seed)
    paths.require(pose, paths.stage_notebook("01"), "the synthetic-trained pose network")
    paths.require(gaze, paths.stage_notebook("04"), "the gaze network")
    return profile, seed, pose, gaze


def pose_targets(ds: PedestrianSet) -> tuple[np.ndarray, np.ndarray]:
    """Keypoint targets for pose fine-tuning: (joints (N, 8, 2) px with NaN where unusable,
    usable (N,) bool rows).  A Stanford 40 set keeps only its plausible skeletons
    (:func:`stanford40.skeleton_plausibility`); a pedphone set its labelled joints."""
    j = np.array(ds.joints, float)
    j[np.asarray(ds.joint_vis) == 0] = np.nan
    usable = np.isfinite(j).all(-1).sum(1) >= 4
    if hasattr(ds, "plausible"):
        usable &= np.asarray(ds.plausible, bool)
    j[~usable] = np.nan
    return j, usable


def derived_objects(ds: PedestrianSet, joints: np.ndarray) -> np.ndarray:
    """Object in each hand (N, 2): derived from the class and ``joints`` for a Stanford 40 set
    (the photos carry no per-hand label), the dataset's own labels otherwise."""
    if hasattr(ds, "class_names"):
        return derive_objects(joints, ds.class_names)[0]
    return np.asarray(ds.objects, np.int64)


@dataclass
class Cues:
    """The per-pedestrian cues of a set of photos: estimated ``joints`` (N, 8, 2) px, the
    ``hand`` features (``HandFeatures``, training windows included when ``training``), the
    ``gaze`` features (N, 169) and ``gaze_valid`` (N,)."""

    joints: np.ndarray
    hand: object
    gaze: np.ndarray
    gaze_valid: np.ndarray

    def subset(self, rows) -> "Cues":
        rows = np.asarray(rows)
        return Cues(self.joints[rows], self.hand.subset(rows), self.gaze[rows], self.gaze_valid[rows])


@dataclass
class RealPhotoPipeline:
    """The whole single-frame method, trained on photos with noisy keypoints.

    Args:
        profile: settings profile of this pipeline and of the ESVM ensemble ("smoke"/"full").
        seed: every random choice.
        upstream_profile, upstream_seed: which synthetic-trained pose and gaze networks to
            start from (None: :func:`upstream_files` picks).
        K, finetune_epochs, lr, trim, crossfit, max_finetune: None = :data:`SETTINGS`;
            ``lr`` is the learning rate of the pose fine-tuning on the photos;
            ``trim`` is the fraction of worst-fitting joints the trimmed loss ignores in each
            batch; ``crossfit`` the folds of cross-fitted training-photo estimates (1 = the
            final network estimates its own training photos); ``max_finetune`` caps the
            photos used for fine-tuning (the smoke profile's 120; the full profile's is None,
            every photo; a number above the photo count also takes them all).
        finetune_pose: fine-tune the CPM on the training keypoints (False: synthetic-trained only).
        pose_upper: fraction of the box height (from the top) the fine-tuned CPM looks at
            (None: the synthetic network's setting); 1.0 = the whole box.
        fusion_kernel: kernel of the fusion SVMs, "cv" (chosen by cross-validation on the
            training score vectors), "rbf" or "linear"; None = :data:`SETTINGS`.
        balance: class-balanced fusion SVMs (:func:`balance_fusion`).
        cues, method: as :class:`~pedphone_lib.classify.ActivityClassifier`.
        landmark_cues: beyond the paper, off by default: the landmark cue of
            :mod:`.landmark_cues` (MediaPipe's body and hand landmarks, a classifier trained on
            the source classes) as 3 more fusion columns beside the paper's cues
            (:meth:`fit` / :meth:`predict_set`, and :func:`~.crossval.cross_validate`); needs
            the landmark models (:func:`.landmarks.available`).
        landmark_cache: a folder for the landmark caches (None: not cached).
        device: torch device (None: CUDA when available, else CPU).
        log: a print-like function for progress messages.
    """

    profile: str = "full"
    seed: int = 0
    upstream_profile: str | None = None
    upstream_seed: int | None = None
    K: int | None = None
    finetune_epochs: int | None = None
    lr: float | None = None
    trim: float | None = None
    crossfit: int | None = None
    max_finetune: int | None = None
    fusion_kernel: str | None = None
    finetune_pose: bool = True
    pose_upper: float | None = 1.0
    balance: bool = True
    cues: str = "pose_hands_gaze"
    method: str = "fusion"
    landmark_cues: bool = False
    landmark_cache: str | Path | None = None
    device: str | None = None
    log: object = print
    timings: dict = field(default_factory=dict)

    def __post_init__(self):
        paths.check_profile(self.profile)
        st = SETTINGS[self.profile]
        self.K = st["K"] if self.K is None else int(self.K)
        self.finetune_epochs = st["finetune_epochs"] if self.finetune_epochs is None else int(self.finetune_epochs)
        self.lr = st["lr"] if self.lr is None else float(self.lr)
        self.trim = st["trim"] if self.trim is None else float(self.trim)
        self.crossfit = st["crossfit"] if self.crossfit is None else int(self.crossfit)
        self.fusion_kernel = st["fusion_kernel"] if self.fusion_kernel is None else str(self.fusion_kernel)
        self.max_finetune = st["max_finetune"] if self.max_finetune is None else int(self.max_finetune)

    # ------------------------------------------------------------------ upstream models
    def load_upstream(self) -> "RealPhotoPipeline":
        p, s, pose, gaze = upstream_files(self.upstream_profile, self.seed if self.upstream_seed is None
                                          else self.upstream_seed)
        self.upstream_ = {"profile": p, "seed": s, "pose": str(pose), "gaze": str(gaze)}
        self.pose_synthetic_ = PoseEstimator.load(pose, device=self.device)
        self.gaze_ = GazeFeatureExtractor.load(gaze, device=self.device)
        return self

    def _need_upstream(self):
        if not hasattr(self, "pose_synthetic_"):
            self.load_upstream()

    def pose_start(self):
        """The network the photo fine-tuning starts from: the real-people pre-trained one
        (``pose_pretrained_``, see :mod:`pedphone_lib.realphoto.pretrain`) when set, else
        the synthetic-trained one."""
        self._need_upstream()
        pre = getattr(self, "pose_pretrained_", None)
        return self.pose_synthetic_ if pre is None else pre

    # ------------------------------------------------------------------ pose
    def finetune(self, images: Sequence[np.ndarray], boxes: np.ndarray, targets: np.ndarray,
                 rows: np.ndarray | None = None, desc: str = "fine-tune"):
        """A copy of the synthetic-trained CPM fine-tuned on ``targets`` (N, 8, 2) px (NaN =
        unusable) of the photos ``rows``, with the trimmed loss."""
        self._need_upstream()
        rows = np.arange(len(boxes)) if rows is None else np.asarray(rows)
        rows = rows[np.isfinite(targets[rows]).all(-1).any(-1)]
        if self.max_finetune is not None and len(rows) > self.max_finetune:
            rows = np.sort(np.random.default_rng(self.seed).choice(rows, self.max_finetune, replace=False))
        if len(rows) < 2:
            raise RealPhotoError(f"pose fine-tuning needs at least 2 photos with usable keypoints, got {len(rows)}")

        start = self.pose_start()
        st = copy.deepcopy(start.settings)
        st["finetune"] = {**st["finetune"], "min_iters": 0, "lr": self.lr}  # the epochs set the schedule
        if self.pose_upper is not None and "upper" in st:
            # Street pedestrians are whole bodies, so the synthetic network may look at the top
            # of the box only; a photo's box often holds just an upper body, whose hands lie at
            # its bottom, so the fine-tuned network sees the whole box.
            st["upper"] = float(self.pose_upper)
        model = copy.deepcopy(start.model)
        est = PoseEstimator(model, settings=st, device=self.device)
        data = {"images": [images[i] for i in rows], "boxes": np.asarray(boxes)[rows], "joints": targets[rows]}
        loss = "trimmed" if self.trim > 0 else "mse"
        return est.fit(data, phase="finetune", epochs=self.finetune_epochs, loss=loss, trim=self.trim,
                       seed=self.seed, progress=False, desc=desc)

    def estimate_joints(self, ds: PedestrianSet, images: Sequence[np.ndarray], final: bool = True,
                        cache: str | Path | None = None) -> dict:
        """Fine-tune on ``ds`` (if it has keypoints) and estimate the joints of its photos.

        Returns dict: ``joints`` (N, 8, 2) px, each photo's joints from a network that did
        not train on it when ``crossfit`` >= 2 (else from the final network); ``joints_seen`` (N, 8, 2)
        px, each photo's joints from the network that did train on it (how closely the network
        fits the keypoints it saw, beside how it generalises); ``joints_synthetic``
        from the synthetic-trained network; ``fold`` (N,) the cross-fitting fold; ``usable``
        (N,) rows whose keypoints were training targets; ``histories`` the training logs.
        With ``final`` also fine-tunes on all of ``ds`` and sets ``self.pose_`` to it (the
        network that :meth:`predict_set` uses).  With ``cache`` (an .npz path, only when
        ``final`` is False) the arrays are stored there with a key of the photos, targets,
        settings and starting network, and reused while that key is unchanged.
        """
        self._need_upstream()
        t0 = time.perf_counter()
        boxes = np.asarray(ds.boxes, float)
        targets, usable = pose_targets(ds)
        key = None
        if cache is not None and not final:
            key = json_key({"ids": list(np.asarray(ds.ids).astype(str)), "images": images_key(images),
                                "boxes": boxes.round(2).tolist(),
                                "targets": np.nan_to_num(targets, nan=-1).round(2).tolist(),
                                "epochs": self.finetune_epochs, "lr": self.lr, "trim": self.trim,
                                "crossfit": self.crossfit, "outputs": 2,     # 2: with joints_seen
                                "train_version": TRAIN_VERSION,
                                "max": self.max_finetune, "seed": self.seed, "upper": self.pose_upper,
                                "finetune": self.finetune_pose, "init": self.pose_synthetic_.key,
                                "pretrained": getattr(getattr(self, "pose_pretrained_", None), "key", None),
                                "test_scales": list(self.pose_synthetic_.test_scales()),
                                # the file's path only where the network has no content key: a
                                # data folder moved elsewhere keeps its caches
                                "init_path": None if self.pose_synthetic_.key is not None else
                                (self.upstream_.get("pose") if hasattr(self, "upstream_") else None)})
            cache = Path(cache)
            z = read_npz_cache(cache, key)     # None when missing, damaged or made from other inputs
            if z is not None:
                self.log(f"pose: photos, keypoints and settings unchanged; reusing {cache}")
                self.timings["pose"] = time.perf_counter() - t0
                return {"joints": z["joints"], "joints_seen": z["joints_seen"],
                        "joints_synthetic": z["joints_synthetic"], "fold": z["fold"],
                        "usable": z["usable"], "histories": json.loads(str(z["histories"]))}
        out = {"joints_synthetic": self.pose_synthetic_.predict(images, boxes)["joints"],
               "fold": np.zeros(len(ds), np.int64), "usable": usable, "histories": {}}
        if not self.finetune_pose or usable.sum() < 2:
            if self.finetune_pose:
                self.log(f"pose: only {int(usable.sum())} photos have usable keypoints; keeping the "
                         "synthetic-trained network")
            self.pose_ = self.pose_synthetic_
            out["joints"] = out["joints_seen"] = out["joints_synthetic"]
            self.timings["pose"] = time.perf_counter() - t0
            return out
        self.log(f"pose: fine-tuning on {int(usable.sum())} of {len(ds)} photos "
                 f"(trimmed loss, trim {self.trim})")
        out["histories"] = {}
        if final or self.crossfit < 2:
            self.pose_ = self.finetune(images, boxes, targets)
            out["histories"]["all"] = self.pose_.history
        if self.crossfit >= 2 and len(ds) >= 2 * self.crossfit:
            fold = folds_by_label(np.asarray(ds.activity), self.crossfit, self.seed) \
                if np.bincount(ds.activity).min() >= self.crossfit else np.arange(len(ds)) % self.crossfit
            joints, joints_seen = np.full((len(ds), 8, 2), np.nan), np.full((len(ds), 8, 2), np.nan)
            for f in range(self.crossfit):
                te, tr = np.flatnonzero(fold == f), np.flatnonzero(fold != f)
                est = self.finetune(images, boxes, targets, rows=tr, desc=f"fold {f}")
                joints[te] = est.predict([images[i] for i in te], boxes[te])["joints"]
                joints_seen[tr] = est.predict([images[i] for i in tr], boxes[tr])["joints"]
                out["histories"][f"fold{f}"] = est.history
            out["fold"] = fold
        else:
            joints = joints_seen = self.pose_.predict(images, boxes)["joints"]
        out["joints"] = joints
        out["joints_seen"] = joints_seen
        self.timings["pose"] = time.perf_counter() - t0
        if key is not None:
            hist = {k: {"iterations": int(h["iterations"]), "seconds": float(h["seconds"]),
                        "loss": [float(v) for v in h["loss"]], "epoch_loss": [float(v) for v in h["epoch_loss"]]}
                    for k, h in out["histories"].items()}
            save_npz(cache, key=np.array(key), joints=joints, joints_seen=joints_seen,
                     joints_synthetic=out["joints_synthetic"],
                     fold=out["fold"], usable=out["usable"], histories=np.array(json.dumps(hist)))
        return out

    # ------------------------------------------------------------------ hands + gaze
    def new_ensemble(self):
        return ExemplarSVMEnsemble.for_profile(self.profile, seed=self.seed, device=self.device)

    def compute_cues(self, images: Sequence[np.ndarray], boxes: np.ndarray, joints: np.ndarray,
                     training: bool = False, hand_joints: np.ndarray | None = None) -> Cues:
        """Hand-window HOG (with exemplar training windows when ``training``) and gaze
        features of photos from their estimated joints; ``hand_joints`` (N, 8, 2) px, when
        given, place the hand windows instead (e.g. wrists moved so that eq. 1 lands on the
        detected hands, :func:`.landmark_report.hand_centred_joints`)."""
        self._need_upstream()
        t0 = time.perf_counter()
        boxes = np.asarray(boxes, float)
        hand = self.new_ensemble().features(list(images), joints if hand_joints is None else hand_joints, boxes,
                                            training=training)
        t1 = time.perf_counter()
        gaze, valid = self.gaze_.transform_with_flags(list(images), joints, boxes)
        self.timings["hand_features"] = self.timings.get("hand_features", 0.0) + t1 - t0
        self.timings["gaze"] = self.timings.get("gaze", 0.0) + time.perf_counter() - t1
        return Cues(np.asarray(joints, float), hand, np.asarray(gaze, float), np.asarray(valid, bool))

    # ------------------------------------------------------------------ classifier
    def fit_classifier(self, boxes: np.ndarray, y: np.ndarray, objects: np.ndarray, cues: Cues):
        """The ESVM ensemble and the activity classifier on training cues; returns (ensemble, classifier)."""
        t0 = time.perf_counter()
        ens = self.new_ensemble().fit_features(cues.hand, objects)
        p_train = ens.score_features(cues.hand)
        t1 = time.perf_counter()
        # quiet: small folds, K cut to a fold and filled-in joints are expected with photos;
        # the classifier keeps them in fit_notes_
        clf = ActivityClassifier(K=self.K, method=self.method, cues=self.cues, seed=self.seed,
                                 kernel=self.fusion_kernel, quiet=True, ensemble=ens,
                                 gaze_extractor=getattr(self, "gaze_", None),
                                 pose_estimator=getattr(self, "pose_", None))
        clf.fit(np.asarray(boxes, float), np.asarray(y, int), joints=cues.joints, gaze_features=cues.gaze,
                hand_scores=p_train, exemplars=ens)
        if self.balance:
            balance_fusion(clf)
        self.timings["esvm_fit"] = self.timings.get("esvm_fit", 0.0) + t1 - t0
        self.timings["classifier_fit"] = self.timings.get("classifier_fit", 0.0) + time.perf_counter() - t1
        return ens, clf

    def fit(self, train: PedestrianSet, images: Sequence[np.ndarray] | None = None,
            others: tuple | None = None) -> "RealPhotoPipeline":
        """Fit every stage on a training set (pose fine-tuning, ESVMs, classifier).

        ``others`` (set, images, joints (M, 8, 2) px) adds photos to the classifier's
        training set only, with joints estimated elsewhere (the other classes as "none",
        :mod:`.other_classes`); the pose network is fine-tuned on ``train`` alone."""
        images = read_set_images(train) if images is None else list(images)
        joints, boxes = self.estimate_joints(train, images)["joints"], np.asarray(train.boxes, float)
        if others is not None:
            o_set, o_images, o_joints = others
            train, images = concat_sets(train, o_set), images + list(o_images)
            joints, boxes = np.concatenate([joints, o_joints]), np.concatenate([boxes, o_set.boxes])
        cues = self.compute_cues(images, boxes, joints, training=True)
        self.ensemble_, self.classifier_ = self.fit_classifier(boxes, train.activity, derived_objects(train, joints),
                                                               cues)
        if self.landmark_cues:
            self.fit_landmark_cue(train, images, boxes)
        return self

    # ------------------------------------------------------------------ the landmark cue (beyond the paper)
    def _landmark_cache(self, role: str) -> Path | None:
        return None if self.landmark_cache is None else Path(self.landmark_cache) / f"landmarks_{role}.npz"

    def landmark_features(self, images: Sequence, boxes: np.ndarray, role: str = "cv"):
        """(X (N, F), :class:`~.landmarks.Landmarks`) of N person boxes, cached under
        ``landmark_cache`` as ``landmarks_<role>.npz`` (rows keyed by content, so a later call
        on the same photos reads them back); :class:`~.landmarks.LandmarksUnavailable` where
        the landmark models are not installed."""
        require()
        return photo_features(images, np.asarray(boxes, float), cache=self._landmark_cache(role), log=self.log)

    def fit_landmark_cue(self, train: PedestrianSet, images: Sequence[np.ndarray], boxes: np.ndarray):
        """The landmark classifier on every training photo (``landmark_classifier_``) and a
        fusion SVM of the fitted classifier's kind on the paper's cross-validated training
        score vectors with the landmark cue's cross-fitted probabilities beside them
        (``landmark_fusion_``)."""
        st = lc.SETTINGS[self.profile]
        t0 = time.perf_counter()
        X, _ = self.landmark_features(images, boxes, role="fit")
        src, y = lc.source_labels(train), np.asarray(train.activity, int)
        folds = folds_by_label(src, lc.fold_count(src, st["folds"]), self.seed)
        held = lc.cross_validated(X, src, y, folds, seed=self.seed, **st["classifier"])["proba"]
        self.landmark_classifier_ = lc.LandmarkCueClassifier(seed=self.seed, **st["classifier"]).fit(X, src, y)
        # with Platt probabilities: a saved model reports the probabilities of the fusion that decides
        self.landmark_fusion_ = extended_fusion(self.classifier_, held, self.cues, self.balance, probability=True)
        self.timings["landmarks_fit"] = time.perf_counter() - t0
        return self

    def landmark_scores_cv(self, ds: PedestrianSet, images: Sequence[np.ndarray], folds: np.ndarray) -> dict:
        """The landmark cue's cross-fitted probabilities for the evaluation's ``folds``, as
        :func:`~.crossval.cross_validate` reads extra fusion columns (:func:`.landmark_cues.nested_scores`)."""
        X, _ = self.landmark_features(images, np.asarray(ds.boxes, float), role="cv")
        st = lc.SETTINGS[self.profile]
        source, activity, folds = lc.source_labels(ds), np.asarray(ds.activity, int), np.asarray(folds, int)
        # 15 boosted fits for 5 folds: cached beside the landmarks, keyed by every input of the fits
        cache = None if self.landmark_cache is None else Path(self.landmark_cache) / "landmark_scores_cv.npz"
        key = json_key({"what": "landmark cue scores", "shape": list(X.shape), "X": array_key(X),
                        "source": array_key(source), "activity": activity.tolist(), "folds": folds.tolist(),
                        "classifier": st["classifier"], "bins": lc.N_BINS, "seed": int(self.seed),
                        "sklearn": sklearn.__version__, "code": code_key("realphoto.landmark_cues")})
        stored = None if cache is None else read_fold_scores(cache, key)
        if stored is not None:
            self.log(f"landmark cue scores: features, folds and settings unchanged; reusing {cache.name}")
            return stored[0]
        out = lc.nested_scores(X, source, activity, folds, seed=self.seed, **st["classifier"])
        if cache is not None:
            save_fold_scores(cache, key, out)
        return out

    def terms(self, clf, ens, cues: Cues, boxes: np.ndarray) -> dict:
        """Evidence terms (gaze, hand, prior, scores, idx, ...) of query cues."""
        p = ens.score_features(cues.hand)
        return clf.cue_terms(cues.joints, np.asarray(boxes, float), cues.gaze, hand_scores=p)

    def predict_set(self, test: PedestrianSet, images: Sequence[np.ndarray] | None = None) -> dict:
        """Predictions for a test set from its pixels and boxes only: dict with ``pred`` (N,),
        ``proba`` (N, 3), ``joints`` (N, 8, 2) and the evidence ``terms``; with
        ``landmark_cues``, ``pred`` and ``proba`` are the fusion's with the landmark columns,
        ``pred_paper`` and ``proba_paper`` the paper's cues' alone and ``landmark_proba`` (N, 3)
        the landmark cue's."""
        if not hasattr(self, "classifier_"):
            raise RuntimeError("RealPhotoPipeline is not fitted: call fit() first")
        images = read_set_images(test) if images is None else list(images)
        boxes = np.asarray(test.boxes, float)
        joints = self.pose_.predict(images, boxes)["joints"]
        cues = self.compute_cues(images, boxes, joints)
        t = self.terms(self.classifier_, self.ensemble_, cues, boxes)
        out = {"pred": self.classifier_.decide(t), "proba": self.classifier_.decide_proba(t),
               "joints": joints, "terms": t, "cues": cues}
        if self.landmark_cues:
            # the fusion with the landmark columns decides; the paper's fusion stays beside it
            X, _ = self.landmark_features(images, boxes, role="predict")
            score = self.landmark_classifier_.predict_proba(X)
            S = np.hstack([t["scores"], score])
            out.update(pred_paper=out["pred"], proba_paper=out["proba"], landmark_proba=score,
                       pred=self.landmark_fusion_.predict(S), proba=self.landmark_fusion_.predict_proba(S))
        return out
