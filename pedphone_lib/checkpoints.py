"""Network checkpoints: one reader, one writer and one train-or-load rule for every network
the workbook trains (the pose network, the gaze network).

A checkpoint is a dict of tensors and plain values (dicts, lists, tuples, strings, numbers)
with a ``format`` tag and the ``key`` of what it was trained from (:mod:`pedphone_lib.keys`).
It is read with ``torch.load(weights_only=True)``, so a file holding any other object, which
unpickling could turn into running code, is refused unread; :func:`write` turns numpy values
and paths into plain ones so that what it writes always reads back.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import torch

from .io import plain, save_torch


def write(path: str | Path, obj: dict) -> Path:
    """Write the checkpoint ``obj`` atomically (tensors as they are, every other value plain)."""
    return save_torch(path, plain(obj))


def read(path: str | Path, fmt: str, what: str) -> dict:
    """The checkpoint dict at ``path`` whose ``format`` is ``fmt``; ``FileNotFoundError`` when
    there is none, ``ValueError`` naming ``path`` and ``what`` when it is unreadable, holds
    objects other than tensors and plain values, or has another format."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many kinds here
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"{what} {path} is unreadable or holds objects other than tensors and plain values "
                         f"(written by an older version, or not a pedphone checkpoint): {first}") from None
    if not isinstance(ck, dict) or ck.get("format") != fmt:
        raise ValueError(f"{path} is not a pedphone {what} (format {fmt})")
    return ck


def train_or_load(path: str | Path, key: str, load: Callable, stored_key: Callable, train: Callable,
                  save: Callable, force: bool = False, log=print):
    """``(model, reused)``: the model ``load(path)`` reads when its ``stored_key(model)``
    equals ``key``; otherwise ``train()``'s, saved with ``save(model, path)`` (atomically).

    A checkpoint that cannot be read (``ValueError``) is trained again, saying why; so is one
    made from other inputs or settings.  ``force`` trains whatever is there."""
    path = Path(path)
    if path.is_file() and not force:
        try:
            model = load(path)
        except ValueError as e:
            log(f"{path.name}: {e}; training it again")
        else:
            if stored_key(model) == key:
                log(f"{path.name}: inputs and settings unchanged, reusing it")
                return model, True
            log(f"{path.name}: data or settings changed since it was trained; training it again")
    model = train()
    save(model, path)
    return model, False
