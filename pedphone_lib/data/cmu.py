"""Reader for the CMU motion-capture walks (BVH files), real gait for the tracker (paper V).

A BVH file has two parts: a ``HIERARCHY`` (a tree of joints, each with an ``OFFSET``
from its parent in the rest pose and a list of ``CHANNELS``) and a ``MOTION`` block (one
line of channel values per frame).  A joint's world position follows from forward
kinematics down the tree::

    R_world[j] = R_world[parent] @ R_local[j]
    p_world[j] = p_world[parent] + R_world[parent] @ (offset[j] + translation[j])

where ``R_local`` is the product of the joint's rotation channels *in the order the file
lists them* (``Zrotation Yrotation Xrotation`` means ``Rz @ Ry @ Rx``; the CMU rig uses
that order for the trunk and ``Z X Y`` for the arms, so the order is read per joint).

The CMU conversion keeps the ASF length unit: 1 unit = 1/0.45 inch, so metres =
units * 0.0254 / 0.45 (:data:`CMU_UNIT_METRES`).  The world frame is y-up.

``upper_body_positions`` returns the paper's eight upper-body joints
(:data:`pedphone_lib.constants.JOINTS`) in metres, resampled from the file's 120 Hz to a
chosen rate; ``project`` views them from a camera at a chosen body yaw (the dataset's
``viewpoint`` convention: 0 = the walker faces the camera, 180 = walks away from it).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..constants import JOINTS
from ..paths import cmu_walks_dir

CMU_UNIT_METRES = 0.0254 / 0.45

# Paper joint -> BVH joint of this rig.  The head is the centre of the head: halfway
# between the Head joint (base of the skull) and its end site (top of the head).
UPPER_BODY_BVH = {
    "neck": "Neck",
    "r_shoulder": "RightShoulder",
    "r_elbow": "RightElbow",
    "r_wrist": "RightWrist",
    "l_shoulder": "LeftShoulder",
    "l_elbow": "LeftElbow",
    "l_wrist": "LeftWrist",
}
HEAD_BVH = "Head"
END_SUFFIX = "_End"

_AXES = {"X": 0, "Y": 1, "Z": 2}


class BVHError(ValueError):
    """A BVH file is malformed; the message names the file and the line."""


@dataclass
class BVH:
    """One BVH file: skeleton and motion as plain arrays.

    Attributes:
        path: the file read.
        names: (J,) joint names in file order (parents before children); an end site is
            named ``<parent name>_End``.
        parents: (J,) int index of each joint's parent, -1 for the root.
        offsets: (J, 3) rest-pose offsets from the parent, file units.
        channels: J tuples of channel names (empty for end sites).
        channel_start: (J,) int column of each joint's first channel in ``motion``.
        motion: (F, C) float64 channel values per frame (degrees for rotations, file
            units for positions).
        frame_time: seconds between frames as written in the file.
    """

    path: Path
    names: tuple
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple
    channel_start: np.ndarray
    motion: np.ndarray
    frame_time: float

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        """Frame rate; snapped to the nearest integer when the file rounds the frame time
        (CMU writes ``.0083333`` for 1/120 s)."""
        f = 1.0 / self.frame_time
        return float(round(f)) if abs(f - round(f)) < 1e-2 else f

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.path}: no joint {name!r} in the HIERARCHY "
                           f"(joints: {', '.join(self.names)})") from None

    def positions(self, scale: float = CMU_UNIT_METRES) -> np.ndarray:
        """World positions of every joint and end site, (F, J, 3), metres (y up)."""
        F, J = self.n_frames, len(self.names)
        R = np.empty((J, F, 3, 3))
        P = np.empty((J, F, 3))
        eye = np.broadcast_to(np.eye(3), (F, 3, 3))
        for j in range(J):
            local_R = eye
            trans = np.zeros((F, 3))
            c0 = int(self.channel_start[j])
            for k, ch in enumerate(self.channels[j]):
                vals = self.motion[:, c0 + k]
                axis = _AXES[ch[0]]
                if ch.endswith("position"):
                    trans[:, axis] = vals
                else:
                    local_R = local_R @ _axis_rotation(axis, np.deg2rad(vals))
            p = self.parents[j]
            t = self.offsets[j][None, :] + trans
            if p < 0:
                R[j] = local_R
                P[j] = t
            else:
                R[j] = R[p] @ local_R
                P[j] = P[p] + np.einsum("fab,fb->fa", R[p], t)
        return np.transpose(P, (1, 0, 2)) * scale


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (F, 3, 3) about one coordinate axis by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros(angle.shape + (3, 3))
    i, k = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., k, k] = c
    out[..., i, k] = -s
    out[..., k, i] = s
    return out


def load_bvh(path) -> BVH:
    """Parse a BVH file; raises :class:`BVHError` naming the file and line on bad input."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"BVH file {path} does not exist")
    lines = path.read_text(errors="replace").splitlines()
    names, parents, offsets, channels, starts = [], [], [], [], []
    stack: list[int] = []
    n_ch = 0
    i = 0

    def err(msg):
        return BVHError(f"{path}, line {i + 1}: {msg}")

    while i < len(lines) and not lines[i].strip():
        i += 1
    if i >= len(lines) or lines[i].strip() != "HIERARCHY":
        raise err("expected 'HIERARCHY' at the start of the file")
    i += 1
    pending = None  # index of the joint whose '{' is expected
    while i < len(lines):
        tok = lines[i].split()
        i += 1
        if not tok:
            continue
        key = tok[0]
        if key in ("ROOT", "JOINT", "End"):
            if key == "ROOT" and names:
                raise err("a second ROOT; only one skeleton per file is supported")
            if key != "ROOT" and not stack:
                i -= 1
                raise err(f"{key} outside any joint")
            if key == "End":
                name = names[stack[-1]] + END_SUFFIX
            else:
                if len(tok) < 2:
                    i -= 1
                    raise err(f"{key} without a name")
                name = tok[1]
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append(())
            starts.append(n_ch)
            pending = len(names) - 1
        elif key == "{":
            if pending is None:
                i -= 1
                raise err("'{' without a joint")
            stack.append(pending)
            pending = None
        elif key == "}":
            if not stack:
                i -= 1
                raise err("unbalanced '}'")
            j = stack.pop()
            if offsets[j] is None:
                raise err(f"joint {names[j]!r} has no OFFSET")
        elif key == "OFFSET":
            if not stack or len(tok) != 4:
                i -= 1
                raise err("OFFSET needs three numbers inside a joint")
            try:
                offsets[stack[-1]] = [float(v) for v in tok[1:]]
            except ValueError:
                i -= 1
                raise err(f"OFFSET values are not numbers: {' '.join(tok[1:])}") from None
        elif key == "CHANNELS":
            if not stack:
                i -= 1
                raise err("CHANNELS outside a joint")
            try:
                n = int(tok[1])
            except (IndexError, ValueError):
                i -= 1
                raise err("CHANNELS needs a count") from None
            chs = tuple(tok[2:])
            bad = [c for c in chs if not re.fullmatch(r"[XYZ](position|rotation)", c)]
            if len(chs) != n or bad:
                i -= 1
                raise err(f"bad CHANNELS declaration: {' '.join(tok[1:])}")
            channels[stack[-1]] = chs
            starts[stack[-1]] = n_ch
            n_ch += n
        elif key == "MOTION":
            break
        else:
            i -= 1
            raise err(f"unexpected token {key!r} in HIERARCHY")
    else:
        raise BVHError(f"{path}: no MOTION section")
    if stack:
        raise err("HIERARCHY ends with unclosed joints")
    if not names:
        raise err("HIERARCHY holds no joints")

    def header(prefix):
        nonlocal i
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines) or not lines[i].strip().startswith(prefix):
            raise err(f"expected '{prefix}'")
        val = lines[i].split(":", 1)[1].strip()
        i += 1
        return val

    try:
        n_frames = int(header("Frames:"))
        frame_time = float(header("Frame Time:"))
    except ValueError as e:
        raise err(f"bad MOTION header ({e})") from None
    if frame_time <= 0:
        raise err(f"frame time {frame_time} must be positive")
    rows = [ln for ln in lines[i:] if ln.strip()]
    if len(rows) < n_frames:
        raise BVHError(f"{path}: header says {n_frames} frames but only {len(rows)} follow")
    try:
        motion = np.array([np.array(r.split(), dtype=np.float64) for r in rows[:n_frames]])
    except ValueError:
        raise BVHError(f"{path}: a MOTION line holds something that is not a number") from None
    if motion.ndim != 2 or motion.shape[1] != n_ch:
        widths = sorted({len(r.split()) for r in rows[:n_frames]})
        raise BVHError(f"{path}: MOTION lines have {widths} values, the HIERARCHY declares {n_ch} channels")
    if not np.all(np.isfinite(motion)):
        f = int(np.flatnonzero(~np.all(np.isfinite(motion), axis=1))[0])
        raise BVHError(f"{path}: MOTION frame {f} holds a non-finite value")
    return BVH(path=path, names=tuple(names), parents=np.asarray(parents, int),
               offsets=np.asarray(offsets, float), channels=tuple(channels),
               channel_start=np.asarray(starts, int), motion=motion, frame_time=frame_time)


