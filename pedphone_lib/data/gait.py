"""Procedural walking kinematics, and gait statistics to check them against real walks.

The gait is periodic in the stride phase ``phi`` (radians; 0 = right heel strike):

- hip flexion   ``h0 + A_h cos(phi)`` per leg (left leg half a stride later),
- knee flexion  a loading bump after heel strike and a large swing-phase bump,
- arm swing     shoulder flexion ``s0 - A_s cos(phi)`` for the right arm (opposite the
  right leg), with the elbow bending more on the forward swing,
- pelvis        vertical bob ``-a cos(2 phi)`` (lowest at double support), lateral sway
  ``b sin(phi)``, pelvis yaw and counter-rotating shoulders.

:func:`gait_statistics` measures cadence, arm-swing amplitude, elbow flexion and head bob
from any upper-body trajectory ``(T, 8, 3)`` (metres, y up) -- the synthetic walkers'
(:func:`walk_upper_body`) and the CMU motion-capture walks alike -- so notebook 00 can
show how close the two are.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import J
from .body import ArmFK, Body, PoseSpec, sample_body, skeleton


@dataclass
class GaitParams:
    """One walker's gait style."""

    stride_hz: float = 0.95       # full strides (two steps) per second
    hip_amp: float = 0.36         # rad
    hip_mean: float = 0.12
    knee_swing: float = 1.0       # peak swing knee flexion, rad
    arm_amp: float = 0.26         # shoulder flexion amplitude, rad
    arm_mean: float = 0.02
    elbow_mean: float = 0.30
    elbow_amp: float = 0.18
    bob: float = -0.004           # extra pelvis bob, m, on top of the legs' geometry (< 0 damps it)
    sway: float = 0.018
    pelvis_yaw: float = 0.07
    twist: float = 0.06
    lean: float = 0.05


def sample_gait(rng: np.random.Generator, speed_scale: float = 1.0) -> GaitParams:
    """A random walking style (calibrated against the CMU walks, see notebook 00)."""
    n = lambda m, s, lo, hi: float(np.clip(rng.normal(m, s), lo, hi))  # noqa: E731
    return GaitParams(
        stride_hz=n(0.89, 0.07, 0.72, 1.05) * speed_scale,
        hip_amp=n(0.36, 0.04, 0.25, 0.45), hip_mean=n(0.12, 0.03, 0.04, 0.2),
        knee_swing=n(1.0, 0.1, 0.75, 1.2),
        arm_amp=n(0.32, 0.12, 0.10, 0.62), arm_mean=n(0.03, 0.04, -0.06, 0.12),
        elbow_mean=n(0.45, 0.1, 0.25, 0.8), elbow_amp=n(0.16, 0.05, 0.05, 0.3),
        bob=n(-0.008, 0.003, -0.015, 0.0), sway=n(0.018, 0.005, 0.008, 0.03),
        pelvis_yaw=n(0.07, 0.02, 0.02, 0.12), twist=n(0.06, 0.02, 0.0, 0.1),
        lean=n(0.05, 0.03, -0.02, 0.12),
    )


def _bump(x: float, centre: float, width: float) -> float:
    d = (x - centre + 0.5) % 1.0 - 0.5
    return float(np.exp(-(d / width) ** 2))


def knee_flexion(phase_frac: float, g: GaitParams) -> float:
    return 0.08 + 0.28 * _bump(phase_frac, 0.13, 0.07) + g.knee_swing * _bump(phase_frac, 0.73, 0.11)


def arm_swing(phi: float, side: int, g: GaitParams, amount: float = 1.0) -> ArmFK:
    """Free arm of a walker at stride phase ``phi`` (side 0 right, 1 left)."""
    c = np.cos(phi + (np.pi if side else 0.0))
    flex = g.arm_mean - amount * g.arm_amp * c
    elbow = g.elbow_mean + amount * g.elbow_amp * max(0.0, -c)
    return ArmFK(flex=flex, abd=0.09, elbow=elbow, twist=0.1)


def gait_pose(phi: float, g: GaitParams, amount: float = 1.0) -> PoseSpec:
    """The walking pose at stride phase ``phi``; ``amount`` 0 gives standing still."""
    hips = []
    for side in (0, 1):
        ph = phi + (np.pi if side else 0.0)
        frac = (ph / (2 * np.pi)) % 1.0
        hips.append((amount * (g.hip_mean + g.hip_amp * np.cos(ph)),
                     amount * knee_flexion(frac, g) + (1 - amount) * 0.05))
    return PoseSpec(
        arms=(arm_swing(phi, 0, g, amount), arm_swing(phi, 1, g, amount)),
        lean=g.lean * (0.5 + 0.5 * amount), twist=-amount * g.twist * np.cos(phi),
        pelvis_yaw=amount * g.pelvis_yaw * np.cos(phi),
        bob=-amount * g.bob * np.cos(2 * phi), sway=amount * g.sway * np.sin(phi),
        hips=tuple(hips),
    )


