"""Stanford 40 Actions photos as pedestrians: the real-photo adapter.

The official Stanford 40 layout (and any root laid out the same way, such as the full
dataset a user downloads) is::

    <root>/JPEGImages/<class>_<nnn>.jpg        the photos
    <root>/XMLAnnotations/<class>_<nnn>.xml    VOC-style person box and action
    <root>/ImageSplits/<class>_train.txt       official train list of one class
    <root>/ImageSplits/<class>_test.txt        official test list of one class
    <root>/Pose_anno/<class>_<nnn>.pkl         optional: automatic COCO-17 keypoints,
                                               a pickled float32 (17, 2) array, image px

:func:`load_stanford40` reads one split of chosen classes into a :class:`Stanford40Set`
(a :class:`~pedphone_lib.data.schema.PedestrianSet` with three extra arrays), mapping the
action classes to the paper's activities (``texting_message`` -> 1 texting, ``phoning`` ->
2 phone call, every other class -> 0 none).

What the photos do not carry is filled as follows (every such field is a stand-in, never
ground truth):

- ``joints``: the automatic keypoints mapped from COCO-17 to the paper's 8 upper-body
  joints by :func:`coco_to_paper` (head = mean of nose, eyes and ears; neck = midpoint of
  the shoulders; shoulders, elbows, wrists taken as they are, COCO's left/right being the
  person's own like the paper's).  A keypoint clamped onto the person box edge (the
  detector ran on the box crop and pins joints it cannot see to the border) is treated
  as missing (NaN, visibility 0); the others get visibility 2.  They are noisy
  pseudo-labels: :func:`skeleton_plausibility` flags the implausible ones.
- ``hands``: unknown (NaN, visibility 0); the pipeline locates hands from estimated
  joints with eq. 1 as on any data.
- ``objects``: derived from the class and the pseudo-keypoints by :func:`derive_objects`
  (which hand holds the object is not annotated).
- ``gaze_target``: derived only where the class implies where the person looks (texting,
  reading: at the object hand); NaN otherwise.
- ``viewpoint``: unknown, NaN.  ``split``: the split list the photo came from.

Nothing here copies the photos: the set holds absolute paths into the given root.
"""
from __future__ import annotations

import pickle
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .constants import ACTIVITIES, ACTIVITY_ID, HAND_ARM, J, N_JOINTS, OBJECT_ID
from .data.schema import DatasetError, PedestrianSet, read_image

# The eight classes of the bundled 800-photo subset, in the order its README lists them.
DEFAULT_CLASSES = ("texting_message", "phoning", "walking_the_dog", "holding_an_umbrella",
                   "drinking", "smoking", "reading", "taking_photos")
# Action class -> activity index; any class not named here maps to 0 (none).
DEFAULT_ACTIVITY = {"texting_message": ACTIVITY_ID["texting"], "phoning": ACTIVITY_ID["phone_call"]}

# COCO-17 keypoint order of the automatic keypoints.
COCO17 = ("nose", "l_eye", "r_eye", "l_ear", "r_ear", "l_shoulder", "r_shoulder", "l_elbow",
          "r_elbow", "l_wrist", "r_wrist", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle",
          "r_ankle")
COCO_FACE = (0, 1, 2, 3, 4)
# Paper joint -> COCO index, for the joints taken over one to one (head and neck are derived).
COCO_DIRECT = {"r_shoulder": 6, "r_elbow": 8, "r_wrist": 10,
               "l_shoulder": 5, "l_elbow": 7, "l_wrist": 9}

# Object in the hand that the class implies, and the rule that says which hand holds it
# (see derive_objects).  Classes not listed: no object derived ("none" in both hands).
CLASS_OBJECT = {
    "texting_message": ("cellphone", "front"),
    "phoning": ("cellphone", "near_head"),
    "drinking": ("drink", "near_head"),
    "smoking": ("other", "near_head"),
    "taking_photos": ("other", "near_head_pair"),
    "reading": ("other", "front"),
    "holding_an_umbrella": ("other", "highest"),
    "walking_the_dog": ("other", "lowest"),
}
# Classes whose gaze goes to the object hand (texting at the phone, reading at the book).
GAZE_AT_OBJECT = ("texting_message", "reading")

# Plausibility thresholds (fractions of the skeleton's own scale, see skeleton_plausibility).
EDGE_TOL_PX = 1.0
MAX_MISSING = 2
# A limb segment is anatomically at most about one scale unit long (upper arm ~0.3 m against
# ~0.35 m shoulders); 1.6 leaves room for keypoint noise.  Face points of one head lie well
# within one scale unit of each other.
MAX_SEGMENT = 1.6
MAX_FACE_SPREAD = 1.0
MIN_SCALE = 0.03
MAX_ARM_RATIO = 4.0
MAX_HEAD_DROP = 0.25


