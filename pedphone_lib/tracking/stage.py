"""Stage 07 (notebook 07): the GPDM bank, the tracked test sequences and Table V's rows.

What the notebook writes under ``paths.work_dir(profile, seed, "07_tracking")``:
``gpdm_bank.npz`` (:func:`~pedphone_lib.tracking.models.save_bank`) and
``tracked_sequences.npz``: ``ids (F,)`` of the test frames, ``untracked (F, 8, 2)`` the pose
network's joints, ``joints_<r>Hz (F, 8, 2)`` the tracker's at each measurement rate.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import metrics, paths
from ..constants import PAPER_TABLE5
from ..io import save_npz
from .models import track_rates

STAGE = "07_tracking"


def stage_dir(profile: str, seed: int) -> Path:
    return paths.work_dir(profile, seed, STAGE)


def pick_model(bank: dict, view_bin: str) -> str | None:
    """The model to show for a viewpoint bin: its plain-walking ("none/...") model when the
    bank has one, else the bin's model with the most training frames; None when the bin
    has no model."""
    names = [n for n in bank if n.endswith("/" + view_bin)]
    if not names:
        return None
    pref = [n for n in names if n.startswith("none/")]
    return pref[0] if pref else max(names, key=lambda n: len(bank[n].X_))


def track_test_sequences(ds, estimates: dict, bank: dict, rates, n_particles: int, seed: int = 0,
                         filter_kw: dict | None = None, plain_rates=(), log=print) -> dict:
    """Track every test sequence of ``ds`` from notebook 01's belief maps at each rate.

    ``estimates``: the ``estimates_sequences.npz`` arrays; sequence k of the test split is
    tracked with seed ``seed + k``.  ``plain_rates`` are also tracked without the per-joint
    refinement.

    Returns dict: ``test_ids`` the test sequences; ``per_seq`` {id: {"rows", "untracked",
    rate: (T, 8, 2)}}; ``tracked`` / ``plain`` {rate: (F, 8, 2)} over all test frames in
    sequence order; ``truth`` (F, 8, 2), ``vis`` (F, 8), ``boxes`` (F, 4), ``untracked``
    (F, 8, 2), ``ids`` (F,); ``ms`` {rate: [ms per frame of each sequence]}.
    """
    filter_kw = dict(filter_kw or {})
    seqs = ds.sequences()
    test_ids = [sid for sid, rows in seqs.items() if ds.split[rows[0]] == "test"]
    tracked = {r: [] for r in rates}
    plain = {r: [] for r in plain_rates}
    per_seq, ms_all = {}, {r: [] for r in rates}
    truth, vis, boxes, untracked = [], [], [], []
    for k, sid in enumerate(test_ids):
        rows = seqs[sid]
        e = paths.join_by_ids(ds.ids[rows], estimates["ids"], "01_pose/estimates_sequences.npz")
        hm, aff = estimates["heatmaps"][e], estimates["crop_affine"][e]
        out, ms = track_rates(bank, hm, aff, ds.boxes[rows], ds.fps(sid), rates, n_particles, seed=seed + k,
                              filter_kw=filter_kw)
        per_seq[sid] = {"rows": rows, "untracked": estimates["joints"][e], **out}
        for r in rates:
            tracked[r].append(out[r])
            ms_all[r].append(ms[r])
        if plain_rates:
            outp, _ = track_rates(bank, hm, aff, ds.boxes[rows], ds.fps(sid), plain_rates, n_particles,
                                  seed=seed + k, filter_kw={**filter_kw, "refine": False})
            for r in plain_rates:
                plain[r].append(outp[r])
        truth.append(ds.joints[rows])
        vis.append(ds.joint_vis[rows])
        boxes.append(ds.boxes[rows])
        untracked.append(estimates["joints"][e])
        log(f"{sid}: {len(rows)} frames, filter {', '.join(f'{r} Hz {ms[r]:.1f} ms' for r in rates)} per frame")
    return {"test_ids": test_ids, "per_seq": per_seq,
            "tracked": {r: np.concatenate(v) for r, v in tracked.items()},
            "plain": {r: np.concatenate(v) for r, v in plain.items()},
            "truth": np.concatenate(truth), "vis": np.concatenate(vis), "boxes": np.concatenate(boxes),
            "untracked": np.concatenate(untracked), "ids": ds.ids[np.concatenate([seqs[s] for s in test_ids])],
            "ms": ms_all}


def write_tracked(profile: str, seed: int, result: dict) -> Path:
    """``tracked_sequences.npz`` from :func:`track_test_sequences`'s result."""
    return save_npz(stage_dir(profile, seed) / "tracked_sequences.npz", ids=result["ids"],
                    untracked=result["untracked"],
                    **{f"joints_{r}Hz": v for r, v in result["tracked"].items()})


def table5_rows(result: dict, refine: bool, thr: float = 0.2) -> tuple[list[list], dict[str, np.ndarray]]:
    """Table V: PCK at ``thr`` per joint and their mean, untracked and at each rate (with the
    plain filter's rows where tracked, and the paper's rows where it reports the rate).

    Returns (rows, {"untracked" or "<r>Hz": PCK (8,)})."""
    def pck(pred):
        return metrics.pck(pred, result["truth"], result["vis"], result["boxes"], thr=thr)

    results = {"untracked": pck(result["untracked"])}
    for r, joints in result["tracked"].items():
        results[f"{r}Hz"] = pck(joints)
    rows = []
    for key, val in results.items():
        rows.append([key, "ours" if key == "untracked" or refine else "ours (plain filter)", *val.tolist(),
                     float(np.nanmean(val))])
        r = int(key[:-2]) if key.endswith("Hz") else None
        if r in result["plain"]:
            pv = pck(result["plain"][r])
            rows.append([key, "ours (plain filter)", *pv.tolist(), float(np.nanmean(pv))])
        if key in PAPER_TABLE5:
            p = PAPER_TABLE5[key]
            rows.append([key, "paper", *p, float(np.mean(p))])
    return rows, results
