"""Interpretation sentences follow the tables they read: hand-made tables, changed, change them."""
import pytest

from pedphone_lib import interpret
from pedphone_lib.io import read_table, write_table

CUES = ["cues", "none", "texting", "phone_call", "overall"]


def _ablation(d, all_cues=0.73, annotated=0.78, pose_texting=0.66, hands_texting=0.58, hand_auc=0.72,
              annotated_hand_texting=0.53):
    write_table("table4_cue_ablation", [["hand_only", 0.88, 0.34, 0.52, 0.70],
                                        ["pose_only", 0.72, pose_texting, 0.59, 0.68],
                                        ["pose_hands", 0.81, hands_texting, 0.53, 0.71],
                                        ["pose_hands_gaze", 0.84, 0.57, 0.53, all_cues]], CUES, d)
    if annotated is not None:
        write_table("table4_cue_ablation_annotated", [["pose_hands_gaze", 0.8, 0.6, 0.86, annotated]], CUES, d)
    write_table("ablation_cue_auc", [["hand evidence P(hand|texting)", "texting", 79, hand_auc],
                                     ["prior evidence P(prior|texting)", "texting", 79, 0.80]],
                ["score", "positive_class", "n_positive", "roc_auc"], d)
    write_table("cue_sources", [["estimated", "annotated", "estimated", 0.85, annotated_hand_texting, 0.6, 0.74]],
                ["pose_joints", "hand_joints", "gaze_joints", "none", "texting", "phone_call", "overall"], d)


def test_table4_names_the_pose_cost_and_the_rest(tmp_path):
    _ablation(tmp_path, all_cues=0.73, annotated=0.78)
    text = " ".join(interpret.explain("table4", tmp_path))
    assert "0.730" in text and "0.946" in text and "costs 0.050" in text and "not the pose network's" in text
    assert "no better than that" not in text          # no counts table: no majority sentence at all
    write_table("fig2_activity_counts", [["test", 90, 30, 30, 150]],
                ["split", "none", "texting", "phone_call", "total"], tmp_path)
    text = " ".join(interpret.explain("table4", tmp_path))
    # all cues 0.84 / 0.57 / 0.53 of 90 / 30 / 30: 17 + 16 = 33 texters and callers right that "none"
    # gets wrong, 14 of the 90 "none" wrong that it gets right
    assert "the cues add 0.130" in text and "counts 33 pedestrians" in text and "and 14 that" in text
    assert "clearly above the baseline" in text                                   # p = 0.008
    write_table("fig2_activity_counts", [["test", 60, 20, 20, 100]],
                ["split", "none", "texting", "phone_call", "total"], tmp_path)
    text = " ".join(interpret.explain("table4", tmp_path))
    assert "counts 22 pedestrians" in text and "not yet separable" in text        # 22 against 10: p = 0.05
    write_table("fig2_activity_counts", [["test", 90, 30, 30, 150]],
                ["split", "none", "texting", "phone_call", "total"], tmp_path)
    _ablation(tmp_path, all_cues=0.60, annotated=0.75)
    assert "no better than that" in " ".join(interpret.explain("table4", tmp_path))
    # a run whose perfect joints close most of the gap says the opposite
    _ablation(tmp_path, all_cues=0.73, annotated=0.93)
    text = " ".join(interpret.explain("table4", tmp_path))
    assert "costs 0.200" in text and "is therefore the pose estimate's" in text
    # without the ceiling table it says it cannot split the gap
    (tmp_path / "table4_cue_ablation_annotated.csv").unlink()
    assert "cannot be split" in " ".join(interpret.explain("table4", tmp_path))


