"""Pictures of the tracker: GPDM latent spaces (Fig. 6) and one particle-filter step on a frame."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..constants import JOINT_LABELS
from .models import VIEW_BINS, chosen_runs

VIEW_TITLES = {"towards": "walking towards", "left": "sideways (left side seen)", "away": "walking away",
               "right": "sideways (right side seen)"}


def model_sources(runs, max_frames: int = 300) -> dict[str, frozenset]:
    """{group name: frozenset of (sequence id, mirrored, first row, frames used)}: the runs
    (dataset rows of a sequence) its GPDM was fitted on."""
    return {name: frozenset((r.sequence, bool(r.mirrored), int(r.frames[0]), int(k)) for r, k in rs)
            for name, rs in chosen_runs(runs, max_frames).items()}


def fig6_models(bank: dict, sources: dict[str, frozenset]) -> dict[str, str | None]:
    """The model shown for each viewpoint bin of Fig. 6: {bin: group name or None}.

    A left-side model is often the mirror image of the right-side one (the same walker,
    flipped), and the two latent spaces then coincide.  So a bin's candidates that are the
    mirror of a model already shown are passed over when another exists; among the rest,
    the plain-walking ("none/...") model comes first, then the one with the most frames.
    """
    shown, out = [], {}
    for vbin in VIEW_BINS:
        names = [n for n in bank if n.endswith("/" + vbin)]
        mirrors = {frozenset((s, not m, *rest) for s, m, *rest in sources.get(n, ())) for n in shown}
        names.sort(key=lambda n: (sources.get(n) in mirrors, not n.startswith("none/"), -len(bank[n].X_), n))
        out[vbin] = names[0] if names else None
        if names:
            shown.append(names[0])
    return out


def describe_sources(src: frozenset) -> str:
    """'seq00 (86 frames), seq00 mirrored (86 frames)' for a model's sources."""
    return ", ".join(f"{s}{' mirrored' if m else ''} ({k} frames)" for s, m, _, k in sorted(src))


def latent_space_panel(fig, ax, model, title: str, grid: int = 120) -> None:
    """One panel of Fig. 6: a GPDM's latent trajectories over its log pose variance.

    The grey background is log10 of the latent-to-pose predictive variance (dark: poses are
    well defined there); each coloured line is one training run, the dashed line the mean
    dynamics rolled out from the first point of the longest run.
    """
    lo, hi = model.X_.min(0), model.X_.max(0)
    pad = 0.25 * (hi - lo)
    gx = np.linspace(lo[0] - pad[0], hi[0] + pad[0], grid)
    gy = np.linspace(lo[1] - pad[1], hi[1] + pad[1], grid)
    G = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)
    var = model.pose_variance(G).reshape(len(gy), len(gx))
    im = ax.imshow(np.log10(var), origin="lower", extent=(gx[0], gx[-1], gy[0], gy[-1]), cmap="gray", aspect="auto")
    runs = model.sequences()
    for k, X in enumerate(runs):
        ax.plot(X[:, 0], X[:, 1], "-", lw=1.6, color=plt.cm.tab10(k % 10), label=f"run {k + 1} ({len(X)} frames)")
        ax.plot(X[0, 0], X[0, 1], "o", color=plt.cm.tab10(k % 10), ms=5)
    longest = max(runs, key=len)
    sim = model.simulate(longest[0], len(longest) - 1)
    ax.plot(sim[:, 0], sim[:, 1], "k--", lw=1.2, label="mean dynamics roll-out")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("latent 1")
    ax.set_ylabel("latent 2")
    ax.legend(fontsize=7, loc="upper right")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label=r"$\log_{10}\sigma^2_Y$ (standardised pose)")


