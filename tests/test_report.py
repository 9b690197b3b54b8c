"""The report's opening: the claims' forest plot above the claims table, and its table alignment."""
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from pedphone_lib import claims, report  # noqa: E402

NAN = math.nan


def _row(claim, effect, low, high, bound, verdict, ceiling=NAN):
    return {"key": claim.replace(" ", "_"), "claim": claim, "paper": "Table IV", "ours": "accuracy",
            "ours_mean": 0.7 if math.isfinite(effect) else NAN, "ours_sd": 0.01, "seeds": "0 1 2",
            "effect": effect, "ci_low": low, "ci_high": high, "bound": bound, "test": claims.TEST_T,
            "ceiling_effect": ceiling, "verdict": verdict}


@pytest.fixture
def rows():
    """Every verdict kind, a side condition's failure, a missing measurement, a ceiling off the
    scale and one near its effect, a claim without an interval and one in another unit (ms)."""
    return [
        _row("fusion beats MAP at K = 25, a claim with a name long enough to need wrapping onto a second line",
             0.10, 0.05, 0.15, 0.0, claims.HOLDS, ceiling=0.68),
        _row("hands add to pose", 0.02, -0.01, 0.05, 0.0, claims.DIRECTION_ONLY, ceiling=0.021),
        _row("fine-tuning raises PCK", -0.03, -0.06, 0.00, 0.0, f"{claims.FAILS} (a joint falls)"),
        _row("tracking no worse", -0.001, NAN, NAN, -0.01, claims.HOLDS),
        _row("sequential follows the activity", NAN, NAN, NAN, -0.05, claims.NOT_MEASURED),
        _row("about 4 ms per pedestrian", -1.3, -5.3, 2.6, 0.0, claims.FAILS),
    ]


def _gids(fig, gid):
    return [ln for ax in fig.axes for ln in ax.lines if ln.get_gid() == gid]


def test_forest_plot_has_a_row_per_claim_and_a_point_per_measured_claim(rows):
    fig = report.claims_forest_plot(rows)
    try:
        # the claims in [-1, 1] on one panel, the ms claim on its own
        assert len(fig.axes) == 2
        labels = [t.get_text() for ax in fig.axes for t in ax.get_yticklabels()]
        assert [lab.replace("\n", " ") for lab in labels] == [r["claim"] for r in rows]
        assert "\n" in labels[0] and max(len(line) for lab in labels for line in lab.split("\n")) <= report.LABEL_WIDTH
        assert len(_gids(fig, "effect")) == 5                     # all but the one not measured
        assert len(_gids(fig, "bound")) == 5
        assert len(_gids(fig, "interval")) == 4                   # one claim has no interval
        assert len(_gids(fig, "ceiling")) == 2
        # the point's colour follows the verdict; a failed side condition counts as failing
        colours = [ln.get_color() for ln in _gids(fig, "effect")]
        assert colours[:3] == [report.VERDICT_COLOURS[v] for v in (claims.HOLDS, claims.DIRECTION_ONLY, claims.FAILS)]
        # the not-measured claim is listed in grey, with no point
        grey = [t for t in fig.axes[0].get_yticklabels() if t.get_text().startswith("sequential")]
        assert grey[0].get_color() == report.VERDICT_COLOURS[claims.NOT_MEASURED]
        texts = [t.get_text() for t in fig.axes[0].texts]
        assert "not measured" in texts
        # the off-scale ceiling sits inside the axis, its value written beside it
        lo, hi = fig.axes[0].get_xlim()
        assert all(lo <= ln.get_xdata()[0] <= hi for ln in _gids(fig, "ceiling"))
        assert any("+0.68" in t for t in texts)
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        assert claims.HOLDS in legend and claims.DIRECTION_ONLY in legend and claims.FAILS in legend
    finally:
        plt.close(fig)


def test_forest_plot_refuses_no_rows():
    with pytest.raises(ValueError, match="no claims"):
        report.claims_forest_plot([])


def test_claims_section_opens_with_the_figure_and_no_repeated_sentences(rows, tmp_path):
    tdir, fdir = tmp_path / "tables", tmp_path / "figures"
    claims.write_claims(rows, tdir)
    lines = report._claims_section(tdir, fdir)
    text = "\n".join(lines)
    assert (fdir / report.CLAIMS_FIGURE).is_file()
    image = f"](figures/{report.CLAIMS_FIGURE})"
    assert image in text and text.index(image) < text.index("| claim |")   # the picture above the table
    for sentence in claims.claim_sentences(claims.read_claims(tdir / "claims.csv")):
        assert sentence not in text
    assert not any(line.startswith("- ") for line in lines)


def test_build_report_embeds_the_figure_once_and_left_aligns_text(rows, tmp_path, monkeypatch):
    monkeypatch.setenv("PEDPHONE_REPORTS", str(tmp_path))
    claims.write_claims(rows, tmp_path / "tables")
    md = report.build_report("full").read_text()
    assert md.count(f"figures/{report.CLAIMS_FIGURE}") == 1          # not again under "Other results"
    delim = next(line for line in md.splitlines() if line.startswith("|---") or line.startswith("|:--"))
    assert delim == "|:---|:---|:---|:---|---|:---|"    # text left; "with annotated joints" holds numbers
    html = (tmp_path / "report.html").read_text()
    assert f'src="figures/{report.CLAIMS_FIGURE}"' in html and 'style="text-align:left"' in html


def test_align_text_columns_leaves_numbers_and_other_lines():
    md = "intro | not a table\n\n| name | value | note |\n|---|---|---|\n| a | 0.5 | x |\n| **b** | -1e-3 | - |\n"
    out = report.align_text_columns(md)
    assert out.splitlines()[3] == "|:---|---|:---|"
    assert out.splitlines()[:3] == md.splitlines()[:3] and out.splitlines()[4:] == md.splitlines()[4:]
    assert report.align_text_columns(out) == out