def resample(x: np.ndarray, src_fps: float, fps: float) -> np.ndarray:
    """Resample frames (F, ...) from ``src_fps`` to ``fps`` along axis 0.

    Output frame k is at time k / fps, for every such time inside the clip.  When
    ``src_fps / fps`` is an integer this is plain subsampling (every n-th frame); otherwise
    linear interpolation between neighbouring frames.
    """
    if fps <= 0 or src_fps <= 0:
        raise ValueError(f"frame rates must be positive (got {src_fps} -> {fps})")
    ratio = src_fps / fps
    if abs(ratio - round(ratio)) < 1e-9:
        return x[:: int(round(ratio))].copy()
    n = int(np.floor((x.shape[0] - 1) / ratio + 1e-9)) + 1
    t = np.arange(n) * ratio
    i0 = np.minimum(np.floor(t).astype(int), x.shape[0] - 1)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    w = (t - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1 - w) * x[i0] + w * x[i1]


def upper_body_positions(path, fps: float = 30.0, bvh: BVH | None = None) -> np.ndarray:
    """The paper's eight upper-body joints of a CMU walk, (T, 8, 3) metres, y up.

    Joint order is :data:`pedphone_lib.constants.JOINTS` (head, neck, right shoulder,
    right elbow, right wrist, left shoulder, left elbow, left wrist; right = the walker's
    own right).  The head is the centre of the head (see :data:`UPPER_BODY_BVH`).
    Frames are resampled from the file's rate (120 Hz) to ``fps``.
    """
    bvh = bvh if bvh is not None else load_bvh(path)
    pos = bvh.positions()
    out = np.empty((pos.shape[0], len(JOINTS), 3))
    for j, name in enumerate(JOINTS):
        if name == "head":
            h = bvh.index(HEAD_BVH)
            out[:, j] = 0.5 * (pos[:, h] + pos[:, bvh.index(HEAD_BVH + END_SUFFIX)])
        else:
            out[:, j] = pos[:, bvh.index(UPPER_BODY_BVH[name])]
    return resample(out, bvh.fps, fps)


