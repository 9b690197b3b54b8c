"""Person boxes for unlabelled images: OpenCV's HOG + linear-SVM pedestrian detector.

The paper (IV) takes its boxes from any generic pedestrian detector.  OpenCV 4.x ships
one (Dalal and Triggs' HOG features with a linear SVM trained on INRIA people,
``cv2.HOGDescriptor_getDefaultPeopleDetector``), so no weights are downloaded.  Its
64 x 128 window holds a person about 96 px tall with a margin on every side, so the
smallest pedestrian it finds in an image is about that tall; ``min_height`` rescales the
image by ``96 / min_height`` so that smaller pedestrians reach the window (at the square of
that cost) or, above 96, so that the search is cheaper and misses the smaller ones.  The
window's margin is cut off the returned boxes (``shrink``) so that they hug the person
as the dataset's boxes do.
"""
from __future__ import annotations

import cv2
import numpy as np

WINDOW_PERSON_PX = 96.0     # height of the person inside the detector's 128-px window


class HogPedestrianDetector:
    """Pedestrian boxes (N, 4) ``[x, y, w, h]`` px and scores (N,) of an RGB image.

    Args:
        min_height: smallest pedestrian height (px) to find; the image is rescaled by
            ``WINDOW_PERSON_PX / min_height``.
        scale: pyramid step of ``detectMultiScale``.
        win_stride: window step in px.
        hit_threshold: SVM score a window must exceed.
        min_score: drop grouped detections scoring lower.
        shrink: fractions (x each side, top, bottom) of the window cut off the box; the
            default is the median offset of the window from the true box on the street
            scene (:mod:`pedphone_lib.data.scene`), so that boxes hug the person.
        nms_iou: boxes overlapping a better one by more than this are dropped.
    """

    def __init__(self, min_height: float = 96.0, scale: float = 1.08, win_stride: int = 8, hit_threshold: float = 0.0,
                 min_score: float = 0.5, shrink=(0.17, 0.12, 0.07), nms_iou: float = 0.5):
        self.min_height = float(min_height)
        self.scale = float(scale)
        self.win_stride = int(win_stride)
        self.hit_threshold = float(hit_threshold)
        self.min_score = float(min_score)
        self.shrink = tuple(float(v) for v in shrink)
        self.nms_iou = float(nms_iou)
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())

    def detect(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(boxes (N, 4) float px in the image's frame, scores (N,)), best first."""
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"HogPedestrianDetector.detect: expected an (H, W, 3) image, got {img.shape}")
        up = WINDOW_PERSON_PX / self.min_height
        work = img if up == 1.0 else cv2.resize(img, None, fx=up, fy=up,
                                                 interpolation=cv2.INTER_LINEAR if up > 1 else cv2.INTER_AREA)
        gray = cv2.cvtColor(np.ascontiguousarray(work), cv2.COLOR_RGB2GRAY)
        s = self.win_stride
        rects, weights = self._hog.detectMultiScale(gray, hitThreshold=self.hit_threshold, winStride=(s, s),
                                                    padding=(8, 8), scale=self.scale)
        if len(rects) == 0:
            return np.zeros((0, 4)), np.zeros(0)
        rects = np.asarray(rects, float).reshape(-1, 4) / up
        scores = np.asarray(weights, float).reshape(-1)
        sx, st, sb = self.shrink
        boxes = np.stack([rects[:, 0] + sx * rects[:, 2], rects[:, 1] + st * rects[:, 3],
                          (1 - 2 * sx) * rects[:, 2], (1 - st - sb) * rects[:, 3]], 1)
        keep = scores >= self.min_score
        boxes, scores = boxes[keep], scores[keep]
        order = nms(boxes, scores, self.nms_iou)
        H, W = img.shape[:2]
        return clip_boxes(boxes[order], W, H), scores[order]

    __call__ = detect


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
    from scipy.optimize import linear_sum_assignment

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
