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

``DIR/predictions.meta.json``, what the run read: per input its status (``ok``, ``short``:
a video that decoded fewer frames than its header announces, ``partial``: a video that
failed part-way whose frames were kept with ``--keep-partial``, ``skipped``) with the
reason, its records, and for videos the frames decoded against the header's count; and an
annotated copy of every input (``<name>_annotated.jpg`` / ``.mp4``): box, skeleton, label
and confidence.  Both files are written at the end, replacing an earlier run's only then.

Each input is checked before native code sees it (an image too small for the detector, a
box that is not finite, too small, or not within the image); one that fails is named,
skipped and counted, and every other input's results are written.  A video that fails
part-way keeps none of its records unless ``--keep-partial``.  Exit status
(:func:`exit_code`): 0 every input read in full; 1 some input skipped or kept in part;
3 none skipped, but some video shorter than its header says (truncated or damaged);
2 bad arguments, nothing done.

The output folder is checked before any work: it must be new, empty, or an earlier
``predict`` output (replaced only with ``--overwrite``), and not inside an input.

A bundle fitted with the landmark cue (beyond the paper) decides photos with it: each image
record then also holds ``landmark_cue`` (the cue's probabilities) and ``activity_paper_cues``
(the paper's fusion's answer).  Where the landmark models are not installed (Python 3.13 has no
mediapipe wheel) the run goes on with the paper's fusion of the same bundle: a warning says so
on stderr and ``predictions.meta.json``'s ``landmark_cue`` records ``used: false`` and the
reason; the exit status is unchanged.  Videos keep the paper's fusion (the tracker's scheme).
"""
from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from .. import io as pio
from ..constants import ACTIVITIES, JOINTS, SKELETON_EDGES
from ..data.scene import open_video_writer
from ..data.schema import DatasetError, read_image
from ..io import OutputDirError, check_owned_output_dir
from .bundle import ModelBundleError
from .detector import HogPedestrianDetector
from .inputs import InputError, PredictError, boxes_for, check_boxes, expand_inputs, plain_number, read_boxes
from .model import PedestrianActivityModel
from .tracks import MultiPedestrianTracker, result_records

COLOURS = {0: (60, 180, 75), 1: (255, 140, 0), 2: (220, 40, 60)}   # RGB per activity
SHORT = {0: "none", 1: "texting", 2: "call"}
EXIT_OK, EXIT_SKIPPED, EXIT_USAGE, EXIT_SHORT = 0, 1, 2, 3
RESULTS, META = "predictions.jsonl", "predictions.meta.json"


# ------------------------------------------------------------------------------ drawing
def annotate(image: np.ndarray, records: list[dict]) -> np.ndarray:
    """A copy of an RGB image with each person's box, skeleton, label and confidence.  The
    labels are drawn last, each where it overlaps no label placed before it (:func:`place_labels`)."""
    img = np.ascontiguousarray(image).copy()
    H, W = img.shape[:2]
    th = max(1, int(round(H / 320)))
    scale = 0.4 * th
    labels, sizes, boxes = [], [], []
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
        labels.append(((f"#{r['track']} " if r.get("track") is not None else "") + f"{SHORT[a]} {conf:.2f}", col))
        (tw, tht), _ = cv2.getTextSize(labels[-1][0], cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        sizes.append((tw + 2, tht + 5))
        boxes.append((x, y, w, h))
    for (label, col), (x0, y0, x1, y1) in zip(labels, place_labels(boxes, sizes, (W, H))):
        cv2.rectangle(img, (x0, y0), (x1, y1), col, -1)
        cv2.putText(img, label, (x0 + 1, y1 - 2), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def place_labels(boxes, sizes, image_size) -> list[tuple[int, int, int, int]]:
    """Where each box's label goes, ``(x0, y0, x1, y1)`` px, in the order given: just above
    its box ``(x, y, w, h)``, else just inside its top, else just under its bottom, else
    stepped down from above the box until it overlaps no label placed before it (the last
    try is kept if none is free); every label kept inside the image ``(W, H)``.  ``sizes``:
    each label's ``(width, height)`` px."""
    W, H = image_size
    placed: list[tuple[int, int, int, int]] = []

    def free(r) -> bool:
        return all(r[2] <= q[0] or q[2] <= r[0] or r[3] <= q[1] or q[3] <= r[1] for q in placed)

    for (x, y, _, h), (lw, lh) in zip(boxes, sizes):
        x0 = int(min(max(x, 0), max(W - lw, 0)))
        tops = [y - lh, y, y + h + 1] + [y + k * lh for k in range(1, 2 * len(boxes) + 1)]
        for top in tops:
            t = int(min(max(top, 0), max(H - lh, 0)))
            rect = (x0, t, x0 + lw, t + lh)
            if free(rect):
                break
        placed.append(rect)
    return placed


