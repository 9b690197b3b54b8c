"""The CPM checkpoint file: the network's configuration and weights with the settings,
training history and data key they were trained with."""
from __future__ import annotations

from pathlib import Path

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
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # noqa: BLE001 - torch raises many kinds here
        raise ValueError(f"pose checkpoint {path} is unreadable: {e}") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a pedphone CPM checkpoint (format {CHECKPOINT_FORMAT})")
    model = build(ck["config"])
    model.load_state_dict(ck["state_dict"])
    # the stored network fixes the architecture: a setting added since (with a new
    # default) must describe this network, not the new default, or fine-tuning it fails
    settings = dict(ck["settings"], context_pool=ck["config"].get("pool", "mean"))
    return model, settings, ck.get("history"), ck.get("key")


def write_checkpoint(path: str | Path, model: CPM, settings: dict, history: dict, key: str | None,
                     **meta) -> Path:
    """Write the model, settings, history and ``key`` (the data+settings hash) atomically."""
    ck = {"format": CHECKPOINT_FORMAT, "config": dict(model.config),
          "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
          "settings": settings, "history": history, "key": key, **meta}
    return save_torch(path, ck)