class Stanford40Error(DatasetError):
    """A Stanford 40 root, list, annotation, keypoint file or image is missing or malformed."""


@dataclass
class Stanford40Set(PedestrianSet):
    """A :class:`PedestrianSet` of Stanford 40 photos, plus:

    class_names (N,) str, the Stanford 40 action class; coco_keypoints (N, 17, 2) float px,
    the automatic keypoints (NaN where the root has none); plausible (N,) bool, the
    skeleton passed :func:`skeleton_plausibility` (False where there are no keypoints).
    """

    class_names: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    coco_keypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 17, 2)))
    plausible: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    _EXTRA = ("class_names", "coco_keypoints", "plausible")

    def subset(self, index) -> "Stanford40Set":
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        kw = {k: getattr(self, k)[index] for k in self._ARRAYS + self._EXTRA}
        return Stanford40Set(root=self.root, kind=self.kind, manifest=self.manifest,
                             meta=[self.meta[i] for i in index], **kw)


def concat_sets(*sets: "Stanford40Set") -> "Stanford40Set":
    """One set holding the rows of ``sets`` in order (root and manifest of the first)."""
    if not sets:
        raise ValueError("concat_sets needs at least one set")
    kw = {k: np.concatenate([getattr(s, k) for s in sets]) for k in PedestrianSet._ARRAYS + Stanford40Set._EXTRA}
    return Stanford40Set(root=sets[0].root, kind=sets[0].kind, manifest=sets[0].manifest,
                         meta=[m for s in sets for m in s.meta], **kw)


# ------------------------------------------------------------------------------ reading
def check_root(root: str | Path) -> Path:
    """Return ``root`` as a Path if it has the official layout, else raise naming what lacks."""
    root = Path(root).expanduser()
    if not root.exists():
        raise Stanford40Error(f"Stanford 40 root {root} does not exist")
    if not root.is_dir():
        raise Stanford40Error(f"Stanford 40 root {root} is not a folder")
    missing = [d for d in ("JPEGImages", "XMLAnnotations", "ImageSplits") if not (root / d).is_dir()]
    if missing:
        raise Stanford40Error(
            f"{root} is not a Stanford 40 root: it lacks {', '.join(m + '/' for m in missing)} "
            "(expected JPEGImages/, XMLAnnotations/, ImageSplits/<class>_train.txt|_test.txt; "
            "see the README for where to download the dataset)")
    return root


def available_classes(root: str | Path, split: str = "train") -> list[str]:
    """Classes that have an ``ImageSplits/<class>_<split>.txt`` list, sorted."""
    root = check_root(root)
    suffix = f"_{split}.txt"
    return sorted(p.name[: -len(suffix)] for p in (root / "ImageSplits").glob(f"*{suffix}")
                  if len(p.name) > len(suffix))


# The class selection that stands for every class a root has lists for.
ALL_CLASSES = "all"


def parse_classes(classes: Sequence[str] | None) -> tuple[list[str] | None, dict[str, int]]:
    """Class selection and activity mapping from strings.

    Each entry is ``name`` (activity from :data:`DEFAULT_ACTIVITY`, else none) or
    ``name=activity`` with ``activity`` one of ``none``, ``texting``, ``phone_call`` or
    0/1/2; the entry ``all`` (:data:`ALL_CLASSES`) stands for every class of the root
    (:func:`load_stanford40` expands it; those without a mapping are none).  ``None`` keeps
    the root's default selection.  Returns (names or None, mapping).
    """
    mapping = dict(DEFAULT_ACTIVITY)
    if classes is None:
        return None, mapping
    names = []
    for c in classes:
        name, _, act = str(c).partition("=")
        name = name.strip()
        if not name:
            raise ValueError(f"empty class name in {list(classes)!r}")
        if act:
            act = act.strip()
            if act in ACTIVITY_ID:
                mapping[name] = ACTIVITY_ID[act]
            elif act.isdigit() and int(act) < len(ACTIVITIES):
                mapping[name] = int(act)
            else:
                raise ValueError(f"class {name!r}: activity {act!r} is not one of {ACTIVITIES} or 0-2")
        if name in names:
            raise ValueError(f"class {name!r} is selected twice")
        names.append(name)
    return names, mapping


