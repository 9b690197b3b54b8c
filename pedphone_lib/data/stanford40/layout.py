"""The layout of a Stanford 40 root: its classes, split lists and VOC annotations, and
the set its photos are read into (:class:`Stanford40Set`)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ...constants import ACTIVITIES, ACTIVITY_ID
from ..schema import DatasetError, PedestrianSet


# The eight classes of the bundled 800-photo subset, in the order its README lists them.
DEFAULT_CLASSES = ("texting_message", "phoning", "walking_the_dog", "holding_an_umbrella",
                   "drinking", "smoking", "reading", "taking_photos")
# Action class -> activity index; any class not named here maps to 0 (none).
DEFAULT_ACTIVITY = {"texting_message": ACTIVITY_ID["texting"], "phoning": ACTIVITY_ID["phone_call"]}


class Stanford40Error(DatasetError):
    """A Stanford 40 root, list, annotation, keypoint file or image is missing or malformed."""


@dataclass
class Stanford40Set(PedestrianSet):
    """A :class:`PedestrianSet` of Stanford 40 photos, plus:

    class_names (N,) str, the Stanford 40 action class; coco_keypoints (N, 17, 2) float px,
    the automatic keypoints (NaN where the root has none); plausible (N,) bool, the
    skeleton passed :func:`skeleton_plausibility` (False where there are no keypoints).
    """

    class_names: np.ndarray = field(default_factory=lambda: np.zeros(0, str))
    coco_keypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 17, 2)))
    plausible: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    _EXTRA = ("class_names", "coco_keypoints", "plausible")

    def subset(self, index) -> "Stanford40Set":
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        kw = {k: getattr(self, k)[index] for k in self._ARRAYS + self._EXTRA}
        return Stanford40Set(root=self.root, kind=self.kind, manifest=self.manifest,
                             meta=[self.meta[i] for i in index], **kw)


def concat_sets(*sets: "Stanford40Set") -> "Stanford40Set":
    """One set holding the rows of ``sets`` in order (root and manifest of the first)."""
    if not sets:
        raise ValueError("concat_sets needs at least one set")
    kw = {k: np.concatenate([getattr(s, k) for s in sets]) for k in PedestrianSet._ARRAYS + Stanford40Set._EXTRA}
    return Stanford40Set(root=sets[0].root, kind=sets[0].kind, manifest=sets[0].manifest,
                         meta=[m for s in sets for m in s.meta], **kw)


def check_root(root: str | Path) -> Path:
    """Return ``root`` as a Path if it has the official layout, else raise naming what lacks."""
    root = Path(root).expanduser()
    if not root.exists():
        raise Stanford40Error(f"Stanford 40 root {root} does not exist")
    if not root.is_dir():
        raise Stanford40Error(f"Stanford 40 root {root} is not a folder")
    missing = [d for d in ("JPEGImages", "XMLAnnotations", "ImageSplits") if not (root / d).is_dir()]
    if missing:
        raise Stanford40Error(
            f"{root} is not a Stanford 40 root: it lacks {', '.join(m + '/' for m in missing)} "
            "(expected JPEGImages/, XMLAnnotations/, ImageSplits/<class>_train.txt|_test.txt; "
            "see the README for where to download the dataset)")
    return root


def available_classes(root: str | Path, split: str = "train") -> list[str]:
    """Classes that have an ``ImageSplits/<class>_<split>.txt`` list, sorted."""
    root = check_root(root)
    suffix = f"_{split}.txt"
    return sorted(p.name[: -len(suffix)] for p in (root / "ImageSplits").glob(f"*{suffix}")
                  if len(p.name) > len(suffix))


# The class selection that stands for every class a root has lists for.
ALL_CLASSES = "all"


def parse_classes(classes: Sequence[str] | None) -> tuple[list[str] | None, dict[str, int]]:
    """Class selection and activity mapping from strings.

    Each entry is ``name`` (activity from :data:`DEFAULT_ACTIVITY`, else none) or
    ``name=activity`` with ``activity`` one of ``none``, ``texting``, ``phone_call`` or
    0/1/2; the entry ``all`` (:data:`ALL_CLASSES`) stands for every class of the root
    (:func:`load_stanford40` expands it; those without a mapping are none).  ``None`` keeps
    the root's default selection.  Returns (names or None, mapping).
    """
    mapping = dict(DEFAULT_ACTIVITY)
    if classes is None:
        return None, mapping
    names = []
    for c in classes:
        name, _, act = str(c).partition("=")
        name = name.strip()
        if not name:
            raise ValueError(f"empty class name in {list(classes)!r}")
        if act:
            act = act.strip()
            if act in ACTIVITY_ID:
                mapping[name] = ACTIVITY_ID[act]
            elif act.isdigit() and int(act) < len(ACTIVITIES):
                mapping[name] = int(act)
            else:
                raise ValueError(f"class {name!r}: activity {act!r} is not one of {ACTIVITIES} or 0-2")
        if name in names:
            raise ValueError(f"class {name!r} is selected twice")
        names.append(name)
    return names, mapping


def read_split_list(root: Path, cls: str, split: str) -> list[str]:
    """Image file names listed in ``ImageSplits/<cls>_<split>.txt``."""
    path = root / "ImageSplits" / f"{cls}_{split}.txt"
    if not path.is_file():
        have = available_classes(root, split)
        hint = f"; classes with a {split} list: {', '.join(have[:12])}{' ...' if len(have) > 12 else ''}" \
            if have else f"; this root has no *_{split}.txt lists"
        raise Stanford40Error(f"{path} is missing: no {split} list for class {cls!r}{hint}")
    names = [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]
    if not names:
        raise Stanford40Error(f"{path} lists no images")
    return names


def parse_annotation(path: Path) -> dict:
    """Read a VOC-style annotation: box ``[x, y, w, h]`` px, image size (w, h), action.

    When a file holds several persons the first is used and ``n_persons`` says how many.
    """
    if not path.is_file():
        raise Stanford40Error(f"annotation {path} is missing")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise Stanford40Error(f"annotation {path} is not valid XML ({e})") from None
    objs = root.findall("object")
    if not objs:
        raise Stanford40Error(f"annotation {path} has no <object> (person box)")
    obj = objs[0]

    def num(node, tag, where):
        el = node.find(tag) if node is not None else None
        if el is None or el.text is None:
            raise Stanford40Error(f"annotation {path}: <{where}> lacks <{tag}>")
        try:
            return float(el.text)
        except ValueError:
            raise Stanford40Error(f"annotation {path}: <{where}/{tag}> is {el.text!r}, not a number") from None

    bb = obj.find("bndbox")
    if bb is None:
        raise Stanford40Error(f"annotation {path}: <object> has no <bndbox>")
    x0, y0, x1, y1 = (num(bb, t, "bndbox") for t in ("xmin", "ymin", "xmax", "ymax"))
    if x1 <= x0 or y1 <= y0:
        raise Stanford40Error(f"annotation {path}: empty box xmin={x0} ymin={y0} xmax={x1} ymax={y1}")
    size = root.find("size")
    wh = (num(size, "width", "size"), num(size, "height", "size")) if size is not None else None
    action = obj.findtext("action")
    return {"box": (x0, y0, x1 - x0, y1 - y0), "size": wh,
            "action": action.strip() if action else None, "n_persons": len(objs)}
