"""Network-input crops of person boxes, and reading the images they come from."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import numpy as np

from ..data.schema import read_image
from .augment import context_crop


def load_image(src) -> np.ndarray:
    if isinstance(src, np.ndarray):
        return src

    return read_image(src)


def crop_all(images: Sequence, boxes: np.ndarray, input_size, pad, margin=(0, 0),
             workers: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Context crops of every box: images[i] (array or path) with boxes[i].

    ``pad`` is one float, or a sequence of S of them: each image is then read once and
    cropped at every pad (the scales of a multi-scale test).

    Returns crops uint8 (N, Hc, Wc, 3) and affines (N, 2, 3) image px -> crop px, or
    (S, N, Hc, Wc, 3) and (S, N, 2, 3) for a sequence of pads."""
    boxes = np.asarray(boxes, float)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"boxes must be (N, 4) [x, y, w, h], got {boxes.shape}")
    if len(images) == 1 and len(boxes) > 1:
        images = list(images) * len(boxes)
    if len(images) != len(boxes):
        raise ValueError(f"{len(images)} images for {len(boxes)} boxes")
    several = not np.isscalar(pad)
    pads = [float(p) for p in (pad if several else [pad])]

    def one(i):
        try:
            img = load_image(images[i])
            return [context_crop(img, boxes[i], input_size, p, margin) for p in pads]
        except ValueError as e:
            raise ValueError(f"pedestrian {i} (box {boxes[i].tolist()}): {e}") from None

    hin, win = input_size
    crops = np.empty((len(pads), len(boxes), hin + 2 * margin[0], win + 2 * margin[1], 3), np.uint8)
    affines = np.empty((len(pads), len(boxes), 2, 3))

    def store(i, res):
        for k, (c, a) in enumerate(res):
            crops[k, i], affines[k, i] = c, a

    if workers > 1 and len(boxes) > 8:
        with ThreadPoolExecutor(workers) as ex:
            for i, res in enumerate(ex.map(one, range(len(boxes)))):
                store(i, res)
    else:
        for i in range(len(boxes)):
            store(i, one(i))
    return (crops, affines) if several else (crops[0], affines[0])


def crop_boxes(boxes, st: dict) -> np.ndarray:
    """The region of each person box the network looks at: the top ``st["upper"]`` fraction
    of its height (the upper body, whose joints are the ones estimated), (N, 4)."""
    b = np.array(boxes, float).reshape(-1, 4)
    b[:, 3] *= float(st.get("upper", 1.0))
    return b


def crop_inputs(images: Sequence, boxes, st: dict, margin=(0, 0), scales=None) -> tuple[np.ndarray, np.ndarray]:
    """Network-input crops (or context crops with ``margin``) of person boxes, with the
    settings' ``upper`` and ``pad``: crops uint8 (N, H, W, 3), affines (N, 2, 3) image -> crop px.
    With ``scales`` (S factors): the box framed with ``pad * s`` for each, (S, N, ...)."""
    pad = st["pad"] if scales is None else [st["pad"] * float(s) for s in scales]
    return crop_all(images, crop_boxes(boxes, st), st["input_size"], pad, margin)
