"""Figures of the pose stage: skeletons, belief maps per stage, PCK curves, loss curves."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..constants import JOINT_LABELS, N_JOINTS, SKELETON_EDGES
from .cpm import STRIDE
from .heatmaps import apply_affine, crop_to_heatmap, decode_peaks, heatmap_to_image, invert

JOINT_COLOURS = ("#ffd92f", "#e5c494", "#e41a1c", "#ff7f00", "#a65628", "#377eb8", "#4daf4a", "#984ea3")


def draw_skeleton(ax, joints: np.ndarray, colour=None, lw: float = 1.5, ms: float = 3.0, label=None):
    """Draw one upper body (8, 2) on a matplotlib axis; NaN joints are skipped."""
    j = np.asarray(joints, float)
    for a, b in SKELETON_EDGES:
        if np.all(np.isfinite(j[[a, b]])):
            ax.plot(j[[a, b], 0], j[[a, b], 1], "-", color=colour or "w", lw=lw, alpha=0.9)
    for k in range(N_JOINTS):
        if np.all(np.isfinite(j[k])):
            ax.plot(j[k, 0], j[k, 1], "o", color=colour or JOINT_COLOURS[k], ms=ms,
                    label=label if k == 0 else None)


def decode_stages(stage_maps: np.ndarray, crop_affine: np.ndarray) -> np.ndarray:
    """Image-px joints of every stage: stage_maps (N, T, J+1, Hh, Wh) -> (N, T, J, 2)."""
    n, t = stage_maps.shape[:2]
    hm = np.clip(stage_maps[:, :, :N_JOINTS], 0, 1)
    pts, _ = decode_peaks(hm)  # (N, T, J, 2) heatmap px
    return heatmap_to_image(pts.reshape(n, t * N_JOINTS, 2), crop_affine).reshape(n, t, N_JOINTS, 2)


def stage_figure(crops: np.ndarray, crop_affines: np.ndarray, stage_maps: np.ndarray, truth: np.ndarray,
                 joint: int, titles=None, stage_pck=None):
    """Belief maps sharpening stage by stage.

    Rows: pedestrians; columns: the network input with the ground truth (white) and the
    last stage's estimate (colours), then the map of ``joint`` at every stage, and the max
    over all joints at the last stage.  crops (n, H, W, 3) network inputs whose image ->
    crop affines are ``crop_affines`` (n, 2, 3); stage_maps (n, T, J+1, Hh, Wh); truth
    (n, J, 2) image px.
    """
    n, t = stage_maps.shape[:2]
    h, w = crops.shape[1:3]
    fig, axes = plt.subplots(n, t + 2, figsize=(1.25 * (t + 2), 2.5 * n), squeeze=False)
    to_hm = crop_to_heatmap(STRIDE)
    hm_to_crop = invert(to_hm)
    for i in range(n):
        tc = apply_affine(crop_affines[i], truth[i])
        a_hm = np.vstack([to_hm, [0, 0, 1]]) @ np.vstack([crop_affines[i], [0, 0, 1]])
        ax = axes[i, 0]
        ax.imshow(crops[i])
        draw_skeleton(ax, tc, colour="w", lw=2.5, ms=0)
        pts, _ = decode_peaks(np.clip(stage_maps[i, -1, :N_JOINTS], 0, 1))
        draw_skeleton(ax, apply_affine(hm_to_crop, pts), lw=1.2)
        ax.set_title(titles[i] if titles is not None else "input", fontsize=7)
        # one colour scale per row (its strongest stage = full colour), so the sharpening
        # from stage to stage is visible even when the peaks stay well below 1
        vmax = max(float(np.clip(stage_maps[i, :, joint], 0, 1).max()), 1e-3)
        for s in range(t):
            ax = axes[i, s + 1]
            m = np.clip(stage_maps[i, s, joint], 0, 1)
            ax.imshow(crops[i].mean(axis=2), cmap="gray", alpha=1.0)
            ax.imshow(m, cmap="magma", alpha=0.8, vmin=0, vmax=vmax,
                      extent=(-0.5, w - 0.5, h - 0.5, -0.5))  # cell j spans crop px 4j-0.5 .. 4j+3.5
            p = apply_affine(a_hm[:2], truth[i, joint])
            pc = apply_affine(hm_to_crop, p)
            ax.plot(pc[0], pc[1], "+", color="c", ms=8, mew=1.5)
            _, sc = decode_peaks(m)
            ax.set_title(f"stage {s + 1}\npeak {sc:.2f}", fontsize=7)
        ax = axes[i, -1]
        allj = np.clip(stage_maps[i, -1, :N_JOINTS], 0, 1).max(axis=0)
        ax.imshow(allj, cmap="magma", vmin=0, vmax=max(float(allj.max()), 1e-3))
        ax.set_title("all joints\n(last stage)", fontsize=7)
        for ax in axes[i]:
            ax.set_xticks([])
            ax.set_yticks([])
    sup = f"belief map of the {JOINT_LABELS[joint]} per stage (cyan +: truth; colours scaled to each row's maximum)"
    if stage_pck is not None:
        sup += "\ntest-set PCK@0.2 of this joint by stage: " + ", ".join(f"{v:.3f}" for v in stage_pck)
    fig.suptitle(sup, fontsize=8)
    fig.tight_layout()
    return fig


def pck_curve_figure(thresholds, curves: dict, paper_thr: float = 0.2):
    """PCK against the threshold, one panel per joint; ``curves`` maps a label to (T, J)."""
    fig, axes = plt.subplots(2, 4, figsize=(11, 5.2), sharex=True, sharey=True)
    styles = ["--", "-", ":", "-."]
    for j, ax in enumerate(axes.ravel()):
        for k, (name, c) in enumerate(curves.items()):
            ax.plot(thresholds, c[:, j], styles[k % 4], label=name, lw=1.6)
        ax.axvline(paper_thr, color="0.6", lw=0.8)
        ax.set_title(JOINT_LABELS[j], fontsize=9)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("threshold (fraction of max(box w, h))")
    for ax in axes[:, 0]:
        ax.set_ylabel("PCK")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def loss_figure(histories: dict, smooth: int = 10):
    """Training loss per stage for each history (label -> train_cpm history)."""
    fig, axes = plt.subplots(1, len(histories), figsize=(5.5 * len(histories), 3.4), squeeze=False)
    for ax, (name, h) in zip(axes[0], histories.items()):
        sl = np.asarray(h["stage_loss"], float)
        if sl.size == 0:
            ax.set_title(f"{name}: no history")
            continue
        k = max(1, min(smooth, len(sl) // 5 or 1))
        ker = np.ones(k) / k
        x = np.arange(len(sl)) + 1
        for s in range(sl.shape[1]):
            y = np.convolve(sl[:, s], ker, mode="valid")
            ax.plot(x[k - 1:], y, label=f"stage {s + 1}")
        ax.set_yscale("log")
        ax.set_xlabel("iteration")
        ax.set_ylabel(f"loss (running mean of {k})")
        ax.set_title(f"{name}: {h['n_samples']} crops, {h['iterations']} iterations, {h['seconds']:.0f} s",
                     fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig
