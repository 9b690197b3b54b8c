"""Articulated 3-D human bodies for the synthetic pedestrians (paper section III).

A body lives in its own *person frame*, in metres: x to the person's right, y up, z the
direction the person faces, origin on the ground under the pelvis.  A :class:`Body`
holds one person's proportions (stature-scaled anthropometric ratios with per-person
variation); a :class:`Look` holds colours and styles; :func:`skeleton` turns a pose
specification into 3-D points of every joint the renderer needs.

Arms are posed either by forward kinematics (shoulder flexion / abduction, elbow
flexion, for free walking) or by two-bone inverse kinematics towards a palm target (a
phone in front of the chest, a phone at the ear, a cup at the mouth, ...).  The palm
centre (the true hand centre of the ground truth) lies beyond the wrist along the
forearm, at a per-person fraction of the forearm length, bent by a per-pose wrist
flexion: the paper's eq. 1 (``hand = elbow + (wrist - elbow) / r``, r = 5/6, i.e. 0.2
forearm lengths beyond the wrist) is then a good but not exact estimate.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

UP = np.array([0.0, 1.0, 0.0])
DOWN = -UP
FWD = np.array([0.0, 0.0, 1.0])
RIGHT = np.array([1.0, 0.0, 0.0])


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def head_rotation(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """Head orientation in the person frame (radians): yaw > 0 turns towards the person's
    right, pitch > 0 looks down, roll > 0 tilts the right ear down."""
    return rot_y(yaw) @ rot_x(pitch) @ rot_z(-roll)


def cross(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (faster than np.cross for single vectors)."""
    a1, a2, a3 = float(a[0]), float(a[1]), float(a[2])
    b1, b2, b3 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    n = float(np.sqrt(v @ v))
    return v / n if n > 1e-12 else v


