"""The CPM checkpoint file: the network's configuration and weights with the settings,
training history and data key they were trained with.

The file holds tensors and plain values only and is read and written by
:mod:`pedphone_lib.checkpoints` (``weights_only=True``: a file holding any other object is
refused unread)."""
from __future__ import annotations

from pathlib import Path

from .. import checkpoints
from .cpm import CPM, build

CHECKPOINT_FORMAT = "pedphone-cpm/1"


def read_checkpoint(path: str | Path) -> tuple[CPM, dict, dict | None, str | None]:
    """(model on CPU, settings, history, key) of a checkpoint written by :func:`write_checkpoint`
    (read by :func:`pedphone_lib.checkpoints.read`)."""
    ck = checkpoints.read(path, CHECKPOINT_FORMAT, "pose checkpoint")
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
    return checkpoints.write(path, {"format": CHECKPOINT_FORMAT, "config": dict(model.config),
                                    "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
                                    "settings": settings, "history": history, "key": key, **meta})
