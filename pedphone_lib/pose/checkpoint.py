"""The CPM checkpoint file: the network's configuration and weights with the settings,
training history and data key they were trained with.

The file holds tensors and plain values only (dicts, lists, tuples, strings, numbers), so
it is read with ``torch.load(weights_only=True)``: a file holding any other object, which
unpickling could turn into running code, is refused unread."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..io import save_torch
from .cpm import CPM, build

CHECKPOINT_FORMAT = "pedphone-cpm/1"


def read_checkpoint(path: str | Path) -> tuple[CPM, dict, dict | None, str | None]:
    """(model on CPU, settings, history, key) of a checkpoint written by :func:`write_checkpoint`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"pose checkpoint {path} does not exist")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - torch raises many kinds here
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"pose checkpoint {path} is unreadable or holds objects other than tensors and plain "
                         f"values (written by an older version, or not a pedphone checkpoint): {first}") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a pedphone CPM checkpoint (format {CHECKPOINT_FORMAT})")
    try:
        model = build(ck["config"])
        model.load_state_dict(ck["state_dict"])
        # the stored network fixes the architecture: a setting added since (with a new
        # default) must describe this network, not the new default, or fine-tuning it fails
        settings = dict(ck["settings"], context_pool=ck["config"].get("pool", "mean"))
    except (KeyError, TypeError, ValueError, AttributeError, RuntimeError) as e:
        raise ValueError(f"pose checkpoint {path} has bad contents ({type(e).__name__}: {e})") from None
    return model, settings, ck.get("history"), ck.get("key")


def write_checkpoint(path: str | Path, model: CPM, settings: dict, history: dict, key: str | None,
                     **meta) -> Path:
    """Write the model, settings, history and ``key`` (the data+settings hash) atomically."""
    ck = {"format": CHECKPOINT_FORMAT, "config": plain(dict(model.config)),
          "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
          "settings": plain(settings), "history": plain(history), "key": key, **plain(meta)}
    return save_torch(path, ck)


def plain(obj):
    """``obj`` with numpy values and paths turned into Python ones, so that the checkpoint
    loads with ``weights_only=True`` (tuples stay tuples: settings compare with them)."""
    if isinstance(obj, dict):
        return {plain(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(plain(v) for v in obj)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(plain(v) for v in obj)
    return obj
