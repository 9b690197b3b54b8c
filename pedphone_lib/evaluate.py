"""Train the whole single-frame pipeline on one dataset and evaluate it on another.

``python -m pedphone_lib evaluate --train SPEC --test SPEC [--classes ...] [--test-classes ...]
[--out DIR] [--seed N]`` where SPEC is ``stanford40:ROOT`` (the official Stanford 40 layout, see
:mod:`pedphone_lib.data.stanford40`) or ``pedphone:DIR`` (a dataset folder in the project's
format).  A Stanford 40 training root is read from its ``*_train.txt`` lists, a test root
from its ``*_test.txt`` lists (each falling back to the other list when a class has only
one).  Both the multi-cue method and the no-pose baseline (:mod:`pedphone_lib.baseline`)
are trained on the training set and scored on the test set, with the method's fusion
SVMs refit on the pose columns alone as a third row (``pose_only_fusion``: what the hand
and gaze cues add); per-class, overall and balanced accuracy and the confusion matrices
are printed and written to ``--out`` as JSON and CSV.

The method itself, :class:`~pedphone_lib.realphoto.RealPhotoPipeline`, and its
cross-validation and figures live in :mod:`pedphone_lib.realphoto`; this module holds the
dataset specs, the result files and the command.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from . import paths
from .baseline import HogSvmBaseline
from .constants import ACTIVITIES, N_CLASSES
from .data.schema import DatasetError, PedestrianSet, load_dataset
from .data.stanford40 import concat_sets, load_stanford40
from .io import OutputDirError, check_output_dir, write_json, write_table
from .metrics import accuracy_summary
from .realphoto import RealPhotoPipeline, classifier_variant, read_set_images
from .realphoto.landmark_cues import confuser_shares
from .realphoto import landmarks as landmark_models
from .realphoto.other_classes import choose_others, held_out_joints

SPEC_KINDS = ("stanford40", "pedphone")
# ``--test-classes default``: the root's default selection (the eight phone-question classes)
DEFAULT_CLASSES = "default"


class EvaluateError(ValueError):
    """A bad dataset spec or an unusable train/test pair; the message says which."""


# ------------------------------------------------------------------------------ datasets
def parse_spec(spec: str) -> tuple[str, Path]:
    """``"stanford40:ROOT"`` or ``"pedphone:DIR"`` -> (kind, path)."""
    kind, sep, rest = str(spec).partition(":")
    if not sep or kind not in SPEC_KINDS or not rest:
        raise EvaluateError(f"dataset spec {spec!r}: expected 'stanford40:ROOT' or 'pedphone:DIR'")
    return kind, Path(rest).expanduser()


def load_spec(spec: str, role: str = "train", classes: Sequence[str] | None = None,
              max_per_class: int | None = None, seed: int = 0, check_images: bool = True) -> PedestrianSet:
    """Load the pedestrians a spec names for ``role`` ("train" or "test").

    stanford40: the ``<class>_<role>.txt`` lists (the other list where a class lacks it).
    pedphone: the rows of split ``role`` if the dataset has any, else every row;
    ``classes`` there selects activity names (``none``, ``texting``, ``phone_call``).
    """
    if role not in ("train", "test"):
        raise ValueError(f"role must be 'train' or 'test', got {role!r}")
    kind, path = parse_spec(spec)
    if kind == "stanford40":
        other = "test" if role == "train" else "train"
        return load_stanford40(path, classes=classes, split=role, fallback_split=other,
                               max_per_class=max_per_class, seed=seed, check_images=check_images)
    ds = load_dataset(path)
    if ds.kind != "singles":
        raise EvaluateError(f"{path}: a {ds.kind!r} dataset; evaluate needs single pedestrians")
    if (ds.split == role).any():
        ds = ds.where(role)
    if classes:
        want = []
        for c in classes:
            if c not in ACTIVITIES:
                raise EvaluateError(f"--classes {c!r}: for a pedphone dataset use activity names {ACTIVITIES}")
            want.append(ACTIVITIES.index(c))
        ds = ds.subset(np.isin(ds.activity, want))
        if len(ds) == 0:
            raise EvaluateError(f"{path}: no pedestrians of the activities {list(classes)}")
    return ds


def accuracy_row(name: str, s: dict) -> list:
    pc = s["per_class_accuracy"]
    return [name] + [float("nan") if pc[a] is None else pc[a] for a in ACTIVITIES] + \
        [s["overall_accuracy"], s["balanced_accuracy"]]


ACCURACY_COLUMNS = ["method"] + list(ACTIVITIES) + ["overall", "balanced"]


def write_results(out: Path, result: dict, predictions: dict[str, np.ndarray], ids, y_true,
                  extra_columns: dict[str, Sequence] | None = None) -> dict[str, Path]:
    """``evaluate.json``, ``accuracy.csv/.md``, ``confusion_<method>.csv/.md`` and
    ``predictions.csv/.md`` under ``out`` (atomically)."""
    out = Path(out)
    files = {"json": write_json(out / "evaluate.json", result)}
    rows = [accuracy_row(m, s) for m, s in result["methods"].items()]
    files["accuracy"] = write_table("accuracy", rows, ACCURACY_COLUMNS, out,
                                    title=f"train {result['train']} -> test {result['test']}",
                                    note="Per-class accuracy = recall of that class; balanced = their mean.")[0]
    for m, s in result["methods"].items():
        cm = s["confusion"]
        files[f"confusion_{m}"] = write_table(
            f"confusion_{m}", [[ACTIVITIES[i]] + list(cm[i]) for i in range(N_CLASSES)],
            ["true \\ predicted"] + list(ACTIVITIES), out, title=f"{m}: rows true class, columns predicted")[0]
    cols = ["id", "true"] + [f"pred_{m}" for m in predictions] + list((extra_columns or {}).keys())
    prow = []
    for i in range(len(ids)):
        r = [str(ids[i]), ACTIVITIES[int(y_true[i])]] + [ACTIVITIES[int(predictions[m][i])] for m in predictions]
        r += [v[i] for v in (extra_columns or {}).values()]
        prow.append(r)
    files["predictions"] = write_table("predictions", prow, cols, out)[0]
    return files


def format_results(result: dict) -> str:
    """A plain-text table of the methods' accuracies and confusion matrices."""
    lines = [f"train: {result['train']} ({result['n_train']} pedestrians)",
             f"test:  {result['test']} ({result['n_test']} pedestrians)", ""]
    w = max(len(m) for m in result["methods"]) + 2
    lines.append("method".ljust(w) + "".join(c.rjust(12) for c in ACCURACY_COLUMNS[1:]))
    for m, s in result["methods"].items():
        r = accuracy_row(m, s)
        lines.append(m.ljust(w) + "".join(f"{v:12.3f}" for v in r[1:]))
    for m, s in result["methods"].items():
        lines += ["", f"confusion ({m}; rows true, columns predicted):",
                  " " * 12 + "".join(a.rjust(12) for a in ACTIVITIES)]
        for i, a in enumerate(ACTIVITIES):
            lines.append(a.rjust(12) + "".join(f"{v:12d}" for v in s["confusion"][i]))
    return "\n".join(lines)


