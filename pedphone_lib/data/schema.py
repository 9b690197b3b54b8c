"""The on-disk format for annotated pedestrians, and its validating loader and writer.

One schema serves single pedestrians and video sequences (``data/README.md`` is the
user-facing description).  A dataset is a folder::

    <root>/manifest.json    {"format": "pedphone/1", "kind": "singles" | "sequences", ...}
    <root>/records.jsonl    one pedestrian (or one frame of one pedestrian) per line
    <root>/images/...       the image files the records name, relative to <root>

Every record carries the fields of :data:`FIELDS`; a sequence frame also carries
``sequence`` (its id) and ``frame`` (its index).  Coordinates are image pixels, x to the
right and y down; boxes are ``[x, y, w, h]`` with ``(x, y)`` the top-left corner.
Joints are in the paper's order (:data:`pedphone_lib.constants.JOINTS`), each
``[x, y, v]`` with ``v`` = 0 not labelled (x, y may be null), 1 labelled but occluded,
2 visible.  Hands are ``[right, left]``, each ``[x, y, v]`` likewise.

One module, past 500 lines, because the format is one concept: the record's fields, their
validation with file, record and field named, the loaded arrays and the atomic writer must
agree line by line; the content keys are in :mod:`pedphone_lib.keys`.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import cv2
import numpy as np
import posixpath

from ..constants import ACTIVITIES, HANDS, JOINTS, N_JOINTS, OBJECTS, OBJECT_ID
from ..io import write_json, write_text
from ..keys import dataset_key

FORMAT = "pedphone/1"
KINDS = ("singles", "sequences")
SPLITS = ("train", "val", "test")
REQUIRED = ("id", "image", "image_size", "box", "joints", "hands", "objects", "activity",
            "gaze_target", "viewpoint", "split")
# A labelled joint may lie this fraction of the box size outside the box (a raised
# arm, a head cut by a tight box) before the record is rejected.
BOX_MARGIN = 0.25
# Any point (joint, hand, gaze target) may lie this fraction of the image size outside the
# image (a hand cut by a tight crop, a gaze target just out of frame) before the record is
# rejected: a point farther out is a unit or sign error, not an annotation.
IMAGE_MARGIN = 0.5


class DatasetError(ValueError):
    """A dataset file or record is malformed; the message names the file, record and field."""


@dataclass
class PedestrianSet:
    """Annotated pedestrians as plain arrays (N pedestrians or frames).

    Attributes (all numpy arrays of length N along axis 0):
        ids (N,) str; image_paths (N,) str, absolute; image_size (N, 2) int, (width, height);
        boxes (N, 4) float, ``[x, y, w, h]`` px; joints (N, 8, 2) float px, NaN where not
        labelled; joint_vis (N, 8) int in {0, 1, 2}; hands (N, 2, 2) float px, [right, left],
        NaN where not labelled; hand_vis (N, 2) int; objects (N, 2) int, indices into
        :data:`OBJECTS`, [right, left]; activity (N,) int in {0, 1, 2}; gaze_target (N, 2)
        float px, NaN when unknown; viewpoint (N,) float, degrees of body yaw relative to
        the camera (0 = facing it, 180 = walking away); split (N,) str; sequence (N,) str,
        "" for singles; frame (N,) int, -1 for singles; meta: list of dicts (free-form).
    """

    root: Path
    kind: str
    manifest: dict
    ids: np.ndarray
    image_paths: np.ndarray
    image_size: np.ndarray
    boxes: np.ndarray
    joints: np.ndarray
    joint_vis: np.ndarray
    hands: np.ndarray
    hand_vis: np.ndarray
    objects: np.ndarray
    activity: np.ndarray
    gaze_target: np.ndarray
    viewpoint: np.ndarray
    split: np.ndarray
    sequence: np.ndarray
    frame: np.ndarray
    meta: list = field(default_factory=list)

    _ARRAYS = ("ids", "image_paths", "image_size", "boxes", "joints", "joint_vis", "hands",
               "hand_vis", "objects", "activity", "gaze_target", "viewpoint", "split",
               "sequence", "frame")

    def __len__(self) -> int:
        return len(self.ids)

    def subset(self, index) -> "PedestrianSet":
        """A new set holding the rows selected by a boolean mask or an index array."""
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        kw = {k: getattr(self, k)[index] for k in self._ARRAYS}
        return PedestrianSet(root=self.root, kind=self.kind, manifest=self.manifest,
                             meta=[self.meta[i] for i in index], **kw)

    def where(self, split: str) -> "PedestrianSet":
        """The pedestrians of one split ("train", "val" or "test")."""
        return self.subset(self.split == split)

    @property
    def heights(self) -> np.ndarray:
        """Box heights in pixels, (N,)."""
        return self.boxes[:, 3]

    def image(self, i: int) -> np.ndarray:
        """The image of row ``i`` as an RGB uint8 array (H, W, 3); raises
        :class:`DatasetError` when its size is not the record's ``image_size``."""
        return check_image_size(read_image(self.image_paths[i]), self, i)

    def sequences(self) -> dict[str, np.ndarray]:
        """For a sequence dataset: sequence id -> row indices in frame order."""
        out: dict[str, np.ndarray] = {}
        for sid in dict.fromkeys(self.sequence.tolist()):
            if sid == "":
                continue
            rows = np.flatnonzero(self.sequence == sid)
            out[sid] = rows[np.argsort(self.frame[rows], kind="stable")]
        return out

    def fps(self, sequence_id: str) -> float:
        for s in self.manifest.get("sequences", []):
            if s["id"] == sequence_id:
                return float(s["fps"])
        raise KeyError(f"{self.root}: no sequence {sequence_id!r} in manifest.json")


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as RGB uint8 (H, W, 3), with a clear error if it is unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"image {path} does not exist")
    buf = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR) if buf.size else None
    if img is None:
        raise DatasetError(f"image {path} is corrupt or not an image cv2 can decode")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def check_image_size(img: np.ndarray, ds: "PedestrianSet", i: int) -> np.ndarray:
    """``img`` (H, W, 3), the image of row ``i`` of ``ds``, if its size is the record's
    ``image_size``; else :class:`DatasetError` (every coordinate of the record is in the
    pixels of an image of that size, so a mismatch puts the person somewhere else)."""
    h, w = img.shape[:2]
    W, H = (int(v) for v in ds.image_size[i])
    if (w, h) != (W, H):
        raise DatasetError(f"image {ds.image_paths[i]} (id {str(ds.ids[i])!r}) is {w}x{h} pixels but its "
                           f"record's field 'image_size' says {W}x{H}: the box and joints would not lie "
                           f"on the person")
    return img