def rodrigues(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotate vector ``v`` about unit ``axis`` by ``angle`` radians."""
    k = unit(axis)
    return v * np.cos(angle) + cross(k, v) * np.sin(angle) + k * np.dot(k, v) * (1 - np.cos(angle))


# ------------------------------------------------------------------------------ bodies
@dataclass
class Body:
    """One person's dimensions in metres (stature-scaled ratios with variation)."""

    height: float
    shoulder_half: float      # half the biacromial breadth
    hip_half: float           # half the distance between the hip joints
    upper_arm: float
    forearm: float
    palm_frac: float          # palm centre beyond the wrist, in forearm lengths
    thigh: float
    shin: float
    foot: float
    head_r: float             # head radius (sphere; drawn slightly taller)
    neck_len: float
    spine: float              # pelvis -> neck base
    chest_w: float            # torso half-widths and half-depths
    chest_d: float
    waist_w: float
    waist_d: float
    hip_w: float
    arm_r: float              # limb radii
    forearm_r: float
    thigh_r: float
    shin_r: float
    neck_r: float
    hand_r: float

    @property
    def hip_height(self) -> float:
        return self.thigh + self.shin + 0.04 * self.height


def sample_body(rng: np.random.Generator, height: float | None = None, child: bool = False) -> Body:
    """A random adult (or older child) body; ratios after standard anthropometric tables."""
    H = float(height if height is not None else np.clip(rng.normal(1.70, 0.09), 1.48, 1.98))
    if child:
        H = float(rng.uniform(1.15, 1.45))
    g = lambda m, s=0.04: m * float(np.clip(rng.normal(1.0, s), 1 - 2.5 * s, 1 + 2.5 * s))  # noqa: E731
    build = float(np.clip(rng.normal(1.0, 0.12), 0.78, 1.35))   # slim .. heavy
    return Body(
        height=H,
        shoulder_half=g(0.112 * H), hip_half=g(0.052 * H),
        upper_arm=g(0.174 * H, 0.03), forearm=g(0.150 * H, 0.03),
        palm_frac=float(np.clip(rng.normal(0.28, 0.05), 0.16, 0.42)),
        thigh=g(0.245 * H, 0.02), shin=g(0.246 * H, 0.02), foot=g(0.145 * H),
        head_r=g(0.058 * H, 0.05) * (1.12 if child else 1.0),
        neck_len=g(0.050 * H), spine=g(0.31 * H, 0.02),
        chest_w=g(0.105 * H) * build ** 0.5, chest_d=g(0.062 * H) * build,
        waist_w=g(0.085 * H) * build, waist_d=g(0.058 * H) * build ** 1.3,
        hip_w=g(0.100 * H) * build ** 0.7,
        arm_r=g(0.026 * H) * build ** 0.6, forearm_r=g(0.021 * H) * build ** 0.5,
        thigh_r=g(0.040 * H) * build ** 0.7, shin_r=g(0.028 * H) * build ** 0.5,
        neck_r=g(0.028 * H), hand_r=g(0.024 * H, 0.05),
    )


SKIN_TONES = np.array([  # RGB, light to dark
    (244, 214, 190), (236, 196, 164), (224, 180, 146), (203, 152, 116), (178, 126, 92),
    (150, 102, 72), (118, 78, 54), (92, 60, 42), (232, 190, 160), (196, 140, 100),
], float)
HAIR_COLOURS = np.array([
    (24, 20, 18), (40, 30, 22), (70, 48, 30), (110, 76, 44), (150, 110, 60), (200, 170, 110),
    (120, 120, 120), (190, 190, 185), (90, 30, 20), (30, 28, 40),
], float)
CLOTH_PALETTE = np.array([
    (30, 30, 34), (60, 60, 66), (120, 120, 125), (200, 200, 200), (240, 240, 236), (28, 40, 80),
    (50, 70, 120), (80, 110, 160), (120, 30, 30), (170, 40, 40), (200, 90, 40), (60, 100, 50),
    (40, 70, 40), (110, 90, 60), (160, 130, 90), (210, 190, 150), (90, 40, 90), (200, 120, 150),
    (230, 200, 60), (70, 140, 150), (140, 150, 160), (20, 20, 60), (100, 60, 40), (180, 180, 140),
], float)


@dataclass
class Look:
    """Colours (RGB 0..255) and clothing / hair styles of one person."""

    skin: np.ndarray
    hair: np.ndarray
    hair_style: str           # "short", "long", "bald", "bun"
    hat: np.ndarray | None    # cap colour or None
    top: np.ndarray           # shirt / jacket
    inner: np.ndarray | None  # shirt under an open jacket
    sleeves: str              # "long", "short"
    bottom: np.ndarray
    bottom_style: str         # "trousers", "shorts", "skirt"
    shoes: np.ndarray
    backpack: np.ndarray | None
    stripe: np.ndarray | None = None
    seed: int = 0


def _cloth(rng) -> np.ndarray:
    c = CLOTH_PALETTE[rng.integers(len(CLOTH_PALETTE))]
    return np.clip(c * rng.uniform(0.8, 1.15) + rng.normal(0, 10, 3), 0, 255)


def sample_look(rng: np.random.Generator, palette_shift: float = 0.0) -> Look:
    """Random clothing, skin and hair.  ``palette_shift`` > 0 pushes colours towards more
    saturated tones (used for the differently distributed pose pre-training corpus)."""
    skin = SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.92, 1.06)
    hair = HAIR_COLOURS[rng.integers(len(HAIR_COLOURS))] * rng.uniform(0.85, 1.2)
    style = str(rng.choice(["short", "long", "bald", "bun", "short"], p=[0.42, 0.3, 0.08, 0.1, 0.1]))
    top = _cloth(rng)
    bottom_style = str(rng.choice(["trousers", "shorts", "skirt"], p=[0.75, 0.13, 0.12]))
    bottom = _cloth(rng) * 0.85
    if bottom_style == "skirt" and rng.random() < 0.35:   # a dress
        bottom = top * 0.95
    if palette_shift:
        top = np.clip((top - top.mean()) * (1 + palette_shift) + top.mean() + rng.normal(0, 25, 3), 0, 255)
    return Look(
        skin=np.clip(skin, 0, 255), hair=np.clip(hair, 0, 255), hair_style=style,
        hat=_cloth(rng) if rng.random() < 0.12 else None,
        top=top, inner=_cloth(rng) if rng.random() < 0.3 else None,
        sleeves="short" if rng.random() < 0.35 else "long",
        bottom=bottom, bottom_style=bottom_style,
        shoes=np.clip(rng.choice([30, 60, 200, 120]) * np.ones(3) + rng.normal(0, 15, 3), 0, 255),
        backpack=_cloth(rng) if rng.random() < 0.18 else None,
        stripe=None,
        seed=int(rng.integers(1 << 30)),
    )


