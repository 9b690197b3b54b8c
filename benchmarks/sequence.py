"""Cost per frame after pose of sequential (tracked) vs single-frame activity classification
(paper V-B): goal at most 1/10, measured in one run on the same frames.

    .venv/bin/python benchmarks/sequence.py [--profile full] [--esvm-every 50] [--measurement-hz 10]
                                            [--frames 150]

Needs the stage artefacts of notebooks 01, 03, 04, 05 and 07 for the profile.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from pedphone_lib import io, paths
from pedphone_lib.classify.stage import load_stage_classifier
from pedphone_lib.paths import stage_notebook
from pedphone_lib.data import load_dataset
from pedphone_lib.hands import ExemplarSVMEnsemble
from pedphone_lib.tracking import models as tm
from pedphone_lib.tracking.sequential import cost_summary, run_sequences


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="full", choices=paths.PROFILES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--esvm-every", type=int, default=50)
    ap.add_argument("--measurement-hz", type=float, default=10)
    ap.add_argument("--particles", type=int, default=None)
    ap.add_argument("--frames", type=int, default=150, help="frames per test sequence (0 = all)")
    ap.add_argument("--K", type=int, default=100)
    a = ap.parse_args()
    torch.set_num_threads(2)
    p, s = a.profile, a.seed
    req = lambda name, what: paths.require_artefact(p, s, name, what)
    ds = load_dataset(paths.require(paths.dataset_dir(p, s) / "sequences", stage_notebook("00"), "the sequences"))
    seqs = ds.sequences()
    test_ids = [sid for sid, rows in seqs.items() if ds.split[rows[0]] == "test"]
    if a.frames:
        keep = np.concatenate([seqs[sid][: a.frames] for sid in test_ids])
        mask = np.zeros(len(ds), bool)
        mask[keep] = True
        ds = ds.subset(mask)
    est = io.load_npz(req("pose_estimates_sequences", "pose estimates"))
    gaze = io.load_npz(req("gaze_features_sequences", "gaze features"))
    ens = ExemplarSVMEnsemble.load(req("esvm_ensemble", "the ESVM ensemble"))
    clf = load_stage_classifier(p, s, a.K)
    bank = tm.load_bank(req("gpdm_bank", "the GPDM bank"))
    every = tm.measure_every(a.measurement_hz, ds.fps(test_ids[0]))
    n_particles = a.particles or tm.SETTINGS[p]["n_particles"]
    t0 = time.perf_counter()
    res = run_sequences(clf, ens, ds, test_ids, est, gaze, bank, esvm_every=a.esvm_every, measure_every=every,
                        n_particles=n_particles, seed=s, modes=("tracked_speedup", "single"), log=lambda *_: None)
    cost = cost_summary(res, modes=("tracked_speedup", "single"))
    n = sum(len(r["truth"]) for r in res.values())
    for m, c in cost.items():
        print(f"{m:16s} {c['total']:7.3f} ms/frame after pose (tracker {c['tracker']:.3f}, ESVM {c['esvm']:.3f}, "
              f"terms+fusion {c['terms']:.3f})")
    # the tracker stands in for the pose network between its runs (paper V): pose work
    after = {m: c["esvm"] + c["terms"] for m, c in cost.items()}
    ratio = after["tracked_speedup"] / after["single"]
    ratio_t = cost["tracked_speedup"]["total"] / cost["single"]["total"]
    print(f"{n} frames of {len(test_ids)} test sequences, {n_particles} particles, tracker at {a.measurement_hz} Hz, "
          f"ESVM every {a.esvm_every} frames; ratio sequential / single-frame after pose (ESVM + terms + fusion) "
          f"= {ratio:.3f} (goal <= 0.100); counting the tracker as work after pose {ratio_t:.3f}; "
          f"wall {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