def test_texting_with_hands_follows_the_direction(tmp_path):
    _ablation(tmp_path, pose_texting=0.66, hands_texting=0.58, hand_auc=0.72)
    text = " ".join(interpret.explain("texting_hands", tmp_path))
    assert "texting accuracy falls (0.660 -> 0.580)" in text and "ROC AUC 0.720" in text
    assert "not the windows' placement" in text
    _ablation(tmp_path, pose_texting=0.66, hands_texting=0.58, annotated_hand_texting=0.70)
    assert "explains part of the loss" in " ".join(interpret.explain("texting_hands", tmp_path))
    _ablation(tmp_path, pose_texting=0.60, hands_texting=0.70)
    text = " ".join(interpret.explain("texting_hands", tmp_path))
    assert "texting accuracy rises" in text and "does not cost texting" in text


def _k_sweep(d, p100=0.38, fusion100=0.727):
    cols = ["K", "fusion", "fusion_ci_low", "fusion_ci_high", "map", "map_ci_low", "map_ci_high",
            "fusion_only_right", "map_only_right", "mcnemar_p"]
    write_table("k_sweep_significance", [[25, 0.71, 0.66, 0.75, 0.72, 0.67, 0.76, 20, 21, 1.0],
                                         [100, fusion100, 0.68, 0.77, 0.707, 0.66, 0.75, 36, 28, p100]], cols, d)
    write_table("fig2_activity_counts", [["test", 238, 79, 79, 396]],
                ["split", "none", "texting", "phone_call", "total"], d)


def test_fusion_vs_map_separable_or_not(tmp_path):
    _k_sweep(tmp_path)
    text = " ".join(interpret.explain("fusion_vs_map", tmp_path))
    assert "At no K is the difference separable" in text and "396 test pedestrians" in text
    assert "K = 100: +0.020 (p 0.38)" in text
    _k_sweep(tmp_path, p100=0.01)
    assert "separably above MAP at K = 100" in " ".join(interpret.explain("fusion_vs_map", tmp_path))
    _k_sweep(tmp_path, p100=0.01, fusion100=0.6)
    assert "MAP is separably above fusion at K = 100" in " ".join(interpret.explain("fusion_vs_map", tmp_path))


def _sequences(d, sparse=0.705, every=0.714, single=0.754):
    write_table("sequence_accuracy", [["all", "", 1187, sparse, 0.738, every, single]],
                ["sequence", "view", "frames", "tracked, ESVM every 50",
                 "tracked, ESVM every 50 or on neighbour change", "tracked, ESVM every frame", "single-frame mode"], d)


def test_sequential_splits_the_gap(tmp_path):
    _sequences(tmp_path)
    text = " ".join(interpret.explain("sequential", tmp_path))
    assert "accounts for -0.040" in text and "for -0.009" in text and "larger part is the tracker's" in text
    _sequences(tmp_path, sparse=0.60, every=0.75, single=0.754)
    assert "larger part is the stale hand evidence" in " ".join(interpret.explain("sequential", tmp_path))
    # a run with another ESVM interval names its column after it
    write_table("sequence_accuracy", [["all", "", 1187, 0.6, 0.738, 0.75, 0.754]],
                ["sequence", "view", "frames", "tracked, ESVM every 300",
                 "tracked, ESVM every 300 or on neighbour change", "tracked, ESVM every frame", "single-frame mode"],
                tmp_path)
    assert "ESVMs every 300 frames" in " ".join(interpret.explain("sequential", tmp_path))
    _sequences(tmp_path, sparse=0.445, every=0.479, single=0.441)
    assert "level with or above single-frame mode" in " ".join(interpret.explain("sequential", tmp_path))


