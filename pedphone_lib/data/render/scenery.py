"""The backdrop: street facades, ground, cars, trees, poles, benches, and indoor walls."""
from __future__ import annotations

import cv2
import numpy as np

from .raster import SHIFT, rgb, fixpt


# --------------------------------------------------------------------------- backdrop
def smooth_noise(rng: np.random.Generator, h: int, w: int, cells: int, amp: float, ch: int = 1) -> np.ndarray:
    """Low-frequency value noise (h, w, ch) float32 with std about ``amp``."""
    gh, gw = max(2, int(h / cells) + 2), max(2, int(w / cells) + 2)
    g = rng.standard_normal((gh, gw, ch), dtype=np.float32) * amp
    out = cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC)
    return out.reshape(h, w, ch)


def fine_noise(rng: np.random.Generator, h: int, w: int, amp: float) -> np.ndarray:
    return rng.standard_normal((h, w, 1), dtype=np.float32) * amp


def _rect(img, x0, y0, x1, y1, col):
    cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), rgb(col), -1)


def _jit(rng, col, s=12):
    return np.clip(np.asarray(col, float) + rng.normal(0, s, 3), 0, 255)


FACADES = np.array([(190, 180, 165), (150, 120, 100), (200, 195, 185), (120, 110, 105), (170, 150, 120),
                    (110, 60, 50), (215, 210, 200), (90, 95, 100), (160, 170, 175), (205, 185, 150)], float)
GROUNDS = np.array([(150, 148, 142), (120, 118, 115), (175, 170, 160), (95, 95, 98), (140, 130, 118)], float)
CAR_COLS = np.array([(200, 200, 205), (30, 30, 35), (150, 20, 25), (40, 60, 110), (120, 125, 130), (230, 230, 225),
                     (60, 70, 60), (180, 160, 120)], float)


def draw_car(img, x, ground_y, s, rng, facing_right=True):
    """A car side-on with its wheels on ``ground_y``; ``s`` px per metre."""
    L, H = rng.uniform(3.9, 4.8) * s, rng.uniform(1.35, 1.6) * s
    col = CAR_COLS[rng.integers(len(CAR_COLS))] * rng.uniform(0.85, 1.1)
    wr = 0.33 * s
    body_top = ground_y - 0.95 * s * H / (1.45 * s)
    cv2.rectangle(img, (int(x), int(body_top)), (int(x + L), int(ground_y - wr * 0.6)), rgb(col), -1, cv2.LINE_AA)
    cab = np.array([[x + 0.22 * L, body_top], [x + 0.32 * L, ground_y - H], [x + 0.72 * L, ground_y - H],
                    [x + 0.85 * L, body_top]])
    cv2.fillConvexPoly(img, fixpt(cab), rgb(col * 0.95), cv2.LINE_AA, SHIFT)
    win = cab.copy()
    win[:, 1] = np.where(win[:, 1] < body_top - 1, win[:, 1] + 0.08 * s, win[:, 1] - 0.03 * s)
    win[0, 0] += 0.06 * s
    win[3, 0] -= 0.06 * s
    cv2.fillConvexPoly(img, fixpt(win), rgb((40 + rng.uniform(0, 60),) * 3), cv2.LINE_AA, SHIFT)
    cv2.line(img, (int(x + 0.55 * L), int(ground_y - H)), (int(x + 0.55 * L), int(body_top)), rgb(col * 0.9),
             max(1, int(0.05 * s)))
    for wx in (x + 0.18 * L, x + 0.8 * L):
        cv2.circle(img, (int(wx), int(ground_y - wr)), int(wr), (20, 20, 22), -1, cv2.LINE_AA)
        cv2.circle(img, (int(wx), int(ground_y - wr)), max(1, int(wr * 0.5)), (140, 140, 140), -1, cv2.LINE_AA)
    lx = x + (L - 0.1 * s if facing_right else 0.1 * s)
    cv2.circle(img, (int(lx), int(body_top + 0.2 * s)), max(1, int(0.08 * s)), (240, 230, 190), -1)
    # bonnet highlight
    cv2.line(img, (int(x + 0.05 * L), int(body_top + 0.08 * s)), (int(x + 0.95 * L), int(body_top + 0.08 * s)),
             rgb(np.minimum(col * 1.3 + 20, 255)), max(1, int(0.04 * s)))


