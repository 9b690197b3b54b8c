"""Shaded 2-D primitives with depth, painted back to front, anti-aliased and sub-pixel
(cv2 ``shift``): what every body, head and object is drawn as, and which points they hide."""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np



SHIFT = 4
SCALE = float(1 << SHIFT)


# -------------------------------------------------------------------------- primitives
@dataclass
class Prim:
    """A 2-D shape to paint: kind in {"cap", "disc", "ell", "poly", "line"}; ``pts`` (N, 2)
    px; ``r`` radius px (cap/disc), or half-axes (ell, in ``ax``); ``shade`` 0 flat, 1 tube."""

    kind: str
    pts: np.ndarray
    col: np.ndarray
    r: float = 0.0
    ax: tuple = (0.0, 0.0, 0.0)
    shade: int = 1
    occludes: bool = True


@dataclass
class Part:
    """A group of primitives at one depth (metres along the camera axis) with a tag."""

    depth: float
    prims: list
    tag: str
    bias: float = 0.0
    meta: dict = field(default_factory=dict)


def rgb(col) -> tuple:
    """A colour (3 numbers, an array or one grey level) as the int tuple OpenCV draws with, clipped to 0..255."""
    if isinstance(col, np.ndarray):
        col = col.tolist()
    elif not isinstance(col, (list, tuple)):
        col = [col] * 3
    return tuple(int(255 if v > 255 else (0 if v < 0 else v)) for v in col)


def fixpt(pts) -> np.ndarray:
    """Points (..., 2) px as OpenCV's fixed-point integers (``SHIFT`` fractional bits)."""
    return np.round(np.asarray(pts, float) * SCALE).astype(np.int32)


def draw_prim(img: np.ndarray, p: Prim, light2d: np.ndarray, amb: float = 0.62) -> None:
    col = np.asarray(p.col, float)
    dark, mid, lite = col * amb, col * (amb + 0.55 * (1 - amb)), np.minimum(col * (amb + 1.05 * (1 - amb)) + 8, 255)
    if p.kind == "cap":
        a, b = p.pts[0], p.pts[1]
        t = max(1, int(round(2 * p.r)))
        if p.shade and p.r >= 1.6:
            d = b - a
            n = np.array([-d[1], d[0]])
            nn = np.linalg.norm(n)
            n = n / nn if nn > 1e-6 else np.array([light2d[0], light2d[1]])
            if np.dot(n, light2d) < 0:
                n = -n
            cv2.line(img, tuple(fixpt(a)), tuple(fixpt(b)), rgb(dark), t, cv2.LINE_AA, SHIFT)
            o1 = n * p.r * 0.22
            cv2.line(img, tuple(fixpt(a + o1)), tuple(fixpt(b + o1)), rgb(mid), max(1, int(round(t * 0.62))),
                     cv2.LINE_AA, SHIFT)
            o2 = n * p.r * 0.45
            cv2.line(img, tuple(fixpt(a + o2)), tuple(fixpt(b + o2)), rgb(lite), max(1, int(round(t * 0.25))),
                     cv2.LINE_AA, SHIFT)
        else:
            cv2.line(img, tuple(fixpt(a)), tuple(fixpt(b)), rgb(mid if p.shade else col), t, cv2.LINE_AA, SHIFT)
    elif p.kind == "tcap":
        a, b = p.pts[0], p.pts[1]
        ra, rb = max(p.r, 0.5), max(p.ax[0], 0.5)
        d = b - a
        nn = float(np.hypot(d[0], d[1]))
        n = np.array([-d[1], d[0]]) / nn if nn > 1e-6 else np.array([1.0, 0.0])
        if np.dot(n, light2d) < 0:
            n = -n
        tones = (((1.0, 0.0, dark), (0.7, 0.2, mid), (0.28, 0.42, lite)) if p.shade and max(ra, rb) >= 1.6
                 else ((1.0, 0.0, mid if p.shade else col),))
        for k, (sc, off, cc) in enumerate(tones):
            if k == 2:
                cc = mid * 0.5 + lite * 0.5
            o = n * off * 0.5 * (ra + rb)
            aa, bb = a + o, b + o
            q = np.array([aa + n * ra * sc, bb + n * rb * sc, bb - n * rb * sc, aa - n * ra * sc])
            cc = rgb(cc)
            cv2.fillConvexPoly(img, fixpt(q), cc, cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(fixpt(aa)), int(round(ra * sc * SCALE)), cc, -1, cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(fixpt(bb)), int(round(rb * sc * SCALE)), cc, -1, cv2.LINE_AA, SHIFT)
    elif p.kind == "disc":
        c = p.pts[0]
        r = max(p.r, 0.5)
        if p.shade and r >= 2:
            cv2.circle(img, tuple(fixpt(c)), int(round(r * SCALE)), rgb(dark), -1, cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(fixpt(c + light2d * r * 0.18)), int(round(r * 0.78 * SCALE)), rgb(mid), -1,
                       cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(fixpt(c + light2d * r * 0.42)), int(round(r * 0.35 * SCALE)), rgb(lite), -1,
                       cv2.LINE_AA, SHIFT)
        else:
            cv2.circle(img, tuple(fixpt(c)), int(round(r * SCALE)), rgb(mid if p.shade else col), -1, cv2.LINE_AA,
                       SHIFT)
    elif p.kind == "ell":
        c = p.pts[0]
        a1, a2, ang = p.ax
        a1, a2 = max(a1, 0.5), max(a2, 0.5)
        if p.shade and min(a1, a2) >= 2:
            cv2.ellipse(img, tuple(fixpt(c)), (int(a1 * SCALE), int(a2 * SCALE)), ang, 0, 360, rgb(dark), -1,
                        cv2.LINE_AA, SHIFT)
            cv2.ellipse(img, tuple(fixpt(c + light2d * min(a1, a2) * 0.18)),
                        (int(a1 * 0.8 * SCALE), int(a2 * 0.8 * SCALE)),
                        ang, 0, 360, rgb(mid), -1, cv2.LINE_AA, SHIFT)
        else:
            cv2.ellipse(img, tuple(fixpt(c)), (int(a1 * SCALE), int(a2 * SCALE)), ang, 0, 360,
                        rgb(mid if p.shade else col), -1, cv2.LINE_AA, SHIFT)
    elif p.kind == "poly":
        pts = p.pts
        if len(pts) < 3:
            return
        if p.shade:
            cv2.fillConvexPoly(img, fixpt(pts), rgb(dark), cv2.LINE_AA, SHIFT)
            cen = pts.mean(0)
            size = np.sqrt(max(cv2.contourArea(pts.astype(np.float32)), 1.0))
            steps = ((0.88, 0.04, 0.0), (0.72, 0.08, 0.15), (0.55, 0.12, 0.3), (0.38, 0.16, 0.45)) if p.shade > 1 \
                else ((0.8, 0.07, 0.0),)
            for sc, off, mix in steps:
                inner = cen + (pts - cen) * sc + light2d * size * off
                cv2.fillConvexPoly(img, fixpt(inner), rgb(mid * (1 - mix) + lite * mix), cv2.LINE_AA, SHIFT)
        else:
            cv2.fillConvexPoly(img, fixpt(pts), rgb(col), cv2.LINE_AA, SHIFT)
    elif p.kind == "line":
        t = max(1, int(round(p.r)))
        cv2.polylines(img, [fixpt(p.pts)], False, rgb(col), t, cv2.LINE_AA, SHIFT)