class AnnotatedVideoWriter:
    """Draws and encodes the annotated frames in a helper thread while the next frame is
    processed: OpenCV's drawing and encoding release the interpreter lock, so on two cores
    the frame loop does not wait for them.  ``write`` keeps at most ``depth`` frames in
    flight (waiting for the oldest first); an error in the helper is raised by the next
    ``write`` or by ``close``, which waits for every frame and releases the writer.

    ``cv_writer``: an open ``cv2.VideoWriter``; frames are RGB uint8 (H, W, 3)."""

    def __init__(self, cv_writer, depth: int = 3):
        self._writer = cv_writer
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="annotated-video")
        self._pending: list = []
        self.depth = max(int(depth), 1)

    def _draw(self, rgb: np.ndarray, records: list[dict]) -> None:
        self._writer.write(cv2.cvtColor(annotate(rgb, records), cv2.COLOR_RGB2BGR))

    def write(self, rgb: np.ndarray, records: list[dict]) -> None:
        """Queue one frame (frames are written in the order given)."""
        while len(self._pending) >= self.depth:
            self._pending.pop(0).result()
        self._pending.append(self._pool.submit(self._draw, rgb, records))

    def close(self) -> None:
        """Wait for the queued frames, then release the writer (also after an error)."""
        try:
            while self._pending:
                self._pending.pop(0).result()
        finally:
            for f in self._pending:
                f.cancel()
            self._pool.shutdown(wait=True)
            self._writer.release()


# ------------------------------------------------------------------------------ output folder
def written_by_predict(name: str) -> bool:
    """Whether ``name`` (an entry of an output folder) is something ``predict`` writes."""
    if name in (RESULTS, META):
        return True
    stem, ext = os.path.splitext(name)
    if stem.endswith("_annotated") and ext in (".jpg", ".mp4", ".avi"):
        return True
    # its staging files: .predictions.jsonl.partial, .partial_<name>.*, atomic writes' temporaries
    return name.startswith((f".{RESULTS}", f".{META}", ".partial_")) or (
        name.startswith(".") and "_annotated." in name and ".tmp" in name)


def check_out(out, inputs=(), overwrite: bool = False) -> Path:
    """``out`` if ``predict`` may write there (see the module doc); else
    :class:`~pedphone_lib.io.OutputDirError` naming it.  Checked before any work."""
    return check_owned_output_dir(out, "--out", written_by_predict, overwrite=overwrite, inputs=inputs,
                                  what_it_holds="a predict output (predictions.jsonl, annotated copies)")


def _remove_staging(out: Path) -> None:
    """Staging files an interrupted run left (only ours: see :func:`written_by_predict`)."""
    for f in out.iterdir():
        if f.is_file() and f.name.startswith(".") and written_by_predict(f.name):
            f.unlink(missing_ok=True)


# ------------------------------------------------------------------------------ running
def _unique(out: Path, stem: str, suffix: str, used: set) -> Path:
    name, k = f"{stem}_annotated{suffix}", 1
    while name in used:
        k += 1
        name = f"{stem}_{k}_annotated{suffix}"
    used.add(name)
    return out / name


