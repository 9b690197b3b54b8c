"""Hostile files for the tests that check that no file the workbook reads can run code."""
from __future__ import annotations

import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from pedphone_lib.apply.bundle import sha256_file


class Payload:
    """Unpickling this creates the file ``Payload.marker``: what a hostile file would do."""

    marker: Path | None = None

    def __reduce__(self):
        return (open, (str(Payload.marker), "w"))


def swap_npz_member(src: Path, dst: Path, member: str) -> Path:
    """Copy the .npz ``src`` to ``dst`` with ``member`` replaced by an object array whose
    pickle holds a :class:`Payload` (the one-value swap)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(buf, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name == member:
                m = io.BytesIO()
                np.save(m, np.array([Payload()], dtype=object), allow_pickle=True)
                data = m.getvalue()
            zout.writestr(name, data)
    Path(dst).write_bytes(buf.getvalue())
    return Path(dst)


def copy_bundle(bundle: dict, tmp_path: Path, name: str = "M") -> Path:
    """A copy of a fitted bundle's folder (``bundle["path"]``) to tamper with."""
    dst = tmp_path / name
    shutil.copytree(bundle["path"], dst)
    return dst


def reseal(path: Path, name: str) -> None:
    """Update the manifest's sha256 of ``name``, as someone handing over a bundle would."""
    man = json.loads((path / "manifest.json").read_text())
    man["files"][name] = sha256_file(path / name)
    (path / "manifest.json").write_text(json.dumps(man))


def edit_manifest(path: Path, fn) -> None:
    """Apply ``fn`` to the bundle's manifest (a dict) and write it back."""
    man = json.loads((path / "manifest.json").read_text())
    fn(man)
    (path / "manifest.json").write_text(json.dumps(man))
