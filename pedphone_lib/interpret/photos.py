"""Readings of the real photos (notebook 10): the fusion against pose alone, the HOG baseline
and always answering "none", with the cues' separability on photos as the reason; the
photos of the other classes; the landmark cue against its targets."""
from __future__ import annotations


from .. import constants as C
from ..claims import MissingTable, SeedTables
from ..realphoto import landmark_report as lr
from .wording import (SAME_WITHIN, activity_words, degenerate_sentence,
                      f3)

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
        overall = f", overall {f3(none_share)}"
    except (MissingTable, KeyError, ZeroDivisionError):
        overall = ""
    out = [f"Against the baselines: fusion's balanced accuracy {f3(fu['balanced'])}, the no-pose HOG baseline's "
           f"{f3(hog['balanced'])}, always answering \"none\" {f3(chance)} (balanced{overall}). Fusion is "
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
    return out + degenerate_sentence([(short[m], r) for m, r in rows.items()], "none", "method", unit="photo")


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
                   f"scores {f3(auc['prior']['texting'])}, the hands {f3(auc['hand']['texting'])}, the gaze "
                   f"{f3(auc['gaze']['texting'])}; for calls {f3(auc['prior']['phone_call'])}, "
                   f"{f3(auc['hand']['phone_call'])} and {f3(auc['gaze']['phone_call'])}. "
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
                   f"{f3(kp['balanced'])} balanced accuracy (estimated joints: {f3(est['balanced'])}; texting "
                   f"{f3(kp['texting'])}, calls {f3(kp['phone_call'])}): "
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
        parts.append(f"{side} {f3(held)} held out, {f3(fit)} on the half each network was fine-tuned on ({why})")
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
    moves = ", ".join(f"{a.replace('_', ' ')} {f3(plain[a])} -> {f3(wide[a])}" for a in C.ACTIVITIES)
    return [f"With {label[2:].replace(' as none', '')} in every fold's training set as \"none\", the fusion's "
            f"balanced accuracy moves {f3(plain['balanced'])} -> {f3(wide['balanced'])} ({d:+.3f}, 95 % interval "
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
        return ", ".join(f"{activity_words(a)} {f3(r[a])}" for a in C.ACTIVITIES)

    d, lo, hi = cue["difference"], cue["ci low"], cue["ci high"]
    sep = ("the interval holds zero: these photos cannot tell the two apart" if lo <= 0 <= hi else
           "the interval lies above zero" if lo > 0 else "the interval lies below zero")
    out = [f"With the landmark cue beside the paper's cues the fusion's balanced accuracy is {f3(cue['balanced'])} "
           f"(recall {recalls(cue)}), without it {f3(paper['balanced'])} ({recalls(paper)}): {d:+.3f}, 95 % "
           f"bootstrap interval {lo:+.3f} to {hi:+.3f} ({sep}). The cue alone reaches {f3(alone['balanced'])} "
           f"({recalls(alone)})."]
    target = lr.TARGET_BALANCED
    met_balanced = cue["balanced"] >= target
    out.append(f"Target balanced accuracy >= {target:.2f}: " + ("met." if met_balanced else
               f"not met ({f3(target - cue['balanced'])} short)."))
    shares = {}
    try:
        _, share_rows = t.table("real_landmark_phone_share")
        shares = {r[0]: t.row("real_landmark_phone_share", **{"class": r[0]}) for r in share_rows}
    except MissingTable:
        pass
    confusers = [c for c in lr.CONFUSERS if c in shares]
    over = [c for c in confusers if shares[c]["phone share with the cue"] > lr.TARGET_CONFUSER_SHARE]
    if confusers:
        moves = "; ".join(f"{activity_words(c)} {shares[c]['phone share without the cue']:.0%} -> "
                          f"{shares[c]['phone share with the cue']:.0%}" for c in confusers)
        out.append(f"Photos sent to a phone class (texting or call), without -> with the cue: {moves}. Target at "
                   f"most {lr.TARGET_CONFUSER_SHARE:.0%} for each confuser: "
                   + ("met." if not over else f"not met for {', '.join(activity_words(c) for c in over)}."))
    if not met_balanced or over:
        out += _landmark_limits(t, target, over)
    try:
        lm = t.row("real_pose_pck", network=lr.POSE_ROW, threshold=0.2)
        cpm = t.row("real_pose_pck", network="fine-tuned on the other half (after)", threshold=0.2)
        mean = [sum(r[j] for j in C.JOINTS) / len(C.JOINTS) for r in (lm, cpm)]
        out.append(f"MediaPipe's joints, never trained on these photos, agree with the automatic keypoints at "
                   f"PCK@0.2 {f3(mean[0])} on average (wrists {f3(lm['r_wrist'])} / {f3(lm['l_wrist'])}), the "
                   f"fine-tuned CPM held out at {f3(mean[1])} (wrists {f3(cpm['r_wrist'])} / {f3(cpm['l_wrist'])}).")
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
                   f"fusion with the cue reaches {f3(n[col])} balanced, on the {int(g['photos'])} with one "
                   f"{f3(g[col])}" + (f": a missing {what} costs {f3(gap)}." if gap >= SAME_WITHIN else "."))
    hand = group("a hand was found")
    if hand is not None and hand[col] >= target:
        out.append(f"With a hand found the fusion reaches the target ({f3(hand[col])} >= {target:.2f}): what stops "
                   "it is the photos where the landmark models find no hand.")
    elif hand is not None:
        out.append(f"Even on the photos with a hand found the fusion stays below the target ({f3(hand[col])} < "
                   f"{target:.2f}), so detection is not all that stops it: the hands' place and shape do not tell "
                   "what they hold" + (f" ({', '.join(activity_words(c) for c in over)} go to a phone class above the "
                                       "target share)" if over else "") + ".")
    return out


def landmark_joints(t: SeedTables) -> list[str]:
    """The paper's method on BlazePose's joints against the CPM's (notebook 10, section 11):
    the fusion of the paper's cues with each, and each cue set whose bootstrap interval
    leaves zero."""
    try:
        recs = t.records("real_landmark_joints_cv")
    except MissingTable:
        return ["This run wrote no real-photo table of the paper's method on the landmark joints (notebook 10, "
                "section 11: the landmark models are not installed here, or `landmark_cue = False`)."]
    by = {(r["method"], r["joints"]): r for r in recs}
    fusion = lr.JOINT_METHODS[lr.PAPER]
    cpm, lm = by.get((fusion, lr.CPM_JOINTS)), by.get((fusion, lr.LANDMARK_JOINTS))
    if cpm is None or lm is None:
        return ["The landmark-joints table has no row of the paper's fusion for both joints; nothing to compare."]
    lo, hi = lm["ci low"], lm["ci high"]
    sep = ("the interval holds zero: these photos cannot tell the two apart" if lo <= 0 <= hi else
           "the interval lies above zero" if lo > 0 else "the interval lies below zero")
    out = [f"The paper's method with BlazePose's joints in place of the fine-tuned CPM's (pose neighbours, hand "
           f"windows, exemplar SVMs and gaze crop all placed by them): fusion balanced accuracy {f3(lm['balanced'])} "
           f"against {f3(cpm['balanced'])}, {lm['difference']:+.3f} (95 % interval {lo:+.3f} to {hi:+.3f}; {sep})."]
    hc = by.get((fusion, lr.HAND_CENTRED))
    if hc is not None:
        out.append(f"With the hand windows centred on the hands the landmarker found: {f3(hc['balanced'])} "
                   f"({hc['difference']:+.3f} against the CPM's joints, interval {hc['ci low']:+.3f} to "
                   f"{hc['ci high']:+.3f}).")
    where = {lr.LANDMARK_JOINTS: "on BlazePose's joints", lr.HAND_CENTRED: "with hand-centred windows"}
    moved = [(m, where[j], r["difference"], r["ci low"]) for (m, j), r in by.items()
             if j in where and m != fusion and (r["ci low"] > 0 or r["ci high"] < 0)]
    if moved:
        out.append("Where the interval leaves zero: " + "; ".join(
            f"{m} {d:+.3f} {w} ({'better' if lo_ > 0 else 'worse'})" for m, w, d, lo_ in moved) + ".")
    else:
        out.append("No other cue set's interval leaves zero: on these photos the joints' source moves none of them "
                   "by more than the photos can tell.")
    return out


def face_gaze(t: SeedTables) -> list[str]:
    """The gaze cue from the face points against the gaze network's, both on BlazePose's joints
    (notebook 10, section 11): the fusion's difference with its interval, and the gaze term's
    own held-out AUC per class."""
    try:
        recs = t.records("real_face_gaze_cv")
    except MissingTable:
        return ["This run wrote no real-photo table of the gaze cue from the face points (notebook 10, section 11: "
                "the landmark models are not installed here, or `landmark_cue = False`)."]
    by = {(r["method"], r["joints"]): r for r in recs}
    out = []
    for key in (lr.PAPER, lr.WITH_CUE):
        net, face = by.get((lr.JOINT_METHODS[key], lr.LANDMARK_JOINTS)), by.get((lr.JOINT_METHODS[key], lr.FACE_GAZE))
        if net is None or face is None:
            continue
        lo, hi = face["ci low"], face["ci high"]
        sep = ("the interval holds zero: the photos cannot tell the two gaze cues apart" if lo <= 0 <= hi else
               "the interval lies above zero" if lo > 0 else "the interval lies below zero")
        what = "The paper's fusion" if key == lr.PAPER else "With the landmark cue beside it, the fusion"
        out.append(f"{what} with gaze maps from the face points in place of the gaze network's: balanced accuracy "
                   f"{f3(face['balanced'])} against {f3(net['balanced'])}, {face['difference']:+.3f} (95 % interval "
                   f"{lo:+.3f} to {hi:+.3f}; {sep}).")
    if not out:
        return ["The face-point gaze table has no fusion row for both gaze cues; nothing to compare."]
    both = by.get((lr.JOINT_METHODS[lr.WITH_CUE], lr.FACE_GAZE_HANDS))
    if both is not None:
        out.append(f"With the hand windows centred on the detected hands as well (and the landmark cue): "
                   f"{f3(both['balanced'])} ({both['difference']:+.3f} against the network's maps at the wrists, "
                   f"interval {both['ci low']:+.3f} to {both['ci high']:+.3f}).")
    try:
        net_auc = t.row("real_face_gaze_auc", **{"gaze maps": "gaze network (notebook 04)"})
        face_auc = t.row("real_face_gaze_auc", **{"gaze maps": "face points"})
    except (MissingTable, KeyError):
        return out
    parts = [f"{activity_words(a)} {f3(net_auc[a])} -> {f3(face_auc[a])}" for a in C.ACTIVITIES]
    gain = [a for a in C.ACTIVITIES if face_auc[a] - net_auc[a] >= SAME_WITHIN]
    out.append("The gaze term's own held-out ROC AUC for its class, network -> face points: " + ", ".join(parts) + "; "
               + (f"the face points separate {' and '.join(activity_words(a) for a in gain)} better than the "
                  "network does." if gain else "the face points separate no class better than the network."))
    return out


TOPICS = {"real_photos": real_photos, "other_classes": other_classes, "landmark_cue": landmark_cue,
          "landmark_joints": landmark_joints, "face_gaze": face_gaze}

__all__ = ["TOPICS", "face_gaze", "landmark_cue", "landmark_joints", "other_classes", "real_photos"]
