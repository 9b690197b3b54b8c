"""Drawing helpers for the classification notebooks (crops, confusion matrices)."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from ..constants import ACTIVITIES, SKELETON_EDGES

ACTIVITY_LABELS = ("none", "texting", "phone call")
CLASS_COLOURS = ("tab:gray", "tab:blue", "tab:orange")


def pedestrian_crop(image: np.ndarray, box, pad: float = 0.08) -> tuple[np.ndarray, np.ndarray]:
    """The box (padded by ``pad`` of its size, clipped to the image) cut from ``image``.

    Returns the crop (h, w, 3) and its top-left corner (2,) in image px, so joints can
    be drawn on it by subtracting the corner.
    """
    x, y, w, h = np.asarray(box, float)
    H, W = image.shape[:2]
    x0, y0 = int(max(0, np.floor(x - pad * w))), int(max(0, np.floor(y - pad * h)))
    x1, y1 = int(min(W, np.ceil(x + w + pad * w))), int(min(H, np.ceil(y + h + pad * h)))
    return image[y0:y1, x0:x1], np.array([x0, y0], float)


def show_crop(ax, image, box, joints=None, title: str = "", frame: str | None = None, pad: float = 0.08,
              fontsize: int = 8) -> None:
    """Draw one pedestrian crop on ``ax``, optionally its skeleton and a coloured frame."""
    crop, corner = pedestrian_crop(image, box, pad)
    ax.imshow(crop)
    if joints is not None:
        j = np.asarray(joints, float) - corner
        for a, b in SKELETON_EDGES:
            ax.plot(j[[a, b], 0], j[[a, b], 1], "-", color="yellow", lw=1.2)
        ax.plot(j[:, 0], j[:, 1], "o", color="red", ms=2.5)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=fontsize)
    if frame is not None:
        for s in ax.spines.values():
            s.set_edgecolor(frame)
            s.set_linewidth(4)


def confusion_panel(ax, cm: np.ndarray, title: str = "", labels=ACTIVITY_LABELS, cmap: str = "Blues") -> None:
    """A confusion matrix (rows = true, columns = predicted) coloured by row fraction,
    each cell annotated with its fraction and count."""
    cm = np.asarray(cm, float)
    frac = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    ax.imshow(frac, vmin=0, vmax=1, cmap=cmap)
    for i in range(cm.shape[0]):
        for j in range(cm.shape[1]):
            ax.text(j, i, f"{frac[i, j]:.2f}\n({int(cm[i, j])})", ha="center", va="center", fontsize=8,
                    color="white" if frac[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(labels)), labels, fontsize=8)
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_xlabel("predicted", fontsize=8)
    ax.set_ylabel("true", fontsize=8)
    ax.set_title(title, fontsize=9)


def class_name(c: int) -> str:
    return ACTIVITIES[int(c)]


def k_decision_figure(image, box, joints, y_true: int, y_neighbours, terms: dict, map_pred: int, fusion_pred: int,
                      fusion_proba, K: int):
    """One test pedestrian at one K: its crop, the classes of its K nearest train poses
    (nearest first, one coloured cell each) and its evidence terms with both decisions.

    ``y_neighbours`` (K,) classes of the neighbours; ``terms`` {"gaze", "hand", "prior"}
    (3,) each, eqs. 7-9 at this K; ``map_pred`` the MAP class (eq. 10); ``fusion_pred`` and
    ``fusion_proba`` (3,) the fusion SVM's class and class probabilities.
    """
    fig = plt.figure(figsize=(11, 3.4), layout="constrained")
    gs = fig.add_gridspec(2, 3, width_ratios=[0.7, 1.6, 1.6], height_ratios=[1, 3])
    show_crop(fig.add_subplot(gs[:, 0]), image, box, joints, f"query: {ACTIVITY_LABELS[y_true]}", fontsize=9)
    ax = fig.add_subplot(gs[0, 1:])
    y_nb = np.asarray(y_neighbours, int)
    ax.imshow(y_nb[None], cmap=ListedColormap(CLASS_COLOURS), vmin=-0.5, vmax=2.5, aspect="auto",
              interpolation="nearest")
    ax.set_yticks([])
    ax.set_xlabel(f"its K = {K} nearest train poses, nearest first (colour = their class)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax = fig.add_subplot(gs[1, 1:])
    prod = np.prod([np.asarray(terms[t], float) for t in ("gaze", "hand", "prior")], axis=0)
    bars = {"gaze, eq. 7": terms["gaze"], "hand, eq. 8": terms["hand"], "prior, eq. 9": terms["prior"],
            "MAP posterior (eq. 10, normalised)": prod / prod.sum() if prod.sum() > 0 else np.full(3, 1 / 3),
            "fusion SVM probability": fusion_proba}
    for k, (name, v) in enumerate(bars.items()):
        ax.bar(np.arange(3) + (k - 2) * 0.16, v, 0.16, label=name)
    ax.set_xticks(range(3), [f"{a} ({c})" for a, c in zip(ACTIVITY_LABELS, ("grey", "blue", "orange"))], fontsize=8)
    ax.set_ylim(0, 1.4)
    ax.legend(fontsize=7, ncol=3, loc="upper center")
    ax.set_title(f"K = {K}: MAP -> {ACTIVITY_LABELS[int(map_pred)]}, fusion -> {ACTIVITY_LABELS[int(fusion_pred)]} "
                 f"(truth: {ACTIVITY_LABELS[y_true]})", fontsize=9)
    return fig


def majority_baseline(y_true) -> tuple[str, float]:
    """The most common activity of ``y_true`` and its share: the accuracy of always answering it."""
    y = np.asarray(y_true, int)
    counts = np.bincount(y, minlength=len(ACTIVITY_LABELS))
    top = int(counts.argmax())
    return ACTIVITY_LABELS[top], float(counts[top] / max(len(y), 1))


def baseline_line(ax, value: float, label: str, span: tuple[float, float] | None = None,
                  colour: str = "black", text: bool = False) -> None:
    """A dashed horizontal line at ``value`` (a baseline accuracy), across the axes or over ``span``
    (x from, x to, data coordinates) only, labelled "<label>: <value>" for the axes' legend (call
    ``ax.legend`` after it), or with ``text`` written just above its right end instead."""
    name = f"{label}: {value:.3f}"
    kw = {"color": colour, "ls": "--", "lw": 1.2, "zorder": 3, "label": None if text else name}
    if span is None:
        ax.axhline(value, **kw)
        x, trans = 0.995, ax.get_yaxis_transform()
    else:
        ax.plot(span, [value, value], **kw)
        x, trans = span[1], ax.transData
    if text:
        ax.text(x, value, name, transform=trans, ha="right", va="bottom", fontsize=7, color=colour, zorder=4,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 1})


def k_sweep_figure(rows, y_true, K_used: dict | None = None):
    """Overall test accuracy of MAP and fusion against K (rows of the ``k_sweep`` table: K, method,
    three per-class accuracies, overall), with always answering the test split's most common
    activity (``y_true``) as a dashed line.  A decision that recognises no pedestrian of some
    class is drawn as a hollow marker.  Returns the figure."""
    fig, ax = plt.subplots(figsize=(6.4, 3.2), layout="constrained")
    name, share = majority_baseline(y_true)
    for method, colour, marker, ms, label in (("map", "tab:purple", "s", 10, "MAP (eq. 10)"),
                                               ("fusion", "tab:green", "o", 6, "SVM late fusion")):
        rs = [r for r in rows if r[1] == method]    # MAP's markers larger: the two may coincide
        ks, acc = [r[0] for r in rs], [r[5] for r in rs]
        ax.plot(ks, acc, "-", color=colour, label=label, lw=2.5 if method == "map" else 1.5)
        for k, r in zip(ks, rs):
            blind = min(r[2:5]) == 0
            ax.plot(k, r[5], marker, color=colour, mfc="white" if blind else colour, ms=ms, mew=1.5)
    ax.plot([], [], "o", color="grey", mfc="white", label="hollow: recognises no pedestrian of some class")
    baseline_line(ax, share, f'always "{name}"')
    ks = sorted({r[0] for r in rows})
    ax.set_xscale("log")
    ax.minorticks_off()
    ax.set_xticks(ks, [f"{k}" + (f"\n(={K_used[k]})" if K_used and K_used.get(k, k) != k else "") for k in ks])
    ax.set_xlabel("K (pose neighbours)")
    ax.set_ylabel("overall test accuracy")
    lo = min([share] + [r[5] for r in rows])
    ax.set_ylim(max(0.0, lo - 0.1), 1.0)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"K sweep: overall accuracy of MAP and fusion against always answering \"{name}\"", fontsize=9)
    return fig
