"""Hand cues (paper section IV-B): eq. 1 hand centres and windows, HOG, exemplar SVMs."""
from .window import (box_iou, clip_windows, crop_patches, hand_centres, hand_hit_rates, hand_windows,
                     points_in_windows, wrist_centres)
from .hog import HOG_DEFAULTS, hog_features, hog_glyphs
from .esvm import ExemplarSVMEnsemble

__all__ = ["box_iou", "clip_windows", "crop_patches", "hand_centres", "hand_hit_rates", "hand_windows",
           "points_in_windows", "wrist_centres", "HOG_DEFAULTS", "hog_features", "hog_glyphs",
           "ExemplarSVMEnsemble"]
