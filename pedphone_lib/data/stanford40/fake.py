"""A tiny layout in the official format, with drawn people and noisy keypoints: what the
tests and the notebooks' smoke runs read when no real root is at hand."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import pickle


def write_fake_stanford40(root: str | Path, classes: Sequence[str] = ("texting_message", "phoning", "drinking"),
                          n_train: int = 6, n_test: int = 0, seed: int = 0, size: tuple[int, int] = (160, 200)
                          ) -> Path:
    """Write a small drawn dataset in the official Stanford 40 layout (for tests and demos).

    Each photo is a stick figure on a noisy background whose pose follows the class
    (texting: both hands in front of the chest holding a dark phone; phoning: one hand at the
    head with a phone; any other class: one hand at the mouth holding a light cup), with its
    VOC XML box, ``ImageSplits`` lists and COCO-17 keypoint pickles (with a little noise).
    Returns ``root``.
    """
    root = Path(root)
    for d in ("JPEGImages", "XMLAnnotations", "ImageSplits", "Pose_anno"):
        (root / d).mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    W, H = size
    for cls in classes:
        names = {"train": [], "test": []}
        for k in range(n_train + n_test):
            split = "train" if k < n_train else "test"
            stem = f"{cls}_{k + 1:03d}"
            img = rng.integers(90, 170, (H, W, 3)).astype(np.uint8)
            img = cv2.GaussianBlur(img, (5, 5), 0)
            s = rng.uniform(0.8, 1.0)
            cx, top = W / 2 + rng.uniform(-10, 10), 20 + rng.uniform(-5, 5)
            head = np.array([cx, top + 18 * s])
            neck = head + [0, 22 * s]
            rs, ls = neck + [-24 * s, 4 * s], neck + [24 * s, 4 * s]   # person's right on image left
            hip_r, hip_l = rs + [6 * s, 70 * s], ls + [-6 * s, 70 * s]
            if cls == "texting_message":
                re, le = rs + [4 * s, 38 * s], ls + [-4 * s, 38 * s]
                rw, lw = neck + [-6 * s, 52 * s], neck + [6 * s, 52 * s]
                obj, col = (neck + [0, 52 * s]), (20, 20, 30)
            elif cls == "phoning":
                re, le = rs + [-6 * s, 30 * s], ls + [2 * s, 40 * s]
                rw, lw = head + [-14 * s, 2 * s], ls + [2 * s, 75 * s]
                obj, col = rw, (20, 20, 30)
            else:
                re, le = rs + [4 * s, 34 * s], ls + [2 * s, 40 * s]
                rw, lw = head + [-3 * s, 14 * s], ls + [2 * s, 75 * s]
                obj, col = rw, (235, 235, 220)
            body = (40, 60, 160) if k % 2 else (150, 50, 40)
            pt = lambda p: (int(round(p[0])), int(round(p[1])))
            cv2.line(img, pt(neck), pt((hip_r + hip_l) / 2), body, int(14 * s))
            for a, b in ((rs, ls), (rs, re), (re, rw), (ls, le), (le, lw)):
                cv2.line(img, pt(a), pt(b), body, int(6 * s))
            cv2.circle(img, pt(head), int(12 * s), (210, 170, 140), -1)
            ow, oh = (12 * s, 18 * s) if cls != "texting_message" else (16 * s, 10 * s)
            cv2.rectangle(img, pt(obj - [ow / 2, oh / 2]), pt(obj + [ow / 2, oh / 2]), col, -1)
            x0, y0 = int(max(0, cx - 45 * s)), int(max(0, top - 4))
            x1, y1 = int(min(W - 1, cx + 45 * s)), int(min(H - 1, hip_r[1] + 10))
            ok, enc = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            (root / "JPEGImages" / f"{stem}.jpg").write_bytes(enc.tobytes())
            (root / "XMLAnnotations" / f"{stem}.xml").write_text(
                f"<annotation><filename>{stem}.jpg</filename><folder>Stanford40</folder><object>"
                f"<name>person</name><action>{cls}</action><bndbox><xmax>{x1}</xmax><xmin>{x0}</xmin>"
                f"<ymax>{y1}</ymax><ymin>{y0}</ymin></bndbox></object><size><depth>3</depth>"
                f"<height>{H}</height><width>{W}</width></size></annotation>\n")
            face = [head + [0, 3 * s], head + [5 * s, -2 * s], head + [-5 * s, -2 * s],
                    head + [9 * s, 0], head + [-9 * s, 0]]
            kp = np.array(face + [ls, rs, le, re, lw, rw, hip_l, hip_r, hip_l + [0, 40], hip_r + [0, 40],
                                  hip_l + [0, 80], hip_r + [0, 80]], np.float32)
            kp += rng.normal(0, 1.0, kp.shape).astype(np.float32)
            kp[:, 0] = np.clip(kp[:, 0], x0, x1)
            kp[:, 1] = np.clip(kp[:, 1], y0, y1)
            with open(root / "Pose_anno" / f"{stem}.pkl", "wb") as f:
                pickle.dump(kp, f)
            names[split].append(f"{stem}.jpg")
        for split, lst in names.items():
            if lst:
                (root / "ImageSplits" / f"{cls}_{split}.txt").write_text("\n".join(lst) + "\n")
    return root