def test_real_photos_level_or_above(tmp_path):
    cols = ["comparison", "balanced difference", "ci low", "ci high", "share not better"]
    write_table("real_significance", [["fusion - pose only", 0.005, -0.034, 0.045, 0.4]], cols, tmp_path)
    write_table("real_cue_auc", [["gaze", 0.47, 0.60, 0.52], ["hand", 0.56, 0.68, 0.44], ["prior", 0.66, 0.78, 0.55]],
                ["term", "none", "texting", "phone_call"], tmp_path)
    text = " ".join(interpret.explain("real_photos", tmp_path))
    assert "level with pose alone" in text and "near chance" in text
    write_table("real_cue_auc", [["gaze", 0.47, 0.60, 0.52], ["hand", 0.56, 0.68, 0.65], ["prior", 0.66, 0.78, 0.55]],
                ["term", "none", "texting", "phone_call"], tmp_path)
    text = " ".join(interpret.explain("real_photos", tmp_path))     # a cue that knows, a fusion that does not gain
    assert "has something to add, yet in this run fusion does not rise above pose alone" in text
    write_table("real_significance", [["fusion - pose only", 0.08, 0.03, 0.12, 0.0]], cols, tmp_path)
    write_table("real_cue_auc", [["gaze", 0.47, 0.60, 0.72], ["hand", 0.56, 0.68, 0.75], ["prior", 0.66, 0.78, 0.55]],
                ["term", "none", "texting", "phone_call"], tmp_path)
    text = " ".join(interpret.explain("real_photos", tmp_path))
    assert "above pose alone" in text and "has something to add" in text
    assert "automatic keypoints as every photo's joints" not in text      # no ceiling table, no sentence
    acc = ["method", "none", "texting", "phone_call", "overall", "balanced"]
    write_table("real_vs_baseline", [["multi-cue fusion (pose+hands+gaze)", 0.40, 0.62, 0.44, 0.44, 0.488]], acc,
                tmp_path)
    write_table("real_keypoints_cv", [["fusion (pose+hands+gaze)", 0.45, 0.70, 0.55, 0.50, 0.567]], acc, tmp_path)
    text = " ".join(interpret.explain("real_photos", tmp_path))
    assert "reaches 0.567" in text and "estimated joints: 0.488" in text and "not all that holds it back" in text
    write_table("real_keypoints_cv", [["fusion (pose+hands+gaze)", 0.55, 0.70, 0.65, 0.60, 0.633]], acc, tmp_path)
    assert "the pose estimate is what holds it back" in " ".join(interpret.explain("real_photos", tmp_path))
    assert "The wrists" not in text                                        # no pose table, no sentence


def test_real_pose_ceiling_reads_the_pose_table(tmp_path):
    from pedphone_lib.constants import JOINTS

    def pose_table(held, seen):
        rows = [["fine-tuned on the other half (after)", 0.2, 0.98, 0.97, 0.94, 0.86, held[0], 0.94, 0.84, held[1]],
                ["fine-tuned on the other half (after)", 0.1, 0.9, 0.9, 0.8, 0.6, 0.5, 0.8, 0.6, 0.4],
                ["fine-tuned, on the half it trained on", 0.1, 0.9, 0.9, 0.8, 0.6, 0.5, 0.8, 0.6, 0.5],
                ["fine-tuned, on the half it trained on", 0.2, 0.97, 0.97, 0.93, 0.82, seen[0], 0.93, 0.8, seen[1]],
                ["pre-trained on real people, on photos it trained on", 0.2, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9]]
        write_table("real_pose_pck", rows, ["network", "threshold"] + list(JOINTS), tmp_path)
        return " ".join(interpret.explain("real_photos", tmp_path))

    write_table("real_significance", [["fusion - pose only", 0.005, -0.034, 0.045, 0.4]],
                ["comparison", "balanced difference", "ci low", "ci high", "share not better"], tmp_path)
    text = pose_table((0.749, 0.686), (0.833, 0.751))
    assert "right 0.749 held out, 0.833 on the half" in text and "left 0.686 held out, 0.751" in text
    assert text.count("what it lacks is generalisation") == 1 and text.count("even where it was seen") == 1
    text = pose_table((0.749, 0.686), (0.79, 0.75))
    assert text.count("even where it was seen") == 2 and "generalisation" not in text
    assert pose_table((0.82, 0.81), (0.85, 0.83)).count("reaches the target") == 2


