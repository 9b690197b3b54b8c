"""Figures of the real-photo method: photos with their cues, confusion matrices, accuracies against the baselines."""
from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..classify.figures import baseline_line, confusion_panel, majority_baseline, pedestrian_crop
from ..constants import ACTIVITIES, N_CLASSES
from ..data.schema import PedestrianSet
from ..gaze.figures import show_gaze
from ..metrics import balanced_accuracy, confusion_matrix, overall_accuracy
from ..figures import draw_skeleton


def show_in_image_frame(ax, image, box, pad: float = 0.08):
    """Show the person box (padded) of ``image`` on ``ax`` in image coordinates, so joints
    and boxes in image px can be drawn over it unchanged."""
    crop, (x0, y0) = pedestrian_crop(image, box, pad)
    x1, y1 = x0 + crop.shape[1], y0 + crop.shape[0]
    ax.imshow(crop, extent=(x0, x1, y1, y0))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y1, y0)
    ax.set_xticks([])
    ax.set_yticks([])


def plot_examples(ds: PedestrianSet, images: Sequence[np.ndarray], rows: Sequence[int], pred: np.ndarray,
                  cv: dict, gaze_maps: np.ndarray | None = None, frame_scale: float = 1.0):
    """Right and wrong predictions with their cues, one column per photo.

    Top: the photo with the estimated skeleton, the two hand windows (the colour says how
    strongly the best hand exemplar matched: yellow weak, red strong) and a green (right)
    or red (wrong) frame with the predicted and true class.  Middle: the gaze map over the
    person (when ``gaze_maps`` (N, 13, 13) is given).  Bottom: the held-out evidence terms
    (gaze eq. 7, hand eq. 8, pose prior eq. 9) for each class.
    """
    rows = list(rows)
    n_r = 3 if gaze_maps is not None else 2
    fig, axes = plt.subplots(n_r, len(rows), figsize=(2.1 * len(rows), 2.3 * n_r),
                             gridspec_kw={"height_ratios": [1.6] + [1.0] * (n_r - 1)}, squeeze=False)
    y = np.asarray(ds.activity)
    short = {0: "none", 1: "texting", 2: "call"}
    cmap = plt.get_cmap("autumn_r")
    for k, i in enumerate(rows):
        ax = axes[0, k]
        show_in_image_frame(ax, images[i], ds.boxes[i])
        draw_skeleton(ax, cv["cues"].joints[i], lw=1.2, ms=2.5)
        for h in range(2):
            wdw = cv["cues"].hand.windows[i, h]
            if np.isfinite(wdw).all():
                ax.add_patch(plt.Rectangle(wdw[:2], wdw[2], wdw[3], fill=False, lw=1.4,
                                           color=cmap(float(cv["best_p"][i, h]))))
        ok = pred[i] == y[i]
        for s in ax.spines.values():
            s.set_color("#2ca02c" if ok else "#d62728")
            s.set_linewidth(3)
        cls = f"{ds.class_names[i]}\n" if hasattr(ds, "class_names") else ""
        ax.set_title(f"{cls}pred {short[int(pred[i])]} / true {short[int(y[i])]}", fontsize=7,
                     color="#2ca02c" if ok else "#d62728")
        if gaze_maps is not None:
            show_gaze(axes[1, k], images[i], ds.boxes[i], gaze_maps[i], frame_scale)
            axes[1, k].set_xticks([])
            axes[1, k].set_yticks([])
            if k == 0:
                axes[1, k].set_ylabel("gaze map", fontsize=7)
        ax = axes[-1, k]
        xs = np.arange(N_CLASSES)
        for j, (term, col) in enumerate((("gaze", "#5e5ce6"), ("hand", "#ff9f0a"), ("prior", "#30b0c7"))):
            ax.bar(xs + (j - 1) * 0.27, cv["terms"][term][i], 0.27, color=col, label=term if k == 0 else None)
        ax.set_xticks(xs)
        ax.set_xticklabels(["none", "text", "call"], fontsize=7)
        ax.set_ylim(0, 1.05)
        ax.tick_params(axis="y", labelsize=6)
        if k == 0:
            ax.legend(fontsize=6, loc="upper left", frameon=False)
            ax.set_ylabel("evidence", fontsize=7)
    fig.tight_layout()
    return fig


def plot_confusions(y_true, preds: dict[str, np.ndarray], titles: dict[str, str] | None = None):
    """One confusion-matrix panel per method (rows true, columns predicted, counts), each titled
    with its overall and balanced accuracy; the figure's title gives both for always answering the
    most common activity, the baseline every panel is read against."""
    fig, axes = plt.subplots(1, len(preds), figsize=(2.6 * len(preds), 3.0), squeeze=False, layout="constrained")
    for ax, (name, p) in zip(axes[0], preds.items()):
        cm = confusion_matrix(y_true, p, N_CLASSES)
        acc, bal = overall_accuracy(y_true, p), balanced_accuracy(y_true, p)
        confusion_panel(ax, cm, f"{(titles or {}).get(name, name)}\noverall {acc:.3f}, balanced {bal:.3f}")
    top, share = majority_baseline(y_true)
    fig.suptitle(f"always answering \"{top}\" would score overall {share:.3f}, balanced {1 / N_CLASSES:.3f}",
                 fontsize=9)
    return fig


