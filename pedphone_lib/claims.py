"""The paper's claims, each judged over several synthetic worlds.

One run is one draw: a seed fixes the synthetic world (so the test pedestrians) and every
training draw, and floating point differs between CPUs, so another machine is another draw
too.  A claim of the paper is therefore judged here on the tables of several seeds
(``reports/seeds/s<N>/tables``, written by ``python -m pedphone_lib seeds``):

- each claim is turned into one *effect* oriented so that larger supports the claim
  (e.g. accuracy(fusion) - accuracy(MAP)) and a *bound* it must clear: 0 for "A beats B",
  ``-margin`` for "A is no worse than B" (non-inferiority), or ``threshold - value`` for
  "about 4 ms" style claims;
- the per-seed effects are pooled with a 95 % interval that covers both the test
  pedestrians and the draw: a DerSimonian-Laird random-effects pooling when each seed's
  table gives a within-seed variance (from McNemar's discordant counts for paired
  accuracies, from the binomial variance otherwise), a t interval over the seeds when it
  does not (tracking and timing, whose frames are not independent);
- the verdict is computed: *holds* (interval above the bound), *holds in direction, not
  significant* (estimate above the bound, interval not), *does not hold*.

Where the stage also measured the comparison with the annotated joints (Table IV), that
effect stands beside ours as the *ceiling*: it shows which gaps are the pose estimate's and
which are the data's.

``judge_claims(tables_by_seed)`` returns plain dicts (one per claim);
``write_claims`` writes them as ``claims.csv|md``; ``claim_sentences`` says each in words.

One module, past 500 lines, because the claims are one concept: each claim's measurement
from a seed's tables, the pooling over seeds and the verdict are read together, claim by claim.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy import stats

from . import constants as C, paths
from .io import read_table, write_table, write_text

HOLDS = "holds"
DIRECTION_ONLY = "holds in direction, not significant"
FAILS = "does not hold"
NOT_MEASURED = "not measured"

TEST_MCNEMAR = "random-effects pooling of paired differences (within-seed variance from McNemar's discordant counts)"
TEST_BINOMIAL = "random-effects pooling (within-seed binomial variance, unpaired: conservative)"
TEST_T = "t interval over seeds"

Z95 = 1.959963984540054
# How far a side condition's quantity may fall (e.g. a joint's PCK after fine-tuning, mean
# over the seeds) before the claim fails: three to four test pedestrians' worth of PCK (300
# of them on the class profile, about 400 on the full), so that a joint at its ceiling losing
# one person does not decide the claim while the others gain.
SIDE_MARGIN = 0.01


class MissingTable(KeyError):
    """A seed's tables lack one that a claim needs; the claim is then "not measured"."""


class SeedTables:
    """The tables one seed's run wrote, read on demand (``reports/.../tables/*.csv``)."""

    def __init__(self, tables_dir: Path | str):
        self.dir = Path(tables_dir)
        self._cache: dict[str, tuple[list[str], list[list[str]]]] = {}

    def table(self, name: str) -> tuple[list[str], list[list[str]]]:
        if name not in self._cache:
            path = self.dir / f"{name}.csv"
            if not path.is_file():
                raise MissingTable(f"{path} is missing")
            self._cache[name] = read_table(path)
        return self._cache[name]

    def row(self, name: str, **match) -> dict[str, float | str]:
        """The first row of ``name`` whose columns equal ``match`` (compared as text),
        as {column: float where it parses, else text}."""
        columns, rows = self.table(name)
        for r in rows:
            rec = dict(zip(columns, r))
            if all(_same(rec.get(k), v) for k, v in match.items()):
                return {k: _num(v) for k, v in rec.items()}
        raise MissingTable(f"{self.dir / (name + '.csv')} has no row {match}")

    def records(self, name: str) -> list[dict[str, float | str]]:
        """Every row of ``name`` as {column: float where it parses, else text}."""
        columns, rows = self.table(name)
        return [{k: _num(v) for k, v in zip(columns, r)} for r in rows]

    def n_test(self, activity: str = "total") -> int:
        return int(self.row("fig2_activity_counts", split="test")[activity])


