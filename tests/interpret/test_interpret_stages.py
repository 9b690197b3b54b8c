"""The stage notebooks' readings follow the tables they read: hand-made tables, each branch."""
from pedphone_lib import interpret
from pedphone_lib.io import write_table

JOINT_COLUMNS = ["model", "head", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist"]


def _text(topic, d) -> str:
    return " ".join(interpret.explain(topic, d))


def test_dataset_names_the_majority_bar_and_the_lookalikes(tmp_path):
    write_table("fig2_activity_counts", [["train", 540, 180, 180, 900], ["test", 180, 60, 60, 300]],
                ["split", "none", "texting", "phone_call", "total"], tmp_path)
    text = _text("dataset", tmp_path)
    assert "300 pedestrians: 180 not using a phone, 60 texting and 60 on a call" in text
    assert "right for 0.600 of them" in text and "Of the" not in text       # no variants table: no second sentence
    write_table("dataset_variants", [["plain", 100, 1], ["phone_side", 20, 0], ["phone_front", 10, 0],
                                     ["drink_mouth", 10, 0], ["texting", 60, 0], ["phone_call", 60, 0]],
                ["variant", "count", "occluded"], tmp_path)
    text = _text("dataset", tmp_path)
    # none = plain + phone_side + phone_front + drink_mouth = 140, of them 40 look alike, 30 with a phone
    assert "Of all 140 \"none\" pedestrians (train and test), 40 (0.286)" in text and "30 of them with a phone" in text


def test_pose_reads_the_gain_the_fall_and_the_paper(tmp_path):
    write_table("table2_pose_pck", [["before_finetuning", 1.0, 1.0, 0.99, 0.8, 0.5, 1.0, 0.84, 0.2],
                                    ["after_finetuning", 1.0, 1.0, 0.99, 0.9, 0.8, 1.0, 0.95, 0.9]],
                JOINT_COLUMNS, tmp_path)
    text = _text("pose", tmp_path)
    assert "from 0.791 to 0.943" in text and "left wrist's (0.200 -> 0.900)" in text
    assert "right wrist (0.800)" in text and "lowers" not in text and "did not raise" not in text
    assert "against the paper's" not in text                                  # no comparison table
    write_table("table2_pose_pck_vs_paper", [["paper: after fine-tuning", 1, 1, .99, 1, .97, 1, 1, .96, .99]],
                JOINT_COLUMNS + ["mean"], tmp_path)
    assert "against the paper's 0.970; the mean is 0.943 against its 0.990" in _text("pose", tmp_path)
    # a joint that falls by more than the margin is named, a run that gains nothing says so
    write_table("table2_pose_pck", [["before_finetuning", 1.0, 1.0, 0.99, 0.8, 0.5, 1.0, 0.84, 0.6],
                                    ["after_finetuning", 1.0, 1.0, 0.95, 0.8, 0.5, 1.0, 0.84, 0.6]],
                JOINT_COLUMNS, tmp_path)
    text = _text("pose", tmp_path)
    assert "lowers the right shoulder (0.990 -> 0.950)" in text and "did not raise the joints" in text


def _esvm(d, cellphone=(0.28, 0.51), overall=0.44, annotated=0.47):
    write_table("table_esvm_objects", [["none", 241, 0.86, 0.42, 0.57, 1.0, 0.88],
                                       ["cellphone", 194, *cellphone, 0.36, 0.0, 0.37],
                                       ["bag", 59, 0.0, 0.0, 0.0, 0.0, 0.02],
                                       ["overall accuracy", 600, overall, float("nan"), float("nan"), 0.40, annotated]],
                ["object", "test_hands", "recall", "precision", "f1", "majority_recall",
                 "recall_annotated_joint_windows"], d)


def test_exemplar_svms_against_the_majority_object(tmp_path):
    _esvm(tmp_path)
    text = _text("exemplar_svms", tmp_path)
    assert "0.440 of the 600 test hands" in text and "\"none\" scores 0.400" in text and "beats it (+0.040)" in text
    assert "never names bag (59 hands)" in text and "recall 0.280, precision 0.510" in text
    assert "errors cost 0.030" in text
    _esvm(tmp_path, cellphone=(0.0, float("nan")), overall=0.35, annotated=0.36)
    text = _text("exemplar_svms", tmp_path)
    assert "falls below it" in text and "cellphone (194 hands)" in text and "no phone predicted" in text
    assert "not what limits the hand cue" in text


def test_gaze_flags_a_map_no_better_than_the_mean(tmp_path):
    def table(net_peds):
        write_table("gaze_quality", [["gaze corpus, held out", "gaze pathway", 0.12, 0.08, 6.1, 50],
                                     ["gaze corpus, held out", "mean target map", 0.02, 0.0, 9.3, 50],
                                     ["pedestrians, test (estimated joints)", "gaze pathway", net_peds, 0.03, 6.0, 300],
                                     ["pedestrians, test (estimated joints)", "mean target map (train pedestrians)",
                                      0.27, 0.05, 5.7, 300]],
                    ["data", "method", "within1", "exact", "mean_cell_dist", "n"], tmp_path)
    table(0.20)
    text = _text("gaze", tmp_path)
    assert "On the 50 held-out people of the gaze corpus the gaze pathway puts 0.120" in text
    assert "mean map 0.020: above it" in text
    assert "mean map 0.270: below it" in text and "ignores the head altogether" in text
    table(0.40)
    assert "mean map 0.270: above it" in _text("gaze", tmp_path)
    write_table("gaze_nearest_centroid", [["3 classes", 0.36, 0.6, 0.44, 1 / 3, 0.25, 0.8, 0.27]],
                ["task", "accuracy", "majority-class accuracy", "balanced accuracy", "chance balanced accuracy",
                 "recall 0", "recall 1", "recall 2"], tmp_path)
    assert "balanced accuracy 0.440 against chance 0.333: it carries activity information" in _text("gaze", tmp_path)


def test_tracking_reads_the_rates_and_the_refinement(tmp_path):
    cols = ["measurement", "source", "head", "neck", "right shoulder", "right elbow", "right wrist", "left shoulder",
            "left elbow", "left wrist", "mean"]
    pad = [1.0] * 8

    def table(rate5, plain5):
        write_table("table5_tracking_pck", [["untracked", "ours", *pad, 0.78], ["untracked", "paper", *pad, 0.99],
                                            ["30Hz", "ours", *pad, 0.77], ["30Hz", "ours (plain filter)", *pad, 0.76],
                                            ["5Hz", "ours", *pad, rate5], ["5Hz", "ours (plain filter)", *pad, plain5]],
                    cols, tmp_path)
    table(0.79, 0.78)
    text = _text("tracking", tmp_path)
    assert "is 0.780; tracked, it ranges from 0.770 at 30Hz to 0.790 at 5Hz" in text
    assert "carries the pose" in text and "30Hz 0.760 -> 0.770, 5Hz 0.780 -> 0.790 (within 0.02 at every" in text
    table(0.60, 0.65)
    text = _text("tracking", tmp_path)
    assert "At 5Hz the tracker loses joints" in text and "(not higher at every rate)" in text
    table(0.80, 0.70)
    assert "5Hz 0.700 -> 0.800 (higher at every rate compared)" in _text("tracking", tmp_path)
    write_table("table5b_cmu_tracking_pck", [["untracked (all viewpoints)", 0.95, 0.71, 0.048],
                                             ["tracked 30 Hz (all viewpoints)", 1.0, 0.98, 0.019]],
                ["measurement (viewpoint)", "mean", "mean PCK@0.05", "mean error / box"], tmp_path)
    assert "falls from 0.048 to 0.019" in _text("tracking", tmp_path)


def test_apply_video_names_the_missed_and_the_small(tmp_path):
    write_table("apply_scene_tracks", [["p00", 60, 92.0, 0.0, float("nan"), 0], ["p01", 60, 169.2, 0.7, 0.381, 2],
                                       ["all", 120, 129.0, 0.35, 0.381, 2]],
                ["pedestrian", "frames", "median height px", "found (IoU >= 0.5)", "accuracy where found", "tracks"],
                tmp_path)
    text = _text("apply_video", tmp_path)
    assert "in 0.350 of their 120 frames; where found, the activity is right in 0.381" in text
    assert "Never found: p00 (median height 92 px)" in text
    write_table("apply_detector_recall", [["own scale (96 px)", float("nan"), 0.03, 0.6, 0.7],
                                          ["upscaled for 64 px (default)", float("nan"), 0.2, 0.3, 0.65]],
                ["HOG detector (INRIA window)", "recall 0-64 px (n=0)", "recall 64-96 px (n=29)",
                 "recall 96-128 px (n=31)", "precision"], tmp_path)
    text = _text("apply_video", tmp_path)
    assert "lowest at 64-96 px, 29 pedestrians (0.200) and highest at 96-128 px, 31 pedestrians (0.300)" in text
    assert "smallest pedestrians are lost" in text
