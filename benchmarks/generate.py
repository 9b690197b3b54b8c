"""Speed of the synthetic generator: per-item render cost and projected full-profile time.

    python benchmarks/generate.py --profile smoke          # renders a sample of each corpus
    python benchmarks/generate.py --profile smoke --write  # also times generate_all end to end

The goal (SPEC): the paper-scale corpora in a few minutes on 2 cores (this stage's share
of the 20-minute budget: 3 minutes).
"""
from __future__ import annotations

import argparse
import tempfile
import time

from pedphone_lib.data import synthetic as syn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--profile", default="smoke", choices=["smoke", "class", "full"])
    ap.add_argument("--sample", type=int, default=24, help="items rendered per corpus")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="also run generate_all for the profile into a temp folder")
    args = ap.parse_args()
    st = syn.SETTINGS["full"]
    n = args.sample
    jobs = {
        "singles": (syn.render_single, [(0, i, i % 3, "train", st) for i in range(n)], st["n_singles"]),
        # frames of one sequence (its backdrop is rendered once per worker and cached)
        "sequences": (syn.render_frame, [(0, 0, (7 * k) % 250, st) for k in range(n)],
                      st["n_sequences"] * st["sequence_frames"]),
        "pose_pretrain": (syn.render_pose_item, [(0, i, st) for i in range(n)], st["n_pose_pretrain"]),
        "gaze_pretrain": (syn.render_gaze_item, [(0, i, st) for i in range(n)], st["n_gaze_pretrain"]),
    }
    total = 0.0
    print(f"{'corpus':14s} {'ms/item (1 core)':>16s} {'full items':>10s} {'full s (1 core)':>15s}")
    for name, (fn, js, n_full) in jobs.items():
        fn(js[0])                                    # warm caches (sequence backdrops)
        t = time.process_time()
        for j in js[1:]:
            fn(j)
        ms = 1000 * (time.process_time() - t) / max(len(js) - 1, 1)
        total += ms * n_full / 1000
        print(f"{name:14s} {ms:16.1f} {n_full:10d} {ms * n_full / 1000:15.1f}")
    budget = 180.0
    est = total / args.workers
    print(f"projected full generation on {args.workers} cores: {est:.0f} s "
          f"(budget {budget:.0f} s, ratio {est / budget:.2f})")
    if args.write:
        with tempfile.TemporaryDirectory() as d:
            t = time.time()
            syn.generate_all(args.profile, 0, out=d, workers=args.workers, progress=False)
            wall = time.time() - t
        print(f"generate_all({args.profile!r}) wall time: {wall:.1f} s with {args.workers} workers")


if __name__ == "__main__":
    main()
