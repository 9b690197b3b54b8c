"""The 23-d pose feature of section IV-D (eqs. 2 and 3).

A pose is 8 upper-body joints in image pixels (``constants.JOINTS`` order).  Its feature
is the concatenation of

* 16 box-normalised coordinates (eq. 2): ``((x_i - x) / w, (y_i - y) / h)`` for the
  8 joints, interleaved ``[x_0, y_0, x_1, y_1, ...]``, and
* 7 joint angles divided by pi (eq. 3), one for every triplet ``(i, j, k)`` of joints
  that are connected consecutively in the upper-body tree (``i - j`` and ``j - k`` are
  both edges of ``constants.SKELETON_EDGES``).  The angle is the unsigned angle at
  ``x_j`` between the rays to ``x_i`` and ``x_k``, in ``[0, pi]``, so the feature lies in
  ``[0, 1]`` (1 = a straight chain, 0 = folded back on itself).

The upper-body tree (head - neck - {right, left} shoulder - elbow - wrist) has exactly
7 such triplets, listed in :data:`ANGLE_TRIPLETS`: three at the neck, one at each
shoulder and one at each elbow.
"""
from __future__ import annotations

import numpy as np

from ..constants import JOINTS, N_JOINTS, SKELETON_EDGES

N_COORDS = 2 * N_JOINTS
N_ANGLES = 7
N_FEATURES = N_COORDS + N_ANGLES  # 23

# Angle at the middle joint j of each consecutive triplet (i, j, k), as joint indices.
ANGLE_TRIPLETS = (
    (0, 1, 2),  # head - neck - right shoulder
    (0, 1, 5),  # head - neck - left shoulder
    (2, 1, 5),  # right shoulder - neck - left shoulder
    (1, 2, 3),  # neck - right shoulder - right elbow
    (2, 3, 4),  # right shoulder - right elbow - right wrist
    (1, 5, 6),  # neck - left shoulder - left elbow
    (5, 6, 7),  # left shoulder - left elbow - left wrist
)
ANGLE_NAMES = tuple(f"angle_{JOINTS[i]}_{JOINTS[j]}_{JOINTS[k]}" for i, j, k in ANGLE_TRIPLETS)
FEATURE_NAMES = tuple(f"{a}_{JOINTS[i]}" for i in range(N_JOINTS) for a in ("x", "y")) + ANGLE_NAMES

# Value given to an angle whose rays are undefined (a joint coincides with the middle
# joint): pi/2 after normalisation, the middle of [0, 1], i.e. the value closest on
# average to whatever the true angle was.
UNDEFINED_ANGLE = 0.5
# Rays shorter than this fraction of the box diagonal count as coincident joints.
COINCIDENT_EPS = 1e-6


def _check_triplets() -> None:
    edges = {frozenset(e) for e in SKELETON_EDGES}
    for i, j, k in ANGLE_TRIPLETS:
        assert frozenset((i, j)) in edges and frozenset((j, k)) in edges, (i, j, k)


_check_triplets()