def read_split_list(root: Path, cls: str, split: str) -> list[str]:
    """Image file names listed in ``ImageSplits/<cls>_<split>.txt``."""
    path = root / "ImageSplits" / f"{cls}_{split}.txt"
    if not path.is_file():
        have = available_classes(root, split)
        hint = f"; classes with a {split} list: {', '.join(have[:12])}{' ...' if len(have) > 12 else ''}" \
            if have else f"; this root has no *_{split}.txt lists"
        raise Stanford40Error(f"{path} is missing: no {split} list for class {cls!r}{hint}")
    names = [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]
    if not names:
        raise Stanford40Error(f"{path} lists no images")
    return names


def parse_annotation(path: Path) -> dict:
    """Read a VOC-style annotation: box ``[x, y, w, h]`` px, image size (w, h), action.

    When a file holds several persons the first is used and ``n_persons`` says how many.
    """
    if not path.is_file():
        raise Stanford40Error(f"annotation {path} is missing")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise Stanford40Error(f"annotation {path} is not valid XML ({e})") from None
    objs = root.findall("object")
    if not objs:
        raise Stanford40Error(f"annotation {path} has no <object> (person box)")
    obj = objs[0]

    def num(node, tag, where):
        el = node.find(tag) if node is not None else None
        if el is None or el.text is None:
            raise Stanford40Error(f"annotation {path}: <{where}> lacks <{tag}>")
        try:
            return float(el.text)
        except ValueError:
            raise Stanford40Error(f"annotation {path}: <{where}/{tag}> is {el.text!r}, not a number") from None

    bb = obj.find("bndbox")
    if bb is None:
        raise Stanford40Error(f"annotation {path}: <object> has no <bndbox>")
    x0, y0, x1, y1 = (num(bb, t, "bndbox") for t in ("xmin", "ymin", "xmax", "ymax"))
    if x1 <= x0 or y1 <= y0:
        raise Stanford40Error(f"annotation {path}: empty box xmin={x0} ymin={y0} xmax={x1} ymax={y1}")
    size = root.find("size")
    wh = (num(size, "width", "size"), num(size, "height", "size")) if size is not None else None
    action = obj.findtext("action")
    return {"box": (x0, y0, x1 - x0, y1 - y0), "size": wh,
            "action": action.strip() if action else None, "n_persons": len(objs)}


class _NumpyOnlyUnpickler(pickle.Unpickler):
    """Unpickles plain numpy arrays and nothing else (no arbitrary code)."""

    _ALLOWED = {("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
                ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "scalar"),
                ("numpy._core.multiarray", "scalar")}

    def find_class(self, module, name):
        if (module, name) not in self._ALLOWED:
            raise pickle.UnpicklingError(f"refusing to load {module}.{name}: only numpy arrays are allowed")
        if module.startswith("numpy.core"):
            module = "numpy._core" + module[len("numpy.core"):]
        return super().find_class(module, name)


def load_keypoints(path: Path) -> np.ndarray:
    """Load one automatic-keypoint pickle as a float64 (17, 2) array (image px); an empty
    (0, 2) array (no person detected) gives all-NaN keypoints."""
    try:
        with open(path, "rb") as f:
            arr = _NumpyOnlyUnpickler(f).load()
    except (pickle.UnpicklingError, EOFError, ValueError, AttributeError, ImportError) as e:
        raise Stanford40Error(f"keypoints {path} cannot be read as a numpy array ({e})") from None
    arr = np.asarray(arr, dtype=np.float64)
    if arr.shape == (0, 2):
        # the detector found nobody in the box: no keypoints, not a malformed file
        return np.full((17, 2), np.nan)
    if arr.shape != (17, 2):
        raise Stanford40Error(f"keypoints {path}: expected a (17, 2) COCO-17 array, got shape {arr.shape}")
    return arr


