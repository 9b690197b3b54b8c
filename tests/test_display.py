"""How results are shown: plain numbers, tables from the stage's files, knobs, lab settings, pictures' choices."""
import json
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pedphone_lib import display, io, labsettings, runner  # noqa: E402
from pedphone_lib.hands.figures import pick_matches  # noqa: E402
from pedphone_lib.tracking.figures import fig6_models, heatmap_extent  # noqa: E402


def test_plain_turns_numpy_values_into_python_ones():
    out = display.plain({np.str_("none"): np.float64(0.1234), "n": np.int64(714), "v": np.arange(2),
                         "t": (np.float32(0.5), [np.bool_(True)])}, digits=2)
    assert out == {"none": 0.12, "n": 714, "v": [0, 1], "t": (0.5, [True])}
    assert repr(out) == "{'none': 0.12, 'n': 714, 'v': [0, 1], 't': (0.5, [True])}"
    assert all(type(k) is str for k in out)


def test_show_table_shows_the_markdown_the_stage_wrote(tmp_path, capsys):
    io.write_table("t", [["a", 0.5, float("nan")]], ["name", "x", "y"], tmp_path, title="T", note="n")
    io.write_table("u", [["a_b", 1]], ["long_name", "n"], tmp_path)
    display.show_table("u", tmp_path)
    assert capsys.readouterr().out == "| long name | n |\n|---|---|\n| a_b | 1 |\n\n"   # the header wraps
    display.show_table("t", tmp_path)
    shown = capsys.readouterr().out
    assert shown == (tmp_path / "t.md").read_text() + "\n"
    assert "| a | 0.500 |  |" in shown and shown.startswith("**T**")
    with pytest.raises(FileNotFoundError, match="table 'missing'"):
        display.show_table("missing", tmp_path)


def test_show_rows_renders_like_write_table(tmp_path, capsys):
    display.show_rows([[1, 2.0]], ["a", "b"], digits=1)
    assert capsys.readouterr().out == "| a | b |\n|---|---|\n| 1 | 2.0 |\n\n"


def test_print_wrapped_keeps_lines_short(capsys):
    display.print_wrapped("word " * 60, width=50)
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) > 3 and max(map(len, lines)) <= 50


def test_short_path_is_relative_to_the_checkout():
    assert display.short_path(runner.NOTEBOOK_DIR / "00_dataset.ipynb") == "notebooks/00_dataset.ipynb"
    assert display.short_path("/somewhere/else/file.txt") == "file.txt"


def test_knobs_outside_a_notebook_draw_the_defaults_once_and_save_them(tmp_path, monkeypatch):
    monkeypatch.setattr(plt, "show", lambda: None)
    calls = []

    def draw(alpha, K):
        calls.append((alpha, K))
        fig, ax = plt.subplots()
        ax.plot([0, 1], [alpha, K])
        return fig

    display.knobs(draw, save_to=tmp_path / "f.png", alpha=display.slider(0.0, 1.0, 0.1, 0.3),
                  K=display.choice([25, 100], 100))
    assert calls == [(0.3, 100)] and (tmp_path / "f.png").stat().st_size > 0
    assert display.slider(1, 9, 1, 3)["kind"] == "int" and display.slider(1, 9, 0.5, 3)["kind"] == "float"
    with pytest.raises(ValueError, match="not one of"):
        display.choice([25, 100], 50)
    plt.close("all")


def test_lab_settings_turn_the_news_off(tmp_path):
    path = labsettings.install(prefix=tmp_path)
    assert path == tmp_path / "share" / "jupyter" / "lab" / "settings" / "overrides.json"
    settings = json.loads(path.read_text())
    assert settings["@jupyterlab/apputils-extension:notification"]["fetchNews"] == "false"


def test_kernels_start_on_ipc_sockets_where_there_are_some():
    cfg = runner._kernel_config()
    if runner.os.name == "posix":
        assert cfg.KernelManager.transport == "ipc"
    else:
        assert "KernelManager" not in cfg


