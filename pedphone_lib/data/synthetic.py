"""The synthetic corpora (paper section III): street pedestrians with phones, sequences,
and the two pre-training stand-ins.

``generate_all(profile, seed)`` writes four dataset folders (format: ``data/README.md``)
under :func:`pedphone_lib.paths.dataset_dir`:

- ``singles/``: cropped street pedestrians (1,586 at paper scale), activity 0 none /
  1 texting / 2 phone call in street-like proportions, stratified 75/25 train/test split;
- ``sequences/``: 7 walkers (3 train, 4 test) of ~300 frames at 30 Hz whose activity
  changes over time, seen from different directions, per-frame labels;
- ``pose_pretrain/``: differently distributed people (other poses, rooms and parks,
  other scales and cameras) with joints, standing in for MPII;
- ``gaze_pretrain/``: small scenes of people looking at things, with gaze targets,
  standing in for GazeFollow.

Every item is rendered from its own random generator seeded by ``(seed, corpus, index)``,
so generation runs in parallel processes and the same seed gives the same bytes.

One module, past 500 lines, because it is one concept: the plan of each corpus (who is drawn
doing what, where, from which camera) and the loop that renders and writes it; the drawing
itself lives in :mod:`.render`, the bodies in :mod:`.body`, the scenarios in :mod:`.scenarios`.
"""
from __future__ import annotations

import json
import os
import time
from functools import lru_cache
from pathlib import Path

import cv2
import multiprocessing as mp
import numpy as np

from .. import paths, profiles
from ..constants import ACTIVITIES
from ..io import check_output_dir
from ..keys import json_key
from .body import ArmFK, ArmIK, FWD, UP, landmark, sample_body, sample_look, skeleton, unit
from .gait import gait_pose, sample_gait
from .render import (Camera, PersonView, Placement, Prim, body_parts, box_corners, camera_effects, draw_car, draw_parts,
                     draw_prim, indoor_background, object_parts, parts_extent, shadow_band, shift_parts,
                     street_background, visibility)
from .scenarios import (CARRY_P, NONE_VARIANTS, Person, _pick, held_object, look_ahead_point, make_person, object_names,
                        phone_object)
from .schema import DatasetWriter, encode_image, load_dataset, make_record

GENERATOR_VERSION = "1.3"
CORPORA = ("singles", "sequences", "pose_pretrain", "gaze_pretrain")
_CORPUS_CODE = {"singles": 1, "sequences": 2, "pose_pretrain": 3, "gaze_pretrain": 4, "plan": 9}

SETTINGS = profiles.by_profile("data")

# Four vehicle-mounted cameras (the paper's four GoPros), each with its own look.
CAMERAS = (
    {"height": 1.35, "pitch_deg": 3.0, "tint": (1.02, 1.0, 0.97), "noise": 2.5},
    {"height": 1.45, "pitch_deg": 5.0, "tint": (0.98, 1.0, 1.04), "noise": 3.5},
    {"height": 1.25, "pitch_deg": 2.0, "tint": (1.0, 1.01, 1.0), "noise": 3.0},
    {"height": 1.40, "pitch_deg": 4.0, "tint": (1.04, 1.0, 0.95), "noise": 4.0},
)


