"""The words the readings share: numbers as three decimals, a change's direction, a
classifier against always answering the most common activity, degenerate decisions."""
from __future__ import annotations

import numpy as np

from .. import constants as C
from ..claims import SeedTables
from ..metrics import mcnemar_exact

SIGNIFICANT_P = 0.05   # McNemar p below which a paired difference is called separable
SAME_WITHIN = 0.02     # accuracy differences below this are "level"


def f3(x: float) -> str:
    return f"{x:.3f}"


def direction(delta: float, up: str = "rises", down: str = "falls", level: str = "stays level") -> str:
    return level if abs(delta) < SAME_WITHIN else (up if delta > 0 else down)


def mcnemar_vs_majority(acc: dict, counts: dict) -> dict:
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


def activity_words(a: str) -> str:
    return a.replace("_", " ")


def majority_share(t: SeedTables) -> tuple[str, float, int]:
    """The test split's most common activity, its share (what always answering it scores) and
    the number of test pedestrians, from ``fig2_activity_counts``."""
    counts = t.row("fig2_activity_counts", split="test")
    n = int(counts["total"])
    top = max(C.ACTIVITIES, key=lambda a: counts[a])
    return top, counts[top] / max(n, 1), n


def never_recognised(row: dict, activities=C.ACTIVITIES) -> list[str]:
    """The activities a row of per-class accuracies (recalls) gets right for no test pedestrian."""
    return [activity_words(a) for a in activities if isinstance(row.get(a), float) and row[a] == 0.0]


def degenerate(row: dict, majority: str, unit: str = "test pedestrian") -> str | None:
    """What is degenerate about a decision with per-class accuracies (recalls) ``row``: it gets only
    the ``unit``s of the majority class right, or no ``unit`` of some class; None when neither."""
    never = never_recognised(row)
    if not never:
        return None
    others = [activity_words(a) for a in C.ACTIVITIES if a != majority]
    if sorted(never) == sorted(others) and row.get(majority) == 1.0:
        return f"gets only the \"{activity_words(majority)}\" {unit}s right"
    return f"recognises no {' and no '.join(never)} {unit.split()[-1]}"


def degenerate_sentence(named_rows: list[tuple[str, dict]], majority: str, what: str,
                         unit: str = "test pedestrian") -> list[str]:
    """One sentence naming the degenerate decisions among ``named_rows``, grouped by what is wrong
    with them ("every <what>" when all share it); no sentence when none is."""
    groups: dict[str, list[str]] = {}
    for name, row in named_rows:
        flaw = degenerate(row, majority, unit)
        if flaw:
            groups.setdefault(flaw, []).append(name)
    if not groups:
        return []
    parts = [(f"every {what}" if len(names) == len(named_rows) else
              f"each of {', '.join(names[:-1])} and {names[-1]}" if len(names) > 1 else names[0]) + f" {flaw}"
             for flaw, names in groups.items()]
    one_class = any(flaw.startswith("gets only") for flaw in groups)
    return [capitalised("; ".join(parts)) + (": such a decision scores no more than always answering that class, "
                                        "whatever the cues know." if one_class else ".")]


def capitalised(text: str) -> str:
    return text[:1].upper() + text[1:]


__all__ = ["SAME_WITHIN", "SIGNIFICANT_P", "activity_words", "capitalised", "degenerate", "degenerate_sentence",
           "direction", "f3", "majority_share", "mcnemar_vs_majority", "never_recognised"]
