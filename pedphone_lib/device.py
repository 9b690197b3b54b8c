"""Where torch code runs: the one rule every network and tensor stage follows."""
from __future__ import annotations


def default_device(device=None):
    """``torch.device(device)`` if given, else CUDA when available, else the CPU."""
    import torch   # here, not at import: the lowest layer stays importable without torch loaded

    if device is None:
        device = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(device)
