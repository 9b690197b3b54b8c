"""What the photos lack, derived from the class and the keypoints: the object in the hand
and, where the class implies it, the gaze target (stand-ins, never ground truth)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ...constants import J, OBJECT_ID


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
