"""Regenerate every report: run the numbered notebooks in order with papermill.

Executed copies go to ``<reports>/executed/`` and per-notebook wall times to
``<reports>/run.json`` (with the commit, profile and seed).  The runner marks its runs
(``PEDPHONE_WRITE_REPORTS=1`` in its own and its kernels' environment), so they write the
committed reports; a notebook run by hand writes under ``reports/interactive/``.  The first failing notebook
stops the run with a message naming it and the failing cell.
"""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import time
from pathlib import Path

import nbformat
import numpy as np
import papermill as pm
from traitlets.config import Config

from . import claims, paths
from .device import passive_thread_waiting
from .io import read_table, write_json, write_table

NOTEBOOK_DIR = paths.REPO_ROOT / "notebooks"
KERNEL = "pedphone"
REPORT_PREFIX = "09_"


class NotebookFailed(RuntimeError):
    pass


def notebooks(only: list[str] | None = None) -> list[Path]:
    """Numbered notebooks in order; ``only`` keeps those whose name starts with a prefix."""
    found = sorted(p for p in NOTEBOOK_DIR.glob("[0-9][0-9]_*.ipynb"))
    # The report notebook assembles what every other notebook wrote, so it runs last, after
    # the stages numbered above it: the real photos (10), then the trained model applied to
    # photos and street video (11), which reads the networks and GPDMs of 01-07.
    found.sort(key=lambda p: (p.name.startswith(REPORT_PREFIX), p.name))
    if only:
        found = [p for p in found if any(p.name.startswith(o) for o in only)]
    return found