def draw_tree(img, x, ground_y, s, rng):
    th = rng.uniform(2.5, 4.5) * s
    cv2.line(img, (int(x), int(ground_y)), (int(x), int(ground_y - th)), rgb(_jit(rng, (80, 60, 45))),
             max(1, int(0.22 * s)))
    g = _jit(rng, (70, 110, 60), 20)
    for _ in range(9):
        cx = x + rng.normal(0, 0.9 * s)
        cy = ground_y - th - rng.normal(0.6, 0.7) * s
        cv2.circle(img, (int(cx), int(cy)), max(2, int(rng.uniform(0.6, 1.3) * s)), rgb(g * rng.uniform(0.7, 1.2)), -1,
                   cv2.LINE_AA)


def draw_pole(img, x, ground_y, s, rng):
    h = rng.uniform(3, 5) * s
    col = _jit(rng, (80, 85, 90) if rng.random() < 0.7 else (180, 170, 60))
    cv2.line(img, (int(x), int(ground_y)), (int(x), int(ground_y - h)), rgb(col), max(1, int(0.12 * s)), cv2.LINE_AA)
    if rng.random() < 0.6:
        sc = [(200, 30, 30), (30, 80, 160), (240, 240, 240), (40, 130, 60), (240, 200, 30)][rng.integers(5)]
        y = ground_y - h * rng.uniform(0.6, 0.9)
        w = rng.uniform(0.4, 0.8) * s
        if rng.random() < 0.5:
            cv2.circle(img, (int(x), int(y)), max(2, int(w / 2)), sc, -1, cv2.LINE_AA)
        else:
            _rect(img, x - w / 2, y - w / 2, x + w / 2, y + w / 2, sc)
    if rng.random() < 0.3:   # traffic light
        y = ground_y - h
        _rect(img, x - 0.18 * s, y, x + 0.18 * s, y + 0.9 * s, (25, 25, 25))
        for k, cc in enumerate(((200, 40, 30), (210, 160, 30), (40, 170, 80))):
            on = rng.random() < 0.35
            cv2.circle(img, (int(x), int(y + (0.15 + 0.3 * k) * s)), max(1, int(0.1 * s)), cc if on else (50, 50, 50),
                       -1)


def draw_bench_or_bin(img, x, ground_y, s, rng):
    if rng.random() < 0.5:
        col = _jit(rng, (60, 90, 60))
        _rect(img, x, ground_y - 1.0 * s, x + 0.6 * s, ground_y, col)
        _rect(img, x - 0.05 * s, ground_y - 1.05 * s, x + 0.65 * s, ground_y - 0.95 * s, col * 0.7)
    else:
        col = _jit(rng, (110, 80, 55))
        _rect(img, x, ground_y - 0.8 * s, x + 1.8 * s, ground_y - 0.7 * s, col)
        _rect(img, x, ground_y - 0.45 * s, x + 1.8 * s, ground_y - 0.38 * s, col)
        for lx in (x + 0.1 * s, x + 1.7 * s):
            _rect(img, lx, ground_y - 0.45 * s, lx + 0.06 * s, ground_y, (40, 40, 40))


