"""Pictures of the exemplar-SVM stage: calibration, and Fig. 5's hand matches."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..constants import CELLPHONE, HANDS, OBJECTS
from .hog import hog_features, hog_glyphs
from .window import crop_patches, hand_centres, hand_hit_rates, hand_windows, wrist_centres


def calibration_figure(ens, centres, freq, counts, n_shown: int = 4):
    """Left: the Platt sigmoids of ``n_shown`` live exemplars over their raw held-out scores
    (dots: windows holding the exemplar's object at 1, others at 0).  Right: the reliability
    diagram of :func:`pedphone_lib.hands.stage.reliability_bins` (``centres``, ``freq``,
    ``counts``), the diagonal being perfect calibration."""
    S, lab, ok = ens.calibration_scores_
    live = np.flatnonzero(~ens.muted_)
    show = live[np.linspace(0, len(live) - 1, min(n_shown, len(live))).astype(int)] if len(live) else []
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    for k, e in enumerate(show):
        s, y = S[e][ok[e]], lab[e][ok[e]]
        xs = np.linspace(s.min() - 0.5, s.max() + 0.5, 100)
        ax[0].plot(xs, ens.calibrate(xs[:, None], [e])[:, 0], color=f"C{k}",
                   label=f"exemplar {e} ({OBJECTS[ens.exemplar_object_[e]]}), a={ens.platt_a_[e]:.2f}")
        jit = np.random.default_rng(k).uniform(-0.03, 0.03, len(s))
        ax[0].plot(s, y + jit, ".", color=f"C{k}", ms=3, alpha=0.6)
    ax[0].set_xlabel("raw SVM score (best sub-window)")
    ax[0].set_ylabel("calibrated p")
    ax[0].legend(fontsize=7, loc="center left")
    ax[1].plot([0, 1], [0, 1], "k--", lw=1, label="perfectly calibrated")
    ax[1].plot(centres, freq, "-o", label="test split")
    for x_, y_, n_ in zip(centres, freq, counts):
        ax[1].annotate(str(n_), (x_, y_), fontsize=6, xytext=(2, -8), textcoords="offset points")
    ax[1].set_xlabel("calibrated p (binned)")
    ax[1].set_ylabel("fraction holding the exemplar's object")
    ax[1].set_title("reliability on the test split (pairs per bin)", fontsize=9)
    ax[1].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def pick_matches(best, p_best, obj, truth, n_right: int = 2, n_wrong: int = 2) -> list[tuple[int, int, bool]]:
    """Test hands for Fig. 5: ``n_right`` correct and ``n_wrong`` wrong object transfers.

    best, p_best, obj, truth: (N, 2) best exemplar (-1: none), its p, its object and the
    true object of each test hand.  Cellphone hands come first, then higher p; each
    exemplar is shown once.  Returns [(test row, hand, correct), ...], successes first.
    """
    hands = [(k, h) for k in range(len(best)) for h in range(2) if best[k, h] >= 0]
    order = sorted(hands, key=lambda kh: (truth[kh] != CELLPHONE, -p_best[kh]))
    out, used = [], set()
    for want_right, n in ((True, n_right), (False, n_wrong)):
        got = 0
        for kh in order:
            if got == n:
                break
            if (obj[kh] == truth[kh]) == want_right and best[kh] not in used:
                out.append((kh[0], kh[1], want_right))
                used.add(best[kh])
                got += 1
    return out


def matches_figure(ds, test, train, ens, test_windows, best, p_best, obj, picks):
    """Fig. 5 (hands): per picked test hand, the test pedestrian with its window, the test
    patch and its HOG, the best exemplar's patch and its HOG weights, and the exemplar's
    own pedestrian.  A green title marks a correct object transfer, a red one a wrong one.

    test, train: dataset rows of the splits; test_windows (N_test, 2, 4) the test hands'
    windows; best, p_best, obj (N_test, 2) as from ``ens.best_match``; picks from
    :func:`pick_matches`.
    """
    n = max(len(picks), 1)
    fig, axes = plt.subplots(n, 6, figsize=(11, 2.5 * n), squeeze=False,
                             gridspec_kw={"width_ratios": [1.2, 1, 1, 1, 1, 1.2]})
    for row, (k, h, right) in enumerate(picks):
        i, e = test[k], best[k, h]
        j = train[ens.exemplar_ped_[e]]
        wi, we = test_windows[k, h], ens.exemplar_window_[e]
        img_i, img_j = ds.image(i), ds.image(j)
        patch = crop_patches(img_i, wi[None], ens.patch_size)
        colour = "tab:green" if right else "tab:red"
        axes[row, 0].imshow(img_i)
        axes[row, 0].add_patch(plt.Rectangle(wi[:2], wi[2], wi[3], fill=False, ec="yellow", lw=1.5))
        axes[row, 0].set_title(f"test {ds.ids[i]}\n{HANDS[h]} hand: {OBJECTS[ds.objects[i, h]]}", fontsize=7)
        axes[row, 1].imshow(patch[0])
        axes[row, 1].set_title("test hand patch", fontsize=7)
        hog = hog_features(patch, ens.pixels_per_cell, ens.cells_per_block, ens.orientations)[0]
        axes[row, 2].imshow(hog_glyphs(hog, scale=10), cmap="gray")
        axes[row, 2].set_title("its HOG", fontsize=7)
        axes[row, 3].imshow(crop_patches(img_j, we[None], ens.patch_size)[0])
        axes[row, 3].set_title(f"best exemplar {e}: p = {p_best[k, h]:.2f}\n-> {OBJECTS[obj[k, h]]} "
                               f"({'right' if right else 'wrong'})", fontsize=7, color=colour)
        axes[row, 4].imshow(hog_glyphs(ens.weights_[e], scale=10), cmap="magma")
        axes[row, 4].set_title("exemplar HOG weights (+)", fontsize=7)
        axes[row, 5].imshow(img_j)
        axes[row, 5].add_patch(plt.Rectangle(we[:2], we[2], we[3], fill=False, ec="cyan", lw=1.5))
        axes[row, 5].set_title(f"exemplar's pedestrian {ds.ids[j]}", fontsize=7)
    for ax in axes.ravel():
        ax.axis("off")
    fig.tight_layout()
    return fig


def window_patches_figure(ds, picks, joints_est, alpha: float, r: float, size: int = 64, rate_rows=None,
                          labelled=None):
    """Fig. 4: the patches wrist- and hand-centred windows cut for the same hands.

    Rows: windows centred on the estimated wrist; on the eq. 1 hand from the estimated
    joints; on the eq. 1 hand from the annotated joints.  The green dot is the true hand.
    ``picks`` [(dataset row, hand), ...]; ``joints_est`` (N, 8, 2) px in dataset order.
    With ``rate_rows`` (dataset rows) and ``labelled`` (N, 2) bool, each row's label also
    gives the fraction of those rows' labelled hands inside its windows (Table III's measure).
    """
    ncol = max(len(picks), 1)
    labels = ["wrist-centred", "hand-centred", "hand-centred,\nannotated joints"]
    hit_rate = {}
    if rate_rows is not None:
        rr = np.asarray(rate_rows)
        for lab, J, ratio in zip(labels, (joints_est, joints_est, ds.joints), (1.0, r, r)):
            hit_rate[lab] = hand_hit_rates(J[rr], ds.hands[rr], ds.boxes[rr], [alpha], r=ratio,
                                           image_size=ds.image_size[rr], labelled=labelled[rr])[0]
    fig, axes = plt.subplots(3, ncol, figsize=(1.6 * ncol, 5.2), squeeze=False)
    for col, (i, h) in enumerate(picks):
        img = ds.image(i)
        centres = (wrist_centres(joints_est[i:i + 1]), hand_centres(joints_est[i:i + 1], r),
                   hand_centres(ds.joints[i:i + 1], r))
        for row, centre in enumerate(centres):
            win = hand_windows(centre, ds.boxes[i:i + 1], alpha, ds.image_size[i])[0, h]
            ax = axes[row, col]
            if np.isfinite(win).all():
                ax.imshow(crop_patches(img, win[None], size)[0])
                th = (ds.hands[i, h] - win[:2]) / win[2:] * size - 0.5
                if (0 <= th).all() and (th < size).all():
                    ax.plot(*th, "o", color="lime", ms=4)
            ax.set_xticks([])
            ax.set_yticks([])
        axes[0, col].set_title(OBJECTS[ds.objects[i, h]], fontsize=8)
    for row, lab in enumerate(labels):
        extra = f"\n{hit_rate[lab]:.0%} of hands inside" if lab in hit_rate else ""
        axes[row, 0].set_ylabel(lab + extra, fontsize=8)
    fig.suptitle(f"Fig. 4: patches of side alpha*h = {alpha:.2f}*h, r = {r:.3f}, estimated joints", fontsize=9)
    fig.tight_layout()
    return fig
