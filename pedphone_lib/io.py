"""Atomic writers for every file the workbook produces.

A result is first written to a temporary file in the destination folder and then
renamed over the target, so an interrupted run never leaves a half-written file where
a good one used to be.
"""
from __future__ import annotations

import contextlib
import csv
import io as _io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    # mkstemp creates 0600 files; give results the usual permissions (0666 less umask).
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes(path: Path | str, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: Path | str, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: Path | str, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"cannot write {type(o).__name__} as JSON")


def plain(obj, digits: int | None = None):
    """``obj`` with numpy scalars and arrays turned into Python numbers and lists, paths into
    text and sets into sorted lists: what a file of plain values (JSON, a weights-only
    checkpoint) can hold, and how a notebook prints a result.

    Dicts, lists and tuples are converted item by item (tuples stay tuples; a printed dict
    then reads ``{'none': 0.91}``, not ``{'none': np.float64(0.91)}``); floats are rounded to
    ``digits`` when given.
    """
    if isinstance(obj, dict):
        return {plain(k): plain(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(plain(v, digits) for v in obj)
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist(), digits)
    if isinstance(obj, (set, frozenset)):
        return sorted(plain(v, digits) for v in obj)
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, np.generic):
        obj = obj.item()
    if digits is not None and isinstance(obj, float):
        return round(obj, digits)
    return obj


def save_npz(path: Path | str, **arrays) -> Path:
    """Save arrays as a compressed .npz, byte-for-byte deterministic.

    ``numpy.savez_compressed`` stamps each member with the current time; here members
    carry a fixed date and are written in sorted order, so equal arrays give equal files.
    """
    buf = _io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            member = _io.BytesIO()
            np.lib.format.write_array(member, np.asarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, member.getvalue())
    return write_bytes(path, buf.getvalue())


def load_npz(path: Path | str) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


STATE_META = "meta_json"


class StateFileError(ValueError):
    """A state file (:func:`save_state`) cannot be read: damaged, a pickle, or another format."""


def save_state(path: Path | str, meta: dict, arrays: dict) -> Path:
    """A fitted model as one .npz without pickles: plain-valued ``meta`` (JSON, stored as the
    text member ``meta_json``) beside numeric or text ``arrays``.  Readable by
    :func:`load_state` and by nothing that could run code."""
    if STATE_META in arrays:
        raise ValueError(f"save_state: {STATE_META!r} is reserved for the metadata")
    text = json.dumps(meta, sort_keys=True, default=_json_default, allow_nan=True)
    for name, a in arrays.items():
        if np.asarray(a).dtype.hasobject:
            raise TypeError(f"save_state: array {name!r} holds Python objects; only numbers and text can be stored")
    return save_npz(path, **{STATE_META: np.array(text)}, **arrays)


