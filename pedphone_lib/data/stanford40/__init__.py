"""Stanford 40 Actions photos as pedestrians: the real-photo adapter.

The official Stanford 40 layout (and any root laid out the same way, such as the full
dataset a user downloads) is::

    <root>/JPEGImages/<class>_<nnn>.jpg        the photos
    <root>/XMLAnnotations/<class>_<nnn>.xml    VOC-style person box and action
    <root>/ImageSplits/<class>_train.txt       official train list of one class
    <root>/ImageSplits/<class>_test.txt        official test list of one class
    <root>/Pose_anno/<class>_<nnn>.pkl         optional: automatic COCO-17 keypoints,
                                               a pickled float32 (17, 2) array, image px

:func:`load_stanford40` reads one split of chosen classes into a :class:`Stanford40Set`
(a :class:`~pedphone_lib.data.schema.PedestrianSet` with three extra arrays), mapping the
action classes to the paper's activities (``texting_message`` -> 1 texting, ``phoning`` ->
2 phone call, every other class -> 0 none).

What the photos do not carry is filled as follows (every such field is a stand-in, never
ground truth):

- ``joints``: the automatic keypoints mapped from COCO-17 to the paper's 8 upper-body
  joints by :func:`coco_to_paper` (head = mean of nose, eyes and ears; neck = midpoint of
  the shoulders; shoulders, elbows, wrists taken as they are, COCO's left/right being the
  person's own like the paper's).  A keypoint clamped onto the person box edge (the
  detector ran on the box crop and pins joints it cannot see to the border) is treated
  as missing (NaN, visibility 0); the others get visibility 2.  They are noisy
  pseudo-labels: :func:`skeleton_plausibility` flags the implausible ones.
- ``hands``: unknown (NaN, visibility 0); the pipeline locates hands from estimated
  joints with eq. 1 as on any data.
- ``objects``: derived from the class and the pseudo-keypoints by :func:`derive_objects`
  (which hand holds the object is not annotated).
- ``gaze_target``: derived only where the class implies where the person looks (texting,
  reading: at the object hand); NaN otherwise.
- ``viewpoint``: unknown, NaN.  ``split``: the split list the photo came from.

Nothing here copies the photos: the set holds absolute paths into the given root.

The package: :mod:`.layout` (the root, classes, lists, annotations, :class:`Stanford40Set`),
:mod:`.keypoints` (reading the automatic keypoints, their mapping and plausibility),
:mod:`.labels` (objects and gaze targets derived from the class), :mod:`.loader`
(:func:`load_stanford40`, the folds) and :mod:`.fake` (a tiny layout for the tests).
"""
from .fake import write_fake_stanford40
from .keypoints import COCO17, coco_to_paper, load_keypoints, skeleton_plausibility
from .labels import CLASS_OBJECT, GAZE_AT_OBJECT, derive_gaze_targets, derive_objects
from .layout import (ALL_CLASSES, DEFAULT_ACTIVITY, DEFAULT_CLASSES, Stanford40Error, Stanford40Set,
                     available_classes, check_root, concat_sets, parse_annotation, parse_classes, read_split_list)
from .loader import folds_by_label, iter_images, load_stanford40

__all__ = ["write_fake_stanford40", "COCO17", "coco_to_paper", "load_keypoints", "skeleton_plausibility",
           "CLASS_OBJECT", "GAZE_AT_OBJECT", "derive_gaze_targets", "derive_objects", "ALL_CLASSES",
           "DEFAULT_ACTIVITY", "DEFAULT_CLASSES", "Stanford40Error", "Stanford40Set", "available_classes",
           "check_root", "concat_sets", "parse_annotation", "parse_classes", "read_split_list", "folds_by_label",
           "iter_images", "load_stanford40"]