# ------------------------------------------------------------------ keypoints -> joints
def coco_to_paper(kp: np.ndarray, boxes: np.ndarray, edge_tol: float = EDGE_TOL_PX
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Map COCO-17 keypoints to the paper's 8 upper-body joints.

    Args:
        kp: (N, 17, 2) or (17, 2) image px (NaN = missing).
        boxes: (N, 4) or (4,) person boxes ``[x, y, w, h]`` px.
        edge_tol: a keypoint within this many px of the box border counts as clamped there
            by the detector and is dropped (NaN).
    Returns:
        joints (N, 8, 2) px, NaN where missing; vis (N, 8) int, 2 present / 0 missing.
        head = mean of the present nose/eye/ear points; neck = shoulder midpoint (needs both).
    """
    kp = np.asarray(kp, float)
    single = kp.ndim == 2
    kp = kp[None] if single else kp
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    if len(boxes) != len(kp):
        raise ValueError(f"{len(kp)} keypoint sets but {len(boxes)} boxes")
    x0, y0 = boxes[:, 0:1], boxes[:, 1:2]
    x1, y1 = x0 + boxes[:, 2:3], y0 + boxes[:, 3:4]
    on_edge = ((np.abs(kp[..., 0] - x0) <= edge_tol) | (np.abs(kp[..., 0] - x1) <= edge_tol)
               | (np.abs(kp[..., 1] - y0) <= edge_tol) | (np.abs(kp[..., 1] - y1) <= edge_tol))
    kp = np.where(on_edge[..., None], np.nan, kp)
    out = np.full((len(kp), N_JOINTS, 2), np.nan)
    face = kp[:, list(COCO_FACE)]
    have = np.isfinite(face).all(-1)
    cnt = have.sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[:, J["head"]] = np.where(cnt[:, None] > 0,
                                     np.nansum(np.where(have[..., None], face, 0.0), 1) / cnt[:, None],
                                     np.nan)
    out[:, J["neck"]] = 0.5 * (kp[:, 5] + kp[:, 6])
    for name, ci in COCO_DIRECT.items():
        out[:, J[name]] = kp[:, ci]
    vis = np.where(np.isfinite(out).all(-1), 2, 0)
    out[vis == 0] = np.nan
    return (out[0], vis[0]) if single else (out, vis)


def skeleton_plausibility(joints: np.ndarray, coco: np.ndarray | None = None,
                          max_missing: int = MAX_MISSING, max_segment: float = MAX_SEGMENT,
                          max_face_spread: float = MAX_FACE_SPREAD, min_scale: float = MIN_SCALE,
                          boxes: np.ndarray | None = None, max_arm_ratio: float = MAX_ARM_RATIO,
                          max_head_drop: float = MAX_HEAD_DROP) -> tuple[np.ndarray, list[list[str]]]:
    """Flag implausible upper-body skeletons (automatic keypoints gone wrong).

    The skeleton's own scale is ``s = max(shoulder width, 1.5 * |head - neck|)``, which
    stays sensible from frontal to side views.  A skeleton is implausible when
    (``missing``) more than ``max_missing`` of the 8 joints are missing, or the head, neck or
    a shoulder is; (``collapsed``) ``s`` is below ``min_scale`` times the box height (all
    points on one spot); (``long_limb``) an upper arm or forearm is longer than
    ``max_segment * s`` (a wrist or elbow on someone or something else); (``face_spread``)
    the present face points spread wider than ``max_face_spread * s`` (eyes and ears from
    different people); (``arm_ratio``) one upper arm is more than ``max_arm_ratio`` times the
    other (a shoulder or elbow jumped); (``upside_down``) the head lies more than
    ``max_head_drop * s`` below the neck.

    Args: joints (N, 8, 2) px; coco (N, 17, 2) px or None; boxes (N, 4) or None (needed for
    ``collapsed``).  Returns (ok (N,) bool, reasons: per skeleton a list of flag names).
    """
    joints = np.asarray(joints, float)
    n = len(joints)
    reasons: list[list[str]] = [[] for _ in range(n)]
    miss = ~np.isfinite(joints).all(-1)
    core = miss[:, [J["head"], J["neck"], J["r_shoulder"], J["l_shoulder"]]].any(1)
    bad_missing = (miss.sum(1) > max_missing) | core
    with np.errstate(invalid="ignore"):
        sw = np.linalg.norm(joints[:, J["r_shoulder"]] - joints[:, J["l_shoulder"]], axis=-1)
        hn = np.linalg.norm(joints[:, J["head"]] - joints[:, J["neck"]], axis=-1)
        s = np.fmax(sw, 1.5 * hn)
        seg = []
        for e, w in HAND_ARM:
            sh = J["r_shoulder"] if e == J["r_elbow"] else J["l_shoulder"]
            seg.append(np.linalg.norm(joints[:, e] - joints[:, sh], axis=-1))
            seg.append(np.linalg.norm(joints[:, w] - joints[:, e], axis=-1))
        seg = np.stack(seg, 1)  # r upper, r fore, l upper, l fore
        long_limb = np.nanmax(np.where(np.isfinite(seg), seg, -np.inf), axis=1) > max_segment * s
        up = seg[:, [0, 2]]
        arm_ratio = np.fmax(up[:, 0], up[:, 1]) > max_arm_ratio * np.fmin(up[:, 0], up[:, 1]) + 1e-9
        arm_ratio &= np.isfinite(up).all(1)
        upside = (joints[:, J["head"], 1] - joints[:, J["neck"], 1]) > max_head_drop * s
        collapsed = np.zeros(n, bool)
        if boxes is not None:
            collapsed = ~(s >= min_scale * np.asarray(boxes, float).reshape(-1, 4)[:, 3])
        face_spread = np.zeros(n, bool)
        if coco is not None:
            f = np.asarray(coco, float)[:, list(COCO_FACE)]
            d = np.linalg.norm(f[:, :, None] - f[:, None], axis=-1).reshape(n, len(COCO_FACE) ** 2)
            # -inf where no face point is known: the flag stays off, without nanmax's warning
            spread = np.max(np.where(np.isfinite(d), d, -np.inf), axis=1, initial=-np.inf)
            face_spread = spread > max_face_spread * s
    for flag, name in ((bad_missing, "missing"), (collapsed & ~bad_missing, "collapsed"),
                       (long_limb & ~bad_missing, "long_limb"), (face_spread & ~bad_missing, "face_spread"),
                       (arm_ratio & ~bad_missing, "arm_ratio"), (upside & ~bad_missing, "upside_down")):
        for i in np.flatnonzero(flag):
            reasons[i].append(name)
    ok = np.array([not r for r in reasons], bool)
    return ok, reasons


# ----------------------------------------------------------- labels the photos lack
def derive_objects(joints: np.ndarray, class_names: Sequence[str], pair_ratio: float = 0.6
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Which hand holds the class's object, from the (pseudo or estimated) joints.

    Rules by :data:`CLASS_OBJECT`: ``near_head`` the wrist nearest the head (a phone at the
    ear, a cup or cigarette at the mouth); ``near_head_pair`` the same, and both hands when the
    wrists are closer than ``pair_ratio`` shoulder widths (a camera held in two hands);
    ``front`` the wrist nearest the body's mid-line below the neck, and both hands when the
    wrists are close (a phone or book held in front); ``highest`` the higher wrist (an
    umbrella); ``lowest`` the lower wrist (a leash).  A missing wrist cannot hold it; with no
    wrist at all the right hand is chosen.

    Returns objects (N, 2) int indices into OBJECTS ([right, left]) and holder (N, 2) bool.
    """
    joints = np.asarray(joints, float)
    n = len(joints)
    objects = np.zeros((n, 2), np.int64)
    holder = np.zeros((n, 2), bool)
    for i in range(n):
        spec = CLASS_OBJECT.get(str(class_names[i]))
        if spec is None:
            continue
        obj, rule = spec
        wr = joints[i, [J["r_wrist"], J["l_wrist"]]]
        have = np.isfinite(wr).all(1)
        head, neck = joints[i, J["head"]], joints[i, J["neck"]]
        sw = np.linalg.norm(joints[i, J["r_shoulder"]] - joints[i, J["l_shoulder"]])
        if not np.isfinite(sw) or sw <= 0:
            sw = np.linalg.norm(head - neck) * 1.5 if np.isfinite(head).all() and np.isfinite(neck).all() else np.nan
        close = bool(have.all() and np.isfinite(sw) and np.linalg.norm(wr[0] - wr[1]) < pair_ratio * sw)
        if not have.any():
            pick = [0]
        elif rule in ("near_head", "near_head_pair"):
            ref = head if np.isfinite(head).all() else neck
            d = np.linalg.norm(wr - ref, axis=1) if np.isfinite(ref).all() else -wr[:, 1]
            d = np.where(have, d, np.inf)
            pick = [0, 1] if rule == "near_head_pair" and close else [int(np.argmin(d))]
        elif rule == "front":
            if close:
                pick = [0, 1]
            else:
                mid_x = neck[0] if np.isfinite(neck).all() else np.nanmean(wr[:, 0])
                top = neck[1] if np.isfinite(neck).all() else -np.inf
                cost = np.abs(wr[:, 0] - mid_x) + np.where(wr[:, 1] < top,
                                                           10.0 * max(sw, 1.0) if np.isfinite(sw) else 1e6, 0)
                pick = [int(np.argmin(np.where(have, cost, np.inf)))]
        elif rule == "highest":
            pick = [int(np.argmin(np.where(have, wr[:, 1], np.inf)))]
        elif rule == "lowest":
            pick = [int(np.argmax(np.where(have, wr[:, 1], -np.inf)))]
        else:
            raise ValueError(f"unknown hand rule {rule!r}")
        for h in pick:
            holder[i, h] = True
            objects[i, h] = OBJECT_ID[obj]
    return objects, holder


def derive_gaze_targets(joints: np.ndarray, class_names: Sequence[str], holder: np.ndarray) -> np.ndarray:
    """Gaze target (N, 2) px: the mean of the object-holding wrists for the classes of
    :data:`GAZE_AT_OBJECT` (the person looks at what they hold); NaN for every other class."""
    joints = np.asarray(joints, float)
    out = np.full((len(joints), 2), np.nan)
    wr = joints[:, [J["r_wrist"], J["l_wrist"]]]
    for i, c in enumerate(class_names):
        if str(c) in GAZE_AT_OBJECT and holder[i].any():
            pts = wr[i][holder[i]]
            pts = pts[np.isfinite(pts).all(1)]
            if len(pts):
                out[i] = pts.mean(0)
    return out


# --------------------------------------------------------------------------- the loader
def load_stanford40(root: str | Path, classes: Sequence[str] | None = None, split: str = "train",
                    fallback_split: str | None = None, activity_map: dict[str, int] | None = None,
                    check_images: bool = True, max_per_class: int | None = None, seed: int = 0,
                    require_keypoints: bool = False) -> Stanford40Set:
    """Load one split of a Stanford 40 root as a :class:`Stanford40Set`.

    Args:
        root: the dataset root (official layout, see the module docstring).
        classes: class names, or ``name=activity`` strings (:func:`parse_classes`), or
            ``"all"`` for every class the root has lists for; None =
            :data:`DEFAULT_CLASSES` that the root has lists for, else every class it has.
        split: ``"train"`` or ``"test"`` (which ``ImageSplits/<class>_<split>.txt`` to read).
        fallback_split: used for a class that has no list for ``split`` (e.g. a root holding
            only ``*_test.txt``); None = no fallback (a missing list is an error).
        activity_map: class -> activity index (default: :data:`DEFAULT_ACTIVITY`, rest none).
        check_images: decode every image once (a corrupt file is an error naming it) and check
            the box against its true size.
        max_per_class: keep at most this many photos per class (a seeded random choice).
        require_keypoints: a missing ``Pose_anno/<stem>.pkl`` is an error (else NaN joints).
    """
    root = check_root(root)
    names, mapping = parse_classes(classes)
    if activity_map:
        mapping.update(activity_map)
    if names is None or ALL_CLASSES in names:
        have = set(available_classes(root, split)) | (set(available_classes(root, fallback_split))
                                                       if fallback_split else set())
        if not have:
            raise Stanford40Error(f"{root}/ImageSplits has no *_{split}.txt lists")
        if names is None:
            names = [c for c in DEFAULT_CLASSES if c in have] or sorted(have)
        else:  # "all": every class of the root, the ones named beside it keep their mapping
            named = [c for c in names if c != ALL_CLASSES]
            names = named + sorted(have - set(named))
    rng = np.random.default_rng(seed)
    rows = []
    used_split = {}
    for cls in names:
        sp = split
        if fallback_split and not (root / "ImageSplits" / f"{cls}_{split}.txt").is_file():
            sp = fallback_split
        files = read_split_list(root, cls, sp)
        used_split[cls] = sp
        if max_per_class is not None and len(files) > max_per_class:
            keep = np.sort(rng.choice(len(files), size=max_per_class, replace=False))
            files = [files[k] for k in keep]
        for fname in files:
            rows.append((cls, fname, sp))
    kp_dir = root / "Pose_anno"
    ids, paths, sizes, boxes, coco, acts, splits, cls_arr, meta = [], [], [], [], [], [], [], [], []
    for cls, fname, sp in rows:
        stem = Path(fname).stem
        img = root / "JPEGImages" / fname
        ann = parse_annotation(root / "XMLAnnotations" / f"{stem}.xml")
        if not img.is_file():
            raise Stanford40Error(f"image {img} (listed in ImageSplits/{cls}_{sp}.txt) is missing")
        wh = ann["size"]
        if check_images:
            try:
                arr = read_image(img)
            except DatasetError as e:
                raise Stanford40Error(str(e)) from None
            wh = (arr.shape[1], arr.shape[0])
        if wh is None:
            raise Stanford40Error(f"annotation {root / 'XMLAnnotations' / (stem + '.xml')} has no <size> "
                                  "and images are not checked: image size unknown")
        x, y, w, h = ann["box"]
        # VOC boxes are inclusive pixel indices; clip a box that overhangs by a pixel or two.
        x0, y0 = max(0.0, x), max(0.0, y)
        x1, y1 = min(float(wh[0]), x + w), min(float(wh[1]), y + h)
        if x1 - x0 < 2 or y1 - y0 < 2 or x > wh[0] + 2 or y > wh[1] + 2:
            raise Stanford40Error(f"annotation {root / 'XMLAnnotations' / (stem + '.xml')}: box "
                                  f"{[x, y, w, h]} lies outside the {wh[0]}x{wh[1]} image {img}")
        kp_path = kp_dir / f"{stem}.pkl"
        if kp_path.is_file():
            kp = load_keypoints(kp_path)
        elif require_keypoints:
            raise Stanford40Error(f"keypoints {kp_path} are missing (needed for pose fine-tuning)")
        else:
            kp = np.full((17, 2), np.nan)
        ids.append(stem)
        paths.append(str(img.resolve()))
        sizes.append(wh)
        boxes.append((x0, y0, x1 - x0, y1 - y0))
        coco.append(kp)
        acts.append(int(mapping.get(cls, ACTIVITY_ID["none"])))
        splits.append(sp)
        cls_arr.append(cls)
        meta.append({"class": cls, "action": ann["action"], "n_persons": ann["n_persons"],
                     "keypoints": "automatic" if kp_path.is_file() else "none"})
    if not ids:
        raise Stanford40Error(f"{root}: the selected classes {names} list no images")
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})[:5]
        raise Stanford40Error(f"{root}: images listed twice across the selected classes: {dup}")
    boxes = np.asarray(boxes, float)
    coco = np.asarray(coco, float)
    joints, jvis = coco_to_paper(coco, boxes)
    ok, reasons = skeleton_plausibility(joints, coco, boxes=boxes)
    has_kp = np.isfinite(coco).all(-1).any(-1)
    ok &= has_kp
    objects, holder = derive_objects(joints, cls_arr)
    gaze = derive_gaze_targets(joints, cls_arr, holder)
    for i, m in enumerate(meta):
        m["plausible"] = bool(ok[i])
        m["implausible_reasons"] = reasons[i] if has_kp[i] else ["no_keypoints"]
        m["object_hands_derived"] = [bool(v) for v in holder[i]]
    n = len(ids)
    manifest = {"format": "stanford40", "kind": "singles", "root": str(root), "classes": list(names),
                "split": used_split, "activity_map": {c: int(mapping.get(c, 0)) for c in names},
                "derived": {"joints": "automatic COCO-17 keypoints mapped by coco_to_paper",
                            "hands": "unknown (NaN)", "objects": "derive_objects (class + keypoints)",
                            "gaze_target": "derive_gaze_targets (texting/reading only)",
                            "viewpoint": "unknown (NaN)"}}
    return Stanford40Set(
        root=root, kind="singles", manifest=manifest,
        ids=np.array(ids, dtype=str), image_paths=np.array(paths, dtype=str),
        image_size=np.asarray(sizes, np.int64).reshape(n, 2), boxes=boxes, joints=joints,
        joint_vis=jvis.astype(np.int64), hands=np.full((n, 2, 2), np.nan),
        hand_vis=np.zeros((n, 2), np.int64), objects=objects, activity=np.asarray(acts, np.int64),
        gaze_target=gaze, viewpoint=np.full(n, np.nan), split=np.array(splits, dtype=str),
        sequence=np.array([""] * n, dtype=str), frame=np.full(n, -1, np.int64), meta=meta,
        class_names=np.array(cls_arr, dtype=str), coco_keypoints=coco, plausible=ok)


