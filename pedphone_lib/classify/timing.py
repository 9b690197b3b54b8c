"""Time per pedestrian of the single-frame pipeline after pose (paper VI-A: ~4 ms at K = 100).

Three parts are timed separately, all from estimated joints:

* ``hand_features``: HOG of each hand's scanned sub-windows (``ExemplarSVMEnsemble.features``);
* ``gaze_features``: the gaze pathway network on the head crop;
* ``classify``: pose feature, k-d tree query, the K neighbours' exemplar templates on the
  query's hand features, evidence terms (eqs. 7-9) and the fusion SVM.

Each is measured batched (all pedestrians in one call, time / N) and one pedestrian at a
time.  The ``loop`` baseline does the ``classify`` part per pedestrian as plain Python loops:
each of the K neighbours' exemplars is run on its own through the ensemble's reference
per-exemplar scorer, and the evidence is accumulated neighbour by neighbour.
"""
from __future__ import annotations

import contextlib
import time

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from ..gaze.heads import crop_heads, head_cells
from ..gaze.network import N_CELLS, crops_to_tensor
from ..hands.esvm.windows import candidate_windows
from ..hands.hog import hog_features
from ..hands.window import crop_patches
from . import evidence as ev
from .features import pose_features
from .pipeline import ActivityClassifier, ensemble_hand_scores


CPU_TIMES: dict = {}


def _ms_per(fn, n: int, repeats: int, key: str | None = None) -> float:
    """Best wall-clock ms per item over ``repeats`` runs; the process CPU time of the same
    run goes to ``CPU_TIMES[key]`` (on a shared machine the CPU time is the steadier)."""
    best, cpu = np.inf, np.inf
    for _ in range(max(1, repeats)):
        t, c = time.perf_counter(), time.process_time()
        fn()
        w, c = time.perf_counter() - t, time.process_time() - c
        if w < best:
            best, cpu = w, c
    if key:
        CPU_TIMES[key] = 1000.0 * cpu / max(n, 1)
    return 1000.0 * best / max(n, 1)


def classify_loop(clf: ActivityClassifier, hand_feats, joints, boxes, gaze) -> np.ndarray:
    """The plain-loop baseline for ONE pedestrian (index 0 of the inputs): classes (1,)."""
    ens = clf.ensemble
    X = pose_features(joints[:1], boxes[:1])
    _, idx = clf.evidence_.neighbours(X, clf.K_)
    idx = idx[0]
    K = len(idx)
    p = np.zeros((K, 2))
    phone = np.zeros((K, 2), bool)
    for k in range(K):
        for h in range(2):
            e = clf.exemplars_.ped_exemplar[idx[k], h]
            if e < 0:
                continue
            p[k, h] = ens.score_features_loop(hand_feats, exemplars=[e])[0, h, 0]
            phone[k, h] = clf.exemplars_.is_phone[e]
    g, hnd, pr = ev.evidence_loop(np.asarray(gaze[0], float), clf.H_[idx], clf.y_[idx], p[:, 0], p[:, 1],
                                  phone[:, 0], phone[:, 1])
    terms = {"gaze": np.array([g]), "hand": np.array([hnd]), "prior": np.array([pr])}
    terms["scores"] = np.concatenate([terms["gaze"], terms["hand"], terms["prior"]], axis=1)
    return clf.decide(terms)


def time_after_pose(clf: ActivityClassifier, images, joints, boxes, n_single: int | None = None,
                    n_loop: int | None = 10, repeats: int = 3, threads: int | None = 1) -> dict:
    """As :func:`_time_after_pose`, with the BLAS and torch thread pools limited to
    ``threads`` while timing (default 1: one pedestrian's products are far too small to
    gain from threads, and on a shared machine waiting threads spin; on a loaded 2-core
    box a one-image torch forward pass took ~30x longer with 2 threads than with 1).
    None leaves both pools as they are.  The pools are restored afterwards."""
    with limited_threads(threads):
        out = _time_after_pose(clf, images, joints, boxes, n_single, n_loop, repeats)
    if threads is not None:
        out["threads"] = int(threads)
    return out


@contextlib.contextmanager
def limited_threads(threads: int | None):
    """BLAS and torch thread pools limited to ``threads`` inside (None: left as they are);
    both are restored on the way out."""
    if threads is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(int(threads))
    try:
        with threadpool_limits(limits=int(threads), user_api="blas"):
            yield
    finally:
        torch.set_num_threads(before)


