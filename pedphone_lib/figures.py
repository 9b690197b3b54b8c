"""Shared drawing helpers for the notebooks: skeletons on images, boxes, image grids.

Everything takes plain arrays (images RGB uint8 (H, W, 3); joints (8, 2) px in the
paper's order, NaN where missing) and a matplotlib axis, so any stage can overlay its own
estimates the same way.
"""
from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from .constants import ACTIVITIES, HAND_ARM, JOINTS, OBJECTS, SKELETON_EDGES

# one colour per joint (head/neck neutral, the person's right warm, left cool)
JOINT_COLOURS = ("#ffffff", "#ffd400", "#ff3b30", "#ff9500", "#ffcc00", "#0a84ff", "#32ade6", "#64d2ff")
EDGE_COLOURS = {(0, 1): "#ffffff", (1, 2): "#ff3b30", (2, 3): "#ff9500", (3, 4): "#ffcc00",
                (1, 5): "#0a84ff", (5, 6): "#32ade6", (6, 7): "#64d2ff"}
ACTIVITY_COLOURS = {0: "#8e8e93", 1: "#ff9f0a", 2: "#30d158"}


def draw_skeleton(ax, joints: np.ndarray, vis: np.ndarray | None = None, lw: float = 1.6, ms: float = 3.5,
                  alpha: float = 0.95, colour: str | None = None, label: str | None = None) -> None:
    """Draw the 8-joint upper body on ``ax``; occluded joints (vis == 1) hollow, missing
    (NaN or vis == 0) skipped.  ``colour`` forces one colour (to compare two skeletons)."""
    joints = np.asarray(joints, float)
    vis = np.full(len(joints), 2) if vis is None else np.asarray(vis)
    ok = np.isfinite(joints).all(1) & (vis > 0)
    for a, b in SKELETON_EDGES:
        if ok[a] and ok[b]:
            ax.plot(joints[[a, b], 0], joints[[a, b], 1], "-", color=colour or EDGE_COLOURS[(a, b)], lw=lw, alpha=alpha,
                    solid_capstyle="round")
    first = True
    for i in np.flatnonzero(ok):
        c = colour or JOINT_COLOURS[i]
        face = c if vis[i] == 2 else "none"
        ax.plot(joints[i, 0], joints[i, 1], "o", ms=ms, mfc=face, mec=c if vis[i] == 1 else "black", mew=0.8,
                alpha=alpha,
                label=label if first else None)
        first = False


def draw_box(ax, box, colour: str = "#00ff88", lw: float = 1.0, ls: str = "-") -> None:
    x, y, w, h = box
    ax.add_patch(Rectangle((x, y), w, h, fill=False, ec=colour, lw=lw, ls=ls))


def draw_hands(ax, hands: np.ndarray, vis=None, colour: str = "#ff2d55", size: float = 30) -> None:
    """Mark hand centres (2, 2) with crosses."""
    hands = np.asarray(hands, float)
    vis = np.full(len(hands), 2) if vis is None else np.asarray(vis)
    for (x, y), v in zip(hands, vis):
        if v > 0 and np.isfinite(x):
            ax.scatter([x], [y], marker="x", s=size, c=colour, linewidths=1.5)


def hand_window(hand_xy, box_h: float, alpha: float) -> tuple[float, float, float, float]:
    """The square window [x, y, w, h] of side alpha * box height centred on a hand point."""
    s = alpha * box_h
    return (hand_xy[0] - s / 2, hand_xy[1] - s / 2, s, s)


def show_pedestrian(ax, img: np.ndarray, joints=None, vis=None, box=None, hands=None, hand_vis=None, gaze=None,
                    title: str | None = None, crop: bool = True, pad: float = 0.08) -> None:
    """An image with its labels; with ``crop`` the view is cut to the box plus a margin."""
    ax.imshow(img)
    if joints is not None:
        draw_skeleton(ax, joints, vis, lw=1.2 if crop else 1.6, ms=2.5)
    if hands is not None:
        draw_hands(ax, hands, hand_vis, size=14)
    if gaze is not None and joints is not None and np.all(np.isfinite(gaze)) and np.all(np.isfinite(joints[0])):
        ax.annotate("", xy=gaze, xytext=joints[0], arrowprops=dict(arrowstyle="->", color="#bf5af2", lw=1.0))
    if box is not None:
        draw_box(ax, box, lw=0.6)
        if crop:
            x, y, w, h = box
            m = pad * h
            ax.set_xlim(max(x - m, -0.5), min(x + w + m, img.shape[1] - 0.5))
            ax.set_ylim(min(y + h + m, img.shape[0] - 0.5), max(y - m, -0.5))
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=7)


def image_grid(n: int, cols: int, cell: tuple = (1.6, 2.6)):
    """A figure with ``n`` axes on a grid of ``cols`` columns (unused axes hidden)."""
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(cell[0] * cols, cell[1] * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, list(axes.flat[:n])


def pedestrian_grid(ds, rows_idx: Sequence[int], cols: int = 8, joints=None, title_fn=None, cell=(1.6, 2.6),
                    show_hands: bool = True):
    """A grid of pedestrians of a :class:`~pedphone_lib.data.schema.PedestrianSet` with
    ground-truth (or given ``joints`` (N, 8, 2)) skeletons; titles name activity and objects."""
    fig, axes = image_grid(len(rows_idx), cols, cell)
    for ax, i in zip(axes, rows_idx):
        j = ds.joints[i] if joints is None else joints[i]
        t = title_fn(ds, i) if title_fn else default_title(ds, i)
        show_pedestrian(ax, ds.image(i), j, ds.joint_vis[i], ds.boxes[i], ds.hands[i] if show_hands else None,
                        ds.hand_vis[i], title=t)
        ax.title.set_color(ACTIVITY_COLOURS.get(int(ds.activity[i]), "black"))
    fig.tight_layout(pad=0.3)
    return fig


def default_title(ds, i: int) -> str:
    objs = [OBJECTS[o] for o in ds.objects[i]]
    o = "/".join(x if x != "none" else "-" for x in objs)
    return f"{ACTIVITIES[int(ds.activity[i])]}\n{o}, {int(ds.boxes[i][3])}px"


def film_strip(images: Sequence[np.ndarray], joints=None, vis=None, labels: Sequence[str] | None = None,
               cell=(1.5, 1.9), boxes=None):
    """Frames side by side (one row), optionally with skeletons and a label under each."""
    n = len(images)
    fig, axes = plt.subplots(1, n, figsize=(cell[0] * n, cell[1]), squeeze=False)
    for k, ax in enumerate(axes[0]):
        show_pedestrian(ax, images[k], None if joints is None else joints[k], None if vis is None else vis[k],
                        None if boxes is None else boxes[k], crop=boxes is not None, pad=0.15)
        if labels is not None:
            ax.set_xlabel(labels[k], fontsize=7)
    fig.tight_layout(pad=0.2)
    return fig


def legend_joints(ax) -> None:
    """A small legend naming the joint colours."""
    handles = [Line2D([], [], marker="o", ls="", mfc=c, mec="black", label=n) for c, n in zip(JOINT_COLOURS, JOINTS)]
    ax.legend(handles=handles, fontsize=6, loc="lower right", framealpha=0.7)


__all__ = ["draw_skeleton", "draw_box", "draw_hands", "hand_window", "show_pedestrian", "image_grid",
           "pedestrian_grid", "default_title", "film_strip", "legend_joints", "ACTIVITY_COLOURS", "HAND_ARM"]