def predict_image(model, path: Path, boxes, detector) -> tuple[np.ndarray, list[dict]]:
    """(RGB image, records) of one image file; :class:`InputError` for an image or boxes
    that cannot be used (checked before the detector and the networks see them)."""
    if isinstance(boxes, dict):
        raise InputError(f"{path}: its boxes are given per frame (an object of frames), but it is an image: "
                         "give a list of [x, y, w, h] boxes")
    img = read_image(path)
    H, W = img.shape[:2]
    if boxes is None:
        mw, mh = detector.min_image_size()
        if W < mw or H < mh:
            raise InputError(f"{path}: the image is {W} x {H} px, smaller than the {mw} x {mh} px the detector "
                             f"needs at --min-height {plain_number(detector.min_height)}; "
                             "give its person boxes (--boxes)")
        boxes, _ = detector(img)
    boxes = check_boxes(boxes, W, H, str(path))
    det = model.predict_details(img, boxes)
    recs = model.records(det, boxes)
    return img, [{"file": str(path), "frame": None, "track": None, **r} for r in recs]


def predict_video(model, path: Path, boxes: dict | None, detector, out_video: Path, tracker_kw: dict,
                  progress: bool = True, max_frames: int | None = None, timings: dict | None = None,
                  info: dict | None = None, keep_partial: bool = False):
    """Yields the records of each frame of a video and writes the annotated video; ``boxes``
    {frame: (N, 4)} replaces the detector; ``timings`` receives the tracker's seconds per stage;
    ``info`` receives ``frames_decoded``, ``frames_in_header`` (0: the container does not
    say), ``size`` and ``annotated`` (the video written).  The given boxes and the frame size
    are checked before the first frame is processed (:class:`InputError`).  If processing
    fails part-way the annotated video is removed, or kept with ``keep_partial``."""
    info = {} if info is None else info
    if boxes is not None and not isinstance(boxes, dict):
        raise InputError(f"{path}: the boxes of a video must be given per frame ({{\"frame\": [[x, y, w, h], ...]}})")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: OpenCV cannot open this video (not a video, or cut short before its index)")
    fps = cap.get(cv2.CAP_PROP_FPS)
    fps = fps if np.isfinite(fps) and 0 < fps < 1000 else 30.0
    n = cap.get(cv2.CAP_PROP_FRAME_COUNT)
    n = int(n) if np.isfinite(n) and n > 0 else 0
    info.update(frames_decoded=0, frames_in_header=n)
    ok, frame = cap.read()
    if not ok:
        cap.release()
        raise InputError(f"{path}: no frame could be decoded")
    H, W = frame.shape[:2]
    info["size"] = [int(W), int(H)]
    try:
        if boxes is not None:
            for f in sorted(boxes):
                check_boxes(boxes[f], W, H, f"{path}: frame {f}")
        else:
            mw, mh = detector.min_image_size()
            if W < mw or H < mh:
                raise InputError(f"{path}: its frames are {W} x {H} px, smaller than the {mw} x {mh} px the "
                                 f"detector needs at --min-height {plain_number(detector.min_height)}; "
                                 "give the boxes (--boxes)")
    except InputError:
        cap.release()
        raise
    cv_writer, written = open_video_writer(out_video.parent / (".partial_" + out_video.stem), fps, (W, H))
    writer = AnnotatedVideoWriter(cv_writer)
    final = out_video.with_suffix(written.suffix)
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
            writer.write(rgb, recs)
            t += 1
            info["frames_decoded"] = t
            yield recs
            bar.update(1)
            ok, frame = cap.read()
            if ok and frame.shape[:2] != (H, W):
                raise InputError(f"{path}: frame {t} is {frame.shape[1]} x {frame.shape[0]} px, the first "
                                 f"was {W} x {H}")
        done = True
    finally:
        tracker.close()
        cap.release()
        writer.close()
        bar.close()
        if not done and not keep_partial:
            written.unlink(missing_ok=True)
    if done or keep_partial:
        os.replace(written, final)
        info["annotated"] = str(final)
    if timings is not None:
        timings.update(tracker.timings, frames=t)


# A video's pose measurements: one framing each, since the particle filter already averages
# over frames and the network's three framings cost twice as much for no accuracy; three
# pose-network runs per frame lose almost nothing against measuring everyone, two clearly
# more.  The measurements: docs/results.md, "Video".
VIDEO_SCALES = (1.0,)


