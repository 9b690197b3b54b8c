"""Drawing helpers for the classification notebooks (crops, confusion matrices)."""
from __future__ import annotations

import numpy as np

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
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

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
