"""Results in words: what a run's tables say, and why, from the numbers.

Each reading takes the tables one run wrote (``reports/.../tables/*.csv``, through
:class:`~pedphone_lib.claims.SeedTables`) and returns sentences that quote them, so a
sentence changes when a run changes.  A table a reading needs that the run did not write
gives a sentence saying so instead of an error, so a partial run still reads.

- :mod:`.stages`: each stage notebook's own results (00, 01, 03, 04, 07, 11) against the bar
  that decides them;
- :mod:`.results`: the synthetic results of the paper (02, 05, 06, 08) against the paper,
  with the measured reasons for the gaps;
- :mod:`.photos`: the real photos (10): the fusion against its baselines, the landmark cue
  against its targets;
- :mod:`.wording`: the words they share (decimals, directions, the majority baseline).

``explain(topic, tables_dir)`` returns the sentences of one topic (:data:`TOPICS`);
``show(topic, tables_dir)`` shows them as one paragraph each, for a notebook cell.
"""
from __future__ import annotations

from pathlib import Path

from ..claims import MissingTable, SeedTables
from ..display import show_markdown
from . import photos, results, stages
from .photos import landmark_cue, other_classes, real_photos
from .results import (errors_by_height, fusion_vs_map, hand_windows, k_sweep_vs_majority, sequential_vs_single,
                      table4_vs_paper, texting_with_hands)
from .wording import SIGNIFICANT_P

TOPICS = {**stages.TOPICS, **results.TOPICS, **photos.TOPICS}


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
           "k_sweep_vs_majority", "landmark_cue", "other_classes", "photos", "real_photos", "results",
           "sequential_vs_single", "show", "stages", "table4_vs_paper", "texting_with_hands"]
