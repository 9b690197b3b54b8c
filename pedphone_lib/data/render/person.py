"""A person as primitives: the body and head seen from the camera, and the objects held."""
from __future__ import annotations

import cv2
import numpy as np

from ..body import Body, Look, cross, face_points, neckline_depth, unit
from .camera import Camera, Placement
from .raster import Part, Prim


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