def _reason(e: BaseException) -> str:
    """A skipped input's reason: our own errors as they are (they name the file), others with their type."""
    if isinstance(e, (PredictError, OSError, DatasetError, ModelBundleError)):
        return str(e)
    return f"{type(e).__name__}: {e}"


def exit_code(inputs: list[dict]) -> int:
    """The run's exit status from its per-input entries (see the module doc)."""
    if any(e["status"] in ("skipped", "partial") for e in inputs):
        return EXIT_SKIPPED
    return EXIT_SHORT if any(e["status"] == "short" for e in inputs) else EXIT_OK


def _run_video(model, path, given, detector, dst, tracker_kw, progress, keep_partial, out_file, staging) -> dict:
    """One video: its records go to ``staging`` first and join ``out_file`` when the video
    is done (or failed with ``keep_partial``); returns its summary entry."""
    info: dict = {}
    n_rec = 0
    error = None
    with open(staging, "w") as f:
        try:
            for recs in predict_video(model, path, given, detector, dst, tracker_kw, progress, info=info,
                                      keep_partial=keep_partial):
                for r in recs:
                    f.write(json.dumps(r, sort_keys=False) + "\n")
                n_rec += len(recs)
        except Exception as e:  # noqa: BLE001 -- one input's failure never costs the others
            error = e
    entry = {"records": n_rec, "frames_decoded": info.get("frames_decoded", 0),
             "frames_in_header": info.get("frames_in_header", 0)}
    try:
        if error is None or (keep_partial and entry["frames_decoded"] > 0):
            with open(staging) as f:
                for line in f:
                    out_file.write(line)
        else:
            entry["records"] = 0
    finally:
        staging.unlink(missing_ok=True)
    if "annotated" in info:
        entry["annotated"] = info["annotated"]
    dec, head = entry["frames_decoded"], entry["frames_in_header"]
    if error is not None:
        if not dec:
            return {**entry, "status": "skipped", "reason": _reason(error)}
        kept = (f"its {dec} frame(s) of records were kept (--keep-partial)" if keep_partial else
                f"its {dec} frame(s) of records were dropped (--keep-partial keeps them)")
        return {**entry, "status": "partial" if keep_partial else "skipped",
                "reason": f"failed at frame {dec}: {_reason(error)}; {kept}"}
    if head and dec < head:
        return {**entry, "status": "short",
                "reason": f"decoded {dec} of the {head} frames its header announces: the file ends early or is damaged"}
    return {**entry, "status": "ok"}