def test_other_classes_helps_or_not(tmp_path):
    from pedphone_lib.realphoto.other_classes import COMPARISON_COLUMNS

    def table(d, lo, hi):
        rows = [["multi-cue fusion", "eight classes", 0.40, 0.62, 0.44, 0.487, "", "", ""],
                ["multi-cue fusion", "+ 800 other-class photos as none", 0.55, 0.60, 0.40, 0.487 + d, d, lo, hi],
                ["pose only (fusion)", "eight classes", 0.42, 0.69, 0.37, 0.494, "", "", ""]]
        write_table("real_other_classes", rows, COMPARISON_COLUMNS, tmp_path)
        return " ".join(interpret.explain("other_classes", tmp_path))

    text = table(0.01, -0.03, 0.05)
    assert "With 800 other-class photos" in text and "does not separate" in text and "none 0.400 -> 0.550" in text
    assert "helps" in table(0.06, 0.02, 0.10) and "0.487 -> 0.547" in table(0.06, 0.02, 0.10)
    assert "hurts" in table(-0.06, -0.10, -0.02)


def test_missing_tables_give_a_sentence_not_an_error(tmp_path):
    for topic in interpret.TOPICS:
        text = " ".join(interpret.explain(topic, tmp_path))
        assert text and ("missing" in text or "no real-photo" in text)
    with pytest.raises(ValueError, match="unknown topic"):
        interpret.explain("table9", tmp_path)


def _table3(d, est, gt, wrist=0.3):
    cols = ["alpha", "wrist_centred", "hand_centred", "wrist_centred_gt_joints", "hand_centred_gt_joints",
            "wrist_centred_test", "hand_centred_test", "paper_wrist_centred", "paper_hand_centred"]
    write_table("table3_hand_windows", [[0.05, 0.1, 0.2, 0.2, 0.8, 0.1, 0.2, 0.08, 0.72],
                                        [0.1, wrist, est, 0.9, gt, wrist, est, 0.91, 0.99]], cols, d)


def test_hand_windows_says_whose_misses_they_are(tmp_path):
    _table3(tmp_path, est=0.80, gt=1.0)
    text = " ".join(interpret.explain("hand_windows", tmp_path))
    assert "hold 0.800" in text and "hold 1.000" in text and "costs" in text and "too weak" not in text
    _table3(tmp_path, est=0.30, gt=0.95)
    assert "too weak for the hand cue" in " ".join(interpret.explain("hand_windows", tmp_path))
    _table3(tmp_path, est=0.99, gt=1.0)
    text = " ".join(interpret.explain("hand_windows", tmp_path))
    assert "costs" not in text and "too weak" not in text


def _sweep(d, rows, counts=(180, 60, 60)):
    write_table("k_sweep", rows, ["K", "method", "none", "texting", "phone_call", "overall"], d)
    write_table("fig2_activity_counts", [["test", *counts, sum(counts)]],
                ["split", "none", "texting", "phone_call", "total"], d)
    return " ".join(interpret.explain("k_sweep", d))


def test_k_sweep_reads_against_the_majority_and_names_degenerate_decisions(tmp_path):
    text = _sweep(tmp_path, [[25, "map", 0.85, 0.38, 0.33, 0.653], [25, "fusion", 0.84, 0.30, 0.37, 0.637],
                             [200, "map", 0.92, 0.18, 0.0, 0.590], [200, "fusion", 0.87, 0.23, 0.33, 0.637]])
    assert "scores 0.600 on these 300 test pedestrians" in text and "MAP at K = 25 with 0.653, +0.053" in text
    assert "At or below the baseline" in text and "MAP at K = 200 (0.590)" in text
    assert "MAP at K = 200 recognises no phone call pedestrian" in text and "gets only" not in text
    text = _sweep(tmp_path, [[25, "map", 0.9, 0.5, 0.5, 0.74], [25, "fusion", 0.9, 0.6, 0.5, 0.76]])
    assert "At or below" not in text and "recognises some pedestrians of every class" in text
    # a sweep that says "none" for everyone: every decision at the baseline and named as such
    text = _sweep(tmp_path, [[25, "map", 1.0, 0.0, 0.0, 0.6], [25, "fusion", 1.0, 0.0, 0.0, 0.6]])
    assert "No decision of the sweep rises" in text
    assert "Every decision of the sweep gets only the \"none\" test pedestrians right" in text
    # one decision degenerate in one way, another in the other: named one by one
    text = _sweep(tmp_path, [[25, "map", 1.0, 0.0, 0.0, 0.6], [25, "fusion", 0.9, 0.0, 0.6, 0.66]])
    assert "MAP at K = 25 gets only the \"none\" test pedestrians right" in text
    assert "fusion at K = 25 recognises no texting pedestrian" in text


