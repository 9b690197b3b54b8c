"""The method on real photos with noisy keypoints (paper VI on Stanford 40).

- :mod:`.pipeline` :class:`RealPhotoPipeline` (pose fine-tuning with a trimmed loss and
  cross-fitted estimates, hands, gaze, classifier) and its ``SETTINGS`` per profile;
- :mod:`.fusion_variants` the fusion refit on the same training score vectors: balanced rows,
  other cue sets, extra columns;
- :mod:`.crossval` k-fold cross-validated predictions over photos and one-fold cue AUCs;
- :mod:`.figures` photos with their cues, confusion panels;
- :mod:`.pretrain` pose pre-training on the real people of the photos that are not evaluated.
- :mod:`.hand_object` beyond the paper: a classifier of the object in a hand window, cross-fitted,
  whose scores the fusion may read beside the paper's cues.
- :mod:`.other_classes` the photos of the classes outside the phone question as more variety
  of "none" in training, with held-out joints.
- :mod:`.landmarks` beyond the paper: MediaPipe's body and hand landmarks on every person box
  (the only module that imports mediapipe, lazily; :func:`.landmarks.available` says whether it can);
- :mod:`.landmark_cues` their features and a classifier trained on the source classes, whose
  scores the fusion may read (``RealPhotoPipeline(landmark_cues=True)``, off by default);
- :mod:`.landmark_report` that cue's cross-validated rows for notebook 10: PCK, accuracy with
  and without it, phone shares per source class, accuracy by what the landmark models found.
"""
from .crossval import cross_validate, fold_cue_auc, keypoint_joints
from .figures import plot_confusions, plot_examples, show_in_image_frame
from .fusion_variants import balance_fusion, balanced_rows, classifier_variant
from .pipeline import (Cues, RealPhotoError, RealPhotoPipeline, SETTINGS, derived_objects, pose_targets,
                       read_set_images, upstream_files)

__all__ = ["Cues", "RealPhotoError", "RealPhotoPipeline", "SETTINGS", "balance_fusion", "balanced_rows",
           "classifier_variant", "cross_validate", "derived_objects", "fold_cue_auc", "keypoint_joints",
           "plot_confusions", "plot_examples", "pose_targets", "read_set_images", "show_in_image_frame",
           "upstream_files"]