def content_key(ps: "PedestrianSet") -> str:
    """Key of a PedestrianSet's ids, boxes, joints, visibility and image file bytes (16 hex;
    :func:`~pedphone_lib.keys.dataset_key`).

    What an artefact made from these pedestrians stores, so a reader can tell a dataset
    regenerated with the same ids from the one the artefact was made from.
    """
    return dataset_key(ps, ("boxes", "joints", "joint_vis"))


def encode_image(rgb: np.ndarray, ext: str = ".jpg", quality: int = 92) -> bytes:
    """Encode an RGB uint8 image deterministically (same array, same bytes)."""
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if ext.lower() in (".jpg", ".jpeg") else []
    ok, enc = cv2.imencode(ext, bgr, params)
    if not ok:
        raise ValueError(f"could not encode image as {ext}")
    return enc.tobytes()


# ---------------------------------------------------------------------------- validation
class _Where:
    def __init__(self, file: Path, line: int, rid: Any):
        self.file, self.line, self.rid = file, line, rid

    def fail(self, fld: str, msg: str):
        rid = f" (id {self.rid!r})" if self.rid is not None else ""
        raise DatasetError(f"{self.file}: record {self.line}{rid}: field '{fld}': {msg}")


def _num(w: _Where, fld: str, v, allow_none=False) -> float:
    if v is None and allow_none:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        w.fail(fld, f"expected a number, got {v!r:.80}")
    try:
        v = float(v)
    except OverflowError:  # an integer of hundreds of digits
        w.fail(fld, f"number too large: {str(v)[:20]}... ({len(str(v))} digits)")
    if not math.isfinite(v):
        w.fail(fld, f"must be finite, got {v!r}")
    return v


def _on_image(w: _Where, fld: str, xy, iw: float, ih: float) -> None:
    """Fail unless the point ``xy`` lies within the image enlarged by :data:`IMAGE_MARGIN`."""
    x, y = xy
    mx, my = IMAGE_MARGIN * iw, IMAGE_MARGIN * ih
    if not (-mx <= x <= iw + mx and -my <= y <= ih + my):
        w.fail(fld, f"({x:.6g}, {y:.6g}) lies far outside the {int(iw)}x{int(ih)} image "
                    f"(more than {IMAGE_MARGIN:.0%} of its size)")


