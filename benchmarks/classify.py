"""Time per pedestrian of single-frame classification after pose, K = 100 (paper VI-A: ~4 ms).

    python benchmarks/classify.py --profile full [--seed 0] [--K 100] [--n 100] [--loop 10]

Reads the stage files (notebooks 00-04 must have run for that profile and seed), fits the
classifier on the train split and times, on ``n`` test pedestrians from estimated joints:
HOG hand features, gaze features and the classification proper (pose feature, k-d tree,
the K neighbours' exemplar templates, eqs. 7-9, fusion SVM), batched and one at a time,
and a plain Python loop over the K neighbours' exemplars.  Targets (SPEC): classification
<= 0.5 ms batched, <= 2 ms one at a time, >= 10x faster than the plain loop.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from pedphone_lib import constants
from pedphone_lib.classify.stage import classifier_from_stages, load_stage_models
from pedphone_lib.classify.timing import kernel_floor, time_after_pose
from pedphone_lib.data import read_image


def _load() -> str:
    try:
        import os

        return " ".join(f"{v:.1f}" for v in os.getloadavg())
    except (OSError, AttributeError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="full", choices=("smoke", "class", "full"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--K", type=int, default=100)
    ap.add_argument("--n", type=int, default=100, help="test pedestrians timed")
    ap.add_argument("--loop", type=int, default=10, help="test pedestrians timed with the plain loop (0: skip it)")
    ap.add_argument("--threads", type=int, default=1, help="BLAS and torch threads (0 = leave the default pools)")
    a = ap.parse_args(argv)

    t0 = time.perf_counter()
    clf = classifier_from_stages(a.profile, a.seed, load_models=False, K=a.K, quiet=True)
    from pedphone_lib.classify.stage import load_stage_cues

    cues = load_stage_cues(a.profile, a.seed)
    models = load_stage_models(a.profile, a.seed, which=("ensemble", "gaze_extractor"))
    clf.ensemble, clf.gaze_extractor = models["ensemble"], models["gaze_extractor"]
    sel = np.flatnonzero(cues["split"] == "test")[: a.n]
    images = [read_image(p) for p in cues["image_paths"][sel]]
    print(f"profile {a.profile}, seed {a.seed}: fitted on {len(clf.y_)} train pedestrians in "
          f"{time.perf_counter() - t0:.1f} s; timing {len(sel)} test pedestrians, K = {clf.K_}")
    r = time_after_pose(clf, images, cues["joints"][sel], cues["boxes"][sel], n_loop=a.loop,
                        threads=a.threads or None)
    print(f"{'ms per pedestrian':28s}{'batched':>10s}{'single':>10s}{'cpu batched':>13s}{'cpu single':>12s}")
    for part in ("hand_features", "gaze_features", "classify", "total"):
        print(f"{part:28s}{r[part + '_batched']:10.3f}{r[part + '_single']:10.3f}"
              f"{r['cpu_' + part + '_batched']:13.3f}{r['cpu_' + part + '_single']:12.3f}")
    has_loop = "classify_loop" in r          # --loop 0 skips the plain-loop baseline
    if has_loop:
        print(f"{'classify, plain loop':28s}{'':>10s}{r['classify_loop']:10.3f}{'':>13s}"
              f"{r['cpu_classify_loop']:12.3f}")
    print(f"paper: {constants.PAPER_MS_PER_PEDESTRIAN} ms per pedestrian (K = 100, pose excluded, 6th-gen i7)")
    if has_loop:
        print(f"ratio plain loop / batched: {r['loop_vs_batched']:.1f}x   plain loop / one at a time: "
              f"{r['loop_vs_single']:.1f}x   same predictions: {r['agree']}")
    ok = {"classify batched <= 0.5 ms": r["classify_batched"] <= 0.5,
          "classify single <= 2 ms": r["classify_single"] <= 2.0}
    if has_loop:
        ok["loop / batched >= 10x"] = r["loop_vs_batched"] >= 10
    for k, v in ok.items():
        print(f"target {k} (wall clock): {'met' if v else 'NOT met'}")
    # the after-pose targets as ratios measured / target (<= 1 is met)
    for label, value, target in (("after pose, one at a time", r["total_single"], 0.8),
                                 ("after pose, batched", r["total_batched"], 0.5),
                                 ("hand features, batched", r["hand_features_batched"], 0.3)):
        print(f"target {label} <= {target} ms: {value:.3f} ms, ratio {value / target:.2f} "
              f"({'met' if value <= target else 'NOT met'})")
    fl = kernel_floor(clf, images, cues["joints"][sel], cues["boxes"][sel], threads=a.threads or None)
    print("floor, one at a time (the arithmetic alone, ms per pedestrian): "
          + ", ".join(f"{k.replace('_', ' ')} {fl[k]:.3f}" for k in ("resample", "hog", "templates", "gaze_network"))
          + f"; sum {fl['floor']:.3f} ms, ratio {fl['floor'] / 0.8:.2f} to the 0.8 ms target")
    print(f"(CPU time of this process: classify batched {r['cpu_classify_batched']:.3f} ms, "
          f"single {r['cpu_classify_single']:.3f} ms; load average {_load()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
