"""Reading one split of chosen classes into a :class:`~.layout.Stanford40Set`, and the
folds the real-photo evaluation draws over its labels."""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from ...constants import ACTIVITY_ID
from ..schema import DatasetError, PedestrianSet, read_image
from .keypoints import coco_to_paper, load_keypoints, skeleton_plausibility
from .labels import derive_gaze_targets, derive_objects
from .layout import (ALL_CLASSES, DEFAULT_CLASSES, Stanford40Error, Stanford40Set, available_classes, check_root,
                     parse_annotation, parse_classes, read_split_list)


def load_stanford40(root: str | Path, classes: Sequence[str] | None = None, split: str = "train",
                    fallback_split: str | None = None, activity_map: dict[str, int] | None = None,
                    check_images: bool = True, max_per_class: int | None = None, seed: int = 0,
                    require_keypoints: bool = False) -> Stanford40Set:
    """Load one split of a Stanford 40 root as a :class:`Stanford40Set`.

    Args:
        root: the dataset root (official layout, see the module docstring).
        classes: class names, or ``name=activity`` strings (:func:`parse_classes`), or
            ``"all"`` for every class the root has lists for; None =
            :data:`DEFAULT_CLASSES` that the root has lists for, else every class it has.
        split: ``"train"`` or ``"test"`` (which ``ImageSplits/<class>_<split>.txt`` to read).
        fallback_split: used for a class that has no list for ``split`` (e.g. a root holding
            only ``*_test.txt``); None = no fallback (a missing list is an error).
        activity_map: class -> activity index (default: :data:`DEFAULT_ACTIVITY`, rest none).
        check_images: decode every image once (a corrupt file is an error naming it) and check
            the box against its true size.
        max_per_class: keep at most this many photos per class (a seeded random choice).
        require_keypoints: a missing ``Pose_anno/<stem>.pkl`` is an error (else NaN joints).
    """
    root = check_root(root)
    names, mapping = parse_classes(classes)
    if activity_map:
        mapping.update(activity_map)
    if names is None or ALL_CLASSES in names:
        have = set(available_classes(root, split)) | (set(available_classes(root, fallback_split))
                                                       if fallback_split else set())
        if not have:
            raise Stanford40Error(f"{root}/ImageSplits has no *_{split}.txt lists")
        if names is None:
            names = [c for c in DEFAULT_CLASSES if c in have] or sorted(have)
        else:  # "all": every class of the root, the ones named beside it keep their mapping
            named = [c for c in names if c != ALL_CLASSES]
            names = named + sorted(have - set(named))
    rng = np.random.default_rng(seed)
    rows = []
    used_split = {}
    for cls in names:
        sp = split
        if fallback_split and not (root / "ImageSplits" / f"{cls}_{split}.txt").is_file():
            sp = fallback_split
        files = read_split_list(root, cls, sp)
        used_split[cls] = sp
        if max_per_class is not None and len(files) > max_per_class:
            keep = np.sort(rng.choice(len(files), size=max_per_class, replace=False))
            files = [files[k] for k in keep]
        for fname in files:
            rows.append((cls, fname, sp))
    kp_dir = root / "Pose_anno"
    ids, paths, sizes, boxes, coco, acts, splits, cls_arr, meta = [], [], [], [], [], [], [], [], []
    for cls, fname, sp in rows:
        stem = Path(fname).stem
        img = root / "JPEGImages" / fname
        ann = parse_annotation(root / "XMLAnnotations" / f"{stem}.xml")
        if not img.is_file():
            raise Stanford40Error(f"image {img} (listed in ImageSplits/{cls}_{sp}.txt) is missing")
        wh = ann["size"]
        if check_images:
            try:
                arr = read_image(img)
            except DatasetError as e:
                raise Stanford40Error(str(e)) from None
            wh = (arr.shape[1], arr.shape[0])
        if wh is None:
            raise Stanford40Error(f"annotation {root / 'XMLAnnotations' / (stem + '.xml')} has no <size> "
                                  "and images are not checked: image size unknown")
        x, y, w, h = ann["box"]
        # VOC boxes are inclusive pixel indices; clip a box that overhangs by a pixel or two.
        x0, y0 = max(0.0, x), max(0.0, y)
        x1, y1 = min(float(wh[0]), x + w), min(float(wh[1]), y + h)
        if x1 - x0 < 2 or y1 - y0 < 2 or x > wh[0] + 2 or y > wh[1] + 2:
            raise Stanford40Error(f"annotation {root / 'XMLAnnotations' / (stem + '.xml')}: box "
                                  f"{[x, y, w, h]} lies outside the {wh[0]}x{wh[1]} image {img}")
        kp_path = kp_dir / f"{stem}.pkl"
        if kp_path.is_file():
            kp = load_keypoints(kp_path)
        elif require_keypoints:
            raise Stanford40Error(f"keypoints {kp_path} are missing (needed for pose fine-tuning)")
        else:
            kp = np.full((17, 2), np.nan)
        ids.append(stem)
        paths.append(str(img.resolve()))
        sizes.append(wh)
        boxes.append((x0, y0, x1 - x0, y1 - y0))
        coco.append(kp)
        acts.append(int(mapping.get(cls, ACTIVITY_ID["none"])))
        splits.append(sp)
        cls_arr.append(cls)
        meta.append({"class": cls, "action": ann["action"], "n_persons": ann["n_persons"],
                     "keypoints": "automatic" if kp_path.is_file() else "none"})
    if not ids:
        raise Stanford40Error(f"{root}: the selected classes {names} list no images")
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})[:5]
        raise Stanford40Error(f"{root}: images listed twice across the selected classes: {dup}")
    boxes = np.asarray(boxes, float)
    coco = np.asarray(coco, float)
    joints, jvis = coco_to_paper(coco, boxes)
    ok, reasons = skeleton_plausibility(joints, coco, boxes=boxes)
    has_kp = np.isfinite(coco).all(-1).any(-1)
    ok &= has_kp
    objects, holder = derive_objects(joints, cls_arr)
    gaze = derive_gaze_targets(joints, cls_arr, holder)
    for i, m in enumerate(meta):
        m["plausible"] = bool(ok[i])
        m["implausible_reasons"] = reasons[i] if has_kp[i] else ["no_keypoints"]
        m["object_hands_derived"] = [bool(v) for v in holder[i]]
    n = len(ids)
    manifest = {"format": "stanford40", "kind": "singles", "root": str(root), "classes": list(names),
                "split": used_split, "activity_map": {c: int(mapping.get(c, 0)) for c in names},
                "derived": {"joints": "automatic COCO-17 keypoints mapped by coco_to_paper",
                            "hands": "unknown (NaN)", "objects": "derive_objects (class + keypoints)",
                            "gaze_target": "derive_gaze_targets (texting/reading only)",
                            "viewpoint": "unknown (NaN)"}}
    return Stanford40Set(
        root=root, kind="singles", manifest=manifest,
        ids=np.array(ids, dtype=str), image_paths=np.array(paths, dtype=str),
        image_size=np.asarray(sizes, np.int64).reshape(n, 2), boxes=boxes, joints=joints,
        joint_vis=jvis.astype(np.int64), hands=np.full((n, 2, 2), np.nan),
        hand_vis=np.zeros((n, 2), np.int64), objects=objects, activity=np.asarray(acts, np.int64),
        gaze_target=gaze, viewpoint=np.full(n, np.nan), split=np.array(splits, dtype=str),
        sequence=np.array([""] * n, dtype=str), frame=np.full(n, -1, np.int64), meta=meta,
        class_names=np.array(cls_arr, dtype=str), coco_keypoints=coco, plausible=ok)


def folds_by_label(y: np.ndarray, n_folds: int = 5, seed: int = 0) -> np.ndarray:
    """Fold index (N,) in 0..n_folds-1, stratified by label ``y`` (any hashable per row),
    seeded.  Raises when a label has fewer rows than folds (an empty class in a fold)."""
    y = np.asarray(y)
    rng = np.random.default_rng(seed)
    fold = np.full(len(y), -1, np.int64)
    for lab in sorted(set(y.tolist())):
        idx = np.flatnonzero(y == lab)
        if len(idx) < n_folds:
            raise ValueError(f"label {lab!r} has {len(idx)} rows, fewer than {n_folds} folds")
        idx = rng.permutation(idx)
        fold[idx] = np.arange(len(idx)) % n_folds
    return fold


def iter_images(ds: PedestrianSet, index: Iterable[int] | None = None):
    """Yield (row, RGB image) for the rows of ``ds`` (all by default)."""
    for i in (range(len(ds)) if index is None else index):
        yield i, ds.image(int(i))
