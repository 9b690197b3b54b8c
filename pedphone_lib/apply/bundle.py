"""The model bundle's folder: what it holds, how it is checked before any file is read, and
how a new bundle takes an old one's place without losing anything that is not a bundle.

A bundle folder holds :data:`FILES` (and :data:`OPTIONAL_FILES`) beside ``manifest.json``,
which records the format, library version, settings and every file's sha256, and, in
``landmark_cue``, whether the landmark cue (beyond the paper) is in and the mediapipe version
its landmarks came from.  :func:`check_bundle` refuses a folder whose manifest is not what
``save`` writes; :func:`check_model_out` decides, before any work, whether a bundle may be
written somewhere.  :func:`save_landmark_cue` / :func:`load_landmark_cue` write and read
``landmark_cue.npz``: the cue's classifier and its fusion SVM as plain arrays (``io.save_state``).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .. import __version__, paths
from ..classify.fusion import CUE_SETS
from ..classify.late_fusion import LateFusionSVM
from ..constants import N_CLASSES
from ..io import check_owned_output_dir, load_state, save_state
from ..keys import file_digest
from ..realphoto.landmark_cues import LandmarkCueClassifier, feature_names
from ..realphoto.landmarks import LANDMARKS_VERSION, MEDIAPIPE_VERSION

BUNDLE_FORMAT = "pedphone-model/2"
FILES = ("pose.pt", "gaze.pt", "ensemble.npz", "classifier.npz")
LANDMARK_FILE = "landmark_cue.npz"
OPTIONAL_FILES = ("gpdm_bank.npz", LANDMARK_FILE)
LANDMARK_FORMAT = "pedphone-landmark-cue/1"
# The manifest's ``landmark_cue`` object: its fields and what each must be.
LANDMARK_FIELDS = ("in", "mediapipe", "landmarks_version", "sklearn")
MANIFEST = "manifest.json"
# What bundles of earlier formats held beside these: replaced (never read) by a new fit.
LEGACY_FILES = ("classifier.pkl",)


class ModelBundleError(ValueError):
    """A model bundle is missing, damaged or made by another library version."""


def sha256_file(path: Path | str) -> str:
    """sha256 of a file's bytes, hex (:func:`pedphone_lib.keys.file_digest`)."""
    return file_digest(path).hex()


def move_bundle_in(stage: Path, path: Path) -> None:
    """Put the staged bundle at ``path``: a rename when ``path`` is new; into an empty folder
    or over an earlier bundle file by file, its manifest removed first and written last,
    so that the folder is never taken for a bundle mixing two fits."""
    if not path.exists():
        os.replace(stage, path)
        return
    (path / MANIFEST).unlink(missing_ok=True)
    new = {f.name for f in stage.iterdir()}
    for name in sorted(new - {MANIFEST}):
        os.replace(stage / name, path / name)
    for name in set(FILES + OPTIONAL_FILES + LEGACY_FILES) - new:
        (path / name).unlink(missing_ok=True)
    os.replace(stage / MANIFEST, path / MANIFEST)
    stage.rmdir()


def is_bundle_file(name: str) -> bool:
    """Whether ``name`` is a file a bundle folder holds (what :meth:`save` writes, or wrote
    in an earlier format)."""
    return name in FILES + OPTIONAL_FILES + LEGACY_FILES + (MANIFEST,)


def check_model_out(out: Path | str, overwrite: bool = False, inputs=()) -> Path:
    """``out`` (resolved) if a bundle may be written there: a new or empty folder, or an
    earlier bundle (only with ``overwrite``), not an input, not inside one and not holding
    one; else :class:`~pedphone_lib.io.OutputDirError` naming it.  Creates nothing."""
    out = Path(os.path.abspath(out))
    return check_owned_output_dir(out, "--out", is_bundle_file, overwrite=overwrite, inputs=inputs,
                                  what_it_holds="a model bundle")


