"""The claims table: pooling, verdicts, and every verdict recomputed from hand-made per-seed tables."""
import math

import numpy as np
import pytest

from pedphone_lib import claims
from pedphone_lib.io import write_table
from pedphone_lib.runner import aggregate_seeds

N_TEST = 400


def _seed_tables(root, seed, k_sweep, ablation, table4):
    """Write the tables one seed's run would have written (only those the tested claims read)."""
    d = root / f"s{seed}" / "tables"
    write_table("fig2_activity_counts", [["train", 600, 200, 200, 1000], ["test", 240, 80, 80, N_TEST]],
                ["split", "none", "texting", "phone_call", "total"], d)
    rows = []
    for k, (fus, mp, f_only, m_only) in k_sweep.items():
        rows.append([k, fus, fus - 0.04, fus + 0.04, mp, mp - 0.04, mp + 0.04, f_only, m_only, 0.5])
    write_table("k_sweep_significance", rows,
                ["K", "fusion", "fusion_ci_low", "fusion_ci_high", "map", "map_ci_low", "map_ci_high",
                 "fusion_only_right", "map_only_right", "mcnemar_p"], d)
    write_table("ablation_significance",
                [[a, b, diff, 0, 1, 0, 1, ao, bo, 0.5] for a, b, diff, ao, bo in ablation],
                ["cues_a", "cues_b", "acc_a_minus_acc_b", "a_ci_low", "a_ci_high", "b_ci_low", "b_ci_high",
                 "a_only_right", "b_only_right", "mcnemar_p"], d)
    write_table("table4_cue_ablation", [[c, *v] for c, v in table4.items()],
                ["cues", "none", "texting", "phone_call", "overall"], d)
    return d


@pytest.fixture
def three_seeds(tmp_path):
    """Three seeds where, by construction:
    - fusion beats MAP at K = 25 by 0.10 in every seed, 44 vs 4 discordant (holds);
    - fusion is below MAP at K = 50 in every seed (does not hold);
    - fusion is 0.005 above MAP at K = 100 with many discordant pairs (in direction, not significant);
    - hands add 0.05 to pose with 30 vs 10 discordant in each seed (holds)."""
    t4 = {"hand_only": [0.9, 0.3, 0.2, 0.6], "pose_only": [0.8, 0.6, 0.5, 0.7],
          "pose_hands": [0.85, 0.65, 0.55, 0.75], "pose_hands_gaze": [0.9, 0.7, 0.6, 0.8]}
    for s in range(3):
        _seed_tables(tmp_path, s,
                     {25: (0.80, 0.70, 44, 4), 50: (0.70, 0.74 + 0.01 * s, 10, 26 + 4 * s),
                      100: (0.752, 0.750, 61, 60), 200: (0.7, 0.7, 5, 5)},
                     [("pose_hands", "pose_only", 0.05, 30, 10), ("pose_hands_gaze", "pose_hands", 0.05, 30, 10)], t4)
    return tmp_path


def _by_key(rows):
    return {r["key"]: r for r in rows}


def test_verdicts_recomputed_from_hand_made_tables(three_seeds):
    rows = _by_key(claims.judge_claims(claims.seed_tables(three_seeds)))
    assert rows["fusion_beats_map_k25"]["verdict"] == claims.HOLDS
    assert rows["fusion_beats_map_k25"]["effect"] == pytest.approx(0.10)
    assert rows["fusion_beats_map_k50"]["verdict"] == claims.FAILS
    assert rows["fusion_beats_map_k100"]["verdict"] == claims.DIRECTION_ONLY
    assert rows["hands_add_to_pose"]["verdict"] == claims.HOLDS
    assert rows["hands_add_to_pose"]["seeds"] == "0 1 2"
    # the McNemar-based test is named for the rows that use it
    assert rows["fusion_beats_map_k25"]["test"] == claims.TEST_MCNEMAR
    # tables these seeds never wrote: the claim is not measured, not guessed
    assert rows["tracking_30hz_no_worse"]["verdict"] == claims.NOT_MEASURED
    assert math.isnan(rows["tracking_30hz_no_worse"]["effect"])


