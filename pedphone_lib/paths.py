"""Where things live on disk.

Every location can be moved with an environment variable, so tests and users can point
the workbook elsewhere without editing code:

- ``PEDPHONE_DATA``     generated datasets and stage artefacts (default ``<repo>/data``)
- ``PEDPHONE_REPORTS``  tables, figures, report; by default, for the runs of
  ``make reports`` (the runner sets ``PEDPHONE_WRITE_REPORTS=1``), ``<repo>/reports`` for
  the full profile and ``<repo>/reports/<profile>`` for any other, so a smoke or class run
  never overwrites the committed paper-scale results; for a notebook run by hand (JupyterLab,
  a plain papermill call) ``<repo>/reports/interactive/<profile>``, so a student's run never
  overwrites the committed reports either, unless ``PEDPHONE_WRITE_REPORTS=1`` asks for it
- ``PEDPHONE_SHARED``   read-only real data (default ``<repo>/../shared/data``)
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .io import read_npz_cache, stored_key
# the profiles' names (smoke, class, full) and their check live with their description
from .profiles import PROFILES as PROFILES, check_profile  # re-exported: paths.PROFILES

REPO_ROOT = Path(__file__).resolve().parent.parent
WRITE_REPORTS_ENV = "PEDPHONE_WRITE_REPORTS"


class MissingStageOutput(FileNotFoundError):
    """An earlier stage's file is missing; the message names the notebook to run."""


class StaleStageOutput(MissingStageOutput):
    """An earlier stage's file was made from other inputs than the current ones."""


def data_root() -> Path:
    return Path(os.environ.get("PEDPHONE_DATA", REPO_ROOT / "data"))


def shared_data_root() -> Path:
    return Path(os.environ.get("PEDPHONE_SHARED", REPO_ROOT.parent / "shared" / "data"))


def cmu_walks_dir() -> Path:
    return shared_data_root() / "cmu_walks"


def stanford40_dir() -> Path:
    return shared_data_root() / "stanford40"


def run_name(profile: str, seed: int) -> str:
    return f"{check_profile(profile)}-s{int(seed)}"


def dataset_dir(profile: str, seed: int) -> Path:
    """Root of the synthetic corpora of one profile and seed.

    Holds ``singles/``, ``sequences/``, ``pose_pretrain/`` and ``gaze_pretrain/``,
    each in the format of ``data/README.md``.
    """
    return data_root() / "synthetic" / run_name(profile, seed)


def work_dir(profile: str, seed: int, stage: str | None = None) -> Path:
    """Artefacts that one stage writes and later stages read (models, estimates, scores).

    ``stage`` is a notebook-numbered folder such as ``"01_pose"``.
    """
    root = data_root() / "work" / run_name(profile, seed)
    return root / stage if stage else root


# Each stage artefact that another stage or a command reads: name -> (stage folder, file).
ARTEFACTS = {
    "pose_pretrained": ("01_pose", "cpm_pretrained.pt"),
    "pose_finetuned": ("01_pose", "cpm_finetuned.pt"),
    "pose_estimates_singles": ("01_pose", "estimates_singles.npz"),
    "pose_estimates_sequences": ("01_pose", "estimates_sequences.npz"),
    "esvm_ensemble": ("03_esvm", "ensemble.npz"),
    "esvm_scores": ("03_esvm", "scores_singles.npz"),
    "esvm_scores_annotated": ("03_esvm", "scores_singles_annotated.npz"),
    "gaze_net": ("04_gaze", "gaze_net.pt"),
    "gaze_features_singles": ("04_gaze", "features_singles.npz"),
    "gaze_features_sequences": ("04_gaze", "features_sequences.npz"),
    "gpdm_bank": ("07_tracking", "gpdm_bank.npz"),
}


def artefact(profile: str, seed: int, name: str) -> Path:
    """Where the stage artefact ``name`` (a key of :data:`ARTEFACTS`) of a run lives."""
    if name not in ARTEFACTS:
        raise KeyError(f"unknown stage artefact {name!r}: expected one of {sorted(ARTEFACTS)}")
    stage, file = ARTEFACTS[name]
    return work_dir(profile, seed, stage) / file


def artefact_label(name: str) -> str:
    """``stage/file`` of an artefact, as messages name it."""
    return "/".join(ARTEFACTS[name])


