"""The library, its tests, benchmarks and tools pass the ruff rules configured in pyproject.toml (``[tool.ruff]``)."""
from __future__ import annotations

import subprocess

import pytest

from pedphone_lib import paths


def test_the_library_passes_ruff():
    ruff = pytest.importorskip("ruff", reason="ruff is not installed (it is pinned in environment.lock)")
    out = subprocess.run([ruff.find_ruff_bin(), "check", "--no-cache", "pedphone_lib", "tests", "benchmarks", "tools"],
                         cwd=paths.REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, f"ruff check failed:\n{out.stdout}{out.stderr}"
