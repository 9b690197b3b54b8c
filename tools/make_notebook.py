"""Build a .ipynb (no outputs) from a percent-format script.

    python tools/make_notebook.py SOURCE.py notebooks/NN_name.ipynb

Cells start at lines ``# %%`` (code) or ``# %% [markdown]`` (Markdown, each line's
leading ``# `` removed).  ``# %% tags=["parameters"]`` tags the papermill cell.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import nbformat

HEADER = re.compile(r"^# %%(?P<md> \[markdown\])?(?: tags=(?P<tags>\[.*\]))?\s*$")


def build(source: str) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata = {"kernelspec": {"name": "pedphone", "display_name": "Python (pedphone)", "language": "python"},
                   "language_info": {"name": "python"}}
    cells, cur = [], None
    for line in source.splitlines():
        m = HEADER.match(line)
        if m:
            cur = {"md": bool(m.group("md")), "tags": json.loads(m.group("tags")) if m.group("tags") else [],
                   "lines": []}
            cells.append(cur)
        elif cur is not None:
            cur["lines"].append(line)
    for c in cells:
        lines = c["lines"]
        while lines and not lines[-1].strip():
            lines.pop()
        while lines and not lines[0].strip():
            lines.pop(0)
        if c["md"]:
            text = "\n".join(l[2:] if l.startswith("# ") else l.lstrip("#") for l in lines)
            cell = nbformat.v4.new_markdown_cell(text)
        else:
            cell = nbformat.v4.new_code_cell("\n".join(lines))
        if c["tags"]:
            cell.metadata["tags"] = c["tags"]
        cell.pop("id", None)
        nb.cells.append(cell)
    nb.nbformat, nb.nbformat_minor = 4, 4
    return nb


if __name__ == "__main__":
    src, dst = Path(sys.argv[1]), Path(sys.argv[2])
    nbformat.write(build(src.read_text()), str(dst))
    print(f"wrote {dst}")
