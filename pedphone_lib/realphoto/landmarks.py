"""Body and hand landmarks from networks pre-trained on real people (beyond the paper's CPM).

MediaPipe's legacy solutions (``mediapipe==0.10.14``, ``environment-landmarks.lock``) carry
their models inside the wheel: BlazePose (33 body points, nose, eyes, ears, mouth and three
points on each hand among them) and the palm detector + hand landmarker (21 points per
hand).  This module is the only one that imports ``mediapipe``, and only inside the functions
that run it, so the rest of the library works where it is not installed (Python 3.13 has no
wheel): :func:`available` says whether it can be used, and why not.

:func:`detect` runs both models on every person box (a margin around it, static-image mode,
BlazePose's full model) and returns a :class:`Landmarks` of plain arrays in image pixels,
NaN where nothing was found.  Results are cached in one ``.npz`` (no pickles, written
atomically) per call, one row per box, each row keyed by the photo's content, the box and
the settings: a re-run reuses every row whose key is unchanged and runs the models on the rest.
Nothing is downloaded: a setting that would need a model outside the wheel (BlazePose's lite
or heavy model) is refused.
"""
from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import keys
from ..constants import J, N_JOINTS
from ..data.schema import read_image
from ..io import read_npz_cache, save_npz

# Bump when what a cached row holds or how it is computed changes: old caches are then rebuilt.
LANDMARKS_VERSION = 1
MEDIAPIPE_VERSION = "0.10.14"

# margin: share of the box's width / height added on every side before cropping (the models
# want some context around the person); pose_model_complexity: 1 = BlazePose full, the only
# body model inside the wheel (0 and 2 would be downloaded at run time, so they are refused);
# hand_model_complexity: 0 lite / 1 full (both in the wheel); max_hands: hands per box.
SETTINGS = {"margin": 0.15, "pose_model_complexity": 1, "hand_model_complexity": 1,
            "min_detection_confidence": 0.5, "max_hands": 2}

# BlazePose's 33 points, in its order; "left" / "right" are the person's own sides.
POSE_POINTS = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
    "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
    "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
    "right_ankle", "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)
P = {name: i for i, name in enumerate(POSE_POINTS)}
N_POSE = len(POSE_POINTS)
# The hand landmarker's 21 points: wrist, then four per finger from the palm outwards
# (thumb 1-4, index 5-8, middle 9-12, ring 13-16, pinky 17-20).
N_HAND = 21
HAND_WRIST = 0
FINGER_TIPS = (4, 8, 12, 16, 20)
FINGER_BASES = (1, 5, 9, 13, 17)
# The palm: the wrist point and the four finger bases; their mean is the hand's centre.
PALM_POINTS = (0, 5, 9, 13, 17)
# The face points averaged into the workbook's head joint: COCO's five (nose, eyes, ears),
# the same ones :func:`~pedphone_lib.data.stanford40.coco_to_paper` averages for the keypoints.
HEAD_POINTS = ("nose", "left_eye", "right_eye", "left_ear", "right_ear")
# The workbook's joints taken directly from one BlazePose point.
DIRECT_POINTS = {"r_shoulder": "right_shoulder", "r_elbow": "right_elbow", "r_wrist": "right_wrist",
                 "l_shoulder": "left_shoulder", "l_elbow": "left_elbow", "l_wrist": "left_wrist"}
# The visibility below which a point is not made into a joint.  0: every point of a found
# body is kept, since BlazePose places each one, an occluded or low-visibility one too, mostly
# where the keypoints put it (docs/landmarks.md); its visibility is returned beside it.
JOINT_MIN_VISIBILITY = 0.0
# Where a hand's slot came from: none found, nearest pose wrist, the model's handedness label.
HAND_FROM_NONE, HAND_FROM_WRIST, HAND_FROM_LABEL = 0, 1, 2


class LandmarkError(ValueError):
    """Bad input to the landmark step; the message names what and where."""


class LandmarksUnavailable(RuntimeError):
    """mediapipe (``environment-landmarks.lock``) cannot be imported here; the message says why."""


