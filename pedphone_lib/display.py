"""How the notebooks show results: tables as tables, numbers as plain numbers, short paths.

In JupyterLab a table a stage wrote (:func:`pedphone_lib.io.write_table`) is shown
rendered from its Markdown file; outside IPython (a plain script) the same text is printed.
"""
from __future__ import annotations

import re
import textwrap
from pathlib import Path

import matplotlib.pyplot as plt

from . import paths, profiles
from .io import markdown_table, plain, save_figure


def short_path(path: Path | str) -> str:
    """``path`` relative to the checkout (or the data folder) when it lies inside one."""
    path = Path(path)
    for root in (paths.REPO_ROOT, paths.data_root()):
        try:
            return str(path.resolve().relative_to(Path(root).resolve()))
        except ValueError:
            continue
    return path.name if path.is_absolute() else str(path)


def _in_ipython() -> bool:
    try:
        # looked up at call time: outside Jupyter these modules may be absent or replaced
        from IPython import get_ipython
    except ImportError:
        return False
    return get_ipython() is not None


def show_markdown(text: str) -> None:
    """Render Markdown in a notebook; print it elsewhere."""
    if _in_ipython():
        # looked up at call time: outside Jupyter these modules may be absent or replaced
        from IPython.display import Markdown, display

        display(Markdown(text))
    else:
        print(text)


def show_rows(rows, columns, digits: int = 3, title: str | None = None) -> None:
    """Show rows of numbers as a table (not written anywhere; :func:`show_table` shows a
    table a stage wrote)."""
    show_markdown(markdown_table(rows, columns, digits, title))


def _setting_text(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(plain(v))


def show_settings(profile: str, section: str, skip: tuple[str, ...] = (), **changes) -> None:
    """Show a stage's settings on ``profile`` with ``changes`` laid over them, each with
    the profile that sets it (or "this notebook"), leaving out the blocks named in ``skip``:
    see :func:`pedphone_lib.profiles.provenance`."""
    rows = [[k, _setting_text(v), src] for k, v, src in profiles.provenance(profile, section, **changes)
            if not any(k == b or k.startswith(b + ".") for b in skip)]
    show_rows(rows, ["setting", "value", "set by"], title=f"{section} settings, {profile} profile")


def show_table(name: str, tables_dir: Path | str) -> None:
    """Show the table ``<tables_dir>/<name>.md`` that a stage wrote.

    The Markdown file is what a reader of ``reports/`` sees, so the notebook shows the
    same table, not a second rendering of the numbers.  Only the header row changes: its
    underscores become spaces, so long column names can wrap and a wide table fits a
    laptop window.
    """
    md = Path(tables_dir) / f"{name}.md"
    if not md.is_file():
        raise FileNotFoundError(f"table {name!r}: no {md.name} in {short_path(tables_dir)} (write_table writes it)")
    show_markdown(readable_header(md.read_text()))


def readable_header(markdown: str) -> str:
    """``markdown`` with the underscores of its first table row (the header) made spaces."""
    lines = markdown.split("\n")
    for k, line in enumerate(lines):
        if line.startswith("|"):
            lines[k] = line.replace("_", " ")
            break
    return "\n".join(lines)


def slider(lo, hi, step, value, description: str = ""):
    """A slider spec for :func:`knobs`: ints give an integer slider, floats a float one."""
    return {"kind": "int" if all(isinstance(v, int) for v in (lo, hi, step, value)) else "float",
            "lo": lo, "hi": hi, "step": step, "value": value, "description": description}


def choice(options, value, description: str = ""):
    """A spec for :func:`knobs` that picks one of ``options`` (e.g. the K of a sweep)."""
    options = list(options)
    if value not in options:
        raise ValueError(f"choice: default {value!r} is not one of {options}")
    return {"kind": "choice", "options": options, "value": value, "description": description}


def _widget(name: str, spec: dict):
    # looked up at call time: outside Jupyter these modules may be absent or replaced
    import ipywidgets as w

    common = dict(value=spec["value"], description=spec["description"] or name, continuous_update=False,
                  style={"description_width": "initial"}, layout=w.Layout(width="420px"))
    if spec["kind"] == "choice":
        return w.SelectionSlider(options=spec["options"], **common)
    cls = w.IntSlider if spec["kind"] == "int" else w.FloatSlider
    return cls(min=spec["lo"], max=spec["hi"], step=spec["step"], **common)


def knobs(draw, save_to: Path | str | None = None, **specs) -> None:
    """Draw ``draw(**defaults)`` now, then sliders that redraw it in place.

    ``draw`` returns a matplotlib figure; ``specs`` are :func:`slider` / :func:`choice`
    specs, one per keyword of ``draw``.  The figure of the default values is an ordinary
    output, so an executed copy (papermill, ``make reports``) keeps it as a static PNG;
    in JupyterLab with ipywidgets, moving a slider replaces that figure.  Without ipywidgets
    (or outside IPython) only the static figure is drawn.  ``save_to``: the default
    figure is also written there (:func:`pedphone_lib.io.save_figure`).
    """
    defaults = {k: s["value"] for k, s in specs.items()}
    fig = draw(**defaults)
    if save_to is not None:
        save_figure(fig, save_to)
    if not _in_ipython():
        plt.show()
        return
    # looked up at call time: outside Jupyter these modules may be absent or replaced
    from IPython.display import display

    try:
        # looked up at call time: outside Jupyter these modules may be absent or replaced
        import ipywidgets as w
    except ImportError:
        display(fig)
        plt.close(fig)
        return
    widgets = {k: _widget(k, s) for k, s in specs.items()}
    box = w.HBox(list(widgets.values()), layout=w.Layout(flex_flow="row wrap"))
    # Where the sliders cannot be drawn (an executed copy JupyterLab does not trust, a
    # static viewer) the text says what they are instead of the widget's repr.
    bundle = box._repr_mimebundle_()
    bundle["text/plain"] = ("sliders: " + ", ".join(f"{k} = {plain(v, digits=3)}" for k, v in defaults.items())
                            + " (run the notebook in JupyterLab to move them)")
    display(bundle, raw=True)
    handle = display(fig, display_id=True)
    plt.close(fig)

    def redraw(_change) -> None:
        new = draw(**{k: wd.value for k, wd in widgets.items()})
        handle.update(new)
        plt.close(new)

    for wd in widgets.values():
        wd.observe(redraw, names="value")


def print_wrapped(text: str, width: int = 100, indent: str = "  ") -> None:
    """Print ``text`` broken at spaces into lines of at most ``width`` characters (later
    lines indented), so a long result line does not wrap mid-word in a narrow window."""
    print(textwrap.fill(text, width=width, subsequent_indent=indent, break_on_hyphens=False))


def show_report(path: Path | str) -> None:
    """Show a Markdown report with its figure links replaced by their names.

    A notebook cannot show figures linked relative to ``reports/`` (JupyterLab resolves
    links against the notebook's own folder, and serves nothing above the folder it was
    started in), and embedding every figure would make the executed copy heavy; each
    figure is shown by the notebook that draws it, and the report's HTML holds them all.
    """
    text = Path(path).read_text()
    show_markdown(re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", lambda m: f"*[figure `{m[2]}`]*", text))
