"""The camera's imperfections: shadow bands, blur, noise, gain."""
from __future__ import annotations

import cv2
import numpy as np

from .raster import SHIFT, fixpt


# ------------------------------------------------------------------ camera effects
def shadow_band(img: np.ndarray, rng: np.random.Generator, strength: float) -> None:
    """A cast shadow (building edge) over part of the image, in place."""
    h, w = img.shape[:2]
    x0, x1 = rng.uniform(-0.5, 1.5) * w, rng.uniform(-0.5, 1.5) * w
    poly = np.array([[x0, -10], [x1, h + 10], [x1 + 3 * w, h + 10], [x0 + 3 * w, -10]]) if rng.random() < 0.5 else \
        np.array([[x0, -10], [x1, h + 10], [x1 - 3 * w, h + 10], [x0 - 3 * w, -10]])
    mask = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(mask, fixpt(poly), 255, cv2.LINE_AA, SHIFT)
    mask = cv2.GaussianBlur(mask, (0, 0), 2.0)
    f = 1.0 - strength * (mask.astype(np.float32) / 255.0)
    img[:] = np.clip(img * f[..., None] * np.array([0.97, 0.99, 1.05], np.float32), 0, 255).astype(np.uint8)


def camera_effects(img: np.ndarray, rng: np.random.Generator, blur: float, noise: float, gain: float = 1.0,
                   gamma: float = 1.0, tint=(1.0, 1.0, 1.0), motion: float = 0.0, vignette: float = 0.0) -> np.ndarray:
    """Illumination (gain, gamma, white balance), optics (defocus, motion blur, vignetting)
    and sensor noise applied to an RGB uint8 image; returns uint8."""
    x = np.ascontiguousarray(img)
    if blur > 0.25:
        x = cv2.GaussianBlur(x, (0, 0), blur)
    if motion >= 1.5:
        k = int(round(motion)) | 1
        ker = np.zeros((k, k), np.float32)
        ang = rng.uniform(0, np.pi)
        c = k // 2
        for t in np.linspace(-c, c, 2 * k):
            ker[int(round(c + t * np.sin(ang))), int(round(c + t * np.cos(ang)))] = 1
        x = cv2.filter2D(x, -1, ker / ker.sum())
    v = np.arange(256, dtype=np.float64)[:, None] / 255.0
    lut = 255.0 * np.power(np.clip(v * gain * np.asarray(tint, float)[None], 0, 1), gamma)
    x = cv2.LUT(x, np.clip(lut, 0, 255).astype(np.uint8).reshape(1, 256, 3))
    h, w = x.shape[:2]
    if vignette > 0 or noise > 0:
        y = x.astype(np.float32)
        if vignette > 0:
            yy, xx = np.ogrid[0:h, 0:w]
            r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
            y *= (1 - vignette * np.clip(r2, 0, 2) / 2).astype(np.float32)[..., None]
        if noise > 0:
            y += rng.standard_normal((h, w, 3), dtype=np.float32) * np.float32(noise)
        x = np.clip(y, 0, 255).astype(np.uint8)
    return x