def _heights(d, acc, n=(69, 66, 49, 77, 39)):
    rows = [[label, k, a, round(k * (1 - a)), 0.2] for label, k, a in
            zip(["0-120", "120-160", "160-200", "200-300", ">=300"], n, acc)]
    write_table("errors_by_height", rows, ["height_px", "n", "accuracy", "errors", "share_of_errors"], d)
    return " ".join(interpret.explain("errors_by_height", d))


def test_errors_by_height_says_where_the_errors_are(tmp_path):
    # the class run: the smallest bin is the best one, small and tall level
    text = _heights(tmp_path, (0.725, 0.682, 0.510, 0.662, 0.641))
    assert "the best bin is 0-120 px (0.725 of 69" in text and "the worst 160-200 px (0.510 of 49" in text
    assert "intervals overlap, so this test split cannot rank" in text
    assert "are level in this run" in text and "as in the paper" not in text
    # small pedestrians clearly worse, as in the paper
    text = _heights(tmp_path, (0.30, 0.35, 0.40, 0.90, 0.95), n=(100, 100, 100, 100, 100))
    assert "do not overlap" in text and "as in the paper, the small pedestrians are the harder ones" in text
    assert "make most of the errors" in text and "may be chance" not in text
    # small pedestrians better: unlike the paper, with the worst bin named
    text = _heights(tmp_path, (0.90, 0.90, 0.90, 0.60, 0.50), n=(100, 100, 100, 100, 100))
    assert "unlike the paper" in text and "the worst bin is >=300 px" in text
    # a difference in the paper's direction on few pedestrians is flagged as possibly chance
    text = _heights(tmp_path, (0.50, 0.55, 0.60, 0.65, 0.70), n=(8, 9, 3, 13, 5))
    assert "in the paper's direction" in text and "as in the paper" not in text and "may be chance" in text


def test_table4_names_degenerate_cue_sets(tmp_path):
    _ablation(tmp_path)
    assert "gets only" not in " ".join(interpret.explain("table4", tmp_path))
    write_table("table4_cue_ablation", [["hand_only", 1.0, 0.0, 0.0, 0.6], ["pose_only", 0.9, 0.0, 0.5, 0.64],
                                        ["pose_hands", 1.0, 0.0, 0.0, 0.6],
                                        ["pose_hands_gaze", 1.0, 0.0, 0.0, 0.6]], CUES, tmp_path)
    text = " ".join(interpret.explain("table4", tmp_path))
    assert ("Each of hand alone, pose + hands and pose + hands + gaze gets only the \"none\" test pedestrians "
            "right") in text
    assert "pose alone recognises no texting pedestrian" in text


