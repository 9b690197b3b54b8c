"""Per-frame activity classification along a video (paper V-B, VI-C).

Two ways to classify every frame of a sequence:

* **single-frame mode**: the pose network's joints on every frame, and the whole
  single-frame pipeline (kNN, the K neighbours' exemplar SVMs on the hand windows, gaze,
  prior, fusion) on every frame;
* **tracked mode**: the joints come from the GPDM particle filter (the pose network is
  only needed at measurement frames), and the paper's speed-up: the hand evidence term
  ``P(E_hand | y)`` (eq. 8) is computed by the exemplar SVMs only every ``esvm_every``
  frames and reused in between, while the gaze (eq. 7) and prior (eq. 9) terms, which
  need no ESVM, are updated on every frame from that frame's neighbours.  With
  ``refresh_overlap`` > 0 (the ``tracked_adaptive`` mode of :func:`run_sequences`) the
  exemplar SVMs also run on a frame whose K neighbours share less than that fraction with
  the neighbours of the last ESVM run.

:func:`classify_sequence` runs either mode online, one frame at a time, and times each
frame's work after pose (image reading excluded; the gaze network's features are an
input in both modes).
"""
from __future__ import annotations

import time

import numpy as np

from ..classify.pipeline import ensemble_hand_scores
from ..paths import join_by_ids
from .particle_filter import GPDMParticleFilter, blas_threads


def classify_sequence(clf, boxes, gaze_features, *, joints=None, tracker=None, heatmaps=None,
                      crop_affine=None, measure_every: int = 1, esvm_every: int = 1,
                      refresh_overlap: float = 0.0, ensemble=None, image_loader=None,
                      hand_scores=None) -> dict:
    """Classify every frame of one sequence, online.

    Args:
        clf: a fitted :class:`pedphone_lib.classify.ActivityClassifier`.
        boxes: (T, 4) pedestrian boxes px; gaze_features: (T, D) per-frame gaze features.
        joints: (T, 8, 2) per-frame pose-network joints (single-frame mode), or None with
            ``tracker`` (a :class:`GPDMParticleFilter`) plus ``heatmaps`` (T, 8, Hh, Wh)
            and ``crop_affine`` (T, 2, 3): tracked mode, measurements every
            ``measure_every`` frames.
        esvm_every: run the exemplar SVMs on frames 0, n, 2n, ... and reuse their hand
            evidence in between (1 = every frame, no speed-up).
        refresh_overlap: also run them on a frame where fewer than this fraction of the K
            pose neighbours were neighbours at the last ESVM run (0 = never).  Eq. 8 is a
            statement about the neighbours' exemplars, so once the pose has moved to other
            neighbours (the arm went up to the ear) the reused term describes someone else.
        ensemble, image_loader: the ``ExemplarSVMEnsemble`` and a function frame ->
            RGB image, for the ESVM runs; or ``hand_scores``, a function frame ->
            (2, E) precomputed scores of every exemplar (no images needed, not timed
            as ESVM work).

    Returns dict: ``pred`` (T,) class, ``joints`` (T, 8, 2) used,
    ``hand`` (T, 3) the hand term used, ``esvm_frames`` (frames where the ESVMs ran),
    ``ms`` (T,) milliseconds of work per frame after pose, ``ms_parts`` dict of (T,)
    arrays: ``tracker``, ``esvm`` (HOG + exemplar SVMs), ``terms`` (kNN, evidence, fusion).
    """
    boxes = np.asarray(boxes, float)
    T = len(boxes)
    gaze_features = np.asarray(gaze_features, float)
    if len(gaze_features) != T:
        raise ValueError(f"classify_sequence: {len(gaze_features)} gaze rows for {T} frames")
    if joints is None and tracker is None:
        raise ValueError("classify_sequence: give joints (single-frame mode) or a tracker with heatmaps")
    if tracker is not None and (heatmaps is None or crop_affine is None):
        raise ValueError("classify_sequence: tracked mode needs heatmaps and crop_affine")
    if hand_scores is None and (ensemble is None or image_loader is None):
        raise ValueError("classify_sequence: give ensemble and image_loader, or hand_scores")
    esvm_every = max(int(esvm_every), 1)
    if tracker is not None:
        tracker.reset()
    pred = np.empty(T, int)
    used = np.empty((T, 8, 2))
    hand_used = np.empty((T, 3))
    parts = {k: np.zeros(T) for k in ("tracker", "esvm", "terms")}
    esvm_frames = []
    cached_hand, cached_nb = None, None
    refresh_overlap = float(refresh_overlap)
    if not 0.0 <= refresh_overlap <= 1.0:
        raise ValueError(f"classify_sequence: refresh_overlap must lie in [0, 1], got {refresh_overlap}")
    for t in range(T):
        refresh = t % esvm_every == 0 or cached_hand is None
        image = image_loader(t) if (refresh and hand_scores is None) else None  # reading is not timed
        t0 = time.perf_counter()
        if tracker is not None:
            if t % measure_every == 0:
                j = tracker.step(t, boxes[t], heatmaps[t], crop_affine[t])
                box = boxes[t]
            else:
                j = tracker.step(t)
                box = tracker.boxes.predict(t)
        else:
            j, box = np.asarray(joints[t], float), boxes[t]
        t1 = time.perf_counter()
        J, B, H = j[None], box[None], gaze_features[t:t + 1]
        esvm_s = [0.0]
        untimed = 0.0
        if not refresh:
            # only the gaze and prior terms change between ESVM runs (paper V-B)
            terms = clf.cue_terms(J, B, H, hand_term=cached_hand)
            if refresh_overlap > 0 and np.isin(terms["idx"][0], cached_nb).mean() < refresh_overlap:
                refresh = True
                if hand_scores is None:
                    tl = time.perf_counter()
                    image = image_loader(t)          # reading is not timed
                    untimed = time.perf_counter() - tl
        if refresh:
            if hand_scores is None:
                inner = ensemble_hand_scores(ensemble, [image], J, B)

                def fn(ex, inner=inner):
                    te = time.perf_counter()
                    out = inner(ex)
                    esvm_s[0] += time.perf_counter() - te  # noqa: B023 - one accumulator for every frame
                    return out
            else:
                fn = np.asarray(hand_scores(t), float)[None]
            terms = clf.cue_terms(J, B, H, fn)
            cached_hand, cached_nb = terms["hand"].copy(), terms["idx"][0].copy()
            esvm_frames.append(t)
        pred[t] = int(clf.decide(terms)[0])
        t2 = time.perf_counter()
        used[t] = j
        hand_used[t] = cached_hand[0]
        parts["tracker"][t] = 1e3 * (t1 - t0)
        parts["esvm"][t] = 1e3 * esvm_s[0]
        parts["terms"][t] = 1e3 * (t2 - t1 - untimed) - parts["esvm"][t]
    ms = parts["tracker"] + parts["esvm"] + parts["terms"]
    return {"pred": pred, "joints": used, "hand": hand_used, "esvm_frames": np.array(esvm_frames),
            "ms": ms, "ms_parts": parts}


