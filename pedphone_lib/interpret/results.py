"""Readings of the synthetic results against the paper: the hand windows (02), the K sweep
and the fusion (05), the ablation and errors (06), the sequential mode (08).

The reason given for a gap is one the workbook measured elsewhere (the annotated-joint
ceiling of notebook 06, the cue AUCs, the tracked-pose PCK), never prose written in advance.
"""
from __future__ import annotations

from typing import Callable


from .. import constants as C
from ..claims import MissingTable, SEQ_EVERY, SEQ_SINGLE, SeedTables, sparse_sequence_column
from ..metrics import wilson_interval
from .wording import (SAME_WITHIN, SIGNIFICANT_P, activity_words, degenerate_sentence, direction, f3,
                      majority_share, mcnemar_vs_majority)


def hand_windows(t: SeedTables, alpha: float | None = None) -> list[str]:
    """Table III at one window size (default the paper's, constants.WINDOW_ALPHA): how many validation
    hands the estimated joints' windows hold against the annotated joints', so that a Fig. 4 whose
    top rows mostly miss reads as the pose estimate's failure, not the windows'."""
    a = C.WINDOW_ALPHA if alpha is None else float(alpha)
    r = t.row("table3_hand_windows", alpha=f"{a:g}")
    est, gt, wrist = r["hand_centred"], r["hand_centred_gt_joints"], r["wrist_centred"]
    out = [f"At alpha = {a:g} the hand-centred windows of the estimated joints hold {f3(est)} of the validation "
           f"hands (wrist-centred {f3(wrist)}); placed from the annotated joints, the same windows hold {f3(gt)}."]
    if gt - est >= SAME_WITHIN:
        out.append(f"The {f3(gt - est)} between the two is what the pose estimate costs: the geometry of eq. 1 "
                   "holds, the estimated joints it starts from are what misses.")
    if est < 0.5:
        out.append("In this run most estimated-joint patches miss the hand, so the top two rows of Fig. 4 show "
                   "mostly forearm or background: this profile's pose network is too weak for the hand cue "
                   "(notebook 01's wrist PCK); the bottom row shows where the windows belong.")
    return out


def k_sweep_vs_majority(t: SeedTables) -> list[str]:
    """The K sweep (MAP and fusion at every K) against always answering the most common activity,
    with the degenerate decisions named: a class never recognised, a decision at or below the
    baseline."""
    top, share, n = majority_share(t)
    _, rows = t.table("k_sweep")
    recs = [t.row("k_sweep", K=r[0], method=r[1]) for r in rows]
    label = {"map": "MAP", "fusion": "fusion"}
    name = lambda r: f"{label.get(r['method'], r['method'])} at K = {int(r['K'])}"
    best = max(recs, key=lambda r: r["overall"])
    out = [f"Always answering \"{activity_words(top)}\" scores {f3(share)} on these {n} test pedestrians (the dashed "
           f"line of the K sweep). The best decision of the sweep is {name(best)} with {f3(best['overall'])}, "
           f"{best['overall'] - share:+.3f} against that line."]
    low = [r for r in recs if r["overall"] - share < SAME_WITHIN]
    if len(low) == len(recs):
        out.append(f"No decision of the sweep rises {SAME_WITHIN} above the baseline: in this run the cues carry no "
                   "evidence the classifier can use beyond the class counts.")
    elif low:
        out.append(f"At or below the baseline (less than {SAME_WITHIN} above it): "
                   + ", ".join(f"{name(r)} ({f3(r['overall'])})" for r in low) + ".")
    bad = degenerate_sentence([(name(r), r) for r in recs], top, "decision of the sweep")
    return out + (bad or ["Every decision of the sweep recognises some pedestrians of every class."])


def _height_upper(label: str) -> float:
    label = str(label)
    return float("inf") if label.startswith(">=") else float(label.split("-")[1])