def run_predict(model_path, inputs, out, boxes_file=None, budget: int = 3, detect_every: int = 10,
                esvm_every: int = 50, min_height: float = 64.0, detector_lag: int = 5, test_scales=VIDEO_SCALES,
                progress: bool = True, log=print, overwrite: bool = False, keep_partial: bool = False) -> dict:
    """Everything ``predict`` does (see the module doc).  Returns {"inputs": [per-input
    entry: file, kind, status, reason, records, frames...], "ok": [...], "failed": {file:
    reason}, "n_records": int, "files": {input: annotated copy}, "exit_code": int, "seconds", "landmark_cue":
    the model's landmark_status()}."""
    out = check_out(out, inputs, overwrite)
    items, unreadable = expand_inputs(inputs)
    if not items and not unreadable:
        raise PredictError(f"no images or videos in {list(map(str, inputs))}")
    boxes = read_boxes(boxes_file) if boxes_file else None
    model = PedestrianActivityModel.load(model_path, log=log)   # a bad bundle raises ModelBundleError here
    landmark = model.landmark_status()
    if landmark["in_bundle"] and not landmark["used"]:
        print(f"warning: {landmark['reason']}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    _remove_staging(out)
    detector = HogPedestrianDetector(min_height=min_height)
    tracker_kw = {"budget": budget, "detect_every": detect_every, "esvm_every": esvm_every,
                  "detector_lag": detector_lag, "test_scales": test_scales}
    tmp = out / f".{RESULTS}.partial"
    used: set = set()
    entries = [{"file": k, "kind": "folder", "status": "skipped", "reason": v, "records": 0}
               for k, v in unreadable.items()]
    for e in entries:
        print(f"error: {e['file']}: {e['reason']} (skipped)", file=sys.stderr)
    t0 = time.perf_counter()

    with open(tmp, "w") as f:
        for kind, path, extra in tqdm(items, desc="files", disable=not progress or len(items) < 2, leave=False):
            given = extra.get("boxes") if extra.get("boxes") is not None else boxes_for(boxes, path)
            entry = {"file": str(path), "kind": kind}
            try:
                if kind == "image":
                    img, recs = predict_image(model, path, given, detector)
                    dst = _unique(out, path.stem, ".jpg", used)
                    ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(annotate(img, recs), cv2.COLOR_RGB2BGR))
                    if not ok:
                        raise InputError(f"{path}: its annotated copy could not be encoded")
                    pio.write_bytes(dst, jpg.tobytes())
                    for r in recs:
                        f.write(json.dumps(r, sort_keys=False) + "\n")
                    entry.update(status="ok", records=len(recs), annotated=str(dst))
                else:
                    dst = _unique(out, path.stem, ".mp4", used)
                    entry.update(_run_video(model, path, given, detector, dst, tracker_kw, progress, keep_partial,
                                            f, out / f".partial_{dst.stem}.jsonl"))
            except Exception as e:  # noqa: BLE001 -- one input's failure never costs the others
                entry.update(status="skipped", reason=_reason(e), records=0)
            if entry["status"] != "ok":
                said = entry["reason"] if str(path) in entry["reason"] else f"{path}: {entry['reason']}"
                print(f"{'error' if entry['status'] in ('skipped', 'partial') else 'warning'}: {said} "
                      f"({entry['status']})", file=sys.stderr)
            entries.append(entry)
    result = {"inputs": entries, "n_records": sum(e["records"] for e in entries),
              "ok": [e["file"] for e in entries if e["status"] in ("ok", "short")],
              "failed": {e["file"]: e["reason"] for e in entries if e["status"] in ("skipped", "partial")},
              "files": {e["file"]: e["annotated"] for e in entries if "annotated" in e},
              "exit_code": exit_code(entries), "seconds": round(time.perf_counter() - t0, 1),
              "model": str(model_path), "landmark_cue": landmark}
    os.replace(tmp, out / RESULTS)
    pio.write_json(out / META, result)
    return result


def summary_lines(res: dict) -> list[str]:
    """What a run read, one line per input that was not read in full, after a count."""
    counts: dict[str, int] = {}
    for e in res["inputs"]:
        counts[e["status"]] = counts.get(e["status"], 0) + 1
    head = f"{len(res['inputs'])} input(s): " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
    lines = [head]
    for e in res["inputs"]:
        if e.get("frames_in_header") or e.get("frames_decoded"):
            lines.append(f"  {e['file']}: {e['frames_decoded']} frame(s) decoded"
                         + (f" of {e['frames_in_header']} in its header" if e.get("frames_in_header") else "")
                         + f", {e['status']}")
        elif e["status"] != "ok":
            lines.append(f"  {e['file']}: {e['status']}")
        if e["status"] != "ok":
            reason = e["reason"]
            lines.append(f"    {reason[len(e['file']) + 2:] if reason.startswith(e['file'] + ': ') else reason}")
    return lines


def predict_cli(args) -> int:
    """Entry point of ``python -m pedphone_lib predict`` (exit status: see :func:`exit_code`)."""
    if getattr(args, "threads", None):
        torch.set_num_threads(int(args.threads))
        cv2.setNumThreads(int(args.threads))
    try:
        res = run_predict(args.model, args.inputs, args.out, boxes_file=args.boxes, budget=args.budget,
                          detect_every=args.detect_every, esvm_every=args.esvm_every, min_height=args.min_height,
                          detector_lag=args.detector_lag, test_scales=args.test_scales, progress=not args.quiet,
                          overwrite=args.overwrite, keep_partial=args.keep_partial)
    except (PredictError, ModelBundleError, OutputDirError, ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    print(f"{len(res['ok'])} file(s) -> {res['n_records']} person records in {Path(args.out) / RESULTS} "
          f"({res['seconds']} s); annotated copies and {META} beside it")
    print("\n".join(summary_lines(res)), file=sys.stderr if res["exit_code"] else sys.stdout)
    return res["exit_code"]
