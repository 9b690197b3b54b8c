"""A stand-in for the mediapipe solutions (the landmark tests run without the models)."""
import numpy as np

from pedphone_lib.realphoto import landmarks as L


class _FakeModels:
    """Stands in for mediapipe: a 'pose' at the crop's corner, one hand; counts its runs."""

    runs = 0

    def __init__(self, st):
        pass

    def close(self):
        pass

    def run(self, crop, offset):
        _FakeModels.runs += 1
        pose = np.zeros((L.N_POSE, 2)) + np.asarray(offset, float)
        hands = np.full((2, L.N_HAND, 2), np.nan)
        hands[0] = float(crop.mean())
        return {"pose": pose, "pose_vis": np.full(L.N_POSE, 0.8), "pose_found": True, "hands": hands,
                "hand_score": np.array([0.9, np.nan]), "hand_found": np.array([True, False]),
                "hand_from": np.array([L.HAND_FROM_WRIST, L.HAND_FROM_NONE])}