def _num(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return v


def _same(a, b) -> bool:
    fa, fb = _num(a), _num(b)
    if isinstance(fa, float) and isinstance(fb, float):
        return math.isclose(fa, fb, rel_tol=0, abs_tol=1e-9)
    return str(a) == str(b)


@dataclass
class SeedEffect:
    """One seed's measurement of a claim."""

    effect: float                   # oriented: larger supports the claim
    variance: float | None = None   # within-seed variance of ``effect`` (None: unknown)
    value: float = float("nan")     # the headline quantity ("ours"), e.g. accuracy of fusion
    ceiling: float | None = None    # the same effect with the annotated joints, if measured
    # a side condition's margins (e.g. each joint's rise; NaN: not checked), judged on their mean
    # over the seeds, so that one pedestrian's flip in one seed does not decide it; None: no condition
    margins: np.ndarray | None = None


@dataclass
class Claim:
    key: str
    claim: str
    paper: str
    ours: str                       # what ``value`` is
    measure: Callable[[SeedTables], SeedEffect]
    bound: float = 0.0              # the pooled effect must exceed this
    test: str = TEST_T
    side: str = ""                  # words for ``ok``, shown when it fails


# ------------------------------------------------------------------ pooling
def pool(effects, variances=None, level: float = 0.95) -> dict:
    """Pool per-seed effects into an estimate and a ``level`` interval.

    With ``variances`` (one per seed, all finite): DerSimonian-Laird random effects, so the
    interval widens by the between-seed spread tau^2 when the seeds disagree more than their
    within-seed variances explain.  Without: the mean with a Student t interval over seeds
    (no interval for a single seed).  Returns ``estimate``, ``low``, ``high``, ``tau2``,
    ``n_seeds``.
    """
    d = np.asarray(effects, float)
    if d.ndim != 1 or not len(d) or not np.isfinite(d).all():
        raise ValueError(f"pool: effects must be a non-empty 1-d array of finite numbers, got {effects!r}")
    s = len(d)
    if variances is not None:
        v = np.asarray(variances, float)
        if v.shape != d.shape or not np.isfinite(v).all() or (v < 0).any():
            raise ValueError(f"pool: variances {variances!r} must be finite, >= 0 and one per effect")
        v = np.maximum(v, 1e-12)      # a seed with no discordant pairs still has some uncertainty
        w = 1.0 / v
        fixed = float((w * d).sum() / w.sum())
        q = float((w * (d - fixed) ** 2).sum())
        denom = float(w.sum() - (w ** 2).sum() / w.sum())
        tau2 = max(0.0, (q - (s - 1)) / denom) if s > 1 and denom > 0 else 0.0
        ws = 1.0 / (v + tau2)
        est = float((ws * d).sum() / ws.sum())
        half = float(stats.norm.ppf(0.5 + level / 2)) * math.sqrt(1.0 / ws.sum())
        return {"estimate": est, "low": est - half, "high": est + half, "tau2": tau2, "n_seeds": s}
    est = float(d.mean())
    if s < 2:
        return {"estimate": est, "low": float("nan"), "high": float("nan"), "tau2": float("nan"), "n_seeds": s}
    half = float(stats.t.ppf(0.5 + level / 2, s - 1)) * float(d.std(ddof=1)) / math.sqrt(s)
    return {"estimate": est, "low": est - half, "high": est + half, "tau2": float(d.var(ddof=1)), "n_seeds": s}


def verdict(estimate: float, low: float, bound: float = 0.0, side_ok: bool = True) -> str:
    """Holds when the interval clears ``bound``; in direction only when the estimate does."""
    if not np.isfinite(estimate):
        return NOT_MEASURED
    if not side_ok or estimate <= bound:
        return FAILS
    return HOLDS if np.isfinite(low) and low > bound else DIRECTION_ONLY


# ---------------------------------------------------------- within-seed variances
def paired_accuracy_variance(a_only: float, b_only: float, n: int) -> float:
    """Variance of acc(a) - acc(b) on the same n pedestrians from the discordant counts."""
    d = (a_only - b_only) / n
    return max(((a_only + b_only) / n - d * d) / n, 0.0)


def binomial_variance(p: float, n: int) -> float:
    return p * (1 - p) / n


# ------------------------------------------------------------------ the claims
JOINT_COLUMNS = ("head", "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist")
AT_CEILING = 0.995   # a joint found this often already cannot "rise"; the paper's head and neck sit there


def _finetuning(t: SeedTables) -> SeedEffect:
    before = t.row("table2_pose_pck", model="before_finetuning")
    after = t.row("table2_pose_pck", model="after_finetuning")
    n = t.n_test()
    diffs = np.array([after[j] - before[j] for j in JOINT_COLUMNS])
    sds = np.sqrt([binomial_variance(before[j], n) + binomial_variance(after[j], n) for j in JOINT_COLUMNS])
    room = np.array([before[j] < AT_CEILING for j in JOINT_COLUMNS])
    # the mean of correlated joints: its sd is at most the mean of their sds
    return SeedEffect(float(diffs.mean()), float(sds.mean() ** 2), float(np.mean([after[j] for j in JOINT_COLUMNS])),
                      margins=np.where(room, diffs, np.nan))


def _hand_windows_small(t: SeedTables) -> SeedEffect:
    a = min(C.ALPHAS)
    r = t.row("table3_hand_windows", alpha=a)
    n = 2 * t.n_test()   # two hands per test pedestrian; the few unlabelled hands are not subtracted
    p_w, p_h = r["wrist_centred_test"], r["hand_centred_test"]
    return SeedEffect(p_h - p_w, binomial_variance(p_w, n) + binomial_variance(p_h, n), p_h,
                      ceiling=r["hand_centred_gt_joints"] - r["wrist_centred_gt_joints"])


def _hand_windows_converge(t: SeedTables) -> SeedEffect:
    lo, hi = t.row("table3_hand_windows", alpha=min(C.ALPHAS)), t.row("table3_hand_windows", alpha=max(C.ALPHAS))
    gap_lo = lo["hand_centred_test"] - lo["wrist_centred_test"]
    gap_hi = hi["hand_centred_test"] - hi["wrist_centred_test"]
    return SeedEffect(gap_lo - abs(gap_hi), None, gap_hi)


def _fusion_vs_map(k: int) -> Callable[[SeedTables], SeedEffect]:
    def measure(t: SeedTables) -> SeedEffect:
        r = t.row("k_sweep_significance", K=k)
        n = t.n_test()
        variance = paired_accuracy_variance(r["fusion_only_right"], r["map_only_right"], n)
        return SeedEffect(r["fusion"] - r["map"], variance, r["fusion"])
    return measure


def _best_k(t: SeedTables) -> SeedEffect:
    columns, rows = t.table("k_sweep")
    acc = {int(float(r[columns.index("K")])): float(r[columns.index("overall")])
           for r in rows if r[columns.index("method")] == "fusion"}
    if 100 not in acc or len(acc) < 2:
        raise MissingTable(f"{t.dir / 'k_sweep.csv'} lacks fusion at K = 100 and another K")
    n = t.n_test()
    best_other = max(v for k, v in acc.items() if k != 100)
    return SeedEffect(acc[100] - best_other, binomial_variance(acc[100], n) + binomial_variance(best_other, n),
                      acc[100])


def _cue_step(a: str, b: str) -> Callable[[SeedTables], SeedEffect]:
    def measure(t: SeedTables) -> SeedEffect:
        r = t.row("ablation_significance", cues_a=a, cues_b=b)
        n = t.n_test()
        ceiling = None
        try:
            ceiling = (t.row("table4_cue_ablation_annotated", cues=a)["overall"]
                       - t.row("table4_cue_ablation_annotated", cues=b)["overall"])
        except MissingTable:
            pass
        acc_a = t.row("table4_cue_ablation", cues=a)["overall"]
        return SeedEffect(r["acc_a_minus_acc_b"], paired_accuracy_variance(r["a_only_right"], r["b_only_right"], n),
                          acc_a, ceiling=ceiling)
    return measure


CUE_SETS = ("hand_only", "pose_only", "pose_hands", "pose_hands_gaze")


def _hand_only_calls(t: SeedTables) -> SeedEffect:
    n = t.n_test("phone_call")

    def gap(name):
        calls = {c: t.row(name, cues=c)["phone_call"] for c in CUE_SETS}
        weakest_other = min(calls[c] for c in CUE_SETS if c != "hand_only")
        return weakest_other - calls["hand_only"], weakest_other, calls["hand_only"]

    d, other, hand = gap("table4_cue_ablation")
    try:
        ceiling = gap("table4_cue_ablation_annotated")[0]
    except MissingTable:
        ceiling = None
    return SeedEffect(d, binomial_variance(other, n) + binomial_variance(hand, n), hand, ceiling=ceiling)


def _tracking(rate_a: str, rate_b: str) -> Callable[[SeedTables], SeedEffect]:
    def measure(t: SeedTables) -> SeedEffect:
        a = t.row("table5_tracking_pck", measurement=rate_a, source="ours")["mean"]
        b = t.row("table5_tracking_pck", measurement=rate_b, source="ours")["mean"]
        return SeedEffect(a - b, None, a)
    return measure


SEQ_SPARSE_PREFIX = "tracked, ESVM every "
SEQ_EVERY = "tracked, ESVM every frame"
SEQ_SINGLE = "single-frame mode"
SEQ_MARGIN = 0.05


def sparse_sequence_column(row: dict) -> tuple[str, int]:
    """The column of a ``sequence_accuracy`` row for the sequential mode with the exemplar
    SVMs every n frames, and n: the column is named after the run's ``esvm_every`` (the
    paper's 50 by default)."""
    for c in row:
        tail = c[len(SEQ_SPARSE_PREFIX):]
        if c.startswith(SEQ_SPARSE_PREFIX) and tail.isdigit():
            return c, int(tail)
    raise MissingTable(f"sequence_accuracy has no column '{SEQ_SPARSE_PREFIX}<n>'")


def _sequence_accuracy(t: SeedTables) -> SeedEffect:
    r = t.row("sequence_accuracy", sequence="all")
    sparse = r[sparse_sequence_column(r)[0]]
    return SeedEffect(sparse - r[SEQ_SINGLE], None, sparse)


SEQ_COST_TARGET = 0.1   # the workbook's speed target for the per-frame cost after pose


def _sequence_cost(t: SeedTables) -> SeedEffect:
    ratio = t.row("sequence_cost_ms", mode="tracked_speedup")["ratio_to_single_frame"]
    return SeedEffect(SEQ_COST_TARGET - ratio, None, ratio)


MS_ABOUT = 1.25   # "about 4 ms": within a quarter above the paper's figure


def _ms_per_pedestrian(t: SeedTables) -> SeedEffect:
    ms = t.row("timing_ms_per_pedestrian", part="total")["single_ms"]
    return SeedEffect(C.PAPER_MS_PER_PEDESTRIAN * MS_ABOUT - ms, None, ms)


def _paper_table2() -> str:
    before, after = C.PAPER_TABLE2["before_finetuning"], C.PAPER_TABLE2["after_finetuning"]
    return f"Table II: mean PCK {np.mean(before):.3f} -> {np.mean(after):.3f}"


def _paper_table3() -> str:
    a0, a1 = min(C.ALPHAS), max(C.ALPHAS)
    w0, h0 = C.PAPER_TABLE3[a0]
    w1, h1 = C.PAPER_TABLE3[a1]
    return f"Table III: {h0:.3f} vs {w0:.3f} at alpha {a0}; {h1:.3f} vs {w1:.3f} at {a1}"


def _paper_table4(a: str, b: str) -> str:
    return f"Table IV overall: {a} {C.PAPER_TABLE4[a][3]:.3f} vs {b} {C.PAPER_TABLE4[b][3]:.3f}"


def _paper_table5(a: str, b: str) -> str:
    return (f"Table V mean PCK: {a} {np.mean(C.PAPER_TABLE5[a]):.3f} vs {b} {np.mean(C.PAPER_TABLE5[b]):.3f}")


CLAIMS: tuple[Claim, ...] = (
    Claim("finetuning_raises_pck",
          f"fine-tuning raises the PCK of the joints (none falls by more than {SIDE_MARGIN:g})", _paper_table2(),
          "mean PCK@0.2 after fine-tuning", _finetuning, test=TEST_BINOMIAL,
          side=f"a joint below the ceiling fell by more than {SIDE_MARGIN:g} after fine-tuning (mean over seeds)"),
    Claim("hand_windows_small_alpha",
          f"hand-centred windows hold more hands than wrist-centred at alpha = {min(C.ALPHAS)}",
          _paper_table3(), f"hands inside hand-centred windows, alpha = {min(C.ALPHAS)}", _hand_windows_small,
          test=TEST_BINOMIAL),
    Claim("hand_windows_converge", "the two windows converge as alpha grows", _paper_table3(),
          f"hand- minus wrist-centred at alpha = {max(C.ALPHAS)}", _hand_windows_converge),
    *(Claim(f"fusion_beats_map_k{k}", f"SVM fusion beats MAP at K = {k}", "Fig. 7: fusion above MAP at every K",
            f"fusion accuracy, K = {k}", _fusion_vs_map(k), test=TEST_MCNEMAR) for k in C.K_VALUES),
    Claim("fusion_best_at_k100", "fusion is best at K = 100", f"Fig. 7: best {C.PAPER_BEST_ACCURACY:.3f} at K = 100",
          "fusion accuracy, K = 100", _best_k, test=TEST_BINOMIAL),
    Claim("hands_add_to_pose", "hands add accuracy to pose", _paper_table4("pose_hands", "pose_only"),
          "pose + hands accuracy", _cue_step("pose_hands", "pose_only"), test=TEST_MCNEMAR),
    Claim("gaze_adds_to_pose_hands", "gaze adds accuracy to pose + hands",
          _paper_table4("pose_hands_gaze", "pose_hands"),
          "all cues accuracy", _cue_step("pose_hands_gaze", "pose_hands"), test=TEST_MCNEMAR),
    Claim("hand_only_weakest_on_calls", "hand only is the weakest cue on phone calls",
          f"Table IV phone call: hand only {C.PAPER_TABLE4['hand_only'][2]:.2f}, others >= "
          f"{min(v[2] for k, v in C.PAPER_TABLE4.items() if k != 'hand_only'):.2f}",
          "hand-only phone-call accuracy", _hand_only_calls, test=TEST_BINOMIAL),
    Claim("tracking_30hz_no_worse", "tracking with 30 Hz measurements is no worse than the network alone "
          "(margin 0.01 PCK)", _paper_table5("30Hz", "untracked"), "mean PCK at 30 Hz",
          _tracking("30Hz", "untracked"), bound=-0.01),
    Claim("tracking_5hz_little_lost", "at 5 Hz little is lost against 30 Hz (margin 0.05 PCK)",
          _paper_table5("5Hz", "30Hz"), "mean PCK at 5 Hz", _tracking("5Hz", "30Hz"), bound=-0.05),
    Claim("sequential_follows_activity", f"sequential mode (ESVMs every 50 frames) follows the activity as well as "
          f"single-frame mode (margin {SEQ_MARGIN})", "Fig. 9 / VI-C: follows the changes", "per-frame accuracy",
          _sequence_accuracy, bound=-SEQ_MARGIN),
    Claim("sequential_cost_fraction", f"sequential mode costs a fraction of single-frame mode (at most "
          f"{SEQ_COST_TARGET:g} after pose)", "VI-C: a fraction of the cost", "cost ratio to single-frame mode",
          _sequence_cost),
    Claim("ms_per_pedestrian", f"about {C.PAPER_MS_PER_PEDESTRIAN:g} ms per pedestrian after pose (at most "
          f"{C.PAPER_MS_PER_PEDESTRIAN * MS_ABOUT:g} ms one at a time)",
          f"VI-A: {C.PAPER_MS_PER_PEDESTRIAN:g} ms (K = 100, i7)", "ms per pedestrian, one at a time",
          _ms_per_pedestrian),
)

COLUMNS = ["claim", "paper", "ours", "ours_mean", "ours_sd", "seeds", "effect", "ci_low", "ci_high", "bound",
           "test", "ceiling_effect", "verdict", "level"]
LEVEL = 0.95      # the claims' intervals: 95 % unless a reader asks for another level
INTERVAL_COLUMNS = ["level", "claims", "with_interval", "mean_width", "holds", "in_direction", "fails", "not_measured"]


def judge_claims(tables_by_seed: dict[int, Path | str], claims: tuple[Claim, ...] = CLAIMS,
                 level: float = LEVEL) -> list[dict]:
    """Judge every claim on the tables of each seed: one dict per claim (keys ``COLUMNS`` and ``key``),
    its interval at confidence ``level`` (a fraction in (0, 1)).

    A claim whose table is missing in every seed is "not measured"; a seed that lacks it is
    left out of that claim (``seeds`` lists the ones used).
    """
    if not tables_by_seed:
        raise ValueError("judge_claims: no seeds' tables given")
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"judge_claims: level must lie strictly between 0 and 1, got {level!r}")
    seeds = {int(s): SeedTables(d) for s, d in sorted(tables_by_seed.items())}
    out = []
    for cl in claims:
        got = {}
        for s, t in seeds.items():
            try:
                m = cl.measure(t)
            except MissingTable:
                continue
            if np.isfinite(m.effect):  # e.g. a class absent from a tiny test split: that seed did not measure it
                got[s] = m
        row = {"key": cl.key, "claim": cl.claim, "paper": cl.paper, "ours": cl.ours, "bound": cl.bound,
               "seeds": " ".join(map(str, got)), "test": cl.test, "level": float(level)}
        if not got:
            row.update(ours_mean=float("nan"), ours_sd=float("nan"), effect=float("nan"), ci_low=float("nan"),
                       ci_high=float("nan"), ceiling_effect=float("nan"), verdict=NOT_MEASURED)
            out.append(row)
            continue
        effects = [g.effect for g in got.values()]
        variances = [g.variance for g in got.values()]
        use_var = all(v is not None and np.isfinite(v) for v in variances)
        p = pool(effects, variances if use_var else None, level=level)
        if not use_var:
            row["test"] = TEST_T
        values = np.array([g.value for g in got.values()], float)
        ceilings = [g.ceiling for g in got.values() if g.ceiling is not None]
        side_ok = _side_ok(list(got.values())) if cl.side else True
        sd = float(values.std(ddof=1)) if len(values) > 1 else float("nan")
        row.update(ours_mean=float(values.mean()), ours_sd=sd,
                   effect=p["estimate"], ci_low=p["low"], ci_high=p["high"],
                   ceiling_effect=float(np.mean(ceilings)) if ceilings else float("nan"),
                   verdict=verdict(p["estimate"], p["low"], cl.bound, side_ok))
        if not side_ok:
            row["verdict"] = f"{FAILS} ({cl.side})"
        out.append(row)
    return out