def draw_parts(img: np.ndarray, parts: list, light2d: np.ndarray, amb: float = 0.62) -> None:
    """Paint parts far to near (painter's algorithm)."""
    for part in sorted(parts, key=lambda q: -(q.depth + q.bias)):
        for p in part.prims:
            draw_prim(img, p, light2d, amb)


def shift_parts(parts: list, off) -> None:
    off = np.asarray(off, float)
    for part in parts:
        for p in part.prims:
            p.pts = p.pts + off


def parts_extent(parts: list, tags=None) -> np.ndarray:
    """Tight [x0, y0, x1, y1] px around the primitives of the parts (optionally only tags
    whose name starts with one of ``tags``)."""
    lo, hi = np.array([np.inf, np.inf]), np.array([-np.inf, -np.inf])
    for part in parts:
        if tags is not None and not part.tag.startswith(tags):
            continue
        for p in part.prims:
            if not p.occludes:
                continue
            r = max(p.r, max(p.ax[0], p.ax[1]) if p.kind in ("ell", "tcap") else 0.0)
            lo = np.minimum(lo, p.pts.min(0) - r)
            hi = np.maximum(hi, p.pts.max(0) + r)
    return np.concatenate([lo, hi])


def point_covered(pt: np.ndarray, p: Prim) -> bool:
    """Is 2-D point ``pt`` inside primitive ``p``?"""
    if not p.occludes:
        return False
    if p.kind == "cap":
        a, b = p.pts[0], p.pts[1]
        d = b - a
        t = np.clip(np.dot(pt - a, d) / max(np.dot(d, d), 1e-9), 0, 1)
        return float(np.linalg.norm(pt - (a + t * d))) <= p.r
    if p.kind == "tcap":
        a, b = p.pts[0], p.pts[1]
        d = b - a
        t = np.clip(np.dot(pt - a, d) / max(np.dot(d, d), 1e-9), 0, 1)
        return float(np.linalg.norm(pt - (a + t * d))) <= p.r + t * (p.ax[0] - p.r)
    if p.kind == "disc":
        return float(np.linalg.norm(pt - p.pts[0])) <= p.r
    if p.kind == "ell":
        a1, a2, ang = p.ax
        c, s = np.cos(np.radians(ang)), np.sin(np.radians(ang))
        d = pt - p.pts[0]
        u, v = c * d[0] + s * d[1], -s * d[0] + c * d[1]
        return (u / max(a1, 1e-6)) ** 2 + (v / max(a2, 1e-6)) ** 2 <= 1.0
    if p.kind == "poly" and len(p.pts) >= 3:
        return cv2.pointPolygonTest(p.pts.astype(np.float32), (float(pt[0]), float(pt[1])), False) >= 0
    return False


def visibility(pt: np.ndarray, depth: float, parts: list, exclude: tuple = (), margin: float = 0.04) -> int:
    """2 if the point is visible, 1 if a part nearer the camera covers it."""
    for part in parts:
        if part.tag.startswith(exclude) if exclude else False:
            continue
        if part.depth + part.bias >= depth - margin:
            continue
        for p in part.prims:
            if point_covered(pt, p):
                return 1
    return 2