def available() -> tuple[bool, str]:
    """(True, "") when mediapipe's pose and hand solutions import and their models are in the
    wheel, else (False, the reason: not installed, a Python without wheels, a wrong version)."""
    try:  # mediapipe is optional (no wheel for every Python): imported only where it is used
        import mediapipe as mp
        from mediapipe.python.solutions import hands as _hands  # noqa: F401
        from mediapipe.python.solutions import pose as _pose  # noqa: F401
    except Exception as err:  # noqa: BLE001 -- any import failure means "not here", with its reason
        return False, unavailable_reason(err, sys.version_info)
    version = getattr(mp, "__version__", "?")
    if version != MEDIAPIPE_VERSION:
        return False, f"mediapipe {version} is installed, the landmark step needs {MEDIAPIPE_VERSION} (its models)"
    missing = [p for p in _model_files(Path(mp.__file__).parent) if not p.is_file()]
    if missing:
        return False, f"mediapipe's wheel lacks {missing[0]} (nothing is downloaded at run time)"
    return True, ""


def unavailable_reason(err: BaseException, version: Sequence[int]) -> str:
    """Why mediapipe cannot be used, from its import error and the Python ``version``."""
    if tuple(version[:2]) not in ((3, 11), (3, 12)):
        return (f"mediapipe {MEDIAPIPE_VERSION} has no wheel for Python {version[0]}.{version[1]} (3.11 and 3.12 "
                f"only): the landmark models are not available here, the real-photo pipeline keeps its CPM path")
    return (f"mediapipe does not import ({type(err).__name__}: {err}); `python -m pedphone_lib setup` "
            f"installs it from environment-landmarks.lock")


def require() -> None:
    """Raise :class:`LandmarksUnavailable` with :func:`available`'s reason when it is False."""
    ok, why = available()
    if not ok:
        raise LandmarksUnavailable(why)


def _model_files(root: Path, settings: dict | None = None) -> list[Path]:
    st = SETTINGS if settings is None else settings
    hand = "full" if int(st["hand_model_complexity"]) == 1 else "lite"
    return [root / "modules/pose_detection/pose_detection.tflite",
            root / "modules/pose_landmark/pose_landmark_full.tflite",
            root / f"modules/palm_detection/palm_detection_{hand}.tflite",
            root / f"modules/hand_landmark/hand_landmark_{hand}.tflite"]


def check_settings(settings: dict | None) -> dict:
    """The full settings (``SETTINGS`` updated by ``settings``), checked; LandmarkError names a
    bad or unknown field."""
    st = dict(SETTINGS)
    unknown = sorted(set(settings or {}) - set(SETTINGS))
    if unknown:
        raise LandmarkError(f"landmark settings: unknown fields {unknown}, expected some of {sorted(SETTINGS)}")
    st.update(settings or {})
    if not (isinstance(st["margin"], (int, float)) and 0.0 <= float(st["margin"]) <= 1.0):
        raise LandmarkError(f"landmark settings: margin must be a share of the box in [0, 1], got {st['margin']!r}")
    if st["pose_model_complexity"] != 1:
        raise LandmarkError("landmark settings: pose_model_complexity must be 1 (BlazePose full, inside the "
                            f"wheel); {st['pose_model_complexity']!r} would download a model at run time")
    if st["hand_model_complexity"] not in (0, 1):
        raise LandmarkError(f"landmark settings: hand_model_complexity must be 0 or 1, got "
                            f"{st['hand_model_complexity']!r}")
    if not 0.0 < float(st["min_detection_confidence"]) < 1.0:
        raise LandmarkError(f"landmark settings: min_detection_confidence must be in (0, 1), got "
                            f"{st['min_detection_confidence']!r}")
    if st["max_hands"] not in (1, 2):
        raise LandmarkError(f"landmark settings: max_hands must be 1 or 2, got {st['max_hands']!r}")
    st["margin"] = float(st["margin"])
    st["min_detection_confidence"] = float(st["min_detection_confidence"])
    return st


