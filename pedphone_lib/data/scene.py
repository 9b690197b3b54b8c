"""A synthetic street scene: several pedestrians in one video, for the applied method.

The sequences corpus follows one walker with a moving crop; a vehicle's camera sees a
static street with several pedestrians at once, at different depths (so different
heights in the image), walking across the view in both directions so that they cross
and hide each other, each with their own activity schedule (none / texting / phone call,
changing over time as in the sequences corpus).  :func:`generate_scene` writes::

    <out>/scene.mp4           the video (``scene.avi``, Motion-JPEG, where no MPEG-4 encoder exists)
    <out>/ground_truth/       a "sequences" dataset in the generator's format: one sequence
                              per pedestrian (``p00``, ``p01``, ...), one record per visible
                              pedestrian per frame, the frames as images/<frame>.jpg
    <out>/scene.json          the settings, the video's file name, fps and frame count

A joint hidden by a nearer pedestrian has visibility 1 (labelled, occluded), a joint
outside the frame 0; ``meta`` holds the person's full (unclipped) box, distance,
height in pixels and the fraction of their joints another pedestrian hides.
"""
from __future__ import annotations

import json
import time
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from .. import paths, profiles
from ..io import write_json
from .render import Camera, Placement, camera_effects, draw_parts, parts_extent, street_background
from .schema import DatasetWriter, encode_image, load_dataset, make_record
from .synthetic import (CAMERAS, GENERATOR_VERSION, _mask_parts, _pool, _viewpoint, annotate, gaze_pixel, item_rng,
                        person_parts, sequence_person, sequence_plan)

SCENE_VERSION = "1.0"
SETTINGS = profiles.by_profile("scene")
BODY_TAGS = ("leg", "pelvis", "torso", "arm", "hand", "neck", "head", "hair", "backpack")
MIN_VISIBLE = 0.5    # a pedestrian is recorded while at least half of their box height is in the frame


def scene_settings(profile: str = "smoke", **overrides) -> dict:
    """The profile's scene settings with ``overrides`` (None ignored): the ``"scene"`` section."""
    return profiles.settings(profile, "scene", **overrides)


def _key(st: dict) -> tuple:
    return tuple(sorted((k, tuple(v) if isinstance(v, (list, tuple)) else v) for k, v in st.items()))


@lru_cache(maxsize=4)
def scene_plan(seed: int, key: tuple) -> dict:
    """Camera, backdrop and every pedestrian's trajectory and activity schedule."""
    st = dict(key)
    W, H = st["size"]
    T, n = int(st["n_frames"]), int(st["n_people"])
    rng = item_rng(seed, "plan", 7000 + n)
    cs = CAMERAS[int(st["camera"])]
    cam = Camera(f=float(st["focal_px"]), cx=W / 2.0, cy=H * 0.42, height=cs["height"],
                 pitch=np.radians(cs["pitch_deg"]))
    z_lo, z_hi = st["depth_m"]
    people = []
    for i in range(n):
        # the body, gait and activity schedule of a sequences-corpus walker (long enough)
        base = sequence_plan(int(seed) * 1000 + 17, i, int(T * 16 / 15) + 4, 0, (W, H))
        z = float(np.exp(rng.uniform(np.log(z_lo), np.log(z_hi))))
        left = bool(rng.random() < 0.5)
        heading = (90.0 if left else 270.0) + rng.normal(0, 12)
        hv = np.radians(heading)
        fwd = np.array([-np.sin(hv), 0.0, -np.cos(hv)])
        step = np.linalg.norm(np.diff(base["pos"], axis=0), axis=1)[:T - 1]
        dist = np.concatenate([[0.0], np.cumsum(step)])
        # where the walker is half-way through the video: spread over the visible width
        half_w = z * (W / 2.0) / cam.f
        mid = np.array([rng.uniform(-0.8, 0.8) * half_w, 0.0, z])
        pos = mid[None] + (dist - dist[-1] / 2)[:, None] * fwd[None]
        plan = dict(base)
        plan.update({"id": f"p{i:02d}", "pos": pos, "heading": heading, "T": T, "split": "test"})
        people.append(plan)
    s_px = cam.f / np.median([p["pos"][:, 2].mean() for p in people]) if people else cam.f / 6.0
    feet_y = float(cam.project(np.array([0.0, 0.0, np.median([p["pos"][0, 2] for p in people]) if people else 6.0]))[1])
    horizon_y = float(cam.project(np.array([0.0, cam.height, 1e4]))[1])
    backdrop = street_background(W, H, rng, s_px, feet_y, horizon_y, [])
    light = {"light2d": np.array([0.4, -0.9]), "amb": 0.62, "gain": 1.0, "gamma": 1.0, "tint": (1.0, 1.0, 1.0)}
    return {"cam": cam, "people": people, "backdrop": backdrop, "light": light, "noise": cs["noise"],
            "tint": cs["tint"]}


