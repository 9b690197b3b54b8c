"""Figures of notebook 11: annotated photos, video frames beside the ground truth, and
per-track activity over time."""
from __future__ import annotations

from pathlib import Path

import cv2
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.patches import Patch

from ..constants import ACTIVITIES
from ..data.schema import read_image

RIGHT, WRONG, MISSED = "#2ca02c", "#d62728", "#d9d9d9"
SHORT_LABELS = ("none", "text", "call")


def read_video_frames(path, frames) -> dict:
    """{frame index: RGB image} of the wanted frames of a video."""
    want, out = set(int(f) for f in frames), {}
    cap = cv2.VideoCapture(str(path))
    k = 0
    while len(out) < len(want):
        ok, fr = cap.read()
        if not ok:
            break
        if k in want:
            out[k] = cv2.cvtColor(fr, cv2.COLOR_BGR2RGB)
        k += 1
    cap.release()
    return out


def show_photos(files, titles, width_ratios=None, height: float = 3.2):
    """One panel per annotated photo (files), titled; returns the figure."""
    files = list(files)
    fig, axes = plt.subplots(1, len(files), figsize=(2.0 * len(files) + 1.5, height), squeeze=False,
                             gridspec_kw={"width_ratios": width_ratios} if width_ratios else None)
    for ax, f, t in zip(axes[0], files, titles):
        ax.imshow(read_image(f))
        ax.set_title(t, fontsize=7)
        ax.axis("off")
    fig.tight_layout()
    return fig


def show_frames(frames: dict, truth=None, ncols: int = 2):
    """Annotated video frames {index: RGB}, with the true boxes dashed in white when
    ``truth`` (the scene's ground truth) is given, so that a lagging or false box shows."""
    keys = sorted(frames)
    nrows = int(np.ceil(len(keys) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.6 * nrows), squeeze=False)
    for ax in axes.ravel()[len(keys):]:
        ax.axis("off")
    for ax, k in zip(axes.ravel(), keys):
        ax.imshow(frames[k])
        if truth is not None:
            for x, y, w, h in truth.boxes[truth.frame == k]:
                ax.add_patch(Rectangle((x, y), w, h, fill=False, ec="white", ls="--", lw=0.8))
        ax.set_title(f"frame {k}", fontsize=9)
        ax.axis("off")
    if truth is not None:
        fig.legend([Line2D([], [], color="white", ls="--", lw=1.2)], ["true box (ground truth)"],
                   loc="lower center", fontsize=8, facecolor="#777777", labelcolor="white", ncol=1)
    fig.tight_layout(rect=(0, 0.04 if truth is not None else 0, 1, 1))
    return fig


def track_activity_rows(truth, matched: dict) -> list[list]:
    """Per true pedestrian (and "all"): frames, median height px, fraction found, accuracy
    where found, tracks it was matched to; plain Python numbers."""
    rows = []
    for pid in sorted(set(truth.sequence)):
        r = np.flatnonzero(truth.sequence == pid)
        rows.append(_row(pid, truth, matched, r))
    rows.append(_row("all", truth, matched, np.arange(len(truth))))
    return rows


def _row(name, truth, matched, r) -> list:
    p, y = matched["pred"][r], truth.activity[r]
    hit = p >= 0
    acc = float((p[hit] == y[hit]).mean()) if hit.any() else float("nan")
    return [str(name), int(len(r)), round(float(np.median(truth.heights[r])), 1), round(float(hit.mean()), 3),
            round(acc, 3), int(len(set(matched["track"][r][hit].tolist())))]


def plot_track_activity(truth, matched: dict):
    """One row per true pedestrian: the true activity over frames (black), the matched
    track's predicted activity (green right, red wrong) and the frames where no track
    covered the person (grey band); returns the figure."""
    people = sorted(set(truth.sequence))
    fig, axes = plt.subplots(len(people), 1, figsize=(8, 1.05 * len(people) + 0.9), sharex=True, squeeze=False)
    for ax, pid in zip(axes[:, 0], people):
        r = np.flatnonzero(truth.sequence == pid)
        r = r[np.argsort(truth.frame[r])]
        f, y, p = truth.frame[r], truth.activity[r], matched["pred"][r]
        hit = p >= 0
        for k in f[~hit]:
            ax.axvspan(k - 0.5, k + 0.5, color=MISSED, lw=0, zorder=0)
        ax.step(f, y, where="mid", color="black", lw=1.5, zorder=2)
        ax.scatter(f[hit], p[hit], s=9, c=np.where(p[hit] == y[hit], RIGHT, WRONG), zorder=3)
        ax.set_yticks(range(len(ACTIVITIES)))
        ax.set_yticklabels(SHORT_LABELS, fontsize=7)
        ax.set_ylim(-0.5, 2.5)
        ax.set_ylabel(f"{pid}\n{float(np.median(truth.heights[r])):.0f} px", fontsize=7)
    handles = [Line2D([], [], color="black", lw=1.5), Line2D([], [], ls="", marker="o", ms=4, color=RIGHT),
               Line2D([], [], ls="", marker="o", ms=4, color=WRONG), Patch(color=MISSED)]
    fig.legend(handles, ["true activity", "predicted, right", "predicted, wrong", "not found by any track"],
               loc="upper center", ncol=4, fontsize=7, frameon=False)
    axes[-1, 0].set_xlabel("frame")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))
    return fig


def relative(path, root) -> str:
    """``path`` relative to ``root`` when inside it, else its name: what a notebook prints."""
    path, root = Path(path), Path(root)
    try:
        return str(path.relative_to(root))
    except ValueError:
        return path.name
