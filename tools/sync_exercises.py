"""Rewrite the teacher notebooks' exercise blocks from ``pedphone_lib/exercises/catalogue.py``.

    .venv/bin/python tools/sync_exercises.py [NN ...]

After an exercise is added, dropped or its text changed in the catalogue, this puts every
notebook's "Things to try" blocks in agreement with it (``student.sync_exercises``); ``NN``
limits it to those notebooks.  Then re-measure the changed exercises
(``tools/measure_exercises.py --seeds 0 1 2 --only ...``).
"""
from __future__ import annotations

import json
import sys

from pedphone_lib import runner
from pedphone_lib.io import write_text
from pedphone_lib.student import sync_exercises


def main(argv=None) -> int:
    only = list(sys.argv[1:] if argv is None else argv)
    for path in runner.notebooks(only or None):
        nb = json.loads(path.read_text())
        synced = sync_exercises(nb, path.name[:2], path.name)
        if synced != nb:
            write_text(path, json.dumps(synced, indent=1, ensure_ascii=False, sort_keys=True) + "\n")
            print(f"rewrote {path.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