def render_scene_frame(args) -> tuple[np.ndarray, list[dict]]:
    """Frame ``t``: the RGB image and one record per pedestrian at least half in view."""
    seed, t, st = args
    plan = scene_plan(seed, _key(st))
    W, H = st["size"]
    cam = plan["cam"]
    img = plan["backdrop"].copy()
    drawn = []
    for p in plan["people"]:
        person = sequence_person(p, t)
        place = Placement(p["pos"][t], p["heading"])
        parts, v = person_parts(person, place, cam)
        drawn.append((float(p["pos"][t][2]), p, person, place, parts, v))
    drawn.sort(key=lambda d: -d[0])          # far to near: nearer pedestrians paint over
    for d in drawn:
        draw_parts(img, d[4], plan["light"]["light2d"], plan["light"]["amb"])
    # who hides whom: the mask of everyone nearer than each pedestrian
    nearer = np.zeros((H, W), np.uint8)
    masks = [None] * len(drawn)
    for k in range(len(drawn) - 1, -1, -1):
        masks[k] = nearer.copy() if nearer.any() else None
        _mask_parts(nearer, drawn[k][4])
    records = []
    for k, (_, p, person, place, parts, v) in enumerate(drawn):
        full = parts_extent(parts, tags=BODY_TAGS)
        x0, y0 = max(full[0], 0.0), max(full[1], 0.0)
        x1, y1 = min(full[2], W - 1.0), min(full[3], H - 1.0)
        fh = full[3] - full[1]
        if x1 - x0 < 4 or y1 - y0 < MIN_VISIBLE * fh or (x1 - x0) < 0.3 * (full[2] - full[0]):
            continue
        j, jv, hands, hv = annotate(person, v, parts, masks[k])
        _, jv_self, _, _ = annotate(person, v, parts, None)
        inside = lambda q: (q[:, 0] >= 0) & (q[:, 0] <= W) & (q[:, 1] >= 0) & (q[:, 1] <= H)  # noqa: E731
        jv = np.where(inside(j), jv, 0)
        hv = np.where(inside(hands), hv, 0)
        gz, on_obj = gaze_pixel(person, v, np.random.default_rng([p["seed"], 7]), W, H)
        hidden = float(np.mean((jv == 1) & (jv_self == 2)))
        records.append(make_record(
            id=f"{p['id']}_f{t:04d}", image=f"images/{t:04d}.jpg", image_size=(W, H),
            box=(x0, y0, x1 - x0, y1 - y0), joints=j, joint_vis=jv, hands=hands, hand_vis=hv,
            objects=[o["kind"] if o is not None else "none" for o in person.objects], activity=person.activity,
            gaze_target=gz, viewpoint=_viewpoint(place), split="test", sequence=p["id"], frame=t,
            meta={"full_box": [round(float(full[0]), 1), round(float(full[1]), 1),
                               round(float(full[2] - full[0]), 1), round(float(fh), 1)],
                  "height_px": round(float(fh), 1), "distance_m": round(float(np.hypot(*p["pos"][t][[0, 2]])), 2),
                  "hidden_by_others": round(hidden, 3), "gaze_on_object": bool(on_obj)}))
    rng = item_rng(seed, "sequences", 900000 + t)
    img = camera_effects(img, rng, blur=0.45, noise=plan["noise"], tint=plan["tint"])
    return img, records


