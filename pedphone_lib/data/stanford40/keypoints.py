"""The automatic COCO-17 keypoints of the photos: read without running code, mapped onto the
paper's eight joints, and judged for plausibility."""
from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from ...constants import HAND_ARM, J, N_JOINTS
from .layout import Stanford40Error


# COCO-17 keypoint order of the automatic keypoints.
COCO17 = ("nose", "l_eye", "r_eye", "l_ear", "r_ear", "l_shoulder", "r_shoulder", "l_elbow",
          "r_elbow", "l_wrist", "r_wrist", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle",
          "r_ankle")
COCO_FACE = (0, 1, 2, 3, 4)
# Paper joint -> COCO index, for the joints taken over one to one (head and neck are derived).
COCO_DIRECT = {"r_shoulder": 6, "r_elbow": 8, "r_wrist": 10,
               "l_shoulder": 5, "l_elbow": 7, "l_wrist": 9}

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