def walk_files(root=None) -> list[Path]:
    """The BVH files of the CMU walks folder, sorted by name (empty when it is absent)."""
    root = Path(root) if root is not None else cmu_walks_dir()
    return sorted(root.glob("*.bvh")) if root.is_dir() else []


def subject_of(path) -> int:
    """CMU subject number of a trial file named ``SS_TT.bvh`` (e.g. 7 for 07_02.bvh)."""
    m = re.fullmatch(r"(\d+)_(\d+)", Path(path).stem)
    if not m:
        raise ValueError(f"{path}: expected a CMU trial name like 07_02.bvh")
    return int(m.group(1))


def facing_direction(positions: np.ndarray) -> np.ndarray:
    """Unit horizontal direction the walker faces, (3,), from the shoulder line.

    ``positions`` (T, 8, 3), y up.  forward = left x up, with left = l_shoulder -
    r_shoulder averaged over the clip.
    """
    left = np.mean(positions[:, 5] - positions[:, 2], axis=0)
    fwd = np.cross(left, [0.0, 1.0, 0.0])
    fwd[1] = 0.0
    n = np.linalg.norm(fwd)
    if n < 1e-9:
        raise ValueError("cannot tell the facing direction: the shoulders coincide")
    return fwd / n


def project(positions: np.ndarray, viewpoint_deg: float, elevation_deg: float = 0.0,
            facing: np.ndarray | None = None) -> np.ndarray:
    """Orthographic view of 3-D joints from a camera at body yaw ``viewpoint_deg``.

    ``positions`` (T, 8, 3) metres, y up.  viewpoint 0: the camera stands in front of the
    walker (who faces it; the walker's left appears on the image right); 180: behind;
    90: the camera sees the walker's left side.  ``elevation_deg`` raises the camera
    (looking down).  Returns (T, 8, 2) metres in the image plane, x right, y down.
    """
    positions = np.asarray(positions, float)
    fwd = facing_direction(positions) if facing is None else np.asarray(facing, float)
    up = np.array([0.0, 1.0, 0.0])
    a = np.deg2rad(viewpoint_deg)
    left = np.cross(up, fwd)
    d = np.cos(a) * fwd + np.sin(a) * left          # from the walker towards the camera
    e = np.deg2rad(elevation_deg)
    view = -(np.cos(e) * d + np.sin(e) * up)         # camera looking direction
    right = np.cross(view, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, view)
    return np.stack([positions @ right, -(positions @ cam_up)], axis=-1)


__all__ = ["BVH", "BVHError", "CMU_UNIT_METRES", "load_bvh", "upper_body_positions", "resample",
           "walk_files", "subject_of", "facing_direction", "project"]
