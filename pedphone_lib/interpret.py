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

import numpy as np

from . import constants as C
from .claims import MissingTable, SEQ_EVERY, SEQ_SINGLE, SeedTables, sparse_sequence_column
from .display import show_markdown
from .metrics import mcnemar_exact, wilson_interval
from .realphoto import landmark_report as lr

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
    top = max(range(len(C.ACTIVITIES)), key=lambda i: counts[C.ACTIVITIES[i]])
    y, pred = [], []
    for i, a in enumerate(C.ACTIVITIES):
        n = int(counts[a])
        right = int(round(float(acc[a]) * n))
        y += [i] * n
        pred += [i] * right + [(i + 1) % len(C.ACTIVITIES)] * (n - right)   # any wrong label
    y = np.asarray(y)
    return {**mcnemar_exact(y, np.asarray(pred), np.full(len(y), top)), "majority": top}


def _activity(a: str) -> str:
    return a.replace("_", " ")


def _majority_share(t: SeedTables) -> tuple[str, float, int]:
    """The test split's most common activity, its share (what always answering it scores) and
    the number of test pedestrians, from ``fig2_activity_counts``."""
    counts = t.row("fig2_activity_counts", split="test")
    n = int(counts["total"])
    top = max(C.ACTIVITIES, key=lambda a: counts[a])
    return top, counts[top] / max(n, 1), n


def _never_recognised(row: dict, activities=C.ACTIVITIES) -> list[str]:
    """The activities a row of per-class accuracies (recalls) gets right for no test pedestrian."""
    return [_activity(a) for a in activities if isinstance(row.get(a), float) and row[a] == 0.0]


def _degenerate(row: dict, majority: str, unit: str = "test pedestrian") -> str | None:
    """What is degenerate about a decision with per-class accuracies (recalls) ``row``: it gets only
    the ``unit``s of the majority class right, or no ``unit`` of some class; None when neither."""
    never = _never_recognised(row)
    if not never:
        return None
    others = [_activity(a) for a in C.ACTIVITIES if a != majority]
    if sorted(never) == sorted(others) and row.get(majority) == 1.0:
        return f"gets only the \"{_activity(majority)}\" {unit}s right"
    return f"recognises no {' and no '.join(never)} {unit.split()[-1]}"


def _degenerate_sentence(named_rows: list[tuple[str, dict]], majority: str, what: str,
                         unit: str = "test pedestrian") -> list[str]:
    """One sentence naming the degenerate decisions among ``named_rows``, grouped by what is wrong
    with them ("every <what>" when all share it); no sentence when none is."""
    groups: dict[str, list[str]] = {}
    for name, row in named_rows:
        flaw = _degenerate(row, majority, unit)
        if flaw:
            groups.setdefault(flaw, []).append(name)
    if not groups:
        return []
    parts = [(f"every {what}" if len(names) == len(named_rows) else
              f"each of {', '.join(names[:-1])} and {names[-1]}" if len(names) > 1 else names[0]) + f" {flaw}"
             for flaw, names in groups.items()]
    one_class = any(flaw.startswith("gets only") for flaw in groups)
    return [_upper("; ".join(parts)) + (": such a decision scores no more than always answering that class, "
                                        "whatever the cues know." if one_class else ".")]


def _upper(text: str) -> str:
    return text[:1].upper() + text[1:]


def k_sweep_vs_majority(t: SeedTables) -> list[str]:
    """The K sweep (MAP and fusion at every K) against always answering the most common activity,
    with the degenerate decisions named: a class never recognised, a decision at or below the
    baseline."""
    top, share, n = _majority_share(t)
    _, rows = t.table("k_sweep")
    recs = [t.row("k_sweep", K=r[0], method=r[1]) for r in rows]
    label = {"map": "MAP", "fusion": "fusion"}
    name = lambda r: f"{label.get(r['method'], r['method'])} at K = {int(r['K'])}"
    best = max(recs, key=lambda r: r["overall"])
    out = [f"Always answering \"{_activity(top)}\" scores {_f(share)} on these {n} test pedestrians (the dashed line "
           f"of the K sweep). The best decision of the sweep is {name(best)} with {_f(best['overall'])}, "
           f"{best['overall'] - share:+.3f} against that line."]
    low = [r for r in recs if r["overall"] - share < SAME_WITHIN]
    if len(low) == len(recs):
        out.append(f"No decision of the sweep rises {SAME_WITHIN} above the baseline: in this run the cues carry no "
                   "evidence the classifier can use beyond the class counts.")
    elif low:
        out.append(f"At or below the baseline (less than {SAME_WITHIN} above it): "
                   + ", ".join(f"{name(r)} ({_f(r['overall'])})" for r in low) + ".")
    bad = _degenerate_sentence([(name(r), r) for r in recs], top, "decision of the sweep")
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
        return f"{r['height_px']} px ({_f(r['accuracy'])} of {int(r['n'])}, interval {lo:.2f} to {hi:.2f})"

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
               f"{e_s / max(e_all, 1):.0%} of its errors (accuracy {_f(acc_s)} against {_f(acc_l)} above).")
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


