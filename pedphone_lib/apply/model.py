"""The trained single-frame method as one saved object (paper IV): :class:`PedestrianActivityModel`.

``fit`` trains every stage on a dataset with :class:`~pedphone_lib.evaluate.RealPhotoPipeline`
(pose fine-tuning, hand exemplar SVMs, gaze network, pose-neighbour database and fusion SVMs);
``predict`` / ``predict_proba`` / ``predict_details`` classify person boxes in unlabelled
images; ``save`` / ``load`` write and read a bundle folder::

    MODEL/manifest.json      format, library version, settings, training-data hash, per-file sha256
    MODEL/pose.pt            the fine-tuned pose network (PoseEstimator checkpoint)
    MODEL/gaze.pt            the frozen gaze network
    MODEL/ensemble.npz       the exemplar-SVM ensemble
    MODEL/classifier.npz     neighbour database, evidence terms and fusion SVMs
    MODEL/gpdm_bank.npz      the GPDMs of the pose tracker (paper V-A), when available
    MODEL/landmark_cue.npz   beyond the paper, when fitted with ``landmark_cues``: the landmark
                             cue's classifier (its training rows, refitted on load) and the
                             fusion SVM over the paper's terms and the cue's probabilities

With the landmark cue, photos are decided by that fusion (MediaPipe's body and hand landmarks
on every box) where the landmark models are installed; where they are not, the bundle's own
paper fusion decides and :meth:`landmark_status` says why (``predict`` warns and records it in
``predictions.meta.json``).  Videos keep the paper's fusion either way (the tracker's scheme).

No file of a bundle can run code: the arrays are .npz read with ``allow_pickle=False``,
the networks torch state dicts and plain values read with ``weights_only=True``, the rest
JSON.  ``load`` refuses a bundle of another library version or format, a manifest whose
settings or file list are not what :meth:`save` writes (a name outside the bundle, an
unknown file), any file whose checksum differs from the manifest's, and any file that
cannot be read as its format, with a message naming the file.  The checksums find damage;
what makes a bundle from elsewhere safe to load is that none of its formats executes.

``save`` never deletes what it did not write: the folder must be new, empty, or a bundle
(replaced only by ``fit --overwrite``), and not an input (:func:`check_model_out`).
"""
from __future__ import annotations

import inspect
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

import numpy as np
import sklearn
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from .. import __version__, paths
from ..classify.pipeline import ActivityClassifier, as_image_list
from ..constants import ACTIVITIES, JOINTS, N_CLASSES
from ..data.schema import DatasetError
from ..evaluate import EvaluateError, load_spec
from ..gaze import GazeFeatureExtractor
from ..hands import ExemplarSVMEnsemble
from ..io import OutputDirError, write_json
from ..keys import dataset_key
from ..pose import PoseEstimator
from ..realphoto import RealPhotoPipeline, read_set_images, upstream_files
from ..realphoto.landmark_cues import photo_features
from ..realphoto import landmarks as landmark_models
from ..realphoto.landmarks import LANDMARKS_VERSION, LandmarksUnavailable, MEDIAPIPE_VERSION
from ..tracking.models import load_bank, save_bank
from .bundle import (BUNDLE_FORMAT, LANDMARK_FILE, MANIFEST, ModelBundleError, check_bundle, check_model_out,
                     load_landmark_cue, move_bundle_in, save_landmark_cue, sha256_file)

# The fewest training pedestrians of each activity present: the classifier's train score
# vectors come from stratified cross-validation over its n_folds folds.
MIN_PER_CLASS = int(inspect.signature(ActivityClassifier).parameters["n_folds"].default)


def training_data_hash(ds) -> str:
    """sha256 (:func:`~pedphone_lib.keys.dataset_key`) over what the model saw of each training
    row: id, box, annotated joints and their visibility, hands, objects, activity, and the
    bytes of every image."""
    return dataset_key(ds, ("boxes", "joints", "joint_vis", "hands", "hand_vis", "objects", "activity"), length=64)


