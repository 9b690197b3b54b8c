"""Readings of the stage notebooks' own results: the data (00), the pose network (01), the
exemplar SVMs (03), the gaze pathway (04), the tracker (07) and the trained model on video
(11).  Each reads the tables its notebook wrote and says what they show against the bar that
decides them (always answering the most common class, the mean gaze map, the untracked
network), naming a degenerate outcome where there is one.
"""
from __future__ import annotations

import re

import numpy as np

from .. import constants as C
from ..claims import MissingTable, SIDE_MARGIN, SeedTables
from ..data.scenarios import NONE_VARIANTS
from .wording import SAME_WITHIN, activity_words, direction, f3, majority_share

JOINT_WORDS = dict(zip(C.JOINTS, ("head", "neck", "right shoulder", "right elbow", "right wrist", "left shoulder",
                                  "left elbow", "left wrist")))
# the "none" variants with a hand raised, near the face or holding something (a phone
# included): what a phone cue must not fire on
LOOKALIKE_VARIANTS = ("phone_side", "phone_front", "look_object", "arm_raised", "drink_mouth", "hand_hair",
                      "hand_face")


def _finite(x) -> bool:
    return isinstance(x, float) and bool(np.isfinite(x))


def dataset(t: SeedTables) -> list[str]:
    """Notebook 00: the test split's classes and the bar they set, and how many of the "none"
    pedestrians look like phone users."""
    c = t.row("fig2_activity_counts", split="test")
    majority, share, n = majority_share(t)
    out = [f"The test split holds {n} pedestrians: {int(c['none'])} not using a phone, {int(c['texting'])} texting "
           f"and {int(c['phone_call'])} on a call. Answering \"{activity_words(majority)}\" for everyone is right for "
           f"{f3(share)} of them: that, not one in three, is the accuracy every classifier of notebooks 05-08 must "
           "beat, and a recall of 0 for texting or calls marks a classifier that has not."]
    try:
        variants = {r["variant"]: r["count"] for r in t.records("dataset_variants")}
    except MissingTable:
        return out
    n_none = sum(v for k, v in variants.items() if k in NONE_VARIANTS)
    if n_none > 0:
        look = sum(variants.get(k, 0.0) for k in LOOKALIKE_VARIANTS)
        held = variants.get("phone_side", 0.0) + variants.get("phone_front", 0.0)
        out.append(f"Of all {int(n_none)} \"none\" pedestrians (train and test), {int(look)} ({f3(look / n_none)}) "
                   f"raise an arm, hold something or touch the face, {int(held)} of them with a phone in the hand "
                   "that they are not using: a cue that fires on any hand near the face, or on any phone, takes "
                   "these for phone users.")
    return out


def pose(t: SeedTables) -> list[str]:
    """Notebook 01: what fine-tuning did to each joint's PCK@0.2, the weakest joint after it,
    and the gap to the paper's network."""
    before = t.row("table2_pose_pck", model="before_finetuning")
    after = t.row("table2_pose_pck", model="after_finetuning")
    gain = {j: after[j] - before[j] for j in C.JOINTS}
    mean_b, mean_a = float(np.mean([before[j] for j in C.JOINTS])), float(np.mean([after[j] for j in C.JOINTS]))
    best = max(C.JOINTS, key=lambda j: gain[j])
    out = [f"Fine-tuning on the synthetic pedestrians moves the mean PCK@0.2 of the eight joints from {f3(mean_b)} "
           f"to {f3(mean_a)}; the largest change is the {JOINT_WORDS[best]}'s ({f3(before[best])} -> "
           f"{f3(after[best])})."]
    fell = [j for j in C.JOINTS if gain[j] < -SIDE_MARGIN]
    if mean_a <= mean_b + SIDE_MARGIN:
        out.append("Fine-tuning did not raise the joints: the hand windows of notebook 02 are placed from joints no "
                   "better than the pre-trained network's.")
    if fell:
        out.append("It lowers " + ", ".join(f"the {JOINT_WORDS[j]} ({f3(before[j])} -> {f3(after[j])})" for j in fell)
                   + f" by more than {SIDE_MARGIN:.2f}.")
    weakest = min(C.JOINTS, key=lambda j: after[j])
    sentence = f"The weakest joint after fine-tuning is the {JOINT_WORDS[weakest]} ({f3(after[weakest])})"
    try:
        vs = t.row("table2_pose_pck_vs_paper", model="paper: after fine-tuning")
        sentence += (f", against the paper's {f3(vs[weakest])}; the mean is {f3(mean_a)} against its "
                     f"{f3(vs['mean'])}")
    except MissingTable:
        pass
    out.append(sentence + ". The wrists matter most downstream: each hand window is placed beyond its wrist.")
    return out