def _side_ok(effects: list[SeedEffect], margin: float | None = None) -> bool:
    """A claim's side condition over the seeds: every margin's mean over the seeds that checked
    it is >= -``margin`` (default :data:`SIDE_MARGIN`; True when the seeds give no margins)."""
    margin = SIDE_MARGIN if margin is None else margin
    if any(g.margins is None for g in effects):
        return True
    m = np.array([g.margins for g in effects], float)
    checked = np.isfinite(m).any(axis=0)
    with np.errstate(all="ignore"):
        return bool((np.nanmean(m[:, checked], axis=0) >= -margin).all())


def write_claims(rows: list[dict], tables_dir: Path | str, note: str | None = None) -> tuple[Path, Path]:
    """Write ``claims.csv`` (every column, full precision) and ``claims.md`` (a compact view:
    claim, paper, ours as mean +- sd, effect with its interval, ceiling, verdict)."""
    tables_dir = Path(tables_dir)
    body = [[r.get(c, LEVEL) if c == "level" else r[c] for c in COLUMNS] for r in rows]   # rows without a level: 95 %
    csv_path, md_path = write_table("claims", body, COLUMNS, tables_dir, digits=3)
    n_seeds = max((len(str(r["seeds"]).split()) for r in rows), default=0)
    over = f"over {n_seeds} seeds" if n_seeds > 1 else "on one run (no spread over seeds)"
    pct = level_label(rows[0].get("level") if rows else None)
    md = [f"**The paper's claims, judged {over}**", "",
          f"| claim | paper | ours (mean +- sd over seeds) | effect [{pct} interval] (bound) | "
          "with annotated joints | verdict |", "|---|---|---|---|---|---|"]
    for r in rows:
        spread = f" +- {r['ours_sd']:.3f}" if np.isfinite(r["ours_sd"]) else ""
        ours = f"{r['ours']}: {r['ours_mean']:.3f}{spread}" if np.isfinite(r["ours_mean"]) else "-"
        ci = f" [{r['ci_low']:+.3f}, {r['ci_high']:+.3f}]" if np.isfinite(r["ci_low"]) else ""
        effect = f"{r['effect']:+.3f}{ci} ({r['bound']:+g})" if np.isfinite(r["effect"]) else "-"
        ceiling = f"{r['ceiling_effect']:+.3f}" if np.isfinite(r["ceiling_effect"]) else "-"
        md.append(f"| {r['claim']} | {r['paper']} | {ours} | {effect} | {ceiling} | **{r['verdict']}** |")
    tests = sorted({r["test"] for r in rows})
    md += ["", "Effects are oriented so that larger supports the claim; a claim holds when the whole "
           "interval clears its bound. Tests: " + "; ".join(tests) + "."]
    if note:
        md += ["", note]
    write_text(md_path, "\n".join(md) + "\n")
    return csv_path, md_path