def facade(img, y0, y1, s, rng, x0=0, x1=None):
    """A building front between rows y0..y1 (windows, storefront band, texture)."""
    h, w = img.shape[:2]
    x1 = w if x1 is None else x1
    if y1 <= y0 or x1 <= x0:
        return
    col = FACADES[rng.integers(len(FACADES))] * rng.uniform(0.8, 1.1)
    _rect(img, x0, y0, x1, y1, col)
    brick = rng.random() < 0.3
    win_w, win_h = rng.uniform(0.9, 1.6) * s, rng.uniform(1.2, 1.9) * s
    gap_x, gap_y = win_w * rng.uniform(0.5, 1.4), rng.uniform(1.2, 2.0) * s
    glass = np.array([rng.uniform(40, 110), rng.uniform(50, 120), rng.uniform(60, 140)])
    frame = _jit(rng, (230, 230, 225) if rng.random() < 0.5 else (50, 50, 55))
    ystart = y1 - rng.uniform(2.8, 3.6) * s
    shop = rng.random() < 0.55
    if shop:   # storefront: big glass, a sign band
        sy = ystart
        _rect(img, x0, sy, x1, sy + 0.6 * s, _jit(rng, CAR_COLS[rng.integers(len(CAR_COLS))], 30))
        for k in range(int((x1 - x0) / max(0.7 * s, 2))):
            if rng.random() < 0.5:
                xx = x0 + k * 0.7 * s + 0.1 * s
                _rect(img, xx, sy + 0.18 * s, xx + 0.4 * s, sy + 0.42 * s,
                      (245, 245, 240) if rng.random() < 0.5 else (20, 20, 20))
        gx = x0 + rng.uniform(0, 1) * s
        while gx < x1:
            gw_ = rng.uniform(1.5, 3.0) * s
            g = glass * rng.uniform(0.7, 1.3)
            _rect(img, gx, sy + 0.7 * s, gx + gw_, y1 - 0.15 * s, g)
            cv2.line(img, (int(gx), int(sy + 0.7 * s)), (int(gx + gw_ * 0.6), int(y1)), rgb(np.minimum(g + 50, 255)),
                     max(1, int(0.15 * s)))
            gx += gw_ + rng.uniform(0.2, 0.6) * s
    y = ystart - gap_y
    while y + win_h > y0 - win_h:
        x = x0 + rng.uniform(0, gap_x)
        while x < x1:
            g = glass * rng.uniform(0.6, 1.5)
            _rect(img, x - 0.08 * s, y - 0.08 * s, x + win_w + 0.08 * s, y + win_h + 0.08 * s, frame)
            _rect(img, x, y, x + win_w, y + win_h, g)
            if rng.random() < 0.5:
                cv2.line(img, (int(x), int(y + win_h)), (int(x + win_w), int(y)), rgb(np.minimum(g + 40, 255)),
                         max(1, int(0.1 * s)))
            x += win_w + gap_x
        y -= win_h + gap_y
    if brick and s > 6:
        sub = img[int(max(y0, 0)):int(min(y1, h)), int(max(x0, 0)):int(min(x1, w))]
        step = max(2, int(0.08 * s))
        sub[::step] = (sub[::step] * 0.85).astype(np.uint8)


def ground(img, y0, s, rng, vanish_x):
    """Pavement / road from row y0 down: tiles, kerb, markings."""
    h, w = img.shape[:2]
    if y0 >= h:
        return
    y0 = int(max(y0, 0))
    col = GROUNDS[rng.integers(len(GROUNDS))] * rng.uniform(0.85, 1.1)
    img[y0:] = rgb(col)
    # perspective tile lines: spacing grows towards the bottom
    y = float(y0) + 1.0
    step = max(1.5, 0.05 * s)
    line_col = rgb(col * 0.82)
    while y < h:
        cv2.line(img, (0, int(y)), (w, int(y)), line_col, 1)
        step *= rng.uniform(1.25, 1.45)
        y += step
    for k in range(-6, 7):
        x_bot = vanish_x + k * rng.uniform(0.8, 1.2) * s * 1.5
        cv2.line(img, (int(vanish_x + k * 0.05 * s), y0), (int(x_bot), h), line_col, 1, cv2.LINE_AA)
    if rng.random() < 0.5:   # kerb and road with a zebra crossing
        ky = int(y0 + (h - y0) * rng.uniform(0.05, 0.3))
        _rect(img, 0, y0, w, ky, _jit(rng, (70, 70, 74)))
        cv2.line(img, (0, ky), (w, ky), rgb(_jit(rng, (190, 188, 180))), max(1, int(0.12 * s)))
        if rng.random() < 0.6:
            sw = max(2, int(0.5 * s))
            for x in range(int(rng.uniform(-sw, sw)), w, 2 * sw):
                _rect(img, x, y0, x + sw, ky - 2, (215, 215, 210))


