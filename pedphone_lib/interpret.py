"""Results in words: what a run's tables say against the paper, and why, from the numbers.

Each function reads the tables one run wrote (``reports/.../tables/*.csv``, through
:class:`~pedphone_lib.claims.SeedTables`) and returns sentences that quote them; the reason
given for a gap is one the workbook measured elsewhere (the annotated-joint ceiling of
notebook 06, the cue AUCs, the tracked-pose PCK), never prose written in advance.  A
sentence therefore changes when a run changes.  A table a sentence needs that the run did
not write gives a sentence saying so instead of an error, so a partial run still reads.

``explain(topic, tables_dir)`` returns the sentences of one topic (:data:`TOPICS`);
``show(topic, tables_dir)`` prints them as one paragraph each, for a notebook cell.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from . import constants as C
from .claims import SEQ_EVERY, SEQ_SINGLE, MissingTable, SeedTables, sparse_sequence_column

SIGNIFICANT_P = 0.05   # McNemar p below which a paired difference is called separable
SAME_WITHIN = 0.02     # accuracy differences below this are "level"


def _f(x: float) -> str:
    return f"{x:.3f}"


def _direction(delta: float, up: str = "rises", down: str = "falls", level: str = "stays level") -> str:
    return level if abs(delta) < SAME_WITHIN else (up if delta > 0 else down)


def hand_windows(t: SeedTables, alpha: float | None = None) -> list[str]:
    """Table III at one window size (default the paper's, constants.WINDOW_ALPHA): how many validation
    hands the estimated joints' windows hold against the annotated joints', so that a Fig. 4 whose
    top rows mostly miss reads as the pose estimate's failure, not the windows'."""
    a = C.WINDOW_ALPHA if alpha is None else float(alpha)
    r = t.row("table3_hand_windows", alpha=f"{a:g}")
    est, gt, wrist = r["hand_centred"], r["hand_centred_gt_joints"], r["wrist_centred"]
    out = [f"At alpha = {a:g} the hand-centred windows of the estimated joints hold {_f(est)} of the validation "
           f"hands (wrist-centred {_f(wrist)}); placed from the annotated joints, the same windows hold {_f(gt)}."]
    if gt - est >= SAME_WITHIN:
        out.append(f"The {_f(gt - est)} between the two is what the pose estimate costs: the geometry of eq. 1 "
                   "holds, the estimated joints it starts from are what misses.")
    if est < 0.5:
        out.append("In this run most estimated-joint patches miss the hand, so the top two rows of Fig. 4 show "
                   "mostly forearm or background: this profile's pose network is too weak for the hand cue "
                   "(notebook 01's wrist PCK); the bottom row shows where the windows belong.")
    return out


def _mcnemar_vs_majority(acc: dict, counts: dict) -> dict:
    """Exact McNemar test of a classifier against always answering the most common activity,
    from its per-class accuracies ``acc`` and the test ``counts`` per activity alone: whether
    the baseline is right depends only on a pedestrian's class, so the per-class accuracies
    fix both discordant counts.  Returns :func:`~pedphone_lib.metrics.mcnemar_exact`'s dict
    plus ``majority`` (the activity index)."""
    import numpy as np

    from .metrics import mcnemar_exact

    top = max(range(len(C.ACTIVITIES)), key=lambda i: counts[C.ACTIVITIES[i]])
    y, pred = [], []
    for i, a in enumerate(C.ACTIVITIES):
        n = int(counts[a])
        right = int(round(float(acc[a]) * n))
        y += [i] * n
        pred += [i] * right + [(i + 1) % len(C.ACTIVITIES)] * (n - right)   # any wrong label
    y = np.asarray(y)
    return {**mcnemar_exact(y, np.asarray(pred), np.full(len(y), top)), "majority": top}


def table4_vs_paper(t: SeedTables) -> list[str]:
    """All cues' accuracy against the paper's, split into what the pose estimate costs (the
    annotated-joint ceiling) and what the data's own difficulty costs."""
    ours = t.row("table4_cue_ablation", cues="pose_hands_gaze")["overall"]
    paper = C.PAPER_TABLE4["pose_hands_gaze"][3]
    out = [f"With all cues this run classifies {_f(ours)} of the test pedestrians correctly; the paper reports "
           f"{_f(paper)}, {_f(paper - ours)} {'more' if paper > ours else 'less'}."]
    try:
        counts = t.row("fig2_activity_counts", split="test")
        n = int(counts["total"])
        majority = max(counts[a] for a in C.ACTIVITIES) / n
        m = _mcnemar_vs_majority(t.row("table4_cue_ablation", cues="pose_hands_gaze"), counts)
        sure = (f"on the same {n} test pedestrians an exact McNemar test against always answering "
                f"\"{C.ACTIVITIES[m['majority']].replace('_', ' ')}\" counts {m['a_only']} pedestrians that only the "
                f"classifier gets right and {m['b_only']} that only the baseline does (p = {m['p_value']:.3f}): "
                + ("clearly above the baseline." if m["p_value"] < SIGNIFICANT_P else
                   "not yet separable from it; more test pedestrians would be needed to tell them apart."))
        out.append(f"Always answering the most common activity would score {_f(majority)}: "
                   + (f"the cues add {_f(ours - majority)} to that; {sure}" if ours - majority >= SAME_WITHIN else
                      "this run's classifier is no better than that, so its cues carry no usable evidence here "
                      "(with so few or so poorly estimated joints, see the ceiling below)."))
    except MissingTable:
        pass
    try:
        ceil = t.row("table4_cue_ablation_annotated", cues="pose_hands_gaze")["overall"]
    except MissingTable:
        return out + ["This run did not measure the annotated-joint ceiling (notebook 06's diagnostic), so the gap "
                      "cannot be split into what the pose estimate costs and what the data cost."]
    est_cost, data_gap = ceil - ours, paper - ceil
    out.append(f"Computed from the annotated joints instead of the estimated ones, the same classifier reaches "
               f"{_f(ceil)}: the pose estimate costs {_f(est_cost)}, and {_f(data_gap)} of the gap to the paper "
               f"remains even with perfect joints.")
    if data_gap > est_cost:
        out.append("Most of the gap is therefore not the pose network's: it lies in the data (this synthetic "
                   "street's look-alike confusers such as drinking or a hand at the face, and its number of training "
                   "pedestrians), which a better pose estimate would not remove.")
    else:
        out.append("Most of the gap is therefore the pose estimate's: better joints would close more of it "
                   "than anything in the classifier.")
    return out


def texting_with_hands(t: SeedTables) -> list[str]:
    """What adding the hand cue does to texting, and the measured reason."""
    pose = t.row("table4_cue_ablation", cues="pose_only")
    hands = t.row("table4_cue_ablation", cues="pose_hands")
    d = hands["texting"] - pose["texting"]
    paper = C.PAPER_TABLE4["pose_hands"][1] - C.PAPER_TABLE4["pose_only"][1]
    out = [f"Adding the hands to pose, texting accuracy {_direction(d)} ({_f(pose['texting'])} -> "
           f"{_f(hands['texting'])}) while phone calls go {_f(pose['phone_call'])} -> {_f(hands['phone_call'])}; "
           f"in the paper texting {_direction(paper)} ({_f(C.PAPER_TABLE4['pose_only'][1])} -> "
           f"{_f(C.PAPER_TABLE4['pose_hands'][1])})."]
    try:
        hand_auc = t.row("ablation_cue_auc", score="hand evidence P(hand|texting)")["roc_auc"]
        prior_auc = t.row("ablation_cue_auc", score="prior evidence P(prior|texting)")["roc_auc"]
    except MissingTable:
        return out + ["This run wrote no cue AUCs (notebook 06), so the reason cannot be read off."]
    if d < -SAME_WITHIN:
        out.append(f"The reason is measured in notebook 06: the hand evidence separates texting from the rest with "
                   f"ROC AUC {_f(hand_auc)}, the pose prior with {_f(prior_auc)}, so multiplying in the weaker "
                   f"term moves borderline texters to other classes.")
        try:
            annotated_hands = t.row("cue_sources", pose_joints="estimated", hand_joints="annotated",
                                    gaze_joints="estimated")["texting"]
            fixed = annotated_hands - hands["texting"]
            out.append(f"Placing the hand windows from the annotated joints gives texting {_f(annotated_hands)}: "
                       + ("the windows' placement explains part of the loss." if fixed > SAME_WITHIN else
                          "the loss is not the windows' placement but what the exemplar SVMs see in them."))
        except MissingTable:
            pass
    else:
        out.append(f"Here the hand evidence (texting ROC AUC {_f(hand_auc)}, pose prior {_f(prior_auc)}) does not "
                   "cost texting, as in the paper.")
    return out


def fusion_vs_map(t: SeedTables) -> list[str]:
    """Whether SVM fusion and MAP are told apart at any K (McNemar on the same test pedestrians)."""
    _, rows = t.table("k_sweep_significance")
    ks = sorted({int(float(r[0])) for r in rows})
    recs = [t.row("k_sweep_significance", K=k) for k in ks]
    sep = [r for r in recs if r["mcnemar_p"] < SIGNIFICANT_P]
    diffs = ", ".join(f"K = {int(r['K'])}: {r['fusion'] - r['map']:+.3f} (p {r['mcnemar_p']:.2f})" for r in recs)
    out = [f"Fusion minus MAP accuracy, with McNemar's p on the same test pedestrians: {diffs}."]
    if not sep:
        n = t.n_test()
        out.append(f"At no K is the difference separable at p < {SIGNIFICANT_P}: on {n} test pedestrians the two "
                   "decisions disagree on too few of them for the paper's margin (fusion above MAP at every K, "
                   "Fig. 7) to show. Either could be the better one here; more test pedestrians (or seeds, "
                   "`make seeds`) would be needed to tell.")
    else:
        better = [int(r["K"]) for r in sep if r["fusion"] > r["map"]]
        worse = [int(r["K"]) for r in sep if r["fusion"] <= r["map"]]
        if better:
            out.append(f"Fusion is separably above MAP at K = {', '.join(map(str, better))}, as in the paper.")
        if worse:
            out.append(f"MAP is separably above fusion at K = {', '.join(map(str, worse))}, against the paper.")
    return out


def sequential_vs_single(t: SeedTables) -> list[str]:
    """Sequential mode against single-frame mode, split into the tracked pose's part and the
    stale exemplar SVMs' part."""
    r = t.row("sequence_accuracy", sequence="all")
    sparse_col, n = sparse_sequence_column(r)
    sparse, every, single = r[sparse_col], r[SEQ_EVERY], r[SEQ_SINGLE]
    out = [f"Over the test sequences, sequential mode (ESVMs every {n} frames) labels {_f(sparse)} of the frames "
           f"correctly, single-frame mode {_f(single)} ({sparse - single:+.3f})."]
    tracker, stale = every - single, sparse - every
    out.append(f"Running the ESVMs on every frame of the tracked pose gives {_f(every)}: the tracked pose instead "
               f"of the per-frame estimate accounts for {tracker:+.3f}, the stale hand evidence between ESVM runs "
               f"for {stale:+.3f}.")
    try:
        untracked = t.row("table5_tracking_pck", measurement="untracked", source="ours")["mean"]
        rates = [m for m in ("30Hz", "15Hz", "10Hz", "5Hz")]
        tracked = {m: t.row("table5_tracking_pck", measurement=m, source="ours")["mean"] for m in rates}
        worst = min(tracked, key=tracked.get)
        low = min(tracked.values())
        out.append(f"Table V puts the tracked pose's mean PCK at {_f(low)} to "
                   f"{_f(max(tracked.values()))} (lowest at {worst}) against {_f(untracked)} untracked, so the "
                   + ("tracker improves on the per-frame pose." if low > untracked + SAME_WITHIN else
                      "tracker loses little pose accuracy; what it changes is which neighbours the classifier sees "
                      "frame to frame." if low > untracked - SAME_WITHIN else
                      "tracked pose is itself worse than the per-frame estimate."))
    except MissingTable:
        pass
    if sparse > single - SAME_WITHIN:
        out.append("Sequential mode is level with or above single-frame mode here, as the paper finds, at a "
                   "fraction of the cost.")
    elif abs(stale) < abs(tracker):
        out.append("The larger part is the tracker's, not the ESVM schedule's: the paper's speed-up (ESVMs only "
                   f"every {n} frames) is close to free here.")
    else:
        out.append("The larger part is the stale hand evidence: more frequent ESVM runs (or the adaptive mode) "
                   "would recover it, at their cost.")
    return out


def real_photos(t: SeedTables) -> list[str]:
    """Real-photo fusion against pose alone, with the cues' separability on photos as the reason."""
    try:
        r = t.row("real_significance", comparison="fusion - pose only")
    except MissingTable:
        return ["This run wrote no real-photo comparison (notebook 10 needs the Stanford 40 photos)."]
    d, lo, hi = r["balanced difference"], r["ci low"], r["ci high"]
    level = lo <= 0 <= hi
    out = [f"On the real photos, fusion of all cues minus pose alone is {d:+.3f} balanced accuracy "
           f"(95 % bootstrap interval {lo:+.3f} to {hi:+.3f}): "
           + ("level with pose alone, the interval straddles zero; in the paper the hand and gaze cues add "
              f"{C.PAPER_TABLE4['pose_hands_gaze'][3] - C.PAPER_TABLE4['pose_only'][3]:.3f}." if level else
              ("above pose alone." if lo > 0 else "below pose alone."))]
    try:
        auc = {term: t.row("real_cue_auc", term=term) for term in ("prior", "hand", "gaze")}
        out.append("The reason is in the cue AUCs of notebook 10 (0.5 is chance): for texting the pose prior "
                   f"scores {_f(auc['prior']['texting'])}, the hands {_f(auc['hand']['texting'])}, the gaze "
                   f"{_f(auc['gaze']['texting'])}; for calls {_f(auc['prior']['phone_call'])}, "
                   f"{_f(auc['hand']['phone_call'])} and {_f(auc['gaze']['phone_call'])}. "
                   + ("Hand and gaze terms near chance carry little the pose prior does not, so fusion cannot "
                      "rise much above it." if max(auc['hand']['phone_call'], auc['gaze']['phone_call']) < 0.6
                      else "The hand or gaze term separates calls on its own, so fusion has something to add."))
    except MissingTable:
        pass
    try:   # the ceiling: the detector's keypoints as every photo's joints (notebook 10, keypoints_all_folds)
        kp = t.row("real_keypoints_cv", method="fusion (pose+hands+gaze)")
        est = t.row("real_vs_baseline", method="multi-cue fusion (pose+hands+gaze)")
        target = C.REAL_PHOTO_TARGET
        out.append(f"With the automatic keypoints as every photo's joints, in all folds, the same fusion reaches "
                   f"{_f(kp['balanced'])} balanced accuracy (estimated joints: {_f(est['balanced'])}; texting "
                   f"{_f(kp['texting'])}, calls {_f(kp['phone_call'])}): "
                   + (f"even joints as good as the detector's leave the method below the target of {target:.2f}, so "
                      "the pose estimate is not all that holds it back." if kp["balanced"] < target else
                      f"joints as good as the detector's would carry the method to the target of {target:.2f}, so "
                      "the pose estimate is what holds it back."))
    except MissingTable:
        pass
    out += _real_pose_ceiling(t)
    return out


def _real_pose_ceiling(t: SeedTables) -> list[str]:
    """Each wrist held out against the same fine-tuned networks on the half each trained on
    (notebook 10's pose table): is what it lacks generalisation, or the fit itself?"""
    try:
        after = t.row("real_pose_pck", network="fine-tuned on the other half (after)", threshold=0.2)
        seen = t.row("real_pose_pck", network="fine-tuned, on the half it trained on", threshold=0.2)
    except MissingTable:
        return []
    target = C.REAL_WRIST_TARGET
    parts = []
    for side, joint in (("right", "r_wrist"), ("left", "l_wrist")):
        held, fit = after[joint], seen[joint]
        why = ("reaches the target" if held >= target else
               "fitted to the target where it was seen, so what it lacks is generalisation" if fit >= target else
               "below the target even where it was seen: the network does not fit these keypoints even there")
        parts.append(f"{side} {_f(held)} held out, {_f(fit)} on the half each network was fine-tuned on ({why})")
    return [f"The wrists, PCK@0.2 against the automatic keypoints, target {target:.2f}: " + "; ".join(parts) + "."]


def other_classes(t: SeedTables) -> list[str]:
    """What photos of the other Stanford 40 classes, added to training as "none", did to fusion."""
    try:
        _, rows = t.table("real_other_classes")
        plain = t.row("real_other_classes", method="multi-cue fusion", **{"training set": "eight classes"})
    except MissingTable:
        return ["This run wrote no real-photo comparison with the other classes in training "
                "(notebook 10, `other_classes = True`)."]
    label = next(r[1] for r in rows if r[0] == "multi-cue fusion" and r[1] != "eight classes")
    wide = t.row("real_other_classes", method="multi-cue fusion", **{"training set": label})
    d, lo, hi = wide["difference"], wide["ci low"], wide["ci high"]
    verdict = ("does not separate from training on the eight classes alone (the interval holds zero)" if lo <= 0 <= hi
               else "helps: the interval lies above zero" if lo > 0 else "hurts: the interval lies below zero")
    moves = ", ".join(f"{a.replace('_', ' ')} {_f(plain[a])} -> {_f(wide[a])}" for a in C.ACTIVITIES)
    return [f"With {label[2:].replace(' as none', '')} in every fold's training set as \"none\", the fusion's "
            f"balanced accuracy moves {_f(plain['balanced'])} -> {_f(wide['balanced'])} ({d:+.3f}, 95 % interval "
            f"{lo:+.3f} to {hi:+.3f}): more variety of \"none\" {verdict}.  Recall per class: {moves}."]


TOPICS: dict[str, Callable[[SeedTables], list[str]]] = {
    "table4": table4_vs_paper,
    "texting_hands": texting_with_hands,
    "fusion_vs_map": fusion_vs_map,
    "sequential": sequential_vs_single,
    "hand_windows": hand_windows,
    "real_photos": real_photos,
    "other_classes": other_classes,
}


def explain(topic: str, tables_dir: Path | str) -> list[str]:
    """The sentences of ``topic`` (a key of :data:`TOPICS`) for the tables in ``tables_dir``."""
    if topic not in TOPICS:
        raise ValueError(f"unknown topic {topic!r}: expected one of {tuple(TOPICS)}")
    try:
        return TOPICS[topic](SeedTables(tables_dir))
    except MissingTable as e:
        return [f"Not interpreted: a table it needs is missing ({e.args[0]}); run the notebooks before this one."]


def show(topic: str, tables_dir: Path | str) -> None:
    """Show :func:`explain` as Markdown in a notebook (plain text elsewhere)."""
    from .display import show_markdown

    show_markdown("\n\n".join(explain(topic, tables_dir)))


__all__ = ["SIGNIFICANT_P", "TOPICS", "explain", "fusion_vs_map", "hand_windows", "other_classes", "real_photos",
           "sequential_vs_single", "show", "table4_vs_paper", "texting_with_hands"]
