"""Assemble every table and figure the notebooks wrote into one document.

``build_report(profile)`` reads ``<reports>/tables/*.csv`` and ``<reports>/figures/*.png``
and writes ``<reports>/report.md`` and ``report.html``.  It opens with the paper's claims:
a forest plot of their effects (:func:`claims_forest_plot`, saved as
``figures/claims_forest.png``) above the claims table.  Each of the paper's tables
(II-V) is shown with the paper's row under each of ours; everything else is included as
the stage wrote it.  Items a stage did not produce are listed as missing, with the
notebook that makes them.  The report's tables have their text columns left-aligned.
"""
from __future__ import annotations

import json
import math
import re
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import mistune
import numpy as np
from matplotlib.lines import Line2D

from . import constants as C, paths
from .claims import FAILS, level_label, read_claims
from .io import read_table, save_figure, write_text


@dataclass
class Section:
    notebook: str
    title: str
    paper_tables: dict = field(default_factory=dict)   # table name -> (paper dict, caption)
    figures: tuple = ()                                # figure file stems (prefix match)
    tables: tuple = ()                                 # other table names (prefix match)


SECTIONS = (
    Section("00_dataset.ipynb", "Dataset (paper III, Fig. 2)", figures=("fig2_", "dataset_"),
            tables=("fig2_", "dataset_")),
    Section("01_pose_finetuning.ipynb", "Pose: CPM before and after fine-tuning (IV-A, Table II)",
            paper_tables={"table2_pose_pck": (C.PAPER_TABLE2, "PCK@0.2 per joint")},
            figures=("fig_pose_",), tables=("pose_",)),
    Section("02_hand_localization.ipynb", "Hand localisation (IV-B, Table III, Fig. 4)",
            paper_tables={"table3_hand_windows": ({f"{a:.2f}": v for a, v in C.PAPER_TABLE3.items()},
                                                  "fraction of hands inside the window")},
            figures=("fig4_", "fig_hand_"), tables=("hand_",)),
    Section("03_exemplar_svms.ipynb", "Exemplar SVMs on hand patches (IV-B, Fig. 5)",
            figures=("fig5_matches", "fig_esvm_"), tables=("esvm_", "table_esvm")),
    Section("04_gaze_pathway.ipynb", "Gaze pathway (IV-C, Fig. 5)", figures=("fig5_gaze", "fig_gaze_"),
            tables=("gaze_",)),
    Section("05_pose_neighbours_fusion.ipynb", "Pose neighbours, MAP and late fusion (IV-D, IV-E, Fig. 7)",
            figures=("fig7_", "fig_neighbours", "fig_fusion"), tables=("k_sweep", "fusion_")),
    Section("06_ablation_timing.ipynb", "Cue ablation, timing, examples (VI-A, Table IV, Fig. 8)",
            paper_tables={"table4_cue_ablation": (C.PAPER_TABLE4, "per-class and overall accuracy, K = 100")},
            figures=("fig8_", "fig_errors", "fig_ablation", "fig_cue_sources"),
            tables=("timing", "errors_", "ablation_", "cue_sources", "table4_cue_ablation_annotated")),
    Section("07_gpdm_tracking.ipynb", "GPDM particle-filter tracking (V-A, Fig. 6, Table V)",
            paper_tables={"table5_tracking_pck": (C.PAPER_TABLE5, "PCK@0.2 per joint on the test sequences")},
            figures=("fig6_", "fig_tracking"), tables=("table5b_", "tracking_", "cmu_")),
    Section("08_sequential_activity.ipynb", "Per-frame activity in sequences (V-B, VI-C, Fig. 9)",
            figures=("fig9_", "fig_sequence"), tables=("sequence_",)),
    Section("10_real_photos.ipynb", "Real photos: Stanford 40 Actions", figures=("fig_real",), tables=("real_",)),
    Section("11_own_photos_video.ipynb", "A trained model on photos and street video (IV, V-A)", figures=("fig11_",),
            tables=("apply_",)),
)