def errors_by_height(t: SeedTables, small_px: float = 200.0) -> list[str]:
    """Where the errors are by pedestrian height (notebook 06's ``errors_by_height``): the best and
    the worst height bin with their Wilson intervals, and the pedestrians up to ``small_px`` tall
    (the paper: most mistakes there) against the taller ones."""
    _, rows = t.table("errors_by_height")
    recs = [t.row("errors_by_height", height_px=r[0]) for r in rows]
    for r in recs:
        r["height_px"] = str(r["height_px"]).replace(".0", "")
    best, worst = max(recs, key=lambda r: r["accuracy"]), min(recs, key=lambda r: r["accuracy"])

    def bin_text(r):
        lo, hi = wilson_interval(round(r["accuracy"] * r["n"]), int(r["n"]))
        return f"{r['height_px']} px ({f3(r['accuracy'])} of {int(r['n'])}, interval {lo:.2f} to {hi:.2f})"

    (b_lo, b_hi), (w_lo, w_hi) = (wilson_interval(round(r["accuracy"] * r["n"]), int(r["n"])) for r in (best, worst))
    out = [f"By height the best bin is {bin_text(best)}, the worst {bin_text(worst)}: "
           + ("their 95 % intervals overlap, so this test split cannot rank the heights." if w_hi >= b_lo else
              "their 95 % intervals do not overlap.")]
    small = [r for r in recs if _height_upper(r["height_px"]) <= small_px]
    large = [r for r in recs if _height_upper(r["height_px"]) > small_px]
    if not small or not large:
        return out
    n_all, e_all = sum(r["n"] for r in recs), sum(r["errors"] for r in recs)
    n_s, e_s = sum(r["n"] for r in small), sum(r["errors"] for r in small)
    n_l, e_l = sum(r["n"] for r in large), sum(r["errors"] for r in large)
    acc_s, acc_l = 1 - e_s / max(n_s, 1), 1 - e_l / max(n_l, 1)
    (s_lo, s_hi), (l_lo, l_hi) = wilson_interval(n_s - e_s, n_s), wilson_interval(n_l - e_l, n_l)
    out.append(f"Pedestrians up to {small_px:.0f} px tall are {n_s / max(n_all, 1):.0%} of the test split and make "
               f"{e_s / max(e_all, 1):.0%} of its errors (accuracy {f3(acc_s)} against {f3(acc_l)} above).")
    overlap = s_hi >= l_lo and l_hi >= s_lo
    chance = (f" Their 95 % intervals overlap ({s_lo:.2f} to {s_hi:.2f} against {l_lo:.2f} to {l_hi:.2f}): "
              "on this test split the difference may be chance.") if overlap else ""
    if acc_s < acc_l - SAME_WITHIN:
        out.append(("So the small pedestrians fare worse here, in the paper's direction" if overlap else
                    "So, as in the paper, the small pedestrians are the harder ones here")
                   + (" and make most of the errors." if e_s > e_all / 2 else
                      ", though the taller ones, being more, still make most of the errors.") + chance)
    elif acc_s > acc_l + SAME_WITHIN:
        out.append("So, unlike the paper, the small pedestrians are not the harder ones in this run: height does "
                   f"not explain its errors (the worst bin is {worst['height_px']} px)." + chance)
    else:
        out.append("Small and tall pedestrians are level in this run: height does not explain its errors.")
    return out


