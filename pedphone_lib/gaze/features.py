"""The 169-d gaze feature of a pedestrian and the similarities built on it (paper IV-C, eq. 7).

The frozen gaze pathway maps a pedestrian (image, estimated joints, box) to a 13x13
softmax map over the gaze frame (:mod:`pedphone_lib.gaze.heads`); flattened row-major it
is the gaze feature h in R^169, h >= 0, sum h = 1.  Later stages compare two pedestrians
by the cosine similarity

    s(h_o, h_i) = h_o . h_i / (||h_o||_2 ||h_i||_2)            (paper eq. 7)

Defined behaviour on bad input: a pedestrian whose head joint is missing, not finite or
outside the image gets the uniform map (every cell 1/169) and ``valid`` False; a zero-norm
vector handed to :func:`cosine_similarity` has similarity 0 with everything (never NaN);
NaN or infinite features are an error naming the row.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ..data.schema import check_image_size, read_image
from .heads import HeadGeometry, _check_boxes, _check_joints, crop_heads, head_cells
from .network import GRID, N_CELLS, crops_to_tensor, default_device
from .train import load_checkpoint, net_from_checkpoint

UNIFORM = np.full(N_CELLS, 1.0 / N_CELLS, dtype=np.float32)


class GazeFeatureExtractor:
    """A frozen gaze pathway with the head-crop geometry it was trained with.

    ``GazeFeatureExtractor.load(path)`` reads a checkpoint written by
    :func:`pedphone_lib.gaze.train.fit_or_load`; :meth:`transform` gives (N, 169) features.
    """

    def __init__(self, net, geometry: HeadGeometry, device=None, batch_size: int = 256):
        self.device = default_device(device)
        self.net = net.to(self.device).eval()
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.geometry = geometry
        self.batch_size = int(batch_size)

    @classmethod
    def load(cls, path, device=None) -> "GazeFeatureExtractor":
        ck = load_checkpoint(path)
        return cls(net_from_checkpoint(ck, device), HeadGeometry.from_dict(ck["geometry"]), device)

    # ---------------------------------------------------------------- core
    @torch.inference_mode()
    def _forward(self, crops: np.ndarray, cells: np.ndarray) -> np.ndarray:
        out = []
        for s in range(0, len(crops), self.batch_size):
            c = crops_to_tensor(crops[s:s + self.batch_size]).to(self.device)
            h = F.one_hot(torch.as_tensor(cells[s:s + self.batch_size]), N_CELLS).float().to(self.device)
            out.append(torch.softmax(self.net(c, h), dim=1).cpu())
        return torch.cat(out).numpy().astype(np.float32) if out else np.zeros((0, N_CELLS), np.float32)

    def _features(self, crops, valid, joints, boxes) -> np.ndarray:
        feats = np.tile(UNIFORM, (len(valid), 1))
        ok = np.flatnonzero(valid)
        if len(ok):
            cells = head_cells(joints[ok], boxes[ok], self.geometry.frame_scale)
            feats[ok] = self._forward(crops[ok], cells)
        return feats

    def transform_with_flags(self, images, joints, boxes) -> tuple[np.ndarray, np.ndarray]:
        """Features (N, 169) float32 and valid (N,) bool for N people.

        Args:
            images: N RGB uint8 arrays (H, W, 3), the image each person appears in.
            joints: (N, 8, 2) image px (estimated; only head and neck are used), NaN = missing.
            boxes: (N, 4) person boxes ``[x, y, w, h]`` px.
        """
        n = len(images)
        joints = _check_joints(joints, n)
        boxes = _check_boxes(boxes, n)
        crops, valid = crop_heads(images, joints, boxes, self.geometry)
        return self._features(crops, valid, joints, boxes), valid

    def transform(self, images, joints, boxes) -> np.ndarray:
        """The 169-d gaze features (N, 169) float32 (rows sum to one; uniform where invalid)."""
        return self.transform_with_flags(images, joints, boxes)[0]

    def maps(self, images, joints, boxes) -> np.ndarray:
        """The same as :meth:`transform`, shaped as 13x13 maps (N, 13, 13)."""
        return self.transform(images, joints, boxes).reshape(-1, GRID, GRID)

    def transform_dataset(self, dataset, joints, chunk: int = 128, progress: bool = False,
                          desc: str = "gaze features") -> tuple[np.ndarray, np.ndarray]:
        """Features of every row of a :class:`~pedphone_lib.data.PedestrianSet`, reading
        images a chunk at a time (each file once per chunk).  ``joints`` (N, 8, 2) px are
        the joints to use (the pose estimates, in the dataset's row order).
        Returns features (N, 169) float32 and valid (N,) bool."""
        n = len(dataset.ids)
        joints = _check_joints(joints, n)
        boxes = _check_boxes(dataset.boxes, n)
        feats = np.zeros((n, N_CELLS), np.float32)
        valid = np.zeros(n, bool)
        for s in tqdm(range(0, n, chunk), desc=desc, disable=not progress, leave=False):
            rows = np.arange(s, min(s + chunk, n))
            cache: dict[str, np.ndarray] = {}
            imgs = []
            for i in rows:
                p = str(dataset.image_paths[i])
                if p not in cache:
                    cache[p] = read_image(p)
                imgs.append(check_image_size(cache[p], dataset, i) if hasattr(dataset, "image_size") else cache[p])
            feats[rows], valid[rows] = self.transform_with_flags(imgs, joints[rows], boxes[rows])
        return feats, valid


# ------------------------------------------------------------------ similarity and separation
def check_features(features, name: str = "features") -> np.ndarray:
    """(N, D) finite float array, or an error naming the first bad row."""
    f = np.asarray(features, dtype=np.float64)
    if f.ndim != 2:
        raise ValueError(f"{name} must be (N, D), got shape {f.shape}")
    bad = ~np.isfinite(f).all(axis=1)
    if bad.any():
        raise ValueError(f"{name} row {int(np.flatnonzero(bad)[0])} holds NaN or inf")
    return f


def cosine_similarity(a, b=None, eps: float = 1e-12) -> np.ndarray:
    """Cosine similarities (paper eq. 7) between rows of a (N, D) and rows of b (M, D)
    (default b = a): (N, M).  A zero-norm row has similarity 0 with every row."""
    a = check_features(a, "a")
    b = a if b is None else check_features(b, "b")
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    ua = np.divide(a, na[:, None], out=np.zeros_like(a), where=na[:, None] > eps)
    ub = np.divide(b, nb[:, None], out=np.zeros_like(b), where=nb[:, None] > eps)
    return ua @ ub.T


def class_separation(features, labels, positive: int = 1) -> dict:
    """Mean cosine similarity within the ``positive`` class, within the rest, and between
    the two (off-diagonal pairs only).  A useful feature has within > between."""
    s = cosine_similarity(features)
    y = np.asarray(labels) == positive
    off = ~np.eye(len(y), dtype=bool)

    def mean(mask):
        m = mask & off
        return float(s[m].mean()) if m.any() else float("nan")

    return {"within_positive": mean(y[:, None] & y[None, :]),
            "within_rest": mean(~y[:, None] & ~y[None, :]),
            "between": mean(y[:, None] & ~y[None, :])}


def nearest_centroid_accuracy(train_f, train_y, test_f, test_y, classes=None) -> dict:
    """Classify test rows by the most cosine-similar class centroid of the train rows.

    Returns ``accuracy``, ``balanced_accuracy`` (mean per-class recall over the classes
    present in ``test_y``), ``per_class`` (dict class -> recall) and ``pred`` (M,)."""
    train_y, test_y = np.asarray(train_y), np.asarray(test_y)
    classes = np.unique(train_y) if classes is None else np.asarray(classes)
    tf = check_features(train_f, "train_f")
    cents = np.stack([tf[train_y == c].mean(0) if (train_y == c).any() else np.zeros(tf.shape[1])
                      for c in classes])
    sim = cosine_similarity(test_f, cents)
    pred = classes[sim.argmax(1)]
    per = {int(c): float(np.mean(pred[test_y == c] == c)) if (test_y == c).any() else float("nan")
           for c in classes}
    present = [per[int(c)] for c in classes if (test_y == c).any()]
    return {"accuracy": float(np.mean(pred == test_y)), "balanced_accuracy": float(np.mean(present)),
            "per_class": per, "pred": pred}


def rows_by_ids(ids, artefact_ids, what: str) -> np.ndarray:
    """Row of ``artefact_ids`` holding each of ``ids`` (N,), or an error naming the first
    id the artefact ``what`` lacks."""
    pos = {str(a): i for i, a in enumerate(np.asarray(artefact_ids).astype(str))}
    out = np.empty(len(ids), np.int64)
    for k, i in enumerate(np.asarray(ids).astype(str)):
        if i not in pos:
            raise KeyError(f"{what} has no row for pedestrian id {i!r} (it holds {len(pos)} ids): "
                           "re-run the notebook that writes it with the same profile and seed")
        out[k] = pos[i]
    return out


def stage_features(extractor: GazeFeatureExtractor, dataset, estimates: dict, what: str,
                   progress: bool = True) -> dict:
    """Gaze features of every row of ``dataset`` from the pose stage's estimated joints.

    ``estimates`` holds ``ids`` and ``joints`` (N, 8, 2) image px (``estimates_*.npz``).
    Returns the arrays of a ``features_*.npz`` artefact: ``ids`` (N,), ``features``
    (N, 169) float32, ``valid`` (N,) bool (False: head joint unusable, uniform map) and
    ``made_from``, the ``key`` of ``estimates`` (later stages check it).
    """
    rows = rows_by_ids(dataset.ids, estimates["ids"], what)
    joints = np.asarray(estimates["joints"], np.float64)[rows]
    f, valid = extractor.transform_dataset(dataset, joints, progress=progress, desc=f"gaze features ({what})")
    return {"ids": np.asarray(dataset.ids).astype(str), "features": f, "valid": valid,
            "made_from": np.array(str(estimates.get("key", "")))}