def _float(s: str) -> float | None:
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return None if math.isnan(v) else v


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.3f}"
    f = _float(v)
    return f"{f:.3f}" if f is not None and isinstance(v, str) and "." in v else str(v)


def _md_table(columns, rows) -> str:
    out = ["| " + " | ".join(map(str, columns)) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    out += ["| " + " | ".join(_cell(v) for v in r) + " |" for r in rows]
    return "\n".join(out)


def compare_with_paper(csv_path: Path, paper: dict) -> str:
    """Markdown: every row of our table, followed by the paper's row of the same name.

    Our table's first column names the row; the paper's values are matched to our first
    numeric columns in order.
    """
    columns, rows = read_table(csv_path)
    has_paper = any("paper" in c.lower() for c in columns) or any(
        str(v).strip().lower().startswith("paper") for r in rows for v in r[:2])
    if has_paper:  # the stage already set the paper's numbers beside its own
        md = csv_path.with_suffix(".md")
        return md.read_text().strip() if md.is_file() else _md_table(columns, rows)
    n = len(next(iter(paper.values())))
    out_rows = []
    for r in rows:
        key = r[0]
        out_rows.append([f"{key} (this run)"] + r[1:])
        match = _match_key(key, paper)
        if match is not None:
            vals = list(paper[match]) + [""] * (len(columns) - 1 - n)
            out_rows.append([f"{key} (paper)"] + vals[: len(columns) - 1])
    return _md_table(columns, out_rows)


def _norm(key) -> str:
    return "".join(ch for ch in str(key).lower() if ch.isalnum() or ch == ".")


def _match_key(key: str, paper: dict):
    k = _norm(key)
    for p in paper:
        if _norm(p) == k or _norm(p).replace("_", "") == k.replace("ours", ""):
            return p
        fk, fp = _float(k), _float(str(p))
        if fk is not None and fp is not None and abs(fk - fp) < 1e-9:
            return p
    return None


def build_report(profile: str = "full") -> Path:
    rdir = paths.reports_dir(profile)
    tdir, fdir = rdir / "tables", rdir / "figures"
    run = {}
    if (rdir / "run.json").is_file():
        run = json.loads((rdir / "run.json").read_text())
    lines = ["# pedphone: the paper's tables and figures, regenerated", ""]
    lines.append(f"Profile `{profile}`" + (f", seed {run.get('seed')}, commit `{run.get('commit')}`" if run else "")
                 + ". Every number below was measured by the notebooks of this run (the claims table: over the "
                 "seeds its note names); the paper's numbers (Rangesh & Trivedi) stand under ours for comparison.")
    lines.append("")
    lines += _claims_section(tdir, fdir)
    if run.get("notebooks"):
        lines += ["| notebook | status | seconds |", "|---|---|---|"]
        for name, info in run["notebooks"].items():
            lines.append(f"| {name} | {info.get('status')} | {info.get('seconds', '')} |")
        lines += ["", f"Total: {run.get('total_seconds', '?')} s on this machine.", ""]
    used_tables, used_figs = {"claims"}, {CLAIMS_FIGURE}
    all_tables = sorted(p.stem for p in tdir.glob("*.csv")) if tdir.is_dir() else []
    all_figs = sorted(p.name for p in fdir.glob("*.png")) if fdir.is_dir() else []
    for sec in SECTIONS:
        lines += [f"## {sec.title}", "", f"Notebook: `notebooks/{sec.notebook}`.", ""]
        missing = []
        for name, (paper, caption) in sec.paper_tables.items():
            csv = tdir / f"{name}.csv"
            if csv.is_file():
                lines += [f"**{name}** ({caption})", "", compare_with_paper(csv, paper), ""]
                used_tables.add(name)
            else:
                missing.append(f"table `{name}`")
        for name in all_tables:
            if name.endswith("_vs_paper"):
                used_tables.add(name)  # the report puts the paper's numbers beside ours itself
                continue
            if name in used_tables or not any(name.startswith(p) for p in sec.tables):
                continue
            md = tdir / f"{name}.md"
            body = md.read_text().strip() if md.is_file() else _md_table(*read_table(tdir / f"{name}.csv"))
            lines += [f"**{name}**", "", body, ""]
            used_tables.add(name)
        figs = [f for f in all_figs if any(f.startswith(p) for p in sec.figures) and f not in used_figs]
        for f in figs:
            lines += [f"![{f}](figures/{f})", ""]
            used_figs.add(f)
        if not figs:
            missing.append("figures")
        if missing:
            lines += [f"_Not produced in this run: {', '.join(missing)} (run `notebooks/{sec.notebook}`)._", ""]
    rest_t = [t for t in all_tables if t not in used_tables]
    rest_f = [f for f in all_figs if f not in used_figs]
    if rest_t or rest_f:
        lines += ["## Other results", ""]
        for name in rest_t:
            md = tdir / f"{name}.md"
            body = md.read_text().strip() if md.is_file() else _md_table(*read_table(tdir / f"{name}.csv"))
            lines += [f"**{name}**", "", body, ""]
        lines += [f"![{f}](figures/{f})\n" for f in rest_f]
    text = align_text_columns("\n".join(lines) + "\n")
    md_path = write_text(rdir / "report.md", text)
    write_text(rdir / "report.html", _html(text))
    return md_path


def _claims_section(tdir: Path, fdir: Path) -> list[str]:
    """The report's first section: the claims' forest plot (drawn here into ``fdir``) above
    the claims table (notebook 09 writes it)."""
    lines = ["## The paper's claims: do they hold here?", ""]
    csv = tdir / "claims.csv"
    if not csv.is_file():
        return lines + ["_Not produced in this run (run `notebooks/09_report.ipynb`; `make seeds` judges the "
                        "claims over several seeds)._", ""]
    rows = read_claims(csv)
    fig = claims_forest_plot(rows)
    save_figure(fig, fdir / CLAIMS_FIGURE)
    plt.close(fig)
    pct = level_label(rows[0]["level"] if rows else None)
    lines += [f"![The paper's claims at a glance: effects, {pct} intervals and bounds](figures/{CLAIMS_FIGURE})", ""]
    md = csv.with_suffix(".md")
    lines += [md.read_text().strip() if md.is_file() else _md_table(*read_table(csv)), ""]
    return lines


# ------------------------------------------------------------------ the claims' forest plot
CLAIMS_FIGURE = "claims_forest.png"
# Okabe-Ito colours (distinguishable with the common colour-vision deficiencies)
VERDICT_COLOURS = {"holds": "#009E73", "holds in direction, not significant": "#E69F00",
                   "does not hold": "#D55E00", "not measured": "#9a9a9a"}
LABEL_WIDTH = 52    # characters per line of a claim's label


def _verdict_kind(verdict: str) -> str:
    """The verdict constant of a claims row (a failed side condition reads "does not hold (...)")."""
    v = str(verdict).strip()
    if v in VERDICT_COLOURS:
        return v
    return FAILS if v.startswith(FAILS) else "not measured"


def _finite(*values) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def claims_forest_plot(rows: list[dict], title: str | None = None):
    """A forest plot of the claims: one row per claim, top to bottom in table order.

    ``rows``: the claims as :func:`claims.read_claims` gives them (keys ``claim``, ``effect``,
    ``ci_low``, ``ci_high``, ``bound``, ``ceiling_effect``, ``verdict``, ``seeds``; NaN where
    not measured).  Each row shows the pooled effect (a dot coloured by verdict) with its 95 %
    interval (a bar), the bound it must clear (a black tick) and, where measured, the same
    effect with the annotated joints (a hollow diamond; one beyond the scale sits at its edge
    with its value).  A claim not measured is listed in grey without a point.  Claims whose
    numbers lie outside [-1, 1] (another unit, e.g. ms) get a panel of their own below, so
    they do not squash the others' scale.

    Returns the matplotlib Figure; its artists carry gids ``effect``, ``interval``, ``bound``
    and ``ceiling`` (one per drawn item), and each panel's y tick labels are its claims.
    """
    if not rows:
        raise ValueError("claims_forest_plot: no claims rows given")
    unit = [r for r in rows if all(abs(v) <= 1 for v in _forest_numbers(r))]
    groups = [g for g in (unit, [r for r in rows if r not in unit]) if g]
    labels = [[textwrap.fill(str(r["claim"]), LABEL_WIDTH, break_on_hyphens=False) for r in g] for g in groups]
    # a row's height follows its label's lines, so long claims do not overlap
    heights = [[max(1.0, 0.5 + 0.36 * lab.count("\n")) for lab in g] for g in labels]
    fig, axes = plt.subplots(len(groups), 1, figsize=(11, 0.42 * sum(map(sum, heights)) + 1.3 * len(groups) + 0.6),
                             squeeze=False, gridspec_kw={"height_ratios": [sum(h) + 1.2 for h in heights]})
    for ax, g, lab, hs in zip(axes[:, 0], groups, labels, heights):
        # the scale follows the effects, intervals and bounds, not the ceilings
        span = _finite(0.0, *(v for r in g for v in _forest_numbers(r)))
        pad = 0.06 * (max(span) - min(span) or 1.0)
        x_lim = (min(span) - pad, max(span) + pad)
        ys = np.cumsum(hs) - np.asarray(hs) / 2
        for k, (r, y, h) in enumerate(zip(g, ys, hs)):
            if k % 2 == 0:
                ax.axhspan(y - h / 2, y + h / 2, color="#f2f2f2", zorder=0, lw=0)
            _forest_row(ax, r, y, x_lim)
        ceilings = _finite(0.0, *(r.get("ceiling_effect") for r in g))
        room = (2 * pad if min(ceilings) < x_lim[0] else 0.0, 2 * pad if max(ceilings) > x_lim[1] else 0.0)
        ax.set_xlim(x_lim[0] - room[0], x_lim[1] + room[1])    # room for an off-scale ceiling's value
        ax.set_ylim(float(np.sum(hs)), 0)                       # first claim on top, as in the table
        ax.axvline(0, color="#777777", lw=1, ls="--", zorder=1)
        ax.set_yticks(ys, lab, fontsize=10)
        for tick, r in zip(ax.get_yticklabels(), g):
            if _verdict_kind(r["verdict"]) == "not measured":
                tick.set_color(VERDICT_COLOURS["not measured"])
        ax.tick_params(axis="y", length=0)
        ax.tick_params(axis="x", labelsize=10)
        ax.grid(axis="x", color="#dddddd", lw=0.6)
        ax.set_axisbelow(True)
        for side in ("top", "right", "left"):
            ax.spines[side].set_visible(False)
    axes[0, 0].set_xlabel("effect (oriented: larger supports the claim)", fontsize=10.5)
    if len(groups) > 1:
        axes[-1, 0].set_xlabel("effect in the claim's own unit (see the table)", fontsize=10.5)
    n_seeds = max((len(str(r.get("seeds", "")).split()) for r in rows), default=0)
    over = f"over {n_seeds} seeds" if n_seeds > 1 else "on one run"
    axes[0, 0].set_title(title or f"The paper's claims, judged {over}: a claim holds when its whole interval clears "
                         "its bound", fontsize=12, loc="left")
    handles = [Line2D([], [], marker="o", ls="-", lw=3, ms=9, color=c, mec="black", mew=0.8, label=v)
               for v, c in VERDICT_COLOURS.items() if v != "not measured"]
    handles += [Line2D([], [], marker="|", ls="none", ms=16, mew=2.6, color="black", label="bound to clear"),
                Line2D([], [], marker="D", ls="none", ms=7.5, mfc="none", mec="#333333", mew=1.5,
                       label="the same effect with annotated joints")]
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=10, frameon=False, bbox_to_anchor=(0.5, 0))
    return fig


