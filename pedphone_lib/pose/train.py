"""Training the Convolutional Pose Machine: samples, targets, the per-stage loss, the loop.

:func:`train_cpm` is the one training entry point; pre-training on the MPII stand-in and
fine-tuning on the pedestrians are the same loop with the ``"pretrain"`` or
``"finetune"`` block of the settings (and, for fine-tuning, an initial model).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from sklearn.cluster import KMeans
from tqdm import tqdm

from ..constants import N_JOINTS
from ..device import default_device
from .augment import augment_batch
from .checkpoint import read_checkpoint
from .cpm import CPM, STRIDE, build, normalise
from .crops import crop_inputs
from .heatmaps import apply_affine, crop_to_heatmap, render_targets
from .settings import PHASES, margin_of, model_config, resolve_settings

# Bumped whenever a change in this package changes what a training run produces, so that
# stored checkpoints made by older code are retrained instead of reused.
TRAIN_VERSION = 2


# ------------------------------------------------------------------------------ samples
@dataclass
class PoseSamples:
    """Training crops held in memory.

    crops uint8 (N, Hc, Wc, 3) context crops; joints float (N, J, 2) in context-crop px
    (NaN = not labelled); affines (N, 2, 3) image px -> context-crop px; ids (N,) str;
    views (N,) body yaw in degrees (NaN or None when unknown), for the optional facing head.
    """

    crops: np.ndarray
    joints: np.ndarray
    affines: np.ndarray
    ids: np.ndarray
    views: np.ndarray | None = None  # (N,) body yaw in degrees (0 = facing the camera), NaN unknown

    def __len__(self) -> int:
        return len(self.crops)


def _as_arrays(data):
    """(images or paths, boxes (N,4), joints (N,J,2), ids, views (N,)) from a PedestrianSet or a dict."""
    if hasattr(data, "image_paths") and hasattr(data, "boxes"):
        joints = np.array(data.joints, float)
        vis = np.asarray(getattr(data, "joint_vis", np.full(joints.shape[:2], 2)))
        joints[vis == 0] = np.nan
        views = np.asarray(getattr(data, "viewpoint", np.full(len(joints), np.nan)), float)
        return list(data.image_paths), np.asarray(data.boxes, float), joints, np.asarray(data.ids).astype(str), views
    if isinstance(data, dict):
        imgs = data.get("images", data.get("image_paths"))
        if imgs is None:
            raise ValueError("training data dict needs 'images' (RGB arrays) or 'image_paths'")
        boxes = np.asarray(data["boxes"], float)
        joints = np.asarray(data["joints"], float)
        ids = np.asarray(data.get("ids", np.arange(len(boxes)))).astype(str)
        views = np.asarray(data.get("viewpoint", np.full(len(boxes), np.nan)), float)
        return list(imgs), boxes, joints, ids, views
    raise TypeError(f"cannot train on {type(data).__name__}: pass a PedestrianSet, a dict or PoseSamples")




def prepare_samples(data, settings: str | dict = "full") -> PoseSamples:
    """Context crops and crop-frame joints for training (data: PedestrianSet, dict or PoseSamples)."""
    if isinstance(data, PoseSamples):
        return data
    st = resolve_settings(settings)
    images, boxes, joints, ids, views = _as_arrays(data)
    if joints.ndim != 3 or joints.shape[1:] != (N_JOINTS, 2) or len(joints) != len(boxes):
        raise ValueError(f"joints must be (N, {N_JOINTS}, 2) for {len(boxes)} boxes, got {joints.shape}")
    if len(boxes) == 0:
        raise ValueError("no pedestrians to train on")
    crops, affines = crop_inputs(images, boxes, st, margin_of(st))
    return PoseSamples(crops=crops, joints=apply_affine(affines, joints), affines=affines, ids=ids, views=views)


def make_batch(samples: PoseSamples, idx: np.ndarray, st: dict, rng: np.random.Generator,
               augment: bool = True, with_points: bool = False):
    """(inputs uint8 (B, H, W, 3), targets (B, J+1, Hh, Wh), weights (B, J+1)) for rows idx,
    plus the joints in heatmap px (B, J, 2), NaN where unsupervised, with ``with_points``."""
    inputs, pts, warps = augment_batch(samples.crops[idx], samples.joints[idx], st["input_size"],
                                       margin_of(st), rng, st["aug"] if augment else None)
    h, w = st["input_size"]
    hh, wh = h // STRIDE, w // STRIDE
    hm = apply_affine(crop_to_heatmap(STRIDE), pts)
    # a joint that augmentation (or a crouching pose) put outside the crop is not supervised
    outside = (hm[..., 0] < -0.5) | (hm[..., 0] > wh - 0.5) | (hm[..., 1] < -0.5) | (hm[..., 1] > hh - 0.5)
    hm[outside] = np.nan
    targets, weights = render_targets(hm, (hh, wh), st["sigma"], float(st.get("limb_sigma", 0.0)))
    if with_points:
        # facing target (cos, sin) of the body yaw; a mirror image turns yaw t into -t
        v = np.full(len(idx), np.nan) if samples.views is None else np.deg2rad(samples.views[idx])
        flipped = np.linalg.det(warps[:, :, :2]) < 0
        view = np.stack([np.cos(v), np.where(flipped, -1.0, 1.0) * np.sin(v)], axis=1)
        return inputs, targets, weights, hm.astype(np.float32), view.astype(np.float32)
    return inputs, targets, weights


# --------------------------------------------------------------------------------- loss
def soft_argmax(maps: torch.Tensor, beta: float) -> torch.Tensor:
    """Expected (x, y) of ``softmax(beta * map)`` over each map: (B, C, H, W) -> (B, C, 2) cells."""
    b, c, h, w = maps.shape
    p = torch.softmax(beta * maps.reshape(b, c, h * w), dim=-1).reshape(b, c, h, w)
    xs = torch.arange(w, dtype=maps.dtype, device=maps.device)
    ys = torch.arange(h, dtype=maps.dtype, device=maps.device)
    return torch.stack([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=-1)


def cpm_loss(outputs: list[torch.Tensor], targets: torch.Tensor, weights: torch.Tensor,
             mode: str = "mse", trim: float = 0.0, points: torch.Tensor | None = None,
             coord_weight: float = 0.0, beta: float = 10.0, hard_k: int = 0,
             easy_weight: float = 0.0) -> tuple[torch.Tensor, list[float]]:
    """Sum over stages of the weighted mean squared belief-map error (intermediate supervision).

    Args:
        outputs: T tensors (B, C, Hh, Wh); targets (B, C, Hh, Wh); weights (B, C), 0 for
            unlabelled joints; C = J + 1 (joints, background) or J + 1 + L with limb maps.
        mode: ``"mse"``, or ``"trimmed"``: in every batch the fraction ``trim`` of labelled
            joints with the largest error (summed over stages) is left out, so a few wrong
            keypoints (noisy automatic labels) cannot dominate the gradient; or ``"ohkm"``
            (online hard keypoint mining, Chen et al. 2018): in every crop only the
            ``hard_k`` labelled joints with the largest error (summed over stages) weigh
            more and the others ``easy_weight``; the weights of a crop's joints still sum
            to J, so the loss keeps its scale.  Head, neck and shoulders are found early;
            the rare raised arms of a phone call or a wave stay wrong, and with plain MSE
            their gradient is outvoted by the easy joints.
        hard_k: joints per crop counted as hard by ``"ohkm"`` (>= J: the plain loss).
        easy_weight: weight of the other joints, in [0, 1]: 0 supervises the hard ones only
            (Chen et al.), 0.5 is the mean of that loss and the plain one, 1 the plain loss.
    Returns:
        the loss to minimise, and the per-stage losses as floats.
    """
    if mode not in ("mse", "trimmed", "ohkm"):
        raise ValueError(f"loss mode must be 'mse', 'trimmed' or 'ohkm', got {mode!r}")
    per = torch.stack([((o - targets) ** 2).mean(dim=(2, 3)) for o in outputs])  # (T, B, C)
    w = weights
    if mode == "trimmed" and trim > 0:
        # joints only: the background and limb maps stay supervised
        joint = per.sum(0)[:, :N_JOINTS].detach()
        lab = w[:, :N_JOINTS] > 0
        if int(lab.sum()) > 1:
            thr = torch.quantile(joint[lab], 1.0 - float(trim))
            keep = (joint <= thr).to(w.dtype)
            w = torch.cat([w[:, :N_JOINTS] * keep, w[:, N_JOINTS:]], dim=1)
    if not 0.0 <= easy_weight <= 1.0:
        raise ValueError(f"easy_weight must be in [0, 1], got {easy_weight}")
    if mode == "ohkm" and 0 < hard_k < N_JOINTS:
        joint = torch.where(w[:, :N_JOINTS] > 0, per.sum(0)[:, :N_JOINTS].detach(),
                            torch.full_like(w[:, :N_JOINTS], -1.0))
        top = joint.topk(int(hard_k), dim=1).indices
        keep = torch.zeros_like(joint).scatter_(1, top, 1.0)
        e = float(easy_weight)
        scale = keep * ((N_JOINTS - (N_JOINTS - hard_k) * e) / hard_k) + (1.0 - keep) * e
        w = torch.cat([w[:, :N_JOINTS] * scale, w[:, N_JOINTS:]], dim=1)
    # trimmed joints leave the denominator; mined weights are a reweighting and keep it
    den = (w if mode == "trimmed" else weights).sum().clamp_min(1.0)
    stage = (per * w).sum(dim=(1, 2)) / den
    total = stage.sum()
    if coord_weight > 0 and points is not None:
        # optional auxiliary term: L1 distance (in heatmap heights) between the soft-argmax
        # of every stage's joint maps and the true joint, a dense signal that moves the mass
        wj = w[:, :N_JOINTS]
        tgt = torch.nan_to_num(points)
        hh = outputs[0].shape[2]
        for o in outputs:
            d = (soft_argmax(o[:, :N_JOINTS], beta) - tgt).abs().sum(-1) / hh
            total = total + coord_weight * (d * wj).sum() / wj.sum().clamp_min(1.0)
    return total, [float(s) for s in stage.detach()]


# --------------------------------------------------------------------------------- loop
def _init_model(init, st: dict, device) -> CPM:
    cfg = model_config(st)
    if init is None:
        return build(cfg).to(device)
    if isinstance(init, (str, Path)):
        init = read_checkpoint(init)[0]
    if hasattr(init, "model") and isinstance(init.model, CPM):
        init = init.model
    if isinstance(init, CPM):
        if dict(init.config, input_size=tuple(init.config["input_size"])) != cfg:
            raise ValueError(f"initial model config {init.config} differs from the settings' {cfg}")
        m = build(init.config)
        m.load_state_dict(init.state_dict())
        return m.to(device)
    if isinstance(init, dict):
        m = build(cfg)
        m.load_state_dict(init)
        return m.to(device)
    raise TypeError(f"init must be None, a path, a PoseEstimator, a CPM or a state dict, got {type(init).__name__}")


def pose_balance_weights(samples: PoseSamples, power: float, seed: int = 0, n_clusters: int = 12) -> np.ndarray | None:
    """Sampling probabilities (N,) that draw rare poses more often, or None for uniform.

    The crop-frame joints, relative to the neck and divided by the crop height, are
    clustered (k-means, ``n_clusters``); a sample's weight is its cluster's size to the
    power ``-power`` (0: uniform, 1: every cluster equally often).  Street pedestrians
    mostly walk with their arms down, so without this the rarer raised arms of a phone
    call or of a hand at the face are seen a few times per epoch.
    """
    if power <= 0 or len(samples) < 2 * n_clusters:
        return None

    h = float(samples.crops.shape[1])
    rel = (samples.joints - samples.joints[:, 1:2]) / h
    x = np.nan_to_num(rel.reshape(len(rel), -1), nan=0.0)
    lab = KMeans(n_clusters, n_init=4, random_state=seed).fit_predict(x)
    size = np.bincount(lab, minlength=n_clusters).astype(float)
    w = size[lab] ** -power
    return w / w.sum()


def train_cpm(data, settings: str | dict = "full", init=None, *, phase: str = "finetune",
              epochs: int | None = None, lr: float | None = None, batch_size: int | None = None,
              loss: str | None = None, trim: float | None = None, seed: int = 0, device=None,
              progress: bool = True, desc: str | None = None, callback=None) -> tuple[CPM, dict]:
    """Train (or fine-tune) a CPM on person crops.

    Args:
        data: a ``PedestrianSet`` (every row is used: pass ``ps.where("train")``), a dict with
            ``images`` (RGB arrays) or ``image_paths``, ``boxes`` (N, 4) and ``joints`` (N, 8, 2)
            image px with NaN for missing joints, or prepared :class:`PoseSamples`.
        settings: profile name or dict (see :data:`SETTINGS`).
        init: starting weights (path to a checkpoint, ``PoseEstimator``, ``CPM``, state dict) or
            None for a fresh network.
        phase: which block of the settings gives epochs / lr / loss (``"pretrain"`` or
            ``"finetune"``); keyword arguments override it.
        loss, trim: ``"mse"`` or ``"trimmed"`` with the trimmed fraction (see :func:`cpm_loss`).
        callback: called as ``callback(epoch, model)`` after every epoch (the model is put
            back in training mode afterwards), e.g. to track a validation score.
    Returns:
        the trained model (eval mode) and a history dict: ``loss`` per iteration (sum over
        stages), ``stage_loss`` (iterations, T), ``epoch_loss``, ``seconds``, ``n_samples``,
        ``iterations``, ``phase``.
    """
    if phase not in PHASES:
        raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
    st = resolve_settings(settings)
    ph = dict(st[phase])
    for k, v in dict(epochs=epochs, lr=lr, loss=loss, trim=trim).items():
        if v is not None:
            ph[k] = v
    if st["aug"] and isinstance(ph.get("aug"), dict):  # a phase may change some augmentation strengths
        st = dict(st, aug={**st["aug"], **ph["aug"]})
    bs = int(batch_size or st["batch_size"])
    dev = default_device(device)
    t0 = time.perf_counter()
    samples = prepare_samples(data, st)
    t_prep = time.perf_counter() - t0
    n = len(samples)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = _init_model(init, st, dev)
    model.train()
    bs = min(bs, n)
    per_epoch = max(1, n // bs)
    n_iter = max(int(ph["epochs"]) * per_epoch, int(ph.get("min_iters", 0)))
    opt = torch.optim.AdamW(model.parameters(), lr=float(ph["lr"]), weight_decay=1e-4)
    warm = max(1, n_iter // 20)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda i: min(1.0, (i + 1) / warm) * 0.5 * (1 + math.cos(math.pi * min(i, n_iter) / n_iter)))
    hist = {"loss": [], "stage_loss": [], "epoch_loss": [], "phase": phase, "n_samples": n,
            "iterations": n_iter, "batch_size": bs, "prep_seconds": t_prep}
    bar = None
    if progress:
        bar = tqdm(total=n_iter, desc=desc or phase, leave=True, mininterval=1.0)
    it, epoch_losses = 0, []
    p_draw = pose_balance_weights(samples, float(ph.get("balance", 0.0)), seed)

    def draw():
        return rng.permutation(n) if p_draw is None else rng.choice(n, size=n, replace=True, p=p_draw)

    perm, pos = draw(), 0
    while it < n_iter:
        if pos + bs > n:
            hist["epoch_loss"].append(float(np.mean(epoch_losses)) if epoch_losses else float("nan"))
            epoch_losses = []
            perm, pos = draw(), 0
            if callback is not None:
                callback(len(hist["epoch_loss"]), model)
                model.train()
        idx = np.sort(perm[pos:pos + bs])
        pos += bs
        inputs, targets, weights, pts, view_t = make_batch(samples, idx, st, rng, augment=True, with_points=True)
        x = normalise(torch.from_numpy(inputs)).to(dev)
        out, view = model.forward_all(x)
        total, stage = cpm_loss(out, torch.from_numpy(targets).to(dev), torch.from_numpy(weights).to(dev),
                                mode=ph["loss"], trim=float(ph.get("trim", 0.0)),
                                points=torch.from_numpy(pts).to(dev),
                                coord_weight=float(ph.get("coord_weight", 0.0)), hard_k=int(ph.get("hard_k", 0)),
                                easy_weight=float(ph.get("easy_weight", 0.0)))
        vw = float(ph.get("view_weight", 0.0))
        if view is not None and vw > 0:
            vt = torch.from_numpy(view_t).to(dev)
            known = torch.isfinite(vt[:, 0])
            if bool(known.any()):
                total = total + vw * ((view[known] - vt[known]) ** 2).sum(1).mean()
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        sched.step()
        it += 1
        hist["loss"].append(float(total.detach()))
        hist["stage_loss"].append(stage)
        epoch_losses.append(hist["loss"][-1])
        if bar is not None:
            bar.update(1)
            if it % 5 == 0 or it == n_iter:
                bar.set_postfix(loss=f"{np.mean(hist['loss'][-20:]):.4f}")
    if epoch_losses:
        hist["epoch_loss"].append(float(np.mean(epoch_losses)))
    if bar is not None:
        bar.close()
    model.eval()
    hist["seconds"] = time.perf_counter() - t0
    return model, hist


__all__ = ["PoseSamples", "TRAIN_VERSION", "cpm_loss", "make_batch", "prepare_samples", "train_cpm"]