def _model(n):
    return SimpleNamespace(X_=np.zeros((n, 2)))


def test_fig6_passes_over_a_mirror_image_of_a_panel_already_shown():
    bank = {"none/towards": _model(80), "none/left": _model(60), "texting/left": _model(40),
            "none/right": _model(60)}
    sources = {"none/towards": frozenset({("s0", False, 0, 80)}), "none/right": frozenset({("s1", False, 0, 60)}),
               "none/left": frozenset({("s1", True, 0, 60)}), "texting/left": frozenset({("s1", True, 60, 40)})}
    # left comes before right in the bins: the plain-walking left model is shown, and the right
    # one, its mirror image, still is (no other right model); add another right model: it wins
    assert fig6_models(bank, sources) == {"towards": "none/towards", "left": "none/left", "away": None,
                                          "right": "none/right"}
    bank["phone_call/right"], sources["phone_call/right"] = _model(50), frozenset({("s1", False, 120, 50)})
    assert fig6_models(bank, sources)["right"] == "phone_call/right"     # the same walker, other frames


def test_pick_matches_takes_right_and_wrong_transfers_once_per_exemplar():
    best = np.array([[0, 1], [2, 0], [3, -1]])
    p_best = np.array([[0.9, 0.8], [0.7, 0.95], [0.6, 0.0]])
    obj = np.array([[1, 1], [2, 1], [1, 0]])
    truth = np.array([[1, 2], [2, 1], [3, 0]])
    picks = pick_matches(best, p_best, obj, truth, n_right=2, n_wrong=2)
    right = [(k, h) for k, h, ok in picks if ok]
    wrong = [(k, h) for k, h, ok in picks if not ok]
    assert all(obj[kh] == truth[kh] for kh in right) and all(obj[kh] != truth[kh] for kh in wrong)
    assert len({best[k, h] for k, h, _ in picks}) == len(picks)     # each exemplar once
    assert right == [(1, 1), (1, 0)] and wrong == [(0, 1), (2, 0)]    # cellphone hands first, then by p
    assert picks.index((right[0][0], right[0][1], True)) < picks.index((wrong[0][0], wrong[0][1], False))


def test_heatmap_extent_maps_cells_back_to_image_pixels():
    A = np.array([[0.5, 0.0, -10.0], [0.0, 0.5, -20.0]])     # heatmap = image / 2 - offset
    left, right, bottom, top = heatmap_extent(A, (4, 6))
    assert (left, top) == pytest.approx((19.0, 39.0)) and (right, bottom) == pytest.approx((31.0, 47.0))


def test_knobs_in_a_notebook_redraw_the_figure_in_place(monkeypatch):
    import ipywidgets
    from IPython import display as ipy_display

    monkeypatch.setattr(display, "_in_ipython", lambda: True)
    boxes, updates, draws = [], [], []
    real_box = ipywidgets.HBox
    monkeypatch.setattr(ipywidgets, "HBox", lambda children, **kw: boxes.append(children) or real_box(children, **kw))
    monkeypatch.setattr(ipy_display.DisplayHandle, "update", lambda self, obj, **kw: updates.append(obj))
    # outside a kernel IPython's display() prints and returns no handle: stand in for the kernel's
    monkeypatch.setattr(ipy_display, "display", lambda *o, display_id=None, **kw:
                        ipy_display.DisplayHandle() if display_id else None)

    def draw(alpha, K):
        draws.append((alpha, K))
        return plt.figure()

    display.knobs(draw, alpha=display.slider(0.0, 1.0, 0.1, 0.3), K=display.choice([25, 100], 100))
    alpha_slider, k_slider = boxes[0]
    assert isinstance(alpha_slider, ipywidgets.FloatSlider) and isinstance(k_slider, ipywidgets.SelectionSlider)
    k_slider.value = 25
    assert draws == [(0.3, 100), (0.3, 25)] and len(updates) == 1
    assert not plt.get_fignums()          # every drawn figure is closed: none is shown twice
