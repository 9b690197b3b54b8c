"""Hand features (HOG of every scanned sub-window of both hand windows): the compiled HOG
against the numpy reference, and where the remaining time goes.

    python benchmarks/hand_features.py --profile full [--seed 0] [--n 100]

On the test split of the profile's synthetic singles (windows placed by the joints notebook
01 estimated when its file exists, else by the annotated ones), with one BLAS and torch thread,
it times per pedestrian, best of a few runs:

1. ``features``: ``ExemplarSVMEnsemble.features`` as the classifier calls it (compiled HOG);
2. the same with the numpy reference HOG (the implementation before the compiled one);
3. the two parts of (1) alone: cutting and resampling the 2 x C windows (OpenCV's
   ``resize`` / ``warpAffine`` per window) and the HOG of the patches.

It checks that both HOG paths give the same bytes and prints the speed-up and the target
(hand features batched <= 0.3 ms a pedestrian) as ratios.  The resampling is OpenCV's
fixed-point arithmetic, kept so that the patches (and so every prediction) stay identical: its
time is the floor of this design.
"""
from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pedphone_lib.classify.stage import load_stage_cues, load_stage_models  # noqa: E402
from pedphone_lib.data import read_image  # noqa: E402
from pedphone_lib.hands import hog as hog_mod  # noqa: E402
from pedphone_lib.hands.esvm import ensemble as ensemble_mod  # noqa: E402
from pedphone_lib.hands.esvm.windows import candidate_windows  # noqa: E402
from pedphone_lib.hands.window import crop_patches, hand_centres, hand_windows  # noqa: E402

TARGET_MS = 0.3


def _best_ms(fn, n: int, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return 1000.0 * best / max(n, 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="full", choices=("smoke", "class", "full"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=100, help="test pedestrians timed")
    a = ap.parse_args(argv)

    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    cues = load_stage_cues(a.profile, a.seed)
    ens = load_stage_models(a.profile, a.seed, which=("ensemble",))["ensemble"]
    sel = np.flatnonzero(cues["split"] == "test")[: a.n]
    images = [read_image(p) for p in cues["image_paths"][sel]]
    J, B = cues["joints"][sel], cues["boxes"][sel]
    n = len(sel)
    with threadpool_limits(limits=1, user_api="blas"):
        compiled = ens.features(images, J, B)               # warm-up (and the compiled kernels' cache)
        t_batched = _best_ms(lambda: ens.features(images, J, B), n)
        t_single = _best_ms(lambda: [ens.features(images[i:i + 1], J[i:i + 1], B[i:i + 1]) for i in range(n)], n)
        original = ensemble_mod.hog_features
        ensemble_mod.hog_features = partial(original, method="numpy")
        try:
            reference = ens.features(images, J, B)
            t_reference = _best_ms(lambda: ens.features(images, J, B), n)
        finally:
            ensemble_mod.hog_features = original
        centres = hand_centres(J, ens.r)
        windows = [candidate_windows(hand_windows(centres[i:i + 1], B[i:i + 1], ens.alpha,
                                                  images[i].shape[1::-1])[0], ens.offsets).reshape(-1, 4)
                   for i in range(n)]
        patches = np.concatenate([crop_patches(images[i], windows[i], ens.patch_size) for i in range(n)])
        t_crop = _best_ms(lambda: [crop_patches(images[i], windows[i], ens.patch_size) for i in range(n)], n)
        hog = partial(hog_mod.hog_features, pixels_per_cell=ens.pixels_per_cell,
                      cells_per_block=ens.cells_per_block, orientations=ens.orientations)
        t_hog = _best_ms(lambda: hog(patches), n)
        t_hog_ref = _best_ms(lambda: hog(patches, method="numpy"), n)
    same = (compiled.cand.tobytes() == reference.cand.tobytes()
            and np.array_equal(compiled.cand_valid, reference.cand_valid))
    C = len(ens.offsets)
    print(f"profile {a.profile}, seed {a.seed}: {n} test pedestrians, 2 x {C} windows of "
          f"{ens.patch_size} px each, 1 thread")
    print(f"{'ms per pedestrian':40s}{'compiled':>10s}{'numpy':>10s}")
    print(f"{'hand features, batched':40s}{t_batched:10.3f}{t_reference:10.3f}")
    print(f"{'hand features, one at a time':40s}{t_single:10.3f}")
    print(f"{'  of which HOG of the patches':40s}{t_hog:10.3f}{t_hog_ref:10.3f}")
    print(f"{'  of which cutting and resampling':40s}{t_crop:10.3f}")
    print(f"speed-up of the features, numpy / compiled: {t_reference / t_batched:.1f}x; "
          f"of the HOG alone: {t_hog_ref / t_hog:.1f}x; same descriptors: {same}")
    print(f"target hand features batched <= {TARGET_MS} ms: {t_batched:.3f} ms, ratio "
          f"{t_batched / TARGET_MS:.2f} ({'met' if t_batched <= TARGET_MS else 'NOT met'}); "
          f"the resampling alone is {t_crop / TARGET_MS:.2f} x the target")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
