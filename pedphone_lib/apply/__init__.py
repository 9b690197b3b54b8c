"""Applying a trained model to new photos and video (paper IV, V-A).

``model``: :class:`PedestrianActivityModel`, the single-frame method as one estimator with
fit / predict / predict_proba / save / load; ``bundle``: the folder it is saved in, checked
before any file is read; ``detector``: OpenCV's HOG pedestrian
detector; ``tracks``: box association, the GPDM filter per track and the pose-network
scheduling; ``predict``: the ``predict`` command on images, folders and videos.
"""
from .detector import HogPedestrianDetector, evaluate_detector, iou_matrix, nms, recall_by_height
from .bundle import ModelBundleError, check_bundle
from .model import PedestrianActivityModel
from .tracks import MultiPedestrianTracker, associate, schedule

__all__ = ["HogPedestrianDetector", "evaluate_detector", "iou_matrix", "nms", "recall_by_height", "ModelBundleError",
           "PedestrianActivityModel", "check_bundle", "MultiPedestrianTracker", "associate", "schedule"]