def _inside_path(w: _Where, image: Any) -> str:
    """The record's image path, normalised, if it names a file inside the dataset folder."""
    if not isinstance(image, str) or not image:
        w.fail("image", f"expected a relative file path, got {image!r:.80}")
    norm = posixpath.normpath(image.replace("\\", "/"))
    # checked on the text, so a folder the user links in on purpose still works
    if posixpath.isabs(norm) or os.path.isabs(image) or norm == ".." or norm.startswith("../") or norm == ".":
        w.fail("image", f"{image!r} must be a path inside the dataset folder, relative to it "
                        f"(no absolute path, no '..' out of it)")
    return norm


def _points(w: _Where, fld: str, v, n: int, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(v, list) or len(v) != n:
        w.fail(fld, f"expected a list of {n} [x, y, v] triples, got {v!r:.80}")
    xy = np.full((n, 2), np.nan)
    vis = np.zeros(n, dtype=np.int64)
    for i, p in enumerate(v):
        f = f"{fld}[{i}] ({names[i]})"
        if not isinstance(p, list) or len(p) != 3:
            w.fail(f, f"expected [x, y, v], got {p!r}")
        if p[2] not in (0, 1, 2):
            w.fail(f, f"visibility must be 0, 1 or 2, got {p[2]!r}")
        vis[i] = p[2]
        if vis[i] == 0 and (p[0] is None or p[1] is None):
            continue
        xy[i] = (_num(w, f, p[0]), _num(w, f, p[1]))
    return xy, vis


def validate_record(rec: Any, w: _Where, kind: str) -> dict:
    """Check one record and return its parsed fields (raises :class:`DatasetError`)."""
    if not isinstance(rec, dict):
        w.fail("<record>", f"expected a JSON object, got {type(rec).__name__}")
    need = REQUIRED + (("sequence", "frame") if kind == "sequences" else ())
    for k in need:
        if k not in rec:
            w.fail(k, "missing")
    out: dict[str, Any] = {"id": str(rec["id"]), "image": _inside_path(w, rec["image"])}
    size = rec["image_size"]
    if not isinstance(size, list) or len(size) != 2:
        w.fail("image_size", f"expected [width, height], got {size!r}")
    iw, ih = (_num(w, "image_size", s) for s in size)
    if iw < 1 or ih < 1:
        w.fail("image_size", f"must be positive, got {size!r}")
    out["image_size"] = (int(iw), int(ih))
    box = rec["box"]
    if not isinstance(box, list) or len(box) != 4:
        w.fail("box", f"expected [x, y, w, h], got {box!r}")
    x, y, bw, bh = (_num(w, "box", b) for b in box)
    if bw <= 0 or bh <= 0:
        w.fail("box", f"width and height must be positive, got {box!r}")
    if x < -0.5 or y < -0.5 or x + bw > iw + 0.5 or y + bh > ih + 0.5:
        w.fail("box", f"{box!r} lies outside the {int(iw)}x{int(ih)} image")
    out["box"] = (x, y, bw, bh)
    joints, jv = _points(w, "joints", rec["joints"], N_JOINTS, JOINTS)
    mx, my = BOX_MARGIN * bw, BOX_MARGIN * bh
    for i in np.flatnonzero(jv > 0):
        jx, jy = joints[i]
        if not (x - mx <= jx <= x + bw + mx and y - my <= jy <= y + bh + my):
            w.fail(f"joints[{i}] ({JOINTS[i]})", f"({jx:.1f}, {jy:.1f}) lies outside the box {list(box)}")
    out["joints"], out["joint_vis"] = joints, jv
    hands, hv = _points(w, "hands", rec["hands"], 2, HANDS)
    for fld, pts, names in (("joints", joints, JOINTS), ("hands", hands, HANDS)):
        for i in np.flatnonzero(np.isfinite(pts).all(1)):
            _on_image(w, f"{fld}[{i}] ({names[i]})", pts[i], iw, ih)
    out["hands"], out["hand_vis"] = hands, hv
    objs = rec["objects"]
    if not isinstance(objs, list) or len(objs) != 2:
        w.fail("objects", f"expected [right, left] object names, got {objs!r}")
    for i, o in enumerate(objs):
        if not isinstance(o, str) or o not in OBJECT_ID:
            w.fail(f"objects[{i}]", f"{o!r} is not one of {OBJECTS}")
    out["objects"] = tuple(OBJECT_ID[o] for o in objs)
    act = rec["activity"]
    if isinstance(act, bool) or act not in range(len(ACTIVITIES)):
        w.fail("activity", f"expected 0 (none), 1 (texting) or 2 (phone call), got {act!r}")
    out["activity"] = int(act)
    g = rec["gaze_target"]
    if g is None:
        out["gaze_target"] = (math.nan, math.nan)
    elif isinstance(g, list) and len(g) == 2:
        out["gaze_target"] = (_num(w, "gaze_target", g[0]), _num(w, "gaze_target", g[1]))
        _on_image(w, "gaze_target", out["gaze_target"], iw, ih)
    else:
        w.fail("gaze_target", f"expected [x, y] or null, got {g!r}")
    out["viewpoint"] = _num(w, "viewpoint", rec["viewpoint"]) % 360.0
    if rec["split"] not in SPLITS:
        w.fail("split", f"expected one of {SPLITS}, got {rec['split']!r}")
    out["split"] = rec["split"]
    if kind == "sequences":
        out["sequence"] = str(rec["sequence"])
        fr = rec["frame"]
        if isinstance(fr, bool) or not isinstance(fr, int) or fr < 0:
            w.fail("frame", f"expected a non-negative integer, got {fr!r}")
        out["frame"] = fr
    else:
        out["sequence"], out["frame"] = "", -1
    meta = rec.get("meta", {})
    if not isinstance(meta, dict):
        w.fail("meta", f"expected an object, got {meta!r}")
    out["meta"] = meta
    return out


def load_dataset(root: str | Path, check_images: bool = True) -> PedestrianSet:
    """Load and validate a dataset folder.

    Raises :class:`DatasetError` naming the file, the record (1-based line) and the field
    of the first problem found; with ``check_images`` every named image must exist.
    """
    root = Path(root)
    mpath = root / "manifest.json"
    if not mpath.is_file():
        raise DatasetError(f"{root}: no manifest.json: not a pedphone dataset folder (see data/README.md)")
    try:
        manifest = json.loads(mpath.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as e:
        raise DatasetError(f"{mpath}: not UTF-8 text ({e})") from None
    except ValueError as e:
        raise DatasetError(f"{mpath}: not valid JSON ({e})") from None
    if not isinstance(manifest, dict):
        raise DatasetError(f"{mpath}: expected a JSON object, got a {_json_type(manifest)}")
    if manifest.get("format") != FORMAT:
        raise DatasetError(f"{mpath}: field 'format' must be {FORMAT!r}, got {manifest.get('format')!r}")
    kind = manifest.get("kind")
    if kind not in KINDS:
        raise DatasetError(f"{mpath}: field 'kind' must be one of {KINDS}, got {kind!r}")
    rpath = root / "records.jsonl"
    if not rpath.is_file():
        raise DatasetError(f"{root}: records.jsonl is missing")
    fps = _manifest_sequences(mpath, manifest) if kind == "sequences" else {}
    parsed, seen, frames = [], {}, {}
    with open(rpath, "rb") as f:
        for line_no, raw in enumerate(f, 1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as e:
                raise DatasetError(f"{rpath}: record {line_no}: not UTF-8 text ({e})") from None
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except ValueError as e:
                raise DatasetError(f"{rpath}: record {line_no}: not valid JSON ({e})") from None
            w = _Where(rpath, line_no, rec.get("id") if isinstance(rec, dict) else None)
            p = validate_record(rec, w, kind)
            if p["id"] in seen:
                w.fail("id", f"duplicate of record {seen[p['id']]}")
            seen[p["id"]] = line_no
            if kind == "sequences":
                if p["sequence"] not in fps:
                    w.fail("sequence", f"{p['sequence']!r} is not listed (with its fps) in manifest.json")
                at = (p["sequence"], p["frame"])
                if at in frames:
                    w.fail("frame", f"frame {p['frame']} of sequence {p['sequence']!r} is already record {frames[at]}")
                frames[at] = line_no
            img = root / p["image"]    # validated: inside the folder
            if check_images and not img.is_file():
                w.fail("image", f"{img} does not exist")
            p["image_path"] = str(img)
            parsed.append(p)
    if not parsed:
        raise DatasetError(f"{rpath}: holds no records")

    def arr(key, dtype=None):
        return np.array([p[key] for p in parsed], dtype=dtype)

    return PedestrianSet(
        root=root, kind=kind, manifest=manifest,
        ids=arr("id", object).astype(str), image_paths=arr("image_path", object).astype(str),
        image_size=arr("image_size", np.int64), boxes=arr("box", np.float64),
        joints=np.stack([p["joints"] for p in parsed]), joint_vis=np.stack([p["joint_vis"] for p in parsed]),
        hands=np.stack([p["hands"] for p in parsed]), hand_vis=np.stack([p["hand_vis"] for p in parsed]),
        objects=arr("objects", np.int64), activity=arr("activity", np.int64),
        gaze_target=arr("gaze_target", np.float64), viewpoint=arr("viewpoint", np.float64),
        split=arr("split", object).astype(str), sequence=arr("sequence", object).astype(str),
        frame=arr("frame", np.int64), meta=[p["meta"] for p in parsed],
    )


def _json_type(v) -> str:
    return {list: "list", str: "string", int: "number", float: "number", bool: "boolean",
            type(None): "null", dict: "object"}.get(type(v), type(v).__name__)


def _check_fps(fps, fail) -> float:
    """A sequence's frame rate as a positive finite float (``fail(msg)`` raises otherwise)."""
    ok = not isinstance(fps, bool) and isinstance(fps, (int, float))
    try:
        ok = ok and math.isfinite(float(fps)) and float(fps) > 0
    except OverflowError:
        ok = False
    if not ok:
        fail(f"expected a positive number of frames per second, got {fps!r:.40}")
    return float(fps)


def _manifest_sequences(mpath: Path, manifest: dict) -> dict[str, float]:
    """Check a sequence manifest's ``sequences`` list; return sequence id -> fps."""
    seqs = manifest.get("sequences", [])
    if not isinstance(seqs, list):
        raise DatasetError(f"{mpath}: field 'sequences': expected a list of "
                           f"{{\"id\", \"fps\", \"split\"}} objects, got a {_json_type(seqs)}")
    out: dict[str, float] = {}
    for i, sq in enumerate(seqs):
        where = f"{mpath}: field 'sequences[{i}]"
        if not isinstance(sq, dict):
            raise DatasetError(f"{where}': expected an object {{\"id\": ..., \"fps\": ...}}, got {sq!r:.60}")
        sid = sq.get("id")
        if not isinstance(sid, str) or not sid:
            raise DatasetError(f"{where}.id': expected a sequence id (a string), got {sid!r:.60}")
        if sid in out:
            raise DatasetError(f"{where}.id': sequence {sid!r} is listed twice")

        def fail(msg, where=where):
            raise DatasetError(f"{where}.fps': {msg}")

        out[sid] = _check_fps(sq.get("fps"), fail)
    return out


# ------------------------------------------------------------------------------- writing
def _r(v: float, nd: int = 2):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else round(float(v), nd)


def make_record(*, id: str, image: str, image_size, box, joints, joint_vis, hands, hand_vis,
                objects, activity: int, gaze_target, viewpoint: float, split: str,
                sequence: str | None = None, frame: int | None = None, meta: dict | None = None) -> dict:
    """Build a record dict from arrays (joints (8, 2), hands (2, 2), objects as ints or names)."""
    rec = {
        "id": id, "image": image, "image_size": [int(image_size[0]), int(image_size[1])],
        "box": [_r(b) for b in box],
        "joints": [[_r(x), _r(y), int(v)] for (x, y), v in zip(np.asarray(joints, float), joint_vis)],
        "hands": [[_r(x), _r(y), int(v)] for (x, y), v in zip(np.asarray(hands, float), hand_vis)],
        "objects": [o if isinstance(o, str) else OBJECTS[int(o)] for o in objects],
        "activity": int(activity),
        "gaze_target": None if gaze_target is None or np.any(np.isnan(np.asarray(gaze_target, float)))
        else [_r(gaze_target[0]), _r(gaze_target[1])],
        "viewpoint": _r(viewpoint, 1), "split": split,
    }
    if sequence is not None:
        rec["sequence"], rec["frame"] = sequence, int(frame)
    if meta:
        rec["meta"] = meta
    return rec


class DatasetWriter:
    """Write a dataset folder atomically.

    Records and images go to a hidden staging folder beside ``root``; on a clean exit the
    staging folder replaces ``root`` in one rename, so an interrupted write never damages
    an existing dataset.  Each record is validated as it is added::

        with DatasetWriter(root, kind="singles", manifest={"seed": 0}) as w:
            w.add(record, rgb_image)            # or w.add(record, encoded_bytes)

    An existing ``root`` is replaced only when it is empty or a dataset folder (a manifest,
    records and images, nothing else); a writer with a ``manifest["generator"]`` (the
    synthetic corpora, the street scene) replaces only a dataset the same generator wrote,
    unless ``overwrite``.  Anything else raises :class:`DatasetError` before any work.
    """

    def __init__(self, root: str | Path, kind: str = "singles", manifest: dict | None = None,
                 overwrite: bool = False):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        self.root = Path(root)
        self.kind = kind
        self.manifest = {"format": FORMAT, "kind": kind, **(manifest or {})}
        check_replaceable(self.root, self.manifest.get("generator"), overwrite)
        self.stage: Path | None = None
        self.lines: list[str] = []
        self._ids: set[str] = set()

    def __enter__(self) -> "DatasetWriter":
        self.root.parent.mkdir(parents=True, exist_ok=True)
        # a staging folder of our own: nothing that is not ours is ever removed
        self.stage = Path(tempfile.mkdtemp(prefix=f".{self.root.name}.", suffix=".partial", dir=self.root.parent))
        (self.stage / "images").mkdir()
        return self

    def add(self, record: dict, image: np.ndarray | bytes | None = None, quality: int = 92) -> None:
        w = _Where(Path("<new record>"), len(self.lines) + 1, record.get("id"))
        parsed = validate_record(record, w, self.kind)
        if record["id"] in self._ids:
            w.fail("id", "duplicate id")
        self._ids.add(record["id"])
        if image is not None:
            ext = os.path.splitext(record["image"])[1] or ".jpg"
            data = image if isinstance(image, bytes) else encode_image(image, ext, quality)
            dst = self.stage / parsed["image"]    # validated: inside the folder
            dst.parent.mkdir(parents=True, exist_ok=True)
            dst.write_bytes(data)
        self.lines.append(json.dumps(record, sort_keys=True, separators=(",", ":")))

    def add_sequence(self, sequence_id: str, fps: float, split: str, **extra) -> None:
        def fail(msg):
            raise DatasetError(f"sequence {sequence_id!r}: fps: {msg}")

        fps = _check_fps(fps, fail)
        self.manifest.setdefault("sequences", []).append(
            {"id": sequence_id, "fps": float(fps), "split": split, **extra})

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            return
        self.manifest["n_records"] = len(self.lines)
        write_text(self.stage / "records.jsonl", "\n".join(self.lines) + "\n")
        write_json(self.stage / "manifest.json", self.manifest)
        old = None
        if self.root.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.root.name}.", suffix=".old", dir=self.root.parent))
            os.replace(self.root, old)
        os.replace(self.stage, self.root)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


DATASET_ENTRIES = {"manifest.json", "records.jsonl", "images"}


def check_replaceable(root: Path, generator: str | None = None, overwrite: bool = False) -> None:
    """Raise :class:`DatasetError` unless writing a dataset at ``root`` loses nothing but an
    earlier dataset: ``root`` is absent or empty, or a dataset folder (only
    :data:`DATASET_ENTRIES`); with a ``generator``, one whose manifest names the same
    generator, or any with ``overwrite``."""
    root = Path(root)
    if not root.exists():
        return
    if not root.is_dir():
        raise DatasetError(f"{root} is a file, not a dataset folder; nothing was written")
    names = {p.name for p in root.iterdir()}
    if not names:
        return
    if not names <= DATASET_ENTRIES or "manifest.json" not in names:
        shown = ", ".join(sorted(names - DATASET_ENTRIES)[:5]) or "no manifest.json"
        raise DatasetError(f"{root} exists and is not a dataset folder ({shown}); choose a new or empty folder "
                           "(nothing was written)")
    try:
        made_by = json.loads((root / "manifest.json").read_text()).get("generator")
    except (OSError, ValueError, AttributeError):
        made_by = None
    if generator is not None and not overwrite and made_by != generator:
        raise DatasetError(f"{root} already holds a dataset{f' ({made_by})' if made_by else ''} that this writer "
                           "did not generate; choose a new folder, or pass overwrite=True to replace it")


def iter_records(root: str | Path) -> Iterable[dict]:
    """Raw record dicts of a dataset, in file order (no validation)."""
    with open(Path(root) / "records.jsonl") as f:
        for line in f:
            if line.strip():
                yield json.loads(line)
