"""Where a person looks, read from BlazePose's face points (beyond the paper).

The paper's gaze pathway (section IV-C) sees a head crop and the head's place and returns a
13x13 map over the person's gaze frame; the workbook's network learnt it on synthetic people
only.  BlazePose, trained on real people, places the nose, eyes, ears and mouth; their
layout says where the head points in the image plane:

* **turn** :math:`u = (x_{nose} - \\bar x_{ears}) / s`: the nose left or right of the point
  between the ears;
* **tilt** :math:`v = (y_{nose} - \\bar y_{ears}) / s`: the nose below the ears' line when the
  head is bowed over a phone, level with it when the person looks ahead,

with :math:`s` the head's size, the larger of the ear-to-ear distance and twice the distance
from the eyes' midpoint to the mouth's (the first shrinks when the head turns side-on, the
second when it bows; their larger stays near the head's size).  :func:`face_gaze_maps` turns
(u, v) into a map of the gaze network's shape: a Gaussian blob of ``sigma`` cells around the
point ``reach`` box heights from the ears' midpoint along (u, v), clamped into the frame and
drawn by :func:`~pedphone_lib.gaze.heads.target_maps`, as the network's training targets
are.  It then replaces the network's features in eq. 7 (the cosine similarity of two people's
maps is that of their head directions), so the fusion reads the same kind of term, from the
face points instead of a network trained on synthetic heads.

No mediapipe is needed here: the module reads :class:`~.landmarks.Landmarks` arrays.
"""
from __future__ import annotations

import numpy as np

from ..gaze.heads import gaze_frames, target_maps, to_frame_uv
from ..gaze.network import N_CELLS
from .landmarks import N_POSE, P

# Box heights from the head to the blob's centre per unit of (u, v); with v about 0.3 to 0.5
# for a bowed head this puts the blob at the chest, where a texting person's hands are.
REACH = 1.0
# The blob's standard deviation in cells of the 13x13 grid.
SIGMA = 1.5


class FaceGazeError(ValueError):
    """Bad input to the face-point gaze cue; the message names what and where."""


def head_orientation(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Turn and tilt of the head from BlazePose's points.

    Args:
        pose: (N, 33, 2) px, NaN where no body was found.
    Returns:
        uv (N, 2) the turn u and tilt v in head sizes (NaN where no body); centre (N, 2) px,
        the ears' midpoint the direction starts from.
    """
    pose = np.asarray(pose, float)
    if pose.ndim != 3 or pose.shape[1:] != (N_POSE, 2):
        raise FaceGazeError(f"head_orientation: pose must be (N, {N_POSE}, 2), got {pose.shape}")
    ears = 0.5 * (pose[:, P["left_ear"]] + pose[:, P["right_ear"]])
    eyes = 0.5 * (pose[:, P["left_eye"]] + pose[:, P["right_eye"]])
    mouth = 0.5 * (pose[:, P["mouth_left"]] + pose[:, P["mouth_right"]])
    size = np.fmax(np.linalg.norm(pose[:, P["left_ear"]] - pose[:, P["right_ear"]], axis=1),
                   2.0 * np.linalg.norm(eyes - mouth, axis=1))
    size = np.where(size > 0, size, np.nan)
    uv = (pose[:, P["nose"]] - ears) / size[:, None]
    return uv, ears


def face_gaze_maps(pose: np.ndarray, boxes: np.ndarray, frame_scale: float = 1.0, reach: float = REACH,
                   sigma: float = SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """Gaze maps shaped as the gaze network's features, from the face points.

    Args:
        pose: (N, 33, 2) BlazePose points px (:attr:`~.landmarks.Landmarks.pose`), NaN where
            no body was found.
        boxes: (N, 4) person boxes ``[x, y, w, h]`` px; the gaze frame is the network's
            (:func:`~pedphone_lib.gaze.heads.gaze_frames` with ``frame_scale``).
        reach: box heights from the head to the blob per unit of (u, v).
        sigma: the blob's standard deviation in cells.
    Returns:
        maps (N, 169) float32, rows summing to one (row-major 13x13, as the network's), the
        uniform map where no body was found; valid (N,) bool.
    """
    boxes = np.asarray(boxes, float)
    pose = np.asarray(pose, float)
    if boxes.shape != (len(pose), 4):
        raise FaceGazeError(f"face_gaze_maps: boxes must be ({len(pose)}, 4) for {len(pose)} rows, "
                            f"got {boxes.shape}")
    if not (reach > 0 and sigma > 0):
        raise FaceGazeError(f"face_gaze_maps: reach and sigma must be positive, got {reach} and {sigma}")
    uv, centre = head_orientation(pose)
    target = centre + reach * boxes[:, 3:4] * uv
    valid = np.isfinite(target).all(1)
    maps = np.full((len(pose), N_CELLS), 1.0 / N_CELLS, np.float32)
    if valid.any():   # drawn as the gaze network's training targets are
        maps[valid] = target_maps(to_frame_uv(target[valid], gaze_frames(boxes[valid], frame_scale)), sigma)
    return maps, valid


__all__ = ["REACH", "SIGMA", "FaceGazeError", "head_orientation", "face_gaze_maps"]
