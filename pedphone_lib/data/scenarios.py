"""What a synthetic person is doing: activity poses, confusers, held objects, gaze.

A :class:`Person` bundles a body, a look, a pose and the objects in each hand.
:func:`make_person` builds one for an activity (0 none, 1 texting, 2 phone call) and a
"none" variant (:data:`NONE_VARIANTS`), which includes the confusers the paper's street
data holds: a drink raised to the mouth, a hand at the hair or the face, a held object
looked at (like texting, without a phone), a phone held but not looked at.

Conventions (person frame, metres; see :mod:`pedphone_lib.data.body`): x right, y up,
z forward.  Hands are indexed 0 = right, 1 = left.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .body import (FWD, UP, ArmFK, ArmIK, Body, Look, PoseSpec, cross, landmark, sample_body,
                   sample_look, skeleton, unit)
from .gait import GaitParams, arm_swing, gait_pose, sample_gait

# "none" pedestrians: plain walking / standing (maybe carrying), and confusers.  The share
# of a confuser among them is how often pedestrians are seen doing it, where an
# observational study measured that (VARIANT_EVIDENCE, VARIANT_SOURCES); the others
# (look_object, arm_raised, hands_pocket, arms_crossed) have no such measurement and keep
# the generator's first guesses.  "plain" takes the rest.
NONE_VARIANTS = {
    "plain": 0.41, "phone_side": 0.16, "phone_front": 0.14, "look_object": 0.11, "arm_raised": 0.07,
    "hands_pocket": 0.04, "arms_crossed": 0.03, "drink_mouth": 0.02, "hand_hair": 0.01, "hand_face": 0.01,
}
# (variants, observed share of pedestrians, source keys) behind the weights of NONE_VARIANTS.
# phone held, not used: about a third of people walking alone (31 % of men, 38 % of women)
#   carry a phone in the hand without looking at it; the lower figure, split between the
#   side and the front as the generator split them before (8 : 7).
# drink_mouth: 2 % of pedestrians at two intersections were eating or drinking; all of
#   them are counted as having the drink or food at the mouth, an upper bound.
# hand_hair / hand_face: adults in public places touch the head about 14 times an hour
#   (6.2 cheek, hair, ears or neck; 7.8 mouth, eyes or nose), each touch lasting about
#   4.5 s: 6.2 * 4.5 / 3600 = 0.8 % and 7.8 * 4.5 / 3600 = 1.0 % of the time.
VARIANT_EVIDENCE = (
    (("phone_side", "phone_front"), 0.31, "schaposnik2018"),
    (("drink_mouth",), 0.02, "violano2015"),
    (("hand_hair",), 0.008, "wilson2021, oh2021"),
    (("hand_face",), 0.010, "wilson2021, oh2021"),
)
VARIANT_SOURCES = {
    "schaposnik2018": "L. P. Schaposnik and J. Unwin, The phone walkers: a study of human dependence on "
                      "inactive mobile devices, Behaviour 155(5):389-414, 2018 (3,038 people walking in central Paris)",
    "violano2015": "P. Violano, L. Roney and K. Bechtel, The incidence of pedestrian distraction at urban "
                   "intersections after implementation of a Streets Smarts campaign, Injury Epidemiology 2:18, 2015 "
                   "(1,362 pedestrians)",
    "wilson2021": "A. M. Wilson et al., Frequency of hand-to-head, -mouth, -eyes, and -nose contacts for adults "
                  "and children during eating and non-eating macro-activities, J. Expo. Sci. Environ. Epidemiol. "
                  "31:34-44, 2021 (180 adults, non-eating, public places)",
    "oh2021": "H. S. Oh, M. Ryu and Y. Yang, Hand-to-face contact behaviors during indoor activities in daily "
              "life among Korean adults, Epidemiology and Health 43:e2021030, 2021 (median 177 s for 39.5 "
              "contacts in 2 h)",
}
CARRY_P = {"none": 0.5, "bag": 0.22, "drink": 0.12, "food": 0.05, "other": 0.11}


@dataclass
class Person:
    body: Body
    look: Look
    pose: PoseSpec
    sk: dict
    objects: list                     # [right, left]: object dict or None
    activity: int
    variant: str
    gaze_point: np.ndarray | None     # person-frame point looked at, or None (look ahead)
    info: dict = field(default_factory=dict)


def _pick(rng, probs: dict) -> str:
    keys = list(probs)
    p = np.array([probs[k] for k in keys], float)
    return keys[int(rng.choice(len(keys), p=p / p.sum()))]


# --------------------------------------------------------------------------- objects
PHONE_CASES = np.array([(20, 20, 22), (35, 35, 40), (200, 200, 205), (60, 30, 30), (30, 50, 80), (180, 150, 160),
                        (15, 15, 15), (120, 120, 125)], float)
SCREENS = np.array([(200, 225, 255), (235, 240, 250), (150, 200, 250), (255, 250, 235), (120, 170, 230)], float)
BAG_COLS = np.array([(150, 110, 70), (40, 30, 25), (120, 20, 30), (230, 225, 210), (200, 180, 140), (30, 40, 70),
                     (90, 90, 90), (240, 240, 240), (170, 60, 30)], float)


def _frame_from(n, hint):
    """Unit axes (u, w, n): n given, u as close to ``hint`` as possible."""
    n = unit(n)
    u = hint - np.dot(hint, n) * n
    if np.linalg.norm(u) < 1e-6:
        u = cross(n, [1.0, 0, 0])
    u = unit(u)
    return u, cross(n, u), n


def phone_object(rng, c, u_hint, n, on=True) -> dict:
    L = rng.uniform(0.125, 0.165)
    u, w, n = _frame_from(n, u_hint)
    return {"kind": "cellphone", "c": c, "u": u, "w": w, "n": n,
            "size": (L, L * rng.uniform(0.46, 0.52), rng.uniform(0.007, 0.011)),
            "case": PHONE_CASES[rng.integers(len(PHONE_CASES))], "screen": SCREENS[rng.integers(len(SCREENS))],
            "on": on, "sub": "phone"}


def held_object(rng, kind: str, sk: dict, side: int, b: Body, mode: str = "carry") -> dict | None:
    """Geometry of an object held in hand ``side`` of skeleton ``sk`` (person frame)."""
    s = "rl"[side]
    palm, wr = sk[f"palm_{s}"], sk[f"wrist_{s}"]
    hdir = unit(palm - wr)
    out_dir = np.array([1.0 if side == 0 else -1.0, 0, 0])
    if kind == "none":
        return None
    if kind == "cellphone":
        if mode == "side":
            return phone_object(rng, palm + 0.02 * hdir, hdir, out_dir * 0.3 + FWD, on=rng.random() < 0.3)
        eye = 0.5 * (landmark(sk, b, "eye_r") + landmark(sk, b, "eye_l"))
        return phone_object(rng, palm + 0.015 * unit(eye - palm) + 0.025 * FWD, FWD + 0.6 * UP, eye - palm)
    if kind == "bag":
        sub = str(rng.choice(["shopping", "handbag", "plastic", "tote"]))
        size = {"shopping": (rng.uniform(0.3, 0.42), rng.uniform(0.26, 0.36), rng.uniform(0.1, 0.16)),
                "handbag": (rng.uniform(0.18, 0.26), rng.uniform(0.25, 0.34), rng.uniform(0.08, 0.12)),
                "plastic": (rng.uniform(0.28, 0.4), rng.uniform(0.24, 0.32), rng.uniform(0.1, 0.18)),
                "tote": (rng.uniform(0.3, 0.4), rng.uniform(0.3, 0.4), rng.uniform(0.04, 0.08))}[sub]
        drop = rng.uniform(0.06, 0.14)
        c = palm + np.array([0, -(drop + size[0] / 2), 0]) + out_dir * 0.04
        col = BAG_COLS[rng.integers(len(BAG_COLS))] * rng.uniform(0.85, 1.1)
        if sub == "plastic":
            col = np.array([235, 235, 228.0]) * rng.uniform(0.85, 1.0)
        logo = BAG_COLS[rng.integers(len(BAG_COLS))] if sub in ("shopping", "plastic") and rng.random() < 0.6 else None
        return {"kind": "bag", "hand": palm, "c": c, "u": UP.copy(), "w": FWD.copy(), "n": out_dir, "size": size,
                "col": col, "logo": logo, "sub": sub}
    if kind == "drink":
        sub = str(rng.choice(["coffee", "soda", "bottle"]))
        r, h = {"coffee": (rng.uniform(0.035, 0.045), rng.uniform(0.11, 0.16)), "soda": (0.033, 0.12),
                "bottle": (0.032, rng.uniform(0.18, 0.24))}[sub]
        col = {"coffee": np.array([240, 238, 230.0]), "soda": np.array([190, 30, 30.0]) * rng.uniform(0.6, 1.1),
               "bottle": np.array([150, 190, 220.0]) * rng.uniform(0.8, 1.1)}[sub]
        lid = {"coffee": np.array([60, 45, 35.0]), "soda": np.array([170, 170, 175.0]),
               "bottle": np.array([30, 80, 160.0])}[sub]
        axis = UP.copy()
        if mode == "mouth":
            mouth = landmark(sk, b, "mouth")
            axis = unit(UP + 1.2 * unit(mouth - palm))
        return {"kind": "drink", "c": palm + 0.5 * 0.04 * hdir + np.array([0, 0.01, 0]), "axis": axis, "r": r, "h": h,
                "col": col, "lid": lid,
                "sleeve": np.array([150, 110, 70.0]) if sub == "coffee" and rng.random() < 0.7 else None,
                "sub": sub}
    if kind == "food":
        sub = str(rng.choice(["sandwich", "burger", "fruit", "cone"]))
        u, w, n = _frame_from(UP + 0.3 * FWD, FWD)
        size = {"sandwich": (0.13, 0.09, 0.045), "burger": (0.11, 0.11, 0.07), "fruit": (0.08, 0.08, 0.08),
                "cone": (0.07, 0.07, 0.07)}[sub]
        col = {"sandwich": (215, 180, 120), "burger": (190, 130, 60),
               "fruit": [(200, 30, 30), (240, 200, 40), (120, 180, 50)][rng.integers(3)],
               "cone": [(250, 240, 230), (120, 70, 40), (240, 170, 190)][rng.integers(3)]}[sub]
        col2 = {"sandwich": (90, 150, 60), "burger": (100, 50, 30), "fruit": (90, 60, 30), "cone": (200, 150, 90)}[sub]
        return {"kind": "food", "c": palm + 0.03 * hdir + np.array([0, 0.02, 0]), "u": u if sub != "cone" else -UP,
                "w": w, "n": n, "size": size, "col": np.array(col, float), "col2": np.array(col2, float), "sub": sub}
    if kind == "other":
        sub = str(rng.choice(["book", "card", "wallet", "umbrella", "tablet", "box"],
                             p=[0.25, 0.2, 0.15, 0.15, 0.1, 0.15]))
        if sub == "umbrella" and mode == "carry":
            return {"kind": "other", "sub": "umbrella", "a": palm + np.array([0, 0.08, 0]),
                    "b": palm + np.array([0, -0.75, 0.1]),
                    "r": 0.028, "col": BAG_COLS[rng.integers(len(BAG_COLS))] * 0.6}
        if sub == "umbrella":
            sub = "book"
        eye = 0.5 * (landmark(sk, b, "eye_r") + landmark(sk, b, "eye_l"))
        nrm = unit(eye - palm) if mode == "look" else unit(out_dir + 0.5 * FWD)
        size = {"book": (0.23, 0.16, 0.025), "card": (0.15, 0.1, 0.003), "wallet": (0.11, 0.085, 0.02),
                "tablet": (0.24, 0.17, 0.008), "box": (0.25, 0.2, 0.15)}[sub]
        col = {"book": BAG_COLS[rng.integers(len(BAG_COLS))], "card": np.array([245, 245, 240.0]),
               "wallet": np.array([50, 35, 25.0]) * rng.uniform(0.7, 1.5), "tablet": np.array([40, 40, 45.0]),
               "box": np.array([190, 150, 100.0])}[sub]
        col2 = {"book": np.array([240, 240, 230.0]) if rng.random() < 0.5 else None, "card": np.array([90, 90, 110.0]),
                "wallet": None, "tablet": np.array([160, 190, 220.0]), "box": None}[sub]
        u, w, n = _frame_from(nrm, FWD + UP)
        return {"kind": "other", "sub": sub, "c": palm + 0.03 * hdir + 0.02 * n, "u": u, "w": w, "n": n, "size": size,
                "col": np.asarray(col, float), "col2": col2}
    raise ValueError(kind)


# ----------------------------------------------------------------------------- poses
def _free_arm(rng, phi, side, gait, walking, carrying_bag=False) -> ArmFK:
    if walking:
        a = arm_swing(phi, side, gait, 0.45 if carrying_bag else 1.0)
    else:
        a = ArmFK(flex=rng.normal(0.05, 0.08), abd=rng.uniform(0.04, 0.15), elbow=rng.uniform(0.1, 0.5), twist=0.1)
    if carrying_bag:
        a.elbow = min(a.elbow, 0.2)
        a.abd += 0.08
    return a


def head_ahead(rng, walking=True):
    return (rng.normal(0, 0.25), rng.normal(0.05, 0.1), rng.normal(0, 0.05))


def pose_for(rng, b: Body, activity: int, variant: str, side: int, gait: GaitParams, phi: float,
             walking: bool, carry: tuple, two_hand: bool = False):
    """Pose specification and the hands' object kinds/modes for one activity."""
    amount = (0.75 if activity == 1 else 1.0) if walking else 0.0
    base = gait_pose(phi, gait, amount)
    arms = [_free_arm(rng, phi, 0, gait, walking, carry[0] == "bag"),
            _free_arm(rng, phi, 1, gait, walking, carry[1] == "bag")]
    head = head_ahead(rng, walking)
    base.head = head
    base.arms = tuple(arms)
    base.wrist_flex = tuple((min(abs(rng.normal(0, 0.5)), 1.0), rng.uniform(0, 2 * np.pi)) for _ in range(2))
    sk0 = skeleton(b, base)
    objs = [(carry[0], "carry"), (carry[1], "carry")]
    gaze = None
    sgn = 1.0 if side == 0 else -1.0
    other = 1 - side
    if activity == 1 or variant in ("look_object", "phone_front"):
        pitch = rng.uniform(0.35, 0.8) if variant != "phone_front" else rng.normal(0.0, 0.12)
        base.head = (rng.normal(sgn * 0.1, 0.12), pitch, rng.normal(0, 0.05))
        sk0 = skeleton(b, base)
        chest = sk0["chest"]
        tgt = chest + np.array([sgn * rng.uniform(0.0, 0.08), rng.uniform(-0.1, 0.1), rng.uniform(0.22, 0.34)])
        if variant == "phone_front":
            tgt = sk0["waist"] + np.array([sgn * rng.uniform(0.02, 0.12), rng.uniform(0.0, 0.12),
                                           rng.uniform(0.18, 0.3)])
        if activity == 1 and two_hand:
            tgt[0] = rng.normal(0, 0.02)
            arms[side] = ArmIK(tgt + np.array([sgn * 0.035, -0.01, 0]), np.array([0.35, -1.0, -0.35]))
            arms[other] = ArmIK(tgt + np.array([-sgn * 0.035, -0.01, 0]), np.array([0.35, -1.0, -0.35]))
            objs[other] = ("cellphone", "twohand")
        else:
            arms[side] = ArmIK(tgt, np.array([0.35, -1.0, -0.3]))
        if activity == 1 or variant == "phone_front":
            objs[side] = ("cellphone", "text")
        else:
            objs[side] = (str(rng.choice(["other", "food", "other"])), "look")
        gaze = "object" if variant != "phone_front" else None
    elif activity == 2:
        base.head = (rng.normal(0, 0.3), rng.normal(0.05, 0.12), sgn * rng.uniform(0.0, 0.15))
        sk0 = skeleton(b, base)
        ear = landmark(sk0, b, "ear_r" if side == 0 else "ear_l")
        out = sk0["R_head"] @ np.array([sgn, 0, 0])
        tgt = ear + out * rng.uniform(0.035, 0.055) + sk0["R_head"] @ np.array([0, -0.02, rng.uniform(0.0, 0.04)])
        arms[side] = ArmIK(tgt, np.array([rng.uniform(0.3, 0.7), -1.0, rng.uniform(0.2, 0.7)]))
        objs[side] = ("cellphone", "call")
    elif variant == "drink_mouth":
        base.head = (rng.normal(0, 0.1), rng.uniform(-0.25, 0.0), 0.0)
        sk0 = skeleton(b, base)
        m = landmark(sk0, b, "mouth")
        tgt = m + sk0["R_head"] @ np.array([sgn * 0.01, -0.05, rng.uniform(0.05, 0.09)])
        arms[side] = ArmIK(tgt, np.array([0.6, -1.0, -0.1]))
        objs[side] = ("drink", "mouth")
    elif variant == "hand_hair":
        sk0 = skeleton(b, base)
        tgt = sk0["head"] + sk0["R_head"] @ (np.array([sgn * rng.uniform(0.6, 1.0), rng.uniform(0.4, 0.9),
                                                       rng.uniform(-0.5, 0.2)]) * b.head_r * 1.3)
        arms[side] = ArmIK(tgt, np.array([1.0, -0.4, 0.0]))
        objs[side] = ("none", "carry")
    elif variant == "hand_face":
        sk0 = skeleton(b, base)
        m = landmark(sk0, b, "mouth")
        tgt = m + sk0["R_head"] @ np.array([sgn * rng.uniform(0.0, 0.06), rng.uniform(-0.08, 0.0),
                                            rng.uniform(0.04, 0.08)])
        arms[side] = ArmIK(tgt, np.array([0.5, -1.0, 0.0]))
        objs[side] = (("food", "carry") if rng.random() < 0.4 else ("none", "carry"))
    elif variant == "arm_raised":
        sk0 = skeleton(b, base)
        tgt = sk0[f"shoulder_{'rl'[side]}"] + np.array([sgn * rng.uniform(0.1, 0.4), rng.uniform(0.15, 0.5),
                                                        rng.uniform(0.0, 0.4)])
        arms[side] = ArmIK(tgt, np.array([1.0, -0.5, -0.2]))
        objs[side] = ("none", "carry")
    elif variant == "phone_side":
        objs[side] = ("cellphone", "side")
    elif variant == "hands_pocket":
        sk0 = skeleton(b, base)
        for h in ((side,) if rng.random() < 0.5 else (0, 1)):
            sg = 1.0 if h == 0 else -1.0
            tgt = sk0[f"hip_{'rl'[h]}"] + np.array([sg * 0.06, rng.uniform(-0.02, 0.05), rng.uniform(0.04, 0.09)])
            arms[h] = ArmIK(tgt, np.array([0.6, -0.4, -1.0]))
            objs[h] = ("none", "carry")
    elif variant == "arms_crossed":
        sk0 = skeleton(b, base)
        for h in (0, 1):
            sg = 1.0 if h == 0 else -1.0
            tgt = sk0["chest"] + np.array([-sg * rng.uniform(0.1, 0.15), -0.06 + 0.03 * h, b.chest_d + 0.07])
            arms[h] = ArmIK(tgt, np.array([0.5, -1.0, 0.3]))
            objs[h] = ("none", "carry")
    base.arms = tuple(arms)
    return base, objs, gaze