def _landmark_record(cue_in: bool) -> dict:
    """The manifest's ``landmark_cue`` record (see :func:`~.bundle.check_landmark_fields`)."""
    if not cue_in:
        return {"in": False}


    return {"in": True, "mediapipe": MEDIAPIPE_VERSION, "landmarks_version": LANDMARKS_VERSION,
            "sklearn": sklearn.__version__}


def _cue_record(terms: dict, i: int) -> dict:
    return {k: [round(float(v), 5) for v in terms[k][i]] for k in ("gaze", "hand", "prior")}


class PedestrianActivityModel(BaseEstimator):
    """none / texting / phone call of person boxes in images, a scikit-learn estimator.

    Args (stored as given; checked by :meth:`fit`):
        profile: settings profile ("smoke" or "full") of the training (see
            ``realphoto.SETTINGS``); also which synthetic-trained pose and gaze networks it
            starts from when ``upstream_profile`` is None.
        seed: every random choice of the training.
        upstream_profile, upstream_seed: the synthetic stage outputs to start from.
        K, finetune_epochs, lr, trim, crossfit, max_finetune, fusion_kernel: settings of the
            training (:class:`~pedphone_lib.realphoto.RealPhotoPipeline`); None = the profile's.
        finetune_pose: fine-tune the pose network on the training keypoints first.
        pose_upper: fraction of the box height (from the top) the fine-tuned pose network sees.
        balance: class-balanced fusion SVMs.
        cues, method: which evidence and which decision rule (as ``ActivityClassifier``).
        landmark_cues: beyond the paper, the landmark cue (MediaPipe's body and hand landmarks,
            a classifier of the source classes) as 3 more fusion columns for photos; needs the
            landmark models to fit (``realphoto.landmarks.available``).
        device: torch device (None: CUDA when available, else CPU).
        log: print-like function for progress messages.

    Fitted attributes: ``pose_`` (PoseEstimator), ``gaze_`` (GazeFeatureExtractor),
    ``ensemble_`` (ExemplarSVMEnsemble), ``classifier_`` (ActivityClassifier), ``bank_``
    (dict name -> GPDM, or None), ``classes_`` (the activity names), ``manifest_`` (what
    :meth:`save` writes), ``landmark_classifier_`` and ``landmark_fusion_`` (None without the
    landmark cue).
    """

    def __init__(self, profile: str = "smoke", seed: int = 0, upstream_profile: str | None = None,
                 upstream_seed: int | None = None, K: int | None = None, finetune_epochs: int | None = None,
                 lr: float | None = None, trim: float | None = None, crossfit: int | None = None,
                 max_finetune: int | None = None, fusion_kernel: str | None = None, finetune_pose: bool = True,
                 pose_upper: float | None = 1.0, balance: bool = True, cues: str = "pose_hands_gaze",
                 method: str = "fusion", landmark_cues: bool = False, device: str | None = None, log=print):
        self.profile = profile
        self.seed = seed
        self.upstream_profile = upstream_profile
        self.upstream_seed = upstream_seed
        self.K = K
        self.finetune_epochs = finetune_epochs
        self.lr = lr
        self.trim = trim
        self.crossfit = crossfit
        self.max_finetune = max_finetune
        self.fusion_kernel = fusion_kernel
        self.finetune_pose = finetune_pose
        self.pose_upper = pose_upper
        self.balance = balance
        self.cues = cues
        self.method = method
        self.landmark_cues = landmark_cues
        self.device = device
        self.log = log

    PIPELINE_PARAMS = ("K", "finetune_epochs", "lr", "trim", "crossfit", "max_finetune", "fusion_kernel",
                       "finetune_pose", "pose_upper", "balance", "cues", "method", "landmark_cues")

    def _validate_params(self) -> None:
        paths.check_profile(self.profile)
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool):
            raise ValueError(f"PedestrianActivityModel: seed must be an integer, got {self.seed!r}")
        if self.K is not None and int(self.K) < 1:
            raise ValueError(f"PedestrianActivityModel: K must be at least 1, got {self.K!r}")
        if self.pose_upper is not None and not 0 < float(self.pose_upper) <= 1:
            raise ValueError(f"PedestrianActivityModel: pose_upper must be in (0, 1], got {self.pose_upper!r}")
        if not callable(self.log):
            raise ValueError("PedestrianActivityModel: log must be a print-like function")
        if not isinstance(self.landmark_cues, bool):
            raise ValueError(f"PedestrianActivityModel: landmark_cues must be True or False, "
                             f"got {self.landmark_cues!r}")
        if self.landmark_cues:
            ok, why = landmark_models.available()
            if not ok:
                raise LandmarksUnavailable(f"PedestrianActivityModel(landmark_cues=True): {why}")

    # ------------------------------------------------------------------ fitting
    def fit(self, train, images: Sequence[np.ndarray] | None = None,
            spec: str | None = None) -> "PedestrianActivityModel":
        """Train every stage on ``train`` (a ``PedestrianSet`` of single pedestrians, or a
        dataset spec string ``pedphone:DIR`` / ``stanford40:ROOT``)."""
        self._validate_params()
        t0 = time.perf_counter()
        if isinstance(train, (str, os.PathLike)):
            spec = str(train)
            train = load_spec(spec, "train", seed=self.seed)
        counts = np.bincount(np.asarray(train.activity, int), minlength=N_CLASSES)
        if (counts > 0).sum() < 2:
            raise ValueError(f"{spec or train.root}: the training set holds a single activity; need at least two")
        few = [f"{ACTIVITIES[c]} ({counts[c]})" for c in range(N_CLASSES) if 0 < counts[c] < MIN_PER_CLASS]
        if few:
            raise ValueError(f"{spec or train.root}: too few training pedestrians of {', '.join(few)}: each activity "
                             f"present needs at least {MIN_PER_CLASS} (the classifier's {MIN_PER_CLASS}-fold "
                             "cross-validation); add pedestrians or leave that activity out")
        images = read_set_images(train) if images is None else list(images)
        pipe = RealPhotoPipeline(profile=self.profile, seed=self.seed, upstream_profile=self.upstream_profile,
                                 upstream_seed=self.upstream_seed, device=self.device, log=self.log,
                                 **{k: getattr(self, k) for k in self.PIPELINE_PARAMS})
        pipe.load_upstream()
        pipe.fit(train, images)
        self.pose_, self.gaze_ = pipe.pose_, pipe.gaze_
        self.ensemble_, self.classifier_ = pipe.ensemble_, pipe.classifier_
        self.landmark_classifier_ = getattr(pipe, "landmark_classifier_", None) if self.landmark_cues else None
        self.landmark_fusion_ = getattr(pipe, "landmark_fusion_", None) if self.landmark_cues else None
        self.classes_ = np.array(ACTIVITIES)
        self._attach()
        self.bank_ = self._upstream_bank(pipe.upstream_["profile"], pipe.upstream_["seed"])
        settings = {k: getattr(pipe, k) for k in ("profile", "seed", *self.PIPELINE_PARAMS)}
        self.manifest_ = {
            "format": BUNDLE_FORMAT, "library_version": __version__, "settings": settings,
            "upstream": pipe.upstream_, "landmark_cue": _landmark_record(self.landmark_cues),
            "training_data": {"spec": spec or str(train.root), "n": int(len(train)),
                              "activity_counts": np.bincount(train.activity, minlength=N_CLASSES).tolist(),
                              "sha256": training_data_hash(train)},
            "fit_seconds": round(time.perf_counter() - t0, 1),
            "timings": {k: round(float(v), 2) for k, v in pipe.timings.items()},
        }
        return self

    def _upstream_bank(self, profile: str, seed: int):
        path = paths.artefact(profile, seed, "gpdm_bank")
        if not path.is_file():
            self.log(f"note: no GPDM bank at {path} (notebooks/07_gpdm_tracking.ipynb makes it); "
                     "videos will be measured by the pose network on every frame")
            return None
        self.bank_path_ = path
        return load_bank(path)

    def _attach(self):
        c = self.classifier_
        c.pose_estimator, c.gaze_extractor, c.ensemble = self.pose_, self.gaze_, self.ensemble_

    def _check_fitted(self):
        check_is_fitted(self, "classifier_", msg="This %(name)s is not fitted yet: call fit() or load() first.")

    # ------------------------------------------------------------------ stages
    def estimate_pose(self, images, boxes) -> dict:
        """The pose network on boxes (N, 4): joints (N, 8, 2), scores (N, 8), heatmaps, crop_affine."""
        self._check_fitted()
        boxes = np.asarray(boxes, float).reshape(-1, 4)

        return self.pose_.predict(as_image_list(images, len(boxes)), boxes)

    def terms(self, images, boxes, joints, hand_term=None) -> dict:
        """Everything after pose for given joints (N, 8, 2): gaze features, hand windows and the
        exemplar SVMs (unless ``hand_term`` (N, 3) is reused), evidence terms and fusion."""
        self._check_fitted()
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        imgs = as_image_list(images, len(boxes))
        gaze = np.asarray(self.gaze_.transform(imgs, joints, boxes), float)
        # the real-photo classifier is quiet: joints it fills in are not warned per frame
        t = self.classifier_.cue_terms(joints, boxes, gaze, None, images=imgs, hand_term=hand_term)
        t["pred"] = self.classifier_.decide(t)
        t["proba"] = self.classifier_.decide_proba(t)
        return t

    def landmark_status(self) -> dict:
        """Whether photos are decided with the landmark cue: ``in_bundle`` (fitted with it),
        ``used`` (and the landmark models are installed here) and, when it is in the bundle
        but not used, the ``reason`` (the paper's fusion of the same bundle decides instead)."""
        self._check_fitted()
        if getattr(self, "landmark_fusion_", None) is None:
            return {"in_bundle": False, "used": False}

        ok, why = landmark_models.available()
        return {"in_bundle": True, "used": True} if ok else {
            "in_bundle": True, "used": False,
            "reason": f"the bundle holds the landmark cue but {why}; its photos are decided by the paper's fusion "
                      "of the same bundle"}

    def predict_details(self, images, boxes, landmarks: bool = True) -> dict:
        """Per box: ``pred`` (N,), ``proba`` (N, 3), ``joints`` (N, 8, 2) px, ``joint_scores``
        (N, 8), and the evidence terms ``gaze``/``hand``/``prior`` (N, 3) (eqs. 7-9).

        With the landmark cue in the bundle, ``landmarks`` True and the landmark models
        installed (:meth:`landmark_status`), ``pred`` / ``proba`` are the fusion's with the
        cue's columns, ``landmark`` (N, 3) the cue's own probabilities and ``pred_paper`` /
        ``proba_paper`` the paper's fusion; otherwise the paper's fusion decides."""
        self._check_fitted()
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        if len(boxes) == 0:
            z = np.zeros((0, N_CLASSES))
            return {"pred": np.zeros(0, int), "proba": z, "joints": np.zeros((0, 8, 2)),
                    "joint_scores": np.zeros((0, 8)),
                    "gaze": z, "hand": z, "prior": z}
        pose = self.estimate_pose(images, boxes)
        t = self.terms(images, boxes, pose["joints"])
        t["joints"], t["joint_scores"] = pose["joints"], pose["scores"]
        if landmarks and self.landmark_status()["used"]:
            X, _ = photo_features(as_image_list(images, len(boxes)), boxes, log=lambda *a: None)
            score = self.landmark_classifier_.predict_proba(X)
            S = np.hstack([t["scores"], score])
            t.update(pred_paper=t["pred"], proba_paper=t["proba"], landmark=score,
                     pred=self.landmark_fusion_.predict(S), proba=self.landmark_fusion_.predict_proba(S))
        return t

    def predict(self, images, boxes) -> np.ndarray:
        """Activity (N,) of each box (0 none, 1 texting, 2 phone call); ``images`` one RGB
        uint8 array per box, one for all boxes, or paths."""
        return self.predict_details(images, boxes)["pred"]

    def predict_proba(self, images, boxes) -> np.ndarray:
        """Class probabilities (N, 3) of each box."""
        return self.predict_details(images, boxes)["proba"]

    def records(self, details: dict, boxes) -> list[dict]:
        """JSON-ready per-person results of :meth:`predict_details`."""
        out = []
        for i, b in enumerate(np.asarray(boxes, float).reshape(-1, 4)):
            j, s = details["joints"][i], details["joint_scores"][i]
            out.append({"box": [round(float(v), 1) for v in b],
                        "joints": {n: [round(float(j[k, 0]), 1), round(float(j[k, 1]), 1), round(float(s[k]), 3)]
                                   for k, n in enumerate(JOINTS)},
                        "activity": ACTIVITIES[int(details["pred"][i])],
                        "probabilities": {a: round(float(p), 4) for a, p in zip(ACTIVITIES, details["proba"][i])},
                        "cues": _cue_record(details, i)})
            if "landmark" in details:   # beyond the paper: the landmark cue's own say, and the paper's fusion's
                out[-1]["landmark_cue"] = {a: round(float(p), 4) for a, p in zip(ACTIVITIES, details["landmark"][i])}
                out[-1]["activity_paper_cues"] = ACTIVITIES[int(details["pred_paper"][i])]
        return out

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path, overwrite: bool = False) -> Path:
        """Write the bundle folder ``path``, staged beside it and then moved in.

        ``path`` must be new, empty, or a bundle (replaced only with ``overwrite``): see
        :func:`check_model_out`, which is checked again here before anything is written."""
        self._check_fitted()
        path = check_model_out(path, overwrite=overwrite)
        path.parent.mkdir(parents=True, exist_ok=True)
        # a fresh staging folder of our own, so that nothing of anyone else's is ever removed
        stage = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent))
        try:
            self.pose_.save(stage / "pose.pt")
            self._save_gaze(stage / "gaze.pt")
            self.ensemble_.save(stage / "ensemble.npz")
            self.classifier_.save(stage / "classifier.npz")
            if getattr(self, "bank_", None):
                save_bank(stage / "gpdm_bank.npz", self.bank_)
            if getattr(self, "landmark_fusion_", None) is not None:
                save_landmark_cue(stage / LANDMARK_FILE, self.landmark_classifier_, self.landmark_fusion_)
            files = {f.name: sha256_file(f) for f in sorted(stage.iterdir()) if f.is_file()}
            man = {**self.manifest_, "files": files, "saved": time.strftime("%Y-%m-%dT%H:%M:%S%z")}

            write_json(stage / MANIFEST, man)
            move_bundle_in(stage, path)
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
        self.manifest_ = man
        return path

    def _save_gaze(self, dst: Path):
        src = getattr(self, "gaze_path_", None) or self.manifest_.get("upstream", {}).get("gaze")
        if not src or not Path(src).is_file():
            raise ModelBundleError(f"the gaze network's checkpoint {src} is gone; cannot save the bundle")
        shutil.copyfile(src, dst)

    @classmethod
    def load(cls, path: str | Path, device: str | None = None, log=print) -> "PedestrianActivityModel":
        """Read a bundle written by :meth:`save`, checking format, version, settings and
        checksums (:func:`check_bundle`); every file is read by a reader that cannot run
        code, and one that cannot be read as its format raises :class:`ModelBundleError`."""
        path = Path(path)
        man = check_bundle(path)
        st = man["settings"]
        up = man.get("upstream") or {}
        obj = cls(profile=st["profile"], seed=st["seed"], upstream_profile=up.get("profile"),
                  upstream_seed=up.get("seed"), device=device, log=log,
                  **{k: st[k] for k in cls.PIPELINE_PARAMS if k in st})
        readers = (("pose.pt", "pose_", lambda f: PoseEstimator.load(f, device=device)),
                   ("gaze.pt", "gaze_", lambda f: GazeFeatureExtractor.load(f, device=device)),
                   ("ensemble.npz", "ensemble_", ExemplarSVMEnsemble.load),
                   ("classifier.npz", "classifier_", ActivityClassifier.load))
        for name, attr, read in readers:
            try:
                setattr(obj, attr, read(path / name))
            except Exception as e:  # noqa: BLE001 -- zip, torch, numpy and format errors alike
                raise ModelBundleError(f"model bundle {path}: {name} passed its checksum but cannot be read "
                                       f"as a {name.rsplit('.', 1)[1]} file ({type(e).__name__}: {e})") from None
        obj.landmark_classifier_ = obj.landmark_fusion_ = None
        if LANDMARK_FILE in man["files"]:
            try:
                obj.landmark_classifier_, obj.landmark_fusion_ = load_landmark_cue(path / LANDMARK_FILE)
            except Exception as e:  # noqa: BLE001 -- zip, numpy, format and refit errors alike
                raise ModelBundleError(f"model bundle {path}: {LANDMARK_FILE} passed its checksum but cannot be "
                                       f"read as a landmark cue ({type(e).__name__}: {e})") from None
        obj.bank_ = None
        if (path / "gpdm_bank.npz").is_file():
            try:
                obj.bank_ = load_bank(path / "gpdm_bank.npz")
            except Exception as e:  # noqa: BLE001
                raise ModelBundleError(f"model bundle {path}: gpdm_bank.npz passed its checksum but cannot be "
                                       f"read ({type(e).__name__}: {e})") from None
        obj.gaze_path_ = path / "gaze.pt"
        obj.classes_ = np.array(ACTIVITIES)
        obj.manifest_ = man
        obj._attach()
        return obj