def exemplar_svms(t: SeedTables) -> list[str]:
    """Notebook 03: the ensemble's object accuracy on test hands against always answering the
    most common object, the objects it never names, the phone's recall and precision."""
    rows = {r["object"]: r for r in t.records("table_esvm_objects")}
    overall = rows.pop("overall accuracy")
    acc, maj, n = overall["recall"], overall["majority_recall"], int(overall["test_hands"])
    common = max(rows, key=lambda o: rows[o]["test_hands"])
    verdict = direction(acc - maj, "beats it", "falls below it", "is level with it")
    out = [f"The exemplar SVMs name the object in {f3(acc)} of the {n} test hands; always answering "
           f"\"{common}\" scores {f3(maj)}, so the ensemble {verdict} ({acc - maj:+.3f})."]
    never = [o for o, r in rows.items() if r["test_hands"] > 0 and r["recall"] == 0.0]
    if never:
        out.append("It never names " + ", ".join(f"{o} ({int(rows[o]['test_hands'])} hands)" for o in never)
                   + ": no exemplar of theirs wins on a test hand, so the hand evidence the fusion reads is mostly "
                   "phone against the rest.")
    phone = rows.get("cellphone")
    if phone is not None and _finite(phone["recall"]):
        prec = f"precision {f3(phone['precision'])}" if _finite(phone["precision"]) else "no phone predicted"
        out.append(f"For the phone, the object the fusion reads: recall {f3(phone['recall'])}, {prec}.")
    ann = overall.get("recall_annotated_joint_windows")
    if _finite(ann):
        said = f"With the windows placed from the annotated joints the accuracy is {f3(ann)}"
        out.append(f"{said}: the pose estimate's errors cost {f3(ann - acc)} of it." if ann - acc > SAME_WITHIN else
                   f"{said}, not above the estimated joints': the pose estimate is not what limits the hand cue.")
    return out


def gaze(t: SeedTables) -> list[str]:
    """Notebook 04: the gaze pathway against the mean target map (the map a network that learnt
    nothing about heads would output), on its own corpus and on the pedestrians."""
    rows = t.records("gaze_quality")
    out = []
    for data, base, words in (("gaze corpus, held out", "mean target map", "held-out people of the gaze corpus"),
                              ("pedestrians, test (estimated joints)", "mean target map (train pedestrians)",
                               "test pedestrians (from their estimated joints)")):
        net = next((r for r in rows if r["data"] == data and r["method"] == "gaze pathway"), None)
        ref = next((r for r in rows if r["data"] == data and r["method"] == base), None)
        if net is None or ref is None:
            continue
        d = net["within1"] - ref["within1"]
        verdict = ("above it" if d > SAME_WITHIN else "below it: on these people the network points worse than "
                   "the mean map, which ignores the head altogether" if d < -SAME_WITHIN else
                   "level with it: the network adds nothing to where people look on average")
        out.append(f"On the {int(net['n'])} {words} the gaze pathway puts {f3(net['within1'])} of its peaks "
                   f"within one cell of the target, the mean map {f3(ref['within1'])}: {verdict}.")
    try:
        nc = t.row("gaze_nearest_centroid", task="3 classes")
        out.append(f"Its map alone, by nearest centroid, separates the three activities at balanced accuracy "
                   f"{f3(nc['balanced accuracy'])} against chance {f3(nc['chance balanced accuracy'])}"
                   + (": it carries activity information" if nc["balanced accuracy"] - nc["chance balanced accuracy"]
                      > SAME_WITHIN else ": no more than chance") + ".")
    except MissingTable:
        pass
    return out or ["Not interpreted: the gaze table has no pathway and mean-map rows for the same data."]


