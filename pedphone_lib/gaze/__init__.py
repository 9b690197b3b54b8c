"""Gaze pathway (paper IV-C): head crops, the GazeFollow-style network, the 169-d feature."""
from .features import GazeFeatureExtractor, class_separation, cosine_similarity, nearest_centroid_accuracy
from .heads import HeadGeometry, crop_heads, gaze_frames, head_boxes, head_cells, target_maps
from .network import GRID, N_CELLS, GazeNet
from .train import SETTINGS, fit_or_load, gaze_accuracy, settings_for, train_gaze

__all__ = ["GazeFeatureExtractor", "GazeNet", "HeadGeometry", "SETTINGS", "GRID", "N_CELLS",
           "class_separation", "cosine_similarity", "crop_heads", "fit_or_load", "gaze_accuracy",
           "gaze_frames", "head_boxes", "head_cells", "nearest_centroid_accuracy", "settings_for",
           "target_maps", "train_gaze"]
