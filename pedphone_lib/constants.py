"""Names and fixed numbers shared by every stage.

Joint order is the paper's (Table II): head, neck, right shoulder, right elbow,
right wrist, left shoulder, left elbow, left wrist.  "Right" is the person's own
right side, not the image's.
"""

JOINTS = (
    "head", "neck",
    "r_shoulder", "r_elbow", "r_wrist",
    "l_shoulder", "l_elbow", "l_wrist",
)
JOINT_LABELS = (
    "head", "neck",
    "right shoulder", "right elbow", "right wrist",
    "left shoulder", "left elbow", "left wrist",
)
N_JOINTS = len(JOINTS)
J = {name: i for i, name in enumerate(JOINTS)}

# Index pairs swapped by a horizontal flip (person's right <-> left).
FLIP_PAIRS = ((2, 5), (3, 6), (4, 7))
# Edges of the upper-body tree, for drawing skeletons.
SKELETON_EDGES = ((0, 1), (1, 2), (2, 3), (3, 4), (1, 5), (5, 6), (6, 7))
# Index pairs of SKELETON_EDGES swapped by a horizontal flip (neck-shoulder, upper arm, forearm).
EDGE_FLIP_PAIRS = ((1, 4), (2, 5), (3, 6))

# Hands are indexed 0 = right, 1 = left everywhere (same order as the joints).
HANDS = ("right", "left")
# (elbow, wrist) joint indices of each hand.
HAND_ARM = ((3, 4), (6, 7))

OBJECTS = ("none", "cellphone", "bag", "drink", "food", "other")
OBJECT_ID = {name: i for i, name in enumerate(OBJECTS)}
CELLPHONE = OBJECT_ID["cellphone"]

ACTIVITIES = ("none", "texting", "phone_call")
ACTIVITY_ID = {name: i for i, name in enumerate(ACTIVITIES)}
N_CLASSES = len(ACTIVITIES)

# The paper's constants (SPEC): hand-centre ratio, window scale, ESVM overlap.
HAND_RATIO_R = 5.0 / 6.0
WINDOW_ALPHA = 0.10
ESVM_MIN_OVERLAP = 0.4
GAZE_GRID = 13
K_VALUES = (25, 50, 100, 200)
ALPHAS = (0.05, 0.07, 0.10, 0.12, 0.15, 0.20)

# The paper's reported numbers, for side-by-side tables (never used by any method).
PAPER_TABLE2 = {
    "before_finetuning": (1.00, 1.00, 0.99, 1.00, 0.96, 1.00, 1.00, 0.94),
    "after_finetuning": (1.00, 1.00, 0.99, 1.00, 0.97, 1.00, 1.00, 0.96),
}
PAPER_TABLE3 = {  # alpha: (wrist-centred, hand-centred)
    0.05: (0.0825, 0.7250), 0.07: (0.3400, 0.9275), 0.10: (0.9125, 0.9900),
    0.12: (0.9850, 0.9950), 0.15: (0.9975, 0.9975), 0.20: (0.9975, 0.9975),
}
PAPER_TABLE4 = {  # cue subset: (none, texting, phone_call, overall)
    "hand_only": (0.94, 0.58, 0.20, 0.810),
    "pose_only": (0.90, 0.65, 0.67, 0.858),
    "pose_hands": (0.93, 0.71, 0.81, 0.916),
    "pose_hands_gaze": (0.97, 0.88, 0.89, 0.946),
}
# The workbook's target on real photos (not a number of the paper, which has no Stanford 40
# experiment): multi-cue fusion balanced accuracy on unseen photos of the eight classes.
REAL_PHOTO_TARGET = 0.60
# ... and the pose network's on held-out photos: PCK@0.2 against the automatic keypoints, the
# mean over the joints and each wrist.
REAL_PCK_TARGET = 0.90
REAL_WRIST_TARGET = 0.80
PAPER_TABLE5 = {
    "untracked": (1.000, 1.000, 0.990, 1.000, 0.960, 1.000, 1.000, 0.940),
    "30Hz": (1.000, 1.000, 1.000, 1.000, 0.980, 1.000, 1.000, 0.940),
    "15Hz": (0.980, 0.990, 0.981, 0.990, 0.955, 0.975, 0.930, 0.910),
    "10Hz": (0.980, 0.990, 0.981, 0.908, 0.940, 0.975, 0.925, 0.905),
    "5Hz": (0.980, 0.990, 0.981, 0.970, 0.940, 0.975, 0.920, 0.895),
}
PAPER_MS_PER_PEDESTRIAN = 4.0
PAPER_BEST_ACCURACY = 0.946