@dataclass
class Landmarks:
    """Landmarks of N person boxes, image pixels (x right, y down), NaN where not found.

    Attributes:
        pose: (N, 33, 2) BlazePose points (:data:`POSE_POINTS`) px.
        pose_vis: (N, 33) their visibilities in [0, 1] (NaN where no pose).
        pose_found: (N,) bool, a body was found in the box.
        hands: (N, 2, 21, 2) hand points px, slot 0 = the person's right hand, 1 = left.
        hand_score: (N, 2) the hand detector's confidence (NaN where no hand in the slot).
        hand_found: (N, 2) bool.
        hand_from: (N, 2) int, how the slot was chosen: :data:`HAND_FROM_WRIST` (the pose wrist
            nearer the hand's wrist point), :data:`HAND_FROM_LABEL` (no pose: the model's
            handedness), :data:`HAND_FROM_NONE`.
        crop: (N, 4) the region the models saw ``[x, y, w, h]`` px (the box with its margin,
            clipped to the image).
        keys: (N,) the rows' cache keys (photo content, box, settings).
        seconds: (N,) model time per row (0 for a row read from the cache).
    """

    pose: np.ndarray
    pose_vis: np.ndarray
    pose_found: np.ndarray
    hands: np.ndarray
    hand_score: np.ndarray
    hand_found: np.ndarray
    hand_from: np.ndarray
    crop: np.ndarray
    keys: np.ndarray
    seconds: np.ndarray

    def __len__(self) -> int:
        return len(self.pose_found)

    def subset(self, index) -> "Landmarks":
        return Landmarks(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def joints(self, min_visibility: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The workbook's 8 joints (:func:`to_paper_joints`) of every row."""
        return to_paper_joints(self.pose, self.pose_vis, JOINT_MIN_VISIBILITY if min_visibility is None
                               else min_visibility)

    def hand_centres(self) -> np.ndarray:
        """(N, 2, 2) px the centre of each hand slot's palm (the mean of the wrist point and the
        four finger bases: where a hand-centred window goes), NaN where no hand was found."""
        return np.where(self.hand_found[..., None], self.hands[:, :, list(PALM_POINTS)].mean(2), np.nan)

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def concat(parts: Sequence[Landmarks]) -> Landmarks:
    """One :class:`Landmarks` of the rows of ``parts``, in order."""
    if not parts:
        raise LandmarkError("concat needs at least one Landmarks")
    return Landmarks(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Landmarks)})


def empty(n: int) -> Landmarks:
    """N rows of nothing found (NaN points, False flags)."""
    return Landmarks(pose=np.full((n, N_POSE, 2), np.nan), pose_vis=np.full((n, N_POSE), np.nan),
                     pose_found=np.zeros(n, bool), hands=np.full((n, 2, N_HAND, 2), np.nan),
                     hand_score=np.full((n, 2), np.nan), hand_found=np.zeros((n, 2), bool),
                     hand_from=np.zeros((n, 2), np.int64), crop=np.full((n, 4), np.nan),
                     keys=np.array([""] * n, dtype="<U64"), seconds=np.zeros(n))


