"""Measure the expected outcome of every exercise on the class profile.

Reads the default values from a finished class run's tables (``make reports PROFILE=class``
first), then runs each exercise's notebook once with the exercise's tried parameter values,
in a scratch copy of the run's stage files and tables (so the class run stays as it was),
and writes ``pedphone_lib/exercise_ranges.csv``: per exercise and run (default, tried) the
measured value and the range around it (``pedphone_lib.exercises.Metric.band``).

    .venv/bin/python tools/measure_exercises.py [--only 05.folds 06.K25] [--seed 0] [--threads 1]
    .venv/bin/python tools/measure_exercises.py --seeds 0 1 2 --threads 1

``--only`` re-measures some exercises and keeps the other rows of the existing file.

``--seeds`` measures every exercise on each seed of a class seeds run (``python -m pedphone_lib
seeds --profile class --seeds 0 1 2 --only 00 01 02 03 04 05 06 07 08 09 10 11`` first: the
defaults are read from ``reports/class/seeds/s<N>/tables``): the rows' value and range are the
first seed's, and the columns ``seed_values``, ``spread``, ``effect``, ``effect_over_spread`` and
``separates`` say whether the change moves the metric by at least
``pedphone_lib.exercises.SEPARATION`` times its run-to-run spread (``exercises.separation``).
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


def measure_tried(ex: exercises.Exercise, seed: int, scratch: Path, threads: int | None = None,
                  tables: Path | None = None) -> float:
    """Run ``ex``'s notebook with its tried values in ``scratch`` (a copy of the class run of
    ``seed`` and of its ``tables``, default the class run's); returns the metric.  ``threads``:
    the notebook's torch threads, where it has that parameter and the exercise does not set it
    (None: the notebook's default)."""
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
    # every stage's files, the real photos' and the applied model's caches too (keyed by their
    # inputs: a change the exercise makes recomputes what it touches), and the landmark cache
    shutil.copytree(src_work, data / "work" / paths.run_name(PROFILE, seed), symlinks=True)
    if (paths.data_root() / "work" / "landmarks").is_dir():
        shutil.copytree(paths.data_root() / "work" / "landmarks", data / "work" / "landmarks")
    (data / "synthetic").mkdir(parents=True)
    for d in (paths.data_root() / "synthetic").iterdir():      # the corpora are only read
        (data / "synthetic" / d.name).symlink_to(d)
    shutil.copytree(paths.tables_dir(PROFILE) if tables is None else tables, reports / "tables")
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
    ap.add_argument("--seeds", type=int, nargs="+", default=None,
                    help="measure on each seed of a class seeds run and write the spread over them")
    ap.add_argument("--memo", default=None,
                    help="a JSON file of tried values already measured (keyed by exercise, seed, tried values "
                         "and metric): reused, and each new measurement added, so that an interrupted run goes on "
                         "where it stopped; delete it when the code changes")
    ap.add_argument("--threads", type=int, default=None,
                    help="torch threads of the notebooks that take them (1 on a loaded machine)")
    args = ap.parse_args(argv)
    os.environ[paths.WRITE_REPORTS_ENV] = "1"          # the class run's committed-report tables
    keys = args.only or list(exercises.EXERCISES)
    seeds = args.seeds or [args.seed]
    tables = {s: paths.seeds_dir(PROFILE) / f"s{s}" / "tables" for s in seeds} if args.seeds else {args.seed: None}
    # with --only, the other exercises' rows stay (those of exercises no longer in the catalogue go)
    kept = [r for r in exercises.read_ranges()
            if args.only and r["exercise"] not in keys and r["exercise"] in exercises.EXERCISES]
    source = f"commit {runner.commit_id()}, seed{'s' if len(seeds) > 1 else ''} " \
             f"{' '.join(map(str, seeds))}, {time.strftime('%Y-%m-%d')}"
    rows = [[r["exercise"], r["profile"], r["run"], json.dumps(r["params"], sort_keys=True), r["value"],
             r["low"], r["high"], *[r.get(c, "") for c in exercises.SPREAD_COLUMNS], r.get("source", "")]
            for r in kept]
    with tempfile.TemporaryDirectory(prefix="pedphone-exercises-") as tmp:
        for key in keys:
            ex = exercises.EXERCISES[key]
            try:
                default = [ex.metric.read(paths.tables_dir(PROFILE) if tables[s] is None else tables[s])
                           for s in seeds]
                tried = [remembered(args.memo, memo_key(ex, s),
                                    lambda s=s, ex=ex: measure_tried(ex, s, Path(tmp), args.threads, tables[s]))
                         for s in seeds]
            except runner.NotebookFailed as err:      # the others are still measured and written
                print(f"{key}: FAILED, not written: {err}", flush=True)
                continue
            sep = exercises.separation(default, tried) if len(seeds) > 1 else None
            for run, params, values in (("default", ex.defaults, default), ("tried", ex.tried, tried)):
                extra = ["", "", "", "", ""]
                if sep is not None:
                    extra = [json.dumps([round(v, 6) for v in values]), max(values) - min(values), "", "", ""]
                    if run == "tried":
                        extra[2:] = [sep["effect"], sep["ratio"], "yes" if sep["separates"] else "no"]
                rows.append(exercises.range_rows(key, PROFILE, run, params, values[0]) + extra + [source])
            print(f"{key}: default {default}, tried {tried}" + (f", effect {sep['effect']:+.4f}, "
                  f"{sep['ratio']:.1f} x spread" if sep else ""), flush=True)
            write_ranges(rows)       # after every exercise: an interrupted run keeps what it measured
    print(f"wrote {exercises.RANGES_PATH}")
    return 0


def memo_key(ex: exercises.Exercise, seed: int) -> str:
    """What a remembered measurement is filed under: a redesigned metric is measured again."""
    m = ex.metric
    return (f"{ex.key} seed {seed} {json.dumps(ex.tried, sort_keys=True)} "
            f"{m.table}:{json.dumps(m.match, sort_keys=True)}:{m.column}")


def remembered(memo: str | None, key: str, measure) -> float:
    """``measure()``, or its value stored under ``key`` in the JSON file ``memo``."""
    if memo is None:
        return measure()
    path = Path(memo)
    known = json.loads(path.read_text()) if path.is_file() else {}
    if key not in known:
        known[key] = measure()
        tmp = path.with_suffix(".partial")
        tmp.write_text(json.dumps(known, indent=1))
        tmp.replace(path)
    return float(known[key])


def write_ranges(rows: list) -> None:
    out = exercises.RANGES_PATH
    write_table(out.stem, rows, [*exercises.RANGE_COLUMNS, *exercises.SPREAD_COLUMNS, "source"], out.parent,
                digits=4, title="Expected outcomes of the notebooks' exercises (tools/measure_exercises.py)",
                note="Measured on the class profile; low/high: the first seed's value plus or minus the metric's "
                     "tolerance (pedphone_lib.exercises); spread: largest minus smallest value over the seeds; "
                     "effect: mean over seeds of tried minus default.")
    (out.parent / f"{out.stem}.md").unlink()      # the CSV is the input; no second copy in the package


if __name__ == "__main__":
    sys.exit(main())