UPPER_KEYS = ("head", "neck", "shoulder_r", "elbow_r", "wrist_r", "shoulder_l", "elbow_l", "wrist_l")


def upper_body(sk: dict) -> np.ndarray:
    """The paper's 8 upper-body joints (8, 3) from a :func:`skeleton` dict."""
    return np.stack([sk[k] for k in UPPER_KEYS])


def walk_upper_body(n_frames: int, fps: float, rng: np.random.Generator, speed: float | None = None,
                    body: Body | None = None, gait: GaitParams | None = None) -> np.ndarray:
    """Upper-body joints (T, 8, 3) in metres (y up) of a synthetic walker moving along +z."""
    body = body or sample_body(rng)
    gait = gait or sample_gait(rng)
    stride_len = (speed if speed is not None else 0.78 * body.height * gait.stride_hz * 0.85) / gait.stride_hz
    phi0 = rng.uniform(0, 2 * np.pi)
    out = np.zeros((n_frames, 8, 3))
    for t in range(n_frames):
        phi = phi0 + 2 * np.pi * gait.stride_hz * t / fps
        sk = skeleton(body, gait_pose(phi, gait))
        out[t] = upper_body(sk) + np.array([0, 0, stride_len * gait.stride_hz * t / fps])
    return out


# ---------------------------------------------------------------------------- statistics
def _body_frame(xyz: np.ndarray):
    """Up axis and horizontal walking direction of a (T, 8, 3) trajectory."""
    up_axis = int(np.argmax(np.abs((xyz[:, J["head"]] - xyz[:, J["neck"]]).mean(0))))
    up = np.zeros(3)
    up[up_axis] = np.sign((xyz[:, J["head"]] - xyz[:, J["neck"]]).mean(0)[up_axis])
    disp = xyz[-1, J["neck"]] - xyz[0, J["neck"]]
    disp = disp - np.dot(disp, up) * up
    fwd = disp / max(np.linalg.norm(disp), 1e-9)
    return up, fwd


def _dominant_hz(x: np.ndarray, fps: float, lo: float, hi: float) -> float:
    x = x - x.mean()
    n = max(len(x) * 8, 512)
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n))
    f = np.fft.rfftfreq(n, 1.0 / fps)
    band = (f >= lo) & (f <= hi)
    return float(f[band][np.argmax(spec[band])])


def gait_statistics(xyz: np.ndarray, fps: float) -> dict:
    """Gait measures of one walk (T, 8, 3), metres, any up axis:

    - ``stride_hz``: strides per second (dominant frequency of the wrists' fore-aft motion),
    - ``arm_swing_m``: peak-to-peak fore-aft wrist excursion relative to the neck (mean of
      both arms, 5-95 percentile range),
    - ``arm_swing_deg``: the same as an angle of the shoulder-wrist line,
    - ``elbow_deg``: mean elbow flexion (180 - shoulder-elbow-wrist angle),
    - ``head_bob_m``: peak-to-peak vertical head motion after removing slow drift,
    - ``bob_hz``: dominant frequency of the head's vertical motion (two per stride).
    """
    xyz = np.asarray(xyz, float)
    up, fwd = _body_frame(xyz)
    neck = xyz[:, J["neck"]]
    res = {"stride_hz": [], "arm_swing_m": [], "arm_swing_deg": [], "elbow_deg": []}
    for s, e, w in ((J["r_shoulder"], J["r_elbow"], J["r_wrist"]), (J["l_shoulder"], J["l_elbow"], J["l_wrist"])):
        ap = (xyz[:, w] - neck) @ fwd
        res["stride_hz"].append(_dominant_hz(ap, fps, 0.5, 1.6))
        lo, hi = np.percentile(ap, [5, 95])
        res["arm_swing_m"].append(hi - lo)
        sw = xyz[:, w] - xyz[:, s]
        ang = np.degrees(np.arctan2(sw @ fwd, -(sw @ up)))
        lo, hi = np.percentile(ang, [5, 95])
        res["arm_swing_deg"].append(hi - lo)
        u, f = xyz[:, s] - xyz[:, e], xyz[:, w] - xyz[:, e]
        cosang = np.sum(u * f, 1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(f, axis=1) + 1e-12)
        res["elbow_deg"].append(float(np.mean(180 - np.degrees(np.arccos(np.clip(cosang, -1, 1))))))
    out = {k: float(np.mean(v)) for k, v in res.items()}
    h = xyz[:, J["head"]] @ up
    k = max(3, int(round(fps / out["stride_hz"])) | 1)
    pad = np.pad(h, (k // 2, k // 2), mode="edge")
    slow = np.convolve(pad, np.ones(k) / k, mode="valid")
    hb = h - slow[: len(h)]
    lo, hi = np.percentile(hb, [5, 95])
    out["head_bob_m"] = float(hi - lo)
    out["bob_hz"] = _dominant_hz(hb, fps, 1.0, 3.2)
    return out