def _train_root(spec: str) -> Path | None:
    """The folder a dataset spec reads (``pedphone:DIR``, ``stanford40:ROOT``), if it names one."""
    kind, _, rest = str(spec).partition(":")
    return Path(rest) if rest and kind in ("pedphone", "stanford40") else None


def fit_cli(args) -> int:
    """``python -m pedphone_lib fit --train SPEC --out MODEL [--overwrite] [--profile P] [--seed N]``.

    The landmark cue (beyond the paper) is fitted into the bundle where the landmark models are
    installed (``args.landmarks`` True / False, where the parser gives it, forces it on / off)."""

    try:
        root = _train_root(args.train)
        out = check_model_out(args.out, overwrite=args.overwrite, inputs=[root] if root is not None else [])
        profile = args.profile
        if profile is None:
            profile = upstream_files(None, args.seed)[0]
        model = PedestrianActivityModel(profile=profile, seed=args.seed,
                                        landmark_cues=_want_landmarks(getattr(args, "landmarks", None)))
        model.fit(args.train)
        model.save(out, overwrite=args.overwrite)
    except (DatasetError, EvaluateError, ModelBundleError, OutputDirError, paths.MissingStageOutput, ValueError,
            LandmarksUnavailable) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    m = model.manifest_
    print(f"fitted on {m['training_data']['n']} pedestrians in {m['fit_seconds']} s -> {out} "
          f"(training data sha256 {m['training_data']['sha256'][:12]}; landmark cue "
          f"{'in' if model.landmark_cues else 'not in'} the bundle)")
    return 0


