"""Assemble every table and figure the notebooks wrote into one document.

``build_report(profile)`` reads ``<reports>/tables/*.csv`` and ``<reports>/figures/*.png``
and writes ``<reports>/report.md`` and ``report.html``.  Each of the paper's tables
(II-V) is shown with the paper's row under each of ours; everything else is included as
the stage wrote it.  Items a stage did not produce are listed as missing, with the
notebook that makes them.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from . import constants as C
from . import paths
from .io import read_table, write_text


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
    lines += _claims_section(tdir)
    if run.get("notebooks"):
        lines += ["| notebook | status | seconds |", "|---|---|---|"]
        for name, info in run["notebooks"].items():
            lines.append(f"| {name} | {info.get('status')} | {info.get('seconds', '')} |")
        lines += ["", f"Total: {run.get('total_seconds', '?')} s on this machine.", ""]
    used_tables, used_figs = {"claims"}, set()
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
    text = "\n".join(lines) + "\n"
    md_path = write_text(rdir / "report.md", text)
    write_text(rdir / "report.html", _html(text))
    return md_path


def _claims_section(tdir: Path) -> list[str]:
    """The report's first section: the claims table (notebook 09 writes it) and a sentence per claim."""
    from .claims import claim_sentences, read_claims

    lines = ["## The paper's claims: do they hold here?", ""]
    csv = tdir / "claims.csv"
    if not csv.is_file():
        return lines + ["_Not produced in this run (run `notebooks/09_report.ipynb`; `make seeds` judges the "
                        "claims over several seeds)._", ""]
    md = csv.with_suffix(".md")
    lines += [md.read_text().strip() if md.is_file() else _md_table(*read_table(csv)), ""]
    lines += [f"- {s}" for s in claim_sentences(read_claims(csv))] + [""]
    return lines


def _html(md: str) -> str:
    import mistune

    body = mistune.html(md)
    return ("<!doctype html><html><head><meta charset='utf-8'><title>pedphone report</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
            "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
            "text-align:right}img{max-width:100%}</style></head><body>" + body + "</body></html>\n")