def neckline_depth(look: Look) -> float:
    """How far the front neckline of ``look``'s top dips below the neck, 0 (a high or
    round collar that shows no skin) to 1 (a deep V), drawn from the look's own seed so
    that adding it leaves every other random draw of a corpus as it was."""
    r = np.random.default_rng([look.seed, 7])
    return 0.0 if r.random() < 0.2 else float(r.uniform(0.25, 1.0))


# ------------------------------------------------------------------------------- posing
@dataclass
class ArmFK:
    """Arm posed by angles (radians): shoulder flexion (forward), abduction (outward),
    elbow flexion, humeral twist (inward)."""

    flex: float = 0.0
    abd: float = 0.08
    elbow: float = 0.15
    twist: float = 0.0


@dataclass
class ArmIK:
    """Arm posed by a palm-centre target (person frame, metres) and an elbow pole
    direction (where the elbow should point, person frame)."""

    target: np.ndarray
    pole: np.ndarray = field(default_factory=lambda: np.array([0.3, -1.0, -0.2]))


@dataclass
class PoseSpec:
    """Everything that poses one body (person frame)."""

    arms: tuple                       # (right, left): ArmFK or ArmIK
    head: tuple = (0.0, 0.0, 0.0)     # yaw, pitch, roll of the head relative to the torso
    lean: float = 0.03                # torso pitch forward
    twist: float = 0.0                # shoulder-girdle yaw relative to the pelvis
    pelvis_yaw: float = 0.0
    bob: float = 0.0                  # pelvis height offset
    sway: float = 0.0                 # pelvis lateral offset
    hips: tuple = ((0.0, 0.0), (0.0, 0.0))   # per leg (flexion, knee flexion)
    wrist_flex: tuple = ((0.0, 0.0), (0.0, 0.0))  # per hand: (angle, direction) radians
    sit: float = 0.0                  # 0 standing .. 1 sitting (pelvis lowered, hips flexed)


def _arm_fk(S, side, spec: ArmFK, b: Body, R_t):
    sgn = 1.0 if side == 0 else -1.0
    Ru = rot_z(sgn * spec.abd) @ rot_x(-spec.flex)
    du = R_t @ (Ru @ DOWN)
    df = R_t @ (rot_z(sgn * spec.abd) @ rot_x(-(spec.flex + spec.elbow)) @ DOWN)
    if spec.twist:
        df = rodrigues(df, du, -sgn * spec.twist)
    E = S + b.upper_arm * du
    W = E + b.forearm * df
    return E, W


def _arm_ik(S, side, spec: ArmIK, b: Body, R_t, wrist_bend):
    sgn = 1.0 if side == 0 else -1.0
    a = b.upper_arm
    c = b.forearm * (1.0 + b.palm_frac)    # shoulder->elbow, elbow->palm
    T = np.asarray(spec.target, float)
    d_vec = T - S
    d = float(np.linalg.norm(d_vec))
    d = min(max(d, abs(a - c) + 1e-3), a + c - 1e-3)
    n = unit(d_vec)
    x = (a * a - c * c + d * d) / (2 * d)
    rho = np.sqrt(max(a * a - x * x, 0.0))
    pole = np.asarray(spec.pole, float) * np.array([sgn, 1.0, 1.0])
    u = pole - np.dot(pole, n) * n
    if np.linalg.norm(u) < 1e-6:
        u = cross(n, RIGHT)
    u = unit(u)
    E = S + x * n + rho * u
    P = S + d * n
    W = E + (P - E) * (b.forearm / c)
    return E, W