def street_background(w: int, h: int, rng: np.random.Generator, s: float, feet_y: float, horizon_y: float,
                      people: list | None = None) -> np.ndarray:
    """A street crop (h, w, 3) uint8 behind a pedestrian standing at ``feet_y`` with ``s``
    px per metre at their depth; the horizon is at ``horizon_y``.  ``people`` is a list of
    callables ``f(img, ground_y, s_far)`` that draw background people."""
    img = np.zeros((h, w, 3), np.uint8)
    depth_ratio = rng.uniform(1.6, 4.5)
    sf = s / depth_ratio
    base = horizon_y + (feet_y - horizon_y) / depth_ratio
    sky = _jit(rng, (170, 195, 225) if rng.random() < 0.7 else (200, 200, 205), 15)
    img[:] = rgb(sky)
    x = rng.uniform(-0.3 * w, 0)
    while x < w:
        bw = rng.uniform(6, 20) * sf
        top = base - rng.uniform(4, 25) * sf
        facade(img, top, base, sf, rng, x, x + bw)
        if rng.random() < 0.3:
            _rect(img, x + bw - 0.6 * sf, top, x + bw, base, _jit(rng, (90, 90, 95)))
        x += bw
    ground(img, base, s, rng, rng.uniform(0, w))
    # mid-ground clutter between the facade and the pedestrian
    n_items = rng.poisson(3.0)
    for _ in range(n_items):
        d = rng.uniform(1.1, depth_ratio)
        sm = s / d
        gy = horizon_y + (feet_y - horizon_y) / d
        xx = rng.uniform(-0.5, 1.0) * w
        k = rng.random()
        if k < 0.35:
            draw_car(img, xx, gy, sm, rng, rng.random() < 0.5)
        elif k < 0.55:
            draw_tree(img, xx, gy, sm, rng)
        elif k < 0.8:
            draw_pole(img, xx, gy, sm, rng)
        else:
            draw_bench_or_bin(img, xx, gy, sm, rng)
    for f in people or []:
        d = rng.uniform(1.2, depth_ratio)
        f(img, horizon_y + (feet_y - horizon_y) / d, s / d)
    dof = rng.uniform(0.2, 1.4) * max(1.0, s / 150.0)      # the backdrop is out of focus
    if dof > 0.3:
        img = cv2.GaussianBlur(img, (0, 0), dof)
    tex = smooth_noise(rng, h, w, max(4, int(0.8 * s)), 7.0) + fine_noise(rng, h, w, 3.0)
    img = np.clip(img.astype(np.float32) + tex, 0, 255).astype(np.uint8)
    return img


def indoor_background(w: int, h: int, rng: np.random.Generator, s: float, feet_y: float) -> np.ndarray:
    """A room or park backdrop (the pose pre-training corpus has its own look)."""
    img = np.zeros((h, w, 3), np.uint8)
    if rng.random() < 0.5:   # room: wall, floor, furniture, posters
        wall = _jit(rng, [(225, 215, 190), (180, 200, 210), (200, 180, 190), (235, 235, 230),
                          (160, 170, 150)][rng.integers(5)], 15)
        img[:] = rgb(wall)
        fy = int(feet_y - rng.uniform(0.3, 1.2) * s)
        floor = _jit(rng, [(150, 110, 70), (120, 120, 125), (190, 170, 140), (90, 60, 50)][rng.integers(4)])
        img[max(fy, 0):] = rgb(floor)
        for x in range(0, w, max(3, int(rng.uniform(0.15, 0.4) * s))):
            cv2.line(img, (x, max(fy, 0)), (int(x + (x - w / 2) * 0.6), h), rgb(floor * 0.85), 1)
        for _ in range(rng.integers(1, 5)):
            x0, y0 = rng.uniform(-0.2, 1) * w, rng.uniform(0, 0.8) * fy
            pw, ph = rng.uniform(0.4, 1.5) * s, rng.uniform(0.4, 1.2) * s
            _rect(img, x0, y0, x0 + pw, y0 + ph, _jit(rng, (60, 60, 60), 80))
            _rect(img, x0 + 0.05 * pw, y0 + 0.05 * ph, x0 + 0.95 * pw, y0 + 0.95 * ph, _jit(rng, (140, 120, 110), 70))
        for _ in range(rng.integers(0, 3)):
            x0 = rng.uniform(-0.2, 1) * w
            fw, fh = rng.uniform(0.6, 1.6) * s, rng.uniform(0.5, 1.2) * s
            col = _jit(rng, (110, 80, 60), 40)
            _rect(img, x0, fy - fh + 0.3 * s, x0 + fw, fy + 0.3 * s, col)
            _rect(img, x0, fy - fh + 0.3 * s, x0 + fw, fy - fh + 0.4 * s, col * 0.7)
    else:                    # park: grass, trees, sky
        sky = _jit(rng, (150, 190, 235), 20)
        img[:] = rgb(sky)
        gy = int(feet_y - rng.uniform(0.5, 3.0) * s)
        img[max(gy, 0):] = rgb(_jit(rng, (90, 140, 70), 20))
        for _ in range(rng.integers(2, 6)):
            draw_tree(img, rng.uniform(0, w), gy + rng.uniform(0, 0.5) * s, s * rng.uniform(0.3, 0.8), rng)
    tex = smooth_noise(rng, h, w, max(4, int(0.5 * s)), 10.0) + fine_noise(rng, h, w, 4.0)
    return np.clip(img.astype(np.float32) + tex, 0, 255).astype(np.uint8)