def _want_landmarks(flag: bool | None) -> bool:
    """``fit``'s landmark cue: ``flag`` None (no ``--landmarks`` / ``--no-landmarks``) = on where
    the landmark models are installed, with a note where they are not; True where they are not
    raises :class:`~pedphone_lib.realphoto.landmarks.LandmarksUnavailable`."""
    ok, why = landmark_models.available()
    if flag is None:
        if not ok:
            print(f"note: {why}; the bundle holds the paper's cues only")
        return ok
    return bool(flag)


def default_model_path(profile: str, seed: int = 0) -> Path:
    """Where notebook 11 keeps the bundle it fits on the synthetic singles of a run."""
    return paths.work_dir(profile, seed, "11_apply") / "model"


def fit_default_model(profile: str, seed: int = 0, path: Path | str | None = None,
                      log=print) -> PedestrianActivityModel:
    """Fit a bundle on the train split of the profile's synthetic singles and save it (at
    :func:`default_model_path` unless ``path``)."""
    spec = f"pedphone:{paths.require(paths.dataset_dir(profile, seed) / 'singles', '00_dataset.ipynb', 'the singles')}"
    # the paper's cues only: the landmark cue is trained on real people, these are drawn ones
    model = PedestrianActivityModel(profile=profile, seed=seed, upstream_profile=profile, landmark_cues=False,
                                    log=log).fit(spec)
    # the default path is the notebook's own work folder: a re-run replaces its earlier bundle
    model.save(default_model_path(profile, seed) if path is None else path, overwrite=path is None)
    return model