def commit_id() -> str:
    """The short commit of the checkout, "-dirty" when tracked sources (not reports) differ from it."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=paths.REPO_ROOT,
                             capture_output=True, text=True, timeout=10)
        # "-dirty" when tracked sources differ from the commit; the reports a run rewrites do not count
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!reports"],
                               cwd=paths.REPO_ROOT, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "") if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _source_cell(notebook: Path, source: str) -> str:
    """Describe the failing cell as "N ('first line')", N counted from 1 in the source notebook."""
    first = source.strip().splitlines()[0][:60] if source.strip() else ""
    try:
        cells = nbformat.read(str(notebook), as_version=4).cells
        n = next(i + 1 for i, c in enumerate(cells) if c.source.strip() == source.strip())
    except (StopIteration, OSError, ValueError):
        return repr(first)
    return f"{n} ({first!r})"


def _kernel_config():
    """Start the kernel on local (IPC) sockets where the platform has them.

    Over TCP, ipykernel warns on every start that its messages go unencrypted; a kernel
    that only this process talks to needs no network port at all.  Windows has no IPC
    sockets, so it keeps TCP (and the warning).
    """
    return Config({"KernelManager": {"transport": "ipc"}}) if os.name == "posix" else Config()


def run_notebook(nb: Path, profile: str, seed: int, out_dir: Path, kernel: str = KERNEL,
                 extra: dict | None = None, progress: bool = False) -> float:
    """Execute one notebook; return its wall time in seconds (raises :class:`NotebookFailed`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    params = {"profile": profile, "seed": int(seed), **(extra or {})}
    t0 = time.perf_counter()
    try:
        pm.execute_notebook(str(nb), str(out_dir / nb.name), parameters=params, kernel_name=kernel,
                            cwd=str(nb.parent), progress_bar=progress, log_output=False,
                            config=_kernel_config())
    except pm.PapermillExecutionError as e:
        where = _source_cell(nb, e.source)
        name = nb.relative_to(paths.REPO_ROOT) if nb.is_relative_to(paths.REPO_ROOT) else nb
        raise NotebookFailed(
            f"{name} failed in cell {where}: {e.ename}: {e.evalue}\n"
            f"the executed copy with the traceback is {out_dir / nb.name}") from None
    return time.perf_counter() - t0


def reproduce(profile: str = "full", seed: int = 0, only: list[str] | None = None,
              kernel: str = KERNEL, threads: int | None = None) -> dict:
    """Run the numbered notebooks (``only``: those prefixes) with papermill; returns the run record.

    ``threads`` sets the ``threads`` parameter of the notebooks that have one (torch's CPU
    threads); 1 where other jobs share the cores, since oversubscribed torch threads slow
    training many times (measured: 3.1 s against 0.25 s per pose fine-tuning step)."""
    paths.check_profile(profile)
    with writing_reports():
        return _reproduce(profile, seed, only, kernel, threads)


@contextlib.contextmanager
def writing_reports():
    """Mark this process, and the kernels it starts, as a runner's run: inside, paths.reports_dir
    (and paths.seeds_dir) give the committed reports' folders; the mark is lifted on the way out
    unless it was there before."""
    before = os.environ.get(paths.WRITE_REPORTS_ENV)
    os.environ.setdefault(paths.WRITE_REPORTS_ENV, "1")
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(paths.WRITE_REPORTS_ENV, None)


def _has_parameter(nb: Path, name: str) -> bool:
    """Whether the notebook's ``parameters`` cell assigns ``name``."""
    for cell in nbformat.read(str(nb), as_version=4).cells:
        if "parameters" in cell.get("metadata", {}).get("tags", []):
            return any(line.split("=")[0].strip() == name for line in cell.source.splitlines() if "=" in line)
    return False


def _reproduce(profile: str, seed: int, only: list[str] | None, kernel: str, threads: int | None = None) -> dict:
    passive_thread_waiting()     # the notebooks' kernels inherit it
    rdir = paths.reports_dir(profile)
    out_dir = rdir / "executed"
    nbs = notebooks(only)
    if not nbs:
        raise FileNotFoundError(f"no numbered notebooks found in {NOTEBOOK_DIR}")
    commit = commit_id()
    record = {"commit": commit, "profile": profile, "seed": int(seed),
              "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "notebooks": {}}
    run_json = rdir / ("run.json" if not only else "run_partial.json")
    if only:
        # a partial run adds to the record of earlier partial runs of this profile and seed: the
        # notebooks it does not run keep their entries (each with the commit that ran it)
        record["notebooks"] = {k: v for k, v in _earlier_partial(run_json, profile, seed).items()
                               if k not in {nb.stem for nb in nbs}}
    total = time.perf_counter()
    try:
        for nb in nbs:
            print(f"[{profile}] {nb.name} ...", flush=True)
            try:
                extra = {"threads": int(threads)} if threads and _has_parameter(nb, "threads") else None
                dt = run_notebook(nb, profile, seed, out_dir, kernel=kernel, extra=extra)
            except NotebookFailed as e:
                record["notebooks"][nb.stem] = {"status": "failed", "commit": commit}
                record["failed"] = str(e)
                raise
            record["notebooks"][nb.stem] = {"status": "ok", "seconds": round(dt, 1), "commit": commit}
            print(f"[{profile}] {nb.name} done in {dt:.1f} s", flush=True)
            # the record so far, for the report notebook (run last) to read
            record["total_seconds"] = round(time.perf_counter() - total, 1)
            write_json(run_json, record)
    finally:
        record["total_seconds"] = round(time.perf_counter() - total, 1)
        write_json(run_json, record)
    return record


def _earlier_partial(run_json: Path, profile: str, seed: int) -> dict:
    """The notebooks' entries of an earlier ``run_partial.json`` of the same profile and seed
    ({} when there is none, or it is damaged or of another run); entries of older records,
    which name no commit, get the record's."""
    try:
        old = json.loads(Path(run_json).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(old, dict) or old.get("profile") != profile or old.get("seed") != int(seed):
        return {}
    nbs = old.get("notebooks")
    if not isinstance(nbs, dict):
        return {}
    return {k: {**v, "commit": v.get("commit", old.get("commit"))} for k, v in nbs.items() if isinstance(v, dict)}


# The paper's claims are judged on the synthetic world: a seeds run needs the notebooks that
# build and measure it (00-08) and the report (09); the real photos (10) and the applied model
# (11) are left to a single run, where they cost most of the time.
SEED_NOTEBOOKS = tuple(f"{i:02d}" for i in range(10))


def reproduce_seeds(seeds: list[int], profile: str = "full", kernel: str = KERNEL,
                    only: list[str] | None = None, threads: int | None = None) -> Path:
    """Run the workbook once per seed, each seed's reports under ``reports/seeds/s<N>/``.

    A seed changes the synthetic world and every training draw; stage artefacts stay under
    ``data/work/<profile>-s<N>/`` as in a single run, so a repeated seeds run reuses them.
    Afterwards the per-seed tables are aggregated (:func:`aggregate_seeds`) and the paper's
    claims judged over them (:mod:`pedphone_lib.claims`).  ``only`` defaults to
    :data:`SEED_NOTEBOOKS`.  Returns the seeds folder.
    """
    paths.check_profile(profile)
    only = list(SEED_NOTEBOOKS) if only is None else only
    if not seeds:
        raise ValueError("reproduce_seeds: give at least one seed")
    with writing_reports():
        return _reproduce_seeds(seeds, profile, kernel, only, threads)


def _reproduce_seeds(seeds, profile: str, kernel: str, only: list[str], threads: int | None) -> Path:
    root = paths.seeds_dir(profile)
    previous = os.environ.get("PEDPHONE_REPORTS")
    try:
        for s in seeds:
            os.environ["PEDPHONE_REPORTS"] = str(root / f"s{int(s)}")
            print(f"== seed {s}: reports in {os.environ['PEDPHONE_REPORTS']}", flush=True)
            reproduce(profile=profile, seed=int(s), only=only, kernel=kernel, threads=threads)
    finally:
        if previous is None:
            os.environ.pop("PEDPHONE_REPORTS", None)
        else:
            os.environ["PEDPHONE_REPORTS"] = previous
    aggregate_seeds(root)
    return root


def aggregate_seeds(root: Path | str) -> list[dict]:
    """Judge the claims over every ``s<N>/tables`` under ``root`` and write ``root/claims.csv|md``,
    plus the mean and spread of every table that all seeds wrote with the same layout
    (``root/aggregate/<table>_mean.csv`` and ``<table>_sd.csv``)."""
    root = Path(root)
    found = claims.seed_tables(root)
    if not found:
        raise FileNotFoundError(f"no seed tables (s<N>/tables) under {root}: run the seeds first")
    rows = claims.judge_claims(found)
    seeds = " ".join(map(str, found))
    claims.write_claims(rows, root, note=f"Seeds {seeds}; each row's test is named in its `test` column.")
    names = set.intersection(*({p.stem for p in d.glob("*.csv")} for d in found.values()))
    for name in sorted(names):
        stats = _mean_and_sd([read_table(d / f"{name}.csv") for d in found.values()])
        if stats is None:
            continue  # the seeds' tables differ in layout or labels: nothing to average cell by cell
        columns, mean_rows, sd_rows = stats
        for stat, body in (("mean", mean_rows), ("sd", sd_rows)):
            write_table(f"{name}_{stat}", body, columns, root / "aggregate", digits=4,
                        title=f"{name}: {stat} over seeds {seeds}")
    return rows


def _mean_and_sd(tables):
    """Cell-wise mean and sample sd of same-layout tables (labels must agree), else None."""
    columns, first = tables[0]
    if any(c != columns or len(r) != len(first) for c, r in tables):
        return None
    mean_rows, sd_rows = [], []
    for i, row in enumerate(first):
        m, sd = [], []
        for j, cell in enumerate(row):
            vals = [_as_float(rows[i][j]) for _, rows in tables]
            if all(isinstance(v, float) for v in vals):
                a = np.array(vals)
                fin = a[np.isfinite(a)]
                m.append(float(fin.mean()) if len(fin) else float("nan"))
                sd.append(float(fin.std(ddof=1)) if len(fin) > 1 else float("nan"))
            elif len({str(v) for v in vals}) == 1:
                m.append(cell)
                sd.append(cell)
            else:
                return None
        mean_rows.append(m)
        sd_rows.append(sd)
    return columns, mean_rows, sd_rows


def _as_float(v: str):
    try:
        return float(v)
    except (TypeError, ValueError):
        return v