def test_real_photos_reads_the_baselines(tmp_path):
    write_table("real_significance", [["fusion - pose only", -0.04, -0.15, 0.06, 0.8],
                                      ["fusion - HOG baseline", -0.035, -0.15, 0.08, 0.7]],
                ["comparison", "balanced difference", "ci low", "ci high", "share not better"], tmp_path)
    acc = ["method", "none", "texting", "phone_call", "overall", "balanced"]
    write_table("real_vs_baseline", [["multi-cue fusion (pose+hands+gaze)", 0.34, 0.54, 0.33, 0.36, 0.405],
                                     ["pose only (fusion)", 0.22, 0.58, 0.54, 0.30, 0.447],
                                     ["MAP (pose+hands+gaze)", 1.0, 0.0, 0.0, 0.75, 0.333],
                                     ["baseline: person HOG + linear SVM", 0.82, 0.29, 0.21, 0.68, 0.440]],
                acc, tmp_path)
    text = " ".join(interpret.explain("real_photos", tmp_path))
    assert "below the HOG baseline (-0.035)" in text and "cannot tell the two apart" in text
    assert "MAP gets only the \"none\" photos right" in text and "(balanced)" in text
    write_table("real_dataset", [["texting_message", "texting", 24], ["phoning", "phone_call", 24],
                                 ["drinking", "none", 72], ["reading", "none", 72]],
                ["class", "activity", "photos"], tmp_path)
    write_table("real_vs_baseline", [["multi-cue fusion (pose+hands+gaze)", 0.6, 0.6, 0.6, 0.6, 0.6],
                                     ["pose only (fusion)", 0.22, 0.58, 0.54, 0.30, 0.447],
                                     ["MAP (pose+hands+gaze)", 0.9, 0.0, 0.3, 0.7, 0.4],
                                     ["baseline: person HOG + linear SVM", 0.82, 0.29, 0.21, 0.68, 0.440]],
                acc, tmp_path)
    text = " ".join(interpret.explain("real_photos", tmp_path))
    assert "above the HOG baseline (+0.160)" in text and "(balanced, overall 0.750)" in text
    assert "MAP recognises no texting photo" in text and "gets only" not in text


# ------------------------------------------------------------------ the landmark cue (notebook 10, beyond the paper)
def _landmark_tables(d, balanced=0.62, ci=(-0.01, 0.09), shares=None, hand=(0.65, 0.40), body=(0.63, 0.45),
                     detection=True, pose=True):
    from pedphone_lib.realphoto import landmark_report as lr

    m = lr.METHODS
    write_table("real_landmark_cue", [[m[lr.PAPER], 0.7, 0.5, 0.4, 0.6, 0.533, float("nan"), float("nan"),
                                       float("nan")],
                                      [m[lr.WITH_CUE], 0.75, 0.6, 0.5, 0.68, balanced, balanced - 0.533, *ci],
                                      [m["fusion/pose_only+landmarks"], 0.7, 0.55, 0.5, 0.64, 0.58, 0.047, -0.02, 0.1],
                                      [m["landmark_cue"], 0.6, 0.7, 0.55, 0.62, 0.617, 0.084, 0.0, 0.16]],
                lr.ACCURACY_COLUMNS, d)
    shares = shares or {"drinking": (0.40, 0.35), "smoking": (0.45, 0.25), "reading": (0.5, 0.2),
                        "taking_photos": (0.3, 0.1)}
    rows = [["texting_message", "texting", 10, 0.6, 0.7, 0.7], ["phoning", "phone_call", 10, 0.5, 0.6, 0.6]]
    rows += [[c, "none", 10, a, b, b] for c, (a, b) in shares.items()]
    write_table("real_landmark_phone_share", rows, lr.SHARE_COLUMNS, d)
    if detection:
        det = [["all photos", 80, 1.0, 0.53, balanced, 0.6]]
        det += [["a hand was found", 60, 0.75, 0.55, hand[0], 0.6], ["no hand was found", 20, 0.25, 0.45, hand[1], 0.4]]
        if body is not None:
            det += [["a body was found", 75, 0.94, 0.55, body[0], 0.6],
                    ["no body was found", 5, 0.06, 0.4, body[1], 0.4]]
        else:   # a body in every photo: detection_rows leaves the empty group out
            det += [["a body was found", 80, 1.0, 0.53, balanced, 0.6]]
        write_table("real_landmark_detection", det, lr.DETECTION_COLUMNS, d)
    if pose:
        from pedphone_lib.constants import JOINTS

        write_table("real_pose_pck", [["fine-tuned on the other half (after)", 0.2] + [0.8] * len(JOINTS),
                                      [lr.POSE_ROW, 0.2] + [0.9] * len(JOINTS)],
                    ["network", "threshold"] + list(JOINTS), d)