def item_rng(seed: int, corpus: str, index: int) -> np.random.Generator:
    """The generator of one item, from (seed, corpus, index) alone."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), _CORPUS_CODE[corpus], int(index)]))


def settings_hash(settings: dict) -> str:
    # the scenario weights are part of what a corpus is: a changed mix regenerates it
    return json_key({"version": GENERATOR_VERSION, "settings": settings, "none_variants": NONE_VARIANTS,
                     "carry": CARRY_P})


# ------------------------------------------------------------------------ illumination
def sample_light(rng: np.random.Generator) -> dict:
    kind = str(rng.choice(["sunny", "overcast", "evening"], p=[0.45, 0.35, 0.2]))
    ang = rng.uniform(-2.6, -0.5)
    light2d = np.array([np.cos(ang), np.sin(ang)])
    if kind == "sunny":
        return {"kind": kind, "light2d": light2d, "amb": rng.uniform(0.5, 0.62), "gain": rng.uniform(1.0, 1.15),
                "gamma": rng.uniform(0.85, 1.05), "tint": (1.03, 1.0, 0.95), "shadow": rng.random() < 0.4}
    if kind == "overcast":
        return {"kind": kind, "light2d": light2d, "amb": rng.uniform(0.68, 0.8), "gain": rng.uniform(0.85, 1.0),
                "gamma": rng.uniform(0.95, 1.15), "tint": (0.97, 1.0, 1.04), "shadow": False}
    return {"kind": kind, "light2d": light2d, "amb": rng.uniform(0.55, 0.7), "gain": rng.uniform(0.6, 0.85),
            "gamma": rng.uniform(1.0, 1.3), "tint": (1.1, 0.98, 0.85), "shadow": False}


# -------------------------------------------------------------------------- people
def person_parts(p: Person, place: Placement, cam: Camera, detail: float = 1.0) -> tuple[list, PersonView]:
    v = PersonView(p.body, p.look, p.sk, place, cam)
    parts = body_parts(v, detail)
    for h, o in enumerate(p.objects):
        if o is None or o.get("shared"):
            continue
        parts.extend(object_parts(v, o, f"obj_{'rl'[h]}"))
    return parts, v


JOINT_KEYS = ("head", "neck", "shoulder_r", "elbow_r", "wrist_r", "shoulder_l", "elbow_l", "wrist_l")
_EXCLUDE = {
    "head": ("head", "hair", "neck"), "neck": ("neck", "torso", "head"),
    "shoulder_r": ("arm_r",), "shoulder_l": ("arm_l",),
    "elbow_r": ("arm_r",), "elbow_l": ("arm_l",),
    "wrist_r": ("arm_r_fore", "hand_r"), "wrist_l": ("arm_l_fore", "hand_l"),
    "palm_r": ("hand_r", "obj_r", "arm_r_fore"), "palm_l": ("hand_l", "obj_l", "arm_l_fore"),
}


def annotate(p: Person, v: PersonView, parts: list, occ_mask: np.ndarray | None = None):
    """Joints (8, 2), joint visibility (8,), hands (2, 2), hand visibility (2,)."""
    def one(key):
        pc = v.c(p.sk[key])
        xy = v.cam.project_cam(pc)
        vis = visibility(xy, float(pc[2]), parts, _EXCLUDE[key])
        if occ_mask is not None:
            xi, yi = int(round(xy[0])), int(round(xy[1]))
            if 0 <= yi < occ_mask.shape[0] and 0 <= xi < occ_mask.shape[1] and occ_mask[yi, xi]:
                vis = 1
        return xy, vis
    j = [one(k) for k in JOINT_KEYS]
    h = [one(k) for k in ("palm_r", "palm_l")]
    return (np.array([a for a, _ in j]), np.array([b for _, b in j]), np.array([a for a, _ in h]),
            np.array([b for _, b in h]))


def gaze_pixel(p: Person, v: PersonView, rng, w: int, h: int) -> tuple[np.ndarray, bool]:
    """Image point the person looks at, clipped into the image along the gaze line."""
    sk = p.sk
    eye = 0.5 * (landmark(sk, p.body, "eye_r") + landmark(sk, p.body, "eye_l"))
    e2 = v.cam.project_cam(v.c(eye))
    on_object = p.gaze_point is not None
    tgt = p.gaze_point if on_object else look_ahead_point(p, rng)
    tc = v.c(tgt)
    ec = v.c(eye)
    if tc[2] < 0.5:   # the gaze ray passes the camera plane: stop it before
        t = (ec[2] - 0.5) / max(ec[2] - tc[2], 1e-6)
        tc = ec + t * (tc - ec)
    t2 = v.cam.project_cam(tc)
    d = t2 - e2
    s = 1.0
    for k, lim in ((0, w - 1), (1, h - 1)):
        if t2[k] > lim and d[k] > 1e-9:
            s = min(s, (lim - e2[k]) / d[k])
        if t2[k] < 0 and d[k] < -1e-9:
            s = min(s, (0 - e2[k]) / d[k])
    s = max(s, 0.0)
    g = e2 + s * d
    return np.clip(g, 0, [w - 1, h - 1]), on_object


def _viewpoint(place: Placement) -> float:
    return float((place.yaw_deg - np.degrees(np.arctan2(place.pos[0], place.pos[2]))) % 360.0)


def _mask_parts(mask: np.ndarray, parts: list) -> None:
    for part in parts:
        for q in part.prims:
            if not q.occludes:
                continue
            draw_prim(mask, Prim(q.kind, q.pts, np.array([255.0, 255, 255]), r=q.r, ax=q.ax, shade=0),
                      np.array([0.0, -1.0]))


def background_person_painter(rng: np.random.Generator, cam_pitch: float):
    """A callable drawing a random passer-by at a given ground row and scale."""
    p = make_person(rng, int(rng.choice(3, p=[0.7, 0.15, 0.15])), _pick(rng, NONE_VARIANTS))
    yaw = rng.uniform(0, 360)
    xf = rng.uniform(-0.1, 1.1)

    def paint(img, ground_y, s):
        h, w = img.shape[:2]
        cam = Camera(f=s * 10.0, cx=0.0, cy=0.0, height=1.4, pitch=0.0)
        place = Placement(np.array([0.0, 0.0, 10.0]), yaw)
        parts, _ = person_parts(p, place, cam, detail=0.5)
        ext = parts_extent(parts)
        shift_parts(parts, (xf * w - 0.5 * (ext[0] + ext[2]), ground_y - ext[3]))
        draw_parts(img, parts, np.array([0.3, -0.9]), 0.6)
    return paint


# --------------------------------------------------------------------------- singles
def _sample_height(rng, lo, hi) -> float:
    return float(np.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * rng.beta(1.5, 2.1)))


def render_street_person(rng: np.random.Generator, activity: int, variant: str, height_px: float,
                         occlude: bool, cam_id: int) -> tuple[np.ndarray, dict]:
    """One cropped street pedestrian: the image and its labels (crop pixel coordinates)."""
    p = make_person(rng, activity, variant)
    cs = CAMERAS[cam_id]
    dist = rng.uniform(4.0, 22.0)
    f = height_px * dist / p.body.height
    cam = Camera(f=f, cx=0.0, cy=0.0, height=cs["height"] + rng.normal(0, 0.05),
                 pitch=np.radians(cs["pitch_deg"] + rng.normal(0, 1.5)))
    lateral = rng.uniform(-0.4, 0.4) * dist
    place = Placement(np.array([lateral, 0.0, dist]), rng.uniform(0, 360))
    parts, v = person_parts(p, place, cam)
    box = parts_extent(parts, tags=("leg", "pelvis", "torso", "arm", "hand", "neck", "head", "hair", "backpack"))
    bw, bh = box[2] - box[0], box[3] - box[1]
    mx0, mx1 = rng.uniform(0.1, 0.35, 2) * bh
    my0, my1 = rng.uniform(0.04, 0.14) * bh, rng.uniform(0.02, 0.1) * bh
    W = int(np.ceil(bw + mx0 + mx1))
    H = int(np.ceil(bh + my0 + my1))
    off = np.array([mx0 - box[0], my0 - box[1]])
    shift_parts(parts, off)
    cam.cx, cam.cy = float(off[0]), float(off[1])
    box = np.array([mx0, my0, bw, bh])
    light = sample_light(rng)
    s = height_px / p.body.height
    feet_y = my0 + bh
    horizon_y = feet_y - cam.height * s * rng.uniform(0.9, 1.1)
    n_bg = rng.poisson(0.8)
    painters = [background_person_painter(item_sub(rng), cam.pitch) for _ in range(n_bg)]
    img = street_background(W, H, rng, s, feet_y, horizon_y, painters)
    # soft contact shadow
    sh = (int((box[0] + bw / 2 + light["light2d"][0] * -0.2 * bh) * 16), int(feet_y * 16))
    shadow_alpha = 0.35 if light["kind"] == "sunny" else 0.2
    ov = img.copy()
    cv2.ellipse(ov, sh, (int(bw * 0.6 * 16), int(max(2, 0.03 * bh) * 16)), 0, 0, 360, (20, 20, 20), -1, cv2.LINE_AA, 4)
    img = cv2.addWeighted(ov, shadow_alpha, img, 1 - shadow_alpha, 0)
    draw_parts(img, parts, light["light2d"], light["amb"])
    occ_mask = None
    occluder = ""
    if occlude:
        occ_mask = np.zeros((H, W), np.uint8)
        occluder = str(rng.choice(["car", "person", "pole", "bush"], p=[0.35, 0.35, 0.15, 0.15]))
        draw_occluder(img, occ_mask, occluder, rng, box, s, light)
    j, jv, hands, hv = annotate(p, v, parts, occ_mask)
    gz, on_obj = gaze_pixel(p, v, rng, W, H)
    if light["shadow"]:
        shadow_band(img, rng, rng.uniform(0.25, 0.45))
    blur = rng.uniform(0.0, 0.9) + (0.4 if height_px > 300 and rng.random() < 0.3 else 0.0)
    img = camera_effects(img, rng, blur=blur, noise=cs["noise"] * rng.uniform(0.5, 1.5), gain=light["gain"],
                         gamma=light["gamma"],
                         tint=tuple(np.array(light["tint"]) * np.array(cs["tint"])),
                         motion=rng.uniform(1.5, 4.5) if rng.random() < 0.12 else 0,
                         vignette=rng.uniform(0, 0.25))
    labels = {"box": box, "joints": j, "joint_vis": jv, "hands": hands, "hand_vis": hv, "objects": object_names(p),
              "activity": activity, "gaze_target": gz, "viewpoint": _viewpoint(place), "image_size": (W, H),
              "meta": {"variant": variant if activity == 0 else ACTIVITIES[activity],
                       "confuser": variant if variant not in ("plain",) and activity == 0 else "",
                       "occluded": bool(occlude), "occluder": occluder, "height_px": round(float(bh), 1),
                       "camera": int(cam_id),
                       "distance_m": round(float(dist), 2), "person_height_m": round(p.body.height, 3),
                       "illumination": light["kind"],
                       "gaze_on_object": bool(on_obj), "walking": p.info["walking"], "two_hand": p.info["two_hand"],
                       "head_yaw_deg": round(p.info["head_yaw_deg"], 1),
                       "head_pitch_deg": round(p.info["head_pitch_deg"], 1),
                       "object_types": [o.get("sub", o["kind"]) if o is not None else "none" for o in p.objects]}}
    return img, labels


def item_sub(rng: np.random.Generator) -> np.random.Generator:
    return np.random.default_rng(rng.integers(1 << 62))


def draw_occluder(img, mask, kind, rng, box, s, light):
    """Something between the camera and the pedestrian (drawn into ``img`` and ``mask``)."""
    H, W = img.shape[:2]
    x, y, bw, bh = box
    if kind == "car":
        sc = s * rng.uniform(1.05, 1.4)
        top = y + bh * rng.uniform(0.5, 0.72)
        gy = top + 1.45 * sc
        x0 = rng.uniform(x - 4.0 * sc, x + bw - 1.0 * sc)
        tmp = np.zeros((H, W, 3), np.uint8)
        draw_car(tmp, x0, gy, sc, rng, rng.random() < 0.5)
        m = tmp.max(2) > 0
        img[m] = tmp[m]
        mask[m] = 255
    elif kind == "person":
        p = make_person(rng, 0, "plain")
        cam = Camera(f=s * rng.uniform(1.05, 1.3) * 10.0, cx=0.0, cy=0.0, height=1.4)
        parts, _ = person_parts(p, Placement(np.array([0.0, 0.0, 10.0]), rng.uniform(0, 360)), cam, detail=0.6)
        ext = parts_extent(parts)
        side = rng.choice([-1, 1])
        cxp = x + bw / 2 + side * rng.uniform(0.6, 0.95) * bw + side * 0.5 * (ext[2] - ext[0]) * rng.uniform(0.2, 0.7)
        shift_parts(parts, (cxp - 0.5 * (ext[0] + ext[2]), y + bh * rng.uniform(1.05, 1.4) - ext[3]))
        draw_parts(img, parts, light["light2d"], light["amb"])
        _mask_parts(mask, parts)
    elif kind == "pole":
        px = rng.uniform(x + 0.1 * bw, x + 0.9 * bw)
        t = max(2, int(rng.uniform(0.08, 0.2) * s))
        col = tuple(int(c) for c in rng.uniform(40, 120, 3))
        cv2.line(img, (int(px), -5), (int(px), H + 5), col, t, cv2.LINE_AA)
        cv2.line(mask, (int(px), -5), (int(px), H + 5), 255, t)
    else:
        gy = y + bh * rng.uniform(1.0, 1.1)
        g = np.array([60, 110, 50.0]) * rng.uniform(0.7, 1.2)
        for _ in range(12):
            cx = rng.uniform(x - 0.3 * bw, x + 1.3 * bw)
            r = rng.uniform(0.15, 0.35) * s
            cy = gy - rng.uniform(0.0, 0.5) * s
            col = tuple(int(c) for c in np.clip(g * rng.uniform(0.7, 1.3), 0, 255))
            cv2.circle(img, (int(cx), int(cy)), int(r), col, -1, cv2.LINE_AA)
            cv2.circle(mask, (int(cx), int(cy)), int(r), 255, -1)


def _plan_singles(seed: int, n: int, mix, test_fraction: float):
    """Activities, variants, heights, occlusion and the stratified split of every single."""
    rng = item_rng(seed, "plan", 1)
    counts = np.round(np.asarray(mix) / np.sum(mix) * n).astype(int)
    counts[0] += n - counts.sum()
    acts = np.concatenate([np.full(c, a) for a, c in enumerate(counts)])
    rng.shuffle(acts)
    split = np.empty(n, dtype=object)
    for a in range(len(counts)):
        idx = np.flatnonzero(acts == a)
        idx = idx[rng.permutation(len(idx))]
        n_test = int(round(test_fraction * len(idx)))
        split[idx[:n_test]] = "test"
        split[idx[n_test:]] = "train"
    return acts, split


def render_single(args) -> tuple[dict, bytes]:
    seed, index, activity, split, st = args
    rng = item_rng(seed, "singles", index)
    variant = _pick(rng, NONE_VARIANTS) if activity == 0 else "plain"
    height = _sample_height(rng, *st["height_px"])
    occlude = bool(rng.random() < 0.14)
    cam_id = int(rng.integers(len(CAMERAS)))
    img, lab = render_street_person(rng, int(activity), variant, height, occlude, cam_id)
    q = int(rng.integers(55, 93))
    rid = f"s{index:05d}"
    rec = make_record(id=rid, image=f"images/{rid}.jpg", image_size=lab["image_size"], box=lab["box"],
                      joints=lab["joints"],
                      joint_vis=lab["joint_vis"], hands=lab["hands"], hand_vis=lab["hand_vis"], objects=lab["objects"],
                      activity=lab["activity"], gaze_target=lab["gaze_target"], viewpoint=lab["viewpoint"], split=split,
                      meta={**lab["meta"], "jpeg_quality": q})
    return rec, encode_image(img, ".jpg", q)


# ------------------------------------------------------------------------ sequences
SEQ_VIEWS = ("towards", "sideways_left", "away", "sideways_right", "towards_diagonal", "away_diagonal",
             "sideways_right")
SEQ_PATTERNS = ((0, 1, 2), (1, 0, 2), (0, 2, 0, 1), (2, 0, 1), (0, 1, 0, 2), (1, 2, 0), (0, 2, 1))


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


@lru_cache(maxsize=4)
def sequence_plan(seed: int, s: int, n_frames: int, n_train: int, scene_size: tuple) -> dict:
    """Everything about one sequence that does not change per frame, and per-frame
    geometry (positions, headings, activity weights).  Cached per process."""
    rng = item_rng(seed, "sequences", 100000 + s)
    # test sequences first in the view list so every profile tests towards/left/away/right
    view = SEQ_VIEWS[(s - n_train) % 4] if s >= n_train else SEQ_VIEWS[4 + s % 3]
    pattern = SEQ_PATTERNS[s % len(SEQ_PATTERNS)]
    fps = 30.0
    T = int(n_frames + rng.integers(-n_frames // 15, n_frames // 30 + 1))
    # activity schedule
    k = len(pattern)
    w = rng.dirichlet(np.full(k, 4.0))
    minl = max(1, T // (2 * k))
    lengths = minl + np.floor(w * (T - k * minl)).astype(int)
    lengths[-1] += T - lengths.sum()
    acts = np.concatenate([np.full(L, a) for a, L in zip(pattern, lengths)])[:T]
    if len(acts) < T:
        acts = np.concatenate([acts, np.full(T - len(acts), pattern[-1])])
    tau = 0.55 * fps
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    wt = np.zeros((T, 3))
    for a, b0, b1 in zip(pattern, bounds[:-1], bounds[1:]):
        t = np.arange(T)
        rise = _smoothstep((t - b0 + tau / 2) / tau) if b0 > 0 else np.ones(T)
        fall = 1 - _smoothstep((t - b1 + tau / 2) / tau) if b1 < T else np.ones(T)
        wt[:, a] += rise * fall
    wt /= wt.sum(1, keepdims=True)
    body = sample_body(rng)
    look = sample_look(rng)
    gait = sample_gait(rng)
    side = 0 if rng.random() < 0.75 else 1
    other_carry = str(rng.choice(["none", "bag", "drink", "none"]))
    # walking speed with an optional stop (waiting at the crossing)
    speed = np.full(T, rng.uniform(1.05, 1.35))
    speed *= 1 - 0.25 * wt[:, 1]
    stop = None
    if rng.random() < 0.5:
        a0 = int(rng.integers(T // 5, T // 2))
        stop = (a0, a0 + int(rng.integers(40, 80) * n_frames / 300))
        ramp = _smoothstep((np.arange(T) - a0 + 10) / 20.0) * (1 - _smoothstep((np.arange(T) - stop[1] + 10) / 20.0))
        speed *= 1 - ramp
    dist = np.concatenate([[0.0], np.cumsum(speed[:-1] / fps)])
    W, H = scene_size
    if view.startswith("towards") or view.startswith("away"):
        off = rng.uniform(8, 30) if view.endswith("diagonal") else rng.uniform(-12, 12)
        heading = (0.0 if view.startswith("towards") else 180.0) + off
        d_near = rng.uniform(8.5, 10.0)
    else:
        heading = (90.0 if view == "sideways_left" else 270.0) + rng.normal(0, 8)
        d_near = rng.uniform(7.0, 10.0)
    hv = np.radians(heading)
    fwd = np.array([-np.sin(hv), 0.0, -np.cos(hv)])
    total = dist[-1]
    if view.startswith("towards"):
        start = np.array([rng.uniform(-1.5, 1.5), 0, d_near]) - fwd * total
    elif view.startswith("away"):
        start = np.array([rng.uniform(-1.5, 1.5), 0, d_near])
    else:
        start = np.array([0, 0, d_near]) - fwd * total / 2
    pos = start[None] + dist[:, None] * fwd[None]
    zmin, zmax = pos[:, 2].min(), pos[:, 2].max()
    hmax = rng.uniform(300, 345)
    f = hmax * zmin / (body.height * 1.05)
    if f * body.height / zmax < 150:
        f = 155 * zmax / body.height
    phi = gait.stride_hz * 2 * np.pi * (dist / max(speed.mean(), 1e-3)) + rng.uniform(0, 2 * np.pi)
    walking_amount = np.clip(speed / speed.max(), 0, 1)
    light = sample_light(rng)
    cam_id = int(s % len(CAMERAS))
    cam_height = CAMERAS[cam_id]["height"]
    pitch = np.radians(CAMERAS[cam_id]["pitch_deg"])
    return {"id": f"seq{s:02d}", "view": view, "T": T, "fps": fps, "acts": acts, "wt": wt, "body": body, "look": look,
            "gait": gait,
            "side": side, "other_carry": other_carry, "pos": pos, "heading": heading, "f": f, "phi": phi,
            "amount": walking_amount,
            "light": light, "cam_id": cam_id, "cam_height": cam_height, "pitch": pitch,
            "split": "train" if s < n_train else "test",
            "pattern": pattern, "stop": stop, "seed": int(rng.integers(1 << 30)),
            "wrist_flex": tuple((min(abs(rng.normal(0, 0.5)), 1.0), rng.uniform(0, 2 * np.pi)) for _ in range(2))}


def sequence_person(plan: dict, t: int) -> Person:
    """The walker of a sequence at frame ``t`` (pose blended between activities)."""
    b, g, side = plan["body"], plan["gait"], plan["side"]
    sgn = 1.0 if side == 0 else -1.0
    wt = plan["wt"][t]
    spec = gait_pose(plan["phi"][t], g, float(plan["amount"][t]) * (1 - 0.25 * wt[1]))
    wf = plan["wrist_flex"]
    spec.wrist_flex = tuple((wf[h][0] * (1 + 0.3 * np.sin(0.9 * t / plan["fps"] + h)), wf[h][1]) for h in (0, 1))
    # slow head wander (deterministic per sequence)
    tt = t / plan["fps"]
    yaw_free = 0.25 * np.sin(0.7 * tt + plan["seed"] % 7) + 0.1 * np.sin(1.9 * tt)
    spec.head = (yaw_free * (1 - wt[1]) + wt[1] * sgn * 0.08, 0.05 + wt[1] * 0.55 + 0.05 * np.sin(1.3 * tt),
                 wt[2] * sgn * 0.08)
    carry = plan["other_carry"]
    if carry == "bag":
        a = spec.arms[1 - side]
        a.elbow, a.abd = min(a.elbow, 0.2), a.abd + 0.08
    sk_free = skeleton(b, spec)
    s = "rl"[side]
    palm_free = sk_free[f"palm_{s}"]
    chest = sk_free["chest"]
    text_t = chest + np.array([sgn * 0.05, 0.0, 0.28])
    ear = landmark(sk_free, b, "ear_r" if side == 0 else "ear_l")
    call_t = ear + sk_free["R_head"] @ np.array([sgn * 0.045, -0.02, 0.02])
    w_use = wt[1] + wt[2]
    if w_use > 0.01:
        tgt = (1 - w_use) * palm_free + wt[1] * text_t + wt[2] * call_t
        pole = unit((1 - w_use) * np.array([0.3, -1, -0.2]) + wt[1] * np.array([0.35, -1.0, -0.3])
                    + wt[2] * np.array([0.45, -1.0, 0.45]))
        arms = list(spec.arms)
        arms[side] = ArmIK(tgt, pole)
        spec.arms = tuple(arms)
    sk = skeleton(b, spec)
    # the phone appears when first used and stays in the hand
    first_use = np.flatnonzero(plan["wt"][:, 1] + plan["wt"][:, 2] > 0.02)
    objects = [None, None]
    if len(first_use) and t >= first_use[0]:
        prng = np.random.default_rng(plan["seed"] + 1)
        ph = phone_object(prng, sk[f"palm_{s}"], FWD, FWD)
        eye = 0.5 * (landmark(sk, b, "eye_r") + landmark(sk, b, "eye_l"))
        hdir = unit(sk[f"palm_{s}"] - sk[f"wrist_{s}"])
        n_text = unit(eye - sk[f"palm_{s}"])
        n_call = sk["R_head"] @ np.array([-sgn, 0, 0])
        n_side = unit(np.array([sgn * 0.3, 0, 1.0]))
        n = unit(wt[1] * n_text + wt[2] * n_call + wt[0] * n_side + 1e-3 * FWD)
        u_hint = unit(wt[1] * (FWD + 0.6 * UP) + wt[2] * (sk["R_head"] @ np.array([0, -0.6, 1.0])) + wt[0] * hdir
                      + 1e-3 * UP)
        c = sk[f"palm_{s}"] + 0.018 * n + (wt[1] * 0.025) * FWD
        if wt[2] > 0.5:
            c = c + 0.5 * (ear - c) * wt[2]
        objects[side] = phone_object(prng, c, u_hint, n, on=wt[1] + wt[2] > 0.3)
        objects[side]["case"], objects[side]["screen"] = ph["case"], ph["screen"]
    if carry != "none":
        crng = np.random.default_rng(plan["seed"] + 2)
        objects[1 - side] = held_object(crng, carry, sk, 1 - side, b, "carry")
    act = int(plan["acts"][t])
    gaze_point = objects[side]["c"] if (act == 1 and objects[side] is not None) else None
    return Person(b, plan["look"], spec, sk, objects, act, "sequence", gaze_point,
                  {"walking": True, "two_hand": False, "hand": s, "head_yaw_deg": float(np.degrees(spec.head[0])),
                   "head_pitch_deg": float(np.degrees(spec.head[1]))})


@lru_cache(maxsize=2)
def sequence_scene(seed: int, s: int, n_frames: int, n_train: int, scene_size: tuple):
    """Per-sequence camera, crop windows (a track following the walker in a large static
    view) and the rendered backdrop."""
    plan = sequence_plan(seed, s, n_frames, n_train, scene_size)
    W, H = scene_size
    cam = Camera(f=plan["f"], cx=0.0, cy=0.0, height=plan["cam_height"], pitch=plan["pitch"])
    b = plan["body"]
    feet = cam.project(plan["pos"])
    tops = cam.project(plan["pos"] + np.array([0, b.height, 0]))
    centre = 0.5 * (feet + tops)
    k = 15
    pad = np.pad(centre, ((k, k), (0, 0)), mode="edge")
    smooth = np.stack([np.convolve(pad[:, d], np.ones(2 * k + 1) / (2 * k + 1), mode="valid") for d in (0, 1)], 1)
    rng = item_rng(seed, "sequences", 200000 + s)
    jitter = np.cumsum(rng.normal(0, 0.6, (len(smooth), 2)), 0)
    jitter -= np.linspace(0, 1, len(smooth))[:, None] * jitter[-1]
    origin = np.round(smooth + np.clip(jitter, -20, 20) - np.array([W / 2, H / 2])
                      + np.array([rng.uniform(-60, 60), 10])).astype(int)
    lo = origin.min(0) - 2
    hi = origin.max(0) + np.array([W, H]) + 2
    pw, ph = int(hi[0] - lo[0]), int(hi[1] - lo[1])
    s_px = plan["f"] / np.median(plan["pos"][:, 2])
    feet_y = float(np.median(feet[:, 1]) - lo[1])
    horizon_y = float(cam.project(np.array([0, cam.height, 1e4]))[1] - lo[1])
    painters = [background_person_painter(item_sub(rng), cam.pitch) for _ in range(rng.poisson(1.5))]
    pano = street_background(pw, ph, rng, s_px, feet_y, horizon_y, painters)
    return plan, cam, origin - lo, lo, pano


def render_frame(args) -> tuple[dict, bytes]:
    seed, s, t, st = args
    n_train, n_frames, scene = st["sequence_train"], st["sequence_frames"], tuple(st["scene_size"])
    plan, cam0, origin, lo, pano = sequence_scene(seed, s, n_frames, n_train, scene)
    W, H = scene
    rng = item_rng(seed, "sequences", s * 10000 + t)
    p = sequence_person(plan, t)
    ox, oy = origin[t]
    cam = Camera(f=cam0.f, cx=float(-lo[0] - ox), cy=float(-lo[1] - oy), height=cam0.height, pitch=cam0.pitch)
    place = Placement(plan["pos"][t], plan["heading"])
    parts, v = person_parts(p, place, cam)
    img = pano[oy:oy + H, ox:ox + W].copy()
    light = plan["light"]
    box = parts_extent(parts, tags=("leg", "pelvis", "torso", "arm", "hand", "neck", "head", "hair", "backpack"))
    draw_parts(img, parts, light["light2d"], light["amb"])
    j, jv, hands, hv = annotate(p, v, parts)
    inside = lambda q: (q[:, 0] >= 0) & (q[:, 0] <= W) & (q[:, 1] >= 0) & (q[:, 1] <= H)  # noqa: E731
    jv = np.where(inside(j), jv, 0)        # a joint that left the frame is not labelled
    hv = np.where(inside(hands), hv, 0)
    gz, on_obj = gaze_pixel(p, v, np.random.default_rng([plan["seed"], 7]), W, H)
    cs = CAMERAS[plan["cam_id"]]
    img = camera_effects(img, rng, blur=0.45, noise=cs["noise"], gain=light["gain"], gamma=light["gamma"],
                         tint=tuple(np.array(light["tint"]) * np.array(cs["tint"])))
    x0, y0 = max(box[0], 0.0), max(box[1], 0.0)
    x1, y1 = min(box[2], W - 1.0), min(box[3], H - 1.0)
    rid = f"{plan['id']}_f{t:04d}"
    rec = make_record(id=rid, image=f"images/{plan['id']}/{t:04d}.jpg", image_size=(W, H),
                      box=(x0, y0, x1 - x0, y1 - y0),
                      joints=j, joint_vis=jv, hands=hands, hand_vis=hv, objects=object_names(p), activity=p.activity,
                      gaze_target=gz, viewpoint=_viewpoint(place), split=plan["split"], sequence=plan["id"], frame=t,
                      meta={"view": plan["view"], "height_px": round(float(y1 - y0), 1), "camera": plan["cam_id"],
                            "walking_speed": round(float(np.linalg.norm(plan["pos"][min(t + 1, plan["T"] - 1)]
                                                                        - plan["pos"][t]) * plan["fps"]), 3),
                            "gaze_on_object": bool(on_obj),
                            "distance_m": round(float(np.hypot(*plan["pos"][t][[0, 2]])), 2)})
    return rec, encode_image(img, ".jpg", 88)


# -------------------------------------------------------------------- pose pre-training
POSE_FAMILIES = {"walk": 0.14, "reach_up": 0.1, "wave": 0.1, "arms_out": 0.08, "hips": 0.08, "crossed": 0.07,
                 "point": 0.08, "random": 0.17, "sit": 0.08, "bend": 0.05, "carry_box": 0.05}


def pretrain_person(rng: np.random.Generator, family: str) -> Person:
    p = make_person(rng, 0, "plain", walking=family == "walk", palette_shift=0.6, carry=("none", "none"))
    spec, b = p.pose, p.body
    sk0 = p.sk
    arms = list(spec.arms)
    for side in (0, 1):
        sgn = 1.0 if side == 0 else -1.0
        S = sk0[f"shoulder_{'rl'[side]}"]
        both = rng.random() < 0.5
        if family == "reach_up" and (side == 0 or both):
            arms[side] = ArmIK(sk0["head_top"] + np.array([sgn * rng.uniform(0.05, 0.35), rng.uniform(0.05, 0.35),
                                                           rng.uniform(-0.1, 0.3)]),
                               np.array([1.0, -0.3, -0.2]))
        elif family == "wave" and side == 0:
            arms[side] = ArmIK(S + np.array([sgn * rng.uniform(0.25, 0.45), rng.uniform(0.1, 0.4),
                                             rng.uniform(-0.05, 0.2)]), np.array([0.6, -1.0, 0.0]))
        elif family == "arms_out":
            arms[side] = ArmFK(flex=rng.uniform(-0.2, 0.6), abd=rng.uniform(1.1, 1.7), elbow=rng.uniform(0, 0.5))
        elif family == "hips":
            arms[side] = ArmIK(sk0["waist"] + np.array([sgn * b.waist_w * 1.25, 0.02, -0.02]),
                               np.array([1.0, 0.0, -0.4]))
        elif family == "crossed":
            arms[side] = ArmIK(sk0["chest"] + np.array([-sgn * 0.12, -0.08 + 0.04 * side, 0.16]),
                               np.array([0.5, -1.0, 0.3]))
        elif family == "point" and (side == 0 or both):
            arms[side] = ArmFK(flex=rng.uniform(1.2, 1.7), abd=rng.uniform(0.0, 0.7), elbow=rng.uniform(0, 0.2))
        elif family in ("random", "sit", "bend"):
            arms[side] = ArmFK(flex=rng.uniform(-0.6, 2.8), abd=rng.uniform(0.0, 1.6), elbow=rng.uniform(0.0, 2.3),
                               twist=rng.uniform(-0.5, 0.8))
        elif family == "carry_box":
            arms[side] = ArmIK(sk0["waist"] + np.array([sgn * 0.17, 0.05, 0.3]), np.array([0.6, -1.0, -0.2]))
    spec.arms = tuple(arms)
    if family == "sit":
        spec.sit = 1.0
    if family == "bend":
        spec.lean = rng.uniform(0.3, 0.8)
    spec.head = (rng.normal(0, 0.5), rng.normal(0.0, 0.3), rng.normal(0, 0.1))
    sk = skeleton(b, spec)
    objs = [None, None]
    if family == "carry_box":
        mid = 0.5 * (sk["palm_r"] + sk["palm_l"])
        objs[0] = {"kind": "other", "sub": "box", "c": mid + np.array([0, 0.0, 0.05]), "u": FWD,
                   "w": np.array([1.0, 0, 0]), "n": UP,
                   "size": (0.3, 0.32, 0.25), "col": np.array([185, 150, 100.0]) * rng.uniform(0.8, 1.1), "col2": None}
        objs[1] = {"kind": "other", "shared": True}
    return Person(b, p.look, spec, sk, objs, 0, family, None, p.info)


def render_pose_item(args) -> tuple[dict, bytes]:
    seed, index, st = args
    rng = item_rng(seed, "pose_pretrain", index)
    family = _pick(rng, POSE_FAMILIES)
    p = pretrain_person(rng, family)
    height_px = float(np.exp(rng.uniform(np.log(70), np.log(420))))
    dist = rng.uniform(2.5, 15.0)
    f = height_px * dist / p.body.height
    cam = Camera(f=f, cx=0.0, cy=0.0, height=rng.uniform(0.6, 2.8), pitch=np.radians(rng.uniform(-10, 25)))
    place = Placement(np.array([rng.uniform(-0.3, 0.3) * dist, 0.0, dist]), rng.uniform(0, 360))
    parts, v = person_parts(p, place, cam)
    if family == "sit":   # something to sit on
        pel = p.sk["pelvis"]
        seat = box_corners(np.array([0.0, pel[1] / 2 - 0.03, pel[2] - 0.05]), np.array([1.0, 0, 0]), UP, FWD,
                           rng.uniform(0.45, 1.4), pel[1] - 0.08, rng.uniform(0.35, 0.5))
        sp = v.hull(seat, np.array([rng.uniform(60, 200), rng.uniform(50, 150), rng.uniform(40, 120)]), "seat", shade=2)
        sp.prims[0].occludes = False
        sp.bias = 0.25
        parts.append(sp)
    box = parts_extent(parts, tags=("leg", "pelvis", "torso", "arm", "hand", "neck", "head", "hair", "backpack"))
    bw, bh = box[2] - box[0], box[3] - box[1]
    m = rng.uniform(0.05, 0.45, 4) * max(bh, bw)
    W, H = int(np.ceil(bw + m[0] + m[1])), int(np.ceil(bh + m[2] + m[3]))
    off = np.array([m[0] - box[0], m[2] - box[1]])
    shift_parts(parts, off)
    cam.cx, cam.cy = float(off[0]), float(off[1])
    light = {"light2d": unit(np.array([rng.uniform(-1, 1), -1.0])), "amb": rng.uniform(0.6, 0.85)}
    img = indoor_background(W, H, rng, height_px / p.body.height, m[2] + bh)
    draw_parts(img, parts, light["light2d"], light["amb"])
    j, jv, hands, hv = annotate(p, v, parts)
    img = camera_effects(img, rng, blur=rng.uniform(0, 1.2), noise=rng.uniform(0.5, 5), gain=rng.uniform(0.75, 1.2),
                         gamma=rng.uniform(0.8, 1.2), tint=tuple(rng.uniform(0.9, 1.1, 3)))
    rid = f"p{index:05d}"
    q = int(rng.integers(70, 95))
    rec = make_record(id=rid, image=f"images/{rid}.jpg", image_size=(W, H), box=(m[0], m[2], bw, bh), joints=j,
                      joint_vis=jv,
                      hands=hands, hand_vis=hv, objects=object_names(p), activity=0, gaze_target=None,
                      viewpoint=_viewpoint(place), split="val" if rng.random() < 0.1 else "train",
                      meta={"pose_family": family, "height_px": round(float(bh), 1)})
    return rec, encode_image(img, ".jpg", q)


# -------------------------------------------------------------------- gaze pre-training
def render_gaze_item(args) -> tuple[dict, bytes]:
    """A small scene with one person looking at something; gaze_target is its pixel."""
    seed, index, st = args
    rng = item_rng(seed, "gaze_pretrain", index)
    S = int(st["gaze_size"])
    held = rng.random() < 0.2
    variant = "look_object" if held else "plain"
    p = make_person(rng, 0, variant, palette_shift=0.3)
    b = p.body
    height_px = rng.uniform(0.45, 0.9) * S
    dist = rng.uniform(3.0, 9.0)
    f = rng.uniform(0.9, 1.4) * S
    cam = Camera(f=f, cx=S / 2, cy=S / 2, height=rng.uniform(1.0, 2.2), pitch=np.radians(rng.uniform(-5, 20)))
    # place the person so the body is inside the frame
    dist = f * b.height / height_px
    yaw = rng.uniform(0, 360)
    for _ in range(20):
        lat = rng.uniform(-0.35, 0.35) * S * dist / f
        place = Placement(np.array([lat, 0.0, dist]), yaw)
        parts, v = person_parts(p, place, cam)
        ext = parts_extent(parts)
        if ext[0] >= 1 and ext[1] >= 1 and ext[2] <= S - 2 and ext[3] <= S - 2:
            break
        cam.pitch += np.radians(2) * np.sign(ext[3] - S + 2 if ext[3] > S - 2 else -1)
        height_px *= 0.93
        dist = f * b.height / height_px
    target_kind = "held"
    if not held:
        # choose a target pixel away from the head and back-project it
        head_px = v.cam.project_cam(v.c(p.sk["head"]))
        for _ in range(30):
            tp = rng.uniform(0.08 * S, 0.92 * S, 2)
            if np.linalg.norm(tp - head_px) > 0.2 * S:
                break
        z_t = dist * rng.uniform(0.5, 1.4)
        Xc = np.array([(tp[0] - cam.cx) * z_t / f, (tp[1] - cam.cy) * z_t / f, z_t])
        # camera -> world (inverse of Camera.to_cam with pan 0)
        cp, sp = np.cos(cam.pitch), np.sin(cam.pitch)
        Y, Z = Xc[1] * cp + Xc[2] * sp, -Xc[1] * sp + Xc[2] * cp
        tw = np.array([Xc[0], cam.height - Y, Z])
        tgt_p = (tw - place.pos) @ place.R            # world -> person frame
        # turn the head (and, past 70 degrees, the body) towards the target
        eye = 0.5 * (landmark(p.sk, b, "eye_r") + landmark(p.sk, b, "eye_l"))
        d = unit(tgt_p - eye)
        yaw_h = float(np.arctan2(d[0], d[2]))
        if abs(yaw_h) > 1.2:
            turn = yaw_h - np.sign(yaw_h) * 1.0
            place = Placement(place.pos, (place.yaw_deg - np.degrees(turn)) % 360)
            tgt_p = (tw - place.pos) @ place.R
            d = unit(tgt_p - eye)
            yaw_h = float(np.arctan2(d[0], d[2]))
        pitch_h = float(-np.arcsin(np.clip(d[1], -1, 1)))
        p.pose.head = (yaw_h, pitch_h, 0.0)
        p.sk = skeleton(b, p.pose)
        p.gaze_point = tgt_p
        target_kind = str(rng.choice(["screen", "ball", "poster", "plant", "box", "lamp"]))
        parts, v = person_parts(p, place, cam)
    light = {"light2d": unit(np.array([rng.uniform(-1, 1), -1.0])), "amb": rng.uniform(0.6, 0.8)}
    s_px = f / dist
    if rng.random() < 0.5:
        img = indoor_background(S, S, rng, s_px, float(parts_extent(parts)[3]))
    else:
        img = street_background(S, S, rng, s_px, float(parts_extent(parts)[3]), float(cam.cy - f * np.tan(cam.pitch)))
    gz, _ = gaze_pixel(p, v, rng, S, S)
    if not held:
        draw_target(img, gz, target_kind, rng, max(3.0, 0.3 * s_px * dist / max(z_t, 1e-3)))
    draw_parts(img, parts, light["light2d"], light["amb"])
    j, jv, hands, hv = annotate(p, v, parts)
    box = parts_extent(parts, tags=("leg", "pelvis", "torso", "arm", "hand", "neck", "head", "hair", "backpack"))
    box = np.clip(box, 0, S - 1)
    img = camera_effects(img, rng, blur=rng.uniform(0, 0.8), noise=rng.uniform(1, 5), gain=rng.uniform(0.8, 1.15),
                         gamma=rng.uniform(0.85, 1.15))
    rid = f"g{index:05d}"
    rec = make_record(id=rid, image=f"images/{rid}.jpg", image_size=(S, S),
                      box=(box[0], box[1], box[2] - box[0], box[3] - box[1]),
                      joints=j, joint_vis=jv, hands=hands, hand_vis=hv, objects=object_names(p), activity=0,
                      gaze_target=gz,
                      viewpoint=_viewpoint(place), split="val" if rng.random() < 0.1 else "train",
                      meta={"target": target_kind, "head_yaw_deg": round(float(np.degrees(p.pose.head[0])), 1),
                            "head_pitch_deg": round(float(np.degrees(p.pose.head[1])), 1)})
    return rec, encode_image(img, ".jpg", 90)


def draw_target(img, pt, kind, rng, size):
    x, y = float(pt[0]), float(pt[1])
    col = tuple(int(c) for c in rng.uniform(30, 240, 3))
    sz = max(3, int(size))
    if kind in ("screen", "poster", "box"):
        cv2.rectangle(img, (int(x - sz), int(y - 0.7 * sz)), (int(x + sz), int(y + 0.7 * sz)),
                      (25, 25, 25) if kind == "screen" else col, -1)
        inner = (200, 220, 250) if kind == "screen" else tuple(int(c * 0.6) for c in col)
        cv2.rectangle(img, (int(x - 0.85 * sz), int(y - 0.55 * sz)), (int(x + 0.85 * sz), int(y + 0.55 * sz)), inner,
                      -1)
    elif kind == "ball":
        cv2.circle(img, (int(x), int(y)), int(0.6 * sz), col, -1, cv2.LINE_AA)
        cv2.circle(img, (int(x - 0.2 * sz), int(y - 0.2 * sz)), max(1, int(0.2 * sz)), (250, 250, 250), -1, cv2.LINE_AA)
    elif kind == "plant":
        cv2.rectangle(img, (int(x - 0.3 * sz), int(y)), (int(x + 0.3 * sz), int(y + 0.7 * sz)), (150, 80, 50), -1)
        for _ in range(5):
            cv2.circle(img, (int(x + rng.normal(0, 0.3 * sz)), int(y - rng.uniform(0, 0.6) * sz)),
                       max(1, int(0.35 * sz)), (50, 130, 50), -1, cv2.LINE_AA)
    else:
        cv2.line(img, (int(x), int(y)), (int(x), int(y + 2 * sz)), (60, 60, 60), max(1, sz // 6))
        cv2.circle(img, (int(x), int(y)), max(2, int(0.45 * sz)), (250, 240, 180), -1, cv2.LINE_AA)


# ----------------------------------------------------------------------- generation
def _init_worker():
    cv2.setNumThreads(1)


def _run(fn, jobs: list, pool, desc: str, writer: DatasetWriter, progress: bool):
    from tqdm import tqdm  # text bars: papermill keeps them (widget bars would need ipywidgets and lose their state)
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, leave=False)
    if pool is None:
        results = map(fn, jobs)
    else:
        results = pool.imap(fn, jobs, chunksize=max(1, min(16, len(jobs) // (getattr(pool, "_processes", 2) * 8) or 1)))
    for rec, data in results:
        writer.add(rec, data)
        bar.update(1)
    bar.close()


def _pool(workers: int):
    """A process pool (or None for one worker).  Workers start as fresh interpreters:
    forking a process whose OpenCV thread pool already runs can deadlock the child."""
    if workers <= 1:
        return None
    return mp.get_context("spawn").Pool(workers, initializer=_init_worker)


def _sequence_jobs(seed: int, st: dict) -> tuple[list, list]:
    jobs, seqs = [], []
    for s in range(st["n_sequences"]):
        plan = sequence_plan(seed, s, st["sequence_frames"], st["sequence_train"], tuple(st["scene_size"]))
        seqs.append(plan)
        jobs += [(seed, s, t, st) for t in range(plan["T"])]
    return jobs, seqs


def generate_all(profile: str = "full", seed: int = 0, out: str | Path | None = None, workers: int | None = None,
                 settings: dict | None = None, progress: bool = True, corpora=CORPORA) -> Path:
    """Write the four synthetic corpora of ``profile`` (or custom ``settings``) for ``seed``.

    Returns the root folder holding ``singles/``, ``sequences/``, ``pose_pretrain/`` and
    ``gaze_pretrain/``.  Each folder is written atomically by :class:`DatasetWriter`; its
    manifest records the generator version and a hash of the settings so
    :func:`ensure_synthetic` can tell a stale dataset from a current one.
    """
    st = dict(SETTINGS[paths.check_profile(profile)])
    if settings:
        st.update(settings)
    root = check_output_dir(Path(out) if out is not None else paths.dataset_dir(profile, seed), "output folder (--out)")
    root.mkdir(parents=True, exist_ok=True)
    workers = int(workers or os.cpu_count() or 1)
    h = settings_hash(st)
    common = {"generator": "pedphone.synthetic", "generator_version": GENERATOR_VERSION, "settings_hash": h,
              "profile": profile, "seed": int(seed), "settings": st}
    t0 = time.time()
    timings = {}
    pool = _pool(workers)
    try:
        _generate(root, st, seed, common, corpora, pool, progress, timings)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    if progress:
        # the folder's name only (paths.dataset_dir says where): a long absolute path wraps in a notebook
        print(f"generated {profile} seed {seed} in {time.time() - t0:.1f} s with {workers} workers -> {root.name}")
        print("  " + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()))
    return root


def _generate(root: Path, st: dict, seed: int, common: dict, corpora, pool, progress: bool, timings: dict) -> None:
    if "singles" in corpora:
        t = time.time()
        acts, split = _plan_singles(seed, st["n_singles"], st["activity_mix"], st["test_fraction"])
        jobs = [(seed, i, int(acts[i]), str(split[i]), st) for i in range(st["n_singles"])]
        with DatasetWriter(root / "singles", "singles", {**common, "description": "cropped street pedestrians"}) as w:
            _run(render_single, jobs, pool, "singles", w, progress)
        timings["singles"] = time.time() - t
    if "sequences" in corpora:
        t = time.time()
        jobs, seqs = _sequence_jobs(seed, st)
        with DatasetWriter(root / "sequences", "sequences",
                           {**common, "description": "walkers whose activity changes"}) as w:
            for plan in seqs:
                w.add_sequence(plan["id"], plan["fps"], plan["split"], n_frames=int(plan["T"]), view=plan["view"],
                               activities=[int(a) for a in plan["pattern"]])
            _run(render_frame, jobs, pool, "sequences", w, progress)
        timings["sequences"] = time.time() - t
    if "pose_pretrain" in corpora:
        t = time.time()
        jobs = [(seed, i, st) for i in range(st["n_pose_pretrain"])]
        with DatasetWriter(root / "pose_pretrain", "singles",
                           {**common, "description": "pose pre-training stand-in (MPII-like)"}) as w:
            _run(render_pose_item, jobs, pool, "pose_pretrain", w, progress)
        timings["pose_pretrain"] = time.time() - t
    if "gaze_pretrain" in corpora:
        t = time.time()
        jobs = [(seed, i, st) for i in range(st["n_gaze_pretrain"])]
        with DatasetWriter(root / "gaze_pretrain", "singles",
                           {**common, "description": "gaze pre-training stand-in (GazeFollow-like)"}) as w:
            _run(render_gaze_item, jobs, pool, "gaze_pretrain", w, progress)
        timings["gaze_pretrain"] = time.time() - t


def is_current(root: Path, profile: str, settings: dict | None = None) -> bool:
    st = dict(SETTINGS[profile])
    if settings:
        st.update(settings)
    h = settings_hash(st)
    for c in CORPORA:
        m = Path(root) / c / "manifest.json"
        if not m.is_file():
            return False
        try:
            man = json.loads(m.read_text())
        except json.JSONDecodeError:
            return False
        if man.get("generator_version") != GENERATOR_VERSION or man.get("settings_hash") != h:
            return False
    return True


def ensure_synthetic(profile: str = "full", seed: int = 0, workers: int | None = None, progress: bool = True) -> Path:
    """The dataset root of ``profile``/``seed``, generating it when missing or stale."""
    root = paths.dataset_dir(profile, seed)
    if not is_current(root, profile):
        generate_all(profile, seed, workers=workers, progress=progress)
    return root


def load_corpus(profile: str, seed: int, corpus: str = "singles"):
    """``load_dataset`` of one corpus of the synthetic data (generating it if needed)."""
    if corpus not in CORPORA:
        raise ValueError(f"corpus must be one of {CORPORA}, got {corpus!r}")
    return load_dataset(ensure_synthetic(profile, seed) / corpus)


def turntable(seed: int = 0, activity: int = 0, yaws=(0, 90, 180, 270), height_px: float = 110.0,
              background: int = 150) -> list:
    """One random person (drawn from ``seed``) seen from several body yaws, on a plain
    background: a list of RGB uint8 images, one per yaw in ``yaws`` (degrees, 0 = facing
    the camera), about ``height_px`` tall.  For showing which cues tell front from back."""
    out = []
    for yaw in yaws:
        p = make_person(np.random.default_rng(seed), activity, "plain")
        dist = 10.0
        cam = Camera(f=height_px * dist / p.body.height, cx=0.0, cy=0.0, height=4.0, pitch=np.radians(10.0))
        parts, _ = person_parts(p, Placement(np.array([0.0, 0.0, dist]), float(yaw)), cam)
        box = parts_extent(parts)
        pad = 0.08 * height_px
        w, h = int(np.ceil(box[2] - box[0] + 2 * pad)), int(np.ceil(box[3] - box[1] + 2 * pad))
        shift_parts(parts, np.array([pad - box[0], pad - box[1]]))
        img = np.full((h, w, 3), background, np.uint8)
        draw_parts(img, parts, np.array([0.3, -1.0]), 0.62)
        out.append(img)
    return out