def make_person(rng: np.random.Generator, activity: int, variant: str = "plain", walking: bool | None = None,
                phi: float | None = None, body: Body | None = None, look: Look | None = None,
                gait: GaitParams | None = None, side: int | None = None, palette_shift: float = 0.0,
                carry: tuple | None = None) -> Person:
    """A posed person doing ``activity`` (0 none, 1 texting, 2 phone call)."""
    b = body or sample_body(rng)
    L = look or sample_look(rng, palette_shift)
    g = gait or sample_gait(rng)
    walking = bool(rng.random() < 0.68) if walking is None else walking
    phi = rng.uniform(0, 2 * np.pi) if phi is None else phi
    side = (0 if rng.random() < 0.82 else 1) if side is None else side
    two_hand = activity == 1 and rng.random() < 0.3
    if carry is None:
        carry = [_pick(rng, CARRY_P), _pick(rng, CARRY_P)]
        if rng.random() < 0.55:
            carry[rng.integers(2)] = "none"
    carry = list(carry)
    if activity or variant not in ("plain",):
        carry[side] = "none"
    if two_hand:
        carry = ["none", "none"]
    spec, objs_spec, gaze = pose_for(rng, b, activity, variant, side, g, phi, walking, tuple(carry), two_hand)
    sk = skeleton(b, spec)
    objects = []
    phone = None
    for h, (kind, mode) in enumerate(objs_spec):
        if mode == "twohand":
            objects.append({"kind": "cellphone", "shared": True})
            continue
        o = held_object(rng, kind, sk, h, b, mode)
        if o is not None and o["kind"] == "cellphone" and mode == "text":
            phone = o
        objects.append(o)
    if two_hand and phone is not None:
        mid = 0.5 * (sk["palm_r"] + sk["palm_l"])
        eye = 0.5 * (landmark(sk, b, "eye_r") + landmark(sk, b, "eye_l"))
        phone.update(phone_object(rng, mid + 0.02 * unit(eye - mid) + np.array([0, 0.03, 0]), FWD + 0.6 * UP,
                                  eye - mid))
        objects = [phone if (o is not None and o.get("kind") == "cellphone") else o for o in objects]
        objects[1 - side] = {"kind": "cellphone", "shared": True}
    gaze_point = None
    if gaze == "object":
        o = objects[side]
        gaze_point = o["c"] if o is not None and "c" in o else sk[f"palm_{'rl'[side]}"]
    info = {"walking": walking, "two_hand": two_hand, "hand": "rl"[side],
            "head_yaw_deg": float(np.degrees(spec.head[0])),
            "head_pitch_deg": float(np.degrees(spec.head[1]))}
    return Person(b, L, spec, sk, objects, activity, variant, gaze_point, info)


def object_names(p: Person) -> list:
    """[right, left] object label names of a person."""
    return [o["kind"] if o is not None else "none" for o in p.objects]


def look_ahead_point(p: Person, rng: np.random.Generator, dist: float | None = None) -> np.ndarray:
    """A person-frame point along the head's forward direction (stopped by the ground)."""
    sk = p.sk
    eye = 0.5 * (landmark(sk, p.body, "eye_r") + landmark(sk, p.body, "eye_l"))
    d = sk["R_head"] @ FWD
    dist = rng.uniform(2.0, 8.0) if dist is None else dist
    if d[1] < -1e-3:
        dist = min(dist, eye[1] / -d[1])
    return eye + dist * d
