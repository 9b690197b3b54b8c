"""Set-up of the workbook's environment: ``python -m pedphone_lib setup``.

Creates a virtual environment (``.venv/`` in the checkout), installs every package pinned
in ``environment.lock`` into it, then, on the Pythons that have its wheels, the landmark
models' packages pinned in ``environment-landmarks.lock`` (without their declared
dependencies), then this package (editable) and the Jupyter kernel ``pedphone``.
``make setup`` (and so ``make test`` / ``make reports``) calls the same code, so there is
one set-up whether or not ``make`` is at hand (Windows).

It runs before that environment exists, under whichever supported Python the user has,
so this module uses the standard library only.

Running it again is cheap: the environment keeps a stamp with a digest of what it was
made from (checkout, lock files, ``pyproject.toml``, torch build, Python version); when none of them
changed, nothing is installed.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import venv as venv_module
from pathlib import Path
from typing import Callable, Sequence

from .device import THREAD_WAIT_POLICY

# Python versions the lock file has been installed and tested on; keep in step with
# requires-python in pyproject.toml and the check in the Makefile.
SUPPORTED_PYTHONS = ((3, 11), (3, 12), (3, 13))

# Package indexes by torch build. "default" takes torch from the usual indexes (PyPI's
# Linux wheel is the CUDA build, several GB with its nvidia-* libraries); "cpu" takes it
# from the CPU build's index (a few hundred MB), for machines without an NVIDIA GPU.
TORCH_INDEXES = {"default": None, "cpu": "https://download.pytorch.org/whl/cpu"}

# mediapipe 0.10.14, the last release whose wheel carries the legacy pose and hand models,
# has wheels for these Pythons only; on the others the real-photo pipeline keeps its CPM path.
LANDMARK_LOCK = "environment-landmarks.lock"
LANDMARK_PYTHONS = ((3, 11), (3, 12))

KERNEL_NAME = "pedphone"
KERNEL_DISPLAY_NAME = "Python (pedphone)"
STAMP_NAME = ".setup-stamp"
REPO_ROOT = Path(__file__).resolve().parents[1]

PIP = ("-m", "pip", "install", "--quiet", "--disable-pip-version-check")


class SetupError(RuntimeError):
    """Set-up cannot go on; the message says why and what to do."""


def _versions_text(versions: Sequence[tuple[int, int]] = SUPPORTED_PYTHONS) -> str:
    names = [f"{a}.{b}" for a, b in versions]
    return ", ".join(names[:-1]) + " or " + names[-1]


def check_python(version: Sequence[int] = sys.version_info, executable: str = sys.executable) -> None:
    """Raise SetupError unless ``version`` (major, minor, ...) is a supported Python."""
    if tuple(version[:2]) not in SUPPORTED_PYTHONS:
        found = ".".join(str(v) for v in version[:3])
        raise SetupError(
            f"pedphone needs Python {_versions_text()}; this is Python {found} ({executable}). "
            f"Run the set-up with one of those, e.g. `python3.12 -m pedphone_lib setup`."
        )


def venv_python(venv: Path, platform: str = sys.platform) -> Path:
    """The interpreter inside a virtual environment (``Scripts\\python.exe`` on Windows)."""
    if platform == "win32":
        return Path(venv) / "Scripts" / "python.exe"
    return Path(venv) / "bin" / "python"


def venv_version(venv: Path) -> tuple[int, ...] | None:
    """Python version an existing virtual environment was made with (from pyvenv.cfg)."""
    cfg = Path(venv) / "pyvenv.cfg"
    if not cfg.is_file():
        return None
    for line in cfg.read_text(encoding="utf-8").splitlines():
        key, _, value = line.partition("=")
        if key.strip() in ("version", "version_info"):
            return tuple(int(p) for p in value.strip().split(".")[:3] if p.isdigit())
    return None


def pinned_version(lock: Path, name: str) -> str:
    """The version ``name`` is pinned to (``name==X``) in a requirements-style lock file."""
    want = _normalise(name)
    for line in Path(lock).read_text(encoding="utf-8").splitlines():
        req = line.split("#", 1)[0].split(";", 1)[0].strip()
        pkg, sep, version = req.partition("==")
        if sep and _normalise(pkg) == want:
            return version.strip()
    raise SetupError(f"{lock}: no pin 'package==version' for {name!r}")


def _normalise(name: str) -> str:
    return name.strip().lower().replace("_", "-").replace(".", "-")


def landmarks_supported(version: Sequence[int] = sys.version_info) -> bool:
    """Whether the landmark models' packages (``environment-landmarks.lock``) have wheels for
    Python ``version`` (major, minor, ...)."""
    return tuple(version[:2]) in LANDMARK_PYTHONS


def landmarks_note(version: Sequence[int]) -> str:
    """What set-up says where the landmark models cannot be installed."""
    found = ".".join(str(v) for v in version[:2])
    return (f"note: the landmark models (mediapipe, {LANDMARK_LOCK}) are not available on Python {found} "
            f"(wheels for {_versions_text(LANDMARK_PYTHONS)} only); the real-photo pipeline uses its CPM path "
            f"and the landmark tests are skipped")


def install_commands(python: Path | str, root: Path, torch: str = "default",
                     platform: str = sys.platform,
                     python_version: Sequence[int] = sys.version_info) -> list[list[str]]:
    """The commands that fill the environment of ``python`` (a Python ``python_version``), in order.

    With ``torch="cpu"``, torch is installed first, alone, from the CPU build's index;
    the lock file then finds its pin satisfied (``2.13.0+cpu`` matches ``==2.13.0``) and
    installs the rest, torch's own requirements included, at their pinned versions.
    On Python 3.11 and 3.12 the landmark lock follows with ``--no-deps``: every package it
    needs is pinned in one of the two files, and mediapipe's declared
    ``opencv-contrib-python`` would shadow the lock's headless ``cv2``.
    """
    if torch not in TORCH_INDEXES:
        raise SetupError(f"torch build {torch!r} is not one of {sorted(TORCH_INDEXES)}")
    root = Path(root)
    lock = root / "environment.lock"
    py = str(python)
    commands = []
    if TORCH_INDEXES[torch] is not None:
        version = pinned_version(lock, "torch")
        # The CPU index labels its Linux and Windows wheels "+cpu"; asking for the label
        # replaces a CUDA build already there. Its macOS wheels carry none (PyPI's are CPU
        # builds already).
        spec = f"torch=={version}" if platform == "darwin" else f"torch=={version}+cpu"
        commands.append([py, *PIP, "--no-deps", "--index-url", TORCH_INDEXES[torch], spec])
    commands.append([py, *PIP, "-r", str(lock)])
    if landmarks_supported(python_version):
        commands.append([py, *PIP, "--no-deps", "-r", str(root / LANDMARK_LOCK)])
    commands.append([py, *PIP, "--no-deps", "--no-build-isolation", "-e", str(root)])
    # the notebooks' kernel: torch's idle threads sleep (see device.THREAD_WAIT_POLICY)
    commands.append([py, "-m", "ipykernel", "install", "--sys-prefix", "--name", KERNEL_NAME,
                     "--display-name", KERNEL_DISPLAY_NAME, "--env", *THREAD_WAIT_POLICY])
    return commands


def setup_digest(root: Path, torch: str, python_version: Sequence[int]) -> str:
    """Digest of everything an environment is made from; a change means re-install.

    The checkout's path counts too: the package is installed editable, pointing at it.
    """
    h = hashlib.sha256(str(Path(root).resolve()).encode() + b"\0")
    for name in ("environment.lock", LANDMARK_LOCK, "pyproject.toml"):
        h.update(name.encode() + b"\0" + (Path(root) / name).read_bytes() + b"\0")
    h.update(f"torch={torch}\0python={'.'.join(map(str, python_version[:2]))}".encode())
    return h.hexdigest()


def _write_stamp(path: Path, text: str) -> None:
    # Atomic (temp file, then rename), like every file the project writes; io.py's helper
    # needs numpy, which is not installed yet.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


def _create_venv(venv: Path) -> None:
    venv_module.EnvBuilder(with_pip=True).create(str(venv))


def _run(cmd: list[str]) -> None:
    # The kernel installer reports where it wrote; the stamp says the rest.
    quiet = cmd[1:3] == ["-m", "ipykernel"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL if quiet else None)


def setup(root: Path | str = REPO_ROOT, venv: Path | str | None = None, torch: str = "default",
          dry_run: bool = False, run: Callable[[list[str]], None] = _run,
          create_venv: Callable[[Path], None] = _create_venv,
          log: Callable[[str], None] = print) -> Path:
    """Create or update the environment ``venv`` (default ``root/.venv``); return its python.

    Nothing is installed when the stamp in ``venv`` records the same lock files,
    ``pyproject.toml``, torch build and Python version. An existing environment is kept,
    even if made by another supported Python (delete it to rebuild with this one).
    """
    root = Path(root).resolve()
    if not all((root / name).is_file() for name in ("environment.lock", LANDMARK_LOCK, "pyproject.toml")):
        raise SetupError(f"{root} is not a pedphone checkout (no environment.lock / {LANDMARK_LOCK} / "
                         f"pyproject.toml)")
    venv = Path(venv) if venv is not None else root / ".venv"
    if not venv.is_absolute():
        venv = root / venv
    python = venv_python(venv)

    existing = venv_version(venv) if python.exists() else None
    if existing is not None:
        try:
            check_python(existing, str(python))
        except SetupError as err:
            raise SetupError(f"{venv} was made with an unsupported Python: {err} "
                             f"Delete {venv} and run set-up again.") from None
        if tuple(existing[:2]) != tuple(sys.version_info[:2]):
            log(f"note: keeping {venv} (Python {'.'.join(map(str, existing))}); "
                f"delete it to rebuild with Python {sys.version.split()[0]}")
        version = existing
    else:
        check_python()
        version = tuple(sys.version_info[:3])
    commands = install_commands(python, root, torch, python_version=version)
    landmarks = landmarks_supported(version)

    stamp = venv / STAMP_NAME
    digest = setup_digest(root, torch, version)
    stamp_text = f"digest={digest}\ntorch={torch}\npython={'.'.join(map(str, version))}\n"
    if dry_run:
        if existing is None:
            log(f"{sys.executable} -m venv {venv}")
        for cmd in commands:
            log(" ".join(_quote(c) for c in cmd))
        if not landmarks:
            log(landmarks_note(version))
        return python
    if stamp.is_file() and stamp.read_text(encoding="utf-8") == stamp_text:
        _write_stamp(stamp, stamp_text)  # newer than the lock file again, for make
        log(f"{venv} is up to date (Python {'.'.join(map(str, version))}, torch {torch})")
        return python

    if existing is None:
        log(f"creating {venv} with Python {sys.version.split()[0]} ({sys.executable})")
        create_venv(venv)
        if torch == "default" and sys.platform == "linux":
            log("note: on Linux, torch's default wheel is the CUDA build (several GB with its "
                "libraries); without an NVIDIA GPU, `--torch cpu` (make: TORCH=cpu) installs "
                "the CPU build instead")
    log(f"installing environment.lock{f', {LANDMARK_LOCK}' if landmarks else ''}, pedphone_lib and the "
        f"Jupyter kernel '{KERNEL_NAME}' into {venv}"
        + (f" (torch from {TORCH_INDEXES[torch]})" if TORCH_INDEXES[torch] else ""))
    if not landmarks:
        log(landmarks_note(version))
    for cmd in commands:
        run(cmd)
    _write_stamp(stamp, stamp_text)
    log(f"set-up done: {python}")
    return python


def _quote(arg: str) -> str:
    return f'"{arg}"' if " " in arg else arg


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m pedphone_lib setup``."""
    parser.add_argument("--venv", default=None, help="environment folder (default: .venv in the checkout)")
    parser.add_argument("--torch", default="default", choices=sorted(TORCH_INDEXES),
                        help="torch build: 'default' (PyPI's: CUDA on Linux) or 'cpu' (the CPU build's index)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands instead of running them")


def setup_cli(args: argparse.Namespace) -> int:
    try:
        setup(venv=args.venv, torch=args.torch, dry_run=args.dry_run)
    except SetupError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except subprocess.CalledProcessError as err:
        print(f"error: set-up step failed (exit {err.returncode}): {' '.join(map(str, err.cmd))}", file=sys.stderr)
        return 1
    return 0
