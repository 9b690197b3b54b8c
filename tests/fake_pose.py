"""A stand-in for a fitted PoseEstimator (stage-file tests need its interface, not a network)."""
import numpy as np

from pedphone_lib.constants import N_JOINTS


class FakePose:
    """Joints from the boxes and each image's mean pixel value; counts its calls."""

    def __init__(self, key):
        self.key, self.settings, self.calls = key, {"flip_test": False}, 0

    def predict_set(self, ds):
        self.calls += 1
        n = len(ds)
        mean = np.array([ds.image(i).mean() for i in range(n)])
        joints = ds.boxes[:, None, :2] + mean[:, None, None] * np.ones((n, N_JOINTS, 2)) / 10
        return {"ids": ds.ids, "joints": joints, "scores": np.ones((n, N_JOINTS)),
                "heatmaps": np.zeros((n, N_JOINTS, 4, 4)), "crop_affine": np.zeros((n, 2, 3))}
