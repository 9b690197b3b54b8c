"""Structured stand-in cues with the shapes of the real stage artefacts.

For unit tests and benchmarks that must run without the upstream stages (no notebook
uses them): poses drawn around one template per activity, hand objects, exemplar scores
that are high when the query hand holds what the exemplar's hand held, and 13x13 gaze
maps that look down at the hands when texting.  Every number is drawn from ``seed``.
"""
from __future__ import annotations

import numpy as np

from ..constants import CELLPHONE, GAZE_GRID, OBJECT_ID

# Joint templates in box units (x right, y down), person facing the camera: the
# person's right side is on the image's left.
_BASE = np.array([[0.50, 0.08], [0.50, 0.18], [0.38, 0.21], [0.34, 0.36], [0.33, 0.50],
                  [0.62, 0.21], [0.66, 0.36], [0.67, 0.50]])
_TEXT = _BASE.copy()
_TEXT[[3, 4]] = [[0.36, 0.36], [0.46, 0.32]]
_TEXT[[6, 7]] = [[0.64, 0.36], [0.54, 0.32]]
_CALL = _BASE.copy()
_CALL[[3, 4]] = [[0.30, 0.30], [0.42, 0.12]]
TEMPLATES = (_BASE, _TEXT, _CALL)


def standin_cues(n: int = 400, n_test: int = 0, seed: int = 0, pose_noise: float = 0.04,
                 class_p=(0.6, 0.25, 0.15), score_noise: float = 1.0) -> dict:
    """Stand-in cues for ``n`` train and ``n_test`` test pedestrians.

    Returns ``joints`` (N, 8, 2) px, ``boxes`` (N, 4), ``y`` (N,), ``objects`` (N, 2),
    ``gaze`` (N, 169), ``split`` (N,) "train"/"test", the ensemble arrays
    ``exemplar_ped``, ``exemplar_hand``, ``exemplar_object``, ``muted`` (E = 2 n, one
    per train hand) and ``p`` (N, 2, E) calibrated-like scores in (0, 1).
    """
    rng = np.random.default_rng(seed)
    N = n + n_test
    y = rng.choice(3, size=N, p=np.asarray(class_p) / np.sum(class_p))
    h = rng.uniform(80, 500, N)
    w = h * rng.uniform(0.35, 0.5, N)
    boxes = np.stack([rng.uniform(0, 400, N), rng.uniform(0, 200, N), w, h], axis=1)
    rel = np.stack([TEMPLATES[c] for c in y]) + rng.normal(0, pose_noise, (N, 8, 2))
    flip = rng.random(N) < 0.5  # mirror the pose (left-handed use) half the time
    rel[flip, :, 0] = 1.0 - rel[flip, :, 0]
    rel[flip] = rel[flip][:, [0, 1, 5, 6, 7, 2, 3, 4]]
    joints = boxes[:, None, :2] + rel * boxes[:, None, 2:]
    objects = np.zeros((N, 2), dtype=np.int64)
    other = [OBJECT_ID[o] for o in ("none", "bag", "drink", "food", "other")]
    objects[:] = rng.choice(other, size=(N, 2), p=[0.6, 0.15, 0.1, 0.05, 0.1])
    user = y > 0
    hand = np.where(flip, 1, 0)  # the hand holding the phone
    objects[user, hand[user]] = CELLPHONE
    holder = (~user) & (rng.random(N) < 0.1)  # carrying a phone without using it
    objects[holder, 0] = CELLPHONE
    # gaze: texting looks down at the hands, the others ahead, with noise
    gy, gx = np.mgrid[:GAZE_GRID, :GAZE_GRID]
    cy = np.where(y == 1, 9.0, 5.0) + rng.normal(0, 1.2, N)
    cx = 6.0 + rng.normal(0, 1.5, N)
    g = np.exp(-((gy[None] - cy[:, None, None]) ** 2 + (gx[None] - cx[:, None, None]) ** 2) / 6.0)
    gaze = (g + 0.2 * rng.random(g.shape)).reshape(N, -1)
    split = np.array(["train"] * n + ["test"] * n_test)
    # one exemplar per train hand
    ex_ped = np.repeat(np.arange(n), 2)
    ex_hand = np.tile([0, 1], n)
    ex_obj = objects[ex_ped, ex_hand]
    same = objects[:, :, None] == ex_obj[None, None, :]  # (N, 2, E) query hand holds exemplar's object
    phone_pair = (objects[:, :, None] == CELLPHONE) & same
    logit = -2.0 + 1.5 * same + 2.0 * phone_pair + score_noise * rng.normal(size=same.shape)
    p = 1.0 / (1.0 + np.exp(-logit))
    # an exemplar scores its own pedestrian's windows highest
    p[ex_ped, ex_hand, np.arange(2 * n)] = 0.99
    return {"joints": joints, "boxes": boxes, "y": y, "objects": objects, "gaze": gaze, "split": split,
            "exemplar_ped": ex_ped, "exemplar_hand": ex_hand, "exemplar_object": ex_obj,
            "muted": np.zeros(2 * n, bool), "p": p}
