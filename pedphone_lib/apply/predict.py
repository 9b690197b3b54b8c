"""``python -m pedphone_lib predict --model MODEL INPUT... --out DIR``: a trained model on
unlabelled photos, folders and videos.

Inputs: image files, video files (read with OpenCV's ``VideoCapture``), folders (their
images and videos, not recursing; a scene folder written by ``generate --scene`` stands
for its video; a dataset folder in the project's format for its images with the records'
boxes).  Person boxes come from ``--boxes`` (JSON or CSV, see :func:`read_boxes`), a
dataset's records, or the HOG pedestrian detector.  Images are classified box by box with
the whole single-frame method; videos with :class:`~pedphone_lib.apply.tracks.MultiPedestrianTracker`
(tracks, GPDM filter per track, ESVM schedule, pose-network budget per frame).

Writes ``DIR/predictions.jsonl``, one line per person per image or video frame::

    {"file", "frame", "track", "box": [x, y, w, h], "joints": {name: [x, y, score]},
     "activity", "probabilities": {class: p}, "cues": {"gaze", "hand", "prior": [3 floats]},
     "pose_measured", "esvm_ran"}          (track/frame/flags for video frames)

and an annotated copy of every input beside it (``<name>_annotated.jpg`` / ``.mp4``): box,
skeleton, label and confidence.  A file that cannot be read is reported by name and skipped;
the exit status is then 1, with the other files' results written.
"""
from __future__ import annotations

import csv
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from ..constants import ACTIVITIES, SKELETON_EDGES

IMAGE_EXT = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp"}
VIDEO_EXT = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".webm"}
COLOURS = {0: (60, 180, 75), 1: (255, 140, 0), 2: (220, 40, 60)}   # RGB per activity
SHORT = {0: "none", 1: "texting", 2: "call"}


class PredictError(ValueError):
    """A bad input or output argument of ``predict``; the message names it."""


# ------------------------------------------------------------------------------ inputs
def expand_inputs(inputs) -> list[tuple[str, Path, dict]]:
    """(kind, path, extra) per file to process: kind "image" or "video"; a dataset folder
    gives its images with ``extra["boxes"]``.  Raises :class:`PredictError` for a missing path."""
    out = []
    for raw in inputs:
        p = Path(raw)
        if not p.exists():
            raise PredictError(f"input {raw}: no such file or folder")
        if p.is_dir():
            if (p / "scene.json").is_file():
                meta = json.loads((p / "scene.json").read_text())
                out.append(("video", p / meta["video"], {}))
            elif (p / "manifest.json").is_file() and (p / "records.jsonl").is_file():
                from ..data.schema import load_dataset

                ds = load_dataset(p)
                by_image: dict[str, list] = {}
                for path, box in zip(ds.image_paths, ds.boxes):
                    by_image.setdefault(path, []).append(box)
                out += [("image", Path(k), {"boxes": np.array(v)}) for k, v in by_image.items()]
            else:
                for f in sorted(p.iterdir()):
                    ext = f.suffix.lower()
                    if f.is_file() and ext in IMAGE_EXT | VIDEO_EXT and not f.stem.endswith("_annotated"):
                        out.append(("video" if ext in VIDEO_EXT else "image", f, {}))
        else:
            out.append(("video" if p.suffix.lower() in VIDEO_EXT else "image", p, {}))
    return out


def read_boxes(path) -> dict:
    """Boxes per file (and frame) from JSON or CSV.

    JSON: ``{"file name": [[x, y, w, h], ...]}`` for images, ``{"file name": {"frame": [[...], ...]}}``
    for videos.  CSV: header ``file,frame,x,y,w,h`` (frame empty for images).  File names
    match the input's name or its full path.  Returns {name: array (N, 4)} or
    {name: {frame: array}}.
    """
    path = Path(path)
    if not path.is_file():
        raise PredictError(f"--boxes {path}: no such file")
    out: dict = {}
    if path.suffix.lower() == ".csv":
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        need = {"file", "x", "y", "w", "h"}
        if not rows or not need <= set(rows[0]):
            raise PredictError(f"--boxes {path}: expected a header with {sorted(need | {'frame'})}")
        for i, r in enumerate(rows, 2):
            try:
                b = [float(r[k]) for k in ("x", "y", "w", "h")]
            except ValueError:
                raise PredictError(f"--boxes {path}: line {i}: x, y, w, h must be numbers") from None
            fr = (r.get("frame") or "").strip()
            if fr:
                out.setdefault(r["file"], {}).setdefault(int(fr), []).append(b)
            else:
                out.setdefault(r["file"], []).append(b)
    else:
        try:
            raw = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise PredictError(f"--boxes {path}: not valid JSON ({e})") from None
        if not isinstance(raw, dict):
            raise PredictError(f"--boxes {path}: expected an object mapping file names to boxes")
        for k, v in raw.items():
            out[k] = {int(f): b for f, b in v.items()} if isinstance(v, dict) else v
    for k, v in out.items():
        items = v.values() if isinstance(v, dict) else [v]
        for b in items:
            a = np.asarray(b, float)
            if a.size and (a.ndim != 2 or a.shape[1] != 4 or (a[:, 2:] <= 0).any()):
                raise PredictError(f"--boxes {path}: {k}: boxes must be [x, y, w, h] with positive size")
    return {k: ({f: np.asarray(b, float).reshape(-1, 4) for f, b in v.items()} if isinstance(v, dict)
                else np.asarray(v, float).reshape(-1, 4)) for k, v in out.items()}


