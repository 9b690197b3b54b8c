"""``PoseEstimator``: a trained CPM with its settings, for loading, fitting and predicting."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import torch

from .augment import flip_heatmaps
from .checkpoint import read_checkpoint, write_checkpoint
from .cpm import CPM, STRIDE, build, normalise
from .crops import crop_inputs
from .heatmaps import compose, crop_to_heatmap, decode_peaks, heatmap_to_image, invert
from ..device import default_device
from .settings import model_config, resolve_settings
from .train import train_cpm


class PoseEstimator:
    """Upper-body pose of person boxes, sklearn-style.

    Args:
        model: a :class:`CPM` (None builds an untrained one from ``settings``).
        settings: profile name or settings dict (input size, pad, flip test, training blocks).
        device: torch device; default CUDA when available, else CPU.
    """

    def __init__(self, model: CPM | None = None, settings: str | dict = "full", device=None,
                 history: dict | None = None, key: str | None = None):
        self.settings = resolve_settings(settings)
        self.device = default_device(device)
        self.model = (model or build(model_config(self.settings))).to(self.device).eval()
        self.history = history or {}
        self.key = key

    # ------------------------------------------------------------------ persistence
    @classmethod
    def load(cls, path: str | Path, device=None) -> "PoseEstimator":
        """Read a checkpoint written by :meth:`save`."""
        model, settings, history, key = read_checkpoint(path)
        return cls(model, settings, device=device, history=history, key=key)

    def save(self, path: str | Path, **meta) -> Path:
        """Write the model, settings, history and ``key`` (the data+settings hash) atomically."""
        return write_checkpoint(path, self.model, self.settings, self.history, self.key, **meta)

    # ------------------------------------------------------------------ training
    def fit(self, data, phase: str = "finetune", from_scratch: bool = False, **kw) -> "PoseEstimator":
        """Train on ``data`` (see :func:`train_cpm`), starting from the current weights
        unless ``from_scratch``; keyword arguments go to :func:`train_cpm`."""
        model, hist = train_cpm(data, self.settings, init=None if from_scratch else self.model,
                                phase=phase, device=self.device, **kw)
        self.model, self.history = model.to(self.device).eval(), hist
        return self

    # ------------------------------------------------------------------ inference
    @property
    def heatmap_size(self) -> tuple[int, int]:
        return self.model.heatmap_size

    def _batches(self, crops: np.ndarray, batch_size: int):
        """Normalised network inputs of uint8 crops (N, H, W, 3), ``batch_size`` at a time."""
        for s in range(0, len(crops), batch_size):
            yield normalise(torch.from_numpy(np.ascontiguousarray(crops[s:s + batch_size]))).to(self.device)

    def _forward(self, crops: np.ndarray, batch_size: int, all_stages: bool) -> np.ndarray:
        """Belief maps of uint8 crops (N, H, W, 3): (N, C, Hh, Wh) last stage, or (N, T, C, Hh, Wh)."""
        outs = []
        flip = bool(self.settings.get("flip_test", False))
        with torch.inference_mode():
            for x in self._batches(crops, batch_size):
                ys = self.model(x)
                y = torch.stack(ys, 1) if all_stages else ys[-1]
                y = y.float().cpu().numpy()
                if flip:
                    yf = self.model(torch.flip(x, dims=[3]))
                    yf = torch.stack(yf, 1) if all_stages else yf[-1]
                    y = 0.5 * (y + flip_heatmaps(yf.float().cpu().numpy()))
                outs.append(y)
        return np.concatenate(outs) if outs else self._no_maps(all_stages)

    def _no_maps(self, all_stages: bool) -> np.ndarray:
        """The empty maps array of zero pedestrians, shaped as :meth:`_forward` returns them."""
        hh, wh = self.heatmap_size
        c = self.model.n_joints + 1 + getattr(self.model, "n_limbs", 0)
        return np.zeros((0, self.model.n_stages, c, hh, wh) if all_stages else (0, c, hh, wh), np.float32)

    def test_scales(self, scales=None) -> tuple[float, ...]:
        """The framings a prediction averages over: factors of the settings' ``pad``
        (``scales`` when given, else the settings' ``test_scales``)."""
        sc = tuple(float(v) for v in (self.settings.get("test_scales", (1.0,)) if scales is None else scales))
        if not sc or any(not (0.0 < v < 10.0) for v in sc):
            raise ValueError(f"test_scales must be positive factors of pad, got {sc}")
        return sc

    def predict(self, images: Sequence, boxes, batch_size: int = 64, all_stages: bool = False,
                test_scales=None) -> dict:
        """Joints of the person in each box.

        Args:
            images: N RGB uint8 arrays (H, W, 3) (or image paths), one per box; a single image
                is shared by all boxes.
            boxes: (N, 4) [x, y, w, h] image px.
            all_stages: also return every stage's maps (for showing the refinement).
            test_scales: framings to average, factors of ``pad`` (None: the settings').
        Returns dict:
            joints (N, 8, 2) image px (sub-pixel peak of the last stage's maps);
            scores (N, 8) peak values; heatmaps (N, 8, Hh, Wh) float32 clipped to [0, 1];
            crop_affine (N, 2, 3) image px -> heatmap px;
            with ``all_stages``: stage_heatmaps (N, T, 9, Hh, Wh) raw maps incl. background.
        """
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        scales = self.test_scales(test_scales)
        if scales == (1.0,):
            crops, affines = crop_inputs(list(images), boxes, self.settings)
            return self._predict_crops(crops, affines, batch_size, all_stages)
        return self._predict_multiscale(list(images), boxes, scales, batch_size, all_stages)

    def _predict_multiscale(self, images: list, boxes: np.ndarray, scales, batch_size: int, all_stages: bool,
                            chunk: int = 256) -> dict:
        """Belief maps averaged over framings of each box (the multi-scale test of Wei et al.).

        The box is cropped with ``pad * s`` for every ``s`` of ``scales``; each crop's maps
        are warped into the heatmap frame of the ``pad`` crop and averaged where they cover
        it, so the joints, maps and ``crop_affine`` returned are those of the ``pad`` framing.
        Images are read once per chunk of boxes, not once per scale.
        """
        if len(images) == 1 and len(boxes) > 1:
            images = images * len(boxes)
        if len(images) != len(boxes):
            raise ValueError(f"{len(images)} images for {len(boxes)} boxes")
        hh, wh = self.heatmap_size
        to_hm = crop_to_heatmap(STRIDE)
        # the pad framing itself comes first: its crop affines are the frame of the result
        framings = (1.0,) + tuple(s for s in scales if s != 1.0)
        parts, bases = [], []
        for s0 in range(0, len(boxes), chunk):
            sl = slice(s0, s0 + chunk)
            crops, affines = crop_inputs(images[sl], boxes[sl], self.settings, scales=framings)
            bases.append(affines[0])
            acc, cover = None, None
            for k, sc in enumerate(framings):
                if sc not in scales:
                    continue
                maps = self._forward(crops[k], batch_size, all_stages)
                lead = maps.shape[1:-2]
                flat = maps.reshape(len(maps), -1, hh, wh)
                for i in range(len(maps)):
                    # heatmap px of this framing -> image px -> heatmap px of the pad framing
                    a = compose(compose(to_hm, affines[0, i]), invert(compose(to_hm, affines[k, i])))
                    w = cv2.warpAffine(np.ascontiguousarray(flat[i].transpose(1, 2, 0)), a, (wh, hh),
                                       flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
                    c = cv2.warpAffine(np.ones((hh, wh), np.float32), a, (wh, hh), flags=cv2.INTER_LINEAR,
                                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
                    w = w.reshape(hh, wh, -1).transpose(2, 0, 1)
                    if acc is None:
                        acc = np.zeros((len(maps),) + w.shape, np.float32)
                        cover = np.zeros((len(maps), 1, hh, wh), np.float32)
                    acc[i] += w
                    cover[i, 0] += c
            mean = acc / np.maximum(cover, 1e-6)
            parts.append(mean.reshape((len(mean),) + lead + (hh, wh)))
        maps = np.concatenate(parts) if parts else self._no_maps(all_stages)
        return self._decode(maps, np.concatenate(bases) if bases else np.zeros((0, 2, 3)), all_stages)

    def _predict_crops(self, crops, affines, batch_size=64, all_stages=False) -> dict:
        return self._decode(self._forward(crops, batch_size, all_stages), affines, all_stages)

    def _decode(self, maps: np.ndarray, affines: np.ndarray, all_stages: bool) -> dict:
        """Joints, scores and maps from belief maps and the crops' image -> crop affines."""
        last = maps[:, -1] if all_stages else maps
        nj = self.model.n_joints
        hm = np.clip(last[:, :nj], 0.0, 1.0).astype(np.float32)
        pts, scores = decode_peaks(hm)
        to_hm = crop_to_heatmap(STRIDE)
        crop_affine = np.stack([compose(to_hm, a) for a in affines]) if len(affines) else np.zeros((0, 2, 3))
        joints = heatmap_to_image(pts, crop_affine) if len(affines) else np.zeros((0, nj, 2))
        out = {"joints": joints, "scores": scores.astype(np.float32), "heatmaps": hm, "crop_affine": crop_affine}
        if all_stages:
            out["stage_heatmaps"] = maps.astype(np.float32)
        return out

    def facing(self, images: Sequence, boxes, batch_size: int = 64) -> np.ndarray:
        """Body yaw (N,) degrees in [0, 360) read by the network's facing head (0 = facing
        the camera, as the data's ``viewpoint``); NaN when the model has no context head."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        if not getattr(self.model, "context", 0):
            return np.full(len(boxes), np.nan)
        crops, _ = crop_inputs(list(images), boxes, self.settings)
        with torch.inference_mode():
            out = [self.model.forward_all(x)[1].float().cpu().numpy() for x in self._batches(crops, batch_size)]
        v = np.concatenate(out) if out else np.zeros((0, 2))
        return np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 360.0

    def predict_set(self, ps, batch_size: int = 64, all_stages: bool = False, test_scales=None) -> dict:
        """:meth:`predict` on every row of a ``PedestrianSet`` (images read from disk); adds ``ids``."""
        out = self.predict(list(ps.image_paths), ps.boxes, batch_size=batch_size, all_stages=all_stages,
                           test_scales=test_scales)
        out["ids"] = np.asarray(ps.ids).astype(str)
        return out

    def __repr__(self) -> str:
        c = self.model.config
        return (f"PoseEstimator(input={c['input_size']}, stages={c['stages']}, heatmaps={self.heatmap_size}, "
                f"device={self.device})")