def _time_after_pose(clf: ActivityClassifier, images, joints, boxes, n_single: int | None = None,
                     n_loop: int | None = 10, repeats: int = 3) -> dict:
    """Milliseconds per pedestrian of each part, batched and single (see module docstring).

    Args:
        clf: a fitted classifier with ``ensemble`` and ``gaze_extractor`` attached.
        images: N RGB images (one per box); joints (N, 8, 2) estimated px; boxes (N, 4).
        n_single: how many pedestrians to time one at a time (default all N).
        n_loop: how many pedestrians to time with the plain-loop baseline.
    Returns a dict of wall-clock ms per pedestrian (best of ``repeats``) and, under
    ``cpu_<name>``, the process CPU ms of the same runs; ``n``, ``K``, the loop/vectorised
    ratios, and ``agree`` (the loop and the batched path predict the same classes).
    """
    joints, boxes = np.asarray(joints, float), np.asarray(boxes, float)
    N = len(boxes)
    ens, gx = clf.ensemble, clf.gaze_extractor
    n1 = N if n_single is None else min(int(n_single), N)
    nl = min(int(n_loop or 0), N)
    out: dict = {"n": N, "K": clf.K_}
    hf = ens.features(images, joints, boxes)  # warm-up and the features the classify timing uses
    gz = gx.transform(images, joints, boxes)
    ens.features(images[:1], joints[:1], boxes[:1])  # warm the one-pedestrian shapes too
    gx.transform(images[:1], joints[:1], boxes[:1])
    CPU_TIMES.clear()
    out["hand_features_batched"] = _ms_per(lambda: ens.features(images, joints, boxes), N, 2, "hand_features_batched")
    out["gaze_features_batched"] = _ms_per(lambda: gx.transform(images, joints, boxes), N, 2, "gaze_features_batched")

    def classify_batched():
        t = clf.cue_terms(joints, boxes, gz, ensemble_hand_scores(ens, None, joints, boxes, features=hf))
        return clf.decide(t)

    pred_batched = classify_batched()
    out["classify_batched"] = _ms_per(classify_batched, N, repeats, "classify_batched")

    subs = [hf.subset(np.array([i])) for i in range(n1)]

    def classify_single():
        for i in range(n1):
            s = slice(i, i + 1)
            t = clf.cue_terms(joints[s], boxes[s], gz[s], ensemble_hand_scores(ens, None, joints[s], boxes[s],
                                                                              features=subs[i]))
            clf.decide(t)

    out["classify_single"] = _ms_per(classify_single, n1, repeats, "classify_single")
    out["hand_features_single"] = _ms_per(
        lambda: [ens.features(images[i:i + 1], joints[i:i + 1], boxes[i:i + 1]) for i in range(n1)], n1, 2,
        "hand_features_single")
    out["gaze_features_single"] = _ms_per(
        lambda: [gx.transform(images[i:i + 1], joints[i:i + 1], boxes[i:i + 1]) for i in range(n1)], n1, 2,
        "gaze_features_single")
    for mode in ("batched", "single"):
        out[f"total_{mode}"] = out[f"hand_features_{mode}"] + out[f"gaze_features_{mode}"] + out[f"classify_{mode}"]
        CPU_TIMES[f"total_{mode}"] = sum(CPU_TIMES[f"{p}_{mode}"] for p in ("hand_features", "gaze_features",
                                                                            "classify"))
    if nl:
        agree = []

        def loop():
            for i in range(nl):
                s = slice(i, i + 1)
                agree.append(int(classify_loop(clf, subs[i] if i < n1 else hf.subset(np.array([i])),
                                               joints[s], boxes[s], gz[s])[0]) == int(pred_batched[i]))

        out["classify_loop"] = _ms_per(loop, nl, 1, "classify_loop")
        out["agree"] = bool(np.all(agree))
        out["loop_vs_batched"] = out["classify_loop"] / out["classify_batched"]
        out["loop_vs_single"] = out["classify_loop"] / out["classify_single"]
    out.update({f"cpu_{k}": v for k, v in CPU_TIMES.items()})
    return out


def kernel_floor(clf: ActivityClassifier, images, joints, boxes, repeats: int = 3, threads: int | None = 1) -> dict:
    """Milliseconds per pedestrian, one at a time, of the arithmetic alone that identical
    predictions need: the floor under :func:`time_after_pose`'s ``total_single``.

    Each part is called directly on one pedestrian's inputs, with every check, window
    placement and bookkeeping around it left out:

    * ``resample``: cutting and resampling the 2 x C candidate windows (OpenCV, one call
      per window, as the features do);
    * ``hog``: the compiled HOG of those patches;
    * ``templates``: the K neighbours' exemplar templates of each hand times its C
      candidates' descriptors (two float32 matrix products);
    * ``gaze_network``: the gaze network's forward pass on one head crop.

    Returns those four, their sum ``floor``, and ``n``.  ``threads`` as in
    :func:`time_after_pose`.
    """
    with limited_threads(threads):
        return _kernel_floor(clf, images, joints, boxes, repeats)


def _kernel_floor(clf: ActivityClassifier, images, joints, boxes, repeats: int) -> dict:
    joints, boxes = np.asarray(joints, float), np.asarray(boxes, float)
    ens, gx = clf.ensemble, clf.gaze_extractor
    n = len(boxes)
    hf = ens.features(images, joints, boxes)
    cand = candidate_windows(hf.windows, ens.offsets)                      # (n, 2, C, 4)
    S = int(ens.patch_size)
    patches = [crop_patches(images[i], cand[i].reshape(-1, 4), S) for i in range(n)]
    _, idx = clf.evidence_.neighbours(pose_features(joints, boxes), clf.K_)
    ex = np.maximum(clf.exemplars_.ped_exemplar[idx], 0)                   # (n, K, 2)
    W = np.asarray(ens.weights_, dtype=np.float32)
    templates = [[np.ascontiguousarray(W[ex[i, :, h]]) for h in range(2)] for i in range(n)]
    crops, _ = crop_heads(images, joints, boxes, gx.geometry)
    cells = head_cells(joints, boxes, gx.geometry.frame_scale)
    x = crops_to_tensor(crops).to(gx.device)
    onehot = torch.nn.functional.one_hot(torch.as_tensor(cells), N_CELLS).float().to(gx.device)

    def gaze():
        with torch.inference_mode():
            for i in range(n):
                gx.net(x[i:i + 1], onehot[i:i + 1])

    parts = {
        "resample": lambda: [crop_patches(images[i], cand[i].reshape(-1, 4), S) for i in range(n)],
        "hog": lambda: [hog_features(p, ens.pixels_per_cell, ens.cells_per_block, ens.orientations) for p in patches],
        "templates": lambda: [[templates[i][h] @ hf.cand[i, h].T for h in range(2)] for i in range(n)],
        "gaze_network": gaze,
    }
    out: dict = {"n": n}
    for name, fn in parts.items():
        fn()                                  # warm-up
        out[name] = _ms_per(fn, n, repeats)
    out["floor"] = sum(out[k] for k in parts)
    return out