def load_state(path: Path | str, fmt: str, what: str) -> tuple[dict, dict[str, np.ndarray]]:
    """(meta, arrays) of a file written by :func:`save_state` whose ``meta["format"]`` is ``fmt``.

    Raises :class:`StateFileError` naming ``path`` for a missing, truncated or damaged file,
    a pickle (never unpickled: ``allow_pickle=False``), or a file of another format."""
    path = Path(path)
    if not path.is_file():
        raise StateFileError(f"{what} {path} does not exist")
    try:
        arrays = load_npz(path)
    except Exception as e:  # noqa: BLE001 -- zipfile, zlib, numpy and pickle refusals alike
        head = path.read_bytes()[:2]
        kind = "a pickle, which this version never reads" if head[:1] == b"\x80" else f"{type(e).__name__}: {e}"
        raise StateFileError(f"{path}: not a readable {what} file ({kind})") from None
    if STATE_META not in arrays or arrays[STATE_META].dtype.kind != "U" or arrays[STATE_META].ndim != 0:
        raise StateFileError(f"{path}: not a {what} file (no {STATE_META} member)")
    try:
        meta = json.loads(str(arrays.pop(STATE_META)))
    except json.JSONDecodeError as e:
        raise StateFileError(f"{path}: the {what} file's metadata is not valid JSON ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise StateFileError(f"{path}: format {got!r}, expected {fmt!r}")
    return meta, arrays


def stored_key(arrays: dict, name: str = "key") -> str | None:
    """The string an artefact stores under ``name`` (None when it stores none)."""
    return str(arrays[name]) if name in arrays else None


def read_npz_cache(path: Path | str, key: str | None = None) -> dict[str, np.ndarray] | None:
    """The arrays of the cache file ``path`` when it can be used, else None.

    None when the file is missing, damaged (empty, truncated, not an .npz: every member is
    read here, so a half-readable file is never half-used) or, with ``key``, when the
    ``key`` it stores differs (it was made from other inputs).  The caller rebuilds it.
    """
    path = Path(path)
    if not path.is_file():
        return None
    try:
        arrays = load_npz(path)
    except Exception:  # noqa: BLE001 -- zipfile, zlib, numpy and EOF errors alike mean "rebuild"
        return None
    if key is not None and stored_key(arrays) != key:
        return None
    return arrays


class OutputDirError(ValueError):
    """An output folder cannot be used: a file is in its place or it is not writable."""


def check_output_dir(path: Path | str, what: str = "output folder") -> Path:
    """Check that ``path`` is, or can be created as, a writable folder, creating nothing.

    Commands call this before their work, so a bad ``--out`` fails in a second instead of
    after the work with the results lost.  Raises :class:`OutputDirError`.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputDirError(f"{what} {path} is a file, not a folder")
    probe = path
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputDirError(f"{what} {path}: cannot create a folder there, {probe} is a file")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputDirError(f"{what} {path}: {probe} is not writable")
    return path


def check_owned_output_dir(path: Path | str, what: str, written_by_us, overwrite: bool = False, inputs=(),
                           what_it_holds: str = "an earlier result") -> Path:
    """:func:`check_output_dir`, and the folder is one a command may fill without losing
    anything it did not write: it does not exist, is empty, or holds only entries that
    ``written_by_us(name)`` accepts (an earlier output of the same command), which is
    replaced only with ``overwrite``.  It is not one of ``inputs``, inside one, or a folder
    holding one.  Raises :class:`OutputDirError` naming the folder and what is wrong."""
    path = check_output_dir(path, what)
    real = Path(os.path.realpath(path))
    for inp in inputs:
        r = Path(os.path.realpath(inp))
        if real == r or r in real.parents:
            raise OutputDirError(f"{what} {path} is {'the input' if real == r else 'inside the input'} {inp}; "
                                 "choose a folder outside the inputs")
        if real in r.parents:
            raise OutputDirError(f"{what} {path} holds the input {inp}; choose a folder outside the inputs")
    if path.is_dir():
        names = sorted(p.name for p in path.iterdir())
        foreign = [n for n in names if not written_by_us(n)]
        if foreign:
            shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
            raise OutputDirError(f"{what} {path} is not empty and is not {what_it_holds}: it holds {shown}; "
                                 "choose a new or empty folder (nothing was written)")
        if names and not overwrite:
            raise OutputDirError(f"{what} {path} already holds {what_it_holds}; add --overwrite to replace it "
                                 "(nothing was written)")
    return path


def save_torch(path: Path | str, obj) -> Path:
    import torch  # here, not at the top: every module imports io, few write tensors

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return Path(path)


def _fmt(v, digits: int) -> str:
    if isinstance(v, (float, np.floating)):
        if np.isnan(v):
            return ""
        return f"{v:.{digits}f}"
    return str(v)


def write_table(
    name: str,
    rows: Sequence[Sequence],
    columns: Sequence[str],
    tables_dir: Path | str,
    digits: int = 3,
    title: str | None = None,
    note: str | None = None,
) -> tuple[Path, Path]:
    """Write ``<tables_dir>/<name>.csv`` and ``<name>.md`` from a list of rows.

    The CSV holds full precision; the Markdown rounds to ``digits`` and may carry a
    title line and a note under the table.
    """
    tables_dir = Path(tables_dir)
    rows = [list(r) for r in rows]
    for i, r in enumerate(rows):
        if len(r) != len(columns):
            raise ValueError(f"table {name}: row {i} has {len(r)} values for {len(columns)} columns")
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else v for v in r])
    csv_path = write_text(tables_dir / f"{name}.csv", buf.getvalue())
    md_path = write_text(tables_dir / f"{name}.md", markdown_table(rows, columns, digits, title, note))
    return csv_path, md_path


def markdown_table(rows: Sequence[Sequence], columns: Sequence[str], digits: int = 3, title: str | None = None,
                   note: str | None = None) -> str:
    """The Markdown of :func:`write_table`: an optional bold title, the table rounded to
    ``digits`` (NaN as an empty cell) and an optional note under it."""
    md = []
    if title:
        md += [f"**{title}**", ""]
    md.append("| " + " | ".join(columns) + " |")
    md.append("|" + "|".join("---" for _ in columns) + "|")
    for r in rows:
        md.append("| " + " | ".join(_fmt(v, digits) for v in r) + " |")
    if note:
        md += ["", note]
    return "\n".join(md) + "\n"


def read_table(path: Path | str) -> tuple[list[str], list[list[str]]]:
    """Read a CSV written by :func:`write_table`: (columns, rows of strings)."""
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    return r[0], r[1:]


def save_figure(fig, path: Path | str, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG, atomically, with no timestamp metadata."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png", metadata={"Software": None})
    return path