MODES = {
    "tracked_speedup": "tracker + ESVM every n frames (the paper's speed-up)",
    "tracked_adaptive": "tracker + ESVM every n frames and whenever the pose neighbours change",
    "tracked": "tracker + ESVM every frame",
    "single": "single-frame mode: pose network + ESVM every frame",
}


def run_sequences(clf, ensemble, ds, sequence_ids, estimates: dict, gaze: dict, bank: dict, *,
                  esvm_every: int = 50, measure_every: int = 1, n_particles: int = 200, seed: int = 0,
                  refresh_overlap: float = 0.5, modes=tuple(MODES), filter_kw: dict | None = None,
                  log=print) -> dict:
    """Classify every frame of the given sequences in each of ``modes`` (see :data:`MODES`).

    ``ds`` the sequence ``PedestrianSet``; ``estimates`` the pose stage's
    ``estimates_sequences.npz`` arrays (``ids``, ``joints``, ``heatmaps``, ``crop_affine``);
    ``gaze`` the gaze stage's ``features_sequences.npz`` (``ids``, ``features``); ``bank``
    {name: GPDM}; ``refresh_overlap`` is the ``tracked_adaptive`` mode's trigger (see
    :func:`classify_sequence`).  Returns {sequence id: {mode: result of :func:`classify_sequence`}} with
    ``truth`` (T,) added per sequence.
    """
    seqs = ds.sequences()
    out = {}
    with blas_threads(1):
        for k, sid in enumerate(sequence_ids):
            rows = seqs[sid]
            e = join_by_ids(ds.ids[rows], estimates["ids"], "01_pose/estimates_sequences.npz")
            g = join_by_ids(ds.ids[rows], gaze["ids"], "04_gaze/features_sequences.npz")
            H = np.asarray(gaze["features"], float)[g]
            loader = (lambda t, rows=rows: ds.image(int(rows[t])))
            res = {"truth": ds.activity[rows].copy()}
            for mode in modes:
                if mode not in MODES:
                    raise ValueError(f"unknown mode {mode!r}: expected one of {tuple(MODES)}")
                kw = dict(ensemble=ensemble, image_loader=loader)
                if mode == "single":
                    r = classify_sequence(clf, ds.boxes[rows], H, joints=estimates["joints"][e], esvm_every=1, **kw)
                else:
                    pf = GPDMParticleFilter(list(bank.values()), n_particles=n_particles, seed=seed + k,
                                            **(filter_kw or {}))
                    r = classify_sequence(clf, ds.boxes[rows], H, tracker=pf, heatmaps=estimates["heatmaps"][e],
                                          crop_affine=estimates["crop_affine"][e], measure_every=measure_every,
                                          esvm_every=1 if mode == "tracked" else esvm_every,
                                          refresh_overlap=refresh_overlap if mode == "tracked_adaptive" else 0.0,
                                          **kw)
                res[mode] = r
                acc = float(np.mean(r["pred"] == res["truth"]))
                log(f"  {sid} {mode:16s} accuracy {acc:.3f}, {r['ms'].mean():6.2f} ms/frame after pose "
                    f"(tracker {r['ms_parts']['tracker'].mean():.2f}, ESVM {r['ms_parts']['esvm'].mean():.2f}, "
                    f"terms+fusion {r['ms_parts']['terms'].mean():.2f}), ESVM on {len(r['esvm_frames'])} frames")
            out[sid] = res
    return out


def cost_summary(results: dict, modes=tuple(MODES)) -> dict:
    """Mean milliseconds per frame after pose of each mode over all sequences:
    {mode: {"tracker", "esvm", "terms", "total"}} (frames weighted equally)."""
    out = {}
    for mode in modes:
        rs = [r[mode] for r in results.values() if mode in r]
        if not rs:
            continue
        parts = {p: float(np.concatenate([r["ms_parts"][p] for r in rs]).mean()) for p in ("tracker", "esvm", "terms")}
        parts["total"] = float(np.concatenate([r["ms"] for r in rs]).mean())
        out[mode] = parts
    return out


__all__ = ["classify_sequence", "blas_threads", "run_sequences", "cost_summary", "MODES"]
