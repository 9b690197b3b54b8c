"""Activity classification from pose neighbours and hand/gaze evidence (sections IV-D, IV-E).

- :mod:`.features`: the 23-d pose feature (eqs. 2, 3).
- :mod:`.neighbours`: k-d tree K nearest neighbours over the train split.
- :mod:`.evidence`: gaze, hand and prior evidence (eqs. 7, 8, 9) and MAP (eq. 10).
- :mod:`.fusion`: neighbour evidence and the cross-validated 9-d score vectors.
- :mod:`.late_fusion`: the one-vs-all SVM late fusion (:class:`LateFusionSVM`).
- :mod:`.pipeline`: :class:`ActivityClassifier`, the whole single-frame pipeline.
- :mod:`.diagnosis`: the cues recomputed from annotated joints (a diagnostic, not the method).
"""
from .evidence import (gaze_evidence, gaze_similarity, hand_evidence, map_decision, map_posterior,
                       prior_evidence)
from .features import ANGLE_TRIPLETS, FEATURE_NAMES, N_FEATURES, joint_angles, pose_features
from .fusion import (CUE_SET_LABELS, CUE_SETS, SCORE_COLUMNS, ExemplarIndex, NeighbourEvidence, cue_columns,
                     cv_score_vectors, score_vectors, split_scores, stratified_folds)
from .late_fusion import LateFusionSVM
from .neighbours import PoseNeighbours
from .pipeline import ActivityClassifier, ensemble_hand_scores
from .stage import classifier_from_stages, load_stage_classifier, load_stage_cues, load_stage_models

__all__ = [
    "ANGLE_TRIPLETS", "FEATURE_NAMES", "N_FEATURES", "joint_angles", "pose_features", "PoseNeighbours",
    "gaze_evidence", "gaze_similarity", "hand_evidence", "prior_evidence", "map_decision", "map_posterior",
    "CUE_SET_LABELS", "CUE_SETS", "SCORE_COLUMNS", "ExemplarIndex", "LateFusionSVM", "NeighbourEvidence", "cue_columns",
    "cv_score_vectors", "score_vectors", "split_scores", "stratified_folds", "ActivityClassifier",
    "ensemble_hand_scores", "load_stage_cues", "classifier_from_stages", "load_stage_classifier", "load_stage_models",
]