def _real_baselines(t: SeedTables) -> list[str]:
    """Real-photo fusion against the HOG baseline and against always answering "none", with the
    decisions that answer one class for every photo named."""
    try:
        rows = {m: t.row("real_vs_baseline", method=m) for m in
                ("multi-cue fusion (pose+hands+gaze)", "pose only (fusion)", "MAP (pose+hands+gaze)",
                 "baseline: person HOG + linear SVM")}
    except MissingTable:
        return []
    fu, hog = rows["multi-cue fusion (pose+hands+gaze)"], rows["baseline: person HOG + linear SVM"]
    chance = 1 / len(C.ACTIVITIES)
    d = fu["balanced"] - hog["balanced"]
    try:
        _, photos = t.table("real_dataset")
        counts = [t.row("real_dataset", **{"class": r[0]}) for r in photos]
        none_share = sum(r["photos"] for r in counts if r["activity"] == "none") / sum(r["photos"] for r in counts)
        overall = f", overall {_f(none_share)}"
    except (MissingTable, KeyError, ZeroDivisionError):
        overall = ""
    out = [f"Against the baselines: fusion's balanced accuracy {_f(fu['balanced'])}, the no-pose HOG baseline's "
           f"{_f(hog['balanced'])}, always answering \"none\" {_f(chance)} (balanced{overall}). Fusion is "
           + ("level with the HOG baseline" if abs(d) < SAME_WITHIN else
              "above the HOG baseline" if d > 0 else "below the HOG baseline")
           + f" ({d:+.3f})"
           + ("; no better than answering \"none\" for every photo." if fu["balanced"] - chance < SAME_WITHIN else ".")]
    try:
        s = t.row("real_significance", comparison="fusion - HOG baseline")
        if s["ci low"] <= 0 <= s["ci high"]:
            out[-1] += (f" The bootstrap interval of that difference ({s['ci low']:+.3f} to {s['ci high']:+.3f}) "
                        "holds zero: these photos cannot tell the two apart.")
    except MissingTable:
        pass
    short = {"multi-cue fusion (pose+hands+gaze)": "fusion", "pose only (fusion)": "pose only",
             "MAP (pose+hands+gaze)": "MAP", "baseline: person HOG + linear SVM": "the HOG baseline"}
    return out + _degenerate_sentence([(short[m], r) for m, r in rows.items()], "none", "method", unit="photo")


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
    _, rows = t.table("table4_cue_ablation")
    out += _degenerate_sentence([(r[0].replace("_only", " alone").replace("_", " + "),
                                  t.row("table4_cue_ablation", cues=r[0])) for r in rows], "none", "cue set")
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
    out += _real_baselines(t)
    try:
        auc = {term: t.row("real_cue_auc", term=term) for term in ("prior", "hand", "gaze")}
        out.append("The reason is in the cue AUCs of notebook 10 (0.5 is chance): for texting the pose prior "
                   f"scores {_f(auc['prior']['texting'])}, the hands {_f(auc['hand']['texting'])}, the gaze "
                   f"{_f(auc['gaze']['texting'])}; for calls {_f(auc['prior']['phone_call'])}, "
                   f"{_f(auc['hand']['phone_call'])} and {_f(auc['gaze']['phone_call'])}. "
                   + ("Hand and gaze terms near chance carry little the pose prior does not, so fusion cannot "
                      "rise much above it." if max(auc['hand']['phone_call'], auc['gaze']['phone_call']) < 0.6
                      else "The hand or gaze term separates calls on its own, so fusion has something to add"
                      + ("." if lo > 0 else ", yet in this run fusion does not rise above pose alone: what the term "
                         "knows, the fusion SVM trained on these photos does not turn into accuracy.")))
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