def setting_checks() -> dict:
    """Per stored setting: (test, what it must be)."""
    def opt_int(lo):
        return (lambda v: v is None or (isinstance(v, int) and not isinstance(v, bool) and v >= lo),
                f"None or a whole number >= {lo}")

    def opt_float(lo, hi=np.inf, open_lo=False):
        return (lambda v: v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                                        and (v > lo if open_lo else v >= lo) and v <= hi),
                f"None or a number in {'(' if open_lo else '['}{lo:g}, {hi:g}]")


    def is_bool(v):
        return isinstance(v, bool)

    return {"profile": (lambda v: v in paths.PROFILES, f"one of {list(paths.PROFILES)}"),
            "seed": (lambda v: isinstance(v, int) and not isinstance(v, bool), "a whole number"),
            "K": opt_int(1), "finetune_epochs": opt_int(0), "crossfit": opt_int(1), "max_finetune": opt_int(1),
            "lr": opt_float(0, open_lo=True), "trim": opt_float(0, 1), "pose_upper": opt_float(0, 1, open_lo=True),
            "fusion_kernel": (lambda v: v is None or v in ("rbf", "linear", "cv"), "None, 'rbf', 'linear' or 'cv'"),
            "finetune_pose": (is_bool, "true or false"), "balance": (is_bool, "true or false"),
            "landmark_cues": (is_bool, "true or false"),
            "cues": (lambda v: v in CUE_SETS, f"one of {list(CUE_SETS)}"),
            "method": (lambda v: v in ("fusion", "map"), "'fusion' or 'map'")}