def test_verdict_follows_the_tables(three_seeds):
    """Change one seed's table and the verdict moves: nothing in the claims table is typed."""
    before = _by_key(claims.judge_claims(claims.seed_tables(three_seeds)))["fusion_beats_map_k25"]
    for s in range(3):  # fusion now loses at K = 25 in every seed
        _seed_tables(three_seeds, s, {25: (0.66, 0.70, 4, 20), 50: (0.7, 0.7, 1, 1), 100: (0.7, 0.7, 1, 1),
                                      200: (0.7, 0.7, 1, 1)}, [], {})
    after = _by_key(claims.judge_claims(claims.seed_tables(three_seeds)))["fusion_beats_map_k25"]
    assert before["verdict"] == claims.HOLDS and after["verdict"] == claims.FAILS
    assert after["effect"] == pytest.approx(-0.04)


def test_a_seed_whose_table_has_no_number_is_left_out(three_seeds):
    _seed_tables(three_seeds, 2, {25: (float("nan"), 0.7, 0, 0)}, [], {})
    row = _by_key(claims.judge_claims(claims.seed_tables(three_seeds)))["fusion_beats_map_k25"]
    assert row["seeds"] == "0 1" and row["verdict"] == claims.HOLDS


def test_dersimonian_laird_by_hand():
    d, v = np.array([0.10, 0.02, 0.06]), np.array([0.0004, 0.0004, 0.0009])
    w = 1 / v
    fixed = (w * d).sum() / w.sum()
    q = (w * (d - fixed) ** 2).sum()
    tau2 = max(0.0, (q - 2) / (w.sum() - (w ** 2).sum() / w.sum()))
    ws = 1 / (v + tau2)
    est = (ws * d).sum() / ws.sum()
    got = claims.pool(d, v)
    assert tau2 > 0  # these seeds disagree more than their variances explain
    assert got["tau2"] == pytest.approx(tau2)
    assert got["estimate"] == pytest.approx(est)
    assert got["high"] - got["low"] == pytest.approx(2 * 1.959964 * ws.sum() ** -0.5, rel=1e-5)
    # equal effects: no between-seed variance, the fixed-effect interval
    same = claims.pool([0.05, 0.05], [0.0001, 0.0001])
    assert same["tau2"] == 0 and same["low"] == pytest.approx(0.05 - 1.959964 * 0.0001 ** 0.5 / 2 ** 0.5, rel=1e-5)


def test_t_interval_over_seeds_and_one_seed():
    got = claims.pool([0.01, 0.03, 0.02])
    assert got["estimate"] == pytest.approx(0.02)
    assert got["high"] - got["estimate"] == pytest.approx(4.302653 * 0.01 / 3 ** 0.5, rel=1e-5)
    one = claims.pool([0.02])
    assert math.isnan(one["low"]) and claims.verdict(one["estimate"], one["low"]) == claims.DIRECTION_ONLY
    with pytest.raises(ValueError, match="finite"):
        claims.pool([0.1, float("nan")])


def test_verdict_rules():
    assert claims.verdict(0.05, 0.01) == claims.HOLDS
    assert claims.verdict(0.05, -0.01) == claims.DIRECTION_ONLY
    assert claims.verdict(-0.01, -0.05) == claims.FAILS
    # non-inferiority: a small loss inside the margin still holds
    assert claims.verdict(-0.005, -0.009, bound=-0.01) == claims.HOLDS
    assert claims.verdict(-0.02, -0.05, bound=-0.01) == claims.FAILS
    assert claims.verdict(0.05, 0.01, side_ok=False) == claims.FAILS