def table4_vs_paper(t: SeedTables) -> list[str]:
    """All cues' accuracy against the paper's, split into what the pose estimate costs (the
    annotated-joint ceiling) and what the data's own difficulty costs."""
    ours = t.row("table4_cue_ablation", cues="pose_hands_gaze")["overall"]
    paper = C.PAPER_TABLE4["pose_hands_gaze"][3]
    out = [f"With all cues this run classifies {f3(ours)} of the test pedestrians correctly; the paper reports "
           f"{f3(paper)}, {f3(paper - ours)} {'more' if paper > ours else 'less'}."]
    try:
        counts = t.row("fig2_activity_counts", split="test")
        n = int(counts["total"])
        majority = max(counts[a] for a in C.ACTIVITIES) / n
        m = mcnemar_vs_majority(t.row("table4_cue_ablation", cues="pose_hands_gaze"), counts)
        sure = (f"on the same {n} test pedestrians an exact McNemar test against always answering "
                f"\"{C.ACTIVITIES[m['majority']].replace('_', ' ')}\" counts {m['a_only']} pedestrians that only the "
                f"classifier gets right and {m['b_only']} that only the baseline does (p = {m['p_value']:.3f}): "
                + ("clearly above the baseline." if m["p_value"] < SIGNIFICANT_P else
                   "not yet separable from it; more test pedestrians would be needed to tell them apart."))
        out.append(f"Always answering the most common activity would score {f3(majority)}: "
                   + (f"the cues add {f3(ours - majority)} to that; {sure}" if ours - majority >= SAME_WITHIN else
                      "this run's classifier is no better than that, so its cues carry no usable evidence here "
                      "(with so few or so poorly estimated joints, see the ceiling below)."))
    except MissingTable:
        pass
    _, rows = t.table("table4_cue_ablation")
    out += degenerate_sentence([(r[0].replace("_only", " alone").replace("_", " + "),
                                  t.row("table4_cue_ablation", cues=r[0])) for r in rows], "none", "cue set")
    try:
        ceil = t.row("table4_cue_ablation_annotated", cues="pose_hands_gaze")["overall"]
    except MissingTable:
        return out + ["This run did not measure the annotated-joint ceiling (notebook 06's diagnostic), so the gap "
                      "cannot be split into what the pose estimate costs and what the data cost."]
    est_cost, data_gap = ceil - ours, paper - ceil
    out.append(f"Computed from the annotated joints instead of the estimated ones, the same classifier reaches "
               f"{f3(ceil)}: the pose estimate costs {f3(est_cost)}, and {f3(data_gap)} of the gap to the paper "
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
    out = [f"Adding the hands to pose, texting accuracy {direction(d)} ({f3(pose['texting'])} -> "
           f"{f3(hands['texting'])}) while phone calls go {f3(pose['phone_call'])} -> {f3(hands['phone_call'])}; "
           f"in the paper texting {direction(paper)} ({f3(C.PAPER_TABLE4['pose_only'][1])} -> "
           f"{f3(C.PAPER_TABLE4['pose_hands'][1])})."]
    try:
        hand_auc = t.row("ablation_cue_auc", score="hand evidence P(hand|texting)")["roc_auc"]
        prior_auc = t.row("ablation_cue_auc", score="prior evidence P(prior|texting)")["roc_auc"]
    except MissingTable:
        return out + ["This run wrote no cue AUCs (notebook 06), so the reason cannot be read off."]
    if d < -SAME_WITHIN:
        out.append(f"The reason is measured in notebook 06: the hand evidence separates texting from the rest with "
                   f"ROC AUC {f3(hand_auc)}, the pose prior with {f3(prior_auc)}, so multiplying in the weaker "
                   f"term moves borderline texters to other classes.")
        try:
            annotated_hands = t.row("cue_sources", pose_joints="estimated", hand_joints="annotated",
                                    gaze_joints="estimated")["texting"]
            fixed = annotated_hands - hands["texting"]
            out.append(f"Placing the hand windows from the annotated joints gives texting {f3(annotated_hands)}: "
                       + ("the windows' placement explains part of the loss." if fixed > SAME_WITHIN else
                          "the loss is not the windows' placement but what the exemplar SVMs see in them."))
        except MissingTable:
            pass
    else:
        out.append(f"Here the hand evidence (texting ROC AUC {f3(hand_auc)}, pose prior {f3(prior_auc)}) does not "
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
    out = [f"Over the test sequences, sequential mode (ESVMs every {n} frames) labels {f3(sparse)} of the frames "
           f"correctly, single-frame mode {f3(single)} ({sparse - single:+.3f})."]
    tracker, stale = every - single, sparse - every
    out.append(f"Running the ESVMs on every frame of the tracked pose gives {f3(every)}: the tracked pose instead "
               f"of the per-frame estimate accounts for {tracker:+.3f}, the stale hand evidence between ESVM runs "
               f"for {stale:+.3f}.")
    try:
        untracked = t.row("table5_tracking_pck", measurement="untracked", source="ours")["mean"]
        rates = [m for m in ("30Hz", "15Hz", "10Hz", "5Hz")]
        tracked = {m: t.row("table5_tracking_pck", measurement=m, source="ours")["mean"] for m in rates}
        worst = min(tracked, key=tracked.get)
        low = min(tracked.values())
        out.append(f"Table V puts the tracked pose's mean PCK at {f3(low)} to "
                   f"{f3(max(tracked.values()))} (lowest at {worst}) against {f3(untracked)} untracked, so the "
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


TOPICS: dict[str, Callable[[SeedTables], list[str]]] = {
    "table4": table4_vs_paper,
    "texting_hands": texting_with_hands,
    "fusion_vs_map": fusion_vs_map,
    "sequential": sequential_vs_single,
    "hand_windows": hand_windows,
    "k_sweep": k_sweep_vs_majority,
    "errors_by_height": errors_by_height,
}

__all__ = ["TOPICS", "errors_by_height", "fusion_vs_map", "hand_windows", "k_sweep_vs_majority",
           "sequential_vs_single", "table4_vs_paper", "texting_with_hands"]
