"""A trained model on street-scene video (paper IV, V-A): the pedestrian scheduling against
running every stage on every pedestrian in every frame, the frame rate with the detector,
and the detector's recall by pedestrian height.

    .venv/bin/python benchmarks/apply_video.py [--profile full] [--seed 0] [--model DIR]
        [--people 1 4 16 32] [--frames 40] [--budget 2] [--esvm-every 50] [--detect-every 10]

Prints, measured in this run on the same frames:

1. for N pedestrians: milliseconds per frame and per-frame activity accuracy (person-frames
   against the scene's ground truth, boxes given) of the scheduler (``--budget`` pose-network
   runs per frame, GPDM filter per track, exemplar SVMs every ``--esvm-every`` frames) and of
   the full pipeline (pose, gaze, exemplar SVMs and fusion on every pedestrian every frame);
   the cost per added pedestrian (slope of ms/frame over N) of both and its ratio
   (goal: at most 1/5, for an accuracy drop of at most 0.05);
2. frames per second for 4 pedestrians at 640 x 480 with the detector (every
   ``--detect-every`` frames, the tracks carrying the boxes between) (goal: 30 on 2 cores);
3. the HOG detector's recall (IoU >= 0.5) by true pedestrian height, and its precision, on
   the scene of the largest N.

The model is the bundle notebook 11 saves (``data/work/<run>/11_apply/model``), fitted here
on the profile's synthetic singles when missing (needs notebooks 01, 04 and 07).  Scenes are
rendered once and kept under ``data/work/<run>/11_apply/bench/``.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from pedphone_lib import paths
from pedphone_lib.apply import HogPedestrianDetector, MultiPedestrianTracker, PedestrianActivityModel, recall_by_height
from pedphone_lib.apply.model import default_model_path, fit_default_model
from pedphone_lib.data.scene import generate_scene, load_scene, scene_settings


def scene(profile: str, seed: int, n: int, frames: int) -> tuple:
    root = paths.work_dir(profile, seed, "11_apply") / "bench" / f"scene_n{n}_f{frames}"
    want = scene_settings("smoke", n_people=n, n_frames=frames)
    meta_path = root / "scene.json"
    if not (meta_path.is_file() and json.loads(meta_path.read_text()).get("settings") == json.loads(json.dumps(want))):
        generate_scene("smoke", seed + 100 + n, root, n_people=n, n_frames=frames, workers=2, progress=False)
    meta, ds, video = load_scene(root)
    frames_rows = {int(f): np.flatnonzero(ds.frame == f) for f in np.unique(ds.frame)}
    images = {f: ds.image(int(r[0])) for f, r in frames_rows.items()}
    return ds, frames_rows, images


def run_given_boxes(model, ds, frames_rows, images, **kw) -> dict:
    """ms per frame and accuracy over person-frames, boxes and identities from the ground truth."""
    tr = MultiPedestrianTracker(model, None, **kw)
    ms, right, total = [], 0, 0
    for f in sorted(frames_rows):
        rows = frames_rows[f]
        ids = [int(s[1:]) for s in ds.sequence[rows]]
        t0 = time.perf_counter()
        res = tr.step(f, images[f], ds.boxes[rows], ids=ids)
        ms.append(1e3 * (time.perf_counter() - t0))
        truth = dict(zip(ids, ds.activity[rows]))
        right += sum(int(r["pred"] == truth[r["track"]]) for r in res)
        total += len(res)
    return {"ms": float(np.mean(ms)), "accuracy": right / max(total, 1), "person_frames": total,
            "timings": {k: round(1e3 * v / len(ms), 2) for k, v in tr.timings.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="full", choices=("smoke", "full"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default=None, help="model bundle (default: notebook 11's, fitted when missing)")
    ap.add_argument("--people", type=int, nargs="+", default=[1, 4, 16, 32])
    ap.add_argument("--frames", type=int, default=None, help="frames per scene (default: smoke 30, full 60)")
    ap.add_argument("--budget", type=int, default=2)
    ap.add_argument("--esvm-every", type=int, default=50)
    ap.add_argument("--detect-every", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2,
                    help="torch and OpenCV threads (1 is far faster on a machine other processes keep busy)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    import cv2

    cv2.setNumThreads(a.threads)
    frames = a.frames or (30 if a.profile == "smoke" else 60)
    path = Path(a.model) if a.model else default_model_path(a.profile, a.seed)
    if not (path / "manifest.json").is_file():
        print(f"fitting the model bundle {path} on the {a.profile} singles ...", flush=True)
        fit_default_model(a.profile, a.seed, path)
    model = PedestrianActivityModel.load(path, log=lambda *_: None)
    print(f"model {path} ({model.manifest_['training_data']['n']} training pedestrians); "
          f"GPDM bank: {'yes' if model.bank_ else 'no'}; torch threads {torch.get_num_threads()}")

    rows = []
    print(f"\n1. scheduler (budget {a.budget} pose runs/frame, GPDM filter per track, "
          f"ESVM every {a.esvm_every} frames) "
          f"vs every stage on every pedestrian every frame; {frames} frames, boxes given")
    print(f"{'N':>4} {'sched ms/frame':>15} {'full ms/frame':>14} {'cost ratio':>11} {'sched acc':>10} {'full acc':>9}")
    for n in a.people:
        ds, fr, imgs = scene(a.profile, a.seed, n, frames)
        s = run_given_boxes(model, ds, fr, imgs, budget=a.budget, esvm_every=a.esvm_every, use_tracker=True,
                            seed=a.seed)
        f = run_given_boxes(model, ds, fr, imgs, budget=None, esvm_every=1, use_tracker=False)
        rows.append((n, s, f))
        print(f"{n:4d} {s['ms']:15.1f} {f['ms']:14.1f} {s['ms'] / f['ms']:11.3f} {s['accuracy']:10.3f} "
              f"{f['accuracy']:9.3f}   (sched parts ms/frame {s['timings']}; full {f['timings']})", flush=True)
    ns = np.array([r[0] for r in rows], float)
    if len(ns) >= 2:
        slope_s = np.polyfit(ns, [r[1]["ms"] for r in rows], 1)[0]
        slope_f = np.polyfit(ns, [r[2]["ms"] for r in rows], 1)[0]
        pf = sum(r[1]["person_frames"] for r in rows)
        acc_s = sum(r[1]["accuracy"] * r[1]["person_frames"] for r in rows) / pf
        acc_f = sum(r[2]["accuracy"] * r[2]["person_frames"] for r in rows) / pf
        print(f"cost per added pedestrian: scheduler {slope_s:.2f} ms, full {slope_f:.2f} ms, ratio "
              f"{slope_s / slope_f:.3f} (goal <= 0.2); accuracy over all person-frames: scheduler {acc_s:.3f}, "
              f"full {acc_f:.3f}, drop {acc_f - acc_s:+.3f} (goal <= 0.05)")

    print(f"\n2. 4 pedestrians at 640 x 480, detector every {a.detect_every} frames, budget {a.budget}")
    ds, fr, imgs = scene(a.profile, a.seed, 4, frames)
    det = HogPedestrianDetector()
    tr = MultiPedestrianTracker(model, det, budget=a.budget, detect_every=a.detect_every, esvm_every=a.esvm_every,
                                seed=a.seed)
    t0 = time.perf_counter()
    n_res = 0
    for f in sorted(imgs):
        n_res += len(tr.step(f, imgs[f]))
    dt = time.perf_counter() - t0
    parts = {k: round(1e3 * v / len(imgs), 1) for k, v in tr.timings.items()}
    print(f"{len(imgs) / dt:.1f} frames per second ({1e3 * dt / len(imgs):.1f} ms/frame; {n_res / len(imgs):.1f} "
          f"tracks per frame; ms/frame by stage {parts}) (goal >= 30)")

    big = max(a.people)
    print(f"\n3. HOG detector recall (IoU >= 0.5) by true pedestrian height, {big}-pedestrian scene, every 2nd frame")
    ds, fr, imgs = scene(a.profile, a.seed, big, frames)
    keep = sorted(imgs)[::2]
    B, F = [], []
    t0 = time.perf_counter()
    for f in keep:
        b, _ = det(imgs[f])
        B.append(b)
        F += [f] * len(b)
    det_ms = 1e3 * (time.perf_counter() - t0) / len(keep)
    B = np.concatenate(B) if B else np.zeros((0, 4))
    sel = np.isin(ds.frame, keep)
    rec = recall_by_height(ds.boxes[sel], ds.frame[sel], B, F, bins=(0, 96, 128, 160, 240, 1e9))
    from pedphone_lib.apply import iou_matrix

    F = np.array(F)
    good = [iou_matrix(ds.boxes[sel & (ds.frame == f)], B[F == f]).max(0, initial=0) >= 0.5
            for f in keep if (F == f).any()]
    prec = float(np.concatenate(good).mean()) if good else float("nan")
    for r in rec:
        print(f"  height {r['height_px']:>9} px: {r['n']:4d} boxes, recall {r['recall']:.3f}")
    print(f"  precision {prec:.3f}; {det_ms:.0f} ms per 640 x 480 frame")


if __name__ == "__main__":
    main()