def test_landmark_cue_says_which_targets_are_missed_and_where_the_cue_stops(tmp_path):
    _landmark_tables(tmp_path)
    text = " ".join(interpret.explain("landmark_cue", tmp_path))
    assert "balanced accuracy is 0.620" in text and "without it 0.533" in text and "+0.087" in text
    assert "cannot tell the two apart" in text and "The cue alone reaches 0.617" in text
    assert "Target balanced accuracy >= 0.70: not met (0.080 short)" in text
    assert "drinking 40% -> 35%" in text and "not met for drinking." in text
    # the photos without a hand score lower: named with their count and the cost
    assert "On the 20 photos (25%) without a detected hand" in text and "a missing hand costs 0.250" in text
    assert "a missing body costs 0.180" in text
    assert "Even on the photos with a hand found the fusion stays below the target (0.650 < 0.70)" in text
    assert "(drinking go to a phone class above the target share)" in text
    assert "PCK@0.2 0.900 on average" in text and "fine-tuned CPM held out at 0.800" in text


def _joints_table(d, fusion=(0.53, 0.60, 0.07, 0.01, 0.13), pose_only=(0.50, 0.49, -0.01, -0.05, 0.03)):
    from pedphone_lib.realphoto import landmark_report as lr

    nan = float("nan")
    rows = []
    for key, (cpm, lm, diff, lo, hi) in ((lr.PAPER, fusion), ("fusion/pose_only", pose_only)):
        rows.append([lr.JOINT_METHODS[key], lr.CPM_JOINTS, 0.6, 0.5, 0.5, 0.55, cpm, nan, nan, nan])
        rows.append([lr.JOINT_METHODS[key], lr.LANDMARK_JOINTS, 0.6, 0.6, 0.6, 0.6, lm, diff, lo, hi])
    write_table("real_landmark_joints_cv", rows, lr.JOINTS_COLUMNS, d)


def test_landmark_joints_reads_the_difference_and_what_left_zero(tmp_path):
    _joints_table(tmp_path)
    text = " ".join(interpret.explain("landmark_joints", tmp_path))
    assert "fusion balanced accuracy 0.600 against 0.530, +0.070" in text and "the interval lies above zero" in text
    assert "No other cue set's interval leaves zero" in text
    _joints_table(tmp_path, fusion=(0.53, 0.52, -0.01, -0.05, 0.03), pose_only=(0.5, 0.42, -0.08, -0.12, -0.03))
    text = " ".join(interpret.explain("landmark_joints", tmp_path))
    assert "cannot tell the two apart" in text and "fusion, pose only -0.080 on BlazePose's joints (worse)" in text
    assert "hand-centred" not in text and "centred on the hands" not in text


def test_landmark_joints_reads_the_hand_centred_windows(tmp_path):
    from pedphone_lib.realphoto import landmark_report as lr

    _joints_table(tmp_path)
    _, rows = read_table(tmp_path / "real_landmark_joints_cv.csv")
    rows += [[lr.JOINT_METHODS[lr.PAPER], lr.HAND_CENTRED, 0.6, 0.6, 0.6, 0.6, 0.58, 0.05, -0.01, 0.1],
             [lr.JOINT_METHODS["fusion/hand_only"], lr.HAND_CENTRED, 0.3, 0.7, 0.6, 0.4, 0.55, 0.06, 0.006, 0.11]]
    write_table("real_landmark_joints_cv", rows, lr.JOINTS_COLUMNS, tmp_path)
    text = " ".join(interpret.explain("landmark_joints", tmp_path))
    assert "centred on the hands the landmarker found: 0.580 (+0.050" in text
    assert "fusion, hand only +0.060 with hand-centred windows (better)" in text


def test_landmark_joints_without_its_table_says_why(tmp_path):
    text = interpret.explain("landmark_joints", tmp_path)[0]
    assert "no real-photo table of the paper's method on the landmark joints" in text