def read_claims(csv_path: Path | str) -> list[dict]:
    """The rows of a ``claims.csv`` as dicts (numbers as floats), for :func:`claim_sentences`."""
    columns, body = read_table(csv_path)
    missing = [c for c in COLUMNS if c not in columns and c != "level"]    # older tables: 95 %
    if missing:
        raise ValueError(f"{csv_path}: not a claims table (missing columns {missing})")
    out = []
    for r in body:
        rec = dict(zip(columns, r))
        for c in ("ours_mean", "ours_sd", "effect", "ci_low", "ci_high", "bound", "ceiling_effect"):
            rec[c] = float(rec[c]) if rec[c] not in ("", None) else float("nan")
        rec["level"] = float(rec["level"]) if rec.get("level") not in ("", None) else LEVEL
        out.append(rec)
    return out


def claim_sentences(rows: list[dict]) -> list[str]:
    """One sentence per claim, generated from its numbers."""
    out = []
    for r in rows:
        if r["verdict"] == NOT_MEASURED:
            out.append(f"{_upper_first(r['claim'])}: not measured in these runs.")
            continue
        n = len(str(r["seeds"]).split())
        ci = (f" ({level_label(r.get('level', LEVEL))} interval {r['ci_low']:+.3f} to {r['ci_high']:+.3f}, "
              f"bound {r['bound']:+g})"
              if np.isfinite(r["ci_low"]) else " (one seed: no interval)")
        ceiling = (f"; with the annotated joints the effect is {r['ceiling_effect']:+.3f}"
                   if np.isfinite(r["ceiling_effect"]) else "")
        spread = f" +- {r['ours_sd']:.3f}" if np.isfinite(r["ours_sd"]) else ""
        out.append(f"{_upper_first(r['claim'])} -- {r['verdict']}: effect {r['effect']:+.3f}{ci} over {n} "
                   f"seed{'s' if n != 1 else ''}; {r['ours']} {r['ours_mean']:.3f}{spread} (paper: {r['paper']})"
                   f"{ceiling}.")
    return out


