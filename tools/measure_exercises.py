"""Measure the expected outcome of every exercise on the class profile.

Reads the default values from a finished class run's tables (``make reports PROFILE=class``
first), then runs each exercise's notebook once with the exercise's tried parameter values,
in a scratch copy of the run's stage files and tables (so the class run stays as it was),
and writes ``pedphone_lib/exercise_ranges.csv``: per exercise and run (default, tried) the
measured value and the range around it (``pedphone_lib.exercises.Metric.band``).

    .venv/bin/python tools/measure_exercises.py [--only 05.folds 06.K25] [--seed 0] [--threads 1]

``--only`` re-measures some exercises and keeps the other rows of the existing file.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from pedphone_lib import exercises, paths, runner
from pedphone_lib.io import write_table

PROFILE = exercises.MEASURED_PROFILE


def has_parameter(nb: Path, name: str) -> bool:
    cells = json.loads(nb.read_text())["cells"]
    return any(f"\n{name} = " in "\n" + "".join(c["source"]) for c in cells
               if "parameters" in c.get("metadata", {}).get("tags", []))


def measure_tried(ex: exercises.Exercise, seed: int, scratch: Path, threads: int | None = None) -> float:
    """Run ``ex``'s notebook with its tried values in ``scratch`` (a copy of the class run);
    returns the metric.  ``threads``: the notebook's torch threads, where it has that
    parameter and the exercise does not set it (None: the notebook's default)."""
    params = dict(ex.tried)
    nb = runner.notebooks([ex.notebook])[0]
    if threads is not None and "threads" not in params and has_parameter(nb, "threads"):
        params["threads"] = threads
    run_seed = int(params.pop("seed", seed))
    data, reports = scratch / "data", scratch / "reports"
    if data.exists():
        shutil.rmtree(data)
    if reports.exists():
        shutil.rmtree(reports)
    src_work = paths.data_root() / "work" / paths.run_name(PROFILE, seed)
    # the stages an exercise can read (00-08); the later notebooks' files are not needed
    shutil.copytree(src_work, data / "work" / paths.run_name(PROFILE, seed), symlinks=True,
                    ignore=lambda d, names: [n for n in names if Path(d) == src_work and n[:2] in ("10", "11")])
    (data / "synthetic").mkdir(parents=True)
    for d in (paths.data_root() / "synthetic").iterdir():      # the corpora are only read
        (data / "synthetic" / d.name).symlink_to(d)
    shutil.copytree(paths.tables_dir(PROFILE), reports / "tables")
    env = {"PEDPHONE_DATA": str(data), "PEDPHONE_REPORTS": str(reports)}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        t0 = time.perf_counter()
        runner.run_notebook(nb, PROFILE, run_seed, scratch / "executed", extra=params)
        print(f"  {nb.name} with {ex.tried}: {time.perf_counter() - t0:.0f} s", flush=True)
        return ex.metric.read(reports / "tables")
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="exercise keys to (re)measure")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None,
                    help="torch threads of the notebooks that take them (1 on a loaded machine)")
    args = ap.parse_args(argv)
    os.environ[paths.WRITE_REPORTS_ENV] = "1"          # the class run's committed-report tables
    keys = args.only or list(exercises.EXERCISES)
    kept = [r for r in exercises.read_ranges() if args.only and r["exercise"] not in keys]
    source = f"commit {runner.commit_id()}, seed {args.seed}, {time.strftime('%Y-%m-%d')}"
    rows = [[r["exercise"], r["profile"], r["run"], json.dumps(r["params"], sort_keys=True), r["value"],
             r["low"], r["high"], r.get("source", "")] for r in kept]
    with tempfile.TemporaryDirectory(prefix="pedphone-exercises-") as tmp:
        for key in keys:
            ex = exercises.EXERCISES[key]
            default = ex.metric.read(paths.tables_dir(PROFILE))
            rows.append(exercises.range_rows(key, PROFILE, "default", ex.defaults, default) + [source])
            try:
                tried = measure_tried(ex, args.seed, Path(tmp), args.threads)
            except runner.NotebookFailed as err:      # the others are still measured and written
                print(f"{key}: FAILED, not written: {err}", flush=True)
                rows.pop()
                continue
            rows.append(exercises.range_rows(key, PROFILE, "tried", ex.tried, tried) + [source])
            print(f"{key}: default {default:.4f}, tried {tried:.4f}", flush=True)
            write_ranges(rows)       # after every exercise: an interrupted run keeps what it measured
    print(f"wrote {exercises.RANGES_PATH}")
    return 0


def write_ranges(rows: list) -> None:
    out = exercises.RANGES_PATH
    write_table(out.stem, rows, [*exercises.RANGE_COLUMNS, "source"], out.parent, digits=4,
                title="Expected outcomes of the notebooks' exercises (tools/measure_exercises.py)",
                note="Measured on the class profile; low/high: the measured value plus or minus the metric's "
                     "tolerance (pedphone_lib.exercises).")
    (out.parent / f"{out.stem}.md").unlink()      # the CSV is the input; no second copy in the package


if __name__ == "__main__":
    sys.exit(main())