def test_landmark_cue_met_targets_need_no_limits(tmp_path):
    _landmark_tables(tmp_path, balanced=0.74, ci=(0.05, 0.3), shares={"drinking": (0.4, 0.2), "reading": (0.5, 0.3)},
                     pose=False)
    text = " ".join(interpret.explain("landmark_cue", tmp_path))
    assert "the interval lies above zero" in text
    assert "Target balanced accuracy >= 0.70: met." in text and "for each confuser: met." in text
    assert "detected hand" not in text and "PCK" not in text
    assert "smoking" not in text                       # a confuser not evaluated is not named


def test_landmark_cue_with_a_hand_at_target_blames_the_photos_without_one(tmp_path):
    _landmark_tables(tmp_path, balanced=0.66, ci=(-0.3, -0.01), hand=(0.72, 0.5), body=None)
    text = " ".join(interpret.explain("landmark_cue", tmp_path))
    assert "the interval lies below zero" in text
    assert "With a hand found the fusion reaches the target (0.720 >= 0.70)" in text
    assert "found a body in every photo" in text


def test_landmark_cue_without_a_detection_table_says_so(tmp_path):
    _landmark_tables(tmp_path, detection=False)
    text = " ".join(interpret.explain("landmark_cue", tmp_path))
    assert "not met" in text and "where the cue stops is not measured here" in text


def _face_gaze_auc(d, network_texting: float) -> None:
    """The gaze term's AUC table: the face points' texting 0.71 against the network's given one."""
    write_table("real_face_gaze_auc", [["gaze network (notebook 04)", 0.55, network_texting, 0.60],
                                       ["face points", 0.56, 0.71, 0.61]],
                ["gaze maps", "none", "texting", "phone_call"], d)


def test_face_gaze_reads_the_fusion_difference_and_the_gaze_terms_auc(tmp_path):
    from pedphone_lib.realphoto import landmark_report as lr

    text = interpret.explain("face_gaze", tmp_path)[0]
    assert "no real-photo table of the gaze cue from the face points" in text
    nan = float("nan")
    fusion = lr.JOINT_METHODS[lr.PAPER]
    rows = [[fusion, lr.LANDMARK_JOINTS, 0.6, 0.5, 0.5, 0.55, 0.57, nan, nan, nan],
            [fusion, lr.FACE_GAZE, 0.6, 0.6, 0.6, 0.6, 0.60, 0.03, -0.01, 0.07]]
    write_table("real_face_gaze_cv", rows, lr.JOINTS_COLUMNS, tmp_path)
    _face_gaze_auc(tmp_path, network_texting=0.52)
    text = " ".join(interpret.explain("face_gaze", tmp_path))
    assert "balanced accuracy 0.600 against 0.570, +0.030" in text and "cannot tell the two gaze cues apart" in text
    assert "texting 0.520 -> 0.710" in text and "the face points separate texting better" in text
    assert "With the landmark cue beside it" not in text and "centred on the detected hands" not in text
    cue = lr.JOINT_METHODS[lr.WITH_CUE]
    write_table("real_face_gaze_cv", rows + [[cue, lr.LANDMARK_JOINTS, 0.6, 0.7, 0.6, 0.6, 0.66, nan, nan, nan],
                                             [cue, lr.FACE_GAZE_HANDS, 0.6, 0.8, 0.7, 0.7, 0.70, 0.04, 0.01, 0.07]],
                lr.JOINTS_COLUMNS, tmp_path)
    text = " ".join(interpret.explain("face_gaze", tmp_path))
    assert "centred on the detected hands as well (and the landmark cue): 0.700 (+0.040" in text
    rows[1][-3:] = [-0.05, -0.09, -0.01]
    write_table("real_face_gaze_cv", rows, lr.JOINTS_COLUMNS, tmp_path)
    _face_gaze_auc(tmp_path, network_texting=0.72)
    text = " ".join(interpret.explain("face_gaze", tmp_path))
    assert "the interval lies below zero" in text and "separate no class better" in text