def _forest_numbers(r: dict) -> list[float]:
    """The finite numbers of a claims row that set its panel's scale."""
    return _finite(r.get("effect"), r.get("ci_low"), r.get("ci_high"), r.get("bound"))


def _forest_row(ax, r: dict, y: float, x_lim: tuple[float, float]) -> None:
    """Draw one claim at height ``y``: bound tick, interval, effect, ceiling (or "not measured")."""
    kind = _verdict_kind(r["verdict"])
    colour = VERDICT_COLOURS[kind]
    if kind == "not measured" or not _finite(r.get("effect")):
        ax.text(0.5, y, "not measured", transform=ax.get_yaxis_transform(), ha="center", va="center",
                color=colour, style="italic", fontsize=10)
        return
    if _finite(r.get("bound")):
        b = float(r["bound"])
        ax.plot([b, b], [y - 0.3, y + 0.3], color="black", lw=2.6, solid_capstyle="butt", zorder=3, gid="bound")
    lo_hi = _finite(r.get("ci_low"), r.get("ci_high"))
    if len(lo_hi) == 2:   # one seed without a within-seed variance has none
        ax.plot(lo_hi, [y, y], color=colour, lw=3, solid_capstyle="round", zorder=4, gid="interval")
    ax.plot([float(r["effect"])], [y], "o", ms=9, color=colour, mec="black", mew=0.8, zorder=5, gid="effect")
    if _finite(r.get("ceiling_effect")):
        c = float(r["ceiling_effect"])
        x = min(max(c, x_lim[0]), x_lim[1])
        # a little below the row's line, so an effect close to its ceiling stays visible
        ax.plot([x], [y + 0.24], "D", ms=7.5, mfc="none", mec="#333333", mew=1.5, zorder=6, gid="ceiling")
        if x != c:
            right = c > x
            ax.annotate(f"\u2192 {c:+.2f}" if right else f"{c:+.2f} \u2190", (x, y + 0.24),
                        xytext=(8 if right else -8, 0), textcoords="offset points", ha="left" if right else "right",
                        va="center", fontsize=9, color="#333333")


