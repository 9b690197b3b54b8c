"""Training the gaze pathway on the GazeFollow stand-in corpus (paper IV-C).

Each example is one annotated person: a head crop and the head's cell on the 13x13 grid
of the gaze frame go in (:mod:`pedphone_lib.gaze.heads`), the cell holding the gaze point
comes out.  The target is a Gaussian of ``sigma`` cells around the gaze point's grid
position (normalised to sum one), and the loss is the cross-entropy between it and the
softmax map:

    L = - sum_c t_c log softmax(z)_c ,

which, up to the target's own entropy, is the KL divergence from target to prediction.
Augmentation: a horizontal flip (crop mirrored, head and target columns c -> 12 - c) and,
with ``views`` > 1, extra crops cut from jittered head/neck joints so the network does
not depend on joints as exact as the annotations (at use time they come from the pose
estimator).

:func:`fit_or_load` caches the trained network in a checkpoint keyed by a hash of the
settings, the seed and the training data; an unchanged key reuses it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from .. import checkpoints, profiles
from ..data.schema import read_image
from ..keys import dataset_key, json_key
from .heads import (HEAD, HeadGeometry, NECK, cell_index, crop_heads, gaze_frames, head_boxes, target_maps, to_frame_uv,
                    uv_to_cell)
from .network import GRID, GazeNet, N_CELLS, crops_to_tensor, default_device

SETTINGS = profiles.by_profile("gaze")
"""The profiles' training settings (profiles.py).  ``crop_px``/``width``/``fc``/``dropout``/``batchnorm``: the network;
``views``: crops per training person (the first from the annotated joints, the others
from head/neck joints moved by Gaussian noise of ``joint_jitter`` x head-neck distance);
``sigma``: target spread in cells; ``holdout_fraction``: share of people kept out of
training for evaluation when the corpus has no split of its own; ``frame_scale``,
``head_scale``: see :class:`~pedphone_lib.gaze.heads.HeadGeometry`."""


def geometry_from_settings(settings: dict) -> HeadGeometry:
    base = HeadGeometry()
    return HeadGeometry(**{k: type(getattr(base, k))(settings[k]) for k in base.to_dict() if k in settings})


def settings_for(profile: str, **overrides) -> dict:
    """A copy of the profile's settings with ``overrides`` applied (None values ignored; an
    unknown key refused): :func:`pedphone_lib.profiles.settings` of the ``"gaze"`` section."""
    return profiles.settings(profile, "gaze", **overrides)


# ----------------------------------------------------------------------------- the data
def holdout_split(dataset, fraction: float = 0.2, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Indices (train, held_out) of a gaze corpus.  If the corpus marks a ``train`` split
    and another split, those are used; otherwise a seeded random ``fraction`` is held out."""
    split = np.asarray(dataset.split)
    if (split == "train").any() and (split != "train").any():
        return np.flatnonzero(split == "train"), np.flatnonzero(split != "train")
    n = len(split)
    perm = np.random.default_rng(seed).permutation(n)
    k = int(round(fraction * n))
    return np.sort(perm[k:]), np.sort(perm[:k])