def _boxes_for(boxes: dict | None, path: Path):
    if not boxes:
        return None
    for key in (str(path), path.name):
        if key in boxes:
            return boxes[key]
    return None


# ------------------------------------------------------------------------------ drawing
def annotate(image: np.ndarray, records: list[dict]) -> np.ndarray:
    """A copy of an RGB image with each person's box, skeleton, label and confidence."""
    from ..constants import JOINTS

    img = np.ascontiguousarray(image).copy()
    H = img.shape[0]
    th = max(1, int(round(H / 320)))
    for r in records:
        a = ACTIVITIES.index(r["activity"])
        col = COLOURS[a]
        x, y, w, h = (int(round(v)) for v in r["box"])
        cv2.rectangle(img, (x, y), (x + w, y + h), col, th)
        j = np.array([r["joints"][n][:2] for n in JOINTS], float)
        if np.isfinite(j).all():
            for e0, e1 in SKELETON_EDGES:
                cv2.line(img, tuple(int(v) for v in j[e0]), tuple(int(v) for v in j[e1]), (255, 255, 255), th + 1,
                         cv2.LINE_AA)
                cv2.line(img, tuple(int(v) for v in j[e0]), tuple(int(v) for v in j[e1]), col, th, cv2.LINE_AA)
            for p in j:
                cv2.circle(img, (int(p[0]), int(p[1])), th + 1, (255, 255, 0), -1, cv2.LINE_AA)
        conf = r["probabilities"][r["activity"]]
        label = (f"#{r['track']} " if r.get("track") is not None else "") + f"{SHORT[a]} {conf:.2f}"
        scale = 0.4 * th
        (tw, tht), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        ty = max(y - 3, tht + 3)
        cv2.rectangle(img, (x, ty - tht - 3), (x + tw + 2, ty + 2), col, -1)
        cv2.putText(img, label, (x + 1, ty), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return img


# ------------------------------------------------------------------------------ running
def _unique(out: Path, stem: str, suffix: str, used: set) -> Path:
    name, k = f"{stem}_annotated{suffix}", 1
    while name in used:
        k += 1
        name = f"{stem}_{k}_annotated{suffix}"
    used.add(name)
    return out / name


def predict_image(model, path: Path, boxes, detector) -> tuple[np.ndarray, list[dict]]:
    """(RGB image, records) of one image file."""
    from ..data.schema import read_image

    img = read_image(path)
    if boxes is None:
        boxes, _ = detector(img)
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    det = model.predict_details(img, boxes)
    recs = model.records(det, boxes)
    return img, [{"file": str(path), "frame": None, "track": None, **r} for r in recs]


def predict_video(model, path: Path, boxes: dict | None, detector, out_video: Path, tracker_kw: dict,
                  progress: bool = True, max_frames: int | None = None, timings: dict | None = None):
    """Yields the records of each frame of a video and writes the annotated video; ``boxes``
    {frame: (N, 4)} replaces the detector; ``timings`` receives the tracker's seconds per stage."""
    from tqdm import tqdm

    from ..data.scene import open_video_writer
    from .tracks import MultiPedestrianTracker, result_records

    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise PredictError(f"{path}: OpenCV cannot open this video")
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    ok, frame = cap.read()
    if not ok:
        cap.release()
        raise PredictError(f"{path}: no frame could be decoded")
    H, W = frame.shape[:2]
    writer, written = open_video_writer(out_video.parent / (".partial_" + out_video.stem), fps, (W, H))
    tracker = MultiPedestrianTracker(model, detector, **tracker_kw)
    bar = tqdm(total=n or None, desc=path.name, disable=not progress, leave=False)
    t = 0
    done = False
    try:
        while ok and (max_frames is None or t < max_frames):
            rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
            given = None if boxes is None else boxes.get(t, np.zeros((0, 4)))
            res = tracker.step(t, rgb, given)
            recs = [{"file": str(path), **r} for r in result_records(res, model)]
            writer.write(cv2.cvtColor(annotate(rgb, recs), cv2.COLOR_RGB2BGR))
            yield recs
            bar.update(1)
            t += 1
            ok, frame = cap.read()
        done = True
    finally:
        tracker.close()
        cap.release()
        writer.release()
        bar.close()
        if not done:
            written.unlink(missing_ok=True)
    os.replace(written, out_video.with_suffix(written.suffix))
    if timings is not None:
        timings.update(tracker.timings, frames=t)


# A video's pose measurements: one framing each (the filter averages over frames), three
# pose-network runs per frame.  Measured (benchmarks/apply_video.py, full profile, 1 to 32
# pedestrians, 80 frames): the network's three framings cost twice as much per measurement for
# no accuracy (scheduler 0.465 against 0.474 with one framing at budget 3); budget 2 lost 0.065
# of the full pipeline's per-frame accuracy, budget 3 0.004.
VIDEO_SCALES = (1.0,)


def run_predict(model_path, inputs, out, boxes_file=None, budget: int = 3, detect_every: int = 10,
                esvm_every: int = 50, min_height: float = 64.0, detector_lag: int = 5, test_scales=VIDEO_SCALES,
                progress: bool = True, log=print) -> dict:
    """Everything ``predict`` does (see the module doc); returns {"ok": [...], "failed": {file: reason},
    "n_records": int, "files": {...}}."""
    from .. import io as pio
    from .detector import HogPedestrianDetector
    from .model import PedestrianActivityModel, check_output_dir

    out = Path(out)
    check_output_dir(out)
    items = expand_inputs(inputs)
    if not items:
        raise PredictError(f"no images or videos in {list(map(str, inputs))}")
    boxes = read_boxes(boxes_file) if boxes_file else None
    model = PedestrianActivityModel.load(model_path, log=log)   # a bad bundle raises ModelBundleError here
    out.mkdir(parents=True, exist_ok=True)
    detector = HogPedestrianDetector(min_height=min_height)
    tracker_kw = {"budget": budget, "detect_every": detect_every, "esvm_every": esvm_every,
                  "detector_lag": detector_lag, "test_scales": test_scales}
    tmp = out / ".predictions.jsonl.partial"
    used: set = set()
    result = {"ok": [], "failed": {}, "n_records": 0, "files": {}}
    t0 = time.perf_counter()
    from tqdm import tqdm

    with open(tmp, "w") as f:
        for kind, path, extra in tqdm(items, desc="files", disable=not progress or len(items) < 2, leave=False):
            try:
                given = extra.get("boxes") if extra.get("boxes") is not None else _boxes_for(boxes, path)
                if kind == "image":
                    img, recs = predict_image(model, path, given, detector)
                    dst = _unique(out, path.stem, ".jpg", used)
                    jpg = cv2.imencode(".jpg", cv2.cvtColor(annotate(img, recs), cv2.COLOR_RGB2BGR))[1]
                    pio.write_bytes(dst, jpg.tobytes())
                    lines = [recs]
                else:
                    dst = _unique(out, path.stem, ".mp4", used)
                    lines = predict_video(model, path, given if isinstance(given, dict) else None, detector, dst,
                                          tracker_kw, progress)
                for recs in lines:
                    for r in recs:
                        f.write(json.dumps(r, sort_keys=False) + "\n")
                    result["n_records"] += len(recs)
                if kind == "video":
                    dst = next(out.glob(f"{dst.stem}.*"))
                result["files"][str(path)] = str(dst)
                result["ok"].append(str(path))
            except (OSError, ValueError, cv2.error, RuntimeError) as e:
                result["failed"][str(path)] = f"{type(e).__name__}: {e}"
                print(f"error: {path}: {e} (skipped)", file=sys.stderr)
    os.replace(tmp, out / "predictions.jsonl")
    result["seconds"] = round(time.perf_counter() - t0, 1)
    return result


def predict_cli(args) -> int:
    """Entry point of ``python -m pedphone_lib predict`` (0 all ok, 1 some files failed, 2 bad arguments)."""
    from .model import ModelBundleError

    if getattr(args, "threads", None):
        import torch

        torch.set_num_threads(int(args.threads))
        cv2.setNumThreads(int(args.threads))
    try:
        res = run_predict(args.model, args.inputs, args.out, boxes_file=args.boxes, budget=args.budget,
                          detect_every=args.detect_every, esvm_every=args.esvm_every, min_height=args.min_height,
                          detector_lag=args.detector_lag, test_scales=args.test_scales, progress=not args.quiet)
    except (PredictError, ModelBundleError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{len(res['ok'])} file(s) -> {res['n_records']} person records in {Path(args.out) / 'predictions.jsonl'} "
          f"({res['seconds']} s); annotated copies beside it")
    if res["failed"]:
        print(f"{len(res['failed'])} file(s) skipped: " + "; ".join(f"{k} ({v})" for k, v in res["failed"].items()),
              file=sys.stderr)
        return 1
    return 0
