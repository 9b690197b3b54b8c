"""Person boxes for unlabelled images: OpenCV's HOG + linear-SVM pedestrian detectors.

The paper (IV) takes its boxes from any generic pedestrian detector.  OpenCV 4.x ships two
(Dalal and Triggs' HOG features with a linear SVM), so no weights are downloaded:

- ``"daimler"``: a 48 x 96 window trained on the Daimler pedestrians
  (``cv2.HOGDescriptor_getDaimlerPeopleDetector``); the person fills the window, so it
  finds people from about 92 px tall at the image's own scale;
- ``"inria"``: a 64 x 128 window trained on INRIA people
  (``cv2.HOGDescriptor_getDefaultPeopleDetector``); the person is about 96 px tall inside
  it, with a margin on every side.

``min_height`` rescales the image by ``window person height / min_height`` so that smaller
pedestrians reach the window (at the square of that cost) or, above it, so that the search
is cheaper and misses the smaller ones.  The window's margin is cut off the returned boxes
(``shrink``) so that they hug the person as the dataset's boxes do.  Which detector and
settings are the default was chosen by measuring recall by pedestrian height, precision and
time on street scenes (``benchmarks/apply_video.py`` prints that table): the INRIA window
on the image upscaled for 64-px people finds pedestrians of 64-96 px, which at the image's
own scale it nearly all misses.  A finer pyramid step (1.05) with every grouped detection
kept (``scale=1.05, min_score=0``) finds more at every height, but its extra boxes include
ones on trees and facades that come back at every run and so become tracks in a video;
the default keeps the score threshold 0.5.  The Daimler window is cheaper but finds fewer
and one box in three it returns is not a person.
"""
from __future__ import annotations

import time

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

# per detector: window size (w, h) px, height of the person inside it px, default shrink
# (the median offset of the window from the true box on the street scene,
# :mod:`pedphone_lib.data.scene`: fractions x each side, top, bottom)
WINDOWS = {
    "inria": {"size": (64, 128), "person_px": 96.0, "shrink": (0.16, 0.11, 0.07)},
    "daimler": {"size": (48, 96), "person_px": 92.0, "shrink": (0.05, 0.02, 0.02)},
}


def _hog(window: str) -> cv2.HOGDescriptor:
    if window == "inria":
        hog = cv2.HOGDescriptor()
        hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    else:
        hog = cv2.HOGDescriptor(WINDOWS[window]["size"], (16, 16), (8, 8), (8, 8), 9)
        hog.setSVMDetector(cv2.HOGDescriptor_getDaimlerPeopleDetector())
    return hog


