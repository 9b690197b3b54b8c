"""Install the project's JupyterLab settings as the environment's defaults.

``jupyterlab/overrides.json`` in the checkout (the news pop-up off) is copied to
``<sys.prefix>/share/jupyter/lab/settings/overrides.json``, where JupyterLab reads its
default settings; what a user changes in JupyterLab's settings editor still wins.
``make lab`` runs this before starting JupyterLab: ``python -m pedphone_lib.labsettings``.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from .io import write_bytes
from .paths import REPO_ROOT

SOURCE = REPO_ROOT / "jupyterlab" / "overrides.json"


def target(prefix: Path | str = sys.prefix) -> Path:
    return Path(prefix) / "share" / "jupyter" / "lab" / "settings" / "overrides.json"


def install(prefix: Path | str = sys.prefix, source: Path = SOURCE) -> Path:
    """Copy ``source`` to the settings folder of the environment at ``prefix``."""
    data = source.read_bytes()
    json.loads(data)  # a broken file would stop JupyterLab's settings from loading: fail here instead
    return write_bytes(target(prefix), data)


if __name__ == "__main__":
    print(f"JupyterLab settings: {install()}")
