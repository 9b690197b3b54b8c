"""What ``predict`` reads: the inputs (images, videos, folders, dataset and scene folders) and
person boxes (JSON or CSV), each value checked with the file, record and box named, and the
check that a box can be classified in its image."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..data.schema import DatasetError, load_dataset

IMAGE_EXT = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}
VIDEO_EXT = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".webm"}
# The smallest person box (w, h) px classified: below it the pose crop and the hand windows
# (a fraction of the box height) hold too few pixels to mean anything.
MIN_BOX_PX = (4.0, 16.0)
# How far (px) a given box may reach past the image's border (1-based box conventions).
BOX_TOLERANCE_PX = 1.0


class PredictError(ValueError):
    """A bad input or output argument of ``predict``; the message names it."""


class InputError(PredictError):
    """One input cannot be used (the run skips it and goes on); the message names it."""


def plain_number(v) -> str:
    """A number as people write it (no numpy repr, no trailing zeros)."""
    return f"{float(v):g}"


def _box_text(b) -> str:
    return "[" + ", ".join(plain_number(v) for v in b) + "]"


def expand_inputs(inputs) -> tuple[list[tuple[str, Path, dict]], dict[str, str]]:
    """((kind, path, extra) per file to process, {input: reason} of folders that cannot be
    read): kind "image" or "video"; a dataset folder gives its images with
    ``extra["boxes"]``.  Raises :class:`PredictError` for a path that does not exist."""
    out, bad = [], {}
    for raw in inputs:
        p = Path(raw)
        if not p.exists():
            raise PredictError(f"input {raw}: no such file or folder")
        if not p.is_dir():
            out.append(("video" if p.suffix.lower() in VIDEO_EXT else "image", p, {}))
            continue
        try:
            if (p / "scene.json").is_file():
                meta = json.loads((p / "scene.json").read_text())
                if not isinstance(meta, dict) or not isinstance(meta.get("video"), str) or \
                        Path(meta["video"]).name != meta["video"]:
                    raise InputError(f"{p / 'scene.json'}: field 'video' must name a file in the folder")
                out.append(("video", p / meta["video"], {}))
            elif (p / "manifest.json").is_file() and (p / "records.jsonl").is_file():
                ds = load_dataset(p)
                by_image: dict[str, list] = {}
                for path, box in zip(ds.image_paths, ds.boxes):
                    by_image.setdefault(path, []).append(box)
                out += [("image", Path(k), {"boxes": np.array(v)}) for k, v in by_image.items()]
            else:
                for f in sorted(p.iterdir()):
                    ext = f.suffix.lower()
                    if f.is_file() and ext in IMAGE_EXT | VIDEO_EXT and not f.stem.endswith("_annotated"):
                        out.append(("video" if ext in VIDEO_EXT else "image", f, {}))
        except (OSError, ValueError, UnicodeDecodeError, DatasetError) as e:
            bad[str(p)] = str(e)
    return out, bad


def _decode_text(path: Path) -> str:
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise PredictError(f"--boxes {path}: not UTF-8 text (byte {e.start} cannot be decoded)") from None


def _as_boxes(v, where: str) -> np.ndarray:
    """(N, 4) float boxes from a JSON value: a list of [x, y, w, h] lists of numbers."""
    if not isinstance(v, list) or not all(isinstance(b, list) for b in v):
        raise PredictError(f"{where}: expected a list of [x, y, w, h] boxes, got {json.dumps(v)[:60]}")
    for i, b in enumerate(v, 1):
        if len(b) != 4 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in b):
            raise PredictError(f"{where}: box {i} must be 4 numbers [x, y, w, h], got {json.dumps(b)[:60]}")
    return np.asarray(v, float).reshape(-1, 4)


def _check_box_values(a: np.ndarray, where: str) -> None:
    for i, b in enumerate(a, 1):
        if not np.isfinite(b).all():
            raise PredictError(f"{where}: box {i} {_box_text(b)} holds a value that is not a finite number")
        if b[2] <= 0 or b[3] <= 0:
            raise PredictError(f"{where}: box {i} {_box_text(b)}: boxes must be [x, y, w, h] with positive size")


def read_boxes(path) -> dict:
    """Boxes per file (and frame) from JSON or CSV.

    JSON: ``{"file name": [[x, y, w, h], ...]}`` for images, ``{"file name": {"frame": [[...], ...]}}``
    for videos.  CSV: header ``file,frame,x,y,w,h`` (frame empty for images).  File names
    match the input's name or its full path.  Returns {name: array (N, 4)} or
    {name: {frame: array}}.  Every value is checked here (numbers, finite, positive size);
    whether a box lies within its image is checked per input.
    """
    path = Path(path)
    if not path.is_file():
        raise PredictError(f"--boxes {path}: no such file")
    text = _decode_text(path)
    out: dict = {}
    if path.suffix.lower() == ".csv":
        rows = list(csv.DictReader(text.splitlines()))
        need = ("file", "x", "y", "w", "h")
        if not rows or not set(need) <= set(rows[0]):
            raise PredictError(f"--boxes {path}: expected a header with {sorted(set(need) | {'frame'})}")
        per: dict = {}
        for i, r in enumerate(rows, 2):
            lack = [k for k in need if r.get(k) is None or not str(r[k]).strip()]
            if lack:
                raise PredictError(f"--boxes {path}: line {i}: no value for {', '.join(lack)}")
            try:
                b = [float(r[k]) for k in ("x", "y", "w", "h")]
            except ValueError:
                raise PredictError(f"--boxes {path}: line {i}: x, y, w, h must be numbers") from None
            fr = (r.get("frame") or "").strip()
            _check_box_values(np.array([b]), f"--boxes {path}: line {i}")
            if fr:
                if not fr.isdigit():
                    raise PredictError(f"--boxes {path}: line {i}: frame {fr!r} must be a whole number >= 0")
                kind = "video"
            else:
                kind = "image"
            if per.setdefault(r["file"], kind) != kind:
                raise PredictError(f"--boxes {path}: line {i}: {r['file']!r} has rows with and without a frame")
            if fr:
                out.setdefault(r["file"], {}).setdefault(int(fr), []).append(b)
            else:
                out.setdefault(r["file"], []).append(b)
        return {k: ({f: np.asarray(b, float).reshape(-1, 4) for f, b in v.items()} if isinstance(v, dict)
                    else np.asarray(v, float).reshape(-1, 4)) for k, v in out.items()}
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise PredictError(f"--boxes {path}: not valid JSON ({e})") from None
    if not isinstance(raw, dict):
        raise PredictError(f"--boxes {path}: expected an object mapping file names to boxes")
    for k, v in raw.items():
        where = f"--boxes {path}: {k!r}"
        if isinstance(v, dict):
            frames = {}
            for f, b in v.items():
                if not str(f).isdigit():
                    raise PredictError(f"{where}: frame {f!r} must be a whole number >= 0")
                frames[int(f)] = _as_boxes(b, f"{where} frame {f}")
                _check_box_values(frames[int(f)], f"{where} frame {f}")
            out[k] = frames
        else:
            out[k] = _as_boxes(v, where)
            _check_box_values(out[k], where)
    return out


def check_boxes(boxes, width: int, height: int, where: str) -> np.ndarray:
    """``boxes`` (N, 4) if every one is finite, at least :data:`MIN_BOX_PX` and within the
    ``width`` x ``height`` image (to :data:`BOX_TOLERANCE_PX`); else :class:`InputError`
    naming ``where``, the box and the rule."""
    b = np.asarray(boxes, float).reshape(-1, 4)
    tol = BOX_TOLERANCE_PX
    for i, (x, y, w, h) in enumerate(b, 1):
        desc = f"{where}: box {i} {_box_text((x, y, w, h))}"
        if not np.isfinite([x, y, w, h]).all():
            raise InputError(f"{desc} holds a value that is not a finite number")
        if w < MIN_BOX_PX[0] or h < MIN_BOX_PX[1]:
            mw, mh = (plain_number(v) for v in MIN_BOX_PX)
            raise InputError(f"{desc} is smaller than {mw} x {mh} px, too small to classify")
        if x < -tol or y < -tol or x + w > width + tol or y + h > height + tol:
            raise InputError(f"{desc} is not within the {width} x {height} px image")
    return b


def boxes_for(boxes: dict | None, path: Path):
    if not boxes:
        return None
    for key in (str(path), path.name):
        if key in boxes:
            return boxes[key]
    return None
