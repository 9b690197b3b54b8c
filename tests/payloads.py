"""Hostile files for the tests that check that no file the workbook reads can run code."""
from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np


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
