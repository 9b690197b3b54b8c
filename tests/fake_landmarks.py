"""Stand-ins for the landmark tests: the mediapipe solutions (the tests run without the models)
and untrained upstream networks for the real-photo pipeline."""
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


def untrained_upstream(root, monkeypatch):
    """Untrained pose and gaze networks saved in ``root`` and set as the real-photo pipeline's
    upstream networks (what is tested is the plumbing, not what they learnt)."""
    import torch

    from pedphone_lib.gaze.heads import HeadGeometry
    from pedphone_lib.gaze.network import GazeNet
    from pedphone_lib.gaze.train import save_checkpoint
    from pedphone_lib.pose import PoseEstimator
    from pedphone_lib.realphoto import pipeline as rp

    torch.manual_seed(0)
    pose = PoseEstimator(settings="smoke", device="cpu").save(root / "pose.pt")
    gaze = save_checkpoint(root / "gaze.pt", GazeNet(crop_px=32, width=8, fc=(32, 16)),
                           {"geometry": HeadGeometry(crop_px=32).to_dict(), "data_hash": "", "history": {},
                            "train_index": [], "held_index": [], "n_train_examples": 0}, {}, 0, "untrained")
    monkeypatch.setattr(rp, "upstream_files", lambda profile=None, seed=0: ("smoke", seed, pose, gaze))
