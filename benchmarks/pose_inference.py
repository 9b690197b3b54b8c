"""Pose inference speed on the CPU: person crops per second, batched and one at a time.

    python benchmarks/pose_inference.py --profile full [--threads 2] [--n 256]

Times the CPM of the profile's settings (trained weights from notebook 01 when they exist,
else an untrained network of the same size: the cost is the same) on real crops of the
profile's pedestrians when the dataset exists, else on random crops.  Reports the network
alone and the whole ``predict`` (cropping, flip test, the multi-scale average of the
profile's ``test_scales``, decoding) and their ratio, and ``predict`` at one scale beside it.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from pedphone_lib import paths
from pedphone_lib.pose import PoseEstimator


def _best(fn, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="full", choices=paths.PROFILES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--n", type=int, default=256, help="crops in the batched run")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    ck = paths.artefact(args.profile, args.seed, "pose_finetuned")
    est = PoseEstimator.load(ck, device="cpu") if ck.is_file() else PoseEstimator(settings=args.profile, device="cpu")
    st = est.settings
    root = paths.dataset_dir(args.profile, args.seed) / "singles"
    if (root / "manifest.json").is_file():
        from pedphone_lib.data import load_dataset

        ds = load_dataset(root)
        rows = np.arange(min(args.n, len(ds)))
        images = [ds.image(i) for i in rows]
        boxes = ds.boxes[rows]
        source = f"{len(rows)} pedestrians of {root}"
    else:
        rng = np.random.default_rng(0)
        images = [rng.integers(0, 255, (480, 640, 3), dtype=np.uint8) for _ in range(args.n)]
        boxes = np.tile([[250.0, 60.0, 120.0, 300.0]], (args.n, 1))
        source = f"{args.n} random images"
    n = len(boxes)
    print(f"profile {args.profile}: input {st['input_size']}, {st['stages']} stages, flip test {st['flip_test']}, "
          f"test scales {est.test_scales()}, "
          f"{args.threads} threads, weights {'trained' if ck.is_file() else 'untrained'}; {source}")

    x = torch.zeros(n, 3, *st["input_size"])
    with torch.inference_mode():
        est.model(x[:8])
        t_net_b = _best(lambda: est.model(x), args.reps)
        t_net_1 = _best(lambda: [est.model(x[i:i + 1]) for i in range(min(n, 64))], args.reps) / min(n, 64)
    est.predict(images[:8], boxes[:8])
    t_pred_b = _best(lambda: est.predict(images, boxes, batch_size=64), args.reps)
    m = min(n, 64)
    t_pred_1 = _best(lambda: [est.predict(images[i:i + 1], boxes[i:i + 1]) for i in range(m)], args.reps) / m
    print(f"network only   batched: {n / t_net_b:8.1f} crops/s   one at a time: {1 / t_net_1:8.1f} crops/s"
          f"   ratio {t_net_1 * n / t_net_b:.1f}x")
    print(f"full predict   batched: {n / t_pred_b:8.1f} crops/s   one at a time: {1 / t_pred_1:8.1f} crops/s"
          f"   ratio {t_pred_1 * n / t_pred_b:.1f}x")
    print(f"per pedestrian batched: {1000 * t_pred_b / n:.2f} ms (predict), {1000 * t_net_b / n:.2f} ms (network)")
    if est.test_scales() != (1.0,):
        t_one = _best(lambda: est.predict(images, boxes, batch_size=64, test_scales=(1.0,)), args.reps)
        print(f"one scale only batched: {1000 * t_one / n:.2f} ms per pedestrian; the {len(est.test_scales())} "
              f"scales cost {t_pred_b / t_one:.1f}x that")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