def folds_by_label(y: np.ndarray, n_folds: int = 5, seed: int = 0) -> np.ndarray:
    """Fold index (N,) in 0..n_folds-1, stratified by label ``y`` (any hashable per row),
    seeded.  Raises when a label has fewer rows than folds (an empty class in a fold)."""
    y = np.asarray(y)
    rng = np.random.default_rng(seed)
    fold = np.full(len(y), -1, np.int64)
    for lab in sorted(set(y.tolist())):
        idx = np.flatnonzero(y == lab)
        if len(idx) < n_folds:
            raise ValueError(f"label {lab!r} has {len(idx)} rows, fewer than {n_folds} folds")
        idx = rng.permutation(idx)
        fold[idx] = np.arange(len(idx)) % n_folds
    return fold


def iter_images(ds: PedestrianSet, index: Iterable[int] | None = None):
    """Yield (row, RGB image) for the rows of ``ds`` (all by default)."""
    for i in (range(len(ds)) if index is None else index):
        yield i, ds.image(int(i))


# ------------------------------------------------------------------- a tiny test layout
def write_fake_stanford40(root: str | Path, classes: Sequence[str] = ("texting_message", "phoning", "drinking"),
                          n_train: int = 6, n_test: int = 0, seed: int = 0, size: tuple[int, int] = (160, 200)
                          ) -> Path:
    """Write a small drawn dataset in the official Stanford 40 layout (for tests and demos).

    Each photo is a stick figure on a noisy background whose pose follows the class
    (texting: both hands in front of the chest holding a dark phone; phoning: one hand at the
    head with a phone; any other class: one hand at the mouth holding a light cup), with its
    VOC XML box, ``ImageSplits`` lists and COCO-17 keypoint pickles (with a little noise).
    Returns ``root``.
    """
    import cv2

    root = Path(root)
    for d in ("JPEGImages", "XMLAnnotations", "ImageSplits", "Pose_anno"):
        (root / d).mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    W, H = size
    for cls in classes:
        names = {"train": [], "test": []}
        for k in range(n_train + n_test):
            split = "train" if k < n_train else "test"
            stem = f"{cls}_{k + 1:03d}"
            img = rng.integers(90, 170, (H, W, 3)).astype(np.uint8)
            img = cv2.GaussianBlur(img, (5, 5), 0)
            s = rng.uniform(0.8, 1.0)
            cx, top = W / 2 + rng.uniform(-10, 10), 20 + rng.uniform(-5, 5)
            head = np.array([cx, top + 18 * s])
            neck = head + [0, 22 * s]
            rs, ls = neck + [-24 * s, 4 * s], neck + [24 * s, 4 * s]   # person's right on image left
            hip_r, hip_l = rs + [6 * s, 70 * s], ls + [-6 * s, 70 * s]
            if cls == "texting_message":
                re, le = rs + [4 * s, 38 * s], ls + [-4 * s, 38 * s]
                rw, lw = neck + [-6 * s, 52 * s], neck + [6 * s, 52 * s]
                obj, col = (neck + [0, 52 * s]), (20, 20, 30)
            elif cls == "phoning":
                re, le = rs + [-6 * s, 30 * s], ls + [2 * s, 40 * s]
                rw, lw = head + [-14 * s, 2 * s], ls + [2 * s, 75 * s]
                obj, col = rw, (20, 20, 30)
            else:
                re, le = rs + [4 * s, 34 * s], ls + [2 * s, 40 * s]
                rw, lw = head + [-3 * s, 14 * s], ls + [2 * s, 75 * s]
                obj, col = rw, (235, 235, 220)
            body = (40, 60, 160) if k % 2 else (150, 50, 40)
            pt = lambda p: (int(round(p[0])), int(round(p[1])))
            cv2.line(img, pt(neck), pt((hip_r + hip_l) / 2), body, int(14 * s))
            for a, b in ((rs, ls), (rs, re), (re, rw), (ls, le), (le, lw)):
                cv2.line(img, pt(a), pt(b), body, int(6 * s))
            cv2.circle(img, pt(head), int(12 * s), (210, 170, 140), -1)
            ow, oh = (12 * s, 18 * s) if cls != "texting_message" else (16 * s, 10 * s)
            cv2.rectangle(img, pt(obj - [ow / 2, oh / 2]), pt(obj + [ow / 2, oh / 2]), col, -1)
            x0, y0 = int(max(0, cx - 45 * s)), int(max(0, top - 4))
            x1, y1 = int(min(W - 1, cx + 45 * s)), int(min(H - 1, hip_r[1] + 10))
            ok, enc = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            (root / "JPEGImages" / f"{stem}.jpg").write_bytes(enc.tobytes())
            (root / "XMLAnnotations" / f"{stem}.xml").write_text(
                f"<annotation><filename>{stem}.jpg</filename><folder>Stanford40</folder><object>"
                f"<name>person</name><action>{cls}</action><bndbox><xmax>{x1}</xmax><xmin>{x0}</xmin>"
                f"<ymax>{y1}</ymax><ymin>{y0}</ymin></bndbox></object><size><depth>3</depth>"
                f"<height>{H}</height><width>{W}</width></size></annotation>\n")
            face = [head + [0, 3 * s], head + [5 * s, -2 * s], head + [-5 * s, -2 * s],
                    head + [9 * s, 0], head + [-9 * s, 0]]
            kp = np.array(face + [ls, rs, le, re, lw, rw, hip_l, hip_r, hip_l + [0, 40], hip_r + [0, 40],
                                  hip_l + [0, 80], hip_r + [0, 80]], np.float32)
            kp += rng.normal(0, 1.0, kp.shape).astype(np.float32)
            kp[:, 0] = np.clip(kp[:, 0], x0, x1)
            kp[:, 1] = np.clip(kp[:, 1], y0, y1)
            with open(root / "Pose_anno" / f"{stem}.pkl", "wb") as f:
                pickle.dump(kp, f)
            names[split].append(f"{stem}.jpg")
        for split, lst in names.items():
            if lst:
                (root / "ImageSplits" / f"{cls}_{split}.txt").write_text("\n".join(lst) + "\n")
    return root