def prepare_examples(dataset, index, geometry: HeadGeometry, views: int = 1, joint_jitter: float = 0.0,
                     seed: int = 0, progress: bool = False, desc: str = "head crops") -> dict:
    """Cut head crops and make targets for the people ``index`` of a gaze corpus.

    Each image is read once.  People without a gaze target or a usable head joint are
    skipped.  Returns a dict of arrays over the M kept examples: ``crops (M, S, S, 3)``
    uint8, ``head_cell (M,)`` flat cell of the head, ``target_uv (M, 2)`` gaze point in
    frame coordinates, ``row (M,)`` index into ``dataset``, ``view (M,)`` (0 = annotated
    joints).
    """
    index = np.asarray(index, dtype=np.int64)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 4041]))
    out = {k: [] for k in ("crops", "head_cell", "target_uv", "row", "view")}
    frames_all = gaze_frames(dataset.boxes[index], geometry.frame_scale)
    noise = rng.standard_normal((len(index), max(views - 1, 0), 2, 2))
    for k, i in enumerate(tqdm(index, desc=desc, disable=not progress, leave=False)):
        g = dataset.gaze_target[i]
        if not np.isfinite(g).all():
            continue
        img = None
        for v in range(views):
            j = np.array(dataset.joints[i], dtype=np.float64)
            if v > 0:
                d = np.linalg.norm(j[HEAD] - j[NECK])
                if not np.isfinite(d) or d <= 1e-6:
                    d = 0.1 * dataset.boxes[i, 3]
                j[[HEAD, NECK]] += joint_jitter * d * noise[k, v - 1]
            size = np.array([dataset.image_size[i]], dtype=np.float64)
            centres, sides, valid = head_boxes(j[None], dataset.boxes[i:i + 1], size, geometry)
            if not valid[0]:
                continue
            if img is None:
                img = read_image(dataset.image_paths[i])
            crops, _ = crop_heads([img], j[None], dataset.boxes[i:i + 1], geometry)
            fr = frames_all[k:k + 1]
            out["crops"].append(crops[0])
            out["head_cell"].append(int(cell_index(uv_to_cell(to_frame_uv(j[None, HEAD], fr)))[0]))
            out["target_uv"].append(to_frame_uv(g[None], fr)[0])
            out["row"].append(int(i))
            out["view"].append(v)
    if not out["crops"]:
        raise ValueError(f"{getattr(dataset, 'root', 'dataset')}: none of the {len(index)} people has a gaze "
                         "target and a head joint inside the image; nothing to train or evaluate on")
    return {"crops": np.stack(out["crops"]), "head_cell": np.array(out["head_cell"], np.int64),
            "target_uv": np.array(out["target_uv"], np.float64), "row": np.array(out["row"], np.int64),
            "view": np.array(out["view"], np.int64)}


def data_hash(dataset, index=None) -> str:
    """Key of what training reads (:func:`~pedphone_lib.keys.dataset_key`): ids, boxes, joints,
    gaze targets, image sizes, splits and the image files' bytes of the rows ``index``."""
    return dataset_key(dataset, ("boxes", "joints", "gaze_target", "image_size", "split"), rows=index, length=64)


def run_key(settings: dict, seed: int, dhash: str) -> str:
    return json_key({"settings": settings, "seed": int(seed), "data": dhash}, length=64)