def skeleton(b: Body, p: PoseSpec) -> dict:
    """3-D points (person frame, metres) of every joint and helper point.

    Keys: pelvis, hip_{r,l}, knee_{r,l}, ankle_{r,l}, toe_{r,l}, waist, chest, neck,
    head, head_top, shoulder_{r,l}, elbow_{r,l}, wrist_{r,l}, palm_{r,l}, finger_{r,l}
    (3,) each, and R_torso, R_pelvis, R_head (3, 3) rotation matrices.
    """
    out: dict = {}
    R_p = rot_y(p.pelvis_yaw)
    R_t = R_p @ rot_y(p.twist) @ rot_x(p.lean)
    hip_h = b.hip_height * (1 - 0.42 * p.sit)
    pelvis = np.array([p.sway, hip_h, 0.0])
    out["pelvis"] = pelvis
    out["R_pelvis"], out["R_torso"] = R_p, R_t
    # legs
    lowest = np.inf
    for side, (name, sgn) in enumerate((("r", 1.0), ("l", -1.0))):
        hip = pelvis + R_p @ np.array([sgn * b.hip_half, 0.0, 0.0])
        flex, knee = p.hips[side]
        flex = flex + 1.45 * p.sit
        knee = knee + 1.5 * p.sit
        dt = R_p @ (rot_x(-flex) @ DOWN)
        K = hip + b.thigh * dt
        ds = R_p @ (rot_x(-(flex - knee)) @ DOWN)
        A = K + b.shin * ds
        foot_dir = R_p @ unit(rot_x(-(flex - knee) * 0.4) @ FWD)
        toe = A + b.foot * 0.75 * foot_dir + np.array([0, -0.03 * b.height, 0])
        out[f"hip_{name}"], out[f"knee_{name}"], out[f"ankle_{name}"], out[f"toe_{name}"] = hip, K, A, toe
        lowest = min(lowest, A[1] - 0.04 * b.height)
    # keep the lower foot on the ground (when standing)
    # (then ``bob`` moves the whole body: the feet's soft contact with the ground)
    drop = (lowest if p.sit < 0.5 else 0.0) - p.bob
    for k in list(out):
        if not k.startswith("R_"):
            out[k] = out[k] - np.array([0, drop, 0])
    pelvis = out["pelvis"]
    neck = pelvis + R_t @ np.array([0.0, b.spine, 0.0])
    out["neck"] = neck
    out["waist"] = pelvis + R_t @ np.array([0.0, 0.38 * b.spine, 0.0])
    out["chest"] = pelvis + R_t @ np.array([0.0, 0.75 * b.spine, 0.0])
    R_h = R_t @ head_rotation(*p.head)
    out["R_head"] = R_h
    pivot = neck + R_t @ np.array([0.0, b.neck_len, -0.1 * b.head_r])
    out["head"] = pivot + R_h @ np.array([0.0, 0.85 * b.head_r, 0.12 * b.head_r])
    out["head_top"] = out["head"] + R_h @ np.array([0.0, 1.12 * b.head_r, 0.0])
    for side, (name, sgn) in enumerate((("r", 1.0), ("l", -1.0))):
        S = neck + R_t @ np.array([sgn * b.shoulder_half, -0.18 * b.neck_len, -0.1 * b.chest_d])
        spec = p.arms[side]
        if isinstance(spec, ArmIK):
            E, W = _arm_ik(S, side, spec, b, R_t, p.wrist_flex[side])
        else:
            E, W = _arm_fk(S, side, spec, b, R_t)
        fdir = unit(W - E)
        ang, phi = p.wrist_flex[side]
        perp = unit(cross(fdir, UP if abs(fdir[1]) < 0.9 else FWD))
        axis = rodrigues(perp, fdir, phi)
        hdir = rodrigues(fdir, axis, ang)
        palm = W + b.palm_frac * b.forearm * hdir
        out[f"shoulder_{name}"], out[f"elbow_{name}"], out[f"wrist_{name}"] = S, E, W
        out[f"palm_{name}"] = palm
        out[f"finger_{name}"] = W + 1.9 * b.palm_frac * b.forearm * hdir
    return out


def face_points(b: Body) -> dict:
    """Landmarks on the head, in the head frame (x right, y up, z the face direction)."""
    r = b.head_r
    return {
        "eye_r": np.array([0.36, 0.12, 0.92]) * r, "eye_l": np.array([-0.36, 0.12, 0.92]) * r,
        "nose": np.array([0.0, -0.12, 1.1]) * r, "mouth": np.array([0.0, -0.45, 0.9]) * r,
        "ear_r": np.array([1.0, 0.0, -0.05]) * r, "ear_l": np.array([-1.0, 0.0, -0.05]) * r,
        "brow_r": np.array([0.36, 0.3, 0.92]) * r, "brow_l": np.array([-0.36, 0.3, 0.92]) * r,
    }


def landmark(sk: dict, b: Body, name: str) -> np.ndarray:
    """A face landmark (see :func:`face_points`) in the person frame."""
    return sk["head"] + sk["R_head"] @ face_points(b)[name]
