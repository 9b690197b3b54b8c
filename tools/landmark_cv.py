"""The landmark cue alone on the Stanford 40 photos, in the workbook's 5-fold cross-validation.

Runs MediaPipe's BlazePose and hand landmarker on every person box of the 8 phone-question
classes (cached under ``data/work/landmarks/``: a re-run only reads them), makes the landmark
features and prints, for the classifier trained on the source classes and on the 3 labels
(gradient boosting and a balanced logistic regression each): balanced accuracy, per-class
recall and, per source class, the share sent to a phone class; then the detection rates,
the seconds per photo and PCK@0.2 of the landmark joints against the automatic keypoints.

    OMP_NUM_THREADS=1 .venv/bin/python tools/landmark_cv.py [--root DIR] [--classes all] [--seed 0]

``--classes all`` adds the photos of the 32 other classes to every fold's training set
(their own labels with ``labels=source``, "none" with the 3 labels), never scored.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from pedphone_lib import paths
from pedphone_lib.constants import ACTIVITIES, JOINTS
from pedphone_lib.metrics import accuracy_summary, bootstrap_balanced_difference, pck
from pedphone_lib.realphoto import landmark_cues as cues
from pedphone_lib.realphoto import landmarks
from pedphone_lib.realphoto.pipeline import pose_targets
from pedphone_lib.data.stanford40 import (DEFAULT_CLASSES, available_classes, concat_sets, folds_by_label,
                                           load_stanford40)

CONFUSERS = ("drinking", "smoking", "reading", "taking_photos")
VARIANTS = (("hgb", "source"), ("hgb", "activity"), ("logreg", "source"), ("logreg", "activity"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(paths.stanford40_dir()), help="Stanford 40 root (official layout)")
    ap.add_argument("--classes", default="8", choices=["8", "all"], help="train on the 8 classes or on all 40")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--json", default=None, help="also write the numbers to this JSON file")
    args = ap.parse_args(argv)
    ok, why = landmarks.available()
    if not ok:
        print(f"error: {why}", file=sys.stderr)
        return 2

    work = paths.data_root() / "work" / "landmarks"
    t0 = time.perf_counter()
    ds = load_stanford40(args.root, classes=list(DEFAULT_CLASSES), check_images=False)
    lm = landmarks.detect(list(ds.image_paths), ds.boxes, cache=work / "stanford40_train_8.npz")
    scored = np.ones(len(ds), bool)
    if args.classes == "all":      # a cache file of their own: the 8 classes' stays as it is
        rest = [c for c in available_classes(args.root) if c not in DEFAULT_CLASSES]
        others = load_stanford40(args.root, classes=rest, check_images=False)
        lo = landmarks.detect(list(others.image_paths), others.boxes, cache=work / "stanford40_train_others.npz")
        lm = landmarks.concat([lm, lo])
        ds = concat_sets(ds, others)
        scored = np.r_[scored, np.zeros(len(others), bool)]
    wall = time.perf_counter() - t0
    X = cues.landmark_features(lm, ds.boxes)
    source = np.asarray(ds.class_names).astype(str)
    y = np.asarray(ds.activity, int)
    folds = np.full(len(ds), -1, np.int64)
    folds[scored] = folds_by_label(source[scored], args.folds, args.seed)

    report = {"n_scored": int(scored.sum()), "n_train_only": int((~scored).sum()), "classes": args.classes,
              "seed": args.seed, "variants": {}}
    print(f"{int(scored.sum())} scored photos, {int((~scored).sum())} train-only; {X.shape[1]} features; "
          f"{args.folds}-fold CV stratified by source class (seed {args.seed})")
    header = f"{'model/labels':18s} {'balanced':>8s} " + " ".join(f"{a:>10s}" for a in ACTIVITIES) + "  " + \
        " ".join(f"{c[:8]:>8s}" for c in CONFUSERS)
    print(header)
    for model, labels in VARIANTS:
        t = time.perf_counter()
        cv = cues.cross_validated(X, source, y, folds, train_only=~scored, model=model, labels=labels, seed=args.seed)
        s = accuracy_summary(y[scored], cv["pred"][scored])
        share = cues.confuser_shares(source[scored], cv["pred"][scored])
        rec = s["per_class_accuracy"]
        print(f"{model + '/' + labels:18s} {s['balanced_accuracy']:8.3f} "
              + " ".join(f"{rec[a]:10.3f}" for a in ACTIVITIES) + "  "
              + " ".join(f"{share[c]:8.2f}" for c in CONFUSERS) + f"   ({time.perf_counter() - t:.0f} s)")
        report["variants"][f"{model}/{labels}"] = {"balanced": s["balanced_accuracy"], "recall": rec,
                                                   "phone_share": share, "confusion": s["confusion"],
                                                   "pred": cv["pred"]}

    preds = {k: v["pred"] for k, v in report["variants"].items()}
    for a, b in (("hgb/source", "hgb/activity"), ("hgb/source", "logreg/source"),
                 ("logreg/source", "logreg/activity")):
        d = bootstrap_balanced_difference(y[scored], preds[a][scored], preds[b][scored], seed=args.seed)
        report.setdefault("bootstrap", {})[f"{a} - {b}"] = d
        print(f"balanced {a} - {b}: {d['diff']:+.3f} (95 % bootstrap interval {d['ci'][0]:+.3f} .. {d['ci'][1]:+.3f})")
    for v in report["variants"].values():
        v.pop("pred")

    ev = scored
    found = lm.hand_found[ev]
    computed = lm.seconds[ev] > 0
    det = {"pose": float(lm.pose_found[ev].mean()), "any_hand": float(found.any(1).mean()),
           "both_hands": float(found.all(1).mean()),
           "hands_by_wrist": float((lm.hand_from[ev] == landmarks.HAND_FROM_WRIST).sum() / max(found.sum(), 1)),
           "seconds_per_photo": float(lm.seconds[ev][computed].mean()) if computed.any() else None,
           "wall_seconds": wall}
    print(f"detection on the scored photos: pose {det['pose']:.3f}, at least one hand {det['any_hand']:.3f}, "
          f"both {det['both_hands']:.3f}; hands placed by the pose wrist {det['hands_by_wrist']:.3f}")
    print("seconds per photo (models, this run): " + ("all read from the cache" if det["seconds_per_photo"] is None
                                                      else f"{det['seconds_per_photo']:.3f}") + f"; wall {wall:.0f} s")
    targets, usable = pose_targets(ds.subset(np.flatnonzero(ev)))
    vis = np.isfinite(targets).all(-1) & usable[:, None]
    joints, _ = lm.subset(np.flatnonzero(ev)).joints()
    p = pck(joints, targets, vis, ds.boxes[ev], 0.2)
    det["pck02_vs_keypoints"] = dict(zip(JOINTS, map(float, p)))
    print("PCK@0.2 against the automatic keypoints (usable skeletons): mean "
          f"{np.nanmean(p):.3f}; " + ", ".join(f"{j} {v:.2f}" for j, v in zip(JOINTS, p)))
    report["detection"] = det
    if args.json:
        from pedphone_lib.io import write_json

        write_json(args.json, report)
    else:
        print(json.dumps({"detection": {k: v for k, v in det.items() if k != "pck02_vs_keypoints"}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