# ------------------------------------------------------------------------- the command
def evaluate(train_spec: str, test_spec: str, classes: Sequence[str] | None = None,
             out: str | Path | None = None, seed: int = 0, profile: str | None = None,
             log=print, test_classes: Sequence[str] | None = None, max_others: int | None = None,
             landmarks: bool | None = None) -> dict:
    """Train the multi-cue pipeline and the baseline on ``train_spec``, score both on
    ``test_spec``, write the results under ``out`` and return them (see the module doc).

    ``classes`` selects the classes of both sets (``["all"]``: every class of a Stanford 40
    root, those without a phone mapping as none); ``test_classes``, when given, those of the
    test set (e.g. train on all 40 classes, test on the default 8: ``["default"]``).

    Training photos of classes that the test set does not hold train the classifier only
    (their joints from networks pre-trained without their keypoints,
    :func:`~pedphone_lib.realphoto.other_classes.held_out_joints`); ``max_others`` caps how
    many (a seeded choice spread over their classes; None = all).

    ``landmarks`` (beyond the paper): the landmark cue of MediaPipe's body and hand landmarks
    as more fusion columns (``RealPhotoPipeline(landmark_cues=True)``); None = on where the
    landmark models are installed.  With it the results hold ``multi_cue_fusion`` (the
    paper's cues and the landmark cue), ``paper_fusion`` (the paper's cues alone) and
    ``landmark_cue`` (the cue alone); for a Stanford 40 test set, ``phone_share_by_class``
    gives per method and source class the share of photos sent to a phone class."""
    t0 = time.perf_counter()
    if out is None:
        out = paths.reports_dir("full") / "evaluate"
    try:
        check_output_dir(out, "output folder (--out)")   # before the work, so a bad folder does not lose the results
    except OutputDirError as e:
        raise EvaluateError(str(e)) from None
    train = load_spec(train_spec, "train", classes, seed=seed)
    if test_classes is not None and list(test_classes) == [DEFAULT_CLASSES]:
        test_classes = []
    test = load_spec(test_spec, "test", (classes if test_classes is None else test_classes) or None, seed=seed)
    overlap = len(set(train.image_paths.tolist()) & set(test.image_paths.tolist()))
    if overlap:
        log(f"warning: {overlap} test photos are also training photos; their scores are not held-out")
    for name, ds in (("train", train), ("test", test)):
        log(f"{name}: {len(ds)} pedestrians; " + ", ".join(
            f"{ACTIVITIES[c]} {int((ds.activity == c).sum())}" for c in range(N_CLASSES)))
    if len(np.unique(train.activity)) < 2:
        raise EvaluateError(f"{train_spec}: the training set has a single activity "
                            f"({ACTIVITIES[int(train.activity[0])]}); choose --classes with at least two")
    have, why = landmark_models.available()   # looked up here: tests replace it
    if landmarks and not have:
        raise EvaluateError(f"--landmarks: {why}")
    use_landmarks = have if landmarks is None else bool(landmarks)
    if landmarks is None and not have:
        log(f"note: {why}; the landmark cue is left out")
    # read (and check against their records) every photo before the networks are loaded
    tr_img, te_img = read_set_images(train), read_set_images(test)
    pipe = RealPhotoPipeline(profile=profile or "full", seed=seed, log=log)
    pipe.load_upstream()
    if profile is None and pipe.upstream_["profile"] != "full":
        pipe = RealPhotoPipeline(profile=pipe.upstream_["profile"], seed=seed, log=log)
        pipe.load_upstream()
    if use_landmarks:
        pipe.landmark_cues = True
        pipe.landmark_cache = paths.work_dir(pipe.profile, seed, "10_real") / "landmarks"
    log(f"upstream networks: {pipe.upstream_['pose']}, {pipe.upstream_['gaze']}")
    work = paths.work_dir(pipe.profile, seed, "10_real")
    # Training photos of classes the test set does not hold (``--classes all``) train the
    # classifier only, as more variety of "none"; the pose network is fine-tuned on the rest.
    others = None
    if hasattr(train, "class_names") and hasattr(test, "class_names"):
        is_other = ~np.isin(train.class_names, np.unique(test.class_names))
        if is_other.any() and not is_other.all():
            rows = np.flatnonzero(is_other)
            rows = rows[choose_others(train.subset(rows), max_others, seed)]   # all when max_others is None
            others = (train.subset(rows), [tr_img[i] for i in rows])
            keep = np.flatnonzero(~is_other)
            train, tr_img = train.subset(keep), [tr_img[i] for i in keep]
            log(f"training: {len(rows)} photos of {len(set(others[0].class_names.tolist()))} classes outside the "
                f"test set's train the classifier as more variety; pose fine-tuned on the other {len(train)}")
    pretrained = None
    if hasattr(train, "class_names") and pipe.finetune_pose:
        # real-people pose pre-training on the training root's other photos (never a test photo)
        from .realphoto.pretrain import PretrainError, pretrain_pipeline

        try:
            pre, photos = pretrain_pipeline(pipe, train.root, exclude_ids=np.concatenate([train.ids, test.ids]),
                                            cache=work / "cpm_real_pretrained.pt", log=log)
            pretrained = {"n_photos": int(pre.history["n_photos"]), "n_synthetic": int(pre.history["n_synthetic"]),
                          "classes": sorted(set(photos.class_names.tolist())), "key": pre.key}
            log(f"pose pre-trained on {pre.history['n_photos']} real people of {len(photos)} other photos")
        except PretrainError as e:
            log(f"no pose pre-training on real people: {e}")
    if others is not None:
        others = (*others, _other_joints(pipe, train, test, others, work, log))
    pipe.fit(train, tr_img, others=others)
    res = pipe.predict_set(test, te_img)
    n_others = 0 if others is None else len(others[0])
    if n_others:   # the baseline trains on the same photos as the method

        train, tr_img = concat_sets(train, others[0]), tr_img + others[1]
    base = HogSvmBaseline.for_profile(pipe.profile, seed=seed).fit(tr_img, train.boxes, train.activity)
    pred_base = base.predict(te_img, test.boxes)
    # What the hand and gaze cues add: the same fusion SVMs on the pose columns alone (refit
    # on the same cross-validated training score vectors, applied to the same test terms).
    pose_only = classifier_variant(pipe.classifier_, "pose_only", "fusion", pipe.balance)
    pred_pose = pose_only.decide(res["terms"])
    preds = {"multi_cue_fusion": res["pred"]}
    if use_landmarks:
        preds.update(paper_fusion=res["pred_paper"], landmark_cue=np.asarray(res["landmark_proba"]).argmax(1))
    preds.update(pose_only_fusion=pred_pose, baseline_hog_svm=pred_base)
    methods = {m: accuracy_summary(test.activity, p) for m, p in preds.items()}
    result = {"train": train_spec, "test": test_spec, "n_train": len(train), "n_test": len(test),
              "n_other_class_photos": n_others,
              "classes": train.manifest.get("activity_map") if hasattr(train, "class_names") else None,
              "overlap": overlap, "seed": int(seed), "profile": pipe.profile, "upstream": pipe.upstream_,
              "pose_pretrained": pretrained, "methods": methods, "baseline_C": base.C_,
              "landmark_cues": use_landmarks,
              "seconds": round(time.perf_counter() - t0, 1),
              "timings": {k: round(v, 2) for k, v in pipe.timings.items()}}
    extra = {"class": list(test.class_names)} if hasattr(test, "class_names") else None
    if extra is not None:
        result["phone_share_by_class"] = {m: phone_shares(test.class_names, p) for m, p in preds.items()}
    files = write_results(Path(out), result, preds, test.ids, test.activity, extra)
    result["files"] = {k: str(v) for k, v in files.items()}
    log(format_results(result))
    log(f"\nwrote {Path(out) / 'evaluate.json'} and the CSV tables beside it")
    return result


def phone_shares(class_names, pred) -> dict[str, float]:
    """Per source class (sorted), the share of its photos predicted texting or phone call."""
    return {c: round(v, 4) for c, v in confuser_shares(class_names, pred).items()}


def _other_joints(pipe, train, test, others, work: Path, log) -> np.ndarray:
    """Held-out joints of the other-class training photos (see :func:`evaluate`)."""
    o_set, o_img = others
    if not pipe.finetune_pose:
        return pipe.pose_synthetic_.predict(o_img, o_set.boxes)["joints"]

    return held_out_joints(pipe, o_set.root, o_set, o_img, np.concatenate([train.ids, test.ids]), n_splits=2,
                           cache_dir=work, log=log)


def evaluate_cli(args) -> int:
    """Entry point of ``python -m pedphone_lib evaluate`` (exit status 0 ok, 2 bad input)."""
    try:
        evaluate(args.train, args.test, classes=args.classes, out=args.out, seed=args.seed,
                 test_classes=getattr(args, "test_classes", None), max_others=getattr(args, "max_others", None),
                 landmarks=getattr(args, "landmarks", None))
    except (DatasetError, EvaluateError, paths.MissingStageOutput, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0
