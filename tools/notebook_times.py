"""Write each notebook's measured run time per profile into its header.

Reads the wall times that ``make reports`` recorded (``reports/run.json`` for the full
profile, ``reports/<profile>/run.json`` for the others) and puts one line under each
notebook's title: a markdown cell tagged ``timing`` (made when missing, right after the
first cell), e.g. "Time on 2 CPU cores: smoke 12 s, class 40 s, full 324 s".  Run it after
the runs whose times should be shown:

    .venv/bin/python tools/notebook_times.py [--note "quiet machine"]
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


def run_records() -> dict[str, dict]:
    """{profile: run.json record} of the committed-report runs found."""
    out = {}
    for profile in paths.PROFILES:
        root = REPO / "reports" if profile == "full" else REPO / "reports" / profile
        f = root / "run.json"
        if f.is_file():
            out[profile] = json.loads(f.read_text())
    return out


def timing_line(stem: str, records: dict[str, dict], note: str = "") -> str:
    parts = []
    for profile in paths.PROFILES:
        nb = records.get(profile, {}).get("notebooks", {}).get(stem, {})
        if nb.get("status") == "ok":
            parts.append(f"{profile} {nb['seconds']:.0f} s")
    if not parts:
        return ""
    commits = sorted({records[p].get("commit", "?") for p in records})
    extra = f"; {note}" if note else ""
    return (f"*Time on 2 CPU cores (`make reports`, measured at {', '.join(commits)}{extra}):* "
            + ", ".join(parts) + ".")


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
    ap.add_argument("--note", default="", help="said beside the commits, e.g. 'a machine shared with other jobs'")
    args = ap.parse_args(argv)
    records = run_records()
    for nb in runner.notebooks():
        line = timing_line(nb.stem, records, args.note)
        if line and set_timing_cell(nb, line):
            print(f"{nb.name}: {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
