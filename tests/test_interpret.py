"""Interpretation sentences follow the tables they read: hand-made tables, changed, change them."""
import pytest

from pedphone_lib import interpret
from pedphone_lib.io import write_table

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