def fig6_figure(bank: dict, sources: dict[str, frozenset]):
    """Fig. 6: the latent space of one model per viewpoint bin (2 x 2 panels)."""
    choice = fig6_models(bank, sources)
    fig, axes = plt.subplots(2, 2, figsize=(10, 9))
    for ax, vbin in zip(axes.ravel(), VIEW_BINS):
        name = choice[vbin]
        if name is None:
            ax.text(0.5, 0.5, f"no training frames\nfor '{vbin}'", ha="center", va="center", transform=ax.transAxes)
            ax.set_title(VIEW_TITLES[vbin], fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        title = (f"{VIEW_TITLES[vbin]}\nmodel '{name}', {len(bank[name].X_)} frames\n"
                 f"walkers: {describe_sources(sources.get(name, frozenset()))}")
        latent_space_panel(fig, ax, bank[name], title)
    fig.suptitle("Fig. 6: GPDM latent spaces of walking pedestrians for four viewpoints")
    fig.tight_layout()
    return fig, choice


def heatmap_extent(crop_affine, shape) -> tuple[float, float, float, float]:
    """matplotlib ``extent`` (left, right, bottom, top) in image px of a (Hh, Wh) heatmap
    whose cells ``crop_affine`` (2, 3, image px -> heatmap px, no rotation) defines."""
    A = np.asarray(crop_affine, float)
    inv = np.linalg.inv(A[:, :2])
    hh, wh = shape
    (x0, y0), (x1, y1) = (np.array([[-0.5, -0.5], [wh - 0.5, hh - 0.5]]) - A[:, 2]) @ inv.T
    return x0, x1, y1, y0


def particle_step_figure(image, box, heatmaps, crop_affine, particle_joints, log_lik, estimate=None,
                         truth=None, joint: int = 4, title: str = ""):
    """One measurement of the particle filter on its frame (two panels).

    Left: the belief map of ``joint`` (eq. 13's h_j) over the frame and every particle's
    joint there, coloured by its whole-pose log-likelihood (eq. 13 summed over joints).
    Right: all particles' skeleton joints (faint) with the weighted estimate and the truth.

    image (H, W, 3); box (4,); heatmaps (8, Hh, Wh); crop_affine (2, 3); particle_joints
    (P, 8, 2) image px; log_lik (P,); estimate, truth (8, 2) image px or None.
    """
    x, y, w, h = np.asarray(box, float)
    pad = 0.15 * h
    lim = (x - pad, x + w + pad, y + 0.65 * h + pad, y - pad)   # the upper body and around it
    ext = heatmap_extent(crop_affine, np.asarray(heatmaps).shape[1:])
    order = np.argsort(log_lik)                                    # best particles drawn last
    fig, axes = plt.subplots(1, 2, figsize=(9, 5.2))
    for ax in axes:
        ax.imshow(image)
    hm = np.maximum(np.asarray(heatmaps[joint], float), 0)
    im = axes[0].imshow(hm / max(hm.max(), 1e-12), extent=ext, cmap="inferno", alpha=0.6, vmin=0, vmax=1)
    fig.colorbar(im, ax=axes[0], fraction=0.046, pad=0.02, label=f"belief map h_j, {JOINT_LABELS[joint]} (/ peak)")
    ll = np.asarray(log_lik, float)
    sc = axes[0].scatter(*particle_joints[order, joint].T, c=ll[order], s=9, cmap="viridis", edgecolors="none")
    fig.colorbar(sc, ax=axes[0], location="bottom", fraction=0.05, pad=0.03, label="particle log-likelihood (eq. 13)")
    axes[0].set_title(f"particles' {JOINT_LABELS[joint]} on its belief map", fontsize=9)
    P = particle_joints.reshape(-1, 2)
    axes[1].plot(*P.T, ".", color="white", ms=1.5, alpha=0.35, label="particles (all joints)")
    if truth is not None:
        axes[1].plot(*np.asarray(truth).T, "o", mfc="none", mec="lime", ms=7, mew=1.5, label="truth")
    if estimate is not None:
        axes[1].plot(*np.asarray(estimate).T, "x", color="red", ms=7, mew=2, label="filter estimate")
    axes[1].legend(fontsize=7, loc="lower right")
    axes[1].set_title("particle cloud and the weighted estimate", fontsize=9)
    for ax in axes:
        ax.set_xlim(lim[0], lim[1])
        ax.set_ylim(lim[2], lim[3])
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def filter_snapshot(pf, heatmaps, crop_affine, boxes, frame: int) -> dict:
    """Run ``pf`` (a fresh :class:`GPDMParticleFilter`) with a measurement on every frame
    up to ``frame``; return what it weighed at ``frame``.

    heatmaps (T, 8, Hh, Wh), crop_affine (T, 2, 3), boxes (T, 4).  Returns dict with
    ``joints`` (P, 8, 2) the particles' joints at ``frame``, ``log_lik`` (P,) their eq. 13
    log-likelihoods under that frame's maps, and ``estimate`` (8, 2) the filter's output.
    """
    for t in range(frame + 1):
        est = pf.step(t, boxes[t], heatmaps[t], crop_affine[t])
    if pf.last_weighed is None:
        raise ValueError("filter_snapshot: frame must be at least 1 (frame 0 only initialises the filter)")
    joints, ll = pf.last_weighed
    return {"joints": joints, "log_lik": ll, "estimate": est}


def fig9_figure(results: dict, view: dict, esvm_every: int, measurement_hz: float | None = None):
    """Fig. 9: predicted and true class against frame number, one panel per sequence.

    ``results`` {sequence id: {"truth": (T,), mode: {"pred", "esvm_frames", ...}}} from
    :func:`pedphone_lib.tracking.sequential.run_sequences` (the ``tracked_speedup`` mode,
    and ``tracked_adaptive`` when it was run); ``view`` {sequence id: walking direction}.
    """
    names = ["none", "texting", "phone call"]
    ids = list(results)
    fig, axes = plt.subplots(len(ids), 1, figsize=(11, 2.3 * len(ids)), squeeze=False)
    axes = axes[:, 0]
    for ax, sid in zip(axes, ids):
        r = results[sid]
        t = np.arange(len(r["truth"]))
        ax.step(t, r["truth"], where="mid", color="k", lw=5, alpha=0.25, label="ground truth")
        ax.step(t, r["tracked_speedup"]["pred"], where="mid", color="tab:red", lw=1.5,
                label=f"predicted, ESVM every {esvm_every} frames (paper)")
        for f in r["tracked_speedup"]["esvm_frames"]:
            ax.axvline(f, color="tab:green", lw=0.6, ls=":")
        title = f"{sid} (walking {view.get(sid, '?').replace('_', ' ')}) - accuracy " \
                f"{np.mean(r['tracked_speedup']['pred'] == r['truth']):.3f} (paper's mode)"
        if "tracked_adaptive" in r:
            ad = r["tracked_adaptive"]
            ax.step(t, ad["pred"] - 0.08, where="mid", color="tab:purple", lw=1.0,
                    label="predicted, ESVM also on neighbour change (shifted down)")
            ax.plot(ad["esvm_frames"], np.full(len(ad["esvm_frames"]), -0.3), "|", color="tab:purple", ms=6,
                    label="ESVM runs of the adaptive mode")
            title += f", {np.mean(ad['pred'] == r['truth']):.3f} (adaptive)"
        ax.set_yticks([0, 1, 2])
        ax.set_yticklabels(names)
        ax.set_ylim(-0.45, 2.5)
        ax.set_title(title + "; dotted green lines: the paper's ESVM runs", fontsize=9)
    axes[-1].set_xlabel("frame")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=8)
    rate = f", tracker fed at {measurement_hz:g} Hz" if measurement_hz else ""
    fig.suptitle(f"Fig. 9: activity per frame on the test sequences{rate}")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def fig9_drawer(results: dict, esvm_every: int, measurement_hz: float, view: dict, rerun):
    """A ``draw(esvm_every, measurement_hz)`` for :func:`pedphone_lib.display.knobs` over
    Fig. 9: the given ``results`` at their own settings, else ``rerun(esvm_every,
    measurement_hz)`` (a :func:`run_sequences` call), each setting run once."""
    cache = {(int(esvm_every), float(measurement_hz)): results}

    def draw(esvm_every, measurement_hz):
        key = (int(esvm_every), float(measurement_hz))
        if key not in cache:
            cache[key] = rerun(*key)
        return fig9_figure(cache[key], view, key[0], key[1])

    return draw