def level_label(level) -> str:
    """A confidence level as the text says it: 0.95 -> "95 %" (empty or None: :data:`LEVEL`)."""
    level = float(level) if level not in ("", None) else LEVEL
    return f"{100 * level:g} %"


def interval_summary(rows: list[dict]) -> list:
    """One row of :data:`INTERVAL_COLUMNS` for judged claims ``rows``: their level, how many
    there are, how many have an interval, the mean interval width (high minus low, in each
    claim's own units) and how many hold, hold in direction only, fail, were not measured."""
    widths = [r["ci_high"] - r["ci_low"] for r in rows if np.isfinite(r["ci_low"]) and np.isfinite(r["ci_high"])]
    verdicts = [str(r["verdict"]) for r in rows]
    level = float(rows[0].get("level", LEVEL)) if rows else LEVEL
    return [level, len(rows), len(widths), float(np.mean(widths)) if widths else float("nan"),
            sum(v == HOLDS for v in verdicts), sum(v == DIRECTION_ONLY for v in verdicts),
            sum(v.startswith(FAILS) for v in verdicts), sum(v == NOT_MEASURED for v in verdicts)]


def _upper_first(text: str) -> str:
    return text[:1].upper() + text[1:]


def seed_tables(seeds_root: Path | str) -> dict[int, Path]:
    """``{seed: tables folder}`` for every ``s<N>/tables`` folder under ``seeds_root``."""
    root = Path(seeds_root)
    found = {}
    for d in sorted(root.glob("s*/tables")):
        name = d.parent.name[1:]
        if name.isdigit():
            found[int(name)] = d
    return found