class HogPedestrianDetector:
    """Pedestrian boxes (N, 4) ``[x, y, w, h]`` px and scores (N,) of an RGB image.

    Args:
        window: ``"daimler"`` (48 x 96) or ``"inria"`` (64 x 128), see the module docstring.
        min_height: smallest pedestrian height (px) to find; the image is rescaled by
            ``person height in the window / min_height``.
        scale: pyramid step of ``detectMultiScale`` (larger: fewer levels, faster, coarser).
        win_stride: window step in px.
        hit_threshold: SVM score a window must exceed (higher: fewer false boxes).
        min_score: drop grouped detections scoring lower.
        shrink: fractions (x each side, top, bottom) of the window cut off the box; None
            takes the window's default (see ``WINDOWS``).
        nms_iou: boxes overlapping a better one by more than this are dropped.
    """

    def __init__(self, window: str = "inria", min_height: float = 64.0, scale: float = 1.08, win_stride: int = 8,
                 hit_threshold: float = 0.0, min_score: float = 0.5, shrink=None, nms_iou: float = 0.5):
        if window not in WINDOWS:
            raise ValueError(f"HogPedestrianDetector: window {window!r}, expected one of {sorted(WINDOWS)}")
        if not min_height > 0 or not scale > 1 or int(win_stride) < 1:
            raise ValueError(f"HogPedestrianDetector: need min_height > 0, scale > 1, win_stride >= 1; got "
                             f"{min_height}, {scale}, {win_stride}")
        self.window = window
        self.min_height = float(min_height)
        self.scale = float(scale)
        self.win_stride = int(win_stride)
        self.hit_threshold = float(hit_threshold)
        self.min_score = float(min_score)
        self.shrink = tuple(float(v) for v in (WINDOWS[window]["shrink"] if shrink is None else shrink))
        self.nms_iou = float(nms_iou)
        self._hog = _hog(window)

    @property
    def window_height(self) -> float:
        """Height (px) of the person the window holds: the smallest found at the image's own scale."""
        return WINDOWS[self.window]["person_px"]

    def min_image_size(self, min_height: float | None = None) -> tuple[int, int]:
        """The smallest image (w, h) px searched: the window at the image's search scale.
        OpenCV's ``detectMultiScale`` corrupts memory on images smaller than its window
        (padding included), so :meth:`detect` finds nobody in a smaller one without calling it."""
        up = WINDOWS[self.window]["person_px"] / (self.min_height if min_height is None else float(min_height))
        win_w, win_h = WINDOWS[self.window]["size"]
        return int(np.ceil(win_w / up)), int(np.ceil(win_h / up))

    def __repr__(self) -> str:
        return (f"HogPedestrianDetector(window={self.window!r}, min_height={self.min_height:g}, scale={self.scale:g}, "
                f"hit_threshold={self.hit_threshold:g})")

    def detect(self, image: np.ndarray, min_height: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(boxes (N, 4) float px in the image's frame, scores (N,)), best first;
        ``min_height`` overrides the detector's for this image (a video's cheaper runs)."""
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"HogPedestrianDetector.detect: expected an (H, W, 3) image, got {img.shape}")
        up = WINDOWS[self.window]["person_px"] / (self.min_height if min_height is None else float(min_height))
        boxes, scores = self._search(img, up)
        if len(boxes) == 0:
            return np.zeros((0, 4)), np.zeros(0)
        keep = scores >= self.min_score
        boxes, scores = boxes[keep], scores[keep]
        order = nms(boxes, scores, self.nms_iou)
        H, W = img.shape[:2]
        return clip_boxes(boxes[order], W, H), scores[order]

    __call__ = detect

    def detect_near(self, image: np.ndarray, boxes, margin: float = 0.35) -> tuple[np.ndarray, np.ndarray]:
        """Search only around given boxes (N, 4), at sizes near theirs: for each, the best
        detection (box (4,), score) in a window of ``margin`` box heights around it, at
        pedestrian heights from 0.8 to about 1.15 times the box's; rows of NaN (score -inf)
        where nothing is found.  About a tenth of a whole-frame search per box: what
        carries a tracked box onto its person between whole-frame runs."""
        img = np.asarray(image)
        H, W = img.shape[:2]
        win_w, win_h = WINDOWS[self.window]["size"]
        person = WINDOWS[self.window]["person_px"]
        out, score = np.full((len(boxes), 4), np.nan), np.full(len(boxes), -np.inf)
        for k, (x, y, w, h) in enumerate(np.asarray(boxes, float).reshape(-1, 4)):
            up = person / (0.8 * h)                 # the smallest size searched fills the window
            pad_x, pad_y = margin * h + (win_w / up - w) / 2, margin * h / 2 + 0.15 * h
            x0, y0 = int(max(x - max(pad_x, 0), 0)), int(max(y - pad_y, 0))
            x1, y1 = int(min(x + w + max(pad_x, 0), W)), int(min(y + h + pad_y, H))
            if (x1 - x0) * up < win_w or (y1 - y0) * up < win_h:
                continue
            # a weak grouping (1 window suffices): one person is sought, the IoU below picks it
            r, wts = self._search(img[y0:y1, x0:x1], up, interpolation=cv2.INTER_LINEAR, groupThreshold=1)
            if len(r) == 0:
                continue
            r[:, :2] += (x0, y0)
            ok = wts >= self.min_score
            if not ok.any():
                continue
            m = iou_matrix(np.array([[x, y, w, h]]), r)[0] + np.where(ok, 0.0, -np.inf)
            best = int(np.argmax(m))
            if m[best] > 0:
                out[k], score[k] = clip_boxes(r[best], W, H)[0], wts[best]
        return out, score

    def _search(self, img: np.ndarray, up: float, interpolation: int | None = None,
                **grouping) -> tuple[np.ndarray, np.ndarray]:
        """The HOG windows found in ``img`` (H, W, 3) searched at ``up`` times its size: boxes
        (M, 4) px in ``img``'s frame, shrunk to the person, and their SVM scores (M,).
        ``interpolation`` None resizes only when ``up`` != 1 (linear up, area down);
        ``grouping`` goes to OpenCV's window grouping (e.g. ``groupThreshold``)."""
        if interpolation is None and up == 1.0:
            work = img
        else:
            inter = (cv2.INTER_LINEAR if up > 1 else cv2.INTER_AREA) if interpolation is None else interpolation
            work = cv2.resize(np.ascontiguousarray(img), None, fx=up, fy=up, interpolation=inter)
        win_w, win_h = WINDOWS[self.window]["size"]
        if work.shape[1] < win_w or work.shape[0] < win_h:
            return np.zeros((0, 4)), np.zeros(0)      # no window fits; OpenCV would crash, not refuse
        gray = cv2.cvtColor(np.ascontiguousarray(work), cv2.COLOR_RGB2GRAY)
        s = self.win_stride
        rects, weights = self._hog.detectMultiScale(gray, hitThreshold=self.hit_threshold, winStride=(s, s),
                                                    padding=(8, 8), scale=self.scale, **grouping)
        if len(rects) == 0:
            return np.zeros((0, 4)), np.zeros(0)
        return self._shrink(np.asarray(rects, float).reshape(-1, 4) / up), np.asarray(weights, float).reshape(-1)

    def _shrink(self, rects: np.ndarray) -> np.ndarray:
        sx, st, sb = self.shrink
        return np.stack([rects[:, 0] + sx * rects[:, 2], rects[:, 1] + st * rects[:, 3],
                         (1 - 2 * sx) * rects[:, 2], (1 - st - sb) * rects[:, 3]], 1)


def iou_matrix(a, b) -> np.ndarray:
    """Intersection over union (len(a), len(b)) of boxes ``[x, y, w, h]``."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    ax1, ay1 = a[:, 0] + a[:, 2], a[:, 1] + a[:, 3]
    bx1, by1 = b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    iw = np.clip(np.minimum(ax1[:, None], bx1[None]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(ay1[:, None], by1[None]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = iw * ih
    union = (a[:, 2] * a[:, 3])[:, None] + (b[:, 2] * b[:, 3])[None] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def nms(boxes, scores, iou: float = 0.5) -> np.ndarray:
    """Indices of the boxes kept by greedy non-maximum suppression, best first."""
    order = np.argsort(-np.asarray(scores, float), kind="stable")
    keep = []
    m = iou_matrix(boxes, boxes)
    alive = np.ones(len(order), bool)
    for k, i in enumerate(order):
        if not alive[k]:
            continue
        keep.append(i)
        alive[k + 1:] &= m[i, order[k + 1:]] <= iou
    return np.array(keep, int)


def clip_boxes(boxes, width: int, height: int) -> np.ndarray:
    """Boxes cut to the image; degenerate ones keep at least 1 px."""
    b = np.asarray(boxes, float).reshape(-1, 4).copy()
    x0, y0 = np.clip(b[:, 0], 0, width - 1), np.clip(b[:, 1], 0, height - 1)
    x1 = np.clip(b[:, 0] + b[:, 2], x0 + 1, width)
    y1 = np.clip(b[:, 1] + b[:, 3], y0 + 1, height)
    return np.stack([x0, y0, x1 - x0, y1 - y0], 1)


def recall_by_height(truth_boxes, truth_frames, det_boxes, det_frames, bins=(0, 80, 120, 160, 240, 1e9),
                     iou: float = 0.5) -> list[dict]:
    """Fraction of true boxes matched (IoU >= ``iou``, one detection each) per height bin."""
    truth_boxes, det_boxes = np.asarray(truth_boxes, float), np.asarray(det_boxes, float)
    truth_frames, det_frames = np.asarray(truth_frames), np.asarray(det_frames)
    hit = np.zeros(len(truth_boxes), bool)
    for f in np.unique(truth_frames):
        ti, di = np.flatnonzero(truth_frames == f), np.flatnonzero(det_frames == f)
        if not len(di):
            continue
        m = iou_matrix(truth_boxes[ti], det_boxes[di])
        r, c = linear_sum_assignment(-m)
        ok = m[r, c] >= iou
        hit[ti[r[ok]]] = True
    h = truth_boxes[:, 3]
    out = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (h >= lo) & (h < hi)
        out.append({"height_px": f"{lo:g}-{hi:g}" if hi < 1e8 else f">={lo:g}", "n": int(sel.sum()),
                    "recall": float(hit[sel].mean()) if sel.any() else float("nan")})
    return out


HEIGHT_BINS = (0, 64, 96, 128, 160, 240, 1e9)


def evaluate_detector(detector, truth, images: dict, bins=HEIGHT_BINS, iou: float = 0.5) -> dict:
    """Recall by true pedestrian height, precision and time of ``detector`` on scene frames.

    Args:
        detector: callable RGB image -> (boxes (N, 4), scores (N,)).
        truth: the scene's ground truth (a ``PedestrianSet`` with ``frame`` and ``boxes``).
        images: {frame: RGB image} of the frames to measure.
    Returns ``recall`` (rows of :func:`recall_by_height`), ``precision`` (fraction of the
    returned boxes overlapping a true one by IoU >= ``iou``), ``boxes_per_frame``, and
    ``cpu_ms`` / ``wall_ms`` per frame (CPU time of this process: what the detector costs
    whatever else the machine runs).
    """
    frames = sorted(images)
    B, F, good, cpu, wall = [], [], [], 0.0, 0.0
    for f in frames:
        c0, w0 = time.process_time(), time.perf_counter()
        b, _ = detector(images[f])
        cpu, wall = cpu + time.process_time() - c0, wall + time.perf_counter() - w0
        B.append(np.asarray(b, float).reshape(-1, 4))
        F += [f] * len(B[-1])
        if len(B[-1]):
            good.append(iou_matrix(truth.boxes[truth.frame == f], B[-1]).max(0, initial=0) >= iou)
    sel = np.isin(truth.frame, frames)
    rec = recall_by_height(truth.boxes[sel], truth.frame[sel], np.concatenate(B), np.array(F, int), bins, iou)
    n = max(len(frames), 1)
    return {"recall": rec, "precision": float(np.concatenate(good).mean()) if good else float("nan"),
            "boxes_per_frame": len(F) / n, "cpu_ms": 1e3 * cpu / n, "wall_ms": 1e3 * wall / n}
