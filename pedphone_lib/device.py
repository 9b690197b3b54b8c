"""Where torch code runs, and how its CPU threads wait: the rules every network and tensor
stage follows."""
from __future__ import annotations

import os

# OpenMP's idle threads sleep instead of spinning.  On 2 cores beside one or two busy processes
# (benchmarks/threads.py, docs/results.md) spinning threads made training and inference at two
# torch threads 2 to 8 times slower; sleeping ones stay within a quarter of the best setting
# under every load, and the numbers computed are the same.  Read once, when torch loads.
THREAD_WAIT_POLICY = ("OMP_WAIT_POLICY", "PASSIVE")


def passive_thread_waiting(environ=None) -> None:
    """Set :data:`THREAD_WAIT_POLICY` in ``environ`` (default ``os.environ``) unless the user
    chose a policy; torch reads it when it is first imported, so call this before."""
    env = os.environ if environ is None else environ
    env.setdefault(*THREAD_WAIT_POLICY)


def default_device(device=None):
    """``torch.device(device)`` if given, else CUDA when available, else the CPU."""
    import torch   # here, not at import: the lowest layer stays importable without torch loaded

    if device is None:
        device = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(device)