# ----------------------------------------------------------------------------- training
def _flip_cells(cells: torch.Tensor) -> torch.Tensor:
    return (cells // GRID) * GRID + (GRID - 1 - cells % GRID)


def _batch(ex: dict, idx: torch.Tensor, targets: torch.Tensor, flip: torch.Tensor | None, device):
    crops = crops_to_tensor(ex["crops_t"][idx]).to(device)
    cells = ex["cells_t"][idx]
    t = targets[idx]
    if flip is not None and flip.any():
        crops[flip] = crops[flip].flip(-1)
        cells = torch.where(flip, _flip_cells(cells), cells)
        t = t.clone()
        t[flip] = t[flip].reshape(-1, GRID, GRID).flip(-1).reshape(-1, N_CELLS)
    head = F.one_hot(cells, N_CELLS).float().to(device)
    return crops, head, t.to(device)


def _tensors(ex: dict, sigma: float) -> torch.Tensor:
    ex["crops_t"] = torch.from_numpy(ex["crops"])
    ex["cells_t"] = torch.from_numpy(ex["head_cell"])
    return torch.from_numpy(target_maps(ex["target_uv"], sigma))


def soft_cross_entropy(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Mean over rows of -sum_c t_c log softmax(z)_c."""
    return -(targets * F.log_softmax(logits, dim=1)).sum(1).mean()


@torch.no_grad()
def predict_maps(net: GazeNet, crops: np.ndarray, head_cell: np.ndarray, device=None,
                 batch_size: int = 256) -> np.ndarray:
    """Maps (N, 13, 13) float32 (softmax, each sums to one) for crops and head cells."""
    device = default_device(device)
    net.eval()
    out = []
    for s in range(0, len(crops), batch_size):
        c = crops_to_tensor(crops[s:s + batch_size]).to(device)
        h = F.one_hot(torch.as_tensor(head_cell[s:s + batch_size]), N_CELLS).float().to(device)
        out.append(torch.softmax(net(c, h), dim=1).cpu())
    return torch.cat(out).reshape(-1, GRID, GRID).numpy().astype(np.float32)


def train_network(train_ex: dict, settings: dict, seed: int = 0, device=None, held_ex: dict | None = None,
                  progress: bool = True) -> tuple[GazeNet, dict]:
    """Train a fresh :class:`GazeNet` on prepared examples (see :func:`prepare_examples`).

    Returns the network (eval mode, on ``device``) and a history dict with per-epoch
    ``train_loss`` and, if ``held_ex`` is given, ``held_loss`` and ``held_within1``.
    """
    device = default_device(device)
    torch.manual_seed(int(seed))
    gen = torch.Generator().manual_seed(int(seed))
    net = GazeNet(settings["crop_px"], settings["width"], tuple(settings["fc"]), settings["dropout"],
                  settings.get("batchnorm", True)).to(device)
    targets = _tensors(train_ex, settings["sigma"])
    n = len(targets)
    bs = int(settings["batch_size"])
    steps = int(settings["epochs"]) * ((n + bs - 1) // bs)
    opt = torch.optim.AdamW(net.parameters(), lr=settings["lr"], weight_decay=settings["weight_decay"])
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=settings["lr"], total_steps=max(steps, 1),
                                                pct_start=0.15)
    hist = {"train_loss": [], "held_loss": [], "held_within1": []}
    if held_ex is not None:
        held_t = _tensors(held_ex, settings["sigma"])
    bar = tqdm(range(int(settings["epochs"])), desc="training gaze pathway", disable=not progress)
    for _ in bar:
        net.train()
        perm = torch.randperm(n, generator=gen)
        flips = torch.rand(n, generator=gen) < 0.5 if settings.get("flip", True) else None
        tot = 0.0
        for s in range(0, n, bs):
            idx = perm[s:s + bs]
            crops, head, t = _batch(train_ex, idx, targets, None if flips is None else flips[idx], device)
            loss = soft_cross_entropy(net(crops, head), t)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(idx)
        hist["train_loss"].append(tot / n)
        post = {"loss": f"{tot / n:.3f}"}
        if held_ex is not None:
            maps = predict_maps(net, held_ex["crops"], held_ex["head_cell"], device)
            hl = float(-(held_t.numpy() * np.log(maps.reshape(-1, N_CELLS) + 1e-12)).sum(1).mean())
            w1 = gaze_accuracy(maps, held_ex["target_uv"])["within1"]
            hist["held_loss"].append(hl)
            hist["held_within1"].append(w1)
            post.update(held=f"{hl:.3f}", within1=f"{w1:.2f}")
        bar.set_postfix(post)
    net.eval()
    return net, hist


def train_gaze(dataset, settings: dict, seed: int = 0, device=None, progress: bool = True,
               train_index=None, held_index=None) -> tuple[GazeNet, dict]:
    """Train the gaze pathway on a gaze corpus (a :class:`~pedphone_lib.data.PedestrianSet`
    whose rows carry a head and neck joint, a box and a ``gaze_target`` in image px).

    ``train_index`` / ``held_index`` pick the rows (default :func:`holdout_split`).  Returns
    the trained network and an info dict: ``history``, ``geometry`` (dict), ``train_index``,
    ``held_index``, ``n_train_examples``, ``data_hash``.
    """
    geom = geometry_from_settings(settings)
    if train_index is None:
        train_index, h = holdout_split(dataset, settings.get("holdout_fraction", 0.2), seed)
        held_index = h if held_index is None else held_index
    train_ex = prepare_examples(dataset, train_index, geom, int(settings["views"]), settings["joint_jitter"],
                                seed, progress, "head crops (train)")
    held_ex = None
    if held_index is not None and len(held_index):
        held_ex = prepare_examples(dataset, held_index, geom, 1, 0.0, seed, progress, "head crops (held out)")
    net, hist = train_network(train_ex, settings, seed, device, held_ex, progress)
    info = {"history": hist, "geometry": geom.to_dict(), "train_index": np.asarray(train_index).tolist(),
            "held_index": [] if held_index is None else np.asarray(held_index).tolist(),
            "n_train_examples": int(len(train_ex["crops"])), "data_hash": data_hash(dataset, train_index)}
    return net, info


GAZE_FORMAT = "pedphone-gaze/1"


def save_checkpoint(path, net: GazeNet, info: dict, settings: dict, seed: int, key: str) -> Path:
    """Write the gaze network with its geometry, settings, seed, key and history
    (:func:`pedphone_lib.checkpoints.write`)."""
    obj = {"format": GAZE_FORMAT, "state_dict": {k: v.detach().cpu() for k, v in net.state_dict().items()},
           "net": net.config(), "geometry": info["geometry"], "settings": {k: (list(v) if isinstance(v, tuple) else v)
                                                                           for k, v in settings.items()},
           "seed": int(seed), "key": key, "data_hash": info["data_hash"], "history": info["history"],
           "train_index": info["train_index"], "held_index": info["held_index"],
           "n_train_examples": info["n_train_examples"]}
    return checkpoints.write(path, obj)


def load_checkpoint(path) -> dict:
    """The checkpoint dict of :func:`save_checkpoint` (:func:`pedphone_lib.checkpoints.read`)."""
    return checkpoints.read(path, GAZE_FORMAT, "gaze checkpoint")


def net_from_checkpoint(ck: dict, device=None) -> GazeNet:
    cfg = ck["net"]
    net = GazeNet(cfg["crop_px"], cfg["width"], tuple(cfg["fc"]), cfg["dropout"], cfg.get("batchnorm", False))
    net.load_state_dict(ck["state_dict"])
    return net.to(default_device(device)).eval()


def fit_or_load(path, dataset, settings: dict, seed: int = 0, device=None, progress: bool = True,
                force: bool = False, log=print) -> tuple[GazeNet, dict, bool]:
    """Train (:func:`train_gaze`) and save to ``path`` atomically, or reuse ``path`` when it
    was made with the same settings, seed and data.  Returns (net, checkpoint dict, reused)."""
    train_index, held_index = holdout_split(dataset, settings.get("holdout_fraction", 0.2), seed)
    key = run_key(settings, seed, data_hash(dataset, train_index))

    def train():
        net, info = train_gaze(dataset, settings, seed, device, progress, train_index, held_index)
        return net, info

    def save(model, p):
        save_checkpoint(p, *model, settings, seed, key)

    ck, reused = checkpoints.train_or_load(path, key, load_checkpoint, lambda c: c.get("key"), train, save,
                                           force=force, log=log)
    if reused:
        return net_from_checkpoint(ck, device), ck, True
    return ck[0], load_checkpoint(path), False


# --------------------------------------------------------------------------- evaluation
def peak_cells(maps) -> np.ndarray:
    """(N, 13, 13) maps -> (N, 2) ``(col, row)`` of each map's maximum (first on ties)."""
    maps = np.asarray(maps)
    flat = maps.reshape(len(maps), -1).argmax(1)
    return np.stack([flat % GRID, flat // GRID], axis=1)


def gaze_accuracy(maps, target_uv) -> dict:
    """How well maps (N, 13, 13) locate gaze points given in frame coordinates (N, 2).

    ``within1``: fraction whose peak cell is at most one cell from the target's cell in
    both directions (a 3x3 neighbourhood); ``exact``: fraction on the very cell;
    ``mean_cell_dist``: mean Euclidean distance in cells between the peak and the target
    cell; ``n``.
    """
    pk = peak_cells(maps)
    tc = uv_to_cell(target_uv)
    d = pk - tc
    cheb = np.abs(d).max(1)
    return {"within1": float(np.mean(cheb <= 1)), "exact": float(np.mean(cheb == 0)),
            "mean_cell_dist": float(np.mean(np.linalg.norm(d, axis=1))), "n": int(len(pk))}


def constant_maps(cell: int, n: int) -> np.ndarray:
    """n copies of a map with all mass on one flat cell (a baseline's prediction)."""
    m = np.zeros((n, N_CELLS), np.float32)
    m[:, int(cell)] = 1.0
    return m.reshape(n, GRID, GRID)


def mean_target_map(target_uv, sigma: float = 1.0) -> np.ndarray:
    """The average training target map (13, 13): the 'everyone looks at the usual place' baseline."""
    return target_maps(target_uv, sigma).mean(0).reshape(GRID, GRID)