def tracking(t: SeedTables) -> list[str]:
    """Notebook 07: the tracked pose against the untracked network at each measurement rate,
    the belief-map refinement against the plain filter, the CMU walks."""
    rows = t.records("table5_tracking_pck")
    ours = {r["measurement"]: r["mean"] for r in rows if r["source"] == "ours"}
    plain = {r["measurement"]: r["mean"] for r in rows if r["source"] == "ours (plain filter)"}
    base = ours.pop("untracked", None)
    if base is None or not ours:
        return ["Not interpreted: the tracking table has no untracked row or no tracked rate."]
    best = max(ours, key=lambda m: ours[m])
    worst = min(ours, key=lambda m: ours[m])
    out = [f"Untracked, the network's mean PCK@0.2 on the test sequences is {f3(base)}; tracked, it ranges from "
           f"{f3(ours[worst])} at {worst} to {f3(ours[best])} at {best}. "
           + (f"No rate falls more than {SAME_WITHIN:.2f} below the untracked network, so the tracker carries the "
              "pose between measurements and the network need not run on every frame."
              if ours[worst] >= base - SAME_WITHIN else
              f"At {worst} the tracker loses joints between the sparse measurements.")]
    both = [m for m in plain if m in ours]
    if both:
        gains = {m: ours[m] - plain[m] for m in both}
        verdict = (f"within {SAME_WITHIN:.2f} at every rate compared: no difference this run separates"
                   if all(abs(g) < SAME_WITHIN for g in gains.values()) else
                   "higher at every rate compared" if all(g > 0 for g in gains.values()) else
                   "not higher at every rate")
        out.append("The per-joint refinement by the belief maps against the plain particle filter: "
                   + ", ".join(f"{m} {f3(plain[m])} -> {f3(ours[m])}" for m in both) + f" ({verdict}).")
    try:
        un = t.row("table5b_cmu_tracking_pck", **{"measurement (viewpoint)": "untracked (all viewpoints)"})
        tr = t.row("table5b_cmu_tracking_pck", **{"measurement (viewpoint)": "tracked 30 Hz (all viewpoints)"})
        out.append(f"On real walks (CMU) the mean error falls from {un['mean error / box']:.3f} to "
                   f"{tr['mean error / box']:.3f} of the box height when tracked (PCK@0.05 {f3(un['mean PCK@0.05'])} "
                   f"-> {f3(tr['mean PCK@0.05'])})" if tr["mean error / box"] < un["mean error / box"] else
                   f"On real walks (CMU) tracking does not lower the mean error ({un['mean error / box']:.3f} -> "
                   f"{tr['mean error / box']:.3f} of the box height)")
        out[-1] += "."
    except MissingTable:
        pass
    return out


def _height_bin(column: str) -> str:
    """``"recall 64-96 px (n=29)"`` -> ``"64-96 px, 29 pedestrians"``."""
    m = re.fullmatch(r"recall (.+?) \(n=(\d+)\)", column)
    return f"{m.group(1)}, {m.group(2)} pedestrians" if m else column.removeprefix("recall ")


def apply_video(t: SeedTables) -> list[str]:
    """Notebook 11: how many of the street scene's pedestrians the detector found and how
    well the trained model labelled them, and the detector's recall by height."""
    rows = {r["pedestrian"]: r for r in t.records("apply_scene_tracks")}
    total = rows.pop("all")
    right = total["accuracy where found"]
    out = [f"The detector and tracker find the pedestrians in {f3(total['found (IoU >= 0.5)'])} of their "
           f"{int(total['frames'])} frames"
           + (f"; where found, the activity is right in {f3(right)} of them" if _finite(right) else "") + "."]
    missed = [p for p, r in rows.items() if r["found (IoU >= 0.5)"] == 0.0]
    if missed:
        out.append("Never found: " + ", ".join(f"{p} (median height {rows[p]['median height px']:.0f} px)"
                                               for p in missed) + ".")
    try:
        recs = t.records("apply_detector_recall")
    except MissingTable:
        return out
    default = next((r for r in recs if "(default)" in str(next(iter(r.values())))), None)
    if default is not None:
        bins = [(k, v) for k, v in default.items() if k.startswith("recall") and _finite(v)]
        if bins:
            low_k, low = min(bins, key=lambda b: b[1])
            high_k, high = max(bins, key=lambda b: b[1])
            small = low_k == bins[0][0]
            out.append(f"The detector's recall is lowest at {_height_bin(low_k)} ({f3(low)}) and highest "
                       f"at {_height_bin(high_k)} ({f3(high)})"
                       + (": the smallest pedestrians are lost before any cue sees them." if small else "."))
    return out


TOPICS = {"dataset": dataset, "pose": pose, "exemplar_svms": exemplar_svms, "gaze": gaze, "tracking": tracking,
          "apply_video": apply_video}

__all__ = ["TOPICS", "apply_video", "dataset", "exemplar_svms", "gaze", "pose", "tracking"]
