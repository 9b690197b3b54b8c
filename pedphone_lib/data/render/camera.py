"""The pinhole camera of the synthetic world and where a person stands in front of it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np



# ------------------------------------------------------------------------------ camera
@dataclass
class Camera:
    """Pinhole camera at height ``height`` m above the ground, looking along +z of the
    world (x right, y up, z away) and pitched down by ``pitch`` radians."""

    f: float
    cx: float
    cy: float
    height: float = 1.4
    pitch: float = 0.0
    pan: float = 0.0          # yaw of the camera (radians, > 0 turns to the right)

    @property
    def M(self) -> np.ndarray:
        """World -> camera rotation (3, 3): camera = M @ (world - (0, height, 0))."""
        c, s = np.cos(self.pan), np.sin(self.pan)
        pan = np.array([[c, 0, -s], [0, -1.0, 0], [s, 0, c]])
        cp, sp = np.cos(self.pitch), np.sin(self.pitch)
        pit = np.array([[1.0, 0, 0], [0, cp, -sp], [0, sp, cp]])
        return pit @ pan

    def to_cam(self, Pw: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> camera coordinates (X right, Y down, Z forward)."""
        P = np.asarray(Pw, float) - np.array([0.0, self.height, 0.0])
        return P @ self.M.T

    def dir_to_cam(self, Dw: np.ndarray) -> np.ndarray:
        return np.asarray(Dw, float) @ self.M.T

    def project_cam(self, Pc: np.ndarray) -> np.ndarray:
        Pc = np.asarray(Pc, float)
        z = np.maximum(Pc[..., 2:3], 1e-3)
        return Pc[..., :2] * (self.f / z) + np.array([self.cx, self.cy])

    def project(self, Pw: np.ndarray) -> np.ndarray:
        return self.project_cam(self.to_cam(Pw))


@dataclass
class Placement:
    """Where a person stands (world, metres) and which way they face: ``yaw`` is the
    heading in world terms (0 = towards the camera, 90 = towards the image's left)."""

    pos: np.ndarray
    yaw_deg: float

    @property
    def R(self) -> np.ndarray:
        v = np.radians(self.yaw_deg)
        fwd = np.array([-np.sin(v), 0.0, -np.cos(v)])
        right = np.array([-np.cos(v), 0.0, np.sin(v)])
        return np.stack([right, [0.0, 1.0, 0.0], fwd], 1)

    def to_world(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(p, float) @ self.R.T + self.pos

    def dir_to_world(self, d: np.ndarray) -> np.ndarray:
        return np.asarray(d, float) @ self.R.T
