"""Drawing the synthetic world with OpenCV: a pinhole camera, shaded primitives, people,
held objects, street clutter, and the camera's imperfections (paper section III).

Geometry is 3-D (metres) until the last moment: a :class:`Camera` projects points to
pixels, bodies and objects become lists of :class:`Prim` (2-D capsules, discs, ellipses,
polygons with their depth), and :func:`draw_parts` paints them back to front with a
three-tone shading that follows the light direction, so limbs look like tubes and the
torso like a volume.  All drawing is anti-aliased and sub-pixel (cv2 ``shift``), and
deterministic for a given random generator.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from .body import Body, Look, cross, face_points, neckline_depth, unit

SHIFT = 4
SCALE = float(1 << SHIFT)


# ------------------------------------------------------------------------------ camera
@dataclass
class Camera:
    """Pinhole camera at height ``height`` m above the ground, looking along +z of the
    world (x right, y up, z away) and pitched down by ``pitch`` radians."""

    f: float
    cx: float
    cy: float
    height: float = 1.4
    pitch: float = 0.0
    pan: float = 0.0          # yaw of the camera (radians, > 0 turns to the right)

    @property
    def M(self) -> np.ndarray:
        """World -> camera rotation (3, 3): camera = M @ (world - (0, height, 0))."""
        c, s = np.cos(self.pan), np.sin(self.pan)
        pan = np.array([[c, 0, -s], [0, -1.0, 0], [s, 0, c]])
        cp, sp = np.cos(self.pitch), np.sin(self.pitch)
        pit = np.array([[1.0, 0, 0], [0, cp, -sp], [0, sp, cp]])
        return pit @ pan

    def to_cam(self, Pw: np.ndarray) -> np.ndarray:
        """World points (..., 3) -> camera coordinates (X right, Y down, Z forward)."""
        P = np.asarray(Pw, float) - np.array([0.0, self.height, 0.0])
        return P @ self.M.T

    def dir_to_cam(self, Dw: np.ndarray) -> np.ndarray:
        return np.asarray(Dw, float) @ self.M.T

    def project_cam(self, Pc: np.ndarray) -> np.ndarray:
        Pc = np.asarray(Pc, float)
        z = np.maximum(Pc[..., 2:3], 1e-3)
        return Pc[..., :2] * (self.f / z) + np.array([self.cx, self.cy])

    def project(self, Pw: np.ndarray) -> np.ndarray:
        return self.project_cam(self.to_cam(Pw))


@dataclass
class Placement:
    """Where a person stands (world, metres) and which way they face: ``yaw`` is the
    heading in world terms (0 = towards the camera, 90 = towards the image's left)."""

    pos: np.ndarray
    yaw_deg: float

    @property
    def R(self) -> np.ndarray:
        v = np.radians(self.yaw_deg)
        fwd = np.array([-np.sin(v), 0.0, -np.cos(v)])
        right = np.array([-np.cos(v), 0.0, np.sin(v)])
        return np.stack([right, [0.0, 1.0, 0.0], fwd], 1)

    def to_world(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(p, float) @ self.R.T + self.pos

    def dir_to_world(self, d: np.ndarray) -> np.ndarray:
        return np.asarray(d, float) @ self.R.T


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


def _c(col) -> tuple:
    if isinstance(col, np.ndarray):
        col = col.tolist()
    elif not isinstance(col, (list, tuple)):
        col = [col] * 3
    return tuple(int(255 if v > 255 else (0 if v < 0 else v)) for v in col)


def _ip(pts) -> np.ndarray:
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
            cv2.line(img, tuple(_ip(a)), tuple(_ip(b)), _c(dark), t, cv2.LINE_AA, SHIFT)
            o1 = n * p.r * 0.22
            cv2.line(img, tuple(_ip(a + o1)), tuple(_ip(b + o1)), _c(mid), max(1, int(round(t * 0.62))), cv2.LINE_AA,
                     SHIFT)
            o2 = n * p.r * 0.45
            cv2.line(img, tuple(_ip(a + o2)), tuple(_ip(b + o2)), _c(lite), max(1, int(round(t * 0.25))), cv2.LINE_AA,
                     SHIFT)
        else:
            cv2.line(img, tuple(_ip(a)), tuple(_ip(b)), _c(mid if p.shade else col), t, cv2.LINE_AA, SHIFT)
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
            cc = _c(cc)
            cv2.fillConvexPoly(img, _ip(q), cc, cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(_ip(aa)), int(round(ra * sc * SCALE)), cc, -1, cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(_ip(bb)), int(round(rb * sc * SCALE)), cc, -1, cv2.LINE_AA, SHIFT)
    elif p.kind == "disc":
        c = p.pts[0]
        r = max(p.r, 0.5)
        if p.shade and r >= 2:
            cv2.circle(img, tuple(_ip(c)), int(round(r * SCALE)), _c(dark), -1, cv2.LINE_AA, SHIFT)
            cv2.circle(img, tuple(_ip(c + light2d * r * 0.18)), int(round(r * 0.78 * SCALE)), _c(mid), -1, cv2.LINE_AA,
                       SHIFT)
            cv2.circle(img, tuple(_ip(c + light2d * r * 0.42)), int(round(r * 0.35 * SCALE)), _c(lite), -1, cv2.LINE_AA,
                       SHIFT)
        else:
            cv2.circle(img, tuple(_ip(c)), int(round(r * SCALE)), _c(mid if p.shade else col), -1, cv2.LINE_AA, SHIFT)
    elif p.kind == "ell":
        c = p.pts[0]
        a1, a2, ang = p.ax
        a1, a2 = max(a1, 0.5), max(a2, 0.5)
        if p.shade and min(a1, a2) >= 2:
            cv2.ellipse(img, tuple(_ip(c)), (int(a1 * SCALE), int(a2 * SCALE)), ang, 0, 360, _c(dark), -1, cv2.LINE_AA,
                        SHIFT)
            cv2.ellipse(img, tuple(_ip(c + light2d * min(a1, a2) * 0.18)),
                        (int(a1 * 0.8 * SCALE), int(a2 * 0.8 * SCALE)),
                        ang, 0, 360, _c(mid), -1, cv2.LINE_AA, SHIFT)
        else:
            cv2.ellipse(img, tuple(_ip(c)), (int(a1 * SCALE), int(a2 * SCALE)), ang, 0, 360,
                        _c(mid if p.shade else col), -1, cv2.LINE_AA, SHIFT)
    elif p.kind == "poly":
        pts = p.pts
        if len(pts) < 3:
            return
        if p.shade:
            cv2.fillConvexPoly(img, _ip(pts), _c(dark), cv2.LINE_AA, SHIFT)
            cen = pts.mean(0)
            size = np.sqrt(max(cv2.contourArea(pts.astype(np.float32)), 1.0))
            steps = ((0.88, 0.04, 0.0), (0.72, 0.08, 0.15), (0.55, 0.12, 0.3), (0.38, 0.16, 0.45)) if p.shade > 1 \
                else ((0.8, 0.07, 0.0),)
            for sc, off, mix in steps:
                inner = cen + (pts - cen) * sc + light2d * size * off
                cv2.fillConvexPoly(img, _ip(inner), _c(mid * (1 - mix) + lite * mix), cv2.LINE_AA, SHIFT)
        else:
            cv2.fillConvexPoly(img, _ip(pts), _c(col), cv2.LINE_AA, SHIFT)
    elif p.kind == "line":
        t = max(1, int(round(p.r)))
        cv2.polylines(img, [_ip(p.pts)], False, _c(col), t, cv2.LINE_AA, SHIFT)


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


# ---------------------------------------------------------------------------- bodies
_SPHERE = None


def _sphere_dirs() -> np.ndarray:
    global _SPHERE
    if _SPHERE is None:
        n = 160
        i = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * i / n)
        th = np.pi * (1 + 5 ** 0.5) * i
        _SPHERE = np.stack([np.cos(th) * np.sin(phi), np.cos(phi), np.sin(th) * np.sin(phi)], 1)
    return _SPHERE


class PersonView:
    """A posed person seen by a camera: 3-D points in camera coordinates and helpers to
    turn body parts into primitives."""

    def __init__(self, body: Body, look: Look, sk: dict, place: Placement, cam: Camera):
        self.b, self.look, self.sk, self.place, self.cam = body, look, sk, place, cam
        M = cam.M
        # person -> camera: camera = Rpc @ p + tpc
        self.Rpc = M @ place.R
        self.tpc = M @ (np.asarray(place.pos, float) - np.array([0.0, cam.height, 0.0]))

    def c(self, p_person: np.ndarray) -> np.ndarray:
        return np.asarray(p_person, float) @ self.Rpc.T + self.tpc

    def px(self, p_person: np.ndarray) -> tuple[np.ndarray, float]:
        pc = self.c(p_person)
        return self.cam.project_cam(pc), float(pc[..., 2].mean()) if pc.ndim > 1 else float(pc[2])

    def rpx(self, r_m: float, z: float) -> float:
        return self.cam.f * r_m / max(z, 1e-3)

    def cap(self, a, b, r_m, col, tag, shade=1, bias=0.0) -> Part:
        pa, pb = self.c(a), self.c(b)
        z = 0.5 * (pa[2] + pb[2])
        pts = self.cam.project_cam(np.stack([pa, pb]))
        return Part(z, [Prim("cap", pts, np.asarray(col, float), r=self.rpx(r_m, z), shade=shade)], tag, bias)

    def tcap(self, a, b, ra_m, rb_m, col, tag, shade=1, bias=0.0) -> Part:
        """A tapered limb from ``a`` (radius ra) to ``b`` (radius rb), metres."""
        pa, pb = self.c(a), self.c(b)
        z = 0.5 * (pa[2] + pb[2])
        pts = self.cam.project_cam(np.stack([pa, pb]))
        return Part(z, [Prim("tcap", pts, np.asarray(col, float), r=self.rpx(ra_m, pa[2]),
                             ax=(self.rpx(rb_m, pb[2]), 0.0, 0.0),
                             shade=shade)], tag, bias)

    def hull(self, pts3, col, tag, shade=1, bias=0.0) -> Part:
        pc = self.c(np.asarray(pts3))
        z = float(pc[:, 2].mean())
        p2 = self.cam.project_cam(pc).astype(np.float32)
        h = cv2.convexHull(p2).reshape(-1, 2).astype(float)
        return Part(z, [Prim("poly", h, np.asarray(col, float), shade=shade)], tag, bias)

    def ring(self, centre, half_w, half_d, R, n=10) -> np.ndarray:
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        loc = np.stack([half_w * np.cos(a), np.zeros(n), half_d * np.sin(a)], 1)
        return centre + loc @ R.T

    def facing(self, n_person: np.ndarray, p_person: np.ndarray) -> float:
        """Cosine between a person-frame normal and the direction to the camera."""
        pc = self.c(p_person)
        nc = self.Rpc @ n_person
        return float(np.dot(unit(nc), -unit(pc)))


def body_parts(v: PersonView, detail: float = 1.0) -> list:
    """Primitives of a clothed body with a face (no held objects)."""
    b, L, sk = v.b, v.look, v.sk
    parts: list = []
    Rt, Rp = sk["R_torso"], sk["R_pelvis"]
    top = L.top
    skin = L.skin
    # legs
    for s in ("r", "l"):
        shin_col = skin if L.bottom_style == "shorts" else L.bottom
        loose = 1.12 if L.bottom_style == "trousers" else 1.0
        parts.append(v.tcap(sk[f"hip_{s}"], sk[f"knee_{s}"], b.thigh_r * 1.2 * loose, b.shin_r * 1.1 * loose, L.bottom,
                            f"leg_{s}"))
        if L.bottom_style == "shorts":
            parts.append(v.tcap(sk[f"knee_{s}"], sk[f"ankle_{s}"], b.shin_r * 0.95, b.shin_r * 0.62, shin_col,
                                f"leg_{s}"))
        else:
            parts.append(v.tcap(sk[f"knee_{s}"], sk[f"ankle_{s}"], b.shin_r * 1.1 * loose, b.shin_r * 0.85 * loose,
                                shin_col, f"leg_{s}"))
        parts.append(v.cap(sk[f"ankle_{s}"], sk[f"toe_{s}"], 0.9 * b.shin_r, L.shoes, f"leg_{s}"))
    # pelvis / skirt
    pel = sk["pelvis"]
    ring_h = v.ring(pel + Rp @ np.array([0, 0.02 * b.height, 0]), b.hip_w, 0.75 * b.waist_d + 0.01, Rp)
    ring_w = v.ring(sk["waist"], b.waist_w, b.waist_d, Rt)
    if L.bottom_style == "skirt":
        kn = 0.5 * (sk["knee_r"] + sk["knee_l"]) + np.array([0, 0.06 * b.height, 0])
        ring_k = v.ring(kn, b.hip_w * 1.35, b.waist_d * 1.3, Rp)
        parts.append(v.hull(np.concatenate([ring_w, ring_k]), L.bottom, "pelvis", shade=2))
    else:
        thighs = np.stack([sk["hip_r"] + 0.35 * (sk["knee_r"] - sk["hip_r"]),
                           sk["hip_l"] + 0.35 * (sk["knee_l"] - sk["hip_l"])])
        parts.append(v.hull(np.concatenate([ring_w, ring_h, thighs]), L.bottom, "pelvis", shade=2))
    # torso
    neck = sk["neck"]
    ring_s = v.ring(neck + Rt @ np.array([0, -0.02 * b.height, -0.1 * b.chest_d]), b.shoulder_half * 1.08,
                    b.chest_d * 0.8, Rt)
    ring_c = v.ring(sk["chest"], b.chest_w, b.chest_d, Rt)
    ring_w2 = v.ring(sk["waist"] - Rt @ np.array([0, 0.02 * b.height, 0]), b.waist_w * 1.02, b.waist_d * 1.02, Rt)
    torso = v.hull(np.concatenate([ring_s, ring_c, ring_w2]), top, "torso", shade=2)
    parts.append(torso)
    front = v.facing(Rt @ np.array([0, 0, 1.0]), sk["chest"])
    if L.inner is not None and front > 0.25:
        strip = []
        for hgt, wdt, c in ((0.96, 0.22, neck), (0.5, 0.2, sk["chest"]), (0.0, 0.18, sk["waist"])):
            base = c + Rt @ np.array([0, 0, b.chest_d * 0.95 if hgt else b.waist_d * 0.95])
            strip += [base + Rt @ np.array([wdt * b.chest_w, 0, 0]), base - Rt @ np.array([wdt * b.chest_w, 0, 0])]
        pp = v.hull(np.array(strip), L.inner, "torso_front", shade=0)
        pp.depth = torso.depth - 0.001
        pp.prims[0].occludes = False
        parts.append(pp)
    # a neckline: most tops are cut lower in front than at the back, so a patch of skin
    # under the chin tells a person's front from their back (as the face does) even where
    # the face is a few pixels; an open jacket shows its inner shirt instead (above)
    neck_cut = neckline_depth(L)
    if L.inner is None and neck_cut > 0 and front > 0.25:
        half = (0.45 + 0.25 * neck_cut) * b.neck_r
        pts = [neck + Rt @ np.array([sx * half, 0.01 * b.height, 0.55 * b.chest_d]) for sx in (-1, 1)]
        pts.append(neck + Rt @ np.array([0.0, -neck_cut * 0.075 * b.height, 0.97 * b.chest_d]))
        pts += [neck + Rt @ np.array([sx * 0.6 * half, -0.5 * neck_cut * 0.075 * b.height,
                                      0.9 * b.chest_d]) for sx in (-1, 1)]
        nl = v.hull(np.array(pts), skin, "torso_neckline", shade=0)
        nl.depth = torso.depth - 0.001
        nl.prims[0].occludes = False
        parts.append(nl)
    if L.stripe is not None:
        h0, h1 = (sk["chest"] - Rt @ np.array([0, 0.015 * b.height, 0]),
                  sk["chest"] + Rt @ np.array([0, 0.015 * b.height, 0]))
        band = np.concatenate([v.ring(h0, b.chest_w * 1.01, b.chest_d * 1.01, Rt),
                               v.ring(h1, b.chest_w * 1.01, b.chest_d * 1.01, Rt)])
        pc = v.c(band)
        vis = pc[:, 2] <= np.median(pc[:, 2]) + 1e-9
        if vis.sum() >= 3:
            p2 = v.cam.project_cam(pc[vis]).astype(np.float32)
            h = cv2.convexHull(p2).reshape(-1, 2).astype(float)
            parts.append(Part(torso.depth - 0.002, [Prim("poly", h, L.stripe, shade=0, occludes=False)],
                              "torso_stripe"))
    if L.backpack is not None:
        bk = sk["chest"] + Rt @ np.array([0, -0.03 * b.height, -b.chest_d - 0.07])
        corners = [bk + Rt @ np.array([sx * 0.15, sy * 0.2, sz * 0.07])
                   for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        parts.append(v.hull(np.array(corners), L.backpack, "backpack", shade=2))
        if front > 0.2:
            # its straps run over the shoulders and down the chest
            for sx in (-1, 1):
                a = neck + Rt @ np.array([sx * 0.55 * b.shoulder_half, 0.0, 0.6 * b.chest_d])
                c_ = sk["chest"] + Rt @ np.array([sx * 0.6 * b.chest_w, -0.02 * b.height, 0.98 * b.chest_d])
                st_ = v.cap(a, c_, 0.022, L.backpack * 0.8, "backpack_strap")
                st_.depth = torso.depth - 0.0015
                for pr in st_.prims:
                    pr.occludes = False
                parts.append(st_)
    # arms
    for s in ("r", "l"):
        sh, el, wr, pa, fi = sk[f"shoulder_{s}"], sk[f"elbow_{s}"], sk[f"wrist_{s}"], sk[f"palm_{s}"], sk[f"finger_{s}"]
        parts.append(v.tcap(sh, el, b.arm_r * 1.08, b.arm_r * 0.86, top, f"arm_{s}_upper"))
        fore = skin if L.sleeves == "short" else top
        if L.sleeves == "short":
            mid = sh + 0.45 * (el - sh)
            parts.append(v.cap(sh, mid, b.arm_r * 1.1, top, f"arm_{s}_sleeve", bias=-0.005))
            parts[-2].prims[0].col = skin
        if L.sleeves == "short":
            parts.append(v.tcap(el, wr, b.forearm_r * 1.05, b.forearm_r * 0.7, fore, f"arm_{s}_fore"))
        else:
            parts.append(v.tcap(el, wr, b.forearm_r * 1.1, b.forearm_r * 0.95, fore, f"arm_{s}_fore"))
        hp = v.cap(wr, fi, b.hand_r * 0.8, skin, f"hand_{s}")
        pc = v.c(pa)
        hp.prims.append(Prim("disc", v.cam.project_cam(pc)[None], skin, r=v.rpx(b.hand_r, pc[2])))
        parts.append(hp)
    # neck and head
    pivot = neck + Rt @ np.array([0, b.neck_len, -0.1 * b.head_r])
    neck_part = v.cap(neck, pivot, b.neck_r, skin, "neck")
    head = head_parts(v, detail)
    # the head hides the top of the neck from every side; seen from behind, so does the
    # back of the collar (without this the neck is painted over the back of the head and
    # reads as a face)
    neck_part.depth = max(neck_part.depth, head[0].depth + 0.002)
    if front < 0:
        neck_part.depth = max(neck_part.depth, torso.depth + 0.001)
    parts.append(neck_part)
    parts.extend(head)
    return parts


def head_parts(v: PersonView, detail: float = 1.0) -> list:
    b, L, sk = v.b, v.look, v.sk
    Rh = sk["R_head"]
    hc = v.c(sk["head"])
    z = float(hc[2])
    r = v.rpx(b.head_r, z)
    c2 = v.cam.project_cam(hc)
    upc = v.Rpc @ (Rh @ np.array([0, 1.0, 0]))
    ang = float(np.degrees(np.arctan2(upc[0], -upc[1])))
    hair_col = L.hair if L.hair_style != "bald" else L.skin
    prims = [Prim("ell", c2[None], hair_col, ax=(r, 1.1 * r, ang), shade=1)]
    dirs = _sphere_dirs()
    zmin, hairline = {"long": (0.25, 0.45), "bun": (0.05, 0.5), "short": (-0.05, 0.58),
                      "bald": (-1.1, 0.95)}[L.hair_style]
    scale = np.array([1.0, 1.1, 1.0])
    face = dirs[(dirs[:, 2] > zmin) & (dirs[:, 1] < hairline) & (dirs[:, 1] > -0.98)]
    fp = sk["head"] + (face * scale * b.head_r) @ Rh.T
    fc = v.c(fp)
    nrm = (v.Rpc @ (Rh @ face.T)).T
    vis = np.sum(nrm * -fc / np.linalg.norm(fc, axis=1, keepdims=True), 1) > 0.0
    # the silhouette ring (normals perpendicular to view) bounds the visible face
    if vis.sum() >= 3:
        p2 = v.cam.project_cam(fc[vis])
        # pull silhouette points onto the head ellipse outline
        h = cv2.convexHull(p2.astype(np.float32)).reshape(-1, 2).astype(float)
        prims.append(Prim("poly", h, L.skin, shade=1 if r > 3 else 0))
    if L.hat is not None:
        cap = dirs[dirs[:, 1] > 0.3]
        cp = v.c(sk["head"] + (cap * scale * b.head_r * 1.04) @ Rh.T)
        n2 = (v.Rpc @ (Rh @ cap.T)).T
        vv = np.sum(n2 * -cp / np.linalg.norm(cp, axis=1, keepdims=True), 1) > -0.05
        if vv.sum() >= 3:
            h = cv2.convexHull(v.cam.project_cam(cp[vv]).astype(np.float32)).reshape(-1, 2).astype(float)
            prims.append(Prim("poly", h, L.hat, shade=1))
        brim = [sk["head"] + Rh @ (np.array([x, 0.32, zz]) * b.head_r)
                for x, zz in ((-0.8, 0.6), (0.8, 0.6), (0.7, 1.55), (-0.7, 1.55))]
        prims.append(Prim("poly", cv2.convexHull(v.cam.project_cam(v.c(np.array(brim))).astype(np.float32))
                          .reshape(-1, 2).astype(float), L.hat * 0.8, shade=0))
    if L.hair_style == "bun":
        bp = v.c(sk["head"] + Rh @ (np.array([0, 0.75, -0.75]) * b.head_r))
        prims.insert(0, Prim("disc", v.cam.project_cam(bp)[None], L.hair, r=0.45 * r))
    parts = [Part(z, prims, "head")]
    if L.hair_style == "long":
        top = sk["head"] + Rh @ (np.array([0, 0.2, -0.55]) * b.head_r)
        low = sk["neck"] + sk["R_torso"] @ np.array([0, -0.02 * b.height, -0.07])
        hp = v.cap(top, low, 0.85 * b.head_r, L.hair, "hair")
        parts.append(hp)
    # face features
    if r >= 2.2 * detail ** -1 and vis.any():
        fpts = face_points(b)
        feats = []
        for name in ("ear_r", "ear_l", "eye_r", "eye_l", "brow_r", "brow_l", "nose", "mouth"):
            loc = fpts[name]
            pw = sk["head"] + Rh @ (loc * scale)
            pc = v.c(pw)
            nc = v.Rpc @ (Rh @ unit(loc))
            cosv = float(np.dot(unit(nc), -unit(pc)))
            if cosv < (0.05 if name.startswith("ear") else 0.12):
                continue
            q = v.cam.project_cam(pc)[None]
            if name.startswith("ear"):
                if L.hair_style == "long":
                    continue
                feats.append(Prim("ell", q, L.skin * 0.9, ax=(0.18 * r, 0.3 * r, ang), shade=0))
            elif name.startswith("eye"):
                if r > 9:
                    feats.append(Prim("ell", q, (235, 235, 230), ax=(0.16 * r * max(cosv, 0.3), 0.08 * r, ang),
                                      shade=0))
                feats.append(Prim("disc", q, (25, 20, 20), r=max(0.07 * r, 0.55), shade=0))
            elif name.startswith("brow"):
                if r > 6:
                    d = v.cam.project_cam(v.c(pw + Rh @ np.array([0.12 * b.head_r, 0, 0]))) - q[0]
                    feats.append(Prim("line", np.stack([q[0] - d, q[0] + d]), L.hair * 0.8, r=max(1, 0.05 * r), shade=0,
                                      occludes=False))
            elif name == "nose":
                feats.append(Prim("disc", q, L.skin * 0.78, r=max(0.07 * r, 0.5), shade=0))
            elif name == "mouth":
                d = v.cam.project_cam(v.c(pw + Rh @ np.array([0.16 * b.head_r, 0, 0]))) - q[0]
                feats.append(Prim("line", np.stack([q[0] - d, q[0] + d]), (120, 50, 50), r=max(1, 0.06 * r), shade=0,
                                  occludes=False))
        for f_ in feats:
            f_.occludes = False
        parts[0].prims.extend(feats)
    return parts


# --------------------------------------------------------------------------- objects
def box_corners(c, u, w, n, lu, lw, ln) -> np.ndarray:
    """8 corners of a box centred at ``c`` with unit axes u, w, n and full sizes."""
    return np.array([c + su * lu / 2 * u + sw * lw / 2 * w + sn * ln / 2 * n
                     for su in (-1, 1) for sw in (-1, 1) for sn in (-1, 1)])


def object_parts(v: PersonView, obj: dict, tag: str) -> list:
    """Primitives of one held object.  ``obj`` holds its kind and 3-D geometry (person
    frame): see :func:`pedphone_lib.data.synthetic.place_object`."""
    kind = obj["kind"]
    if kind == "cellphone":
        c, u, w, n = obj["c"], obj["u"], obj["w"], obj["n"]
        L, W, T = obj["size"]
        corners = box_corners(c, u, w, n, L, W, T)
        base = v.hull(corners, obj["case"], tag, shade=0)
        cos = v.facing(n, c)
        prims = base.prims
        if cos > 0.05:
            fc = c + n * T / 2
            scr = [fc + su * 0.44 * L * u + sw * 0.4 * W * w for su, sw in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
            p2 = v.cam.project_cam(v.c(np.array(scr)))
            lit = (np.asarray(obj["screen"], float) * (0.6 + 0.4 * cos) if obj.get("on", True)
                   else np.array([18, 20, 26.0]))
            prims.append(Prim("poly", p2, lit, shade=0, occludes=False))
            if obj.get("on", True) and v.rpx(L, base.depth) > 14:
                for k in range(3):
                    y0 = -0.3 + 0.22 * k
                    bar = [fc + (y0 + d1) * L * u + sw * 0.3 * W * w
                           for d1, sw in ((0, -1), (0, 1), (0.08, 1), (0.08, -1))]
                    prims.append(Prim("poly", v.cam.project_cam(v.c(np.array(bar))), obj["screen"] * 0.55, shade=0,
                                      occludes=False))
        return [base]
    if kind == "drink":
        c, a = obj["c"], obj["axis"]
        r, h = obj["r"], obj["h"]
        perp1 = unit(cross(a, [0.3, 0.1, 1.0]))
        perp2 = cross(a, perp1)
        t = np.linspace(0, 2 * np.pi, 14, endpoint=False)
        ring = np.cos(t)[:, None] * perp1 + np.sin(t)[:, None] * perp2
        topc, botc = c + a * h / 2, c - a * h / 2
        pts = np.concatenate([topc + r * ring, botc + 0.8 * r * ring])
        part = v.hull(pts, obj["col"], tag, shade=2)
        pc = v.c(topc + r * ring)
        p2 = v.cam.project_cam(pc)
        if v.facing(a, topc) > 0.1:
            part.prims.append(Prim("poly", cv2.convexHull(p2.astype(np.float32)).reshape(-1, 2).astype(float),
                                   obj["lid"], shade=0, occludes=False))
        if obj.get("sleeve") is not None:
            band = np.concatenate([c + a * 0.05 * h + 0.93 * r * ring, c - a * 0.3 * h + 0.88 * r * ring])
            bc = v.c(band)
            keep = bc[:, 2] <= np.median(bc[:, 2]) + 1e-9
            if keep.sum() >= 3:
                part.prims.append(Prim("poly", cv2.convexHull(v.cam.project_cam(bc[keep]).astype(np.float32))
                                       .reshape(-1, 2).astype(float),
                                       obj["sleeve"], shade=0, occludes=False))
        return [part]
    if kind == "bag":
        hand, c, u, w, n = obj["hand"], obj["c"], obj["u"], obj["w"], obj["n"]
        L, W, T = obj["size"]
        corners = box_corners(c, u, w, n, L, W, T)
        part = v.hull(corners, obj["col"], tag, shade=2)
        topl, topr = c + u * L / 2 - w * W * 0.25, c + u * L / 2 + w * W * 0.25
        hp = v.cam.project_cam(v.c(np.stack([topl, hand, topr])))
        part.prims.insert(0, Prim("line", hp, obj["col"] * 0.6, r=max(1.0, v.rpx(0.012, part.depth)), shade=0,
                                  occludes=False))
        if obj.get("logo") is not None and v.rpx(W, part.depth) > 12:
            face_n = n if v.facing(n, c) > 0 else -n
            fc = c + face_n * T / 2
            lg = [fc + su * 0.15 * L * u + sw * 0.2 * W * w for su, sw in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
            part.prims.append(Prim("poly", v.cam.project_cam(v.c(np.array(lg))), obj["logo"], shade=0, occludes=False))
        return [part]
    if kind == "food":
        c, u, w, n = obj["c"], obj["u"], obj["w"], obj["n"]
        L, W, T = obj["size"]
        sub = obj["sub"]
        if sub == "sandwich":
            part = v.hull(box_corners(c, u, w, n, L, W, T), obj["col"], tag, shade=2)
            mid = box_corners(c, u, w, n, L * 1.02, W * 1.02, T * 0.3)
            part.prims.append(Prim("poly", cv2.convexHull(v.cam.project_cam(v.c(mid)).astype(np.float32))
                                   .reshape(-1, 2).astype(float),
                                   obj["col2"], shade=0))
            return [part]
        pc = v.c(c)
        r = v.rpx(0.5 * L, pc[2])
        prims = [Prim("disc", v.cam.project_cam(pc)[None], obj["col"], r=r, shade=1)]
        if sub == "cone":
            tip = v.cam.project_cam(v.c(c - u * L * 1.4))
            q = v.cam.project_cam(pc)
            d = unit(tip - q) if np.linalg.norm(tip - q) > 1e-6 else np.array([0, 1.0])
            perp = np.array([-d[1], d[0]])
            prims.insert(0, Prim("poly", np.array([q + perp * r, q - perp * r, tip]), obj["col2"], shade=0))
        else:
            prims.append(Prim("disc", v.cam.project_cam(pc)[None] + [0, r * 0.1], obj["col2"], r=0.3 * r, shade=0,
                              occludes=False))
        return [Part(float(pc[2]), prims, tag)]
    if kind == "other":
        sub = obj["sub"]
        if sub == "umbrella":
            return [v.cap(obj["a"], obj["b"], obj["r"], obj["col"], tag)]
        c, u, w, n = obj["c"], obj["u"], obj["w"], obj["n"]
        L, W, T = obj["size"]
        part = v.hull(box_corners(c, u, w, n, L, W, T), obj["col"], tag, shade=1)
        if obj.get("col2") is not None and v.facing(n, c) > 0.1:
            fc = c + n * T / 2
            lg = [fc + su * 0.35 * L * u + sw * 0.35 * W * w for su, sw in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
            part.prims.append(Prim("poly", v.cam.project_cam(v.c(np.array(lg))), obj["col2"], shade=0, occludes=False))
        return [part]
    raise ValueError(f"unknown object kind {kind!r}")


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
    cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), _c(col), -1)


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
    cv2.rectangle(img, (int(x), int(body_top)), (int(x + L), int(ground_y - wr * 0.6)), _c(col), -1, cv2.LINE_AA)
    cab = np.array([[x + 0.22 * L, body_top], [x + 0.32 * L, ground_y - H], [x + 0.72 * L, ground_y - H],
                    [x + 0.85 * L, body_top]])
    cv2.fillConvexPoly(img, _ip(cab), _c(col * 0.95), cv2.LINE_AA, SHIFT)
    win = cab.copy()
    win[:, 1] = np.where(win[:, 1] < body_top - 1, win[:, 1] + 0.08 * s, win[:, 1] - 0.03 * s)
    win[0, 0] += 0.06 * s
    win[3, 0] -= 0.06 * s
    cv2.fillConvexPoly(img, _ip(win), _c((40 + rng.uniform(0, 60),) * 3), cv2.LINE_AA, SHIFT)
    cv2.line(img, (int(x + 0.55 * L), int(ground_y - H)), (int(x + 0.55 * L), int(body_top)), _c(col * 0.9),
             max(1, int(0.05 * s)))
    for wx in (x + 0.18 * L, x + 0.8 * L):
        cv2.circle(img, (int(wx), int(ground_y - wr)), int(wr), (20, 20, 22), -1, cv2.LINE_AA)
        cv2.circle(img, (int(wx), int(ground_y - wr)), max(1, int(wr * 0.5)), (140, 140, 140), -1, cv2.LINE_AA)
    lx = x + (L - 0.1 * s if facing_right else 0.1 * s)
    cv2.circle(img, (int(lx), int(body_top + 0.2 * s)), max(1, int(0.08 * s)), (240, 230, 190), -1)
    # bonnet highlight
    cv2.line(img, (int(x + 0.05 * L), int(body_top + 0.08 * s)), (int(x + 0.95 * L), int(body_top + 0.08 * s)),
             _c(np.minimum(col * 1.3 + 20, 255)), max(1, int(0.04 * s)))


def draw_tree(img, x, ground_y, s, rng):
    th = rng.uniform(2.5, 4.5) * s
    cv2.line(img, (int(x), int(ground_y)), (int(x), int(ground_y - th)), _c(_jit(rng, (80, 60, 45))),
             max(1, int(0.22 * s)))
    g = _jit(rng, (70, 110, 60), 20)
    for _ in range(9):
        cx = x + rng.normal(0, 0.9 * s)
        cy = ground_y - th - rng.normal(0.6, 0.7) * s
        cv2.circle(img, (int(cx), int(cy)), max(2, int(rng.uniform(0.6, 1.3) * s)), _c(g * rng.uniform(0.7, 1.2)), -1,
                   cv2.LINE_AA)


def draw_pole(img, x, ground_y, s, rng):
    h = rng.uniform(3, 5) * s
    col = _jit(rng, (80, 85, 90) if rng.random() < 0.7 else (180, 170, 60))
    cv2.line(img, (int(x), int(ground_y)), (int(x), int(ground_y - h)), _c(col), max(1, int(0.12 * s)), cv2.LINE_AA)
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
            cv2.line(img, (int(gx), int(sy + 0.7 * s)), (int(gx + gw_ * 0.6), int(y1)), _c(np.minimum(g + 50, 255)),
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
                cv2.line(img, (int(x), int(y + win_h)), (int(x + win_w), int(y)), _c(np.minimum(g + 40, 255)),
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
    img[y0:] = _c(col)
    # perspective tile lines: spacing grows towards the bottom
    y = float(y0) + 1.0
    step = max(1.5, 0.05 * s)
    line_col = _c(col * 0.82)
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
        cv2.line(img, (0, ky), (w, ky), _c(_jit(rng, (190, 188, 180))), max(1, int(0.12 * s)))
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
    img[:] = _c(sky)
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
        img[:] = _c(wall)
        fy = int(feet_y - rng.uniform(0.3, 1.2) * s)
        floor = _jit(rng, [(150, 110, 70), (120, 120, 125), (190, 170, 140), (90, 60, 50)][rng.integers(4)])
        img[max(fy, 0):] = _c(floor)
        for x in range(0, w, max(3, int(rng.uniform(0.15, 0.4) * s))):
            cv2.line(img, (x, max(fy, 0)), (int(x + (x - w / 2) * 0.6), h), _c(floor * 0.85), 1)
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
        img[:] = _c(sky)
        gy = int(feet_y - rng.uniform(0.5, 3.0) * s)
        img[max(gy, 0):] = _c(_jit(rng, (90, 140, 70), 20))
        for _ in range(rng.integers(2, 6)):
            draw_tree(img, rng.uniform(0, w), gy + rng.uniform(0, 0.5) * s, s * rng.uniform(0.3, 0.8), rng)
    tex = smooth_noise(rng, h, w, max(4, int(0.5 * s)), 10.0) + fine_noise(rng, h, w, 4.0)
    return np.clip(img.astype(np.float32) + tex, 0, 255).astype(np.uint8)


# ------------------------------------------------------------------ camera effects
def shadow_band(img: np.ndarray, rng: np.random.Generator, strength: float) -> None:
    """A cast shadow (building edge) over part of the image, in place."""
    h, w = img.shape[:2]
    x0, x1 = rng.uniform(-0.5, 1.5) * w, rng.uniform(-0.5, 1.5) * w
    poly = np.array([[x0, -10], [x1, h + 10], [x1 + 3 * w, h + 10], [x0 + 3 * w, -10]]) if rng.random() < 0.5 else \
        np.array([[x0, -10], [x1, h + 10], [x1 - 3 * w, h + 10], [x0 - 3 * w, -10]])
    mask = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(mask, _ip(poly), 255, cv2.LINE_AA, SHIFT)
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