def landmark_cue(t: SeedTables) -> list[str]:
    """The landmark cue of notebook 10 (beyond the paper): the fusion with and without it, the
    cue alone, the targets (:data:`~pedphone_lib.realphoto.landmark_report.TARGET_BALANCED`,
    ``TARGET_CONFUSER_SHARE`` for each confuser class) and, where one is missed, where the cue
    stops: on the photos without a detected hand or body, or on the confusers themselves."""
    try:
        _, rows = t.table("real_landmark_cue")
    except MissingTable:
        return ["This run wrote no real-photo landmark-cue tables (notebook 10's section on MediaPipe's landmarks: the "
                "landmark models are not installed here, or `landmark_cue = False`)."]
    m = lr.METHODS
    paper, cue = t.row("real_landmark_cue", method=m[lr.PAPER]), t.row("real_landmark_cue", method=m[lr.WITH_CUE])
    alone = t.row("real_landmark_cue", method=m["landmark_cue"])

    def recalls(r):
        return ", ".join(f"{_activity(a)} {_f(r[a])}" for a in C.ACTIVITIES)

    d, lo, hi = cue["difference"], cue["ci low"], cue["ci high"]
    sep = ("the interval holds zero: these photos cannot tell the two apart" if lo <= 0 <= hi else
           "the interval lies above zero" if lo > 0 else "the interval lies below zero")
    out = [f"With the landmark cue beside the paper's cues the fusion's balanced accuracy is {_f(cue['balanced'])} "
           f"(recall {recalls(cue)}), without it {_f(paper['balanced'])} ({recalls(paper)}): {d:+.3f}, 95 % "
           f"bootstrap interval {lo:+.3f} to {hi:+.3f} ({sep}). The cue alone reaches {_f(alone['balanced'])} "
           f"({recalls(alone)})."]
    target = lr.TARGET_BALANCED
    met_balanced = cue["balanced"] >= target
    out.append(f"Target balanced accuracy >= {target:.2f}: " + ("met." if met_balanced else
               f"not met ({_f(target - cue['balanced'])} short)."))
    shares = {}
    try:
        _, share_rows = t.table("real_landmark_phone_share")
        shares = {r[0]: t.row("real_landmark_phone_share", **{"class": r[0]}) for r in share_rows}
    except MissingTable:
        pass
    confusers = [c for c in lr.CONFUSERS if c in shares]
    over = [c for c in confusers if shares[c]["phone share with the cue"] > lr.TARGET_CONFUSER_SHARE]
    if confusers:
        moves = "; ".join(f"{_activity(c)} {shares[c]['phone share without the cue']:.0%} -> "
                          f"{shares[c]['phone share with the cue']:.0%}" for c in confusers)
        out.append(f"Photos sent to a phone class (texting or call), without -> with the cue: {moves}. Target at "
                   f"most {lr.TARGET_CONFUSER_SHARE:.0%} for each confuser: "
                   + ("met." if not over else f"not met for {', '.join(_activity(c) for c in over)}."))
    if not met_balanced or over:
        out += _landmark_limits(t, target, over)
    try:
        lm = t.row("real_pose_pck", network=lr.POSE_ROW, threshold=0.2)
        cpm = t.row("real_pose_pck", network="fine-tuned on the other half (after)", threshold=0.2)
        mean = [sum(r[j] for j in C.JOINTS) / len(C.JOINTS) for r in (lm, cpm)]
        out.append(f"MediaPipe's joints, never trained on these photos, agree with the automatic keypoints at "
                   f"PCK@0.2 {_f(mean[0])} on average (wrists {_f(lm['r_wrist'])} / {_f(lm['l_wrist'])}), the "
                   f"fine-tuned CPM held out at {_f(mean[1])} (wrists {_f(cpm['r_wrist'])} / {_f(cpm['l_wrist'])}).")
    except MissingTable:
        pass
    return out


def _landmark_limits(t: SeedTables, target: float, over: list[str]) -> list[str]:
    """Where the landmark cue stops, from the detection table: the photos without a hand (or a
    body) against those with one; whether the photos with a hand reach ``target``."""
    def group(name):
        try:
            return t.row("real_landmark_detection", **{"photos where": name})
        except MissingTable:
            return None

    col = "balanced with the cue"
    if group("all photos") is None:
        return ["The run wrote no accuracy by detection, so where the cue stops is not measured here."]
    out = []
    for what in ("hand", "body"):
        g, n = group(f"a {what} was found"), group(f"no {what} was found")
        if g is None or n is None:
            out.append(f"The landmark models found a {what} in {'every' if n is None else 'no'} photo.")
            continue
        gap = g[col] - n[col]
        out.append(f"On the {int(n['photos'])} photos ({n['share of photos']:.0%}) without a detected {what} the "
                   f"fusion with the cue reaches {_f(n[col])} balanced, on the {int(g['photos'])} with one "
                   f"{_f(g[col])}" + (f": a missing {what} costs {_f(gap)}." if gap >= SAME_WITHIN else "."))
    hand = group("a hand was found")
    if hand is not None and hand[col] >= target:
        out.append(f"With a hand found the fusion reaches the target ({_f(hand[col])} >= {target:.2f}): what stops "
                   "it is the photos where the landmark models find no hand.")
    elif hand is not None:
        out.append(f"Even on the photos with a hand found the fusion stays below the target ({_f(hand[col])} < "
                   f"{target:.2f}), so detection is not all that stops it: the hands' place and shape do not tell "
                   "what they hold" + (f" ({', '.join(_activity(c) for c in over)} go to a phone class above the "
                                       "target share)" if over else "") + ".")
    return out


TOPICS: dict[str, Callable[[SeedTables], list[str]]] = {
    "table4": table4_vs_paper,
    "texting_hands": texting_with_hands,
    "fusion_vs_map": fusion_vs_map,
    "sequential": sequential_vs_single,
    "hand_windows": hand_windows,
    "real_photos": real_photos,
    "other_classes": other_classes,
    "landmark_cue": landmark_cue,
    "k_sweep": k_sweep_vs_majority,
    "errors_by_height": errors_by_height,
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
    show_markdown("\n\n".join(explain(topic, tables_dir)))


__all__ = ["SIGNIFICANT_P", "TOPICS", "errors_by_height", "explain", "fusion_vs_map", "hand_windows",
           "k_sweep_vs_majority", "landmark_cue", "other_classes", "real_photos", "sequential_vs_single", "show",
           "table4_vs_paper", "texting_with_hands"]
