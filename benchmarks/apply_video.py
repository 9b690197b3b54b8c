"""A trained model on street-scene video (paper IV, V-A): the pedestrian scheduling against
running every stage on every pedestrian in every frame, the frame rate with the detector,
and the detectors' recall by pedestrian height.

    .venv/bin/python benchmarks/apply_video.py [--profile full] [--seed 0] [--model DIR]
        [--people 1 4 16 32] [--frames N] [--budget 3] [--test-scales 1.0] [--esvm-every 50] [--detect-every 10]
        [--parts 1 2 3]

Prints, measured in this run on the same frames (CPU milliseconds are this process's CPU
time, which other programs on a shared machine do not inflate; wall milliseconds are what
a user waits):

1. for N pedestrians: milliseconds per frame and per-frame activity accuracy (person-frames
   against the scene's ground truth, boxes given) of the scheduler (``--budget`` pose-network
   runs per frame, GPDM filter per track, exemplar SVMs every ``--esvm-every`` frames) and of
   the full pipeline (pose, gaze, exemplar SVMs and fusion on every pedestrian every frame);
   the cost per added pedestrian (slope of ms/frame over N) of both and its ratio
   (goal: at most 1/5, for an accuracy drop of at most 0.05);
2. frames per second for 4 pedestrians at 640 x 480 with the detector (every
   ``--detect-every`` frames, the tracks carrying the boxes between), the whole loop of
   ``predict``: decoding the video, detector, association, pose and gaze networks, GPDM
   filters, exemplar SVMs and fusion, drawing and encoding the annotated video; by stage;
   with the detector in the frame's own step and in a second thread (``--detector-lag``);
   drawing and encoding run in a helper thread as in ``predict``; on two cores the main
   thread's CPU time per frame, or half of all threads' time, whichever is more, bounds
   the rate (goal: 30 on 2 cores);
3. OpenCV's HOG detectors (INRIA 64 x 128 and Daimler 48 x 96 windows, several scales
   and thresholds): recall (IoU >= 0.5) by true pedestrian height, precision and CPU time
   per frame, on scenes of 4 people (depth 3.5-12 m), 6 people (3.5-22 m, far and small
   ones) and the largest N, every 2nd frame.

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
from pedphone_lib.apply import HogPedestrianDetector, MultiPedestrianTracker, PedestrianActivityModel, evaluate_detector
from pedphone_lib.apply.model import default_model_path, fit_default_model
from pedphone_lib.data.scene import generate_scene, load_scene, scene_settings

DETECTORS = {   # label -> HogPedestrianDetector arguments
    "inria, own scale (96 px), step 1.08": {"window": "inria", "min_height": 96},
    "inria, own scale, step 1.05, score 0": {"window": "inria", "min_height": 96, "scale": 1.05, "min_score": 0.0},
    "inria, up for 80 px, step 1.05, score 0": {"window": "inria", "min_height": 80, "scale": 1.05,
                                                "min_score": 0.0},
    "inria, up for 64 px, step 1.08 (default)": {},
    "inria, up for 64 px, step 1.08, score 0": {"window": "inria", "min_score": 0.0},
    "inria, up for 64 px, step 1.05, score 0": {"window": "inria", "scale": 1.05, "min_score": 0.0},
    "daimler, own scale (92 px), step 1.1": {"window": "daimler", "min_height": 92, "scale": 1.1,
                                             "hit_threshold": 1.0},
    "daimler, up for 64 px, step 1.1": {"window": "daimler", "min_height": 64, "scale": 1.1, "hit_threshold": 1.0},
    "daimler, down for 120 px, step 1.1": {"window": "daimler", "min_height": 120, "scale": 1.1,
                                           "hit_threshold": 1.0},
}


def scene(profile: str, seed: int, n: int, frames: int, depth=None) -> tuple:
    tag = f"scene_n{n}_f{frames}" + (f"_z{depth[1]:g}" if depth else "")
    root = paths.work_dir(profile, seed, "11_apply") / "bench" / tag
    want = scene_settings("smoke", n_people=n, n_frames=frames, depth_m=depth)
    meta_path = root / "scene.json"
    if not (meta_path.is_file() and json.loads(meta_path.read_text()).get("settings") == json.loads(json.dumps(want))):
        generate_scene("smoke", seed + 100 + n, root, n_people=n, n_frames=frames, depth_m=depth, workers=2,
                       progress=False)
    meta, ds, video = load_scene(root)
    frames_rows = {int(f): np.flatnonzero(ds.frame == f) for f in np.unique(ds.frame)}
    images = {f: ds.image(int(r[0])) for f, r in frames_rows.items()}
    return ds, frames_rows, images, video


def run_given_boxes(model, ds, frames_rows, images, **kw) -> dict:
    """ms per frame (wall and CPU) and accuracy over person-frames, boxes and identities
    from the ground truth."""
    tr = MultiPedestrianTracker(model, None, **kw)
    ms, cpu, right, total = [], [], 0, 0
    for f in sorted(frames_rows):
        rows = frames_rows[f]
        ids = [int(s[1:]) for s in ds.sequence[rows]]
        t0, c0 = time.perf_counter(), time.process_time()
        res = tr.step(f, images[f], ds.boxes[rows], ids=ids)
        ms.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.process_time() - c0))
        truth = dict(zip(ids, ds.activity[rows]))
        right += sum(int(r["pred"] == truth[r["track"]]) for r in res)
        total += len(res)
    # frame 0 measures every pedestrian (a new track has no pose to carry): the steady state is after it
    return {"ms": float(np.mean(ms)), "cpu_ms": float(np.mean(cpu)), "steady_cpu_ms": float(np.mean(cpu[1:] or cpu)),
            "accuracy": right / max(total, 1),
            "person_frames": total, "pose_runs": tr.counts["pose_runs"] / len(ms),
            "timings": {k: round(1e3 * v / len(ms), 1) for k, v in tr.timings.items()}}


def part_scheduler(a, model, frames) -> None:
    rows = []
    print(f"\n1. scheduler (budget {a.budget} pose runs/frame, GPDM filter per track, "
          f"ESVM every {a.esvm_every} frames) vs every stage on every pedestrian every frame; {frames} frames, "
          "boxes given", flush=True)
    print(f"{'N':>4} {'sched ms/frame':>15} {'(CPU)':>7} {'full ms/frame':>14} {'(CPU)':>7} {'CPU ratio':>10} "
          f"{'sched acc':>10} {'full acc':>9} {'pose runs/frame':>16} {'CPU after frame 0: sched / full':>32}")
    for n in a.people:
        ds, fr, imgs, _ = scene(a.profile, a.seed, n, frames)
        s = run_given_boxes(model, ds, fr, imgs, budget=a.budget, esvm_every=a.esvm_every, use_tracker=True,
                            test_scales=a.test_scales, seed=a.seed)
        f = run_given_boxes(model, ds, fr, imgs, budget=None, esvm_every=1, use_tracker=False)
        rows.append((n, s, f))
        print(f"{n:4d} {s['ms']:15.1f} {s['cpu_ms']:7.1f} {f['ms']:14.1f} {f['cpu_ms']:7.1f} "
              f"{s['cpu_ms'] / f['cpu_ms']:10.3f} {s['accuracy']:10.3f} {f['accuracy']:9.3f} "
              f"{s['pose_runs']:8.2f} / {f['pose_runs']:<6.2f} {s['steady_cpu_ms']:17.1f} / {f['steady_cpu_ms']:.1f}",
              flush=True)
        print(f"     wall ms/frame by stage: scheduler {s['timings']}; full {f['timings']}", flush=True)
    ns = np.array([r[0] for r in rows], float)
    if len(ns) >= 2:
        pf = sum(r[1]["person_frames"] for r in rows)
        acc_s = sum(r[1]["accuracy"] * r[1]["person_frames"] for r in rows) / pf
        acc_f = sum(r[2]["accuracy"] * r[2]["person_frames"] for r in rows) / pf
        for key, what in (("cpu_ms", "CPU"), ("steady_cpu_ms", "CPU after frame 0"), ("ms", "wall")):
            slope_s = np.polyfit(ns, [r[1][key] for r in rows], 1)[0]
            slope_f = np.polyfit(ns, [r[2][key] for r in rows], 1)[0]
            print(f"cost per added pedestrian ({what} ms): scheduler {slope_s:.2f}, full {slope_f:.2f}, ratio "
                  f"{slope_s / slope_f:.3f} (goal <= 0.2)")
        print(f"accuracy over all person-frames: scheduler {acc_s:.3f}, full {acc_f:.3f}, drop {acc_f - acc_s:+.3f} "
              "(goal <= 0.05)")


def part_frame_rate(a, model, frames) -> None:
    print(f"\n2. 4 pedestrians at 640 x 480, detector every {a.detect_every} frames, budget {a.budget}, "
          f"{a.threads} thread(s) per library: the whole loop (decode, track, draw, encode)", flush=True)
    ds, fr, imgs, video = scene(a.profile, a.seed, 4, frames)
    for lag in sorted({0, a.detector_lag}):
        frame_rate(a, model, video, lag)


def frame_rate(a, model, video, lag: int) -> None:
    import cv2

    from pedphone_lib.apply.predict import AnnotatedVideoWriter
    from pedphone_lib.apply.tracks import result_records
    from pedphone_lib.data.scene import open_video_writer

    t0 = time.perf_counter()
    tr = MultiPedestrianTracker(model, HogPedestrianDetector(), budget=a.budget, detect_every=a.detect_every,
                                test_scales=a.test_scales,
                                esvm_every=a.esvm_every, detector_lag=lag, seed=a.seed)
    setup = time.perf_counter() - t0
    out = paths.work_dir(a.profile, a.seed, "11_apply") / "bench" / "annotated"
    cap = cv2.VideoCapture(str(video))
    cv_writer, written = open_video_writer(out, 30.0, (640, 480))
    writer = AnnotatedVideoWriter(cv_writer)
    wall = {k: 0.0 for k in ("decode", "track", "draw+encode")}
    c0, m0, w0, n, n_res = time.process_time(), time.thread_time(), time.perf_counter(), 0, 0
    while True:
        t = time.perf_counter()
        ok, frame = cap.read()
        if not ok:
            break
        rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        t1 = time.perf_counter()
        res = tr.step(n, rgb)
        recs = result_records(res, model)
        t2 = time.perf_counter()
        writer.write(rgb, recs)
        t3 = time.perf_counter()
        wall["decode"] += t1 - t
        wall["track"] += t2 - t1
        wall["draw+encode"] += t3 - t2
        n += 1
        n_res += len(res)
    tr.close()
    writer.close()
    cpu, main, dt = time.process_time() - c0, time.thread_time() - m0, time.perf_counter() - w0
    cap.release()
    written.unlink(missing_ok=True)
    det = 1e3 * tr.timings["detector_cpu"] / n
    what = "in the frame's own step" if lag == 0 else f"in a second thread, matched {lag} frames later"
    print(f"  detector {what}:")
    print(f"  {n / dt:.1f} frames per second wall ({1e3 * dt / n:.1f} ms/frame); CPU {1e3 * cpu / n:.1f} ms/frame "
          f"(all threads: {n / cpu:.1f} frames per CPU-second), of which the detector {det:.1f}")
    main_ms, rest_ms = 1e3 * main / n, 1e3 * (cpu - main) / n
    bound = 1e3 / max(main_ms, (main_ms + rest_ms) / 2)
    print(f"  the main thread's CPU {main_ms:.1f} ms/frame, the helper threads' (drawing and encoding"
          f"{', the detector' if lag else ''}) {rest_ms:.1f}: on two free cores the main thread or half "
          f"the total, whichever is more, bounds the rate at {bound:.1f} frames per second (goal >= 30)")
    print(f"  {n_res / n:.1f} tracks reported per frame; {tr.counts['detector_runs']} detector runs, "
          f"{tr.counts['local_searches'] / n:.2f} searches around a box, {tr.counts['pose_runs'] / n:.2f} pose runs "
          f"and {tr.counts['esvm_runs'] / n:.2f} exemplar-SVM runs per frame; filter set-up {setup:.2f} s once per "
          "video (not in the rate)")
    parts = {k: round(1e3 * v / n, 1) for k, v in {**wall, **tr.timings}.items()}
    print(f"  wall ms/frame by stage {parts}", flush=True)


def part_detectors(a, frames) -> None:
    big = max(a.people)
    print(f"\n3. HOG detectors: recall (IoU >= 0.5) by true pedestrian height, precision, CPU ms per 640 x 480 "
          f"frame; scenes of 4 people, 6 people up to 22 m and {big} people, every 2nd frame", flush=True)
    sets = [scene(a.profile, a.seed, 4, frames), scene(a.profile, a.seed, 6, frames, (3.5, 22.0)),
            scene(a.profile, a.seed, big, frames)]
    header = None
    for label, kw in DETECTORS.items():
        det = HogPedestrianDetector(**kw)
        res = [evaluate_detector(det, ds, {f: imgs[f] for f in sorted(imgs)[::2]}) for ds, _, imgs, _ in sets]
        n = np.array([[r["n"] for r in x["recall"]] for x in res])
        hit = np.array([[r["n"] * (r["recall"] if r["n"] else 0) for r in x["recall"]] for x in res])
        rec = hit.sum(0) / np.maximum(n.sum(0), 1)
        if header is None:
            bins = [r["height_px"] for r in res[0]["recall"]]
            header = f"{'detector':42s} " + " ".join(f"{b:>8}" for b in bins) + f" {'all':>6} {'prec':>5} {'CPU ms':>7}"
            print(f"{'true boxes per height bin':42s} " + " ".join(f"{int(v):8d}" for v in n.sum(0)))
            print(header)
        prec = np.mean([x["precision"] for x in res])
        cpu = np.mean([x["cpu_ms"] for x in res])
        print(f"{label:42s} " + " ".join(f"{v:8.2f}" for v in rec) + f" {hit.sum() / n.sum():6.2f} {prec:5.2f} "
              f"{cpu:7.0f}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="full", choices=paths.PROFILES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default=None, help="model bundle (default: notebook 11's, fitted when missing)")
    ap.add_argument("--people", type=int, nargs="+", default=[1, 4, 16, 32])
    ap.add_argument("--frames", type=int, default=None, help="frames per scene (default: smoke 30, full 60)")
    ap.add_argument("--budget", type=int, default=3)
    ap.add_argument("--test-scales", type=float, nargs="+", default=[1.0],
                    help="framings per pose measurement in the scheduler and the video loop (the full pipeline "
                         "keeps the network's own)")
    ap.add_argument("--esvm-every", type=int, default=50)
    ap.add_argument("--detect-every", type=int, default=10)
    ap.add_argument("--detector-lag", type=int, default=5,
                    help="part 2 also runs the detector in a second thread, matched this many frames later")
    ap.add_argument("--parts", type=int, nargs="+", default=[1, 2, 3], help="which of the three measurements")
    ap.add_argument("--threads", type=int, default=2,
                    help="torch and OpenCV threads (1 is far faster on a machine other processes keep busy)")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    import cv2

    cv2.setNumThreads(a.threads)
    frames = a.frames or (30 if a.profile == "smoke" else 60)
    model = None
    if {1, 2} & set(a.parts):
        path = Path(a.model) if a.model else default_model_path(a.profile, a.seed)
        if not (path / "manifest.json").is_file():
            print(f"fitting the model bundle {path} on the {a.profile} singles ...", flush=True)
            fit_default_model(a.profile, a.seed, path)
        model = PedestrianActivityModel.load(path, log=lambda *_: None)
        print(f"model {path} ({model.manifest_['training_data']['n']} training pedestrians); "
              f"GPDM bank: {'yes' if model.bank_ else 'no'}; torch threads {torch.get_num_threads()}")
    if 1 in a.parts:
        part_scheduler(a, model, frames)
    if 2 in a.parts:
        part_frame_rate(a, model, frames)
    if 3 in a.parts:
        part_detectors(a, frames)


if __name__ == "__main__":
    main()
