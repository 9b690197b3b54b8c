"""Pictures of the gaze pathway: the gaze frame with its 13x13 map laid over it."""
from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.cm import ScalarMappable

from .heads import crop_square, gaze_frames, to_frame_uv
from .network import GRID


def frame_image(image: np.ndarray, box, frame_scale: float = 1.0, out_px: int = 169) -> np.ndarray:
    """The gaze frame of one person (the square the 13x13 grid covers) as an RGB image
    (out_px, out_px, 3); parts outside the photo are grey."""
    x0, y0, side = gaze_frames(np.asarray(box, float)[None], frame_scale)[0]
    return crop_square(image, (x0 + side / 2, y0 + side / 2), side, out_px)


def show_gaze(ax, image, box, gaze_map, frame_scale: float = 1.0, head=None, target=None,
              alpha: float = 0.85, grid: bool = False, title: str | None = None, out_px: int = 169):
    """Draw a person's gaze frame with a (13, 13) map over it (one colour block per cell,
    colour and opacity growing with the cell's share of the map's maximum),
    the map's peak (white x), and optionally the head joint (cyan dot) and the true gaze
    point (green ring; drawn on the border when it lies outside the frame)."""
    frame = gaze_frames(np.asarray(box, float)[None], frame_scale)
    ax.imshow(frame_image(image, box, frame_scale, out_px), extent=(0, GRID, GRID, 0))
    if gaze_map is not None:
        m = np.asarray(gaze_map, float).reshape(GRID, GRID)
        rel = m / max(m.max(), 1e-12)
        rgba = matplotlib.colormaps["inferno"](rel)
        rgba[..., 3] = alpha * rel  # faint cells stay see-through
        ax.imshow(rgba, extent=(0, GRID, GRID, 0), interpolation="nearest")
        r, c = divmod(int(m.argmax()), GRID)
        ax.plot(c + 0.5, r + 0.5, "x", color="white", ms=9, mew=2)
    if grid:
        for k in range(GRID + 1):
            ax.axhline(k, color="w", lw=0.3, alpha=0.5)
            ax.axvline(k, color="w", lw=0.3, alpha=0.5)
    for pt, style in ((head, dict(marker="o", color="cyan", ms=5, ls="")),
                      (target, dict(marker="o", mfc="none", mec="lime", ms=11, mew=2, ls=""))):
        if pt is not None and np.isfinite(pt).all():
            uv = np.clip(to_frame_uv(np.asarray(pt, float)[None], frame)[0], 0, 1) * GRID
            ax.plot(uv[0], uv[1], **style)
    ax.set_xlim(0, GRID)
    ax.set_ylim(GRID, 0)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)


def gaze_colorbar(fig, axes, label: str = "gaze map / its peak (cell colour and opacity)"):
    """A colour bar for the maps :func:`show_gaze` draws (each map scaled to its own peak)
    beside ``axes`` (one axis or an array of them)."""
    sm = ScalarMappable(norm=matplotlib.colors.Normalize(0, 1), cmap="inferno")
    return fig.colorbar(sm, ax=np.atleast_1d(axes).ravel().tolist(), fraction=0.025, pad=0.02, label=label)