_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?%?$")


def align_text_columns(md: str) -> str:
    """Left-align the text columns of every Markdown table in ``md`` (``|:---|``).

    A column is text when one of its body cells (bold markers stripped) is neither empty,
    ``-`` nor a number; number columns keep their delimiter.  Only the delimiter rows change,
    so the stage's own ``.md`` files stay as written.
    """
    lines = md.split("\n")
    delim = re.compile(r"^\|(\s*:?-{3,}:?\s*\|)+\s*$")
    for i in range(1, len(lines)):
        if not delim.match(lines[i]) or not lines[i - 1].lstrip().startswith("|"):
            continue
        body = []
        for line in lines[i + 1:]:
            if not line.lstrip().startswith("|"):
                break
            body.append([c.strip().strip("*").strip() for c in line.strip().strip("|").split("|")])
        specs = [c.strip() for c in lines[i].strip().strip("|").split("|")]
        text = [any(j < len(r) and r[j] not in ("", "-") and not _NUMBER.match(r[j]) for r in body)
                for j in range(len(specs))]
        lines[i] = "|" + "|".join(":---" if t and ":" not in s else s for s, t in zip(specs, text)) + "|"
    return "\n".join(lines)


def _html(md: str) -> str:
    body = mistune.html(md)
    return ("<!doctype html><html><head><meta charset='utf-8'><title>pedphone report</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
            "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
            "text-align:right}img{max-width:100%}</style></head><body>" + body + "</body></html>\n")