def test_paired_variance_from_discordant_counts():
    # 30 a-only, 10 b-only on 400: d = 0.05; var = ((40/400) - 0.05^2) / 400
    assert claims.paired_accuracy_variance(30, 10, 400) == pytest.approx((0.1 - 0.0025) / 400)
    assert claims.paired_accuracy_variance(0, 0, 400) == 0


def test_claims_table_and_sentences_round_trip(three_seeds, tmp_path):
    rows = aggregate_seeds(three_seeds)
    csv = three_seeds / "claims.csv"
    assert csv.is_file() and (three_seeds / "claims.md").is_file()
    back = claims.read_claims(csv)
    assert [r["verdict"] for r in back] == [r["verdict"] for r in rows]
    sentences = claims.claim_sentences(back)
    assert len(sentences) == len(claims.CLAIMS)
    k25 = next(s for s in sentences if "K = 25" in s)
    assert k25.startswith("SVM fusion beats MAP at K = 25 -- holds") and "+0.100" in k25
    # the per-seed tables are also averaged cell by cell
    mean = (three_seeds / "aggregate" / "k_sweep_significance_mean.csv").read_text().splitlines()
    assert mean[0].startswith("K,fusion,")
    k50 = [float(v) for v in mean[2].split(",")]
    assert k50[0] == 50 and k50[4] == pytest.approx(0.75)  # MAP at K = 50: 0.74, 0.75, 0.76


def test_claims_for_report_uses_this_run_without_seeds(tmp_path, monkeypatch):
    monkeypatch.setenv("PEDPHONE_REPORTS", str(tmp_path))
    _seed_tables(tmp_path.parent / "unused", 0, {25: (0.8, 0.7, 44, 4)}, [], {})
    # this run's own tables sit in <reports>/tables
    _seed_tables(tmp_path / "x", 0, {25: (0.8, 0.7, 44, 4)}, [], {}).rename(tmp_path / "tables")
    rows, source = claims.claims_for_report("full", seed=0)
    assert "this run alone" in source
    assert _by_key(rows)["fusion_beats_map_k25"]["verdict"] == claims.HOLDS
    assert (tmp_path / "tables" / "claims.md").is_file()



def test_a_lower_level_narrows_every_interval_by_the_normal_quantiles(three_seeds, tmp_path):
    """The claims' intervals at level 0.5 are 0.674 / 1.960 of their 95 % width (DerSimonian-Laird
    pooling uses the normal quantile); the summary counts them; older tables read as 95 %."""
    from scipy import stats

    found = claims.seed_tables(three_seeds)
    wide, narrow = claims.judge_claims(found), claims.judge_claims(found, level=0.5)
    ratio = stats.norm.ppf(0.75) / stats.norm.ppf(0.975)
    pooled = [(w, n) for w, n in zip(wide, narrow) if w["test"] != claims.TEST_T and np.isfinite(w["ci_low"])]
    assert pooled
    for w, n in pooled:
        assert n["level"] == 0.5 and n["effect"] == pytest.approx(w["effect"])
        assert n["ci_high"] - n["ci_low"] == pytest.approx(ratio * (w["ci_high"] - w["ci_low"]))
    summary = dict(zip(claims.INTERVAL_COLUMNS, claims.interval_summary(narrow)))
    assert summary["level"] == 0.5 and summary["claims"] == len(claims.CLAIMS)
    assert summary["holds"] + summary["in_direction"] + summary["fails"] + summary["not_measured"] == len(narrow)
    assert summary["holds"] >= dict(zip(claims.INTERVAL_COLUMNS, claims.interval_summary(wide)))["holds"]
    widths = [r["ci_high"] - r["ci_low"] for r in narrow if np.isfinite(r["ci_low"])]
    assert summary["with_interval"] == len(widths) and summary["mean_width"] == pytest.approx(np.mean(widths))
    csv, md = claims.write_claims(narrow, tmp_path)
    assert "[50 % interval]" in md.read_text()
    assert any("(50 % interval" in t for t in claims.claim_sentences(claims.read_claims(csv)))
    old = tmp_path / "old"
    old.mkdir()
    lines = csv.read_text().splitlines()
    (old / "claims.csv").write_text("\n".join(",".join(l.split(",")[:-1]) if i == 0 else l.rsplit(",", 1)[0]
                                              for i, l in enumerate(lines)) + "\n")
    assert all(r["level"] == claims.LEVEL for r in claims.read_claims(old / "claims.csv"))
    for bad in (0.0, 1.0, 95):
        with pytest.raises(ValueError, match="level must lie strictly between 0 and 1"):
            claims.judge_claims(found, level=bad)