def open_video_writer(out: Path, fps: float, size: tuple[int, int]):
    """An OpenCV writer for ``out`` with suffix .mp4 (MPEG-4), else .avi (Motion-JPEG); returns
    (writer, path actually written)."""
    for suffix, code in ((".mp4", "mp4v"), (".avi", "MJPG")):
        path = out.with_suffix(suffix)
        w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*code), float(fps), tuple(int(v) for v in size))
        if w.isOpened():
            return w, path
        w.release()
    raise RuntimeError(f"OpenCV can write neither MPEG-4 nor Motion-JPEG video here (for {out})")


def generate_scene(profile: str = "smoke", seed: int = 0, out: str | Path | None = None, workers: int | None = None,
                   progress: bool = True, **overrides) -> Path:
    """Render the scene of ``profile`` (``overrides``: n_people, n_frames, size, depth_m, ...)
    and write video, ground truth and ``scene.json`` under ``out``; returns ``out``."""
    st = scene_settings(profile, **overrides)
    out = Path(out) if out is not None else paths.data_root() / "synthetic" / f"scene-{paths.run_name(profile, seed)}"
    out.mkdir(parents=True, exist_ok=True)
    W, H = st["size"]
    t0 = time.time()
    manifest = {"generator": "pedphone.scene", "generator_version": GENERATOR_VERSION, "scene_version": SCENE_VERSION,
                "profile": profile, "seed": int(seed), "settings": st,
                "description": "street scene, several pedestrians"}
    tmp_video = out / ".scene.partial"
    writer, vpath = open_video_writer(tmp_video, st["fps"], (W, H))
    final_video = out / f"scene{vpath.suffix}"
    jobs = [(int(seed), t, st) for t in range(int(st["n_frames"]))]
    workers = int(workers or 1)
    pool = _pool(workers) if workers > 1 else None
    n_rec = 0
    try:
        with DatasetWriter(out / "ground_truth", "sequences", manifest) as dw:
            plan = scene_plan(int(seed), _key(st))
            for p in plan["people"]:
                dw.add_sequence(p["id"], st["fps"], "test", n_frames=int(st["n_frames"]),
                                activities=[int(a) for a in p["pattern"]])
            frames = map(render_scene_frame, jobs) if pool is None else pool.imap(render_scene_frame, jobs, chunksize=4)
            for img, recs in tqdm(frames, total=len(jobs), desc="scene", disable=not progress, leave=False):
                writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
                data = encode_image(img, ".jpg", 90)
                for k, r in enumerate(recs):
                    dw.add(r, data if k == 0 else None)
                n_rec += len(recs)
    finally:
        writer.release()
        if pool is not None:
            pool.terminate()
            pool.join()
    vpath.replace(final_video)
    write_json(out / "scene.json", {**manifest, "video": final_video.name, "fps": st["fps"],
                                    "n_frames": int(st["n_frames"]), "n_records": n_rec})
    if progress:
        print(f"scene: {st['n_people']} pedestrians, {st['n_frames']} frames {W}x{H}, {n_rec} person-frames "
              f"in {time.time() - t0:.1f} s -> {final_video} and {out / 'ground_truth'}")
    return out


def load_scene(root: str | Path):
    """(scene.json dict, ground-truth PedestrianSet, video path) of a generated scene."""
    root = Path(root)
    meta_path = root / "scene.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"{root}: no scene.json (write a scene with `python -m pedphone_lib generate --scene`)")
    meta = json.loads(meta_path.read_text())
    return meta, load_dataset(root / "ground_truth"), root / meta["video"]