def claims_for_report(profile: str = "full", seed: int = 0, level: float = LEVEL) -> tuple[list[dict], str]:
    """Judge the claims for the report at confidence ``level`` and write ``<tables>/claims.csv|md``
    and ``claims_intervals.csv|md`` (:func:`interval_summary`).

    Over the seeds of a seeds run when ``<reports>/seeds/s<N>/tables`` exist, else over this
    run's own tables alone (one draw: intervals only where a table gives a within-seed
    variance).  Returns the rows and a sentence saying which tables were used.
    """
    found = seed_tables(paths.seeds_dir(profile))
    if found:
        source = (f"Judged over the seeds {' '.join(map(str, found))} of the seeds run "
                  f"(`python -m pedphone_lib seeds`, tables under `reports/seeds/`).")
    else:
        found = {int(seed): paths.tables_dir(profile)}
        source = (f"Judged on this run alone (seed {seed}): one draw, so claims without a within-seed "
                  f"variance get no interval; `make seeds` judges them over several synthetic worlds.")
    rows = judge_claims(found, level=level)
    write_claims(rows, paths.tables_dir(profile), note=source)
    write_table("claims_intervals", [interval_summary(rows)], INTERVAL_COLUMNS, paths.tables_dir(profile), digits=4,
                title="The claims' intervals and verdicts at one confidence level",
                note="mean_width: the mean over the claims with an interval of its width (high minus low).")
    return rows, source