def require_artefact(profile: str, seed: int, name: str, what: str = "") -> Path:
    """:func:`artefact`, raising :class:`MissingStageOutput` naming the notebook that writes it."""
    return require(artefact(profile, seed, name), stage_notebook(ARTEFACTS[name][0][:2]), what)


def reports_dir(profile: str = "full") -> Path:
    """Tables, figures and report of ``profile`` (see the module docstring for the rule)."""
    env = os.environ.get("PEDPHONE_REPORTS")
    if env:
        return Path(env)
    root = REPO_ROOT / "reports"
    if not writes_committed_reports():
        return root / "interactive" / check_profile(profile)
    return root if check_profile(profile) == "full" else root / profile


def writes_committed_reports() -> bool:
    """True when this process writes the committed reports (``make reports`` runs, or
    ``PEDPHONE_WRITE_REPORTS=1``), False for a notebook run by hand."""
    return os.environ.get(WRITE_REPORTS_ENV, "") == "1"


def tables_dir(profile: str = "full") -> Path:
    return reports_dir(profile) / "tables"


def figures_dir(profile: str = "full") -> Path:
    return reports_dir(profile) / "figures"


def seeds_dir(profile: str = "full") -> Path:
    """Where a seeds run keeps each seed's reports (``s<N>/``) and their aggregate."""
    return reports_dir(profile) / "seeds"


def require(path: Path | str, notebook: str, what: str = "") -> Path:
    """Return ``path`` if it exists, else raise naming the notebook that makes it."""
    path = Path(path)
    if not path.exists():
        thing = f"{what} " if what else ""
        raise MissingStageOutput(
            f"{thing}{path} is missing: run notebooks/{notebook} first "
            f"(with the same profile and seed)"
        )
    return path


def stage_notebook(prefix: str) -> str:
    """The notebook file named by a stage prefix such as ``"03"`` (for error messages)."""
    found = sorted((REPO_ROOT / "notebooks").glob(f"{prefix}_*.ipynb"))
    return found[0].name if found else f"{prefix}_*.ipynb"


def join_by_ids(ids, artefact_ids, what: str) -> np.ndarray:
    """Row of each id of ``ids`` in ``artefact_ids``; raises naming the first missing id."""
    ids = np.asarray(ids).astype(str)
    art = np.asarray(artefact_ids).astype(str)
    if len(np.unique(art)) != len(art):
        raise ValueError(f"{what}: duplicate ids in the artefact")
    order = np.argsort(art, kind="stable")
    pos = np.searchsorted(art[order], ids)
    pos = np.minimum(pos, len(art) - 1)
    hit = art[order][pos] == ids
    if not hit.all():
        miss = ids[~hit]
        raise KeyError(f"{what}: {len(miss)} pedestrian id(s) missing, first {miss[0]!r}: "
                       "re-run the notebook that writes it on this dataset")
    return order[pos]


def load_stage_npz(path: Path | str, notebook: str, what: str = "", made_from: str | None = None,
                   inputs: str = "inputs") -> dict:
    """The arrays of an earlier stage's .npz, checked: :class:`MissingStageOutput` when it is
    missing, :class:`StaleStageOutput` when it is damaged or, with ``made_from``, when the key
    of its inputs that it stores (``made_from``) is not that one; every message names the
    ``notebook`` that writes it."""
    path = require(path, notebook, what)
    arrays = read_npz_cache(path)
    if arrays is None:
        raise StaleStageOutput(f"{path} is damaged (empty, truncated or not an .npz): rerun {notebook}")
    if made_from is not None:
        require_made_from(stored_key(arrays, "made_from"), made_from, path, notebook, inputs)
    return arrays


def require_made_from(stored: str | None, expected: str, path: Path | str, notebook: str, what: str) -> None:
    """Raise :class:`StaleStageOutput` unless the key an artefact ``stored`` (of the inputs it
    was made from) equals ``expected`` (the key of the current inputs, ``what``)."""
    if stored != expected:
        was = "carries no key of its inputs (an older version wrote it)" if stored is None else \
            f"was made from other {what} (key {stored!r}, current {expected!r})"
        raise StaleStageOutput(f"{path} {was}: rerun {notebook} (notebooks/, same profile and seed)")