def plot_balanced_accuracy(summaries: dict[str, dict], baseline: str | None = None):
    """Balanced accuracy of each method (``summaries``: name -> :func:`~pedphone_lib.metrics.accuracy_summary`),
    one horizontal bar each, against always answering one class (1 / classes, dashed) and, when
    ``baseline`` names one of the methods, that method's value (dotted).  A method that recognises
    no photo of some class is hatched.  Returns the figure."""
    names = list(summaries)
    bal = [summaries[n]["balanced_accuracy"] for n in names]
    fig, ax = plt.subplots(figsize=(7.0, 0.42 * len(names) + 1.6), layout="constrained")
    for i, n in enumerate(names):
        blind = min(summaries[n]["per_class_accuracy"].values()) == 0
        ax.barh(i, bal[i], color="tab:grey" if n == baseline else "tab:blue", hatch="//" if blind else None,
                edgecolor="white")
        ax.text(bal[i] + 0.01, i, f"{bal[i]:.3f}" + ("  (a class never recognised)" if blind else ""),
                va="center", fontsize=7, zorder=4,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1})
    chance = 1 / N_CLASSES
    ax.axvline(chance, color="black", ls="--", lw=1.2, label=f'always "none": {chance:.3f}')
    if baseline in summaries:
        v = summaries[baseline]["balanced_accuracy"]
        ax.axvline(v, color="tab:red", ls=":", lw=1.4, label=f"{baseline}: {v:.3f}")
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    fig.legend(fontsize=7, loc="outside lower center", ncol=2, title="baselines", title_fontsize=7)
    ax.set_xlabel("balanced accuracy (mean recall over the three activities), cross-validated")
    ax.set_title("balanced accuracy of each method against the baselines", fontsize=9)
    return fig


def plot_learning_curve(points: np.ndarray, baselines: dict[str, float] | None = None):
    """Held-out PCK and fusion balanced accuracy against the number of real people in the pose
    pre-training: every draw (dots) and the mean per size (line), from the (P, 6) rows of
    :func:`~pedphone_lib.realphoto.pretrain.learning_curve`; the accuracy panel carries always
    answering one class (1 / classes) and each of ``baselines`` (label -> balanced accuracy) as
    labelled dashed lines.  Returns the figure."""

    sizes = np.unique(points[:, 0])
    fig, axes = plt.subplots(1, 2, figsize=(7.5, 2.8))
    for ax, col, label in ((axes[0], 2, "held-out PCK@0.2 (mean)"), (axes[1], 5, "fusion balanced accuracy")):
        ax.plot(points[:, 0], points[:, col], "o", alpha=0.5)
        ax.plot(sizes, [points[points[:, 0] == n, col].mean() for n in sizes], "-")
        ax.set_xscale("log")
        ax.minorticks_off()    # the log axis's own labels (4 x 10^2 ...) crowd: label the sizes tried
        ax.set_xticks(sizes, [f"{int(n):,}" for n in sizes])
        ax.set_xlabel("real people in pose pre-training")
        ax.set_ylabel(label)
    baseline_line(axes[1], 1 / N_CLASSES, 'always "none"')
    for (name, v), colour in zip((baselines or {}).items(), ("tab:red", "tab:purple", "tab:brown")):
        baseline_line(axes[1], v, name, colour=colour)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_landmark_cue(accuracy: Sequence[Sequence], shares: Sequence[Sequence], target_balanced: float,
                      target_share: float, confusers: Sequence[str] = ()):
    """The landmark cue in two panels: left, recall per activity and balanced accuracy of each
    method (rows of :func:`~.landmark_report.accuracy_rows`) with the balanced target dashed;
    right, per source class the share of photos sent to a phone class without the cue, with it
    and by the cue alone (rows of :func:`~.landmark_report.phone_share_rows`), the ``confusers``'
    names in bold, the share target dashed.  Returns the figure."""
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), gridspec_kw={"width_ratios": [1, 1.4]})
    ax = axes[0]
    groups = [a.replace("_", " ") for a in ACTIVITIES] + ["balanced"]
    width = 0.8 / max(len(accuracy), 1)
    for k, row in enumerate(accuracy):
        vals = [row[1 + i] for i in range(len(ACTIVITIES))] + [row[1 + len(ACTIVITIES) + 1]]
        ax.bar(np.arange(len(groups)) + (k - (len(accuracy) - 1) / 2) * width, vals, width, label=row[0])
    # the target is the balanced accuracy's only, so it spans that group alone
    xb = len(groups) - 1
    ax.hlines(target_balanced, xb - 0.45, xb + 0.45, color="black", ls="--", lw=1,
              label=f"balanced target {target_balanced:.2f}")
    ax.set_xticks(range(len(groups)), groups, fontsize=8)
    ax.set_ylim(0, 1)
    ax.set_ylabel("recall / balanced accuracy (cross-validated)", fontsize=8)
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)   # below: bars reach 1
    ax = axes[1]
    labels = ("without the cue", "with the cue", "cue alone")
    width = 0.8 / len(labels)
    for k, lab in enumerate(labels):
        ax.bar(np.arange(len(shares)) + (k - 1) * width, [r[3 + k] for r in shares], width, label=lab)
    ax.axhline(target_share, color="black", ls="--", lw=1, label=f"confuser target {target_share:.0%}")
    ax.set_xticks(range(len(shares)), [str(r[0]).replace("_", " ") for r in shares], rotation=30, ha="right",
                  fontsize=7)
    for tick, r in zip(ax.get_xticklabels(), shares):
        tick.set_fontweight("bold" if r[0] in confusers else "normal")
    ax.set_ylim(0, 1)
    ax.set_ylabel("share sent to texting or phone call", fontsize=8)
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.32), ncol=4)
    fig.suptitle("the landmark cue (MediaPipe, beyond the paper): accuracy and photos sent to a phone class",
                 fontsize=9)
    fig.tight_layout()
    return fig