def joint_angles(joints: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """Normalised angles (eq. 3) of the 7 triplets, (N, 7) in [0, 1].

    ``joints`` (N, 8, 2) px.  ``scale`` (N,) px sets the coincidence tolerance (a ray
    shorter than ``COINCIDENT_EPS * scale`` is undefined, and that angle is
    :data:`UNDEFINED_ANGLE`); default 1 px.
    """
    joints = np.asarray(joints, dtype=np.float64)
    tri = np.asarray(ANGLE_TRIPLETS)
    a = joints[:, tri[:, 0]] - joints[:, tri[:, 1]]  # (N, 7, 2)
    b = joints[:, tri[:, 2]] - joints[:, tri[:, 1]]
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    ang = np.arctan2(np.abs(cross), dot) / np.pi
    tol = COINCIDENT_EPS * (np.ones(len(joints)) if scale is None else np.asarray(scale, float))
    short = (np.hypot(a[..., 0], a[..., 1]) <= tol[:, None]) | (np.hypot(b[..., 0], b[..., 1]) <= tol[:, None])
    return np.where(short, UNDEFINED_ANGLE, ang)


def pose_features(joints, boxes) -> np.ndarray:
    """The 23-d pose feature of every pedestrian, (N, 23) float64.

    Args:
        joints: (N, 8, 2) image px, ``constants.JOINTS`` order (estimated by the pose
            network at test time).  Must be finite: a NaN (missing) joint raises.
        boxes: (N, 4) ``[x, y, w, h]`` px with ``w, h > 0``.

    Returns columns :data:`FEATURE_NAMES`: 16 coordinates (eq. 2), then the 7 angles of
    :data:`ANGLE_TRIPLETS` divided by pi (eq. 3).  A coincident pair of joints leaves
    its angle undefined; it is set to :data:`UNDEFINED_ANGLE`.
    """
    joints = np.asarray(joints, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64)
    if joints.ndim == 2:
        joints = joints[None]
    if boxes.ndim == 1:
        boxes = boxes[None]
    if joints.ndim != 3 or joints.shape[1:] != (N_JOINTS, 2):
        raise ValueError(f"pose_features: joints must be (N, {N_JOINTS}, 2), got {joints.shape}")
    if boxes.shape != (len(joints), 4):
        raise ValueError(f"pose_features: boxes must be (N, 4) with N = {len(joints)}, got {boxes.shape}")
    if not np.isfinite(joints).all():  # (one cheap test first: this runs once per video frame)
        bad = np.flatnonzero(~np.isfinite(joints).all(axis=(1, 2)))
        j = np.flatnonzero(~np.isfinite(joints[bad[0]]).all(-1))
        raise ValueError(f"pose_features: {bad.size} pose(s) have missing (non-finite) joints, "
                         f"first row {bad[0]} joints {[JOINTS[i] for i in j]}; estimate every joint first")
    if not (np.isfinite(boxes).all() and (boxes[:, 2:] > 0).all()):
        badb = np.flatnonzero(~np.isfinite(boxes).all(1) | (boxes[:, 2] <= 0) | (boxes[:, 3] <= 0))
        raise ValueError(f"pose_features: box row {badb[0]} is {boxes[badb[0]].tolist()}: "
                         f"width and height must be positive and finite")
    xy = (joints - boxes[:, None, :2]) / boxes[:, None, 2:]
    ang = joint_angles(joints, scale=np.hypot(boxes[:, 2], boxes[:, 3]))
    return np.concatenate([xy.reshape(len(joints), N_COORDS), ang], axis=1)


def fill_missing_joints(joints, boxes, mean_rel) -> tuple[np.ndarray, np.ndarray]:
    """Replace missing (non-finite) joints by a typical position inside their box.

    ``mean_rel`` (8, 2) is a joint's mean box-normalised position (e.g. over the train
    split).  Returns the filled joints (N, 8, 2) px and the mask (N, 8) of filled ones.
    """
    joints = np.array(joints, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(len(joints), 4)
    miss = ~np.isfinite(joints).all(-1)
    if miss.any():
        fill = boxes[:, None, :2] + np.asarray(mean_rel, float)[None] * boxes[:, None, 2:]
        joints[miss] = fill[miss]
    return joints, miss


def mean_relative_joints(joints, boxes) -> np.ndarray:
    """Mean box-normalised position (8, 2) of each joint over the finite ones."""
    joints = np.asarray(joints, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(len(joints), 4)
    rel = (joints - boxes[:, None, :2]) / boxes[:, None, 2:]
    with np.errstate(invalid="ignore"):
        m = np.nanmean(rel, axis=0) if len(rel) else np.full((N_JOINTS, 2), np.nan)
    return np.where(np.isfinite(m), m, 0.5)