def to_paper_joints(pose: np.ndarray, vis: np.ndarray, min_visibility: float | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Map BlazePose's 33 points onto the workbook's 8 upper-body joints (``constants.JOINTS``).

    Shoulders, elbows and wrists are BlazePose's own points (the person's sides, as the
    workbook's).  The head is the mean of the nose, eyes and ears whose visibility reaches
    ``min_visibility`` (COCO's five face points, as :func:`~pedphone_lib.data.stanford40.coco_to_paper`
    makes the keypoints' head); the neck is the midpoint of the two shoulders (both needed).

    Args:
        pose: (N, 33, 2) or (33, 2) px, NaN where no pose.
        vis: (N, 33) or (33,) visibilities in [0, 1].
        min_visibility: a point below this visibility counts as missing (None:
            :data:`JOINT_MIN_VISIBILITY`).
    Returns:
        joints (N, 8, 2) px, NaN where missing; joint_vis (N, 8) the visibility behind each
        joint (the point's own; the head's best face point; the neck's weaker shoulder), NaN
        where missing.
    """
    pose = np.asarray(pose, float)
    vis = np.asarray(vis, float)
    single = pose.ndim == 2
    pose, vis = (pose[None], vis[None]) if single else (pose, vis)
    if pose.shape[1:] != (N_POSE, 2) or vis.shape != pose.shape[:2]:
        raise LandmarkError(f"to_paper_joints: pose must be (N, {N_POSE}, 2) and vis (N, {N_POSE}), "
                            f"got {pose.shape} and {vis.shape}")
    floor = JOINT_MIN_VISIBILITY if min_visibility is None else float(min_visibility)
    seen = np.isfinite(pose).all(-1) & (np.nan_to_num(vis, nan=-1.0) >= floor)
    pts = np.where(seen[..., None], pose, np.nan)
    n = len(pose)
    joints = np.full((n, N_JOINTS, 2), np.nan)
    jvis = np.full((n, N_JOINTS), np.nan)
    face = [P[k] for k in HEAD_POINTS]
    cnt = seen[:, face].sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        joints[:, J["head"]] = np.nan_to_num(pts[:, face]).sum(1) / cnt[:, None]    # 0 / 0: NaN, no face point
    jvis[:, J["head"]] = np.where(cnt > 0, np.where(seen[:, face], vis[:, face], -1.0).max(1), np.nan)
    rs, ls = P["right_shoulder"], P["left_shoulder"]
    joints[:, J["neck"]] = 0.5 * (pts[:, rs] + pts[:, ls])
    jvis[:, J["neck"]] = np.where(seen[:, rs] & seen[:, ls], np.minimum(vis[:, rs], vis[:, ls]), np.nan)
    for name, point in DIRECT_POINTS.items():
        joints[:, J[name]] = pts[:, P[point]]
        jvis[:, J[name]] = np.where(seen[:, P[point]], vis[:, P[point]], np.nan)
    missing = ~np.isfinite(joints).all(-1)
    joints[missing] = np.nan
    jvis[missing] = np.nan
    return (joints[0], jvis[0]) if single else (joints, jvis)


def assign_hands(hand_wrists: np.ndarray, labels: Sequence[str], pose_wrists: np.ndarray | None) -> list[int]:
    """The slot (0 = the person's right hand, 1 = left) of each detected hand.

    Args:
        hand_wrists: (k, 2) px, the wrist point of each detected hand (k <= 2).
        labels: the hand model's handedness label of each ("Left" / "Right").
        pose_wrists: (2, 2) px, the pose's right and left wrist (NaN rows: not known), or None.
    Returns:
        k distinct slots.  With both pose wrists known, the assignment that puts the hands'
        wrist points nearest the pose wrists (the sum of distances, over both orders for two
        hands); else the labels, which the model gives as if the photo were mirrored (a selfie
        camera), so "Left" is the person's right hand; a clash goes to the free slot.
    """
    hw = np.asarray(hand_wrists, float).reshape(-1, 2)
    k = len(hw)
    if k == 0:
        return []
    if k > 2:
        raise LandmarkError(f"assign_hands: at most 2 hands, got {k}")
    if pose_wrists is not None and np.isfinite(np.asarray(pose_wrists, float)).all():
        d = np.linalg.norm(hw[:, None] - np.asarray(pose_wrists, float)[None], axis=-1)   # (k, 2)
        if k == 1:
            return [int(np.argmin(d[0]))]
        return [0, 1] if d[0, 0] + d[1, 1] <= d[0, 1] + d[1, 0] else [1, 0]
    slots = []
    for lab in labels:
        s = 0 if str(lab).lower() == "left" else 1
        slots.append(1 - s if s in slots else s)
    return slots


def photo_key(image: np.ndarray | str | Path) -> str:
    """Content key of a photo (16 hex, :func:`~pedphone_lib.keys.photo_key`): its file's bytes
    for a path, its shape, dtype and pixels for an array."""
    try:
        return keys.photo_key(image)
    except FileNotFoundError as e:
        raise LandmarkError(str(e)) from None


def row_key(photo: str, box: Sequence[float], settings: dict) -> str:
    """Cache key of one box's landmarks: the photo's content key, the box (to 0.01 px), the
    settings, mediapipe's version and this module's :data:`LANDMARKS_VERSION`."""
    return keys.json_key({"what": "mediapipe landmarks", "version": LANDMARKS_VERSION, "mediapipe": MEDIAPIPE_VERSION,
                  "photo": photo, "box": [round(float(v), 2) for v in box],
                  "settings": {k: settings[k] for k in sorted(settings)}})


def crop_region(box: Sequence[float], image_shape: Sequence[int], margin: float) -> tuple[int, int, int, int]:
    """The pixel region ``(x0, y0, x1, y1)`` the models see: ``box`` ``[x, y, w, h]`` grown by
    ``margin`` of its width / height on every side, clipped to the image (H, W, ...)."""
    x, y, w, h = (float(v) for v in box)
    H, W = int(image_shape[0]), int(image_shape[1])
    x0 = int(np.clip(np.floor(x - margin * w), 0, W - 1))
    y0 = int(np.clip(np.floor(y - margin * h), 0, H - 1))
    x1 = int(np.clip(np.ceil(x + w + margin * w), x0 + 1, W))
    y1 = int(np.clip(np.ceil(y + h + margin * h), y0 + 1, H))
    return x0, y0, x1, y1


class _Models:
    """The two mediapipe solutions, made once and run on many crops (static-image mode: each
    crop is detected afresh, no tracking between them)."""

    def __init__(self, st: dict):
        require()
        from mediapipe.python.solutions import hands, pose  # optional package, checked by require()

        self.pose = pose.Pose(static_image_mode=True, model_complexity=st["pose_model_complexity"],
                              enable_segmentation=False, min_detection_confidence=st["min_detection_confidence"])
        self.hands = hands.Hands(static_image_mode=True, max_num_hands=st["max_hands"],
                                 model_complexity=st["hand_model_complexity"],
                                 min_detection_confidence=st["min_detection_confidence"])

    def close(self):
        self.pose.close()
        self.hands.close()

    def run(self, crop: np.ndarray, offset: tuple[int, int]) -> dict:
        """Landmarks of one RGB crop, in the image's pixels (``offset`` = the crop's corner)."""
        ch, cw = crop.shape[:2]
        ox, oy = offset
        out = {"pose": np.full((N_POSE, 2), np.nan), "pose_vis": np.full(N_POSE, np.nan), "pose_found": False,
               "hands": np.full((2, N_HAND, 2), np.nan), "hand_score": np.full(2, np.nan),
               "hand_found": np.zeros(2, bool), "hand_from": np.zeros(2, np.int64)}
        with warnings.catch_warnings():
            # protobuf 4 warns on an API the legacy solutions call for every image
            warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype\(\) is deprecated",
                                    category=UserWarning)
            r = self.pose.process(crop)
            h = self.hands.process(crop)
        if r.pose_landmarks is not None:
            lm = r.pose_landmarks.landmark
            out["pose"] = np.array([[p.x * cw + ox, p.y * ch + oy] for p in lm], float)
            out["pose_vis"] = np.array([p.visibility for p in lm], float)
            out["pose_found"] = True
        if h.multi_hand_landmarks:
            pts = np.array([[[p.x * cw + ox, p.y * ch + oy] for p in hand.landmark] for hand in h.multi_hand_landmarks])
            labels = [c.classification[0].label for c in h.multi_handedness]
            scores = [c.classification[0].score for c in h.multi_handedness]
            wrists = None
            if out["pose_found"]:
                wrists = out["pose"][[P["right_wrist"], P["left_wrist"]]]
            for k, slot in enumerate(assign_hands(pts[:, HAND_WRIST], labels, wrists)):
                out["hands"][slot] = pts[k]
                out["hand_score"][slot] = scores[k]
                out["hand_found"][slot] = True
                out["hand_from"][slot] = HAND_FROM_WRIST if wrists is not None else HAND_FROM_LABEL
        return out


def _load_image(image) -> np.ndarray:
    if isinstance(image, (str, Path)):
        return read_image(image)
    return np.asarray(image)


def detect(images: Sequence[np.ndarray | str | Path], boxes: np.ndarray, settings: dict | None = None,
           cache: str | Path | None = None, log=print) -> Landmarks:
    """BlazePose and the hand landmarker on every person box.

    Args:
        images: N RGB uint8 photos (H, W, 3), or their file paths (rows may repeat a photo); a
            path is keyed by its file's bytes, an array by its pixels, so the two forms of one
            photo have separate cache rows.
        boxes: (N, 4) person boxes ``[x, y, w, h]`` px.
        settings: fields of :data:`SETTINGS` to change.
        cache: an ``.npz`` path: rows whose key (:func:`row_key`) it holds are read from it, the
            others computed; the file is then rewritten with these N rows.
    Returns:
        a :class:`Landmarks`.  Raises :class:`LandmarksUnavailable` when rows must be computed
        and mediapipe is not installed, LandmarkError on bad input.
    """
    st = check_settings(settings)
    boxes = np.asarray(boxes, float)
    n = len(images)
    if boxes.shape != (n, 4):
        raise LandmarkError(f"detect: boxes must be ({n}, 4) [x, y, w, h] for {n} images, got {boxes.shape}")
    bad = np.flatnonzero(~np.isfinite(boxes).all(1) | (boxes[:, 2] <= 0) | (boxes[:, 3] <= 0))
    if len(bad):
        raise LandmarkError(f"detect: box {int(bad[0])} {boxes[bad[0]].tolist()} is not a finite box with w, h > 0")
    photo_keys: dict[object, str] = {}
    keys = []
    for i, im in enumerate(images):
        ident = id(im) if not isinstance(im, (str, Path)) else str(im)
        if ident not in photo_keys:   # rows that share a photo hash it once
            photo_keys[ident] = photo_key(im)
        keys.append(row_key(photo_keys[ident], boxes[i], st))
    out = empty(n)
    out.keys = np.array(keys, dtype="<U64")
    todo = list(range(n))
    if cache is not None:
        z = read_npz_cache(cache)     # None when missing or damaged: rebuilt
        if z is not None and z.get("version") is not None and int(z["version"]) == LANDMARKS_VERSION:
            where = {str(k): r for r, k in enumerate(z["keys"])}
            hit = [i for i in range(n) if keys[i] in where]
            for i in hit:
                r = where[keys[i]]
                for f in fields(Landmarks):
                    if f.name not in ("keys", "seconds"):
                        getattr(out, f.name)[i] = z[f.name][r]
            todo = [i for i in range(n) if keys[i] not in where]
            if hit:
                log(f"landmarks: {len(hit)} of {n} boxes unchanged; reusing {Path(cache).name}")
    if todo:
        models = _Models(st)
        try:
            t_all = time.perf_counter()
            for i in todo:
                t0 = time.perf_counter()
                img = _load_image(images[i])
                if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                    raise LandmarkError(f"detect: image {i} must be RGB uint8 (H, W, 3), got {img.dtype} {img.shape}")
                x0, y0, x1, y1 = crop_region(boxes[i], img.shape, st["margin"])
                res = models.run(np.ascontiguousarray(img[y0:y1, x0:x1]), (x0, y0))
                for k, v in res.items():
                    getattr(out, k)[i] = v
                out.crop[i] = (x0, y0, x1 - x0, y1 - y0)
                out.seconds[i] = time.perf_counter() - t0
            log(f"landmarks: {len(todo)} boxes in {time.perf_counter() - t_all:.0f} s")
        finally:
            models.close()
    if cache is not None and (todo or n == 0):
        save_npz(cache, version=np.array(LANDMARKS_VERSION),
                 **{k: v for k, v in out.arrays().items() if k != "seconds"})
    return out
