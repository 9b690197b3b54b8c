"""Write what each notebook costs, per profile and in words, into its header.

Reads the wall times that ``make reports`` recorded (``reports/run.json`` for the full
profile, ``reports/<profile>/run.json`` for the others) and puts one line under each
notebook's title: a markdown cell tagged ``timing`` (made when missing, right after the
first cell), e.g. "Time on 2 CPU cores: about 2 minutes on the lab (class) profile, about 10
minutes on the full profile, under a minute on smoke".  The times are rounded for a reader
planning a session; the exact ones, with the commit they were measured at, stay in the
``run.json`` files.  Run it after the runs whose times should be shown:

    .venv/bin/python tools/notebook_times.py [--only 00 01]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from pedphone_lib import paths, runner  # noqa: E402

TAG = "timing"
# The order a student reads them in: the lab session's profile first, the tests' last.
PROFILE_WORDS = {"class": "the lab (class) profile", "full": "the full profile", "smoke": "smoke"}


def run_records() -> dict[str, dict]:
    """{profile: run.json record} of the committed-report runs found."""
    out = {}
    for profile in paths.PROFILES:
        root = REPO / "reports" if profile == "full" else REPO / "reports" / profile
        f = root / "run.json"
        if f.is_file():
            out[profile] = json.loads(f.read_text())
    return out


def in_words(seconds: float) -> str:
    """A duration as a student plans with it: 'a few seconds', 'under a minute', 'about 8
    minutes'; whole minutes up to 20, then fives (load moves a run by a tenth or more)."""
    if seconds < 20:
        return "a few seconds"
    if seconds < 60:
        return "under a minute"
    minutes = seconds / 60
    if minutes < 1.5:
        return "about a minute"
    n = round(minutes) if minutes < 20 else 5 * round(minutes / 5)
    return f"about {n} minutes"


def timing_line(stem: str, records: dict[str, dict]) -> str:
    """The header line of notebook ``stem``; "" when no profile ran it successfully."""
    groups: dict[str, list[str]] = {}     # the same words said once for the profiles they fit
    for profile, words in PROFILE_WORDS.items():
        nb = records.get(profile, {}).get("notebooks", {}).get(stem, {})
        if nb.get("status") == "ok":
            groups.setdefault(in_words(nb["seconds"]), []).append(words)
    if not groups:
        return ""
    if len(groups) == 1 and len(next(iter(groups.values()))) == len(PROFILE_WORDS):
        said = f"{next(iter(groups))} on every profile"
    else:
        said = ", ".join(f"{time} on {' and '.join(names)}" for time, names in groups.items())
    return f"*Time on 2 CPU cores: {said} (exact times in `reports/run.json` and `reports/<profile>/run.json`).*"


def set_timing_cell(nb_path: Path, line: str) -> bool:
    """Put ``line`` into the notebook's timing cell; returns True when the file changed."""
    text = nb_path.read_text()
    nb = json.loads(text)
    cells = nb["cells"]
    found = [c for c in cells if TAG in c.get("metadata", {}).get("tags", [])]
    source = [line]
    if found:
        found[0]["source"] = source
    else:
        cells.insert(1, {"cell_type": "markdown", "metadata": {"tags": [TAG]}, "source": source})
    new = json.dumps(nb, indent=1, ensure_ascii=False) + "\n"
    if new != text:
        nb_path.write_text(new)
        return True
    return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="notebook prefixes to update (default: all)")
    args = ap.parse_args(argv)
    records = run_records()
    for nb in runner.notebooks(args.only):
        line = timing_line(nb.stem, records)
        if line and set_timing_cell(nb, line):
            print(f"{nb.name}: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
