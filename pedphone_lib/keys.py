"""Content keys: the hashes a cache or an artefact stores of what it was made from, so a
reader can tell whether its inputs are still the same (one recipe per kind of input).

- :func:`json_key` -- settings, fingerprints and other JSON-able values (sorted JSON);
- :func:`array_key` -- numeric arrays (NaN-aware);
- :func:`dataset_key` -- the pedestrians of a dataset: ids, chosen fields and the image files;
- :func:`images_key` -- decoded images, when only the arrays are at hand;
- :func:`photo_key` -- one photo, given as a file or as an array;
- :func:`code_key` -- the source of the workbook's modules that compute a cached result.

Keys are hex strings, 16 characters unless ``length`` says otherwise.
"""
from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import Sequence

import numpy as np

# A stand-in for NaN in keyed arrays: no coordinate or score of the workbook takes it.
NAN_STAND_IN = -1e9


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, (set, frozenset)):
        return sorted(o)
    return str(o)


def json_key(obj, length: int = 16) -> str:
    """Key of a JSON-able value (dicts in sorted order; arrays as lists, other objects as text)."""
    txt = json.dumps(obj, sort_keys=True, default=_json_default)
    return hashlib.sha256(txt.encode()).hexdigest()[:length]


def _update_array(h, a) -> None:
    a = np.asarray(a)
    if a.dtype.kind in "OUS":
        h.update("\n".join(a.astype(str).ravel()).encode() + b"\0")
    else:
        h.update(np.ascontiguousarray(np.nan_to_num(a.astype(np.float64), nan=NAN_STAND_IN)).tobytes())


def array_key(*arrays, length: int = 16) -> str:
    """Key of numeric (or text) arrays: their values as float64, NaN as :data:`NAN_STAND_IN`."""
    h = hashlib.sha256()
    for a in arrays:
        _update_array(h, a)
    return h.hexdigest()[:length]


def file_digest(path: str | Path) -> bytes:
    """sha256 digest of a file's bytes, read in blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.digest()


def dataset_key(ps, fields: Sequence[str] = ("boxes", "joints", "joint_vis"), rows=None, images: bool = True,
                length: int = 16) -> str:
    """Key of a dataset's pedestrians (a ``PedestrianSet`` or anything with its arrays): the
    ids, the arrays ``fields`` (NaN-aware) and, with ``images``, the bytes of every distinct
    image file, for the rows ``rows`` (default all)."""
    idx = np.arange(len(ps.ids)) if rows is None else np.asarray(rows)
    h = hashlib.sha256()
    h.update("\n".join(np.asarray(ps.ids)[idx].astype(str)).encode())
    for name in fields:
        a = np.asarray(getattr(ps, name))[idx]
        if a.dtype.kind in "OUS":
            _update_array(h, a)
        else:
            h.update(np.ascontiguousarray(np.nan_to_num(a.astype(np.float64), nan=NAN_STAND_IN)).tobytes())
    if images:
        for p in dict.fromkeys(np.asarray(ps.image_paths)[idx].astype(str)):
            h.update(file_digest(p))
    return h.hexdigest()[:length]


def images_key(images: Sequence[np.ndarray], length: int = 16) -> str:
    """Key of decoded images: their shapes, dtypes and pixels."""
    h = hashlib.sha256()
    for im in images:
        a = np.ascontiguousarray(im)
        h.update(f"{a.shape}{a.dtype}".encode())
        h.update(hashlib.sha256(a.tobytes()).digest())
    return h.hexdigest()[:length]


def photo_key(image: np.ndarray | str | Path, length: int = 16) -> str:
    """Key of one photo: the file's bytes for a path, the shape, dtype and pixels for an array.
    Raises ``FileNotFoundError`` for a path that is not a file."""
    h = hashlib.sha256()
    if isinstance(image, (str, Path)):
        path = Path(image)
        if not path.is_file():
            raise FileNotFoundError(f"image {path} does not exist")
        h.update(b"file\0" + path.read_bytes())
    else:
        a = np.ascontiguousarray(image)
        h.update(f"array{a.shape}{a.dtype}\0".encode() + a.tobytes())
    return h.hexdigest()[:length]


PACKAGE_ROOT = Path(__file__).resolve().parent


def source_key(root: str | Path, parts: Sequence[str], length: int = 16) -> str:
    """Key of the Python source under ``root`` named by ``parts`` (dotted names relative to
    ``root``: a folder, every ``.py`` file below it, or a module without its ``.py``): each
    file's relative path and its text with line endings made ``\\n``, so that a checkout
    on Windows keys as one on Linux.  Raises ``ValueError`` for a name that is neither."""
    root = Path(root)
    h = hashlib.sha256()
    for part in sorted(set(parts)):
        base = root.joinpath(*part.split("."))
        files = sorted(base.rglob("*.py")) if base.is_dir() else [base.with_suffix(".py")]
        if not files or not files[0].is_file():
            raise ValueError(f"code key: {part!r} is neither a module nor a folder of modules under {root}")
        for f in files:
            h.update(f.relative_to(root).as_posix().encode() + b"\0")
            h.update(f.read_bytes().replace(b"\r\n", b"\n") + b"\0")
    return h.hexdigest()[:length]


@functools.lru_cache(maxsize=None)
def code_key(*parts: str) -> str:
    """:func:`source_key` of the workbook's own modules (``"hands"``, ``"realphoto.landmark_cues"``,
    ...), read once per process.  A cache keyed by it is recomputed after an edit of the code
    that computed it, not only after a change of its inputs."""
    return source_key(PACKAGE_ROOT, parts)