@pytest.mark.parametrize("every", [50, 300])
def test_sequential_claim_reads_the_runs_esvm_interval(tmp_path, every):
    """The sequential-mode column is named after the run's ESVM interval; the claim reads
    whichever interval the run used, and is judged on it."""
    for s in range(3):
        d = tmp_path / f"s{s}" / "tables"
        write_table("sequence_accuracy", [["all", "", 1187, 0.70 + 0.01 * s, 0.71, 0.72, 0.68]],
                    ["sequence", "view", "frames", f"tracked, ESVM every {every}",
                     f"tracked, ESVM every {every} or on neighbour change", "tracked, ESVM every frame",
                     "single-frame mode"], d)
    rows = _by_key(claims.judge_claims(claims.seed_tables(tmp_path)))
    seq = rows["sequential_follows_activity"]
    assert seq["effect"] == pytest.approx(0.03)
    assert seq["ours_mean"] == pytest.approx(0.71)
    assert claims.sparse_sequence_column({"tracked, ESVM every frame": 1, f"tracked, ESVM every {every}": 2}) \
        == (f"tracked, ESVM every {every}", every)
    with pytest.raises(claims.MissingTable):
        claims.sparse_sequence_column({"tracked, ESVM every frame": 1})


def _table2(root, seed, before, after):
    d = root / f"s{seed}" / "tables"
    joints = ["head", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist"]
    write_table("table2_pose_pck", [["before_finetuning", *before], ["after_finetuning", *after]],
                ["model", *joints], d)
    write_table("fig2_activity_counts", [["test", 240, 80, 80, N_TEST]], ["split", "none", "texting", "phone_call",
                                                                          "total"], d)


def test_a_joint_falling_in_one_seed_only_is_judged_on_its_mean(tmp_path):
    """No joint may fall after fine-tuning by more than the side margin, judged on the mean over
    seeds: a shoulder at its ceiling losing a pedestrian while the others gain does not fail
    the claim; a joint that falls by more than the margin on average does."""
    before = [1.0, 1.0, 0.99, 0.82, 0.67, 0.99, 0.86, 0.70]
    after = [1.0, 1.0, 0.995, 0.95, 0.90, 0.995, 0.96, 0.91]
    one_down = list(after)
    one_down[5] = 0.9875                                   # l_shoulder: 0.99 -> 0.9875 in this seed only
    for s, a in enumerate((after, one_down, after)):
        _table2(tmp_path, s, before, a)
    row = _by_key(claims.judge_claims(claims.seed_tables(tmp_path)))["finetuning_raises_pck"]
    assert row["verdict"] == claims.HOLDS
    for s in range(3):
        _table2(tmp_path, s, before, one_down)             # falls by 0.0025 in every seed: within the margin
    row = _by_key(claims.judge_claims(claims.seed_tables(tmp_path)))["finetuning_raises_pck"]
    assert row["verdict"] == claims.HOLDS
    far_down = list(after)
    far_down[5] = 0.99 - claims.SIDE_MARGIN - 0.002        # falls by more than the margin in every seed
    for s in range(3):
        _table2(tmp_path, s, before, far_down)
    row = _by_key(claims.judge_claims(claims.seed_tables(tmp_path)))["finetuning_raises_pck"]
    assert row["verdict"].startswith(claims.FAILS) and "fell by more than 0.01" in row["verdict"]