def check_bundle(path: Path | str) -> dict:
    """The manifest of a bundle folder after checking it; raises :class:`ModelBundleError`
    saying what is wrong (missing, other format or version, settings or file list that
    :meth:`PedestrianActivityModel.save` does not write, missing, unknown or damaged file)."""
    path = Path(path)
    mpath = path / MANIFEST
    refit = "refit it with this version (`python -m pedphone_lib fit --train DATA --out MODEL`)"
    if not path.is_dir():
        raise ModelBundleError(f"model bundle {path} does not exist (make one with `python -m pedphone_lib fit`)")
    if not mpath.is_file():
        raise ModelBundleError(f"{path}: no manifest.json, not a pedphone model bundle")
    try:
        man = json.loads(mpath.read_bytes().decode("utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ModelBundleError(f"{mpath}: damaged, not valid JSON ({e})") from None
    if not isinstance(man, dict):
        raise ModelBundleError(f"{mpath}: expected a JSON object, got {type(man).__name__}")
    if man.get("format") == "pedphone-model/1":
        raise ModelBundleError(f"{path}: an older bundle (format pedphone-model/1, whose classifier is a pickle, "
                               f"which this version never reads); {refit}")
    if man.get("format") != BUNDLE_FORMAT:
        raise ModelBundleError(f"{mpath}: format {man.get('format')!r}, expected {BUNDLE_FORMAT!r}")
    if man.get("library_version") != __version__:
        raise ModelBundleError(f"{path}: made by pedphone_lib {man.get('library_version')!r}, this is {__version__!r}; "
                               f"{refit}")
    st = man.get("settings")
    if not isinstance(st, dict):
        raise ModelBundleError(f"{mpath}: field 'settings' must be an object of the training's settings")
    checks = setting_checks()
    unknown = sorted(set(st) - set(checks))
    if unknown:
        raise ModelBundleError(f"{mpath}: unknown setting(s) {unknown} in field 'settings'")
    for k in ("profile", "seed"):
        if k not in st:
            raise ModelBundleError(f"{mpath}: field 'settings' lacks {k!r}")
    for k, v in st.items():
        ok, must = checks[k]
        if not ok(v):
            raise ModelBundleError(f"{mpath}: setting {k!r} is {json.dumps(v)}, it must be {must}")
    up = man.get("upstream", {})
    if not isinstance(up, dict):
        raise ModelBundleError(f"{mpath}: field 'upstream' must be an object")
    files = man.get("files")
    if not isinstance(files, dict):
        raise ModelBundleError(f"{mpath}: field 'files' must map file names to sha256 digests, got "
                               f"{type(files).__name__}")
    for name, digest in files.items():
        if name not in FILES + OPTIONAL_FILES:
            raise ModelBundleError(f"{mpath}: field 'files' lists {name!r}, which is not a file of a bundle "
                                   f"(expected {list(FILES + OPTIONAL_FILES)})")
        if not (isinstance(digest, str) and len(digest) == 64 and all(c in "0123456789abcdef" for c in digest)):
            raise ModelBundleError(f"{mpath}: the sha256 of {name} is not 64 hex digits")
    for name in FILES:
        if name not in files:
            raise ModelBundleError(f"{mpath}: lists no checksum for {name}")
    check_landmark_fields(man, mpath, refit)
    extra = sorted(f.name for f in path.iterdir() if f.name != MANIFEST and f.name not in files)
    if extra:
        raise ModelBundleError(f"{path}: holds {extra}, which its manifest does not list; a bundle holds only "
                               "what `fit` wrote")
    for name, digest in files.items():
        f = path / name
        if not f.is_file():
            raise ModelBundleError(f"{path}: {name} is missing")
        if sha256_file(f) != digest:
            raise ModelBundleError(f"{path}: {name} is damaged (its sha256 differs from the manifest's)")
    return man


def check_landmark_fields(man: dict, mpath: Path, refit: str) -> None:
    """The manifest's landmark-cue record agrees with its settings and files: ``landmark_cue``
    (absent in a bundle without the cue) holds :data:`LANDMARK_FIELDS` only, ``in`` equals the
    setting ``landmark_cues``, :data:`LANDMARK_FILE` is listed exactly when the cue is in, and
    the cue's landmarks come from this library's mediapipe and landmark versions."""
    rec = man.get("landmark_cue", {"in": False})
    if not isinstance(rec, dict):
        raise ModelBundleError(f"{mpath}: field 'landmark_cue' must be an object")
    unknown = sorted(set(rec) - set(LANDMARK_FIELDS))
    if unknown:
        raise ModelBundleError(f"{mpath}: unknown field(s) {unknown} in 'landmark_cue' "
                               f"(expected {list(LANDMARK_FIELDS)})")
    cue_in = rec.get("in")
    if not isinstance(cue_in, bool):
        raise ModelBundleError(f"{mpath}: 'landmark_cue' field 'in' must be true or false")
    if cue_in != bool(man["settings"].get("landmark_cues", False)):
        raise ModelBundleError(f"{mpath}: 'landmark_cue' says in = {json.dumps(cue_in)} but the setting "
                               f"'landmark_cues' is {json.dumps(man['settings'].get('landmark_cues', False))}")
    if cue_in != (LANDMARK_FILE in man["files"]):
        raise ModelBundleError(f"{mpath}: the landmark cue is {'in' if cue_in else 'not in'} the bundle but "
                               f"{LANDMARK_FILE} is {'not ' if cue_in else ''}listed in field 'files'")
    if cue_in and (rec.get("mediapipe") != MEDIAPIPE_VERSION or rec.get("landmarks_version") != LANDMARKS_VERSION):
        raise ModelBundleError(f"{mpath}: the landmark cue was trained on landmarks of mediapipe "
                               f"{rec.get('mediapipe')!r} (landmark version {rec.get('landmarks_version')!r}); this "
                               f"version reads mediapipe {MEDIAPIPE_VERSION} (landmark version {LANDMARKS_VERSION}); "
                               f"{refit}")


def save_landmark_cue(path: Path | str, classifier, fusion) -> Path:
    """Write the landmark cue's classifier (``LandmarkCueClassifier``) and its fusion SVM
    (``LateFusionSVM`` with 3 extra columns) as one .npz of plain arrays (``io.save_state``)."""
    c_meta, c_arrays = classifier.state()
    f_meta, f_arrays = fusion.state()
    arrays = {**{f"classifier.{k}": v for k, v in c_arrays.items()}, **{f"fusion.{k}": v for k, v in f_arrays.items()}}
    return save_state(path, {"format": LANDMARK_FORMAT, "classifier": c_meta, "fusion": f_meta}, arrays)


def load_landmark_cue(path: Path | str) -> tuple:
    """(classifier, fusion) of :func:`save_landmark_cue`'s file, checked: its format, its
    members, the classifier's training rows (refitted here: see ``LandmarkCueClassifier.state``)
    and a fusion SVM over the paper's 9 columns and the cue's 3.  Raises ValueError naming
    what is wrong (``load`` turns it into :class:`ModelBundleError`)."""
    path = Path(path)
    meta, arrays = load_state(path, LANDMARK_FORMAT, "landmark cue")
    if set(meta) != {"format", "classifier", "fusion"}:
        raise ValueError(f"{path}: metadata fields {sorted(meta)}, expected ['classifier', 'format', 'fusion']")
    parts: dict[str, dict] = {"classifier": {}, "fusion": {}}
    for k, v in arrays.items():
        head, _, name = k.partition(".")
        if head not in parts or not name:
            raise ValueError(f"{path}: unknown member {k!r}")
        parts[head][name] = v
    clf = LandmarkCueClassifier.from_state(meta["classifier"], parts["classifier"], where=str(path))
    if clf.n_features_in_ != len(feature_names()):
        raise ValueError(f"{path}: the classifier reads {clf.n_features_in_} features, the landmark features are "
                         f"{len(feature_names())}")
    fusion = LateFusionSVM.from_state(meta["fusion"], parts["fusion"], where=str(path))
    if int(fusion.extra_columns) != N_CLASSES or not fusion.probability:
        raise ValueError(f"{path}: the fusion SVM reads {fusion.extra_columns} extra columns "
                         f"(probabilities {fusion.probability}), expected the cue's {N_CLASSES} with probabilities")
    return clf, fusion
